"""A self-contained HTML viewer of a 3D motion: one file, no network, opens in any browser.

Play/pause (space), frame slider, orbit (drag), zoom (wheel), left side blue / right side red.
The poses are embedded as JSON; the page draws them on a 2D canvas with its own orthographic
orbit camera (no WebGL, no library).  After the first frame is drawn the page sets
``document.body.dataset.status = "ok"`` and ``dataset.segments`` to the number of bones drawn,
which the headless-browser test reads; a script error sets ``status`` to ``"error: ..."``.

Every string that comes from the input (title, frame names, skeleton names) is escaped for the place
it lands: HTML text (:func:`html.escape`) in ``<title>``, and JSON made safe for a ``<script>``
element (:func:`_json_for_script`) in the data.  A Content-Security-Policy admits only this page's
one inline script, by its SHA-256, so even an injection that got through could not run: no other
script, no inline event handler, no network.
"""
from __future__ import annotations

import base64
import hashlib
import html
import json
import math
import re
from pathlib import Path

import numpy as np

from .io.atomic import atomic_write
from .skeleton import Skeleton

__all__ = ["write_viewer"]

# __CSP__, __TITLE__ and __SCRIPT__ are filled in one pass (``_fill``), so text put in for one of
# them is never searched for another.
_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="__CSP__">
<title>__TITLE__ - monocap viewer</title>
<style>
 body{margin:0;font:14px system-ui,sans-serif;background:#f4f4f4;color:#222}
 #bar{display:flex;gap:10px;align-items:center;padding:8px 12px;background:#fff;border-bottom:1px solid #ddd}
 #slider{flex:1} canvas{display:block;margin:0 auto;background:#fff;cursor:grab}
 button{min-width:64px}
</style></head>
<body data-status="loading">
<div id="bar"><button id="play">Pause</button><input id="slider" type="range" min="0" value="0">
<span id="label"></span><span style="color:#888">drag: orbit, wheel: zoom, space: play/pause</span></div>
<canvas id="view" width="800" height="600"></canvas>
<script>__SCRIPT__</script></body></html>
"""

# The page's only script; its exact text (between <script> and </script>) is hashed into the CSP.
_SCRIPT = """
window.onerror = function (msg) { document.body.dataset.status = "error: " + msg; };
const D = __DATA__;
const cv = document.getElementById("view"), ctx = cv.getContext("2d");
const slider = document.getElementById("slider"), label = document.getElementById("label");
const playBtn = document.getElementById("play");
const T = D.frames.length, J = D.parents.length;
slider.max = T - 1;
let frame = 0, playing = T > 1, yaw = 0.6, pitch = 0.25, zoom = 1.0, last = 0;
// centre and size of the whole motion (Y up)
let lo = [1e9, 1e9, 1e9], hi = [-1e9, -1e9, -1e9];
for (const f of D.frames) for (const p of f) for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); }
// the view follows the root over the ground; its size is the largest body extent (1.4x)
let ext = 1e-6;
for (const f of D.frames) { let a = [1e9, 1e9, 1e9], b = [-1e9, -1e9, -1e9];
  for (const p of f) for (let k = 0; k < 3; k++) { a[k] = Math.min(a[k], p[k]); b[k] = Math.max(b[k], p[k]); }
  ext = Math.max(ext, 1.4 * Math.max(b[0] - a[0], b[1] - a[1], b[2] - a[2])); }
let ctr = [0, (lo[1] + hi[1]) / 2, 0];
function project(p) {
  const x = p[0] - ctr[0], y = p[1] - ctr[1], z = p[2] - ctr[2];
  const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;
  const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
  const s = 0.8 * Math.min(cv.width, cv.height) / ext * zoom;
  return [cv.width / 2 + s * x1, cv.height / 2 - s * y2, z2];
}
function side(j) { return D.left.includes(j) ? "#1f5fbf" : (D.right.includes(j) ? "#c8322d" : "#333"); }
function draw() {
  ctx.clearRect(0, 0, cv.width, cv.height);
  ctr = [D.frames[frame][D.root][0], ctr[1], D.frames[frame][D.root][2]];
  // ground grid at the lowest point
  ctx.strokeStyle = "#e2e2e2"; ctx.lineWidth = 1;
  for (let i = -5; i <= 5; i++) {
    const a = project([ctr[0] + i * ext / 5, lo[1], ctr[2] - ext]), b = project([ctr[0] + i * ext / 5, lo[1], ctr[2] + ext]);
    const c = project([ctr[0] - ext, lo[1], ctr[2] + i * ext / 5]), d = project([ctr[0] + ext, lo[1], ctr[2] + i * ext / 5]);
    ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.moveTo(c[0], c[1]); ctx.lineTo(d[0], d[1]); ctx.stroke();
  }
  const P = D.frames[frame].map(project);
  const bones = [];
  for (let j = 0; j < J; j++) if (D.parents[j] >= 0) bones.push([j, D.parents[j], (P[j][2] + P[D.parents[j]][2]) / 2]);
  bones.sort((a, b) => a[2] - b[2]);
  ctx.lineWidth = 4; ctx.lineCap = "round";
  let n = 0;
  for (const [j, p] of bones) {
    ctx.strokeStyle = side(j); ctx.beginPath(); ctx.moveTo(P[p][0], P[p][1]); ctx.lineTo(P[j][0], P[j][1]); ctx.stroke(); n++;
  }
  for (let j = 0; j < J; j++) { ctx.fillStyle = side(j); ctx.beginPath(); ctx.arc(P[j][0], P[j][1], 4, 0, 6.2832); ctx.fill(); }
  label.textContent = "frame " + (frame + 1) + " / " + T + (D.names.length ? "  (" + D.names[frame] + ")" : "");
  slider.value = frame;
  document.body.dataset.segments = String(n);
  document.body.dataset.frame = String(frame);
  if (document.body.dataset.status === "loading") document.body.dataset.status = "ok";
}
function tick(ts) {
  if (playing && ts - last >= 1000 / D.fps) { frame = (frame + 1) % T; last = ts; draw(); }
  requestAnimationFrame(tick);
}
playBtn.onclick = () => { playing = !playing; playBtn.textContent = playing ? "Pause" : "Play"; };
slider.oninput = () => { frame = parseInt(slider.value, 10); draw(); };
document.addEventListener("keydown", e => { if (e.code === "Space") { e.preventDefault(); playBtn.onclick(); } });
let drag = null;
cv.onmousedown = e => { drag = [e.clientX, e.clientY, yaw, pitch]; };
window.onmouseup = () => { drag = null; };
window.onmousemove = e => {
  if (!drag) return;
  yaw = drag[2] + (e.clientX - drag[0]) * 0.01;
  pitch = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01)); draw();
};
cv.onwheel = e => { e.preventDefault(); zoom *= Math.exp(-e.deltaY * 0.001); draw(); };
playBtn.textContent = playing ? "Pause" : "Play";
draw();
requestAnimationFrame(tick);
"""

# default-src 'none': no network, images, fonts, frames or other scripts; the one script by hash
# (no 'unsafe-inline', no 'unsafe-hashes': inline on* attributes never run); inline style only.
_CSP = "default-src 'none'; script-src '{hash}'; style-src 'unsafe-inline'; base-uri 'none'; form-action 'none'"

# json.dumps leaves <, > and & as they are inside strings, where "</script>" or "<!--" would end or
# change the <script> element; U+2028/U+2029 (raw only if ensure_ascii is ever turned off) end a
# line inside a string literal in pre-2019 JavaScript.
_SCRIPT_UNSAFE: dict[str, str | int | None] = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"}


def _json_for_script(obj) -> str:
    """``obj`` as a JavaScript expression that is safe inside ``<script>...</script>``.

    After :func:`json.dumps`, ``<``, ``>``, ``&``, U+2028 and U+2029 (which can only occur inside
    JSON strings) become ``\\uXXXX`` escapes that mean the same character to JavaScript.
    """
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return text.translate(str.maketrans(_SCRIPT_UNSAFE))


def _html_text(s: str, limit: int = 120) -> str:
    """``s`` as HTML text: one line, at most ``limit`` characters, markup escaped."""
    s = " ".join(str(s).split())[:limit]                       # also folds U+2028, tabs, newlines
    s = s.encode("utf-8", "replace").decode("utf-8")           # lone surrogates (undecodable file names) -> '?'
    return html.escape(s, quote=True)


def _fill(template: str, values: dict[str, str]) -> str:
    return re.sub(r"__([A-Z]+)__", lambda m: values[m.group(1)], template)


def write_viewer(path: str | Path, poses: np.ndarray, skeleton: Skeleton, *, fps: float = 30.0,
                 title: str = "motion", frame_names=None, y_up: bool = True) -> Path:
    """Write the viewer for ``poses (T, J, 3)`` (metres; Y up unless ``y_up=False``, in which case
    camera coordinates, y down, are turned to Y up) atomically to ``path``."""
    P = np.asarray(poses, dtype=np.float64)
    if P.ndim != 3 or P.shape[1:] != (skeleton.num_joints, 3) or len(P) == 0:
        raise ValueError(f"write_viewer: poses must be (T, {skeleton.num_joints}, 3), got {P.shape}")
    if not y_up:
        P = P * np.array([1.0, -1.0, -1.0])
    names = [str(n) for n in frame_names] if frame_names is not None else []
    if names and len(names) != len(P):
        raise ValueError(f"write_viewer: {len(names)} frame_names for {len(P)} frames")
    P = np.where(np.isfinite(P), P, 0.0)
    fps = float(fps) if fps and math.isfinite(fps) and fps > 0 else 30.0
    data = {"parents": [int(p) for p in skeleton.parents], "root": int(skeleton.root),
            "left": [int(j) for j in skeleton.left], "right": [int(j) for j in skeleton.right],
            "joints": [str(n) for n in skeleton.joints], "fps": fps, "frames": np.round(P, 4).tolist(), "names": names}
    script = _fill(_SCRIPT, {"DATA": _json_for_script(data)})
    digest = base64.b64encode(hashlib.sha256(script.encode("utf-8")).digest()).decode("ascii")
    page = _fill(_PAGE, {"CSP": _CSP.format(hash=f"sha256-{digest}"), "TITLE": _html_text(title), "SCRIPT": script})
    # bytes, so that no newline translation changes the script the hash was taken of
    data_bytes = page.encode("utf-8")
    return atomic_write(Path(path), lambda fh: fh.write(data_bytes))
