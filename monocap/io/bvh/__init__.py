"""BVH (Biovision hierarchy) files: :mod:`.read` (reader with forward kinematics) and :mod:`.write`
(writer of a kinematic fit).  This package only hands their names on.
"""
from __future__ import annotations

from .read import read_bvh
from .write import write_bvh

__all__ = ["read_bvh", "write_bvh"]
