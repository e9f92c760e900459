"""Tests for monocap.methods.kcs (thesis Sec. 4.2, Algorithm 2) on a real CMU walk and on
non-human kinematic chains, plus its input validation.

Every bound was measured first (PA-MPJPE means over frames in mm; weak-perspective simulation with
monocap.simulate.simulate_observations(seed=...) for seeds 0..4, no noise) and set with ~25 %
headroom over the worst seed.  The measured values are in the comments above each bound.  To
print them again::

    OPENBLAS_NUM_THREADS=1 python -c "import sys; sys.path.insert(0, 'tests/methods'); \
        import test_kcs as t; print([t._walk_errors(s) for s in t.SEEDS])"
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from monocap.geometry import rotation_x, rotation_y, rotation_z
from monocap.data import demo_walk
from monocap.errors import InputError
from monocap.methods.baselines import reconstruct_mean_depth, reconstruct_mean_pose
from monocap.methods.kcs import reconstruct_kcs
from monocap.metrics import bone_length_std, pa_mpjpe
from monocap.simulate import simulate_observations
from monocap.io.paths import shared_data_dir
from monocap.skeleton import Skeleton, bone_lengths, get_skeleton

SEEDS = range(5)
#: the CMU BVH walks of ../shared/data (None without the data folder)
_DATA = shared_data_dir()
_CMU_BVH = _DATA / "cmu" / "bvh" if _DATA is not None else None


_walk = demo_walk   # (poses (90, 17, 3) metres, h36m17 skeleton) of the embedded CMU 35_01 walk


@lru_cache(maxsize=None)
def _walk_run(seed: int, static: bool = False, occlusion: float = 0.0, bone_step: bool = True):
    X, sk = _walk()
    obs = simulate_observations(X, sk, seed=seed, static=static, occlusion=occlusion)
    rec = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence, bone_step=bone_step)
    return obs, rec


def _walk_errors(seed: int, **kw) -> tuple[float, float]:
    """(KCS, mean-depth) PA-MPJPE in mm on the walk for one seed."""
    X, sk = _walk()
    obs, rec = _walk_run(seed, **kw)
    md = reconstruct_mean_depth(obs.keypoints_2d, sk, obs.confidence)
    return float(pa_mpjpe(rec.poses_3d, X).mean()), float(pa_mpjpe(md.poses_3d, X).mean())


def test_second_difference_gradient_matches_finite_differences():
    from monocap.methods.common import second_difference, second_difference_adjoint

    def _second_difference_gradient(Y):
        return second_difference_adjoint(second_difference(Y), len(Y))
    Y = np.random.default_rng(0).normal(size=(7, 5))

    def f(Z):
        return 0.5 * ((Z[2:] - 2 * Z[1:-1] + Z[:-2]) ** 2).sum()
    num = np.zeros_like(Y)
    for i in np.ndindex(Y.shape):
        e = np.zeros_like(Y)
        e[i] = 1e-6
        num[i] = (f(Y + e) - f(Y - e)) / 2e-6
    np.testing.assert_allclose(_second_difference_gradient(Y), num, atol=1e-6)


def test_noise_smoothing_helps_on_noisy_walk_and_is_negligible_on_clean():
    """noise_smooth (shape step's temporal penalty, grown with the estimated noise): measured on the
    demo walk, seeds 0..4, 5 % noise, with the 22 iterations, the kept iterate and the camera flip
    regulariser (gamma 0.3) of 2026-12-18 (session 28): 41.9 / 38.1 / 38.9 / 37.6 / 43.2 mm without,
    40.4 / 39.5 / 38.0 / 34.9 / 41.1 with (mean 39.95 -> 38.78; at 24 iterations without gamma 39.60 ->
    38.08); clean 15.9 / 17.5 / 20.4 / 16.6 / 17.3 without, the same to 0.1 mm with.  The per-seed
    differences are the depth signs' knife edge (a negligible change of the cost flips a leg's sign in
    a few frames), hence the tolerances: 1 mm clean, 2 mm for one noisy seed (seed 1: +1.4 mm; +1.1
    without gamma),
    and the mean gain must hold.  Measured without ``denoise`` (which smooths the 2D first)."""
    X, sk = _walk()
    noisy_gain = []
    for seed in range(5):
        clean = simulate_observations(X, sk, seed=seed)
        noisy = simulate_observations(X, sk, seed=seed, noise_pct=5.0)
        e = {}
        for name, obs in (("clean", clean), ("noisy", noisy)):
            for ns in (0.0, 2000.0):
                r = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence, noise_smooth=ns, denoise=False)
                e[name, ns] = float(pa_mpjpe(r.poses_3d, X).mean())
        assert abs(e["clean", 2000.0] - e["clean", 0.0]) < 1.0
        assert e["noisy", 2000.0] < e["noisy", 0.0] + 2.0
        noisy_gain.append(e["noisy", 0.0] - e["noisy", 2000.0])
        assert r.diagnostics["options"]["noise_smooth"] == 2000.0
    assert np.mean(noisy_gain) > 1.0, noisy_gain


def test_denoise_smooths_noisy_2d_first_and_leaves_clean_2d_alone():
    """denoise (temporal smoothing of the 2D, width by SURE): measured on the demo walk (90 frames),
    seeds 0..4, 5 % noise: 36.8 / 37.5 / 37.4 / 33.7 / 39.4 mm without, 35.5 / 32.4 / 35.5 / 35.0 / 39.1
    with (mean gain 1.5 mm; on 8 of the bench's walk35 walks x 2 paths 37.78 -> 33.10, jump 13_11 39.21 ->
    32.71); on clean 2D nothing is smoothed and the result is bit-identical."""
    X, sk = _walk()
    gains = []
    for seed in SEEDS:
        noisy = simulate_observations(X, sk, seed=seed, noise_pct=5.0)
        on, off = (reconstruct_kcs(noisy.keypoints_2d, sk, noisy.confidence, denoise=d) for d in (True, False))
        d = on.diagnostics
        assert max(d["denoise_sigma_frames"]) > 0 and d["noise_px_used"] < d["noise_px"] == off.diagnostics["noise_px"]
        assert len(d["denoise_sigma_frames"]) == 17 and not any(off.diagnostics["denoise_sigma_frames"])
        gains.append(float(pa_mpjpe(off.poses_3d, X).mean() - pa_mpjpe(on.poses_3d, X).mean()))
    assert np.mean(gains) > 0.5
    for seed in range(2):
        clean = simulate_observations(X, sk, seed=seed)
        on, off = (reconstruct_kcs(clean.keypoints_2d, sk, clean.confidence, denoise=d) for d in (True, False))
        np.testing.assert_array_equal(on.poses_3d, off.poses_3d)
        assert not any(on.diagnostics["denoise_sigma_frames"]) and on.diagnostics["options"]["denoise"] is True


def test_noise_slack_leaves_clean_2d_alone():
    """noise_slack (the bone step's pull towards the shape step's depth grown with the estimated 2D
    noise): on clean 2D the estimated noise is ~0.001 (units of the rest pose), so the slack moves by
    ~1 %: measured on the demo walk, seeds 0..4, 17.55 mm without, 17.57 with (<= 0.07 mm per seed;
    the test runs seeds 0..2).
    At 5 % noise this walk (subject 35) is worse with it, 35.81 -> 36.99 mm (per seed -0.8 .. +3.5);
    other people's walks are better (the next test)."""
    X, sk = _walk()
    for seed in range(3):
        clean = simulate_observations(X, sk, seed=seed)
        on, off = (reconstruct_kcs(clean.keypoints_2d, sk, clean.confidence, noise_slack=f) for f in (True, False))
        assert abs(float(pa_mpjpe(on.poses_3d, X).mean() - pa_mpjpe(off.poses_3d, X).mean())) < 0.3
        assert on.diagnostics["options"]["noise_slack"] is True and off.diagnostics["options"]["noise_slack"] is False


@pytest.mark.skipif(_CMU_BVH is None or not _CMU_BVH.exists(), reason="needs ../shared/data/cmu/bvh")
def test_noise_slack_helps_at_5_percent_noise_on_other_people():
    """Measured on the first walk of the first 8 CMU subjects other than 35 (camera path 0, 5 % noise):
    without 50.04 / 36.29 / 57.86 / 48.44 / 48.03 / 36.46 / 49.77 / 45.90 mm, with 46.99 / 36.57 / 57.72 /
    51.01 / 44.83 / 33.93 / 36.11 / 44.95 (mean 46.60 -> 44.01).  Per walk it goes either way (the depth
    signs' knife edge), so the mean gain is what must hold."""
    from monocap.bench.common import subject_walks
    walks = subject_walks()
    sk = get_skeleton("h36m17")
    gains = []
    for subject in [t for t in sorted(walks) if t != "35"][:8]:
        P = walks[subject][sorted(walks[subject])[0]]
        obs = simulate_observations(P, sk, seed=0, noise_pct=5.0)
        on, off = (reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence, noise_slack=f) for f in (True, False))
        gains.append(float(pa_mpjpe(off.poses_3d, P).mean() - pa_mpjpe(on.poses_3d, P).mean()))
    assert np.mean(gains) > 1.0, gains


# ---------------------------------------------------------------------------------- CMU walk
def test_walk_fixture_is_what_the_tests_assume():
    X, sk = _walk()
    assert X.shape == (90, 17, 3) and sk.name == "h36m17"


# measured, seeds 0..4: KCS 20.2, 17.5, 20.3, 22.5, 19.6 (worst 22.5 -> bound 30; before the knee
#                       rule of the depth signs 28.4, 19.2, 25.1, 26.9, 24.1)
#                       mean-depth 51.4, 21.2, 49.8, 51.4, 49.3
WALK_BOUND_MM = 30.0


@pytest.mark.parametrize("seed", SEEDS)
def test_kcs_walk_pa_mpjpe_below_bound(seed):
    kcs, _ = _walk_errors(seed)
    assert kcs < WALK_BOUND_MM


def test_kcs_walk_clearly_beats_mean_depth():
    # measured: KCS mean 20.0 mm, mean-depth mean 44.6 mm (ratio 0.45).  Seed 1 is a side view
    # (azimuth 252 deg) where the mean pose's depth is nearly right: 17.5 vs 21.2.
    errs = np.array([_walk_errors(s) for s in SEEDS])
    kcs, md = errs.mean(0)
    assert kcs < 0.7 * md
    assert (errs[:, 0] < errs[:, 1]).all()



def test_the_knee_rule_of_the_depth_signs_is_what_helps_the_legs():
    """knee_weight (a knee does not bend backwards, chosen jointly for thigh and shin): measured on
    the demo walk, seeds 0..4, clean: 28.4 / 19.2 / 25.1 / 26.9 / 24.1 mm without, 20.2 / 17.5 / 20.3 /
    22.5 / 19.6 with (5 % noise: mean 39.6 -> 37.5; 10 % missing: 30.8 -> 23.8)."""
    X, sk = _walk()
    errs = []
    for seed in SEEDS:
        obs, rec = _walk_run(seed)
        off = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence, knee_weight=0.0)
        assert off.diagnostics["options"]["knee_weight"] == 0.0 and rec.diagnostics["options"]["knee_weight"] == 1.0
        errs.append((float(pa_mpjpe(rec.poses_3d, X).mean()), float(pa_mpjpe(off.poses_3d, X).mean())))
    errs = np.array(errs)
    assert (errs[:, 0] < errs[:, 1]).all()
    assert errs[:, 0].mean() < errs[:, 1].mean() - 3.0


def test_mirror_lengths_take_the_seen_side_and_never_go_below_the_image_length():
    from monocap.methods.kcs import _mirror_lengths
    L = np.array([0.30, 0.40, 0.20, 0.25])
    lower = np.array([0.10, 0.10, 0.22, 0.10])
    seen_full = np.array([True, False, False, False])
    pairs = ((0, 1), (2, 3))
    out = _mirror_lengths(L, lower, seen_full, pairs, keep=1.0)
    # bone 1 was never seen near full length: its mirror's; neither of pair (2, 3) was: unchanged,
    # but bone 2 is never shorter than its image length
    assert out.tolist() == pytest.approx([0.30, 0.30, 0.22, 0.25])
    assert L.tolist() == [0.30, 0.40, 0.20, 0.25]                  # the input is not modified
    assert _mirror_lengths(L, lower, seen_full, pairs, keep=0.0).tolist() == pytest.approx(L.tolist())
    assert _mirror_lengths(L, lower, seen_full, pairs, keep=0.5)[1] == pytest.approx(0.35)
    both_seen = np.array([True, True, False, False])
    assert _mirror_lengths(L, lower, both_seen, pairs, keep=1.0)[:2].tolist() == pytest.approx([0.30, 0.40])


def test_twist_bones_and_the_joint_sign_choice():
    from monocap.methods.kcs import _pair_signs, _smooth_signs, _twist_bones, _twist_signs
    from monocap.skeleton import get_skeleton
    for name in ("h36m17", "mpii16"):
        sk = get_skeleton(name)
        names = [tuple(sk.joints[j] for j in sk.bones[b]) for b in _twist_bones(sk)]
        assert [n[1] for n in names] == ["LHip", "RHip", "LShoulder", "RShoulder"], name
    _, arm = _arm()
    assert _twist_bones(arm) is None
    # four bones: hips (0, 1), shoulders (2, 3).  The hip line points away from the camera in every
    # frame (left hip behind, right in front); the shoulders cross the image plane at frames 0, 20 and
    # 40, and their current depths say the shoulder line points the other way in frames 21..39 -- a
    # torso twisted by 180 degrees there
    T = 40
    t = np.arange(T)
    a = np.full((T, 4), 0.1)
    a[:, 2:] *= np.abs(np.sin(np.pi * t / 20))[:, None]
    z = np.tile([1.0, -1.0, 1.0, -1.0], (T, 1)) * a
    z[21:, 2:] *= -1
    bxy = np.full((T, 4, 2), 0.02)
    sg = _smooth_signs(a, z, 0.01)
    # each bone on its own follows its current depth (a sign change where it crosses the image plane is
    # smooth); the joint choice without a cost is the same
    assert (sg[21:, 2] == -1).all() and (sg[1:20, 2] == 1).all()
    assert np.array_equal(_pair_signs(sg, a, z, np.array([[0, 1, 2, 3]]), np.zeros((T, 1, 16)), 0.01), sg)
    out = _twist_signs(sg, a, bxy, z, (0, 1, 2, 3), 0.01, weight=1.0)
    assert (out * z)[:, :2].min() > 0                    # the hips keep theirs
    # (without the V cost both shoulders went to the same side, -/- then +/+, which dodged the line rule)
    assert (out[1:20, 2:] == [1, -1]).all() and (out[21:, 2:] == [1, -1]).all()
    # no weight, or the frames unobserved: nothing changes
    assert np.array_equal(_twist_signs(sg, a, bxy, z, (0, 1, 2, 3), 0.01, weight=0.0), sg)
    seen = np.ones(T, dtype=bool)
    seen[20:] = False
    assert np.array_equal(_twist_signs(sg, a, bxy, z, (0, 1, 2, 3), 0.01, weight=1.0, seen=seen), sg)


def test_knee_hinges_read_the_bend_direction_from_the_initial_pose():
    from monocap.methods.kcs import knee_hinges
    from monocap.skeleton import get_skeleton
    sk = get_skeleton("h36m17")
    rest = np.asarray(sk.rest_pose)
    rows = knee_hinges(sk, rest)
    names = [(sk.joints[sk.bones[t][0]], sk.joints[sk.bones[t][1]], sk.joints[sk.bones[s][1]]) for t, s, _ in rows]
    assert names == [("RHip", "RKnee", "RFoot"), ("LHip", "LKnee", "LFoot"),
                     ("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist")]
    # the built-in rest pose bends its knees and its elbows the human way (elbows the other way round)
    assert rows[:, 2].tolist() == [1, 1, -1, -1]
    # the same pose with its shins mirrored through the thighs' line bends the other way
    other = rest.copy()
    for hip, knee, foot in (("RHip", "RKnee", "RFoot"), ("LHip", "LKnee", "LFoot")):
        a, k, f = rest[sk.index(hip)], rest[sk.index(knee)], rest[sk.index(foot)]
        u = (k - a) / np.linalg.norm(k - a)
        v = f - k
        other[sk.index(foot)] = k + 2 * (v @ u) * u - v
    assert knee_hinges(sk, other)[:, 2].tolist() == [-1, -1, -1, -1]
    # straight knees say nothing: the human direction
    straight = rest.copy()
    for hip, knee, foot in (("RHip", "RKnee", "RFoot"), ("LHip", "LKnee", "LFoot")):
        a, k = rest[sk.index(hip)], rest[sk.index(knee)]
        straight[sk.index(foot)] = k + (k - a)
    for shoulder, elbow, wrist in (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist")):
        a, k = rest[sk.index(shoulder)], rest[sk.index(elbow)]
        straight[sk.index(wrist)] = k + 0.8 * (k - a)
    assert knee_hinges(sk, straight)[:, 2].tolist() == [1, 1, -1, -1]
    # elbows bent forwards like the knees: read as such
    other = rest.copy()
    for shoulder, elbow, wrist in (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist")):
        a, k, f = rest[sk.index(shoulder)], rest[sk.index(elbow)], rest[sk.index(wrist)]
        u = (k - a) / np.linalg.norm(k - a)
        other[sk.index(wrist)] = k + 2 * ((f - k) @ u) * u - (f - k)
    assert knee_hinges(sk, other)[:, 2].tolist() == [1, 1, 1, 1]
    # a chain without knees (the robot arm) has none, and KCS runs it unchanged
    _, arm = _arm()
    assert arm.knee_bones == () and knee_hinges(arm, np.asarray(arm.rest_pose)).shape == (0, 3)

@pytest.mark.parametrize("seed", SEEDS)
def test_kcs_reprojection_decreases_and_matches_the_result(seed):
    obs, rec = _walk_run(seed)
    h = rec.diagnostics["reprojection_px"]
    # measured: first 5.7-12.9 px, last 0.0013-0.0089 px (noise-free input)
    assert h[-1] <= h[0] and h[-1] < 0.05 * h[0]
    # the history runs to the iterate returned (the one whose bone lengths vary least, keep_best)
    kept = rec.diagnostics["kept_iteration"]
    assert 6 <= kept <= rec.diagnostics["iterations"] == 22
    assert len(h) == 1 + 2 * kept and len(rec.diagnostics["rank"]) == rec.diagnostics["iterations"]
    # the last diagnostic is the RMS reprojection error of the returned poses and cameras
    rms = np.sqrt(((rec.reprojection() - obs.keypoints_2d) ** 2).sum(-1).mean())
    assert rms == pytest.approx(h[-1], abs=1e-6)
    T, J = obs.keypoints_2d.shape[:2]
    assert rec.poses_3d.shape == (T, J, 3) and rec.cameras.shape == (T, 2, 3) and rec.translations.shape == (T, 2)
    assert np.allclose(rec.poses_3d[:, rec.skeleton.root], 0.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_kcs_walk_keeps_bone_lengths_nearly_constant(seed):
    # Prop. 1 (diag Psi constant), which the bone step pulls towards.  measured: largest per-bone
    # std over time 3.7-5.0 mm (bone lengths 0.1-0.45 m).  The ground truth has up to 0.9 mm
    # (thorax->shoulder is not one rigid CMU bone).
    _, rec = _walk_run(seed)
    X, sk = _walk()
    assert bone_length_std(X, sk, scale_normalise=False).max() < 1.0
    assert bone_length_std(rec.poses_3d, sk, scale_normalise=False).max() < 7.0


# measured, seeds 0..4: 19.4, 18.2, 20.6, 22.7, 19.3 (worst 22.7 -> bound 30); tested on two of
# them (the worst, 3, and the side view, 1) to keep the suite fast
@pytest.mark.parametrize("seed", [1, 3])
def test_kcs_walk_static_camera_below_bound(seed):
    obs, _ = _walk_run(seed, static=True)
    assert obs.params["drift_deg_per_frame"] == 0.0
    kcs, _ = _walk_errors(seed, static=True)
    assert kcs < 30.0


# measured, seeds 0..4: 21.3, 26.2, 21.7, 27.7, 21.9 (worst 27.7 -> bound 36); reprojection of the
# visible joints 5.6-12.5 px -> 0.15-0.40 px; tested on seeds 1 and 3 (the worst) as above
@pytest.mark.parametrize("seed", [1, 3])
def test_kcs_walk_with_10_percent_occlusion_below_looser_bound(seed):
    obs, rec = _walk_run(seed, occlusion=0.1)
    assert (obs.confidence == 0).mean() == pytest.approx(0.1, abs=0.002)
    assert np.isfinite(rec.poses_3d).all()
    h = rec.diagnostics["reprojection_px"]
    assert h[-1] <= h[0]
    kcs, _ = _walk_errors(seed, occlusion=0.1)
    assert kcs < 36.0


def test_kcs_literal_variant_runs_and_the_bone_step_is_what_helps():
    # measured seed 0: literal (bone_step=False) 52.0 mm vs default 20.2 mm, mean-depth 51.4 mm:
    # without the bone step no depth leaves the initial pose (module docstring).
    obs, rec = _walk_run(0, bone_step=False)
    assert rec.diagnostics["options"]["bone_step"] is False
    assert np.isfinite(rec.poses_3d).all() and rec.poses_3d.shape == (90, 17, 3)
    h = rec.diagnostics["reprojection_px"]
    assert h[-1] <= h[0]
    literal, md = _walk_errors(0, bone_step=False)
    default, _ = _walk_errors(0)
    assert default < 0.7 * literal
    assert abs(literal - md) < 5.0


# ---------------------------------------------------------------------------------- robot arm
_ARM_LINKS = np.array([0.4, 0.35, 0.3, 0.2, 0.12])        # metres
_ARM_AXES = "xxxzx"                                        # local joint axes after the base yaw
_ARM_MEAN = np.array([0.0, 0.6, 0.4, 0.8, 0.5])            # mean joint angles of the motion, rad
# Home pose: not the motion's mean, and not planar.  (With the planar home pose angles
# [0, 0.6, 0.4, 0, 0] the closed-form camera start is degenerate, see tests/test_camera.py, and
# KCS measured 54.0-75.6 mm, mean 65.9, against a mean pose of 71.1 mm.)
_ARM_HOME = _ARM_MEAN + np.array([0.0, 0.15, -0.15, 0.2, 0.0])


def _arm_fk(yaw, angles):
    """Forward kinematics: base yaw about Y, then one revolute joint per link; links along local +Y."""
    yaw = np.atleast_1d(yaw)
    angles = np.atleast_2d(angles)
    rot = {"x": rotation_x, "y": rotation_y, "z": rotation_z}
    X = np.zeros((len(yaw), 6, 3))
    R = rotation_y(yaw)
    for k, axis in enumerate(_ARM_AXES):
        R = R @ rot[axis](angles[:, k])
        X[:, k + 1] = X[:, k] + _ARM_LINKS[k] * (R @ np.array([0.0, 1.0, 0.0]))
    return X


@lru_cache(maxsize=None)
def _arm(T: int = 90, fps: float = 30.0):
    """A 6-joint serial arm (base, shoulder, elbow, two wrists, tool) moving with sine joint angles."""
    t = np.arange(T) / fps
    yaw = 0.8 * np.sin(2 * np.pi * 0.3 * t)
    angles = _ARM_MEAN + np.stack([0.5 * np.sin(2 * np.pi * 0.4 * t + 0.3), 0.7 * np.sin(2 * np.pi * 0.5 * t + 1.0),
                                   0.6 * np.sin(2 * np.pi * 0.7 * t + 2.0), 0.5 * np.sin(2 * np.pi * 0.9 * t),
                                   0.4 * np.sin(2 * np.pi * 1.1 * t + 0.5)], 1)
    sk = Skeleton("arm6", joints=("base", "shoulder", "elbow", "wrist1", "wrist2", "tool"),
                  parents=(-1, 0, 1, 2, 3, 4), rest_pose=_arm_fk(0.0, _ARM_HOME)[0])
    return _arm_fk(yaw, angles), sk


@lru_cache(maxsize=None)
def _chain_run(which: str, seed: int):
    """(obs, KCS result, KCS PA-MPJPE, mean-pose PA-MPJPE) for the arm or the quadruped."""
    X, sk = _arm() if which == "arm" else _quad()
    obs = simulate_observations(X, sk, seed=seed)
    rec = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence)
    mp = reconstruct_mean_pose(obs.keypoints_2d, sk, obs.confidence)
    return obs, rec, float(pa_mpjpe(rec.poses_3d, X).mean()), float(pa_mpjpe(mp.poses_3d, X).mean())


def test_arm_motion_is_a_rigid_chain():
    X, sk = _arm()
    assert np.allclose(bone_lengths(X, sk), _ARM_LINKS)
    assert np.linalg.svd(sk.rest_pose - sk.rest_pose.mean(0))[1][-1] > 0.05   # home pose not planar


# measured, seeds 0..4: KCS 32.8, 38.7, 30.9, 39.8, 33.3 (mean 35.1; worst 39.8 -> bound 50);
# mean pose 52.3 on every seed (ratio of means 0.67, worst seed 0.76)
@pytest.mark.parametrize("seed", SEEDS)
def test_kcs_robot_arm_below_bound(seed):
    _, rec, kcs, _ = _chain_run("arm", seed)
    h = rec.diagnostics["reprojection_px"]
    assert h[-1] <= h[0]
    assert kcs < 50.0


def test_kcs_robot_arm_beats_its_mean_pose_baseline():
    errs = np.array([_chain_run("arm", s)[2:] for s in SEEDS])
    assert (errs[:, 0] < errs[:, 1]).all()
    assert errs[:, 0].mean() < 0.84 * errs[:, 1].mean()


@pytest.mark.parametrize("seed", SEEDS)
def test_kcs_robot_arm_keeps_bone_lengths_constant(seed):
    # Prop. 1.  measured: max/median of the total bone length over frames 1.009-1.019.  (An earlier
    # kcs.py without camera-scale smoothing in the bone step reached 1.91 on seed 0: one frame
    # got a too-small camera scale from camera.py and was inflated; see tests/test_camera.py.)
    _, rec, _, _ = _chain_run("arm", seed)
    total = bone_lengths(rec.poses_3d, rec.skeleton).sum(-1)
    assert total.max() / np.median(total) < 1.05


# ---------------------------------------------------------------------------------- quadruped
_QUAD_JOINTS = ("pelvis", "spine", "chest", "neck", "head",
                "LHip", "LKnee", "LHindFoot", "RHip", "RKnee", "RHindFoot",
                "LShoulder", "LElbow", "LFrontFoot", "RShoulder", "RElbow", "RFrontFoot")
_QUAD_PARENTS = (-1, 0, 1, 2, 3, 0, 5, 6, 0, 8, 9, 2, 11, 12, 2, 14, 15)
# (hip/shoulder joint, attached to, lateral offset (+X = left), gait phase): a trot, diagonal legs in phase
_QUAD_LEGS = ((5, 0, 0.12, 0.0), (8, 0, -0.12, np.pi), (11, 2, 0.12, np.pi), (14, 2, -0.12, 0.0))


def _quad_pose(swing, knee, nod):
    """Quadruped poses (T, 17, 3), Y up, facing +Z: spine along +Z, legs hanging along -Y.

    swing, knee: (T, 4) leg swing about X at the hip/shoulder and knee/elbow bend, rad.
    """
    T = len(nod)
    X = np.zeros((T, 17, 3))
    X[:, 1] = [0.0, 0.02, 0.3]
    X[:, 2] = [0.0, 0.03, 0.6]
    X[:, 3] = X[:, 2] + rotation_x(nod) @ np.array([0.0, 0.22, 0.15])
    X[:, 4] = X[:, 3] + rotation_x(nod) @ np.array([0.0, 0.05, 0.18])
    for k, (j, att, x, _) in enumerate(_QUAD_LEGS):
        hind = att == 0
        X[:, j] = X[:, att] + [x, -0.05, 0.0]
        X[:, j + 1] = X[:, j] + rotation_x(swing[:, k]) @ np.array([0.0, -0.28, 0.0])
        bend = -knee[:, k] if hind else knee[:, k]        # hind knees bend back, elbows forward
        X[:, j + 2] = X[:, j + 1] + rotation_x(swing[:, k] + bend) @ np.array([0.0, -0.3, 0.0])
    return X


@lru_cache(maxsize=None)
def _quad(T: int = 90, fps: float = 30.0):
    t = np.arange(T) / fps
    w = 2 * np.pi * 1.2 * t
    phase = np.array([leg[3] for leg in _QUAD_LEGS])
    swing = 0.45 * np.sin(w[:, None] + phase)
    knee = 0.35 * (1 + np.sin(w[:, None] + phase + 1.0))
    X = _quad_pose(swing, knee, 0.3 * np.sin(2 * np.pi * 0.5 * t))
    X = X @ np.swapaxes(rotation_y(0.6 * np.sin(2 * np.pi * 0.25 * t)), -1, -2)   # turning
    X[..., 1] += 0.02 * np.sin(2 * w)[:, None]                                     # bounce
    # standing rest pose with slightly bent knees (0.2 rad; the gait's mean bend is 0.35 rad)
    rest = _quad_pose(np.zeros((1, 4)), np.full((1, 4), 0.2), np.zeros(1))[0]
    sk = Skeleton("quadruped", _QUAD_JOINTS, _QUAD_PARENTS, left=(5, 6, 7, 11, 12, 13),
                  right=(8, 9, 10, 14, 15, 16), rest_pose=rest)
    return X, sk


def test_quadruped_motion_is_a_rigid_tree_with_symmetric_legs():
    X, sk = _quad()
    L = bone_lengths(X, sk)
    assert np.allclose(L, L[0])
    assert len(sk.bone_pairs) == 6
    assert np.allclose([L[0, a] - L[0, b] for a, b in sk.bone_pairs], 0.0)


# measured, seeds 0..4: KCS 23.0, 15.7, 24.4, 35.4, 31.1 (mean 25.9; worst 35.4 -> bound 44; before the
# seen-length rule of the bone step 25.9, 16.1, 24.3, 25.2, 23.6, mean 23.0; without the knee rule,
# knee_weight=0, then 31.0, 14.1, 31.8, 37.0, 25.7); mean pose 71.9 on every seed (ratio of means
# 0.36).  With a straight-legged rest pose the legs' depth signs are less determined (and
# the knee rule takes the human bend direction): before the knee rule KCS 22.0-63.6 mm (mean
# 46.2) against a mean pose of 76.6 mm.
@pytest.mark.parametrize("seed", SEEDS)
def test_kcs_quadruped_below_bound(seed):
    _, rec, kcs, _ = _chain_run("quad", seed)
    assert np.isfinite(rec.poses_3d).all()
    h = rec.diagnostics["reprojection_px"]
    assert h[-1] <= h[0]
    assert kcs < 44.0


def test_kcs_quadruped_beats_its_mean_pose_baseline():
    errs = np.array([_chain_run("quad", s)[2:] for s in SEEDS])
    assert (errs[:, 0] < errs[:, 1]).all()
    assert errs[:, 0].mean() < 0.48 * errs[:, 1].mean()


# ---------------------------------------------------------------------------------- bad input
def _good_input():
    X, sk = _walk()
    obs = simulate_observations(X[:20], sk, seed=0)
    return obs.keypoints_2d.copy(), obs.confidence.copy(), sk


def test_nan_with_positive_confidence_is_rejected():
    W, c, sk = _good_input()
    W[3, 5] = np.nan
    with pytest.raises(InputError, match=r"non-finite.*frame 3, joint 5 'LKnee'.*confidence to 0"):
        reconstruct_kcs(W, sk, c)
    c[3, 5] = 0.0      # the same NaN marked missing is fine
    assert np.isfinite(reconstruct_kcs(W, sk, c, iterations=1).poses_3d).all()


def test_wrong_joint_count_is_rejected():
    W, c, sk = _good_input()
    with pytest.raises(InputError, match=r"16 joints per frame.*'h36m17' has 17"):
        reconstruct_kcs(W[:, :16], sk, c[:, :16])
    with pytest.raises(InputError, match=r"expected shape \(frames, joints, 2\)"):
        reconstruct_kcs(W[0], sk)


def test_a_single_frame_is_rejected():
    W, c, sk = _good_input()
    with pytest.raises(InputError, match=r"1 frame\(s\).*at least 2"):
        reconstruct_kcs(W[:1], sk, c[:1])


def test_a_joint_missing_in_every_frame_is_filled_from_the_prior():
    W, c, sk = _good_input()
    j = sk.index("LWrist")
    c[:, j] = 0.0
    W[:, j] = np.nan
    rec = reconstruct_kcs(W, sk, c)
    assert rec.diagnostics["unobserved_joints"] == ["LWrist"]
    assert np.isfinite(rec.poses_3d).all()
    # the forearm keeps a plausible length: within 30 % of the rest pose's
    fore = np.linalg.norm(rec.poses_3d[:, j] - rec.poses_3d[:, sk.index("LElbow")], axis=-1)
    rest = np.linalg.norm(sk.rest_pose[j] - sk.rest_pose[sk.index("LElbow")])
    assert np.all(np.abs(np.median(fore) / rest - 1) < 0.3)


def test_a_skeleton_without_rest_pose_needs_an_initial_pose():
    W, c, sk = _good_input()
    bare = Skeleton("bare17", sk.joints, sk.parents, sk.left, sk.right)
    with pytest.raises(InputError, match=r"'bare17' has no rest pose.*initial_pose"):
        reconstruct_kcs(W, bare, c)
    rec = reconstruct_kcs(W, bare, c, initial_pose=sk.rest_pose, iterations=1)
    assert rec.poses_3d.shape == (20, 17, 3)
    with pytest.raises(InputError, match=r"initial_pose.*\(17, 3\)"):
        reconstruct_kcs(W, bare, c, initial_pose=np.zeros((16, 3)))


@pytest.mark.parametrize("bad", [1.5, -0.1, np.nan])
def test_confidence_outside_0_1_is_rejected(bad):
    W, c, sk = _good_input()
    c[2, 2] = bad
    with pytest.raises(InputError, match=r"confidence.*\[0, 1\]"):
        reconstruct_kcs(W, sk, c)


def test_confidence_of_the_wrong_shape_is_rejected():
    W, c, sk = _good_input()
    with pytest.raises(InputError, match=r"confidence: expected shape \(20, 17\)"):
        reconstruct_kcs(W, sk, c[:, :16])


def test_input_error_is_a_value_error():
    assert issubclass(InputError, ValueError)


def test_keep_best_returns_the_iterate_whose_bones_vary_least():
    from monocap.skeleton import bone_lengths

    def variation(rec):
        L = bone_lengths(rec.poses_3d, rec.skeleton)
        return float((L.std(0) / L.mean(0)).mean())

    X, sk = _walk()
    obs = simulate_observations(X, sk, seed=1, occlusion=0.1)
    best = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence)
    last = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence, keep_best=None)
    assert last.diagnostics["kept_iteration"] == last.diagnostics["iterations"] == 22
    assert best.diagnostics["options"]["keep_best"] == 6 and 6 <= best.diagnostics["kept_iteration"] <= 22
    assert variation(best) <= variation(last) + 1e-12
    # the literal Algorithm 2 (no bone step) always returns its last iterate
    lit = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence, bone_step=False, iterations=8)
    assert lit.diagnostics["kept_iteration"] == 8


def test_pair_signs_is_the_exact_minimum_over_all_sign_sequences():
    """The Viterbi pass (which drops the sign-free terms of the smoothness) against brute force: every
    sign sequence of a bone pair over 6 frames, the full cost of :func:`_pair_signs`' docstring."""
    import itertools
    from monocap.methods.kcs import _COMBOS, _pair_signs
    rng = np.random.default_rng(0)
    T = 6
    for trial in range(5):
        a = rng.random((T, 3)) * 0.2
        z = rng.normal(size=(T, 3)) * 0.1
        extra = rng.random((T, 1, 4)) * 0.01
        sg = np.where(z >= 0, 1.0, -1.0)
        prior = 0.01
        got = _pair_signs(sg, a, z, np.array([[0, 2]]), extra, prior)
        w = prior * np.maximum((a[:, [0, 2]] ** 2).mean(0), 1e-12)
        best, arg = np.inf, None
        for seq in itertools.product(range(4), repeat=T):
            s = _COMBOS[list(seq)]                                    # (T, 2)
            zz = s * a[:, [0, 2]]
            cost = ((zz[2:] - 2 * zz[1:-1] + zz[:-2]) ** 2).sum()
            cost += ((np.sign(z[:, [0, 2]]) * s < 0) * w).sum() + extra[np.arange(T), 0, list(seq)].sum()
            if cost < best - 1e-15:
                best, arg = cost, s
        assert np.array_equal(got[:, [0, 2]], arg), trial
        assert np.array_equal(got[:, 1], sg[:, 1])                   # bones outside the group keep theirs


def test_observed_percentiles_match_nanpercentile():
    from monocap.methods.kcs import _observed_percentiles
    rng = np.random.default_rng(1)
    x = rng.random((300, 6))
    ok = rng.random((300, 6)) > 0.3
    ok[:, 3] = False                        # never observed: NaN
    ok[:, 4] = False
    ok[7, 4] = True                         # once
    got = np.array(_observed_percentiles(x, ok, (90, 95)))
    ref = np.array([np.nanpercentile(np.where(ok[:, c], x[:, c], np.nan), [90, 95]) if ok[:, c].any()
                    else [np.nan, np.nan] for c in range(6)]).T
    assert np.allclose(got, ref, equal_nan=True)
