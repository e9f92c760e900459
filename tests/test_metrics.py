"""Tests for monocap.metrics: invariances and known values of the evaluation protocols."""
from __future__ import annotations

import numpy as np
import pytest

from monocap.geometry import random_rotation
from monocap.metrics import (
    auc,
    bone_length_std,
    evaluate_all,
    mpjpe,
    n_mpjpe,
    pa_mpjpe,
    pck3d,
    symmetry_error,
    thesis_error_e,
)
from monocap.skeleton import Skeleton, get_skeleton

SK = get_skeleton("h36m17")


def _gt(T=20, seed=0):
    """(T, 17, 3) the rest pose plus 5 cm joint noise, metres."""
    rng = np.random.default_rng(seed)
    return SK.rest_pose[None] + 0.05 * rng.normal(size=(T, 17, 3))


def _random_similarity(rng, T):
    s = rng.uniform(0.3, 3.0, T)
    R = random_rotation(rng, (T,))
    t = rng.normal(size=(T, 3)) * 2.0
    return lambda X: s[:, None, None] * X @ np.swapaxes(R, -1, -2) + t[:, None, :]


def _mirror_symmetric(sk: Skeleton) -> np.ndarray:
    """The skeleton's rest pose averaged with its left/right mirror image: exactly symmetric."""
    rp = sk.rest_pose
    mirrored = rp[sk.flip_indices()] * np.array([-1.0, 1.0, 1.0])
    return 0.5 * (rp + mirrored)


def _lengthen(pose, sk, parent, child, by_m):
    """Move ``child`` (a leaf) away from ``parent`` by ``by_m`` metres along the bone."""
    out = pose.copy()
    p, c = sk.index(parent), sk.index(child)
    d = out[c] - out[p]
    out[c] += by_m * d / np.linalg.norm(d)
    return out


# ---------------------------------------------------------------------------------- MPJPE family
def test_pa_mpjpe_is_zero_for_identical_and_similar_poses():
    gt = _gt()
    assert np.allclose(pa_mpjpe(gt, gt), 0.0, atol=1e-9)
    sim = _random_similarity(np.random.default_rng(1), len(gt))
    assert np.allclose(pa_mpjpe(sim(gt), gt), 0.0, atol=1e-7)


def test_pa_mpjpe_is_invariant_to_a_similarity_of_the_prediction():
    gt = _gt()
    pred = gt + 0.04 * np.random.default_rng(2).normal(size=gt.shape)
    base = pa_mpjpe(pred, gt)
    assert base.shape == (20,) and (base > 10).all()
    sim = _random_similarity(np.random.default_rng(3), len(gt))
    assert np.allclose(pa_mpjpe(sim(pred), gt), base, rtol=1e-9)
    # A mirror image is not a similarity: only allow_reflection removes it.
    mirrored = gt * np.array([1.0, 1.0, -1.0])
    assert (pa_mpjpe(mirrored, gt) > 20).all()
    assert np.allclose(pa_mpjpe(mirrored, gt, allow_reflection=True), 0.0, atol=1e-7)


def test_mpjpe_root_relative_is_invariant_to_translation_and_in_millimetres():
    gt = _gt()
    pred = gt.copy()
    pred[:, 3] += [0.0, 0.17, 0.0]                 # one non-root joint 17 cm off
    assert np.allclose(mpjpe(pred, gt), 170.0 / 17)
    shifted = pred + np.random.default_rng(4).normal(size=(20, 1, 3))
    assert np.allclose(mpjpe(shifted, gt), mpjpe(pred, gt))
    # absolute MPJPE does see the translation
    t = np.array([0.3, 0.0, 0.4])
    assert np.allclose(mpjpe(gt + t, gt, root=None), 500.0)
    # a mask restricts the mean to the selected joints
    mask = np.zeros(17, bool)
    mask[[0, 3]] = True
    assert np.allclose(mpjpe(pred, gt, mask=mask), 85.0)


def test_n_mpjpe_is_invariant_to_scale():
    gt = _gt()
    pred = gt + 0.03 * np.random.default_rng(5).normal(size=gt.shape)
    base = n_mpjpe(pred, gt)
    assert (base > 10).all()
    for c in (0.1, 0.5, 3.0, 40.0):
        assert np.allclose(n_mpjpe(c * pred, gt), base)
    assert np.allclose(n_mpjpe(2.5 * gt, gt), 0.0, atol=1e-9)
    # plain MPJPE is not scale invariant
    assert (mpjpe(2.5 * gt, gt) > 100).all()


def test_pck_is_100_for_identical_poses():
    gt = _gt(T=100)
    assert pck3d(gt, gt) == 100.0
    assert pck3d(gt, gt, threshold_mm=1.0) == 100.0


def test_auc_is_100_for_identical_poses():
    gt = _gt(T=100)
    assert auc(gt, gt) == pytest.approx(100.0)


def test_pck_and_auc_fall_with_noise():
    gt = _gt(T=100)
    rng = np.random.default_rng(6)
    pcks, aucs = [], []
    for sigma in (0.01, 0.03, 0.06, 0.12, 0.25):
        pred = gt + sigma * rng.normal(size=gt.shape)
        pcks.append(pck3d(pred, gt))
        aucs.append(auc(pred, gt))
    assert all(0.0 <= v <= 100.0 for v in pcks + aucs)
    # PCK@150mm saturates at 100 for small noise (measured 100, 100, 94.9, 48.1, 18.2); AUC does not
    # (measured 88.8, 69.9, 42.7, 15.1, 4.8).
    assert np.all(np.diff(pcks) <= 0) and np.all(np.diff(pcks[1:]) < 0) and np.all(np.diff(aucs) < 0)
    assert pcks[0] == 100.0 and pcks[-1] < 50.0 and aucs[-1] < 10.0


def test_pck_threshold_limits():
    gt = _gt(T=10)
    pred = gt + 0.05 * np.random.default_rng(10).normal(size=gt.shape)
    assert pck3d(pred, gt, threshold_mm=0.0) == 0.0
    assert pck3d(pred, gt, threshold_mm=1e5) == 100.0
    assert auc(pred, gt, max_mm=1e5) > 95.0


def test_metrics_reject_mismatched_shapes():
    with pytest.raises(ValueError, match="must both be"):
        mpjpe(np.zeros((2, 17, 3)), np.zeros((2, 16, 3)))
    with pytest.raises(ValueError):
        pa_mpjpe(np.zeros((2, 17, 2)), np.zeros((2, 17, 2)))


# ---------------------------------------------------------------------------------- symmetry
def test_symmetry_error_zero_for_a_mirror_symmetric_pose_in_any_orientation():
    pose = _mirror_symmetric(SK)
    assert symmetry_error(pose, SK) == pytest.approx(0.0, abs=1e-9)
    sim = _random_similarity(np.random.default_rng(7), 5)
    rotated = sim(np.broadcast_to(pose, (5, 17, 3)))
    # a similarity scales lengths, but left and right equally
    assert np.allclose(symmetry_error(rotated, SK), 0.0, atol=1e-9)


def test_symmetry_error_of_a_5cm_longer_left_forearm_is_50mm():
    pose = _lengthen(_mirror_symmetric(SK), SK, "LElbow", "LWrist", 0.05)
    assert symmetry_error(pose, SK) == pytest.approx(50.0, abs=1e-9)
    # ... and both forearms longer by the same amount is symmetric again
    both = _lengthen(pose, SK, "RElbow", "RWrist", 0.05)
    assert symmetry_error(both, SK) == pytest.approx(0.0, abs=1e-9)


def test_symmetry_error_on_other_skeletons_uses_their_bone_pairs():
    sk = get_skeleton("mpii16")        # no h36m17 names: the bone-pair path
    pose = _mirror_symmetric(sk)
    assert symmetry_error(pose, sk) == pytest.approx(0.0, abs=1e-9)
    assert symmetry_error(_lengthen(pose, sk, "LElbow", "LWrist", 0.05), sk) == pytest.approx(50.0, abs=1e-9)
    chain = Skeleton("chain", ("a", "b", "c"), (-1, 0, 1))
    with pytest.raises(ValueError, match="left/right"):
        symmetry_error(np.zeros((3, 3)), chain)


# ---------------------------------------------------------------------------------- bone lengths
def test_bone_length_std_is_zero_for_a_rigidly_moving_skeleton():
    pose = SK.rest_pose
    rng = np.random.default_rng(8)
    R = random_rotation(rng, (30,))
    seq = pose @ np.swapaxes(R, -1, -2) + rng.normal(size=(30, 1, 3))
    for norm in (True, False):
        v = bone_length_std(seq, SK, scale_normalise=norm)
        assert v.shape == (16,) and np.allclose(v, 0.0, atol=1e-9)


def test_bone_length_std_scale_normalisation_and_a_known_value():
    pose = SK.rest_pose
    # per-frame global scale: removed by the normalisation only
    scaled = pose[None] * np.linspace(0.8, 1.2, 30)[:, None, None]
    assert np.allclose(bone_length_std(scaled, SK, scale_normalise=True), 0.0, atol=1e-9)
    assert (bone_length_std(scaled, SK, scale_normalise=False) > 1.0).all()
    # one forearm oscillating by +-4 cm over whole periods: std = 40 / sqrt(2) mm for that bone
    T = 40
    delta = 0.04 * np.sin(2 * np.pi * np.arange(T) / 20)
    seq = np.stack([_lengthen(pose, SK, "LElbow", "LWrist", d) for d in delta])
    v = bone_length_std(seq, SK, scale_normalise=False)
    k = [i for i, (p, c) in enumerate(SK.bones) if c == SK.index("LWrist")][0]
    assert v[k] == pytest.approx(40.0 / np.sqrt(2), rel=1e-9)
    assert np.allclose(np.delete(v, k), 0.0, atol=1e-9)


# ---------------------------------------------------------------------------------- thesis E
def test_thesis_error_e_on_a_hand_computed_example():
    W_in = np.zeros((2, 3, 3))
    W_rec = W_in.copy()
    W_rec[0, 1] = [3.0, 4.0, 0.0]    # |.| = 5
    W_rec[1, 2] = [0.0, 0.0, 12.0]   # |.| = 12 -> Frobenius norm 13
    assert thesis_error_e(W_in, W_rec) == pytest.approx(13.0 / 2)
    assert thesis_error_e(W_in, W_in) == 0.0


def test_evaluate_all_is_consistent_with_the_single_metrics():
    gt = _gt()
    pred = gt + 0.03 * np.random.default_rng(9).normal(size=gt.shape)
    r = evaluate_all(pred, gt, SK)
    assert r["frames"] == 20
    assert r["mpjpe_mm"] == pytest.approx(mpjpe(pred, gt).mean())
    assert r["pa_mpjpe_mm"] == pytest.approx(pa_mpjpe(pred, gt).mean())
    assert r["n_mpjpe_mm"] == pytest.approx(n_mpjpe(pred, gt).mean())
    assert r["pa_mpjpe_mm"] <= r["n_mpjpe_mm"] <= r["mpjpe_mm"] + 1e-9
    assert r["pck3d_150mm_pct"] == pytest.approx(pck3d(pred, gt))
    assert r["symmetry_error_mm"] == pytest.approx(symmetry_error(pred, SK).mean())


def test_acceleration_error_ignores_constant_velocity_and_sees_jitter():
    from monocap.metrics import acceleration_error
    rng = np.random.default_rng(0)
    G = rng.normal(size=(20, 17, 3))
    drift = np.arange(20)[:, None, None] * np.array([0.01, 0.0, -0.02])   # constant velocity: no acceleration
    np.testing.assert_allclose(acceleration_error(G + drift, G), 0.0, atol=1e-9)
    P = G.copy()
    P[10, 3] += [0.001, 0, 0]                                               # 1 mm jitter of one joint
    e = acceleration_error(P, G)
    assert e.shape == (18,)
    np.testing.assert_allclose(e[[8, 9, 10]], np.array([1, 2, 1]) / 17, atol=1e-9)
