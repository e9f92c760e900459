"""Kinematic Chain Space NRSfM (thesis Sec. 4.2, Algorithm 2, Eqs. 4.27-4.53).

Learning-free 3D reconstruction of any kinematic chain from a monocular 2D sequence.

Model (Eq. 4.31, rows form): ``X_t = X_0 + dX_t``, bones ``B_t = C^T X_t`` (Eq. 4.35), the
observation ``W_t = X_t K_t^T + t_t`` with a weak-perspective camera ``K_t`` per frame.
Algorithm 2 alternates

1. **shape step** (Eq. 4.47): ``min 1/2 ||reprojection||^2 + lam ||dB-hat||_*`` over the tree-bone
   deformations, by proximal gradient (FISTA) whose proximal map is the singular value
   thresholding of Eq. 4.48-4.49 (Cai et al. 2010, thesis ref. [12]).  ``dB-hat`` has one row per
   frame and the ``3 b`` bone coordinates as columns.  ``lam`` grows with the 2D noise, which is
   estimated from the data (:func:`estimate_noise_px`), and so does a temporal second-difference
   penalty on ``dB-hat`` (``noise_smooth``; negligible on clean input).  Extra rigid links of the
   skeleton (Sec. 4.2.6.3) add a soft length-constancy term here.
2. **bone step** (Prop. 1, the constraint that the nuclear norm relaxes): ``diag(Psi)``
   (Eq. 4.37) is held (softly) constant over time.  Each bone keeps its image-plane part and gets
   the depth that restores its sequence length; the depth's sign is chosen per bone by a
   Viterbi pass that makes the depth trajectory smooth (a bone crosses the image plane rather
   than bouncing off it), anchored on the current estimate.  The observed image-plane lengths
   that bound the sequence length from below are first corrected for the estimated noise.
3. **camera step** (Eq. 4.50-4.53): per frame, the weak-perspective camera that best explains the
   2D given the current pose (:func:`monocap.camera.estimate_weak_perspective`).

Before step 1, noisy 2D is smoothed over time, each joint with the Gaussian whose width Stein's unbiased
risk estimate picks (:func:`monocap.filters.gaussian_sure`; ``denoise``, monocap's addition; clean input
is left as it is).

Step 2 is monocap's addition.  Without it (``bone_step=False``, the literal Algorithm 2) no
update moves a joint along the viewing ray: the data term only constrains the image-plane
components of each frame, and the SVT of a matrix built from those gradients stays in those
planes, so depth comes only from ``X_0`` rotated by the camera; the benchmark shows that
variant landing on the "mean-pose depth" baseline, as expected.  The thesis's printed
Prop. 1 ("||B||_* = trace(sqrt(Psi)) is constant") does not hold in general (trace(Psi) is
constant, the sum of singular values is not), which is another reason to enforce the
bone lengths themselves.
"""
from __future__ import annotations

import functools
import itertools
import time
from dataclasses import dataclass

import numpy as np

from ..camera import camera_rotation, camera_scale, estimate_weak_perspective
from ..skeleton import Skeleton
from ..errors import InputError
from ..filters import gaussian_sure
from ..options import count, non_negative, option
from .base import Reconstruction, check_observations, single_blas_thread, unobserved_joints
from .common import (estimate_noise_px, initial_cameras, normalise_2d, reprojection_rms, second_difference,
                     second_difference_adjoint, svt)

__all__ = ["KCSOptions", "reconstruct_kcs"]


@dataclass(frozen=True)
class KCSOptions:
    """The options of :func:`reconstruct_kcs` a user sets (``monocap reconstruct --method kcs``);
    the others keep the function's defaults."""
    lam: float = option(0.05, "nuclear-norm weight", type=non_negative)
    iterations: int = option(22, "camera/shape alternations (the iterate whose bone lengths vary least is kept)", type=count)
    gamma: float = option(0.3, "camera flip regulariser, Eq. 4.12 (0 = off, as in Algorithm 2; with a varying image scale only in the first camera fit)", type=non_negative)
    length_slack: float = option(0.2, "softness of the bone-length constraint", type=non_negative)
    knee_weight: float = option(1.0, "weight of 'knees and elbows do not bend backwards' (and 'the shoulders face the way the hips do') in the depth signs (0 = off)",
                                type=non_negative)
    camera_regime: str = option("auto", "is the person's image scale constant (e.g. far away) or varying",
                                choices=("auto", "constant", "varying"))
    bone_step: bool = option(True, "literal Algorithm 2 (no bone-length step)", flag="--no-bone-step")
    denoise: bool = option(True, "no temporal smoothing of noisy 2D (width chosen by SURE; none on clean 2D)",
                           flag="--no-denoise")
    noise_slack: bool = option(True, "keep the bone-length slack fixed instead of raising it with the estimated 2D noise",
                               flag="--no-noise-slack")


@single_blas_thread
def reconstruct_kcs(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                    initial_pose: np.ndarray | None = None, lam: float = 0.05, noise_lam: float = 20.0,
                    iterations: int = 22, svt_iterations: int = 20, bone_step: bool = True,
                    length_slack: float = 0.2, sign_prior: float = 0.01, knee_weight: float = 1.0,
                    camera_regime: str = "auto",
                    extra_weight: float = 0.2, gamma: float = 0.3, noise_smooth: float = 2000.0, tol: float = 0.0,
                    denoise: bool = True, noise_slack: bool = True, keep_best: int | None = 6,
                    verbose: bool = False) -> Reconstruction:
    """Reconstruct a 3D sequence from 2D keypoints with the KCS method (Algorithm 2).

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels (any unit), ``T >= 2``.
        skeleton: the kinematic chain; its ``rest_pose`` is the initial configuration ``X_0``/``B_0``
            unless ``initial_pose`` is given.
        confidence: ``(T, J)`` in [0, 1]; 0 marks a missing joint, which drops out of the
            objective (its position is filled by the low-rank model and the bone lengths).
        initial_pose: ``(J, 3)`` metres, overrides the skeleton's rest pose.
        lam: weight of the nuclear norm relative to the reprojection error (2D normalised to unit
            RMS spread); larger = closer to the initial configuration.
        noise_lam: added to ``lam`` per unit of the estimated 2D noise (normalised units, see
            :func:`estimate_noise_px`), so noisy input is smoothed more; 0 = fixed ``lam``.
        iterations: outer camera/shape alternations (Algorithm 2 ``while``).  The depth signs keep
            improving long after the reprojection error has settled (depth does not move the 2D), so
            the default runs 22 (1000 frames in 1.7-1.9 s on one core; 24 took up to 2.0 s on this
            shared machine) instead of stopping on the reprojection (``tol``); first walk of each of
            the 24 CMU subjects other than 35, camera paths 0 and 1, PA-MPJPE, clean / 10 % missing /
            5 % noise, ``gamma`` 0: 10 iterations with the reprojection stop 26.69 / 30.70 / 38.78 mm,
            18 without it and ``keep_best`` 25.04 / 30.21 / 38.45, 24 24.19 / 30.12 / 38.55, 26 24.07 /
            30.00 / 38.57, 40 23.35 / 29.92 / 38.67; with ``gamma`` 0.3: 22 22.83 / 26.44 / 39.09, 24
            22.67 / 26.74 / 39.19.
            Fewer proximal steps per shape step for more alternations cost at noise and missing joints
            (30 x 10 steps: 24.65 / 33.16 / 44.94).
        svt_iterations: proximal-gradient (SVT) steps per shape step.
        bone_step: enforce constant bone lengths (see module docstring); ``False`` = literal
            Algorithm 2.
        length_slack: bone step, weight of the current depth against exact bone lengths;
            0 = exact lengths.
        sign_prior: bone step, weight of the current depth sign against temporal smoothness of
            the depth when choosing each bone's depth sign.
        knee_weight: bone step, weight of "a knee or elbow does not bend backwards" when choosing the
            limbs' depth signs (:func:`_knee_signs`; skeletons without knees are unaffected), and of
            "the shoulder line does not face the other way from the hip line" for the hips' and the
            shoulders' (:func:`_twist_signs`); 0 = off.  Applied in the ``"constant"`` camera regime only.
        camera_regime: ``"constant"`` (the person's image scale is constant: scales are smoothed
            over 30 frames and ``length_slack`` is used as given), ``"varying"`` (perspective
            camera, person moving in depth: scales smoothed over 2 frames, 10 x ``length_slack``),
            or ``"auto"``: decided from the first camera fit (:func:`scale_regime`).
        extra_weight: weight of the length constancy of the skeleton's ``extra_bones`` (rigid
            links outside the tree, Sec. 4.2.6.3; their length need not be known).
        gamma: camera flip regulariser (Eq. 4.12; the cameras of neighbouring frames stay close), 0 =
            off (Algorithm 2's camera step).  Chosen on the first walks of the 24 CMU subjects other than
            35, paths 0 and 1, clean / 10 % missing / 5 % noise (at 24 iterations): 0: 24.19 / 30.12 / 38.55
            mm, 0.1: 23.14 / - / 38.62, 0.3: 22.67 / 26.74 / 39.19, 0.5: 22.84 / - / 39.05, 1: 22.94 / - /
            39.08; checked on their second walks, paths 2 and 3 (the 11 subjects with two): 0 -> 0.3 28.08 -> 27.41,
            34.54 -> 31.00, 44.51 -> 43.89.  In the ``"varying"`` camera regime only the initial camera
            fit uses it (see the camera step).
        noise_smooth: shape step, weight of a temporal second-difference penalty on the bone
            deformations per unit of ``(estimated noise / 2D spread)^2``, so it is negligible on
            clean input (noise ~0.1 px) and about 1 (the data term's scale) at 5 % noise; 0 = off.
        tol: stop when the relative change of the reprojection error is below this (0 = run every
            iteration, the default: see ``iterations``).
        keep_best: with the bone step, return the iterate from this one on whose bone lengths vary
            least over the sequence (mean over bones of std / mean: Prop. 1's constraint, which the
            soft bone step does not meet exactly), not the last; None = the last.  The alternation
            does not settle: depth signs flip back and forth from one iteration to the next, and
            with 10 % missing joints the last of 100 iterations was far worse than the 10th (35.4
            against 30.7 mm, same walks).  Among the criteria tried for choosing the iterate
            (first walks of the 24 subjects, path 0, iterations 6-40), the bone-length variation
            follows the error best (mean within-walk correlation 0.72 clean, 0.44 at 10 % missing;
            the reprojection error -0.08, the objective of Eq. 4.47 0.20, the 3D acceleration 0.15):
            clean 22.54 mm for the 40th iterate -> 21.52 (best iterate, oracle: 20.87).
        noise_slack: divide ``length_slack`` by the bone step's weight of the observed 2D, which falls
            with the estimated noise (``1 / (1 + (sigma / 0.01)^2)``, sigma the 2D noise in the units of
            the initial pose), so that noisy image-plane lengths drive the depths less; clean 2D is all
            but unaffected.
        denoise: first smooth each joint's 2D over time with the Gaussian whose width Stein's unbiased
            risk estimate picks for the estimated noise (:func:`monocap.filters.gaussian_sure`; none on
            clean input), and set the noise-dependent weights above from the geometric mean of the
            noise before and after it.
    Returns:
        :class:`Reconstruction` with root-relative poses in the units of ``X_0`` (metres for the
        built-in mean poses), cameras mapping them to the input pixels, and diagnostics
        ``reprojection_px`` (per step: camera and shape steps alternate, as in Fig. 4.29),
        ``rank`` per shape step, ``noise_px`` (estimated on the input), ``denoise_sigma_frames`` (per joint,
        0 = not smoothed), ``noise_px_used`` (what the weights used: the
        geometric mean of the noise before and after the smoothing; ``noise_px`` without it), ``lam`` (used), ``runtime_s``.  With
        ``denoise``, ``reprojection_px`` is measured against the smoothed 2D.
    """
    t_start = time.perf_counter()
    # a joint never observed keeps the initial pose's bone direction, its depth and length set by the
    # bone step like any other (measured: the demo walk, seed 0, without Spine 20.6 mm on the other 16
    # joints, 17.3 with it; before the seen-length rule 21.5 and 21.1, before the knee rule 29.8 and 29.9)
    W, m = check_observations(keypoints_2d, skeleton, confidence, allow_unobserved=True)
    T, J, _ = W.shape
    if initial_pose is None:
        if skeleton.rest_pose is None:
            raise InputError(f"skeleton {skeleton.name!r} has no rest pose: give one ('rest_pose' in the skeleton "
                             f"JSON, metres) or pass initial_pose")
        X0 = np.asarray(skeleton.rest_pose, dtype=np.float64)
    else:
        X0 = np.asarray(initial_pose, dtype=np.float64)
        if X0.shape != (J, 3) or not np.isfinite(X0).all():
            raise InputError(f"initial_pose: expected a finite ({J}, 3) array, got {X0.shape}")
    root = skeleton.root
    X0 = X0 - X0[root]
    knees, hips = knee_hinges(skeleton, X0), _hip_axis_joints(skeleton)
    elbow_rows = np.array([(u, l) in skeleton.elbow_bones for u, l, _ in knees], dtype=bool)   # (k,)
    twist = _twist_bones(skeleton)
    nt = skeleton.num_tree_bones
    C = skeleton.C[:, :nt]              # (J, b) Eq. 4.35, tree bones
    Dm = skeleton.D[:nt]                # (b, J) Eq. 4.36: bones -> root-relative joints
    D3 = np.kron(Dm, np.eye(3))         # (3b, 3J): rows of bones (T, 3b) @ D3 = rows of joints (T, 3J)
    D3T = np.ascontiguousarray(D3.T)

    noise_in = noise_px = estimate_noise_px(W, m)
    denoise_sigma = [0.0] * J
    if denoise:
        # white 2D noise through the bone step's square root becomes depth error: 0.5 px on a 200 px
        # walker took walk35 from 17.4 to 28.6 mm.  The noise left is correlated in time, which the
        # weights below (set for white noise) do not average out as well: they get the geometric mean of
        # the noise before and after.  Chosen on the first walks of the 24 CMU subjects other than 35,
        # 5 % noise, path 0: not smoothed 44.18 mm; one width for all joints, weights from the noise after
        # 44.04, before 42.57, geometric mean 41.74; a width per joint: 42.77, 42.34, geometric mean 40.59
        W, sigmas, noise_after = gaussian_sure(W, noise_in, mask=m)
        noise_px = float(np.sqrt(noise_in * noise_after))
        denoise_sigma = [float(v) for v in sigmas]
    # Normalise the 2D so that lam and step sizes do not depend on the image resolution.
    Wn, mu, spread = normalise_2d(W, m)
    lam_used = lam + noise_lam * noise_px / spread

    X0, K, tr = initial_cameras(Wn, m, X0, gamma=gamma)
    X = np.broadcast_to(X0, (T, J, 3)).copy()
    history = [reprojection_rms(Wn, m, X, K, tr) * spread]
    ranks: list[int] = []
    both = np.stack([m[:, p] * m[:, c] > 0 for p, c in skeleton.bones[:nt]], 1)   # (T, b) bone observed
    ea = np.array([a for a, _ in skeleton.extra_bones], dtype=int)
    eb = np.array([b for _, b in skeleton.extra_bones], dtype=int)
    rank = 0
    regime = None
    tree_p = np.array([p for p, _ in skeleton.bones[:nt]])
    tree_c = np.array([c for _, c in skeleton.bones[:nt]])
    best: tuple | None = None          # (bone-length variation, iteration, X, K, t) of the iterate kept
    mm = m[..., None]

    X0f = X0.reshape(-1)
    for it in range(iterations):
        # ---- shape step: FISTA on 1/2 ||sqrt(m)(W - X K^T - t)||^2 + lam ||dB||_*  (Eq. 4.47)
        dB = (C.T @ (X - X0)).reshape(T, -1)
        Y, dB_prev, a = dB.copy(), dB.copy(), 1.0
        # Lipschitz constant of the data-term gradient w.r.t. dB: max_t s_t^2 * ||D||_2^2
        L = float((camera_scale(K) ** 2).max() * np.linalg.norm(Dm, 2) ** 2) + 1e-12
        if ea.size:
            # extra rigid links (Sec. 4.2.6.3): their lengths, unknown, are the current medians
            le2 = np.median(((X[:, ea] - X[:, eb]) ** 2).sum(-1), axis=0)          # (e,)
            w_extra = extra_weight * float(np.median(camera_scale(K))) ** 2 / max(float(le2.mean()), 1e-12)
            L += 8.0 * w_extra * float(le2.max()) * np.linalg.norm(Dm, 2) ** 2
        # temporal smoothness of the bone deformations, grown with the estimated 2D noise
        w_s = noise_smooth * (noise_px / spread) ** 2 * float(np.median(camera_scale(K))) ** 2
        L += 16.0 * w_s                 # ||D2^T D2||_2 <= 16
        # the data term's gradient w.r.t. the joints, m (X K^T + t - W) K = m X (K^T K) + m (t - W) K,
        # with the bones -> joints map as one matrix product on the (T, 3b) rows
        KtK = np.swapaxes(K, 1, 2) @ K                                                # (T, 3, 3)
        g0 = ((tr[:, None, :] - Wn) @ K) * mm                                         # (T, J, 3)
        for _ in range(svt_iterations):
            Xy = (X0f + Y @ D3).reshape(T, J, 3)
            gX = (Xy @ KtK) * mm + g0
            if ea.size:
                # gradient of w/4 sum (|x_a - x_b|^2 - l^2)^2, the extra links' length constancy
                d = Xy[:, ea] - Xy[:, eb]
                gd = w_extra * ((d ** 2).sum(-1) - le2)[..., None] * d
                # numpy's stub types ufunc.at's indices as integer arrays only; a tuple index is valid
                np.add.at(gX, (slice(None), ea), gd)        # type: ignore[arg-type]
                np.add.at(gX, (slice(None), eb), -gd)       # type: ignore[arg-type]
            gB = gX.reshape(T, -1) @ D3T
            if w_s > 0 and T >= 3:
                gB = gB + w_s * second_difference_adjoint(second_difference(Y), T)
            dB_new, rank = svt(Y - gB / L, lam_used / L)
            a_new = (1 + np.sqrt(1 + 4 * a * a)) / 2
            Y = dB_new + ((a - 1) / a_new) * (dB_new - dB_prev)
            dB_prev, a = dB_new, a_new
        ranks.append(rank)
        X = (X0f + dB_prev @ D3).reshape(T, J, 3)

        # ---- bone step: constant diag(Psi) (Prop. 1) with depths along each camera's view axis
        if bone_step:
            s_t = camera_scale(K)
            if regime is None:
                regime = scale_regime(s_t) if camera_regime == "auto" else camera_regime
            # constant scale: scale changes are fit errors -> smooth strongly, trust lengths;
            # varying scale (perspective, person moving in depth): keep the scale's changes and
            # trust exact lengths less, since weak perspective then explains the 2D only roughly.
            s_t = _gauss_smooth(s_t, 30.0 if regime == "constant" else 2.0)
            slack = length_slack * (1.0 if regime == "constant" else 10.0)
            sigma_len = noise_px / spread / float(np.median(s_t))      # 2D noise in the units of X0
            # trust the raw 2D less than the shape step's (denoised) estimate as the noise grows
            obs_weight = 1.0 / (1.0 + (sigma_len / 0.01) ** 2)
            # and trust the exact lengths less, in the same proportion: the depth sqrt(l^2 - |b_xy|^2)
            # turns the image-plane noise into depth error (most where a bone is near the image plane),
            # so the pull towards the shape step's depth grows as 1 / obs_weight.  Chosen on the first
            # walks of the 24 CMU subjects other than 35 (paths 0-1), 5 % noise: slack fixed 39.09 mm,
            # x (1 + (sigma / s0)^2) with s0 0.005 / 0.0075 / 0.01 / 0.015 / 0.02: 37.97 / 37.15 / 36.93 /
            # 36.88 / 37.28, (sigma / 0.01)^4 37.54; checked on the 11 subjects' second walks (paths 2-3)
            # 43.79 -> 42.42 and on S1/S5's SH detections (KCS / + person fit 113.05 / 112.66 -> 111.94 /
            # 111.58).  Clean 2D (sigma ~ 0.001) is all but unchanged: 22.83 -> 22.87 (second walks 27.56 ->
            # 27.86, 10 % missing 26.37 -> 26.58 and 31.13 -> 30.87).
            if noise_slack:
                slack = slack / obs_weight
            # the knee rule only where the bone lengths are trusted: with the person moving in depth
            # (perspective, Human3.6M's cameras) enforcing the legs' signs made bench kcs worse
            # (Human3.6M mean 85.5 -> 94.1 mm), and so did the true signs (8 sequences x 2 cameras:
            # 84.5 -> 93.2)
            knee_arg = ((knees, hips, elbow_rows, twist) if regime == "constant" and hips is not None and len(knees) and knee_weight > 0
                        else None)
            # so are the mirror lengths: on Human3.6M (varying) they cost bench kcs 82.35 -> 85.48 mm (mean of
            # the four actions; photo 111.44 -> 121.85)
            X = _bone_step(X, K, s_t, skeleton, both, Wn, slack, sign_prior, obs_weight, sigma_len, knee_arg,
                           knee_weight, mirror=regime == "constant")
        history.append(reprojection_rms(Wn, m, X, K, tr) * spread)

        # ---- camera step (Eq. 4.50-4.53)
        # the flip regulariser in the loop only where the image scale is constant (the initial camera fit,
        # which decides the regime, always has it): with the person moving in depth (Human3.6M) it made
        # lift's KCS + person fit worse on the training subjects' detections (S1, S5, 4 actions, 4 cameras,
        # KCS / + fit: without gamma 114.73 / 111.78 mm, with it throughout 113.02 / 114.18, this way
        # 112.89 / 112.53; without it in the initial fit too 114.69 / 112.33, but the CMU walks lost 0.4 mm)
        K, tr = estimate_weak_perspective(Wn, X, m, init=K, gamma=gamma if regime in (None, "constant") else 0.0)
        history.append(reprojection_rms(Wn, m, X, K, tr) * spread)
        if bone_step and keep_best is not None and it + 1 >= keep_best:
            lb = np.linalg.norm(X[:, tree_c] - X[:, tree_p], axis=-1)                # (T, b)
            cv = float((lb.std(0) / np.maximum(lb.mean(0), 1e-12)).mean())
            if best is None or cv < best[0]:
                best = (cv, it + 1, X.copy(), K.copy(), tr.copy())
        if verbose:
            print(f"kcs iteration {it + 1}: reprojection {history[-1]:.3f} px, rank {rank}")
        if it > 0 and abs(history[-3] - history[-1]) <= tol * max(history[-1], 1e-12):
            break

    kept = len(ranks)
    if best is not None:
        _, kept, X, K, tr = best
        history = history[: 1 + 2 * kept]          # ends with the reprojection of what is returned
    # back to input pixels: x = spread * (X K^T + t) + mu
    K_px = K * spread
    t_px = tr * spread + mu
    diag = {"method": "kcs", "unobserved_joints": unobserved_joints(m, skeleton), "reprojection_px": history, "rank": ranks, "iterations": len(ranks), "kept_iteration": kept,
            "noise_px": noise_in, "denoise_sigma_frames": denoise_sigma, "noise_px_used": noise_px, "lam": lam_used, "camera_regime": regime, "runtime_s": time.perf_counter() - t_start,
            "options": {"lam": lam, "noise_lam": noise_lam, "iterations": iterations,
                        "svt_iterations": svt_iterations, "bone_step": bone_step, "length_slack": length_slack,
                        "sign_prior": sign_prior, "knee_weight": knee_weight, "camera_regime": camera_regime, "extra_weight": extra_weight,
                        "gamma": gamma, "noise_smooth": noise_smooth, "denoise": denoise, "noise_slack": noise_slack,
                        "keep_best": keep_best}}
    return Reconstruction(poses_3d=X, cameras=K_px, translations=t_px, skeleton=skeleton, diagnostics=diag)


def scale_regime(scales: np.ndarray) -> str:
    """``"constant"`` or ``"varying"``: does the person's image scale really change?

    The per-frame camera scales ``(T,)`` of a fit also wobble with pose-fit errors (up to ~6 %
    std of the log scale on the simulated CMU sequences, which have a constant scale); Human3.6M
    sequences, seen through real perspective cameras with the person moving about the room,
    show 9-23 %.  A lightly smoothed log-scale std of 10 % separates the two.
    """
    return "constant" if np.log(_gauss_smooth(scales, 5.0)).std() < 0.1 else "varying"


def _gauss_smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing over frames (axis 0), ``sigma`` in frames; identity for sigma <= 0."""
    if sigma <= 0 or x.shape[0] < 3:
        return x
    from scipy.ndimage import gaussian_filter1d
    return gaussian_filter1d(x, sigma, axis=0, mode="nearest")


def _smooth_signs(a: np.ndarray, zref: np.ndarray, prior: float) -> np.ndarray:
    """Depth signs ``(T, n)`` that make ``z_t = sign_t a_t`` smooth in time (Viterbi over frames).

    Minimises per bone ``sum_t (z_{t+1} - 2 z_t + z_{t-1})^2 + prior * mean(a^2) * #[sign_t != sign(zref_t)]``:
    a smooth trajectory crosses the image plane where its depth magnitude touches zero instead of
    bouncing off it, and the current estimate ``zref`` breaks the mirror ambiguity of each
    segment.  Vectorised over bones, one step per frame (4 states: the last two signs).
    """
    T, n = a.shape
    if T < 3:
        return np.where(zref >= 0, 1.0, -1.0)
    sg = np.array([1.0, -1.0])
    w = prior * np.maximum((a ** 2).mean(0), 1e-12)                         # (n,)
    disagree = np.stack([zref < 0, zref >= 0], 1) * w                        # (T, 2, n): cost of +/-
    cost = disagree[0][:, None, :] + disagree[1][None, :, :]                 # state (s_{t-1}, s_t)
    back = np.zeros((T, 2, 2, n), dtype=bool)
    zi = sg[:, None, None, None]
    zj = sg[None, :, None, None]
    zk = sg[None, None, :, None]
    # transition + unary costs of every frame at once: (T - 2, s_{t-2}, s_{t-1}, s_t, n)
    step = (zk * a[2:, None, None, None] - 2 * zj * a[1:-1, None, None, None] + zi * a[:-2, None, None, None]) ** 2
    step += disagree[2:, None, None]
    tot = np.empty((2, 2, 2, n))
    cost = cost.copy()
    for t in range(2, T):
        np.add(cost[:, :, None, :], step[t - 2], out=tot)                    # (s_{t-2}, s_{t-1}, s_t, n)
        np.less(tot[1], tot[0], out=back[t])                                  # argmin, ties to the first
        np.minimum(tot[0], tot[1], out=cost)
    idx = np.zeros((T, n), dtype=np.int64)
    flat = cost.reshape(4, n).argmin(0)
    idx[T - 2], idx[T - 1] = flat // 2, flat % 2
    cols = np.arange(n)
    for t in range(T - 1, 1, -1):
        idx[t - 2] = back[t][idx[t - 1], idx[t], cols]
    return sg[idx]


@functools.lru_cache(maxsize=None)
def _sign_combos(n: int) -> np.ndarray:
    """``(2^n, n)`` every depth-sign combination of ``n`` bones, read-only (built once per ``n``)."""
    c = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    c.flags.writeable = False
    return c


_COMBOS = _sign_combos(2)          # (thigh, shin) depth signs: ++, +-, -+, --


def _hip_axis_joints(skeleton: Skeleton) -> tuple[int, int] | None:
    """``(left, right)`` hip joints: the thighs' parent joints if they are a left/right pair."""
    hips = {skeleton.bones[t][0] for t, _ in skeleton.knee_bones}
    for l, r in zip(skeleton.left, skeleton.right):
        if l in hips and r in hips:
            return l, r
    return None


def knee_hinges(skeleton: Skeleton, pose: np.ndarray) -> np.ndarray:
    """``(k, 3)`` int rows ``(upper bone, lower bone, direction)`` for the knees
    (:attr:`Skeleton.knee_bones`) and then the elbows (:attr:`Skeleton.elbow_bones`) of ``skeleton``,
    if it has a left/right hip axis; empty without.

    ``direction`` is the way the hinge bends, read from ``pose`` (``(J, 3)``, the initial
    configuration): +1 if it bends like a human knee (the shin behind the thigh, ``bend > 0`` in
    :func:`_knee_signs`), -1 the other way, as a human elbow does (the forearm in front); a pose
    whose hinge is straight (``|bend| < 0.05``) says nothing and the human direction is taken.  The
    built-in rest poses bend their knees about 30 degrees and their elbows about 33 the human way.
    """
    hips = _hip_axis_joints(skeleton)
    if hips is None:
        return np.zeros((0, 3), dtype=int)
    h = pose[hips[0]] - pose[hips[1]]
    h = h / max(float(np.linalg.norm(h)), 1e-12)
    rows = []
    elbows = skeleton.elbow_bones
    for thigh, shin in skeleton.knee_bones + elbows:
        u = pose[skeleton.bones[thigh][1]] - pose[skeleton.bones[thigh][0]]
        v = pose[skeleton.bones[shin][1]] - pose[skeleton.bones[shin][0]]
        bend = float(np.cross(u, v) @ h) / max(float(np.linalg.norm(u) * np.linalg.norm(v)), 1e-12)
        human = -1 if (thigh, shin) in elbows else 1
        rows.append((thigh, shin, -human if human * bend < -0.05 else human))
    return np.array(rows, dtype=int).reshape(-1, 3)


def _twist_bones(skeleton: Skeleton) -> tuple[int, int, int, int] | None:
    """Tree-bone indices ``(left hip, right hip, left shoulder, right shoulder)`` of :func:`_twist_signs`:
    the bones ending at the hip joints (:func:`_hip_axis_joints`) and at the shoulders (the upper
    arms' parent joints, :attr:`Skeleton.elbow_bones`), each pair from one parent joint; None if the
    skeleton has no such hips or shoulders."""
    hips = _hip_axis_joints(skeleton)
    if hips is None:
        return None
    tree = skeleton.bones[: skeleton.num_tree_bones]
    into = {c: k for k, (_, c) in enumerate(tree)}
    shoulders = {skeleton.bones[u][0] for u, _ in skeleton.elbow_bones}
    pair = [(l, r) for l, r in zip(skeleton.left, skeleton.right) if l in shoulders and r in shoulders]
    if not pair:
        return None
    joints = (*hips, *pair[0])
    if any(j not in into for j in joints):
        return None
    lh, rh, ls, rs = (into[j] for j in joints)
    if tree[lh][0] != tree[rh][0] or tree[ls][0] != tree[rs][0]:
        return None
    return lh, rh, ls, rs


def _twist_signs(sg: np.ndarray, a: np.ndarray, bxy: np.ndarray, z: np.ndarray, bones: tuple[int, int, int, int],
                 prior: float, weight: float, deep: float = 0.3, vee: float = 0.7,
                 seen: np.ndarray | None = None) -> np.ndarray:
    """Depth signs of the two hip and the two shoulder bones chosen jointly (:func:`_pair_signs`, 16
    combinations) so that the shoulder line does not face the other way from the hip line: where both
    lines are well out of the image plane (depth above ``deep`` x their length, 17 degrees), a shoulder
    line whose depth has the opposite sign of the hip line's (a torso twisted by more than 35 degrees)
    costs ``weight`` x the four bones' mean squared depth; either line may flip.  So does a pair whose
    two bones both leave the image plane by more than ``vee`` x their length (45 degrees) on the same
    side: without that, both shoulders in front of the thorax dodged the rule.  ``bones`` from
    :func:`_twist_bones`; ``seen`` (T,), if given, drops the cost in frames where it is False (one of
    the four bones not observed: its depth is the shape step's guess).  Measured (first walk of each of
    the 24 CMU subjects other than 35, path 0, PA-MPJPE, after :func:`_mirror_lengths`; weighted by
    ``obs_weight ** 4`` as the arms are): clean 26.07 -> 24.91 mm, 10 % missing 30.20 -> 27.88 (worst
    subject 59.11 -> 44.67), 5 % noise unchanged, 44.18 (the weight falls below its cut-off there; in
    full, shoulders only: 44.19 -> 49.28, one subject 96.5); without the ``vee`` cost 25.63 / 28.67 /
    44.18, with ``vee`` 0.7 24.91 / 27.88 / 44.18 (0.5: 25.69 / 28.50).  Choosing only the
    shoulders' signs against the hips' (25.50 / 28.89 on the same walks) broke the embedded walk's side view at 10 %
    missing (seed 1, 29.0 -> 46.2 mm): where the hips' signs were wrong the shoulders followed them,
    and the shoulders' lengths, never seen in the image, collapsed to half.
    """
    four = list(bones)                                    # left hip, right hip, left shoulder, right shoulder
    if weight < 1e-3:                                     # 10 x less than a sign disagreement (prior 0.01): nothing
        return sg
    combos = _sign_combos(4)                                                                # (16, 4)
    a4, bxy4 = a[:, four], bxy[:, four]                                                     # (T, 4), (T, 4, 2)
    zc = combos[None] * a4[:, None]                                                         # (T, 16, 4)
    zh, zsh = zc[..., 0] - zc[..., 1], zc[..., 2] - zc[..., 3]                              # (T, 16) line depths
    hxy2 = ((bxy4[:, 0] - bxy4[:, 1]) ** 2).sum(-1)[:, None]
    sxy2 = ((bxy4[:, 2] - bxy4[:, 3]) ** 2).sum(-1)[:, None]
    bad = ((np.sign(zh) != np.sign(zsh)) & (np.abs(zh) > deep * np.sqrt(hxy2 + zh ** 2))
           & (np.abs(zsh) > deep * np.sqrt(sxy2 + zsh ** 2)))
    # nor may both bones of a pair leave the image plane steeply on the same side (a V of less than 90
    # degrees where the hips or the clavicles are nearly one line): that would dodge the rule above
    steep = np.abs(zc) > vee * np.sqrt((bxy4 ** 2).sum(-1)[:, None] + zc ** 2)             # (T, 16, 4)
    bad |= (((zc[..., 0] * zc[..., 1] > 0) & steep[..., 0] & steep[..., 1])
            | ((zc[..., 2] * zc[..., 3] > 0) & steep[..., 2] & steep[..., 3]))
    if seen is not None:                                  # (T,): 0 where one of the four bones was not observed
        bad = bad & seen[:, None]
    # the current signs are the optimum without the rule (per-bone Viterbi): if they break it nowhere,
    # they are the optimum with it too
    cur = ((sg[:, four, None] * combos.T[None]) > 0).all(1)                                # (T, 16) one-hot
    if not bad[cur].any():
        return sg
    w = weight * float((a4 ** 2).mean())
    return _pair_signs(sg, a, z, np.array([four]), (w * bad)[:, None, :], prior)


def _knee_signs(sg: np.ndarray, a: np.ndarray, bxy: np.ndarray, z: np.ndarray, L: np.ndarray,
                skeleton: Skeleton, knees: np.ndarray, hips: tuple[int, int], prior: float, weight: float = 1.0,
                margin: float = 0.1, seen: np.ndarray | None = None) -> np.ndarray:
    """Depth signs of each leg's (thigh, shin) and arm's (upper arm, forearm) chosen jointly: a knee
    or an elbow does not bend backwards (an elbow's ``direction`` is -1: it bends the other way).

    ``sg`` (T, b) are the per-bone signs of :func:`_smooth_signs`, ``a`` their depth magnitudes,
    ``bxy`` the image-plane bones and ``L`` the bone lengths (camera frame).  A knee's flexion axis
    is the body's left-right axis: for the Skeleton convention (facing +Z, left at +X) a bent knee
    has ``h = (thigh x shin) . (left hip - right hip) / (|thigh| |shin|) > 0`` (CMU walks: 1st
    percentile 0.18, median 0.47).  Of the four sign pairs per frame mostly two satisfy it; a
    Viterbi pass over frames picks among them as :func:`_smooth_signs` does for single bones (the
    same smoothness and agreement with the current depth ``z``) plus a cost for a knee bent
    backwards: ``weight`` x the mean squared depth once ``h < -margin``, ramping in from ``h = 0``
    (a sign disagreement costs ``prior`` x that).  A straight knee costs nothing: penalising
    ``h < 0.1`` instead made the synthetic trotting quadruped of the tests, whose knees straighten
    in every stride, worse (27.9 -> 34.0 mm over 5 seeds; 23.0 with this rule).  ``knees`` rows
    are ``(thigh, shin, direction)`` (:func:`knee_hinges`; -1 flips ``h`` for a knee that bends
    the other way); the hip axis, from the ``hips`` joints (:func:`_hip_axis_joints`), is taken from the
    pose of the signs ``sg``.  Measured (walk35,
    every 3rd walk, path 0, PA-MPJPE): 28.8 mm with the per-bone signs, 21.5 with this, 14.3 with
    the true signs; at 5 % noise 41.0 -> 37.4.  The elbows, added later (2026-12-17), took the first
    walk of each of the 24 CMU subjects other than 35 (path 0) from 28.82 to 26.65 mm and walk35
    (every 3rd walk, path 0) from 17.28 to 17.23; walking arms are often nearly straight, and a
    straight elbow says nothing about the upper arm's sign.  ``seen`` (T, k), if given, scales each
    hinge's bend cost per frame (0 where one of its bones was not observed).
    """
    T = len(a)
    if T < 3:
        return sg
    # left hip - right hip of the pose of the signs sg: the two rows of X = D^T B (Eq. 4.36)
    dh = skeleton.D[:a.shape[1], hips[0]] - skeleton.D[:a.shape[1], hips[1]]                  # (b,)
    h = np.einsum("b,tbc->tc", dh, np.concatenate([bxy, (sg * a)[..., None]], -1))
    h = h / (np.linalg.norm(h, axis=-1, keepdims=True) + 1e-12)
    th, sh, direction = knees[:, 0], knees[:, 1], knees[:, 2].astype(np.float64)        # (k,)
    idx = np.stack([th, sh], 1)                                                          # (k, 2)
    ak = a[:, idx]                                                                       # (T, k, 2)
    zs = _COMBOS[None, None] * ak[:, :, None]                                            # (T, k, 4, 2)
    u = np.concatenate([np.broadcast_to(bxy[:, th, None], (T, len(th), 4, 2)), zs[..., 0:1]], -1)
    v = np.concatenate([np.broadcast_to(bxy[:, sh, None], (T, len(th), 4, 2)), zs[..., 1:2]], -1)
    bend = direction[:, None] * (np.cross(u, v) * h[:, None, None]).sum(-1) / np.maximum(L[th] * L[sh], 1e-12)[:, None]
    extra = weight * (ak ** 2).mean((0, 2))[:, None] * np.clip(-bend / margin, 0.0, 1.0)   # (T, k, 4)
    if seen is not None:                                     # (T, k): 0 where a hinge's bend is not evidence
        extra = extra * seen[:, :, None]
    return _pair_signs(sg, a, z, idx, extra, prior)


def _pair_signs(sg: np.ndarray, a: np.ndarray, z: np.ndarray, idx: np.ndarray, extra: np.ndarray,
                prior: float) -> np.ndarray:
    """Depth signs of bone groups ``idx`` (k, n) chosen jointly by a Viterbi pass over frames: the
    smoothness and the agreement with the current depth ``z`` of :func:`_smooth_signs` for every bone,
    plus ``extra`` (T, k, 2^n), the cost of each sign combination of :func:`_sign_combos` per frame
    (pairs: :data:`_COMBOS`); returns ``sg`` with those bones' signs replaced.

    The smoothness ``sum_q (z_t - 2 z_{t-1} + z_{t-2})^2`` of combinations ``(c_{t-2}, c_{t-1}, c_t)``
    is, up to terms that do not depend on the signs (and so do not change the choice), the sum of three
    products of sign-weighted depths ``G(t, t') = S diag(a_t a_t') S^T`` (``S`` the combinations):
    ``-4 G(t, t-1)[c_t, c_{t-1}] + 2 G(t, t-2)[c_t, c_{t-2}] - 4 G(t-1, t-2)[c_{t-1}, c_{t-2}]``."""
    T, (k, n) = len(a), idx.shape
    combos = _sign_combos(n)
    C = len(combos)
    ak = a[:, idx]                                                                       # (T, k, n)
    w = prior * np.maximum((ak ** 2).mean(0), 1e-12)                                     # (k, n)
    unary = ((np.where(z[:, idx] >= 0, 1.0, -1.0)[:, :, None] * combos[None, None] < 0) * w[:, None]).sum(-1)
    unary = unary + extra                                                                # (T, k, C)

    def gram(u: np.ndarray) -> np.ndarray:               # (frames, k, n) -> (frames, k, C, C): S diag(u) S^T
        return (combos * u[:, :, None, :]) @ combos.T

    g1 = gram(ak[1:] * ak[:-1])                          # g1[t - 1] = G(t, t-1), axes (c_t, c_{t-1})
    g2 = gram(ak[2:] * ak[:-2])                          # g2[t - 2] = G(t, t-2), axes (c_t, c_{t-2})
    cost = unary[0][:, :, None] + unary[1][:, None, :]                                   # (k, C, C)
    back = np.zeros((T, k, C, C), dtype=np.intp)
    flat = np.arange(k * C * C) * C
    block = max(1, 2_000_000 // (k * C ** 3))            # frames whose transition costs are computed at once
    for t0 in range(2, T, block):
        t1 = min(T, t0 + block)
        # transition + unary costs, state (c_{t-2}, c_{t-1}) -> c_t, axes (frames, k, j, l, i) with
        # j = c_{t-1}, l = c_t and the reduced i = c_{t-2} last, so that the reductions are contiguous
        step = (-4.0 * np.swapaxes(g1[t0 - 1:t1 - 1], -1, -2)[..., None]
                + 2.0 * g2[t0 - 2:t1 - 2][:, :, None]
                - 4.0 * g1[t0 - 2:t1 - 2][:, :, :, None]
                + unary[t0:t1, :, None, :, None])
        for t in range(t0, t1):
            tot = cost.swapaxes(1, 2)[:, :, None, :] + step[t - t0]                      # (k, j, l, i)
            b = tot.argmin(-1, out=back[t])
            cost = tot.reshape(-1)[flat + b.reshape(-1)].reshape(k, C, C)               # (k, j, l)
    kk = np.arange(k)
    c = np.zeros((T, k), dtype=np.int64)
    f = cost.reshape(k, -1).argmin(1)
    c[T - 2], c[T - 1] = f // C, f % C
    for t in range(T - 1, 1, -1):
        c[t - 2] = back[t][kk, c[t - 1], c[t]]
    out = sg.copy()
    out[:, idx] = combos[c]
    return out


def _mirror_lengths(L: np.ndarray, lower: np.ndarray, seen_full: np.ndarray, pairs, keep: float) -> np.ndarray:
    """Sequence bone lengths ``L`` (b,) with a person's left and right bones of one length: a bone
    never seen near its full length in the image (``seen_full`` False: its length is the biased 3D
    median) takes its mirror's where that one was; then no bone is shorter than ``lower``, its
    observed image length's 90th percentile (a projection only shortens a bone).  ``pairs``: the
    skeleton's ``bone_pairs``; ``keep`` in [0, 1] blends the result with ``L`` (the image lengths
    are evidence only while the 2D noise is low: the caller passes ``obs_weight ** 4``).

    Measured (first walk of each of the 24 CMU subjects other than 35, path 0, PA-MPJPE): clean
    26.64 -> 25.93 mm (the mirror's length alone 26.12, the lower bound alone 26.37), 10 % missing
    30.90 -> 30.20; applied in full at 5 % noise it cost 44.19 -> 44.86, hence ``keep``.
    """
    out = L.copy()
    for i, j in pairs:
        if seen_full[i] and not seen_full[j]:
            out[j] = L[i]
        elif seen_full[j] and not seen_full[i]:
            out[i] = L[j]
    out = np.maximum(out, lower)
    return keep * out + (1.0 - keep) * L


def _observed_percentiles(x: np.ndarray, ok: np.ndarray, qs: tuple[float, ...]) -> list[np.ndarray]:
    """Per column of ``x`` ``(T, n)`` the percentiles ``qs`` of the entries where ``ok``, linearly
    interpolated (``np.nanpercentile`` with the others NaN, without its per-column loop); NaN for a
    column with none."""
    v = np.sort(np.where(ok, x, np.inf), axis=0)
    n = ok.sum(0)
    cols = np.arange(x.shape[1])
    out = []
    for q in qs:
        pos = q / 100.0 * np.maximum(n - 1, 0)
        lo = np.floor(pos).astype(np.intp)
        hi = np.minimum(lo + 1, np.maximum(n - 1, 0))
        f = pos - lo
        a, b = v[lo, cols], v[hi, cols]
        with np.errstate(invalid="ignore"):              # inf - inf in a column with none
            val = np.where(f > 0, a + (b - a) * f, a)
        out.append(np.where(n > 0, val, np.nan))
    return out


def _bone_step(X, K, s, skeleton: Skeleton, both, Wn, slack: float, sign_prior: float, obs_weight: float,
               sigma_len: float = 0.0,
               knees: tuple[np.ndarray, tuple[int, int], np.ndarray, tuple[int, int, int, int] | None] | None = None,
               knee_weight: float = 1.0, mirror: bool = True):
    """Move every tree bone along its camera's viewing axis towards its sequence length (Prop. 1).

    In each frame's camera frame (rows r1, r2, r3 = r1 x r2; ``X`` in world units, ``s`` the
    smoothed camera scales) a bone keeps its current image-plane part ``b_xy`` (which the shape
    step fitted to the 2D; blended with the observed ``W C / s`` by ``obs_weight``, which falls with
    the estimated noise) and gets the depth ``z`` minimising
    ``(sqrt(|b_xy|^2 + z^2) - l)^2 + slack (z - z_cur)^2`` (a few vectorised Gauss-Newton steps from
    ``sign * sqrt(l^2 - |b_xy|^2)``, the sign from :func:`_smooth_signs`).  The sequence length
    ``l`` of a bone seen near its full length in the image (95th percentile of its observed
    image-plane lengths at least 0.9 x its median current 3D length) is that percentile, at most
    1.03 x the median; otherwise it is the median, raised to the 90th percentile (a projection only
    shortens a bone), or with ``mirror`` its mirror bone's length if that one was seen
    (:func:`_mirror_lengths`).
    Image-plane lengths are corrected for the noise ``sigma_len`` (2D noise in the units of ``X``):
    ``sqrt(|b_xy|^2 - 4 sigma_len^2)``.  With ``knees`` = (:func:`knee_hinges` rows, the hip joints,
    which rows are elbows, :func:`_twist_bones`), the signs of each leg's thigh and shin and each arm's
    upper arm and forearm are chosen together (:func:`_knee_signs`, weight ``knee_weight``), then the
    two shoulders' (:func:`_twist_signs`).
    """
    R = camera_rotation(K)                               # (T, 3, 3)
    Xc = X @ np.swapaxes(R, 1, 2)                        # camera-frame poses
    tree = skeleton.bones[: skeleton.num_tree_bones]
    P = np.array([p for p, _ in tree])
    Ch = np.array([c for _, c in tree])
    b3 = Xc[:, Ch] - Xc[:, P]                            # (T, b, 3)
    obs = (Wn[:, Ch] - Wn[:, P]) / s[:, None, None]      # (T, b, 2) observed image-plane bones
    bxy = np.where(both[..., None], obs_weight * obs + (1 - obs_weight) * b3[..., :2], b3[..., :2])
    lxy2 = (bxy ** 2).sum(-1)
    # noise lengthens a projected bone: E|b + n|^2 = |b|^2 + 4 sigma^2 (two joints, two coordinates)
    q90, q95 = _observed_percentiles(np.sqrt(np.maximum(lxy2 - 4 * sigma_len ** 2, 0.0)), both, (90, 95))
    med3 = np.median(np.linalg.norm(b3, axis=-1), axis=0)
    # a bone that lies (nearly) in the image plane in some frames shows its length there: its image
    # length's 95th percentile, where that is at least 0.9 x the current 3D median (capped at 1.03 x),
    # is a better length than that median, which depth errors bias (3 % too long leaves a depth of at
    # least 0.25 x the length, so the bone cannot cross the image plane and its depth sign goes wrong;
    # 0.8 instead of 0.9 broke the test quadruped: 23.0 -> 39.3 mm).  A bone that never does (pointing
    # at the camera throughout) keeps max(median, 90th percentile).
    q95 = np.nan_to_num(q95, nan=0.0)
    seen_full = q95 >= 0.9 * med3
    q90 = np.nan_to_num(q90, nan=0.0)
    L = np.where(seen_full, np.minimum(q95, 1.03 * med3), np.maximum(med3, q90))
    if mirror:
        L = _mirror_lengths(L, q90, seen_full, skeleton.bone_pairs, obs_weight ** 4)
    z = b3[..., 2]
    a = np.sqrt(np.maximum(L ** 2 - lxy2, 0.0))
    sg = _smooth_signs(a, z, sign_prior)
    if knees is not None:
        rows, elbow = knees[0], knees[2]
        # a hinge's bend says something only where both its bones were seen: a missing wrist's forearm is
        # the shape step's guess (10 % missing, first walk of the 24 subjects other than 35: 32.75 -> 30.90 mm)
        seen = (both[:, rows[:, 0]] & both[:, rows[:, 1]]).astype(np.float64)
        sg = _knee_signs(sg, a, bxy, z, L, skeleton, rows, knees[1], sign_prior, knee_weight, seen=seen)
        if knees[3] is not None:
            # like the arms' kept signs, evidence only while the 2D noise is low
            sg = _twist_signs(sg, a, bxy, z, knees[3], sign_prior, knee_weight * obs_weight ** 4,
                              seen=both[:, list(knees[3])].all(1))
    dz = sg * a
    # the limbs' pull towards the current depth keeps the chosen sign: towards -z it would undo the
    # hinge decision wherever a bone is near the image plane.  (Measured on walk35, every 3rd walk,
    # path 0: the true signs with the sign kept on every bone give 14.3 mm, without it 28.7; but
    # keeping the per-bone Viterbi signs of the other bones costs at 5 % noise, 41.0 -> 62.1 mm.)
    # The arms keep theirs in proportion to obs_weight^4, which falls with the 2D noise: kept in full
    # at 5 % noise, the elbow rule cost 44.76 -> 46.83 mm on the subjects' first walks, this way 44.19.
    zt = z.copy()
    if knees is not None:
        legs = rows[~elbow, :2].ravel()
        zt[:, legs] = np.abs(z[:, legs]) * sg[:, legs]
        arms = rows[elbow, :2].ravel()
        keep = obs_weight ** 4
        zt[:, arms] = keep * np.abs(z[:, arms]) * sg[:, arms] + (1 - keep) * z[:, arms]
    for _ in range(8 if slack > 0 else 0):
        r = np.sqrt(lxy2 + dz ** 2) + 1e-12
        dz = dz - ((r - L) * dz / r + slack * (dz - zt)) / ((dz / r) ** 2 + slack)
    bnew = np.concatenate([bxy, dz[..., None]], -1)
    # X = B D (Eq. 4.36): root-relative joints from the new bones, then back to the world frame
    return (skeleton.D[: len(tree)].T @ bnew) @ R
