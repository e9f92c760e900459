"""Evaluation metrics of thesis Sec. 3.4 / 5.8.3 and ../shared/PROTOCOLS.md.

Inputs are poses in metres ``(..., J, 3)``; errors are returned in **millimetres**.  Per-frame
functions return ``(...)`` arrays; take the mean over frames for a sequence number.
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from .geometry import procrustes_align
from .skeleton import Skeleton, bone_lengths

__all__ = ["mpjpe", "acceleration_error", "pa_mpjpe", "n_mpjpe", "pck3d", "auc", "symmetry_error", "bone_length_std",
           "thesis_error_e", "evaluate_all"]

_M_TO_MM = 1000.0
#: Round-off allowance for threshold metrics (an identical pose has ~1e-12 mm error after Procrustes).
_TOL_MM = 1e-6


def _check(pred: ArrayLike, gt: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if pred.shape != gt.shape or pred.ndim < 2 or pred.shape[-1] != 3:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} must both be (..., J, 3)")
    return pred, gt


def _mean_dist(a: np.ndarray, b: np.ndarray, mask: ArrayLike | None) -> np.ndarray:
    d = np.linalg.norm(a - b, axis=-1)
    if mask is None:
        return d.mean(-1) * _M_TO_MM
    m = np.broadcast_to(np.asarray(mask, bool), d.shape)
    return (d * m).sum(-1) / np.maximum(m.sum(-1), 1) * _M_TO_MM


def mpjpe(pred: ArrayLike, gt: ArrayLike, root: int | None = 0, mask: ArrayLike | None = None) -> np.ndarray:
    """Protocol I: mean joint distance (mm) after subtracting the root joint, per pose ``(...)``.

    ``root=None`` compares absolute positions. ``mask`` ``(..., J)`` selects evaluated joints.
    """
    p, g = _check(pred, gt)
    if root is not None:
        p = p - p[..., root:root + 1, :]
        g = g - g[..., root:root + 1, :]
    return _mean_dist(p, g, mask)


def pa_mpjpe(pred: ArrayLike, gt: ArrayLike, allow_reflection: bool = False, mask: ArrayLike | None = None) -> np.ndarray:
    """Protocol II ("3DPE"): per-pose similarity Procrustes, then MPJPE (mm), ``(...)``.

    Proper rotations by default; ``allow_reflection=True`` matches the author's released code.
    """
    pred, gt = _check(pred, gt)
    aligned = procrustes_align(pred, gt, scale=True, allow_reflection=allow_reflection, weights=mask)
    return _mean_dist(aligned, gt, mask)


def n_mpjpe(pred: ArrayLike, gt: ArrayLike, root: int = 0, mask: ArrayLike | None = None) -> np.ndarray:
    """Scale-only alignment of the root-relative pose (Rhodin et al. 2018), MPJPE in mm."""
    pred, gt = _check(pred, gt)
    p = pred - pred[..., root:root + 1, :]
    g = gt - gt[..., root:root + 1, :]
    s = (p * g).sum((-1, -2)) / np.maximum((p * p).sum((-1, -2)), 1e-300)
    return _mean_dist(s[..., None, None] * p, g, mask)


def _pa_dists(pred: ArrayLike, gt: ArrayLike, allow_reflection: bool = False) -> np.ndarray:
    pred, gt = _check(pred, gt)
    aligned = procrustes_align(pred, gt, allow_reflection=allow_reflection)
    return np.linalg.norm(aligned - gt, axis=-1) * _M_TO_MM


def pck3d(pred: ArrayLike, gt: ArrayLike, threshold_mm: float = 150.0, allow_reflection: bool = False) -> float:
    """% of joints within ``threshold_mm`` after PA alignment (over all poses and joints)."""
    return float((_pa_dists(pred, gt, allow_reflection) <= threshold_mm + _TOL_MM).mean() * 100.0)


def auc(pred: ArrayLike, gt: ArrayLike, max_mm: float = 150.0, steps: int = 31, allow_reflection: bool = False) -> float:
    """Mean PCK3D (%) over thresholds ``linspace(0, max_mm, steps)`` after PA alignment."""
    d = _pa_dists(pred, gt, allow_reflection)
    ths = np.linspace(0.0, max_mm, steps)
    return float(np.mean([(d <= t + _TOL_MM).mean() for t in ths]) * 100.0)


_SYM_LIMBS = (("LShoulder", "LElbow", "RShoulder", "RElbow"), ("LElbow", "LWrist", "RElbow", "RWrist"),
              ("LHip", "LKnee", "RHip", "RKnee"), ("LKnee", "LFoot", "RKnee", "RFoot"))


def symmetry_error(poses: ArrayLike, skeleton: Skeleton) -> np.ndarray:
    """Sec. 5.8.3: per pose, sum over upper arm, lower arm, thigh, shin of |left - right| length, mm.

    Works for any skeleton with h36m17 joint names; for others, on all left/right bone pairs.
    """
    poses = np.asarray(poses, dtype=np.float64)
    try:
        idx = [[skeleton.index(n) for n in limb] for limb in _SYM_LIMBS]
    except KeyError:
        L = bone_lengths(poses, skeleton)
        pairs = skeleton.bone_pairs
        if not pairs:
            raise ValueError(f"skeleton {skeleton.name!r} has no left/right bone pairs for a symmetry error")
        return np.asarray(sum(np.abs(L[..., a] - L[..., b]) for a, b in pairs)) * _M_TO_MM
    out = np.zeros(poses.shape[:-2])
    for a, b, c, d in idx:
        l = np.linalg.norm(poses[..., a, :] - poses[..., b, :], axis=-1)
        r = np.linalg.norm(poses[..., c, :] - poses[..., d, :], axis=-1)
        out = out + np.abs(l - r)
    return out * _M_TO_MM


def bone_length_std(poses: ArrayLike, skeleton: Skeleton, scale_normalise: bool = True) -> np.ndarray:
    """Std over time of each bone length (mm), ``(b,)`` for a sequence ``(T, J, 3)``.

    With ``scale_normalise`` each frame is first scaled to the sequence's mean total bone length,
    so a global per-frame scale change (unobservable for a weak-perspective camera) is not counted.
    """
    L = bone_lengths(np.asarray(poses, dtype=np.float64), skeleton)
    if scale_normalise:
        tot = L.sum(-1, keepdims=True)
        L = L * (tot.mean() / np.maximum(tot, 1e-12))
    return L.std(0) * _M_TO_MM


def acceleration_error(pred: ArrayLike, gt: ArrayLike) -> np.ndarray:
    """Per-frame mean joint distance of the second temporal differences (mm / frame^2) of two
    sequences ``(T, J, 3)`` in metres, ``(T - 2,)`` (as VideoPose3D's acceleration error); the
    poses are compared as given (no alignment)."""
    pred, gt = _check(pred, gt)
    if pred.ndim != 3 or len(pred) < 3:
        raise ValueError(f"acceleration_error: need (T >= 3, J, 3) sequences, got {pred.shape}")
    a = pred[2:] - 2 * pred[1:-1] + pred[:-2]
    b = gt[2:] - 2 * gt[1:-1] + gt[:-2]
    return np.linalg.norm(a - b, axis=-1).mean(-1) * _M_TO_MM


def thesis_error_e(W_in: ArrayLike, W_rec: ArrayLike) -> float:
    """Eq. 4.26: ``||W_in - W_rec||_F / f`` for a sequence ``(f, J, 3)``, in the input unit."""
    W_in, W_rec = _check(W_in, W_rec)
    return float(np.linalg.norm(W_in - W_rec) / W_in.shape[0])


def evaluate_all(pred: ArrayLike, gt: ArrayLike, skeleton: Skeleton, allow_reflection: bool = False,
                 joints: Iterable[int] | None = None) -> dict[str, float]:
    """Sequence-level metrics (means over frames) as a flat dict of floats, errors in mm.

    ``joints``: indices of the joints the error metrics compare (default all; e.g. without the
    joints that were never observed and only filled from a prior); the root is always kept (it
    anchors the root-relative errors).  Symmetry and bone-length spread use the whole skeleton.
    """
    pred, gt = _check(pred, gt)
    root = skeleton.root
    full = pred
    if joints is not None:
        sel = sorted(set(int(j) for j in joints) | {root})          # the root anchors MPJPE / N-MPJPE
        pred, gt, root = pred[..., sel, :], gt[..., sel, :], sel.index(root)
    pa_aligned = procrustes_align(pred, gt, allow_reflection=allow_reflection)
    return {
        "frames": int(np.prod(pred.shape[:-2])),
        "joints": int(pred.shape[-2]),
        "mpjpe_mm": float(mpjpe(pred, gt, root=root).mean()),
        "pa_mpjpe_mm": float(pa_mpjpe(pred, gt, allow_reflection=allow_reflection).mean()),
        "n_mpjpe_mm": float(n_mpjpe(pred, gt, root=root).mean()),
        "pck3d_150mm_pct": pck3d(pred, gt, allow_reflection=allow_reflection),
        "auc_pct": auc(pred, gt, allow_reflection=allow_reflection),
        "symmetry_error_mm": float(symmetry_error(full, skeleton).mean()),
        "bone_length_std_mm": float(bone_length_std(full, skeleton).mean()) if full.ndim == 3 else float("nan"),
        "thesis_e_pa_mm": float(np.linalg.norm(pa_aligned - gt) / pred.shape[0] * _M_TO_MM),
    }
