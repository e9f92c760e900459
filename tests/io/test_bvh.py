"""BVH reader: forward kinematics on CMU data and on hand-made files, errors, Motion helpers."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from monocap.io import Motion, read_bvh
from monocap.io.motion import CMU_UNIT_M
from monocap.skeleton import bone_lengths, get_skeleton

REPO = Path(__file__).resolve().parents[2]
FIXTURE = REPO / "tests" / "data" / "cmu_35_01_head.bvh"
CMU = REPO / ".." / "shared" / "data" / "cmu"
needs_cmu = pytest.mark.skipif(not (CMU / "bvh").is_dir(), reason="../shared/data/cmu not available")


@pytest.fixture(scope="module")
def motion() -> Motion:
    return read_bvh(FIXTURE)


def _bone(m: Motion, a: str, b: str) -> np.ndarray:
    sk = m.skeleton
    return np.linalg.norm(m.poses_3d[:, sk.index(b)] - m.poses_3d[:, sk.index(a)], axis=-1)


# ---------------------------------------------------------------------- CMU fixture
def test_fixture_is_the_builtin_cmu38(motion: Motion) -> None:
    assert motion.poses_3d.shape == (40, 38, 3)
    assert motion.poses_3d.dtype == np.float64
    assert motion.skeleton is get_skeleton("cmu38")
    assert motion.fps == 120.0  # "Frame Time: .0083333" snapped to 120 Hz


def test_bone_lengths_constant_over_time(motion: Motion) -> None:
    lengths = bone_lengths(motion.poses_3d, motion.skeleton)
    assert lengths.std(axis=0).max() < 1e-6
    assert lengths.max() > 0.3  # not all collapsed to a point


def test_femur_of_subject_35(motion: Motion) -> None:
    femur = _bone(motion, "LeftHip", "LeftKnee")
    # 7.410 CMU units (the ASF length 7.41015) = 0.41825 m
    np.testing.assert_allclose(femur / CMU_UNIT_M, 7.410, atol=1e-3)
    np.testing.assert_allclose(femur, 0.41825, atol=5e-5)
    # Subject 35 is not symmetric: the right femur is the ASF rfemur, 7.613 units.
    np.testing.assert_allclose(_bone(motion, "RightHip", "RightKnee") / CMU_UNIT_M, 7.613, atol=1e-3)


def test_metres_and_y_up(motion: Motion) -> None:
    hips_y = motion.poses_3d[:, motion.skeleton.index("Hips"), 1]
    assert 0.86 <= hips_y.mean() <= 1.03
    toes = [motion.skeleton.index(n) for n in ("LeftToe_end", "RightToe_end")]
    assert -0.06 <= motion.poses_3d[:, toes, 1].min() <= 0.08  # feet on the floor, y = 0


def test_without_end_sites_is_cmu31_subset(motion: Motion) -> None:
    m31 = read_bvh(FIXTURE, include_end_sites=False)
    assert m31.skeleton is get_skeleton("cmu31")
    idx = [motion.skeleton.index(n) for n in m31.skeleton.joints]
    np.testing.assert_array_equal(m31.poses_3d, motion.poses_3d[:, idx])


def test_scale_multiplies_lengths(motion: Motion) -> None:
    units = read_bvh(FIXTURE, scale=1.0)
    np.testing.assert_allclose(units.poses_3d * CMU_UNIT_M, motion.poses_3d, atol=1e-12)
    # First frame root = the file's position channels.
    np.testing.assert_allclose(units.poses_3d[0, 0], [4.4005, 17.8934, -21.0986])


# ---------------------------------------------------------------------- hand-made files
_TOY = """HIERARCHY
ROOT Hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Xrotation Zrotation Yrotation
  JOINT LeftArm
  {
    OFFSET 1 0 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    JOINT LeftHand
    {
      OFFSET 0 2 0
      CHANNELS 4 Zrotation Xposition Xrotation Yrotation
      End Site
      {
        OFFSET 0 0 1
      }
    }
  }
  JOINT RightArm {
    OFFSET -1 0 0
    CHANNELS 1 Zrotation
  }
}
MOTION
Frames: 2
Frame Time: 0.04
0 0 0 0 0 0 0 0 0 0 0 0 0 0
10 20 30 30 -40 75 20 -35 110 15 0.5 -60 25 90
"""


def _toy_expected(frame: list[float]) -> dict[str, np.ndarray]:
    v = np.asarray(frame, dtype=float)
    G0 = Rotation.from_euler("XZY", v[3:6], degrees=True).as_matrix()  # intrinsic = Rx @ Rz @ Ry
    p0 = np.array([1, 2, 3]) + v[0:3]
    G1 = G0 @ Rotation.from_euler("YXZ", v[6:9], degrees=True).as_matrix()
    p1 = p0 + G0 @ [1, 0, 0]
    R2 = Rotation.from_euler("ZXY", [v[9], v[11], v[12]], degrees=True).as_matrix()
    p2 = p1 + G1 @ (np.array([0, 2, 0]) + [v[10], 0, 0])
    p3 = p2 + (G1 @ R2) @ [0, 0, 1]
    p4 = p0 + G0 @ [-1, 0, 0]
    return {"Hips": p0, "LeftArm": p1, "LeftHand": p2, "LeftHand_end": p3, "RightArm": p4}


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_channel_orders_against_scipy(tmp_path: Path, newline: str) -> None:
    path = tmp_path / "toy.bvh"
    path.write_bytes(_TOY.replace("\n", newline).encode())
    m = read_bvh(path, scale=1.0)
    assert m.skeleton.name == "toy"
    assert m.skeleton.joints == ("Hips", "LeftArm", "LeftHand", "LeftHand_end", "RightArm")
    assert m.skeleton.parents == (-1, 0, 1, 2, 0)
    assert (m.skeleton.left, m.skeleton.right) == ((1,), (4,))
    assert m.fps == 25.0
    frames = [line.split() for line in _TOY.splitlines()[-2:]]
    for t, frame in enumerate(frames):
        for name, p in _toy_expected([float(x) for x in frame]).items():
            np.testing.assert_allclose(m.poses_3d[t, m.skeleton.index(name)], p, atol=1e-12, err_msg=name)
    # The custom skeleton's rest pose is the zero-channel pose, root at the origin.
    np.testing.assert_allclose(m.skeleton.rest_pose, m.poses_3d[0] - m.poses_3d[0, 0], atol=1e-12)


# ---------------------------------------------------------------------- errors
def _write(tmp_path: Path, text: str, name: str = "broken.bvh") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_garbled_hierarchy_names_file_and_line(tmp_path: Path) -> None:
    path = _write(tmp_path, _TOY.replace("    OFFSET 1 0 0", "    OFSET 1 0 0"))
    with pytest.raises(ValueError, match=r"broken\.bvh line 8: expected OFFSET, got 'OFSET'"):
        read_bvh(path)
    path = _write(tmp_path, _TOY.replace("OFFSET 0 2 0", "OFFSET 0 two 0"))
    with pytest.raises(ValueError, match=r"broken\.bvh line 12: .*'two'"):
        read_bvh(path)
    path = _write(tmp_path, _TOY.replace("Yrotation Xrotation Zrotation", "Yrotation Wrotation Zrotation"))
    with pytest.raises(ValueError, match=r"broken\.bvh line 9: unknown channel 'Wrotation'"):
        read_bvh(path)


def test_bad_frames_name_the_frame(tmp_path: Path) -> None:
    lines = _TOY.splitlines()
    short = "\n".join(lines[:-1] + [" ".join(lines[-1].split()[:-1])]) + "\n"
    with pytest.raises(ValueError, match=r"broken\.bvh line 29: frame 2 has 13 values, expected 14"):
        read_bvh(_write(tmp_path, short))
    text = _TOY.replace("-60 25 90", "-60 x 90")
    with pytest.raises(ValueError, match=r"line 29: frame 2 has a non-numeric value 'x'"):
        read_bvh(_write(tmp_path, text))
    with pytest.raises(ValueError, match=r"broken\.bvh: 'Frames: 3' but the file has 2 frame lines"):
        read_bvh(_write(tmp_path, _TOY.replace("Frames: 2", "Frames: 3")))


def test_not_a_bvh_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"notes\.bvh: no MOTION"):
        read_bvh(_write(tmp_path, "hello\nworld\n", "notes.bvh"))
    with pytest.raises(ValueError, match=r"missing\.bvh"):
        read_bvh(tmp_path / "missing.bvh")


# ---------------------------------------------------------------------- Motion helpers
def test_resample_keeps_every_kth_frame(motion: Motion) -> None:
    m30 = motion.resample(30)
    assert m30.fps == 30.0 and m30.num_frames == 10
    np.testing.assert_array_equal(m30.poses_3d, motion.poses_3d[::4])
    with pytest.raises(ValueError, match="does not divide"):
        motion.resample(50)


def test_convert_to_h36m17(motion: Motion) -> None:
    h = motion.convert("h36m17")
    assert h.skeleton is get_skeleton("h36m17") and h.poses_3d.shape == (40, 17, 3)
    for target, source in (("Hip", "Hips"), ("LKnee", "LeftKnee"), ("RWrist", "RightWrist"), ("Head", "Head_end")):
        np.testing.assert_array_equal(h.poses_3d[:, h.skeleton.index(target)],
                                      motion.poses_3d[:, motion.skeleton.index(source)])
    with pytest.raises(ValueError, match="Head"):  # cmu31 has no head top (an end site)
        read_bvh(FIXTURE, include_end_sites=False).convert("h36m17")


def test_convert_custom_skeleton_is_refused(tmp_path: Path) -> None:
    m = read_bvh(_write(tmp_path, _TOY, "toy.bvh"))
    with pytest.raises(ValueError, match="not a built-in joint set"):
        m.convert("h36m17")


# ---------------------------------------------------------------------- shared CMU data
@needs_cmu
def test_full_35_01_matches_fixture(motion: Motion) -> None:
    full = read_bvh(CMU / "bvh" / "35_01.bvh")
    assert full.num_frames == 358 and full.skeleton is get_skeleton("cmu38")
    np.testing.assert_array_equal(full.poses_3d[:40], motion.poses_3d)


@needs_cmu
def test_all_cmu_bvh_files() -> None:
    files = sorted((CMU / "bvh").glob("*.bvh"))
    assert len(files) == 75
    for f in files:
        m = read_bvh(f)
        assert m.skeleton is get_skeleton("cmu38") and m.fps == 120.0, f.name
        assert bone_lengths(m.poses_3d, m.skeleton).std(axis=0).max() < 1e-6, f.name
        assert 0.85 <= m.poses_3d[:, 0, 1].mean() <= 1.04, f.name
