"""Smoke test of `monocap bench pca --table41` (thesis Table 4.1; needs ../shared/data, skips without it)."""
from __future__ import annotations

import pytest

from monocap.io.paths import shared_data_dir


def test_bench_pca_table41_quick(capsys):
    root = shared_data_dir()
    if root is None or not (root / "cmu" / "bvh").exists() or not (root / "cmu" / "positions").exists():
        pytest.skip("shared CMU data not available (set MONOCAP_DATA)")
    from monocap.cli import main
    assert main(["bench", "pca", "--quick", "--paths", "1", "--table41", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "Table 4.1: e (Eq. 4.26, cm)" in out
    rows = {line.split("|")[1].strip(): line for line in out.splitlines() if line.startswith("| ")}
    # thesis numbers beside ours
    assert "0.784" in rows["periodic"] and "1.090" in rows["best"] and "2.805" in rows["np all"]
    cells = [c.strip() for c in rows["best"].strip("| \n").split("|")]
    walk, run, jump = float(cells[1]), float(cells[3]), float(cells[5])
    # 'best' = the lowest column mean over the beta > 0 grid, so never worse than beta=3 (monocap's default)
    b3 = [c.strip() for c in rows["np beta=3"].strip("| \n").split("|")]
    assert walk <= float(b3[1]) + 0.005 and run <= float(b3[2]) + 0.005 and jump <= float(b3[3]) + 0.005
    assert 0 < walk < 3.0 and 0 < run < 5.0 and 0 < jump < 8.0
    # the diagnostic: the ground truth projected onto a larger basis is closer to it (nested PCA subspaces)
    assert "Table 4.1 diagnostic: the ground truth projected onto the class basis" in out
    proj = {}
    first = out.split("Table 4.1 diagnostic: the ground truth projected")[1].split("### ")[0]
    for line in first.splitlines():
        c = [x.strip() for x in line.strip("| \n").split("|")]
        if len(c) == 6 and c[0] in ("walk", "run", "jump") and c[1].isdigit():
            proj[(c[0], int(c[1]))] = float(c[3])
    assert proj[("jump", 6)] > proj[("jump", 10)] > proj[("jump", 15)] > 0
    assert proj[("run", 6)] > proj[("run", 15)] > 0 and ("walk", 6) in proj
    assert "Table 4.1 diagnostic: non-periodic e (cm) against k and beta" in out
