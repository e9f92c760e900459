"""Rotations and Procrustes alignment on batched row-vector point sets: monocap's one home for them.

Points are rows: a pose is ``(..., J, 3)``; a rotation ``R`` acts as ``x @ R.T`` (column-vector
``R x``).  All functions broadcast over leading dimensions.  Euler angles (the BVH and ASF/AMC
conventions) are :func:`euler_matrix` (the matrices of :class:`scipy.spatial.transform.Rotation`'s
``from_euler``, kept as closed forms for arbitrary batch shapes), with the single-axis
rotations, the 2D ones and :func:`rotation_between`.
"""
from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["rotation_x", "rotation_y", "rotation_z", "rotation_2d", "rotate_2d", "euler_matrix", "rotation_between",
           "procrustes_align", "orthonormalize_rows", "random_rotation"]


def _rot(angle: ArrayLike, axes: tuple[int, int]) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j = axes
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rotation_x(angle: ArrayLike) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` about X by ``angle`` radians (right-handed)."""
    return _rot(angle, (1, 2))


def rotation_y(angle: ArrayLike) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` about Y by ``angle`` radians (right-handed)."""
    return _rot(angle, (2, 0))


def rotation_z(angle: ArrayLike) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` about Z by ``angle`` radians (right-handed)."""
    return _rot(angle, (0, 1))


def rotation_2d(angle: ArrayLike) -> np.ndarray:
    """Image-plane rotations ``(..., 2, 2)`` by ``angle`` radians (counter-clockwise for Y up)."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotate_2d(points: ArrayLike, R: np.ndarray) -> np.ndarray:
    """``points (N, J, 2) @ R^T`` per pose for ``R (N, 2, 2)`` (NaN for missing joints stays NaN)."""
    return np.einsum("nja,nba->njb", np.asarray(points, dtype=np.float64), R)


def euler_matrix(axes: str, angles: ArrayLike, *, extrinsic: bool = False) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` from Euler ``angles (..., len(axes))`` in radians about ``axes``
    (a string over ``xyz``, 0 to 3 letters; none gives the identity).

    Intrinsic (default): ``R_{axes[0]} @ R_{axes[1]} @ ...``, the first listed axis the leftmost
    factor (the BVH channel convention).  ``extrinsic``: the first listed axis is applied first,
    ``"xyz"`` gives ``Rz @ Ry @ Rx`` (the ASF ``axis`` / ``order`` convention).
    """
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1:] != (len(axes),) or set(axes.lower()) - set("xyz"):
        raise ValueError(f"euler_matrix: axes {axes!r} over 'xyz' and angles (..., {len(axes)}), got {angles.shape}")
    # the product of the elementary rotations (the same matrices as scipy's Rotation.from_euler with
    # "XYZ"-style intrinsic / "xyz"-style extrinsic sequences, tests/test_geometry.py), kept in this
    # form because it is exact to the last bit for every batch shape, which the readers rely on
    factors = [_AXIS[a](angles[..., n]) for n, a in enumerate(axes.lower())]
    R = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for F in (factors[::-1] if extrinsic else factors):
        R = R @ F
    return R


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotations ``(..., 3, 3)`` turning unit vectors ``a`` into ``b`` ``(..., 3)``."""
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-12)
    v = np.cross(a, b)
    c = (a * b).sum(-1)
    # antiparallel: rotate by pi about any axis orthogonal to a
    anti = c < -1 + 1e-9
    if anti.any():
        alt = np.cross(a, np.array([1.0, 0.0, 0.0]))
        alt = np.where((np.linalg.norm(alt, axis=-1) < 1e-6)[..., None], np.cross(a, np.array([0.0, 1.0, 0.0])), alt)
        alt = alt / np.linalg.norm(alt, axis=-1, keepdims=True)
    Vx = np.zeros(a.shape[:-1] + (3, 3))
    Vx[..., 0, 1], Vx[..., 0, 2], Vx[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    Vx[..., 1, 0], Vx[..., 2, 0], Vx[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    k = 1.0 / np.maximum(1.0 + c, 1e-12)
    R = np.eye(3) + Vx + (Vx @ Vx) * k[..., None, None]
    if anti.any():
        Rpi = 2 * alt[..., :, None] * alt[..., None, :] - np.eye(3)
        R = np.where(anti[..., None, None], Rpi, R)
    return R


_AXIS = {"x": rotation_x, "y": rotation_y, "z": rotation_z}


def random_rotation(rng: np.random.Generator, size: tuple[int, ...] = ()) -> np.ndarray:
    """Uniformly random proper rotations ``(*size, 3, 3)``."""
    q = rng.standard_normal(size + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def orthonormalize_rows(M: np.ndarray) -> np.ndarray:
    """Nearest matrix with orthonormal rows (all singular values set to 1), ``(..., m, n)``, m <= n.

    Used for the weak-perspective camera start values (thesis Sec. 4.1.2, after Eq. 4.11).  Two rows
    (a camera) take the closed form ``(M M^T)^(-1/2) M`` (the 2 x 2 square root is
    ``(A + sqrt(det A) I) / sqrt(tr A + 2 sqrt(det A))``), the same polar factor as the SVD's ``U V^T``
    without a batched SVD; rank-deficient ones go through the SVD.
    """
    M = np.asarray(M, dtype=np.float64)
    if M.shape[-2] != 2:
        U, _, Vt = np.linalg.svd(M, full_matrices=False)
        return U @ Vt
    A = M @ np.swapaxes(M, -1, -2)                                   # (..., 2, 2)
    tr = A[..., 0, 0] + A[..., 1, 1]
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    ok = det > 1e-12 * tr ** 2
    d = np.sqrt(np.where(ok, det, 1.0))
    tau = np.sqrt(np.where(ok, tr, 1.0) + 2 * d)
    S = (A + d[..., None, None] * np.eye(2)) / tau[..., None, None]   # sqrt(A)
    detS = S[..., 0, 0] * S[..., 1, 1] - S[..., 0, 1] * S[..., 1, 0]
    inv = np.stack([np.stack([S[..., 1, 1], -S[..., 0, 1]], -1),
                    np.stack([-S[..., 1, 0], S[..., 0, 0]], -1)], -2) / np.where(ok, detS, 1.0)[..., None, None]
    out = inv @ M
    if not ok.all():
        U, _, Vt = np.linalg.svd(M[~ok], full_matrices=False)
        out[~ok] = U @ Vt
    return out


@overload
def procrustes_align(pred: ArrayLike, target: ArrayLike, *, scale: bool = True,
                     allow_reflection: bool = False, weights: ArrayLike | None = None,
                     return_transform: Literal[False] = False, translate: bool = True) -> np.ndarray: ...


@overload
def procrustes_align(pred: ArrayLike, target: ArrayLike, *, scale: bool = True,
                     allow_reflection: bool = False, weights: ArrayLike | None = None,
                     return_transform: Literal[True], translate: bool = True,
                     ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]: ...


def procrustes_align(pred: ArrayLike, target: ArrayLike, *, scale: bool = True,
                     allow_reflection: bool = False, weights: ArrayLike | None = None,
                     return_transform: bool = False, translate: bool = True,
                     ) -> np.ndarray | tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Similarity Procrustes: align ``pred`` to ``target`` per leading index.

    Minimises ``sum_j w_j ||s R p_j + t - q_j||^2`` over rotation R (det +1 unless
    ``allow_reflection``), scale s (1 if ``scale`` is False) and translation t (0 if
    ``translate`` is False: rotation and scale about the origin).

    Args:
        pred, target: ``(..., J, d)``.
        weights: optional ``(..., J)`` non-negative joint weights (0 = ignore a joint).
    Returns:
        aligned ``(..., J, d)``; with ``return_transform``, also ``(s (...), R (..., d, d), t (..., d))``
        such that ``aligned = s * pred @ R.T + t``.
    """
    P = np.asarray(pred, dtype=np.float64)
    Q = np.asarray(target, dtype=np.float64)
    if P.shape != Q.shape or P.ndim < 2:
        raise ValueError(f"procrustes_align: pred {P.shape} and target {Q.shape} must have the same (..., J, d) shape")
    w = np.ones(P.shape[:-1]) if weights is None else np.broadcast_to(np.asarray(weights, float), P.shape[:-1])
    wsum = np.maximum(w.sum(-1, keepdims=True), 1e-12)[..., None]
    if translate:
        muP = (w[..., None] * P).sum(-2, keepdims=True) / wsum
        muQ = (w[..., None] * Q).sum(-2, keepdims=True) / wsum
    else:
        muP = muQ = np.zeros(P.shape[:-2] + (1, P.shape[-1]))
    P0, Q0 = P - muP, Q - muQ
    H = np.swapaxes(w[..., None] * Q0, -1, -2) @ P0  # (..., d, d) = sum_j w q p^T
    U, S, Vt = np.linalg.svd(H)
    if not allow_reflection:
        sign = np.sign(np.linalg.det(U @ Vt))
        sign = np.where(sign == 0, 1.0, sign)
        U = U.copy()
        U[..., :, -1] *= sign[..., None]
        S = S.copy()
        S[..., -1] *= sign
    R = U @ Vt
    if scale:
        varP = (w[..., None] * P0 ** 2).sum((-1, -2))
        s = S.sum(-1) / np.maximum(varP, 1e-300)
    else:
        s = np.ones(P.shape[:-2])
    aligned = s[..., None, None] * (P0 @ np.swapaxes(R, -1, -2)) + muQ
    if return_transform:
        t = muQ[..., 0, :] - s[..., None] * (muP @ np.swapaxes(R, -1, -2))[..., 0, :]
        return aligned, (s, R, t)
    return aligned
