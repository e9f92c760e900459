"""Observations: one missing-joint convention, validation in one place, the readers hand them out."""
from __future__ import annotations

import numpy as np
import pytest

import monocap
from monocap.data import demo_walk
from monocap.errors import InputError
from monocap.io.keypoints import Keypoints2D
from monocap.io.npz import load_observations, save_monocap_npz
from monocap.methods.base import check_observations
from monocap.observations import Observations
from monocap.simulate import simulate_observations
from monocap.skeleton import get_skeleton


def _walk_2d():
    P, sk = demo_walk()
    return simulate_observations(P, sk, seed=0), sk


def test_missing_joints_are_nan_with_confidence_zero_whatever_the_input_said():
    o, sk = _walk_2d()
    W, c = o.keypoints_2d.copy(), o.confidence.copy()
    c[5, 3] = 0.0
    W[5, 3] = (123.0, 456.0)                 # a stale value under confidence 0
    obs = Observations(W, c, sk)
    assert np.isnan(obs.keypoints_2d[5, 3]).all() and obs.confidence[5, 3] == 0
    assert np.isfinite(obs.keypoints_2d[obs.visible]).all()
    assert not obs.keypoints_2d.flags.writeable
    W[0, 0] = np.nan                         # NaN without confidence: missing
    obs2 = Observations.from_arrays(W, "h36m17")
    assert obs2.confidence[0, 0] == 0 and obs2.confidence[1, 0] == 1 and obs2.skeleton.name == "h36m17"


def test_bad_input_is_refused_with_the_methods_own_messages():
    o, sk = _walk_2d()
    with pytest.raises(InputError, match="non-finite coordinate.*confidence to 0"):
        W = o.keypoints_2d.copy()
        W[2, 1] = np.nan
        Observations(W, np.ones(W.shape[:2]), sk)
    with pytest.raises(InputError, match="joints per frame"):
        Observations(o.keypoints_2d[:, :10], o.confidence[:, :10], sk)
    with pytest.raises(InputError, match=r"confidence: values must be finite and in \[0, 1\]"):
        Observations(o.keypoints_2d, o.confidence * 2, sk)
    with pytest.raises(InputError, match="must be a Skeleton"):
        Observations(o.keypoints_2d, o.confidence, "h36m17")
    with pytest.raises(InputError, match="fps"):
        Observations(o.keypoints_2d, o.confidence, sk, fps=-1.0)


def test_reconstruct_takes_observations_and_equals_the_array_call():
    o, sk = _walk_2d()
    rec = monocap.reconstruct(o.observations, "kcs")
    ref = monocap.reconstruct_kcs(o.keypoints_2d, sk, o.confidence)
    assert np.array_equal(rec.poses_3d, ref.poses_3d)
    W, m = check_observations(o.observations, sk)
    assert np.array_equal(m, o.confidence) and np.isfinite(W).all()
    with pytest.raises(InputError, match="convert them first"):
        check_observations(o.observations, get_skeleton("mpii16"))
    with pytest.raises(InputError, match="expected monocap.Observations"):
        monocap.reconstruct(o.keypoints_2d, "kcs")


def test_readers_hand_out_observations(tmp_path):
    o, sk = _walk_2d()
    f = save_monocap_npz(tmp_path / "walk.npz", keypoints_2d=o.keypoints_2d, confidence=o.confidence,
                         skeleton=sk, fps=30.0)
    obs = load_observations(f)
    assert obs.fps == 30.0 and obs.skeleton.name == "h36m17" and obs.num_frames == 90
    np.testing.assert_array_equal(obs.keypoints_2d, o.keypoints_2d)
    with pytest.raises(InputError, match="no 'keypoints_2d'"):
        load_observations(save_monocap_npz(tmp_path / "3d.npz", poses_3d=demo_walk()[0], skeleton=sk))
    kp = Keypoints2D(np.zeros((2, 17, 2)) + np.arange(17)[None, :, None], np.ones((2, 17)), ["a", "b"], fps=25.0)
    kp.confidence[1, 4] = 0
    ko = kp.observations()
    assert ko.skeleton.name == "coco17" and ko.fps == 25.0 and np.isnan(ko.keypoints_2d[1, 4]).all()
    h = ko.converted("h36m17")
    assert h.skeleton.name == "h36m17" and h.keypoints_2d.shape == (2, 17, 2)
    assert ko.converted("coco17") is ko
