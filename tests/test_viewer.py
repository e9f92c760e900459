"""The self-contained HTML viewer, loaded in headless Chromium (skips without a Chromium)."""
import re
import shutil
import subprocess

import numpy as np
import pytest

from monocap.data import demo_walk
from monocap.viewer import write_viewer

CHROME = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-extensions",
         "--no-first-run", "--disable-sync", "--disable-dev-shm-usage"]


def _chrome(*args, timeout=60):
    return subprocess.run([CHROME, *FLAGS, *args], capture_output=True, text=True, timeout=timeout)


def test_viewer_file_is_self_contained(tmp_path):
    P, sk = demo_walk()
    f = write_viewer(tmp_path / "v.html", P[:20], sk, fps=30, title="walk <script>")
    text = f.read_text()
    assert "http://" not in text and "https://" not in text and "<script src" not in text
    assert "walk script" in text and "walk <script>" not in text      # title sanitised
    with pytest.raises(ValueError, match="poses must be"):
        write_viewer(tmp_path / "x.html", P[:, :5], sk)


@pytest.mark.skipif(CHROME is None, reason="no chromium (apt install chromium)")
def test_viewer_loads_and_draws_in_chromium(tmp_path):
    P, sk = demo_walk()
    f = write_viewer(tmp_path / "v.html", P, sk, fps=30)
    r = _chrome("--virtual-time-budget=2000", "--dump-dom", f.as_uri())
    body = re.search(r"<body[^>]*>", r.stdout)
    assert body, r.stderr[-2000:]
    assert 'data-status="ok"' in body.group(0), body.group(0)
    assert f'data-segments="{sk.num_joints - 1}"' in body.group(0)
    # the canvas shows the skeleton: blue (left) and red (right) pixels in a screenshot
    shot = tmp_path / "shot.png"
    _chrome("--window-size=820,700", f"--screenshot={shot}", "--virtual-time-budget=1000", f.as_uri())
    Image = pytest.importorskip("PIL.Image")
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    blue = ((img[..., 2] > 150) & (img[..., 0] < 80)).sum()
    red = ((img[..., 0] > 150) & (img[..., 2] < 80) & (img[..., 1] < 80)).sum()
    assert blue > 100 and red > 100, (blue, red)


@pytest.mark.skipif(CHROME is None, reason="no chromium (apt install chromium)")
def test_viewer_reports_a_broken_page(tmp_path):
    # the test above could pass on a page that never ran its script: check that a broken one says so
    P, sk = demo_walk()
    f = write_viewer(tmp_path / "v.html", P[:3], sk)
    f.write_text(f.read_text().replace("const T = D.frames.length", "const T = D.nosuch.length"))
    r = _chrome("--virtual-time-budget=1000", "--dump-dom", f.as_uri())
    assert 'data-status="error' in r.stdout
