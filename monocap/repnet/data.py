"""RepNet data preprocessing (thesis Sec. 5.6) and the Human3.6M training/test sets.

* 3D training poses are root-centred, then rotated and scaled onto a template pose by Procrustes
  on the shoulders and hips (rotation and scale about the root), so that the camera regressor
  alone carries the view and the scale (:func:`align_to_template`).
* A 2D pose is centred at its root joint and divided by the standard deviation of its visible
  coordinates (:func:`normalise_2d`); missing joints are zero columns with zero loss weight.

This module needs only numpy; the networks are in :mod:`monocap.repnet.model`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import procrustes_align, rotate_2d, rotation_2d
from ..errors import InputError
from ..skeleton import Skeleton, convert

__all__ = ["ALIGN_JOINTS", "H36MSplit", "align_to_template", "check_train_subjects", "h36m_split", "normalise_2d",
           "simulated_pairs", "upright_rotation", "rotate_2d", "validation_set"]

#: Joints whose Procrustes fit removes a 3D pose's rotation and scale (Sec. 5.6).
ALIGN_JOINTS = ("LShoulder", "RShoulder", "LHip", "RHip")
#: The torso's upper and lower ends for :func:`upright_rotation` (the visible ones of each are averaged).
UPRIGHT_UPPER = ("Thorax", "LShoulder", "RShoulder")
UPRIGHT_LOWER = ("Hip", "LHip", "RHip")


def upright_rotation(keypoints: np.ndarray, mask: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """Per pose the in-plane rotation ``R (N, 2, 2)`` that turns the torso upright.

    The torso is the vector from the mean of the visible :data:`UPRIGHT_LOWER` joints to the mean
    of the visible :data:`UPRIGHT_UPPER` joints; ``keypoints @ R^T`` has it pointing to image up
    (``-y``: image coordinates, y down).  Where either end has no visible joint, or the torso has
    no length, ``R`` is the identity.  Rotating the input by any angle and then by its upright
    rotation gives the same result, which is what makes an ``upright`` lifter invariant to
    in-plane camera rotation (the 3D pose does not change under such a rotation, only the camera).
    """
    try:
        up = [skeleton.index(n) for n in UPRIGHT_UPPER]
        lo = [skeleton.index(n) for n in UPRIGHT_LOWER]
    except KeyError:
        raise InputError(f"skeleton {skeleton.name!r} lacks the torso joints {UPRIGHT_UPPER + UPRIGHT_LOWER} "
                         f"that an upright lifter needs") from None
    W = np.asarray(keypoints, dtype=np.float64)
    vis = np.asarray(mask) > 0
    W = np.where(vis[..., None], W, 0.0)

    def centroid(idx):
        v = vis[:, idx]
        n = v.sum(1)
        return (W[:, idx] * v[..., None]).sum(1) / np.maximum(n, 1)[:, None], n > 0

    (a, ok_a), (b, ok_b) = centroid(up), centroid(lo)
    v = a - b
    norm = np.linalg.norm(v, axis=1)
    ok = ok_a & ok_b & (norm > 1e-9 * np.maximum(np.abs(W).max((1, 2)), 1e-300))
    theta = np.where(ok, -np.pi / 2 - np.arctan2(v[:, 1], v[:, 0]), 0.0)
    return rotation_2d(theta)


def align_to_template(poses: np.ndarray, skeleton: Skeleton, template: np.ndarray | None = None, *,
                      return_scale: bool = False):
    """Root-centre ``poses (N, J, 3)`` and rotate/scale each onto ``template`` (default: the
    skeleton's rest pose) by Procrustes on :data:`ALIGN_JOINTS` about the root.  With
    ``return_scale`` also returns the per-pose scale factors ``(N,)``."""
    P = np.asarray(poses, dtype=np.float64)
    if template is None:
        if skeleton.rest_pose is None:
            raise ValueError(f"skeleton {skeleton.name!r} has no rest pose; pass a template")
        template = skeleton.rest_pose
    T = np.asarray(template, dtype=np.float64)
    r = skeleton.root
    P = P - P[:, r:r + 1]
    T = T - T[r:r + 1]
    w = np.zeros(skeleton.num_joints)
    w[[skeleton.index(n) for n in ALIGN_JOINTS]] = 1.0
    _, (s, R, _) = procrustes_align(P, np.broadcast_to(T, P.shape), weights=w, translate=False,
                                    return_transform=True)
    out = s[:, None, None] * (P @ np.swapaxes(R, -1, -2))
    return (out, s) if return_scale else out


def normalise_2d(keypoints: np.ndarray, mask: np.ndarray, root: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre each 2D pose at its root and divide it by the std of its visible coordinates.

    Args:
        keypoints: ``(N, J, 2)``; mask: ``(N, J)``, > 0 = visible.
        root: root joint; where it is not visible, the mean of the visible joints is the centre.
    Returns:
        ``(normalised (N, J, 2) with missing joints 0, centre (N, 2), scale (N,))`` such that
        ``keypoints ~= normalised * scale + centre`` on visible joints.
    Raises:
        InputError: a pose with fewer than 2 visible joints or no spread.
    """
    vis = np.asarray(mask) > 0
    W = np.where(vis[..., None], np.asarray(keypoints, dtype=np.float64), 0.0)   # missing may be NaN
    n = vis.sum(1)
    if (n < 2).any():
        i = int(np.flatnonzero(n < 2)[0])
        raise InputError(f"pose {i}: {int(n[i])} visible joint(s); RepNet needs at least 2")
    mean = (W * vis[..., None]).sum(1) / n[:, None]
    centre = np.where(vis[:, root, None], W[:, root], mean)
    Wc = np.where(vis[..., None], W - centre[:, None], 0.0)
    cnt = 2 * n
    mu = Wc.sum((1, 2)) / cnt
    var = (np.where(vis[..., None], Wc - mu[:, None, None], 0.0) ** 2).sum((1, 2)) / cnt
    scale = np.sqrt(var)
    if (scale <= 1e-9).any():
        i = int(np.flatnonzero(scale <= 1e-9)[0])
        raise InputError(f"pose {i}: all visible joints at one point; nothing to lift")
    return Wc / scale[:, None, None], centre, scale


def check_train_subjects(subjects) -> None:
    """InputError if ``subjects`` include a Human3.6M test subject (S9, S11; PROTOCOLS.md)."""
    bad = set(subjects) & {"S9", "S11"}
    if bad:
        raise InputError(f"{', '.join(sorted(bad))} are Human3.6M test subjects (PROTOCOLS.md); train on S1, S5, S6, S7, S8")


@dataclass
class H36MSplit:
    """Human3.6M poses of some subjects, h36m17, per (subject, action, camera) sequence.

    ``poses_cam[i]`` ``(T, 17, 3)`` metres in camera ``cams[i]``'s frame (root not subtracted),
    ``gt_2d[i]`` the ground-truth projection (px, with distortion), ``sh_2d[i]`` the
    Stacked-Hourglass detections mapped to h36m17 (``Spine`` missing, :func:`monocap.skeleton.convert`).
    """

    subjects: tuple[str, ...]
    names: list[tuple[str, str, int]]       # (subject, action, camera index)
    poses_cam: list[np.ndarray]
    gt_2d: list[np.ndarray]
    sh_2d: list[np.ndarray]
    sh_mask: list[np.ndarray]


def h36m_split(data_dir: str | Path, subjects, actions=None) -> H36MSplit:
    """Load ``subjects`` of the Human3.6M folder (the VideoPose3D files and cameras.h5)."""
    from ..io.videopose3d import h36m_sequences, load_h36m_2d, load_h36m_3d, load_h36m_cameras
    d = Path(data_dir)
    for f in ("data_3d_h36m.npz", "data_2d_h36m_sh_pt_mpii.npz", "cameras.h5"):
        if not (d / f).is_file():
            raise InputError(f"{d / f}: not found; --h36m must be the folder with the VideoPose3D "
                             f"Human3.6M files (data_3d_h36m.npz, data_2d_h36m_sh_pt_mpii.npz, cameras.h5)")
    d3 = load_h36m_3d(d / "data_3d_h36m.npz")
    d2, _ = load_h36m_2d(d / "data_2d_h36m_sh_pt_mpii.npz")
    cams = load_h36m_cameras(d / "cameras.h5")
    out = H36MSplit(tuple(subjects), [], [], [], [], [])
    for subj, action, P32 in h36m_sequences(d3, subjects, actions):
        for c in range(4):
            cam = cams[subj][c]
            out.names.append((subj, action, c))
            out.poses_cam.append(convert(cam.to_camera(P32), "h36m32", "h36m17")[0].astype(np.float32))
            out.gt_2d.append(convert(cam.project(P32), "h36m32", "h36m17")[0].astype(np.float32))
            sh, m = convert(np.asarray(d2[subj][action][c], dtype=np.float64), "mpii16", "h36m17")
            out.sh_2d.append(sh.astype(np.float32))
            out.sh_mask.append(m.astype(np.float32))
    return out


@dataclass
class TrainingSet:
    """What :func:`monocap.repnet.train.train_repnet` takes: aligned 3D poses, normalised 2D poses
    with visibility (unpaired), the joints never visible in the 2D, and a small paired set for the log."""

    poses_3d: np.ndarray
    keypoints_2d: np.ndarray
    visible: np.ndarray
    ignored_joints: tuple[str, ...]
    validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    description: str
    output_scale: float = 1.0


def make_training_set(poses_3d: np.ndarray, keypoints_2d: np.ndarray, visible: np.ndarray, skeleton: Skeleton, *,
                      val_pairs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None, n_val: int = 2000,
                      seed: int = 0, description: str = "", upright: bool = False) -> TrainingSet:
    """Align the 3D poses, normalise the 2D poses (and with ``upright`` turn them upright,
    :func:`upright_rotation`), find never-visible joints, sample the log's validation pairs from
    ``val_pairs = (2D, visibility, 3D)`` (paired data, used for logging only).

    ``output_scale`` is the median of the inverse alignment scales: multiplying a template-scale
    output by it gives a pose of the training people's median size in metres (what Protocol-I
    MPJPE, which does not align scale, needs)."""
    P, s = align_to_template(poses_3d, skeleton, return_scale=True)
    P = P.astype(np.float32)
    if upright:     # rotate before normalising: the Sec. 5.6 std pools x and y, it is not rotation invariant
        keypoints_2d = rotate_2d(keypoints_2d, upright_rotation(keypoints_2d, visible, skeleton))
    Wn, _, _ = normalise_2d(keypoints_2d, visible, skeleton.root)
    vis = (np.asarray(visible) > 0).astype(np.float32)
    ignored = tuple(skeleton.joints[j] for j in np.flatnonzero(vis.sum(0) == 0))
    val = None
    if val_pairs is not None and n_val > 0:
        val = validation_set(*val_pairs, skeleton, n=n_val, seed=seed, upright=upright)
    return TrainingSet(P, Wn.astype(np.float32), vis, ignored, val, description, float(np.median(1.0 / s)))


def validation_set(keypoints_2d: np.ndarray, visible: np.ndarray, poses_3d: np.ndarray, skeleton: Skeleton, *,
                   n: int = 2000, seed: int = 0, upright: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(normalised 2D, visibility, 3D)`` of ``n`` random pairs (seeded) of paired 2D/3D poses,
    prepared as the lifter's input is (turned upright with ``upright``, then :func:`normalise_2d`):
    what :func:`monocap.repnet.train.train_repnet` scores in its log and selects a model on."""
    W2, V2, G3 = (np.asarray(a) for a in (keypoints_2d, visible, poses_3d))
    if not len(W2) == len(V2) == len(G3):
        raise InputError(f"validation pairs: {len(W2)} 2D poses, {len(V2)} visibility rows, {len(G3)} 3D poses")
    idx = np.random.default_rng(seed).choice(len(W2), size=min(n, len(W2)), replace=False)
    W2i = rotate_2d(W2[idx], upright_rotation(W2[idx], V2[idx], skeleton)) if upright else W2[idx]
    Wv, _, _ = normalise_2d(W2i, V2[idx], skeleton.root)
    return Wv.astype(np.float32), (V2[idx] > 0).astype(np.float32), np.asarray(G3[idx], dtype=np.float64)


def simulated_pairs(sequences, skeleton: Skeleton, *, missing_joints=(), seeds=(0, 1, 2),
                    person_height_px: float = 200.0, projections: tuple[str, ...] = ("weak",),
                    noise_px: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Paired ``(2D, visibility, 3D in the camera frame)`` from 3D ``sequences`` (each ``(T, J, 3)``,
    Y up) seen through the PROTOCOLS.md random camera paths of ``seeds``
    (:func:`monocap.simulate.simulate_observations`; the i-th seed with ``projections[i % n]``, weak
    perspective by default); ``missing_joints`` are marked not visible, as the training 2D has them
    (e.g. ``Spine`` for Stacked-Hourglass detections).  ``noise_px`` > 0 adds N(0, noise_px^2) pixel
    noise to every coordinate (seeded by the camera seed; the person is ``person_height_px`` tall),
    as a detector's 2D would have."""
    from ..simulate import simulate_observations
    miss = [skeleton.index(n) for n in missing_joints]
    W, G = [], []
    for P in sequences:
        for i, s in enumerate(seeds):
            obs = simulate_observations(np.asarray(P, dtype=np.float64), skeleton, seed=int(s),
                                        person_height_px=person_height_px,
                                        projection=projections[i % len(projections)])
            w = obs.keypoints_2d_clean
            if noise_px > 0:
                w = w + np.random.default_rng(20000 + int(s)).normal(0.0, noise_px, w.shape)
            W.append(w)
            G.append(obs.poses_cam)
    if not W:
        raise InputError("simulated validation pairs: no 3D sequences given")
    Wa = np.concatenate(W)
    V = np.ones(Wa.shape[:2], dtype=np.float32)
    V[:, miss] = 0.0
    return Wa, V, np.concatenate(G)


def h36m_training_set(data_dir, subjects=("S1", "S5", "S6", "S7", "S8"), input_2d: str = "sh", *,
                      n_val: int = 2000, seed: int = 0, upright: bool = False,
                      extra_3d=(), extra_2d: tuple[np.ndarray, np.ndarray] | None = None) -> TrainingSet:
    """Human3.6M training data per PROTOCOLS.md: 3D poses of ``subjects`` (each frame once) and the
    2D of all four cameras, ``input_2d`` = ``"sh"`` (Stacked-Hourglass detections) or ``"gt"``
    (ground-truth projections).  The two are shuffled independently during training.

    ``extra_3d``: more h36m17 3D pose arrays ``(T, 17, 3)`` (e.g. CMU MoCap) added to the critic's
    real poses; they have no 2D and take no part in the validation pairs.  ``extra_2d``: more
    ``(2D (M, 17, 2) px, visibility (M, 17))`` for the generator, unpaired like the rest (e.g. the
    :func:`simulated_pairs` views of ``extra_3d``)."""
    from ..skeleton import get_skeleton
    if input_2d not in ("sh", "gt"):
        raise InputError(f"input_2d must be 'sh' or 'gt', got {input_2d!r}")
    check_train_subjects(subjects)
    sk = get_skeleton("h36m17")
    sp = h36m_split(data_dir, subjects)
    P3 = np.concatenate([p for p, (_, _, c) in zip(sp.poses_cam, sp.names) if c == 0])
    n_h36m = len(P3)
    extra = [np.asarray(p, dtype=np.float32) for p in extra_3d]
    for i, p in enumerate(extra):
        if p.ndim != 3 or p.shape[1:] != (sk.num_joints, 3) or not np.isfinite(p).all():
            raise InputError(f"extra_3d[{i}]: expected finite (T, {sk.num_joints}, 3) h36m17 poses, got {p.shape}")
    if extra:
        P3 = np.concatenate([P3, *extra])
    if input_2d == "sh":
        W, V = np.concatenate(sp.sh_2d), np.concatenate(sp.sh_mask)
    else:
        W = np.concatenate(sp.gt_2d)
        V = np.ones(W.shape[:2], dtype=np.float32)
    G = np.concatenate(sp.poses_cam)
    desc = (f"Human3.6M {', '.join(subjects)}: {n_h36m} 3D poses, {len(W)} 2D poses "
            f"({'Stacked-Hourglass detections' if input_2d == 'sh' else 'ground-truth projections'}, 4 cameras)"
            + (f"; {len(P3) - n_h36m} more 3D poses from {len(extra)} sequence(s)" if extra else ""))
    W_train, V_train = W, V
    if extra_2d is not None:
        W2, V2 = (np.asarray(a, dtype=np.float32) for a in extra_2d)
        if W2.ndim != 3 or W2.shape[1:] != (sk.num_joints, 2) or V2.shape != W2.shape[:2]:
            raise InputError(f"extra_2d: expected (M, {sk.num_joints}, 2) keypoints and (M, {sk.num_joints}) "
                             f"visibility, got {W2.shape} and {V2.shape}")
        W_train, V_train = np.concatenate([W, W2]), np.concatenate([V, V2])
        desc += f"; {len(W2)} more 2D poses"
    return make_training_set(P3, W_train, V_train, sk, val_pairs=(W, V, G), n_val=n_val, seed=seed,
                             description=desc, upright=upright)
