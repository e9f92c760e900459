"""The benchmark registry: every benchmark runs as `monocap bench NAME`, `-h` lists its own options,
the CLI and `bench all` read the same list, and the JSON reference of `bench all --check`."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from monocap import cli
from monocap.bench import all as bench_all
from monocap.bench import registry
from monocap.bench.check import (cells_from_markdown, checked_cells, compare_cells, read_reference,
                                 reference_path, write_reference)
from monocap.bench.report import JobResult, parse_output, render_report, report_cells, summary_table
from monocap.bench.table import Table

DOCS = Path(__file__).resolve().parents[2] / "docs"


@pytest.mark.parametrize("name", registry.NAMES)
def test_every_benchmark_has_a_working_help(name, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", name, "-h"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: monocap bench {name} ")
    options = [s for a in registry.get(name).build_parser()._actions if a.help != argparse.SUPPRESS
               for s in a.option_strings if s.startswith("--")]
    assert options and all(o in out for o in options), name


def test_cli_and_bench_all_read_the_registry(capsys):
    assert cli.BENCHMARKS == registry.NAMES
    assert len(set(registry.NAMES)) == len(registry.NAMES)
    assert bench_all.JOBS == registry.in_all() and all(j.name in registry.NAMES for j in bench_all.JOBS)
    # every module of monocap/bench with a run() is registered (classify was in neither list)
    here = Path(registry.__file__).parent
    modules = {f.stem for f in here.glob("*.py") if "\ndef run(" in f.read_text()}
    assert modules == set(registry.NAMES)
    with pytest.raises(SystemExit):
        cli.main(["bench", "-h"])
    out = capsys.readouterr().out
    assert all(b.name in out for b in registry.BENCHMARKS) and "Table 4.2" in out


def test_bench_all_rejects_a_benchmark_it_does_not_run(capsys):
    with pytest.raises(SystemExit) as e:
        bench_all.run(["--only", "video"])
    assert e.value.code == 2 and "monocap bench NAME" in capsys.readouterr().err


def test_table_markdown_is_what_print_table_printed(capsys):
    from monocap.bench.common import print_table
    text = print_table("t", ["a", "bb"], [["x", 1.234], ["yy", float("nan")]])
    assert text == Table("t", ["a", "bb"], [["x", "1.23"], ["yy", "-"]]).markdown()
    assert capsys.readouterr().out == text + "\n"
    assert text.splitlines()[2:] == ["| a  | bb   |", "|----|------|", "| x  | 1.23 |", "| yy | -    |"]


OUT = """# monocap bench kcs

command: `monocap bench kcs --quick`
machine: test

### PA-MPJPE (mm), clean

| method                 | walk35 | jump  |
|------------------------|--------|-------|
| KCS (monocap)          | 24.51  | 33.24 |
| KCS (monocap)          | 25.00  | 1.5   |
| thesis KCS (Table 4.2) | 18.94  | 36.50 |

### runtime

| method        | s per sequence |
|---------------|----------------|
| KCS (monocap) | 1.56           |
"""


def _results():
    pre, tabs, times = parse_output([(line, float(k)) for k, line in enumerate(OUT.splitlines())])
    return [JobResult(registry.get("kcs"), ["--quick"], 3.0, pre, tabs, times)]


def test_report_cells_are_the_cells_of_the_rendered_markdown():
    results = _results()
    text = render_report(results, command="monocap bench all --quick", quick=True, wall_s=3.0, machine="m")
    md = {k: v for k, v in cells_from_markdown(text).items() if k[0] != "Runs"}
    assert report_cells(results) == md
    assert any(k[3] == "KCS (monocap)#2" for k in md)            # repeated row labels are told apart


def test_json_reference_detects_a_changed_number(tmp_path):
    cells = report_cells(_results())
    ref = write_reference(tmp_path / "R.json", cells, "R.md")
    assert ref == reference_path(tmp_path / "R.md")
    data = json.loads(ref.read_text())
    assert all(len(c) == 6 for c in data["cells"])
    assert not any("s per sequence" in c[4] for c in data["cells"])     # timings are not in the reference
    back = read_reference(ref)
    assert back == checked_cells(cells)
    bad, added, compared = compare_cells(back, cells)
    assert (bad, added) == ([], []) and compared >= 6
    key = next(k for k in cells if k[3] == "KCS (monocap)#1" and k[4] == "jump" and k[1] == "kcs")
    changed = {**cells, key: "33.40"}
    bad, _, _ = compare_cells(back, changed)
    assert len(bad) == 1 and "reference 33.24, now 33.40" in bad[0]
    assert compare_cells(back, {**cells, key: "33.25"})[0] == []        # one unit of the last digit
    timing = next(k for k in cells if k[4] == "s per sequence")
    assert compare_cells(back, {**cells, timing: "99.0"})[0] == []
    gone = {k: v for k, v in cells.items() if k != key}
    assert any(b.startswith("missing:") for b in compare_cells(back, gone)[0])
    with pytest.raises(ValueError, match="not a monocap bench all reference"):
        (tmp_path / "bad.json").write_text("{}")
        read_reference(tmp_path / "bad.json")


def test_committed_json_reference_matches_the_committed_quick_report():
    md, ref = DOCS / "RESULTS_quick.md", DOCS / "RESULTS_quick.json"
    assert read_reference(ref) == checked_cells(cells_from_markdown(md.read_text(encoding="utf-8")))


def test_reference_from_writes_the_json_beside_a_report(tmp_path, monkeypatch):
    text = render_report(_results(), command="c", quick=True, wall_s=1.0, machine="m")
    (tmp_path / "R.md").write_text(text)
    monkeypatch.setenv("MONOCAP_DATA", str(tmp_path / "absent"))     # needs no data
    assert bench_all.run(["--reference-from", str(tmp_path / "R.md")]) == 0
    assert read_reference(tmp_path / "R.json") == checked_cells(report_cells(_results()))


def test_plot_from_draws_a_reports_summary(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    results = _results()
    text = render_report(results, command="c", quick=False, wall_s=1.0, machine="m")
    (tmp_path / "R.md").write_text(text)
    rows = bench_all.summary_from_markdown(text)
    assert rows == [[r[0], r[1], r[2]] for r in summary_table(results).rows] and rows
    monkeypatch.setenv("MONOCAP_DATA", str(tmp_path / "absent"))     # needs no data
    assert bench_all.run(["--plot-from", str(tmp_path / "R.md"), "--plot-dir", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "results.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "E.md").write_text("# no summary\n")
    assert bench_all.run(["--plot-from", str(tmp_path / "E.md"), "--plot-dir", str(tmp_path / "p")]) == 2
