"""`monocap lift` and `monocap batch` on keypoint files with several people: one result per tracked
person (`<stem>_person<N>.*`), the tracks in report.json; one person: today's outputs and names."""
import json
from pathlib import Path

import numpy as np
import pytest
from people_scenes import coco_rows, crossing, truth_of

from monocap.cli import main
from monocap.io.keypoints import read_coco_results
from monocap.io.npz import load_monocap_npz

pytest.importorskip("torch")
try:
    import cv2
except ImportError:
    cv2 = None
KINDS = ("npz", "json", "csv", "bvh", "viewer")


def _names(stem):
    return {f"{stem}.npz", f"{stem}.json", f"{stem}.csv", f"{stem}.bvh", f"{stem}_viewer.html"}


def _two_people(path: Path, T: int = 60, **kw) -> np.ndarray:
    W = crossing(T=T)
    path.write_text(json.dumps(coco_rows(W, **kw)))
    return W


def test_lift_two_people_crossing_gives_one_result_each(tmp_path, capsys):
    W = _two_people(tmp_path / "two_people.json", extra=[(30, crossing(T=60)[30, 0] + [350.0, -250.0])])
    out = tmp_path / "out"
    assert main(["lift", str(tmp_path / "two_people.json"), "-o", str(out)]) == 0
    msg = capsys.readouterr().out
    assert "person 1: frames 0-59, 60 detected, 0 bridged, 60 lifted" in msg and "person 2: frames 0-59" in msg
    render = {f"two_people_person{n}_render.mp4" for n in (1, 2)} if cv2 is not None else set()
    assert {p.name for p in out.iterdir()} == _names("two_people_person1") | _names("two_people_person2") | render \
        | {"report.json"}
    rep = json.loads((out / "report.json").read_text())
    people = rep["people"]
    assert people["tracked"] == 2 and people["max_in_a_frame"] == 3 and people["detections_not_tracked"] == 1
    assert rep["frames"] == 60 and rep["lifted"] == 60 and rep["failed"] == {}
    followed = []
    for n, tr in enumerate(people["tracks"], 1):
        assert (tr["person"], tr["first_frame"], tr["last_frame"], tr["frames_detected"], tr["frames_bridged"],
                tr["gaps"], tr["lifted"]) == (n, 0, 59, 60, 0, [], 60)
        assert set(tr["outputs"]) == set(KINDS) | ({"render"} if cv2 is not None else set())
        assert all(Path(v).name.startswith(f"two_people_person{n}") for v in tr["outputs"].values())
        assert rep["outputs"][f"person{n}_npz"] == tr["outputs"]["npz"]
        # end to end, 0 id swaps: each person's file holds one ground-truth person in every frame
        d = load_monocap_npz(out / f"two_people_person{n}.npz")
        truth = {truth_of(d["detections_coco17"][t], W[t]) for t in range(60)}
        assert len(truth) == 1 and d["poses_3d"].shape == (60, 17, 3) and d["lifted"].all()
        followed.append(truth.pop())
        doc = json.loads((out / f"two_people_person{n}.json").read_text())
        assert [f["name"] for f in doc["frames"]] == [str(t) for t in range(60)]
    assert followed == [0, 1]


def test_lift_person_out_of_view_and_a_late_one(tmp_path):
    """Person 0 out of view for frames 20-27 (bridged), person 1 only from frame 10 on: each output
    covers its person's frames, the gap interpolated and reported."""
    W = crossing(T=40)
    present = np.ones((40, 2), bool)
    present[20:28, 0] = False
    present[:10, 1] = False
    (tmp_path / "p.json").write_text(json.dumps(coco_rows(W, present)))
    out = tmp_path / "out"
    assert main(["lift", str(tmp_path / "p.json"), "-o", str(out), "-q", "--render", "none", "--method", "kcs"]) == 0
    rep = json.loads((out / "report.json").read_text())
    t1, t2 = rep["people"]["tracks"]
    assert (t1["first_frame"], t1["last_frame"], t1["gaps"], t1["frames_bridged"], t1["lifted"]) == \
        (0, 39, [[20, 27]], 8, 32)
    assert t1["failed"] == {str(t): "person not detected" for t in range(20, 28)}
    assert (t2["first_frame"], t2["last_frame"], t2["frames_detected"], t2["lifted"]) == (10, 39, 30, 30)
    d2 = load_monocap_npz(out / "p_person2.npz")
    assert d2["poses_3d"].shape == (30, 17, 3) and list(d2["frame_names"][:2]) == ["10", "11"]
    d1 = load_monocap_npz(out / "p_person1.npz")
    assert (~d1["lifted"]).sum() == 8 and np.isfinite(d1["poses_3d"]).all()     # the gap interpolated
    assert rep["lifted"] == 40 and rep["failed"] == {}


def test_one_person_file_keeps_todays_outputs_and_largest_is_todays_pick(tmp_path):
    W = crossing(T=30)
    (tmp_path / "one.json").write_text(json.dumps(coco_rows(W[:, :1])))
    (tmp_path / "two.json").write_text(json.dumps(coco_rows(W)))
    args = ["-q", "--render", "none", "--method", "kcs"]
    assert main(["lift", str(tmp_path / "one.json"), "-o", str(tmp_path / "o1"), *args]) == 0
    assert {p.name for p in (tmp_path / "o1").iterdir()} == _names("one") | {"report.json"}
    assert "people" not in json.loads((tmp_path / "o1" / "report.json").read_text())
    # --people largest: the one-person reader's pick (today's behaviour), under today's names
    assert main(["lift", str(tmp_path / "two.json"), "-o", str(tmp_path / "o2"), "--people", "largest", *args]) == 0
    assert {p.name for p in (tmp_path / "o2").iterdir()} == _names("two") | {"report.json"}
    d = load_monocap_npz(tmp_path / "o2" / "two.npz")
    np.testing.assert_array_equal(d["detections_coco17"], read_coco_results(tmp_path / "two.json").keypoints_2d)
    assert json.loads((tmp_path / "o2" / "report.json").read_text())["people"]["option"] == "largest"
    # and the same person lifted alone gives the same numbers as in its own file
    assert main(["lift", str(tmp_path / "two.json"), "-o", str(tmp_path / "o3"), *args]) == 0
    one = load_monocap_npz(tmp_path / "o1" / "one.npz")
    p1 = load_monocap_npz(tmp_path / "o3" / "two_person1.npz")
    np.testing.assert_array_equal(p1["detections_coco17"], one["detections_coco17"])
    np.testing.assert_allclose(p1["poses_3d"], one["poses_3d"], atol=1e-9)


def test_track_options(tmp_path, capsys):
    _two_people(tmp_path / "two.json", T=30)
    args = ["-q", "--render", "none", "--method", "kcs"]
    assert main(["lift", str(tmp_path / "two.json"), "-o", str(tmp_path / "o"), "--people", "largest",
                 "--track-gap", "3", *args]) == 2
    assert "--track-gap and --track-min apply to --people all or auto" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["lift", str(tmp_path / "two.json"), "-o", str(tmp_path / "o"), "--track-min", "0", *args])
    assert e.value.code == 2 and "--track-min: must be an integer >= 1, got '0'" in capsys.readouterr().err
    assert main(["lift", str(tmp_path / "two.json"), "-o", str(tmp_path / "o"), "--track-gap", "2",
                 "--track-min", "30", *args]) == 0
    people = json.loads((tmp_path / "o" / "report.json").read_text())["people"]
    assert (people["max_gap_frames"], people["min_track_frames"], people["tracked"]) == (2, 30, 2)


def test_a_person_that_cannot_be_lifted_does_not_stop_the_others(tmp_path, monkeypatch):
    import monocap.pipeline as pipeline
    from monocap.errors import InputError
    _two_people(tmp_path / "two.json", T=20)
    real = pipeline.lift_keypoints

    def lift(kp, *a, **k):
        if kp.source.endswith("(person 2)"):
            raise InputError("no frame with a person to lift")
        return real(kp, *a, **k)
    monkeypatch.setattr(pipeline, "lift_keypoints", lift)
    rep = pipeline.run_lift(tmp_path / "two.json", tmp_path / "o", method="kcs", render="none", progress=False,
                            log=lambda m: None)
    assert {p.name for p in (tmp_path / "o").iterdir()} == _names("two_person1") | {"report.json"}
    assert rep["people"]["tracks"][1]["error"] == "no frame with a person to lift"
    assert rep["notes"] == ["person 2: not lifted: no frame with a person to lift"]
    assert set(rep["outputs"]) == {f"person1_{k}" for k in KINDS}


def test_detector_input_with_people_all_says_one_person(tmp_path, monkeypatch):
    from test_pipeline import _fake_video

    from monocap.pipeline import run_lift
    clip = _fake_video(monkeypatch, tmp_path, person_in=(0, 1, 2, 3))
    logged = []
    rep = run_lift(clip, tmp_path / "out", method="kcs", render="none", people="all", progress=False,
                   log=logged.append)
    assert "one person per frame" in rep["people"]["note"] and any("one person per frame" in m for m in logged)
    assert (tmp_path / "out" / "clip.npz").exists()


def test_batch_item_with_two_people(tmp_path):
    from monocap.batch import LEDGER_NAME, LocalEngine, run_batch
    inp = tmp_path / "in"
    inp.mkdir()
    _two_people(inp / "pair.json", T=24)
    (inp / "solo.json").write_text(json.dumps(coco_rows(crossing(T=24)[:, :1])))
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto", "people": "auto", "track_gap": None,
            "track_min": None}
    out = tmp_path / "out"
    s = run_batch([str(inp)], out, opts, engine=LocalEngine(1, max_retries=0), progress=False)
    assert s.failed == 0
    assert {p.name for p in (out / "pair").iterdir()} == _names("pair_person1") | _names("pair_person2") \
        | {"report.json"}
    assert {p.name for p in (out / "solo").iterdir()} == _names("solo") | {"report.json"}
    ledger = {Path(r["input"]).name: r for r in map(json.loads, (out / LEDGER_NAME).read_text().splitlines())}
    pair = ledger["pair.json"]
    assert set(pair["outputs"]) == {f"person{n}_{k}" for n in (1, 2) for k in KINDS} | {"report"}
    assert all((out / v).exists() for v in pair["outputs"].values())
    assert [(p["person"], p["first_frame"], p["last_frame"], p["lifted"]) for p in pair["people"]] == \
        [(1, 0, 23, 24), (2, 0, 23, 24)]
    assert "people" not in ledger["solo.json"]
    # the report in the item's folder names the files where they are, not the temporary folder
    rep = json.loads((out / "pair" / "report.json").read_text())
    assert all(Path(v).parent == out / "pair" for tr in rep["people"]["tracks"] for v in tr["outputs"].values())
    # a second run finds every person's outputs and skips the item
    s = run_batch([str(inp)], out, opts, engine=LocalEngine(1, max_retries=0), progress=False)
    assert s.count("skipped") == 2
    last = [json.loads(x) for x in (out / LEDGER_NAME).read_text().splitlines()][-2:]
    assert any(r.get("people") for r in last)


def test_one_person_among_noise_keeps_the_plain_names(tmp_path, capsys):
    W = crossing(T=30)
    (tmp_path / "ghost.json").write_text(json.dumps(coco_rows(W[:, :1], extra=[(5, W[5, 0] + [400.0, 0.0])])))
    out = tmp_path / "out"
    assert main(["lift", str(tmp_path / "ghost.json"), "-o", str(out), "--render", "none", "--method", "kcs"]) == 0
    assert "person 1: frames 0-29, 30 detected, 0 bridged, 30 lifted" in capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == _names("ghost") | {"report.json"}
    rep = json.loads((out / "report.json").read_text())
    assert rep["people"]["tracked"] == 1 and rep["people"]["detections_not_tracked"] == 1
    assert rep["people"]["tracks"][0]["outputs"] == rep["outputs"]
