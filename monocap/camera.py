"""Camera models: weak-perspective projection and estimation, full perspective projection.

A weak-perspective camera is ``K = s * [r1; r2]`` ``(..., 2, 3)`` (scale times the first two rows
of a rotation) plus an image translation ``t`` ``(..., 2)``: ``x_2d = K x_3d + t``.  Points are
rows, so ``points_2d = poses @ K^T + t``.

Estimation follows thesis Sec. 4.1.2 / 4.2.4: closed-form start from the pseudo-inverse
(Eq. 4.10), scale (Eq. 4.11), SVD orthonormalisation, then the constrained least-squares problem
Eq. 4.9/4.50 with the weak-perspective constraints Eqs. 4.15-4.17 (4.52-4.53) enforced exactly by
parametrising ``K = s P R(w)`` and a few Gauss-Newton steps on (w, s); the optional flip
regulariser Eq. 4.12 pulls each camera towards its temporal neighbours.  Everything is
vectorised over frames.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .geometry import orthonormalize_rows

__all__ = ["weak_perspective_project", "estimate_weak_perspective", "camera_scale",
           "camera_rotation", "perspective_project", "world_to_camera"]


def weak_perspective_project(poses: ArrayLike, cameras: ArrayLike, translation: ArrayLike | None = None) -> np.ndarray:
    """``(..., J, 3)`` poses through ``(..., 2, 3)`` cameras (+ ``(..., 2)`` translation) -> ``(..., J, 2)``."""
    poses = np.asarray(poses, dtype=np.float64)
    cameras = np.asarray(cameras, dtype=np.float64)
    if poses.shape[-1] != 3 or cameras.shape[-2:] != (2, 3):
        raise ValueError(f"weak_perspective_project: poses (..., J, 3) and cameras (..., 2, 3) expected, "
                         f"got {poses.shape} and {cameras.shape}")
    out = poses @ np.swapaxes(cameras, -1, -2)
    if translation is not None:
        out = out + np.asarray(translation, dtype=np.float64)[..., None, :]
    return out


def camera_scale(cameras: ArrayLike) -> np.ndarray:
    """Scale ``s`` ``(...)`` of weak-perspective cameras: RMS norm of the two rows.

    (Eq. 4.11 as printed has a factor 1/2 outside the root; ``sqrt((|k1|^2 + |k2|^2) / 2)`` is the
    value that makes ``K / s`` have unit rows.)
    """
    K = np.asarray(cameras, dtype=np.float64)
    return np.sqrt((K ** 2).sum((-1, -2)) / 2.0)


def camera_rotation(cameras: ArrayLike) -> np.ndarray:
    """Full rotations ``(..., 3, 3)`` completing the orthonormalised camera rows (r3 = r1 x r2)."""
    R2 = orthonormalize_rows(np.asarray(cameras, dtype=np.float64))
    return np.concatenate([R2, np.cross(R2[..., 0, :], R2[..., 1, :])[..., None, :]], axis=-2)


def _skew(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def _expm_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula ``I + A [w]x + B [w]x^2`` with ``[w]x^2 = w w^T - |w|^2 I``."""
    th2 = (w ** 2).sum(-1)[..., None, None]
    th = np.sqrt(th2)
    K = _skew(w)
    small = th < 1e-12
    th_ = np.where(small, 1.0, th)
    A = np.where(small, 1.0, np.sin(th_) / th_)
    B = np.where(small, 0.5, (1 - np.cos(th_)) / th_ ** 2)
    return np.eye(3) + A * K + B * (w[..., :, None] * w[..., None, :] - th2 * np.eye(3))


def _gauss_newton(Wc: np.ndarray, Xc: np.ndarray, mw: np.ndarray, R: np.ndarray, s: np.ndarray, iterations: int,
                  gamma: float, reference: ArrayLike | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Newton on ``sum_j m_j |Wc_j - s P R x_j|^2 (+ gamma^2 J |K - ref|^2)`` over
    ``R <- exp([w]x) R`` and ``s``, batched over the first axis.  Returns ``(R, s, residual)``.

    With ``y_j = R x_j`` (camera frame) the residual rows of joint j have the Jacobians
    ``sqrt(m_j) [0, s y_z, -s y_y, y_x]`` (x) and ``sqrt(m_j) [-s y_z, 0, s y_x, y_y]`` (y) with respect
    to ``(w, s)``, so the normal equations need only the weighted second moments of ``y`` and of the
    residual with ``y``: no Jacobian is formed."""
    T, J, _ = Wc.shape
    ref = None if reference is None else np.asarray(reference, dtype=np.float64)
    lam = gamma ** 2 * J
    Wm = Wc * mw
    for it in range(iterations):
        if gamma > 0 and ref is None and it == 2:
            Kc = s[:, None, None] * R[:, :2]
            ref = Kc.copy()
            ref[1:-1] = 0.5 * (Kc[:-2] + Kc[2:])
            ref[0], ref[-1] = Kc[1] if T > 1 else Kc[0], Kc[-2] if T > 1 else Kc[-1]
        Y = Xc @ np.swapaxes(R, 1, 2)                    # (T, J, 3) = R x_j
        Ym = Y * mw
        M = np.swapaxes(Ym, 1, 2) @ Y                    # (T, 3, 3) sum_j m_j y_j y_j^T
        N = np.swapaxes(Wm, 1, 2) @ Y - s[:, None, None] * M[:, :2]   # (T, 2, 3) sum_j m_j rho_j y_j^T
        s2 = s ** 2
        H = np.zeros((T, 4, 4))
        H[:, 0, 0] = H[:, 1, 1] = s2 * M[:, 2, 2]
        H[:, 0, 2] = H[:, 2, 0] = -s2 * M[:, 0, 2]
        H[:, 0, 3] = H[:, 3, 0] = -s * M[:, 1, 2]
        H[:, 1, 2] = H[:, 2, 1] = -s2 * M[:, 1, 2]
        H[:, 1, 3] = H[:, 3, 1] = s * M[:, 0, 2]
        H[:, 3, 3] = M[:, 0, 0] + M[:, 1, 1]
        H[:, 2, 2] = s2 * H[:, 3, 3]
        g = np.empty((T, 4))
        g[:, 0] = -s * N[:, 1, 2]
        g[:, 1] = s * N[:, 0, 2]
        g[:, 2] = s * (N[:, 1, 0] - N[:, 0, 1])
        g[:, 3] = N[:, 0, 0] + N[:, 1, 1]
        if gamma > 0 and ref is not None:
            # d(exp([w]) R)/dw_k = [e_k]x R, so the rows (k1, k2) of K = s R_{1:2} move by s (0, -r3), s (r3, 0),
            # s (-r2, r1) and, with s, (r1, r2): orthonormal directions, J_K^T J_K = diag(s^2, s^2, 2 s^2, 2)
            dK = ref - s[:, None, None] * R[:, :2]                                   # (T, 2, 3)
            r1, r2, r3 = R[:, 0], R[:, 1], R[:, 2]
            d0, d1 = dK[:, 0], dK[:, 1]
            H[:, 0, 0] += lam * s2
            H[:, 1, 1] += lam * s2
            H[:, 2, 2] += 2 * lam * s2
            H[:, 3, 3] += 2 * lam
            g[:, 0] -= lam * s * (r3 * d1).sum(-1)
            g[:, 1] += lam * s * (r3 * d0).sum(-1)
            g[:, 2] += lam * s * ((r1 * d1).sum(-1) - (r2 * d0).sum(-1))
            g[:, 3] += lam * ((r1 * d0).sum(-1) + (r2 * d1).sum(-1))
        H[:, range(4), range(4)] += 1e-9
        delta = np.linalg.solve(H, g[..., None])[..., 0]
        R = _expm_so3(delta[:, :3]) @ R
        s = s + delta[:, 3]
        if np.abs(delta).max() < 1e-10:
            break
    Y = Xc @ np.swapaxes(R, 1, 2)
    res = (((Wc - s[:, None, None] * Y[..., :2]) ** 2) * mw).sum((1, 2))
    return R, s, res


def estimate_weak_perspective(points_2d: ArrayLike, poses_3d: ArrayLike, mask: ArrayLike | None = None, *,
                              iterations: int = 8, gamma: float = 0.0, reference: ArrayLike | None = None,
                              init: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares weak-perspective cameras for known 3D poses, per frame (Eqs. 4.9-4.17).

    Args:
        points_2d: ``(T, J, 2)`` observations.
        poses_3d: ``(T, J, 3)`` or ``(J, 3)`` 3D poses (any translation).
        mask: ``(T, J)`` weights (0 = missing joint), default all ones.
        gamma: flip regulariser weight (Eq. 4.12), relative to the data term per joint;
            penalises ``gamma^2 * J * ||K_t - reference_t||_F^2``.
        reference: ``(T, 2, 3)`` cameras to stay close to (default: the mean of the temporal
            neighbours of the unregularised estimate).
        init: ``(T, 2, 3)`` start cameras instead of the closed-form start (keeps the side of a
            depth flip chosen earlier).
    Returns:
        cameras ``(T, 2, 3)`` satisfying Eqs. 4.16-4.17 exactly, translations ``(T, 2)``.
    """
    W = np.asarray(points_2d, dtype=np.float64)
    X = np.asarray(poses_3d, dtype=np.float64)
    if W.ndim != 3 or W.shape[-1] != 2:
        raise ValueError(f"points_2d must be (T, J, 2), got {W.shape}")
    T, J, _ = W.shape
    X = np.broadcast_to(X, (T, J, 3)) if X.ndim == 2 else X
    if X.shape != (T, J, 3):
        raise ValueError(f"poses_3d must be (T, {J}, 3) or ({J}, 3), got {X.shape}")
    m = np.ones((T, J)) if mask is None else np.asarray(mask, dtype=np.float64)
    msum = np.maximum(m.sum(-1), 1e-12)[:, None, None]
    muW = (m[..., None] * W).sum(1, keepdims=True) / msum
    muX = (m[..., None] * X).sum(1, keepdims=True) / msum
    Wc, Xc = W - muW, X - muX
    mw = m[..., None]

    if init is None:
        # Eq. 4.10: K = W X^+ (weighted normal equations), then scale + SVD orthonormalisation.
        XtX = np.swapaxes(Xc * mw, 1, 2) @ Xc + 1e-9 * np.eye(3)
        XtW = np.swapaxes(Xc * mw, 1, 2) @ Wc
        K0 = np.swapaxes(np.linalg.solve(XtX, XtW), 1, 2)
        s0, R0 = camera_scale(K0), camera_rotation(K0)
        # The closed-form start can sit at a saddle (e.g. a planar pose seen face-on, where the
        # fit has no gradient for tilting): refine it and four starts tilted by +-60 deg about the
        # image axes, all at once, and keep the best per frame.
        tilts = np.stack([np.eye(3)] + [_expm_so3(np.array(v, float) * np.deg2rad(60.0))
                                        for v in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))])
        n = len(tilts)
        Rc = (tilts[:, None] @ R0[None]).reshape(n * T, 3, 3)
        sc = np.tile(s0, n)
        def rep(A: np.ndarray) -> np.ndarray:
            return np.broadcast_to(A, (n,) + A.shape).reshape((n * T,) + A.shape[1:])
        Rc, sc, res = _gauss_newton(rep(Wc), rep(Xc), rep(mw), Rc, sc, iterations, 0.0, None)
        best = res.reshape(n, T).argmin(0)
        pick = best * T + np.arange(T)
        R, s = Rc[pick], sc[pick]
        if gamma > 0:
            R, s, _ = _gauss_newton(Wc, Xc, mw, R, s, iterations, gamma, reference)
    else:
        K0 = np.asarray(init, dtype=np.float64)
        R, s, _ = _gauss_newton(Wc, Xc, mw, camera_rotation(K0), camera_scale(K0), iterations, gamma, reference)
    # a negative scale is the same camera with two rows negated (a rotation by pi about the view axis)
    neg = s < 0
    s = np.abs(s)
    R2 = R[:, :2].copy()
    R2[neg] *= -1
    K = s[:, None, None] * R2
    t = muW[:, 0] - (muX @ np.swapaxes(K, 1, 2))[:, 0]
    return K, t


def world_to_camera(points_world: ArrayLike, R: ArrayLike, T: ArrayLike) -> np.ndarray:
    """Human3.6M convention ``X_cam = R (X_world - T)``; rows ``(..., J, 3)``, same unit as T."""
    return (np.asarray(points_world, dtype=np.float64) - np.asarray(T, dtype=np.float64).reshape(3)) @ np.asarray(R).T


def perspective_project(points_cam: ArrayLike, f: ArrayLike, c: ArrayLike, k: ArrayLike | None = None,
                        p: ArrayLike | None = None) -> np.ndarray:
    """Pinhole projection with optional radial ``k`` (3,) and tangential ``p`` (2,) distortion.

    3d-pose-baseline's ``project_point_radial``: ``x = X[:2]/X[2]``, ``r2 = |x|^2``,
    ``x' = x (1 + k1 r2 + k2 r2^2 + k3 r2^3 + p1 x_y + p2 x_x) + [p2, p1] r2``, ``uv = f x' + c``.

    Args:
        points_cam: ``(..., J, 3)`` camera coordinates (Z forward, positive).
        f, c: focal lengths and principal point ``(2,)``, pixels.
    Returns:
        ``(..., J, 2)`` pixel coordinates.
    """
    X = np.asarray(points_cam, dtype=np.float64)
    z = X[..., 2:3]
    if np.any(z <= 0):
        raise ValueError("perspective_project: points behind the camera (Z <= 0)")
    x = X[..., :2] / z
    f = np.asarray(f, dtype=np.float64).reshape(2)
    c = np.asarray(c, dtype=np.float64).reshape(2)
    if k is not None or p is not None:
        k = np.zeros(3) if k is None else np.asarray(k, dtype=np.float64).reshape(3)
        p = np.zeros(2) if p is None else np.asarray(p, dtype=np.float64).reshape(2)
        r2 = (x ** 2).sum(-1, keepdims=True)
        radial = 1 + k[0] * r2 + k[1] * r2 ** 2 + k[2] * r2 ** 3
        tan = p[0] * x[..., 1:2] + p[1] * x[..., 0:1]
        x = x * (radial + tan) + np.array([p[1], p[0]]) * r2
    return f * x + c
