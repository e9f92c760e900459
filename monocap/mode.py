"""Sequence or photos (``monocap lift --mode auto|sequence|photos``): whether the frames of an input
are one motion, tracked by the detector and refined over time, or unrelated photos, each detected
and lifted on its own (:func:`choose_mode`)."""
from __future__ import annotations

from pathlib import Path

from .errors import InputError

__all__ = ["choose_mode"]


def _numbered(names) -> bool:
    """True when every name is one common prefix + a frame number (``frame_0001.png``, ``000123.jpg``)."""
    import re
    found = [re.fullmatch(r"(.*?)(\d+)", Path(n).stem) for n in names]
    parts = [p for p in found if p is not None]
    return bool(parts) and len(parts) == len(found) and len({p.group(1) for p in parts}) == 1 and \
        len({int(p.group(2)) for p in parts}) == len(parts)


def _sample_sizes(files, n: int = 5) -> set:
    """The distinct image sizes of up to ``n`` files spread over ``files`` (decoded with OpenCV)."""
    from .io.media import require_cv2
    cv2 = require_cv2()
    idx = sorted({round(i * (len(files) - 1) / max(n - 1, 1)) for i in range(min(n, len(files)))})
    sizes = set()
    for i in idx:
        img = cv2.imread(str(files[i]), cv2.IMREAD_UNCHANGED)
        if img is not None:
            sizes.add(img.shape[:2])
    return sizes


def choose_mode(kind: str, files=(), forced: str = "auto") -> tuple[str, str]:
    """``("sequence" | "photos", why)`` for an input of ``kind`` (``video``, ``keypoints``, ``image``,
    ``images`` = a folder, ``photos`` = image files given one by one).

    A sequence is tracked by the detector and refined over time; photos are detected and lifted one
    by one (no tracking, no smoothing across them).  A folder of images is a sequence when its files
    are numbered frames (one prefix + a number) of one size, else photos.  ``forced`` overrides.
    """
    if forced in ("sequence", "photos"):
        return forced, f"--mode {forced}"
    if forced != "auto":
        raise InputError(f"--mode must be auto, sequence or photos, got {forced!r}")
    if kind == "video":
        return "sequence", "a video"
    if kind == "keypoints":
        return "sequence", "a keypoint file: its frames are taken as one sequence (--mode photos for unrelated images)"
    if kind == "image":
        return "photos", "one image"
    if kind == "photos":
        return "photos", f"{len(files)} image files given one by one"
    if not _numbered([f.name for f in files]):
        return "photos", "a folder of images whose names are not numbered frames (--mode sequence to track them)"
    sizes = _sample_sizes(files)
    if len(sizes) > 1:
        return "photos", "a folder of numbered images of different sizes, so not frames of one video"
    return "sequence", "a folder of numbered frames of one size (--mode photos if they are unrelated photos)"
