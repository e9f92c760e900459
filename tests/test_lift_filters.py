"""`monocap lift --filter ...`: the options, where the filter acts, what report.json says."""
import json

import numpy as np
import pytest

from monocap.cli import main
from monocap.io.npz import load_monocap_npz

pytest.importorskip("torch")


def _walk(tmp_path):
    from test_pipeline import _openpose_walk
    return _openpose_walk(tmp_path / "op")


def _jitter(P):
    """Mean norm of the second differences (m / frame^2) of the lifted frames."""
    return float(np.nanmean(np.linalg.norm(P[2:] - 2 * P[1:-1] + P[:-2], axis=-1)))


@pytest.mark.parametrize("argv, message", [
    (["--filter", "savgol", "--filter-beta", "1"], "--filter-beta applies to --filter one-euro, not savgol"),
    (["--filter", "gaussian", "--filter-cutoff", "2"], "--filter-cutoff applies to --filter one-euro and butterworth"),
    (["--filter-window", "5"], "--filter-window needs a --filter"),
    (["--filter-on", "2d"], "--filter-on needs a --filter"),
    (["--filter", "savgol", "--filter-window", "6"], "--filter-window must be odd"),
    (["--filter", "savgol", "--filter-window", "5", "--filter-order", "5"], "must be below --filter-window 5"),
    (["--filter", "butterworth", "--filter-order", "0"], "[1, 10] for butterworth"),
    (["--filter", "butterworth", "--filter-cutoff", "20", "--fps", "30"], "below half the frame rate"),
    (["--filter", "gaussian", "--filter-sigma", "-1"], "must be a number > 0, got '-1'"),
    (["--filter", "kalman"], "invalid choice: 'kalman'"),
])
def test_filter_options_are_checked_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    try:
        rc = main(["lift", str(tmp_path / "nothing.npz"), "-o", str(out), *argv])
    except SystemExit as e:         # argparse's own checks (types, choices)
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_lift_with_a_3d_filter_smooths_the_poses_and_keeps_the_gap(tmp_path, capsys):
    _walk(tmp_path)
    base = ["lift", str(tmp_path / "op"), "--method", "repnet", "--refine", "off", "--render", "none", "-q"]
    assert main([*base, "-o", str(tmp_path / "raw")]) == 0
    assert main([*base, "-o", str(tmp_path / "f3"), "--filter", "gaussian", "--filter-sigma", "2"]) == 0
    rep = json.loads((tmp_path / "f3" / "report.json").read_text())
    assert rep["diagnostics"]["filter"] == {"name": "gaussian", "on": "3d", "fps": 30.0, "sigma": 2.0}
    raw, f3 = (load_monocap_npz(tmp_path / d / "op.npz") for d in ("raw", "f3"))
    assert _jitter(f3["poses_3d"]) < 0.5 * _jitter(raw["poses_3d"])
    # frame 7 had nobody: still not lifted, still empty in the JSON
    assert not f3["lifted"][7] and f3["lifted"].sum() == 29
    assert json.loads((tmp_path / "f3" / "op.json").read_text())["frames"][7]["joints_3d"] is None


def test_lift_with_a_2d_filter_filters_the_detections(tmp_path):
    _walk(tmp_path)
    base = ["lift", str(tmp_path / "op"), "--method", "repnet", "--refine", "off", "--render", "none", "-q"]
    assert main([*base, "-o", str(tmp_path / "f2"), "--filter", "one-euro", "--filter-on", "2d"]) == 0
    rep = json.loads((tmp_path / "f2" / "report.json").read_text())
    f = rep["diagnostics"]["filter"]
    assert f["on"] == "2d" and f["name"] == "one-euro" and {"cutoff", "beta", "d_cutoff"} <= set(f)
    d = load_monocap_npz(tmp_path / "f2" / "op.npz")
    assert d["poses_3d"].shape == (30, 17, 3) and np.isfinite(d["poses_3d"]).all()


def test_batch_passes_the_filter_on(tmp_path):
    _walk(tmp_path)
    assert main(["batch", str(tmp_path / "op"), "-o", str(tmp_path / "b"), "--workers", "1", "--method", "repnet",
                 "--render", "none", "-q", "--filter", "savgol", "--filter-window", "7"]) == 0
    rec = json.loads((tmp_path / "b" / "batch.jsonl").read_text().splitlines()[-1])
    assert rec["options"]["filter"] == {"name": "savgol", "on": "3d", "params": {"window": 7}}
    rep = json.loads((tmp_path / "b" / "op" / "report.json").read_text())
    assert rep["diagnostics"]["filter"]["window"] == 7 and rep["refined"]
