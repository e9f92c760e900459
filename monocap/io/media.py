"""Frames from an image, a folder of images or a video file (OpenCV, from the ``detect`` extra).

:func:`open_frames` returns a :class:`FrameSource`; iterating it yields :class:`Frame` objects.  A
frame that cannot be decoded (a corrupt file in a folder, a broken packet in a video) comes out
with ``image=None`` and the reason in ``error``, so a long run reports it and goes on.
"""
from __future__ import annotations

import sys

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import InputError

__all__ = ["Frame", "FrameSource", "open_frames", "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS", "require_cv2"]

IMAGE_EXTENSIONS = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}
VIDEO_EXTENSIONS = {".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv", ".gif"}


def require_cv2():
    try:
        import cv2
    except ImportError:
        if sys.version_info >= (3, 13):     # the detect extra's OpenCV comes with mediapipe, which has no wheel here
            raise InputError(f"reading images and videos needs OpenCV, which monocap gets with MediaPipe, and "
                             f"MediaPipe has no wheel for Python {sys.version_info.major}.{sys.version_info.minor}: "
                             f"give a keypoint file instead (OpenPose / COCO JSON, monocap .npz), or use Python "
                             f"3.10-3.12 with pip install 'monocap[detect]'") from None
        raise InputError("reading images and videos needs OpenCV: pip install 'monocap[detect]'") from None
    return cv2


@dataclass
class Frame:
    index: int
    name: str
    image: np.ndarray | None      # (H, W, 3) uint8 RGB, None when it could not be read
    error: str | None = None


class FrameSource:
    """Frames of one input.  ``kind`` is ``image``, ``images`` or ``video``; ``fps`` is the video's rate
    (or None); ``size`` is ``(width, height)`` of the first readable frame."""

    def __init__(self, path: Path, kind: str, files: list[Path] | None = None):
        self.path, self.kind, self.files = path, kind, files or []
        self.cv2 = require_cv2()
        self.fps: float | None = None
        self.size: tuple[int, int] | None = None
        self._count = len(self.files)
        if kind == "video":
            cap = self.cv2.VideoCapture(str(path))
            if not cap.isOpened():
                raise InputError(f"{path}: cannot open the video (corrupt file or unsupported codec)")
            fps = cap.get(self.cv2.CAP_PROP_FPS)
            self.fps = float(fps) if fps and np.isfinite(fps) and fps > 0 else None
            self._count = max(int(cap.get(self.cv2.CAP_PROP_FRAME_COUNT)), 0)
            ok, img = cap.read()
            cap.release()
            if not ok:
                raise InputError(f"{path}: no frame could be decoded (corrupt or empty video)")
            self.size = (img.shape[1], img.shape[0])

    def __len__(self) -> int:
        """Number of frames (for a video: the container's count, which may be an estimate)."""
        return self._count

    def _read_image(self, f: Path) -> tuple[np.ndarray | None, str | None]:
        img = self.cv2.imread(str(f), self.cv2.IMREAD_COLOR)
        if img is None:
            return None, "cannot decode the image (corrupt or not an image)"
        return self.cv2.cvtColor(img, self.cv2.COLOR_BGR2RGB), None

    def __iter__(self) -> Iterator[Frame]:
        if self.kind != "video":
            for k, f in enumerate(self.files):
                img, err = self._read_image(f)
                if img is not None and self.size is None:
                    self.size = (img.shape[1], img.shape[0])
                yield Frame(k, f.name, img, err)
            return
        cap = self.cv2.VideoCapture(str(self.path))
        k, fails = 0, 0
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    # a broken packet mid-file: try to step over it, give up after a few in a row
                    if self._count and k < self._count and fails < 5:
                        fails += 1
                        yield Frame(k, f"{k:06d}", None, "frame could not be decoded")
                        k += 1
                        continue
                    break
                fails = 0
                yield Frame(k, f"{k:06d}", self.cv2.cvtColor(img, self.cv2.COLOR_BGR2RGB))
                k += 1
        finally:
            cap.release()


def open_frames(path: str | Path) -> FrameSource:
    """An image file, a folder of images (sorted by name) or a video file."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS)
        if not files:
            raise InputError(f"{path}: no images ({', '.join(sorted(IMAGE_EXTENSIONS))}) in the folder")
        return FrameSource(path, "images", files)
    ext = path.suffix.lower()
    if ext in IMAGE_EXTENSIONS:
        return FrameSource(path, "image", [path])
    if ext in VIDEO_EXTENSIONS:
        return FrameSource(path, "video")
    raise InputError(f"{path}: unsupported file type {ext or '(none)'!r}; give an image "
                     f"({', '.join(sorted(IMAGE_EXTENSIONS))}), a video ({', '.join(sorted(VIDEO_EXTENSIONS))}), "
                     f"a folder of images, a keypoint file (OpenPose/COCO .json) or a monocap .npz")
