"""Tests for monocap.camera: weak-perspective estimation (Eqs. 4.9-4.17), projection, rotations."""
from __future__ import annotations

import numpy as np
import pytest

from monocap.camera import (
    camera_rotation,
    camera_scale,
    estimate_weak_perspective,
    perspective_project,
    weak_perspective_project,
    world_to_camera,
)
from monocap.geometry import random_rotation
from monocap.simulate import camera_rotations
from monocap.skeleton import get_skeleton

SK = get_skeleton("h36m17")


def _known_cameras(seed, T=60):
    """Random poses (rest pose + 10 cm noise, anywhere in space) and weak-perspective cameras
    with random rotations and scales 50..500 px/m; returns poses, K, t, s."""
    rng = np.random.default_rng(seed)
    X = SK.rest_pose[None] + 0.1 * rng.normal(size=(T, 17, 3)) + rng.normal(size=(T, 1, 3))
    R = random_rotation(rng, (T,))
    s = rng.uniform(50.0, 500.0, T)
    K = s[:, None, None] * R[:, :2]
    t = rng.uniform(-400.0, 400.0, (T, 2))
    return X, K, t, s


def _rel(a, b, scale):
    """max |a - b| per frame relative to ``scale`` ``(T,)``."""
    return (np.abs(a - b).reshape(len(scale), -1).max(-1) / scale).max()


def test_weak_perspective_project_is_x_kt_plus_t():
    X, K, t, _ = _known_cameras(0, T=3)
    W = weak_perspective_project(X, K, t)
    assert W.shape == (3, 17, 2)
    for i in range(3):
        assert np.allclose(W[i], (K[i] @ X[i].T).T + t[i])
    with pytest.raises(ValueError):
        weak_perspective_project(X, np.zeros((3, 3, 3)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_estimate_recovers_a_known_camera_from_noise_free_2d(seed):
    X, K, t, s = _known_cameras(seed)
    W = weak_perspective_project(X, K, t)
    K_, t_ = estimate_weak_perspective(W, X)
    assert K_.shape == (60, 2, 3) and t_.shape == (60, 2)
    assert _rel(K_, K, s) < 1e-6
    assert _rel(t_, t, np.abs(t).max(-1)) < 1e-6
    assert np.allclose(camera_scale(K_), s, rtol=1e-6)


@pytest.mark.parametrize("seed", [3, 4])
def test_estimate_recovers_a_known_camera_with_30_percent_of_joints_masked(seed):
    X, K, t, s = _known_cameras(seed)
    W = weak_perspective_project(X, K, t)
    rng = np.random.default_rng(100 + seed)
    mask = np.ones((60, 17))
    for f in range(60):                              # exactly 5 of 17 joints (29 %) missing per frame
        mask[f, rng.choice(17, 5, replace=False)] = 0.0
    W[mask == 0] = 1e6                               # garbage where masked: must be ignored
    K_, t_ = estimate_weak_perspective(W, X, mask)
    assert _rel(K_, K, s) < 1e-6
    assert _rel(t_, t, np.abs(t).max(-1)) < 1e-6


def test_estimate_accepts_one_pose_for_all_frames():
    X, K, t, s = _known_cameras(5)
    W = weak_perspective_project(X[0], K, t)         # the same 3D pose seen by 60 cameras
    K_, t_ = estimate_weak_perspective(W, X[0])
    assert _rel(K_, K, s) < 1e-6


def test_estimated_cameras_satisfy_the_weak_perspective_constraints_on_noisy_input():
    X, K, t, s = _known_cameras(6)
    rng = np.random.default_rng(7)
    W = weak_perspective_project(X, K, t) + 8.0 * rng.normal(size=(60, 17, 2))
    X_noisy = X + 0.05 * rng.normal(size=X.shape)     # the 3D does not match the 2D exactly either
    for gamma in (0.0, 1.0):
        K_, _ = estimate_weak_perspective(W, X_noisy, gamma=gamma)
        s_ = camera_scale(K_)
        # Eq. 4.16: rows of equal norm s; Eq. 4.17: orthogonal rows.  So K K^T = s^2 I.
        KKt = K_ @ np.swapaxes(K_, -1, -2)
        err = np.abs(KKt - s_[:, None, None] ** 2 * np.eye(2)).max((1, 2)) / s_ ** 2
        assert err.max() < 1e-12
        assert (s_ > 0).all()


def test_gamma_keeps_a_smoothly_moving_camera_smooth_on_noisy_data():
    rng = np.random.default_rng(0)
    T = 60
    X = SK.rest_pose[None] + 0.05 * rng.normal(size=(T, 17, 3))
    # a slow orbit (0.5 deg/frame azimuth, 0.2 deg/frame elevation) at 200 px/m
    K = 200.0 * camera_rotations(rng.uniform(0, 360) + 0.5 * np.arange(T), 10 + 0.2 * np.arange(T))[:, :2]
    W = weak_perspective_project(X, K, np.full((T, 2), 500.0)) + 5.0 * rng.normal(size=(T, 17, 2))

    def roughness(C):
        return np.linalg.norm(np.diff(C, axis=0), axis=(1, 2)).sum()

    K0, _ = estimate_weak_perspective(W, X)
    K1, _ = estimate_weak_perspective(W, X, gamma=1.0)
    # measured (seeds 0-7 of this set-up): roughness ratio 0.63-0.75, error ratio 0.66-0.77;
    # seed 0: roughness 0.69, error 0.67.  The true path's roughness is ~8x lower still.
    assert roughness(K1) < 0.85 * roughness(K0)
    err0 = np.linalg.norm(K0 - K, axis=(1, 2)).mean()
    err1 = np.linalg.norm(K1 - K, axis=(1, 2)).mean()
    assert err1 < 0.85 * err0
    # An explicit reference pulls the cameras towards it.
    K2, _ = estimate_weak_perspective(W, X, gamma=3.0, reference=K)
    assert np.linalg.norm(K2 - K, axis=(1, 2)).mean() < 0.5 * err0


# A planar pose (all joints in the plane x = 0): a 6-joint robot arm in its home position.
_PLANAR = np.array([[0, 0, 0], [0, 0.4, 0], [0, 0.69, 0.2], [0, 0.85, 0.45], [0, 0.96, 0.62], [0, 1.02, 0.72]], float)


def test_estimate_recovers_a_known_camera_for_a_planar_pose():
    rng = np.random.default_rng(0)
    T = 200
    s = rng.uniform(50.0, 500.0, T)
    K = s[:, None, None] * random_rotation(rng, (T,))[:, :2]
    t = rng.uniform(-100.0, 100.0, (T, 2))
    W = weak_perspective_project(_PLANAR, K, t)
    K_, t_ = estimate_weak_perspective(W, _PLANAR)
    rms = np.sqrt(((weak_perspective_project(_PLANAR, K_, t_) - W) ** 2).sum(-1).mean(-1))
    assert (rms / s).max() < 1e-6


def test_estimate_reaches_the_least_squares_minimum_for_a_mismatched_pose():
    rng = np.random.default_rng(0)
    T = 200
    X0 = SK.rest_pose
    seen = X0 + 0.2 * rng.normal(size=(T, 17, 3))      # the 2D comes from a different pose
    s = rng.uniform(50.0, 500.0, T)
    K = s[:, None, None] * random_rotation(rng, (T,))[:, :2]
    W = weak_perspective_project(seen, K, rng.uniform(-100.0, 100.0, (T, 2)))

    def rms(K_, t_):
        return np.sqrt(((weak_perspective_project(X0, K_, t_) - W) ** 2).sum(-1).mean(-1))

    default = rms(*estimate_weak_perspective(W, X0))
    from_truth = rms(*estimate_weak_perspective(W, X0, init=K, iterations=30))
    assert (default <= 1.05 * from_truth).all()


def test_estimate_rejects_bad_shapes():
    with pytest.raises(ValueError, match="points_2d"):
        estimate_weak_perspective(np.zeros((5, 17, 3)), np.zeros((17, 3)))
    with pytest.raises(ValueError, match="poses_3d"):
        estimate_weak_perspective(np.zeros((5, 17, 2)), np.zeros((4, 17, 3)))


# ---------------------------------------------------------------------------------- rotations
def test_camera_rotation_is_a_proper_rotation_completing_the_camera_rows():
    rng = np.random.default_rng(8)
    R = random_rotation(rng, (100,))
    K = rng.uniform(1, 1000, (100, 1, 1)) * R[:, :2]
    R_ = camera_rotation(K)
    assert np.allclose(R_ @ np.swapaxes(R_, -1, -2), np.eye(3)) and np.allclose(np.linalg.det(R_), 1.0)
    assert np.allclose(R_, R)
    # even for matrices that are not exactly weak-perspective
    R2 = camera_rotation(rng.normal(size=(100, 2, 3)))
    assert np.allclose(R2 @ np.swapaxes(R2, -1, -2), np.eye(3)) and np.allclose(np.linalg.det(R2), 1.0)


def test_camera_scale_is_the_row_norm():
    R = random_rotation(np.random.default_rng(9), (10,))
    s = np.linspace(1, 900, 10)
    assert np.allclose(camera_scale(s[:, None, None] * R[:, :2]), s)


# ---------------------------------------------------------------------------------- perspective
def test_perspective_project_without_distortion_is_the_pinhole():
    rng = np.random.default_rng(10)
    X = rng.normal(size=(4, 17, 3)) + [0.0, 0.0, 6.0]
    f, c = np.array([1145.0, 1143.8]), np.array([512.5, 515.4])
    pinhole = f * X[..., :2] / X[..., 2:3] + c
    assert np.allclose(perspective_project(X, f, c), pinhole)
    assert np.allclose(perspective_project(X, f, c, k=np.zeros(3), p=np.zeros(2)), pinhole)
    # distortion moves points off the optical axis, and not the principal point itself
    assert not np.allclose(perspective_project(X, f, c, k=[0.2, 0.0, 0.0]), pinhole)
    assert np.allclose(perspective_project(np.array([[0.0, 0.0, 3.0]]), f, c, k=[0.2, 0.1, 0.01], p=[1e-3, 2e-3]), c)


def test_perspective_project_rejects_points_behind_the_camera():
    with pytest.raises(ValueError, match="behind"):
        perspective_project(np.array([[0.0, 0.0, -1.0]]), (1000, 1000), (500, 500))


def test_world_to_camera_is_r_times_x_minus_t():
    rng = np.random.default_rng(11)
    R = random_rotation(rng)
    T = rng.normal(size=3)
    X = rng.normal(size=(17, 3))
    assert np.allclose(world_to_camera(X, R, T), (R @ (X - T).T).T)


def test_gauss_newton_camera_is_a_local_minimum_of_its_objective():
    """The moment-form Gauss-Newton (with and without the flip regulariser) ends where no small
    rotation or scale change of a camera lowers ``sum_j m_j |w_j - K x_j - t|^2 + gamma^2 J |K - ref|^2``."""
    from monocap.camera import _expm_so3
    rng = np.random.default_rng(0)
    T, J = 30, 17
    X = rng.normal(size=(T, J, 3))
    R = random_rotation(rng, (T,))
    K = 2.0 * R[:, :2]
    W = X @ np.swapaxes(K, 1, 2) + rng.normal(size=(T, J, 2)) * 0.1
    m = (rng.random((T, J)) > 0.1).astype(float)
    ref = K + rng.normal(size=K.shape) * 0.05
    for gamma in (0.0, 1.0):
        Ke, te = estimate_weak_perspective(W, X, m, gamma=gamma, reference=ref, iterations=30)

        def objective(Kc):
            mw = m[..., None]
            muW = (mw * W).sum(1) / m.sum(1)[:, None]
            muX = (mw * X).sum(1) / m.sum(1)[:, None]
            r = (W - muW[:, None]) - (X - muX[:, None]) @ np.swapaxes(Kc, 1, 2)
            return (r ** 2 * mw).sum((1, 2)) + gamma ** 2 * J * ((Kc - ref) ** 2).sum((1, 2))

        base = objective(Ke)
        for _ in range(20):
            w = rng.normal(size=(T, 3)) * 1e-3
            Kp = (1 + rng.normal(size=(T, 1, 1)) * 1e-3) * (Ke @ np.swapaxes(_expm_so3(w), 1, 2))
            assert (objective(Kp) >= base - 1e-9).all()
