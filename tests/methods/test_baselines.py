"""Tests for monocap.methods.baselines: what the trivial baselines return, on the CMU walk."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from monocap.camera import camera_rotation
from monocap.data import demo_walk
from monocap.methods import METHODS
from monocap.errors import InputError
from monocap.methods.baselines import reconstruct_mean_depth, reconstruct_mean_pose
from monocap.metrics import pa_mpjpe
from monocap.simulate import simulate_observations
from monocap.skeleton import Skeleton

SEEDS = range(5)


_walk = demo_walk


@lru_cache(maxsize=None)
def _obs(seed: int, occlusion: float = 0.0):
    X, sk = _walk()
    return simulate_observations(X, sk, seed=seed, occlusion=occlusion)


def test_baselines_are_registered():
    assert METHODS["mean-pose"] is reconstruct_mean_pose and METHODS["mean-depth"] is reconstruct_mean_depth


@pytest.mark.parametrize("seed", [0, 3])
def test_mean_pose_is_the_rest_pose_in_every_frame(seed):
    X, sk = _walk()
    obs = _obs(seed)
    rec = reconstruct_mean_pose(obs.keypoints_2d, sk, obs.confidence)
    assert rec.poses_3d.shape == (90, 17, 3)
    # initial_cameras may keep the depth mirror of the rest pose instead
    rp = sk.rest_pose
    assert np.allclose(rec.poses_3d, rp) or np.allclose(rec.poses_3d, rp * [1.0, 1.0, -1.0])
    assert rec.diagnostics["method"] == "mean-pose"
    # its cameras are weak-perspective (K K^T = s^2 I) and map it near the observations
    KKt = rec.cameras @ np.swapaxes(rec.cameras, 1, 2)
    s2 = KKt[:, 0, 0]
    assert np.allclose(KKt, s2[:, None, None] * np.eye(2), rtol=1e-9, atol=1e-9 * s2.max())
    rms = np.sqrt(((rec.reprojection() - obs.keypoints_2d) ** 2).sum(-1).mean())
    assert rms < 0.1 * 200  # below 10 % of the 200 px person height (measured 5.7-12.9 px)


def test_mean_pose_error_does_not_depend_on_the_camera():
    # PA-MPJPE aligns per frame, so the mean pose scores the same from every view: measured 65.2 mm.
    X, sk = _walk()
    errs = [pa_mpjpe(reconstruct_mean_pose(_obs(s).keypoints_2d, sk).poses_3d, X).mean() for s in SEEDS]
    assert np.allclose(errs, errs[0], atol=0.5)
    assert 40.0 < errs[0] < 90.0


@pytest.mark.parametrize("occlusion", [0.0, 0.1])
def test_mean_depth_reprojects_every_visible_joint_exactly(occlusion):
    X, sk = _walk()
    obs = _obs(1, occlusion)
    rec = reconstruct_mean_depth(obs.keypoints_2d, sk, obs.confidence)
    vis = obs.confidence > 0
    assert np.allclose(rec.reprojection()[vis], obs.keypoints_2d[vis], atol=1e-8)
    assert np.isfinite(rec.poses_3d).all()
    assert np.allclose(rec.poses_3d[:, sk.root], 0.0)
    # the depth (along each camera's viewing axis) is the fitted mean pose's
    mp = reconstruct_mean_pose(obs.keypoints_2d, sk, obs.confidence)
    r3 = camera_rotation(rec.cameras)[:, 2]
    depth = np.einsum("tjd,td->tj", rec.poses_3d, r3)
    depth_mp = np.einsum("tjd,td->tj", mp.poses_3d - mp.poses_3d[:, sk.root:sk.root + 1], r3)
    assert np.allclose(depth - depth[:, sk.root:sk.root + 1], depth_mp - depth_mp[:, sk.root:sk.root + 1], atol=1e-9)


def test_mean_depth_beats_mean_pose_on_average():
    # measured seeds 0..4: mean-depth 51.4, 21.2, 49.8, 51.4, 49.3 (mean 44.6); mean pose 65.2
    X, sk = _walk()
    md = np.mean([pa_mpjpe(reconstruct_mean_depth(_obs(s).keypoints_2d, sk).poses_3d, X).mean() for s in SEEDS])
    mp = pa_mpjpe(reconstruct_mean_pose(_obs(0).keypoints_2d, sk).poses_3d, X).mean()
    assert md < 0.85 * mp


@pytest.mark.parametrize("method", [reconstruct_mean_pose, reconstruct_mean_depth])
def test_baselines_validate_their_input(method):
    X, sk = _walk()
    obs = _obs(0)
    W = obs.keypoints_2d.copy()
    W[4, 2] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        method(W, sk, obs.confidence)
    with pytest.raises(InputError, match="joints per frame"):
        method(obs.keypoints_2d[:, :16], sk)
    bare = Skeleton("bare17", sk.joints, sk.parents, sk.left, sk.right)
    with pytest.raises(InputError, match="no rest pose"):
        method(obs.keypoints_2d, bare)
    rec = method(obs.keypoints_2d, bare, initial_pose=sk.rest_pose)
    assert rec.poses_3d.shape == (90, 17, 3)
