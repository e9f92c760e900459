"""Tests for monocap.skeleton: KCS matrices, built-in skeletons, JSON, validation, converters."""
from __future__ import annotations

import json
from pathlib import Path
from importlib import resources

import numpy as np
import pytest

from monocap.errors import InputError
from monocap.skeleton import (
    H36M17_NAMES,
    Skeleton,
    bone_lengths,
    bones_from_poses,
    convert,
    get_joint_map,
    get_skeleton,
    kcs_psi,
    list_skeletons,
    load_skeleton_file,
    poses_from_bones,
    skeleton_from_json,
)

BUILTINS = list_skeletons()

# Every mapping get_joint_map documents as available.
AVAILABLE_MAPS = [("h36m32", "h36m17"), ("mpii16", "h36m17"), ("h36m17", "mpii16"), ("coco17", "h36m17"),
                  ("cmu38", "h36m32"), ("cmu38", "h36m17"), ("cmu31", "h36m17")]


def test_builtin_list_is_the_documented_one():
    assert set(BUILTINS) == {"h36m32", "h36m17", "mpii16", "coco17", "cmu31", "cmu38"}


# ---------------------------------------------------------------------------------- KCS matrices
@pytest.mark.parametrize("name", BUILTINS)
def test_c_columns_sum_to_zero_with_one_child_and_one_parent(name):
    sk = get_skeleton(name)
    C = sk.C
    assert C.shape == (sk.num_joints, sk.num_bones)
    assert np.array_equal(C.sum(0), np.zeros(sk.num_bones))
    # Eq. 4.35: +1 at the child, -1 at the parent, nothing else.
    assert np.array_equal((C == 1).sum(0), np.ones(sk.num_bones))
    assert np.array_equal((C == -1).sum(0), np.ones(sk.num_bones))
    for k, (p, c) in enumerate(sk.bones):
        assert C[c, k] == 1 and C[p, k] == -1


@pytest.mark.parametrize("name", BUILTINS)
def test_d_after_c_gives_the_root_relative_pose(name):
    sk = get_skeleton(name)
    X = np.random.default_rng(0).normal(size=(4, 3, sk.num_joints, 3))
    B = bones_from_poses(X, sk)
    assert B.shape == (4, 3, sk.num_bones, 3)
    back = poses_from_bones(B, sk)
    assert np.allclose(back, X - X[..., sk.root:sk.root + 1, :], atol=1e-12)
    # Extra links (coco17's torso widths) are redundant: D ignores them.
    if sk.extra_bones:
        assert np.array_equal(sk.D[sk.num_tree_bones:], np.zeros((len(sk.extra_bones), sk.num_joints)))


@pytest.mark.parametrize("name", BUILTINS)
def test_psi_is_symmetric_with_squared_bone_lengths_on_the_diagonal(name):
    sk = get_skeleton(name)
    X = np.random.default_rng(1).normal(size=(5, sk.num_joints, 3))
    psi = kcs_psi(X, sk)
    assert psi.shape == (5, sk.num_bones, sk.num_bones)
    assert np.allclose(psi, np.swapaxes(psi, -1, -2))
    L = np.stack([[np.linalg.norm(x[c] - x[p]) for p, c in sk.bones] for x in X])
    assert np.allclose(np.diagonal(psi, axis1=-2, axis2=-1), L ** 2)
    assert np.allclose(bone_lengths(X, sk), L)


def test_kcs_functions_reject_the_wrong_joint_count():
    sk = get_skeleton("h36m17")
    with pytest.raises(ValueError, match="17"):
        bones_from_poses(np.zeros((2, 16, 3)), sk)
    with pytest.raises(ValueError, match="16"):
        poses_from_bones(np.zeros((2, 17, 3)), sk)


# ---------------------------------------------------------------------------------- rest poses
@pytest.mark.parametrize("name", BUILTINS)
def test_rest_pose_is_root_centred_and_left_right_symmetric(name):
    sk = get_skeleton(name)
    rp = sk.rest_pose
    assert rp is not None and rp.shape == (sk.num_joints, 3) and np.isfinite(rp).all()
    assert np.array_equal(rp[sk.root], np.zeros(3))
    pairs = sk.bone_pairs
    assert len(pairs) >= 6  # at least upper/lower arms and legs
    L = bone_lengths(rp, sk)
    diffs = np.array([abs(L[a] - L[b]) for a, b in pairs])
    assert diffs.max() < 0.03, f"{name}: left/right bone lengths differ by up to {diffs.max():.3f} m"
    # The mirror image (x -> -x, left <-> right) is the same pose to within a few cm.
    mirrored = rp[sk.flip_indices()] * np.array([-1.0, 1.0, 1.0])
    assert np.abs(mirrored - rp).max() < 0.03
    # Convention of the module docstring: the person's left side at +X, Y up.
    assert rp[list(sk.left), 0].mean() > 0.05 and rp[list(sk.right), 0].mean() < -0.05
    assert 1.0 < np.ptp(rp[:, 1]) < 2.2


@pytest.mark.parametrize("name", BUILTINS)
def test_bone_pairs_join_left_bones_to_right_bones(name):
    sk = get_skeleton(name)
    left, right = set(sk.left), set(sk.right)
    for a, b in sk.bone_pairs:
        assert sk.bones[a][1] in left and sk.bones[b][1] in right


@pytest.mark.parametrize("name", BUILTINS)
def test_flip_indices_is_an_involution_swapping_left_and_right(name):
    sk = get_skeleton(name)
    f = sk.flip_indices()
    assert np.array_equal(f[f], np.arange(sk.num_joints))
    assert np.array_equal(f[list(sk.left)], sk.right)
    assert np.array_equal(f[list(sk.right)], sk.left)
    assert f[sk.root] == sk.root
    assert not np.array_equal(f, np.arange(sk.num_joints))


# ---------------------------------------------------------------------------------- JSON
def _custom() -> Skeleton:
    rest = np.array([[1.0, 2.0, 3.0], [1.1, 2.5, 3.0], [0.9, 2.5, 3.0], [1.2, 2.9, 3.1], [0.8, 2.9, 3.1]])
    return Skeleton("forklift", joints=("base", "l_post", "r_post", "l_tip", "r_tip"), parents=(-1, 0, 0, 1, 2),
                    left=(1, 3), right=(2, 4), extra_bones=((3, 4),), rest_pose=rest)


def test_rest_pose_is_stored_root_relative_and_read_only():
    sk = _custom()
    assert np.allclose(sk.rest_pose[0], 0.0)
    assert np.allclose(sk.rest_pose[3], [0.2, 0.9, 0.1])
    with pytest.raises(ValueError):
        sk.rest_pose[0, 0] = 1.0


def test_custom_skeleton_json_round_trip():
    sk = _custom()
    text = sk.to_json()
    d = json.loads(text)
    assert d["extra_bones"] == [[3, 4]] and len(d["rest_pose"]) == 5
    back = skeleton_from_json(text)
    assert back.name == "forklift"
    assert back.joints == sk.joints and back.parents == sk.parents
    assert back.left == sk.left and back.right == sk.right
    assert back.extra_bones == ((3, 4),)
    assert back.num_bones == 5
    assert np.allclose(back.rest_pose, sk.rest_pose, atol=1e-6)
    assert np.array_equal(back.C, sk.C) and np.array_equal(back.D, sk.D)
    # ... and from a dict, without the optional keys
    minimal = skeleton_from_json({"joints": ["a", "b"], "parents": [-1, 0]})
    assert minimal.name == "custom" and minimal.rest_pose is None and minimal.extra_bones == ()


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_json_round_trip(name):
    sk = get_skeleton(name)
    back = skeleton_from_json(sk.to_json())
    assert (back.joints, back.parents, back.left, back.right, back.extra_bones) == \
        (sk.joints, sk.parents, sk.left, sk.right, sk.extra_bones)
    assert np.allclose(back.rest_pose, sk.rest_pose, atol=1e-6)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(joints=("a", "b", "c"), parents=(-1, -1, 0)), "exactly one root"),
    (dict(joints=("a", "b", "c"), parents=(0, 1, 2)), "exactly one root"),
    (dict(joints=("a", "b", "c", "d"), parents=(-1, 2, 3, 1)), "cycle"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 7)), "parent 7 outside"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, -3)), "parent -3 outside"),
    (dict(joints=("a", "b", "a"), parents=(-1, 0, 0)), "duplicate joint names ['a']"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0)), "3 joint names but 2 parents"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 1), rest_pose=np.zeros((2, 3))), "rest_pose"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 1), rest_pose=np.zeros((3, 2))), "rest_pose"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 1), rest_pose=np.full((3, 3), np.nan)), "rest_pose"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 1), left=(1,), right=()), "left"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 1), left=(1,), right=(5,)), "left/right index 5"),
    (dict(joints=("a", "b", "c"), parents=(-1, 0, 1), extra_bones=((1, 1),)), "extra bone (1, 1)"),
])
def test_bad_skeletons_raise_value_error_naming_the_problem(kwargs, needle):
    with pytest.raises(ValueError) as e:
        Skeleton("bad", **kwargs)
    assert needle in str(e.value) and "'bad'" in str(e.value)
    # The JSON path reports the same problem, prefixed with its source.
    d = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in kwargs.items()}
    with pytest.raises(ValueError) as e:
        skeleton_from_json(json.dumps({"name": "bad", **d}), source="my.json")
    assert needle in str(e.value) and str(e.value).startswith("my.json")


@pytest.mark.parametrize("text, needle", [("{not json", "not valid JSON"), ('{"joints": ["a"]}', "parents"),
                                          ("[1, 2]", "JSON object")])
def test_unreadable_json_raises_value_error(text, needle):
    with pytest.raises(ValueError, match=needle):
        skeleton_from_json(text)


def test_unknown_skeleton_name_lists_the_builtins():
    with pytest.raises(KeyError) as e:
        get_skeleton("h36m18")
    msg = e.value.args[0]
    assert "'h36m18'" in msg
    for name in BUILTINS:
        assert name in msg


def test_unknown_joint_name_lists_the_joints():
    with pytest.raises(KeyError) as e:
        get_skeleton("h36m17").index("Pelvis")
    assert "'Pelvis'" in e.value.args[0] and "LShoulder" in e.value.args[0]


# ---------------------------------------------------------------------------------- converters
# VideoPose3D (common/h36m_dataset.py) removes these joints of the 32-joint H36M skeleton.
_VP3D_REMOVED = [4, 5, 9, 10, 11, 16, 20, 21, 22, 23, 24, 28, 29, 30, 31]


def test_h36m32_to_h36m17_keeps_the_videopose3d_joints():
    keep = [i for i in range(32) if i not in _VP3D_REMOVED]
    X = np.random.default_rng(2).normal(size=(6, 32, 3))
    out, conf = convert(X, "h36m32", "h36m17")
    assert out.shape == (6, 17, 3)
    assert np.array_equal(out, X[:, keep])
    assert np.array_equal(conf, np.ones((6, 17)))
    src = get_skeleton("h36m32").joints
    assert [src[i] for i in keep][11:14] == ["LeftArm", "LeftForeArm", "LeftHand"]


def test_mpii16_to_h36m17_marks_the_spine_missing():
    sk = get_skeleton("mpii16")
    X = np.random.default_rng(3).normal(size=(4, 16, 2)) * 100
    out, conf = convert(X, "mpii16", "h36m17")
    nose = H36M17_NAMES.index("Spine")
    assert np.array_equal(conf[:, nose], np.zeros(4)) and np.array_equal(out[:, nose], np.zeros((4, 2)))
    others = [j for j in range(17) if j != nose]
    assert np.array_equal(conf[:, others], np.ones((4, 16)))
    assert np.array_equal(out[:, H36M17_NAMES.index("Hip")], X[:, sk.index("Pelvis")])
    assert np.array_equal(out[:, H36M17_NAMES.index("Head")], X[:, sk.index("HeadTop")])
    assert np.array_equal(out[:, H36M17_NAMES.index("LWrist")], X[:, sk.index("LWrist")])
    assert np.array_equal(out[:, H36M17_NAMES.index("Thorax")], X[:, sk.index("Thorax")])
    assert np.array_equal(out[:, H36M17_NAMES.index("Neck/Nose")], X[:, sk.index("UpperNeck")])


def test_h36m17_to_mpii16_and_back_is_exact_on_the_shared_joints():
    X = np.random.default_rng(4).normal(size=(3, 17, 3))
    mid, c1 = convert(X, "h36m17", "mpii16")
    assert mid.shape == (3, 16, 3) and np.array_equal(c1, np.ones((3, 16)))
    back, c2 = convert(mid, "mpii16", "h36m17", confidence=c1)
    shared = [j for j, n in enumerate(H36M17_NAMES) if n != "Spine"]
    assert np.array_equal(back[:, shared], X[:, shared])
    assert np.array_equal(c2[:, shared], np.ones((3, 16)))
    assert np.array_equal(c2[:, H36M17_NAMES.index("Spine")], np.zeros(3))


def test_coco17_to_h36m17_hip_is_the_mean_of_the_hips_with_the_lower_confidence():
    sk = get_skeleton("coco17")
    rng = np.random.default_rng(5)
    X = rng.normal(size=(5, 17, 2)) * 100
    conf = rng.uniform(0.2, 1.0, size=(5, 17))
    lh, rh = sk.index("left_hip"), sk.index("right_hip")
    out, oc = convert(X, "coco17", "h36m17", confidence=conf)
    hip = H36M17_NAMES.index("Hip")
    assert np.allclose(out[:, hip], 0.5 * (X[:, lh] + X[:, rh]))
    assert np.allclose(oc[:, hip], np.minimum(conf[:, lh], conf[:, rh]))
    assert np.array_equal(out[:, H36M17_NAMES.index("Neck/Nose")], X[:, sk.index("nose")])
    # A missing (NaN, confidence 0) hip makes the hip centre missing instead of NaN.
    X[1, lh] = np.nan
    conf[1, lh] = 0.0
    out, oc = convert(X, "coco17", "h36m17", confidence=conf)
    assert np.isfinite(out).all()
    assert oc[1, hip] == 0.0 and np.array_equal(out[1, hip], [0.0, 0.0])
    assert oc[0, hip] > 0


def _embedded_bvh(include_end_sites=True):
    from monocap.io.bvh import read_bvh
    return read_bvh(Path(__file__).parents[1] / "data" / "cmu_35_01_head.bvh", include_end_sites=include_end_sites)


def _embedded_walk():
    from monocap.io.npz import load_monocap_npz
    with resources.as_file(resources.files("monocap.data").joinpath("cmu_35_01_walk.npz")) as p:
        return load_monocap_npz(p)


def test_cmu38_to_h36m17_on_the_embedded_bvh_matches_the_embedded_walk():
    m = _embedded_bvh()
    assert m.poses_3d.shape == (40, 38, 3) and m.skeleton.name == "cmu38"
    out, conf = convert(m.poses_3d, "cmu38", "h36m17")
    assert out.shape == (40, 17, 3) and np.array_equal(conf, np.ones((40, 17)))
    # The walk npz is the same trial at 30 Hz: every 4th frame of the 120 Hz BVH excerpt.
    walk = _embedded_walk()["poses_3d"]
    assert np.abs(out[::4] - walk[:10]).max() < 1e-6
    sk = get_skeleton("cmu38")
    assert np.array_equal(out[:, H36M17_NAMES.index("Head")], m.poses_3d[:, sk.index("Head_end")])


def test_cmu31_to_h36m17_lacks_only_the_head_top():
    m31 = _embedded_bvh(include_end_sites=False)
    assert m31.skeleton.name == "cmu31"
    out31, c31 = convert(m31.poses_3d, "cmu31", "h36m17")
    out38, _ = convert(_embedded_bvh().poses_3d, "cmu38", "h36m17")
    head = H36M17_NAMES.index("Head")
    rest = [j for j in range(17) if j != head]
    assert np.array_equal(c31[:, head], np.zeros(40)) and np.array_equal(c31[:, rest], np.ones((40, 16)))
    assert np.allclose(out31[:, rest], out38[:, rest], atol=1e-12)


@pytest.mark.parametrize("source, target", AVAILABLE_MAPS)
def test_joint_map_doc_has_one_line_per_target_joint(source, target):
    jm = get_joint_map(source, target)
    tgt = get_skeleton(target).joints
    assert len(jm.doc) == len(tgt) == len(jm.rows)
    for name, line, row in zip(tgt, jm.doc, jm.rows):
        assert line.startswith(f"{name} <- ")
        assert ("not available" in line) == (len(row) == 0)
    M = jm.matrix
    assert M.shape == (len(tgt), get_skeleton(source).num_joints)
    # each available target joint is a weighted mean of source joints
    assert np.allclose(M.sum(1)[M.sum(1) > 0], 1.0)


def test_unknown_joint_map_and_wrong_shape_raise():
    with pytest.raises(KeyError, match="available"):
        get_joint_map("h36m17", "coco17")
    with pytest.raises(ValueError, match="mpii16"):
        convert(np.zeros((2, 17, 2)), "mpii16", "h36m17")
    with pytest.raises(ValueError, match="confidence"):
        convert(np.zeros((2, 16, 2)), "mpii16", "h36m17", confidence=np.ones((2, 17)))


# ---------------------------------------------------------------------------------- JSON by joint names, files
def test_json_accepts_joint_names_as_well_as_indices():
    by_index = _custom()
    by_name = skeleton_from_json({"name": "forklift", "joints": list(by_index.joints),
                                  "parents": [None, "base", "base", "l_post", "r_post"],
                                  "left": ["l_post", 3], "right": ["r_post", "r_tip"],
                                  "extra_bones": [["l_tip", "r_tip"]]})
    assert (by_name.parents, by_name.left, by_name.right, by_name.extra_bones) == \
        (by_index.parents, by_index.left, by_index.right, by_index.extra_bones)
    # indices written as strings or integral floats still read as before
    old_style = skeleton_from_json({"joints": ["a", "b", "c"], "parents": ["-1", 0.0, "1"]})
    assert old_style.parents == (-1, 0, 1)


@pytest.mark.parametrize("extra, needle", [
    ({"left": ["l_post", "l_pst"]}, "'left'[1]: unknown joint name 'l_pst'; joints: base, l_post"),
    ({"right": ["nope"], "left": [1]}, "'right'[0]: unknown joint name 'nope'"),
    ({"parents": [-1, "base", "bass", 1, 2]}, "'parents'[2]: unknown joint name 'bass'"),
    ({"extra_bones": [["l_tip", "rtip"]]}, "'extra_bones'[0][1]: unknown joint name 'rtip'"),
    ({"extra_bones": [["l_tip"]]}, "'extra_bones'[0] must be a pair of joints, got a list of 1"),
    ({"extra_bones": [[3, 4.5]]}, "'extra_bones'[0][1] must be a joint name or index, got the number 4.5"),
    ({"left": [True], "right": [2]}, "'left'[0] must be a joint name or index, got a boolean"),
    ({"left": "l_post"}, "'left' must be a list, got the string 'l_post'"),
    ({"joints": "abcde"}, "'joints' must be a list, got the string"),
])
def test_json_names_the_key_and_the_unknown_joint(extra, needle):
    d = {**json.loads(_custom().to_json()), **extra}
    d.pop("rest_pose")
    with pytest.raises(InputError) as e:
        skeleton_from_json(d, source="robot.json")
    assert str(e.value).startswith("robot.json: ") and needle in str(e.value), str(e.value)


def test_skeleton_file_that_is_not_utf8_or_not_json_names_the_file(tmp_path):
    binary = tmp_path / "skeleton.bin"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    with pytest.raises(InputError) as e:
        load_skeleton_file(binary)
    # the CLI prints args[0]: it must be the whole message, not the codec name
    assert e.value.args[0].startswith(f"{binary}: not a UTF-8 JSON skeleton file (byte 0x89 at offset 0")
    broken = tmp_path / "broken.json"
    broken.write_text('{\n  "joints": ["a", "b"],\n  "parents": [-1 0]\n}\n')
    with pytest.raises(InputError) as e:
        load_skeleton_file(broken)
    assert e.value.args[0].startswith(f"{broken}: not valid JSON") and "line 3, column 18" in e.value.args[0]
    with pytest.raises(InputError, match="cannot read skeleton file"):
        load_skeleton_file(tmp_path / "missing.json")
    bom = tmp_path / "bom.json"         # as Windows Notepad saves UTF-8
    bom.write_bytes(b"\xef\xbb\xbf" + _custom().to_json().encode())
    assert load_skeleton_file(bom).joints == _custom().joints


# ---------------------------------------------------------------------------------- identity by content
def test_custom_skeleton_may_not_reuse_a_builtin_name_with_other_joints_or_parents(tmp_path):
    ref = get_skeleton("h36m17")
    renamed = {"name": "h36m17", "joints": [f"j{i}" for i in range(17)], "parents": list(ref.parents)}
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(renamed))
    with pytest.raises(InputError) as e:
        load_skeleton_file(f)
    msg = e.value.args[0]
    assert msg.startswith(str(f)) and "skeleton name 'h36m17' is a built-in skeleton's, but these joints/parents " \
        "differ from it (joint 0 is 'j0', the built-in's is 'Hip'); give the custom skeleton another name" in msg
    # same names, other tree: a different skeleton too
    reparented = json.loads(ref.to_json())
    reparented["parents"][13] = 8
    with pytest.raises(InputError, match=r"joint 13 \(LWrist\) has parent 8, the built-in's 12"):
        skeleton_from_json(reparented)
    with pytest.raises(InputError, match="5 joints, the built-in has 17"):
        skeleton_from_json({"name": "coco17", "joints": list("abcde"), "parents": [-1, 0, 0, 1, 2]})
    # the same joints and parents under the built-in name are fine, with extra bones or other pairs
    same = skeleton_from_json({"name": "h36m17", "joints": list(ref.joints), "parents": list(ref.parents),
                               "extra_bones": [["LWrist", "RWrist"]]})
    assert same.extra_bones == ((13, 16),)
    renamed["name"] = "my17"
    assert skeleton_from_json(renamed).name == "my17"


def test_convert_refuses_a_skeleton_object_whose_content_differs_from_its_builtin_name():
    coco = get_skeleton("coco17")
    W = np.random.default_rng(3).normal(size=(2, 17, 2))
    # a Skeleton object is converted like its name...
    np.testing.assert_array_equal(convert(W, coco, "h36m17")[0], convert(W, "coco17", "h36m17")[0])
    np.testing.assert_array_equal(convert(W, coco, get_skeleton("h36m17"))[0], convert(W, "coco17", "h36m17")[0])
    # ...unless it only borrows the name: the coco17 map would pick the wrong joints
    imposter = Skeleton("coco17", tuple(reversed(coco.joints)), coco.parents)
    with pytest.raises(KeyError) as e:
        convert(W, imposter, "h36m17")
    assert "convert source: skeleton name 'coco17' is a built-in skeleton's" in e.value.args[0]


def test_builtin_arms_are_mirror_chains_of_each_skeleton():
    """The arm of every built-in definition: shoulder -> elbow -> wrist down its tree, and the right
    arm the left one mirrored by the skeleton's own left/right pairs."""
    from monocap.skeleton import builtin_defs
    for name, d in builtin_defs().items():
        sk = get_skeleton(name)
        left, right = ([sk.index(n) for n in arm] for arm in d.arms)
        for arm in (left, right):
            assert sk.parents[arm[1]] == arm[0] and sk.parents[arm[2]] == arm[1], name
        assert list(sk.flip_indices()[left]) == right, name


def test_heading_pair_is_the_hips_skipping_zero_length_pairs():
    h17 = get_skeleton("h36m17")
    assert h17.heading_pair() == (h17.index("LHip"), h17.index("RHip"))
    cmu = get_skeleton("cmu38")
    assert cmu.heading_pair() == (cmu.index("LHipJoint"), cmu.index("RHipJoint"))
    # on poses, CMU's zero-length hip joints (on the root) are passed over for the hips proper
    assert cmu.heading_pair(cmu.rest_pose) == (cmu.index("LeftHip"), cmu.index("RightHip"))
    assert Skeleton("chain", ("a", "b"), (-1, 0)).heading_pair() is None


def test_joint_map_missing_names_the_joints_a_source_lacks():
    from monocap.skeleton import convert, get_joint_map, get_skeleton
    for src in ("mpii16", "coco17", "h36m32"):
        jm = get_joint_map(src, "h36m17")
        n = get_skeleton(src).num_joints
        mask = convert(np.zeros((1, n, 2)), src, "h36m17")[1][0]
        assert jm.missing == tuple(j for j, v in zip(get_skeleton("h36m17").joints, mask) if v == 0)
    assert get_joint_map("mpii16", "h36m17").missing == ("Spine",)


@pytest.mark.parametrize("name, knees", [
    ("h36m17", [("RHip", "RKnee", "RFoot"), ("LHip", "LKnee", "LFoot")]),
    ("h36m32", [("RightUpLeg", "RightLeg", "RightFoot"), ("LeftUpLeg", "LeftLeg", "LeftFoot")]),
    ("mpii16", [("RHip", "RKnee", "RAnkle"), ("LHip", "LKnee", "LAnkle")]),
    ("coco17", [("left_hip", "left_knee", "left_ankle"), ("right_hip", "right_knee", "right_ankle")]),
    ("cmu31", [("LeftHip", "LeftKnee", "LeftAnkle"), ("RightHip", "RightKnee", "RightAnkle")]),
])
def test_knee_bones_name_thigh_and_shin(name, knees):
    sk = get_skeleton(name)
    got = [(sk.joints[sk.bones[t][0]], sk.joints[sk.bones[t][1]], sk.joints[sk.bones[s][1]]) for t, s in sk.knee_bones]
    assert got == knees
    assert all(sk.bones[t][1] == sk.bones[s][0] for t, s in sk.knee_bones)


def test_a_chain_without_knee_names_has_no_knee_bones():
    sk = Skeleton("chain", ("a", "b", "c"), (-1, 0, 1))
    assert sk.knee_bones == ()


@pytest.mark.parametrize("name, elbows", [
    ("h36m17", [("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist")]),
    ("h36m32", [("LeftArm", "LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm", "RightHand")]),
    ("mpii16", [("RShoulder", "RElbow", "RWrist"), ("LShoulder", "LElbow", "LWrist")]),
    ("coco17", [("left_shoulder", "left_elbow", "left_wrist"), ("right_shoulder", "right_elbow", "right_wrist")]),
])
def test_elbow_bones_name_upper_arm_and_forearm(name, elbows):
    sk = get_skeleton(name)
    got = [(sk.joints[sk.bones[t][0]], sk.joints[sk.bones[t][1]], sk.joints[sk.bones[s][1]]) for t, s in sk.elbow_bones]
    assert got == elbows
    assert Skeleton("chain", ("a", "b", "c"), (-1, 0, 1)).elbow_bones == ()
