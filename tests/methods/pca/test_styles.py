"""Tests for monocap.methods.pca.styles: the mixture over styles (one basis per person, the
best-reprojecting reconstruction kept)."""
from __future__ import annotations

import numpy as np
import pytest

from monocap.data import demo_walk
from monocap.errors import InputError
from monocap.methods.pca import reconstruct_pca
from monocap.methods.pca.basis import fit_basis
from monocap.methods.pca.styles import (POOLED, StyleBases, fit_style_bases, load_style_bases,
                                        reconstruct_pca_styles, save_style_bases)
from monocap.simulate import simulate_observations


def _other_style(P):
    """The walk with stiff knees and the arms held out: a style unlike the walk's own."""
    from monocap.skeleton import get_skeleton
    sk = get_skeleton("h36m17")
    Q = P.copy()
    for side in ("L", "R"):
        hip, knee, foot = (sk.index(f"{side}{n}") for n in ("Hip", "Knee", "Foot"))
        Q[:, knee] = Q[:, hip] + 0.5 * (Q[:, foot] - Q[:, hip])
        sh, el, wr = (sk.index(f"{side}{n}") for n in ("Shoulder", "Elbow", "Wrist"))
        out = np.array([0.25 if side == "L" else -0.25, 0.0, 0.0])
        Q[:, el] = Q[:, sh] + out
        Q[:, wr] = Q[:, sh] + 2 * out
    return Q


def test_fit_save_load_round_trip(tmp_path):
    P, sk = demo_walk()
    st = fit_style_bases({"a": [P[:45]], "b": [P[45:], P[:20]]}, sk, 4)
    assert st.names == (POOLED, "a", "b") and st.k == 4 and st.skeleton.name == "h36m17"
    pooled = fit_basis([P[:45], P[45:], P[:20]], sk, 4)
    np.testing.assert_allclose(st.bases[0].components, pooled.components)
    f = save_style_bases(st, tmp_path / "s.npz")
    back = load_style_bases(f)
    assert back.names == st.names
    for a, b in zip(back.bases, st.bases):
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.components, b.components)
        np.testing.assert_array_equal(a.explained_variance, b.explained_variance)
    assert st.without("a").names == (POOLED, "b")
    assert fit_style_bases({"a": [P]}, sk, 3, pooled=False).names == ("a",)


def test_bad_style_sets_are_refused(tmp_path):
    P, sk = demo_walk()
    b4, b3 = fit_basis([P], sk, 4), fit_basis([P], sk, 3)
    with pytest.raises(InputError, match="every style needs k=4"):
        StyleBases(("x", "y"), (b4, b3))
    with pytest.raises(InputError, match="unique name"):
        StyleBases(("x", "x"), (b4, b4))
    with pytest.raises(InputError, match="pooled basis's name"):
        fit_style_bases({POOLED: [P]}, sk, 3)
    with pytest.raises(InputError, match="no such file"):
        load_style_bases(tmp_path / "absent.npz")
    np.savez(tmp_path / "x.npz", mean=np.zeros((17, 3)))
    with pytest.raises(InputError, match="not a style set"):
        load_style_bases(tmp_path / "x.npz")


def test_the_style_that_reprojects_best_is_kept():
    P, sk = demo_walk()
    st = fit_style_bases({"own": [P[:60]], "stiff": [_other_style(P)]}, sk, 4, pooled=False)
    obs = simulate_observations(P, sk, seed=2)
    rec = reconstruct_pca_styles(obs.keypoints_2d, sk, obs.confidence, styles=st)
    errs = rec.diagnostics["style_reprojection_px"]
    assert set(errs) == {"own", "stiff"} and rec.diagnostics["style"] == min(errs, key=errs.get) == "own"
    assert errs["stiff"] > 1.5 * errs["own"]            # the wrong style cannot fit this walk's 2D
    same = reconstruct_pca(obs.keypoints_2d, sk, obs.confidence, basis=st.bases[0])
    np.testing.assert_allclose(rec.poses_3d, same.poses_3d)
    assert rec.diagnostics["method"] == "pca-styles"


def test_shipped_walk_styles():
    st = load_style_bases("walk-styles")
    assert st.names[0] == POOLED and "35" not in st.names and len(st.names) >= 10 and st.k == 6
    from monocap.methods.pca.basis import load_basis
    np.testing.assert_allclose(st.bases[0].components, load_basis("walk").components, atol=1e-12)


def test_cli_reconstruct_pca_styles(tmp_path, capsys):
    from monocap.cli import main
    from monocap.io.npz import load_monocap_npz, save_monocap_npz
    P, sk = demo_walk()
    st = fit_style_bases({"own": [P[:60]], "stiff": [_other_style(P)]}, sk, 4)
    f = save_style_bases(st, tmp_path / "styles.npz")
    obs = simulate_observations(P, sk, seed=0)
    inp = tmp_path / "in.npz"
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk)
    out = tmp_path / "out.npz"
    assert main(["reconstruct", str(inp), "--method", "pca-styles", "--styles", str(f), "-o", str(out)]) == 0
    assert load_monocap_npz(out)["poses_3d"].shape == P.shape
    assert main(["reconstruct", str(inp), "--method", "pca-styles", "--styles", str(tmp_path / "no.npz"),
                 "-o", str(tmp_path / "o2.npz")]) == 2
    assert "no such file" in capsys.readouterr().err
