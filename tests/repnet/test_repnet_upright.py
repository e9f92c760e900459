"""RepNet additions: the upright input (exact in-plane rotation invariance), mirror augmentation,
the bone-symmetry loss, the supervised baseline's upright option, the per-image fit to the 2D."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from monocap.data import demo_walk  # noqa: E402
from monocap.metrics import symmetry_error  # noqa: E402
from monocap.repnet.data import make_training_set, rotate_2d, upright_rotation  # noqa: E402
from monocap.repnet.fit2d import Fit2DConfig, blend_detector_3d, fit_reconstruction, fit_to_2d, symmetric_lengths  # noqa: E402,E501
from monocap.lifters import load_lifter  # noqa: E402
from monocap.repnet.model import PoseCameraNet, RepNetConfig  # noqa: E402
from monocap.repnet.store import save_model  # noqa: E402
from monocap.repnet.train import TrainConfig, _mirror, _symmetry_loss, train_repnet  # noqa: E402
from monocap.errors import InputError  # noqa: E402
from monocap.simulate import simulate_observations  # noqa: E402
from monocap.skeleton import get_skeleton  # noqa: E402

SK = get_skeleton("h36m17")


def _rot(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _walk_2d(seed=0):
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=seed)
    return P, obs.keypoints_2d, obs.confidence


def test_upright_rotation_points_the_torso_up():
    _, W, V = _walk_2d()
    for deg in (0, 37, 90, 180, -120):
        Wr = (W - W[:, :1]) @ _rot(deg).T + 400
        R = upright_rotation(Wr, V, SK)
        U = rotate_2d(Wr, R)
        up = U[:, [SK.index(n) for n in ("Thorax", "LShoulder", "RShoulder")]].mean(1) - \
            U[:, [SK.index(n) for n in ("Hip", "LHip", "RHip")]].mean(1)
        np.testing.assert_allclose(up[:, 0] / np.linalg.norm(up, axis=1), 0.0, atol=1e-9)
        assert (up[:, 1] < 0).all()                     # image y is down: the torso points to -y


def test_upright_rotation_without_torso_joints_is_identity():
    _, W, V = _walk_2d()
    V = V.copy()
    V[:, [SK.index(n) for n in ("Hip", "LHip", "RHip")]] = 0
    np.testing.assert_allclose(upright_rotation(W, V, SK), np.broadcast_to(np.eye(2), (len(W), 2, 2)))


def _fresh_model(tmp_path, upright):
    torch.manual_seed(0)
    cfg = RepNetConfig(num_joints=17, hidden=64, critic_hidden=32, kcs_hidden=32, upright=upright)
    path = tmp_path / f"m{int(upright)}.safetensors"
    save_model(path, PoseCameraNet(cfg).eval(), skeleton=SK, ignored_joints=("Spine",))
    return load_lifter(path)


def test_upright_lifter_is_invariant_to_in_plane_rotation(tmp_path):
    _, W, V = _walk_2d()
    L = _fresh_model(tmp_path, upright=True)
    X0, K0, c0, s0 = L.lift(W, V)
    for deg in (45, 90, 180):
        R = _rot(deg)
        Wr = (W - 320) @ R.T + 320
        X, K, c, s = L.lift(Wr, V)
        np.testing.assert_allclose(X, X0, atol=1e-5)                       # the same pose
        # the camera turns with the image: the reprojection of the rotated input is the rotated reprojection
        rep0 = s0[:, None, None] * (X0 @ np.swapaxes(K0, 1, 2)) + c0[:, None]
        rep = s[:, None, None] * (X @ np.swapaxes(K, 1, 2)) + c[:, None]
        np.testing.assert_allclose(rep, (rep0 - 320) @ R.T + 320, atol=1e-3)


def test_a_model_without_upright_is_not_invariant(tmp_path):
    _, W, V = _walk_2d()
    L = _fresh_model(tmp_path, upright=False)
    X0 = L.lift(W, V)[0]
    X = L.lift((W - 320) @ _rot(90).T + 320, V)[0]
    assert np.abs(X - X0).max() > 1e-3                 # the check above can fail


def test_mirror_twice_is_the_identity_and_swaps_sides():
    flip = torch.as_tensor(SK.flip_indices())
    x = torch.randn(5, 17, 3)
    which = torch.tensor([True, False, True, True, False])
    m = _mirror(x, flip, which)
    assert torch.equal(_mirror(m, flip, which), x)
    assert torch.equal(m[1], x[1])
    lw, rw = SK.index("LWrist"), SK.index("RWrist")
    assert torch.allclose(m[0, lw], x[0, rw] * torch.tensor([-1.0, 1.0, 1.0]))


def test_symmetry_loss_is_zero_for_a_symmetric_pose_only():
    P, _ = demo_walk()
    bones = torch.as_tensor(SK.bones).reshape(-1, 2)
    pairs = torch.as_tensor(SK.bone_pairs).reshape(-1, 2)
    sym = np.array(SK.rest_pose, dtype=np.float64)
    central = [j for j in range(17) if j not in SK.left and j not in SK.right]
    sym[central, 0] = 0.0
    sym[list(SK.right)] = sym[list(SK.left)] * np.array([-1.0, 1.0, 1.0])      # an exactly mirrored body
    X = torch.as_tensor(sym, dtype=torch.float32)[None]
    assert float(_symmetry_loss(X, bones, pairs)) < 1e-6
    Y = X.clone()
    Y[0, SK.index("LWrist")] *= 1.5
    assert float(_symmetry_loss(Y, bones, pairs)) > 1e-3


def test_training_with_upright_mirror_and_symmetry_runs_and_stores_upright(tmp_path):
    torch.set_num_threads(1)
    P, W, V = _walk_2d()
    ts = make_training_set(P, W, V, SK, upright=True, val_pairs=(W, V, P), n_val=40)
    cfg = TrainConfig(epochs=2, batch_size=16, lr=1e-3, lr_decay_epochs=(), val_every=5, checkpoint_every=10 ** 6,
                      half=False, mirror=True, w_sym=1.0)
    mcfg = RepNetConfig(num_joints=17, hidden=32, critic_hidden=16, kcs_hidden=16, upright=True)
    info = train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "u.safetensors", model_cfg=mcfg,
                        cfg=cfg, validation=ts.validation, progress=False, log=lambda m: None)
    assert info["train"]["mirror"] and info["train"]["w_sym"] == 1.0
    assert load_lifter(tmp_path / "u.safetensors").net.cfg.upright


def test_supervised_upright_rotates_the_output_with_the_image(tmp_path):
    from monocap.supervised.lift import SupervisedLifter
    from monocap.supervised.model import SupervisedConfig, SupervisedNet
    torch.manual_seed(0)
    net = SupervisedNet(SupervisedConfig(num_joints=17, hidden=32, blocks=1, upright=True)).eval()
    header = {"skeleton": __import__("json").loads(SK.to_json()), "ignored_joints": ["Spine"]}
    L = SupervisedLifter(net, header, "mem")
    _, W, V = _walk_2d()
    X0 = L.lift(W, V)[0]
    R = _rot(90)
    X = L.lift((W - 300) @ R.T + 300, V)[0]
    np.testing.assert_allclose(X[..., :2], rotate_2d(X0[..., :2], np.broadcast_to(R, (len(W), 2, 2))), atol=1e-4)
    np.testing.assert_allclose(X[..., 2], X0[..., 2], atol=1e-4)


# ----------------------------------------------------------------------------- fit to the 2D
def _noisy_lift():
    P, W, V = _walk_2d(3)
    rng = np.random.default_rng(0)
    X0 = P - P[:, :1] + rng.normal(0, 0.03, P.shape)       # a "lift" with asymmetric limbs
    X0 -= X0[:, :1]
    from monocap.camera import estimate_weak_perspective
    K, t = estimate_weak_perspective(W, P, V)
    s = np.linalg.norm(K[:, 0], axis=1)
    return X0, K / s[:, None, None], (W - t[:, None]) / s[:, None, None], V


def test_fit_to_2d_lowers_reprojection_and_symmetry():
    X0, K0, Wn, V = _noisy_lift()
    X, K = fit_to_2d(X0, K0, Wn, V, SK, Fit2DConfig())
    rep = lambda X, K: np.sqrt((((X @ np.swapaxes(K, 1, 2) - Wn) ** 2).sum(-1) * V).sum() / V.sum())  # noqa: E731
    assert rep(X, K) < 0.7 * rep(X0, K0)
    assert symmetry_error(X, SK).mean() < 0.2 * symmetry_error(X0, SK).mean()
    np.testing.assert_allclose(X[:, SK.root], 0.0, atol=1e-12)
    # bone lengths: the lifter's, left and right made equal
    L, L0 = symmetric_lengths(X, SK), symmetric_lengths(X0, SK)
    assert np.abs(L / L0 - 1).mean() < 0.03


def test_fit_to_2d_with_no_2d_weight_keeps_the_pose_but_symmetrises():
    X0, K0, Wn, V = _noisy_lift()
    X, _ = fit_to_2d(X0, K0, Wn, V, SK, Fit2DConfig(w_2d=0.0))
    assert np.linalg.norm(X - X0, axis=-1).mean() < 0.02          # metres: the joints move little
    assert symmetry_error(X, SK).mean() < 2.0


def test_fit_to_2d_rejects_bad_shapes_and_weights():
    X0, K0, Wn, V = _noisy_lift()
    with pytest.raises(InputError, match="expected poses"):
        fit_to_2d(X0, K0[:3], Wn, V, SK)
    with pytest.raises(InputError, match="w_prior"):
        Fit2DConfig(w_prior=-1.0)


def _lift_and_truth():
    """A noisy "lift" of the demo walk as a Reconstruction in pixels, its 2D, and the truth in each camera frame."""
    from monocap.camera import camera_rotation, estimate_weak_perspective
    from monocap.methods.base import Reconstruction
    P, W, V = _walk_2d(3)
    P = P - P[:, :1]
    K, t = estimate_weak_perspective(W, P, V)
    X0 = P + np.random.default_rng(1).normal(0, 0.04, P.shape)
    X0 -= X0[:, :1]
    truth_cam = P @ np.swapaxes(camera_rotation(K), 1, 2)
    return Reconstruction(X0, K, t, SK, {}), W, V, truth_cam


def test_blend_detector_3d_mixes_in_the_camera_frame():
    rec, W, V, truth = _lift_and_truth()
    assert blend_detector_3d(rec, truth, 0.0) is rec
    one = blend_detector_3d(rec, 2.0 * truth, 1.0)           # the detector's scale does not matter
    from monocap.skeleton import bone_lengths
    k = bone_lengths(rec.poses_3d, SK).sum(-1) / bone_lengths(truth, SK).sum(-1)
    np.testing.assert_allclose(one.poses_camera, k[:, None, None] * truth, atol=1e-9)
    np.testing.assert_allclose(one.translations, rec.translations)
    half = blend_detector_3d(rec, truth, 0.5)
    np.testing.assert_allclose(half.poses_camera, 0.5 * rec.poses_camera + 0.5 * k[:, None, None] * truth, atol=1e-9)
    assert half.diagnostics["detector_3d_weight"] == 0.5 and half.diagnostics["detector_3d_frames"] == len(W)
    # a frame without the detector's 3D keeps the lifter's pose and camera
    D = truth.copy()
    D[2, 5] = np.nan
    part = blend_detector_3d(rec, D, 0.5)
    np.testing.assert_allclose(part.poses_3d[2], rec.poses_3d[2])
    np.testing.assert_allclose(part.cameras[2], rec.cameras[2])
    assert part.diagnostics["detector_3d_frames"] == len(W) - 1
    with pytest.raises(InputError, match=r"in \[0, 1\]"):
        blend_detector_3d(rec, truth, 1.5)
    with pytest.raises(InputError, match="do not match"):
        blend_detector_3d(rec, truth[:3], 0.5)
    with pytest.raises(InputError, match=r"in \[0, 1\]"):
        Fit2DConfig(detector_3d=-0.1)


def test_fit_from_the_blend_uses_the_detectors_3d():
    # a detector whose 3D is right (the truth) pulls the fitted depth towards it; the fit alone cannot
    from monocap.metrics import pa_mpjpe
    rec, W, V, truth = _lift_and_truth()
    alone = fit_reconstruction(rec, W, V)
    blended = fit_reconstruction(blend_detector_3d(rec, truth, 0.75), W, V)
    e_alone = pa_mpjpe(alone.poses_camera, truth).mean()
    e_blend = pa_mpjpe(blended.poses_camera, truth).mean()
    assert e_blend < 0.6 * e_alone, (e_alone, e_blend)
    assert symmetry_error(blended.poses_camera, SK).mean() < 5.0


def test_mirror_average_is_mirror_equivariant_and_keeps_mean_bone_lengths():
    # the shipped RepNet: the lift of a mirror image is not the mirror of the lift (tens of mm apart);
    # the mirror-averaged lift is, up to a rotation, and its bones have the two lifts' mean lengths
    from monocap.lifters import default_model_path, reconstruct_repnet, reconstruct_supervised
    from monocap.metrics import pa_mpjpe
    from monocap.skeleton import bone_lengths
    P, sk = demo_walk()
    obs = simulate_observations(P[:60], sk, seed=0, noise_pct=0.0)
    lf = load_lifter(default_model_path())
    msk = lf.skeleton
    assert msk.joints == sk.joints
    W, m = obs.keypoints_2d, obs.confidence
    f = msk.flip_indices()
    Wm = W[:, f].copy()
    Wm[..., 0] *= -1

    def mirrored_back(X, K):
        Xc = lf.poses_camera_frame(X, K)[:, f]
        Xc[..., 0] *= -1
        return Xc

    X, K, _, _ = lf.lift(W, m)
    Xm, Km, _, _ = lf.lift(Wm, m[:, f])
    raw_gap = pa_mpjpe(lf.poses_camera_frame(X, K), mirrored_back(Xm, Km)).mean()
    A, KA, _, _ = lf.lift_mirror_averaged(W, m)
    Am, KAm, _, _ = lf.lift_mirror_averaged(Wm, m[:, f])
    avg_gap = pa_mpjpe(lf.poses_camera_frame(A, KA), mirrored_back(Am, KAm)).mean()
    assert raw_gap > 0.01 and avg_gap < 0.05 * raw_gap, (raw_gap, avg_gap)
    L = 0.5 * (bone_lengths(X, msk) + bone_lengths(mirrored_back(Xm, Km), msk))
    assert np.allclose(bone_lengths(A, msk), L, atol=1e-9)
    # reprojection stays the network's: the average keeps the first lift's camera
    assert np.allclose(KA, K)
    assert reconstruct_repnet(obs.keypoints_2d, sk, obs.confidence).diagnostics["mirror_average"] is True
    assert reconstruct_supervised(obs.keypoints_2d, sk, obs.confidence).diagnostics["mirror_average"] is False


def test_input_noise_changes_what_the_generator_sees_and_is_validated(tmp_path):
    torch.set_num_threads(1)
    P, W, V = _walk_2d()
    ts = make_training_set(P, W, V, SK, upright=True, val_pairs=(W, V, P), n_val=40)
    mcfg = RepNetConfig(num_joints=17, hidden=32, critic_hidden=16, kcs_hidden=16, upright=True)
    weights = {}
    for noise in (0.0, 0.0, 0.1):
        cfg = TrainConfig(epochs=1, batch_size=16, lr=1e-3, lr_decay_epochs=(), val_every=10 ** 6,
                          checkpoint_every=10 ** 6, half=False, input_noise=noise)
        out = tmp_path / f"n{len(weights)}.safetensors"
        info = train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, out, model_cfg=mcfg, cfg=cfg,
                            progress=False, log=lambda m: None)
        assert info["train"]["input_noise"] == noise
        weights[len(weights)] = next(load_lifter(out).net.parameters()).detach().clone()
    assert torch.equal(weights[0], weights[1])            # seeded: noise 0 is reproducible
    assert not torch.allclose(weights[0], weights[2])     # the noise reached the generator
    with pytest.raises(ValueError):
        TrainConfig(input_noise=-0.1)
