"""End-to-end speed of ``monocap lift`` on a 640x480 video, each stage timed on its own.

Two clips are written to a temporary folder and lifted with the default pipeline (BlazePose full
with tracking, RepNet, temporal refinement, every export, the side-by-side MP4):

* ``photo``: the embedded public-domain test photo (``--photo``, default tests/data/astronaut_256.jpg, NASA) moved
  across a 640x480 canvas with a slow pan and zoom, ``--frames`` frames at 30 fps: a real person,
  synthetic camera motion, so the detector's tracking path is exercised;
* ``lsp`` (only with ../shared/data/lsp): ``--frames`` different LSP photos, each letterboxed into
  640x480: a new person every frame, the worst case for the tracker (re-detection each frame).
  Nothing of LSP is written outside the temporary folder.

    monocap bench video [--frames 300] [--no-render] [--photo FILE]
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, count
from ..errors import InputError
from .common import add_photo_option, command_line, print_preamble, print_table, read_photo

def _photo_clip(path: Path, photo: Path, frames: int, fps: float = 30.0) -> Path:
    import cv2
    src = read_photo(photo)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (640, 480))
    for t in range(frames):
        ph = 2 * np.pi * t / max(frames, 1)
        size = int(300 + 60 * np.sin(ph))
        img = cv2.resize(src, (size, size))
        canvas = np.full((480, 640, 3), 200, np.uint8)
        x0 = int(170 + 120 * np.sin(ph * 2)) 
        y0 = int((480 - size) / 2 + 30 * np.cos(ph))
        x1, y1 = max(x0, 0), max(y0, 0)
        x2, y2 = min(x0 + size, 640), min(y0 + size, 480)
        canvas[y1:y2, x1:x2] = img[y1 - y0:y2 - y0, x1 - x0:x2 - x0]
        w.write(canvas)
    w.release()
    return path


def _lsp_clip(path: Path, frames: int, fps: float = 30.0) -> Path | None:
    import cv2
    from ..io.paths import shared_data_dir
    root = shared_data_dir()
    d = None if root is None else root / "lsp" / "images"
    if d is None or not d.is_dir():
        return None
    files = sorted(d.glob("*.jpg"))[:frames]
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (640, 480))
    for f in files:
        img = cv2.imread(str(f))
        if img is None:
            raise InputError(f"{f}: cannot be read as an image (bench video's LSP clip)")
        k = min(640 / img.shape[1], 480 / img.shape[0])
        img = cv2.resize(img, (int(img.shape[1] * k), int(img.shape[0] * k)))
        canvas = np.zeros((480, 640, 3), np.uint8)
        y0, x0 = (480 - img.shape[0]) // 2, (640 - img.shape[1]) // 2
        canvas[y0:y0 + img.shape[0], x0:x0 + img.shape[1]] = img
        w.write(canvas)
    w.release()
    return path


def build_parser() -> OneLineParser:
    """The options of ``monocap bench video``."""
    ap = OneLineParser(prog="monocap bench video", description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=count, default=300)
    ap.add_argument("--no-render", action="store_true", help="skip the MP4 render stage")
    add_photo_option(ap)
    return ap


def run(argv: list[str] | None = None) -> int:
    from ..pipeline import run_lift
    ap = build_parser()
    args = ap.parse_args(argv)
    cmd = command_line("video", argv)
    print_preamble("monocap bench video", cmd)
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        clips = {"photo (pan/zoom, tracking)": _photo_clip(tmp / "photo.mp4", args.photo, args.frames),
                 "lsp (new person every frame)": _lsp_clip(tmp / "lsp.mp4", args.frames)}
        for label, clip in clips.items():
            if clip is None:
                print(f"{label}: skipped (no ../shared/data/lsp)")
                continue
            t0 = time.perf_counter()
            rep = run_lift(clip, tmp / (clip.stem + "_out"), render="none" if args.no_render else "auto",
                           progress=False)
            wall = time.perf_counter() - t0
            ts, T = rep["timings_s"], rep["frames"]
            fr = lambda k: T / ts[k] if ts.get(k) else float("nan")   # noqa: E731
            rows.append([label, T, rep["lifted"], fr("detect_s"), fr("lift_s"), fr("refine_s"), fr("export_s"),
                         fr("render_s"), T / wall])
    print_table("640x480 video, frames per second by stage (lift includes loading the model)",
                ["clip", "frames", "lifted", "detect", "lift", "refine", "export", "render", "end to end"], rows)
    return 0
