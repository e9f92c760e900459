"""Learned pose bases with periodic and non-periodic constraints (thesis Sec. 4.1, Algorithm 1): the
per-frame (non-periodic) model and the pieces both models share; the periodic one is
:mod:`monocap.methods.pca.periodic`.

Model (Eqs. 4.1-4.7, rows form): ``X_t = Q_0 + sum_l theta_{t,l} Q_l`` with a fixed learned basis
(:class:`monocap.methods.pca.basis.PoseBasis`, canonical frame Y up) and a weak-perspective camera per frame,
``W_t = X_t K_t^T + t_t``; ``K_t`` is the per-frame world->camera rotation (first two rows) times a
scale, so it also carries the person's heading.  Algorithm 1 alternates

1. **camera step** (Sec. 4.1.2, Eqs. 4.9-4.17): per frame, the weak-perspective camera of the
   current pose, :func:`monocap.camera.estimate_weak_perspective` (closed form Eq. 4.10, scale
   Eq. 4.11, SVD orthonormalisation, then constrained Gauss-Newton; batched over frames).  The flip
   regulariser Eq. 4.12 is that estimator's ``gamma``: it pulls each camera towards the mean of
   its two temporal neighbours (central differences, solved for all frames at once) instead of
   the thesis's sequential forward differences.
2. **coefficient step**:
   * non-periodic (Sec. 4.1.4): per-frame ``theta_t`` minimising Eq. 4.22,
     ``E = 1/T sum_t sum_j m_tj |(w_tj - K_t x_tj - t_t) / s_t|^2 + beta sum_i Var_t(b_i)``
     (Eq. 4.21; ``b_i`` bone lengths, Eq. 4.20).  The reprojection residual is divided by the
     camera scale ``s_t`` and averaged over frames so that it is in metres^2 per frame, like the
     bone-length variances: ``beta`` then does not depend on the image resolution or the sequence
     length.  Solved by Levenberg-Marquardt on the exact Gauss-Newton matrix, which is block
     diagonal (one ``k x k`` block per frame) minus a rank-``b`` term from the variances' means,
     inverted with the Woodbury identity -- linear in the number of frames, no loop over frames.
     With a coefficient prior (``prior`` > 0, not in the thesis; the ``walk-wide`` basis's default,
     :mod:`monocap.methods.pca.basis`) the objective also has ``prior / T sum_t sum_l
     theta_tl^2 / lambda_l`` (``lambda_l`` the basis's explained variances): a diagonal term in
     every frame's block.
   * periodic (Sec. 4.1.3): ``theta_l(t) = alpha_l sin(omega_l t + phi_l)`` (Eq. 4.18), 3k
     unknowns, minimising the reprojection error Eq. 4.19 with
     :func:`scipy.optimize.least_squares` (MINPACK Levenberg-Marquardt, analytic Jacobian) on
     an equivalent compressed residual (``k`` instead of ``2J`` rows per frame, from a Cholesky
     factor of each frame's normal matrix), parametrised as ``a_l sin(omega_l t') +
     c_l cos(omega_l t')`` with ``t'`` centred in the sequence (better conditioned).  Start
     values: cameras and per-frame coefficient tracks from a short non-periodic run
     (``init_iterations`` alternations), then per track the best single sinusoid over a grid of
     omega (:func:`periodic_init`).  Starting from the mean-pose cameras instead misses weak,
     slow components (on synthetic data 3 of 5 camera paths ended in local minima).
3. repeat until the reprojection error stops changing (relative change < ``tol``).

Start (``init``): the thesis starts from the basis's mean pose (Sec. 4.1.5; ``init="mean"``).
``init="kcs"`` (not in the thesis) starts from the learning-free KCS reconstruction of the same 2D
(:func:`monocap.methods.kcs.reconstruct_kcs`), projected onto the basis: KCS decides the limbs'
depth signs from the 2D over time, where the mean pose leaves them to the first coefficient step.
``"auto"`` (the default) is ``"kcs"`` for a basis with a coefficient prior (the ``walk-wide`` form)
and ``"mean"`` for the thesis's bases.  Measured on people the basis never saw (25 CMU subjects,
first walks, camera paths 0 and 1, leave-one-subject-out ``walk-wide`` bases; ``monocap bench
unseen`` for the whole protocol): see ``docs/bench_unseen.md``.

The translation ``t_t`` is eliminated in the coefficient step (2D and 3D centred per frame on the
visible joints), so occluded joints drop out of the objective exactly (Sec. 4.1.6.7).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import basis as _basis
from ...camera import camera_scale, estimate_weak_perspective
from ...skeleton import Skeleton
from ...errors import InputError
from ...options import count, non_negative, option
from ..base import Reconstruction, check_observations, single_blas_thread, unobserved_joints
from ..common import alternate, image_translations, normalise_2d, reprojection_rms
from ..kcs import reconstruct_kcs

__all__ = ["PCAOptions", "reconstruct_pca", "prepare", "LinearResidual", "BoneLengths", "alternate_per_frame",
           "check_basis_args", "prior_weights", "start_from_poses", "BASIS_HELP", "BETA_HELP", "PRIOR_HELP",
           "INIT_HELP", "INITS"]

#: the help of the options the pca methods share (one text, so that the flag's help says it once)
BASIS_HELP = ("pose basis, a shipped one (walk, run, jump: the thesis's k = 6; walk-wide: k = 30 with a coefficient "
              "prior, for people the basis never saw) or a file from `monocap basis fit`")
BETA_HELP = "bone-length variance weight, Eq. 4.21"
PRIOR_HELP = ("weight (m^2) of the Gaussian prior on the basis coefficients (default: the basis's own; "
              "walk-wide 1e-4, the thesis's bases 0 = none)")
INIT_HELP = ("start of the alternation: mean (the basis's mean pose, Sec. 4.1.5), kcs (the KCS reconstruction of the "
             "same 2D, projected onto the basis) or auto (kcs for a basis with a coefficient prior, e.g. walk-wide; "
             "else mean)")
#: the values of ``init`` (:func:`reconstruct_pca`)
INITS = ("auto", "mean", "kcs")


@dataclass(frozen=True)
class PCAOptions:
    """The options of :func:`reconstruct_pca` a user sets (``monocap reconstruct --method pca``)."""
    basis: str | None = option(None, BASIS_HELP)
    beta: float = option(3.0, BETA_HELP, type=non_negative)
    relative_variance: bool = option(False, "relative bone-length variance")
    k: int | None = option(None, "use only the first K base poses of the basis", flag="--basis-k", type=count)
    iterations: int = option(20, "camera/coefficient alternations, at most", type=count)
    gamma: float = option(0.3, "camera flip regulariser, Eq. 4.12", type=non_negative)
    prior: float | None = option(None, PRIOR_HELP, type=non_negative)
    init: str = option("auto", INIT_HELP, choices=INITS)


# ----------------------------------------------------------------------------- shared pieces
def prepare(keypoints_2d, skeleton, confidence, basis, k=None,
             ) -> tuple[_basis.PoseBasis, np.ndarray, np.ndarray, np.ndarray, float]:
    if basis is None:
        raise InputError("a pose basis is required: basis='walk' | 'run' | 'jump' or a file from "
                         "`monocap basis fit` (CLI: --basis)")
    basis = _basis.load_basis(basis)
    if k is not None:
        if isinstance(k, bool) or int(k) != k or not 1 <= k <= basis.k:
            raise InputError(f"k: the basis has {basis.k} base poses; k must be an integer in 1..{basis.k}, got {k!r}")
        basis = basis.truncated(int(k))
    # a joint never observed is taken from the basis (its mean pose and base poses), like any missing one
    W, m = check_observations(keypoints_2d, skeleton, confidence, allow_unobserved=True)
    _basis.check_basis_skeleton(basis, skeleton)
    Wn, mu, spread = normalise_2d(W, m)
    return basis, Wn, m, mu, spread


class LinearResidual:
    """The reprojection residual as an affine map of the coefficients, per frame:
    ``r_t = r0_t - A_t theta_t`` ``(T, 2J)``, with ``A_t`` ``(T, 2J, k)``, weights
    ``sqrt(m / T) / s_t`` and the translation eliminated by per-frame centring (visible joints)."""

    def __init__(self, W, m, K, basis: _basis.PoseBasis):
        T = W.shape[0]
        w = m / np.maximum(m.sum(1, keepdims=True), 1e-12)                    # (T, J)
        Wc = W - np.einsum("tj,tjc->tc", w, W)[:, None]
        meanc = basis.mean[None] - np.einsum("tj,jd->td", w, basis.mean)[:, None]          # (T, J, 3)
        Qc = basis.components[None] - np.einsum("tj,ljd->tld", w, basis.components)[:, :, None]  # (T,k,J,3)
        sw = (np.sqrt(m) / (camera_scale(K)[:, None] * np.sqrt(T)))[..., None]             # (T, J, 1)
        self.r0 = ((Wc - meanc @ np.swapaxes(K, 1, 2)) * sw).reshape(T, -1)               # (T, 2J)
        KT = np.swapaxes(K, 1, 2)[:, None]                                                 # (T, 1, 3, 2)
        A = np.moveaxis(Qc @ KT, 1, -1) * sw[..., None]                                    # (T, J, 2, k)
        self.A = np.ascontiguousarray(A.reshape(T, -1, basis.k))

    def residual(self, theta):
        return self.r0 - (self.A @ theta[..., None])[..., 0]

    def compressed(self):
        """``(Lt (T, k, k), rhs (T, k), const)`` with ``|r(theta)|^2 = sum_t |Lt_t theta_t - rhs_t|^2 + const``
        (``Lt = chol(A^T A)^T``): the same objective with ``k`` instead of ``2J`` residuals per frame."""
        A = self.A
        H = np.swapaxes(A, 1, 2) @ A
        k = H.shape[-1]
        # a frame with fewer than 2 visible joints has a (near) singular block: a tiny ridge
        H = H + (1e-10 * np.trace(H, axis1=1, axis2=2).mean() + 1e-300) * np.eye(k)
        b = np.einsum("tik,ti->tk", A, self.r0)
        L = np.linalg.cholesky(H)
        rhs = np.linalg.solve(L, b[..., None])[..., 0]
        const = float((self.r0 ** 2).sum() - (rhs ** 2).sum())
        return np.swapaxes(L, 1, 2), rhs, const


class BoneLengths:
    """Bone lengths of ``Q_0 + theta Q`` and their derivatives, vectorised over frames."""

    def __init__(self, basis: _basis.PoseBasis, skeleton: Skeleton, relative: bool):
        P = np.array([p for p, _ in skeleton.bones])
        C = np.array([c for _, c in skeleton.bones])
        self.Bm = basis.mean[C] - basis.mean[P]                                 # (b, 3)
        self.BQ = basis.components[:, C] - basis.components[:, P]               # (k, b, 3)
        L0 = np.linalg.norm(self.Bm, axis=-1)
        # relative variance (Sec. 4.1.4): Var(b_i) / mean(b_i)^2, with the basis mean pose's lengths
        # as the (fixed) normalisers, rescaled by their mean square so beta keeps its unit.
        self.w = (np.mean(L0 ** 2) / np.maximum(L0 ** 2, 1e-12)) if relative else np.ones_like(L0)

    def lengths(self, theta):
        V = self.Bm + (theta @ self.BQ.reshape(self.BQ.shape[0], -1)).reshape((-1,) + self.Bm.shape)
        L = np.linalg.norm(V, axis=-1)
        return V, np.maximum(L, 1e-12)


def prior_weights(basis: _basis.PoseBasis, prior: float, T: int) -> np.ndarray:
    """``(k,)`` weights of the coefficient prior ``sum_l w_l theta_l^2`` per frame: ``prior / (T lambda_l)``."""
    if prior <= 0:
        return np.zeros(basis.k)
    return prior / (T * basis.explained_variance)


def _coefficients_np(lin: LinearResidual, bones: BoneLengths, theta, beta: float, max_iter: int = 30,
                     prior_w: np.ndarray | None = None):
    """Levenberg-Marquardt for the non-periodic coefficient step (Eq. 4.22; with ``prior_w`` (k,) the
    coefficient prior ``sum_t sum_l prior_w_l theta_tl^2`` too), see module docstring."""
    T, k = theta.shape
    A = lin.A
    At = np.swapaxes(A, 1, 2)
    AtA = At @ A                                                                # (T, k, k)
    pw = np.zeros(k) if prior_w is None else np.asarray(prior_w, dtype=np.float64)
    AtA = AtA + np.diag(pw)[None]                                               # the prior's Hessian
    BQb = np.swapaxes(bones.BQ, 0, 1)                                           # (b, k, 3)
    c2 = beta * bones.w / T                                                     # (b,) residual weights^2

    def cost(th):
        r = lin.residual(th)
        f = float((r ** 2).sum() + (pw * th ** 2).sum())
        if beta <= 0:
            return f, r, None, None
        V, L = bones.lengths(th)
        dev = L - L.mean(0)
        return f + float((c2 * dev ** 2).sum()), r, (V, L), dev

    f, r, VL, dev = cost(theta)
    lam = 1e-6 * float(np.trace(AtA, axis1=1, axis2=2).mean() / k + 1e-300)
    eye = np.eye(k)
    for _ in range(max_iter):
        grad = -(At @ r[..., None])[..., 0] + pw * theta                        # (T, k)
        B = AtA.copy()
        if beta > 0:
            V, L = VL
            g = (V[:, :, None, :] * BQb[None]).sum(-1) / L[..., None]           # (T, b, k) d b_i / d theta
            gT = np.swapaxes(g, 1, 2)                                           # (T, k, b)
            B += (gT * c2) @ g
            grad += (gT @ (c2 * dev)[..., None])[..., 0]
            U = gT * np.sqrt(c2 / T)                                            # (T, k, b)
            Uf = U.reshape(-1, U.shape[-1])
        improved = False
        while lam < 1e12:
            Binv = np.linalg.inv(B + lam * eye)
            z = -(Binv @ grad[..., None])[..., 0]
            if beta > 0:
                # Woodbury: (B - U U^T)^-1 v = B^-1 v + B^-1 U (I - U^T B^-1 U)^-1 U^T B^-1 v
                Y = Binv @ U                                                    # (T, k, b)
                S = np.eye(U.shape[-1]) - Uf.T @ Y.reshape(-1, U.shape[-1])
                z = z + Y @ np.linalg.solve(S, Uf.T @ z.ravel())
            new = theta + z
            fn, rn, VLn, devn = cost(new)
            if fn <= f:
                rel = (f - fn) / max(f, 1e-300)
                theta, f, r, VL, dev = new, fn, rn, VLn, devn
                lam = max(lam / 10, 1e-12)
                improved = True
                break
            lam *= 10
        if not improved or rel < 1e-10:
            break
    return theta, f


def start_from_poses(W, m, basis, poses, gamma):
    """``(theta, K)``: the basis coefficients of ``poses`` (T, J, 3; Y up, turned into the canonical
    frame) and the cameras of the basis's poses of them for the (normalised) 2D ``W``."""
    theta = basis.coefficients(poses)
    K, _ = estimate_weak_perspective(W, basis.poses(theta), m, gamma=gamma)
    return theta, K


def alternate_per_frame(W, m, basis, bones, beta, gamma, iterations, tol, spread, verbose=False, prior=0.0,
                        start=None):
    """Algorithm 1 with the non-periodic coefficient step (coefficient prior weight ``prior``, m^2),
    from ``start = (theta, K)`` or the mean pose; returns ``(theta, K, history, objective)``."""
    if start is None:
        theta = np.zeros((W.shape[0], basis.k))
        K, _ = estimate_weak_perspective(W, basis.mean, m, gamma=gamma)        # mean-pose start (Sec. 4.1.5)
    else:
        theta, K = start
    history = [reprojection_rms(W, m, basis.poses(theta), K) * spread]
    objective: list[float] = []

    pw = prior_weights(basis, prior, W.shape[0])

    def coefficient_step(K):
        nonlocal theta
        theta, f = _coefficients_np(LinearResidual(W, m, K, basis), bones, theta, beta, prior_w=pw)
        objective.append(f)
        return basis.poses(theta)

    _, K, steps = alternate(W, m, K, coefficient_step, gamma=gamma, iterations=iterations, tol=tol, spread=spread,
                            label="pca", verbose=verbose)
    return theta, K, history + steps, objective


def check_basis_args(iterations, tol):
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise InputError(f"iterations must be a positive integer, got {iterations!r}")
    if not tol >= 0:
        raise InputError(f"tol must be >= 0, got {tol!r}")


# ----------------------------------------------------------------------------- non-periodic
@single_blas_thread
def reconstruct_pca(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                     basis: _basis.PoseBasis | str | None = None, beta: float = 3.0, gamma: float = 0.3,
                     relative_variance: bool = False, k: int | None = None, iterations: int = 20,
                     tol: float = 1e-3, prior: float | None = None, init: str = "auto",
                     verbose: bool = False) -> Reconstruction:
    """Reconstruct a 3D sequence from 2D keypoints: per-frame basis coefficients with the
    bone-length variance regulariser (thesis Sec. 4.1.4, Eqs. 4.20-4.22, Algorithm 1).

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels, ``T >= 2``.
        skeleton: the keypoints' joint set; must be the basis's.
        confidence: ``(T, J)`` in [0, 1]; 0 = missing joint (drops out of the objective).
        basis: a :class:`~monocap.methods.pca.basis.PoseBasis`, a file from ``monocap basis fit`` or a
            shipped name (``'walk'``, ``'run'``, ``'jump'``).
        beta: weight of ``r_B = beta sum_i Var(b_i)`` (Eq. 4.21) against the mean per-frame squared
            reprojection error in metres (residual / camera scale); 0 = unregularised.
        gamma: camera flip regulariser (Eq. 4.12) of the camera step, 0 = off.  0.3 was chosen on
            other subjects' walks (leave-one-subject-out bases, subject 35 excluded, one walk each of
            24 subjects, k = 6): PA-MPJPE clean 41.2 -> 40.0, 5 % noise 45.3 -> 42.1, 20 % noise
            68.9 -> 63.8 mm against gamma = 0 (1.0 breaks down at 20 %: 87.8).  The periodic model
            keeps 0: there the gain at 20 % noise changed sign from one gamma to the next.
        relative_variance: use ``Var(b_i) / mean(b_i)^2`` (Sec. 4.1.4; normalised by the basis
            mean pose's bone lengths) instead of ``Var(b_i)``.
        k: use only the first ``k`` base poses of the basis (default: all; Sec. 4.1.6.3).
        prior: weight (m^2) of the Gaussian prior on the coefficients, ``prior * mean_t sum_l
            theta_tl^2 / lambda_l`` added to Eq. 4.22 (not in the thesis); default the basis's own
            (``basis.prior``: 1e-4 for ``walk-wide``, 0 for the thesis's bases); 0 = none.
        init: the start (module docstring): ``"mean"`` (the thesis), ``"kcs"`` or ``"auto"`` (``"kcs"``
            where the prior used is > 0, else ``"mean"``).
        iterations: maximum camera/coefficient alternations.
        tol: stop when the relative change of the reprojection error over one alternation is
            below this.
    Returns:
        :class:`Reconstruction`: root-relative poses (metres, the basis's canonical frame),
        per-frame cameras in input pixels; diagnostics ``reprojection_px`` (RMS px after every
        step: initial camera step, then coefficient and camera steps alternating),
        ``coefficients`` (T x k), ``objective`` per coefficient step, ``iterations``, ``init`` (the
        start used), ``runtime_s``.

    Example:
        >>> from monocap.data import demo_walk
        >>> from monocap.methods.pca.basis import fit_basis
        >>> from monocap.simulate import simulate_observations
        >>> P, sk = demo_walk()
        >>> obs = simulate_observations(P, sk, seed=0)
        >>> rec = reconstruct_pca(obs.keypoints_2d, sk, basis=fit_basis([P], sk, 6))
        >>> rec.poses_3d.shape
        (90, 17, 3)
    """
    t_start = time.perf_counter()
    basis, W, m, mu, spread = prepare(keypoints_2d, skeleton, confidence, basis, k)
    check_basis_args(iterations, tol)
    if not beta >= 0:
        raise InputError(f"beta must be >= 0, got {beta!r}")
    if prior is not None:
        basis = basis.with_prior(prior)                 # PoseBasis checks the weight and the variances
    prior_used = basis.prior
    if init not in INITS:
        raise InputError(f"init must be one of {', '.join(INITS)}, got {init!r}")
    init_used = ("kcs" if prior_used > 0 else "mean") if init == "auto" else init
    start = None
    if init_used == "kcs":
        rest = None if skeleton.rest_pose is not None else basis.mean
        kcs = reconstruct_kcs(keypoints_2d, skeleton, confidence, initial_pose=rest)
        start = start_from_poses(W, m, basis, kcs.poses_3d, gamma)
    bones = BoneLengths(basis, skeleton, relative_variance)
    theta, K, history, objective = alternate_per_frame(W, m, basis, bones, beta, gamma, iterations, tol, spread, verbose,
                                                       prior=prior_used, start=start)
    X = basis.poses(theta)
    it = len(objective)
    t = image_translations(W, m, X, K)
    diag = {"method": "pca", "unobserved_joints": unobserved_joints(m, skeleton), "reprojection_px": history, "objective": objective, "iterations": it,
            "coefficients": theta.tolist(), "init": init_used, "runtime_s": time.perf_counter() - t_start,
            "camera_flip": "estimate_weak_perspective gamma (central differences, batched)",
            "options": {"beta": beta, "gamma": gamma, "relative_variance": relative_variance,
                        "iterations": iterations, "tol": tol, "k": basis.k, "prior": prior_used, "init": init}}
    return Reconstruction(poses_3d=X, cameras=K * spread, translations=t * spread + mu, skeleton=skeleton,
                          diagnostics=diag)
