"""The ``monocap bench all`` report: what each benchmark printed, placed in the thesis's tables.

:func:`parse_output` reads a benchmark's printed ``### title`` tables back into
:class:`~monocap.bench.table.Table` s; a table goes to the report section of the first "Table X.Y"
in its title, else to its benchmark's section (:attr:`~monocap.bench.registry.Benchmark.section`).
:func:`render_report` writes the markdown (docs/RESULTS.md, RESULTS_quick.md) and
:func:`report_numbers` the same report's numbers, the data ``bench all --check`` compares
(:mod:`monocap.bench.check`).
"""
from __future__ import annotations

import datetime
import math
import re
import shlex
from dataclasses import dataclass, field
from typing import Sequence

from .registry import Benchmark
from .table import Table

__all__ = ["SECTIONS", "SUMMARY_COLUMNS", "JobResult", "parse_output", "summary_rows", "render_report",
           "report_cells", "summary_table", "number"]

#: Report sections in order: key -> (heading, note when no table reached it).
SECTIONS = {
    "4.1": ("Table 4.1: 3D error e of Eq. 4.26 (cm), CMU walk / run / jump (Sec. 4.1)",
            "`bench pca` prints it with `--table41`."),
    "4.2": ("Table 4.2: PA-MPJPE (mm), CMU walk35 / jump and Human3.6M (Sec. 4.1 row 4.1, Sec. 4.2 row KCS)",
            "`bench kcs` and `bench pca` print it."),
    "unseen": ("Unseen people: leave-one-subject-out on the CMU walks (Sec. 4.1, KCS, baselines; PROTOCOLS.md)",
               "`bench unseen` prints it."),
    "5.1": ("Table 5.1: Human3.6M Protocol I (MPJPE, mm)", "`bench repnet` prints it."),
    "5.2": ("Table 5.2: Human3.6M Protocol II (PA-MPJPE, mm)", "`bench repnet` prints it."),
    "5.3": ("Table 5.3: Human3.6M mean / median PA-MPJPE and PCK3D", "`bench repnet` prints it."),
    "5.4": ("Table 5.4: cross-dataset", "no module printed a Table 5.4."),
    "cross-dataset": ("Cross-dataset: RepNet against a supervised baseline (cf. Table 5.4)",
                      "`monocap/bench/crossdataset.py` is not there (yet): no cross-dataset rows."),
    "5.5": ("Table 5.5: symmetry error (mm)", "`bench repnet` prints it."),
    "5.6": ("Table 5.6: ground-truth 2D + Gaussian noise (PA-MPJPE, symmetry; mm)",
            ("`bench repnet` prints it only with a model trained on ground-truth 2D: `bench all --model-gt "
             "FILE` (training command in docs/bench_repnet.md; no such model is shipped).")),
    "scaling": ("Scaling: runtime and peak memory against sequence length and batch size",
                "`bench scaling` prints it."),
}
_REQUIRED = {"5.4"}                                 # sections only shown when a table reached them
_DATA_DIRS = ("cmu", "h36m")



@dataclass
class JobResult:
    """What one job printed, parsed: ``preamble`` lines before the first table, the tables."""

    job: Benchmark
    argv: list[str]
    wall_s: float
    preamble: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    times: list[float] = field(default_factory=list)    # seconds into the run when each table was printed
    error: str | None = None
    missing: bool = False           # optional module not present

    @property
    def command(self) -> str:
        return f"monocap bench {self.job.name} " + " ".join(shlex.quote(a) for a in self.argv)

    @property
    def seeds(self) -> str:
        line = next((x for x in self.preamble if x.startswith("seeds:")), None)
        return line[len("seeds:"):].strip().rstrip("\\").strip() if line else (self.job.seeds or "none")



def parse_output(lines: list[tuple[str, float]]) -> tuple[list[str], list[Table], list[float]]:
    """Split captured ``(line, seconds)`` into the preamble, the ``### title`` tables (the prose
    after each in its notes) and the time of each table's last line."""
    preamble: list[str] = []
    tables: list[Table] = []
    times: list[float] = []
    i = 0
    while i < len(lines):
        line, t = lines[i]
        if line.startswith("### "):
            tab = Table(line[4:].strip(), [], [])
            i += 1
            while i < len(lines) and not lines[i][0].strip():
                i += 1
            body = []
            while i < len(lines) and lines[i][0].startswith("|"):
                body.append(lines[i][0])
                t = lines[i][1]
                i += 1
            cells = [[c.strip() for c in b.strip().strip("|").split("|")] for b in body]
            if cells:
                tab.header = cells[0]
                rows = cells[2:] if len(cells) > 1 and set(body[1]) <= set("|-: ") else cells[1:]
                tab.rows = [r + [""] * (len(tab.header) - len(r)) for r in rows]      # ragged rows padded
            tables.append(tab)
            times.append(t)
            continue
        (tables[-1].notes if tables else preamble).append(line.rstrip())
        i += 1
    return preamble, tables, times


def _section_of(title: str, job: Benchmark) -> str:
    m = re.match(r"Table (\d\.\d+)\b", title)
    return m.group(1) if m else job.section


def number(s: str) -> float | None:
    try:
        v = float(s.rstrip("%*"))
    except (ValueError, AttributeError):
        return None
    return v if math.isfinite(v) else None


def _pairs(tab: Table) -> list[tuple[str, str]]:
    """(thesis row, our row) pairs of a rows-layout table: ``thesis NAME [(Table X.Y)]`` with
    ``monocap NAME [(...)]``, else with the first ``NAME ... (monocap)`` row (``thesis KCS (Table
    4.2)`` with ``KCS (monocap)``, ``thesis [2] (Table 4.2)`` with ``[2] Akhter ... (monocap)``)."""
    labels = [r[0] for r in tab.rows if r]
    out = []
    for th in (x for x in labels if x.startswith("thesis ")):
        name = re.sub(r"\s*\(Table \d\.\d+\)$", "", th[len("thesis "):])
        ours = [x for x in labels if x == f"monocap {name}" or x.startswith(f"monocap {name} (")]
        if not ours:
            ours = [x for x in labels if x.startswith(name + " ") and x.endswith("(monocap)")]
        if ours:
            out.append((th, ours[0]))
    return out


#: Columns summarised per section (all the table's columns when absent).
SUMMARY_COLUMNS = {"4.2": ("walk35", "jump", "h36m mean"), "5.1": ("Avg.",), "5.2": ("Avg.",), "5.6": ("Avg.",),
                   "cross-dataset": ("Avg.",),
                   "5.3": ("mean", "median", "PCK3D"), "5.5": ("mean",), "4.1": ("walk", "run", "jump")}


def summary_rows(section: str, job_results: list[tuple[JobResult, list[Table]]]) -> list[list[str]]:
    """One row per (our row, column) that has a thesis number: [what, thesis, monocap, baselines]."""
    cols = SUMMARY_COLUMNS.get(section)
    out = []
    for jr, tables in job_results:
        for tab in tables:
            idx = {h: i for i, h in enumerate(tab.header)}
            paired = [c for c in tab.header if f"{c} thesis" in idx or f"thesis {c}" in idx]
            if paired:         # thesis numbers in columns (Tables 4.1, 5.3, 5.5)
                for r in tab.rows:
                    for c in paired:
                        if cols and c not in cols:
                            continue
                        tc = idx[f"{c} thesis"] if f"{c} thesis" in idx else idx[f"thesis {c}"]
                        if number(r[idx[c]]) is not None and number(r[tc]) is not None:
                            out.append([f"{section} {c}: {r[0]}", r[tc], r[idx[c]], ""])
                continue
            pairs = _pairs(tab)
            if not pairs:
                continue
            used = {x for p in pairs for x in p}
            rows = {r[0]: r for r in tab.rows if r}
            base = [r for r in tab.rows if r and r[0] not in used and not r[0].startswith("thesis ")]
            # several conditions of one table (bench kcs: clean, 10% missing, ...): name the condition
            cm = re.match(r"PA-MPJPE \(mm\), ([^(]+?)\s*(\(|$)", tab.title)
            cond = f" [{cm.group(1)}]" if cm else ""
            for c in (cols or tab.header[1:]):
                if c not in idx:
                    continue
                bl = "; ".join(f"{b[0]} {b[idx[c]]}" for b in base if number(b[idx[c]]) is not None)
                for th, ours in pairs:
                    if number(rows[th][idx[c]]) is None or number(rows[ours][idx[c]]) is None:
                        continue
                    m = re.search(r"\(Table (\d\.\d+)\)$", th)
                    tag = f" (Table {m.group(1)})" if m and m.group(1) != section else ""
                    out.append([f"{section} {c}{cond}{tag}: {ours}", rows[th][idx[c]], rows[ours][idx[c]], bl])
                    bl = "as above" if bl else ""
    return out


# --------------------------------------------------------------------------- report


def _section_tables(results: list[JobResult]) -> dict[str, list[tuple[JobResult, list[Table], float]]]:
    """section -> [(job result, its tables there, seconds spent on them)] in job order."""
    out: dict[str, list] = {}
    for jr in results:
        prev = 0.0
        for tab, at_s in zip(jr.tables, jr.times or [math.nan] * len(jr.tables)):
            key = _section_of(tab.title, jr.job)
            dt = 0.0 if math.isnan(at_s) else max(at_s - prev, 0.0)
            prev = at_s if not math.isnan(at_s) else prev
            entries = out.setdefault(key, [])
            if entries and entries[-1][0] is jr:
                entries[-1][1].append(tab)
                entries[-1][2] += dt
            else:
                entries.append([jr, [tab], dt])
    return {k: [tuple(e) for e in v] for k, v in out.items()}


def _summary_table(by_section) -> Table:
    """The report's summary: every thesis number beside ours (:func:`summary_rows`), per section."""
    rows = []
    for key in SECTIONS:
        entries = by_section.get(key, [])
        for row in summary_rows(key, [(jr, tabs) for jr, tabs, _ in entries]):
            rows.append(row + [f"{sum(e[2] for e in entries):.0f}"])
    return Table("", ["thesis table, column: our row", "thesis", "monocap", "baselines (same run)",
                      "runtime s (section)"], rows)


def summary_table(results: list[JobResult]) -> Table:
    """The report's summary table of ``results`` (its rows end with the section's runtime)."""
    return _summary_table(_section_tables(results))


def report_cells(results: list[JobResult]) -> dict[tuple[str, str, str, str, str], str]:
    """``{(section heading, benchmark, table title, row label#k, column): cell}`` of every table of
    :func:`render_report`'s report but its "Runs" (``k`` counts rows of the same label in a table;
    the summary is section "Summary", benchmark "summary", title "")."""
    by_section = _section_tables(results)
    placed = [("Summary", "summary", _summary_table(by_section))]
    placed += [(heading, jr.job.name, tab) for key, (heading, _) in SECTIONS.items()
               for jr, tabs, _ in by_section.get(key, []) for tab in tabs]
    out: dict[tuple[str, str, str, str, str], str] = {}
    for section, bench, tab in placed:
        seen: dict[str, int] = {}
        for r in tab.rows:
            k = seen[r[0]] = seen.get(r[0], 0) + 1
            for h, c in zip(tab.header[1:], r[1:]):
                out[(section, bench, tab.title, f"{r[0]}#{k}", h)] = c
    return out


def render_report(results: list[JobResult], *, command: str, quick: bool, wall_s: float, machine: str,
                  plots: Sequence[str] = (), notes: Sequence[str] = ()) -> str:
    """The markdown of docs/RESULTS.md (or RESULTS_quick.md) from the captured job results."""
    by_section = _section_tables(results)
    date = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    out = [f"# monocap: reproduced thesis tables{' (quick subset)' if quick else ''}", "",
           f"command: `{command}`  ", f"{machine}  ",
           f"generated {date}; {wall_s:.0f} s wall in all; one BLAS / torch thread, one process per benchmark", "",
           ("Each section below holds the tables one benchmark printed: the thesis's numbers and ours in the same table, "
           "the baselines measured in the same run as further rows, and the command that reruns that benchmark alone. "
           "\"runtime\" is the wall time from the benchmark's previous table (or its start) to this one's last print; "
           "tables of one invocation share its data loading, which its first table carries. "
           "Thesis protocol: ../shared/PROTOCOLS.md.")]
    if quick:
        out += ["", ("Quick subset: every benchmark's own `--quick` (fewer sequences, paths and actions), so the numbers "
                "are not the thesis protocol's; docs/RESULTS.md has the full run. `monocap bench all --check` reruns "
                "this subset and compares every deterministic number (timing columns excluded) with the JSON file "
                "beside this one.")]
    out += ["", "## Summary", ""]
    summary = _summary_table(by_section)
    if summary.rows:
        out.append(summary.markdown(None))
    else:
        out.append("(no table with thesis numbers was produced)\n")
    out += [f"![{p}]({p})" for p in plots] + ([""] if plots else [])
    for key, (heading, missing_note) in SECTIONS.items():
        entries = by_section.get(key)
        if not entries and key in _REQUIRED:
            continue
        out += [f"## {heading}", ""]
        if not entries:
            broken = [jr for jr in results if jr.job.section == key and jr.error and not jr.missing]
            out += [f"Not in this report: {missing_note}" if not broken else
                    f"Not in this report: `{broken[0].command.strip()}` failed ({broken[0].error}).", ""]
            continue
        for jr, tabs, dt in entries:
            out += [f"### {jr.job.name}", "",
                    f"command: `{jr.command.strip()}`  ", f"seeds: {jr.seeds}  ",
                    f"{next((x for x in jr.preamble if x.startswith('machine:')), machine)}  ",
                    f"runtime: {dt:.1f} s (this benchmark: {jr.wall_s:.0f} s wall)", ""]
            extra = [x for x in jr.preamble if x and not x.startswith(("# ", "command:", "seeds:", "machine:"))]
            if extra and jr.tables and tabs[0] is jr.tables[0]:
                out += [x + "  " for x in extra] + [""]
            for tab in tabs:
                out.append(tab.markdown("####"))
                after = [x for x in tab.notes if not x.startswith("plot: ")]
                while after and not after[-1]:
                    after.pop()
                while after and not after[0]:
                    after.pop(0)
                if after:
                    out += after + [""]
            if jr.error:
                out += [f"**{jr.job.name} did not finish: {jr.error}**", ""]
    failed = [jr for jr in results if jr.error and not jr.missing]
    missing = [jr for jr in results if jr.missing]
    out += ["## Runs", ""]
    out.append(Table("", ["benchmark", "command", "wall s", "status"],
                     [[jr.job.name, f"`{jr.command.strip()}`", f"{jr.wall_s:.0f}",
                       "missing" if jr.missing else (f"failed: {jr.error}" if jr.error else "ok")] for jr in results]
                     ).markdown(None))
    for jr in missing:
        out.append(f"- {jr.job.name}: {jr.error}; its rows are not in this report.")
    for jr in failed:
        kept = "the tables it printed before are kept above" if jr.tables else "it printed no table"
        out.append(f"- {jr.job.name} failed ({jr.error}); {kept}.")
    out += list(notes)
    return "\n".join(out).rstrip() + "\n"


