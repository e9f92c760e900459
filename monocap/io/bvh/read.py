"""BVH (Biovision hierarchy) reader with forward kinematics.

A BVH file has a ``HIERARCHY`` of nodes (``ROOT``, ``JOINT``, ``End Site``), each with an
``OFFSET`` from its parent and, except end sites, a ``CHANNELS`` list (any subset and order of
``X/Y/Z position`` and ``X/Y/Z rotation``), then a ``MOTION`` block: ``Frames: T``,
``Frame Time: dt`` and T lines with one value per channel.

Forward kinematics (column vectors, angles in degrees in the file):

* local rotation ``R_j`` = the product of the joint's rotation channels *in the listed order*,
  e.g. ``Zrotation Yrotation Xrotation`` gives ``R_j = Rz @ Ry @ Rx``;
* global rotation ``G_j = G_parent @ R_j`` (``G_root = R_root``);
* position ``p_j = p_parent + G_parent @ (OFFSET_j + t_j)``, with ``t_j`` the joint's position
  channels (the root: ``p_root = OFFSET_root + t_root``).  End sites are ``p_parent + G_parent @
  OFFSET``.

Lengths are multiplied by ``scale``; the default converts CMU units to metres
(:data:`~monocap.io.motion.CMU_UNIT_M`), the units of the CMU BVH conversions.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from monocap.geometry import euler_matrix
from monocap.io.motion import CMU_UNIT_M, Motion
from monocap.kinematics import chain_forward
from monocap.skeleton import Skeleton, lr_by_name, get_skeleton

__all__ = ["read_bvh"]

_CHANNELS = {f"{a}{kind}": (a.lower(), kind) for a in "XYZ" for kind in ("position", "rotation")}
_LINE_BREAK = re.compile(r"\r\n|\r|\n")


@dataclass
class _Node:
    name: str
    parent: int
    offset: np.ndarray  # (3,) file units
    channels: list[str] = field(default_factory=list)  # e.g. ["Zrotation", "Yrotation", ...]
    is_end_site: bool = False


class _Tokens:
    """Whitespace tokens of the hierarchy with their 1-based line numbers, for error messages."""

    def __init__(self, lines: list[str], where: str) -> None:
        self.where = where
        self.toks: list[tuple[str, int]] = []
        for n, line in enumerate(lines, start=1):
            # Braces may share a line with other words ("ROOT Hips {").
            for t in line.replace("{", " { ").replace("}", " } ").split():
                self.toks.append((t, n))
        self.i = 0
        self.last_line = len(lines)

    def error(self, msg: str, line: int | None = None) -> ValueError:
        if line is None:
            line = self.toks[self.i][1] if self.i < len(self.toks) else self.last_line
        return ValueError(f"{self.where} line {line}: {msg}")

    def peek(self) -> str | None:
        return self.toks[self.i][0] if self.i < len(self.toks) else None

    def next(self, what: str) -> tuple[str, int]:
        if self.i >= len(self.toks):
            raise self.error(f"unexpected end of the hierarchy, expected {what}")
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def expect(self, word: str) -> int:
        tok, line = self.next(word)
        if tok.upper() != word.upper():
            raise self.error(f"expected {word}, got {tok!r}", line)
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            return float(tok)
        except ValueError:
            raise self.error(f"expected a number ({what}), got {tok!r}", line) from None

    def rest_of_line(self, what: str) -> str:
        """The tokens up to the end of the current line (a node name may contain spaces)."""
        if self.i >= len(self.toks):
            raise self.error(f"unexpected end of the hierarchy, expected {what}")
        line = self.toks[self.i - 1][1]
        words = []
        while self.i < len(self.toks) and self.toks[self.i][1] == line and self.toks[self.i][0] != "{":
            words.append(self.toks[self.i][0])
            self.i += 1
        if not words:
            raise self.error(f"missing {what}", line)
        return " ".join(words)


def _parse_node(tk: _Tokens, nodes: list[_Node], parent: int, kind: str) -> None:
    """Parse one ROOT/JOINT/End Site block (the keyword already consumed) into ``nodes``."""
    if kind == "End Site":
        name = f"{nodes[parent].name}_end"
    else:
        name = tk.rest_of_line(f"a {kind} name")
    tk.expect("{")
    tk.expect("OFFSET")
    offset = np.array([tk.number(f"OFFSET {c} of {name}") for c in "xyz"])
    node = _Node(name, parent, offset, is_end_site=kind == "End Site")
    me = len(nodes)
    nodes.append(node)
    if kind != "End Site":
        tk.expect("CHANNELS")
        tok, line = tk.next("the number of channels")
        if not tok.isdigit():
            raise tk.error(f"expected the number of channels of {name}, got {tok!r}", line)
        for _ in range(int(tok)):
            ch, line = tk.next(f"a channel name of {name}")
            canon = ch[0].upper() + ch[1:].lower()
            if canon not in _CHANNELS:
                raise tk.error(f"unknown channel {ch!r} of {name}; expected one of "
                               f"{', '.join(_CHANNELS)}", line)
            node.channels.append(canon)
    while True:
        tok, line = tk.next(f"JOINT, End Site or }} closing {name}")
        if tok == "}":
            return
        if tok.upper() == "JOINT":
            _parse_node(tk, nodes, me, "JOINT")
        elif tok.upper() == "END" and (tk.peek() or "").upper() == "SITE":
            tk.next("Site")
            _parse_node(tk, nodes, me, "End Site")
        else:
            raise tk.error(f"expected JOINT, End Site or }} in {name}, got {tok!r}", line)


def _parse_motion(lines: list[str], first: int, n_channels: int, where: str) -> tuple[np.ndarray, float]:
    """Parse the MOTION block starting at 0-based line index ``first`` (the ``MOTION`` line).

    Returns ``values (T, n_channels)`` and the frame time in seconds.
    """
    i = first + 1

    def header(key: str, pattern: str) -> str:
        nonlocal i
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines):
            raise ValueError(f"{where} line {i}: unexpected end of file, expected '{key}'")
        m = re.fullmatch(rf"\s*{pattern}\s*(\S+)\s*", lines[i], flags=re.IGNORECASE)
        if m is None:
            raise ValueError(f"{where} line {i + 1}: expected '{key} <value>', got {lines[i].strip()[:60]!r}")
        i += 1
        return m.group(1)

    frames_tok = header("Frames:", r"Frames:")
    if not frames_tok.isdigit():
        raise ValueError(f"{where} line {i}: expected a frame count after 'Frames:', got {frames_tok!r}")
    n_frames = int(frames_tok)
    dt_tok = header("Frame Time:", r"Frame\s+Time:")
    try:
        frame_time = float(dt_tok)
    except ValueError:
        frame_time = float("nan")
    if not frame_time > 0:
        raise ValueError(f"{where} line {i}: expected a positive frame time, got {dt_tok!r}")

    rows = [(n + 1, line.split()) for n, line in enumerate(lines[i:], start=i) if line.strip()]
    if len(rows) != n_frames:
        raise ValueError(f"{where}: 'Frames: {n_frames}' but the file has {len(rows)} frame lines "
                         f"(truncated or extra lines?)")
    for k, (line_no, toks) in enumerate(rows):
        if len(toks) != n_channels:
            raise ValueError(f"{where} line {line_no}: frame {k + 1} has {len(toks)} values, expected "
                             f"{n_channels} (one per channel)")
    try:
        values = np.array([t for _, toks in rows for t in toks], dtype=np.float64)
    except ValueError:
        for k, (line_no, toks) in enumerate(rows):  # error path only: find the bad frame
            for t in toks:
                try:
                    float(t)
                except ValueError:
                    raise ValueError(f"{where} line {line_no}: frame {k + 1} has a non-numeric value "
                                     f"{t!r}") from None
        raise
    values = values.reshape(n_frames, n_channels)
    if not np.isfinite(values).all():
        k = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
        raise ValueError(f"{where} line {rows[k][0]}: frame {k + 1} has a non-finite value")
    return values, frame_time


def _forward_kinematics(nodes: list[_Node], values: np.ndarray) -> np.ndarray:
    """Positions ``(T, N, 3)`` in file units of all nodes from channel values ``(T, C)``."""
    T, N = values.shape[0], len(nodes)
    offsets = np.zeros((T, N, 3))
    local = np.zeros((T, N, 3, 3))
    col = 0
    for j, node in enumerate(nodes):  # parents precede children in file order
        rot_axes, rot_cols, trans = "", [], np.zeros((T, 3))
        for ch in node.channels:
            axis, kind = _CHANNELS[ch]
            if kind == "rotation":
                rot_axes += axis
                rot_cols.append(col)
            else:
                trans[:, "xyz".index(axis)] = values[:, col]
            col += 1
        local[:, j] = euler_matrix(rot_axes, np.deg2rad(values[:, rot_cols]))
        offsets[:, j] = node.offset + trans
    return chain_forward([node.parent for node in nodes], offsets, offsets, local)[0]


def _skeleton_for(names: tuple[str, ...], parents: tuple[int, ...], stem: str,
                  rest_pose: np.ndarray) -> Skeleton:
    """The built-in CMU skeleton when names and parents match exactly, else a custom one."""
    for builtin in ("cmu38", "cmu31"):
        sk = get_skeleton(builtin)
        if sk.joints == names and sk.parents == parents:
            return sk
    left, right = lr_by_name(names)
    return Skeleton(name=stem, joints=names, parents=parents, left=left, right=right,
                    rest_pose=rest_pose - rest_pose[0])


def read_bvh(path: str | Path, *, include_end_sites: bool = True, scale: float | None = None) -> Motion:
    """Read a BVH file and compute its joint positions by forward kinematics.

    Args:
        path: the ``.bvh`` file (any line ends: CRLF, LF or CR).
        include_end_sites: keep the ``End Site`` nodes (named ``<parent>_end``) as joints.
        scale: multiplies every length (OFFSETs and position channels).  ``None`` means the file
            is in CMU units and converts them to metres (:data:`CMU_UNIT_M` ~ 0.056444); pass
            ``1.0`` for a file already in metres, ``0.01`` for centimetres.

    Returns:
        :class:`Motion` with ``poses_3d`` ``(T, J, 3)`` in metres (the file's axes, e.g. Y up for
        CMU), ``fps = 1 / Frame Time`` (snapped to the nearest integer when within 0.1 %: files
        write ``.0083333`` for 120 Hz), and the skeleton: the built-in ``cmu38`` (``cmu31``
        without end sites) when node names and parents match it exactly, otherwise a custom
        skeleton named after the file stem whose ``rest_pose`` is the zero-channel pose.

    Raises:
        ValueError: the file cannot be read or is malformed; the message names the file and line
            (or the frame, for a frame with the wrong number of values).

    Example:
        >>> m = read_bvh("35_01.bvh")                       # doctest: +SKIP
        >>> m.poses_3d.shape, m.skeleton.name, m.fps         # doctest: +SKIP
        ((358, 38, 3), 'cmu38', 120.0)
    """
    path = Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ValueError(f"cannot read BVH file {where!r}: {e.strerror or e}") from None
    lines = _LINE_BREAK.split(raw.decode("utf-8", errors="replace"))
    scale = CMU_UNIT_M if scale is None else float(scale)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"read_bvh: scale must be a positive number, got {scale!r}")

    motion_at = next((n for n, ln in enumerate(lines) if ln.strip().upper() == "MOTION"), None)
    if motion_at is None:
        raise ValueError(f"{where}: no MOTION line; is this a BVH file?")
    tk = _Tokens(lines[:motion_at], where)
    tk.expect("HIERARCHY")
    tk.expect("ROOT")
    nodes: list[_Node] = []
    _parse_node(tk, nodes, -1, "ROOT")
    if tk.peek() is not None:
        tok, line = tk.next("")
        msg = ("a second ROOT; only single-root files are supported" if tok.upper() == "ROOT"
               else f"unexpected {tok!r} after the hierarchy")
        raise tk.error(msg, line)
    names = tuple(n.name for n in nodes)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"{where}: duplicate node names {dup}")

    n_channels = sum(len(n.channels) for n in nodes)
    values, frame_time = _parse_motion(lines, motion_at, n_channels, where)
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) <= 1e-3 * fps:
        fps = float(round(fps))

    keep = [j for j, n in enumerate(nodes) if include_end_sites or not n.is_end_site]
    new_index = {old: k for k, old in enumerate(keep)}
    parents = tuple(-1 if nodes[j].parent < 0 else new_index[nodes[j].parent] for j in keep)
    rest = _forward_kinematics(nodes, np.zeros((1, n_channels)))[0, keep] * scale
    skeleton = _skeleton_for(tuple(names[j] for j in keep), parents, path.stem, rest)
    poses = _forward_kinematics(nodes, values)[:, keep] * scale
    return Motion(poses, skeleton, fps, where)
