"""Readers for motion-capture files: BVH, ASF/AMC -> :class:`Motion` (3D joints in metres)."""
from monocap.io.asfamc import read_asfamc
from monocap.io.bvh import read_bvh
from monocap.io.motion import Motion

__all__ = ["Motion", "read_asfamc", "read_bvh"]
