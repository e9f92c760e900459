"""Converters between joint sets: each target joint as a documented weighted mean of source joints
(:class:`JointMap`, :func:`get_joint_map`) and :func:`convert` of keypoints with their confidence.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .builtins import CMU31_NAMES, CMU38_NAMES, H36M17_NAMES, H36M32_NAMES, H36M32_TO_17, builtin_mismatch, get_skeleton
from .core import Skeleton

__all__ = ["JointMap", "get_joint_map", "convert"]


@dataclass(frozen=True)
class JointMap:
    """Each target joint as a weighted mean of source joints (empty = not available).

    ``doc`` lists, joint by joint, where each target joint comes from.
    """

    source: str
    target: str
    rows: tuple[tuple[tuple[int, float], ...], ...]
    doc: tuple[str, ...]

    @property
    def missing(self) -> tuple[str, ...]:
        """The target joints the source does not have (e.g. ``Spine`` for mpii16 -> h36m17)."""
        tgt = get_skeleton(self.target)
        return tuple(tgt.joints[t] for t, row in enumerate(self.rows) if not row)

    @property
    def matrix(self) -> np.ndarray:
        """(J_target, J_source) weights; an all-zero row is a joint the source lacks."""
        M = np.zeros((len(self.rows), len(get_skeleton(self.source).joints)))
        for t, row in enumerate(self.rows):
            for s, w in row:
                M[t, s] = w
        return M


def _map(source: str, target: str, spec: Sequence[tuple[str, Sequence[str] | str | None, str]]) -> JointMap:
    src = get_skeleton(source)
    tgt = get_skeleton(target)
    by_target = {t: (s, note) for t, s, note in spec}
    rows: list[tuple[tuple[int, float], ...]] = []
    doc: list[str] = []
    for name in tgt.joints:
        s, note = by_target[name]
        if s is None:
            rows.append(())
            doc.append(f"{name} <- (not available) {note}".rstrip())
            continue
        names = [s] if isinstance(s, str) else list(s)
        w = 1.0 / len(names)
        rows.append(tuple((src.index(n), w) for n in names))
        doc.append(f"{name} <- {' + '.join(names) if len(names) == 1 else 'mean(' + ', '.join(names) + ')'} {note}".rstrip())
    return JointMap(source, target, tuple(rows), tuple(doc))


_MAP_SPECS: dict[tuple[str, str], list[tuple[str, Sequence[str] | str | None, str]]] = {
    ("h36m32", "h36m17"): [(H36M17_NAMES[k], H36M32_NAMES[i], "") for k, i in enumerate(H36M32_TO_17)],
    # The thesis's (RepNet's) SH <-> H36M correspondence, checked on the data (median image distance
    # of SH detections to projected H36M joints, S1/S5/S9, 4 cameras): MPII thorax -> H36M Thorax
    # 14 px, upper neck -> Neck/Nose 18 px, head top -> Head 23 px; H36M Spine has no MPII joint
    # (the MPII thorax is 43 px from it, which is what 3d-pose-baseline's map pairs it with).
    ("mpii16", "h36m17"): [
        ("Hip", "Pelvis", ""), ("RHip", "RHip", ""), ("RKnee", "RKnee", ""), ("RFoot", "RAnkle", ""),
        ("LHip", "LHip", ""), ("LKnee", "LKnee", ""), ("LFoot", "LAnkle", ""),
        ("Spine", None, "(MPII has no spine joint)"),
        ("Thorax", "Thorax", ""), ("Neck/Nose", "UpperNeck", "(upper neck; ~18 px from the H36M joint)"),
        ("Head", "HeadTop", "(head top; ~23 px from the H36M head end)"),
        ("LShoulder", "LShoulder", ""), ("LElbow", "LElbow", ""), ("LWrist", "LWrist", ""),
        ("RShoulder", "RShoulder", ""), ("RElbow", "RElbow", ""), ("RWrist", "RWrist", ""),
    ],
    ("h36m17", "mpii16"): [
        ("RAnkle", "RFoot", ""), ("RKnee", "RKnee", ""), ("RHip", "RHip", ""), ("LHip", "LHip", ""),
        ("LKnee", "LKnee", ""), ("LAnkle", "LFoot", ""), ("Pelvis", "Hip", ""),
        ("Thorax", "Thorax", ""), ("UpperNeck", "Neck/Nose", ""),
        ("HeadTop", "Head", ""), ("RWrist", "RWrist", ""), ("RElbow", "RElbow", ""),
        ("RShoulder", "RShoulder", ""), ("LShoulder", "LShoulder", ""), ("LElbow", "LElbow", ""),
        ("LWrist", "LWrist", ""),
    ],
    ("coco17", "h36m17"): [
        ("Hip", ("left_hip", "right_hip"), "(hip centre)"), ("RHip", "right_hip", ""),
        ("RKnee", "right_knee", ""), ("RFoot", "right_ankle", ""), ("LHip", "left_hip", ""),
        ("LKnee", "left_knee", ""), ("LFoot", "left_ankle", ""),
        ("Spine", ("left_hip", "right_hip", "left_shoulder", "right_shoulder"), "(approximation: torso centre)"),
        ("Thorax", ("left_shoulder", "right_shoulder"), "(shoulder centre)"),
        ("Neck/Nose", "nose", ""),
        ("Head", ("left_ear", "right_ear"), "(approximation: ear centre, below the H36M head top)"),
        ("LShoulder", "left_shoulder", ""), ("LElbow", "left_elbow", ""), ("LWrist", "left_wrist", ""),
        ("RShoulder", "right_shoulder", ""), ("RElbow", "right_elbow", ""), ("RWrist", "right_wrist", ""),
    ],
    # CMU BVH nodes (with end sites) onto the H36M mocap skeleton.  The CMU BVH files have a
    # zero-length thorax (cmu/README.md), so "Neck" is the closest node to the H36M thorax.
    ("cmu38", "h36m32"): [
        ("Hips", "Hips", ""), ("RightUpLeg", "RightHip", ""), ("RightLeg", "RightKnee", ""),
        ("RightFoot", "RightAnkle", ""), ("RightToeBase", "RightToe", ""), ("RightToeSite", "RightToe_end", ""),
        ("LeftUpLeg", "LeftHip", ""), ("LeftLeg", "LeftKnee", ""), ("LeftFoot", "LeftAnkle", ""),
        ("LeftToeBase", "LeftToe", ""), ("LeftToeSite", "LeftToe_end", ""),
        ("Spine", "Hips", "(coincides with the root, as in H36M)"), ("Spine1", "Chest2", ""),
        ("Neck", "Neck", "(end of CMU lowerneck)"), ("Head", "Head", ""), ("HeadSite", "Head_end", ""),
        ("LeftShoulder", "Neck", "(coincides with Neck, as in H36M)"), ("LeftArm", "LeftShoulder", ""),
        ("LeftForeArm", "LeftElbow", ""), ("LeftHand", "LeftWrist", ""), ("LeftHandThumb", "LThumb", ""),
        ("LeftThumbSite", "LThumb_end", ""), ("L_Wrist_End", "LFingers", ""), ("LeftWristSite", "LFingers_end", ""),
        ("RightShoulder", "Neck", "(coincides with Neck, as in H36M)"), ("RightArm", "RightShoulder", ""),
        ("RightForeArm", "RightElbow", ""), ("RightHand", "RightWrist", ""), ("RightHandThumb", "RThumb", ""),
        ("RightThumbSite", "RThumb_end", ""), ("R_Wrist_End", "RFingers", ""), ("RightWristSite", "RFingers_end", ""),
    ],
}


def _compose(a: JointMap, b: JointMap) -> JointMap:
    M = b.matrix @ a.matrix
    rows = tuple(tuple((int(s), float(M[t, s])) for s in np.flatnonzero(M[t])) for t in range(M.shape[0]))
    doc = []
    for line, row in zip(b.doc, b.rows):
        name = line.split(" <- ")[0]
        srcs = [a.doc[s].split(" <- ", 1)[1] for s, _ in row]
        doc.append(f"{name} <- " + (" & ".join(srcs) if srcs else "(not available)"))
    return JointMap(a.source, b.target, rows, tuple(doc))


@lru_cache(maxsize=None)
def get_joint_map(source: str, target: str) -> JointMap:
    """The documented mapping from joint set ``source`` to ``target`` (built-in names; the name of
    a loaded Skeleton can be passed, since loading refuses a built-in name on other joints).

    Available: h36m32->h36m17, mpii16<->h36m17, coco17->h36m17, cmu38->h36m32/h36m17,
    cmu31->h36m17 (via cmu38, end sites not used... see :func:`convert`).
    """
    if (source, target) in _MAP_SPECS:
        return _map(source, target, _MAP_SPECS[(source, target)])
    if (source, target) == ("cmu38", "h36m17"):
        return _compose(get_joint_map("cmu38", "h36m32"), get_joint_map("h36m32", "h36m17"))
    if (source, target) == ("cmu31", "h36m17"):
        # Same as cmu38 but the H36M head top (CMU Head_end) is not available without end sites.
        m38 = get_joint_map("cmu38", "h36m17")
        n38, n31 = CMU38_NAMES, CMU31_NAMES
        rows: list[tuple[tuple[int, float], ...]] = []
        doc: list[str] = []
        for row, line in zip(m38.rows, m38.doc):
            if all(not n38[s].endswith("_end") for s, _ in row):
                rows.append(tuple((n31.index(n38[s]), w) for s, w in row))
                doc.append(line)
            else:
                rows.append(())
                doc.append(line.split(" <- ")[0] + " <- (not available: end site)")
        return JointMap("cmu31", "h36m17", tuple(rows), tuple(doc))
    known = sorted({*_MAP_SPECS, ("cmu38", "h36m17"), ("cmu31", "h36m17")})
    raise KeyError(f"no joint mapping from {source!r} to {target!r}; available: "
                   + ", ".join(f"{a}->{b}" for a, b in known))


def _map_name(skeleton: str | Skeleton, what: str) -> str:
    """The built-in name a joint map is looked up by.  A :class:`Skeleton` must have its
    built-in's joints and parents; a name is trusted, because every Skeleton read from a file
    (:func:`skeleton_from_json`: ``--skeleton-file``, monocap npz, model headers) was checked at
    load time, so ``skeleton.name`` of a loaded skeleton names its content."""
    if isinstance(skeleton, Skeleton):
        why = builtin_mismatch(skeleton)
        if why:
            raise KeyError(f"{what}: {why}")
        return skeleton.name
    return skeleton


def convert(points: ArrayLike, source: str | Skeleton, target: str | Skeleton,
            confidence: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Convert keypoints ``(..., J_src, d)`` between joint sets.

    ``source`` and ``target`` are built-in names or :class:`Skeleton` objects; a Skeleton that
    carries a built-in name with other joints/parents raises KeyError instead of being converted
    with the built-in's map (see :func:`builtin_mismatch`).

    Returns ``(points (..., J_tgt, d), confidence (..., J_tgt))``.  A target joint that is a mean
    of several source joints gets the minimum of their confidences; a joint the source lacks is
    returned as 0 with confidence 0 (missing).
    """
    source, target = _map_name(source, "convert source"), _map_name(target, "convert target")
    jm = get_joint_map(source, target)
    points = np.asarray(points, dtype=np.float64)
    J = len(get_skeleton(source).joints)
    if points.ndim < 2 or points.shape[-2] != J:
        raise ValueError(f"points: expected (..., {J}, d) for {source!r}, got {points.shape}")
    conf = np.ones(points.shape[:-1]) if confidence is None else np.asarray(confidence, dtype=np.float64)
    if conf.shape != points.shape[:-1]:
        raise ValueError(f"confidence: expected shape {points.shape[:-1]}, got {conf.shape}")
    M = jm.matrix
    valid = conf > 0
    out = np.einsum("ts,...sd->...td", M, np.where(valid[..., None], points, 0.0))
    out_conf = np.zeros(points.shape[:-2] + (M.shape[0],))
    for t, row in enumerate(jm.rows):
        if row:
            out_conf[..., t] = np.min(np.stack([conf[..., s] for s, _ in row], -1), -1)
    out[out_conf <= 0] = 0.0
    return out, out_conf
