"""Trivial baselines every method must beat by a clear margin.

* ``mean-pose``: the skeleton's mean pose in every frame, with per-frame cameras fitted to it.
  Under PA-MPJPE this is "the mean pose aligned per frame".
* ``mean-depth``: the mean pose fitted per frame (camera), then its image-plane coordinates
  replaced by the observed 2D (divided by the camera scale) while its depth is kept — where a
  method lands whose depth never leaves the initial pose.
"""
from __future__ import annotations

import time

import numpy as np

from ..camera import camera_rotation, camera_scale
from ..skeleton import Skeleton
from ..errors import InputError
from .base import Reconstruction, check_observations
from .common import initial_cameras

__all__ = ["reconstruct_mean_pose", "reconstruct_mean_depth"]


def _start(keypoints_2d, skeleton, confidence, initial_pose):
    # a joint never observed keeps the mean pose's position, like any missing one
    W, m = check_observations(keypoints_2d, skeleton, confidence, allow_unobserved=True)
    X0 = skeleton.rest_pose if initial_pose is None else np.asarray(initial_pose, dtype=np.float64)
    if X0 is None:
        raise InputError(f"skeleton {skeleton.name!r} has no rest pose; pass initial_pose")
    X0 = X0 - X0[skeleton.root]
    X0, K, t = initial_cameras(W, m, X0)
    return W, m, X0, K, t


def reconstruct_mean_pose(keypoints_2d, skeleton: Skeleton, confidence=None, *, initial_pose=None) -> Reconstruction:
    """The mean pose in every frame with fitted cameras ``(T, J, 3)``."""
    t0 = time.perf_counter()
    W, m, X0, K, t = _start(keypoints_2d, skeleton, confidence, initial_pose)
    X = np.broadcast_to(X0, W.shape[:2] + (3,)).copy()
    return Reconstruction(X, K, t, skeleton, {"method": "mean-pose", "runtime_s": time.perf_counter() - t0})


def reconstruct_mean_depth(keypoints_2d, skeleton: Skeleton, confidence=None, *, initial_pose=None) -> Reconstruction:
    """Observed x, y (camera frame) with the fitted mean pose's depth; missing joints keep the mean pose."""
    t0 = time.perf_counter()
    W, m, X0, K, t = _start(keypoints_2d, skeleton, confidence, initial_pose)
    R = camera_rotation(K)
    s = camera_scale(K)
    Xc = np.broadcast_to(X0, W.shape[:2] + (3,)) @ np.swapaxes(R, 1, 2)
    ok = s > 1e-12                            # a frame without 2D spread keeps the mean pose
    xy = (W - t[:, None]) / np.where(ok, s, 1.0)[:, None, None]
    use = (m > 0) & ok[:, None]
    Xc = np.concatenate([np.where(use[..., None], xy, Xc[..., :2]), Xc[..., 2:]], -1)
    Xc = Xc - Xc[:, skeleton.root:skeleton.root + 1]
    X = Xc @ R       # back to the frame the cameras project from
    res = (W - X @ np.swapaxes(K, 1, 2)) * m[..., None]
    t = res.sum(1) / np.maximum(m.sum(1), 1e-12)[:, None]
    return Reconstruction(X, K, t, skeleton, {"method": "mean-depth", "runtime_s": time.perf_counter() - t0})
