"""The factorisation machinery shared by the prior-free NRSfM baselines of :mod:`monocap.methods.nrsfm`
(Bregler 2000, Akhter 2008/2011, Dai 2012): the ``2T x J`` measurement matrix and its low-rank
imputation, the rank-r factorisation, the Tomasi-Kanade / Dai orthonormality constraints on the
corrective matrix and their minimum-trace-norm Gram solution, cameras from the corrected rows,
least-squares basis and coefficient steps, the chirality rule and the common result
(:func:`finish`).  The conventions are those of the :mod:`~monocap.methods.nrsfm` docstring.
"""
from __future__ import annotations

import time
from typing import cast

import numpy as np

from ..camera import camera_scale
from ..errors import InputError
from ..geometry import orthonormalize_rows
from ..metrics import pa_mpjpe
from ..skeleton import Skeleton, bone_lengths
from .base import Reconstruction
from .common import image_translations, reprojection_rms

__all__ = [
    "impute_low_rank", "to_matrix", "from_matrix", "factorise", "gram_constraints", "sym_from_vech",
    "min_trace_norm_gram", "gram_factor", "refine_gram_factor", "continuous_signs", "cameras_from",
    "solve_basis", "solve_coefficients", "mirror_is_better", "finish", "check_rank", "rigid_cameras",
    "dct_basis"]


def impute_low_rank(W: np.ndarray, m: np.ndarray, rank: int, iterations: int = 50, tol: float = 1e-7):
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
        Mc = to_matrix(Wf - t[:, None])
        U, S, Vt = np.linalg.svd(Mc, full_matrices=False)
        low = from_matrix((U[:, :rank] * S[:rank]) @ Vt[:rank]) + t[:, None]
        new = np.where(obs[..., None], W, low)
        change = np.abs(new - Wf).max()
        Wf = new
        if change <= tol * max(np.abs(Mc).max(), 1e-12):
            break
    return Wf, Wf.mean(1)


def to_matrix(Wc: np.ndarray) -> np.ndarray:
    """``(T, J, 2)`` -> the ``2T x J`` measurement matrix (x and y rows of each frame)."""
    return np.swapaxes(Wc, 1, 2).reshape(-1, Wc.shape[1])


def from_matrix(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M.reshape(-1, 2, M.shape[1]), 1, 2)


def factorise(Mc: np.ndarray, rank: int) -> tuple[np.ndarray, np.ndarray]:
    """Rank-``rank`` SVD factorisation ``Mc ~ Pi^ B^`` with the singular values split evenly;
    returns ``Pi^`` as per-frame blocks ``(T, 2, rank)`` and ``B^`` ``(rank, J)``.  Column signs
    are fixed (first entry of each left singular vector >= 0, as the authors' code does)."""
    U, S, Vt = np.linalg.svd(Mc, full_matrices=False)
    sg = np.where(U[0, :rank] < 0, -1.0, 1.0)
    Pi = U[:, :rank] * (np.sqrt(S[:rank]) * sg)
    B = (Vt[:rank] * sg[:, None]) * np.sqrt(S[:rank])[:, None]
    return Pi.reshape(-1, 2, rank), B


def gram_constraints(P: np.ndarray) -> np.ndarray:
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


def sym_from_vech(q: np.ndarray, n: int) -> np.ndarray:
    """``vech`` ``(..., n(n+1)/2)`` -> symmetric ``(..., n, n)``."""
    Q = np.zeros(q.shape[:-1] + (n, n))
    iu = np.triu_indices(n)
    Q[..., iu[0], iu[1]] = q
    Q[..., iu[1], iu[0]] = q
    return Q


def min_trace_norm_gram(P: np.ndarray, K: int, iterations: int = 60) -> np.ndarray:
    """The Gram matrix ``Q = G G^T`` ``(3K, 3K)`` of one corrective column triplet.

    ``vech(Q)`` lies in the null space of :func:`gram_constraints` (dimension ``2K^2 - K``, the
    right singular vectors of the smallest singular values; with K = 1 this is the rigid
    Tomasi-Kanade metric upgrade).  K > 1: minimum trace norm under ``sum(coefficients) = 1``
    (Dai et al. Eq. 12 with their code's normalisation), by IRLS (module docstring).
    """
    n = P.shape[-1]
    A = gram_constraints(P)
    d = 2 * K * K - K
    # the right singular vectors only: a full U would be (2T x 2T), gigabytes for 10^4 frames
    _, _, Vt = np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1])
    Nv = Vt[-d:]
    Nv = Nv * np.where(Nv[:, :1] < 0, -1.0, 1.0)          # deterministic signs, as in the authors' code
    N = sym_from_vech(Nv, n)                                        # (d, n, n)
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


def gram_factor(Q: np.ndarray) -> np.ndarray:
    """Rank-3 factor ``G`` ``(n, 3)`` with ``G G^T ~ Q`` (eigenvalues clipped at a small positive
    floor so that a degenerate upgrade, e.g. without camera motion, still gives a usable G)."""
    ev, V = np.linalg.eigh(0.5 * (Q + Q.T))
    ev, V = ev[::-1][:3], V[:, ::-1][:, :3]
    ev = np.maximum(ev, 1e-6 * max(ev[0], 1e-300))
    return V * np.sqrt(ev)


def refine_gram_factor(P: np.ndarray, G: np.ndarray) -> np.ndarray:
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


def continuous_signs(R: np.ndarray) -> np.ndarray:
    """Per-frame signs ``(T,)`` that keep camera rows ``(T, 2, 3)`` within 90 deg of the previous
    frame (a row pair and its negative give the same Gram constraints)."""
    d = np.sign(np.einsum("tij,tij->t", R[1:], R[:-1]))
    d[d == 0] = 1.0
    return np.concatenate([[1.0], np.cumprod(d)])


def cameras_from(A: np.ndarray, continuous: bool = True) -> np.ndarray:
    """Weak-perspective cameras ``(T, 2, 3)`` nearest to ``A`` (scale x orthonormalised rows),
    optionally with signs made continuous over time."""
    K = camera_scale(A)[:, None, None] * orthonormalize_rows(A)
    if continuous:
        K = K * continuous_signs(K)[:, None, None]
    return K


def solve_basis(Wc: np.ndarray, m: np.ndarray, K: np.ndarray, coeff: np.ndarray,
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


def solve_coefficients(Wc: np.ndarray, m: np.ndarray, K: np.ndarray, B: np.ndarray,
                        ridge: float = 1e-9) -> np.ndarray:
    """Least-squares ``coeff`` ``(T, k)`` for a fixed basis ``B`` ``(k, J, 3)`` and cameras."""
    Y = np.einsum("kjd,tad->tkja", B, K)                                     # (T, k, J, 2)
    H = np.einsum("tkja,tlja,tj->tkl", Y, Y, m)
    g = np.einsum("tkja,tja,tj->tk", Y, Wc, m)
    k = B.shape[0]
    lam = ridge * np.trace(H, axis1=1, axis2=2)[:, None, None] / k + 1e-300
    return np.linalg.solve(H + lam * np.eye(k), g[..., None])[..., 0]


def mirror_is_better(X: np.ndarray, rest: np.ndarray) -> bool:
    """Chirality rule (module docstring): is the depth mirror closer to the rest pose?"""
    R = np.broadcast_to(rest, X.shape)
    return bool(pa_mpjpe(X * [1.0, 1.0, -1.0], R).mean() < pa_mpjpe(X, R).mean())


def finish(W, m, X, K, skeleton: Skeleton, method: str, t0: float, options: dict, **diag) -> Reconstruction:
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
        if mirror_is_better(X, rest - rest[skeleton.root]):
            # X F K'^T with K' = K F reprojects exactly as X K^T: the mirror is a pure ambiguity
            X, K, flipped = X * F, K * F, True
    t = image_translations(W, m, X, K)
    rms = reprojection_rms(W, m, X, K, t)
    # reprojection_px is a list in every method's diagnostics (its last entry the final RMS)
    history = [float(v) for v in diag.pop("reprojection_history", [])]
    diagnostics = {"method": method, "reprojection_px": history[:-1] + [rms] if history else [rms],
                   "mirrored": flipped,
                   "runtime_s": time.perf_counter() - t0, "options": options, **diag}
    return Reconstruction(poses_3d=X, cameras=K, translations=t, skeleton=skeleton, diagnostics=diagnostics)


def check_rank(name: str, k: int, limit: int, what: str) -> None:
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




def rigid_cameras(W: np.ndarray, m: np.ndarray, impute_rank: int, impute_iterations: int):
    """Rigid factorisation (rank-3 SVD) + Tomasi-Kanade metric upgrade: cameras ``(T, 2, 3)`` and
    translations ``(T, 2)``; missing entries imputed at ``impute_rank`` first."""
    Wf, t = impute_low_rank(W, m, impute_rank, impute_iterations)
    Pi, _ = factorise(to_matrix(Wf - t[:, None]), 3)
    G = gram_factor(min_trace_norm_gram(Pi, 1))
    return cameras_from(Pi @ G, continuous=False), t
