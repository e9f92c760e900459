"""Custom skeletons from JSON (``--skeleton-file``, the skeleton stored in monocap npz files and
model headers), checked at the door: every error names the source, the key and what was expected.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import InputError, describe_value
from .builtins import builtin_mismatch, get_skeleton
from .core import Skeleton

__all__ = ["skeleton_from_json", "load_skeleton_file", "resolve_skeleton"]


def _json_list(d: dict[str, Any], key: str, source: str, default: Sequence[Any] = ()) -> list[Any]:
    value = d.get(key, default)
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise InputError(f"{source}: {key!r} must be a list, got {describe_value(value)}")
    return list(value)


def _joint_ref(value: object, where: str, index: dict[str, int], source: str, *, root_ok: bool = False) -> int:
    """A joint given by index or by name (``None`` or -1 for the root where ``root_ok``)."""
    if root_ok and value is None:
        return -1
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return int(value)
    if isinstance(value, str):
        if value in index:
            return index[value]
        try:                    # "3" was read as index 3 before names were accepted
            return int(value.strip())
        except ValueError:
            raise InputError(f"{source}: {where}: unknown joint name {value!r}; joints: "
                             f"{', '.join(index)}") from None
    raise InputError(f"{source}: {where} must be a joint name or index, got {describe_value(value)}")


def skeleton_from_json(text_or_dict: str | dict[str, Any], source: str = "skeleton JSON") -> Skeleton:
    """A custom skeleton from ``{"name", "joints", "parents", "left", "right", "extra_bones",
    "rest_pose"}`` (all but name/joints/parents optional).

    ``parents``, ``left``, ``right`` and ``extra_bones`` give joints by index or by name (the
    root's parent is -1 or null).  A ``name`` of a built-in skeleton is accepted only with that
    skeleton's joints and parents (:func:`builtin_mismatch`).

    Raises:
        InputError: (a ValueError) naming ``source``, the key and what was expected.
    """
    if isinstance(text_or_dict, str):
        try:
            d = json.loads(text_or_dict)
        except json.JSONDecodeError as e:
            raise InputError(f"{source}: not valid JSON: {e.msg} at line {e.lineno}, column {e.colno}") from None
    else:
        d = text_or_dict
    if not isinstance(d, dict):
        raise InputError(f"{source}: expected a JSON object with keys name, joints, parents, got {describe_value(d)}")
    missing = [k for k in ("joints", "parents") if k not in d]
    if missing:
        raise InputError(f"{source}: missing key(s) {missing}; need at least 'joints' and 'parents'")
    joints = tuple(str(n) for n in _json_list(d, "joints", source))
    index = {n: i for i, n in enumerate(joints)}
    parents = tuple(_joint_ref(v, f"'parents'[{i}]", index, source, root_ok=True)
                    for i, v in enumerate(_json_list(d, "parents", source)))
    left, right = (tuple(_joint_ref(v, f"{key!r}[{i}]", index, source)
                         for i, v in enumerate(_json_list(d, key, source))) for key in ("left", "right"))
    extra: list[tuple[int, int]] = []
    for k, b in enumerate(_json_list(d, "extra_bones", source)):
        if not isinstance(b, (list, tuple, np.ndarray)) or len(b) != 2:
            raise InputError(f"{source}: 'extra_bones'[{k}] must be a pair of joints, got {describe_value(b)}")
        i, j = (_joint_ref(v, f"'extra_bones'[{k}][{m}]", index, source) for m, v in enumerate(b))
        extra.append((i, j))
    try:
        sk = Skeleton(
            name=str(d.get("name", "custom")), joints=joints, parents=parents, left=left, right=right,
            extra_bones=tuple(extra),
            rest_pose=None if d.get("rest_pose") is None else np.asarray(d["rest_pose"], dtype=float),
        )
    except (TypeError, ValueError) as e:
        raise InputError(f"{source}: {e}") from None
    why = builtin_mismatch(sk)
    if why:
        raise InputError(f"{source}: {why}")
    return sk


def load_skeleton_file(path: str | Path) -> Skeleton:
    """A custom skeleton from a UTF-8 JSON file (see :func:`skeleton_from_json`).

    Raises:
        InputError: one line naming the file (unreadable, not UTF-8, not JSON, bad content).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read skeleton file {str(p)!r}: {e.strerror or e}") from None
    try:
        text = data.decode("utf-8-sig")     # -sig: a BOM from a Windows editor is harmless
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not a UTF-8 JSON skeleton file (byte 0x{data[e.start]:02x} at offset {e.start} "
                         f"is not UTF-8)") from None
    return skeleton_from_json(text, source=str(p))


def resolve_skeleton(name_or_json: str) -> Skeleton:
    """A built-in name or the JSON text of a custom skeleton (as stored in monocap npz files)."""
    s = name_or_json.strip()
    if s.startswith("{"):
        return skeleton_from_json(s)
    return get_skeleton(s)
