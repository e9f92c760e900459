"""Side-by-side rendering: the frame with its 2D keypoints | the lifted 3D skeleton (OpenCV).

Writes an MP4 (``mp4v``) for sequences, a PNG for one frame, or a GIF (Pillow) on request.  The
3D panel is an orthographic view from the camera's side, turned by ``azimuth_deg`` about the
vertical so depth is visible.  Needs OpenCV (the ``detect`` extra).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Iterable

import numpy as np

from .io.atomic import _default_mode, atomic_write
from .io.media import require_cv2
from .skeleton import Skeleton

__all__ = ["render_sequence"]

_LEFT, _RIGHT, _MID = (191, 95, 31), (45, 50, 200), (60, 60, 60)     # BGR
_PANEL = 480


def _colour(sk: Skeleton, j: int):
    return _LEFT if j in sk.left else (_RIGHT if j in sk.right else _MID)


def _draw_skeleton(cv2, img, P2, vis, sk: Skeleton, thick: int):
    for j, p in enumerate(sk.parents):
        if p >= 0 and vis[j] and vis[p]:
            cv2.line(img, tuple(int(v) for v in P2[p]), tuple(int(v) for v in P2[j]), _colour(sk, j), thick, cv2.LINE_AA)
    for j in range(len(P2)):
        if vis[j]:
            cv2.circle(img, tuple(int(v) for v in P2[j]), thick + 1, _colour(sk, j), -1, cv2.LINE_AA)


def _panel_3d(cv2, X, sk: Skeleton, extent: float, azimuth_deg: float, label: str):
    """``X (J, 3)`` root-relative, camera axes (x right, y down, z away)."""
    img = np.full((_PANEL, _PANEL, 3), 255, np.uint8)
    a = np.deg2rad(azimuth_deg)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    Y = X @ R.T
    s = 0.8 * _PANEL / max(extent, 1e-6)
    P2 = Y[:, :2] * s + _PANEL / 2
    vis = np.isfinite(P2).all(-1)
    P2 = np.nan_to_num(P2)
    cv2.line(img, (0, int(_PANEL * 0.92)), (_PANEL, int(_PANEL * 0.92)), (225, 225, 225), 1)
    _draw_skeleton(cv2, img, P2, vis, sk, 3)
    cv2.putText(img, label, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (80, 80, 80), 1, cv2.LINE_AA)
    return img


def render_sequence(path: str | Path, frames: Iterable[np.ndarray | None], keypoints_2d: np.ndarray,
                    confidence: np.ndarray, skeleton_2d: Skeleton, poses_3d: np.ndarray, skeleton_3d: Skeleton,
                    *, fps: float = 30.0, status: list[str] | None = None, azimuth_deg: float = 30.0,
                    image_size: tuple[int, int] | None = None) -> Path:
    """Render ``T`` frames (images or ``None`` for a blank panel) to ``path`` (.mp4, .png or .gif).

    ``poses_3d`` ``(T, J, 3)`` are root-relative camera-frame poses (y down); NaN = not lifted.
    """
    cv2 = require_cv2()
    path = Path(path)
    T = len(keypoints_2d)
    P3 = np.asarray(poses_3d, dtype=np.float64)
    ext = np.nanmax(np.nanmax(P3, 1) - np.nanmin(P3, 1)) * 1.3 if np.isfinite(P3).any() else 2.0
    if image_size is None:
        v = keypoints_2d[confidence > 0]
        w = int(np.ceil(v[:, 0].max() * 1.1)) if len(v) else 640
        h = int(np.ceil(v[:, 1].max() * 1.1)) if len(v) else 480
        image_size = (max(w, 64), max(h, 64))
    out_frames = []
    writer = None
    suffix = path.suffix.lower()
    tmp = None
    try:
        for t, img in zip(range(T), frames):
            if img is None:
                left = np.full((image_size[1], image_size[0], 3), 235, np.uint8)
            else:
                left = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
            k = _PANEL / left.shape[0]
            left = cv2.resize(left, (max(int(round(left.shape[1] * k)), 1), _PANEL), interpolation=cv2.INTER_AREA)
            _draw_skeleton(cv2, left, keypoints_2d[t] * k, confidence[t] > 0, skeleton_2d, 2)
            st = status[t] if status else ""
            if st and st != "ok":
                cv2.putText(left, st, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 200), 2, cv2.LINE_AA)
            right = _panel_3d(cv2, P3[t], skeleton_3d, ext, azimuth_deg, f"3D  frame {t + 1}/{T}")
            canvas = np.concatenate([left, right], 1)
            if suffix == ".mp4":
                if writer is None:
                    fd, tmp = tempfile.mkstemp(suffix=".mp4", dir=path.parent, prefix=f".{path.stem}.")
                    os.close(fd)
                    h, w = canvas.shape[:2]
                    writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), float(fps or 30.0), (w, h))
                    if not writer.isOpened():
                        raise OSError(f"cannot open an MP4 writer for {path}")
                    size = (w, h)
                writer.write(canvas if canvas.shape[1::-1] == size else cv2.resize(canvas, size))
            else:
                out_frames.append(canvas)
        if suffix == ".mp4":
            if writer is None:
                raise ValueError("render: no frames")
            writer.release()
            writer = None
            with open(tmp, "rb") as fh:        # on disk before the rename, as atomic_write does
                os.fsync(fh.fileno())
            # mkstemp makes the file 0600; give the video what every other output gets (atomic_write)
            os.chmod(tmp, _default_mode(path))
            os.replace(tmp, path)
            tmp = None
        elif suffix == ".png":
            ok, buf = cv2.imencode(".png", out_frames[0])
            atomic_write(path, lambda fh: fh.write(buf.tobytes()))
        elif suffix == ".gif":
            try:
                from PIL import Image
            except ImportError:
                raise ValueError("GIF output needs Pillow (pip install pillow); use .mp4") from None
            ims = [Image.fromarray(cv2.cvtColor(f, cv2.COLOR_BGR2RGB)) for f in out_frames]
            atomic_write(path, lambda fh: ims[0].save(fh, format="GIF", save_all=True, append_images=ims[1:],
                                                      duration=int(1000 / (fps or 10)), loop=0))
        else:
            raise ValueError(f"render: unsupported output {suffix!r}; use .mp4, .png or .gif")
    finally:
        if writer is not None:
            writer.release()
        if tmp is not None and os.path.exists(tmp):
            os.remove(tmp)
    return path
