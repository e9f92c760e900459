"""Fixtures every test folder may use (pytest finds them here; nothing to import)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

PHOTO = Path(__file__).parent / "data" / "astronaut_256.jpg"


@pytest.fixture
def moving_clip():
    """``make(path, frames)``: an MP4 (mp4v, 10 fps, 320 x 256) of the embedded astronaut photo
    sliding 8 px a frame over a grey background; returns ``path`` (its folder made if needed)."""
    def make(path: Path, frames: int) -> Path:
        import cv2
        src = cv2.imread(str(PHOTO))
        path.parent.mkdir(parents=True, exist_ok=True)
        w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, (320, 256))
        for t in range(frames):
            canvas = np.full((256, 320, 3), 200, np.uint8)
            canvas[:, 8 * t:8 * t + 256] = src
            w.write(canvas)
        w.release()
        return path
    return make
