"""The built-in skeletons as data (:class:`BuiltinDef`: joint names, parents, left/right pairs,
extra rigid links, the joints of each arm) and :func:`get_skeleton`, which gives them their CMU mean
pose (``monocap/data/mean_poses.npz``) as ``rest_pose``.

Rest/mean poses are in metres, root at the origin, Y up, the person facing +Z, their left side at
+X (the CMU BVH rest frame, :mod:`monocap.skeleton.core`).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Sequence

import numpy as np

from .core import Skeleton, lr_by_name

__all__ = [
    "BuiltinDef",
    "builtin_defs",
    "get_skeleton",
    "list_skeletons",
    "builtin_mismatch",
    "H36M32_NAMES",
    "H36M17_NAMES",
    "H36M32_TO_17",
    "MPII16_NAMES",
    "COCO17_NAMES",
    "CMU38_NAMES",
    "CMU31_NAMES",
]


H36M32_NAMES = (
    "Hips", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "RightToeSite",
    "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "LeftToeSite",
    "Spine", "Spine1", "Neck", "Head", "HeadSite",
    "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand", "LeftHandThumb", "LeftThumbSite",
    "L_Wrist_End", "LeftWristSite",
    "RightShoulder", "RightArm", "RightForeArm", "RightHand", "RightHandThumb", "RightThumbSite",
    "R_Wrist_End", "RightWristSite",
)
# VideoPose3D common/h36m_dataset.py
_H36M32_PARENTS = (-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14, 12,
                   16, 17, 18, 19, 20, 19, 22, 12, 24, 25, 26, 27, 28, 27, 30)
_H36M32_LEFT = (6, 7, 8, 9, 10, 16, 17, 18, 19, 20, 21, 22, 23)
_H36M32_RIGHT = (1, 2, 3, 4, 5, 24, 25, 26, 27, 28, 29, 30, 31)

H36M17_NAMES = ("Hip", "RHip", "RKnee", "RFoot", "LHip", "LKnee", "LFoot", "Spine", "Thorax",
                "Neck/Nose", "Head", "LShoulder", "LElbow", "LWrist", "RShoulder", "RElbow", "RWrist")
_H36M17_PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15)
#: h36m32 index of each h36m17 joint (VideoPose3D keeps these 17).
H36M32_TO_17 = (0, 1, 2, 3, 6, 7, 8, 12, 13, 14, 15, 17, 18, 19, 25, 26, 27)

MPII16_NAMES = ("RAnkle", "RKnee", "RHip", "LHip", "LKnee", "LAnkle", "Pelvis", "Thorax",
                "UpperNeck", "HeadTop", "RWrist", "RElbow", "RShoulder", "LShoulder", "LElbow", "LWrist")
_MPII16_PARENTS = (1, 2, 6, 6, 3, 4, -1, 6, 7, 8, 11, 12, 7, 7, 13, 14)

COCO17_NAMES = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder",
                "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
                "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")
# COCO has no pelvis or neck: the tree hangs from the nose, shoulders from the nose, hips from
# the shoulders of their side; the two rigid torso widths are extra links.
_COCO17_PARENTS = (-1, 0, 0, 1, 2, 0, 0, 5, 6, 7, 8, 5, 6, 11, 12, 13, 14)
_COCO17_EXTRA = ((5, 6), (11, 12))

# The 38 nodes of the CMU BVH files (31 joints + 7 end sites named '<parent>_end'), the order of
# ../shared/data/cmu/bvh/*.bvh and cmu/positions/*.npz.
CMU38_NAMES = (
    "Hips", "LHipJoint", "LeftHip", "LeftKnee", "LeftAnkle", "LeftToe", "LeftToe_end",
    "RHipJoint", "RightHip", "RightKnee", "RightAnkle", "RightToe", "RightToe_end",
    "lowerback", "Chest", "Chest2", "lowerneck", "Neck", "Head", "Head_end",
    "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "lhand", "LFingers", "LFingers_end",
    "LThumb", "LThumb_end", "RightCollar", "RightShoulder", "RightElbow", "RightWrist", "rhand",
    "RFingers", "RFingers_end", "RThumb", "RThumb_end",
)
_CMU38_PARENTS = (-1, 0, 1, 2, 3, 4, 5, 0, 7, 8, 9, 10, 11, 0, 13, 14, 15, 16, 17, 18, 15, 20,
                  21, 22, 23, 24, 25, 23, 27, 15, 29, 30, 31, 32, 33, 34, 32, 36)


def _drop_end_sites(names: Sequence[str], parents: Sequence[int]) -> tuple[tuple[str, ...], tuple[int, ...]]:
    keep = [i for i, n in enumerate(names) if not n.endswith("_end")]
    new = {o: k for k, o in enumerate(keep)}
    return tuple(names[i] for i in keep), tuple(-1 if parents[i] == -1 else new[parents[i]] for i in keep)


CMU31_NAMES, _CMU31_PARENTS = _drop_end_sites(CMU38_NAMES, _CMU38_PARENTS)


@dataclass(frozen=True)
class BuiltinDef:
    """One built-in skeleton: the :class:`Skeleton` fields, and facts other modules look up by it.

    Args:
        joints, parents, left, right, extra_bones: as in :class:`Skeleton`.
        arms: ``(left arm, right arm)``, each the names of its shoulder, elbow and wrist joints
            (the arm occluded in Fig. 4.15, :func:`monocap.simulate.arm_joint_names`).
    """

    joints: tuple[str, ...]
    parents: tuple[int, ...]
    left: tuple[int, ...]
    right: tuple[int, ...]
    arms: tuple[tuple[str, str, str], tuple[str, str, str]]
    extra_bones: tuple[tuple[int, int], ...] = ()


_CMU_ARMS = (("LeftShoulder", "LeftElbow", "LeftWrist"), ("RightShoulder", "RightElbow", "RightWrist"))


@lru_cache(maxsize=None)
def builtin_defs() -> dict[str, BuiltinDef]:
    """Every built-in skeleton by name (one shared dict: do not modify it)."""
    cmu38_lr, cmu31_lr = lr_by_name(CMU38_NAMES), lr_by_name(CMU31_NAMES)
    return {
        "h36m32": BuiltinDef(H36M32_NAMES, _H36M32_PARENTS, _H36M32_LEFT, _H36M32_RIGHT,
                             arms=(("LeftArm", "LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm", "RightHand"))),
        "h36m17": BuiltinDef(H36M17_NAMES, _H36M17_PARENTS, left=(4, 5, 6, 11, 12, 13), right=(1, 2, 3, 14, 15, 16),
                             arms=(("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"))),
        "mpii16": BuiltinDef(MPII16_NAMES, _MPII16_PARENTS, left=(3, 4, 5, 13, 14, 15), right=(2, 1, 0, 12, 11, 10),
                             arms=(("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"))),
        "coco17": BuiltinDef(COCO17_NAMES, _COCO17_PARENTS, left=(1, 3, 5, 7, 9, 11, 13, 15),
                             right=(2, 4, 6, 8, 10, 12, 14, 16), extra_bones=_COCO17_EXTRA,
                             arms=(("left_shoulder", "left_elbow", "left_wrist"),
                                   ("right_shoulder", "right_elbow", "right_wrist"))),
        "cmu38": BuiltinDef(CMU38_NAMES, _CMU38_PARENTS, *cmu38_lr, arms=_CMU_ARMS),
        "cmu31": BuiltinDef(CMU31_NAMES, _CMU31_PARENTS, *cmu31_lr, arms=_CMU_ARMS),
    }


def list_skeletons() -> list[str]:
    """Names of the built-in skeletons."""
    return sorted(builtin_defs())


@lru_cache(maxsize=None)
def _mean_poses() -> dict[str, np.ndarray]:
    try:
        with resources.files("monocap.data").joinpath("mean_poses.npz").open("rb") as fh:
            z = np.load(fh)
            return {k: z[k].astype(np.float64) for k in z.files}
    except FileNotFoundError:
        return {}


@lru_cache(maxsize=None)
def get_skeleton(name: str) -> Skeleton:
    """A built-in skeleton by name (``h36m32``, ``h36m17``, ``mpii16``, ``coco17``, ``cmu31``,
    ``cmu38``), with its CMU mean pose as ``rest_pose``.

    Example:
        >>> sk = get_skeleton("h36m17")
        >>> sk.num_joints, sk.num_bones
        (17, 16)
    """
    defs = builtin_defs()
    if name not in defs:
        raise KeyError(f"unknown skeleton {name!r}; built-in skeletons: {', '.join(sorted(defs))} "
                       f"(or give a JSON file with --skeleton-file)")
    d = defs[name]
    return Skeleton(name=name, joints=d.joints, parents=d.parents, left=d.left, right=d.right,
                    extra_bones=d.extra_bones, rest_pose=_mean_poses().get(name))




def builtin_mismatch(skeleton: Skeleton) -> str | None:
    """Why ``skeleton`` may not carry its name, or None.

    A skeleton whose name is a built-in one must have that built-in's joints and parents: every
    converter (:func:`get_joint_map`, :func:`convert`) and the CLI pick a joint map by name, and
    would otherwise apply the built-in map to other joints.  Left/right pairs, extra bones and
    the rest pose may differ (they do not change which joint is which).
    """
    defs = builtin_defs()
    if skeleton.name not in defs:
        return None
    ref_joints, ref_parents = defs[skeleton.name].joints, defs[skeleton.name].parents
    if skeleton.joints == ref_joints and skeleton.parents == ref_parents:
        return None
    if len(skeleton.joints) != len(ref_joints):
        what = f"{len(skeleton.joints)} joints, the built-in has {len(ref_joints)}"
    elif skeleton.joints != ref_joints:
        j = next(i for i, (a, b) in enumerate(zip(skeleton.joints, ref_joints)) if a != b)
        what = f"joint {j} is {skeleton.joints[j]!r}, the built-in's is {ref_joints[j]!r}"
    else:
        j = next(i for i, (a, b) in enumerate(zip(skeleton.parents, ref_parents)) if a != b)
        what = f"joint {j} ({skeleton.joints[j]}) has parent {skeleton.parents[j]}, the built-in's {ref_parents[j]}"
    return (f"skeleton name {skeleton.name!r} is a built-in skeleton's, but these joints/parents differ "
            f"from it ({what}); give the custom skeleton another name")
