"""Tests for monocap.simulate: conventions, the protocol's random ranges, noise and occlusion."""
from __future__ import annotations

import numpy as np
import pytest

from monocap.camera import camera_scale, weak_perspective_project
from monocap.geometry import rotation_y
from monocap.errors import InputError
from monocap.methods.base import check_observations
from monocap.simulate import (
    arm_joint_names,
    camera_path,
    camera_rotations,
    simulate_observations,
)
from monocap.skeleton import get_skeleton

SK = get_skeleton("h36m17")

# A standing h36m17 pose, metres, Y up, facing +Z, left at +X (hand-made; about 1.65 m tall).
_STAND = np.array([
    [0.00, 0.00, 0.00], [-0.12, 0.00, 0.00], [-0.12, -0.45, 0.02], [-0.12, -0.88, 0.00],
    [0.12, 0.00, 0.00], [0.12, -0.45, 0.02], [0.12, -0.88, 0.00], [0.00, 0.25, 0.00],
    [0.00, 0.50, 0.00], [0.00, 0.60, 0.06], [0.00, 0.77, 0.00], [0.18, 0.48, 0.00],
    [0.20, 0.20, -0.02], [0.20, -0.05, 0.02], [-0.18, 0.48, 0.00], [-0.20, 0.20, -0.02],
    [-0.20, -0.05, 0.02],
])


def walking_sequence(T: int = 120, fps: float = 30.0) -> np.ndarray:
    """(T, 17, 3) a crude walk: swinging limbs, slow turn, forward global motion (metres, Y up)."""
    t = np.arange(T) / fps
    phase = np.sin(2 * np.pi * t)[:, None]
    poses = np.repeat(_STAND[None], T, 0)
    # legs and arms swing in opposite phase along Z
    for j, amp in ((2, 0.15), (3, 0.3), (5, -0.15), (6, -0.3), (12, 0.12), (13, 0.25), (15, -0.12), (16, -0.25)):
        poses[:, j, 2] += amp * phase[:, 0]
    poses = poses @ np.swapaxes(rotation_y(0.3 * t), -1, -2)
    poses[..., 2] += 1.2 * t[:, None]
    poses[..., 1] += 0.95
    return poses


# ---------------------------------------------------------------------------------- camera paths
def test_camera_rotations_are_proper_and_image_y_points_down():
    R = camera_rotations(np.linspace(0, 360, 13), np.linspace(-10, 30, 13))
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    # r2 (image y) has a negative world-Y component: world up is image up.
    assert (R[:, 1, 1] < 0).all()
    # azimuth 0, elevation 0: camera on +Z looking at -Z, the person's left (+X) at image right
    R0 = camera_rotations(0.0, 0.0)
    assert np.allclose(R0, [[1, 0, 0], [0, -1, 0], [0, 0, -1]])


def test_camera_path_protocol_ranges_and_drift():
    az, el, dr = [], [], []
    for seed in range(300):
        R = camera_path(50, np.random.default_rng(seed))
        fwd = R[:, 2]                                   # viewing direction, = -(camera position dir)
        el.append(np.degrees(np.arcsin(-fwd[0, 1])))
        a = np.degrees(np.arctan2(-fwd[:, 0], -fwd[:, 2]))
        az.append(a[0] % 360)
        step = (np.diff(a) + 180) % 360 - 180
        assert np.allclose(step, step[0], atol=1e-9)     # constant drift per frame
        dr.append(step[0])
    el, az, dr = map(np.array, (el, az, dr))
    assert el.min() >= -10 - 1e-9 and el.max() <= 30 + 1e-9 and el.max() - el.min() > 35
    assert az.min() < 20 and az.max() > 340
    assert np.abs(dr).max() <= 0.2 + 1e-9 and np.abs(dr).max() > 0.15


def test_camera_path_static_and_fixed_angles():
    R = camera_path(20, np.random.default_rng(1), static=True)
    assert np.allclose(R, R[0])
    R = camera_path(3, np.random.default_rng(1), azimuth=90, elevation=0, drift_deg_per_frame=0)
    assert np.allclose(R[0], camera_rotations(90, 0))
    with pytest.raises(ValueError):
        camera_path(3, np.random.default_rng(1), static=True, drift_deg_per_frame=0.1)


# ---------------------------------------------------------------------------------- projection
def test_weak_perspective_observation_matches_cameras():
    X = walking_sequence()
    obs = simulate_observations(X, SK, seed=3)
    assert np.allclose(obs.keypoints_2d, weak_perspective_project(X, obs.cameras, obs.translations), atol=1e-9)
    assert np.array_equal(obs.keypoints_2d, obs.keypoints_2d_clean)
    assert (obs.confidence == 1).all()
    s = obs.params["scale_px_per_m"]
    KKt = obs.cameras @ np.swapaxes(obs.cameras, -1, -2)
    assert np.allclose(KKt, s ** 2 * np.eye(2), atol=1e-9)
    assert np.allclose(camera_scale(obs.cameras), s)
    assert np.allclose(obs.cameras, s * obs.rotations[:, :2])
    # ground truth in camera coordinates: root-relative rotated poses, same bone lengths
    assert np.allclose(obs.poses_cam[:, SK.root], 0)
    assert np.allclose(np.linalg.norm(obs.poses_cam, axis=-1),
                       np.linalg.norm(X - X[:, :1], axis=-1))
    # 2D = s * (camera x, y) + one translation per frame (weak perspective, Eq. 3.20)
    offset = obs.keypoints_2d - s * obs.poses_cam[..., :2]
    assert np.allclose(offset, offset[:, :1], atol=1e-9)


def test_person_upright_about_200px_and_centred():
    X = walking_sequence()
    obs = simulate_observations(X, SK, seed=0, elevation=0.0)
    head, foot = SK.index("Head"), SK.index("RFoot")
    assert (obs.keypoints_2d[:, head, 1] < obs.keypoints_2d[:, foot, 1]).all()
    extent = obs.keypoints_2d[..., 1].max(-1) - obs.keypoints_2d[..., 1].min(-1)
    assert np.percentile(extent, 95) == pytest.approx(200.0, rel=1e-9)
    # the mean root position projects to the image centre
    assert np.allclose(obs.cameras.mean(0) @ X[:, 0].mean(0) + obs.translations.mean(0), 500, atol=1e-6)


def test_z_up_input_gives_the_same_image():
    X = walking_sequence()
    Xz = np.stack([X[..., 0], -X[..., 2], X[..., 1]], -1)    # Y-up -> Z-up
    a = simulate_observations(X, SK, seed=5)
    b = simulate_observations(Xz, SK, seed=5, up_axis="z")
    assert np.allclose(a.keypoints_2d, b.keypoints_2d, atol=1e-9)
    assert np.allclose(a.poses_cam, b.poses_cam, atol=1e-12)
    assert np.allclose(b.keypoints_2d, weak_perspective_project(Xz, b.cameras, b.translations), atol=1e-9)


def test_perspective_tends_to_weak_perspective_far_away():
    X = walking_sequence(60)
    far = simulate_observations(X, SK, seed=2, projection="perspective", distance_m=2000.0)
    weak = simulate_observations(X, SK, seed=2)
    assert np.abs(far.keypoints_2d - weak.keypoints_2d).max() < 0.5
    assert np.allclose(far.cameras, weak.cameras)
    near = simulate_observations(X, SK, seed=2, projection="perspective", distance_m=5.0)
    assert np.abs(near.keypoints_2d - weak.keypoints_2d).max() > 2.0      # perspective effects visible
    assert near.params["focal_px"] == pytest.approx(5.0 * near.params["scale_px_per_m"])
    with pytest.raises(ValueError, match="distance_m"):
        simulate_observations(walking_sequence(300), SK, seed=2, projection="perspective", distance_m=1.0)


# ---------------------------------------------------------------------------------- randomness
def test_seed_reproduces_exactly_and_seeds_differ():
    X = walking_sequence()
    kw = dict(noise_pct=10, occlusion=0.1)
    a = simulate_observations(X, SK, seed=7, **kw)
    b = simulate_observations(X, SK, seed=7, **kw)
    c = simulate_observations(X, SK, seed=8, **kw)
    np.testing.assert_array_equal(a.keypoints_2d, b.keypoints_2d)
    np.testing.assert_array_equal(a.confidence, b.confidence)
    np.testing.assert_array_equal(a.cameras, b.cameras)
    assert a.params == b.params
    assert not np.allclose(a.cameras, c.cameras)
    assert not np.array_equal(a.confidence, c.confidence)
    with pytest.raises(ValueError):
        simulate_observations(X, SK, seed=None)   # type: ignore[arg-type]


def test_noise_sigma_matches_spec():
    X = walking_sequence(3000)
    obs = simulate_observations(X, SK, seed=11, noise_pct=5)
    clean = obs.keypoints_2d_clean
    W = clean - clean.mean(1, keepdims=True)
    expected = 0.05 * (W.max(0) - W.min(0)).max()
    assert obs.params["sigma_px"] == pytest.approx(expected)
    resid = obs.keypoints_2d - clean
    assert resid.std() == pytest.approx(expected, rel=0.03)
    assert abs(resid.mean()) < 0.05 * expected
    # the noise level changes neither the camera path nor the occlusion
    other = simulate_observations(X, SK, seed=11, noise_pct=20)
    np.testing.assert_array_equal(other.cameras, obs.cameras)
    assert np.allclose(other.keypoints_2d - clean, 4 * resid)


def test_random_occlusion_fraction_and_nesting():
    X = walking_sequence(200)
    for p in (0.05, 0.1, 0.2):
        obs = simulate_observations(X, SK, seed=4, occlusion=p)
        missing = obs.confidence == 0
        assert missing.mean() == pytest.approx(p, abs=1.0 / missing.size)
        assert np.isnan(obs.keypoints_2d[missing]).all()
        assert np.isfinite(obs.keypoints_2d[~missing]).all()
        assert obs.params["occluded_fraction"] == pytest.approx(missing.mean())
    small = simulate_observations(X, SK, seed=4, occlusion=0.05).confidence == 0
    large = simulate_observations(X, SK, seed=4, occlusion=0.2).confidence == 0
    assert (large | ~small).all()           # 5 % set inside the 20 % set
    # spread over joints, not concentrated on a few
    assert (large.mean(0) < 0.4).all()
    W, m = check_observations(obs.keypoints_2d, SK, obs.confidence)
    assert np.isfinite(W).all()


def test_structured_arm_occlusion():
    X = walking_sequence(50)
    arm = arm_joint_names(SK, "left")
    assert arm == ("LShoulder", "LElbow", "LWrist")
    obs = simulate_observations(X, SK, seed=0, occlude_joints=arm)
    idx = [SK.index(n) for n in arm]
    assert (obs.confidence[:, idx] == 0).all()
    assert obs.confidence.sum() == 50 * (17 - 3)
    # a joint never observed is what check_observations refuses: methods must handle it explicitly
    with pytest.raises(InputError, match="missing in every frame"):
        check_observations(obs.keypoints_2d, SK, obs.confidence)
    with pytest.raises(KeyError):
        simulate_observations(X, SK, seed=0, occlude_joints=["NoSuchJoint"])


def test_bad_inputs():
    X = walking_sequence(10)
    with pytest.raises(ValueError, match=r"\(T, 17, 3\)"):
        simulate_observations(X[:, :16], SK, seed=0)
    with pytest.raises(ValueError):
        simulate_observations(X, SK, seed=0, projection="orthographic")
    with pytest.raises(ValueError):
        simulate_observations(X, SK, seed=0, occlusion=1.5)
    Xn = X.copy()
    Xn[3, 4, 0] = np.nan
    with pytest.raises(ValueError):
        simulate_observations(Xn, SK, seed=0)
