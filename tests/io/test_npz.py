"""Tests for monocap.io.npz (monocap's own file format) and monocap.io.atomic."""
from __future__ import annotations

import json
import os
import zipfile

import numpy as np
import pytest

from monocap.io.atomic import atomic_write
from monocap.io.npz import load_monocap_npz, save_monocap_npz
from monocap.errors import InputError
from monocap.skeleton import Skeleton, get_skeleton


def _data(T=6, J=17, seed=0):
    rng = np.random.default_rng(seed)
    kp = rng.uniform(0, 1000, (T, J, 2))
    conf = rng.uniform(0, 1, (T, J))
    conf[0, 3] = 0.0
    kp[0, 3] = np.nan                 # allowed: missing joint
    poses = rng.normal(size=(T, J, 3))
    return kp, conf, poses


def _custom_skeleton() -> Skeleton:
    return Skeleton(name="arm_robot", joints=("base", "shoulder", "elbow", "hand"), parents=(-1, 0, 1, 2),
                    extra_bones=((0, 3),), rest_pose=np.array([[0, 0, 0], [0, 0.5, 0], [0.3, 0.8, 0], [0.6, 0.8, 0.1]]))


# ---------------------------------------------------------------------------------- round trips
def test_round_trip_builtin(tmp_path):
    kp, conf, poses = _data()
    p = tmp_path / "seq.npz"
    out = save_monocap_npz(p, keypoints_2d=kp, confidence=conf, poses_3d=poses, skeleton="h36m17",
                           fps=30, frame_ids=np.arange(6), label=np.asarray("walk"))
    assert out == p and p.exists() and not (tmp_path / "seq.npz.npz").exists()
    d = load_monocap_npz(p)
    np.testing.assert_array_equal(d["keypoints_2d"], kp)       # NaN where missing survives
    np.testing.assert_array_equal(d["confidence"], conf)
    np.testing.assert_array_equal(d["poses_3d"], poses)
    assert d["skeleton"].name == "h36m17" and d["skeleton"].joints == get_skeleton("h36m17").joints
    assert d["fps"] == 30.0
    np.testing.assert_array_equal(d["frame_ids"], np.arange(6))
    assert str(d["label"]) == "walk"
    with np.load(p, allow_pickle=False) as z:       # stored as a name, readable without pickle
        assert str(z["skeleton"]) == "h36m17"


def test_round_trip_custom_skeleton_and_copy(tmp_path):
    sk = _custom_skeleton()
    poses = np.random.default_rng(1).normal(size=(5, 4, 3))
    p = tmp_path / "robot.npz"
    save_monocap_npz(p, poses_3d=poses, skeleton=sk)
    d = load_monocap_npz(p)
    got = d["skeleton"]
    assert (got.name, got.joints, got.parents, got.extra_bones) == (sk.name, sk.joints, sk.parents, sk.extra_bones)
    np.testing.assert_allclose(got.rest_pose, sk.rest_pose, atol=1e-6)
    assert d["keypoints_2d"] is None and d["confidence"] is None and d["fps"] is None
    with np.load(p, allow_pickle=False) as z:
        assert json.loads(str(z["skeleton"]))["joints"] == list(sk.joints)
    # a loaded dict saves again unchanged
    q = tmp_path / "copy.npz"
    save_monocap_npz(q, **d)
    np.testing.assert_array_equal(load_monocap_npz(q)["poses_3d"], poses)


def test_modified_builtin_is_stored_as_json(tmp_path):
    sk = get_skeleton("h36m17").with_extra_bones([(13, 16)])
    p = tmp_path / "x.npz"
    save_monocap_npz(p, keypoints_2d=np.zeros((2, 17, 2)), skeleton=sk)
    assert load_monocap_npz(p)["skeleton"].extra_bones == ((13, 16),)
    with np.load(p) as z:
        assert str(z["skeleton"]).startswith("{")


# ---------------------------------------------------------------------------------- atomic writes
def test_atomic_write_keeps_old_file_when_writer_raises(tmp_path):
    p = tmp_path / "result.npz"
    kp, conf, poses = _data()
    save_monocap_npz(p, keypoints_2d=kp, confidence=conf, skeleton="h36m17")
    before = p.read_bytes()

    def bad_writer(fh):
        fh.write(b"half a file")
        raise RuntimeError("crash mid-write")

    with pytest.raises(RuntimeError, match="crash"):
        atomic_write(p, bad_writer)
    assert p.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["result.npz"]    # no temporary left behind
    # invalid data is refused before anything is written
    with pytest.raises(InputError):
        save_monocap_npz(p, keypoints_2d=kp[:, :16], skeleton="h36m17")
    assert p.read_bytes() == before


def test_atomic_write_replaces_and_keeps_mode(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write(p, lambda fh: fh.write("one"), text=True)
    os.chmod(p, 0o640)
    atomic_write(p, lambda fh: fh.write(b"two"))
    assert p.read_text() == "two"
    assert (p.stat().st_mode & 0o777) == 0o640
    with pytest.raises(FileNotFoundError):
        atomic_write(tmp_path / "no" / "dir.txt", lambda fh: None)


# ---------------------------------------------------------------------------------- bad files
def _expect(path, match):
    with pytest.raises(InputError) as ei:
        load_monocap_npz(path)
    msg = str(ei.value)
    assert str(path) in msg and "\n" not in msg
    assert match in msg, msg


def test_unreadable_files_name_the_file(tmp_path):
    _expect(tmp_path / "missing.npz", "not found")
    txt = tmp_path / "notes.npz"
    txt.write_text("this is not an archive\n")
    _expect(txt, "not a readable .npz")
    npy = tmp_path / "single.npy"
    np.save(npy, np.zeros(3))
    _expect(npy, ".npy")
    broken = tmp_path / "truncated.npz"
    save_monocap_npz(broken, keypoints_2d=np.zeros((50, 17, 2)), skeleton="h36m17")
    broken.write_bytes(broken.read_bytes()[:100])
    with pytest.raises(InputError, match="truncated.npz"):
        load_monocap_npz(broken)
    _expect(tmp_path, "directory")


def test_pickled_arrays_are_refused(tmp_path):
    p = tmp_path / "pickled.npz"
    np.savez(p, keypoints_2d=np.zeros((2, 17, 2)), skeleton=np.asarray("h36m17"),
             evil=np.array([{"a": 1}], dtype=object))
    _expect(p, "pickled")


def test_content_errors(tmp_path):
    kp, conf, poses = _data()
    p = tmp_path / "bad.npz"
    np.savez(p, keypoints_2d=kp)
    _expect(p, "'skeleton'")
    np.savez(p, skeleton=np.asarray("h36m17"), fps=np.asarray(30.0))
    _expect(p, "neither 'keypoints_2d' nor 'poses_3d'")
    np.savez(p, skeleton=np.asarray("h36m17"), keypoints_2d=kp[:, :16])
    _expect(p, "16 joints but skeleton 'h36m17' (17 joints)")
    np.savez(p, skeleton=np.asarray("h36m17"), poses_3d=poses[:, :, :2])
    _expect(p, "(frames, joints, 3)")
    np.savez(p, skeleton=np.asarray("h36m17"), keypoints_2d=kp, confidence=conf[:, :5])
    _expect(p, "'confidence' must have shape")
    np.savez(p, skeleton=np.asarray("h36m17"), keypoints_2d=np.nan_to_num(kp), confidence=conf * 2)
    _expect(p, "[0, 1]")
    np.savez(p, skeleton=np.asarray("h36m17"), keypoints_2d=kp)           # NaN without confidence 0
    _expect(p, "non-finite")
    np.savez(p, skeleton=np.asarray("h36m17"), keypoints_2d=np.nan_to_num(kp), poses_3d=poses[:4])
    _expect(p, "frames")
    np.savez(p, skeleton=np.asarray("no_such_skeleton"), keypoints_2d=kp)
    _expect(p, "unknown skeleton")
    np.savez(p, skeleton=np.asarray('{"joints": ["a"'), keypoints_2d=kp)
    _expect(p, "bad skeleton")
    np.savez(p, skeleton=np.asarray("h36m17"), keypoints_2d=np.nan_to_num(kp), fps=np.asarray(-1.0))
    _expect(p, "'fps'")


def test_save_rejects_object_extras(tmp_path):
    with pytest.raises(InputError, match="Python objects"):
        save_monocap_npz(tmp_path / "x.npz", keypoints_2d=np.zeros((2, 17, 2)), skeleton="h36m17",
                         meta=np.array([{"a": 1}], dtype=object))
    assert not (tmp_path / "x.npz").exists()


def test_saved_file_is_a_plain_zip_of_npy(tmp_path):
    p = tmp_path / "z.npz"
    save_monocap_npz(p, keypoints_2d=np.zeros((2, 17, 2)), confidence=np.ones((2, 17)), skeleton="h36m17", fps=25)
    with zipfile.ZipFile(p) as zf:
        assert sorted(zf.namelist()) == ["confidence.npy", "fps.npy", "keypoints_2d.npy", "skeleton.npy"]


# ---------------------------------------------------------------------------------- forged headers
def _npy_header(shape, descr="<f8") -> bytes:
    import io
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def _zip(path, members: dict[str, bytes], compression=zipfile.ZIP_DEFLATED):
    import io
    sk = io.BytesIO()
    np.save(sk, np.asarray("h36m17"))
    with zipfile.ZipFile(path, "w", compression) as zf:
        zf.writestr("skeleton.npy", sk.getvalue())
        for name, data in members.items():
            zf.writestr(name, data)


def test_header_claiming_a_huge_array_is_refused_before_allocating(tmp_path):
    p = tmp_path / "huge.npz"
    _zip(p, {"keypoints_2d.npy": _npy_header((10 ** 10, 17, 2)) + b"\0" * 16})     # claims 2.7 TB
    assert p.stat().st_size < 1000
    _expect(p, "'keypoints_2d' claims shape (10000000000, 17, 2)")
    with pytest.raises(InputError, match="damaged or forged"):
        load_monocap_npz(p)


def test_zip_entry_lying_about_its_size_is_refused(tmp_path):
    # A stored member whose central-directory size claims 3 GB, with a .npy header to match:
    # the header fits the claimed size, but not the bytes the member really has.
    p = tmp_path / "lying.npz"
    header = _npy_header((375_000_000,))
    _zip(p, {"poses_3d.npy": header + b"\0" * 64}, compression=zipfile.ZIP_STORED)
    data = bytearray(p.read_bytes())
    cd = data.rindex(b"PK\x01\x02")                  # the last central-directory entry: poses_3d
    assert data[cd + 46:cd + 46 + 12] == b"poses_3d.npy"
    data[cd + 24:cd + 28] = (3_000_000_000 + len(header)).to_bytes(4, "little")     # uncompressed size
    p.write_bytes(bytes(data))
    with zipfile.ZipFile(p) as zf:
        assert zf.getinfo("poses_3d.npy").file_size > 3_000_000_000
    _expect(p, "'poses_3d' claims shape (375000000,)")


def test_arrays_above_the_size_cap_are_refused(tmp_path, monkeypatch):
    from monocap.io import npz
    p = tmp_path / "big.npz"
    save_monocap_npz(p, keypoints_2d=np.zeros((100, 17, 2)), skeleton="h36m17")
    monkeypatch.setattr(npz, "MAX_ARRAY_BYTES", 1 << 10)
    _expect(p, "'keypoints_2d' claims shape (100, 17, 2) of float64")
    with pytest.raises(InputError, match="more than the"):
        load_monocap_npz(p)


def test_object_dtype_is_refused_from_the_header(tmp_path):
    p = tmp_path / "objects.npz"
    _zip(p, {"keypoints_2d.npy": _npy_header((2, 17, 2), descr="|O") + b"\0" * 32})
    _expect(p, "array 'keypoints_2d' holds pickled Python objects (dtype object)")
    _expect(p, "allow_pickle=False")


def test_genuine_stored_compressed_and_string_arrays_still_load(tmp_path):
    kp, conf, poses = _data(T=300)
    for save in (np.savez, np.savez_compressed):
        p = tmp_path / f"{save.__name__}.npz"
        save(p, keypoints_2d=np.nan_to_num(kp), confidence=conf, poses_3d=poses, skeleton=np.asarray("h36m17"),
             names=np.asarray(["a", "bb"]), empty=np.zeros((0, 3)), fps=np.asarray(50.0))
        d = load_monocap_npz(p)
        np.testing.assert_array_equal(d["poses_3d"], poses)
        assert list(d["names"]) == ["a", "bb"] and d["empty"].shape == (0, 3) and d["fps"] == 50.0


# ---------------------------------------------------------------------------------- skeleton identity
def _h36m17_renamed() -> dict:
    ref = get_skeleton("h36m17")
    return {"name": "h36m17", "joints": [f"j{i}" for i in range(17)], "parents": list(ref.parents)}


def test_custom_skeleton_under_a_builtin_name_is_refused_at_load_and_save(tmp_path):
    p = tmp_path / "imposter.npz"
    np.savez(p, skeleton=np.asarray(json.dumps(_h36m17_renamed())), keypoints_2d=np.zeros((2, 17, 2)))
    _expect(p, "skeleton name 'h36m17' is a built-in skeleton's, but these joints/parents differ from it")
    # other parents, same names
    d = json.loads(get_skeleton("h36m17").to_json())
    d["parents"][10] = 8
    np.savez(p, skeleton=np.asarray(json.dumps(d)), keypoints_2d=np.zeros((2, 17, 2)))
    _expect(p, "joint 10 (Head) has parent 8")
    # save refuses it before writing anything
    q = tmp_path / "never.npz"
    ref = get_skeleton("h36m17")
    bad = Skeleton("h36m17", tuple(_h36m17_renamed()["joints"]), ref.parents)
    with pytest.raises(InputError, match="give the custom skeleton another name"):
        save_monocap_npz(q, keypoints_2d=np.zeros((2, 17, 2)), skeleton=bad)
    assert not q.exists()
