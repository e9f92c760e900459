"""Tests for monocap.methods.pca.basis: PCA pose bases (thesis Sec. 4.1.1 / 4.1.6.1), files, shipped bases."""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from monocap.methods.pca.basis import (SHIPPED_BASES, WIDE_PRIOR, PoseBasis, canonical_poses, check_basis_skeleton, fit_basis, load_basis,
                                      mirror_poses, save_basis)
from monocap.data import demo_walk
from monocap.geometry import rotation_y
from monocap.errors import InputError
from monocap.skeleton import Skeleton, get_skeleton


def test_fit_reproduces_training_poses_within_left_out_variance():
    P, sk = demo_walk()
    full = fit_basis([P], sk, k=51)
    C = canonical_poses(P, sk)
    N = len(P)
    for k in (2, 4, 6, 10):
        b = fit_basis([P], sk, k=k)
        resid = C - b.poses(b.coefficients(P))
        mse = (resid ** 2).sum((-1, -2)).mean()
        left_out = (N - 1) / N * (b.total_variance - b.explained_variance.sum())
        assert mse == pytest.approx(left_out, rel=1e-8, abs=1e-14)
        # the first k components of the full basis are this basis
        np.testing.assert_allclose(b.explained_variance, full.explained_variance[:k], rtol=1e-10)
    # one walk is low-dimensional: 6 base poses keep 99.5 % of its variance (measured 0.9954)
    b6 = fit_basis([P], sk, k=6)
    assert b6.explained_variance.sum() / b6.total_variance > 0.99
    comps = b6.components.reshape(b6.k, -1)
    np.testing.assert_allclose(comps @ comps.T, np.eye(b6.k), atol=1e-10)
    assert np.all(np.diff(b6.explained_variance) <= 0)
    # root stays at the origin in every base pose
    assert np.abs(b6.mean[sk.root]).max() < 1e-12 and np.abs(b6.components[:, sk.root]).max() < 1e-12


def test_canonical_heading_removes_rotation_about_vertical():
    P, sk = demo_walk()
    rng = np.random.default_rng(3)
    R = rotation_y(rng.uniform(-np.pi, np.pi, len(P)))
    turned = P @ np.swapaxes(R, 1, 2) + rng.normal(size=(len(P), 1, 3))
    np.testing.assert_allclose(canonical_poses(turned, sk), canonical_poses(P, sk), atol=1e-10)
    C = canonical_poses(P, sk)
    hip = C[:, sk.index("LHip")] - C[:, sk.index("RHip")]
    assert np.all(hip[:, 0] > 0) and np.abs(hip[:, 2]).max() < 1e-12
    b1, b2 = fit_basis([P], sk, 4), fit_basis([turned], sk, 4)
    np.testing.assert_allclose(b1.mean, b2.mean, atol=1e-10)
    np.testing.assert_allclose(b1.components, b2.components, atol=1e-8)


def test_groups_weigh_the_same_whatever_their_poses():
    P, sk = demo_walk()
    a, b = P[:60], P[60:]
    # a group's weight does not depend on how many poses it has: repeating one sequence changes nothing
    g1 = fit_basis([a, b], sk, 5, groups=["x", "y"])
    g2 = fit_basis([a, a, a, b], sk, 5, groups=["x", "x", "x", "y"])
    np.testing.assert_allclose(g1.mean, g2.mean, atol=1e-12)
    # (the variances up to Bessel's correction, which counts the repeated poses: 1 - sum w^2)
    np.testing.assert_allclose(g1.explained_variance, g2.explained_variance, rtol=2e-2)
    np.testing.assert_allclose(g1.explained_variance / g1.explained_variance.sum(),
                               g2.explained_variance / g2.explained_variance.sum(), rtol=1e-8)
    np.testing.assert_allclose(np.abs(g1.components), np.abs(g2.components), atol=1e-6)
    # without groups the repeated sequence pulls the mean towards it; with one group per pose the weights are equal
    u = fit_basis([a, a, a, b], sk, 5)
    assert np.abs(u.mean - g1.mean).max() > 1e-3
    np.testing.assert_allclose(u.mean, canonical_poses(np.concatenate([a, a, a, b]), sk).mean(0), atol=1e-12)
    one = fit_basis([a, b], sk, 5, groups=["x", "x"])
    ref = fit_basis([a, b], sk, 5)
    np.testing.assert_allclose(one.mean, ref.mean, atol=1e-12)
    np.testing.assert_allclose(one.explained_variance, ref.explained_variance, rtol=1e-9)
    with pytest.raises(InputError, match="one per sequence"):
        fit_basis([a, b], sk, 5, groups=["x"])


def test_mirror_adds_the_mirror_images():
    P, sk = demo_walk()
    M = mirror_poses(canonical_poses(P, sk), sk)
    # a mirror image of a canonical pose is canonical (hip line on +X) and mirroring twice is the identity
    hip = M[:, sk.index("LHip")] - M[:, sk.index("RHip")]
    assert np.all(hip[:, 0] > 0)
    np.testing.assert_allclose(mirror_poses(M, sk), canonical_poses(P, sk), atol=1e-12)
    b = fit_basis([P], sk, 6, mirror=True)
    ref = fit_basis([P, M], sk, 6)
    np.testing.assert_allclose(b.mean, ref.mean, atol=1e-12)
    np.testing.assert_allclose(b.explained_variance, ref.explained_variance, rtol=1e-9)
    np.testing.assert_allclose(mirror_poses(b.mean, sk), b.mean, atol=1e-12)
    # each component is symmetric or antisymmetric under the mirror (distinct variances)
    for c in b.components:
        mc = mirror_poses(c, sk)
        assert min(np.abs(mc - c).max(), np.abs(mc + c).max()) < 1e-6
    chain = Skeleton("chain", ["a", "b", "c"], [-1, 0, 1])
    with pytest.raises(InputError, match="left/right"):
        mirror_poses(np.zeros((3, 3)), chain)


def test_save_load_round_trip(tmp_path):
    P, sk = demo_walk()
    b = fit_basis([P[:40], P[40:]], sk, k=5, sources=["a.bvh", "b.bvh"])
    p = tmp_path / "b.npz"
    assert save_basis(b, p) == p
    assert [f.name for f in tmp_path.iterdir()] == ["b.npz"]          # no temporary file left behind
    b2 = load_basis(p)
    for name in ("mean", "components", "explained_variance"):
        np.testing.assert_array_equal(getattr(b2, name), getattr(b, name))
    assert b2.sources == ("a.bvh", "b.bvh") and b2.skeleton.name == "h36m17"
    assert b2.total_variance == b.total_variance
    with np.load(p, allow_pickle=False) as z:                            # readable without pickle
        assert str(z["skeleton"]) == "h36m17"
    # a custom skeleton is stored as JSON
    chain = Skeleton("chain4", ("a", "b", "c", "d"), (-1, 0, 1, 2))
    X = np.random.default_rng(0).normal(size=(30, 4, 3))
    bc = fit_basis(X, chain, 3, align=False)
    save_basis(bc, tmp_path / "c.npz")
    bc2 = load_basis(tmp_path / "c.npz")
    assert bc2.skeleton.joints == chain.joints and bc2.skeleton.parents == chain.parents
    np.testing.assert_array_equal(bc2.components, bc.components)


def test_prior_is_stored_and_checked(tmp_path):
    P, sk = demo_walk()
    b = fit_basis([P], sk, k=8, prior=2e-4)
    assert b.prior == 2e-4 and b.truncated(3).prior == 2e-4 and b.with_prior(0).prior == 0
    save_basis(b, tmp_path / "p.npz")
    assert load_basis(tmp_path / "p.npz").prior == 2e-4
    # a file written before the prior existed reads as the thesis's form (no prior)
    with np.load(tmp_path / "p.npz") as z:
        old = {k: z[k] for k in z.files if k != "prior"}
    np.savez(tmp_path / "old.npz", **old)
    assert load_basis(tmp_path / "old.npz").prior == 0.0
    for bad in (-1e-4, float("nan"), float("inf")):
        with pytest.raises(InputError, match="prior"):
            b.with_prior(bad)
    # with a prior, components without variance are dropped (their prior weight would be infinite)
    flat = np.repeat(P[:1], 5, axis=0)
    flat[:, 5, 0] += np.linspace(0, 0.1, 5)                            # one joint moves along one axis
    assert fit_basis(flat, sk, k=10, align=False).k == 4 and fit_basis(flat, sk, k=10, align=False, prior=1e-4).k == 1


def test_save_does_not_destroy_old_file_on_error(tmp_path, monkeypatch):
    P, sk = demo_walk()
    p = tmp_path / "b.npz"
    save_basis(fit_basis([P], sk, 3), p)
    before = p.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")
    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(RuntimeError):
        save_basis(fit_basis([P], sk, 4), p)
    assert p.read_bytes() == before and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("name", SHIPPED_BASES)
def test_shipped_bases_load_and_match_their_skeleton(name):
    b = load_basis(name)
    sk = get_skeleton("h36m17")
    assert isinstance(b, PoseBasis) and b.k == (30 if name == "walk-wide" else 6)
    assert b.prior == (WIDE_PRIOR if name == "walk-wide" else 0.0)
    assert b.skeleton.joints == sk.joints and b.skeleton.parents == sk.parents
    check_basis_skeleton(b, sk)
    comps = b.components.reshape(b.k, -1)
    np.testing.assert_allclose(comps @ comps.T, np.eye(b.k), atol=1e-8)
    # a human in metres: head above the root, feet ~0.9 m below it, hips ~0.2 m apart, left at +X
    m = b.mean
    assert 0.4 < m[sk.index("Head"), 1] < 0.8 and -1.1 < m[sk.index("RFoot"), 1] < -0.7
    assert 0.15 < m[sk.index("LHip"), 0] - m[sk.index("RHip"), 0] < 0.3
    assert len(b.sources) >= 4
    import monocap.data
    fname = f"basis_{name.replace('-', '_')}.npz"
    assert os.path.getsize(os.path.join(os.path.dirname(monocap.data.__file__), fname)) < 200 * 1024


def test_shipped_bases_leave_out_the_benchmark_trials():
    assert not any(s.startswith("35_") for s in load_basis("walk").sources)
    # walk-wide: the walk basis's trials, each subject weighing the same and mirrored (fit_wide_basis), so
    # its mean is its own mirror image and differs from the walk basis's, whose subjects weigh by their frames
    w, ww = load_basis("walk"), load_basis("walk-wide")
    assert ww.sources == w.sources
    sk = get_skeleton("h36m17")
    np.testing.assert_allclose(mirror_poses(ww.mean, sk), ww.mean, atol=1e-12)
    assert np.abs(mirror_poses(w.mean, sk) - w.mean).max() > 1e-3
    assert not any("jumping_1.npz" in s and "train" in s for s in load_basis("jump").sources)


def test_skeleton_mismatch_is_an_input_error():
    b = load_basis("walk")
    with pytest.raises(InputError, match="h36m17.*coco17"):
        check_basis_skeleton(b, get_skeleton("coco17"))
    from monocap.methods.pca import reconstruct_pca, reconstruct_pca_periodic
    W = np.random.default_rng(0).normal(size=(10, 17, 2)) * 50
    for fn in (reconstruct_pca, reconstruct_pca_periodic):
        with pytest.raises(InputError, match="basis fit"):
            fn(W, get_skeleton("coco17"), basis="walk")


def test_bad_inputs_and_files(tmp_path):
    P, sk = demo_walk()
    with pytest.raises(InputError, match="expected poses"):
        fit_basis([P[:, :10]], sk, 3)
    bad = P.copy()
    bad[3, 2, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        fit_basis([bad], sk, 3)
    with pytest.raises(InputError, match="k must"):
        fit_basis([P], sk, 0)
    with pytest.raises(InputError, match="not found|no such file"):
        load_basis(tmp_path / "missing.npz")
    with pytest.raises(InputError, match="not a shipped basis"):
        load_basis("sprint")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not an archive")
    with pytest.raises(InputError, match="junk.npz"):
        load_basis(junk)
    other = tmp_path / "other.npz"
    np.savez(other, poses_3d=P)
    with pytest.raises(InputError, match="not a pose basis"):
        load_basis(other)
    assert zipfile.is_zipfile(other)


def test_canonical_heading_skips_zero_length_cmu_hip_joints():
    # CMU's LHipJoint/RHipJoint coincide with the root; the heading must come from LeftHip/RightHip.
    from monocap.methods.pca.basis import canonical_poses
    from monocap.io.bvh import read_bvh
    mo = read_bvh(Path(__file__).parents[2] / "data" / "cmu_35_01_head.bvh")
    P = canonical_poses(mo.poses_3d, mo.skeleton)
    hip = P[:, mo.skeleton.index("LeftHip")] - P[:, mo.skeleton.index("RightHip")]
    assert np.all(hip[:, 0] > 0.15) and np.allclose(hip[:, 2], 0.0, atol=1e-9)
