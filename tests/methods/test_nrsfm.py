"""Tests for monocap.methods.nrsfm: the prior-free NRSfM baselines Bregler 2000, Akhter DCT, Dai 2012.

Bounds were measured first (PA-MPJPE means over frames in mm; weak-perspective simulation with
monocap.simulate.simulate_observations(seed=...), no noise) and set with headroom over the worst
seed; the measured values are in the comments.  "Large motion" = the camera orbits the person at
2 deg/frame (180 deg over the 90 frames of the embedded CMU walk 35_01); "static" = no drift.
"""
from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from monocap.data import demo_walk
from monocap.methods import METHODS
from monocap.errors import InputError
from monocap.methods.factorisation import mirror_is_better as _mirror_is_better
from monocap.methods.nrsfm import (
    dct_basis,
    reconstruct_akhter_dct,
    reconstruct_bregler,
    reconstruct_dai,
)
from monocap.metrics import pa_mpjpe
from monocap.simulate import simulate_observations

SEEDS = (0, 1, 2)
FNS = {"bregler": reconstruct_bregler, "akhter-dct": reconstruct_akhter_dct, "dai": reconstruct_dai}


@cache
def _walk_run(name: str, seed: int, drift: float | None, occlusion: float = 0.0):
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=seed, drift_deg_per_frame=drift, static=drift is None,
                                occlusion=occlusion)
    rec = FNS[name](obs.keypoints_2d, sk, obs.confidence)
    return obs, rec, float(pa_mpjpe(rec.poses_3d, P).mean())


def test_registered():
    assert METHODS["bregler"] is reconstruct_bregler
    assert METHODS["akhter-dct"] is reconstruct_akhter_dct
    assert METHODS["dai"] is reconstruct_dai


def test_dct_basis_is_orthonormal_and_starts_constant():
    B = dct_basis(50, 7)
    assert np.allclose(B.T @ B, np.eye(7), atol=1e-12)
    assert np.allclose(B[:, 0], 1 / np.sqrt(50))


@pytest.mark.parametrize("name", list(FNS))
def test_rigid_shape_under_rotation_is_recovered(name):
    # a rigid body (the rest pose) seen by an orbiting camera (4 deg/frame, 240 deg over 60 frames):
    # every method is exact up to similarity (measured < 0.2 mm); the chirality rule picks the
    # proper side (its mirror image scores ~25 mm)
    _, sk = demo_walk()
    X = np.broadcast_to(sk.rest_pose, (60, 17, 3)).copy()
    obs = simulate_observations(X, sk, seed=1, drift_deg_per_frame=4.0)
    kw = {"k": 3} if name == "akhter-dct" else {}
    rec = FNS[name](obs.keypoints_2d, sk, obs.confidence, **kw)
    assert rec.poses_3d.shape == (60, 17, 3) and rec.cameras.shape == (60, 2, 3) and rec.translations.shape == (60, 2)
    assert pa_mpjpe(rec.poses_3d, X).mean() < 1.0
    assert pa_mpjpe(rec.poses_3d * [1, 1, -1], X).mean() > 10.0


def test_dai_recovers_a_low_rank_deforming_shape():
    # rank-2 shape basis (rest pose + 10 cm random deformation with a sinusoidal coefficient),
    # camera orbiting at 3 deg/frame: measured 1.9 / 5.4 mm (seeds 0, 1); the mean pose scores ~40 mm
    _, sk = demo_walk()
    rng = np.random.default_rng(0)
    D = rng.normal(size=(17, 3)) * 0.1
    c = np.sin(np.linspace(0, 2 * np.pi, 90))
    X = sk.rest_pose[None] + c[:, None, None] * D[None]
    for seed in (0, 1):
        obs = simulate_observations(X, sk, seed=seed, drift_deg_per_frame=3.0)
        rec = reconstruct_dai(obs.keypoints_2d, sk, k=2)
        assert pa_mpjpe(rec.poses_3d, X).mean() < 10.0


@pytest.mark.parametrize("name", list(FNS))
def test_camera_motion_is_what_these_methods_need(name):
    # the papers' assumption on a real CMU walk: large camera rotation beats a static camera.
    # measured (seeds 0-2) large / static: bregler 91.6, 87.5, 93.0 / 176.9, 137.0, 163.1;
    # akhter-dct 117.7, 123.9, 121.1 / 192.7, 135.7, 207.3; dai 19.9, 19.7, 20.8 / 63.6, 97.4, 66.3
    # dai, seed 1: the 15-dimensional null space of the Gram constraints is not separated from the
    # rest (relative singular values 0.0099 | 0.0096 at its boundary), so which subspace LAPACK
    # returns -- and the result, 19.7 or 65.9 mm -- depends on the numpy/LAPACK build; the median
    # over the seeds is what the test can rely on.
    large = [_walk_run(name, s, 2.0)[2] for s in SEEDS]
    static = [_walk_run(name, s, None)[2] for s in SEEDS]
    assert np.median(large) < np.median(static) - 20.0
    if name == "dai":
        assert np.median(large) < 30.0


@pytest.mark.parametrize("name", list(FNS))
def test_reprojection_is_small_and_cameras_are_weak_perspective(name):
    # measured RMS: bregler 8.3 px, akhter-dct 4.6 px, dai 2.5 px (person 200 px tall)
    obs, rec, _ = _walk_run(name, 0, 2.0)
    rms = np.sqrt(((rec.reprojection() - obs.keypoints_2d) ** 2).sum(-1).mean())
    assert rms < 0.06 * 200
    assert np.isclose(rms, rec.diagnostics["reprojection_px"][-1])
    KKt = rec.cameras @ np.swapaxes(rec.cameras, 1, 2)
    s2 = KKt[:, 0, 0]
    assert np.allclose(KKt, s2[:, None, None] * np.eye(2), atol=1e-9 * s2.max())
    # root-relative poses, roughly in metres (scaled to the rest pose's bone lengths)
    _, sk = demo_walk()
    assert np.allclose(rec.poses_3d[:, sk.root], 0.0)
    assert 0.5 < np.linalg.norm(rec.poses_3d, axis=-1).max() < 2.0
    assert rec.diagnostics["method"] == name and rec.diagnostics["runtime_s"] > 0


@pytest.mark.parametrize("name", list(FNS))
def test_missing_joints(name):
    # 10 % of the entries missing, large motion.  dai measured 22.2, 26.6, 22.3 mm (seeds 0-2);
    # the others stay finite and fit the visible entries (bregler 11.5 px, akhter 7.0 px RMS)
    errs = []
    for s in SEEDS:
        obs, rec, err = _walk_run(name, s, 2.0, 0.1)
        assert np.isfinite(rec.poses_3d).all()
        vis = obs.confidence > 0
        d = np.linalg.norm(rec.reprojection() - np.nan_to_num(obs.keypoints_2d), axis=-1)[vis]
        assert np.sqrt((d ** 2).mean()) < 0.1 * 200
        errs.append(err)
    if name == "dai":
        assert np.mean(errs) < 35.0


def test_chirality_rule_uses_the_rest_pose():
    P, sk = demo_walk()
    rest = sk.rest_pose - sk.rest_pose[sk.root]
    assert _mirror_is_better(P * [1, 1, -1], rest) and not _mirror_is_better(P, rest)


@pytest.mark.parametrize("name", list(FNS))
def test_bad_input_raises(name):
    P, sk = demo_walk()
    obs = simulate_observations(P[:20], sk, seed=0)
    fn = FNS[name]
    with pytest.raises(InputError, match="joints per frame"):
        fn(obs.keypoints_2d[:, :10], sk)
    with pytest.raises(InputError, match="non-finite"):
        bad = obs.keypoints_2d.copy()
        bad[3, 4] = np.nan
        fn(bad, sk)
    with pytest.raises(InputError, match="k:"):
        fn(obs.keypoints_2d, sk, k=0)
    with pytest.raises(InputError, match="k:"):
        fn(obs.keypoints_2d, sk, k=21 if name == "akhter-dct" else 6)


def test_dai_on_a_short_sequence():
    # fewer camera constraints than Gram-factor unknowns: must still run (not a scipy error)
    from monocap.data import demo_walk
    from monocap.methods import reconstruct_dai
    from monocap.simulate import simulate_observations
    P, sk = demo_walk()
    obs = simulate_observations(P[:8], sk, seed=0)
    assert np.isfinite(reconstruct_dai(obs.keypoints_2d, sk, obs.confidence).poses_3d).all()


@pytest.mark.parametrize("passes", [0, -1, 1.5, True])
def test_dai_rejects_bad_impute_passes(passes):
    """0 passes used to leave the result unset (AttributeError on None) when a joint was missing."""
    P, sk = demo_walk()
    W = P[:20, :, :2].copy()
    c = np.ones(W.shape[:2])
    c[3, 4] = 0.0
    with pytest.raises(InputError, match="impute_passes"):
        reconstruct_dai(W, sk, c, impute_passes=passes)
