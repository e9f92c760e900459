"""Plots (optional extra `plot`): files are written and the CLI makes the convergence plot."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from monocap.cli import main  # noqa: E402
from monocap.data import demo_walk  # noqa: E402
from monocap.io.npz import save_monocap_npz  # noqa: E402
from monocap.plots import plot_convergence, plot_series  # noqa: E402
from monocap.simulate import simulate_observations  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def test_plot_series_writes_png(tmp_path):
    out = plot_series(tmp_path / "s.png", {"a": ([0, 1, 2], [3.0, 2.0, 1.0])}, title="t", xlabel="x", ylabel="y")
    assert out.read_bytes().startswith(PNG)


def test_plot_convergence_rejects_empty(tmp_path):
    with pytest.raises(ValueError):
        plot_convergence(tmp_path / "c.png", [])


def test_cli_convergence_plot(tmp_path, capsys):
    P, sk = demo_walk()
    obs = simulate_observations(P[:30], sk, seed=0)
    inp = tmp_path / "in.npz"
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, skeleton=sk)
    out = tmp_path / "out.npz"
    assert main(["reconstruct", str(inp), "-o", str(out)]) == 0
    png = tmp_path / "conv.png"
    assert main(["plot", "convergence", str(out), "-o", str(png)]) == 0
    assert png.read_bytes().startswith(PNG)
    # an input without reprojection errors is refused with one line
    assert main(["plot", "convergence", str(inp), "-o", str(tmp_path / "x.png")]) == 2
    assert "reprojection_px" in capsys.readouterr().err


def test_cli_skeleton_bone_and_error_plots(tmp_path, capsys):
    P, sk = demo_walk()
    rng = np.random.default_rng(0)
    save_monocap_npz(tmp_path / "gt.npz", poses_3d=P, skeleton=sk, fps=30)
    save_monocap_npz(tmp_path / "pred.npz", poses_3d=P + rng.normal(0, 0.02, P.shape), skeleton=sk, fps=30)
    for what in ("skeletons", "bones"):
        assert main(["plot", what, str(tmp_path / "pred.npz"), "-o", str(tmp_path / f"{what}.png")]) == 0
        assert (tmp_path / f"{what}.png").read_bytes().startswith(PNG)
    assert main(["plot", "errors", str(tmp_path / "pred.npz"), "-o", str(tmp_path / "e.png")]) == 2
    assert "--ground-truth" in capsys.readouterr().err
    assert main(["plot", "errors", str(tmp_path / "pred.npz"), "--ground-truth", str(tmp_path / "gt.npz"),
                 "-o", str(tmp_path / "e.png")]) == 0
    assert (tmp_path / "e.png").read_bytes().startswith(PNG)
    with pytest.raises(ValueError, match="differ"):
        from monocap.plots import plot_joint_errors
        plot_joint_errors(tmp_path / "x.png", P[:5], P[:6], sk)
