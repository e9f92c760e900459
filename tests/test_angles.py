"""Joint angles: constructed poses of known angles, invariances, and a real CMU walk."""
import csv

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from monocap.angles import ANGLE_NAMES, joint_angles
from monocap.export import write_angles_csv
from monocap.errors import InputError
from monocap.skeleton import get_skeleton

SK = get_skeleton("h36m17")
I = SK.index


def _standing() -> np.ndarray:
    """Neutral standing h36m17 pose (metres, Y up, facing +Z, left at +X): every angle 0."""
    P = np.zeros((17, 3))
    for side, x in (("L", 0.1), ("R", -0.1)):
        P[I(f"{side}Hip")] = [x, 1.0, 0]
        P[I(f"{side}Knee")] = [x, 0.55, 0]
        P[I(f"{side}Foot")] = [x, 0.1, 0]
        P[I(f"{side}Shoulder")] = [2 * x, 1.45, 0]
        P[I(f"{side}Elbow")] = [2 * x, 1.15, 0]
        P[I(f"{side}Wrist")] = [2 * x, 0.9, 0]
    P[I("Hip")] = [0, 1.0, 0]
    P[I("Spine")] = [0, 1.25, 0]
    P[I("Thorax")] = [0, 1.5, 0]
    P[I("Neck/Nose")] = [0, 1.6, 0]
    P[I("Head")] = [0, 1.75, 0]
    return P


def _set_segment(P, a, b, direction, length=None):
    """Move joint ``b`` (and what hangs from it) so that a -> b points along ``direction``."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    old = P[I(b)].copy()
    L = np.linalg.norm(old - P[I(a)]) if length is None else length
    P[I(b)] = P[I(a)] + L * d
    for j in _descendants(I(b)):
        P[j] += P[I(b)] - old
    return P


def _descendants(j):
    out = [c for c, p in enumerate(SK.parents) if p == j]
    for c in list(out):
        out += _descendants(c)
    return out


def _arm(P, side, direction):
    """The whole (straight) arm of ``side`` pointing along ``direction``."""
    P = _set_segment(P, f"{side}Shoulder", f"{side}Elbow", direction)
    return _set_segment(P, f"{side}Elbow", f"{side}Wrist", direction)


def _deg(a):
    return {k: float(v) for k, v in a.items()}


def _only(a, expected, tol=1e-9):
    """Every angle 0 but those in ``expected``."""
    for n in ANGLE_NAMES:
        assert a[n] == pytest.approx(expected.get(n, 0.0), abs=tol), (n, a[n])


def test_neutral_standing_is_all_zero():
    _only(_deg(joint_angles(_standing())), {})


def test_knee_bent_to_90_and_hyperextended():
    P = _set_segment(_standing(), "RKnee", "RFoot", [0, 0, -1])            # shank straight back
    _only(_deg(joint_angles(P)), {"knee_flexion_right": 90.0})
    c, s = np.cos(np.radians(10)), np.sin(np.radians(10))
    P = _set_segment(_standing(), "LKnee", "LFoot", [0, -c, s])             # foot 10 degrees in front: hyperextension
    _only(_deg(joint_angles(P)), {"knee_flexion_left": -10.0})


def test_sitting_hip_and_knee_at_90():
    P = _standing()
    for s in "LR":
        P = _set_segment(P, f"{s}Hip", f"{s}Knee", [0, 0, 1])               # thigh forward
        P = _set_segment(P, f"{s}Knee", f"{s}Foot", [0, -1, 0])             # shank down
    _only(_deg(joint_angles(P)), {"hip_flexion_left": 90, "hip_flexion_right": 90,
                                  "knee_flexion_left": 90, "knee_flexion_right": 90})
    P = _set_segment(_standing(), "RHip", "RKnee", [0, -np.cos(0.3), -np.sin(0.3)])   # thigh back: extension
    a = _deg(joint_angles(P))
    assert a["hip_flexion_right"] == pytest.approx(-np.degrees(0.3))
    assert a["knee_flexion_right"] == pytest.approx(-np.degrees(0.3))       # the shank stayed vertical


def test_arm_raised_forward_overhead_and_back_and_the_elbow():
    P = _arm(_standing(), "L", [0, 0, 1])                                    # forward, horizontal
    _only(_deg(joint_angles(P)), {"shoulder_flexion_left": 90.0})
    P = _arm(_standing(), "R", [0, 1, 0])                                    # overhead
    _only(_deg(joint_angles(P)), {"shoulder_flexion_right": 180.0})
    P = _arm(_standing(), "R", [0, -np.cos(0.5), -np.sin(0.5)])              # back
    _only(_deg(joint_angles(P)), {"shoulder_flexion_right": -np.degrees(0.5)})
    P = _set_segment(_standing(), "LElbow", "LWrist", [0, 0, 1])             # forearm forward, upper arm hanging
    _only(_deg(joint_angles(P)), {"elbow_flexion_left": 90.0})
    P = _set_segment(_standing(), "LElbow", "LWrist", [0, np.cos(0.2), np.sin(0.2)])   # nearly folded
    assert joint_angles(P)["elbow_flexion_left"] == pytest.approx(180 - np.degrees(0.2))


def test_arm_held_out_sideways_has_no_flexion():
    P = _arm(_standing(), "L", [1, 0, 0])
    a = joint_angles(P)
    assert np.isnan(a["shoulder_flexion_left"]) and a["elbow_flexion_left"] == pytest.approx(0.0)
    P = _arm(_standing(), "L", [np.cos(0.4), 0, np.sin(0.4)])                # 23 deg forward of sideways
    assert joint_angles(P)["shoulder_flexion_left"] == pytest.approx(90.0)


def _lean(P, axis, deg):
    """Turn everything above the pelvis about ``axis`` through the Hip joint."""
    R = Rotation.from_rotvec(np.radians(deg) * np.asarray(axis, float)).as_matrix()
    upper = _descendants(I("Spine")) + [I("Spine")]
    P = P.copy()
    P[upper] = (P[upper] - P[I("Hip")]) @ R.T + P[I("Hip")]
    return P


def test_trunk_leaning_forward_30_and_sideways_20():
    # forward: the trunk turns about the left axis (+X) towards +Z; arms go with it, thighs stay vertical
    a = _deg(joint_angles(_lean(_standing(), [1, 0, 0], 30)))
    _only(a, {"trunk_lean_forward": 30.0, "hip_flexion_left": 30.0, "hip_flexion_right": 30.0})
    # sideways: about the forward axis (+Z) a positive turn takes +Y towards -X, the person's right
    a = _deg(joint_angles(_lean(_standing(), [0, 0, 1], 20)))
    _only(a, {"trunk_lean_sideways": 20.0})
    a = _deg(joint_angles(_lean(_standing(), [0, 0, 1], -20)))
    assert a["trunk_lean_sideways"] == pytest.approx(-20.0)
    # both: 15 degrees to the left, then that trunk 25 degrees forward (about the fixed hip axis): each
    # reads as its own (the Cardan order of the module doc)
    P = _lean(_standing(), [0, 0, 1], -15)
    P = _lean(P, [1, 0, 0], 25)
    a = _deg(joint_angles(P))
    assert a["trunk_lean_forward"] == pytest.approx(25.0) and a["trunk_lean_sideways"] == pytest.approx(-15.0)


def _random_poses(n=40, seed=0):
    """Random but plausible poses: every limb segment of the standing pose turned at random."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        P = _lean(_standing(), [1, 0, 0], rng.uniform(-20, 40))
        for a, b in (("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
                     ("LHip", "LKnee"), ("LKnee", "LFoot"), ("RHip", "RKnee"), ("RKnee", "RFoot")):
            d = P[I(b)] - P[I(a)]
            P = _set_segment(P, a, b, d / np.linalg.norm(d) + rng.normal(0, 0.5, 3))
        out.append(P)
    return np.array(out)


def test_invariances_turning_moving_and_mirroring():
    P = _random_poses()
    a = joint_angles(P)
    # turning about the vertical and moving: every angle the same
    yaw = Rotation.from_euler("y", 1.234).as_matrix()
    b = joint_angles(P @ yaw.T + np.array([3.0, -1.0, 7.0]))
    for n in ANGLE_NAMES:
        np.testing.assert_allclose(b[n], a[n], atol=1e-9, equal_nan=True)
    # any rotation: the angles between body segments the same (only the trunk lean refers to the vertical)
    R = Rotation.random(random_state=3).as_matrix()
    c = joint_angles(P @ R.T)
    for n in ANGLE_NAMES[:8]:
        np.testing.assert_allclose(c[n], a[n], atol=1e-9, equal_nan=True)
    assert not np.allclose(c["trunk_lean_forward"], a["trunk_lean_forward"])
    # mirror image (x -> -x, left and right swapped): left and right angles swap, sideways lean flips
    swap = list(range(17))
    for lft, rgt in zip(SK.left, SK.right):
        swap[lft], swap[rgt] = rgt, lft
    M = (P * np.array([-1.0, 1.0, 1.0]))[:, swap]
    m = joint_angles(M)
    for n in ANGLE_NAMES[:8]:
        other = n.replace("left", "RIGHT").replace("right", "left").replace("RIGHT", "right")
        np.testing.assert_allclose(m[n], a[other], atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(m["trunk_lean_sideways"], -a["trunk_lean_sideways"], atol=1e-9)
    np.testing.assert_allclose(m["trunk_lean_forward"], a["trunk_lean_forward"], atol=1e-9)


def test_vectorised_shapes_and_nan_frames():
    P = _random_poses(12).reshape(3, 4, 17, 3)
    P[1, 2] = np.nan
    a = joint_angles(P)
    flat = joint_angles(P.reshape(12, 17, 3))
    for n in ANGLE_NAMES:
        assert a[n].shape == (3, 4)
        np.testing.assert_array_equal(a[n].reshape(12), flat[n])
        assert np.isnan(a[n][1, 2])
    with pytest.raises(InputError, match=r"\(\.\.\., 17, 3\)"):
        joint_angles(np.zeros((5, 16, 3)))
    with pytest.raises(InputError, match="lacks the joints"):
        joint_angles(np.zeros((5, 17, 2 + 1)), "coco17")


def test_cmu_walk_has_the_angles_of_walking():
    """CMU 35_01 (mocap, shipped in monocap/data), 90 frames at 30 Hz."""
    from monocap.data import demo_walk
    P, sk = demo_walk()
    a = joint_angles(P, sk)
    for side in ("left", "right"):
        knee, hip = a[f"knee_flexion_{side}"], a[f"hip_flexion_{side}"]
        assert np.isfinite(knee).all() and np.isfinite(hip).all()
        # knee: near straight at heel strike, ~60-70 degrees in swing; never hyperextended much
        assert 0 <= knee.min() < 20 and 55 < knee.max() < 85, (side, knee.min(), knee.max())
        # hip: ~30 degrees flexion at heel strike, some extension at push off
        assert 20 < hip.max() < 45 and -25 < hip.min() < 0, (side, hip.min(), hip.max())
        assert 5 < a[f"elbow_flexion_{side}"].min() and a[f"elbow_flexion_{side}"].max() < 60
        assert np.abs(a[f"shoulder_flexion_{side}"]).max() < 30            # arms swing, not raised
        # 3 s of walking, 2.5-3 gait cycles: the knee flexes past 50 degrees in 2 or 3 separate swings
        swing = knee > 50
        assert np.count_nonzero(np.diff(swing.astype(int)) == 1) + swing[0] in (2, 3), side
    # the swings alternate: never both knees flexed past 50 degrees at once, and each leg swings
    assert not ((a["knee_flexion_left"] > 50) & (a["knee_flexion_right"] > 50)).any()
    # in swing the hip is flexed (the thigh forward): knee and hip peaks of one leg come together
    for side in ("left", "right"):
        assert a[f"hip_flexion_{side}"][a[f"knee_flexion_{side}"] > 50].mean() > 10
    assert np.abs(a["trunk_lean_forward"]).max() < 10 and np.abs(a["trunk_lean_sideways"]).max() < 10


def test_angles_csv(tmp_path):
    P = _random_poses(5)
    P[2] = np.nan
    a = joint_angles(P)
    path = write_angles_csv(tmp_path / "x_angles.csv", a, 25.0, ["ok", "ok", "no person", "=cmd", "ok"])
    rows = list(csv.reader(open(path)))
    assert rows[0] == ["frame", "time_s", "status"] + [f"{n}_deg" for n in ANGLE_NAMES]
    assert len(rows) == 6 and rows[3][:3] == ["2", "0.080000", "no person"] and rows[3][3:] == [""] * 10
    assert rows[4][2] == "'=cmd"                                 # no formula for a spreadsheet
    np.testing.assert_allclose([float(v) for v in rows[1][3:]], [a[n][0] for n in ANGLE_NAMES], atol=0.005)
    with pytest.raises(InputError, match="statuses"):
        write_angles_csv(tmp_path / "y.csv", a, 25.0, ["ok"])
