"""Kinematic Chain Space NRSfM (thesis Sec. 4.2, Algorithm 2, Eqs. 4.27-4.53).

Learning-free 3D reconstruction of any kinematic chain from a monocular 2D sequence.

Model (Eq. 4.31, rows form): ``X_t = X_0 + dX_t``, bones ``B_t = C^T X_t`` (Eq. 4.35), the
observation ``W_t = X_t K_t^T + t_t`` with a weak-perspective camera ``K_t`` per frame.
Algorithm 2 alternates

1. **camera step** (Eq. 4.50-4.53): per frame, the weak-perspective camera that best explains the
   2D given the current 3D pose (:func:`monocap.camera.estimate_weak_perspective`);
2. **shape step** (Eq. 4.47): singular value thresholding (Cai et al. 2010, thesis ref. [12]) on the
   stacked deformation in the kinematic chain space, ``min ||dB||_* + 1/(2 lam) ||reprojection||^2``,
   solved by proximal gradient (FISTA) whose proximal map is the SVT of Eq. 4.48-4.49;
3. **bone step** (Prop. 1, the constraint the nuclear norm relaxes): the diagonal of
   ``Psi = B^T B`` (Eq. 4.37) is held constant over time by giving every bone the depth that
   restores its sequence length while keeping its observed image-plane components.

Step 3 is monocap's addition.  Without it (``bone_step=False``, the literal Algorithm 2) no
update ever moves a joint along the viewing ray: the SVT of a matrix whose per-frame blocks lie
in the camera's image plane stays in that plane, so depth comes only from ``X_0`` rotated by the
camera.  The benchmark reports both variants.  The stacked matrix ``dB-hat`` has one row per
frame and the ``3 b`` bone coordinates as columns (the camera-independent layout of Dai et al.
2012, which lets low rank couple the depth of one frame with the image coordinates of another).
"""
from __future__ import annotations

import time

import numpy as np

from ..camera import camera_rotation, camera_scale, estimate_weak_perspective, weak_perspective_project
from ..skeleton import Skeleton
from .base import InputError, Reconstruction, check_observations

__all__ = ["reconstruct_kcs", "initial_cameras"]


def _svt(M: np.ndarray, tau: float) -> tuple[np.ndarray, int]:
    """Singular value soft thresholding (the proximal map of ``tau ||.||_*``); returns (Y, rank)."""
    U, S, Vt = np.linalg.svd(M, full_matrices=False)
    S = np.maximum(S - tau, 0.0)
    r = int((S > 0).sum())
    return (U[:, :r] * S[:r]) @ Vt[:r], r


def initial_cameras(W: np.ndarray, mask: np.ndarray, X0: np.ndarray, gamma: float = 0.0):
    """Cameras fitted to the initial pose ``X0`` ``(J, 3)`` in every frame (Eq. 4.30).

    A weak-perspective camera cannot tell a pose from its depth mirror image; the mirror of X0
    (``z -> -z``) is tried as well and the better-fitting of the two kept per sequence.
    """
    best = None
    for flip in (1.0, -1.0):
        Xi = X0 * np.array([1.0, 1.0, flip])
        K, t = estimate_weak_perspective(W, Xi, mask, gamma=gamma)
        err = _reproj_rms(W, mask, np.broadcast_to(Xi, W.shape[:2] + (3,)), K, t)
        if best is None or err < best[0]:
            best = (err, Xi, K, t)
    return best[1], best[2], best[3]


def _reproj_rms(W, m, X, K, t) -> float:
    r = (weak_perspective_project(X, K, t) - W) ** 2
    return float(np.sqrt((r.sum(-1) * m).sum() / max(m.sum(), 1)))


def reconstruct_kcs(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                    initial_pose: np.ndarray | None = None, lam: float = 0.05, iterations: int = 10,
                    svt_iterations: int = 20, bone_step: bool = True, gamma: float = 0.0,
                    smooth_depth_sign: float = 5.0, tol: float = 1e-4, verbose: bool = False) -> Reconstruction:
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
        iterations: outer camera/shape alternations (Algorithm 2 ``while``); the thesis finds
            fewer than 3 are usually enough.
        svt_iterations: proximal-gradient (SVT) steps per shape step.
        bone_step: enforce constant bone lengths (see module docstring); ``False`` = literal
            Algorithm 2.
        gamma: camera flip regulariser (Eq. 4.12), 0 = off.
        smooth_depth_sign: temporal smoothing (frames, Gaussian sigma) of bone depths before their
            sign is read in the bone step; 0 = off.
        tol: stop when the relative change of the reprojection error is below this.
    Returns:
        :class:`Reconstruction` with root-relative poses in the units of ``X_0`` (metres for the
        built-in mean poses), cameras mapping them to the input pixels, and diagnostics
        ``reprojection_px`` (per step: camera and shape steps alternate, as in Fig. 4.29),
        ``rank`` per shape step, ``runtime_s``.
    """
    t_start = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence)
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
    nt = skeleton.num_tree_bones
    C = skeleton.C[:, :nt]              # (J, b) Eq. 4.35, tree bones
    Dm = skeleton.D[:nt]                # (b, J) Eq. 4.36: bones -> root-relative joints

    # Normalise the 2D so that lam and step sizes do not depend on the image resolution.
    mu = (W * m[..., None]).sum((0, 1)) / m.sum()
    spread = np.sqrt(((W - mu) ** 2 * m[..., None]).sum() / m.sum())
    if not spread > 0:
        raise InputError("keypoints_2d: all visible keypoints coincide; nothing to reconstruct")
    Wn = (W - mu) / spread

    X0, K, tr = initial_cameras(Wn, m, X0, gamma=gamma)
    X = np.broadcast_to(X0, (T, J, 3)).copy()
    B0 = X0.T @ C                        # (3, b)
    history = [_reproj_rms(Wn, m, X, K, tr) * spread]
    ranks: list[int] = []
    lengths = np.linalg.norm(B0, axis=0)  # (b,) current bone-length estimate
    both = np.stack([m[:, p] * m[:, c] > 0 for p, c in skeleton.bones], 1)

    for it in range(iterations):
        # ---- shape step: FISTA on 1/2 ||sqrt(m)(W - X K^T - t)||^2 + lam ||dB||_*  (Eq. 4.47)
        dB = np.einsum("tjd,jb->tbd", X - X0, C).reshape(T, -1)
        Y, dB_prev, a = dB.copy(), dB.copy(), 1.0
        s2 = camera_scale(K) ** 2
        # Lipschitz constant of the data-term gradient w.r.t. dB: max_t s_t^2 * ||Cp||_2^2
        L = float(s2.max() * np.linalg.norm(Dm, 2) ** 2) + 1e-12
        for _ in range(svt_iterations):
            Xy = X0 + np.einsum("bj,tbd->tjd", Dm, Y.reshape(T, -1, 3))
            r = (weak_perspective_project(Xy, K, tr) - Wn) * m[..., None]        # (T, J, 2)
            gX = r @ K                                                             # (T, J, 3)
            gB = np.einsum("bj,tjd->tbd", Dm, gX).reshape(T, -1)
            dB_new, rank = _svt(Y - gB / L, lam / L)
            a_new = (1 + np.sqrt(1 + 4 * a * a)) / 2
            Y = dB_new + ((a - 1) / a_new) * (dB_new - dB_prev)
            dB_prev, a = dB_new, a_new
        ranks.append(rank)
        X = X0 + np.einsum("bj,tbd->tjd", Dm, dB_prev.reshape(T, -1, 3))

        # ---- bone step: constant diag(Psi) (Prop. 1) with depths along each camera's view axis
        if bone_step:
            X = _bone_step(X, Wn, m, K, skeleton, both, smooth_depth_sign)
        history.append(_reproj_rms(Wn, m, X, K, tr) * spread)

        # ---- camera step (Eq. 4.50-4.53)
        K, tr = estimate_weak_perspective(Wn, X, m, init=K, gamma=gamma)
        history.append(_reproj_rms(Wn, m, X, K, tr) * spread)
        if verbose:
            print(f"kcs iteration {it + 1}: reprojection {history[-1]:.3f} px, rank {rank}")
        if it > 0 and abs(history[-3] - history[-1]) <= tol * max(history[-1], 1e-12):
            break

    # back to input pixels: x = spread * (X K^T + t) + mu
    K_px = K * spread
    t_px = tr * spread + mu
    diag = {"method": "kcs", "reprojection_px": history, "rank": ranks, "iterations": len(ranks),
            "runtime_s": time.perf_counter() - t_start,
            "options": {"lam": lam, "iterations": iterations, "svt_iterations": svt_iterations,
                        "bone_step": bone_step, "gamma": gamma, "smooth_depth_sign": smooth_depth_sign}}
    return Reconstruction(poses_3d=X, cameras=K_px, translations=t_px, skeleton=skeleton, diagnostics=diag)


def _gauss_smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing over frames (axis 0), ``sigma`` in frames; identity for sigma <= 0."""
    if sigma <= 0 or x.shape[0] < 3:
        return x
    from scipy.ndimage import gaussian_filter1d
    return gaussian_filter1d(x, sigma, axis=0, mode="nearest")


def _bone_step(X, Wn, m, K, skeleton: Skeleton, both, sigma):
    """Give every tree bone its sequence length, keeping its image-plane part (Prop. 1).

    In each frame's camera frame (rows r1, r2, r3 = r1 x r2) a bone's first two coordinates are
    fixed by the 2D (``(W_t C) / s_t`` where both joints are seen, the current estimate otherwise);
    its depth gets magnitude ``sqrt(l^2 - |b_xy|^2)`` and the sign of the (temporally smoothed)
    current depth.  The length ``l`` is the median 3D length over frames, raised to the 90th
    percentile of the observed image-plane lengths (a projection can only shorten a bone).
    """
    T, J, _ = X.shape
    s = camera_scale(K)                                  # (T,)
    R = camera_rotation(K)                               # (T, 3, 3)
    Xc = X @ np.swapaxes(R, 1, 2)                        # camera-frame poses
    Wc = Wn / s[:, None, None]
    tree = skeleton.bones[: skeleton.num_tree_bones]
    P = np.array([p for p, _ in tree])
    Ch = np.array([c for _, c in tree])
    b3 = Xc[:, Ch] - Xc[:, P]                            # (T, bt, 3)
    obs = Wc[:, Ch] - Wc[:, P]                           # (T, bt, 2)
    seen = both[:, : len(tree)]
    bxy = np.where(seen[..., None], obs, b3[..., :2])
    len3 = np.linalg.norm(b3, axis=-1)
    lxy = np.linalg.norm(bxy, axis=-1)
    lxy_seen = np.where(seen, lxy, np.nan)
    with np.errstate(all="ignore"):
        q90 = np.nanpercentile(lxy_seen, 90, axis=0)
    q90 = np.nan_to_num(q90, nan=0.0)
    L = np.maximum(np.median(len3, axis=0), q90)          # (bt,)
    z = b3[..., 2]
    a = np.sqrt(np.maximum(L ** 2 - lxy ** 2, 0.0))
    sign = np.where(_gauss_smooth(z, sigma) >= 0, 1.0, -1.0)
    dz = sign * a
    bnew = np.concatenate([bxy, dz[..., None]], -1)
    # forward kinematics in the camera frame (tree bones, root at origin), then back to world
    order = _topological(skeleton)
    Xn = np.zeros_like(Xc)
    bone_of = {c: k for k, c in enumerate(Ch)}
    for j in order:
        p = skeleton.parents[j]
        if p >= 0:
            Xn[:, j] = Xn[:, p] + bnew[:, bone_of[j]]
    return Xn @ R


def _topological(skeleton: Skeleton) -> list[int]:
    depth = []
    for j in range(skeleton.num_joints):
        d, k = 0, j
        while skeleton.parents[k] != -1:
            k = skeleton.parents[k]
            d += 1
        depth.append(d)
    return sorted(range(skeleton.num_joints), key=lambda j: depth[j])
