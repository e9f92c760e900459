"""The self-contained HTML viewer, loaded in headless Chromium (skips without a Chromium)."""
import base64
import hashlib
import json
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


# what an OpenPose folder's file names, a title or a status string could carry
HOSTILE = ('</script><img src=x onerror="document.body.dataset.pwned=1">'
           "<script>document.body.dataset.pwned=2</script>'\u2028\"&")


def _chrome(*args, timeout=60):
    return subprocess.run([CHROME, *FLAGS, *args], capture_output=True, text=True, timeout=timeout)


def _script(text):
    """The page's one inline script, exactly as the browser hashes it."""
    (body,) = re.findall(r"<script>(.*?)</script>", text, flags=re.S)
    return body


def _rehash(text):
    """``text`` with its CSP hash renewed for the script it now holds (for deliberately edited pages)."""
    digest = base64.b64encode(hashlib.sha256(_script(text).encode()).digest()).decode()
    return re.sub(r"'sha256-[A-Za-z0-9+/=]+'", f"'sha256-{digest}'", text)


def _body_tag(dom):
    body = re.search(r"<body[^>]*>", dom)
    assert body, dom[-2000:]
    return body.group(0)


def test_viewer_file_is_self_contained(tmp_path):
    P, sk = demo_walk()
    f = write_viewer(tmp_path / "v.html", P[:20], sk, fps=30, title="walk <script>")
    text = f.read_text()
    assert "http://" not in text and "https://" not in text and "<script src" not in text
    assert "<title>walk &lt;script&gt; - monocap viewer</title>" in text and "walk <script>" not in text
    with pytest.raises(ValueError, match="poses must be"):
        write_viewer(tmp_path / "x.html", P[:, :5], sk)


def test_viewer_escapes_input_strings(tmp_path):
    P, sk = demo_walk()
    names = [f"{t} {HOSTILE}" for t in range(10)]
    f = write_viewer(tmp_path / "v.html", P[:10], sk, title=HOSTILE, frame_names=names)
    text = f.read_text(encoding="utf-8")
    # the page's own tags only: one script element, no image, nothing of the input's markup
    assert text.count("<script") == 1 and text.count("</script") == 1 and "<img" not in text
    assert "<title>&lt;/script&gt;&lt;img src=x onerror=&quot;document" in text and "\u2028" not in text
    # the embedded data has no character that could end the script element or a JS line ...
    raw = re.search(r"const D = (.*);\n", _script(text)).group(1)
    assert not set(raw) & set("<>&\u2028\u2029") and "\\u003c/script\\u003e\\u003cimg" in raw
    # ... and still says what the input said: the escapes are JSON escapes of the same characters
    assert json.loads(raw)["names"] == names
    # the CSP admits exactly this script, by hash; no 'unsafe-inline' / 'unsafe-hashes' for scripts
    csp = re.search(r'<meta http-equiv="Content-Security-Policy" content="([^"]*)">', text).group(1)
    digest = base64.b64encode(hashlib.sha256(_script(text).encode()).digest()).decode()
    assert f"script-src 'sha256-{digest}'" in csp and "default-src 'none'" in csp
    assert "unsafe-hashes" not in csp
    assert "'unsafe-inline'" not in csp.split("script-src")[1].split(";")[0]
    with pytest.raises(ValueError, match="3 frame_names for 10 frames"):
        write_viewer(tmp_path / "x.html", P[:10], sk, frame_names=names[:3])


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
    broken = f.read_text().replace("const T = D.frames.length", "const T = D.nosuch.length")
    f.write_text(_rehash(broken))
    r = _chrome("--virtual-time-budget=1000", "--dump-dom", f.as_uri())
    assert 'data-status="error' in _body_tag(r.stdout)
    # the same edit without a new hash: the CSP refuses to run the script at all
    f.write_text(broken)
    r = _chrome("--virtual-time-budget=1000", "--dump-dom", f.as_uri())
    assert 'data-status="loading"' in _body_tag(r.stdout)


@pytest.mark.skipif(CHROME is None, reason="no chromium (apt install chromium)")
def test_viewer_with_hostile_names_runs_only_its_own_script(tmp_path):
    P, sk = demo_walk()
    T = 12
    f = write_viewer(tmp_path / "v.html", P[:T], sk, title=HOSTILE, frame_names=[f"{t} {HOSTILE}" for t in range(T)])
    r = _chrome("--virtual-time-budget=2000", "--dump-dom", f.as_uri())
    body = _body_tag(r.stdout)
    assert 'data-status="ok"' in body and f'data-segments="{sk.num_joints - 1}"' in body, body
    assert "pwned" not in body and "<img" not in r.stdout
    # the name is shown as text in the label, markup and all
    label = re.search(r'<span id="label">(.*?)</span>', r.stdout).group(1)
    assert "&lt;/script&gt;&lt;img src=x onerror=" in label, label
    # second line of defence: markup that did get into the page still cannot run an inline handler
    text = f.read_text(encoding="utf-8")
    f.write_text(text.replace('<div id="bar">', '<img src=x onerror="document.body.dataset.pwned=1"><div id="bar">'),
                 encoding="utf-8")
    r = _chrome("--virtual-time-budget=2000", "--dump-dom", f.as_uri())
    body = _body_tag(r.stdout)
    assert 'data-status="ok"' in body and "pwned" not in body, body


VIDEO_PAGE = """<!doctype html><html><body data-status="loading">
<video id="v" preload="auto" muted src="{src}"></video>
<script>
const v = document.getElementById("v");
v.addEventListener("loadeddata", () => Object.assign(document.body.dataset, {{status: "loaded",
  ready: v.readyState, duration: v.duration, width: v.videoWidth, height: v.videoHeight}}));
v.addEventListener("error", () => {{ document.body.dataset.status = "error " + (v.error ? v.error.code : "?"); }});
</script></body></html>"""


def _video_state(tmp_path, video):
    page = tmp_path / "video.html"
    page.write_text(VIDEO_PAGE.format(src=video.name))
    r = _chrome("--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    body = _body_tag(r.stdout)
    return dict(re.findall(r'data-(\w+)="([^"]*)"', body))


@pytest.mark.skipif(CHROME is None, reason="no chromium (apt install chromium)")
def test_rendered_video_plays_in_chromium(tmp_path, monkeypatch):
    pytest.importorskip("cv2", reason="rendering needs OpenCV (the detect extra)")
    pytest.importorskip("imageio_ffmpeg", reason="the H.264 video needs imageio-ffmpeg")
    import monocap.render as render
    from monocap.skeleton import get_skeleton
    if render.video_encoder() != "libx264":
        pytest.skip("this imageio-ffmpeg's ffmpeg has no libx264")
    rng = np.random.default_rng(0)
    T, fps = 15, 10.0
    args = (rng.uniform(20, 200, (T, 17, 2)), np.ones((T, 17)), get_skeleton("coco17"),
            rng.normal(scale=0.3, size=(T, 17, 3)), get_skeleton("h36m17"))
    f = render.render_sequence(tmp_path / "walk_render.mp4", [None] * T, *args, fps=fps, image_size=(301, 255))
    state = _video_state(tmp_path, f)
    assert state["status"] == "loaded", state
    assert int(state["ready"]) >= 2 and abs(float(state["duration"]) - T / fps) < 0.1
    assert (int(state["width"]), int(state["height"])) == (568 + 480, 480)
    # the check can fail: OpenCV's mp4v (the old writer, now the last fallback) does not load
    monkeypatch.setattr(render, "video_encoder", lambda: None)
    old = render.render_sequence(tmp_path / "old_render.mp4", [None] * T, *args, fps=fps, image_size=(301, 255))
    assert _video_state(tmp_path, old)["status"].startswith("error"), "Chromium played mp4v: the test proves nothing"
