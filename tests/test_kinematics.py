"""Constant-length skeleton fit and BVH export round trip."""
import numpy as np

from monocap.data import demo_walk
from monocap.geometry import random_rotation
from monocap.io.bvh import read_bvh, write_bvh
from monocap.geometry import rotation_between
from monocap.kinematics import fit_kinematics
from monocap.skeleton import bone_lengths


def test_rotation_between_maps_a_to_b_including_antiparallel():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 3))
    b = rng.normal(size=(50, 3))
    b[0] = -a[0]
    R = rotation_between(a, b)
    np.testing.assert_allclose(np.einsum("tab,tb->ta", R, a / np.linalg.norm(a, axis=1, keepdims=True)),
                               b / np.linalg.norm(b, axis=1, keepdims=True), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)


def test_fit_has_constant_bones_and_exact_single_child_directions():
    P, sk = demo_walk()
    rng = np.random.default_rng(1)
    Q = P + rng.normal(0, 0.01, P.shape)        # a lifted sequence: bone lengths vary
    f = fit_kinematics(Q, sk)
    L = bone_lengths(f.positions, sk)
    assert np.ptp(L, axis=0).max() < 1e-9 and np.ptp(bone_lengths(Q, sk), axis=0).max() > 0.02
    # a bone whose parent joint has one child keeps its observed direction
    for c, p in enumerate(sk.parents):
        if p >= 0 and sum(q == p for q in sk.parents) == 1:
            d_fit = f.positions[:, c] - f.positions[:, p]
            d_obs = Q[:, c] - Q[:, p]
            cos = (d_fit * d_obs).sum(-1) / np.linalg.norm(d_fit, axis=-1) / np.linalg.norm(d_obs, axis=-1)
            assert cos.min() > 1 - 1e-9
    # clean mocap: only the girdles' rigidity separates the fit from the input
    assert fit_kinematics(P, sk).fit_error_mm.mean() < 10


def test_bvh_round_trip_within_1mm_and_rigid_motion():
    P, sk = demo_walk()
    R = random_rotation(np.random.default_rng(2))
    Q = P @ R.T + np.array([0.5, 1.0, -2.0])
    f = fit_kinematics(Q, sk)
    import tempfile
    from pathlib import Path
    d = Path(tempfile.mkdtemp())
    for unit, scale in (("cm", 0.01), ("m", 1.0)):
        path = write_bvh(d / f"x_{unit}.bvh", f, 30.0, unit=unit)
        m = read_bvh(path, scale=scale, include_end_sites=False)
        assert m.fps == 30.0 and m.poses_3d.shape == f.positions.shape
        assert [n.replace("_", "/") for n in m.skeleton.joints][9] == sk.joints[9]
        err = np.linalg.norm(m.poses_3d - f.positions, axis=-1) * 1000
        assert err.max() < 1.0, err.max()
        np.testing.assert_allclose(m.poses_3d[:, 0], Q[:, 0], atol=1e-5)    # root motion kept
