"""Smoke test of `monocap bench pca --quick` (needs ../shared/data; skips cleanly without it)."""
from __future__ import annotations

import pytest

from monocap.io.paths import shared_data_dir


def test_bench_pca_quick(capsys):
    root = shared_data_dir()
    if root is None or not (root / "cmu" / "bvh").exists() or not (root / "cmu" / "positions").exists():
        pytest.skip("shared CMU data not available (set MONOCAP_DATA)")
    from monocap.cli import main
    assert main(["bench", "pca", "--quick", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "thesis 4.1 (Table 4.2)" in out and "11.22" in out and "45.49" in out
    assert "command: `monocap bench pca --quick --workers 1`" in out
    # quick run (3 walks x 2 paths, leave-one-trial-out bases): measured walk35 9.3 mm, jump 43.3 mm
    row = next(line for line in out.splitlines() if line.startswith("| 4.1 non-periodic, beta=3"))
    walk, jump = (float(v) for v in row.strip("| ").split("|")[1:3])
    assert walk < 13.0 and jump < 55.0
