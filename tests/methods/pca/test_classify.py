"""Motion classification and automatic periodic / non-periodic switching (thesis Sec. 4.1.6.9)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from monocap.bench.classify import splice
from monocap.methods.pca.classify import (NON_PERIODIC, PERIODIC, Segment, classify_motion, reconstruct_pca_auto,
                              segments_from_curve)
from monocap.cli import main
from monocap.data import demo_walk
from monocap.io.npz import load_monocap_npz, save_monocap_npz
from monocap.io.paths import shared_data_dir
from monocap.errors import InputError
from monocap.metrics import pa_mpjpe
from monocap.simulate import simulate_observations

RAISED = 40


def _arms_raised(pose, sk):
    """``pose`` with both arms straight up (shoulder -> elbow -> wrist along +Y, lengths kept)."""
    P = pose.copy()
    for side in ("L", "R"):
        s, e, w = (sk.index(side + n) for n in ("Shoulder", "Elbow", "Wrist"))
        up, lo = np.linalg.norm(P[e] - P[s]), np.linalg.norm(P[w] - P[e])
        P[e] = P[s] + [0.0, up, 0.0]
        P[w] = P[e] + [0.0, lo, 0.0]
    return P


@pytest.fixture(scope="module")
def embedded_splice():
    """demo walk (90) + the walk's last pose frozen with arms raised (40) + demo walk (90)."""
    P, sk = demo_walk()
    frozen = np.repeat(_arms_raised(P[-1], sk)[None], RAISED, 0)
    S, ranges = splice([P, frozen, P], sk)
    obs = simulate_observations(S, sk, seed=0)
    return S, sk, ranges, obs


def test_segments_from_curve_merges_short_runs():
    rel = np.full(60, 0.01)
    rel[20:35] = 0.1          # a real segment
    rel[50:52] = 0.1          # a 2-frame blip: merged away
    segs = segments_from_curve(rel * 100, rel, 0.05, 10)
    assert [(s.start, s.end, s.label) for s in segs] == [(0, 20, PERIODIC), (20, 35, NON_PERIODIC),
                                                         (35, 60, PERIODIC)]
    assert segs[1].error_px == pytest.approx(10.0) and segs[1].frames == 15


def test_splice_is_continuous(embedded_splice):
    S, sk, ranges, _ = embedded_splice
    assert ranges == [(0, 90), (90, 130), (130, 220)]
    root_step = np.linalg.norm(np.diff(S[:, sk.root, [0, 2]], axis=0), axis=1)
    # no teleport at the joins: the largest root step is that of the walk itself
    assert root_step.max() < 0.1


def test_classify_walk_is_periodic():
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=3)
    segs = classify_motion(obs.keypoints_2d, sk, obs.confidence, basis="walk")
    assert [s.label for s in segs] == [PERIODIC] and (segs[0].start, segs[0].end) == (0, len(P))


def test_classify_detects_non_walking_segment(embedded_splice):
    S, sk, ranges, obs = embedded_splice
    segs = classify_motion(obs.keypoints_2d, sk, obs.confidence, basis="walk")
    non = [s for s in segs if s.label == NON_PERIODIC]
    assert len(non) == 1, segs
    a, b = ranges[1]
    # detected within a classification window of the true boundaries
    assert abs(non[0].start - a) <= 10 and abs(non[0].end - b) <= 10, segs
    assert non[0].error_rel > 2 * max(s.error_rel for s in segs if s.label == PERIODIC)


def test_reconstruct_pca_auto_switches(embedded_splice):
    S, sk, ranges, obs = embedded_splice
    rec = reconstruct_pca_auto(obs.keypoints_2d, sk, obs.confidence, basis="walk")
    assert rec.poses_3d.shape == S.shape and rec.cameras.shape == (len(S), 2, 3)
    segs = rec.diagnostics["segments"]
    assert rec.diagnostics["method"] == "pca-auto"
    assert [d["method"] for d in segs] == ["pca-periodic", "pca", "pca-periodic"]
    assert segs[0]["start"] == 0 and segs[-1]["end"] == len(S)
    e = pa_mpjpe(rec.poses_3d, S)
    a, b = ranges[1]
    assert e[:a].mean() < 60 and e[b:].mean() < 60
    # given segments are used as they are
    one = [Segment(0, len(S), NON_PERIODIC, 0.0)]
    rec1 = reconstruct_pca_auto(obs.keypoints_2d, sk, obs.confidence, basis="walk", segments=one)
    assert [d["method"] for d in rec1.diagnostics["segments"]] == ["pca"]


def test_classify_bad_input():
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0)
    with pytest.raises(InputError, match="window"):
        classify_motion(obs.keypoints_2d, sk, basis="walk", window=3)
    with pytest.raises(InputError, match="threshold"):
        classify_motion(obs.keypoints_2d, sk, basis="walk", threshold=-1.0)
    with pytest.raises(InputError, match="fewer than the classification window"):
        classify_motion(obs.keypoints_2d[:8], sk, basis="walk")
    with pytest.raises(InputError, match="cover"):
        reconstruct_pca_auto(obs.keypoints_2d, sk, basis="walk", segments=[Segment(0, 10, PERIODIC, 0.0)])


def test_cli_classify(embedded_splice, tmp_path, capsys):
    S, sk, ranges, obs = embedded_splice
    inp = tmp_path / "in.npz"
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk, fps=30.0)
    assert main(["classify", str(inp), "--basis", "walk"]) == 0
    out = capsys.readouterr().out
    assert "non-periodic" in out and "threshold" in out
    assert main(["classify", str(inp), "--basis", "walk", "--json", "--window", "12"]) == 0
    segs = json.loads(capsys.readouterr().out)
    assert [s["label"] for s in segs] == [PERIODIC, NON_PERIODIC, PERIODIC]
    assert main(["classify", str(inp), "--basis", "walk", "--window", "2"]) == 2
    assert main(["classify", str(inp), "--basis", "walk", "-o", str(inp)]) == 2       # never overwrite the input
    out = tmp_path / "auto.npz"
    assert main(["classify", str(inp), "--basis", "walk", "--nonperiodic-basis", "jump", "-o", str(out)]) == 0
    assert "pca-periodic, pca, pca-periodic" in capsys.readouterr().out
    res = load_monocap_npz(out)
    assert res["poses_3d"].shape == S.shape
    diag = json.loads(str(res["diagnostics_json"]))
    assert diag["method"] == "pca-auto" and len(diag["segments"]) == 3


def test_classify_real_jump_splice():
    root = shared_data_dir()
    if root is None or not (root / "cmu" / "bvh").exists() or not (root / "cmu" / "positions").exists():
        pytest.skip("shared CMU data not available (set MONOCAP_DATA)")
    from monocap.bench.classify import cmu_splice
    S, ranges, _ = cmu_splice()
    sk = demo_walk()[1]
    obs = simulate_observations(S, sk, seed=0)
    segs = classify_motion(obs.keypoints_2d, sk, obs.confidence, basis="walk")
    non = [s for s in segs if s.label == NON_PERIODIC]
    a, b = ranges[1]
    # the jump (13_11 stands before and after its flight) is detected inside its piece, the walks are not
    assert non and all(a <= s.start and s.end <= b for s in non), segs
