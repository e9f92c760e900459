"""The :class:`Motion` container returned by the motion-capture readers (BVH, ASF/AMC).

A motion is a sequence of 3D joint positions ``poses_3d`` of shape ``(T, J, 3)`` in metres, the
:class:`~monocap.skeleton.Skeleton` whose joints they are, and the frame rate.

The rotation product at the bottom is shared by the readers' forward kinematics.  Convention,
fixed here once: **column vectors**, a point ``p`` in a joint's frame is ``R @ p`` in its parent's
frame, angles in radians, right-handed elementary rotations (:mod:`monocap.geometry`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from monocap.skeleton import Skeleton, convert as convert_joints, get_joint_map, get_skeleton, list_skeletons

__all__ = ["Motion", "CMU_UNIT_M"]

#: One CMU length unit in metres: CMU FAQ ``(1 / 0.45) * 2.54 / 100`` (~0.056444).  The CMU ASF
#: declares ``:units length 0.45``, i.e. file lengths are inches / 0.45; BVH conversions of the
#: CMU data keep those units.
CMU_UNIT_M: float = 0.0254 / 0.45


@dataclass(frozen=True, eq=False)
class Motion:
    """3D joint positions over time.

    Args:
        poses_3d: ``(T, J, 3)`` joint positions in metres (float64), ``J = skeleton.num_joints``.
        skeleton: the joint set; a built-in (``get_skeleton``) when the file matched one.
        fps: frames per second (> 0).
        source: where the motion came from (a file path), for messages.
    """

    poses_3d: np.ndarray
    skeleton: Skeleton
    fps: float
    source: str = ""

    def __post_init__(self) -> None:
        poses = np.asarray(self.poses_3d, dtype=np.float64)
        J = self.skeleton.num_joints
        where = f"Motion({self.source!r})" if self.source else "Motion"
        if poses.ndim != 3 or poses.shape[1:] != (J, 3):
            raise ValueError(f"{where}: poses_3d must have shape (T, {J}, 3) for skeleton "
                             f"{self.skeleton.name!r}, got {poses.shape}")
        fps = float(self.fps)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"{where}: fps must be a positive number, got {self.fps!r}")
        object.__setattr__(self, "poses_3d", poses)
        object.__setattr__(self, "fps", fps)

    @property
    def num_frames(self) -> int:
        return int(self.poses_3d.shape[0])

    @property
    def duration_s(self) -> float:
        """Length in seconds (``num_frames / fps``)."""
        return self.num_frames / self.fps

    def resample(self, fps: float) -> "Motion":
        """Keep every k-th frame, ``k = self.fps / fps``, starting with the first frame.

        Only integer decimation is done (no interpolation): ``fps`` must divide the current
        rate, e.g. 120 -> 30 keeps frames 0, 4, 8, ... (the CMU ``*_30hz.amc`` convention).

        Raises:
            ValueError: if ``fps`` is not positive or does not divide ``self.fps``.
        """
        fps = float(fps)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"resample: fps must be a positive number, got {fps!r}")
        ratio = self.fps / fps
        k = round(ratio)
        if k < 1 or abs(ratio - k) > 1e-6 * ratio:
            raise ValueError(f"resample: {fps:g} fps does not divide the motion's {self.fps:g} fps "
                             f"(ratio {ratio:.6g}); only every-k-th-frame decimation is supported, "
                             f"e.g. {self.fps:g} -> {self.fps / 2:g} or {self.fps / 4:g}")
        return Motion(self.poses_3d[::k].copy(), self.skeleton, self.fps / k, self.source)

    def convert(self, target_skeleton_name: str) -> "Motion":
        """The motion on another built-in joint set, via :func:`monocap.skeleton.convert`.

        Raises:
            ValueError: if the motion's skeleton is not a built-in joint set, if there is no
                mapping to ``target_skeleton_name``, or if some target joint has no source
                (e.g. ``cmu31 -> h36m17``: the head top is the end site ``Head_end``).
        """
        src = self.skeleton
        if src.name == target_skeleton_name:
            return self
        try:
            builtin = get_skeleton(src.name)
        except KeyError:
            builtin = None
        if builtin is None or builtin.joints != src.joints or builtin.parents != src.parents:
            raise ValueError(f"convert: the skeleton {src.name!r} of {self.source or 'this motion'} is not a "
                             f"built-in joint set ({', '.join(list_skeletons())}); there is no joint "
                             f"mapping for it")
        try:
            target = get_skeleton(target_skeleton_name)
            jm = get_joint_map(src.name, target_skeleton_name)
        except KeyError as e:
            raise ValueError(f"convert: {e.args[0]}") from None
        missing = [line for line, row in zip(jm.doc, jm.rows) if not row]
        if missing:
            raise ValueError(f"convert: {src.name} -> {target_skeleton_name}: target joint(s) not available "
                             f"from the source: {'; '.join(missing)}")
        points, _ = convert_joints(self.poses_3d, src.name, target_skeleton_name)
        return Motion(points, target, self.fps, self.source)

    def __repr__(self) -> str:
        return (f"Motion({self.source!r}, T={self.num_frames}, skeleton={self.skeleton.name!r}, "
                f"fps={self.fps:g})")
