"""Acclaim ASF (skeleton) / AMC (motion) reader with forward kinematics, as used by the CMU
motion-capture database.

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

import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from monocap.geometry import euler_matrix
from monocap.io.motion import Motion
from monocap.kinematics import chain_forward
from monocap.skeleton import Skeleton, lr_by_name

__all__ = ["AsfBone", "AsfSkeleton", "read_asf", "read_amc", "read_asfamc", "ASF_BONE_TO_CMU_BVH"]

_LINE_BREAK = re.compile(r"\r\n|\r|\n")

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

_ROT_DOFS = ("rx", "ry", "rz")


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
        rest = _asf_fk(self, np.zeros((1, 0)), {})[0] * self.scale_to_m
        stem = Path(self.source).stem or self.name
        return Skeleton(name=f"asf_{stem}", joints=names, parents=parents, left=left, right=right,
                        rest_pose=rest)


# ====================================================================== ASF parsing
def _read_lines(path: Path, kind: str) -> list[str]:
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ValueError(f"cannot read {kind} file {str(path)!r}: {e.strerror or e}") from None
    return _LINE_BREAK.split(raw.decode("utf-8", errors="replace"))


def _floats(toks: list[str], n: int, what: str, where: str, line: int) -> np.ndarray:
    if len(toks) != n:
        raise ValueError(f"{where} line {line}: {what} needs {n} numbers, got {len(toks)}: {' '.join(toks)!r}")
    try:
        return np.array([float(t) for t in toks])
    except ValueError:
        raise ValueError(f"{where} line {line}: {what}: expected numbers, got {' '.join(toks)!r}") from None


def _order_token(tok: str, where: str, line: int) -> str:
    if sorted(tok.upper()) != ["X", "Y", "Z"]:
        raise ValueError(f"{where} line {line}: expected a rotation order such as XYZ, got {tok!r}")
    return tok.upper()


def read_asf(path: str | Path) -> AsfSkeleton:
    """Read an Acclaim ASF skeleton file.

    Angles (``axis``, root ``orientation``) are stored in radians; lengths stay in file units
    (see :attr:`AsfSkeleton.scale_to_m`).

    Raises:
        ValueError: unreadable or malformed file; the message names the file and line.
    """
    path = Path(path)
    where = str(path)
    lines = _read_lines(path, "ASF")
    name, length_unit, angle_unit = "", 1.0, "deg"
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis, root_pos, root_ori_raw = "XYZ", np.zeros(3), np.zeros(3)
    raw_bones: list[dict[str, Any]] = []
    children: dict[str, list[str]] = {}
    bone: dict[str, Any] | None = None
    section, seen_bonedata = "", False

    for n, line in enumerate(lines, start=1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        toks = s.split()
        if s.startswith(":"):
            section = toks[0][1:].lower()
            seen_bonedata |= section == "bonedata"
            if section == "name" and len(toks) > 1:
                name = " ".join(toks[1:])
            if section != "units" or len(toks) == 1:
                continue
            toks = toks[1:]  # ":units length 0.45" on one line
        key = toks[0].lower()
        if section == "units":
            if key == "length":
                length_unit = float(_floats(toks[1:], 1, "units length", where, n)[0])
                if not length_unit > 0:
                    raise ValueError(f"{where} line {n}: units length must be positive, got {toks[1]!r}")
            elif key == "angle":
                if len(toks) != 2 or toks[1].lower() not in ("deg", "rad"):
                    raise ValueError(f"{where} line {n}: units angle must be 'deg' or 'rad', got {s!r}")
                angle_unit = toks[1].lower()
        elif section == "root":
            if key == "order":
                root_order = tuple(t.lower() for t in toks[1:])
                bad = [t for t in root_order if t not in ("tx", "ty", "tz", "rx", "ry", "rz")]
                if bad or len(set(root_order)) != len(root_order):
                    raise ValueError(f"{where} line {n}: root order must list distinct TX TY TZ RX RY RZ, got {s!r}")
            elif key == "axis":
                if len(toks) != 2:
                    raise ValueError(f"{where} line {n}: root axis needs one order token such as XYZ, got {s!r}")
                root_axis = _order_token(toks[1], where, n)
            elif key == "position":
                root_pos = _floats(toks[1:], 3, "root position", where, n)
            elif key == "orientation":
                root_ori_raw = _floats(toks[1:], 3, "root orientation", where, n)
        elif section == "bonedata":
            if key == "begin":
                if bone is not None:
                    raise ValueError(f"{where} line {n}: 'begin' inside the bone that starts at line {bone['line']}")
                bone = {"line": n}
            elif key == "end":
                if bone is None:
                    raise ValueError(f"{where} line {n}: 'end' without 'begin'")
                for req in ("name", "direction", "length"):
                    if req not in bone:
                        raise ValueError(f"{where} line {n}: the bone starting at line {bone['line']} has no {req!r}")
                raw_bones.append(bone)
                bone = None
            elif bone is None:
                raise ValueError(f"{where} line {n}: expected 'begin' in :bonedata, got {s!r}")
            elif key == "name":
                if len(toks) != 2:
                    raise ValueError(f"{where} line {n}: expected 'name <bone>', got {s!r}")
                bone["name"] = toks[1]
            elif key == "direction":
                bone["direction"] = _floats(toks[1:], 3, "direction", where, n)
            elif key == "length":
                bone["length"] = float(_floats(toks[1:], 1, "length", where, n)[0])
            elif key == "axis":
                if len(toks) != 5:
                    raise ValueError(f"{where} line {n}: expected 'axis <ax> <ay> <az> <order>', got {s!r}")
                bone["axis"] = _floats(toks[1:4], 3, "axis", where, n)
                bone["axis_order"] = _order_token(toks[4], where, n)
            elif key == "dof":
                dof = tuple(t.lower() for t in toks[1:])
                bad = [t for t in dof if t not in _ROT_DOFS]
                if bad:
                    raise ValueError(f"{where} line {n}: dof {bad} not supported (only rx ry rz; "
                                     f"translation/length dofs are not implemented)")
                bone["dof"] = dof
            elif key in ("id", "limits", "bodymass", "cofmass") or s.startswith("("):
                pass  # not needed for kinematics (limits continue on lines starting with "(")
            else:
                raise ValueError(f"{where} line {n}: unknown bone keyword {toks[0]!r}")
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            children.setdefault(toks[0], []).extend(toks[1:])

    if bone is not None:
        raise ValueError(f"{where}: the bone starting at line {bone['line']} has no 'end'")
    if not seen_bonedata or not raw_bones:
        raise ValueError(f"{where}: no :bonedata section with bones; is this an ASF file?")
    names = [b["name"] for b in raw_bones]
    if len(set(names)) != len(names) or "root" in names:
        dup = sorted({x for x in names if names.count(x) > 1 or x == "root"})
        raise ValueError(f"{where}: duplicate bone names {dup}")
    parent_of: dict[str, str] = {}
    for par, kids in children.items():
        if par != "root" and par not in names:
            raise ValueError(f"{where}: :hierarchy names unknown bone {par!r}")
        for kid in kids:
            if kid not in names:
                raise ValueError(f"{where}: :hierarchy names unknown bone {kid!r}")
            if kid in parent_of:
                raise ValueError(f"{where}: bone {kid!r} has two parents in :hierarchy")
            parent_of[kid] = par
    orphans = [x for x in names if x not in parent_of]
    if orphans:
        raise ValueError(f"{where}: bone(s) {orphans} missing from :hierarchy")

    to_rad = np.pi / 180.0 if angle_unit == "deg" else 1.0
    bones = []
    for b in raw_bones:
        d = b["direction"]
        norm = float(np.linalg.norm(d))
        bones.append(AsfBone(
            name=b["name"], parent=parent_of[b["name"]],
            direction=d / norm if norm > 0 else d, length=b["length"],
            axis=b.get("axis", np.zeros(3)) * to_rad, axis_order=b.get("axis_order", "XYZ"),
            dof=b.get("dof", ())))
    asf = AsfSkeleton(name=name, source=where, bones=tuple(bones), root_order=root_order,
                      root_axis_order=root_axis, root_position=root_pos,
                      root_orientation=root_ori_raw * to_rad, length_unit=length_unit,
                      angle_unit=angle_unit)
    asf.skeleton  # validates the tree (one root, no cycles) now, with a clear error
    return asf


# ====================================================================== FK
def _euler(angles: np.ndarray, order: str) -> np.ndarray:
    """``E(angles, order)`` ``(..., 3, 3)``: angles ``(..., 3)`` about x, y, z (radians), the first
    axis of ``order`` applied first, i.e. ``"XYZ"`` gives ``Rz @ Ry @ Rx``."""
    angles = np.asarray(angles, dtype=np.float64)
    return euler_matrix(order.lower(), np.stack([angles[..., "xyz".index(a)] for a in order.lower()], axis=-1),
                        extrinsic=True)


def _asf_fk(asf: AsfSkeleton, values: np.ndarray, columns: dict[str, list[int]],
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


# ====================================================================== AMC parsing
def read_amc(path: str | Path, asf: AsfSkeleton, *, fps: float = 120.0,
             scale: float | None = None) -> Motion:
    """Read an AMC motion for the skeleton ``asf`` and compute joint positions by FK.

    Args:
        path: the ``.amc`` file.  Every frame must give every bone that has dofs (and the root).
        asf: the skeleton, from :func:`read_asf`.
        fps: the frame rate (AMC files do not store it; CMU captures at 120 Hz).
        scale: metres per file length unit; ``None`` uses the ASF units (``0.0254 / length``).

    Returns:
        :class:`Motion`: ``poses_3d`` ``(T, 1 + n_bones, 3)`` in metres, joints = root + bone end
        points (:attr:`AsfSkeleton.joint_names`), skeleton ``asf.skeleton``.

    Raises:
        ValueError: unreadable or malformed file; the message names the file, line and frame.
    """
    path = Path(path)
    where = str(path)
    lines = _read_lines(path, "AMC")
    scale = asf.scale_to_m if scale is None else float(scale)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"read_amc: scale must be a positive number, got {scale!r}")

    counts = {"root": len(asf.root_order), **{b.name: len(b.dof) for b in asf.bones if b.dof}}
    columns, c = {}, 0
    for bname, k in counts.items():
        columns[bname] = list(range(c, c + k))
        c += k
    n_ch = c

    angle_unit = asf.angle_unit
    frames: list[np.ndarray] = []
    frame_line: list[int] = []
    seen: set[str] = set()

    def close_frame() -> None:
        if frames and len(seen) != len(counts):
            missing = [b for b in counts if b not in seen]
            raise ValueError(f"{where} line {frame_line[-1]}: frame {len(frames)} lacks bone(s) {missing}")

    for n, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith(":"):
            if frames:
                raise ValueError(f"{where} line {n}: header keyword {s!r} after the first frame")
            kw = s.upper()
            if kw == ":DEGREES":
                angle_unit = "deg"
            elif kw == ":RADIANS":
                angle_unit = "rad"
            continue
        toks = s.split()
        if len(toks) == 1 and toks[0].isdigit():
            close_frame()
            frames.append(np.full(n_ch, np.nan))
            frame_line.append(n)
            seen = set()
            continue
        bname = toks[0]
        if not frames:
            raise ValueError(f"{where} line {n}: expected a frame number before {bname!r}")
        if bname not in counts:
            why = "has no dof" if any(b.name == bname for b in asf.bones) else "is not in the ASF"
            raise ValueError(f"{where} line {n} (frame {len(frames)}): bone {bname!r} {why} ({asf.source})")
        if bname in seen:
            raise ValueError(f"{where} line {n} (frame {len(frames)}): bone {bname!r} given twice")
        if len(toks) - 1 != counts[bname]:
            dof = asf.root_order if bname == "root" else asf.bone(bname).dof
            raise ValueError(f"{where} line {n} (frame {len(frames)}): bone {bname!r} has {len(toks) - 1} "
                             f"values, expected {counts[bname]} ({' '.join(dof)})")
        try:
            frames[-1][columns[bname]] = [float(t) for t in toks[1:]]
        except ValueError:
            raise ValueError(f"{where} line {n} (frame {len(frames)}): non-numeric value in {s!r}") from None
        seen.add(bname)
    close_frame()
    if not frames:
        raise ValueError(f"{where}: no frames; is this an AMC file?")

    values = np.stack(frames)
    if not np.isfinite(values).all():
        k = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
        raise ValueError(f"{where} line {frame_line[k]}: frame {k + 1} has a non-finite value")
    to_rad = np.pi / 180.0 if angle_unit == "deg" else 1.0
    poses = _asf_fk(asf, values, columns, to_rad) * scale
    return Motion(poses, asf.skeleton, fps, where)


def read_asfamc(asf_path: str | Path, amc_path: str | Path, fps: float | None = None) -> Motion:
    """Read an ASF skeleton and an AMC motion; see :func:`read_amc`.

    ``fps=None`` means 30 if the AMC file name contains ``_30hz`` (the decimated subject-35
    files), else 120 (the CMU capture rate).

    Example:
        >>> m = read_asfamc("35.asf", "35_01.amc")           # doctest: +SKIP
        >>> m.poses_3d.shape, m.skeleton.name, m.fps          # doctest: +SKIP
        ((358, 31, 3), 'asf_35', 120.0)
    """
    if fps is None:
        fps = 30.0 if "_30hz" in Path(amc_path).name.lower() else 120.0
    return read_amc(amc_path, read_asf(asf_path), fps=fps)
