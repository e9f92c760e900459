"""Joint rotations of a constant-length skeleton fitted to 3D joint positions (for BVH export).

Convention (as :mod:`monocap.io.bvh`): column vectors; a joint's global rotation ``G_j`` turns the
rest offsets of its children, ``p_c = p_j + G_j o_c``; local rotation ``R_j = G_parent^T G_j``.

The fit, per frame, parents before children:

1. bone lengths ``L`` = the median over frames of each bone's length (one skeleton for the whole
   sequence); rest offsets ``o_c`` = the skeleton's rest pose directions (Y up) times ``L``;
2. a joint with one child: the smallest rotation taking the bone's direction under the parent's
   rotation, ``G_parent o_c``, to the observed direction (no twist is invented);
   a joint with several children (pelvis, thorax): the rotation that best maps all child offsets
   onto the observed bone directions (Kabsch on unit vectors, :func:`monocap.geometry.procrustes_align`,
   each child weighted by the size of its subtree, so the spine is followed more closely than a hip),
   i.e. a rigid pelvis / shoulder girdle whose shape (the child directions in the joint's frame) is
   the sequence's own, by generalised Procrustes;
3. positions by forward kinematics from the observed root position.

The fitted positions keep every bone length constant and every single-child bone direction
exact; the girdles become rigid (their deviation is reported as ``fit_error_mm``).

Rest pose (the zero-rotation pose of the fit, and so of the BVH): a **T-pose** by default
(:func:`t_pose`), Y up, facing +Z, left at +X: legs straight down, spine, neck and head straight
up, arms straight out sideways; the hip and shoulder girdles keep the shape of the skeleton's mean
pose (the fit then re-estimates them from the sequence, step 2).
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .geometry import procrustes_align, rotation_between
from .skeleton import Skeleton

__all__ = ["KinematicFit", "fit_kinematics", "forward_kinematics", "chain_forward", "limb_roles", "t_pose",
           "foot_joints", "floor_height"]


@dataclass
class KinematicFit:
    """``offsets (J, 3)`` rest offsets from the parent (root: zero), ``lengths (J,)``, ``root (T, 3)``,
    ``global_rot``/``local_rot`` ``(T, J, 3, 3)``, ``positions (T, J, 3)`` (forward kinematics),
    ``fit_error_mm (T, J)`` = distance of the fitted joints to the input ones."""

    skeleton: Skeleton
    offsets: np.ndarray
    lengths: np.ndarray
    root: np.ndarray
    global_rot: np.ndarray
    local_rot: np.ndarray
    positions: np.ndarray
    fit_error_mm: np.ndarray


def chain_forward(parents: Sequence[int] | np.ndarray, offsets: ArrayLike, root: ArrayLike,
                  local_rot: ArrayLike | None = None, *, global_rot: ArrayLike | None = None,
                  order: Iterable[int] | None = None, own_frame: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of a kinematic chain: ``(positions (T, N, 3), global rotations (T, N, 3, 3))``.

    ``parents[j]`` is joint ``j``'s parent (< 0 for a root); ``local_rot (T, N, 3, 3)`` its rotation
    relative to the parent, so ``G_j = G_parent @ L_j``; ``offsets (N, 3)`` or ``(T, N, 3)`` the
    vector from the parent to ``j`` (a root's is ignored: it stands at ``root (T, 3)``, or at ``root[:, j]`` for ``root (T, N, 3)``).  The
    offset is turned by the parent's global rotation (BVH, and monocap's own fits), or by the joint's
    own with ``own_frame`` (ASF, where a bone's direction is given in its own frame).  ``order``
    lists the joints parents first (default: index order, which must then have that property).
    ``global_rot (T, N, 3, 3)`` instead of ``local_rot``: the joints' global rotations, given.
    The one place where monocap composes a chain: the BVH and ASF/AMC readers and
    :func:`forward_kinematics` go through it.
    """
    if (local_rot is None) == (global_rot is None):
        raise ValueError("chain_forward: give exactly one of local_rot and global_rot")
    given = global_rot is not None
    rot = np.asarray(global_rot if given else local_rot, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.float64)
    root = np.asarray(root, dtype=np.float64)
    T, N = rot.shape[:2]
    P = np.zeros((T, N, 3))
    G = rot.copy() if given else np.zeros((T, N, 3, 3))
    for j in (range(N) if order is None else order):
        p = parents[j]
        if p < 0:
            P[:, j] = root if root.ndim == 2 else root[:, j]
            if not given:
                G[:, j] = rot[:, j]
            continue
        if not given:
            G[:, j] = G[:, p] @ rot[:, j]
        R = G[:, j] if own_frame else G[:, p]
        # (matmul for one offset, einsum for per-frame ones: each the readers' old arithmetic, bit for bit)
        step = R @ offsets[j] if offsets.ndim == 2 else np.einsum("tab,tb->ta", R, offsets[:, j])
        P[:, j] = P[:, p] + step
    return P, G


def forward_kinematics(skeleton: Skeleton, offsets: ArrayLike, root: ArrayLike, global_rot: ArrayLike) -> np.ndarray:
    """Positions ``(T, J, 3)`` from rest ``offsets (J, 3)``, ``root (T, 3)`` and global rotations
    ``(T, J, 3, 3)`` (:func:`chain_forward`)."""
    return chain_forward(skeleton.parents, offsets, root, global_rot=global_rot)[0]


def limb_roles(skeleton: Skeleton, pose: ArrayLike | None = None) -> tuple[str, ...]:
    """The role of each joint's bone (the bone from its parent): ``root``, ``central`` (neither end
    is a left/right joint: spine, neck, head), ``girdle`` (a left/right joint on a central one: hip,
    shoulder, clavicle), ``arm`` or ``leg`` (a left/right joint on a left/right joint; an arm when
    the first joint of its chain is above the root in ``pose``, default the skeleton's rest pose,
    Y up)."""
    pose = skeleton.rest_pose if pose is None else np.asarray(pose, dtype=np.float64)
    lateral = set(skeleton.left) | set(skeleton.right)
    roles: list[str] = []
    for j, p in enumerate(skeleton.parents):
        if p < 0:
            roles.append("root")
        elif j not in lateral:
            roles.append("central")
        elif p not in lateral:
            roles.append("girdle")
        else:
            base = p
            while skeleton.parents[base] in lateral:
                base = skeleton.parents[base]
            above = pose is not None and pose[base, 1] > pose[skeleton.root, 1]
            roles.append("arm" if above else "leg")
    return tuple(roles)


def t_pose(skeleton: Skeleton, pose: ArrayLike | None = None) -> np.ndarray:
    """A standing T-pose ``(J, 3)`` (metres, Y up, facing +Z, left at +X, root at the origin) with
    the bone lengths of ``pose`` (default the skeleton's rest pose, a mean standing pose).

    Bone directions by :func:`limb_roles`: arm bones along ±X (the side of their chain), leg and
    central bones straight down / up when they are mostly vertical in ``pose`` (a toe, mostly
    horizontal, keeps its horizontal direction), girdle bones as in ``pose``.
    """
    pose = skeleton.rest_pose if pose is None else np.asarray(pose, dtype=np.float64)
    if pose is None:
        raise ValueError(f"t_pose: skeleton {skeleton.name!r} has no rest pose; pass one")
    roles = limb_roles(skeleton, pose)
    out = np.zeros_like(pose)
    for j, p in enumerate(skeleton.parents):
        if p < 0:
            continue
        d = pose[j] - pose[p]
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            out[j] = out[p]
            continue
        u = d / n
        if roles[j] == "arm":
            u = np.array([1.0 if pose[j, 0] > pose[skeleton.root, 0] else -1.0, 0.0, 0.0])
        elif roles[j] in ("central", "leg"):
            if abs(u[1]) >= np.hypot(u[0], u[2]):
                u = np.array([0.0, np.sign(u[1]), 0.0])
            elif roles[j] == "leg":
                u = np.array([u[0], 0.0, u[2]]) / np.hypot(u[0], u[2])
        out[j] = out[p] + u * n
    return out


def foot_joints(skeleton: Skeleton) -> list[int]:
    """The last joint of each leg chain (:func:`limb_roles`; h36m17: ``RFoot``, ``LFoot``, the
    ankles); all joints when the skeleton has no legs."""
    roles = limb_roles(skeleton)
    feet = [j for j in range(skeleton.num_joints) if roles[j] == "leg" and j not in skeleton.parents]
    return feet or list(range(skeleton.num_joints))


def floor_height(poses: ArrayLike, skeleton: Skeleton) -> float:
    """The height (Y, the units of ``poses (T, J, 3)``) of the lowest foot joint over the whole
    sequence (:func:`foot_joints`), ignoring non-finite frames: subtract it from Y to stand the
    person on ``y = 0``.  0.0 when no frame is finite."""
    y = np.asarray(poses, dtype=np.float64)[..., foot_joints(skeleton), 1]
    y = y[np.isfinite(y)]
    return float(y.min()) if y.size else 0.0


def fit_kinematics(poses: ArrayLike, skeleton: Skeleton, rest_pose: ArrayLike | None = None) -> KinematicFit:
    """Fit a constant-length skeleton with joint rotations to ``poses (T, J, 3)`` (see module doc).

    ``rest_pose`` ``(J, 3)`` gives the bone directions of the zero-rotation pose; default the
    T-pose of the skeleton's rest pose (:func:`t_pose`), else (no rest pose) the first frame.
    """
    P = np.asarray(poses, dtype=np.float64)
    J = skeleton.num_joints
    if P.ndim != 3 or P.shape[1:] != (J, 3) or not np.isfinite(P).all():
        raise ValueError(f"fit_kinematics: poses must be finite (T, {J}, 3) for {skeleton.name!r}, got {P.shape}")
    parents = skeleton.parents
    if any(p >= j for j, p in enumerate(parents)):
        raise ValueError(f"fit_kinematics: skeleton {skeleton.name!r} must list parents before children")
    if rest_pose is not None:
        rest = np.asarray(rest_pose, dtype=np.float64)
    else:
        rest = t_pose(skeleton) if skeleton.rest_pose is not None else P[0]
    T = len(P)
    lengths = np.zeros(J)
    offsets = np.zeros((J, 3))
    children = [[c for c in range(J) if parents[c] == j] for j in range(J)]
    for c in range(J):
        p = parents[c]
        if p < 0:
            continue
        lengths[c] = float(np.median(np.linalg.norm(P[:, c] - P[:, p], axis=-1)))
        d = rest[c] - rest[p]
        n = np.linalg.norm(d)
        offsets[c] = d / n * lengths[c] if n > 1e-9 else np.array([0.0, lengths[c], 0.0])
    size = np.ones(J)                                       # joints in each subtree
    for c in range(J - 1, 0, -1):
        if parents[c] >= 0:
            size[parents[c]] += size[c]
    G = np.broadcast_to(np.eye(3), (T, J, 3, 3)).copy()
    for j in range(J):
        p = parents[j]
        Gp = np.broadcast_to(np.eye(3), (T, 3, 3)) if p < 0 else G[:, p]
        ch = [c for c in children[j] if lengths[c] > 0]
        if not ch:
            G[:, j] = Gp
            continue
        obs = P[:, ch] - P[:, j:j + 1]                      # (T, k, 3)
        if len(ch) == 1:
            G[:, j] = rotation_between(np.einsum("tab,b->ta", Gp, offsets[ch[0]]), obs[:, 0]) @ Gp
            continue
        dst = obs / np.maximum(np.linalg.norm(obs, axis=-1, keepdims=True), 1e-12)
        w = np.array([size[c] for c in ch], dtype=np.float64)
        src = offsets[ch] / lengths[ch, None]
        for _ in range(3):
            # the girdle's own shape: re-estimate the child directions in the joint's frame
            # (generalised Procrustes), starting from the rest pose's
            _, (_, R, _) = procrustes_align(np.broadcast_to(src, dst.shape), dst, weights=w, scale=False,
                                            translate=False, return_transform=True)
            src = np.einsum("tba,tkb->ka", R, dst)
            src /= np.maximum(np.linalg.norm(src, axis=-1, keepdims=True), 1e-12)
        _, (_, R, _) = procrustes_align(np.broadcast_to(src, dst.shape), dst, weights=w, scale=False,
                                        translate=False, return_transform=True)
        offsets[ch] = src * lengths[ch, None]
        G[:, j] = R
    local = np.empty_like(G)
    for j in range(J):
        p = parents[j]
        local[:, j] = G[:, j] if p < 0 else np.swapaxes(G[:, p], -1, -2) @ G[:, j]
    root = P[:, skeleton.root].copy()
    pos = forward_kinematics(skeleton, offsets, root, G)
    err = np.linalg.norm(pos - P, axis=-1) * 1000.0
    return KinematicFit(skeleton, offsets, lengths, root, G, local, pos, err)
