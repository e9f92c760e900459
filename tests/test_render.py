"""The rendered video (monocap.render): H.264 MP4 through imageio-ffmpeg, the fallbacks, atomic writes."""
import logging
import os

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2", reason="rendering needs OpenCV (the detect extra)")
imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the H.264 video needs imageio-ffmpeg")

import monocap.render as render  # noqa: E402
from monocap.skeleton import get_skeleton  # noqa: E402


def render_args(T, seed=2):
    rng = np.random.default_rng(seed)
    return (rng.uniform(20, 200, (T, 17, 2)), np.ones((T, 17)), get_skeleton("coco17"),
            rng.normal(scale=0.3, size=(T, 17, 3)), get_skeleton("h36m17"))


def _meta(path):
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    frames = sum(1 for _ in gen)
    return meta, frames


@pytest.fixture
def encoder(monkeypatch):
    """Force the encoder the render picks (the real choice is cached per process)."""
    def force(name):
        monkeypatch.setattr(render, "video_encoder", lambda: name)
    return force


def test_video_is_h264_yuv420p_even_sized_and_fast_start(tmp_path):
    if render.video_encoder() != "libx264":
        pytest.skip("this imageio-ffmpeg's ffmpeg has no libx264")
    # a 301 x 255 frame scales to an odd-width left panel: the video must still be of even size
    f = render.render_sequence(tmp_path / "r.mp4", [None] * 12, *render_args(12), fps=10, image_size=(301, 255))
    assert f == tmp_path / "r.mp4"
    meta, frames = _meta(f)
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert frames == 12 and meta["fps"] == 10.0 and abs(meta["duration"] - 1.2) < 0.05
    w, h = meta["size"]
    assert w % 2 == 0 and h % 2 == 0 and h == 480 and w == 568 + 480
    data = f.read_bytes()
    assert 0 < data.find(b"moov") < data.find(b"mdat")       # +faststart: the index before the media data
    assert imageio_ffmpeg.count_frames_and_secs(str(f))[0] == 12


def test_video_has_the_permissions_of_every_other_output_and_no_leftovers(tmp_path):
    old = os.umask(0o022)
    try:
        f = render.render_sequence(tmp_path / "r.mp4", [None] * 4, *render_args(4), fps=10)
        assert f.stat().st_mode & 0o777 == 0o644
        os.chmod(f, 0o640)
        render.render_sequence(f, [None] * 4, *render_args(4), fps=10)
        assert f.stat().st_mode & 0o777 == 0o640
        assert [p.name for p in tmp_path.iterdir()] == ["r.mp4"]
    finally:
        os.umask(old)


def test_a_failed_render_keeps_the_old_video(tmp_path):
    f = render.render_sequence(tmp_path / "r.mp4", [None] * 4, *render_args(4), fps=10)
    before = f.read_bytes()

    def frames():
        yield None
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        render.render_sequence(f, frames(), *render_args(4, seed=5), fps=10)
    assert f.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["r.mp4"]


def test_without_libx264_the_video_is_vp9_webm_with_a_warning(tmp_path, encoder, caplog):
    if "libvpx-vp9" not in os.popen(f"{imageio_ffmpeg.get_ffmpeg_exe()} -hide_banner -encoders").read():
        pytest.skip("this ffmpeg has no libvpx-vp9 either")
    encoder("libvpx-vp9")
    with caplog.at_level(logging.WARNING, logger="monocap"):
        f = render.render_sequence(tmp_path / "r.mp4", [None] * 6, *render_args(6), fps=10)
    assert f == tmp_path / "r.webm" and "no H.264 encoder" in caplog.text and "r.webm" in caplog.text
    meta, frames = _meta(f)
    assert meta["codec"] == "vp9" and frames == 6
    assert [p.name for p in tmp_path.iterdir()] == ["r.webm"]


def test_without_imageio_ffmpeg_the_old_writer_with_a_warning(tmp_path, encoder, caplog):
    encoder(None)
    with caplog.at_level(logging.WARNING, logger="monocap"):
        f = render.render_sequence(tmp_path / "r.mp4", [None] * 5, *render_args(5), fps=10)
    assert f == tmp_path / "r.mp4" and "mp4v" in caplog.text and "pip install imageio-ffmpeg" in caplog.text
    cap = cv2.VideoCapture(str(f))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
