"""Console output: -q / default / -v through the `monocap` logger, MediaPipe kept quiet, the messages
when mediapipe is missing, the demo's explanation."""
import json
import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from monocap.cli import main

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = Path(__file__).parent / "data" / "astronaut_256.jpg"
try:
    import cv2
    import mediapipe  # noqa: F401
    HAVE_DETECT = True
except ImportError:
    cv2, HAVE_DETECT = None, False


@pytest.fixture
def walk_npz(tmp_path):
    from monocap.data import demo_walk
    from monocap.io.npz import save_monocap_npz
    from monocap.simulate import simulate_observations
    P, sk = demo_walk()
    obs = simulate_observations(P[:30], sk, seed=0)
    save_monocap_npz(tmp_path / "in.npz", keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk,
                     fps=30.0)
    return tmp_path / "in.npz"


@pytest.mark.parametrize("flags, out_lines, debug", [(["-q"], 0, False), ([], 1, False), (["-v"], 1, True)])
def test_reconstruct_verbosity(walk_npz, capsys, flags, out_lines, debug):
    assert main(["reconstruct", str(walk_npz), "--method", "mean-pose", "-o", str(walk_npz.with_name("o.npz")),
                 *flags]) == 0
    cap = capsys.readouterr()
    assert len(cap.out.splitlines()) == out_lines and cap.err == ""
    if out_lines:
        assert cap.out.startswith("mean-pose: 30 frames, 17 joints (h36m17)")
    # debug records reach stderr with -v only
    logging.getLogger("monocap.test").debug("a debug record")
    assert ("monocap: debug: a debug record" in capsys.readouterr().err) is debug


def test_warnings_go_to_stderr_even_with_q(capsys):
    from monocap.console import configure
    configure(logging.WARNING)
    log = logging.getLogger("monocap.test")
    log.info("not shown")
    log.warning("shown")
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == "monocap: warning: shown\n"
    configure(logging.INFO)


def test_native_stderr_is_taken_off_the_console_and_logged(capfd, caplog):
    from monocap.console import native_stderr_to_log
    log = logging.getLogger("monocap.test")
    with caplog.at_level(logging.DEBUG, logger="monocap"):
        with native_stderr_to_log(log, "native"):
            os.write(2, b"W0000 00:00:1.0 feedback.cc:114] chatter\nE0000 00:00:1.0 x.cc:1] a real error\n")
    # nothing raw on the console (the records may be shown by a handler an earlier test configured)
    assert all(line.startswith("monocap: ") for line in capfd.readouterr().err.splitlines())
    levels = {r.getMessage(): r.levelno for r in caplog.records}
    assert levels["native: W0000 00:00:1.0 feedback.cc:114] chatter"] == logging.DEBUG
    assert levels["native: E0000 00:00:1.0 x.cc:1] a real error"] == logging.WARNING


@pytest.mark.skipif(not HAVE_DETECT, reason="needs the detect extra (mediapipe)")
def test_lift_of_a_photo_with_q_prints_nothing(tmp_path):
    # a child process: MediaPipe's native code writes to file descriptor 2, below Python
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-m", "monocap", "lift", str(FIXTURE), "-o", str(tmp_path / "out"), "-q"],
                       capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and r.stderr == "", r.stderr
    assert json.loads((tmp_path / "out" / "report.json").read_text())["lifted"] == 1


def test_missing_mediapipe_says_what_to_do(monkeypatch, tmp_path, capsys):
    from monocap import detect
    msg = detect.missing_mediapipe_message(python=(3, 13))
    assert "no wheel for Python 3.13" in msg and "keypoint file" in msg and "OpenPose" in msg
    assert "pip install 'monocap[detect]'" in detect.missing_mediapipe_message(python=(3, 12))
    if cv2 is None:
        pytest.skip("reading the photo needs OpenCV")
    monkeypatch.setattr(detect, "detector_available", lambda: False)
    assert main(["lift", str(FIXTURE), "-o", str(tmp_path / "out"), "--method", "blazepose"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("monocap: error: 2D detection needs MediaPipe") and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_detect_extra_has_a_python_marker():
    tomllib = pytest.importorskip("tomllib")
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert "mediapipe==0.10.14; python_version < '3.13'" in extras["detect"]
    assert any(d.startswith("imageio-ffmpeg>=") for d in extras["detect"])


def test_demo_explains_a_learned_lifter_behind_its_baseline(capsys):
    pytest.importorskip("torch")
    # measured: supervised 109.3 mm against the baseline's 51.4 (seed 0); RepNet 29.3, KCS 17.1
    assert main(["demo", "--method", "supervised"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("PA-MPJPE"))
    err, base = (float(v) for v in re.findall(r"PA-MPJPE ([\d.]+) mm \(baseline mean-pose depth: ([\d.]+) mm", line)[0])
    assert err > base and "learned from Human3.6M's detected 2D" in line and "synthetic camera" in line
    for method in ("repnet", "kcs"):                      # no such note where the method is not behind
        assert main(["demo", "--method", method]) == 0
        line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("PA-MPJPE"))
        err, base = (float(v) for v in re.findall(r"PA-MPJPE ([\d.]+) mm \(baseline mean-pose depth: ([\d.]+) mm", line)[0])
        assert err < base and "trails the baseline" not in line
