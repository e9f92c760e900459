"""Temporal refinement of per-frame lifts (RepNet) with the Chapter 4 sequence constraints.

Beyond the thesis: Sec. 5.8.1 notes that the sequence methods of Chapter 4 are smoother and more
robust to outliers than a single-frame network.  This module takes the network's per-frame poses
and cameras as the starting point and refines the whole sequence at once.

Camera frame (Sec. 3.2 weak perspective with the rotation folded into the pose): a pose ``Xc_t``
``(J, 3)`` root-relative in camera coordinates projects as ``s_t * Xc_t[:, :2] + c_t``.  Minimised
over all ``Xc_t``, ``s_t``, ``c_t`` and the sequence's bone lengths ``L`` (a full-sequence
L-BFGS (scipy) with the gradient in closed form; residuals in metres, i.e. pixels divided by the mean scale):

* reprojection: ``sum_tj m_tj ||s_t Xc_tj[:2] + c_t - W_tj||^2 / s^2`` (the data term of Eq. 4.47);
* bone-length constancy ``w_bone * sum_tb (|b_tb| - L_b)^2`` -- Prop. 1 / the KCS ``diag(Psi)``
  constancy that the nuclear norm of Sec. 4.2 relaxes, and the bone-length variance regulariser
  of Eq. 4.21;
* smooth motion ``w_accel * sum ||Xc_{t+1} - 2 Xc_t + Xc_{t-1}||^2`` (Sec. 4.1.3's smoothness);
* smooth cameras ``w_camera * sum ((log s)'' ^2 + ||c''||^2 / s^2)``;
* a pull towards the network's pose ``w_prior * sum ||Xc_t - Xc_t^net||^2``, which keeps the depth
  the network chose where the 2D does not decide it.

The weights were chosen on Human3.6M S1 (Walking, Directions; never S9/S11): with the
reprojection term at full weight, refining *worsened* PA-MPJPE (71.9 -> 74.8 mm): pulling the
poses onto the noisy Stacked-Hourglass 2D undoes what the network learned about plausible poses
from the same 2D.  The defaults therefore keep only a weak tie to the 2D (``w_data = 0.03``) and
let the network's poses, bone-length constancy and smoothness decide (71.9 -> 68.7 mm, acceleration
error 58.5 -> 15.3 mm/frame^2 on that set).

Before the optimisation a two-state Viterbi pass per sequence picks, for every frame, the network's
pose or its depth mirror (``z -> -z``, which reprojects identically and which the KCS critic cannot
tell apart, Psi being reflection-invariant) so that consecutive frames agree; an isolated mirrored
frame is flipped back, a consistently mirrored stretch is kept (nothing in the 2D says otherwise).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .camera import camera_rotation, camera_scale
from .errors import InputError
from .methods.base import Reconstruction, check_observations, single_blas_thread
from .methods.common import second_difference as _second_diff
from .methods.common import second_difference_adjoint as _second_diff_adjoint
from .skeleton import Skeleton

__all__ = ["RefineConfig", "PERSON_FIT", "fit_person", "person_fit_config", "refine_sequence", "mirror_viterbi"]


@dataclass
class RefineConfig:
    """Weights of :func:`refine_sequence` (chosen on Human3.6M training subjects, see docs/bench_refine.md)."""

    w_data: float = 0.03
    w_bone: float = 10.0
    w_accel: float = 3.0
    w_camera: float = 1.0
    w_prior: float = 1.0
    mirror: bool = True
    mirror_cost: float = 0.02      # m^2: price of flipping a frame the network did not flip
    iterations: int = 200


#: Weights for fitting a sequence method's result (Sec. 4.1 pose-basis NRSfM) to a person it was not
#: trained on, for clean 2D (:func:`person_fit_config` lowers ``w_data`` with the 2D's noise): a strong
#: tie to the 2D (``w_data`` 30, against 0.03 for the noisy per-frame RepNet lifts), a weak pull to
#: the basis poses (``w_prior`` 0.1), the person's own bone lengths ``L`` held constant over the
#: sequence, no mirror pass.  A 6-component basis cannot represent a walker it never saw (projecting
#: an unseen subject's true poses onto the leave-one-subject-out basis leaves 32.8 mm PA-MPJPE on the
#: CMU walks); this fit keeps the basis where the 2D does not decide (depth) and the 2D where it
#: does.  Chosen on CMU subjects 02, 07, 08, 133 (`monocap bench unseen` reports every subject), then
#: ``w_data`` 10 -> 30 (2026-12-18): near the image plane a bone's depth sqrt(L^2 - l^2) turns a
#: millimetre of image-plane misfit into centimetres, so clean 2D deserves a tighter tie.  Measured on the
#: first walk of the 24 CMU subjects other than 35, camera paths 0 and 1, split by subject into two halves
#: (alternate subjects), PA-MPJPE walk-wide + fit, halves / all: clean w_data 3 22.64 / 20.11 / 21.38, 10
#: 22.04 / 19.44 / 20.74, 20 21.74 / 19.07 / 20.41, 30 21.58 / 18.89 / 20.23, 50 21.49 / 18.70 / 20.10 (but
#: 42.64 worst at 500 iterations instead of 39.74: the L-BFGS no longer settles), 100 22.37 / 18.62 / 20.49;
#: 10 % missing 10 -> 30: 21.25 -> 20.76; KCS + fit clean 26.05 -> 25.89 (w_bone 30 or 100, w_accel 1 or
#: 10, w_prior 0.03 or 0.3 instead: no better than 0.1 mm, mostly worse); k=6 + fit 27.45 -> 27.32, periodic
#: + fit 29.12 -> 28.89.  Worse on subject 35 (every 3rd walk, paths 0 and 1): k=6 + fit 17.15 -> 18.16, periodic +
#: fit 18.91 -> 21.16, where walk-wide + fit 14.33 -> 14.07, KCS + fit 17.57 -> 17.36.  Noisy 2D is unaffected: the
#: weight there is set by :data:`PERSON_FIT_W_AT_REF` (below 30 from a noise of 1.9 mm on).
PERSON_FIT = RefineConfig(w_data=30.0, w_prior=0.1, mirror=False)
#: :func:`person_fit_config`: ``w_data = min(PERSON_FIT.w_data, PERSON_FIT_W_AT_REF * (ref / sigma)^2)``,
#: sigma the 2D noise in metres (a Gaussian likelihood's weight is 1 / sigma^2).  On subjects 02, 07,
#: 08, 133 with 5 % noise (sigma 12-31 mm) the best constant weight was 0.3-1 (w 10: worse than no
#: fit at all), on clean 2D (sigma ~ 1 mm) 10 (30 since 2026-12-18, above).
PERSON_FIT_W_AT_REF = 0.5
PERSON_FIT_SIGMA_REF_M = 0.015


def mirror_viterbi(Xc: np.ndarray, flip_cost: float = 0.02) -> np.ndarray:
    """Per frame: keep (False) or depth-mirror (True) the root-relative camera-frame pose ``(T, J, 3)``
    so that consecutive poses are close; each flip costs ``flip_cost`` (m^2, summed over joints)."""
    T = len(Xc)
    M = Xc * np.array([1.0, 1.0, -1.0])
    states = np.stack([Xc, M], 1)                               # (T, 2, J, 3)
    # transition cost between state a at t-1 and b at t
    d = ((states[1:, None] - states[:-1, :, None]) ** 2).sum((-1, -2))   # (T-1, 2[a], 2[b])
    unary = np.array([0.0, flip_cost])
    cost = unary.copy()
    back = np.zeros((T, 2), dtype=np.int64)
    for t in range(1, T):
        tot = cost[:, None] + d[t - 1]
        back[t] = tot.argmin(0)
        cost = tot.min(0) + unary
    path = np.zeros(T, dtype=np.int64)
    path[-1] = int(cost.argmin())
    for t in range(T - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path.astype(bool)


class _Energy:
    """The refinement energy (module doc) and its gradient in closed form, over the packed vector
    ``[X (T*J*3), log s (T), c (T*2), L (bones)]``; callable as ``e, grad = energy(x)``."""

    def __init__(self, W, m, X0, child, par, root, s_mean, cfg):
        self.W, self.m, self.X0, self.child, self.par, self.root = W, m, X0, child, par, root
        self.k_rep = cfg.w_data / s_mean ** 2
        self.s_mean, self.cfg = s_mean, cfg
        self.T, self.J = X0.shape[:2]
        self.norm = 1.0 / float(max(m.sum(), 1.0))
        self.C = np.zeros((len(child), self.J))         # bones x joints incidence: v_b = X_child - X_parent
        self.C[np.arange(len(child)), child] = 1.0
        self.C[np.arange(len(child)), par] = -1.0

    def unpack(self, x):
        T, J = self.T, self.J
        a, b, c = T * J * 3, T * J * 3 + T, T * J * 3 + 3 * T
        return x[:a].reshape(T, J, 3), x[a:b], x[b:c].reshape(T, 2), x[c:]

    def __call__(self, x):
        cfg, T = self.cfg, self.T
        X, logs, c, L = self.unpack(x)
        Xr = X - X[:, self.root:self.root + 1]
        s = np.exp(logs)
        gXr = np.zeros_like(Xr)
        # reprojection (Eq. 4.47's data term), px^2 / mean scale^2
        r = s[:, None, None] * Xr[..., :2] + c[:, None] - self.W
        mr = self.m[..., None] * r
        e = self.k_rep * float((mr * r).sum())
        gXr[..., :2] += 2 * self.k_rep * mr * s[:, None, None]
        g_logs = 2 * self.k_rep * (mr * Xr[..., :2]).sum((1, 2)) * s
        g_c = 2 * self.k_rep * mr.sum(1)
        # bone-length constancy
        v = self.C @ Xr
        blen = np.sqrt((v ** 2).sum(-1) + 1e-12)
        d = blen - L
        e += cfg.w_bone * float((d ** 2).sum())
        gv = 2 * cfg.w_bone * (d / blen)[..., None] * v
        gXr += self.C.T @ gv
        g_L = -2 * cfg.w_bone * d.sum(0)
        # smooth motion and cameras
        A = _second_diff(Xr)
        e += cfg.w_accel * float((A ** 2).sum())
        gXr += 2 * cfg.w_accel * _second_diff_adjoint(A, T)
        As, Ac = _second_diff(logs), _second_diff(c)
        e += cfg.w_camera * (float((As ** 2).sum()) + float((Ac ** 2).sum()) / self.s_mean ** 2)
        g_logs += 2 * cfg.w_camera * _second_diff_adjoint(As, T)
        g_c += 2 * cfg.w_camera * _second_diff_adjoint(Ac, T) / self.s_mean ** 2
        # stay near the network's poses
        D = Xr - self.X0
        e += cfg.w_prior * float((D ** 2).sum())
        gXr += 2 * cfg.w_prior * D
        gX = gXr.copy()
        gX[:, self.root] -= gXr.sum(1)          # Xr = X - X[root]
        grad = np.concatenate([gX.reshape(-1), g_logs, g_c.reshape(-1), g_L])
        return e * self.norm, grad * self.norm


@single_blas_thread                 # small matrices: BLAS threads only contend (9.3 s vs 1.9 s, 90 frames)
def refine_sequence(keypoints_2d, skeleton: Skeleton, initial: Reconstruction, confidence=None,
                    config: RefineConfig | None = None) -> Reconstruction:
    """Refine per-frame poses and cameras ``initial`` of one sequence ``(T, J, 2)`` (see module doc).

    Returns a :class:`Reconstruction` whose ``poses_3d`` are root-relative camera-frame poses and
    whose ``cameras`` are ``s_t [I_2 | 0]``, so ``reprojection()`` is the refined projection.
    """
    cfg = config or RefineConfig()
    t0 = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence, min_frames=1, allow_unobserved=True)
    if initial.skeleton.joints != skeleton.joints or initial.poses_3d.shape[:2] != W.shape[:2]:
        raise InputError(f"refine: initial reconstruction has {initial.poses_3d.shape[:2]} frames x joints on "
                         f"{initial.skeleton.name!r}, the 2D {W.shape[:2]} on {skeleton.name!r}")
    R = camera_rotation(initial.cameras)
    s0 = camera_scale(initial.cameras)
    Xc0 = initial.poses_3d @ np.swapaxes(R, -1, -2)
    Xc0 = Xc0 - Xc0[:, skeleton.root:skeleton.root + 1]
    flips = mirror_viterbi(Xc0, cfg.mirror_cost) if cfg.mirror and len(Xc0) > 1 else np.zeros(len(Xc0), bool)
    Xc0 = np.where(flips[:, None, None], Xc0 * np.array([1.0, 1.0, -1.0]), Xc0)
    c0 = np.asarray(initial.translations, dtype=np.float64)
    T = len(W)
    if T < 3 or cfg.iterations <= 0:
        return Reconstruction(Xc0, s0[:, None, None] * np.eye(2, 3), c0, skeleton,
                              {"method": "refined", "mirrored_frames": int(flips.sum()), "refine_s": 0.0})

    s_mean = float(np.median(s0))
    child = np.array([j for j, p in enumerate(skeleton.parents) if p >= 0])
    par = np.array([p for p in skeleton.parents if p >= 0])
    L0 = np.median(np.linalg.norm(Xc0[:, child] - Xc0[:, par], axis=-1), axis=0)
    energy_grad = _Energy(W, m, Xc0, child, par, skeleton.root, s_mean, cfg)
    from scipy.optimize import minimize
    x0 = np.concatenate([Xc0.reshape(-1), np.log(s0), c0.reshape(-1), L0])
    e_start = energy_grad(x0)[0]
    opt = minimize(energy_grad, x0, jac=True, method="L-BFGS-B",
                   options={"maxiter": cfg.iterations, "maxcor": 20, "ftol": 1e-12, "gtol": 1e-9})
    e_end = float(opt.fun)
    X, logs, cc, _ = energy_grad.unpack(opt.x)
    Xr = X - X[:, skeleton.root:skeleton.root + 1]
    s = np.exp(logs)
    K = s[:, None, None] * np.eye(2, 3)
    rec = Reconstruction(Xr, K, cc, skeleton, {"method": "refined", "mirrored_frames": int(flips.sum()),
                                               "energy": [e_start, e_end], "refine_s": time.perf_counter() - t0})
    err = np.linalg.norm(rec.reprojection() - W, axis=-1)
    rec.diagnostics["reprojection_px"] = [float((err * (m > 0)).sum() / max((m > 0).sum(), 1))]
    return rec


def person_fit_config(keypoints_2d, confidence, scale_px_per_m: float) -> RefineConfig:
    """:data:`PERSON_FIT` with its 2D weight set from the noise of ``keypoints_2d`` ``(T, J, 2)``
    (px; :func:`monocap.methods.common.estimate_noise_px`, from second temporal differences) at
    ``scale_px_per_m`` (the camera scale, px per metre)."""
    from dataclasses import replace
    from .methods.common import estimate_noise_px
    W = np.asarray(keypoints_2d, dtype=np.float64)
    m = np.ones(W.shape[:2]) if confidence is None else np.asarray(confidence, dtype=np.float64)
    sigma = estimate_noise_px(np.nan_to_num(W), m * np.isfinite(W).all(-1)) / max(float(scale_px_per_m), 1e-12)
    w = PERSON_FIT.w_data if sigma <= 0 else min(PERSON_FIT.w_data,
                                                 PERSON_FIT_W_AT_REF * (PERSON_FIT_SIGMA_REF_M / sigma) ** 2)
    return replace(PERSON_FIT, w_data=float(w))


def fit_person(keypoints_2d, skeleton: Skeleton, initial: Reconstruction, confidence=None) -> Reconstruction:
    """A sequence method's result ``initial`` fitted to the person of ``keypoints_2d`` ``(T, J, 2)``:
    :func:`refine_sequence` with :func:`person_fit_config` (their own constant bone lengths, a tie to
    the 2D as strong as its noise allows, a weak pull to ``initial``'s poses).  The weight used is in
    ``diagnostics["person_fit_w_data"]``."""
    cfg = person_fit_config(keypoints_2d, confidence, float(np.median(camera_scale(initial.cameras))))
    rec = refine_sequence(keypoints_2d, skeleton, initial, confidence, cfg)
    rec.diagnostics["person_fit_w_data"] = cfg.w_data
    return rec
