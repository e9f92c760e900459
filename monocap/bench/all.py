"""``monocap bench all``: every reproduced thesis table in one report, docs/RESULTS.md.

Runs the benchmark modules one after the other in this process and captures what they print
(their markdown tables are the report's tables; nothing is computed twice here):

=============  ==========================================================================
module         thesis tables
=============  ==========================================================================
bench kcs      Table 4.2 (KCS row, baselines; Human3.6M columns through the real cameras)
bench pca      Table 4.2 (row 4.1, CMU and Human3.6M columns), Table 4.1 (``--table41``)
bench repnet   Tables 5.1, 5.2, 5.3, 5.5, 5.6 (5.6 and the noKCS rows need trained models:
               ``--model-gt``, ``--model-nokcs``)
crossdataset   RepNet against a supervised baseline across data sets (cf. Table 5.4), when
               ``monocap/bench/crossdataset.py`` exists
bench scaling  runtime / peak memory against sequence length and batch size (no thesis table)
=============  ==========================================================================

A captured table goes to the section of the first "Table X.Y" in its title, else to its
module's main table.  For each section the report gives the thesis numbers and ours side by side
(the modules print both), the baselines measured in the same run, the command and seeds, the
machine line and the wall time spent on that table (from the previous table's print to its own;
tables of one invocation share its data loading, which the first one carries).

``--quick`` runs each module's own quick subset and writes docs/RESULTS_quick.md (and
``*_quick.png`` plots).  ``--check`` runs the quick report again into a temporary file and
compares every number with the committed docs/RESULTS_quick.md, each within one unit of its last
printed digit or a relative tolerance per section (:data:`CHECK_REL_TOLERANCE`), for every
deterministic column; the timing columns (seconds, frames or poses
per second, MiB, "runtime") and free text are not compared.  A number that changed or a row that
disappeared fails the check (exit 1); new rows are listed but pass.  Every benchmark runs with
one BLAS / torch thread (``--threads``) and ``--workers 1`` so that the numbers do not depend on
the machine's core count.
"""
from __future__ import annotations

import contextlib
import datetime
import importlib
import io
import math
import re
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..cliargs import OneLineParser, count, non_negative
from .common import machine_line

__all__ = ["JOBS", "SECTIONS", "Job", "JobResult", "Table", "capture", "compare_reports", "parse_output",
           "parse_report", "render_report", "run"]


@dataclass(frozen=True)
class Job:
    """One benchmark invocation: ``module.run(argv)`` with ``full`` or ``quick`` arguments."""

    key: str
    module: str
    default_section: str
    full: tuple[str, ...] = ()
    quick: tuple[str, ...] = ("--quick",)
    workers: bool = True            # the module takes --workers
    optional: bool = False          # the module may not exist yet
    seeds: str = ""                 # what to print when the module prints no "seeds:" line


JOBS = (
    Job("kcs", "monocap.bench.kcs", "4.2"),
    Job("pca", "monocap.bench.pca", "4.2", full=("--h36m", "--table41"), quick=("--quick", "--table41")),
    Job("unseen", "monocap.bench.unseen", "unseen", full=("--paths", "1"), quick=("--quick",)),
    Job("repnet", "monocap.bench.repnet", "5.2", workers=False,
        seeds="Table 5.6 noise seed 0 (`--seed`); every other row is deterministic (fixed models, all frames)"),
    Job("crossdataset", "monocap.bench.crossdataset", "cross-dataset", workers=False, optional=True,
        seeds="CMU camera paths 0..N-1 per sequence (`--seeds`, default 20; the quick run's count is in its text)"),
    Job("scaling", "monocap.bench.scaling", "scaling", workers=False),
)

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


# --------------------------------------------------------------------------- capture and parse


@dataclass
class Table:
    """A markdown table as printed by :func:`monocap.bench.common.print_table`."""

    title: str
    header: list[str]
    rows: list[list[str]]
    at_s: float = math.nan          # seconds into the invocation when it was printed
    after: list[str] = field(default_factory=list)      # prose printed after it, before the next table

    def markdown(self, level: str | None = "####") -> str:
        """The table as markdown, under a ``level`` heading with its title (none for ``None``)."""
        widths = [max([len(h)] + [len(r[i]) if i < len(r) else 0 for r in self.rows]) for i, h in enumerate(self.header)]
        lines = ([f"{level} {self.title}", ""] if level else []) + ["| " + " | ".join(h.ljust(w) for h, w in zip(self.header, widths)) + " |",
                 "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
        lines += ["| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |" for r in self.rows]
        return "\n".join(lines) + "\n"


@dataclass
class JobResult:
    """What one job printed, parsed: ``preamble`` lines before the first table, the tables."""

    job: Job
    argv: list[str]
    wall_s: float
    preamble: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    error: str | None = None
    missing: bool = False           # optional module not present

    @property
    def command(self) -> str:
        name = self.job.module.rsplit(".", 1)[1]
        return f"monocap bench {name} " + " ".join(shlex.quote(a) for a in self.argv)

    @property
    def seeds(self) -> str:
        line = next((x for x in self.preamble if x.startswith("seeds:")), None)
        return line[len("seeds:"):].strip().rstrip("\\").strip() if line else (self.job.seeds or "none")


class _TimedCapture(io.TextIOBase):
    """A text sink that keeps what is written, when, and passes it on to ``echo``."""

    def __init__(self, echo=None):
        self.parts: list[tuple[str, float]] = []
        self.t0 = time.perf_counter()
        self.echo = echo

    def write(self, s: str) -> int:
        self.parts.append((s, time.perf_counter() - self.t0))
        if self.echo is not None:
            self.echo.write(s)
        return len(s)

    def flush(self) -> None:
        if self.echo is not None:
            self.echo.flush()

    def lines(self) -> list[tuple[str, float]]:
        """``(line, seconds)`` with the time of the write that ended the line."""
        out, buf = [], ""
        for s, t in self.parts:
            buf += s
            *done, buf = buf.split("\n")
            out += [(x, t) for x in done]
        if buf:
            out.append((buf, self.parts[-1][1]))
        return out


def parse_output(lines: list[tuple[str, float]]) -> tuple[list[str], list[Table]]:
    """Split captured ``(line, seconds)`` into the preamble and the ``### title`` tables."""
    preamble: list[str] = []
    tables: list[Table] = []
    i = 0
    while i < len(lines):
        line, t = lines[i]
        if line.startswith("### "):
            tab = Table(line[4:].strip(), [], [], at_s=t)
            i += 1
            while i < len(lines) and not lines[i][0].strip():
                i += 1
            body = []
            while i < len(lines) and lines[i][0].startswith("|"):
                body.append(lines[i][0])
                tab.at_s = lines[i][1]
                i += 1
            cells = [[c.strip() for c in b.strip().strip("|").split("|")] for b in body]
            if cells:
                tab.header = cells[0]
                rows = cells[2:] if len(cells) > 1 and set(body[1]) <= set("|-: ") else cells[1:]
                tab.rows = [r + [""] * (len(tab.header) - len(r)) for r in rows]      # ragged rows padded
            tables.append(tab)
            continue
        (tables[-1].after if tables else preamble).append(line.rstrip())
        i += 1
    return preamble, tables


def _section_of(title: str, job: Job) -> str:
    m = re.match(r"Table (\d\.\d+)\b", title)
    return m.group(1) if m else job.default_section


def capture(job: Job, argv: list[str], echo=None) -> JobResult:
    """Run ``job``'s module with ``argv`` and parse what it prints (errors are kept, not raised)."""
    t0 = time.perf_counter()
    try:
        mod = importlib.import_module(job.module)
    except ModuleNotFoundError as e:
        if job.optional and e.name == job.module:
            return JobResult(job, argv, 0.0, missing=True, error=f"module {job.module} not found")
        return JobResult(job, argv, time.perf_counter() - t0, error=f"import failed: {type(e).__name__}: {e}")
    except Exception as e:  # noqa: BLE001 -- one broken module (being edited, an optional dependency) must not stop the report
        return JobResult(job, argv, time.perf_counter() - t0, error=f"import failed: {type(e).__name__}: {e}")
    sink = _TimedCapture(echo)
    error = None
    try:
        with contextlib.redirect_stdout(sink):
            rc = mod.run(list(argv))
        if rc:
            error = f"exit status {rc}"
    except SystemExit as e:         # require_data, argparse
        error = f"stopped: {e.code}" if not isinstance(e.code, int) else (f"exit status {e.code}" if e.code else None)
    except Exception as e:  # noqa: BLE001 -- recorded in the report; the other benchmarks still run
        error = f"{type(e).__name__}: {e}"
    preamble, tables = parse_output(sink.lines())
    return JobResult(job, argv, time.perf_counter() - t0, preamble, tables, error)


# --------------------------------------------------------------------------- summary


def _num(s: str) -> float | None:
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
                        tc = idx.get(f"{c} thesis", idx.get(f"thesis {c}"))
                        ours, th = _num(r[idx[c]]), _num(r[tc])
                        if ours is not None and th is not None:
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
                bl = "; ".join(f"{b[0]} {b[idx[c]]}" for b in base if _num(b[idx[c]]) is not None)
                for th, ours in pairs:
                    if _num(rows[th][idx[c]]) is None or _num(rows[ours][idx[c]]) is None:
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
        for tab in jr.tables:
            key = _section_of(tab.title, jr.job)
            dt = 0.0 if math.isnan(tab.at_s) else max(tab.at_s - prev, 0.0)
            prev = tab.at_s if not math.isnan(tab.at_s) else prev
            entries = out.setdefault(key, [])
            if entries and entries[-1][0] is jr:
                entries[-1][1].append(tab)
                entries[-1][2] += dt
            else:
                entries.append([jr, [tab], dt])
    return {k: [tuple(e) for e in v] for k, v in out.items()}


def render_report(results: list[JobResult], *, command: str, quick: bool, wall_s: float, machine: str,
                  plots: list[str] = (), notes: list[str] = ()) -> str:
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
                "this file and compares every deterministic number (timing columns excluded).")]
    out += ["", "## Summary", ""]
    summary = []
    for key in SECTIONS:
        entries = by_section.get(key, [])
        for row in summary_rows(key, [(jr, tabs) for jr, tabs, _ in entries]):
            summary.append(row + [f"{sum(e[2] for e in entries):.0f}"])
    if summary:
        out.append(Table("", ["thesis table, column: our row", "thesis", "monocap", "baselines (same run)",
                             "runtime s (section)"], summary).markdown(None))
    else:
        out.append("(no table with thesis numbers was produced)\n")
    out += [f"![{p}]({p})" for p in plots] + ([""] if plots else [])
    for key, (heading, missing_note) in SECTIONS.items():
        entries = by_section.get(key)
        if not entries and key in _REQUIRED:
            continue
        out += [f"## {heading}", ""]
        if not entries:
            broken = [jr for jr in results if jr.job.default_section == key and jr.error and not jr.missing]
            out += [f"Not in this report: {missing_note}" if not broken else
                    f"Not in this report: `{broken[0].command.strip()}` failed ({broken[0].error}).", ""]
            continue
        for jr, tabs, dt in entries:
            out += [f"### {jr.job.module.rsplit('.', 1)[1]}", "",
                    f"command: `{jr.command.strip()}`  ", f"seeds: {jr.seeds}  ",
                    f"{next((x for x in jr.preamble if x.startswith('machine:')), machine)}  ",
                    f"runtime: {dt:.1f} s (this benchmark: {jr.wall_s:.0f} s wall)", ""]
            extra = [x for x in jr.preamble if x and not x.startswith(("# ", "command:", "seeds:", "machine:"))]
            if extra and jr.tables and tabs[0] is jr.tables[0]:
                out += [x + "  " for x in extra] + [""]
            for tab in tabs:
                out.append(tab.markdown())
                after = [x for x in tab.after if not x.startswith("plot: ")]
                while after and not after[-1]:
                    after.pop()
                while after and not after[0]:
                    after.pop(0)
                if after:
                    out += after + [""]
            if jr.error:
                out += [f"**{jr.job.key} did not finish: {jr.error}**", ""]
    failed = [jr for jr in results if jr.error and not jr.missing]
    missing = [jr for jr in results if jr.missing]
    out += ["## Runs", ""]
    out.append(Table("", ["benchmark", "command", "wall s", "status"],
                     [[jr.job.key, f"`{jr.command.strip()}`", f"{jr.wall_s:.0f}",
                       "missing" if jr.missing else (f"failed: {jr.error}" if jr.error else "ok")] for jr in results]
                     ).markdown(None))
    for jr in missing:
        out.append(f"- {jr.job.key}: {jr.error}; its rows are not in this report.")
    for jr in failed:
        kept = "the tables it printed before are kept above" if jr.tables else "it printed no table"
        out.append(f"- {jr.job.key} failed ({jr.error}); {kept}.")
    out += list(notes)
    return "\n".join(out).rstrip() + "\n"


# --------------------------------------------------------------------------- check

#: Columns that hold timings or free text: never compared by --check.
_UNCHECKED = re.compile(r"second|\bs per\b|per s\b|/s\b|\bms\b|ms per|MiB|\bMB\b|runtime|wall|time|\bnote|baselines",
                        re.IGNORECASE)


def parse_report(text: str) -> dict[tuple[str, ...], str]:
    """``{(section, benchmark, table title, row label#k, column): cell}`` of every table in a report."""
    out: dict[tuple[str, ...], str] = {}
    section = bench = ""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("## "):
            section, bench = line[3:].strip(), ""
            if section == "Summary":
                bench = "summary"
        elif line.startswith("### "):
            bench = line[4:].strip()
        title = line[5:].strip() if line.startswith("#### ") else ("" if line.startswith("|") else None)
        if title is not None:
            j = i + 1 if title else i
            while j < len(lines) and not lines[j].strip():
                j += 1
            body = []
            while j < len(lines) and lines[j].startswith("|"):
                body.append([c.strip() for c in lines[j].strip().strip("|").split("|")])
                j += 1
            if len(body) >= 2:
                header, seen = body[0], {}
                for r in body[2:]:
                    k = seen[r[0]] = seen.get(r[0], 0) + 1
                    for h, c in zip(header[1:], r[1:]):
                        out[(section, bench, title, f"{r[0]}#{k}", h)] = c
            i = max(j, i + 1)
            continue
        i += 1
    return out


#: ``--check``'s relative tolerance per report section (the first word of its ``## `` heading, e.g.
#: ``"Table 4.1:"``); :data:`CHECK_REL_TOLERANCE_DEFAULT` elsewhere.  On top of it every number may
#: differ by one unit in its last printed digit: a float that lands on the other side of a
#: rounding boundary (another BLAS build, another numpy) is not a change.  The iterative
#: solvers of Table 4.1 / 4.2 (IRLS, L-BFGS, alternations) stop on tolerances, so their last
#: digits can move with the linear-algebra library; networks run in float32.
CHECK_REL_TOLERANCE: dict[str, float] = {"Table 4.1:": 2e-3, "Table 4.2:": 2e-3, "Unseen people:": 2e-3}
CHECK_REL_TOLERANCE_DEFAULT = 1e-3
#: Rows whose numbers ``--check`` requires to be present and finite but does not compare: Dai et
#: al. 2012 [17] on these inputs picks its corrective Gram matrix from a null space whose boundary
#: singular values are not separated (0.0099 | 0.0096 on the embedded walk), so round-off decides
#: the result: the same commit, numpy and scipy gave Table 4.1 jump 3.931 and 4.245 cm in two fresh
#: environments, Table 4.2 jump 82.93 and 77.36 mm, the scaling table 80.18 and 46.47 mm.
CHECK_UNSTABLE_ROWS = re.compile(r"Dai 2012|^dai#")


def _last_digit_unit(s: str) -> float:
    """One unit in the last printed digit of the number ``s`` (``"5.469"`` -> 0.001, ``"92"`` -> 1)."""
    body = s.strip().rstrip("%*")
    if "e" in body.lower():
        return 0.0
    return 10.0 ** -len(body.split(".", 1)[1]) if "." in body else 1.0


def check_tolerance(section: str, reference: str, extra: float = 0.0) -> float:
    """The allowed absolute difference of a reported number ``reference`` in ``section``:
    the largest of one unit in its last printed digit, the section's relative tolerance times the
    number, and ``extra`` (``--tolerance``)."""
    rel = next((v for k, v in CHECK_REL_TOLERANCE.items() if section.startswith(k)), CHECK_REL_TOLERANCE_DEFAULT)
    ref = _num(reference)
    return max(_last_digit_unit(reference), rel * abs(ref) if ref is not None else 0.0, extra)


def compare_reports(reference: str, new: str, tolerance: float = 0.0) -> tuple[list[str], list[str]]:
    """``(mismatches, additions)`` between two reports' deterministic numbers (module docstring);
    each number within :func:`check_tolerance` (``tolerance`` = ``--tolerance``) of the reference."""
    ref, cur = parse_report(reference), parse_report(new)
    bad, added = [], []
    for key, v in ref.items():
        if _UNCHECKED.search(key[4]) or _num(v) is None or key[0] == "Runs":
            continue
        where = " / ".join(k for k in key if k)
        if key not in cur:
            bad.append(f"missing: {where} (was {v})")
            continue
        if CHECK_UNSTABLE_ROWS.search(key[3]):
            if _num(cur[key]) is None:
                bad.append(f"changed: {where}: reference {v}, now {cur[key]} (not a finite number)")
            continue
        allowed = check_tolerance(key[0], v, tolerance)
        if _num(cur[key]) is None or abs(_num(cur[key]) - _num(v)) > allowed * (1 + 1e-9):
            bad.append(f"changed: {where}: reference {v}, now {cur[key]} (allowed difference {allowed:.3g})")
    for key, v in cur.items():
        if key not in ref and not _UNCHECKED.search(key[4]) and _num(v) is not None:
            added.append(f"new: {' / '.join(k for k in key if k)} = {v}")
    return bad, added


# --------------------------------------------------------------------------- plots


def plot_summary(path, summary: list[list[str]]) -> Path:
    """Horizontal bars of monocap / thesis for every summary row (log scale; 1 = the thesis)."""
    from ..io.atomic import atomic_write
    from ..plots import _pyplot
    plt = _pyplot()
    rows = [(r[0], _num(r[2]) / _num(r[1])) for r in summary
            if _num(r[1]) and _num(r[2]) and "ground truth" not in r[0]]
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(rows) + 1.2), dpi=120)
    y = list(range(len(rows)))
    better = [(v >= 1) if "PCK" in label else (v <= 1) for label, v in rows]
    # bars from 1 (the thesis) to the ratio, so that a log axis shows better and worse alike
    ax.barh(y, [v - 1.0 for _, v in rows], left=1.0, color=["tab:green" if b else "tab:red" for b in better])
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(y, [r[0] for r in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set(xscale="log", xlabel="monocap / thesis (green: better than the thesis; errors lower, PCK3D higher)",
           title="monocap against the thesis (summary rows of the report)")
    fig.tight_layout()
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png"))
    plt.close(fig)
    return out


# --------------------------------------------------------------------------- driver


def _docs_dir() -> Path:
    repo_docs = Path(__file__).resolve().parents[2] / "docs"
    return repo_docs if repo_docs.is_dir() else Path.cwd() / "docs"


def _data_problem() -> str | None:
    from ..io.paths import DATA_ENV, shared_data_dir
    root = shared_data_dir()
    if root is None:
        return (f"the shared benchmark data folder was not found (${DATA_ENV} unset or not a folder, and no "
                f"../shared/data beside the repository); it must hold {', '.join(d + '/' for d in _DATA_DIRS)}")
    absent = [d for d in _DATA_DIRS if not (root / d).is_dir()]
    if absent:
        return f"the shared data folder {root} lacks {', '.join(d + '/' for d in absent)}"
    return None


def _limit_threads(n: int):
    import os
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[k] = str(n)
    try:
        import torch
        torch.set_num_threads(n)
    except ImportError:
        pass
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=n)


def _shown(path: Path) -> str:
    """``path`` relative to the working directory where it lies below it (commands in the report)."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def job_argv(job: Job, args, plot_dir: Path | None) -> list[str]:
    argv = list(job.quick if args.quick else job.full)
    if job.workers:
        argv += ["--workers", str(args.workers)]
    if job.key == "repnet":
        for opt in ("model", "model_gt", "model_nokcs"):
            if getattr(args, opt):
                argv += [f"--{opt.replace('_', '-')}", str(getattr(args, opt))]
    if args.paths and not args.quick and job.key in ("kcs", "pca"):
        argv += ["--paths", str(args.paths)]
    if args.seeds and not args.quick and job.key == "crossdataset":
        argv += ["--seeds", str(args.seeds)]
    if job.key == "scaling":
        argv += ["--threads", str(args.threads)]
        if plot_dir is not None:
            argv += ["--plot", _shown(plot_dir / f"scaling{'_quick' if args.quick else ''}.png")]
    return argv


def build(args, output: Path, plot_dir: Path | None, argv_text: str, echo=None) -> tuple[int, str]:
    """Run the jobs, write ``output`` atomically; returns (exit status, report text)."""
    from ..io.atomic import atomic_write
    t0 = time.perf_counter()
    only = {x.strip() for x in args.only.split(",")} if args.only else None
    results = []
    with _limit_threads(args.threads):
        for job in JOBS:
            if only and job.key not in only:
                continue
            argv = job_argv(job, args, plot_dir)
            print(f"bench all: {job.key} ({' '.join(argv)})", file=sys.stderr, flush=True)
            results.append(capture(job, argv, echo=echo))
            jr = results[-1]
            print(f"bench all: {job.key} {'missing' if jr.missing else jr.error or 'done'} after {jr.wall_s:.0f} s "
                  f"({time.perf_counter() - t0:.0f} s in all)", file=sys.stderr, flush=True)
    plots, notes = [], []
    by_section = _section_tables(results)
    summary = [r for key in SECTIONS for r in summary_rows(key, [(jr, t) for jr, t, _ in by_section.get(key, [])])]
    if plot_dir is not None:
        try:
            p = plot_summary(plot_dir / f"results{'_quick' if args.quick else ''}.png", summary)
            plots.append(str(p.relative_to(output.parent)) if p.is_relative_to(output.parent) else str(p))
            sp = plot_dir / f"scaling{'_quick' if args.quick else ''}.png"
            if sp.exists() and any(jr.job.key == "scaling" and not jr.error for jr in results):
                plots.append(str(sp.relative_to(output.parent)) if sp.is_relative_to(output.parent) else str(sp))
        except ImportError as e:
            notes.append(f"- plots skipped: {e}")
    text = render_report(results, command=argv_text, quick=args.quick, wall_s=time.perf_counter() - t0,
                         machine=machine_line(), plots=plots, notes=notes)
    atomic_write(output, lambda fh: fh.write(text), text=True)
    failed = [jr.job.key for jr in results if jr.error and not jr.missing]
    print(f"bench all: wrote {output} ({time.perf_counter() - t0:.0f} s)" +
          (f"; failed: {', '.join(failed)}" if failed else ""), file=sys.stderr)
    return (1 if failed else 0), text


def run(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[3:] if argv is None else argv)
    ap = OneLineParser(prog="monocap bench all", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="each benchmark's quick subset -> docs/RESULTS_quick.md")
    ap.add_argument("--check", action="store_true", help="rerun --quick and compare with the committed "
                    "docs/RESULTS_quick.md (or --output); exit 1 on a changed or missing number")
    ap.add_argument("--tolerance", type=non_negative, default=0.0, help="--check: an absolute difference every "
                    "number may have on top of the built-in one (one unit in the last printed digit, or the "
                    "section's relative tolerance, CHECK_REL_TOLERANCE: 2e-3 for Tables 4.1/4.2, else 1e-3)")
    ap.add_argument("--skip-missing-data", action="store_true", help="exit 0 with a note when the shared data "
                    "folder is absent (for CI) instead of failing")
    ap.add_argument("-o", "--output", type=Path, help="report file (default docs/RESULTS.md, with --quick "
                    "docs/RESULTS_quick.md); written atomically")
    ap.add_argument("--plot-dir", type=Path, help="plots (default docs/plots; needs matplotlib)")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--workers", type=count, default=1, help="processes of the benchmarks that take --workers "
                    "(default 1)")
    ap.add_argument("--paths", type=count, help="camera paths per CMU sequence for bench kcs / pca (default: theirs, "
                    "the protocol's 20); fewer make the full run shorter and are printed in each section's command")
    ap.add_argument("--seeds", type=count, help="camera paths per CMU sequence for bench crossdataset (default 20)")
    ap.add_argument("--threads", type=count, default=1, help="BLAS / torch threads (default 1)")
    ap.add_argument("--model", help="bench repnet --model (default: the shipped model)")
    ap.add_argument("--model-gt", help="bench repnet --model-gt: RepNet+2DGT rows and Table 5.6")
    ap.add_argument("--model-nokcs", help="bench repnet --model-nokcs: RepNet-noKCS rows of Tables 5.2 / 5.5")
    ap.add_argument("--only", help="comma list of benchmarks to run: " + ", ".join(j.key for j in JOBS))
    args = ap.parse_args(argv)
    if args.only:
        unknown = {x.strip() for x in args.only.split(",")} - {j.key for j in JOBS}
        if unknown:
            ap.error(f"unknown benchmark(s) {', '.join(sorted(unknown))}; choose from {', '.join(j.key for j in JOBS)}")
    problem = _data_problem()
    if problem:
        if args.skip_missing_data:
            print(f"bench all: skipped, {problem} (--skip-missing-data; set MONOCAP_DATA to run the benchmarks)")
            return 0
        print(f"monocap bench all: error: {problem}; set MONOCAP_DATA to the folder that holds cmu/ and h36m/ "
              f"(or pass --skip-missing-data to exit 0 without running)", file=sys.stderr)
        return 2
    args.quick = args.quick or args.check
    docs = _docs_dir()
    output = args.output or docs / ("RESULTS_quick.md" if args.quick else "RESULTS.md")
    if not output.parent.is_dir():
        print(f"monocap bench all: error: folder {output.parent} does not exist", file=sys.stderr)
        return 2
    argv_text = "monocap bench all " + " ".join(shlex.quote(a) for a in argv)
    if not args.check:
        plot_dir = None if args.no_plots else (args.plot_dir or docs / "plots")
        if plot_dir is not None:
            plot_dir.mkdir(parents=True, exist_ok=True)
        rc, _ = build(args, output, plot_dir, argv_text.strip())
        return rc
    if not output.is_file():
        print(f"monocap bench all: error: --check needs the committed report {output} (make it with --quick)",
              file=sys.stderr)
        return 2
    reference = output.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        rc, text = build(args, Path(tmp) / output.name, None, argv_text.strip())
    bad, added = compare_reports(reference, text, args.tolerance)
    for line in added:
        print(f"bench all --check: {line}")
    for line in bad:
        print(f"bench all --check: {line}")
    print(f"bench all --check: {len(bad)} mismatch(es), {len(added)} new number(s) against {output} "
          f"(each number within one unit of its last digit or a relative {CHECK_REL_TOLERANCE_DEFAULT:g} "
          f"({', '.join(f'{k[:-1]} {v:g}' for k, v in CHECK_REL_TOLERANCE.items())})"
          + (f", or {args.tolerance:g}" if args.tolerance else "")
          + "; timing columns not compared; Dai 2012 rows only checked for presence: ill-conditioned, see "
            "CHECK_UNSTABLE_ROWS)")
    return 1 if bad or rc else 0
