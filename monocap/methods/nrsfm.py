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
from typing import cast

import numpy as np

from ..camera import camera_scale, estimate_weak_perspective, weak_perspective_project
from ..geometry import orthonormalize_rows
from ..metrics import pa_mpjpe
from ..skeleton import Skeleton, bone_lengths
from ..errors import InputError
from .base import Reconstruction, check_observations, single_blas_thread
from .kcs import _svt

__all__ = ["dct_basis", "reconstruct_akhter_dct", "reconstruct_bregler", "reconstruct_dai"]


# ====================================================================== shared pieces
def _complete(W: np.ndarray, m: np.ndarray, rank: int, iterations: int = 50, tol: float = 1e-7):
    """Low-rank imputation of missing 2D entries: ``(W filled (T, J, 2), t (T, 2))``.

    Alternates: translation = mean over joints of the filled frame; the centred ``2T x J`` matrix
    is truncated to ``rank`` by SVD; missing entries take the truncated values.
    """
    obs = m > 0
    t = (W * obs[..., None]).sum(1) / np.maximum(obs.sum(1), 1)[:, None]
    seen = cast(np.ndarray, obs.any(1))[:, None]
    t = np.where(seen, t, np.nanmean(np.where(seen, t, np.nan), 0))
    Wf = np.where(obs[..., None], W, t[:, None])
    if obs.all():
        return Wf, Wf.mean(1)
    for _ in range(iterations):
        t = Wf.mean(1)
        Mc = _to_matrix(Wf - t[:, None])
        U, S, Vt = np.linalg.svd(Mc, full_matrices=False)
        low = _from_matrix((U[:, :rank] * S[:rank]) @ Vt[:rank]) + t[:, None]
        new = np.where(obs[..., None], W, low)
        change = np.abs(new - Wf).max()
        Wf = new
        if change <= tol * max(np.abs(Mc).max(), 1e-12):
            break
    return Wf, Wf.mean(1)


def _to_matrix(Wc: np.ndarray) -> np.ndarray:
    """``(T, J, 2)`` -> the ``2T x J`` measurement matrix (x and y rows of each frame)."""
    return np.swapaxes(Wc, 1, 2).reshape(-1, Wc.shape[1])


def _from_matrix(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M.reshape(-1, 2, M.shape[1]), 1, 2)


def _factorise(Mc: np.ndarray, rank: int) -> tuple[np.ndarray, np.ndarray]:
    """Rank-``rank`` SVD factorisation ``Mc ~ Pi^ B^`` with the singular values split evenly;
    returns ``Pi^`` as per-frame blocks ``(T, 2, rank)`` and ``B^`` ``(rank, J)``.  Column signs
    are fixed (first entry of each left singular vector >= 0, as the authors' code does)."""
    U, S, Vt = np.linalg.svd(Mc, full_matrices=False)
    sg = np.where(U[0, :rank] < 0, -1.0, 1.0)
    Pi = U[:, :rank] * (np.sqrt(S[:rank]) * sg)
    B = (Vt[:rank] * sg[:, None]) * np.sqrt(S[:rank])[:, None]
    return Pi.reshape(-1, 2, rank), B


def _gram_constraints(P: np.ndarray) -> np.ndarray:
    """Orthonormality constraints on a symmetric Gram matrix ``Q`` ``(n, n)`` for every frame's
    rows ``p1, p2`` of ``P`` ``(T, 2, n)``: ``p1 Q p1^T - p2 Q p2^T = 0`` and ``p1 Q p2^T = 0``
    (Tomasi-Kanade; Xiao et al. 2004 and Dai et al. Eq. 9 for the column triplets).  Returns the
    ``(2T, n(n+1)/2)`` matrix acting on ``vech(Q)`` (upper triangle, row-major)."""
    n = P.shape[-1]
    iu = np.triu_indices(n)

    def lin(a, b):       # coefficients of a Q b^T on vech(Q)
        o = a[:, :, None] * b[:, None, :]
        o = o + np.swapaxes(o, 1, 2) - o * np.eye(n)
        return o[:, iu[0], iu[1]]

    p1, p2 = P[:, 0], P[:, 1]
    A = np.empty((2 * P.shape[0], len(iu[0])))
    A[0::2] = lin(p1, p1) - lin(p2, p2)
    A[1::2] = lin(p1, p2)
    return A


def _sym(q: np.ndarray, n: int) -> np.ndarray:
    """``vech`` ``(..., n(n+1)/2)`` -> symmetric ``(..., n, n)``."""
    Q = np.zeros(q.shape[:-1] + (n, n))
    iu = np.triu_indices(n)
    Q[..., iu[0], iu[1]] = q
    Q[..., iu[1], iu[0]] = q
    return Q


def _min_trace_norm_gram(P: np.ndarray, K: int, iterations: int = 60) -> np.ndarray:
    """The Gram matrix ``Q = G G^T`` ``(3K, 3K)`` of one corrective column triplet.

    ``vech(Q)`` lies in the null space of :func:`_gram_constraints` (dimension ``2K^2 - K``, the
    right singular vectors of the smallest singular values; with K = 1 this is the rigid
    Tomasi-Kanade metric upgrade).  K > 1: minimum trace norm under ``sum(coefficients) = 1``
    (Dai et al. Eq. 12 with their code's normalisation), by IRLS (module docstring).
    """
    n = P.shape[-1]
    A = _gram_constraints(P)
    d = 2 * K * K - K
    # the right singular vectors only: a full U would be (2T x 2T), gigabytes for 10^4 frames
    _, _, Vt = np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1])
    Nv = Vt[-d:]
    Nv = Nv * np.where(Nv[:, :1] < 0, -1.0, 1.0)          # deterministic signs, as in the authors' code
    N = _sym(Nv, n)                                        # (d, n, n)
    if d == 1:
        Q = N[0]
    else:
        one = np.ones(d)
        t = one / d
        eps = None
        for _ in range(iterations):
            Q = np.tensordot(t, N, 1)
            ev, V = np.linalg.eigh(Q @ Q)
            if eps is None:
                eps = np.sqrt(max(ev.max(), 1e-300))
            Wt = (V / np.sqrt(np.maximum(ev, 0.0) + eps ** 2)) @ V.T      # (Q Q^T + eps^2 I)^(-1/2)
            H = np.einsum("iab,bc,jca->ij", N, Wt, N)
            H = 0.5 * (H + H.T) + 1e-12 * np.trace(H) / d * np.eye(d)
            x = np.linalg.solve(H, one)
            t = x / (one @ x)
            eps = max(0.5 * eps, 1e-9 * np.sqrt(max(ev.max(), 1e-300)))
        Q = np.tensordot(t, N, 1)
    return -Q if np.trace(Q) < 0 else Q


def _gram_factor(Q: np.ndarray) -> np.ndarray:
    """Rank-3 factor ``G`` ``(n, 3)`` with ``G G^T ~ Q`` (eigenvalues clipped at a small positive
    floor so that a degenerate upgrade, e.g. without camera motion, still gives a usable G)."""
    ev, V = np.linalg.eigh(0.5 * (Q + Q.T))
    ev, V = ev[::-1][:3], V[:, ::-1][:, :3]
    ev = np.maximum(ev, 1e-6 * max(ev[0], 1e-300))
    return V * np.sqrt(ev)


def _refine_gram_factor(P: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Nonlinear least squares on ``G`` ``(n, 3)``: per frame, ``A = P_t G G^T P_t^T`` should be
    ``c^2 I``; residuals ``(a11 - a22, 2 a12) / (a11 + a22)`` (scale-free)."""
    from scipy.optimize import least_squares
    n = G.shape[0]

    def res(g):
        PG = P @ g.reshape(n, 3)
        A = PG @ np.swapaxes(PG, 1, 2)
        tr = np.maximum(A[:, 0, 0] + A[:, 1, 1], 1e-300)
        return np.concatenate([(A[:, 0, 0] - A[:, 1, 1]) / tr, 2 * A[:, 0, 1] / tr])

    scale = np.sqrt((G ** 2).mean())
    # Levenberg-Marquardt needs at least as many residuals (2 per frame) as unknowns (3n)
    method = "lm" if 2 * P.shape[0] >= 3 * n else "trf"
    out = least_squares(lambda g: res(g * scale), (G / scale).ravel(), method=method, max_nfev=200 * n)
    return out.x.reshape(n, 3) * scale


def _continuous_signs(R: np.ndarray) -> np.ndarray:
    """Per-frame signs ``(T,)`` that keep camera rows ``(T, 2, 3)`` within 90 deg of the previous
    frame (a row pair and its negative give the same Gram constraints)."""
    d = np.sign(np.einsum("tij,tij->t", R[1:], R[:-1]))
    d[d == 0] = 1.0
    return np.concatenate([[1.0], np.cumprod(d)])


def _cameras_from(A: np.ndarray, continuous: bool = True) -> np.ndarray:
    """Weak-perspective cameras ``(T, 2, 3)`` nearest to ``A`` (scale x orthonormalised rows),
    optionally with signs made continuous over time."""
    K = camera_scale(A)[:, None, None] * orthonormalize_rows(A)
    if continuous:
        K = K * _continuous_signs(K)[:, None, None]
    return K


def _solve_basis(Wc: np.ndarray, m: np.ndarray, K: np.ndarray, coeff: np.ndarray,
                 ridge: float = 1e-9) -> np.ndarray:
    """Least-squares basis ``B`` ``(k, J, 3)`` of ``X_t = sum_k coeff[t, k] B_k`` given cameras.

    Minimises ``sum_tj m_tj |Wc_tj - K_t X_tj|^2``: per joint, the ``2T x 3k`` design matrix
    ``D (coeff (x) I_3)`` (Akhter Eq. 11 with the DCT as ``coeff``; Bregler's ``B = Pi^+ M``);
    batched normal equations, one ``3k x 3k`` solve per joint.
    """
    T, k = coeff.shape
    P = np.einsum("tk,tad->takd", coeff, K).reshape(T, 2, 3 * k)            # frame t's design block
    PtP = np.einsum("tai,taj->tij", P, P)
    H = np.einsum("tj,tab->jab", m, PtP)
    g = np.einsum("tj,tai,tja->ji", m, P, Wc)
    lam = ridge * np.trace(H, axis1=1, axis2=2)[:, None, None] / (3 * k) + 1e-300
    b = np.linalg.solve(H + lam * np.eye(3 * k), g[..., None])[..., 0]      # (J, 3k)
    return np.moveaxis(b.reshape(-1, k, 3), 1, 0)


def _solve_coefficients(Wc: np.ndarray, m: np.ndarray, K: np.ndarray, B: np.ndarray,
                        ridge: float = 1e-9) -> np.ndarray:
    """Least-squares ``coeff`` ``(T, k)`` for a fixed basis ``B`` ``(k, J, 3)`` and cameras."""
    Y = np.einsum("kjd,tad->tkja", B, K)                                     # (T, k, J, 2)
    H = np.einsum("tkja,tlja,tj->tkl", Y, Y, m)
    g = np.einsum("tkja,tja,tj->tk", Y, Wc, m)
    k = B.shape[0]
    lam = ridge * np.trace(H, axis1=1, axis2=2)[:, None, None] / k + 1e-300
    return np.linalg.solve(H + lam * np.eye(k), g[..., None])[..., 0]


def _mirror_is_better(X: np.ndarray, rest: np.ndarray) -> bool:
    """Chirality rule (module docstring): is the depth mirror closer to the rest pose?"""
    R = np.broadcast_to(rest, X.shape)
    return bool(pa_mpjpe(X * [1.0, 1.0, -1.0], R).mean() < pa_mpjpe(X, R).mean())


def _finish(W, m, X, K, skeleton: Skeleton, method: str, t0: float, options: dict, **diag) -> Reconstruction:
    """Root-relative poses, rest-pose scale, chirality rule, translations, diagnostics."""
    X = X - X[:, skeleton.root:skeleton.root + 1]
    flipped = False
    rest = skeleton.rest_pose
    if rest is not None:
        rest = np.asarray(rest, dtype=np.float64)
        ours = float(np.median(bone_lengths(X, skeleton).sum(-1)))
        if ours > 0:
            a = float(bone_lengths(rest, skeleton).sum()) / ours
            X, K = X * a, K / a
        F = np.array([1.0, 1.0, -1.0])
        if _mirror_is_better(X, rest - rest[skeleton.root]):
            # X F K'^T with K' = K F reprojects exactly as X K^T: the mirror is a pure ambiguity
            X, K, flipped = X * F, K * F, True
    wm = m[..., None]
    t = ((W - X @ np.swapaxes(K, 1, 2)) * wm).sum(1) / np.maximum(m.sum(1), 1e-12)[:, None]
    r = ((weak_perspective_project(X, K, t) - W) ** 2).sum(-1)
    rms = float(np.sqrt((r * m).sum() / max(m.sum(), 1e-12)))
    # reprojection_px is a list in every method's diagnostics (its last entry the final RMS)
    history = [float(v) for v in diag.pop("reprojection_history", [])]
    diagnostics = {"method": method, "reprojection_px": history[:-1] + [rms] if history else [rms],
                   "mirrored": flipped,
                   "runtime_s": time.perf_counter() - t0, "options": options, **diag}
    return Reconstruction(poses_3d=X, cameras=K, translations=t, skeleton=skeleton, diagnostics=diagnostics)


def _check_rank(name: str, k: int, limit: int, what: str) -> None:
    if int(k) != k or k < 1 or k > limit:
        raise InputError(f"{name}: must be an integer in 1..{limit} ({what}), got {k!r}")


def dct_basis(T: int, k: int) -> np.ndarray:
    """The first ``k`` orthonormal DCT-II vectors ``(T, k)`` (Akhter et al., PAMI 2011 Eq. 8):
    ``theta_k(t) = sigma_k cos(pi (2t + 1) k / (2T))``, ``sigma_0 = 1/sqrt(T)``, else ``sqrt(2/T)``.

    Example:
        >>> B = dct_basis(10, 3)
        >>> bool(np.allclose(B.T @ B, np.eye(3)))
        True
    """
    t = np.arange(T)[:, None]
    f = np.arange(k)[None, :]
    B = np.cos(np.pi * (2 * t + 1) * f / (2 * T)) * np.sqrt(2.0 / T)
    B[:, 0] = 1.0 / np.sqrt(T)
    return B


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
    _check_rank("k", k, min(2 * T, J) // 3, "3K must not exceed 2 x frames or the joint count")
    Wf, t = _complete(W, m, min(impute_rank, J, 2 * T), impute_iterations)
    Pi, _ = _factorise(_to_matrix(Wf - t[:, None]), 3 * k)
    # Bregler Eq. 5-6: frame t's 2 x 3K block rearranged to K x 6 is c_t (x) [r1, r2], rank 1
    q = np.swapaxes(Pi.reshape(T, 2, k, 3), 1, 2).reshape(T, k, 6)
    U, S, Vt = np.linalg.svd(q, full_matrices=False)
    c = U[:, :, 0] * S[:, :1]                                                # (T, K)
    Rh = Vt[:, 0].reshape(T, 2, 3)
    G = _gram_factor(_min_trace_norm_gram(Rh, 1))                            # Tomasi-Kanade upgrade
    K = _cameras_from(Rh @ G, continuous=False)
    sg = _continuous_signs(K)
    K, c = K * sg[:, None, None], c * sg[:, None]
    Wc = W - t[:, None]
    B = _solve_basis(Wc, m, K, c)
    X = np.einsum("tk,kjd->tjd", c, B)
    history = [_rms(W, m, X, K, t)]
    for _ in range(refine):
        K, t = estimate_weak_perspective(W, X, m, init=K)
        Wc = W - t[:, None]
        c = _solve_coefficients(Wc, m, K, B)
        B = _solve_basis(Wc, m, K, c)
        X = np.einsum("tk,kjd->tjd", c, B)
        history.append(_rms(W, m, X, K, t))
    return _finish(W, m, X, K, skeleton, "bregler", t0, {"k": k, "refine": refine, "impute_rank": impute_rank},
                   iterations=refine, reprojection_history=history)


def _rms(W, m, X, K, t) -> float:
    r = ((weak_perspective_project(X, K, t) - W) ** 2).sum(-1)
    return float(np.sqrt((r * m).sum() / max(m.sum(), 1e-12)))


def _rigid_cameras(W: np.ndarray, m: np.ndarray, impute_rank: int, impute_iterations: int):
    """Rigid factorisation (rank-3 SVD) + Tomasi-Kanade metric upgrade: cameras ``(T, 2, 3)`` and
    translations ``(T, 2)``; missing entries imputed at ``impute_rank`` first."""
    Wf, t = _complete(W, m, impute_rank, impute_iterations)
    Pi, _ = _factorise(_to_matrix(Wf - t[:, None]), 3)
    G = _gram_factor(_min_trace_norm_gram(Pi, 1))
    return _cameras_from(Pi @ G, continuous=False), t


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
    _check_rank("k", k, T, "number of DCT vectors, at most the frame count")
    K, t = _rigid_cameras(W, m, min(impute_rank, J, 2 * T), impute_iterations)
    theta = dct_basis(T, k)
    A = _solve_basis(W - t[:, None], m, K, theta)              # PAMI Eq. 11
    X = np.einsum("tk,kjd->tjd", theta, A)
    return _finish(W, m, X, K, skeleton, "akhter-dct", t0, {"k": k, "impute_rank": impute_rank},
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
    _check_rank("k", k, min(2 * T, J) // 3, "3K must not exceed 2 x frames or the joint count")
    if not mu > 0 or int(iterations) != iterations or iterations < 1:
        raise InputError(f"mu must be > 0 and iterations a positive integer, got mu={mu!r}, iterations={iterations!r}")
    if isinstance(impute_passes, bool) or int(impute_passes) != impute_passes or impute_passes < 1:
        # (0 passes left X and R unset: an AttributeError on None when a joint was missing)
        raise InputError(f"impute_passes must be a positive integer, got {impute_passes!r}")
    Wf, t = _complete(W, m, min(impute_rank, J, 2 * T), impute_iterations)
    passes = 1 if (m > 0).all() else int(impute_passes)
    X = R = np.zeros(0)            # set by the first pass (passes >= 1)
    for p in range(passes):
        if p:   # re-impute the missing entries with the previous pass's reprojection
            Wf = np.where(m[..., None] > 0, W, weak_perspective_project(X, R, t))
            t = Wf.mean(1)
        X, R, rank = _dai_pass(W, m, Wf, t, k, mu, int(iterations), refine_g, project_rank)
    return _finish(W, m, X, R.copy(), skeleton, "dai", t0,
                   {"k": k, "mu": mu, "iterations": iterations, "refine_g": refine_g, "project_rank": project_rank,
                    "impute_rank": impute_rank, "impute_passes": impute_passes},
                   iterations=int(iterations), passes=passes, rank=rank)


def _dai_pass(W, m, Wf, t, k, mu, iterations, refine_g, project_rank):
    """One pass of Dai et al. on the completed ``Wf``: returns world poses, unit cameras, rank."""
    T, J, _ = W.shape
    Pi, _ = _factorise(_to_matrix(Wf - t[:, None]), 3 * k)
    G = _gram_factor(_min_trace_norm_gram(Pi, k))
    if refine_g:
        G = _refine_gram_factor(Pi, G)
    R = orthonormalize_rows(Pi @ G)                                          # Dai Eq. 13, unit rows
    R = R * _continuous_signs(R)[:, None, None]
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
        S_new, rank = _svt(Y - grad.reshape(T, -1), mu_k)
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
