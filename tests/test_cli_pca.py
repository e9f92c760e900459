"""The CLI for the Sec. 4.1 methods: `reconstruct --method pca|pca-periodic --basis`, `basis fit`."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from monocap.methods.pca.basis import load_basis, mirror_poses
from monocap.cli import main
from monocap.data import demo_walk
from monocap.io.npz import load_monocap_npz, save_monocap_npz
from monocap.metrics import pa_mpjpe
from monocap.simulate import simulate_observations


@pytest.fixture()
def walk_input(tmp_path):
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=2)
    inp = tmp_path / "in.npz"
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk, fps=30.0)
    return tmp_path, inp


@pytest.mark.parametrize("method", ["pca", "pca-periodic"])
def test_reconstruct_with_shipped_basis(walk_input, method, capsys):
    d, inp = walk_input
    out = d / f"{method}.npz"
    extra = ["--beta", "2", "--basis-k", "5"] if method == "pca" else []
    assert main(["reconstruct", str(inp), "--method", method, "--basis", "walk", "--gamma", "0.05", *extra,
                 "-o", str(out)]) == 0
    assert method in capsys.readouterr().out
    res = load_monocap_npz(out)
    P, _ = demo_walk()
    assert res["poses_3d"].shape == P.shape and res["cameras"].shape == (len(P), 2, 3)
    assert float(pa_mpjpe(res["poses_3d"], P).mean()) < 45.0
    diag = json.loads(str(res["diagnostics_json"]))
    assert diag["method"] == method and diag["options"]["gamma"] == 0.05
    if method == "pca":
        assert diag["options"]["beta"] == 2.0 and diag["options"]["k"] == 5


def test_reconstruct_pca_init(walk_input, capsys):
    d, inp = walk_input
    for init, used in (("auto", "kcs"), ("mean", "mean")):
        out = d / f"{init}.npz"
        assert main(["reconstruct", str(inp), "--method", "pca", "--basis", "walk-wide", "--init", init,
                     "-o", str(out)]) == 0
        diag = json.loads(str(load_monocap_npz(out)["diagnostics_json"]))
        assert diag["init"] == used and diag["options"]["init"] == init
    with pytest.raises(SystemExit) as e:
        main(["reconstruct", str(inp), "--method", "pca", "--basis", "walk-wide", "--init", "rest",
              "-o", str(d / "bad.npz")])
    assert e.value.code == 2 and "--init" in capsys.readouterr().err
    assert not (d / "bad.npz").exists()


def test_reconstruct_pca_needs_a_basis(walk_input, capsys):
    d, inp = walk_input
    assert main(["reconstruct", str(inp), "--method", "pca", "-o", str(d / "o.npz")]) == 2
    assert "basis" in capsys.readouterr().err
    assert not (d / "o.npz").exists()
    assert main(["reconstruct", str(inp), "--method", "pca", "--basis", str(d / "nope.npz"),
                 "-o", str(d / "o.npz")]) == 2
    assert "nope.npz" in capsys.readouterr().err


def test_basis_fit_then_reconstruct(walk_input, capsys):
    d, inp = walk_input
    P, sk = demo_walk()
    train = d / "train.npz"
    save_monocap_npz(train, poses_3d=P, skeleton=sk, fps=30.0)
    bfile = d / "b.npz"
    assert main(["basis", "fit", str(train), "-k", "4", "-o", str(bfile)]) == 0
    assert "k=4" in capsys.readouterr().out
    b = load_basis(bfile)
    assert b.k == 4 and b.sources == ("train.npz",)
    out = d / "o.npz"
    assert main(["reconstruct", str(inp), "--method", "pca", "--basis", str(bfile), "-o", str(out)]) == 0
    # trained on the test sequence itself (k=4 keeps 99.0 % of its variance): measured 9.6 mm
    assert float(pa_mpjpe(load_monocap_npz(out)["poses_3d"], P).mean()) < 13.0
    # the prior is stored with the basis and is the reconstruction's default; --prior overrides it
    assert main(["basis", "fit", str(train), "-k", "12", "--prior", "1e-4", "-o", str(d / "wide.npz")]) == 0
    assert "k=12, prior 0.0001" in capsys.readouterr().out
    assert load_basis(d / "wide.npz").prior == 1e-4
    # the walk-wide recipe's balance (file-name prefix = CMU subject) and mirror images
    for name, part in (("07_01.npz", P[:50]), ("07_02.npz", P[50:]), ("08_01.npz", P[::2])):
        save_monocap_npz(d / name, poses_3d=part, skeleton=sk, fps=30.0)
    files = [str(d / n) for n in ("07_01.npz", "07_02.npz", "08_01.npz")]
    assert main(["basis", "fit", *files, "-k", "6", "--balance", "prefix", "--mirror", "-o", str(d / "bal.npz")]) == 0
    assert "2 group(s) weighed the same, mirrored" in capsys.readouterr().out
    bal = load_basis(d / "bal.npz")
    np.testing.assert_allclose(bal.mean, mirror_poses(bal.mean, sk), atol=1e-12)
    assert main(["basis", "fit", *files, "-k", "6", "-o", str(d / "unbal.npz")]) == 0
    assert np.abs(load_basis(d / "unbal.npz").mean - bal.mean).max() > 1e-3
    assert main(["reconstruct", str(inp), "--method", "pca", "--basis", str(d / "wide.npz"), "-o", str(d / "w.npz")]) == 0
    assert main(["reconstruct", str(inp), "--method", "pca", "--basis", str(d / "wide.npz"), "--prior", "0",
                 "-o", str(d / "w0.npz")]) == 0
    assert not np.array_equal(load_monocap_npz(d / "w.npz")["poses_3d"], load_monocap_npz(d / "w0.npz")["poses_3d"])
    with pytest.raises(SystemExit) as e:
        main(["basis", "fit", str(train), "--prior", "-1", "-o", str(d / "bad.npz")])
    assert e.value.code == 2 and "--prior" in capsys.readouterr().err
    assert not (d / "bad.npz").exists()
    capsys.readouterr()
    # BVH input (the embedded CMU excerpt, 40 frames at 120 Hz -> 10 at 30 Hz)
    bvh = Path(__file__).parent / "data" / "cmu_35_01_head.bvh"
    assert main(["basis", "fit", str(bvh), "-k", "3", "-o", str(d / "bvh.npz")]) == 0
    assert "10 poses" in capsys.readouterr().out
    # a file without poses_3d, an unsupported format, the output among the inputs
    assert main(["basis", "fit", str(inp), "-o", str(d / "x.npz")]) == 2
    assert main(["basis", "fit", str(d / "a.amc"), "-o", str(d / "x.npz")]) == 2
    assert main(["basis", "fit", str(train), "-o", str(train)]) == 2
    err = capsys.readouterr().err
    assert "poses_3d" in err and "unsupported" in err and "one of the inputs" in err
