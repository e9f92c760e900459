"""Property-based robustness: random arrays, JSON structures, skeletons and option values through
the CLI.  Each case either succeeds (exit 0) or fails cleanly (exit 2, one line, nothing left);
never a traceback.  About 340 generated cases per run (the ``max_examples`` below)."""
from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli, snapshot

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

from monocap.data import demo_walk  # noqa: E402
from monocap.io.npz import save_monocap_npz  # noqa: E402
from monocap.skeleton import get_skeleton  # noqa: E402

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                         HealthCheck.too_slow])


def _check(argv, capsys, folder: Path, inputs: dict[str, str]) -> int:
    """Run the CLI; on failure assert the clean-failure contract; inputs never change."""
    before = snapshot(folder)
    rc, err = run_cli(argv, capsys)
    assert "Traceback" not in err, err
    assert rc in (0, 2), f"exit {rc}: {err}"
    after = snapshot(folder)
    for name, digest in inputs.items():
        assert after.get(name) == digest, f"input {name} changed"
    if rc == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("monocap"), err
        assert after == before, "a failed command left files behind"
    return rc


class _Folder:
    def __enter__(self) -> Path:
        self.path = Path(tempfile.mkdtemp(prefix="monocap-robust-"))
        return self.path

    def __exit__(self, *exc):
        shutil.rmtree(self.path, ignore_errors=True)


# ----------------------------------------------------------------------------- npz arrays
_DTYPES = st.sampled_from([np.float64, np.float32, np.float16, np.int64, np.int8, np.uint8, np.bool_,
                           np.complex64])
_SHAPES = st.one_of(hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=20),
                    st.tuples(st.integers(0, 40), st.sampled_from([16, 17, 18]), st.sampled_from([1, 2, 3])))
_ELEMS = st.floats(allow_nan=True, allow_infinity=True, width=16)


@st.composite
def _keypoint_arrays(draw):
    dtype = draw(_DTYPES)
    shape = draw(_SHAPES)
    if np.dtype(dtype).kind in "fc":
        W = draw(hnp.arrays(dtype, shape, elements=_ELEMS if np.dtype(dtype).kind == "f" else None))
    else:
        W = draw(hnp.arrays(dtype, shape))
    conf = None
    if len(shape) >= 2 and draw(st.booleans()):
        conf = draw(hnp.arrays(np.float64, shape[:2], elements=st.floats(-1, 2) | st.just(float("nan"))))
    return W, conf


@settings(max_examples=100, **SETTINGS)
@given(data=_keypoint_arrays(), skeleton=st.sampled_from(["h36m17", "mpii16", "coco17", "nonsense"]),
       method=st.sampled_from(["mean-pose", "mean-depth", "kcs"]))
def test_random_keypoint_arrays(capsys, data, skeleton, method):
    W, conf = data
    with _Folder() as d:
        arrays = {"keypoints_2d": W, "skeleton": np.array(skeleton), "fps": np.array(30.0)}
        if conf is not None:
            arrays["confidence"] = conf
        np.savez(d / "in.npz", **arrays)                  # raw np.savez: not validated on the way in
        inputs = snapshot(d)
        _check(["reconstruct", str(d / "in.npz"), "--method", method, "--iterations", "2",
                "-o", str(d / "out.npz")] if method == "kcs" else
               ["reconstruct", str(d / "in.npz"), "--method", method, "-o", str(d / "out.npz")],
               capsys, d, inputs)


@settings(max_examples=40, **SETTINGS)
@given(nan_frac=st.floats(0, 1), zero_conf=st.floats(0, 1), seed=st.integers(0, 2 ** 16))
def test_nan_patterns_in_a_real_walk(capsys, nan_frac, zero_conf, seed):
    P, sk = demo_walk()
    rng = np.random.default_rng(seed)
    W = P[:30, :, :2].copy() * 500
    conf = np.ones(W.shape[:2])
    W[rng.random(W.shape[:2]) < nan_frac] = np.nan
    conf[rng.random(conf.shape) < zero_conf] = 0.0
    with _Folder() as d:
        np.savez(d / "in.npz", keypoints_2d=W, confidence=conf, skeleton=np.array("h36m17"), fps=np.array(30.0))
        _check(["reconstruct", str(d / "in.npz"), "--method", "kcs", "--iterations", "2", "-o", str(d / "o.npz")],
               capsys, d, snapshot(d))


# ----------------------------------------------------------------------------- JSON keypoint files
_JSON = st.recursive(st.none() | st.booleans() | st.integers(-10, 10) | st.floats(allow_nan=False, width=32)
                     | st.text(max_size=5),
                     lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner,
                                                                                  max_size=4),
                     max_leaves=30)


@st.composite
def _openpose(draw):
    person = st.fixed_dictionaries({"pose_keypoints_2d": st.one_of(
        st.lists(st.floats(-5, 700, allow_nan=False), min_size=0, max_size=80), _JSON)}) | _JSON
    return {"version": 1.3, "people": draw(st.one_of(st.lists(person, max_size=3), _JSON))}


@st.composite
def _coco(draw):
    entry = st.fixed_dictionaries({
        "image_id": st.one_of(st.integers(0, 5), _JSON),
        "category_id": st.just(1),
        "keypoints": st.one_of(st.lists(st.floats(-5, 700, allow_nan=False), min_size=0, max_size=60), _JSON),
        "score": st.one_of(st.floats(0, 1), _JSON)}) | _JSON
    return draw(st.one_of(st.lists(entry, max_size=4), _JSON))


@settings(max_examples=60, **SETTINGS)
@given(doc=st.one_of(_openpose(), _JSON), name=st.sampled_from(["frame_000000000000_keypoints.json",
                                                                 "script><img src=x onerror=alert(1)>.json"]))
def test_random_openpose_json(capsys, doc, name):
    with _Folder() as d:
        (d / "op").mkdir()
        (d / "op" / name).write_text(json.dumps(doc))
        _check(["lift", str(d / "op"), "-o", str(d / "out"), "--method", "mean-pose", "--render", "none", "-q"],
               capsys, d, snapshot(d))


@settings(max_examples=60, **SETTINGS)
@given(doc=_coco())
def test_random_coco_json(capsys, doc):
    with _Folder() as d:
        (d / "results.json").write_text(json.dumps(doc))
        _check(["lift", str(d / "results.json"), "-o", str(d / "out"), "--method", "mean-pose", "--render", "none",
                "-q"], capsys, d, snapshot(d))


# ----------------------------------------------------------------------------- skeleton files
@st.composite
def _skeleton_doc(draw):
    sk = get_skeleton("h36m17")
    d = json.loads(sk.to_json())
    d["name"] = draw(st.sampled_from(["mine", "h36m17", "", "x" * 3]))
    key = draw(st.sampled_from(["parents", "left", "right", "joints", "extra_bones", "rest_pose", "name", None]))
    if key is not None:
        d[key] = draw(_JSON)
    return d


@settings(max_examples=40, **SETTINGS)
@given(doc=_skeleton_doc())
def test_random_skeleton_files(capsys, doc):
    P, sk = demo_walk()
    with _Folder() as d:
        save_monocap_npz(d / "in.npz", keypoints_2d=P[:20, :, :2], skeleton=sk, fps=30.0)
        (d / "sk.json").write_text(json.dumps(doc))
        _check(["reconstruct", str(d / "in.npz"), "--skeleton-file", str(d / "sk.json"), "--method", "mean-pose",
                "-o", str(d / "o.npz")], capsys, d, snapshot(d))


# ----------------------------------------------------------------------------- option values
_NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-5, 5).map(str),
                     st.sampled_from(["", "abc", "1e400", "-0", "0x10", " 3", "nan", "-inf"]))


@settings(max_examples=40, **SETTINGS)
@given(option=st.sampled_from(["--lam", "--gamma", "--length-slack", "--iterations"]), value=_NUMBERS)
def test_random_option_values(capsys, option, value):
    P, sk = demo_walk()
    with _Folder() as d:
        save_monocap_npz(d / "in.npz", keypoints_2d=P[:12, :, :2] * 300, skeleton=sk, fps=30.0)
        args = ["reconstruct", str(d / "in.npz"), "--method", "kcs", "-o", str(d / "o.npz"), f"{option}={value}"]
        if option != "--iterations":
            args += ["--iterations", "2"]
        _check(args, capsys, d, snapshot(d))
