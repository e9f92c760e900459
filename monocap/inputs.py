"""The 2D of a ``monocap lift`` input: detected with BlazePose on every frame of an image, a folder
of images or a video (:func:`detect_frames`), or read from a keypoint file (:func:`read_input_keypoints`:
OpenPose / COCO JSON, monocap npz); :func:`open_input` decides which, and sequence or photos
(:func:`monocap.mode.choose_mode`)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.keypoints import Keypoints2D
from .mode import choose_mode

__all__ = ["detect_frames", "read_input_keypoints", "open_input"]

_KEYPOINT_SUFFIXES = {".json", ".npz"}


def _detect_one(det, fr):
    """coco17 points, confidence, the 33 raw landmarks, BlazePose's 33 world landmarks and an error
    message (or None) of one frame."""
    from .detect import blazepose_to_coco17
    p, c, r33, w33 = np.zeros((17, 2)), np.zeros(17), np.full((33, 3), np.nan), np.full((33, 3), np.nan)
    if fr.image is None:
        return p, c, r33, w33, fr.error or "unreadable"
    try:
        out = det(fr.image)
    except Exception as e:        # a detector failure on one frame must not stop the run
        return p, c, r33, w33, f"detector error: {e}"
    if out is None:
        return p, c, r33, w33, "no person detected"
    r33 = np.concatenate([out[0], out[1][:, None]], 1)
    w33 = np.array(getattr(det, "last_world", w33), dtype=np.float64)
    p, c = blazepose_to_coco17(out[0], out[1])
    return p, c, r33, w33, None if (c > 0).sum() >= 2 else "fewer than 2 confident joints"


def detect_frames(source, tracking: bool | None = None, progress: bool = True) -> tuple[Keypoints2D, float]:
    """BlazePose on every frame of a :class:`monocap.io.media.FrameSource`.

    Returns coco17 :class:`Keypoints2D` (failed frames have confidence 0 and a reason in ``failed``;
    ``raw`` = the 33 BlazePose landmarks) and the detection time in seconds.
    """
    from .detect import BlazePoseDetector, detector_available, missing_mediapipe_message
    if not detector_available():        # before the progress bar: the error is the only line
        raise InputError(missing_mediapipe_message())
    tracking = source.kind != "image" if tracking is None else tracking
    P, C, names, failed, raw33, world33, sizes = [], [], [], {}, [], [], set()
    try:
        from tqdm import tqdm
        bar = tqdm(total=len(source) or None, desc="detecting 2D", unit="frame", disable=not progress, file=sys.stderr)
    except ImportError:     # pragma: no cover - tqdm is a dependency
        bar = None
    t0 = time.perf_counter()
    interrupted = None
    with BlazePoseDetector(tracking=tracking) as det:
        try:
            for fr in source:
                p, c, r33, w33, err = _detect_one(det, fr)
                if err:
                    failed[fr.index] = err
                if fr.image is not None:
                    sizes.add(fr.image.shape[:2])
                names.append(fr.name)
                P.append(p)
                C.append(c)
                raw33.append(r33)
                world33.append(w33)
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt:     # keep what was detected: those frames are lifted and written
            n = min(len(P), len(C), len(names), len(raw33), len(world33))
            P, C, names, raw33, world33 = P[:n], C[:n], names[:n], raw33[:n], world33[:n]
            failed = {k: v for k, v in failed.items() if k < n}
            interrupted = n
    if bar is not None:
        bar.close()
    kp = Keypoints2D(np.array(P).reshape(-1, 17, 2), np.array(C).reshape(-1, 17), names, failed, str(source.path),
                     "blazepose33")
    kp.raw = np.array(raw33).reshape(-1, 33, 3)
    kp.world = np.array(world33).reshape(-1, 33, 3)
    kp.interrupted = interrupted
    kp.image_sizes = sorted(sizes)
    return kp, time.perf_counter() - t0


def read_input_keypoints(path: Path) -> Keypoints2D:
    """A keypoint file: OpenPose JSON (file or folder), COCO results JSON or a monocap npz."""
    from .io.keypoints import read_keypoint_file
    if path.suffix.lower() == ".npz":
        from .io.npz import load_monocap_npz
        d = load_monocap_npz(path)
        if d["keypoints_2d"] is None:
            raise InputError(f"{path}: no 'keypoints_2d' to lift")
        W = d["keypoints_2d"]
        C = d["confidence"] if d["confidence"] is not None else np.ones(W.shape[:2])
        kp = Keypoints2D(W, C, [f"{t:06d}" for t in range(len(W))], {}, str(path), d["skeleton"].name,
                         skeleton=d["skeleton"].name, fps=d["fps"])
        world = d.get("detections_blazepose33_world")      # a lift's <stem>_2d.npz: the detector's own 3D too
        if world is not None and np.shape(world) == (len(W), 33, 3):
            kp.world = np.asarray(world, dtype=np.float64)
        return kp
    return read_keypoint_file(path)


def open_input(inputs: list[Path], mode: str, tracking, progress: bool):
    """Read or detect the 2D of ``inputs``: ``(kp, kind, frame source or None, detect seconds, mode, why)``."""
    from .io.media import IMAGE_EXTENSIONS, FrameSource, open_frames
    if len(inputs) > 1:
        bad = [str(p) for p in inputs if not (p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS)]
        if bad:
            raise InputError(f"several inputs must all be image files; not one: {bad[0]}"
                             + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""))
        src = FrameSource(inputs[0].parent, "images", list(inputs))
        kind = "photos"
    else:
        inp = inputs[0]
        is_keypoints = (inp.is_file() and inp.suffix.lower() in _KEYPOINT_SUFFIXES) or (
            inp.is_dir() and any(inp.glob("*.json")) and not any(p.suffix.lower() in {".jpg", ".png", ".jpeg"}
                                                                 for p in inp.iterdir()))
        if is_keypoints:
            mode, why = choose_mode("keypoints", forced=mode)
            return read_input_keypoints(inp), "keypoints", None, None, mode, why
        src = open_frames(inp)
        kind = src.kind
    mode, why = choose_mode(kind, getattr(src, "files", []), mode)
    if tracking is None:
        tracking = mode == "sequence"
    kp, dt = detect_frames(src, tracking=tracking, progress=progress)
    if mode == "sequence" and why.startswith("a folder") and len(kp.image_sizes or ()) > 1:
        mode, why = "photos", "a folder of numbered images of different sizes, so not frames of one video"
    return kp, kind, src, dt, mode, why
