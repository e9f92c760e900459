"""Classical prior-free NRSfM baselines: Bregler et al. 2000, Akhter et al. 2008/2011, Dai et al. 2012.

These are the factorisation methods the thesis compares against (refs. [10], [2], [17]; Tables
4.1 and 4.2).  All three model the centred ``2T x J`` measurement matrix (rows ``2t, 2t+1`` are
frame t's image x and y, one column per joint; rows form here: ``M[2t + a, j] = W[t, j, a]``) as
a low-rank product and recover per-frame cameras from it.

Shared assumptions (stated by the papers, and the reason they fail on Table 4.2's sequences):

* an **orthographic** (here: weak-perspective) camera, every joint seen as a point;
* the **camera rotates about the object** (or the object rotates in front of the camera): depth
  is only observable through the change of viewpoint.  With little or no camera motion
  (PROTOCOLS.md: azimuth drift within +-0.2 deg/frame) the metric upgrade is ill-conditioned
  and the depth is a guess; the thesis reports 99-265 mm for [2] and [26] in that setting;
* a global **reflection** ambiguity: ``G`` and ``G diag(1, 1, -1)`` give the same Gram matrix
  ``Q = G G^T``, i.e. the mirrored shape with mirrored cameras reprojects identically.  The
  papers cannot resolve it (their evaluation aligns with reflections).  Here the chirality is
  chosen by a deterministic rule that uses no ground truth: of the reconstruction and its mirror
  image, keep the one whose mean per-frame PA-MPJPE to the skeleton's rest pose (the prior
  that every monocap method starts from) is smaller.  A human rest pose is chiral (knees, feet
  and head point forwards, left joints on the left), and on the CMU walk 35_01 the rule picks
  the correct side for 90/90 ground-truth frames (65 mm vs 90 mm).  Without a rest pose the
  factorisation's sign is kept.  The output is also scaled so that its median total bone
  length equals the rest pose's (cameras scaled inversely), so poses are roughly in metres.

Methods (``reconstruct_<name>(keypoints_2d, skeleton, confidence=None, **options)``):

``bregler`` -- C. Bregler, A. Hertzmann, H. Biermann, "Recovering non-rigid 3D shape from image
    streams", CVPR 2000.  Rank-3K SVD ``M = Pi^ B^`` (their Eq. 3-4); each frame's ``2 x 3K`` block
    is rearranged into the ``K x 6`` matrix ``[c_1 r_1, c_1 r_2; ...; c_K r_1, c_K r_2]`` whose
    rank-1 SVD gives the coefficients ``c_t`` and the (non-orthonormal) camera rows (their
    Eq. 5-6, the "sub-block factorisation"); the Tomasi-Kanade orthonormality constraints give the
    3x3 corrective ``G`` for the rows (their Sec. 3.1), the rows are orthonormalised, and the basis
    is re-solved by least squares ``B = Pi^+ M`` with the corrected ``Pi``.  Optionally
    (``refine`` iterations, default 0) the alternating least squares of Torresani, Yang,
    Alexander, Bregler (CVPR 2001, the same group's follow-up) refines cameras (weak-perspective
    fit, :func:`monocap.camera.estimate_weak_perspective`), coefficients and basis in turn;
    ``refine=0`` is the 2000 paper alone.
``akhter-dct`` -- I. Akhter, Y. Sheikh, S. Khan, T. Kanade, "Nonrigid structure from motion in
    trajectory space", NIPS 2008 / "Trajectory space: a dual representation for nonrigid
    structure from motion", PAMI 2011.  Each joint's trajectory is a combination of ``K``
    DCT vectors (PAMI Eq. 5/8, ``Theta`` ``T x K``, orthonormal DCT-II); the cameras come from
    the rigid factorisation (rank-3 SVD + Tomasi-Kanade metric upgrade; PAMI Sec. 4.1 uses the
    rotations of the rigid component, which dominates); the coefficients are the linear least
    squares solution of ``W = D (Theta (x) I_3) A`` (PAMI Eq. 11, ``A = (D (Theta (x) I_3))^+ W``),
    solved per joint with the visibility mask.
``dai`` -- Y. Dai, H. Li, M. He, "A simple prior-free method for non-rigid structure-from-motion
    factorization", CVPR 2012.  Rank-3K SVD ``Pi^``; one column triplet ``G_k`` of the corrective
    matrix via its Gram matrix ``Q_k = G_k G_k^T``: the orthonormality constraints (their Eq. 9)
    confine ``vech(Q_k)`` to the null space of a ``2T x 3K(3K+1)/2`` matrix (dimension
    ``2K^2 - K``), and ``Q_k`` is the element of minimum trace norm under the normalisation of the
    authors' code (sum of null-space coefficients = 1; their Eq. 12 is the SDP form).  **SDP-free
    approximation**: instead of an SDP solver the trace norm is minimised by iteratively
    reweighted least squares (``||Q||_* ~ trace((Q Q^T + eps^2 I)^{-1/2} Q Q^T)``, closed-form
    step, eps halved each step; Mohan & Fazel 2012), which converges to the same convex optimum.
    Then ``G_k`` = the rank-3 factor of ``Q_k``, refined by nonlinear least squares on the
    orthonormality residuals (as the authors' code does after the SDP), rotations
    ``R_t ~ Pi^_t G_k`` (their Eq. 13) with the sign of each frame fixed by continuity (<= 90 deg
    from the previous frame, as in their code).  Shape: the **block matrix method** (their
    Sec. 5, Eq. 16) ``min ||S^||_*`` s.t. ``W = R S`` (``S^`` = ``T x 3J``, one row per frame), relaxed
    to ``1/2 ||mask (W - R S)||^2 + mu ||S^||_*`` and solved by proximal gradient (FISTA) with
    singular value thresholding and continuation of ``mu`` (the authors use fixed-point
    continuation, FPC), started from the pseudo-inverse solution ``S = R^+ W``; finally ``S^`` is
    projected to rank K (their code's ``S_to_Shat``).

Missing joints (confidence 0): the factorisation steps need a complete matrix, so missing entries
are filled by iterative low-rank imputation (fill with the current rank-r reconstruction, SVD,
repeat; translations re-estimated each time); the final least-squares / proximal shape steps
(Bregler's basis and refinement, Akhter's coefficients, Dai's block matrix method) then use only
the observed entries, so a missing joint is placed by the low-rank model.
"""
from __future__ import annotations

import time

import numpy as np

from ..camera import estimate_weak_perspective, weak_perspective_project
from ..geometry import orthonormalize_rows
from ..skeleton import Skeleton
from ..errors import InputError
from .base import Reconstruction, check_observations, single_blas_thread
from .common import reprojection_rms, svt
from .factorisation import (
    cameras_from, check_rank, continuous_signs, dct_basis, factorise, finish, gram_factor, impute_low_rank,
    min_trace_norm_gram, refine_gram_factor, rigid_cameras, solve_basis, solve_coefficients, to_matrix)

__all__ = ["dct_basis", "reconstruct_akhter_dct", "reconstruct_bregler", "reconstruct_dai"]


# ====================================================================== Bregler et al. 2000
@single_blas_thread
def reconstruct_bregler(keypoints_2d, skeleton: Skeleton, confidence=None, *, k: int = 3, refine: int = 0,
                        impute_rank: int = 6, impute_iterations: int = 50) -> Reconstruction:
    """Bregler, Hertzmann, Biermann (CVPR 2000) with ``k`` basis shapes (module docstring).

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels.
        confidence: ``(T, J)``, 0 = missing (filled by low-rank imputation for the factorisation).
        k: number of basis shapes K (``3K <= min(2T, J)``).
        refine: alternating least-squares iterations after the factorisation (Torresani et al.
            2001: cameras, coefficients, basis); 0 = the 2000 paper alone.
        impute_rank: rank of the low-rank imputation of missing entries (module docstring).
    Returns:
        :class:`Reconstruction`; diagnostics ``reprojection_px`` (RMS px after the factorisation and
        each refinement; the last entry is the final one), ``iterations``, ``mirrored``, ``runtime_s``.
    """
    t0 = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence)
    T, J, _ = W.shape
    check_rank("k", k, min(2 * T, J) // 3, "3K must not exceed 2 x frames or the joint count")
    Wf, t = impute_low_rank(W, m, min(impute_rank, J, 2 * T), impute_iterations)
    Pi, _ = factorise(to_matrix(Wf - t[:, None]), 3 * k)
    # Bregler Eq. 5-6: frame t's 2 x 3K block rearranged to K x 6 is c_t (x) [r1, r2], rank 1
    q = np.swapaxes(Pi.reshape(T, 2, k, 3), 1, 2).reshape(T, k, 6)
    U, S, Vt = np.linalg.svd(q, full_matrices=False)
    c = U[:, :, 0] * S[:, :1]                                                # (T, K)
    Rh = Vt[:, 0].reshape(T, 2, 3)
    G = gram_factor(min_trace_norm_gram(Rh, 1))                            # Tomasi-Kanade upgrade
    K = cameras_from(Rh @ G, continuous=False)
    sg = continuous_signs(K)
    K, c = K * sg[:, None, None], c * sg[:, None]
    Wc = W - t[:, None]
    B = solve_basis(Wc, m, K, c)
    X = np.einsum("tk,kjd->tjd", c, B)
    history = [reprojection_rms(W, m, X, K, t)]
    for _ in range(refine):
        K, t = estimate_weak_perspective(W, X, m, init=K)
        Wc = W - t[:, None]
        c = solve_coefficients(Wc, m, K, B)
        B = solve_basis(Wc, m, K, c)
        X = np.einsum("tk,kjd->tjd", c, B)
        history.append(reprojection_rms(W, m, X, K, t))
    return finish(W, m, X, K, skeleton, "bregler", t0, {"k": k, "refine": refine, "impute_rank": impute_rank},
                   iterations=refine, reprojection_history=history)


# ====================================================================== Akhter et al. 2008/2011
@single_blas_thread
def reconstruct_akhter_dct(keypoints_2d, skeleton: Skeleton, confidence=None, *, k: int | None = None,
                           impute_rank: int = 6, impute_iterations: int = 50) -> Reconstruction:
    """Akhter, Sheikh, Khan, Kanade trajectory-space NRSfM with a ``k``-vector DCT basis.

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels.
        confidence: ``(T, J)``, 0 = missing (imputed for the rigid factorisation only; the
            trajectory coefficients use the observed entries).
        k: DCT vectors (``1 <= k <= T``); default ``max(2, round(T / 10))`` (one coefficient per
            third of a second at 30 Hz).
        impute_rank: rank of the low-rank imputation of missing entries.
    Returns:
        :class:`Reconstruction` (diagnostics: ``reprojection_px`` (a one-entry list, the final RMS), ``k``, ``mirrored``, ``runtime_s``).
    """
    t0 = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence)
    T, J, _ = W.shape
    k = max(2, round(T / 10)) if k is None else k
    check_rank("k", k, T, "number of DCT vectors, at most the frame count")
    K, t = rigid_cameras(W, m, min(impute_rank, J, 2 * T), impute_iterations)
    theta = dct_basis(T, k)
    A = solve_basis(W - t[:, None], m, K, theta)              # PAMI Eq. 11
    X = np.einsum("tk,kjd->tjd", theta, A)
    return finish(W, m, X, K, skeleton, "akhter-dct", t0, {"k": k, "impute_rank": impute_rank},
                   iterations=1, k=k)


# ====================================================================== Dai et al. 2012
@single_blas_thread
def reconstruct_dai(keypoints_2d, skeleton: Skeleton, confidence=None, *, k: int = 3, mu: float = 1e-3,
                    iterations: int = 300, refine_g: bool = True, project_rank: bool = True,
                    impute_rank: int = 6, impute_passes: int = 2, impute_iterations: int = 50) -> Reconstruction:
    """Dai, Li, He (CVPR 2012): trace-norm Gram matrix, rotations, block matrix method (module docstring).

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels.
        confidence: ``(T, J)``, 0 = missing (imputed for the factorisation; the block matrix
            method uses the observed entries only).
        k: number of basis shapes K (``3K <= min(2T, J)``).
        mu: final nuclear-norm weight of the relaxed block matrix method, relative to the largest
            singular value of the pseudo-inverse shape ``S^``; continuation starts 1000x higher.
        iterations: proximal-gradient iterations of the block matrix method.
        refine_g: nonlinear refinement of the corrective triplet after the trace-norm solution.
        project_rank: project ``S^`` to rank K at the end (the authors' ``S_to_Shat``).
        impute_rank: rank of the first low-rank imputation of missing entries.
        impute_passes: with missing entries, run the method this many times, each later pass
            with the missing entries filled by the previous pass's reprojection.
    Returns:
        :class:`Reconstruction` (diagnostics: ``reprojection_px`` (a one-entry list), ``rank`` of ``S^`` before the
        final projection, ``iterations``, ``mirrored``, ``runtime_s``).
    """
    t0 = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence)
    T, J, _ = W.shape
    check_rank("k", k, min(2 * T, J) // 3, "3K must not exceed 2 x frames or the joint count")
    if not mu > 0 or int(iterations) != iterations or iterations < 1:
        raise InputError(f"mu must be > 0 and iterations a positive integer, got mu={mu!r}, iterations={iterations!r}")
    if isinstance(impute_passes, bool) or int(impute_passes) != impute_passes or impute_passes < 1:
        # (0 passes left X and R unset: an AttributeError on None when a joint was missing)
        raise InputError(f"impute_passes must be a positive integer, got {impute_passes!r}")
    Wf, t = impute_low_rank(W, m, min(impute_rank, J, 2 * T), impute_iterations)
    passes = 1 if (m > 0).all() else int(impute_passes)
    X = R = np.zeros(0)            # set by the first pass (passes >= 1)
    for p in range(passes):
        if p:   # re-impute the missing entries with the previous pass's reprojection
            Wf = np.where(m[..., None] > 0, W, weak_perspective_project(X, R, t))
            t = Wf.mean(1)
        X, R, rank = _dai_pass(W, m, Wf, t, k, mu, int(iterations), refine_g, project_rank)
    return finish(W, m, X, R.copy(), skeleton, "dai", t0,
                   {"k": k, "mu": mu, "iterations": iterations, "refine_g": refine_g, "project_rank": project_rank,
                    "impute_rank": impute_rank, "impute_passes": impute_passes},
                   iterations=int(iterations), passes=passes, rank=rank)


def _dai_pass(W, m, Wf, t, k, mu, iterations, refine_g, project_rank):
    """One pass of Dai et al. on the completed ``Wf``: returns world poses, unit cameras, rank."""
    T, J, _ = W.shape
    Pi, _ = factorise(to_matrix(Wf - t[:, None]), 3 * k)
    G = gram_factor(min_trace_norm_gram(Pi, k))
    if refine_g:
        G = refine_gram_factor(Pi, G)
    R = orthonormalize_rows(Pi @ G)                                          # Dai Eq. 13, unit rows
    R = R * continuous_signs(R)[:, None, None]
    # block matrix method: S^ (T x 3J) of minimum nuclear norm with W = R S (relaxed, FISTA + SVT)
    Wc = Wf - t[:, None]
    mw = m[..., None]
    S = (Wc * mw) @ R                                                        # pseudo-inverse start
    s_max = np.linalg.norm(S.reshape(T, -1), 2)
    mu_end = mu * s_max
    mu_k = 1000.0 * mu_end
    Y, S_prev, a, rank = S.reshape(T, -1), S.reshape(T, -1), 1.0, 0
    for _ in range(int(iterations)):
        Sy = Y.reshape(T, J, 3)
        grad = ((Sy @ np.swapaxes(R, 1, 2) - Wc) * mw) @ R                   # Lipschitz constant 1
        S_new, rank = svt(Y - grad.reshape(T, -1), mu_k)
        a_new = (1 + np.sqrt(1 + 4 * a * a)) / 2
        Y = S_new + ((a - 1) / a_new) * (S_new - S_prev)
        S_prev, a = S_new, a_new
        mu_k = max(0.9 * mu_k, mu_end)
    Sh = S_prev
    if project_rank:
        U, sv, Vt = np.linalg.svd(Sh, full_matrices=False)
        Sh = (U[:, :k] * sv[:k]) @ Vt[:k]
    X = Sh.reshape(T, J, 3)
    return X, R, rank
