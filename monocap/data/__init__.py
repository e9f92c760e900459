"""Embedded data (CMU MoCap excerpts, free for all uses; see README.md in this folder)."""
from __future__ import annotations

from functools import lru_cache
from importlib import resources

__all__ = ["demo_walk"]


@lru_cache(maxsize=None)
def demo_walk():
    """The embedded CMU walk 35_01: ``(poses (90, 17, 3) metres Y up, h36m17 skeleton)``, 30 Hz.

    "The data used in this project was obtained from mocap.cs.cmu.edu. The database was created
    with funding from NSF EIA-0196217."
    """
    from ..io.npz import load_monocap_npz
    with resources.as_file(resources.files(__name__).joinpath("cmu_35_01_walk.npz")) as p:
        d = load_monocap_npz(p)
    poses = d["poses_3d"]
    poses.setflags(write=False)
    return poses, d["skeleton"]
