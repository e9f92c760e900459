"""The pieces the reconstruction methods share, one home each.

* :func:`normalise_2d` -- visible keypoints centred and scaled to unit spread, so that weights and
  step sizes do not depend on the image resolution (KCS, Sec. 4.1);
* :func:`initial_cameras` -- a weak-perspective camera per frame fitted to one pose (Eq. 4.30);
* :func:`image_translations`, :func:`reprojection_rms` -- the 2D residual of poses through cameras;
* :func:`svt` -- singular value soft thresholding, the proximal map of the nuclear norm (KCS,
  Dai 2012);
* :func:`estimate_noise_px` -- the 2D noise level from second temporal differences;
* :func:`alternate` -- the shape / camera alternation with the thesis's stopping rule (Sec. 4.1).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..camera import estimate_weak_perspective, weak_perspective_project
from ..errors import InputError

__all__ = ["normalise_2d", "initial_cameras", "image_translations", "reprojection_rms", "svt",
           "estimate_noise_px", "alternate", "second_difference", "second_difference_adjoint"]


def normalise_2d(W: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(W - mu) / spread`` with ``mu (2,)`` the mean and ``spread`` the RMS distance from it of
    the visible (``m > 0``) keypoints; returns ``(normalised W, mu, spread)``.

    Raises:
        InputError: all visible keypoints coincide (nothing to reconstruct).
    """
    mu = (W * m[..., None]).sum((0, 1)) / m.sum()
    spread = float(np.sqrt(((W - mu) ** 2 * m[..., None]).sum() / m.sum()))
    if not spread > 0:
        raise InputError("keypoints_2d: all visible keypoints coincide; nothing to reconstruct")
    return (W - mu) / spread, mu, spread


def initial_cameras(W: np.ndarray, mask: np.ndarray, X0: np.ndarray, gamma: float = 0.0):
    """Cameras fitted to the initial pose ``X0`` ``(J, 3)`` in every frame (Eq. 4.30):
    ``(X0, K (T, 2, 3), t (T, 2))``.

    (A weak-perspective camera cannot tell a pose from its depth mirror image: ``K diag(1, 1, -1)``
    fits the mirrored pose exactly as well, so the mirror is not tried.)
    """
    K, t = estimate_weak_perspective(W, X0, mask, gamma=gamma)
    return X0, K, t


def image_translations(W: np.ndarray, m: np.ndarray, X: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Optimal image translations ``(T, 2)`` of poses ``X`` through cameras ``K`` (visible joints)."""
    w = m / np.maximum(m.sum(1, keepdims=True), 1e-12)
    return np.einsum("tj,tjc->tc", w, W - weak_perspective_project(X, K))


def reprojection_rms(W: np.ndarray, m: np.ndarray, X: np.ndarray, K: np.ndarray,
                     t: np.ndarray | None = None) -> float:
    """RMS 2D distance over visible joints between ``W`` and ``X`` through ``K`` and ``t``
    (None: :func:`image_translations`), in the units of ``W``."""
    if t is None:
        t = image_translations(W, m, X, K)
    r = ((weak_perspective_project(X, K, t) - W) ** 2).sum(-1)
    return float(np.sqrt((r * m).sum() / max(m.sum(), 1)))


def svt(M: np.ndarray, tau: float) -> tuple[np.ndarray, int]:
    """Singular value soft thresholding (the proximal map of ``tau ||.||_*``); returns (Y, rank).

    ``M`` is tall (frames x 3b): the right singular vectors come from the small Gram matrix
    ``M^T M``, so the cost is linear in the number of frames.
    """
    ev, V = np.linalg.eigh(M.T @ M)
    S = np.sqrt(np.maximum(ev, 0.0))
    keep = S > tau
    if not keep.any():
        return np.zeros_like(M), 0
    V = V[:, keep]
    shrink = (S[keep] - tau) / S[keep]
    return M @ ((V * shrink) @ V.T), int(keep.sum())


def second_difference(x: np.ndarray) -> np.ndarray:
    """``x_{t+1} - 2 x_t + x_{t-1}`` over frames (axis 0): ``T - 2`` rows."""
    return x[2:] - 2 * x[1:-1] + x[:-2]


def second_difference_adjoint(a: np.ndarray, n: int) -> np.ndarray:
    """The transpose of :func:`second_difference` applied to ``a`` (``n - 2`` rows) -> ``n`` rows, so
    that ``second_difference_adjoint(second_difference(x), len(x))`` is the gradient of
    ``1/2 ||second_difference(x)||^2``."""
    g = np.zeros((n,) + a.shape[1:])
    g[:-2] += a
    g[1:-1] -= 2 * a
    g[2:] += a
    return g


def estimate_noise_px(W: np.ndarray, mask: np.ndarray) -> float:
    """Robust 2D noise level (px) from second temporal differences ``(T, J, 2)``.

    For white noise of std sigma, ``x_{t+1} - 2 x_t + x_{t-1}`` has std ``sqrt(6) sigma``; body
    motion at video rates contributes far less, so the median absolute deviation of the second
    differences over visible triplets estimates sigma (about 0.1 px on noise-free 30 Hz mocap).
    """
    if W.shape[0] < 3:
        return 0.0
    d2 = second_difference(W)
    ok = (mask[2:] > 0) & (mask[1:-1] > 0) & (mask[:-2] > 0)
    v = d2[ok].ravel()
    if v.size < 8:
        return 0.0
    return float(np.median(np.abs(v - np.median(v))) / 0.6745 / np.sqrt(6.0))


def alternate(W: np.ndarray, m: np.ndarray, K: np.ndarray, shape_step: Callable[[np.ndarray], np.ndarray], *,
              gamma: float, iterations: int, tol: float, spread: float, label: str,
              verbose: bool = False) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Alternate a shape step with a camera step until the reprojection error settles.

    ``shape_step(K)`` returns the poses ``X (T, J, 3)`` for cameras ``K`` (and may keep its own
    state, e.g. the coefficients and objective); the camera step is
    :func:`monocap.camera.estimate_weak_perspective` from ``K`` with the flip regulariser
    ``gamma``.  Stops after ``iterations`` or when the error after the camera step changed by no
    more than ``tol`` (relative) since the previous iteration.  Returns ``(X, K, history)``:
    the RMS reprojection error in ``spread`` units (pixels for normalised input) after each step,
    the start value first.
    """
    if iterations < 1:
        raise ValueError(f"alternate: iterations must be >= 1, got {iterations!r}")
    X: np.ndarray | None = None
    history: list[float] = []
    for it in range(1, iterations + 1):
        X = shape_step(K)
        history.append(reprojection_rms(W, m, X, K) * spread)
        K, _ = estimate_weak_perspective(W, X, m, init=K, gamma=gamma, iterations=4)
        history.append(reprojection_rms(W, m, X, K) * spread)
        if verbose:
            print(f"{label} iteration {it}: reprojection {history[-1]:.3f} px")
        if it > 1 and abs(history[-3] - history[-1]) <= tol * history[-1] + 1e-6:
            break
    assert X is not None
    return X, K, history
