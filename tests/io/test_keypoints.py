"""OpenPose / COCO keypoint JSON readers and writers."""
import json

import numpy as np
import pytest

from monocap.io.keypoints import (read_coco_results, read_keypoint_file, read_openpose, write_coco_results,
                                  write_openpose)
from monocap.methods.base import InputError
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
