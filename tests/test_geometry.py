"""Tests for monocap.geometry: rotations, orthonormalisation and similarity Procrustes."""
from __future__ import annotations

import numpy as np
import pytest

from monocap.geometry import (
    orthonormalize_rows,
    procrustes_align,
    random_rotation,
    rotation_x,
    rotation_y,
    rotation_z,
)


def _is_rotation(R, atol=1e-12):
    eye = np.broadcast_to(np.eye(R.shape[-1]), R.shape)
    return np.allclose(R @ np.swapaxes(R, -1, -2), eye, atol=atol) and np.allclose(np.linalg.det(R), 1.0, atol=atol)


# ---------------------------------------------------------------------------------- rotations
def test_axis_rotations_are_right_handed():
    q = np.pi / 2
    # Right-handed: a quarter turn about X maps +Y to +Z, about Y maps +Z to +X, about Z maps +X to +Y.
    assert np.allclose(rotation_x(q) @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(rotation_y(q) @ [0, 0, 1], [1, 0, 0])
    assert np.allclose(rotation_z(q) @ [1, 0, 0], [0, 1, 0])
    angles = np.linspace(-3, 3, 7)
    for f in (rotation_x, rotation_y, rotation_z):
        R = f(angles)
        assert R.shape == (7, 3, 3) and _is_rotation(R)
        assert np.allclose(f(0.4) @ f(0.3), f(0.7))


def test_random_rotation_is_proper_seeded_and_spread_out():
    R = random_rotation(np.random.default_rng(0), (2000,))
    assert R.shape == (2000, 3, 3) and _is_rotation(R, atol=1e-10)
    assert np.array_equal(R, random_rotation(np.random.default_rng(0), (2000,)))
    # Uniform (Haar) rotations: E[R] = 0 and E[trace R] = 0.
    assert np.abs(R.mean(0)).max() < 0.05
    assert abs(np.trace(R, axis1=-2, axis2=-1).mean()) < 0.1


def test_orthonormalize_rows_gives_the_nearest_orthonormal_rows():
    rng = np.random.default_rng(1)
    R = random_rotation(rng, (50,))[:, :2]
    M = R * rng.uniform(0.5, 3.0, (50, 1, 1))
    assert np.allclose(orthonormalize_rows(M), R)  # a scaled orthonormal 2x3 gives its rotation rows back
    N = orthonormalize_rows(rng.normal(size=(50, 2, 3)))
    assert np.allclose(N @ np.swapaxes(N, -1, -2), np.eye(2))


# ---------------------------------------------------------------------------------- Procrustes
def _similarity(rng, shape):
    s = rng.uniform(0.2, 5.0, shape)
    R = random_rotation(rng, shape)
    t = rng.normal(size=shape + (3,)) * 3.0
    return s, R, t


def _apply(P, s, R, t):
    return s[..., None, None] * P @ np.swapaxes(R, -1, -2) + t[..., None, :]


def test_procrustes_recovers_a_random_similarity_exactly():
    rng = np.random.default_rng(2)
    P = rng.normal(size=(4, 5, 17, 3))
    s, R, t = _similarity(rng, (4, 5))
    Q = _apply(P, s, R, t)
    aligned = procrustes_align(P, Q)
    assert np.allclose(aligned, Q, atol=1e-10)
    # One pose (no leading dimension): the whole transform comes back.
    aligned1, (s1, R1, t1) = procrustes_align(P[1, 2], Q[1, 2], return_transform=True)
    assert np.allclose(aligned1, Q[1, 2], atol=1e-10)
    assert np.isclose(s1, s[1, 2], rtol=1e-10) and np.allclose(R1, R[1, 2], atol=1e-10)
    assert np.allclose(t1, t[1, 2], atol=1e-9)
    assert np.allclose(_apply(P[1, 2], s1, R1, t1), aligned1)


def test_procrustes_recovers_scale_and_rotation_for_a_batch():
    rng = np.random.default_rng(6)
    P = rng.normal(size=(6, 17, 3))
    s, R, t = _similarity(rng, (6,))
    _, (s_, R_, _) = procrustes_align(P, _apply(P, s, R, t), return_transform=True)
    assert np.allclose(s_, s, rtol=1e-10) and np.allclose(R_, R, atol=1e-10)


@pytest.mark.parametrize("batch", [(3,), (4, 5)])
def test_procrustes_returns_the_translation_for_a_batch(batch):
    rng = np.random.default_rng(7)
    P = rng.normal(size=batch + (17, 3))
    s, R, t = _similarity(rng, batch)
    Q = _apply(P, s, R, t)
    aligned, (s_, R_, t_) = procrustes_align(P, Q, return_transform=True)
    assert t_.shape == t.shape
    assert np.allclose(t_, t, atol=1e-9)
    assert np.allclose(_apply(P, s_, R_, t_), aligned)


def test_procrustes_without_scale_recovers_a_rigid_motion_and_keeps_size():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(8, 12, 3))
    _, R, t = _similarity(rng, (8,))
    Q = _apply(P, np.ones(8), R, t)
    aligned, (s_, R_, _) = procrustes_align(P, Q, scale=False, return_transform=True)
    assert np.allclose(aligned, Q) and np.array_equal(s_, np.ones(8)) and np.allclose(R_, R)
    # With scale=False a doubled target cannot be matched exactly.
    aligned2 = procrustes_align(P, 2 * Q, scale=False)
    assert np.abs(aligned2 - 2 * Q).max() > 0.1


def test_procrustes_rotation_is_proper_unless_reflections_are_allowed():
    rng = np.random.default_rng(4)
    P = rng.normal(size=(10, 17, 3))
    s, R, t = _similarity(rng, (10,))
    mirror = np.diag([1.0, 1.0, -1.0])
    Q = _apply(P @ mirror, s, R, t)   # a mirrored copy: no proper rotation maps P onto it
    aligned, (_, R_, _) = procrustes_align(P, Q, return_transform=True)
    assert np.allclose(np.linalg.det(R_), 1.0)
    assert (np.linalg.norm(aligned - Q, axis=-1).mean(-1) > 0.1).all()
    aligned_r, (s_r, R_r, _) = procrustes_align(P, Q, allow_reflection=True, return_transform=True)
    assert np.allclose(np.linalg.det(R_r), -1.0)
    assert np.allclose(aligned_r, Q, atol=1e-10) and np.allclose(s_r, s)
    # On a proper similarity, allowing reflections changes nothing.
    Q2 = _apply(P, s, R, t)
    assert np.allclose(procrustes_align(P, Q2, allow_reflection=True), Q2, atol=1e-10)


def test_procrustes_ignores_joints_with_zero_weight():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(17, 3))
    s, R, t = _similarity(rng, ())
    Q = _apply(P, s, R, t)
    Q[4] += 10.0                       # an outlier joint
    w = np.ones(17)
    w[4] = 0.0
    aligned, (s_, R_, t_) = procrustes_align(P, Q, weights=w, return_transform=True)
    assert np.isclose(s_, s) and np.allclose(R_, R) and np.allclose(t_, t)
    assert np.allclose(np.delete(aligned, 4, 0), np.delete(Q, 4, 0))
    _, (s_bad, _, _) = procrustes_align(P, Q, return_transform=True)
    assert not np.isclose(s_bad, s)


def test_procrustes_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="same"):
        procrustes_align(np.zeros((17, 3)), np.zeros((16, 3)))


def test_euler_matrix_is_scipys_from_euler_intrinsic_and_extrinsic():
    from scipy.spatial.transform import Rotation

    from monocap.geometry import euler_matrix
    rng = np.random.default_rng(3)
    for axes in ("zxy", "xyz", "yzx", "zyx", "xy", "z"):
        ang = rng.uniform(-np.pi, np.pi, (4, 5, len(axes)))
        flat = ang.reshape(-1, len(axes))
        np.testing.assert_allclose(euler_matrix(axes, ang).reshape(-1, 3, 3),
                                   Rotation.from_euler(axes.upper(), flat).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(euler_matrix(axes, ang, extrinsic=True).reshape(-1, 3, 3),
                                   Rotation.from_euler(axes.lower(), flat).as_matrix(), atol=1e-12)
    assert np.array_equal(euler_matrix("", np.zeros((3, 0))), np.broadcast_to(np.eye(3), (3, 3, 3)))
    with pytest.raises(ValueError, match="axes"):
        euler_matrix("xq", np.zeros((2, 2)))


def test_chain_forward_composes_local_rotations_and_own_frame_offsets():
    from monocap.geometry import rotation_z
    from monocap.kinematics import chain_forward
    parents = [-1, 0, 1]
    off = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    L = np.stack([np.eye(3), rotation_z(np.pi / 2), rotation_z(np.pi / 2)])[None]
    P, G = chain_forward(parents, off, np.zeros((1, 3)), L)
    # BVH convention: the offset turns with the parent's rotation
    np.testing.assert_allclose(P[0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(G[0, 2], rotation_z(np.pi), atol=1e-12)
    P2, _ = chain_forward(parents, off, np.zeros((1, 3)), L, own_frame=True)
    # ASF convention: with the joint's own rotation
    np.testing.assert_allclose(P2[0], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], atol=1e-12)
    P3, _ = chain_forward(parents, off, np.zeros((1, 3)), global_rot=G)
    np.testing.assert_allclose(P3, P, atol=1e-12)
    with pytest.raises(ValueError, match="exactly one"):
        chain_forward(parents, off, np.zeros((1, 3)))


def test_orthonormalize_rows_closed_form_is_the_svd_polar_factor():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(200, 2, 3))
    M[5, 1] = 2 * M[5, 0]                                       # rank 1: the SVD path
    M[6] = 0.0
    M[7, 1] = M[7, 0] + 1e-9 * rng.normal(size=3)                # nearly rank 1
    U, _, Vt = np.linalg.svd(M, full_matrices=False)
    out = orthonormalize_rows(M)
    assert np.allclose(out, U @ Vt, atol=1e-6)
    ok = np.r_[0:5, 8:200]
    assert np.abs(out[ok] - (U @ Vt)[ok]).max() < 1e-12
    assert np.allclose(out[ok] @ np.swapaxes(out[ok], 1, 2), np.eye(2))
    assert np.allclose(orthonormalize_rows(M[0]), (U @ Vt)[0])  # one camera, no batch axis
    A = rng.normal(size=(4, 3, 3))                               # three rows: the SVD as before
    U3, _, V3 = np.linalg.svd(A)
    assert np.allclose(orthonormalize_rows(A), U3 @ V3)
