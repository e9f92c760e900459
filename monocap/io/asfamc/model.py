"""The Acclaim ASF skeleton model (:class:`AsfSkeleton` of :class:`AsfBone`) and its forward
kinematics, as used by the CMU motion-capture database.

The ASF gives, per bone, a unit ``direction`` and a ``length`` (in the world frame of the rest
pose), an ``axis`` (three angles and an order token such as ``XYZ``) that fixes the bone's local
frame, and its ``dof`` (the rotation channels the AMC stores for it, e.g. ``rx ry rz``).  The root
has an ``order`` (the AMC channel order, e.g. ``TX TY TZ RX RY RZ``), an ``axis`` order token,
and a rest ``position`` and ``orientation``.

Forward kinematics (column vectors), with ``E(a, "XYZ") = Rz(a_z) @ Ry(a_y) @ Rx(a_x)`` (the first
axis of the order token is applied first):

* ``C_b = E(axis_b)``; the AMC angles of bone b give ``M_b = E(dof angles, order_b)`` (missing
  dofs are 0); local rotation ``L_b = C_b @ M_b @ C_b^-1``;
* global rotation ``G_b = G_parent @ L_b``, root ``G_root = C_o @ E(rx, ry, rz) @ C_o^-1`` with
  ``C_o = E(orientation)`` (the identity for CMU);
* bone end ``p_b = p_parent_end + G_b @ (direction_b * length_b)``; the root position is the
  AMC translation (ASF ``position`` for channels the AMC lacks).

Output joints are the root and the **end point** of every bone, in metres: ASF lengths are
inches / ``:units length`` (0.45 for CMU), so one file unit = ``0.0254 / length`` m.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from monocap.geometry import euler_matrix
from monocap.kinematics import chain_forward
from monocap.skeleton import Skeleton, lr_by_name

__all__ = ["AsfBone", "AsfSkeleton", "asf_fk", "ASF_BONE_TO_CMU_BVH"]


#: Which CMU BVH node (``cmu38``, see ``monocap.skeleton.CMU38_NAMES``) sits at the end of each
#: ASF bone (and at the root).  Legs and spine up to ``Chest2`` coincide; the BVH conversions drop
#: the ASF ``thorax`` and wrist bones (zero length), so from ``Neck`` upward and along the arms
#: the BVH points are displaced by the thorax vector (2.058 units = 11.6 cm for subject 35).
ASF_BONE_TO_CMU_BVH: dict[str, str] = {
    "root": "Hips",
    "lhipjoint": "LeftHip", "lfemur": "LeftKnee", "ltibia": "LeftAnkle", "lfoot": "LeftToe",
    "ltoes": "LeftToe_end",
    "rhipjoint": "RightHip", "rfemur": "RightKnee", "rtibia": "RightAnkle", "rfoot": "RightToe",
    "rtoes": "RightToe_end",
    "lowerback": "Chest", "upperback": "Chest2", "lowerneck": "Neck", "upperneck": "Head",
    "head": "Head_end",
    "lclavicle": "LeftShoulder", "lhumerus": "LeftElbow", "lradius": "LeftWrist", "lhand": "LFingers",
    "lfingers": "LFingers_end", "lthumb": "LThumb_end",
    "rclavicle": "RightShoulder", "rhumerus": "RightElbow", "rradius": "RightWrist", "rhand": "RFingers",
    "rfingers": "RFingers_end", "rthumb": "RThumb_end",
}


@dataclass(frozen=True, eq=False)
class AsfBone:
    """One ASF bone.

    Args:
        name: bone name (also the name of the joint at its end point).
        parent: name of the parent bone, ``"root"`` for bones hanging from the root.
        direction: ``(3,)`` unit vector of the bone in the world frame of the rest pose.
        length: bone length in file units.
        axis: ``(3,)`` angles in radians of the bone's local frame, about x, y, z.
        axis_order: rotation order token, e.g. ``"XYZ"`` (x applied first).
        dof: the AMC rotation channels of this bone in file order, subset of rx/ry/rz.
    """

    name: str
    parent: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dof: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class AsfSkeleton:
    """A parsed ASF file.

    Args:
        name: the ASF ``:name`` (``VICON`` for all CMU subjects).
        source: the file path.
        bones: the bones in ``:bonedata`` order.
        root_order: the AMC root channels in file order, lower case (``("tx", ..., "rz")``).
        root_axis_order: the root's rotation order token, e.g. ``"XYZ"``.
        root_position: ``(3,)`` rest translation, file units.
        root_orientation: ``(3,)`` rest orientation angles, radians.
        length_unit: the ``:units length`` value (0.45 for CMU): file lengths are inches / it.
        angle_unit: ``"deg"`` or ``"rad"``, the unit of angles in the ASF (and default for the AMC).
    """

    name: str
    source: str
    bones: tuple[AsfBone, ...]
    root_order: tuple[str, ...]
    root_axis_order: str
    root_position: np.ndarray
    root_orientation: np.ndarray
    length_unit: float = 1.0
    angle_unit: str = "deg"

    @property
    def scale_to_m(self) -> float:
        """Metres per file length unit, ``0.0254 / length_unit`` (CMU: ~0.056444)."""
        return 0.0254 / self.length_unit

    @property
    def joint_names(self) -> tuple[str, ...]:
        """``("root", bone names in :bonedata order)``: the joints of :meth:`read_amc` output."""
        return ("root",) + tuple(b.name for b in self.bones)

    def bone(self, name: str) -> AsfBone:
        for b in self.bones:
            if b.name == name:
                return b
        raise KeyError(f"{self.source}: no bone {name!r}; bones: {', '.join(b.name for b in self.bones)}")

    @cached_property
    def skeleton(self) -> Skeleton:
        """The :class:`Skeleton` ``asf_<file stem>`` of root + bone end points, its rest pose the
        ASF rest (T-)pose in metres."""
        names = self.joint_names
        index = {n: i for i, n in enumerate(names)}
        parents = (-1,) + tuple(index[b.parent] for b in self.bones)
        left, right = lr_by_name(names)
        rest = asf_fk(self, np.zeros((1, 0)), {})[0] * self.scale_to_m
        stem = Path(self.source).stem or self.name
        return Skeleton(name=f"asf_{stem}", joints=names, parents=parents, left=left, right=right,
                        rest_pose=rest)



def _euler(angles: np.ndarray, order: str) -> np.ndarray:
    """``E(angles, order)`` ``(..., 3, 3)``: angles ``(..., 3)`` about x, y, z (radians), the first
    axis of ``order`` applied first, i.e. ``"XYZ"`` gives ``Rz @ Ry @ Rx``."""
    angles = np.asarray(angles, dtype=np.float64)
    return euler_matrix(order.lower(), np.stack([angles[..., "xyz".index(a)] for a in order.lower()], axis=-1),
                        extrinsic=True)


def asf_fk(asf: AsfSkeleton, values: np.ndarray, columns: dict[str, list[int]],
            to_rad: float = 1.0) -> np.ndarray:
    """Joint positions ``(T, 1 + n_bones, 3)`` in file units (root, then bone ends).

    ``values`` ``(T, C)`` are the AMC channels; ``columns[bone]`` lists the columns of that bone's
    channels (``"root"``: in ``asf.root_order``); ``to_rad`` converts AMC angles to radians.
    """
    T = values.shape[0]
    index = {"root": 0, **{b.name: k + 1 for k, b in enumerate(asf.bones)}}
    local = np.zeros((T, len(index), 3, 3))
    offsets = np.zeros((len(index), 3))
    parents = [-1] * len(index)

    trans = np.broadcast_to(asf.root_position, (T, 3)).copy()
    ang = np.zeros((T, 3))
    for ch, c in zip(asf.root_order, columns.get("root", [])):
        if ch[0] == "t":
            trans[:, "xyz".index(ch[1])] = values[:, c]
        else:
            ang[:, "xyz".index(ch[1])] = values[:, c] * to_rad
    C0 = _euler(asf.root_orientation, asf.root_axis_order)
    local[:, 0] = C0 @ _euler(ang, asf.root_axis_order) @ C0.T

    # Bones in an order where every parent comes first (the :bonedata order need not be one).
    done, order = {"root"}, []
    pending = list(asf.bones)
    while pending:
        ready = [b for b in pending if b.parent in done]
        if not ready:
            raise ValueError(f"{asf.source}: :hierarchy has a cycle through {[b.name for b in pending]}")
        order += ready
        done |= {b.name for b in ready}
        pending = [b for b in pending if b.name not in done]

    for b in order:
        ang = np.zeros((T, 3))
        for ch, c in zip(b.dof, columns.get(b.name, [])):
            ang[:, "xyz".index(ch[1])] = values[:, c] * to_rad
        C = _euler(b.axis, b.axis_order)
        k = index[b.name]
        local[:, k] = C @ _euler(ang, b.axis_order) @ C.T
        parents[k], offsets[k] = index[b.parent], b.direction * b.length
    return chain_forward(parents, offsets, trans, local, order=[0, *(index[b.name] for b in order)], own_frame=True)[0]

