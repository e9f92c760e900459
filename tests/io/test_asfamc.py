"""ASF/AMC reader: forward kinematics against the BVH conversion of the same trial, errors."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from monocap.io import read_asfamc, read_bvh
from monocap.io.asfamc import ASF_BONE_TO_CMU_BVH, read_amc, read_asf
from monocap.io.motion import CMU_UNIT_M
from monocap.skeleton import bone_lengths

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
ASF, AMC, BVH = DATA / "cmu_35.asf", DATA / "cmu_35_01_head.amc", DATA / "cmu_35_01_head.bvh"
CMU = REPO / ".." / "shared" / "data" / "cmu"
needs_cmu = pytest.mark.skipif(not (CMU / "asfamc").is_dir(), reason="../shared/data/cmu not available")

LEGS_AND_SPINE = ("root", "lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes", "rhipjoint", "rfemur",
                  "rtibia", "rfoot", "rtoes", "lowerback", "upperback")
# Bones whose BVH counterpart is shifted by the missing thorax (see ASF_BONE_TO_CMU_BVH).
ABOVE_THORAX = ("lowerneck", "upperneck", "head", "lclavicle", "lhumerus", "lradius",
                "rclavicle", "rhumerus", "rradius")


def _gap(asf_motion, bvh_motion, bones) -> np.ndarray:
    """(T, len(bones)) distance between ASF bone ends and their BVH nodes, metres."""
    a = asf_motion.poses_3d[:, [asf_motion.skeleton.index(b) for b in bones]]
    b = bvh_motion.poses_3d[:, [bvh_motion.skeleton.index(ASF_BONE_TO_CMU_BVH[x]) for x in bones]]
    return np.linalg.norm(a - b, axis=-1)


@pytest.fixture(scope="module")
def motion():
    return read_asfamc(ASF, AMC)


def test_read_asf() -> None:
    asf = read_asf(ASF)
    assert len(asf.bones) == 30 and asf.length_unit == 0.45 and asf.angle_unit == "deg"
    assert asf.scale_to_m == pytest.approx(0.056444, abs=1e-6)
    femur = asf.bone("lfemur")
    assert femur.parent == "lhipjoint" and femur.dof == ("rx", "ry", "rz") and femur.axis_order == "XYZ"
    assert femur.length == pytest.approx(7.41015)
    np.testing.assert_allclose(np.rad2deg(femur.axis), [0, 0, 20])
    sk = asf.skeleton
    assert sk.name == "asf_cmu_35" and sk.num_joints == 31 and sk.joints[0] == "root"
    assert sk.joints[sk.parents[sk.index("lclavicle")]] == "thorax"
    assert dict(zip((sk.joints[i] for i in sk.left), (sk.joints[i] for i in sk.right)))["lhumerus"] == "rhumerus"
    assert len(sk.left) == 12
    # Rest pose: each bone end = parent end + direction * length (the T-pose).
    rest = sk.rest_pose / CMU_UNIT_M
    np.testing.assert_allclose(rest[sk.index("lfemur")] - rest[sk.index("lhipjoint")],
                               femur.direction * femur.length, atol=1e-12)


def test_motion_shape_rate_and_bone_lengths(motion) -> None:
    assert motion.poses_3d.shape == (40, 31, 3) and motion.fps == 120.0
    lengths = bone_lengths(motion.poses_3d, motion.skeleton)
    assert lengths.std(axis=0).max() < 1e-6
    femur = lengths[:, motion.skeleton.index("lfemur") - 1]  # bone k has child joint k + 1
    np.testing.assert_allclose(femur, 0.41825, atol=5e-5)
    np.testing.assert_allclose(motion.poses_3d[0, 0] / CMU_UNIT_M, [4.40047, 17.8934, -21.0986])
    assert 0.86 <= motion.poses_3d[:, 0, 1].mean() <= 1.03


def test_agrees_with_bvh_on_legs_and_spine(motion) -> None:
    bvh = read_bvh(BVH)
    gap = _gap(motion, bvh, LEGS_AND_SPINE)
    # The BVH stores 4 decimals; the two FKs agree to ~1e-4 CMU units (README), < 1 mm asked.
    assert gap.max() < 2e-4 * CMU_UNIT_M
    assert gap.max() <= 1e-3


def test_bvh_lacks_the_thorax(motion) -> None:
    """Above the thorax the BVH points are off by exactly the ASF thorax length, at every frame."""
    thorax = read_asf(ASF).bone("thorax").length * CMU_UNIT_M
    gap = _gap(motion, read_bvh(BVH), ABOVE_THORAX)
    np.testing.assert_allclose(gap, thorax, atol=1e-3 * CMU_UNIT_M)


def test_rotation_conventions(tmp_path: Path) -> None:
    """C M C^-1 with C from the bone axis; root Rz Ry Rx for 'axis XYZ' (scipy as reference)."""
    asf = tmp_path / "toy.asf"
    asf.write_text(""":units
  length 1
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    name lbone
    direction 1 0 0
    length 2
    axis 0 0 90 XYZ
    dof rx
  end
  begin
    name ltip
    direction 0 1 0
    length 1
    axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root lbone
    lbone ltip
  end
""")
    amc = tmp_path / "toy.amc"
    amc.write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\nlbone 90\n"
                   "2\nroot 0 0 0 30 -50 70\nlbone 0\n")
    m = read_amc(amc, read_asf(asf), fps=10, scale=1.0)
    assert m.skeleton.joints == ("root", "lbone", "ltip") and m.fps == 10.0
    # Frame 1: the bone's local x axis is world y (axis z = 90), so rx = 90 turns the bone about
    # world y: (2, 0, 0) -> (0, 0, -2); its child (0, 1, 0) is on the rotation axis.
    np.testing.assert_allclose(m.poses_3d[0], [[1, 2, 3], [1, 2, 1], [1, 3, 1]], atol=1e-12)
    # Frame 2: the root rotation is Rz @ Ry @ Rx (x applied first) = scipy extrinsic "xyz".
    R = Rotation.from_euler("xyz", [30, -50, 70], degrees=True).as_matrix()
    np.testing.assert_allclose(m.poses_3d[1, 1], R @ [2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(m.poses_3d[1, 2], R @ [2, 1, 0], atol=1e-12)


def test_fps_default_from_file_name(tmp_path: Path) -> None:
    lines = AMC.read_bytes().split(b"\n")
    copy = tmp_path / "35_01_30hz.amc"
    copy.write_bytes(b"\n".join(lines[:3 + 2 * 30]) + b"\n")  # header + 2 frames of 29 bones + number
    m = read_asfamc(ASF, copy)
    assert m.fps == 30.0 and m.num_frames == 2
    assert read_asfamc(ASF, copy, fps=60).fps == 60.0


# ---------------------------------------------------------------------- errors
def test_garbled_asf_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.asf"
    text = ASF.read_text()
    bad.write_text(text.replace("direction 0.34202 -0.939693 0  ", "direction 0.34202 oops 0", 1))
    with pytest.raises(ValueError, match=r"bad\.asf line 28: direction: expected numbers"):
        read_asf(bad)
    bad.write_text(text.replace("lfemur ltibia", "lfemur ltibiax"))
    with pytest.raises(ValueError, match=r"bad\.asf: :hierarchy names unknown bone 'ltibiax'"):
        read_asf(bad)
    with pytest.raises(ValueError, match=r"nothere\.asf"):
        read_asf(tmp_path / "nothere.asf")


def test_garbled_amc_names_file_line_and_frame(tmp_path: Path) -> None:
    asf = read_asf(ASF)
    bad = tmp_path / "bad.amc"
    text = AMC.read_text()
    bad.write_text(text.replace("lfemur -27.9936 -4.46438 -9.04925", "lfemur -27.9936 -4.46438"))
    with pytest.raises(ValueError, match=r"bad\.amc line 30 \(frame 1\): bone 'lfemur' has 2 values, expected 3"):
        read_amc(bad, asf)
    bad.write_text(text.replace("ltibia 22.5608\n", ""))
    with pytest.raises(ValueError, match=r"bad\.amc line 4: frame 1 lacks bone\(s\) \['ltibia'\]"):
        read_amc(bad, asf)
    bad.write_text(text.replace("rradius 31.043", "rradius 31.o43"))
    with pytest.raises(ValueError, match=r"bad\.amc line 14 \(frame 1\): non-numeric"):
        read_amc(bad, asf)
    bad.write_text(text.replace("rtoes 5.06152", "rtoe 5.06152"))
    with pytest.raises(ValueError, match=r"bad\.amc line 29 \(frame 1\): bone 'rtoe' is not in the ASF"):
        read_amc(bad, asf)


# ---------------------------------------------------------------------- shared CMU data
@needs_cmu
def test_full_trial_agrees_with_bvh_and_30hz_file() -> None:
    full = read_asfamc(CMU / "asfamc" / "35.asf", CMU / "asfamc" / "35_01.amc")
    assert full.num_frames == 358 and full.fps == 120.0
    bvh = read_bvh(CMU / "bvh" / "35_01.bvh")
    assert _gap(full, bvh, LEGS_AND_SPINE).max() < 2e-4 * CMU_UNIT_M
    hz30 = read_asfamc(CMU / "asfamc" / "35.asf", CMU / "asfamc" / "35_01_30hz.amc")
    assert hz30.fps == 30.0 and hz30.num_frames == 90
    np.testing.assert_array_equal(hz30.poses_3d, full.resample(30).poses_3d)


@needs_cmu
def test_all_30hz_trials() -> None:
    asf = read_asf(CMU / "asfamc" / "35.asf")
    files = sorted((CMU / "asfamc").glob("35_*_30hz.amc"))
    assert len(files) == 33
    for f in files:
        m = read_amc(f, asf, fps=30.0)
        assert bone_lengths(m.poses_3d, m.skeleton).std(axis=0).max() < 1e-6, f.name
        assert 0.8 <= m.poses_3d[:, 0, 1].mean() <= 1.1, f.name
