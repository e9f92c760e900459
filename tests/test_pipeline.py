"""`monocap lift` end to end: keypoint files everywhere; images and video with the `detect` extra."""
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from monocap.cli import main
from monocap.io.bvh import read_bvh
from monocap.io.keypoints import write_openpose
from monocap.io.npz import load_monocap_npz
from monocap.kinematics import fit_kinematics

pytest.importorskip("torch")
FIXTURE = Path(__file__).parent / "data" / "astronaut_256.jpg"
try:
    import cv2
except ImportError:
    cv2 = None
try:
    import mediapipe  # noqa: F401
    HAVE_MP = True
except ImportError:
    HAVE_MP = False
needs_detect = pytest.mark.skipif(not HAVE_MP or cv2 is None, reason="needs the detect extra (mediapipe)")


def _openpose_walk(folder: Path, T: int = 30, head: bool = False):
    from monocap.data import demo_walk
    from monocap.simulate import simulate_observations
    from monocap.skeleton import COCO17_NAMES
    P, sk = demo_walk()
    obs = simulate_observations(P[:T], sk, seed=3, person_height_px=300)
    name = dict(nose="Neck/Nose", left_shoulder="LShoulder", right_shoulder="RShoulder", left_elbow="LElbow",
                right_elbow="RElbow", left_wrist="LWrist", right_wrist="RWrist", left_hip="LHip", right_hip="RHip",
                left_knee="LKnee", right_knee="RKnee", left_ankle="LFoot", right_ankle="RFoot")
    W = np.stack([obs.keypoints_2d[:, sk.index(name.get(n, "Head"))] for n in COCO17_NAMES], 1)
    C = np.ones(W.shape[:2])
    if not head:
        C[:, 1:5] = 0.0      # no eyes / ears: the head is unobserved
    C[7] = 0.0               # a frame where the detector found nobody
    write_openpose(folder, W, C)
    return P[:T], sk


def test_lift_with_a_sequence_method(tmp_path, capsys):
    from monocap.metrics import pa_mpjpe
    _openpose_walk(tmp_path / "nohead")
    assert main(["lift", str(tmp_path / "nohead"), "-o", str(tmp_path / "o1"), "--method", "kcs", "-q"]) == 2
    assert "never seen: Head" in capsys.readouterr().err
    gt, sk = _openpose_walk(tmp_path / "op", head=True)
    assert main(["lift", str(tmp_path / "op"), "-o", str(tmp_path / "o2"), "--method", "kcs", "-q",
                 "--render", "none"]) == 0
    d = load_monocap_npz(tmp_path / "o2" / "op.npz")
    ok = d["lifted"]
    assert ok.sum() == 29
    # KCS from 2D with the coco17 head approximations: far better than nothing, not mocap-exact
    err = pa_mpjpe(d["poses_3d"][ok], gt[ok]).mean()
    assert err < 80, err


def test_lift_openpose_folder_end_to_end(tmp_path, capsys):
    _openpose_walk(tmp_path / "op")
    out = tmp_path / "out"
    assert main(["lift", str(tmp_path / "op"), "-o", str(out), "-q", "--render", "none"]) == 0
    msg = capsys.readouterr().out
    assert "30 frame(s), 29 lifted with repnet + temporal refinement" in msg and "7: no person" in msg
    rep = json.loads((out / "report.json").read_text())
    assert rep["failed"] == {"7": "no person"} and rep["refined"]
    d = load_monocap_npz(out / "op.npz")
    assert d["poses_3d"].shape == (30, 17, 3) and d["skeleton"].name == "h36m17"
    doc = json.loads((out / "op.json").read_text())
    assert doc["frames"][7]["joints_3d"] is None and doc["frames"][7]["status"] == "no person"
    f0 = doc["frames"][0]["joints_3d"]
    assert set(f0) == set(doc["joints"]) and len(f0["LWrist"]) == 3
    with open(out / "op.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["frame", "name", "status", "Hip_x"] and len(rows) == 31 and rows[8][3] == ""
    # BVH: re-imports to the constant-length fit of the exported positions within 1 mm
    world = np.array([[fr["joints_3d"][n] for n in doc["joints"]] if fr["joints_3d"] else [[np.nan] * 3] * 17
                      for fr in doc["frames"]])
    ok = np.isfinite(world).all((1, 2))
    m = read_bvh(out / "op.bvh", scale=0.01, include_end_sites=False)
    assert m.poses_3d.shape == (30, 17, 3)
    from monocap.skeleton import get_skeleton
    from monocap.pipeline import _interpolate
    fit = fit_kinematics(_interpolate(world), get_skeleton("h36m17"))
    err = np.linalg.norm(m.poses_3d - fit.positions, axis=-1)[ok] * 1000
    assert err.max() < 1.0
    assert (out / "op_viewer.html").stat().st_size > 1000


def test_lift_bad_inputs(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["lift", str(tmp_path / "notes.txt"), "-o", str(tmp_path / "o")]) == 2
    assert "unsupported file type '.txt'" in capsys.readouterr().err
    assert main(["lift", str(tmp_path / "missing.mp4"), "-o", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "empty.json").write_text(json.dumps({"people": []}))
    assert main(["lift", str(tmp_path / "empty.json"), "-o", str(tmp_path / "o")]) == 2
    assert "no frame with a person" in capsys.readouterr().err


@needs_detect
def test_detector_on_a_real_photo():
    from monocap.detect import BlazePoseDetector, blazepose_to_coco17
    img = cv2.cvtColor(cv2.imread(str(FIXTURE)), cv2.COLOR_BGR2RGB)
    with BlazePoseDetector(tracking=False) as det:
        P33, V33 = det(img)
        assert det(np.full((200, 200, 3), 128, np.uint8)) is None        # no person in a flat image
    P, C = blazepose_to_coco17(P33, V33)
    # hand-labelled on the 256 px photo: nose, her right shoulder (image left), her left shoulder
    for j, xy in ((0, (112, 65)), (6, (56, 121)), (5, (153, 128))):
        assert C[j] > 0.5 and np.linalg.norm(P[j] - xy) < 15, (j, P[j], C[j])
    assert P[6, 0] < P[0, 0] < P[5, 0]          # the person's right is the image's left
    from monocap.skeleton import convert
    W, m = convert(P, "coco17", "h36m17", C)
    assert np.allclose(W[8], (P[5] + P[6]) / 2)   # thorax = shoulder centre


@needs_detect
def test_lift_folder_with_bad_frames_keeps_going(tmp_path):
    d = tmp_path / "frames"
    d.mkdir()
    img = cv2.imread(str(FIXTURE))
    cv2.imwrite(str(d / "a.png"), img)
    cv2.imwrite(str(d / "b.png"), np.full((256, 256, 3), 90, np.uint8))     # nobody
    (d / "c.jpg").write_bytes(b"\xff\xd8 this is not a jpeg")               # corrupt
    cv2.imwrite(str(d / "d.png"), cv2.flip(img, 1))
    rep_code = main(["lift", str(d), "-o", str(tmp_path / "out"), "-q"])
    assert rep_code == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["frames"] == 4 and rep["lifted"] == 2
    assert rep["failed"]["1"] == "no person detected" and "cannot decode" in rep["failed"]["2"]
    assert (tmp_path / "out" / "frames_render.mp4").stat().st_size > 0


@needs_detect
def test_lift_short_clip_end_to_end(tmp_path):
    src = cv2.imread(str(FIXTURE))
    clip = tmp_path / "clip.mp4"
    w = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 256))
    for t in range(8):
        canvas = np.full((256, 320, 3), 200, np.uint8)
        canvas[:, 8 * t:8 * t + 256] = src
        w.write(canvas)
    w.release()
    assert main(["lift", str(clip), "-o", str(tmp_path / "out"), "-q"]) == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["kind"] == "video" and rep["frames"] == 8 and rep["lifted"] == 8 and rep["fps"] == 10.0
    assert set(rep["timings_s"]) >= {"detect_s", "lift_s", "refine_s", "export_s", "render_s"}
    cap = cv2.VideoCapture(str(tmp_path / "out" / "clip_render.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 8
    # a corrupt video is a clear error, not a crash
    (tmp_path / "bad.mp4").write_bytes(b"\x00" * 1000)
    assert main(["lift", str(tmp_path / "bad.mp4"), "-o", str(tmp_path / "o2")]) == 2


def test_interrupted_detection_keeps_the_frames_so_far(monkeypatch):
    """Ctrl-C in a long detection: the frames detected so far come back (and are then lifted)."""
    import monocap.detect as detect
    from monocap.io.media import Frame
    from monocap.pipeline import detect_frames
    P33 = np.random.default_rng(0).uniform(50, 200, (33, 2))

    class FakeDetector:
        def __init__(self, tracking=True):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            pass

        def __call__(self, image):
            return None if image.mean() < 10 else (P33, np.full(33, 0.9))

    class Source:
        kind, path = "video", Path("fake.mp4")

        def __len__(self):
            return 100

        def __iter__(self):
            for k in range(100):
                if k == 6:
                    raise KeyboardInterrupt
                yield Frame(k, f"{k:06d}", np.full((8, 8, 3), 0 if k == 2 else 255, np.uint8))

    monkeypatch.setattr(detect, "BlazePoseDetector", FakeDetector)
    kp, dt = detect_frames(Source(), progress=False)
    assert kp.interrupted == 6 and kp.num_frames == 6 and kp.failed == {2: "no person detected"}
    assert kp.raw.shape == (6, 33, 3) and np.isnan(kp.raw[2]).all()
