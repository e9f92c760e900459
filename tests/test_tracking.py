"""monocap.tracking: several people through a keypoint sequence (Hungarian matching, motion
prediction, gaps, noise), on synthetic scenes from the CMU walk (tests/people_scenes.py)."""
import json
import time

import numpy as np
import pytest
from people_scenes import boxes_overlap, coco_rows, crossing, truth_of, walkers

from monocap.errors import InputError
from monocap.io.keypoints import read_coco_people, read_keypoint_file, read_openpose_people, write_openpose
from monocap.tracking import gaps, people_to_lift, track_arrays, track_people


def _detections(W, present=None):
    """Per-frame detection lists of ``(T, N, 17, 2)`` people and which ground-truth person each is."""
    T, N = W.shape[:2]
    present = np.ones((T, N), bool) if present is None else present
    P = [W[t][present[t]] for t in range(T)]
    C = [np.full((int(present[t].sum()), 17), 0.9) for t in range(T)]
    who = [np.flatnonzero(present[t]) for t in range(T)]
    return P, C, who


def _followed(track, who) -> list[int]:
    """The ground-truth person of each of the track's detections."""
    return [int(who[f][d]) for f, d in zip(track.frames, track.index)]


def test_two_people_crossing_keep_their_ids(tmp_path):
    W = crossing(T=60)
    overlap = boxes_overlap(W[:, 0], W[:, 1])
    # the scene is a real crossing: the boxes overlap in the middle frames, not at the ends
    assert overlap[25:33].all() and not overlap[:20].any() and not overlap[40:].any()
    path = tmp_path / "two_people.json"
    path.write_text(json.dumps(coco_rows(W, seed=1)))        # shuffled order within each frame
    people = read_coco_people(path)
    assert people.num_frames == 60 and people.max_per_frame == 2
    P, C = people.arrays()
    tracks = track_people(P, C, max_gap=30)
    assert [(tr.id, tr.first, tr.last, len(tr.frames)) for tr in tracks] == [(1, 0, 59, 60), (2, 0, 59, 60)]
    # 0 id swaps: every detection of a track is one and the same ground-truth person, a different one per track
    followed = []
    for tr in tracks:
        X, M = track_arrays(tr, P, C)
        truth = {truth_of(X[t], W[t]) for t in range(60)}
        assert len(truth) == 1, (tr.id, truth)
        followed.append(truth.pop())
        np.testing.assert_allclose(X, W[:, followed[-1]], atol=2e-3)
    assert sorted(followed) == [0, 1]


def test_crossing_with_the_far_person_hidden_bridges_the_gap():
    W = crossing(T=60, seed=2)
    present = np.ones((60, 2), bool)
    hidden = boxes_overlap(W[:, 0], W[:, 1])
    present[hidden, 1] = False                       # the person further back is behind the other one
    P, C, who = _detections(W, present)
    tracks = track_people(P, C, max_gap=30)
    assert len(tracks) == 2
    assert [sorted(set(_followed(tr, who))) for tr in tracks] == [[0], [1]]
    assert tracks[0].bridged == 0 and tracks[1].bridged == hidden.sum() == 8
    assert gaps(tracks[1]) == [(int(np.flatnonzero(hidden)[0]), int(np.flatnonzero(hidden)[-1]))]


def _overtaking(seed, hide, noise_px=8.0, missing=0.3):
    """A fast walker (15 px / frame) passes a slow one (5 px / frame) of the same size, facing the same
    way at the same depth: the pose shapes do not tell them apart, only their motion does.  8 px
    keypoint noise and 30 % of the joints missing; ``hide``: the slow one hidden while they overlap."""
    T = 60
    t = np.arange(T)
    W = walkers(np.stack([100 + 15.0 * t, 100 + 10.0 * T / 2 + 5.0 * t]), [700.0, 700.0], [300.0, 300.0],
                seed=seed, noise_px=noise_px)
    present = np.ones((T, 2), bool)
    if hide:
        present[boxes_overlap(W[:, 0], W[:, 1]), 1] = False
    P, C, who = _detections(W, present)
    rng = np.random.default_rng(100 + seed)
    C = [np.where(rng.random(c.shape) < missing, 0.0, c) for c in C]
    return P, C, who, present


def test_overtaking_look_alikes_keep_their_ids_by_their_motion():
    """0 swaps on 20 scenes; with the velocity forced to 0 (no motion prediction) the same tracker
    swapped the ids in 11 of these 20."""
    for seed in range(20):
        P, C, who, _ = _overtaking(seed, hide=False)
        tracks = track_people(P, C, max_gap=30)
        assert sorted(sorted(set(_followed(tr, who))) for tr in tracks) == [[0], [1]], seed


def test_overtaking_under_occlusion_keeps_the_ids():
    """The slow one hidden for the 17-19 frames they overlap: 0 swaps on 20 scenes; without the
    matching cascade (all ages in one assignment) 8 of these 20 swapped."""
    for seed in range(20):
        P, C, who, present = _overtaking(seed, hide=True)
        assert (~present[:, 1]).sum() >= 15
        tracks = track_people(P, C, max_gap=30)
        assert sorted(sorted(set(_followed(tr, who))) for tr in tracks) == [[0], [1]], seed
        assert sorted(tr.bridged for tr in tracks) == [0, (~present[:, 1]).sum()]


def test_a_person_leaving_for_a_few_frames_keeps_the_id_within_the_gap():
    W = crossing(T=60)
    present = np.ones((60, 2), bool)
    present[20:28, 0] = False                        # person 0 out of view for 8 frames
    P, C, who = _detections(W, present)
    tracks = track_people(P, C, max_gap=30)
    assert len(tracks) == 2 and _followed(tracks[0], who) == [0] * 52
    assert gaps(tracks[0]) == [(20, 27)] and tracks[0].bridged == 8
    # a gap longer than max_gap ends the track: the person comes back as a new one, numbered later
    tracks = track_people(P, C, max_gap=5)
    assert [(tr.first, tr.last, sorted(set(_followed(tr, who)))) for tr in tracks] == \
        [(0, 19, [0]), (0, 59, [1]), (28, 59, [0])]


def test_a_spurious_one_frame_detection_is_no_track():
    W = crossing(T=60)
    P, C, who = _detections(W)
    ghost = W[30, 0] + [300.0, -250.0]               # a poster, a reflection: seen once
    P[30] = np.concatenate([P[30], ghost[None]])
    C[30] = np.concatenate([C[30], np.full((1, 17), 0.9)])
    assert len(track_people(P, C, max_gap=30)) == 2
    assert len(track_people(P, C, max_gap=30, min_length=1)) == 3
    # a near copy of a person (one person reported twice) starts no track even when every length counts
    P[10] = np.concatenate([P[10], P[10][:1] + 1.0])
    C[10] = np.concatenate([C[10], C[10][:1]])
    assert len(track_people(P, C, max_gap=30, min_length=1)) == 3


def test_tracks_are_numbered_in_order_of_first_appearance():
    W = crossing(T=40)
    present = np.ones((40, 2), bool)
    present[:10, 0] = False                          # the larger person walks in at frame 10
    P, C, who = _detections(W, present)
    tracks = track_people(P, C, max_gap=30)
    assert [(tr.id, tr.first, _followed(tr, who)[0]) for tr in tracks] == [(1, 0, 1), (2, 10, 0)]
    # in the same first frame, the larger first (person 0 is 300 px, person 1 260 px tall)
    P, C, who = _detections(W[:, ::-1])
    assert [_followed(tr, who)[0] for tr in track_people(P, C)] == [1, 0]


def test_joints_missing_and_frames_without_anyone():
    W = crossing(T=30)
    P, C, who = _detections(W)
    rng = np.random.default_rng(0)
    for t in range(30):
        C[t][rng.random(C[t].shape) < 0.3] = 0.0    # 30 % of the joints missing
    P[12], C[12] = np.zeros((0, 17, 2)), np.zeros((0, 17))
    C[13][:] = 0.0                                   # detections without a confident joint are ignored
    tracks = track_people(P, C, max_gap=5)
    assert [sorted(set(_followed(tr, who))) for tr in tracks] == [[0], [1]]
    assert all(gaps(tr) == [(12, 13)] for tr in tracks)


def test_bad_tracker_input():
    P = [np.zeros((2, 17, 2))] * 3
    with pytest.raises(InputError, match="3 frames of points but 2"):
        track_people(P, [np.ones((2, 17))] * 2)
    with pytest.raises(InputError, match=r"frame 1 has points \(2, 17, 2\) and confidence \(2, 16\)"):
        track_people(P, [np.ones((2, 17)), np.ones((2, 16)), np.ones((2, 17))])
    with pytest.raises(InputError, match="max_gap"):
        track_people(P, [np.ones((2, 17))] * 3, max_gap=-1)
    with pytest.raises(InputError, match="min_length"):
        track_people(P, [np.ones((2, 17))] * 3, min_length=0)
    assert track_people([], []) == []


def test_five_people_for_1000_frames_no_swaps_and_time():
    T, N = 1000, 5
    t = np.arange(T)
    rng = np.random.default_rng(1)
    # walking back and forth across the same 800 px: 2499 frame-pairs with overlapping boxes
    x = np.stack([640 + 400 * np.sin(2 * np.pi * t / rng.uniform(150, 400) + rng.uniform(0, 6.3)) for _ in range(N)])
    W = walkers(x, [700, 690, 680, 670, 660], [300, 290, 280, 270, 260], seed=1)
    P, C, who = _detections(W)
    t0 = time.perf_counter()
    tracks = track_people(P, C, max_gap=30)
    dt = time.perf_counter() - t0
    assert [sorted(set(_followed(tr, who))) for tr in tracks] == [[i] for i in range(N)]
    print(f"track_people: {T} frames x {N} people in {dt * 1000:.0f} ms")


# ------------------------------------------------------------------------------------------- readers
def _openpose_two(folder, W, present=None):
    """An OpenPose folder with the people of ``W`` ``(T, N, 17, 2)`` (in the frames ``present`` ``(T, N)``)."""
    present = np.ones(W.shape[:2], bool) if present is None else present
    for i in range(W.shape[1]):
        write_openpose(folder / f"p{i}", W[:, i], np.where(present[:, i, None], 0.9, 0.0) * np.ones(17))
    for k, f in enumerate(sorted((folder / "p0").glob("*.json"))):
        doc = json.loads(f.read_text())
        for i in range(1, W.shape[1]):
            doc["people"] += json.loads((folder / f"p{i}" / f.name).read_text())["people"]
        doc["people"] = doc["people"][::-1] if k % 2 else doc["people"]
        (folder / f.name).write_text(json.dumps(doc))


def test_openpose_folder_with_two_people(tmp_path):
    W = crossing(T=40)
    _openpose_two(tmp_path, W)
    people = read_openpose_people(tmp_path)
    assert people.num_frames == 40 and people.max_per_frame == 2 and people.layout == "openpose body25"
    kp = read_keypoint_file(tmp_path)                # the one-person reader: the largest, followed
    assert kp.people is not None and kp.failed == {}
    persons, info = people_to_lift(kp, "all", fps=30.0)
    assert [s for s, _ in persons] == ["_person1", "_person2"] and info["tracked"] == 2
    assert info["max_gap_frames"] == 30 and info["tracks"][1]["frames_detected"] == 40
    for (_, k), truth in zip(persons, (0, 1)):
        assert k.num_frames == 40 and k.failed == {}
        np.testing.assert_allclose(k.keypoints_2d, W[:, truth], atol=1e-3)


def test_people_to_lift_keeps_todays_pick_where_it_should(tmp_path):
    W = crossing(T=30)
    one = tmp_path / "one.json"
    one.write_text(json.dumps(coco_rows(W[:, :1])))
    kp = read_keypoint_file(one)
    assert people_to_lift(kp, "all") == ([("", kp)], None)       # one person: today's result, no note
    two = tmp_path / "two.json"
    two.write_text(json.dumps(coco_rows(W)))
    kp = read_keypoint_file(two)
    persons, info = people_to_lift(kp, "largest")
    assert persons == [("", kp)] and info["max_in_a_frame"] == 2 and "largest" in info["note"]
    persons, info = people_to_lift(kp, "auto", photos=True)
    assert persons == [("", kp)] and "photos are not tracked" in info["note"]
    kp.people = None                                            # a detector's keypoints: one person
    persons, info = people_to_lift(kp, "all")
    assert persons == [("", kp)] and "one person per frame" in info["note"]
    assert people_to_lift(kp, "auto") == ([("", kp)], None)
    with pytest.raises(InputError, match="--people must be one of auto, all, largest"):
        people_to_lift(kp, "everyone")


def test_people_to_lift_with_one_real_person_and_noise(tmp_path):
    """A one-frame ghost next to one walker: one track, lifted under the plain name over every frame."""
    W = crossing(T=30)
    path = tmp_path / "ghost.json"
    path.write_text(json.dumps(coco_rows(W[:, :1], extra=[(5, W[5, 0] + [400.0, 0.0])])))
    kp = read_keypoint_file(path)
    persons, info = people_to_lift(kp, "all")
    assert [s for s, _ in persons] == [""] and info["tracked"] == 1 and info["detections_not_tracked"] == 1
    np.testing.assert_allclose(persons[0][1].keypoints_2d, W[:, 0], atol=1e-3)
    # nothing long enough to track (every other frame missing, no gap allowed): today's pick, said so
    present = np.ones((30, 2), bool)
    present[1::2] = False
    _openpose_two(tmp_path / "flicker", W, present)         # COCO results cannot hold a frame without anyone
    kp = read_keypoint_file(tmp_path / "flicker")
    persons, info = people_to_lift(kp, "all", max_gap=0)
    assert persons == [("", kp)] and info["tracked"] == 1 and "no person was tracked for 5 frames" in info["note"]
    persons, info = people_to_lift(kp, "all", max_gap=1)
    assert [s for s, _ in persons] == ["_person1", "_person2"] and info["tracks"][0]["frames_bridged"] == 14
