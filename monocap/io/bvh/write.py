"""BVH writer: a :class:`monocap.kinematics.KinematicFit` (constant bone lengths, joint rotations)
as a BVH file, its rest pose in the hierarchy (a T-pose by default), feet optionally on the floor.
The channel conventions are those :mod:`monocap.io.bvh.read` reads.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["write_bvh"]


def _bvh_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


def _end_site_offsets(fit, fraction: float) -> dict[int, np.ndarray]:
    """End-site offsets (rest frame, metres) of the leaf joints: the bone continued by ``fraction`` of
    its length, except a foot (the end of a leg, :func:`monocap.kinematics.foot_joints`), whose end
    site points forward (the rest pose's left-to-right axis x up) like a foot at the neutral ankle."""
    from monocap.kinematics import limb_roles
    sk = fit.skeleton
    roles = limb_roles(sk)
    left = [j for j in sk.left if roles[j] == "girdle"]
    right = [j for j in sk.right if roles[j] == "girdle"]
    lateral = fit.offsets[left].mean(0) - fit.offsets[right].mean(0) if left and right else None
    ends = {}
    for j in range(sk.num_joints):
        if j in sk.parents:
            continue
        e = fit.offsets[j] * fraction
        if roles[j] == "leg" and lateral is not None and np.linalg.norm(e) > 0:
            fwd = np.cross(lateral, -fit.offsets[j])
            if np.linalg.norm(fwd) > 1e-9:
                e = fwd / np.linalg.norm(fwd) * np.linalg.norm(e)
        ends[j] = e if np.linalg.norm(e) > 0 else np.array([0.0, 0.01, 0.0])
    return ends


def write_bvh(path: str | Path, fit, fps: float, *, unit: str = "cm", end_site_fraction: float = 0.25,
              floor: bool = False) -> Path:
    """Write a :class:`monocap.kinematics.KinematicFit` as BVH, atomically.

    Every joint gets ``Zrotation Xrotation Yrotation`` channels (``R = Rz @ Rx @ Ry``, the CMU
    order), the root also ``X/Y/Zposition`` (the root motion).  The hierarchy's OFFSETs are the
    fit's rest pose, so all channels zero show it (a T-pose by default,
    :func:`monocap.kinematics.t_pose`).  A leaf joint ends in an ``End Site`` that continues its
    bone by ``end_site_fraction`` of its length; a foot's points forward instead (a foot at the
    neutral ankle, so that it does not reach below the floor).  Lengths in ``unit`` (``cm``, ``m``
    or ``mm``); read it back with ``read_bvh(path, scale=0.01)`` for cm.  ``Frame Time`` = 1 / fps
    to 10 decimals (Blender's "Update Scene FPS" then sets exactly ``fps``).

    ``floor``: shift the root motion vertically so that the lowest foot joint over the sequence
    (:func:`monocap.kinematics.floor_height` of ``fit.positions``) is at Y = 0, the figure standing
    on the ground plane of Blender and other tools; otherwise positions are written as fitted.
    Joint names have non-alphanumeric characters replaced by ``_`` ("Neck/Nose" -> "Neck_Nose").
    """
    from scipy.spatial.transform import Rotation

    from monocap.kinematics import floor_height

    from ..atomic import atomic_write
    k = {"cm": 100.0, "m": 1.0, "mm": 1000.0}.get(unit)
    if k is None:
        raise ValueError(f"write_bvh: unit must be 'cm', 'm' or 'mm', got {unit!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"write_bvh: fps must be positive, got {fps!r}")
    sk = fit.skeleton
    parents = sk.parents
    children = [[c for c in range(sk.num_joints) if parents[c] == j] for j in range(sk.num_joints)]
    ends = _end_site_offsets(fit, end_site_fraction)
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        ind = "  " * depth
        kind = "ROOT" if parents[j] < 0 else "JOINT"
        off = np.zeros(3) if parents[j] < 0 else fit.offsets[j] * k
        lines.append(f"{ind}{kind} {_bvh_name(sk.joints[j])}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        pos = "Xposition Yposition Zposition " if parents[j] < 0 else ""
        lines.append(f"{ind}  CHANNELS {6 if parents[j] < 0 else 3} {pos}Zrotation Xrotation Yrotation")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            e = ends[j] * k
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    order: list[int] = []

    def visit(j: int) -> None:       # the file's channel order = depth-first hierarchy order
        order.append(j)
        for c in children[j]:
            visit(c)
    emit(sk.root, 0)
    visit(sk.root)
    T = len(fit.root)
    root = np.array(fit.root, dtype=np.float64)
    if floor:
        root[:, 1] -= floor_height(fit.positions, sk)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.10f}"]
    cols = []
    for j in order:
        eul = Rotation.from_matrix(fit.local_rot[:, j]).as_euler("ZXY", degrees=True)
        if parents[j] < 0:
            cols.append(root * k)
        cols.append(eul)
    M = np.concatenate(cols, axis=1)
    lines += [" ".join(f"{v:.6f}" for v in row) for row in M]
    text = "\n".join(lines) + "\n"
    return atomic_write(Path(path), lambda fh: fh.write(text), text=True)
