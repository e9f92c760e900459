"""`monocap bench all` (report writer, --check comparison, missing data) and `bench scaling`."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from monocap.bench import all as bench_all
from monocap.bench import scaling
from monocap.bench.all import JOBS
from monocap.bench.check import cells_from_markdown, compare_cells
from monocap.bench.report import JobResult, parse_output, render_report
from monocap.io.paths import shared_data_dir

KCS_OUT = """# monocap bench kcs

command: `monocap bench kcs --quick --workers 1`
seeds: camera paths 0..1 (CMU)
machine: x86_64 , 2 cores

### PA-MPJPE (mm), clean

| method                 | walk35 | jump  |
|------------------------|--------|-------|
| KCS (monocap)          | 24.51  | 33.24 |
| baseline: mean pose    | 64.97  | 59.63 |
| thesis KCS (Table 4.2) | 18.94  | 36.50 |

### runtime

| method        | s per sequence | frames per s |
|---------------|----------------|--------------|
| KCS (monocap) | 1.56           | 112.18       |

mean frames per sequence: 175
"""

REPNET_OUT = """machine: x86_64 , 2 cores
### Table 5.2: Protocol II (PA-MPJPE, mm)

| Protocol-II (PA-MPJPE mm) | Walk  | Avg.  |
|---------------------------|-------|-------|
| thesis RepNet             | 63.20 | 65.10 |
| monocap RepNet (SH)       | 82.49 | 92.18 |
| monocap SH model, GT 2D   | 73.95 | 79.77 |

* a note after Table 5.2

### Table 5.3: mean / median PA-MPJPE (mm) and PCK3D@150 (%)

|             | thesis mean | mean  | thesis PCK3D | PCK3D |
|-------------|-------------|-------|--------------|-------|
| RepNet (SH) | 65.10       | 92.18 | 93.00        | 84.45 |
"""


def compare_reports(reference: str, new: str, tolerance: float = 0.0):
    """(mismatches, additions) of two reports' markdown, as --check compares their numbers."""
    return compare_cells(cells_from_markdown(reference), cells_from_markdown(new), tolerance)[:2]


def _lines(text: str, dt: float = 1.0):
    return [(line, k * dt) for k, line in enumerate(text.splitlines())]


def _job(key):
    return next(j for j in JOBS if j.name == key)


def _stub_results():
    out = []
    for key, text, argv in (("kcs", KCS_OUT, ["--quick", "--workers", "1"]), ("repnet", REPNET_OUT, ["--quick"])):
        pre, tabs, times = parse_output(_lines(text))
        out.append(JobResult(_job(key), argv, 30.0, pre, tabs, times))
    out.append(JobResult(_job("crossdataset"), ["--quick"], 0.0, missing=True, error="module not found"))
    return out


def _report(results=None):
    return render_report(results or _stub_results(), command="monocap bench all --quick", quick=True, wall_s=60.0,
                         machine="machine: test")


def test_parse_output_splits_preamble_tables_and_notes():
    pre, tabs, times = parse_output(_lines(REPNET_OUT))
    assert pre == ["machine: x86_64 , 2 cores"]
    assert [t.title[:9] for t in tabs] == ["Table 5.2", "Table 5.3"]
    assert tabs[0].header == ["Protocol-II (PA-MPJPE mm)", "Walk", "Avg."]
    assert tabs[0].rows[1] == ["monocap RepNet (SH)", "82.49", "92.18"]
    assert "* a note after Table 5.2" in tabs[0].notes
    assert times[0] > 0 and times[1] > times[0]


def test_report_has_every_section_command_seed_machine_and_runtime():
    text = _report()
    for heading in ("## Summary", "## Table 4.1", "## Table 4.2", "## Table 5.1", "## Table 5.2", "## Table 5.3",
                    "## Cross-dataset", "## Table 5.5", "## Table 5.6", "## Scaling", "## Runs"):
        assert heading in text, heading
    assert "## Table 5.4" not in text           # only when a module prints a Table 5.4
    assert "command: `monocap bench kcs --quick --workers 1`" in text
    assert "seeds: camera paths 0..1 (CMU)" in text
    assert "seeds: Table 5.6 noise seed 0" in text          # repnet prints no seeds line: the job's text
    assert text.count("runtime: ") >= 3
    assert "crossdataset.py` is not there" in text and "module not found" in text
    assert "* a note after Table 5.2" in text
    # summary: thesis vs ours, baselines of the same run
    row = next(line for line in text.splitlines() if line.startswith("| 4.2 walk35 [clean]: KCS (monocap)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:3] == ["18.94", "24.51"] and "baseline: mean pose 64.97" in cells[3]
    assert any(line.startswith("| 5.2 Avg.: monocap RepNet (SH)") and "79.77" in line for line in text.splitlines())
    assert any(line.startswith("| 5.3 PCK3D: RepNet (SH)") for line in text.splitlines())


def test_check_tolerance_is_one_last_digit_or_relative_per_section():
    from monocap.bench.check import check_tolerance
    assert check_tolerance("Table 4.1: 3D error", "5.469") == pytest.approx(2e-3 * 5.469)     # 2e-3 relative
    assert check_tolerance("Table 5.2: PA-MPJPE", "92.2") == pytest.approx(0.1)               # last digit
    assert check_tolerance("Table 5.2: PA-MPJPE", "92.18") == pytest.approx(0.09218)          # 1e-3 relative
    assert check_tolerance("Summary", "12", extra=3) == 3


def test_check_detects_a_changed_number_and_ignores_timings():
    ref = _report()
    assert compare_reports(ref, ref) == ([], [])
    timing = ref.replace("| 1.56           | 112.18       |", "| 9.99           | 1.00         |")
    assert timing != ref and compare_reports(ref, timing)[0] == []
    # one unit in the last printed digit (a rounding wobble) passes; 0.2 % of 24.51 = 0.049 passes in Table 4.2
    wobble = ref.replace("| 24.51  |", "| 24.52  |")
    assert compare_reports(ref, wobble)[0] == []
    changed = ref.replace("| 24.51  |", "| 24.61  |")
    bad, _ = compare_reports(ref, changed)
    assert bad and all("reference 24.51, now 24.61" in b for b in bad)
    assert compare_reports(ref, changed, tolerance=0.11)[0] == []
    gone = ref.replace("| baseline: mean pose    | 64.97  | 59.63 |\n", "")
    bad, _ = compare_reports(ref, gone)
    assert any(b.startswith("missing:") and "baseline: mean pose" in b for b in bad)
    _, added = compare_reports(gone, ref)
    assert added                                  # a new row passes, but is listed


def test_parse_report_keys_rows_by_section_and_benchmark():
    keys = cells_from_markdown(_report())
    sec = "Table 4.2: PA-MPJPE (mm), CMU walk35 / jump and Human3.6M (Sec. 4.1 row 4.1, Sec. 4.2 row KCS)"
    assert keys[(sec, "kcs", "PA-MPJPE (mm), clean", "KCS (monocap)#1", "jump")] == "33.24"


def test_run_without_data(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("MONOCAP_DATA", str(tmp_path / "absent"))
    monkeypatch.chdir(tmp_path)
    assert bench_all.run(["--quick", "--skip-missing-data"]) == 0
    assert "skipped" in capsys.readouterr().out
    assert bench_all.run(["--quick"]) == 2
    assert "shared benchmark data folder was not found" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_tiled_walk_is_continuous():
    P, sk = scaling.tiled_walk(250)
    assert P.shape == (250, sk.num_joints, 3)
    W, _ = scaling.tiled_walk(90)                 # the walk once
    step = lambda X: np.linalg.norm(np.diff(X, axis=0), axis=-1).max()
    assert step(P) <= step(W) + 1e-12             # no jump at the seams (the walk is played back and forth)


def test_scaling_tiny_sizes_finite_positive():
    rows = scaling.scaling_table(["mean-pose"], (20, 40), progress=False)
    assert len(rows) == 2
    for r in rows:
        assert "error" not in r, r
        assert r["seconds"] > 0 and math.isfinite(r["seconds"])
        assert r["delta_mib"] >= 0 and r["peak_mib"] > 0 and math.isfinite(r["pa_mpjpe"])
    text = scaling.print_scaling(rows, [], 0, 1)
    assert "| mean-pose | 40     |" in text


def test_scaling_caps_a_slow_size():
    assert scaling._estimate([(100, 1.0), (1000, 100.0)], 10000) == pytest.approx(10000.0)
    assert scaling._estimate([(100, 1.0), (1000, 1.0)], 10000) == pytest.approx(10.0)     # at least linear


def test_bench_all_quick_kcs_matches_thesis_columns(tmp_path, monkeypatch):
    root = shared_data_dir()
    if root is None or not (root / "cmu" / "bvh").exists() or not (root / "h36m").exists():
        pytest.skip("shared data not available (set MONOCAP_DATA)")
    # the real kcs module through run(), cut to one method on CMU only to keep the test short
    kcs = dataclasses.replace(_job("kcs"), quick=("--quick", "--no-h36m", "--methods", "KCS (monocap)"))
    monkeypatch.setattr(bench_all, "JOBS", (kcs,))
    out = tmp_path / "R.md"
    assert bench_all.run(["--quick", "-o", str(out), "--no-plots"]) == 0
    text = out.read_text()
    assert "| 4.2 walk35 [clean]: KCS (monocap)" in text and "18.94" in text
    assert "command: `monocap bench kcs --quick --no-h36m --methods 'KCS (monocap)' --workers 1`" in text
    assert compare_reports(text, text) == ([], [])
    ref = bench_all._check.read_reference(tmp_path / "R.json")         # the JSON beside the report
    assert ref == bench_all._check.checked_cells(cells_from_markdown(text))


def test_check_only_requires_the_ill_conditioned_rows_to_be_present():
    from monocap.bench.check import CHECK_UNSTABLE_ROWS
    assert CHECK_UNSTABLE_ROWS.search("[17] Dai 2012, K=3 (monocap)#1") and CHECK_UNSTABLE_ROWS.search("dai#2")
    assert not CHECK_UNSTABLE_ROWS.search("KCS (monocap)#1")
    ref = "## Table 4.2: x\n\n#### t\n\n| m | walk |\n|---|---|\n| [17] Dai 2012, K=3 (monocap) | 82.93 |\n| KCS | 24.51 |\n"
    assert compare_reports(ref, ref.replace("82.93", "77.36"))[0] == []
    assert compare_reports(ref, ref.replace("82.93", "-"))[0]                 # not a number: fails
    assert compare_reports(ref, ref.replace("24.51", "25.51"))[0]             # the others are compared
