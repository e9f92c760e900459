"""3D poses on a given skeleton from a motion-capture file: what ``basis fit`` learns a basis from
and what ``train repnet --extra-3d`` shows RepNet's critic."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..skeleton import Skeleton, convert

__all__ = ["read_poses_3d", "POSE_FILE_TYPES"]

#: The file types :func:`read_poses_3d` reads, for error messages and help texts.
POSE_FILE_TYPES = ".bvh or a monocap .npz with poses_3d"


def read_poses_3d(path: str | Path, skeleton: Skeleton, fps: float | None = None) -> np.ndarray:
    """3D poses ``(T, J, 3)`` in metres on ``skeleton`` from a BVH file or a monocap npz with poses_3d.

    A BVH motion is resampled to ``fps`` first where given (an npz has no rate to resample from).
    Raises InputError for another file type, an npz without poses_3d, or a skeleton that cannot
    be converted to ``skeleton``.
    """
    from .npz import load_monocap_npz
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        from .bvh import read_bvh
        mo = read_bvh(path)
        if fps and mo.fps != fps:
            mo = mo.resample(fps)
        return mo.convert(skeleton.name).poses_3d
    if suffix == ".npz":
        d = load_monocap_npz(path)
        if d["poses_3d"] is None:
            raise InputError(f"{path}: no 'poses_3d' (3D poses are needed here)")
        src = d["skeleton"]
        if src.joints == skeleton.joints:
            return np.asarray(d["poses_3d"])
        try:
            return convert(d["poses_3d"], src.name, skeleton.name)[0]
        except KeyError as e:
            raise InputError(f"{path}: skeleton {src.name!r} cannot be converted to {skeleton.name!r}: "
                             f"{e.args[0]}") from None
    raise InputError(f"{path}: unsupported 3D pose file (use {POSE_FILE_TYPES}; "
                     f"ASF/AMC: convert to a monocap npz first)")
