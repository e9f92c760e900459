"""TRC marker files (Motion Analysis "track row column", the marker input of OpenSim), write and read.

The layout OpenSim's ``TRCFileAdapter`` reads (OpenSim 4; every line tab separated)::

    PathFileType  4  (X/Y/Z)  <file name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    30.0      30.0        120        17          mm     30.0          1                   120
    Frame#  Time  <marker 1>  ''  ''  <marker 2>  ''  ''  ...
    ''      ''    X1  Y1  Z1  X2  Y2  Z2  ...
    (one empty line)
    1       0.0   x   y   z   x   y   z   ...

Line 2 must hold exactly those eight keys in that order, line 4 ``Frame#``, ``Time`` and one
name per marker (followed by two empty cells: a name heads its X, Y, Z columns), line 5 the
``X<i> Y<i> Z<i>`` labels numbered from 1.  A data row has exactly ``2 + 3 * NumMarkers`` cells.

Missing markers: **empty cells** (the row keeps its length).  OpenSim 4's ``TRCFileAdapter``
reads a marker with an empty X, Y or Z as NaN and its inverse kinematics skips NaN markers in that
frame; the older ``MarkerData`` reader takes three tabs in a row as a missing marker.  For both to
count the cells right, every cell (the last one too) is followed by a tab, as OpenSim writes it.

Marker names must be valid OpenSim component names: non-alphanumeric characters become ``_``
(h36m17 ``Neck/Nose`` -> ``Neck_Nose``, the name the BVH gets too).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from ..errors import InputError
from .atomic import atomic_write

__all__ = ["TRCData", "marker_labels", "read_trc", "write_trc"]

_UNITS_PER_M = {"mm": 1000.0, "cm": 100.0, "m": 1.0}
_KEYS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate", "OrigDataStartFrame",
         "OrigNumFrames")


def marker_labels(names) -> list[str]:
    """Joint names as marker / point labels: every character but ``A-Z a-z 0-9 _`` becomes ``_``."""
    return [re.sub(r"[^A-Za-z0-9_]", "_", str(n)) for n in names]


@dataclass
class TRCData:
    """A TRC file's content: ``positions_m (T, M, 3)`` metres (NaN = missing), ``markers`` (M names),
    ``frame_numbers (T,)``, ``times_s (T,)``, ``rate`` (DataRate, Hz), ``units`` as in the file, and
    the eight header values as read (strings) in ``header``."""

    markers: list[str]
    positions_m: np.ndarray
    frame_numbers: np.ndarray
    times_s: np.ndarray
    rate: float
    units: str
    header: dict


def write_trc(path: str | os.PathLike, positions_m: np.ndarray, markers, fps: float, *, units: str = "mm",
              decimals: int = 5) -> Path:
    """Write marker trajectories as a TRC file (layout in the module doc), atomically.

    Args:
        path: the ``.trc`` file; its name goes into the first line.
        positions_m: ``(T, M, 3)`` metres, in the axes wanted in the file (OpenSim: Y up); a
            marker with any non-finite coordinate in a frame is written as three empty cells.
        markers: M names (made OpenSim-safe by :func:`marker_labels`; must stay distinct).
        fps: frames per second: DataRate, CameraRate and OrigDataRate; frame ``t`` (from 0) is
            ``Frame# = t + 1`` at ``Time = t / fps`` seconds.
        units: ``mm`` (default, what OpenSim's examples use), ``cm`` or ``m``.
        decimals: digits after the point.
    """
    X = np.asarray(positions_m, dtype=np.float64)
    labels = marker_labels(markers)
    if X.ndim != 3 or X.shape[2] != 3 or X.shape[1] != len(labels):
        raise InputError(f"write_trc: positions must be (T, {len(labels)}, 3) for {len(labels)} markers, "
                         f"got {X.shape}")
    if len(set(labels)) != len(labels):
        raise InputError(f"write_trc: marker names must be distinct after making them OpenSim-safe: {labels}")
    if units not in _UNITS_PER_M:
        raise InputError(f"write_trc: units must be one of {', '.join(_UNITS_PER_M)}, got {units!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"write_trc: fps must be positive, got {fps!r}")
    T, M = X.shape[:2]
    rate = f"{float(fps):g}"
    head = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
            "\t".join(_KEYS),
            "\t".join([rate, rate, str(T), str(M), units, rate, "1", str(T)]),
            "Frame#\tTime\t" + "".join(f"{n}\t\t\t" for n in labels),
            "\t\t" + "".join(f"X{i}\tY{i}\tZ{i}\t" for i in range(1, M + 1)),
            ""]
    V = X * _UNITS_PER_M[units]
    ok = cast(np.ndarray, np.isfinite(V).all(-1))                           # (T, M)
    cells = np.char.mod(f"%.{decimals}f", np.where(ok[..., None], V, 0.0))  # (T, M, 3)
    cells = np.where(ok[..., None], cells, "")
    times = np.char.mod("%.6f", np.arange(T) / float(fps))
    rows = ["".join(f"{c}\t" for c in (str(t + 1), times[t], *cells[t].reshape(-1))) for t in range(T)]
    text = "\n".join(head + rows) + "\n"
    return atomic_write(Path(path), lambda fh: fh.write(text), text=True)


def _cells(line: str) -> list[str]:
    """Tab-separated cells, as OpenSim splits them: a trailing tab ends the last cell, no empty one follows."""
    line = line.rstrip("\r\n")
    cells = line.split("\t")
    if line.endswith("\t"):
        cells.pop()
    return [c.strip() for c in cells]


def read_trc(path: str | os.PathLike) -> TRCData:
    """Read a TRC file with the checks of OpenSim 4's ``TRCFileAdapter`` (module doc).

    Raises :class:`~monocap.errors.InputError` naming the file and line for a header OpenSim would
    refuse (a missing or misordered key, a wrong number of marker names or ``X/Y/Z`` labels) and for
    a data row of the wrong length or with a non-number.  Empty cells are missing markers (NaN).
    """
    path = Path(path)
    where = str(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as e:
        raise InputError(f"cannot read TRC file {where!r}: {e.strerror or e}") from None
    if len(lines) < 5 or not lines[0].split() or lines[0].split()[0] != "PathFileType":
        raise InputError(f"{where} line 1: a TRC file starts with 'PathFileType'")
    keys = [c for c in _cells(lines[1]) if c]
    if tuple(keys) != _KEYS:
        raise InputError(f"{where} line 2: expected the keys {' '.join(_KEYS)}, got {' '.join(keys)}")
    values = [c for c in _cells(lines[2]) if c]
    if len(values) != len(_KEYS):
        raise InputError(f"{where} line 3: expected {len(_KEYS)} values, got {len(values)}")
    header = dict(zip(_KEYS, values))
    try:
        rate, n_markers, n_frames = float(header["DataRate"]), int(header["NumMarkers"]), int(header["NumFrames"])
    except ValueError:
        raise InputError(f"{where} line 3: DataRate, NumFrames and NumMarkers must be numbers, got "
                         f"{header['DataRate']!r}, {header['NumFrames']!r}, {header['NumMarkers']!r}") from None
    labels = [c for c in _cells(lines[3]) if c]
    if len(labels) != n_markers + 2 or labels[:2] != ["Frame#", "Time"]:
        raise InputError(f"{where} line 4: expected 'Frame#', 'Time' and {n_markers} marker names, got "
                         f"{len(labels)} names starting {labels[:3]}")
    xyz = [c for c in _cells(lines[4]) if c]
    expected = [f"{a}{i}" for i in range(1, n_markers + 1) for a in "XYZ"]
    if xyz != expected:
        bad = next((k for k, (a, b) in enumerate(zip(xyz, expected)) if a != b), min(len(xyz), len(expected)))
        raise InputError(f"{where} line 5: expected {expected[bad] if bad < len(expected) else 'no more labels'} "
                         f"at label {bad + 1}, got {xyz[bad] if bad < len(xyz) else 'the end of the line'}")
    k = 5
    while k < len(lines) and not lines[k].strip():
        k += 1
    rows = []
    for n in range(k, len(lines)):
        if not lines[n].strip():
            break                                      # OpenSim: an empty line ends the data
        cells = _cells(lines[n])
        if len(cells) != 2 + 3 * n_markers:
            raise InputError(f"{where} line {n + 1}: {len(cells)} cells, expected {2 + 3 * n_markers} "
                             f"(Frame#, Time, X/Y/Z of {n_markers} markers)")
        rows.append((n + 1, cells))
    F, tt = np.zeros(len(rows), dtype=np.int64), np.zeros(len(rows))
    P: np.ndarray = np.full((len(rows), n_markers * 3), np.nan)
    for r, (line_no, cells) in enumerate(rows):
        try:
            F[r], tt[r] = int(cells[0]), float(cells[1])
            for c, v in enumerate(cells[2:]):
                if v:
                    P[r, c] = float(v)
        except ValueError:
            raise InputError(f"{where} line {line_no}: a cell is not a number") from None
    P = P.reshape(len(rows), n_markers, 3)
    P[~np.isfinite(P).all(-1)] = np.nan              # a marker with any empty coordinate is missing
    if len(rows) != n_frames:
        raise InputError(f"{where}: NumFrames is {n_frames} but the file has {len(rows)} data rows")
    units = header["Units"]
    scale = _UNITS_PER_M.get(units)
    if scale is None:
        raise InputError(f"{where} line 3: unknown Units {units!r}; expected one of {', '.join(_UNITS_PER_M)}")
    return TRCData(labels[2:], P / scale, F, tt, rate, units, header)
