"""Skeletons as data, Kinematic Chain Space matrices, and joint-set converters.

One concept a module, each importing only those above it in this list:

* :mod:`.core` -- :class:`Skeleton` (names, parents, left/right pairs, extra links, rest pose), the
  KCS matrices C, D and Psi (Eqs. 4.35-4.37) and the conventions they follow;
* :mod:`.builtins` -- the built-in skeletons as data and :func:`get_skeleton`;
* :mod:`.custom` -- custom skeletons from JSON (``--skeleton-file``, npz files, model headers);
* :mod:`.jointmaps` -- documented joint maps between the built-ins and :func:`convert`.

This package only hands their names on: ``from monocap.skeleton import X`` for each.
"""
from __future__ import annotations

from .builtins import (
    CMU31_NAMES,
    CMU38_NAMES,
    COCO17_NAMES,
    H36M17_NAMES,
    H36M32_NAMES,
    H36M32_TO_17,
    MPII16_NAMES,
    BuiltinDef,
    builtin_defs,
    builtin_mismatch,
    get_skeleton,
    list_skeletons,
)
from .core import Skeleton, bone_lengths, bones_from_poses, kcs_psi, lr_by_name, poses_from_bones
from .custom import load_skeleton_file, resolve_skeleton, skeleton_from_json
from .jointmaps import JointMap, convert, get_joint_map

__all__ = [
    # core
    "Skeleton", "bones_from_poses", "poses_from_bones", "kcs_psi", "bone_lengths", "lr_by_name",
    # builtins
    "get_skeleton", "list_skeletons", "builtin_mismatch", "builtin_defs", "BuiltinDef",
    "H36M32_NAMES", "H36M17_NAMES", "H36M32_TO_17", "MPII16_NAMES", "COCO17_NAMES", "CMU38_NAMES", "CMU31_NAMES",
    # custom
    "skeleton_from_json", "load_skeleton_file", "resolve_skeleton",
    # jointmaps
    "convert", "JointMap", "get_joint_map",
]
