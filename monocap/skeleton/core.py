"""The :class:`Skeleton` (a tree of named joints, as data) and its Kinematic Chain Space matrices.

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
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "Skeleton",
    "bones_from_poses",
    "poses_from_bones",
    "kcs_psi",
    "bone_lengths",
    "lr_by_name",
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

    def _hinge_bones(self, named: Callable[[str], bool]) -> tuple[tuple[int, int], ...]:
        """``(upper, lower)`` tree-bone indices around every joint whose lower-case name satisfies
        ``named`` and that has a parent and exactly one child."""
        lookup = {b: k for k, b in enumerate(self.bones[: self.num_tree_bones])}
        out = []
        for j, name in enumerate(self.joints):
            if not named(name.lower()):
                continue
            children = [c for c, p in enumerate(self.parents) if p == j]
            p = self.parents[j]
            if p >= 0 and len(children) == 1 and (p, j) in lookup and (j, children[0]) in lookup:
                out.append((lookup[(p, j)], lookup[(j, children[0])]))
        return tuple(out)

    @property
    def knee_bones(self) -> tuple[tuple[int, int], ...]:
        """``(thigh, shin)`` indices into :attr:`bones` for every knee: a joint named ``*knee*`` (any
        case) or ``*Leg`` but not ``*UpLeg`` (the BVH/Human3.6M-32 naming), with a parent and exactly
        one child.  A knee bends one way: about the body's left-right axis, the shin swinging
        backwards (used by KCS to choose the legs' depth signs)."""
        return self._hinge_bones(lambda low: "knee" in low or (low.endswith("leg") and not low.endswith("upleg")))

    @property
    def elbow_bones(self) -> tuple[tuple[int, int], ...]:
        """``(upper arm, forearm)`` indices into :attr:`bones` for every elbow: a joint named
        ``*elbow*`` (any case) or ``*ForeArm`` (the BVH naming), with a parent and exactly one child.
        An elbow bends one way, the forearm swinging forwards (used by KCS like the knees)."""
        return self._hinge_bones(lambda low: "elbow" in low or low.endswith("forearm"))

    def flip_indices(self) -> np.ndarray:
        """(J,) permutation that swaps every left joint with its right partner."""
        perm = np.arange(self.num_joints)
        perm[list(self.left)] = self.right
        perm[list(self.right)] = self.left
        return perm

    def heading_pair(self, poses: np.ndarray | None = None) -> tuple[int, int] | None:
        """``(left, right)`` joints that define the heading, or None without left/right pairs: the
        first pair hanging from the root (the hips), else the first pair sharing a parent (e.g. the
        shoulders), else any pair.  With ``poses`` ``(..., J, 3)``, pairs less than 1 cm apart on
        average are skipped (CMU's zero-length ``LHipJoint``/``RHipJoint`` sit on the root, the
        hips proper are one level down)."""
        pairs = list(zip(self.left, self.right))
        ordered = ([p for p in pairs if self.parents[p[0]] == self.root == self.parents[p[1]]]
                   + [p for p in pairs if self.parents[p[0]] == self.parents[p[1]]] + pairs)
        for l, r in ordered:
            if poses is None or np.linalg.norm(poses[..., l, :] - poses[..., r, :], axis=-1).mean() > 0.01:
                return l, r
        return None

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


def lr_by_name(names: Sequence[str]) -> tuple[tuple[int, ...], tuple[int, ...]]:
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
