"""C3D point files (the biomechanics lab format: Vicon, Visual3D, OpenSim, Mokka) through ``ezc3d``.

``ezc3d`` is an optional dependency: ``pip install 'monocap[biomech]'``.

What is written: one 3D point per marker, labelled by ``POINT:LABELS`` (the names made safe as in
:func:`monocap.io.trc.marker_labels`, h36m17 ``Neck/Nose`` -> ``Neck_Nose``), ``POINT:RATE`` = the
frame rate, ``POINT:UNITS`` = ``mm``, float storage; no analog channels.  A missing point (any
non-finite coordinate) gets residual -1, the C3D mark of an invalid point (ezc3d and most readers
then return NaN for it); a valid point residual 0.  Axes as given (``monocap lift``: Y up).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import cast

import numpy as np

from ..errors import InputError
from .atomic import atomic_write
from .trc import marker_labels

__all__ = ["require_ezc3d", "write_c3d"]

INSTALL_HINT = "pip install 'monocap[biomech]'"


def require_ezc3d():
    """The ``ezc3d`` module, or an :class:`~monocap.errors.InputError` that says how to install it."""
    try:
        import ezc3d
    except ImportError:
        raise InputError(f"C3D output needs the ezc3d package: {INSTALL_HINT} (or pip install ezc3d)") from None
    return ezc3d


def write_c3d(path: str | os.PathLike, positions_m: np.ndarray, markers, fps: float) -> Path:
    """Write ``positions_m (T, M, 3)`` (metres) as C3D points in millimetres, atomically (module doc).

    ``markers``: M labels; ``fps``: ``POINT:RATE``.  A point with a non-finite coordinate in a
    frame is written invalid (residual -1).
    """
    ezc3d = require_ezc3d()
    X = np.asarray(positions_m, dtype=np.float64)
    labels = marker_labels(markers)
    if X.ndim != 3 or X.shape[2] != 3 or X.shape[1] != len(labels):
        raise InputError(f"write_c3d: positions must be (T, {len(labels)}, 3) for {len(labels)} markers, got {X.shape}")
    if len(set(labels)) != len(labels):
        raise InputError(f"write_c3d: marker labels must be distinct: {labels}")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"write_c3d: fps must be positive, got {fps!r}")
    T, M = X.shape[:2]
    ok = cast(np.ndarray, np.isfinite(X).all(-1))                    # (T, M)
    pts = np.ones((4, M, T))                                         # ezc3d: (XYZ1, points, frames)
    pts[:3] = np.where(ok[..., None], X * 1000.0, 0.0).transpose(2, 1, 0)
    residuals = np.where(ok, 0.0, -1.0).T[None]                      # (1, points, frames)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(fps)]
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = ["monocap joint"] * M
    c["data"]["points"] = pts
    c["data"]["meta_points"] = {"residuals": residuals, "camera_masks": np.zeros((7, M, T), dtype=bool)}
    # ezc3d writes to a file name: write in a private folder, then move the bytes in atomically
    with tempfile.TemporaryDirectory(prefix="monocap-c3d-") as d:
        tmp = Path(d) / "points.c3d"
        c.write(str(tmp))
        data = tmp.read_bytes()
    return atomic_write(Path(path), lambda fh: fh.write(data))
