"""Side-by-side rendering: the frame with its 2D keypoints | the lifted 3D skeleton (OpenCV).

Writes a video for sequences, a PNG for one frame, or a GIF (Pillow) on request.  The 3D panel is
an orthographic view from the camera's side, turned by ``azimuth_deg`` about the vertical so depth
is visible.  Needs OpenCV (the ``detect`` extra).

Videos are H.264 in MP4 (``yuv420p``, even width and height, the index at the front:
``-movflags +faststart``), which every browser and player decodes, encoded by the ffmpeg that
``imageio-ffmpeg`` ships (the ``detect`` extra).  Only when that encoder is unavailable does the
render fall back, with a warning, to VP9 in WebM (the same ffmpeg without libx264; the file is then
``.webm``) or, without imageio-ffmpeg, to OpenCV's MPEG-4 part 2 (``mp4v``), which most browsers do
not play.  Like every other output the video goes to a temporary file next to the target and is
renamed over it when complete, with the permissions :func:`monocap.io.atomic.atomic_write` gives.
"""
from __future__ import annotations

import functools
import logging
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .io.atomic import _default_mode, _fsync_dir, atomic_write
from .io.media import require_cv2
from .skeleton import Skeleton

__all__ = ["render_sequence", "video_encoder"]

log = logging.getLogger(__name__)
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


@functools.lru_cache(maxsize=1)
def video_encoder() -> str | None:
    """The video encoder the render uses: ``"libx264"`` (H.264 MP4), ``"libvpx-vp9"`` (VP9 WebM,
    when this ffmpeg lacks libx264) or None (no imageio-ffmpeg / no usable ffmpeg: OpenCV's mp4v)."""
    try:
        import imageio_ffmpeg
        exe = imageio_ffmpeg.get_ffmpeg_exe()
        out = subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True, text=True, timeout=30).stdout
    except (ImportError, RuntimeError, OSError, subprocess.SubprocessError):
        return None
    names = {line.split()[1] for line in out.splitlines() if len(line.split()) > 1 and line.startswith(" V")}
    return next((e for e in ("libx264", "libvpx-vp9") if e in names), None)


class _Video:
    """A video written to a hidden temporary file next to ``path`` and renamed over it by
    :meth:`commit` (see the module doc for the encoder); ``path`` is the file it becomes."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float, cv2):
        self.size, self.cv2 = size, cv2
        self.encoder = video_encoder()
        if self.encoder == "libvpx-vp9":
            path = path.with_suffix(".webm")
            log.warning(f"render: this ffmpeg ({_ffmpeg_exe()}) has no H.264 encoder (libx264); writing VP9 WebM "
                        f"{path.name} instead (plays in Chrome and Firefox, not in Safari)")
        elif self.encoder is None:
            log.warning("render: no imageio-ffmpeg, so no H.264 encoder; writing the video with OpenCV's MPEG-4 "
                        "part 2 (mp4v), which most web browsers do not play (pip install imageio-ffmpeg)")
        self.path = path
        self.writer: Any = None         # a cv2.VideoWriter or an imageio-ffmpeg frame generator
        self.tmp: str | None
        fd, self.tmp = tempfile.mkstemp(suffix=path.suffix, dir=path.parent, prefix=f".{path.stem}.")
        os.close(fd)
        try:
            self._open(size, fps)
        except BaseException:
            self.abort()
            raise

    def _open(self, size, fps) -> None:
        w, h = size
        if self.encoder is None:
            self.writer = self.cv2.VideoWriter(self.tmp, self.cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
            if not self.writer.isOpened():
                raise OSError(f"cannot open an MP4 writer for {self.path}")
            return
        import imageio_ffmpeg
        params = (["-crf", "20", "-preset", "medium", "-movflags", "+faststart"] if self.encoder == "libx264" else
                  ["-crf", "32", "-b:v", "0", "-row-mt", "1"])
        # macro_block_size 1: the frames are already of even size, and imageio-ffmpeg would otherwise
        # rescale them to multiples of 16
        self.writer = imageio_ffmpeg.write_frames(self.tmp, (w, h), pix_fmt_in="bgr24", pix_fmt_out="yuv420p",
                                                  fps=float(fps), codec=self.encoder, quality=None,
                                                  macro_block_size=1, ffmpeg_log_level="error", output_params=params)
        self.writer.send(None)

    def write(self, bgr: np.ndarray) -> None:
        if bgr.shape[1::-1] != self.size:
            bgr = self.cv2.resize(bgr, self.size)
        if self.encoder is None:
            self.writer.write(bgr)
        else:
            self.writer.send(np.ascontiguousarray(bgr))

    def _close(self) -> None:
        w, self.writer = self.writer, None
        if w is not None:
            w.release() if self.encoder is None else w.close()

    def commit(self) -> Path:
        self._close()
        tmp = self.tmp
        assert tmp is not None, "_Video.commit after commit or abort"
        with open(tmp, "rb") as fh:             # on disk before the rename, as atomic_write does
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600; give the video what every other output gets (atomic_write)
        os.chmod(tmp, _default_mode(self.path))
        os.replace(tmp, self.path)
        self.tmp = None
        _fsync_dir(self.path.parent)
        return self.path

    def abort(self) -> None:
        try:
            self._close()
        except Exception:       # the encoder died already: the temporary file goes all the same
            pass
        if self.tmp is not None and os.path.exists(self.tmp):
            os.remove(self.tmp)
        self.tmp = None


def _ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:       # pragma: no cover - only for the message
        return "ffmpeg"


def _even(img: np.ndarray) -> np.ndarray:
    """``img`` padded by one white row / column where its height / width is odd (yuv420p needs even)."""
    h, w = img.shape[:2]
    if h % 2 or w % 2:
        img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), constant_values=255)
    return img


def render_sequence(path: str | Path, frames: Iterable[np.ndarray | None], keypoints_2d: np.ndarray,
                    confidence: np.ndarray, skeleton_2d: Skeleton, poses_3d: np.ndarray, skeleton_3d: Skeleton,
                    *, fps: float = 30.0, status: list[str] | None = None, azimuth_deg: float = 30.0,
                    image_size: tuple[int, int] | None = None) -> Path:
    """Render ``T`` frames (images or ``None`` for a blank panel) to ``path`` (.mp4, .png or .gif).

    ``poses_3d`` ``(T, J, 3)`` are root-relative camera-frame poses (y down); NaN = not lifted.
    Returns the file written: ``path``, or its ``.webm`` twin when the video fell back to VP9.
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
    video = None
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".png", ".gif"):
        raise ValueError(f"render: unsupported output {suffix!r}; use .mp4, .png or .gif")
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
                canvas = _even(canvas)
                if video is None:
                    video = _Video(path, canvas.shape[1::-1], float(fps or 30.0), cv2)
                video.write(canvas)
            else:
                out_frames.append(canvas)
        if suffix == ".mp4":
            if video is None:
                raise ValueError("render: no frames")
            path = video.commit()
            video = None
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
    finally:
        if video is not None:
            video.abort()
    return path
