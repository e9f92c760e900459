"""OpenPose / COCO keypoint JSON readers and writers."""
import json
import re

import numpy as np
import pytest

from monocap.io.keypoints import (read_coco_results, read_keypoint_file, read_openpose, write_coco_results,
                                  write_openpose)
from monocap.errors import InputError
from monocap.skeleton import convert


def _coco17(T=5, seed=0):
    from monocap.data import demo_walk
    from monocap.simulate import simulate_observations
    P, sk = demo_walk()
    obs = simulate_observations(P[:T], sk, seed=seed)
    # a coco17 person from the h36m17 projection: nose from Neck/Nose, eyes/ears near the head
    W = obs.keypoints_2d
    names = dict(nose="Neck/Nose", left_shoulder="LShoulder", right_shoulder="RShoulder", left_elbow="LElbow",
                 right_elbow="RElbow", left_wrist="LWrist", right_wrist="RWrist", left_hip="LHip", right_hip="RHip",
                 left_knee="LKnee", right_knee="RKnee", left_ankle="LFoot", right_ankle="RFoot",
                 left_eye="Head", right_eye="Head", left_ear="Head", right_ear="Head")
    from monocap.skeleton import COCO17_NAMES
    P2 = np.stack([W[:, sk.index(names[n])] for n in COCO17_NAMES], 1)
    C = np.full(P2.shape[:2], 0.9)
    return P2, C


@pytest.mark.parametrize("layout", ["body25", "coco18"])
def test_openpose_round_trip(tmp_path, layout):
    P, C = _coco17()
    C[2, 3] = 0.0
    write_openpose(tmp_path, P, C, layout=layout)
    kp = read_openpose(tmp_path)
    assert kp.layout == f"openpose {layout}"
    assert kp.keypoints_2d.shape == (5, 17, 2) and kp.failed == {}
    vis = C > 0
    np.testing.assert_allclose(kp.keypoints_2d[vis], P[vis], atol=1e-3)
    np.testing.assert_allclose(kp.confidence, C, atol=1e-4)
    # onward to h36m17: hip centre = mean of the hips
    W, m = convert(kp.keypoints_2d, "coco17", "h36m17", kp.confidence)
    np.testing.assert_allclose(W[:, 0], (P[:, 11] + P[:, 12]) / 2, atol=1e-3)


def test_openpose_follows_one_person_and_reports_empty_frames(tmp_path):
    P, C = _coco17(T=4)
    write_openpose(tmp_path, P, C)
    # add a bigger second person far away in frame 0... and a second one near frame 2's person
    files = sorted(tmp_path.glob("*.json"))
    for k, f in enumerate(files):
        d = json.loads(f.read_text())
        other = d["people"][0]["pose_keypoints_2d"][:]
        # the distractor: shifted by +400 px in x, 1.5x larger about its first point
        arr = np.array(other).reshape(-1, 3)
        arr[:, :2] = (arr[:, :2] - arr[0, :2]) * (1.5 if k == 0 else 1.0) + arr[0, :2] + [400, 0]
        d["people"].insert(0 if k else 1, {"pose_keypoints_2d": arr.reshape(-1).tolist()})
        if k == 3:
            d["people"] = []
        f.write_text(json.dumps(d))
    kp = read_openpose(tmp_path)
    # frame 0 picks the largest (the distractor), later frames follow it, frame 3 is empty
    assert np.allclose(kp.keypoints_2d[1, 0, 0], P[1, 0, 0] + 400, atol=1e-2)
    assert kp.failed == {3: "no person"} and kp.confidence[3].max() == 0


def test_coco_results_round_trip_and_visibility_flags(tmp_path):
    P, C = _coco17(T=3)
    f = write_coco_results(tmp_path / "res.json", P, C, image_ids=[7, 3, 5])
    kp = read_keypoint_file(f)
    assert kp.frame_names == ["3", "5", "7"]
    np.testing.assert_allclose(kp.keypoints_2d[2], P[0], atol=1e-3)
    # COCO ground-truth style flags 0/1/2: visible joints get the detection score
    rows = [{"image_id": 1, "category_id": 1, "score": 0.8,
             "keypoints": np.concatenate([P[0], np.where(np.arange(17)[:, None] == 4, 0, 2)], 1).reshape(-1).tolist()}]
    (tmp_path / "flags.json").write_text(json.dumps(rows))
    kp = read_coco_results(tmp_path / "flags.json")
    assert kp.confidence[0, 4] == 0 and np.isclose(kp.confidence[0, 0], 0.8)


def test_bad_keypoint_files(tmp_path):
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_keypoint_file(tmp_path / "bad.json")
    (tmp_path / "odd.json").write_text(json.dumps({"people": [{"pose_keypoints_2d": [1, 2, 3, 4]}]}))
    with pytest.raises(InputError, match="known layout"):
        read_keypoint_file(tmp_path / "odd.json")
    (tmp_path / "list.json").write_text(json.dumps([{"foo": 1}]))
    with pytest.raises(InputError, match="COCO keypoint results"):
        read_keypoint_file(tmp_path / "list.json")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no \\*.json"):
        read_openpose(tmp_path / "empty")


# ---------------------------------------------------------------------------------- malformed JSON content
_GOOD_PERSON = {"pose_keypoints_2d": [100.0, 200.0, 0.9] * 25}


@pytest.mark.parametrize("doc, needles", [
    ({"people": None}, ['"people" must be a list of objects, got null']),
    ({"people": {"a": 1}}, ['"people" must be a list of objects, got an object']),
    ({"people": [1, 2]}, ['"people"[0] must be an object', "got the number 1"]),
    ({"people": [_GOOD_PERSON, "x"]}, ['"people"[1] must be an object', "the string 'x'"]),
    ({"people": [{"pose_keypoints_2d": "1 2 3"}]},
     ['"people"[0]["pose_keypoints_2d"] must be a flat list of numbers', "got the string"]),
    ({"people": [{"pose_keypoints_2d": 7}]}, ['["pose_keypoints_2d"] must be a flat list', "the number 7"]),
    ({"people": [{"pose_keypoints_2d": [1.0, "2", 3.0] * 25}]},
     ['"people"[0]["pose_keypoints_2d"][1] must be a number', "the string '2'"]),
    ({"people": [{"pose_keypoints_2d": [1.0, None, 3.0] * 25}]}, ['["pose_keypoints_2d"][1] must be a number', "null"]),
    ({"people": [{"pose_keypoints_2d": [True, 2, 0.5] * 25}]}, ['["pose_keypoints_2d"][0] must be a number', "boolean"]),
    ({"people": [{"pose_keypoints_2d": [[1.0, 2.0, 0.5]] * 25}]},    # nested triples: not OpenPose's flat list
     ['["pose_keypoints_2d"][0] must be a number', "a list of 3"]),
    ({"people": [{"pose_keypoints_2d": [1.0] * 74}]}, ['"people"[0]["pose_keypoints_2d"] has 74 numbers', "known layout"]),
    ([{"people": []}], ['top level must be an object with a "people" list', "got a list of 1"]),
    ("people", ["top level must be an object", "the string 'people'"]),
    ({"version": 1.3}, ['no "people" key', "OpenPose"]),
])
def test_openpose_file_with_unexpected_json_types_names_file_key_and_expectation(tmp_path, doc, needles):
    f = tmp_path / "frame_000000000000_keypoints.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(InputError) as ei:
        read_openpose(f)
    msg = str(ei.value)
    assert msg.startswith(str(f) + ":") and "\n" not in msg
    for n in needles:
        assert n in msg, msg
    if isinstance(doc, dict) and "people" in doc:       # read_keypoint_file routes it to the OpenPose reader
        with pytest.raises(InputError, match=re.escape(needles[0])):
            read_keypoint_file(f)


def test_openpose_folder_reports_bad_files_per_frame_like_unreadable_ones(tmp_path):
    P, C = _coco17(T=4)
    files = write_openpose(tmp_path, P, C)
    files[1].write_text(json.dumps({"people": None}))
    files[2].write_text('{"people": [')                  # truncated, as an interrupted OpenPose leaves it
    files[3].write_text(json.dumps({"people": [{"pose_keypoints_2d": ["a"] * 75}]}))
    kp = read_openpose(tmp_path)
    assert kp.num_frames == 4 and sorted(kp.failed) == [1, 2, 3]
    assert files[1].name in kp.failed[1] and '"people" must be a list of objects, got null' in kp.failed[1]
    assert files[2].name in kp.failed[2] and "not valid JSON" in kp.failed[2]
    assert '"people"[0]["pose_keypoints_2d"][0] must be a number' in kp.failed[3]
    assert kp.confidence[1:].max() == 0
    np.testing.assert_allclose(kp.keypoints_2d[0], P[0], atol=1e-3)
    # a folder with no usable file at all fails, with the first file's reason
    files[0].write_text(json.dumps([1, 2]))
    with pytest.raises(InputError) as ei:
        read_openpose(tmp_path)
    msg = str(ei.value)
    assert "none of the 4 *.json files" in msg and files[0].name in msg and "top level must be an object" in msg


def _coco_row(image_id=1, **over):
    row = {"image_id": image_id, "category_id": 1, "keypoints": [10.0, 20.0, 0.9] * 17, "score": 0.8}
    row.update(over)
    return row


@pytest.mark.parametrize("doc, needles", [
    ([_coco_row(), _coco_row(image_id=[3])], ['entry 1: "image_id" must be a number or a string', "a list of 1"]),
    ([_coco_row(image_id={"id": 3})], ['entry 0: "image_id" must be a number or a string', "an object"]),
    ([_coco_row(image_id=None)], ['entry 0: "image_id" must be a number or a string', "null"]),
    ([_coco_row(score="0.9")], ['entry 0: "score" must be a number', "the string '0.9'"]),
    ([_coco_row(), _coco_row(score=None)], ['entry 1: "score" must be a number', "null"]),
    ([_coco_row(keypoints=[[10.0, 20.0, 0.9]] * 17)], ['entry 0: "keypoints"[0] must be a number', "a list of 3"]),
    ([_coco_row(keypoints=[10.0, "20", 0.9] * 17)], ['entry 0: "keypoints"[1] must be a number', "the string '20'"]),
    ([_coco_row(keypoints="10 20 0.9")], ['entry 0: "keypoints" must be a flat list of numbers', "the string"]),
    ([_coco_row(keypoints=[10.0, 20.0, 0.9] * 16 + [1.0, 2.0])], ['entry 0: "keypoints" has 50 numbers', "51"]),
    ([_coco_row(keypoints=[10.0, 20.0, 0.9] * 25)], ['entry 0: "keypoints" has 75 numbers', "17"]),
    ({"images": []}, ["top level must be a list of", "COCO keypoint results", 'got an object without "annotations"']),
    (42, ["top level must be a list of", "got the number 42"]),
    ({"annotations": None}, ['"annotations" must be a list of', "got null"]),
    ([_coco_row(), 5], ["entry 1 must be a", "got the number 5"]),
    ([_coco_row(), {"image_id": 2}], ["entry 1 has no 'keypoints'", "COCO keypoint results"]),
])
def test_coco_results_with_unexpected_json_types_name_file_entry_and_key(tmp_path, doc, needles):
    f = tmp_path / "results.json"
    f.write_text(json.dumps(doc))
    for reader in (read_coco_results, read_keypoint_file):
        with pytest.raises(InputError) as ei:
            reader(f)
        msg = str(ei.value)
        assert msg.startswith(str(f) + ":") and "\n" not in msg
        for n in needles:
            assert n in msg, msg


def test_coco_results_keep_reading_other_categories_and_odd_values(tmp_path):
    rows = [_coco_row(image_id="img_10"), _coco_row(image_id="img_2", keypoints=[10.0, 20.0, 2] * 17, score=10 ** 400),
            # a hand category with 21 keypoints and a list id is not the person category: not read
            {"image_id": [1], "category_id": 2, "keypoints": [1.0, 2.0, 1.0] * 21},
            _coco_row(image_id="img_3", keypoints=[10.0, 20.0, 2] * 17, score=float("nan"))]
    f = tmp_path / "mixed.json"
    f.write_text(json.dumps(rows))
    kp = read_coco_results(f)
    assert kp.frame_names == ["img_2", "img_3", "img_10"]
    # visibility flags with a NaN or beyond-float score: visible joints at confidence 1
    assert np.allclose(kp.confidence[:2], 1.0) and np.allclose(kp.confidence[2], 0.9)
