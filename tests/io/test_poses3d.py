"""monocap.io.poses3d: 3D training poses from a BVH file or a monocap npz, on a chosen skeleton."""
from pathlib import Path

import numpy as np
import pytest

from monocap.errors import InputError
from monocap.io.bvh import read_bvh
from monocap.io.npz import save_monocap_npz
from monocap.io.poses3d import read_poses_3d
from monocap.skeleton import convert, get_skeleton

BVH = Path(__file__).parents[1] / "data" / "cmu_35_01_head.bvh"
SK = get_skeleton("h36m17")


def test_bvh_is_resampled_and_converted():
    mo = read_bvh(BVH)
    P = read_poses_3d(BVH, SK, 30.0)
    assert P.shape == mo.resample(30.0).convert("h36m17").poses_3d.shape and P.shape[1:] == (17, 3)
    np.testing.assert_array_equal(read_poses_3d(BVH, SK), mo.convert("h36m17").poses_3d)   # no fps: as recorded
    assert len(read_poses_3d(BVH, SK)) > len(P)


def test_npz_same_and_converted_skeleton(tmp_path):
    mo = read_bvh(BVH)
    f = tmp_path / "a.npz"
    save_monocap_npz(f, poses_3d=mo.poses_3d, skeleton=mo.skeleton)
    np.testing.assert_allclose(read_poses_3d(f, mo.skeleton), mo.poses_3d)
    np.testing.assert_allclose(read_poses_3d(f, SK), convert(mo.poses_3d, mo.skeleton.name, "h36m17")[0])


def test_bad_files_say_what_is_wrong(tmp_path):
    f = tmp_path / "k.npz"
    save_monocap_npz(f, keypoints_2d=np.zeros((3, 17, 2)), skeleton=SK)
    with pytest.raises(InputError, match="no 'poses_3d'"):
        read_poses_3d(f, SK)
    g = tmp_path / "x.c3d"
    g.write_bytes(b"")
    with pytest.raises(InputError, match="unsupported 3D pose file"):
        read_poses_3d(g, SK)
