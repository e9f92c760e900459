"""Rotations and Procrustes alignment on batched row-vector point sets.

Points are rows: a pose is ``(..., J, 3)``; a rotation ``R`` acts as ``x @ R.T`` (column-vector
``R x``).  All functions broadcast over leading dimensions.
"""
from __future__ import annotations

import numpy as np

__all__ = ["rotation_x", "rotation_y", "rotation_z", "procrustes_align", "orthonormalize_rows", "random_rotation"]


def _rot(angle, axes):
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


def rotation_x(angle) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` about X by ``angle`` radians (right-handed)."""
    return _rot(angle, (1, 2))


def rotation_y(angle) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` about Y by ``angle`` radians (right-handed)."""
    return _rot(angle, (2, 0))


def rotation_z(angle) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` about Z by ``angle`` radians (right-handed)."""
    return _rot(angle, (0, 1))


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

    Used for the weak-perspective camera start values (thesis Sec. 4.1.2, after Eq. 4.11).
    """
    U, _, Vt = np.linalg.svd(M, full_matrices=False)
    return U @ Vt


def procrustes_align(pred: np.ndarray, target: np.ndarray, *, scale: bool = True,
                     allow_reflection: bool = False, weights: np.ndarray | None = None,
                     return_transform: bool = False, translate: bool = True):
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
