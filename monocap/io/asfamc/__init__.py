"""Acclaim ASF (skeleton) / AMC (motion) files, as used by the CMU motion-capture database:
:mod:`.model` (the ASF skeleton and its forward kinematics), :mod:`.asf` (the ASF reader), :mod:`.amc`
(the AMC reader, :func:`read_asfamc`).  This package only hands their names on.
"""
from __future__ import annotations

from .amc import read_amc, read_asfamc
from .asf import read_asf
from .model import ASF_BONE_TO_CMU_BVH, AsfBone, AsfSkeleton

__all__ = ["AsfBone", "AsfSkeleton", "read_asf", "read_amc", "read_asfamc", "ASF_BONE_TO_CMU_BVH"]
