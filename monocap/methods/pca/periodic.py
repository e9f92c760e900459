"""The periodic model of thesis Sec. 4.1.3: ``theta_l(t) = alpha_l sin(omega_l t + phi_l)`` (Eq. 4.18),
fitted in Algorithm 1's alternation with the cameras (the method is described in
:mod:`monocap.methods.pca.reconstruct`, whose shared pieces it uses).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import cast

import numpy as np

from . import basis as _basis
from ...errors import InputError
from ...filters import gaussian
from ...options import count, non_negative, option
from ...skeleton import Skeleton
from ..base import Reconstruction, single_blas_thread, unobserved_joints
from ..common import alternate, estimate_noise_px, image_translations
from .reconstruct import (BASIS_HELP, BoneLengths, LinearResidual, alternate_per_frame, check_basis_args,
                          prepare)

__all__ = ["PCAPeriodicOptions", "reconstruct_pca_periodic", "periodic_init", "periodic_coefficients"]


#: Default ``noise_gamma`` of :func:`reconstruct_pca_periodic`, chosen on other subjects' walks (24 CMU
#: subjects, one walk each, leave-one-subject-out k=6 bases, camera paths 0 and 1; never subject 35):
#: PA-MPJPE at 20 % noise 50.34 -> 48.75 mm (0.15 / 0.3 / 0.5 / 0.85 / 1.5: 51.12 / 49.87 / 50.26 / 48.96 /
#: 49.08), at 10 % 46.94 -> 46.62, clean unchanged (45.83; the estimated noise is ~0.001 of the spread).
NOISE_GAMMA = 1.0

#: Default ``init_smooth`` of :func:`reconstruct_pca_periodic` (frames), chosen on the same
#: leave-one-subject-out walks (first walk of each of 24 subjects, camera paths 0 and 1; never subject
#: 35): PA-MPJPE at 20 % noise 48.83 / 48.23 / 47.53 / 47.55 mm at 0 / 1 / 2 / 3 frames, clean 45.83 /
#: 45.75 / 45.73 / 45.92.  Only the initialising run sees the smoothed 2D; the periodic fit sees the 2D as given.
INIT_SMOOTH = 2.0


@dataclass(frozen=True)
class PCAPeriodicOptions:
    """The options of :func:`reconstruct_pca_periodic` a user sets (``--method pca-periodic``)."""
    basis: str | None = option(None, BASIS_HELP)
    k: int | None = option(None, "use only the first K base poses of the basis", flag="--basis-k", type=count)
    offset: bool = option(False, "also fit a constant per coefficient")
    iterations: int = option(20, "camera/coefficient alternations, at most", type=count)
    gamma: float = option(0.0, "camera flip regulariser, Eq. 4.12", type=non_negative)
    noise_gamma: float = option(NOISE_GAMMA, "added to --gamma per unit of the estimated 2D noise (relative to the 2D spread)",
                                type=non_negative)
    init_smooth: float = option(INIT_SMOOTH, "std (frames) of a Gaussian over time applied to the 2D of the initialising "
                                "run only (0 = none)", type=non_negative)


def periodic_coefficients(alpha, omega, phi, frames: int | np.ndarray) -> np.ndarray:
    """``theta_l(t) = alpha_l sin(omega_l t + phi_l)`` (Eq. 4.18) ``(T, k)`` at frames ``0..T-1``
    (or the given frame numbers); ``omega`` in radians per frame."""
    t = np.arange(cast(int, frames)) if np.ndim(frames) == 0 else np.asarray(frames, dtype=np.float64)
    return np.asarray(alpha) * np.sin(np.asarray(omega) * t[:, None] + np.asarray(phi))


def periodic_init(theta: np.ndarray, omega_min: float | None = None, omega_max: float = np.pi / 2,
                  grid: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best single sinusoid per coefficient track ``theta`` ``(T, k)`` by a grid over omega.

    For every ``omega`` of a grid (from ``omega_min``, default half a cycle per sequence, to
    ``omega_max`` rad/frame, default a 4-frame period) and every track, ``a sin(omega t') +
    c cos(omega t')`` is fitted by linear least squares to the mean-free track; the omega with the
    smallest residual wins (a periodogram that also works for the few cycles of a short clip).
    Returns ``(a, c, omega)`` ``(k,)`` each, in centred time ``t' = t - (T - 1) / 2``.
    """
    T, k = theta.shape
    tc = np.arange(T) - (T - 1) / 2.0
    omega_min = np.pi / max(T - 1, 1) if omega_min is None else omega_min
    om = np.linspace(omega_min, max(omega_max, omega_min * 1.01), grid)
    S, C = np.sin(om[:, None] * tc), np.cos(om[:, None] * tc)                   # (G, T)
    y = theta - theta.mean(0)
    ss, cc, sc = (S * S).sum(1), (C * C).sum(1), (S * C).sum(1)                 # (G,)
    sy, cy = S @ y, C @ y                                                       # (G, k)
    det = np.maximum(ss * cc - sc ** 2, 1e-12)[:, None]
    a = (cc[:, None] * sy - sc[:, None] * cy) / det
    c = (ss[:, None] * cy - sc[:, None] * sy) / det
    explained = a * sy + c * cy                                                 # (G, k)
    best = explained.argmax(0)
    cols = np.arange(k)
    return a[best, cols], c[best, cols], om[best]


def _periodic_fit(lin: LinearResidual, x0: np.ndarray, tc: np.ndarray, k: int, offset: bool):
    """Eq. 4.19 over ``x = (a, c, omega[, offset])`` by Levenberg-Marquardt (MINPACK) on the
    compressed residual of :meth:`LinearResidual.compressed` (exactly the reprojection error)."""
    from scipy.optimize import least_squares
    Lt, rhs, const = lin.compressed()                                           # (T, k, k), (T, k)
    T = Lt.shape[0]

    def theta_of(x):
        a, c, om = x[:k], x[k:2 * k], x[2 * k:3 * k]
        ph = om * tc[:, None]
        th = a * np.sin(ph) + c * np.cos(ph)
        if offset:
            th = th + x[3 * k:]
        return th, ph

    def fun(x):
        return (np.einsum("tkl,tl->tk", Lt, theta_of(x)[0]) - rhs).ravel()

    def jac(x):
        a, c = x[:k], x[k:2 * k]
        _, ph = theta_of(x)
        sn, cs = np.sin(ph), np.cos(ph)
        D = np.stack([sn, cs, (a * cs - c * sn) * tc[:, None]] + ([np.ones((T, k))] if offset else []), 1)  # (T, P, k)
        return (Lt[:, :, None, :] * D[:, None, :, :]).reshape(T * k, -1)

    res = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac", max_nfev=200)
    return res.x, float(2 * res.cost + const)


@single_blas_thread
def reconstruct_pca_periodic(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                              basis: _basis.PoseBasis | str | None = None, gamma: float = 0.0, k: int | None = None,
                              iterations: int = 20, noise_gamma: float = NOISE_GAMMA, init_smooth: float = INIT_SMOOTH,
                              tol: float = 1e-3, offset: bool = False, init_beta: float = 3.0,
                              init_iterations: int = 3, omega_max: float = np.pi / 2, verbose: bool = False) -> Reconstruction:
    """Reconstruct a periodic 3D motion (walk, run) from 2D keypoints: every basis coefficient is
    one sinusoid ``theta_l(t) = alpha_l sin(omega_l t + phi_l)`` (thesis Sec. 4.1.3, Eqs. 4.18-4.19,
    Algorithm 1), ``3 k`` unknowns in all.

    Args:
        keypoints_2d, skeleton, confidence, basis, gamma, k, iterations, tol: as
            :func:`reconstruct_pca`.
        noise_gamma: added to ``gamma`` per unit of the estimated 2D noise (std relative to the 2D
            spread, :func:`~monocap.methods.common.estimate_noise_px`): noisy input gets smoother
            cameras, clean input (noise ~0.002 of the spread) none; 0 = ``gamma`` as given.
        offset: also fit a constant per coefficient (``4 k`` unknowns; not in the thesis: lets a
            person whose mean pose differs from the basis mean be fitted).
        init_beta, init_iterations: ``beta`` and alternations of the short non-periodic run
            (:func:`reconstruct_pca`) whose cameras and coefficient tracks initialise the cameras
            and ``alpha, omega, phi`` (:func:`periodic_init`).
        init_smooth: standard deviation in frames of a Gaussian filter over time
            (:func:`monocap.filters.gaussian`, observed joints only) applied to the 2D that the
            initialising run sees: noise then does not drive the initial cameras and coefficient
            tracks; the periodic fit itself uses the 2D as given.  0 = no smoothing.
        omega_max: largest angular frequency searched at initialisation, rad/frame.
    Returns:
        :class:`Reconstruction`; diagnostics as :func:`reconstruct_pca` plus ``alpha``, ``omega``
        (rad/frame), ``phi`` (for frames numbered from 0) and ``offset`` per coefficient.
    """
    t_start = time.perf_counter()
    basis, W, m, mu, spread = prepare(keypoints_2d, skeleton, confidence, basis, k)
    check_basis_args(iterations, tol)
    if isinstance(init_iterations, bool) or int(init_iterations) != init_iterations or init_iterations < 1:
        raise InputError(f"init_iterations must be a positive integer, got {init_iterations!r}")
    T, k = W.shape[0], basis.k
    if T < 4:
        raise InputError(f"keypoints_2d: {T} frames; the periodic model needs at least 4")
    tc = np.arange(T) - (T - 1) / 2.0
    noise = estimate_noise_px(W, m)                      # W is normalised: noise relative to the 2D spread
    gamma_used = float(gamma + noise_gamma * noise)
    # initial cameras and alpha, omega, phi: a short non-periodic run (mean-pose start, Sec. 4.1.5),
    # then one sinusoid fitted to each coefficient track (periodic_init)
    if not (np.isfinite(init_smooth) and init_smooth >= 0):
        raise InputError(f"init_smooth must be a finite number of frames >= 0, got {init_smooth!r}")
    W_init = gaussian(W, sigma=init_smooth, mask=m > 0) if init_smooth > 0 else W
    theta0, K, history, _ = alternate_per_frame(W_init, m, basis, BoneLengths(basis, skeleton, False), init_beta,
                                                gamma_used, init_iterations, tol, spread)
    n_init = len(history)
    a, c, om = periodic_init(theta0, omega_max=omega_max)
    x = np.concatenate([a, c, om] + ([theta0.mean(0)] if offset else []))
    objective: list[float] = []
    theta = theta0

    def periodic_step(K):
        nonlocal x, theta
        x, f = _periodic_fit(LinearResidual(W, m, K, basis), x, tc, k, offset)
        objective.append(f)
        ph = x[2 * k:3 * k] * tc[:, None]
        theta = x[:k] * np.sin(ph) + x[k:2 * k] * np.cos(ph) + (x[3 * k:] if offset else 0.0)
        return basis.poses(theta)

    X, K, steps = alternate(W, m, K, periodic_step, gamma=gamma_used, iterations=iterations, tol=tol, spread=spread,
                            label="pca-periodic", verbose=verbose)
    history += steps
    it = len(objective)
    a, c, om = x[:k], x[k:2 * k], x[2 * k:3 * k]
    alpha = np.hypot(a, c)
    # a sin(w t') + c cos(w t') = alpha sin(w t' + p), p = atan2(c, a); t' = t - t0
    phi = np.arctan2(c, a) - om * (T - 1) / 2.0
    # canonical form: omega > 0, phi in (-pi, pi]
    neg = om < 0
    om, phi = np.where(neg, -om, om), np.where(neg, np.pi - phi, phi)
    phi = np.angle(np.exp(1j * phi))
    t = image_translations(W, m, X, K)
    diag = {"method": "pca-periodic", "unobserved_joints": unobserved_joints(m, skeleton), "reprojection_px": history, "init_steps": n_init, "objective": objective,
            "iterations": it,
            "alpha": alpha.tolist(), "omega": om.tolist(), "phi": phi.tolist(),
            "offset": (x[3 * k:] if offset else np.zeros(k)).tolist(), "coefficients": theta.tolist(),
            "runtime_s": time.perf_counter() - t_start, "noise_px": noise * spread, "gamma": gamma_used,
            "camera_flip": "estimate_weak_perspective gamma (central differences, batched)",
            "options": {"gamma": gamma, "noise_gamma": noise_gamma, "init_smooth": init_smooth, "iterations": iterations,
                        "tol": tol, "offset": offset,
                        "init_beta": init_beta, "init_iterations": init_iterations,
                        "omega_max": omega_max, "k": k}}
    return Reconstruction(poses_3d=X, cameras=K * spread, translations=t * spread + mu, skeleton=skeleton,
                          diagnostics=diag)
