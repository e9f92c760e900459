"""The lift BVH as Blender and other tools read it: checked with the third-party reader ``bvhio``.

bvhio (its own parser and forward kinematics, built on PyGLM) must see our hierarchy, frame count
and frame time, put every joint where our fit has it, stand the figure in a T-pose at zero
rotations, and find the lowest foot on the floor.
"""
from pathlib import Path

import numpy as np
import pytest

from monocap.data import demo_walk
from monocap.io.bvh import read_bvh, write_bvh
from monocap.kinematics import fit_kinematics, floor_height, foot_joints, t_pose
from monocap.skeleton import get_skeleton

bvhio = pytest.importorskip("bvhio")


def _walk_fit():
    P, sk = demo_walk()
    # a lifted-looking sequence: turned about the vertical, far from the origin, noisy bones
    yaw = np.array([[np.cos(1.0), 0, np.sin(1.0)], [0, 1, 0], [-np.sin(1.0), 0, np.cos(1.0)]])
    Q = P @ yaw.T + np.array([0.4, -1.3, -3.5]) + np.random.default_rng(5).normal(0, 0.005, P.shape)
    return fit_kinematics(Q, sk), sk


def _bvhio_positions(path: Path, names, frames) -> np.ndarray:
    """World positions (file units) of the joints ``names`` in ``frames``, by bvhio's forward kinematics."""
    root = bvhio.readAsHierarchy(str(path))
    layout = {j.Name: j for j, _, _ in root.layout()}
    out = []
    for t in frames:
        root.loadPose(t)
        out.append([np.array(layout[n].PositionWorld) for n in names])
    return np.array(out)


def test_bvhio_reads_our_hierarchy_timing_and_positions(tmp_path):
    fit, sk = _walk_fit()
    path = write_bvh(tmp_path / "walk.bvh", fit, 30.0, floor=True)
    bvh = bvhio.readAsBvh(str(path))
    assert bvh.FrameCount == 90
    assert abs(bvh.FrameTime - 1 / 30) < 1e-10
    root = bvhio.readAsHierarchy(str(path))
    names = [n.replace("/", "_") for n in sk.joints]
    assert [j.Name for j, _, _ in root.layout()] == names         # h36m17's order is depth first
    floor = floor_height(fit.positions, sk)
    assert floor < -1.0                                            # the fit stands ~1.3 m below the origin
    expected = (fit.positions - np.array([0.0, floor, 0.0])) * 100  # cm, on the floor
    frames = list(range(0, 90, 7))
    got = _bvhio_positions(path, names, frames)
    err_cm = np.linalg.norm(got - expected[frames], axis=-1)
    assert err_cm.max() < 1e-3, err_cm.max()                       # 6-decimal text: ~1e-5 cm
    # and our own reader agrees with bvhio on every frame
    m = read_bvh(path, scale=0.01, include_end_sites=False)
    np.testing.assert_allclose(m.poses_3d * 100, expected, atol=1e-3)


def test_feet_on_the_floor(tmp_path):
    fit, sk = _walk_fit()
    path = write_bvh(tmp_path / "walk.bvh", fit, 30.0, floor=True)
    feet = foot_joints(sk)
    assert [sk.joints[j] for j in feet] == ["RFoot", "LFoot"]
    y = _bvhio_positions(path, [sk.joints[j] for j in feet], range(90))[..., 1]      # cm
    assert abs(y.min()) < 1e-3                                     # the lowest foot touches y = 0 ...
    assert (y > -1e-3).all()                                       # ... and no foot is ever below it
    # a walk: each foot is on the ground (within 3 cm of the floor) in some frames and lifts off in others
    for k in range(2):
        assert (y[:, k] < 3).any() and y[:, k].max() > 8
    # without floor the root motion is the fit's own
    m = read_bvh(write_bvh(tmp_path / "raw.bvh", fit, 30.0), scale=0.01, include_end_sites=False)
    np.testing.assert_allclose(m.poses_3d[:, 0], fit.root, atol=1e-7)


def test_zero_rotations_stand_in_a_t_pose(tmp_path):
    fit, sk = _walk_fit()
    path = write_bvh(tmp_path / "walk.bvh", fit, 30.0, floor=True)
    root = bvhio.readAsHierarchy(str(path))
    root.loadRestPose()
    P = {j.Name: np.array(j.PositionWorld) for j, _, _ in root.layout()}
    j = {n: P[n] for n in P}

    def unit(a, b):          # bvhio computes in float32
        d = j[b] - j[a]
        return d / np.linalg.norm(d)
    for side, sign in (("L", 1.0), ("R", -1.0)):
        # arms straight out sideways (left at +X), legs straight down, Y up
        np.testing.assert_allclose(unit(f"{side}Shoulder", f"{side}Elbow"), [sign, 0, 0], atol=1e-6)
        np.testing.assert_allclose(unit(f"{side}Elbow", f"{side}Wrist"), [sign, 0, 0], atol=1e-6)
        np.testing.assert_allclose(unit(f"{side}Hip", f"{side}Knee"), [0, -1, 0], atol=1e-6)
        np.testing.assert_allclose(unit(f"{side}Knee", f"{side}Foot"), [0, -1, 0], atol=1e-6)
    np.testing.assert_allclose(unit("Neck_Nose", "Head"), [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(unit("Spine", "Thorax"), [0, 1, 0], atol=1e-6)
    assert j["Head"][1] > j["Thorax"][1] > j["Hip"][1] > j["LKnee"][1] > j["LFoot"][1]
    # the foot's end site points forward (+Z), at ankle height: a foot, not a continued shin
    text = path.read_text().split("MOTION")[0]
    foot = text[text.index("JOINT LFoot"):]
    end = [float(v) for v in foot[foot.index("End Site"):].split("OFFSET")[1].split()[:3]]
    assert end[2] > 5 and abs(end[1]) < 1e-6


def test_t_pose_of_every_builtin_tree_skeleton():
    for name in ("h36m17", "h36m32", "cmu31", "cmu38"):
        sk = get_skeleton(name)
        T = t_pose(sk)
        # bone lengths kept
        for c, p in enumerate(sk.parents):
            if p >= 0:
                assert np.linalg.norm(T[c] - T[p]) == pytest.approx(np.linalg.norm(sk.rest_pose[c] - sk.rest_pose[p]))
        # hands out at the sides, far from the body; feet below the pelvis
        lw, rw = (max(sk.left if k else sk.right, key=lambda j: abs(T[j, 0])) for k in (1, 0))
        assert T[lw, 0] > 0.5 and T[rw, 0] < -0.5, name
        assert all(T[j, 1] < -0.7 for j in foot_joints(sk)), name
