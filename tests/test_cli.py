"""The command line: reconstruct / evaluate round trip, one-line errors, inputs never overwritten."""
from __future__ import annotations

import json

import numpy as np
import pytest

from monocap.cli import main
from monocap.data import demo_walk
from monocap.io.npz import load_monocap_npz, save_monocap_npz
from monocap.simulate import simulate_observations


@pytest.fixture()
def walk_files(tmp_path):
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=1)
    inp = tmp_path / "in.npz"
    gt = tmp_path / "gt.npz"
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk, fps=30.0)
    save_monocap_npz(gt, poses_3d=P, skeleton=sk)
    return tmp_path, inp, gt


def test_reconstruct_then_evaluate(walk_files, capsys):
    d, inp, gt = walk_files
    out = d / "out.npz"
    assert main(["reconstruct", str(inp), "--method", "kcs", "-o", str(out)]) == 0
    res = load_monocap_npz(out)
    assert res["poses_3d"].shape == (90, 17, 3)
    assert res["cameras"].shape == (90, 2, 3)
    np.testing.assert_array_equal(res["input_keypoints_2d"], load_monocap_npz(inp)["keypoints_2d"])
    capsys.readouterr()
    assert main(["evaluate", str(out), str(gt), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # seed 1 of the walk: KCS measured 19.2 mm PA-MPJPE (mean-depth baseline 21.2 mm)
    assert metrics["pa_mpjpe_mm"] < 30.0
    assert metrics["frames"] == 90


def test_baseline_method_via_cli(walk_files):
    d, inp, _ = walk_files
    assert main(["reconstruct", str(inp), "--method", "mean-depth", "-o", str(d / "b.npz")]) == 0


def test_input_is_never_overwritten(walk_files, capsys):
    d, inp, _ = walk_files
    before = inp.read_bytes()
    assert main(["reconstruct", str(inp), "-o", str(inp)]) == 2
    assert "input" in capsys.readouterr().err
    assert inp.read_bytes() == before


@pytest.mark.parametrize("case", ["nan", "one_frame", "wrong_joints", "unknown_skeleton",
                                  "garbage", "missing"])
def test_bad_input_gives_one_line_error(walk_files, capsys, case):
    d, inp, _ = walk_files
    W = load_monocap_npz(inp)["keypoints_2d"]
    f = d / f"{case}.npz"
    if case == "nan":
        W = W.copy()
        W[3, 4] = np.nan
        np.savez(f, keypoints_2d=W, skeleton="h36m17")
    elif case == "one_frame":
        save_monocap_npz(f, keypoints_2d=W[:1], skeleton="h36m17")
    elif case == "joint_never_seen":
        c = np.ones(W.shape[:2])
        c[:, 5] = 0
        save_monocap_npz(f, keypoints_2d=W, confidence=c, skeleton="h36m17")
    elif case == "wrong_joints":
        np.savez(f, keypoints_2d=W[:, :16], skeleton="h36m17")
    elif case == "unknown_skeleton":
        np.savez(f, keypoints_2d=W, skeleton="h37m")
    elif case == "garbage":
        f.write_text("not an npz")
    out = d / "out.npz"
    assert main(["reconstruct", str(f), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("monocap: error:") and "\n" not in err
    assert not out.exists()


def test_skeleton_map_listing(capsys):
    assert main(["skeletons", "--map", "mpii16", "h36m17"]) == 0
    text = capsys.readouterr().out
    assert "Spine <- (not available)" in text and "Neck/Nose <- UpperNeck" in text


def test_a_joint_never_seen_is_filled_and_not_scored(walk_files, capsys):
    d, inp, gt = walk_files
    src = load_monocap_npz(inp)
    c = np.ones(src["keypoints_2d"].shape[:2])
    c[:, 5] = 0                                      # LKnee never observed
    f = d / "nolknee.npz"
    save_monocap_npz(f, keypoints_2d=src["keypoints_2d"], confidence=c, skeleton="h36m17")
    out = d / "out.npz"
    assert main(["reconstruct", str(f), "-o", str(out)]) == 0          # KCS fills it from its prior
    res = load_monocap_npz(out)
    assert np.isfinite(res["poses_3d"]).all() and (res["confidence"][:, 5] == 0).all()
    assert json.loads(str(res["diagnostics_json"]))["unobserved_joints"] == ["LKnee"]
    capsys.readouterr()
    assert main(["evaluate", str(out), str(gt), "--json"]) == 0
    cap = capsys.readouterr()
    assert "LKnee never observed" in cap.err and json.loads(cap.out.strip().splitlines()[-1])["joints"] == 16
    # the factorisation baselines cannot: they still refuse, naming the joint
    assert main(["reconstruct", str(f), "--method", "bregler", "-o", str(d / "b.npz")]) == 2
    assert "LKnee" in capsys.readouterr().err
