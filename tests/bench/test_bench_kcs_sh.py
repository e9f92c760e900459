"""monocap bench kcs --h36m-sh: KCS on real Stacked-Hourglass detections (needs ../shared/data/h36m)."""
import numpy as np
import pytest

from monocap.io.paths import shared_data_dir

DATA = shared_data_dir()
pytestmark = pytest.mark.skipif(DATA is None or not (DATA / "h36m" / "data_2d_h36m_sh_pt_mpii.npz").exists(),
                                reason="needs ../shared/data/h36m")


def test_kcs_on_detections_prints_every_row_beside_the_baseline(capsys):
    from monocap.bench.kcs import SH_ROWS, run
    assert run(["--h36m-sh", "--quick", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    table = out.split("Stacked-Hourglass detections", 1)[1].split("###", 1)[0]
    rows = {ln.split("|")[1].strip(): [float(c) for c in ln.split("|")[2:-1]]
            for ln in table.splitlines() if ln.startswith("| ") and not ln.startswith("| method")}
    for label, _, _ in SH_ROWS:
        assert label in rows and all(np.isfinite(rows[label])) and 30 < rows[label][0] < 200, (label, rows)
    ratio = rows["KCS + person fit / mean-pose depth"][0]
    assert ratio == pytest.approx(rows["KCS + person fit (lift default)"][0]
                                  / rows["baseline: mean-pose depth, fitted x/y"][0], abs=0.01)
