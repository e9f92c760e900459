"""Joint angles from h36m17 3D poses, in degrees, per frame (``monocap lift --formats angles``).

Input: poses ``(..., 17, 3)`` (any length unit), **Y up** (``monocap lift``'s output frame is
camera-aligned, so "vertical" is the camera's up axis: a level camera is assumed for the trunk
lean; every other angle is between body segments and does not depend on the camera).  Joints are
the h36m17 names (``Foot`` = ankle, ``Hip`` = pelvis centre).  All angles are 0 in the neutral
standing pose: legs straight, arms hanging at the sides, trunk upright.

Body axes, per frame:

* pelvis: lateral ``l_p`` = unit(LHip - RHip) (to the person's left); trunk axis ``u_p`` = Thorax -
  Hip made orthogonal to ``l_p``; forward ``f_p = l_p x u_p``;
* thorax: the same with the shoulders, ``l_t`` = unit(LShoulder - RShoulder), ``u_t`` = Thorax - Hip
  orthogonal to ``l_t``, ``f_t = l_t x u_t``;
* heading (trunk lean): vertical ``v`` = +Y, ``l_h`` = the horizontal part of LHip - RHip, forward
  ``f_h = l_h x v``, right ``r_h = -l_h``.

=========================  ====================================================================
``knee_flexion_<side>``    angle between thigh (Knee - HipJoint) and shank (Foot - Knee); positive
                           when the shank turns backwards (``(thigh x shank) . l_p > 0``), negative
                           = hyperextension; 0..180
``hip_flexion_<side>``     the thigh in the pelvis sagittal plane (``f_p``, ``u_p``): ``atan2(thigh .
                           f_p, -thigh . u_p)``; 0 = along the trunk axis, downwards; positive =
                           forward (flexion), negative = backward (extension); -90..270
``elbow_flexion_<side>``   angle between upper arm (Elbow - Shoulder) and forearm (Wrist - Elbow);
                           0 = straight; unsigned, 0..180
``shoulder_flexion_<side>`` the upper arm in the thorax sagittal plane (``f_t``, ``u_t``): 0 = hanging
                           along the trunk, 90 = forward horizontal, 180 = overhead, negative =
                           backward (extension); -90..270
``trunk_lean_forward``     Hip -> Thorax from the vertical, forward: ``atan2(trunk . f_h, trunk . v)``
``trunk_lean_sideways``    Hip -> Thorax out of the vertical sagittal plane, to the person's right
                           positive: ``asin(trunk . r_h / |trunk|)``
=========================  ====================================================================

The two trunk angles are a Cardan decomposition (forward lean about ``l_h`` first, then sideways),
so a pure forward or sideways lean reads as its own angle.  Hip and shoulder flexion are
projections on a sagittal plane and undefined for a segment held out sideways: within 15 degrees of
the lateral axis (:data:`SIDEWAYS_LIMIT_DEG`) they are NaN.  Hip flexion is measured against the
trunk axis (h36m17 has no pelvis markers above the hip joints), so lumbar flexion counts in it.
Non-finite input frames give NaN.
"""
from __future__ import annotations


import numpy as np

from .errors import InputError
from .skeleton import Skeleton, get_skeleton

__all__ = ["ANGLE_NAMES", "SIDEWAYS_LIMIT_DEG", "joint_angles"]

#: the angles :func:`joint_angles` returns, in this order (the CSV's columns, with ``_deg``)
ANGLE_NAMES = ("knee_flexion_left", "knee_flexion_right", "hip_flexion_left", "hip_flexion_right",
               "elbow_flexion_left", "elbow_flexion_right", "shoulder_flexion_left", "shoulder_flexion_right",
               "trunk_lean_forward", "trunk_lean_sideways")
#: hip / shoulder flexion are NaN for a segment closer than this to the lateral axis (degrees)
SIDEWAYS_LIMIT_DEG = 15.0
_JOINTS = ("Hip", "RHip", "RKnee", "RFoot", "LHip", "LKnee", "LFoot", "Thorax", "LShoulder", "LElbow", "LWrist",
           "RShoulder", "RElbow", "RWrist")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(-1)


def _between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (degrees) between vectors ``a`` and ``b`` ``(..., 3)``; atan2 form, exact near 0 and 180."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), _dot(a, b)))


def _frame(lateral: np.ndarray, trunk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit lateral, up (trunk orthogonal to lateral) and forward (lateral x up) axes."""
    l = _unit(lateral)
    u = _unit(trunk - _dot(trunk, l)[..., None] * l)
    return l, u, np.cross(l, u)


def _sagittal(seg: np.ndarray, l: np.ndarray, u: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Flexion of ``seg`` in the plane (f, u): 0 along -u, positive towards f, in (-90, 270]; NaN
    within :data:`SIDEWAYS_LIMIT_DEG` of the lateral axis ``l``."""
    a = np.degrees(np.arctan2(_dot(seg, f), -_dot(seg, u)))
    a = np.where(a <= -90.0, a + 360.0, a)
    sideways = np.abs(_dot(_unit(seg), l)) > np.cos(np.radians(SIDEWAYS_LIMIT_DEG))
    return np.where(sideways, np.nan, a)


def joint_angles(poses: np.ndarray, skeleton: Skeleton | str = "h36m17") -> dict[str, np.ndarray]:
    """The angles of :data:`ANGLE_NAMES` (module doc) of ``poses (..., J, 3)``, Y up, in degrees.

    ``skeleton``: h36m17 or any skeleton with its joint names (``Hip``, ``LHip``, ``LKnee``,
    ``LFoot``, ``Thorax``, ``LShoulder``, ``LElbow``, ``LWrist`` and the ``R`` ones).  Returns
    ``{name: (...,) array}``; NaN where the input is not finite or the angle undefined.

    Example:
        >>> from monocap.data import demo_walk
        >>> P, sk = demo_walk()
        >>> a = joint_angles(P, sk)
        >>> a["knee_flexion_left"].shape, bool(a["knee_flexion_left"].max() > 40)
        ((90,), True)
    """
    sk = get_skeleton(skeleton) if isinstance(skeleton, str) else skeleton
    missing = [n for n in _JOINTS if n not in sk.joints]
    if missing:
        raise InputError(f"joint_angles: skeleton {sk.name!r} lacks the joints {', '.join(missing)} "
                         f"(h36m17 names are needed; convert with monocap.skeleton.convert)")
    X = np.asarray(poses, dtype=np.float64)
    if X.ndim < 2 or X.shape[-2:] != (sk.num_joints, 3):
        raise InputError(f"joint_angles: poses must be (..., {sk.num_joints}, 3) for {sk.name!r}, got {X.shape}")
    J = {n: X[..., sk.index(n), :] for n in _JOINTS}
    out = {}
    with np.errstate(invalid="ignore", divide="ignore"):
        trunk = J["Thorax"] - J["Hip"]
        lp, up, fp = _frame(J["LHip"] - J["RHip"], trunk)
        lt, ut, ft = _frame(J["LShoulder"] - J["RShoulder"], trunk)
        for side, s in (("left", "L"), ("right", "R")):
            thigh, shank = J[f"{s}Knee"] - J[f"{s}Hip"], J[f"{s}Foot"] - J[f"{s}Knee"]
            sign = np.where(_dot(np.cross(thigh, shank), lp) < 0, -1.0, 1.0)
            out[f"knee_flexion_{side}"] = sign * _between(thigh, shank)
            out[f"hip_flexion_{side}"] = _sagittal(thigh, lp, up, fp)
            upper, fore = J[f"{s}Elbow"] - J[f"{s}Shoulder"], J[f"{s}Wrist"] - J[f"{s}Elbow"]
            out[f"elbow_flexion_{side}"] = _between(upper, fore)
            out[f"shoulder_flexion_{side}"] = _sagittal(upper, lt, ut, ft)
        v = np.array([0.0, 1.0, 0.0])
        lh = J["LHip"] - J["RHip"]
        lh = _unit(lh - _dot(lh, v)[..., None] * v)
        fh = np.cross(lh, v)
        out["trunk_lean_forward"] = np.degrees(np.arctan2(_dot(trunk, fh), _dot(trunk, v)))
        out["trunk_lean_sideways"] = np.degrees(np.arcsin(np.clip(_dot(_unit(trunk), -lh), -1.0, 1.0)))
    return {n: out[n] for n in ANGLE_NAMES}
