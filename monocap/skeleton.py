"""Skeletons as data, Kinematic Chain Space matrices, and joint-set converters.

A :class:`Skeleton` is a tree of named joints (``parents[root] == -1``), its left/right pairs,
optional extra rigid links (thesis Sec. 4.2.6.3: e.g. two hands holding one object) and an
optional rest pose in metres.  Bones are ``(parent, child)`` pairs for every non-root joint,
followed by the extra links.

Convention (thesis Sec. 4.2.2 writes a pose as ``X in R^{3 x J}``, a column per joint; the code
uses rows, ``(..., J, 3)``):

* ``C`` (J, b), Eq. 4.35: ``B = X C``; column k has +1 at the bone's child and -1 at its parent,
  so bone vectors point away from the root.  In row form ``bones = C.T @ poses``.
* ``D`` (b, J), Eq. 4.36: ``X = B D`` reproduces the root-relative pose (root at the origin);
  rows of extra links are zero.  In row form ``poses = D.T @ bones``.
* ``Psi = B^T B`` (b, b), Eq. 4.37: squared bone lengths on the diagonal.

Rest/mean poses are in metres, root at the origin, **Y up, the person facing +Z, their left
side at +X** (the CMU BVH rest frame).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError, describe_value

__all__ = [
    "Skeleton",
    "get_skeleton",
    "list_skeletons",
    "skeleton_from_json",
    "load_skeleton_file",
    "builtin_mismatch",
    "convert",
    "JointMap",
    "get_joint_map",
    "bones_from_poses",
    "poses_from_bones",
    "kcs_psi",
    "bone_lengths",
]


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A kinematic tree of named joints.

    Args:
        name: identifier (a built-in name or the name of a custom skeleton).
        joints: joint names, length J.
        parents: parent index per joint, ``-1`` for the single root.
        left, right: paired joint indices (``left[i]`` mirrors ``right[i]``).
        extra_bones: extra rigid links ``(i, j)`` beyond the tree (thesis Sec. 4.2.6.3).
        rest_pose: optional ``(J, 3)`` pose in metres (Y up, facing +Z, root at origin), used as
            the initial bone configuration B0 of the KCS method (Sec. 4.2.5).
    """

    name: str
    joints: tuple[str, ...]
    parents: tuple[int, ...]
    left: tuple[int, ...] = ()
    right: tuple[int, ...] = ()
    extra_bones: tuple[tuple[int, int], ...] = ()
    rest_pose: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        J = len(self.joints)
        where = f"skeleton {self.name!r}"
        if J < 2:
            raise ValueError(f"{where}: needs at least 2 joints, got {J}")
        if len(self.parents) != J:
            raise ValueError(f"{where}: {J} joint names but {len(self.parents)} parents")
        if len(set(self.joints)) != J:
            dup = sorted({n for n in self.joints if self.joints.count(n) > 1})
            raise ValueError(f"{where}: duplicate joint names {dup}")
        roots = [i for i, p in enumerate(self.parents) if p == -1]
        if len(roots) != 1:
            raise ValueError(f"{where}: needs exactly one root (parent -1), found {len(roots)}")
        for i, p in enumerate(self.parents):
            if p != -1 and not 0 <= p < J:
                raise ValueError(f"{where}: joint {i} ({self.joints[i]}) has parent {p} outside 0..{J - 1}")
        # Every joint must reach the root without a cycle.
        for i in range(J):
            seen, k = set(), i
            while k != -1:
                if k in seen:
                    raise ValueError(f"{where}: parents contain a cycle through joint {i} ({self.joints[i]})")
                seen.add(k)
                k = self.parents[k]
        if len(self.left) != len(self.right):
            raise ValueError(f"{where}: {len(self.left)} left joints but {len(self.right)} right joints")
        for i in (*self.left, *self.right):
            if not 0 <= i < J:
                raise ValueError(f"{where}: left/right index {i} outside 0..{J - 1}")
        for a, b in self.extra_bones:
            if not (0 <= a < J and 0 <= b < J) or a == b:
                raise ValueError(f"{where}: extra bone ({a}, {b}) must join two different joints in 0..{J - 1}")
        if self.rest_pose is not None:
            rp = np.asarray(self.rest_pose, dtype=np.float64)
            if rp.shape != (J, 3) or not np.isfinite(rp).all():
                raise ValueError(f"{where}: rest_pose must be a finite ({J}, 3) array, got shape {rp.shape}")
            rp = rp - rp[self.root]
            rp.setflags(write=False)
            object.__setattr__(self, "rest_pose", rp)

    # ------------------------------------------------------------------ structure
    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def root(self) -> int:
        return self.parents.index(-1)

    @property
    def bones(self) -> tuple[tuple[int, int], ...]:
        """``(parent, child)`` for every tree bone, in joint order, then the extra links."""
        tree = tuple((p, i) for i, p in enumerate(self.parents) if p != -1)
        return tree + tuple(self.extra_bones)

    @property
    def num_bones(self) -> int:
        return len(self.bones)

    @property
    def num_tree_bones(self) -> int:
        return self.num_joints - 1

    def index(self, name: str) -> int:
        try:
            return self.joints.index(name)
        except ValueError:
            raise KeyError(f"skeleton {self.name!r} has no joint {name!r}; joints: {', '.join(self.joints)}") from None

    # ------------------------------------------------------------------ KCS matrices
    @property
    def C(self) -> np.ndarray:
        """(J, b) joints -> bones, Eq. 4.35 (read-only)."""
        return _kcs_c(self)

    @property
    def D(self) -> np.ndarray:
        """(b, J) bones -> root-relative joints, Eq. 4.36 (read-only)."""
        return _kcs_d(self)

    # ------------------------------------------------------------------ pairs
    @property
    def bone_pairs(self) -> tuple[tuple[int, int], ...]:
        """Indices into :attr:`bones` of left/right symmetric bone pairs."""
        mirror = {**dict(zip(self.left, self.right)), **dict(zip(self.right, self.left))}
        lookup = {b: k for k, b in enumerate(self.bones)}
        pairs = []
        for k, (p, c) in enumerate(self.bones[: self.num_tree_bones]):
            if c in self.left:
                mp, mc = mirror.get(p, p), mirror[c]
                if (mp, mc) in lookup:
                    pairs.append((k, lookup[(mp, mc)]))
        return tuple(pairs)

    def flip_indices(self) -> np.ndarray:
        """(J,) permutation that swaps every left joint with its right partner."""
        perm = np.arange(self.num_joints)
        perm[list(self.left)] = self.right
        perm[list(self.right)] = self.left
        return perm

    # ------------------------------------------------------------------ (de)serialisation
    def to_json(self) -> str:
        d = {
            "name": self.name,
            "joints": list(self.joints),
            "parents": list(self.parents),
            "left": list(self.left),
            "right": list(self.right),
            "extra_bones": [list(b) for b in self.extra_bones],
        }
        if self.rest_pose is not None:
            d["rest_pose"] = np.round(self.rest_pose, 6).tolist()
        return json.dumps(d)

    def with_extra_bones(self, extra: Sequence[Sequence[int]]) -> "Skeleton":
        return Skeleton(self.name, self.joints, self.parents, self.left, self.right,
                        tuple(self.extra_bones) + tuple((int(a), int(b)) for a, b in extra),
                        self.rest_pose)

    def __repr__(self) -> str:
        return f"Skeleton({self.name!r}, J={self.num_joints}, bones={self.num_bones})"


@lru_cache(maxsize=64)
def _kcs_c(sk: Skeleton) -> np.ndarray:
    C = np.zeros((sk.num_joints, sk.num_bones))
    for k, (p, c) in enumerate(sk.bones):
        C[c, k] = 1.0
        C[p, k] = -1.0
    C.setflags(write=False)
    return C


@lru_cache(maxsize=64)
def _kcs_d(sk: Skeleton) -> np.ndarray:
    D = np.zeros((sk.num_bones, sk.num_joints))
    bone_of_child = {c: k for k, (p, c) in enumerate(sk.bones[: sk.num_tree_bones])}
    for j in range(sk.num_joints):
        k = j
        while sk.parents[k] != -1:
            D[bone_of_child[k], j] = 1.0
            k = sk.parents[k]
    D.setflags(write=False)
    return D


def bones_from_poses(poses: ArrayLike, skeleton: Skeleton) -> np.ndarray:
    """Bone vectors ``(..., b, d)`` of poses ``(..., J, d)`` (Eq. 4.35, ``B = X C``)."""
    poses = np.asarray(poses)
    _check_joints(poses, skeleton, "poses")
    return np.einsum("jb,...jd->...bd", skeleton.C, poses)


def poses_from_bones(bones: ArrayLike, skeleton: Skeleton) -> np.ndarray:
    """Root-relative poses ``(..., J, d)`` from bones ``(..., b, d)`` (Eq. 4.36, ``X = B D``)."""
    bones = np.asarray(bones)
    if bones.ndim < 2 or bones.shape[-2] != skeleton.num_bones:
        raise ValueError(f"bones: expected shape (..., {skeleton.num_bones}, d) for skeleton "
                         f"{skeleton.name!r}, got {bones.shape}")
    return np.einsum("bj,...bd->...jd", skeleton.D, bones)


def kcs_psi(poses: ArrayLike, skeleton: Skeleton) -> np.ndarray:
    """KCS matrix ``Psi = B^T B`` ``(..., b, b)`` (Eq. 4.37) of poses ``(..., J, 3)``."""
    B = bones_from_poses(poses, skeleton)
    return B @ np.swapaxes(B, -1, -2)


def bone_lengths(poses: ArrayLike, skeleton: Skeleton) -> np.ndarray:
    """Bone lengths ``(..., b)`` of poses ``(..., J, d)``, in the poses' unit."""
    return np.linalg.norm(bones_from_poses(poses, skeleton), axis=-1)


def _check_joints(arr: np.ndarray, skeleton: Skeleton, what: str) -> None:
    if arr.ndim < 2 or arr.shape[-2] != skeleton.num_joints:
        raise ValueError(f"{what}: expected shape (..., {skeleton.num_joints}, d) for skeleton "
                         f"{skeleton.name!r} ({skeleton.num_joints} joints), got {arr.shape}")


# ====================================================================== built-in skeletons
_H36M32_NAMES = (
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


def _lr_by_name(names: Sequence[str]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Left/right pairs from names: Left*/Right*, L*/R*, left_*/right_*, l*/r*."""
    idx = {n: i for i, n in enumerate(names)}
    left, right = [], []
    for n, i in idx.items():
        for lp, rp in (("Left", "Right"), ("left_", "right_"), ("L", "R"), ("l", "r")):
            if n.startswith(lp) and (rp + n[len(lp):]) in idx:
                left.append(i)
                right.append(idx[rp + n[len(lp):]])
                break
    return tuple(left), tuple(right)


def _drop_end_sites(names: Sequence[str], parents: Sequence[int]) -> tuple[tuple[str, ...], tuple[int, ...]]:
    keep = [i for i, n in enumerate(names) if not n.endswith("_end")]
    new = {o: k for k, o in enumerate(keep)}
    return tuple(names[i] for i in keep), tuple(-1 if parents[i] == -1 else new[parents[i]] for i in keep)


_CMU31_NAMES, _CMU31_PARENTS = _drop_end_sites(CMU38_NAMES, _CMU38_PARENTS)


def _builtin_defs() -> dict[str, dict[str, Any]]:
    return {
        "h36m32": dict(joints=_H36M32_NAMES, parents=_H36M32_PARENTS, left=_H36M32_LEFT, right=_H36M32_RIGHT),
        "h36m17": dict(joints=H36M17_NAMES, parents=_H36M17_PARENTS, left=(4, 5, 6, 11, 12, 13),
                       right=(1, 2, 3, 14, 15, 16)),
        "mpii16": dict(joints=MPII16_NAMES, parents=_MPII16_PARENTS, left=(3, 4, 5, 13, 14, 15),
                       right=(2, 1, 0, 12, 11, 10)),
        "coco17": dict(joints=COCO17_NAMES, parents=_COCO17_PARENTS, left=(1, 3, 5, 7, 9, 11, 13, 15),
                       right=(2, 4, 6, 8, 10, 12, 14, 16), extra_bones=_COCO17_EXTRA),
        "cmu38": dict(joints=CMU38_NAMES, parents=_CMU38_PARENTS, **dict(zip(("left", "right"), _lr_by_name(CMU38_NAMES)))),
        "cmu31": dict(joints=_CMU31_NAMES, parents=_CMU31_PARENTS, **dict(zip(("left", "right"), _lr_by_name(_CMU31_NAMES)))),
    }


def list_skeletons() -> list[str]:
    """Names of the built-in skeletons."""
    return sorted(_builtin_defs())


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
    defs = _builtin_defs()
    if name not in defs:
        raise KeyError(f"unknown skeleton {name!r}; built-in skeletons: {', '.join(sorted(defs))} "
                       f"(or give a JSON file with --skeleton-file)")
    return Skeleton(name=name, rest_pose=_mean_poses().get(name), **defs[name])


def _json_list(d: dict[str, Any], key: str, source: str, default: Sequence[Any] = ()) -> list[Any]:
    value = d.get(key, default)
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise InputError(f"{source}: {key!r} must be a list, got {describe_value(value)}")
    return list(value)


def _joint_ref(value: object, where: str, index: dict[str, int], source: str, *, root_ok: bool = False) -> int:
    """A joint given by index or by name (``None`` or -1 for the root where ``root_ok``)."""
    if root_ok and value is None:
        return -1
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return int(value)
    if isinstance(value, str):
        if value in index:
            return index[value]
        try:                    # "3" was read as index 3 before names were accepted
            return int(value.strip())
        except ValueError:
            raise InputError(f"{source}: {where}: unknown joint name {value!r}; joints: "
                             f"{', '.join(index)}") from None
    raise InputError(f"{source}: {where} must be a joint name or index, got {describe_value(value)}")


def builtin_mismatch(skeleton: Skeleton) -> str | None:
    """Why ``skeleton`` may not carry its name, or None.

    A skeleton whose name is a built-in one must have that built-in's joints and parents: every
    converter (:func:`get_joint_map`, :func:`convert`) and the CLI pick a joint map by name, and
    would otherwise apply the built-in map to other joints.  Left/right pairs, extra bones and
    the rest pose may differ (they do not change which joint is which).
    """
    defs = _builtin_defs()
    if skeleton.name not in defs:
        return None
    ref_joints, ref_parents = tuple(defs[skeleton.name]["joints"]), tuple(defs[skeleton.name]["parents"])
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


def skeleton_from_json(text_or_dict: str | dict[str, Any], source: str = "skeleton JSON") -> Skeleton:
    """A custom skeleton from ``{"name", "joints", "parents", "left", "right", "extra_bones",
    "rest_pose"}`` (all but name/joints/parents optional).

    ``parents``, ``left``, ``right`` and ``extra_bones`` give joints by index or by name (the
    root's parent is -1 or null).  A ``name`` of a built-in skeleton is accepted only with that
    skeleton's joints and parents (:func:`builtin_mismatch`).

    Raises:
        InputError: (a ValueError) naming ``source``, the key and what was expected.
    """
    if isinstance(text_or_dict, str):
        try:
            d = json.loads(text_or_dict)
        except json.JSONDecodeError as e:
            raise InputError(f"{source}: not valid JSON: {e.msg} at line {e.lineno}, column {e.colno}") from None
    else:
        d = text_or_dict
    if not isinstance(d, dict):
        raise InputError(f"{source}: expected a JSON object with keys name, joints, parents, got {describe_value(d)}")
    missing = [k for k in ("joints", "parents") if k not in d]
    if missing:
        raise InputError(f"{source}: missing key(s) {missing}; need at least 'joints' and 'parents'")
    joints = tuple(str(n) for n in _json_list(d, "joints", source))
    index = {n: i for i, n in enumerate(joints)}
    parents = tuple(_joint_ref(v, f"'parents'[{i}]", index, source, root_ok=True)
                    for i, v in enumerate(_json_list(d, "parents", source)))
    left, right = (tuple(_joint_ref(v, f"{key!r}[{i}]", index, source)
                         for i, v in enumerate(_json_list(d, key, source))) for key in ("left", "right"))
    extra: list[tuple[int, int]] = []
    for k, b in enumerate(_json_list(d, "extra_bones", source)):
        if not isinstance(b, (list, tuple, np.ndarray)) or len(b) != 2:
            raise InputError(f"{source}: 'extra_bones'[{k}] must be a pair of joints, got {describe_value(b)}")
        i, j = (_joint_ref(v, f"'extra_bones'[{k}][{m}]", index, source) for m, v in enumerate(b))
        extra.append((i, j))
    try:
        sk = Skeleton(
            name=str(d.get("name", "custom")), joints=joints, parents=parents, left=left, right=right,
            extra_bones=tuple(extra),
            rest_pose=None if d.get("rest_pose") is None else np.asarray(d["rest_pose"], dtype=float),
        )
    except (TypeError, ValueError) as e:
        raise InputError(f"{source}: {e}") from None
    why = builtin_mismatch(sk)
    if why:
        raise InputError(f"{source}: {why}")
    return sk


def load_skeleton_file(path: str | Path) -> Skeleton:
    """A custom skeleton from a UTF-8 JSON file (see :func:`skeleton_from_json`).

    Raises:
        InputError: one line naming the file (unreadable, not UTF-8, not JSON, bad content).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read skeleton file {str(p)!r}: {e.strerror or e}") from None
    try:
        text = data.decode("utf-8-sig")     # -sig: a BOM from a Windows editor is harmless
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not a UTF-8 JSON skeleton file (byte 0x{data[e.start]:02x} at offset {e.start} "
                         f"is not UTF-8)") from None
    return skeleton_from_json(text, source=str(p))


def resolve_skeleton(name_or_json: str) -> Skeleton:
    """A built-in name or the JSON text of a custom skeleton (as stored in monocap npz files)."""
    s = name_or_json.strip()
    if s.startswith("{"):
        return skeleton_from_json(s)
    return get_skeleton(s)


# ====================================================================== converters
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
    ("h36m32", "h36m17"): [(H36M17_NAMES[k], _H36M32_NAMES[i], "") for k, i in enumerate(H36M32_TO_17)],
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
        n38, n31 = CMU38_NAMES, _CMU31_NAMES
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
