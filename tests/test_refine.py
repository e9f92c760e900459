"""Temporal refinement of per-frame RepNet (monocap.refine)."""
import numpy as np
import pytest

pytest.importorskip("torch")   # the per-frame RepNet input

from monocap.data import demo_walk  # noqa: E402
from monocap.methods import Reconstruction  # noqa: E402
from monocap.lifters import reconstruct_repnet  # noqa: E402
from monocap.metrics import bone_length_std  # noqa: E402
from monocap.refine import RefineConfig, mirror_viterbi, refine_sequence  # noqa: E402
from monocap.simulate import simulate_observations  # noqa: E402


def test_mirror_viterbi_flips_isolated_mirrored_frames_only():
    P, sk = demo_walk()
    X = P[:40] - P[:40, :1]
    M = X.copy()
    M[[10, 25]] *= np.array([1, 1, -1])
    flips = mirror_viterbi(M, flip_cost=0.02)
    assert set(np.flatnonzero(flips)) == {10, 25}
    # a consistently mirrored sequence stays as it is (nothing says it is mirrored)
    assert not mirror_viterbi(X * np.array([1, 1, -1])).any()


def test_refinement_steadies_bones_and_motion_on_a_real_walk():
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0, noise_pct=2.0)
    rec = reconstruct_repnet(obs.keypoints_2d, sk, obs.confidence)
    ref = refine_sequence(obs.keypoints_2d, sk, rec, obs.confidence)
    assert ref.diagnostics["energy"][1] < ref.diagnostics["energy"][0]
    before = bone_length_std(rec.poses_3d, sk).mean()
    after = bone_length_std(ref.poses_3d, sk).mean()
    assert after < 0.5 * before, (before, after)
    acc = lambda X: np.linalg.norm(X[2:] - 2 * X[1:-1] + X[:-2], axis=-1).mean()   # noqa: E731
    assert acc(ref.poses_3d) < 0.5 * acc(rec.poses_camera - rec.poses_camera[:, :1])
    # still explains the 2D about as well as the network did
    assert ref.diagnostics["reprojection_px"][0] < 2 * rec.diagnostics["reprojection_px"][0] + 2


def test_refine_rejects_mismatched_initial():
    P, sk = demo_walk()
    obs = simulate_observations(P[:10], sk, seed=0)
    bad = Reconstruction(P[:5], np.tile(np.eye(2, 3), (5, 1, 1)), np.zeros((5, 2)), sk)
    from monocap.errors import InputError
    with pytest.raises(InputError, match="initial reconstruction"):
        refine_sequence(obs.keypoints_2d, sk, bad, obs.confidence, RefineConfig(iterations=5))


def test_energy_gradient_matches_finite_differences():
    from scipy.optimize import approx_fprime

    from monocap.refine import _Energy
    P, sk = demo_walk()
    P = P[:12] - P[:12, :1]
    rng = np.random.default_rng(0)
    W = rng.normal(size=(12, 17, 2)) * 50 + 300
    m = (rng.random((12, 17)) > 0.2).astype(float)
    child = np.array([j for j, p in enumerate(sk.parents) if p >= 0])
    par = np.array([p for p in sk.parents if p >= 0])
    E = _Energy(W, m, P, child, par, 0, 150.0, RefineConfig(w_data=1.0))
    x = np.concatenate([(P + rng.normal(0, .05, P.shape)).reshape(-1), np.log(rng.uniform(100, 200, 12)),
                        rng.normal(300, 20, 24), rng.uniform(.1, .4, 16)])
    g = E(x)[1]
    gn = approx_fprime(x, lambda v: E(v)[0], 1e-6)
    assert np.abs(g - gn).max() < 1e-4 * np.abs(gn).max()
