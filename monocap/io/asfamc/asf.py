"""Acclaim ASF (skeleton) file reader: :func:`read_asf` into an :class:`~.model.AsfSkeleton`."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from .model import AsfBone, AsfSkeleton

__all__ = ["read_asf", "read_lines"]

_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_ROT_DOFS = ("rx", "ry", "rz")


def read_lines(path: Path, kind: str) -> list[str]:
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
    lines = read_lines(path, "ASF")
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

