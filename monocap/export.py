"""Writers of ``monocap lift``'s outputs: root motion, the JSON and CSV tables.

The npz, BVH, viewer and render writers live with their formats (:mod:`monocap.io.npz`,
:mod:`monocap.io.bvh`, :mod:`monocap.viewer`, :mod:`monocap.render`); these two tables are the
pipeline's own.  Every string that comes from the input (frame names, statuses) is written so that
no spreadsheet evaluates it (:func:`_csv_text`).
"""
from __future__ import annotations

import csv
import io
import json

import numpy as np

from .io.atomic import atomic_write

__all__ = ["interpolate_frames", "root_trajectory", "write_json", "write_csv", "csv_text"]


def interpolate_frames(X: np.ndarray) -> np.ndarray:
    """``(T, ...)`` with the non-finite frames linearly interpolated from the finite ones (held at the ends)."""
    X = np.array(X, dtype=np.float64)
    ok = np.isfinite(X).all(axis=tuple(range(1, X.ndim)))
    if ok.all() or not ok.any():
        return np.nan_to_num(X)
    t = np.arange(len(X))
    flat = X.reshape(len(X), -1)
    for k in range(flat.shape[1]):
        flat[~ok, k] = np.interp(t[~ok], t[ok], flat[ok, k])
    return flat.reshape(X.shape)


def root_trajectory(res, image_size, focal: float | None) -> np.ndarray:
    """Root positions ``(T, 3)`` in camera coordinates (metres, y down, z away); see module doc."""
    S = interpolate_frames(res.scale[:, None])[:, 0]
    C = interpolate_frames(res.centre)
    if image_size is not None:
        pp = np.array(image_size, dtype=float) / 2
        f = float(focal) if focal else float(max(image_size))
    else:
        ok = res.confidence > 0
        v = res.keypoints_2d[ok]
        pp = (v.min(0) + v.max(0)) / 2 if len(v) else np.zeros(2)
        f = float(focal) if focal else float(max(np.ptp(v, 0).max() * 2, 1.0)) if len(v) else 1000.0
    S = np.maximum(S, 1e-9)
    return np.concatenate([(C - pp) / S[:, None], (f / S)[:, None]], 1)


def write_json(path, res, world, names, fps, source):
    sk = res.skeleton
    frames = []
    for t in range(len(world)):
        lifted = np.isfinite(res.poses_cam[t]).all()
        frames.append({
            "index": t, "name": names[t] if t < len(names) else str(t), "status": res.status[t],
            "joints_3d": {n: np.round(world[t, j], 5).tolist() for j, n in enumerate(sk.joints)} if lifted else None,
            "joints_2d": {n: [round(float(res.keypoints_2d[t, j, 0]), 2), round(float(res.keypoints_2d[t, j, 1]), 2),
                              round(float(res.confidence[t, j]), 3)] for j, n in enumerate(sk.joints)},
        })
    doc = {"format": "monocap lift 1", "source": str(source), "method": res.method, "refined": res.refined,
           "skeleton": sk.name, "joints": list(sk.joints), "parents": list(sk.parents), "fps": fps,
           "units": "metres (3D), pixels (2D)",
           "coordinates": "camera-aligned, x right, y up, z towards the camera; root motion included",
           "frames": frames}
    atomic_write(path, lambda fh: json.dump(doc, fh), text=True)


# A cell starting with one of these is a formula to Excel / LibreOffice / Google Sheets (CSV injection).
_CSV_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def csv_text(value) -> str:
    """A string from the input (frame name, status) as a CSV cell that no spreadsheet evaluates.

    A leading ``= + - @``, tab or carriage return gets a ``'`` in front (the OWASP advice for CSV
    injection); the numbers monocap itself writes do not pass through here and stay numbers.
    """
    s = str(value)
    return "'" + s if s.startswith(_CSV_FORMULA_START) else s


def write_csv(path, res, world, names):
    sk = res.skeleton
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["frame", "name", "status"] + [f"{n}_{a}" for n in sk.joints for a in "xyz"])
    for t in range(len(world)):
        lifted = np.isfinite(res.poses_cam[t]).all()
        vals = [f"{v:.5f}" for v in world[t].reshape(-1)] if lifted else [""] * (3 * sk.num_joints)
        w.writerow([t, csv_text(names[t] if t < len(names) else t), csv_text(res.status[t])] + vals)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()), text=True)
