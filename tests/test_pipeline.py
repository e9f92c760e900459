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
    # the head is never seen: KCS takes it from the skeleton's rest pose; it stays confidence 0 and is named
    assert main(["lift", str(tmp_path / "nohead"), "-o", str(tmp_path / "o1"), "--method", "kcs", "-q",
                 "--render", "none"]) == 0
    rep = json.loads((tmp_path / "o1" / "report.json").read_text())
    assert "Head" in rep["diagnostics"]["unobserved_joints"]
    d1 = load_monocap_npz(tmp_path / "o1" / "nohead.npz")
    assert np.isfinite(d1["poses_3d"]).all() and (d1["confidence"][:, d1["skeleton"].index("Head")] == 0).all()
    gt, sk = _openpose_walk(tmp_path / "op", head=True)
    assert main(["lift", str(tmp_path / "op"), "-o", str(tmp_path / "o2"), "--method", "kcs", "-q",
                 "--render", "none"]) == 0
    d = load_monocap_npz(tmp_path / "o2" / "op.npz")
    ok = d["lifted"]
    assert ok.sum() == 29
    # KCS from 2D with the coco17 head approximations: far better than nothing, not mocap-exact
    err = pa_mpjpe(d["poses_3d"][ok], gt[ok]).mean()
    assert err < 80, err


def test_lift_mirror_average_flag(tmp_path, capsys):
    # RepNet's default averages each lift with the lift of the mirrored 2D; --mirror-average off is the
    # network alone, and the flag is refused for methods that are not lifters
    _openpose_walk(tmp_path / "op", head=True)
    out = {}
    for flag in ("auto", "off"):
        assert main(["lift", str(tmp_path / "op"), "-o", str(tmp_path / flag), "-q", "--render", "none",
                     "--refine", "off", "--mirror-average", flag]) == 0
        out[flag] = load_monocap_npz(tmp_path / flag / "op.npz")["poses_3d"]
    assert np.isfinite(out["auto"]).all() and np.abs(out["auto"] - out["off"]).max() > 1e-3
    assert main(["lift", str(tmp_path / "op"), "-o", str(tmp_path / "k"), "--method", "kcs",
                 "--mirror-average", "on"]) == 2
    assert "--mirror-average applies to --method auto, repnet and supervised" in capsys.readouterr().err


def test_lift_openpose_folder_end_to_end(tmp_path, capsys):
    _openpose_walk(tmp_path / "op")
    out = tmp_path / "out"
    assert main(["lift", str(tmp_path / "op"), "-o", str(out), "--render", "none"]) == 0
    cap = capsys.readouterr()
    # auto = RepNet (the best lifter on data unlike its training data), refined over the sequence
    assert "30 frame(s) as sequence, 29 lifted with repnet + temporal refinement" in cap.out
    # a frame that was not lifted is a warning (on stderr, also with -q)
    assert "monocap: warning: 1 frame(s) not lifted: 7: no person" in cap.err
    assert main(["lift", str(tmp_path / "op"), "-o", str(tmp_path / "quiet"), "--render", "none", "-q"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.strip() == "monocap: warning: 1 frame(s) not lifted: 7: no person (all in report.json)"
    rep = json.loads((out / "report.json").read_text())
    assert rep["failed"] == {"7": "no person"} and rep["refined"]
    assert rep["method"] == "repnet" and rep["model"].endswith("repnet_h36m_sh.safetensors")
    d = load_monocap_npz(out / "op.npz")
    assert d["poses_3d"].shape == (30, 17, 3) and d["skeleton"].name == "h36m17"
    doc = json.loads((out / "op.json").read_text())
    assert doc["frames"][7]["joints_3d"] is None and doc["frames"][7]["status"] == "no person"
    f0 = doc["frames"][0]["joints_3d"]
    assert set(f0) == set(doc["joints"]) and len(f0["LWrist"]) == 3
    with open(out / "op.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["frame", "name", "status", "Hip_x"] and len(rows) == 31 and rows[8][3] == ""
    # BVH: re-imports to the constant-length fit of the exported positions within 1 mm, on the floor
    world = np.array([[fr["joints_3d"][n] for n in doc["joints"]] if fr["joints_3d"] else [[np.nan] * 3] * 17
                      for fr in doc["frames"]])
    ok = np.isfinite(world).all((1, 2))
    m = read_bvh(out / "op.bvh", scale=0.01, include_end_sites=False)
    assert m.poses_3d.shape == (30, 17, 3)
    from monocap.kinematics import floor_height
    from monocap.export import interpolate_frames as _interpolate
    from monocap.skeleton import get_skeleton
    fit = fit_kinematics(_interpolate(world), get_skeleton("h36m17"))
    on_floor = fit.positions - np.array([0.0, floor_height(fit.positions, fit.skeleton), 0.0])
    err = np.linalg.norm(m.poses_3d - on_floor, axis=-1)[ok] * 1000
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


def test_blazepose_landmarks_are_kept_with_their_visibility_as_confidence():
    # occluded landmarks (low visibility) are kept by default: the lifters use BlazePose's guess
    # instead of inventing the joint; only a landmark that is not finite, or a caller's threshold, drops one
    from monocap.detect import MIN_KEPT_CONFIDENCE, blazepose_to_coco17
    from monocap.io.keypoints import BLAZEPOSE33_NAMES
    rng = np.random.default_rng(0)
    P33, V33 = rng.uniform(0, 200, (33, 2)), rng.uniform(0.3, 1.0, 33)
    nose, lknee, rknee = (BLAZEPOSE33_NAMES.index(n) for n in ("nose", "left_knee", "right_knee"))
    V33[lknee], V33[nose], V33[rknee] = 0.01, 0.0, 0.15
    P33[rknee] = np.nan
    P, C = blazepose_to_coco17(P33, V33)
    assert C[13] == 0.01 and C[0] == MIN_KEPT_CONFIDENCE and np.allclose(P[13], P33[lknee])
    assert C[14] == 0 and np.all(P[14] == 0)                       # not finite: missing
    assert (C[[j for j in range(17) if j != 14]] > 0).all()
    P, C = blazepose_to_coco17(P33, V33, min_confidence=0.2)       # the earlier default: drop below 0.2
    assert C[13] == C[0] == 0 and np.all(P[13] == 0) and C[5] > 0.2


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
    # a, b, c, d are not numbered frames: a photo set, each photo lifted alone, one render each
    assert rep["mode"] == "photos" and "not numbered" in rep["mode_reason"] and not rep["refined"]
    assert rep["fit_2d"] and "bvh" not in rep["outputs"]
    renders = sorted(p.name for p in (tmp_path / "out" / "frames_render").iterdir())
    assert len(renders) == 4 and renders[0].endswith("_a.png")
    assert main(["lift", str(d), "-o", str(tmp_path / "seq"), "-q", "--mode", "sequence", "--render", "mp4"]) == 0
    rep = json.loads((tmp_path / "seq" / "report.json").read_text())
    assert rep["mode"] == "sequence" and rep["mode_reason"] == "--mode sequence" and rep["refined"] is False
    assert (tmp_path / "seq" / "frames_render.mp4").stat().st_size > 0


@needs_detect
def test_lift_short_clip_end_to_end(tmp_path, moving_clip):
    clip = moving_clip(tmp_path / "clip.mp4", 8)
    assert main(["lift", str(clip), "-o", str(tmp_path / "out"), "-q"]) == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["kind"] == "video" and rep["frames"] == 8 and rep["lifted"] == 8 and rep["fps"] == 10.0
    assert set(rep["timings_s"]) >= {"detect_s", "lift_s", "refine_s", "export_s", "render_s"}
    cap = cv2.VideoCapture(str(tmp_path / "out" / "clip_render.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 8
    # a corrupt video is a clear error, not a crash
    (tmp_path / "bad.mp4").write_bytes(b"\x00" * 1000)
    assert main(["lift", str(tmp_path / "bad.mp4"), "-o", str(tmp_path / "o2")]) == 2


def _fake_blazepose(has_person):
    """A stand-in for :class:`monocap.detect.BlazePoseDetector`: a fixed person in every image for which
    ``has_person(image)`` is true, nobody elsewhere."""
    P33 = np.random.default_rng(0).uniform(50, 200, (33, 2))

    class FakeDetector:
        def __init__(self, tracking=True):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            pass

        def __call__(self, image):
            return (P33, np.full(33, 0.9)) if has_person(image) else None

    return FakeDetector


def test_interrupted_detection_keeps_the_frames_so_far(monkeypatch):
    """Ctrl-C in a long detection: the frames detected so far come back (and are then lifted)."""
    import monocap.detect as detect
    from monocap.io.media import Frame
    from monocap.inputs import detect_frames
    FakeDetector = _fake_blazepose(lambda image: image.mean() >= 10)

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


def test_csv_cells_from_the_input_are_not_formulas(tmp_path):
    from monocap.export import write_csv as _write_csv
    from monocap.lifting import LiftResult
    from monocap.skeleton import get_skeleton
    sk = get_skeleton("h36m17")
    T = 6
    world = -np.abs(np.random.default_rng(1).normal(size=(T, 17, 3))) - 0.5      # every coordinate negative
    poses = world.copy()
    poses[5] = np.nan                                                           # one frame not lifted
    names = ["=HYPERLINK(\"http://x\",\"y\")", "+1+2", "-2+3+cmd|' /C calc'!A0", "@SUM(A1)", "\tTAB", "\rCR"]
    status = ["ok", "=1+1", "ok", "-x", "plain", "ok"]
    res = LiftResult(sk, np.zeros((T, 17, 2)), np.ones((T, 17)), poses, np.ones(T), np.zeros((T, 2)), status,
                     "repnet", False)
    _write_csv(tmp_path / "a.csv", res, world, names)
    with open(tmp_path / "a.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert [r[1] for r in rows[1:]] == ["'" + n for n in names]
    assert [r[2] for r in rows[1:]] == ["ok", "'=1+1", "ok", "'-x", "plain", "ok"]
    # what monocap writes itself stays a number, minus sign and all
    assert rows[1][0] == "0" and rows[1][3].startswith("-") and float(rows[1][3]) == pytest.approx(world[0, 0, 0], abs=1e-5)
    assert rows[6][3:] == [""] * 51


def test_lift_with_hostile_file_names(tmp_path):
    """File names reach the CSV (frame names), the viewer (title, status) and the JSON as plain text."""
    folder = tmp_path / "<img src=x onerror=alert(1)>"
    _openpose_walk(folder, T=10, head=True)
    for f in sorted(folder.glob("*.json")):          # every frame name a formula
        f.rename(folder / ("@SUM(1+1)*cmd|'x'!A0 " + f.name))
    (folder / "script><img src=x onerror=alert(1)>.json").write_text("not json")   # a broken frame, sorted last
    out = tmp_path / "out"
    assert main(["lift", str(folder), "-o", str(out), "-q", "--render", "none"]) == 0
    html = (out / f"{folder.name}_viewer.html").read_text(encoding="utf-8")
    assert "<img" not in html and html.count("<script") == 1
    with open(out / f"{folder.name}.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 12 and all(r[1].startswith("'@SUM(1+1)") for r in rows[1:11])
    assert rows[11][1] == "script><img src=x onerror=alert(1)>.json" and "not valid JSON" in rows[11][2]


def test_lift_where_nobody_is_seen_writes_nothing(tmp_path, capsys):
    W = np.zeros((5, 17, 2))
    write_openpose(tmp_path / "empty", W, np.zeros((5, 17)))           # five frames, nobody in any
    assert main(["lift", str(tmp_path / "empty"), "-o", str(tmp_path / "out"), "-q"]) == 2
    assert "no frame with a person" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()                             # the folder it made is gone again
    from monocap.errors import InputError
    from monocap.pipeline import run_lift
    with pytest.raises(InputError, match="no frame with a person"):
        run_lift(tmp_path / "empty", tmp_path / "new" / "out", progress=False)
    assert not (tmp_path / "new").exists()                             # and so are its parents
    # a folder that was there before is left as it was
    (tmp_path / "mine").mkdir()
    assert main(["lift", str(tmp_path / "empty"), "-o", str(tmp_path / "mine"), "-q"]) == 2
    assert (tmp_path / "mine").is_dir() and not any((tmp_path / "mine").iterdir())


def _fake_video(monkeypatch, tmp_path, person_in):
    """``monocap lift clip.mp4`` on 4 fake frames, a person (fake BlazePose) in the frames ``person_in``."""
    import monocap.detect as detect
    import monocap.io.media as media
    from monocap.io.media import Frame
    FakeDetector = _fake_blazepose(lambda image: image[0, 0, 0] in person_in)

    class Source:
        kind, size, fps = "video", (8, 8), 10.0

        def __init__(self, path):
            self.path = path

        def __len__(self):
            return 4

        def __iter__(self):
            for k in range(4):
                yield Frame(k, f"{k:06d}", np.full((8, 8, 3), k, np.uint8))

    monkeypatch.setattr(detect, "BlazePoseDetector", FakeDetector)
    monkeypatch.setattr(media, "open_frames", Source)
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"fake")
    return clip


def test_detection_with_nobody_leaves_no_2d_file(tmp_path, monkeypatch):
    from monocap.errors import InputError
    from monocap.pipeline import run_lift
    clip = _fake_video(monkeypatch, tmp_path, person_in=())
    with pytest.raises(InputError, match="no frame with a person"):
        run_lift(clip, tmp_path / "out", render="none", progress=False)
    assert not (tmp_path / "out").exists()


def test_detected_2d_survives_a_failed_lift(tmp_path, monkeypatch):
    import monocap.pipeline as pipeline
    from monocap.errors import InputError
    clip = _fake_video(monkeypatch, tmp_path, person_in=(1,))

    def fail(*a, **k):
        raise InputError("lifting failed")
    monkeypatch.setattr(pipeline, "lift_keypoints", fail)
    with pytest.raises(InputError, match="lifting failed"):
        pipeline.run_lift(clip, tmp_path / "out", render="none", progress=False)
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["clip_2d.npz"]
    d = load_monocap_npz(tmp_path / "out" / "clip_2d.npz")
    assert (d["confidence"].sum(1) > 0).tolist() == [False, True, False, False]


def _render_args(T):
    from monocap.skeleton import get_skeleton
    rng = np.random.default_rng(2)
    return (rng.uniform(20, 200, (T, 17, 2)), np.ones((T, 17)), get_skeleton("coco17"),
            rng.normal(scale=0.3, size=(T, 17, 3)), get_skeleton("h36m17"))


@pytest.mark.skipif(cv2 is None, reason="rendering needs OpenCV (the detect extra)")
def test_rendered_video_has_the_permissions_of_every_other_output(tmp_path):
    import os
    from monocap.render import render_sequence
    old = os.umask(0o022)
    try:
        f = render_sequence(tmp_path / "r.mp4", [None] * 4, *_render_args(4), fps=10)
        assert f.stat().st_mode & 0o777 == 0o644 and f.stat().st_size > 0
        os.chmod(f, 0o640)                          # a file that is replaced keeps its mode, as atomic_write's do
        render_sequence(f, [None] * 4, *_render_args(4), fps=10)
        assert f.stat().st_mode & 0o777 == 0o640
        assert [p.name for p in tmp_path.iterdir()] == ["r.mp4"]      # no temporary file left
    finally:
        os.umask(old)


@pytest.mark.skipif(cv2 is None, reason="rendering needs OpenCV (the detect extra)")
def test_interrupted_render_leaves_no_file(tmp_path):
    from monocap.render import render_sequence

    def frames():
        yield None
        yield None
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        render_sequence(tmp_path / "r.mp4", frames(), *_render_args(4), fps=10)
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- photo sets and sequences
@pytest.mark.skipif(cv2 is None, reason="needs OpenCV (the detect extra)")
def test_choose_mode(tmp_path):
    from monocap.mode import choose_mode
    frames, photos = tmp_path / "frames", tmp_path / "photos"
    frames.mkdir()
    photos.mkdir()
    for k in range(4):
        cv2.imwrite(str(frames / f"frame_{k:04d}.png"), np.zeros((40, 60, 3), np.uint8))
        cv2.imwrite(str(photos / f"im{k:05d}.jpg"), np.zeros((40 + 10 * k, 60, 3), np.uint8))
    files = sorted(frames.iterdir())
    assert choose_mode("images", files)[0] == "sequence"
    mode, why = choose_mode("images", sorted(photos.iterdir()))
    assert mode == "photos" and "different sizes" in why
    named = [tmp_path / n for n in ("beach.jpg", "party.jpg")]
    assert choose_mode("images", named)[0] == "photos"
    assert choose_mode("photos", named)[0] == "photos" and choose_mode("image", named[:1])[0] == "photos"
    assert choose_mode("video")[0] == "sequence" and choose_mode("keypoints")[0] == "sequence"
    assert choose_mode("images", files, "photos") == ("photos", "--mode photos")
    assert choose_mode("video", forced="photos")[0] == "photos"


@needs_detect
def test_lift_several_photos_one_by_one(tmp_path, capsys):
    img = cv2.imread(str(FIXTURE))
    a, b = tmp_path / "a.jpg", tmp_path / "b.jpg"
    cv2.imwrite(str(a), img)
    cv2.imwrite(str(b), cv2.flip(img, 1))
    assert main(["lift", str(a), str(b), "-o", str(tmp_path / "out")]) == 0
    assert "photos, one by one (2 image files given one by one)" in capsys.readouterr().out
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["mode"] == "photos" and rep["frames"] == 2 and rep["lifted"] == 2
    assert not rep["refined"] and rep["fit_2d"] and rep["model"].endswith(".safetensors")
    assert sorted(p.name for p in (tmp_path / "out" / "photos_render").iterdir()) == ["000000_a.png", "000001_b.png"]
    assert main(["lift", str(a), str(tmp_path / "nothing.npz"), "-o", str(tmp_path / "o2")]) == 2


@needs_detect
def test_lift_with_blazepose_world_landmarks(tmp_path):
    from monocap.metrics import symmetry_error
    from monocap.skeleton import get_skeleton
    assert main(["lift", str(FIXTURE), "-o", str(tmp_path / "out"), "--method", "blazepose", "-q"]) == 0
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["method"] == "blazepose" and "pose_world_landmarks" in rep["model"]
    d = load_monocap_npz(tmp_path / "out" / "astronaut_256.npz")
    X = d["poses_3d"][0]
    sk = get_skeleton("h36m17")
    assert X[sk.index("Head"), 1] > X[sk.index("Hip"), 1] + 0.3        # Y up: the head 30+ cm above the hip
    assert np.isfinite(symmetry_error(d["poses_3d"], sk)).all()
    # keypoint files have no world landmarks
    _openpose_walk(tmp_path / "op")
    assert main(["lift", str(tmp_path / "op"), "-o", str(tmp_path / "o2"), "--method", "blazepose", "-q"]) == 2


@needs_detect
def test_photo_lift_blends_in_the_detectors_3d(tmp_path):
    from monocap.repnet.fit2d import DETECTOR_3D_WEIGHT
    assert main(["lift", str(FIXTURE), "-o", str(tmp_path / "a"), "-q", "--formats", "npz"]) == 0
    rep = json.loads((tmp_path / "a" / "report.json").read_text())
    assert rep["fit_2d"] and rep["diagnostics"]["detector_3d"]["weight"] == DETECTOR_3D_WEIGHT
    assert rep["diagnostics"]["detector_3d"]["frames"] == 1
    assert main(["lift", str(FIXTURE), "-o", str(tmp_path / "b"), "-q", "--formats", "npz", "--detector-3d", "0"]) == 0
    rep0 = json.loads((tmp_path / "b" / "report.json").read_text())
    assert "detector_3d" not in rep0["diagnostics"]
    Xa = load_monocap_npz(tmp_path / "a" / "astronaut_256.npz")["poses_3d"]
    Xb = load_monocap_npz(tmp_path / "b" / "astronaut_256.npz")["poses_3d"]
    assert np.abs(Xa - Xb).max() > 0.01                      # metres: the blend moved the pose
    # the 2D file the lift wrote keeps the detector's 3D: lifting it again as a photo gives the same 3D
    assert main(["lift", str(tmp_path / "a" / "astronaut_256_2d.npz"), "-o", str(tmp_path / "d"), "-q", "--formats",
                 "npz", "--mode", "photos"]) == 0
    Xd = load_monocap_npz(tmp_path / "d" / "astronaut_256_2d.npz")["poses_3d"]
    np.testing.assert_allclose(Xd, Xa, atol=1e-6)
    with pytest.raises(SystemExit) as e:                      # argparse: the range
        main(["lift", str(FIXTURE), "-o", str(tmp_path / "c"), "-q", "--detector-3d", "1.5"])
    assert e.value.code == 2
    for bad in (["--detector-3d", "0.5", "--method", "kcs"], ["--detector-3d", "0.5", "--fit-2d", "off"]):
        assert main(["lift", str(FIXTURE), "-o", str(tmp_path / "c"), "-q", *bad]) == 2
    assert not (tmp_path / "c").exists()
