"""Tests for monocap.io.videopose3d: layouts on synthetic files, and the real Human3.6M alignment.

The Human3.6M test reads ../shared/data/h36m (research-only, never copied here) and skips when it
is absent.
"""
from __future__ import annotations


import numpy as np
import pytest

from monocap.camera import perspective_project
from monocap.io.paths import shared_data_dir
from monocap.io.videopose3d import (
    H36M_ACTIONS,
    H36M_CAMERA_IDS,
    SH16_TO_H36M32,
    H36MCamera,
    base_action,
    h36m_sequences,
    load_h36m_2d,
    load_h36m_3d,
    load_h36m_cameras,
)
from monocap.errors import InputError
from monocap.skeleton import H36M32_TO_17, get_skeleton

_DATA = shared_data_dir()
H36M = None if _DATA is None else _DATA / "h36m"
HAVE_H36M = H36M is not None and all((H36M / f).is_file() for f in
                                     ("data_3d_h36m.npz", "data_2d_h36m_sh_pt_mpii.npz", "cameras.h5"))
needs_h36m = pytest.mark.skipif(not HAVE_H36M, reason="Human3.6M not available (../shared/data/h36m)")


# ---------------------------------------------------------------------------------- action names
@pytest.mark.parametrize("name, base", [
    ("Walking 1", "Walking"), ("Walking", "Walking"), ("WalkDog", "WalkDog"), ("WalkDog 1", "WalkDog"),
    ("WalkingDog", "WalkDog"), ("WalkTogether 2", "WalkTogether"), ("TakingPhoto", "Photo"),
    ("Photo 1", "Photo"), ("SittingDown 2", "SittingDown"), ("Sitting 1", "Sitting"),
    ("Walking_1", "Walking"), ("Phoning 3", "Phoning"),
])
def test_base_action(name, base):
    assert base_action(name) == base


def test_every_action_is_its_own_base():
    assert [base_action(a) for a in H36M_ACTIONS] == list(H36M_ACTIONS)
    assert len(set(H36M_ACTIONS)) == 15


def test_h36m_sequences_selection():
    arr = np.zeros((3, 32, 3))
    data = {"S9": {n: arr for n in ("Walking", "Walking 1", "WalkDog", "WalkTogether 1", "Photo 1", "Posing")},
            "S11": {"Walking 2": arr, "Posing 1": arr}}
    pick = lambda *a, **k: [(s, n) for s, n, _ in h36m_sequences(data, *a, **k)]
    assert pick("S9", ["Walking"]) == [("S9", "Walking"), ("S9", "Walking 1")]
    assert pick(["S9", "S11"], "Walking") == [("S9", "Walking"), ("S9", "Walking 1"), ("S11", "Walking 2")]
    assert pick("S9", ["Walking 1"]) == [("S9", "Walking 1")]
    assert pick("S9", ["TakingPhoto", "WalkDog"]) == [("S9", "Photo 1"), ("S9", "WalkDog")]
    assert len(pick(["S9", "S11"])) == 8
    with pytest.raises(KeyError, match="S1"):
        pick("S1")
    with pytest.raises(ValueError, match="unknown Human3.6M action"):
        pick("S9", ["Walkng"])


# ---------------------------------------------------------------------------------- synthetic files
def test_load_3d_and_2d_synthetic(tmp_path):
    rng = np.random.default_rng(0)
    p3 = tmp_path / "d3.npz"
    pos = {"S1": {"Walking 1": rng.normal(size=(4, 32, 3)).astype(np.float32)}}
    np.savez_compressed(p3, positions_3d=pos)
    d = load_h36m_3d(p3)
    assert d["S1"]["Walking 1"].dtype == np.float64
    np.testing.assert_allclose(d["S1"]["Walking 1"], pos["S1"]["Walking 1"])
    p2 = tmp_path / "d2.npz"
    views = [rng.normal(size=(4, 16, 2)).astype(np.float32) for _ in range(4)]
    meta = {"num_joints": 16, "keypoints_symmetry": [[3, 4, 5, 13, 14, 15], [0, 1, 2, 10, 11, 12]]}
    np.savez_compressed(p2, positions_2d={"S1": {"Walking 1": views}}, metadata=meta)
    d2, m = load_h36m_2d(p2)
    assert m == meta and len(d2["S1"]["Walking 1"]) == 4
    np.testing.assert_allclose(d2["S1"]["Walking 1"][2], views[2])


def test_other_layouts_are_refused(tmp_path):
    p = tmp_path / "bad.npz"
    np.savez(p, positions_3d={"S1": {"Walking": np.zeros((4, 17, 3))}})
    with pytest.raises(InputError, match=r"bad\.npz.*\(T, 32, 3\)"):
        load_h36m_3d(p)
    np.savez(p, poses=np.zeros((4, 32, 3)))
    with pytest.raises(InputError, match="no 'positions_3d'"):
        load_h36m_3d(p)
    np.savez(p, positions_3d=np.zeros((4, 32, 3)))
    with pytest.raises(InputError, match="not the dict"):
        load_h36m_3d(p)
    np.savez(p, positions_2d={"S1": {"Walking": [np.zeros((4, 16, 2))] * 3}}, metadata={"num_joints": 16})
    with pytest.raises(InputError, match="list of 4"):
        load_h36m_2d(p)
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(InputError, match="text.npz"):
        load_h36m_3d(tmp_path / "text.npz")
    with pytest.raises(InputError, match="not found"):
        load_h36m_3d(tmp_path / "absent.npz")


class _Exploit:
    """Unpickling this would run ``open(marker, 'w')``: the loader must refuse to build it."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_pickle_is_restricted_to_arrays(tmp_path):
    marker = tmp_path / "code_ran"
    p = tmp_path / "evil.npz"
    np.savez(p, positions_3d={"S1": {"Walking": _Exploit(str(marker))}})
    with pytest.raises(InputError, match="evil.npz"):
        load_h36m_3d(p)
    assert not marker.exists()


def _write_cameras(path, R_true):
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "w") as h5:
        for subj in (9, 11):
            for k in range(1, 5):
                g = h5.create_group(f"subject{subj}/camera{k}")
                g["R"] = R_true.T                       # stored transposed, as MATLAB wrote it
                g["T"] = np.array([[100.0], [-2000.0], [1500.0]])
                g["f"] = np.array([[1145.0], [1144.0]])
                g["c"] = np.array([[512.0], [515.0]])
                g["k"] = np.array([[-0.2], [0.24], [-0.002]])
                g["p"] = np.array([[-0.0005], [-0.0007]])
                g["Name"] = np.array([[float(ord(ch))] for ch in H36M_CAMERA_IDS[k - 1]])


def test_cameras_synthetic(tmp_path):
    # a camera at T looking along world +Y (Z up world): rows x->x, y->-z, z->y
    R_true = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    p = tmp_path / "cameras.h5"
    _write_cameras(p, R_true)
    cams = load_h36m_cameras(p)
    assert sorted(cams) == ["S11", "S9"] and sorted(cams["S9"]) == [0, 1, 2, 3]
    cam = cams["S9"][2]
    assert isinstance(cam, H36MCamera) and cam.id == "58860488"
    np.testing.assert_array_equal(cam.R, R_true)
    assert cam.T.shape == (3,) and cam.k.shape == (3,) and cam.p.shape == (2,)
    X = np.array([[[0.1, 3.0, 2.0], [-0.3, 4.0, 1.0]]])          # metres, in front of the camera
    Xc = cam.to_camera(X)
    np.testing.assert_allclose(Xc, (X * 1000 - cam.T) @ R_true.T / 1000)
    assert (Xc[..., 2] > 0).all()
    np.testing.assert_allclose(cam.project(X, distort=False), cam.f * Xc[..., :2] / Xc[..., 2:] + cam.c)
    np.testing.assert_allclose(cam.project(X), perspective_project(Xc * 1000, cam.f, cam.c, cam.k, cam.p))
    assert not np.allclose(cam.project(X), cam.project(X, distort=False))


def test_cameras_bad_file(tmp_path):
    (tmp_path / "c.h5").write_text("no hdf5")
    with pytest.raises(InputError, match="c.h5"):
        load_h36m_cameras(tmp_path / "c.h5")
    with pytest.raises(InputError, match="not found"):
        load_h36m_cameras(tmp_path / "nope.h5")


def test_shared_data_dir_env(tmp_path, monkeypatch):
    monkeypatch.setenv("MONOCAP_DATA", str(tmp_path))
    assert shared_data_dir() == tmp_path.resolve()
    monkeypatch.setenv("MONOCAP_DATA", str(tmp_path / "absent"))
    assert shared_data_dir() is None


# ---------------------------------------------------------------------------------- real Human3.6M
@pytest.fixture(scope="module")
def h36m():
    return (load_h36m_3d(H36M / "data_3d_h36m.npz"), load_h36m_2d(H36M / "data_2d_h36m_sh_pt_mpii.npz")[0],
            load_h36m_cameras(H36M / "cameras.h5"))


@needs_h36m
def test_h36m_layout(h36m):
    d3, d2, cams = h36m
    assert sorted(d3) == sorted(["S1", "S5", "S6", "S7", "S8", "S9", "S11"])
    assert sum(len(v) for v in d3.values()) == 204
    assert {base_action(a) for v in d3.values() for a in v} == set(H36M_ACTIONS)
    X = d3["S9"]["Walking 1"]
    assert X.shape == (490, 32, 3)
    # Z up, metres: pelvis near 1 m, feet near the floor
    assert 0.85 < np.median(X[:, 0, 2]) < 1.05 and np.median(X[:, 3, 2]) < 0.2
    # bone lengths are constant over time (README: std < 3e-6 m)
    sk = get_skeleton("h36m32")
    bones = np.linalg.norm(X[:, [c for _, c in sk.bones]] - X[:, [p for p, _ in sk.bones]], axis=-1)
    assert bones.std(0).max() < 1e-5
    assert [c.id for c in cams["S9"].values()] == list(H36M_CAMERA_IDS)
    for s in d3:
        for a in d3[s]:
            assert all(v.shape == (len(d3[s][a]), 16, 2) for v in d2[s][a])


@needs_h36m
def test_h36m_projection_matches_sh_detections(h36m):
    """README 'Verified alignment': S9 'Walking 1', camera 54138969, median 9.23 px (9.52 without
    distortion) on the 16 SH joints; the 17-joint subset of the projection is what methods use."""
    d3, d2, cams = h36m
    X = d3["S9"]["Walking 1"]
    cam = cams["S9"][0]
    assert cam.id == "54138969"
    sh = d2["S9"]["Walking 1"][0]
    err = np.linalg.norm(cam.project(X)[:, list(SH16_TO_H36M32)] - sh, axis=-1)
    assert np.median(err) == pytest.approx(9.23, abs=0.05)
    err_nd = np.linalg.norm(cam.project(X, distort=False)[:, list(SH16_TO_H36M32)] - sh, axis=-1)
    assert np.median(err_nd) == pytest.approx(9.52, abs=0.05)
    # the 16 SH joints are a subset of the 17 evaluation joints (all but Neck/Nose)
    assert set(SH16_TO_H36M32) < set(H36M32_TO_17)
    assert set(H36M32_TO_17) - set(SH16_TO_H36M32) == {14}
    # camera coordinates: the person is in front of the camera, ~5 m away
    Xc = cam.to_camera(X)
    assert (Xc[..., 2] > 2).all() and 3 < np.median(Xc[:, 0, 2]) < 8
