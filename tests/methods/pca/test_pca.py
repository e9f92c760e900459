"""Tests for monocap.methods.pca (thesis Sec. 4.1, Algorithm 1): periodic and non-periodic
reconstruction with a learned pose basis.

Bounds were measured first (PA-MPJPE means over frames in mm; embedded CMU walk 35_01 seen by
monocap.simulate.simulate_observations(seed=s), s = 0..4, weak perspective, no noise; shipped
``walk`` basis, which holds no subject-35 trial) and set with ~25 % headroom over the worst seed;
the measured values are in the comments.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from monocap.methods.pca.basis import fit_basis, load_basis
from monocap.data import demo_walk
from monocap.io.paths import shared_data_dir
from monocap.errors import InputError
from monocap.methods.baselines import reconstruct_mean_depth
from monocap.methods.pca import periodic_coefficients, periodic_init, reconstruct_pca, reconstruct_pca_periodic
from monocap.methods.common import reprojection_rms
from monocap.methods.pca.reconstruct import prepare, start_from_poses
from monocap.skeleton import Skeleton
from monocap.metrics import bone_length_std, pa_mpjpe
from monocap.simulate import simulate_observations

SEEDS = range(5)


@lru_cache(maxsize=None)
def _obs(seed: int, occlusion: float = 0.0):
    P, sk = demo_walk()
    return simulate_observations(P, sk, seed=seed, occlusion=occlusion)


@lru_cache(maxsize=None)
def _run(method: str, seed: int, occlusion: float = 0.0, beta: float | None = None):
    P, sk = demo_walk()
    obs = _obs(seed, occlusion)
    kw = {} if beta is None else {"beta": beta}
    fn = reconstruct_pca if method == "pca" else reconstruct_pca_periodic
    return fn(obs.keypoints_2d, sk, obs.confidence, basis="walk", **kw)


def _err(rec) -> float:
    P, _ = demo_walk()
    return float(pa_mpjpe(rec.poses_3d, P).mean())


def _synthetic_periodic(T=120, seed=0):
    b = load_basis("walk")
    rng = np.random.default_rng(seed)
    alpha = np.sqrt(b.explained_variance) * rng.uniform(0.85, 1.45, b.k)
    omega = rng.uniform(0.12, 0.45, b.k)
    phi = rng.uniform(-np.pi, np.pi, b.k)
    return b, alpha, omega, phi, b.poses(periodic_coefficients(alpha, omega, phi, T))


@pytest.mark.parametrize("seed", SEEDS)
def test_periodic_recovers_known_alpha_omega_phi(seed):
    # noise-free 2D of poses made with the basis itself, through a known random camera path
    b, alpha, omega, phi, X = _synthetic_periodic()
    obs = simulate_observations(X, b.skeleton, seed=seed)
    rec = reconstruct_pca_periodic(obs.keypoints_2d, b.skeleton, basis=b)
    d = rec.diagnostics
    # measured: |d alpha| <= 4e-5, |d omega| <= 2e-6, |d phi| <= 7e-5, PA-MPJPE <= 0.004 mm
    assert np.abs(np.array(d["alpha"]) - alpha).max() < 1e-3
    assert np.abs(np.array(d["omega"]) - omega).max() < 1e-4
    assert np.abs(np.angle(np.exp(1j * (np.array(d["phi"]) - phi)))).max() < 2e-3
    assert float(pa_mpjpe(rec.poses_3d, X).mean()) < 0.1
    assert d["reprojection_px"][-1] < 0.01


def test_periodic_init_finds_frequencies():
    t = np.arange(200)
    theta = np.stack([0.3 * np.sin(0.2 * t + 1.0), 0.05 * np.sin(0.41 * t - 2.0) + 0.02], 1)
    a, c, om = periodic_init(theta)
    np.testing.assert_allclose(om, [0.2, 0.41], atol=0.003)
    np.testing.assert_allclose(np.hypot(a, c), [0.3, 0.05], rtol=0.05)


def test_non_periodic_recovers_poses_in_the_basis():
    b = load_basis("walk")
    rng = np.random.default_rng(1)
    theta = rng.normal(size=(60, b.k)) * np.sqrt(b.explained_variance)
    X = b.poses(theta)
    for seed in (0, 1):
        obs = simulate_observations(X, b.skeleton, seed=seed)
        rec = reconstruct_pca(obs.keypoints_2d, b.skeleton, basis=b, beta=0.0, iterations=40)
        # measured: < 0.01 mm
        assert float(pa_mpjpe(rec.poses_3d, X).mean()) < 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_cmu_walk_pca(seed):
    # measured (beta=3): 27.5, 21.7, 25.6, 28.9, 25.1
    assert _err(_run("pca", seed)) < 36.0


@pytest.mark.parametrize("seed", SEEDS)
def test_cmu_walk_pca_periodic(seed):
    # measured: 32.2, 29.8, 31.9, 34.3, 31.6
    assert _err(_run("pca-periodic", seed)) < 43.0


def test_cmu_walk_beats_baseline_on_average():
    # measured means: pca 25.8, periodic 32.0, mean-pose depth 44.6
    P, sk = demo_walk()
    base = np.mean([float(pa_mpjpe(reconstruct_mean_depth(_obs(s).keypoints_2d, sk).poses_3d, P).mean())
                    for s in SEEDS])
    pca = np.mean([_err(_run("pca", s)) for s in SEEDS])
    per = np.mean([_err(_run("pca-periodic", s)) for s in SEEDS])
    assert pca < 32.0 and per < 40.0
    assert pca < 0.8 * base and per < 0.9 * base


def test_bone_length_regulariser_lowers_bone_length_variance():
    _, sk = demo_walk()
    ratios = []
    for s in SEEDS:
        off = bone_length_std(_run("pca", s, beta=0.0).poses_3d, sk).mean()
        on = bone_length_std(_run("pca", s).poses_3d, sk).mean()
        ratios.append(on / off)
    # measured ratios (beta 3 vs 0): 0.35, 0.74, 0.41, 0.63, 0.45
    assert max(ratios) < 0.9 and np.mean(ratios) < 0.7


@pytest.mark.parametrize("method", ["pca", "pca-periodic"])
def test_random_occlusion(method):
    # 10 % of (frame, joint) entries missing (NaN, confidence 0); measured: pca 26.2-34.8,
    # periodic 30.1-34.0
    errs = [_err(_run(method, s, occlusion=0.1)) for s in SEEDS]
    assert max(errs) < 44.0


def test_periodic_noise_gamma_smooths_cameras_on_noisy_input_only():
    # the camera regulariser grows with the estimated 2D noise: ~0 on clean input, ~0.1 at 20 % noise.
    # Measured on the demo walk at 20 % noise, seeds 0-4 (default / noise_gamma 0): 33.97 / 37.96,
    # 34.61 / 34.59, 36.00 / 35.43, 32.01 / 32.59, 36.22 / 36.84 mm; means 34.56 / 35.48
    P, sk = demo_walk()
    clean = _run("pca-periodic", 0).diagnostics
    assert clean["gamma"] < 0.01 and clean["options"]["noise_gamma"] == 1.0
    on, off = [], []
    for s in SEEDS:
        obs = simulate_observations(P, sk, seed=s, noise_pct=20)
        r = reconstruct_pca_periodic(obs.keypoints_2d, sk, obs.confidence, basis="walk")
        assert 0.05 < r.diagnostics["gamma"] < 0.2
        on.append(_err(r))
        off.append(_err(reconstruct_pca_periodic(obs.keypoints_2d, sk, obs.confidence, basis="walk", noise_gamma=0.0)))
    assert np.mean(on) < np.mean(off) - 0.4


def test_periodic_init_on_smoothed_2d_helps_at_noise_and_not_on_clean_input():
    # only the initialising run sees the 2D smoothed over time (init_smooth frames). Demo walk, seeds
    # 0-4, default (2 frames) / init_smooth 0: 20 % noise 33.97 / 34.67, 34.61 / 36.77, 36.00 / 35.64,
    # 32.01 / 32.88, 36.22 / 38.18 mm (means 34.56 / 35.63); clean means 31.95 / 31.96
    P, sk = demo_walk()
    assert _run("pca-periodic", 0).diagnostics["options"]["init_smooth"] == 2.0
    noisy, raw, clean, clean_raw = [], [], [], []
    for s in SEEDS:
        obs = simulate_observations(P, sk, seed=s, noise_pct=20)
        noisy.append(_err(reconstruct_pca_periodic(obs.keypoints_2d, sk, obs.confidence, basis="walk")))
        raw.append(_err(reconstruct_pca_periodic(obs.keypoints_2d, sk, obs.confidence, basis="walk", init_smooth=0.0)))
        o = _obs(s)
        clean.append(_err(_run("pca-periodic", s)))
        clean_raw.append(_err(reconstruct_pca_periodic(o.keypoints_2d, sk, o.confidence, basis="walk", init_smooth=0.0)))
    assert np.mean(noisy) < np.mean(raw) - 0.5
    assert abs(np.mean(clean) - np.mean(clean_raw)) < 0.2
    o = _obs(0)
    for bad in (-1.0, float("nan")):
        with pytest.raises(InputError, match="init_smooth"):
            reconstruct_pca_periodic(o.keypoints_2d, sk, o.confidence, basis="walk", init_smooth=bad)


def test_diagnostics_and_output_shapes():
    rec = _run("pca", 0)
    d = rec.diagnostics
    T = len(demo_walk()[0])
    assert rec.poses_3d.shape == (T, 17, 3) and rec.cameras.shape == (T, 2, 3) and rec.translations.shape == (T, 2)
    assert len(d["reprojection_px"]) == 1 + 2 * d["iterations"]
    assert d["reprojection_px"][-1] < 0.5 * d["reprojection_px"][0]
    np.testing.assert_allclose(rec.poses_3d[:, 0], 0.0, atol=1e-12)   # root-relative
    # the returned cameras reproject the poses onto the input pixels
    obs = _obs(0)
    rms = np.sqrt(((rec.reprojection() - obs.keypoints_2d) ** 2).sum(-1).mean())
    assert rms == pytest.approx(d["reprojection_px"][-1], rel=1e-6)
    dp = _run("pca-periodic", 0).diagnostics
    assert len(dp["alpha"]) == len(dp["omega"]) == len(dp["phi"]) == 6
    assert len(dp["reprojection_px"]) == dp["init_steps"] + 2 * dp["iterations"]


def test_relative_variance_and_gamma_run():
    P, sk = demo_walk()
    obs = _obs(2)
    r = reconstruct_pca(obs.keypoints_2d, sk, obs.confidence, basis="walk", relative_variance=True, gamma=0.1)
    assert np.isfinite(r.poses_3d).all() and _err(r) < 40.0


def test_input_errors():
    P, sk = demo_walk()
    W = _obs(0).keypoints_2d
    with pytest.raises(InputError, match="basis"):
        reconstruct_pca(W, sk)
    with pytest.raises(InputError, match="beta"):
        reconstruct_pca(W, sk, basis="walk", beta=-1.0)
    with pytest.raises(InputError, match="iterations"):
        reconstruct_pca_periodic(W, sk, basis="walk", iterations=0)
    with pytest.raises(InputError, match="at least 4"):
        reconstruct_pca_periodic(W[:3], sk, basis="walk")
    with pytest.raises(InputError, match="joints per frame"):
        reconstruct_pca(W[:, :10], sk, basis="walk")
    with pytest.raises(InputError, match="1..6"):
        reconstruct_pca(W, sk, basis="walk", k=7)


def test_fewer_base_poses():
    P, sk = demo_walk()
    obs = _obs(0)
    for fn in (reconstruct_pca, reconstruct_pca_periodic):
        r = fn(obs.keypoints_2d, sk, obs.confidence, basis="walk", k=3)
        assert np.asarray(r.diagnostics["coefficients"]).shape == (len(P), 3) and r.diagnostics["options"]["k"] == 3


def _cmu_walks():
    root = shared_data_dir()
    if root is None or not (root / "cmu" / "bvh" / "35_02.bvh").exists():
        pytest.skip("shared CMU data not available (set MONOCAP_DATA)")
    from monocap.io.bvh import read_bvh
    return [read_bvh(root / "cmu" / "bvh" / f"35_{i:02d}.bvh").resample(30).convert("h36m17").poses_3d
            for i in range(2, 17)]


def test_cmu_walk_leave_one_trial_out_basis():
    # basis of the other subject-35 walks 35_02..35_16 (PROTOCOLS: leave-one-trial-out), test 35_01;
    # measured: pca 7.3-11.1, periodic 10.0-10.9 (thesis Table 4.2, walk35: 11.22)
    P, sk = demo_walk()
    b = fit_basis(_cmu_walks(), sk, 6)
    for s in SEEDS:
        obs = _obs(s)
        for fn in (reconstruct_pca, reconstruct_pca_periodic):
            r = fn(obs.keypoints_2d, sk, obs.confidence, basis=b)
            assert float(pa_mpjpe(r.poses_3d, P).mean()) < 14.0, (fn.__name__, s)


# ------------------------------------------------------------------ coefficient prior (walk-wide)
def test_coefficient_prior_step_is_the_regularised_least_squares_solution():
    # with beta = 0 and fixed cameras the coefficient step is linear least squares plus the prior:
    # per frame theta = (A^T A + diag(w))^-1 A^T r0, w = prior / (T lambda)
    from monocap.camera import estimate_weak_perspective
    from monocap.methods.pca.reconstruct import (BoneLengths, LinearResidual, _coefficients_np, prepare,
                                                 prior_weights)
    P, sk = demo_walk()
    obs = _obs(0)
    basis, W, m, _, _ = prepare(obs.keypoints_2d, sk, obs.confidence, "walk-wide")
    K, _ = estimate_weak_perspective(W, P, m)
    lin = LinearResidual(W, m, K, basis)
    w = prior_weights(basis, 1e-3, len(W))
    theta, _ = _coefficients_np(lin, BoneLengths(basis, sk, False), np.zeros((len(W), basis.k)), 0.0, prior_w=w)
    A = lin.A
    want = np.linalg.solve(np.swapaxes(A, 1, 2) @ A + np.diag(w), np.einsum("tik,ti->tk", A, lin.r0)[..., None])[..., 0]
    np.testing.assert_allclose(theta, want, rtol=1e-6, atol=1e-9)
    # and the prior shrinks it: without it the same step gives larger coefficients
    free, _ = _coefficients_np(lin, BoneLengths(basis, sk, False), np.zeros_like(theta), 0.0)
    assert np.abs(theta).sum() < 0.9 * np.abs(free).sum()


def test_prior_defaults_to_the_basis_and_can_be_overridden():
    P, sk = demo_walk()
    obs = _obs(1)
    ww = load_basis("walk-wide")
    args = (obs.keypoints_2d, sk, obs.confidence)
    own = reconstruct_pca(*args, basis=ww)
    assert own.diagnostics["options"]["prior"] == ww.prior == 1e-4
    np.testing.assert_array_equal(own.poses_3d, reconstruct_pca(*args, basis=ww.with_prior(0), prior=1e-4).poses_3d)
    off = reconstruct_pca(*args, basis=ww, prior=0)
    np.testing.assert_array_equal(off.poses_3d, reconstruct_pca(*args, basis=ww.with_prior(0)).poses_3d)
    assert off.diagnostics["options"]["prior"] == 0.0
    # a very strong prior leaves (almost) the mean pose
    huge = reconstruct_pca(*args, basis=ww, prior=1e3)
    assert np.abs(np.asarray(huge.diagnostics["coefficients"])).max() < 0.01
    with pytest.raises(InputError, match="prior"):
        reconstruct_pca(*args, basis=ww, prior=-1.0)


def test_wide_basis_beats_the_thesis_basis_on_a_person_neither_saw():
    # demo walk = CMU 35_01; neither shipped walk basis holds a subject-35 trial.  Measured seeds
    # 0..4, PA-MPJPE mm: walk 27.24 21.62 25.39 28.88 24.98, walk-wide 16.94 11.98 14.84 18.47 14.43 (before its
    # subjects weighed the same and its poses were mirrored: 19.25 13.63 18.34 21.16 17.55)
    for seed in (0, 3):
        P, sk = demo_walk()
        obs = _obs(seed)
        wide = _err(reconstruct_pca(obs.keypoints_2d, sk, obs.confidence, basis="walk-wide"))
        assert wide < 26.0 and wide < _err(_run("pca", seed)) - 4.0


def test_start_from_poses_is_the_basis_projection_with_its_cameras():
    # a basis that holds the walk (k = 30 of its own 90 frames: 99.9999 % of the variance): started at
    # the true poses, the start's poses are the truth (in the canonical frame) and its cameras reproject them
    P, sk = demo_walk()
    obs = _obs(2)
    basis, W, m, _, spread = prepare(obs.keypoints_2d, sk, obs.confidence, fit_basis([P], sk, 30))
    theta, K = start_from_poses(W, m, basis, P, 0.3)
    assert theta.shape == (len(P), 30)
    assert pa_mpjpe(basis.poses(theta), P).mean() < 1.0            # measured 0.07 mm
    assert reprojection_rms(W, m, basis.poses(theta), K) * spread < 0.1   # px; measured 0.009


def test_init_auto_is_kcs_for_a_basis_with_a_prior_and_the_mean_pose_otherwise():
    P, sk = demo_walk()
    obs = _obs(1)
    args = (obs.keypoints_2d, sk, obs.confidence)
    wide = reconstruct_pca(*args, basis="walk-wide")
    assert wide.diagnostics["init"] == "kcs" and wide.diagnostics["options"]["init"] == "auto"
    np.testing.assert_array_equal(wide.poses_3d, reconstruct_pca(*args, basis="walk-wide", init="kcs").poses_3d)
    # the thesis's form starts at the mean pose (Sec. 4.1.5): auto leaves it bit-identical to init="mean"
    thesis = _run("pca", 1)
    assert thesis.diagnostics["init"] == "mean"
    np.testing.assert_array_equal(thesis.poses_3d, reconstruct_pca(*args, basis="walk", init="mean").poses_3d)
    # either start can be asked for with either basis, and the two starts differ
    mean = reconstruct_pca(*args, basis="walk-wide", init="mean")
    assert mean.diagnostics["init"] == "mean" and not np.array_equal(mean.poses_3d, wide.poses_3d)
    # measured PA-MPJPE on seed 1: walk-wide from KCS 13.85, from the mean pose 13.63 mm; walk from KCS
    # 21.64, from the mean pose 21.62
    assert _err(wide) < 18.0 and _err(mean) < 18.0
    assert _err(reconstruct_pca(*args, basis="walk", init="kcs")) < 27.0
    with pytest.raises(InputError, match="init must be one of auto, mean, kcs"):
        reconstruct_pca(*args, basis="walk-wide", init="rest")


def test_kcs_start_without_a_rest_pose_starts_kcs_at_the_basis_mean():
    P, sk = demo_walk()
    obs = _obs(0, 0.1)
    bare = Skeleton("bare17", sk.joints, sk.parents, sk.left, sk.right)
    rec = reconstruct_pca(obs.keypoints_2d, bare, obs.confidence, basis=load_basis("walk-wide"), init="kcs")
    assert rec.diagnostics["init"] == "kcs" and np.isfinite(rec.poses_3d).all()
    assert _err(rec) < 26.0                     # measured 20.77 mm (KCS from the skeleton's rest pose: 20.77)
