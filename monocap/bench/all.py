"""``monocap bench all``: every reproduced thesis table in one report, docs/RESULTS.md.

Runs the benchmarks of :mod:`monocap.bench.registry` marked ``in_all`` (kcs: Table 4.2; pca:
Tables 4.2 row 4.1 and 4.1; unseen; repnet: Tables 5.1, 5.2, 5.3, 5.5, 5.6 (5.6 and the noKCS rows
need trained models: ``--model-gt``, ``--model-nokcs``); crossdataset: cf. Table 5.4; scaling:
runtime and memory, no thesis table) one after the other in this process and captures what they
print: their tables are the report's tables, nothing is computed twice
(:mod:`monocap.bench.report` places them and writes the markdown).

For each section the report gives the thesis numbers and ours side by side (the modules print
both), the baselines measured in the same run, the command and seeds, the machine line and the wall
time spent on that table (from the previous table's print to its own; tables of one invocation
share its data loading, which the first one carries).

The report goes to ``-o`` (default docs/RESULTS.md, with ``--quick`` docs/RESULTS_quick.md, in
the current folder: run it from the repository root), with the JSON file of its numbers beside it
(RESULTS_quick.json) and the plots in ``--plot-dir`` (default docs/plots).  ``--check`` runs the
quick report again into a temporary folder and compares its numbers with the JSON beside ``-o``
(:mod:`monocap.bench.check`: one unit of the last printed digit or a relative tolerance per
section, timing columns and free text not compared).  A number that changed or a row that
disappeared fails the check (exit 1); new rows are listed but pass.  Every benchmark runs with one
BLAS / torch thread (``--threads``) and ``--workers 1`` so that the numbers do not depend on the
machine's core count.
"""
from __future__ import annotations

import contextlib
import io
import shlex
import sys
import tempfile
import time
from pathlib import Path

from ..cliargs import OneLineParser, count, non_negative
from . import check as _check
from .common import machine_line
from .registry import NAMES, Benchmark, in_all
from .report import JobResult, number, parse_output, render_report, report_cells, summary_table

__all__ = ["JOBS", "capture", "build", "run"]

#: The benchmarks this report runs, in order (:func:`monocap.bench.registry.in_all`).
JOBS: tuple[Benchmark, ...] = in_all()
_DATA_DIRS = ("cmu", "h36m")
#: Where the reports go by default, relative to the current folder (the repository root).
DOCS = Path("docs")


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


def capture(job: Benchmark, argv: list[str], echo=None) -> JobResult:
    """Run ``job``'s module with ``argv`` and parse what it prints (errors are kept, not raised)."""
    t0 = time.perf_counter()
    try:
        mod = job.load()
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
    preamble, tables, times = parse_output(sink.lines())
    return JobResult(job, argv, time.perf_counter() - t0, preamble, tables, times, error)

# --------------------------------------------------------------------------- plots


def plot_summary(path, summary: list[list[str]]) -> Path:
    """Horizontal bars of monocap / thesis for every summary row (log scale; 1 = the thesis)."""
    from ..io.atomic import atomic_write
    from ..plots import _pyplot
    plt = _pyplot()
    rows = []
    for r in summary:
        thesis, ours = number(r[1]), number(r[2])
        if thesis and ours and "ground truth" not in r[0]:
            rows.append((r[0], ours / thesis))
    fig, ax = plt.subplots(figsize=(10, 0.28 * len(rows) + 1.2), dpi=120)
    y = list(range(len(rows)))
    better = [(v >= 1) if "PCK" in label else (v <= 1) for label, v in rows]
    # bars from 1 (the thesis) to the ratio, so that a log axis shows better and worse alike
    ax.barh(y, [v - 1.0 for _, v in rows], left=1.0, color=["tab:green" if b else "tab:red" for b in better])
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(y, [r[0] for r in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set(xscale="log", xlabel="monocap / thesis (green: better than the thesis; errors lower, PCK3D higher)",
           title="monocap against the thesis (summary rows of the report)")
    ax.title.set_fontsize(9)
    ax.xaxis.label.set_fontsize(7)
    fig.tight_layout()
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png"))
    plt.close(fig)
    return out


# --------------------------------------------------------------------------- driver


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


def job_argv(job: Benchmark, args, plot_dir: Path | None) -> list[str]:
    argv = list(job.quick if args.quick else job.full)
    if job.workers:
        argv += ["--workers", str(args.workers)]
    if job.name == "repnet":
        for opt in ("model", "model_gt", "model_nokcs"):
            if getattr(args, opt):
                argv += [f"--{opt.replace('_', '-')}", str(getattr(args, opt))]
    if args.paths and not args.quick and job.name in ("kcs", "pca"):
        argv += ["--paths", str(args.paths)]
    if args.seeds and not args.quick and job.name == "crossdataset":
        argv += ["--seeds", str(args.seeds)]
    if job.name == "scaling":
        argv += ["--threads", str(args.threads)]
        if plot_dir is not None:
            argv += ["--plot", _shown(plot_dir / f"scaling{'_quick' if args.quick else ''}.png")]
    return argv



def build(args, output: Path, plot_dir: Path | None, argv_text: str, echo=None) -> tuple[int, dict]:
    """Run the jobs, write ``output`` and the JSON of its numbers beside it (atomically); returns
    (exit status, the report's cells, :func:`monocap.bench.report.report_cells`)."""
    from ..io.atomic import atomic_write
    t0 = time.perf_counter()
    only = {x.strip() for x in args.only.split(",")} if args.only else None
    results = []
    with _limit_threads(args.threads):
        for job in JOBS:
            if only and job.name not in only:
                continue
            argv = job_argv(job, args, plot_dir)
            print(f"bench all: {job.name} ({' '.join(argv)})", file=sys.stderr, flush=True)
            results.append(capture(job, argv, echo=echo))
            jr = results[-1]
            print(f"bench all: {job.name} {'missing' if jr.missing else jr.error or 'done'} after {jr.wall_s:.0f} s "
                  f"({time.perf_counter() - t0:.0f} s in all)", file=sys.stderr, flush=True)
    plots, notes = [], []
    if plot_dir is not None:
        summary = summary_table(results).rows
        try:
            p = plot_summary(plot_dir / f"results{'_quick' if args.quick else ''}.png", summary)
            plots.append(str(p.relative_to(output.parent)) if p.is_relative_to(output.parent) else str(p))
            sp = plot_dir / f"scaling{'_quick' if args.quick else ''}.png"
            if sp.exists() and any(jr.job.name == "scaling" and not jr.error for jr in results):
                plots.append(str(sp.relative_to(output.parent)) if sp.is_relative_to(output.parent) else str(sp))
        except ImportError as e:
            notes.append(f"- plots skipped: {e}")
    text = render_report(results, command=argv_text, quick=args.quick, wall_s=time.perf_counter() - t0,
                         machine=machine_line(), plots=plots, notes=notes)
    cells = report_cells(results)
    atomic_write(output, lambda fh: fh.write(text), text=True)
    _check.write_reference(_check.reference_path(output), cells, output.name)
    failed = [jr.job.name for jr in results if jr.error and not jr.missing]
    print(f"bench all: wrote {output} and {_check.reference_path(output).name} ({time.perf_counter() - t0:.0f} s)" +
          (f"; failed: {', '.join(failed)}" if failed else ""), file=sys.stderr)
    return (1 if failed else 0), cells


def build_parser() -> OneLineParser:
    """The options of ``monocap bench all``."""
    ap = OneLineParser(prog="monocap bench all", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="each benchmark's quick subset -> docs/RESULTS_quick.md "
                    "and RESULTS_quick.json (its numbers, --check's reference)")
    ap.add_argument("--check", action="store_true", help="rerun --quick and compare its numbers with the committed "
                    "docs/RESULTS_quick.json (the JSON beside --output); exit 1 on a changed or missing number")
    ap.add_argument("--tolerance", type=non_negative, default=0.0, help="--check: an absolute difference every "
                    "number may have on top of the built-in one (one unit in the last printed digit, or the "
                    "section's relative tolerance, CHECK_REL_TOLERANCE: 2e-3 for Tables 4.1/4.2, 5e-3 for the unseen-people and scaling sections, else 1e-3)")
    ap.add_argument("--skip-missing-data", action="store_true", help="exit 0 with a note when the shared data "
                    "folder is absent (for CI) instead of failing")
    ap.add_argument("-o", "--output", type=Path, help="report file (default docs/RESULTS.md, with --quick "
                    "docs/RESULTS_quick.md, relative to the current folder); written atomically, with the JSON "
                    "of its numbers beside it (.json)")
    ap.add_argument("--plot-dir", type=Path, help="plots (default docs/plots in the current folder; needs matplotlib)")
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
    ap.add_argument("--only", help="comma list of benchmarks to run (with --check: compare only their numbers): "
                    + ", ".join(j.name for j in JOBS))
    ap.add_argument("--reference-from", type=Path, metavar="REPORT.md", help="write the JSON of an existing "
                    "report's numbers beside it (REPORT.json) and exit; runs no benchmark")
    ap.add_argument("--plot-from", type=Path, metavar="REPORT.md", help="draw the summary plot of an existing "
                    "report (its Summary table) into --plot-dir and exit; runs no benchmark")
    return ap


def summary_from_markdown(text: str) -> list[list[str]]:
    """``[label, thesis, monocap]`` of every row of a report's Summary table (what :func:`plot_summary` draws)."""
    rows: dict[str, dict[str, str]] = {}
    for (section, _, _, label, column), cell in _check.cells_from_markdown(text).items():
        if section == "Summary":
            rows.setdefault(label, {})[column] = cell
    return [[label.rsplit("#", 1)[0], r.get("thesis", ""), r.get("monocap", "")] for label, r in rows.items()]


def _fail(message: str) -> int:
    print(f"monocap bench all: error: {message}", file=sys.stderr)
    return 2


def run(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[3:] if argv is None else argv)
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.reference_from:
        md = args.reference_from
        if not md.is_file():
            return _fail(f"{md}: no such report (--reference-from)")
        out = _check.write_reference(_check.reference_path(md), _check.cells_from_markdown(
            md.read_text(encoding="utf-8")), md.name)
        print(f"bench all: wrote {out} ({len(_check.checked_cells(_check.read_reference(out)))} cells of {md})")
        return 0
    if args.plot_from:
        md = args.plot_from
        if not md.is_file():
            return _fail(f"{md}: no such report (--plot-from)")
        rows = summary_from_markdown(md.read_text(encoding="utf-8"))
        if not rows:
            return _fail(f"{md}: no Summary table to plot (--plot-from takes a report of monocap bench all)")
        plot_dir = args.plot_dir or DOCS / "plots"
        plot_dir.mkdir(parents=True, exist_ok=True)
        quick = "_quick" if md.stem.endswith("_quick") else ""
        out = plot_summary(plot_dir / f"results{quick}.png", rows)
        print(f"bench all: wrote {out} ({len(rows)} summary rows of {md})")
        return 0
    only = {x.strip() for x in args.only.split(",")} if args.only else None
    if only and only - {j.name for j in JOBS}:
        ap.error(f"unknown benchmark(s) {', '.join(sorted(only - {j.name for j in JOBS}))}; choose from "
                 f"{', '.join(j.name for j in JOBS)}" + (" (the others run alone: monocap bench NAME)"
                                                        if only & set(NAMES) else ""))
    problem = _data_problem()
    if problem:
        if args.skip_missing_data:
            print(f"bench all: skipped, {problem} (--skip-missing-data; set MONOCAP_DATA to run the benchmarks)")
            return 0
        return _fail(f"{problem}; set MONOCAP_DATA to the folder that holds cmu/ and h36m/ "
                     f"(or pass --skip-missing-data to exit 0 without running)")
    args.quick = args.quick or args.check
    output = args.output or DOCS / ("RESULTS_quick.md" if args.quick else "RESULTS.md")
    if not output.parent.is_dir():
        return _fail(f"folder {output.parent} does not exist (the default docs/ is relative to the current "
                     f"folder: run from the repository root, or pass -o)")
    argv_text = ("monocap bench all " + " ".join(shlex.quote(a) for a in argv)).strip()
    if not args.check:
        plot_dir = None if args.no_plots else (args.plot_dir or DOCS / "plots")
        if plot_dir is not None:
            plot_dir.mkdir(parents=True, exist_ok=True)
        rc, _ = build(args, output, plot_dir, argv_text)
        return rc
    ref_path = _check.reference_path(output)
    if not ref_path.is_file():
        return _fail(f"--check needs the committed reference {ref_path} (make it with --quick, or from a report "
                     f"with --reference-from {output})")
    reference = _check.read_reference(ref_path)
    if only:
        reference = {k: v for k, v in reference.items() if k[1] in only}
    with tempfile.TemporaryDirectory() as tmp:
        rc, cells = build(args, Path(tmp) / output.name, None, argv_text)
    bad, added, compared = _check.compare_cells(reference, cells, args.tolerance)
    for line in added + bad:
        print(f"bench all --check: {line}")
    print(f"bench all --check: {len(bad)} mismatch(es), {len(added)} new number(s), {compared} number(s) compared "
          f"against {ref_path} (each number within one unit of its last digit or a relative "
          f"{_check.CHECK_REL_TOLERANCE_DEFAULT:g} "
          f"({', '.join(f'{k[:-1]} {v:g}' for k, v in _check.CHECK_REL_TOLERANCE.items())})"
          + (f", or {args.tolerance:g}" if args.tolerance else "")
          + "; timing columns not compared; Dai 2012 rows only checked for presence: ill-conditioned, see "
            "CHECK_UNSTABLE_ROWS)")
    return 1 if bad or rc else 0
