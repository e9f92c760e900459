"""Writers of ``monocap lift``'s outputs: root motion, the JSON and CSV tables, and the one table
of ``--formats`` (:func:`write_lift_outputs`).

The npz, BVH, TRC, C3D, angle, viewer and render writers live with their formats
(:mod:`monocap.io.npz`, :mod:`monocap.io.bvh`, :mod:`monocap.io.trc`, :mod:`monocap.io.c3d`,
:mod:`monocap.angles`, :mod:`monocap.viewer`, :mod:`monocap.render`); the JSON and CSV tables are
the pipeline's own.  Every string that comes from the input (frame names, statuses) is written so
that no spreadsheet evaluates it (:func:`csv_text`).

Floor: the motion files for other tools (BVH, TRC, C3D) stand the person on ``y = 0``, the lowest
foot joint over the sequence (:func:`monocap.kinematics.floor_height`); the npz, JSON and CSV keep
the camera-centred positions (origin at the camera).
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError
from .io.atomic import atomic_write

if TYPE_CHECKING:
    from .kinematics import KinematicFit

__all__ = ["interpolate_frames", "root_trajectory", "write_json", "write_csv", "csv_text", "LIFT_FORMATS",
           "DEFAULT_FORMATS", "parse_formats", "write_lift_outputs", "write_angles_csv"]

#: the names ``monocap lift --formats`` takes, in the order the files are written
LIFT_FORMATS = ("npz", "json", "csv", "bvh", "html", "video", "trc", "c3d", "angles")
#: what ``monocap lift`` writes without ``--formats``
DEFAULT_FORMATS = ("npz", "json", "csv", "bvh", "html", "video")
#: the key of each format in ``report.json``'s ``outputs`` (where it is not the format's name)
OUTPUT_KEYS = {"html": "viewer", "video": "render"}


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


def parse_formats(value) -> tuple[str, ...]:
    """``"npz,json,trc"`` (or a list of names; ``all`` = every format) -> the names in
    :data:`LIFT_FORMATS` order, without repeats.  Unknown or no names: :class:`InputError` listing
    the valid ones.  C3D needs ezc3d: checked here, before any work."""
    names = [n.strip().lower() for n in (value.split(",") if isinstance(value, str) else value)]
    names = [n for n in names if n]
    if "all" in names:
        names = [n for n in names if n != "all"] + list(LIFT_FORMATS)
    bad = [n for n in names if n not in LIFT_FORMATS]
    if bad or not names:
        what = f"unknown format{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))}" if bad else "no format given"
        raise InputError(f"--formats: {what}; choose from {','.join(LIFT_FORMATS)} (comma separated) or all")
    if "c3d" in names:
        from .io.c3d import require_ezc3d
        require_ezc3d()
    return tuple(n for n in LIFT_FORMATS if n in names)


def _on_floor(world: np.ndarray, lifted: np.ndarray, skeleton) -> np.ndarray:
    """``world (T, J, 3)`` with the frames not lifted NaN, shifted so the lowest foot is at y = 0."""
    from .kinematics import floor_height
    P = np.array(world, dtype=np.float64)
    P[~lifted] = np.nan
    P[..., 1] -= floor_height(P, skeleton)
    return P


def write_lift_outputs(out, stem: str, formats, *, res, world, poses_3d, npz_extra: dict, names, fps: float,
                       source, status, status_out, photos: bool) -> tuple[dict, list, KinematicFit | None]:
    """Write ``formats`` (:data:`LIFT_FORMATS` but ``video``, which the pipeline renders) of one lifted
    person into the folder ``out`` as ``<stem>.<ext>``.

    ``res``: the :class:`monocap.lifting.LiftResult`; ``world (T, J, 3)``: metres, Y up, root
    motion included, frames not lifted interpolated (``res.poses_cam`` is NaN there);
    ``poses_3d``: the npz's root-relative poses; ``npz_extra``: the npz's further arrays;
    ``status``: why each frame was not lifted (``ok`` where it was); ``status_out``: the same, with
    the interpolated frames marked, for the viewer.  Returns ``(files, notes, fit)``: output key ->
    path, notes on what was not written and why, the BVH's :class:`~monocap.kinematics.KinematicFit`
    (None without a BVH).
    """
    sk = res.skeleton
    T = len(world)
    lifted = np.isfinite(res.poses_cam).all((1, 2))
    files, notes, fit = {}, [], None
    if "npz" in formats:
        from .io.npz import save_monocap_npz
        # the npz validator wants finite poses: store the interpolated ones and the 'lifted' mask
        files["npz"] = save_monocap_npz(out / f"{stem}.npz", keypoints_2d=res.keypoints_2d, confidence=res.confidence,
                                        poses_3d=np.nan_to_num(poses_3d), skeleton=sk, fps=fps, **npz_extra)
    if "json" in formats:
        write_json(out / f"{stem}.json", res, world, names, fps, source)
        files["json"] = out / f"{stem}.json"
    if "csv" in formats:
        write_csv(out / f"{stem}.csv", res, world, names)
        files["csv"] = out / f"{stem}.csv"
    motion = [f for f in ("bvh", "trc", "c3d") if f in formats]
    if motion and photos and T > 1:
        notes.append(f"{', '.join(motion)}: not written for photos (unrelated poses are not a motion; "
                     f"--mode sequence for frames)")
        motion = []
    if "bvh" in motion:
        from .io.bvh import write_bvh
        from .kinematics import fit_kinematics
        fit = fit_kinematics(world, sk)
        files["bvh"] = write_bvh(out / f"{stem}.bvh", fit, fps, floor=True)
    if "trc" in motion or "c3d" in motion:
        floor = _on_floor(world, lifted, sk)
        if "trc" in motion:
            from .io.trc import write_trc
            files["trc"] = write_trc(out / f"{stem}.trc", floor, sk.joints, fps)
        if "c3d" in motion:
            from .io.c3d import write_c3d
            files["c3d"] = write_c3d(out / f"{stem}.c3d", floor, sk.joints, fps)
    if "angles" in formats:
        from .angles import joint_angles
        P = np.array(world, dtype=np.float64)
        P[~lifted] = np.nan
        files["angles"] = write_angles_csv(out / f"{stem}_angles.csv", joint_angles(P, sk), fps, status)
    if "html" in formats:
        from .viewer import write_viewer
        files["viewer"] = write_viewer(out / f"{stem}_viewer.html", world, sk, fps=fps, title=stem,
                                       frame_names=[f"{n}: {s}" for n, s in zip(names, status_out)] if photos
                                       else status_out)
    return files, notes, fit


def write_angles_csv(path: str | os.PathLike, angles: dict[str, np.ndarray], fps: float, status=None,
                     decimals: int = 2) -> Path:
    """Write ``angles`` (:func:`monocap.angles.joint_angles` of T frames) as CSV, atomically.

    Columns ``frame, time_s, status, <angle>_deg ...`` (:data:`ANGLE_NAMES`); frame from 0 at
    ``time_s = frame / fps``; NaN angles are empty cells.  ``status``: T strings (e.g. ``ok``, why a
    frame was not lifted), written so that no spreadsheet evaluates them; default ``ok``.
    """
    from .angles import ANGLE_NAMES
    A = np.stack([np.asarray(angles[n], dtype=np.float64) for n in ANGLE_NAMES], -1)
    if A.ndim != 2:
        raise InputError(f"write_angles_csv: angles must be one value per frame, got shape {A.shape[:-1]}")
    T = len(A)
    status = ["ok"] * T if status is None else [str(s) for s in status]
    if len(status) != T:
        raise InputError(f"write_angles_csv: {T} frames of angles but {len(status)} statuses")
    cells = np.where(np.isfinite(A), np.char.mod(f"%.{decimals}f", np.nan_to_num(A)), "")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame", "time_s", "status"] + [f"{n}_deg" for n in ANGLE_NAMES])
    for t in range(T):
        w.writerow([t, f"{t / fps:.6f}", csv_text(status[t]), *cells[t]])
    return atomic_write(Path(path), lambda fh: fh.write(buf.getvalue()), text=True)
