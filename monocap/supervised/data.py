"""Paired training data for the supervised baseline: every 2D pose with its own 3D pose in that
camera's frame, normalised as RepNet's input (:func:`monocap.repnet.data.normalise_2d`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..repnet.data import check_train_subjects, h36m_split, normalise_2d, rotate_2d, upright_rotation

__all__ = ["PairedSet", "h36m_paired_set"]


@dataclass
class PairedSet:
    """Paired training data: normalised 2D ``(N, J, 2)``, visibility ``(N, J)``, root-relative
    camera-frame 3D ``(N, J, 3)`` metres, optionally a held-out validation triple of the same kind."""

    keypoints_2d: np.ndarray
    visible: np.ndarray
    poses_3d: np.ndarray
    ignored_joints: tuple[str, ...]
    validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    description: str
    val_sequences: tuple[str, ...] = ()


def _paired(W, V, P, root, skeleton=None, upright: bool = False):
    """Normalised 2D, visibility and root-relative camera-frame 3D; with ``upright`` both turned by
    each pose's upright rotation (the 2D in the image plane, the 3D about the viewing axis)."""
    P = np.asarray(P, dtype=np.float64)
    if upright:
        R = upright_rotation(W, V, skeleton)
        W = rotate_2d(W, R)
        P = np.concatenate([rotate_2d(P[..., :2], R), P[..., 2:]], -1)
    Wn, _, _ = normalise_2d(W, V, root)
    return Wn.astype(np.float32), (np.asarray(V) > 0).astype(np.float32), (P - P[:, root:root + 1]).astype(np.float32)


def h36m_paired_set(data_dir, subjects=("S1", "S5", "S6", "S7", "S8"), input_2d: str = "sh", *,
                    n_val_sequences: int = 4, seed: int = 0, upright: bool = False) -> PairedSet:
    """Human3.6M paired data of ``subjects`` (all four cameras): each 2D pose (``"sh"``
    Stacked-Hourglass detections mapped to h36m17, Spine missing, or ``"gt"`` projections) with its
    3D pose in that camera's frame.  ``n_val_sequences`` (subject, action) sequences, drawn with
    ``seed``, are held out of training (all their cameras) for the log; they choose nothing."""
    from ..skeleton import get_skeleton
    if input_2d not in ("sh", "gt"):
        raise InputError(f"input_2d must be 'sh' or 'gt', got {input_2d!r}")
    check_train_subjects(subjects)
    sk = get_skeleton("h36m17")
    sp = h36m_split(data_dir, subjects)
    seqs = sorted({f"{s}/{a}" for s, a, _ in sp.names})
    rng = np.random.default_rng(seed)
    val = set(rng.choice(seqs, size=min(n_val_sequences, len(seqs) - 1), replace=False).tolist()) \
        if n_val_sequences > 0 else set()
    parts: dict[bool, list] = {True: [], False: []}
    for i, (s, a, _) in enumerate(sp.names):
        if input_2d == "sh":
            W, V = sp.sh_2d[i], sp.sh_mask[i]
        else:
            W, V = sp.gt_2d[i], np.ones(sp.gt_2d[i].shape[:2], dtype=np.float32)
        parts[f"{s}/{a}" in val].append((W, V, sp.poses_cam[i]))

    def cat(items) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        W, V, P = zip(*items)
        return np.concatenate(W), np.concatenate(V), np.concatenate(P)

    W, V, P = cat(parts[False])
    Wt, Vt, Pt = _paired(W, V, P, sk.root, sk, upright)
    validation = _paired(*cat(parts[True]), sk.root, sk, upright) if parts[True] else None
    ignored = tuple(sk.joints[j] for j in np.flatnonzero(Vt.sum(0) == 0))
    desc = (f"Human3.6M {', '.join(subjects)} paired, 4 cameras: {len(Wt)} training pairs "
            f"({'Stacked-Hourglass detections' if input_2d == 'sh' else 'ground-truth projections'}), "
            f"{0 if validation is None else len(validation[0])} held-out validation pairs "
            f"({', '.join(sorted(val)) or 'none'})")
    return PairedSet(Wt, Vt, Pt, ignored, validation, desc, tuple(sorted(val)))
