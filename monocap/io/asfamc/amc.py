"""Acclaim AMC (motion) file reader: joint positions of an :class:`~.model.AsfSkeleton` by forward
kinematics (:func:`read_amc`), and :func:`read_asfamc` for an ASF and an AMC file together."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from monocap.io.motion import Motion

from .asf import read_asf, read_lines
from .model import AsfSkeleton, asf_fk

__all__ = ["read_amc", "read_asfamc"]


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
    lines = read_lines(path, "AMC")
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
    poses = asf_fk(asf, values, columns, to_rad) * scale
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
