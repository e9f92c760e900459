"""Shared benchmark pieces: data loading per PROTOCOLS.md, a parallel runner, the parser, preamble and
table printing of every benchmark."""
from __future__ import annotations

import multiprocessing
import os
import platform
import shlex
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from ..io.paths import shared_data_dir
from ..methods.base import single_thread_environment
from ..skeleton import convert
from .table import Table

__all__ = ["Sequence3D", "cmu_walk35", "cmu_jump_13_11", "h36m_test_sequences", "parallel_map", "print_table",
           "print_runtime", "group_mean", "machine_line", "require_data", "command_line", "print_preamble",
           "add_photo_option", "read_photo", "DEFAULT_PHOTO",
           "pick", "parse_with_conditions", "subject_walks"]


@dataclass
class Sequence3D:
    """A ground-truth 3D sequence ``poses`` (T, 17, 3) metres h36m17, Y-up world unless ``up_axis`` says."""

    name: str
    group: str
    poses: np.ndarray
    up_axis: str = "y"
    cameras: tuple = ()        # real cameras (Human3.6M) to project through, else simulated


def require_data(sub: str) -> Path:
    """The shared data folder ``sub``; without it, one line ``monocap bench: error: ...`` and exit 2."""
    root = shared_data_dir()
    if root is None or not (root / sub).exists():
        print(f"monocap bench: error: benchmark data not found: {sub!r} under the shared data folder "
              f"(set MONOCAP_DATA to the folder that holds cmu/ and h36m/)", file=sys.stderr)
        raise SystemExit(2)
    return root / sub


def cmu_walk35() -> list[Sequence3D]:
    """All subject-35 walks in cmu/bvh (23 trials), 120 -> 30 Hz, h36m17 (PROTOCOLS.md)."""
    from ..io.bvh import read_bvh
    d = require_data("cmu/bvh")
    out = []
    for f in sorted(d.glob("35_*.bvh")):
        mo = read_bvh(f).resample(30.0).convert("h36m17")
        out.append(Sequence3D(f.stem, "walk35", mo.poses_3d))
    return out


def subject_walks() -> dict[str, dict[str, np.ndarray]]:
    """``{subject: {trial: (T, 17, 3)}}`` of every walk in cmu/bvh, 30 Hz, h36m17, metres, Y up."""
    from ..io.bvh import read_bvh
    d = require_data("cmu/bvh")
    out: dict[str, dict[str, np.ndarray]] = {}
    for f in sorted(d.glob("*_*.bvh")):
        out.setdefault(f.stem.split("_")[0], {})[f.stem] = read_bvh(f).resample(30.0).convert("h36m17").poses_3d
    return out


def cmu_jump_13_11() -> list[Sequence3D]:
    """CMU 13_11 (forward jump) = cmu/positions/train/jumping/jumping_1.npz, 30 Hz, h36m17."""
    f = require_data("cmu/positions/train/jumping/jumping_1.npz")
    z = np.load(f)
    P = convert(z["positions"].astype(np.float64)[::4], "cmu38", "h36m17")[0]
    return [Sequence3D("13_11", "jump", P)]


H36M_TABLE_ACTIONS = {"walk": "Walking", "dir.": "Directions", "pose": "Posing", "photo": "Photo"}


def h36m_test_sequences(actions: dict[str, str] = H36M_TABLE_ACTIONS) -> list[Sequence3D]:
    """S9/S11 sequences of the given actions with their 4 real cameras (Z-up world, metres)."""
    from ..io.videopose3d import h36m_sequences, load_h36m_3d, load_h36m_cameras
    d = require_data("h36m")
    data = load_h36m_3d(d / "data_3d_h36m.npz")
    cams = load_h36m_cameras(d / "cameras.h5")
    out = []
    for col, action in actions.items():
        for subj, name, poses in h36m_sequences(data, ["S9", "S11"], [action]):
            P = convert(poses, "h36m32", "h36m17")[0]
            out.append(Sequence3D(f"{subj}/{name}", f"h36m {col}", P, up_axis="z",
                                  cameras=tuple(cams[subj][k] for k in range(4))))
    return out


def _call(args):
    fn, item = args
    return fn(item)


def parallel_map(fn: Callable, items: Sequence, workers: int | None = None, progress: str | None = None) -> list:
    """``[fn(x) for x in items]`` on a process pool (``workers`` defaults to the CPU count),
    printing progress to stderr."""
    workers = workers or os.cpu_count() or 1
    out = []
    if workers <= 1 or len(items) <= 1:
        it: Iterable = map(fn, items)
    else:
        # spawned workers with one BLAS thread each: the pool already uses every core
        with single_thread_environment():
            ex = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            ex.submit(int, 0).result()      # start the workers while the variables are set
        it = ex.map(_call, [(fn, x) for x in items], chunksize=max(1, len(items) // (8 * workers)))
    for k, r in enumerate(it, 1):
        out.append(r)
        if progress:
            print(f"\r{progress}: {k}/{len(items)}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    if workers > 1 and len(items) > 1:
        ex.shutdown()
    return out


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence], file=None) -> str:
    """Print ``rows`` of values as a :class:`~monocap.bench.table.Table` (GitHub markdown under
    ``### title``; floats with two decimals, NaN ``-``); returns the table's text."""
    return Table.of(title, header, rows).print(file)


def command_line(name: str, argv: Sequence[str] | None) -> str:
    """``monocap bench NAME ARGS``: the command that reruns a benchmark (``argv`` None: ``sys.argv[3:]``)."""
    args = sys.argv[3:] if argv is None else argv
    return (f"monocap bench {name} " + " ".join(shlex.quote(a) for a in args)).strip()


def print_preamble(title: str, command: str, seeds: str | None = None, after: Sequence[str] = ()) -> None:
    """The lines a benchmark prints before its tables: ``# title``, the command, the seeds, the
    machine (:func:`machine_line`) and ``after``; ``monocap bench all`` reads them back."""
    lines = [f"command: `{command}`"] + ([f"seeds: {seeds}"] if seeds is not None else []) + [machine_line(), *after]
    print(f"# {title}\n\n" + "  \n".join(lines) + "\n", flush=True)


def group_mean(results: Sequence[dict], label: str, cond: str, group: str) -> float:
    """Mean error of method ``label`` over the runs of one condition and column (NaN if none)."""
    sel = [r[label][0] for r in results if r.get("cond") == cond and r["group"] == group]
    return float(np.mean(sel)) if sel else float("nan")


def print_runtime(results: Sequence[dict], labels: Iterable[str], wall_s: float) -> None:
    """Runtime table of benchmark ``results`` (each ``{label: (error, seconds), "frames": T,
    "cond": ...}``), over the clean runs when there are any."""
    sel = [r for r in results if r.get("cond") == "clean"] or list(results)
    rows = []
    for label in labels:
        dts = np.array([r[label][1] for r in sel])
        frames = np.array([r["frames"] for r in sel])
        rows.append([label, float(dts.mean()), float(frames.sum() / dts.sum())])
    print_table("runtime", ["method", "s per sequence", "frames per s"], rows)
    print(f"mean frames per sequence: {np.mean([r['frames'] for r in results]):.0f}; "
          f"{len(results)} runs in {wall_s:.0f} s wall\n")


#: The embedded test photo (NASA, public domain) of a source checkout, relative to the current
#: folder: the default of ``--photo`` of ``bench video`` and ``bench batch``.
DEFAULT_PHOTO = Path("tests") / "data" / "astronaut_256.jpg"


def add_photo_option(ap) -> None:
    """``--photo FILE``: the photo the video benchmarks make their clips from."""
    ap.add_argument("--photo", type=Path, default=DEFAULT_PHOTO, help="photo of one person to make the clips from "
                    f"(default {DEFAULT_PHOTO}, the test photo of a source checkout, relative to the current folder)")


def read_photo(path: Path) -> np.ndarray:
    """The ``--photo`` image (BGR ``(H, W, 3)`` uint8); a clear one-line exit when it cannot be read."""
    import cv2
    img = cv2.imread(str(path))
    if img is None:
        raise SystemExit(f"monocap bench: error: {path}: cannot read the photo (--photo FILE; the default "
                         f"{DEFAULT_PHOTO} is relative to the current folder: run from a source checkout)")
    return img


def machine_line() -> str:
    try:
        import scipy
        sp = f", scipy {scipy.__version__}"
    except ImportError:         # pragma: no cover - scipy is a dependency
        sp = ""
    return (f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, numpy {np.__version__}{sp}").replace("  ", " ")


def pick(ap, spec: str | None, known, what: str, *, exact: bool = True) -> list[str]:
    """The comma list ``spec`` of a benchmark option checked against ``known`` (labels in their
    order): ``exact`` names (conditions), else every label containing one of the substrings (rows);
    ``None`` / empty = all.  An unknown name or a substring that matches nothing is a one-line
    ``ap.error``."""
    known = list(known)
    keys = [k.strip() for k in (spec or "").split(",") if k.strip()]
    if not keys:
        return known
    if exact:
        for k in keys:
            if k not in known:
                ap.error(f"unknown {what} {k!r}; choose from {', '.join(known)}")
        return keys
    out = [lab for lab in known if any(k in lab for k in keys)]
    if not out:
        ap.error(f"--{what} {spec!r} matches no row; rows: {'; '.join(known)}")
    return out


def parse_with_conditions(build_parser, argv: list[str] | None, conditions) -> tuple:
    """``(parser, args, conditions)`` of a benchmark whose ``--conditions`` pick from ``conditions``
    (:func:`pick`): the start every condition-sweeping benchmark shares."""
    ap = build_parser()
    args = ap.parse_args(argv)
    return ap, args, pick(ap, args.conditions, conditions, "condition")
