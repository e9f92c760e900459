"""RepNet (thesis Ch. 5): layers, losses, preprocessing, training, model files, the shipped model."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from monocap.data import demo_walk  # noqa: E402
from monocap.geometry import random_rotation  # noqa: E402
from monocap.errors import InputError  # noqa: E402
from monocap.metrics import pa_mpjpe  # noqa: E402
from monocap.repnet.data import ALIGN_JOINTS, align_to_template, make_training_set, normalise_2d  # noqa: E402
from monocap.lifters import default_model_path, load_lifter, reconstruct_repnet  # noqa: E402
from monocap.repnet.model import (Critic, PoseCameraNet, RepNetConfig, camera_loss, kcs_matrix,  # noqa: E402
                                  reproject, reprojection_loss)
from monocap.repnet.store import load_model, save_model  # noqa: E402
from monocap.repnet.train import TrainConfig, train_repnet  # noqa: E402
from monocap.simulate import simulate_observations  # noqa: E402
from monocap.skeleton import get_skeleton, kcs_psi  # noqa: E402

SK = get_skeleton("h36m17")
TINY = RepNetConfig(num_joints=17, hidden=64, critic_hidden=32, kcs_hidden=32)


def test_reprojection_layer_is_K_times_X():
    g = torch.Generator().manual_seed(0)
    X, K = torch.randn(5, 17, 3, generator=g), torch.randn(5, 2, 3, generator=g)
    W = reproject(X, K)
    assert W.shape == (5, 17, 2)
    expect = torch.stack([(K[i] @ X[i].T).T for i in range(5)])
    torch.testing.assert_close(W, expect)


@pytest.mark.parametrize("norm", ["fro", "l1"])
def test_camera_loss_zero_for_scaled_rotations_positive_otherwise(norm):
    rng = np.random.default_rng(1)
    R = random_rotation(rng, (50,))
    s = rng.uniform(0.1, 10.0, 50)
    K = torch.as_tensor(s[:, None, None] * R[:, :2, :], dtype=torch.float64)
    assert float(camera_loss(K, norm).abs().max()) < 1e-9
    bad = K.clone()
    bad[:, 0] *= 1.5                                  # unequal row norms
    assert (camera_loss(bad, norm) > 0.1).all()
    skew = K.clone()
    skew[:, 1] += 0.5 * skew[:, 0]                    # non-orthogonal rows
    assert (camera_loss(skew, norm) > 0.1).all()


def test_kcs_layer_matches_the_core_psi():
    P, sk = demo_walk()
    psi = kcs_matrix(torch.as_tensor(P[:10].copy()), torch.as_tensor(np.array(sk.C)))
    np.testing.assert_allclose(psi.numpy(), kcs_psi(P[:10], sk), rtol=1e-10, atol=1e-12)


def test_reprojection_loss_ignores_zero_weight_joints():
    g = torch.Generator().manual_seed(2)
    X, K = torch.randn(3, 17, 3, generator=g), torch.randn(3, 2, 3, generator=g)
    W = reproject(X, K)
    w = torch.ones(3, 17)
    for norm in ("fro", "l1"):
        assert float(reprojection_loss(W, X, K, w, norm).abs().max()) < 1e-5
        W2 = W.clone()
        W2[:, 4] += 10.0
        w2 = w.clone()
        w2[:, 4] = 0.0
        assert float(reprojection_loss(W2, X, K, w2, norm).abs().max()) < 1e-5
        assert (reprojection_loss(W2, X, K, w, norm) > 0.1).all()


def test_align_to_template_removes_rotation_and_scale():
    P, sk = demo_walk()
    rng = np.random.default_rng(3)
    R = random_rotation(rng, (len(P),))
    moved = 2.5 * np.einsum("tij,tkj->tki", R, P) + 1.0
    a1, a2 = align_to_template(P, sk), align_to_template(moved, sk)
    np.testing.assert_allclose(a1, a2, atol=1e-9)
    assert np.allclose(a1[:, sk.root], 0.0)
    idx = [sk.index(n) for n in ALIGN_JOINTS]
    T = sk.rest_pose - sk.rest_pose[sk.root]
    assert np.abs(a1[:, idx] - T[idx]).mean() < 0.05      # shoulders and hips land on the template


def test_normalise_2d_centres_scales_and_zeroes_missing():
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0, occlusion=0.2)
    Wn, c, s = normalise_2d(obs.keypoints_2d, obs.confidence, sk.root)
    vis = obs.confidence > 0
    assert np.all(Wn[~vis] == 0)
    v = np.where(vis[..., None], Wn, np.nan).reshape(len(P), -1)
    np.testing.assert_allclose(np.nanstd(v, axis=1), 1.0, rtol=1e-9)
    rec = Wn * s[:, None, None] + c[:, None]
    np.testing.assert_allclose(rec[vis], obs.keypoints_2d[vis], atol=1e-9)
    with pytest.raises(InputError, match="visible"):
        normalise_2d(obs.keypoints_2d[:2], np.zeros((2, 17)), sk.root)


def _cmu_training_set(n_cams=10):
    P, sk = demo_walk()
    W, V = [], []
    for seed in range(n_cams):
        obs = simulate_observations(P, sk, seed=seed)
        W.append(obs.keypoints_2d)
        V.append(obs.confidence)
    W, V = np.concatenate(W), np.concatenate(V)
    return make_training_set(P, W, V, sk, val_pairs=(W, V, np.tile(P, (n_cams, 1, 1))), n_val=200)


def test_short_seeded_training_lowers_reprojection_and_critic_losses(tmp_path):
    torch.set_num_threads(1)
    ts = _cmu_training_set()
    cfg = TrainConfig(epochs=10, batch_size=32, lr=2e-3, lr_decay_epochs=(), val_every=28, checkpoint_every=10**6,
                      seed=0, half=False)
    info = train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "m.safetensors", model_cfg=TINY,
                        cfg=cfg, validation=ts.validation, progress=False, log=lambda m: None)
    h = info["history"]
    assert len(h) >= 5
    # seed 0 measured: rep 0.71 -> 0.20, critic loss 4.1 -> 0.02, validation PA-MPJPE 353 -> 106 mm
    assert h[-1]["rep"] < 0.6 * h[0]["rep"]
    assert h[-1]["d"] < h[0]["d"]
    assert h[-1]["val_pa_mpjpe_mm"] < h[0]["val_pa_mpjpe_mm"]
    net, header = load_model(tmp_path / "m.safetensors")
    assert header["info"]["steps"] == info["steps"] and header["config"] == TINY.to_dict()


def test_resume_continues_exactly(tmp_path):
    torch.set_num_threads(1)
    ts = _cmu_training_set(4)
    kw = dict(batch_size=32, lr=5e-4, lr_decay_epochs=(1,), val_every=10**6, checkpoint_every=10**6, seed=3,
              half=False)
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "full.safetensors", model_cfg=TINY,
                 cfg=TrainConfig(epochs=2, **kw), progress=False, log=lambda m: None)
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "half.safetensors", model_cfg=TINY,
                 cfg=TrainConfig(epochs=1, **kw), progress=False, log=lambda m: None)
    (tmp_path / "half.safetensors.ckpt").rename(tmp_path / "resumed.safetensors.ckpt")
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "resumed.safetensors", model_cfg=TINY,
                 cfg=TrainConfig(epochs=2, **kw), resume=True, progress=False, log=lambda m: None)
    a, _ = load_model(tmp_path / "full.safetensors")
    b, _ = load_model(tmp_path / "resumed.safetensors")
    for (k, v), (k2, v2) in zip(a.state_dict().items(), b.state_dict().items()):
        assert k == k2 and torch.equal(v, v2), k


def test_weight_average_is_the_written_model_and_resumes_exactly(tmp_path):
    """With ema_half_life the model file holds the exponential moving average of the generator's
    weights (a checkpoint keeps both), validation scores it (and logs the raw generator's numbers),
    and a resumed run ends bit-identical to an uninterrupted one."""
    from monocap.repnet.store import load_checkpoint
    from monocap.repnet.model import Critic
    torch.set_num_threads(1)
    ts = _cmu_training_set(4)
    kw = dict(batch_size=32, lr=5e-4, lr_decay_epochs=(1,), val_every=10, checkpoint_every=10**6, seed=3,
              half=False, ema_half_life=5.0)
    run = dict(model_cfg=TINY, validation=ts.validation, progress=False, log=lambda m: None)
    info = train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "full.safetensors",
                        cfg=TrainConfig(epochs=2, **kw), **run)
    assert {"val_pa_mpjpe_mm", "raw_val_pa_mpjpe_mm", "raw_val_symmetry_mm"} <= set(info["history"][-1])
    assert info["train"]["ema_half_life"] == 5.0
    # the file's weights are the average, not the last generator; the checkpoint holds both
    gen, critic = PoseCameraNet(TINY), Critic(TINY, SK.C)
    from torch.optim.swa_utils import AveragedModel
    ema = AveragedModel(PoseCameraNet(TINY))
    opt_g, opt_d = torch.optim.Adam(gen.parameters()), torch.optim.Adam(critic.parameters())
    h = load_checkpoint(tmp_path / "full.safetensors.ckpt", gen, critic, opt_g, opt_d, torch.Generator(), ema=ema)
    assert h["ema"] is True and int(ema.n_averaged) == h["position"]["step"] + 1
    written, _ = load_model(tmp_path / "full.safetensors")
    for k, v in written.state_dict().items():
        assert torch.equal(v, ema.module.state_dict()[k]), k
    assert not all(torch.equal(v, gen.state_dict()[k]) for k, v in written.state_dict().items())
    # resume: bit-identical to the uninterrupted run
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "half.safetensors",
                 cfg=TrainConfig(epochs=1, **kw), **run)
    (tmp_path / "half.safetensors.ckpt").rename(tmp_path / "resumed.safetensors.ckpt")
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "resumed.safetensors",
                 cfg=TrainConfig(epochs=2, **kw), resume=True, **run)
    b, _ = load_model(tmp_path / "resumed.safetensors")
    for k, v in written.state_dict().items():
        assert torch.equal(v, b.state_dict()[k]), k


def test_weight_average_of_a_resumed_run_starts_at_the_resumed_weights(tmp_path):
    """Resuming a checkpoint written without an average: the average starts at the checkpoint's
    generator (with a half-life far longer than the run it stays there), not at the fresh
    network's random initial weights."""
    torch.set_num_threads(1)
    ts = _cmu_training_set(4)
    kw = dict(batch_size=32, lr=5e-4, lr_decay_epochs=(), val_every=10**6, checkpoint_every=10**6, seed=3, half=False)
    run = dict(model_cfg=TINY, progress=False, log=lambda m: None)
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "a.safetensors", cfg=TrainConfig(epochs=1, **kw), **run)
    start, _ = load_model(tmp_path / "a.safetensors.ckpt")
    (tmp_path / "a.safetensors.ckpt").rename(tmp_path / "b.safetensors.ckpt")
    train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, SK, tmp_path / "b.safetensors",
                 cfg=TrainConfig(epochs=2, ema_half_life=1e9, **kw), resume=True, **run)
    written, _ = load_model(tmp_path / "b.safetensors")
    last, _ = load_model(tmp_path / "b.safetensors.ckpt")
    for k, v in written.state_dict().items():
        torch.testing.assert_close(v, start.state_dict()[k], atol=1e-6, rtol=0)
    assert not all(torch.allclose(v, last.state_dict()[k], atol=1e-6) for k, v in written.state_dict().items())


def test_weight_average_update_is_the_exponential_moving_average():
    """One update of the trainer's average: a <- d a + (1 - d) w with d = 0.5 ** (1 / half_life)."""
    from monocap.repnet.train import _averaged
    torch.manual_seed(0)
    net = PoseCameraNet(TINY)
    ema = _averaged(net, 4.0)
    before = {k: v.clone() for k, v in ema.module.state_dict().items()}
    with torch.no_grad():
        for p in net.parameters():
            p.add_(1.0)
    ema.update_parameters(net)
    d = 0.5 ** 0.25
    for k, v in ema.module.state_dict().items():
        torch.testing.assert_close(v, d * before[k] + (1 - d) * net.state_dict()[k])
    assert _averaged(net, 0.0) is None


def test_weights_round_trip_bit_exactly(tmp_path):
    torch.manual_seed(0)
    net = PoseCameraNet(TINY)
    save_model(tmp_path / "f32.safetensors", net, skeleton=SK)
    save_model(tmp_path / "f16.safetensors", net, skeleton=SK, half=True)
    back32, h32 = load_model(tmp_path / "f32.safetensors")
    back16, h16 = load_model(tmp_path / "f16.safetensors")
    assert h32["dtype"] == "float32" and h16["dtype"] == "float16"
    for k, v in net.state_dict().items():
        assert torch.equal(back32.state_dict()[k], v)
        assert torch.equal(back16.state_dict()[k], v.half().float())


def test_model_loading_rejects_other_files(tmp_path):
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x80\x04not a model at all" * 10)
    with pytest.raises(InputError, match="not a monocap RepNet model"):
        load_model(junk)
    from safetensors.torch import save_file
    other = tmp_path / "other.safetensors"
    save_file({"w": torch.zeros(3)}, str(other))
    with pytest.raises(InputError, match="no monocap header"):
        load_model(other)
    with pytest.raises(InputError, match="not found"):
        load_model(tmp_path / "missing.safetensors")


def test_critic_without_kcs_has_no_kcs_path():
    c1, c2 = Critic(TINY, SK.C), Critic(RepNetConfig(num_joints=17, hidden=64, critic_hidden=32, kcs=False), SK.C)
    assert sum(p.numel() for p in c1.parameters()) > sum(p.numel() for p in c2.parameters())
    X = torch.randn(4, 17, 3)
    assert c1(X).shape == (4,) and c2(X).shape == (4,)


def test_generator_output_is_root_centred():
    with torch.no_grad():
        X, K = PoseCameraNet(TINY)(torch.randn(6, 17, 2))
    assert X.shape == (6, 17, 3) and K.shape == (6, 2, 3)
    assert float(X[:, 0].abs().max()) == 0.0


# ------------------------------------------------------------------ the shipped model
shipped = pytest.mark.skipif(not default_model_path().is_file(), reason="shipped RepNet model not built")


@shipped
def test_shipped_model_lifts_the_demo_walk():
    P, sk = demo_walk()
    errs = []
    for seed in range(3):
        obs = simulate_observations(P, sk, seed=seed)
        rec = reconstruct_repnet(obs.keypoints_2d, sk, obs.confidence)
        assert rec.poses_3d.shape == (90, 17, 3) and rec.cameras.shape == (90, 2, 3)
        errs.append(pa_mpjpe(rec.poses_3d, P).mean())
    # measured with the shipped model (MODEL_CARD.md, batch 32, weight-averaged): 29.3, 20.3, 35.4 mm for seeds 0-2
    # (mean 28.3; the mean-pose-depth baseline 51.4, 21.2, 49.8); the batch-64 model before it 26.8, 18.2, 31.8; the
    # batch-256 one 31.2, 29.3, 34.3; the one
    # before that 37.1, 24.3, 33.8; the one before CMU poses joined its critic: 80.6 at seed 0
    assert np.mean(errs) < 40.0


@shipped
def test_shipped_model_header_names_its_data_and_licence():
    h = load_lifter().header
    assert h["info"]["data"]["dataset"] == "Human3.6M"
    assert "research" in h["info"]["data"]["licence"]
    assert h["ignored_joints"] == ["Spine"]


@shipped
def test_repnet_bad_input_errors():
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0)
    with pytest.raises(InputError, match="joints per frame"):
        reconstruct_repnet(obs.keypoints_2d[:, :16], sk)
    W = obs.keypoints_2d.copy()
    W[3, 5] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        reconstruct_repnet(W, sk)
    with pytest.raises(InputError, match="missing in every frame|fewer than 2"):
        reconstruct_repnet(W, sk, np.zeros((90, 17)))
    with pytest.raises(InputError, match="not found"):
        reconstruct_repnet(obs.keypoints_2d, sk, model="/nonexistent/model.safetensors")


@shipped
def test_repnet_takes_mpii16_keypoints():
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0)
    from monocap.skeleton import convert
    W16, c16 = convert(obs.keypoints_2d, "h36m17", "mpii16", obs.confidence)
    rec = reconstruct_repnet(W16, get_skeleton("mpii16"), c16)
    assert rec.skeleton.name == "h36m17" and rec.poses_3d.shape == (90, 17, 3)


def test_cli_train_then_reconstruct(tmp_path, capsys):
    from monocap.cli import main
    from monocap.io.npz import load_monocap_npz, save_monocap_npz
    P, sk = demo_walk()
    f3, f2, inp = tmp_path / "p3.npz", tmp_path / "p2.npz", tmp_path / "in.npz"
    save_monocap_npz(f3, poses_3d=P, skeleton=sk)
    W = np.concatenate([simulate_observations(P, sk, seed=s).keypoints_2d for s in range(4)])
    save_monocap_npz(f2, keypoints_2d=W, skeleton=sk)
    obs = simulate_observations(P, sk, seed=7)
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk)
    model = tmp_path / "m.safetensors"
    args = ["train", "repnet", "--data-3d", str(f3), "--data-2d", str(f2), "-o", str(model), "--epochs", "0.5",
            "--threads", "1", "--no-progress", "--val-every", "5"]
    assert main(args) == 0
    assert model.is_file() and (tmp_path / "m.safetensors.ckpt").is_file()
    capsys.readouterr()
    assert main(args) == 2                                   # never overwrites a model
    assert "exists" in capsys.readouterr().err
    out = tmp_path / "out.npz"
    assert main(["reconstruct", str(inp), "--method", "repnet", "--model", str(model), "-o", str(out)]) == 0
    res = load_monocap_npz(out)
    assert res["poses_3d"].shape == (90, 17, 3) and res["cameras"].shape == (90, 2, 3)
    capsys.readouterr()
    assert main(["reconstruct", str(inp), "--method", "repnet", "--model", str(f3), "-o", str(tmp_path / "x.npz")]) == 2
    assert "not a monocap RepNet model" in capsys.readouterr().err


def test_cli_extra_3d_goes_to_the_critic_only(tmp_path, capsys):
    """``--extra-3d`` BVH poses join the critic's real poses (counted in the model header), not the 2D."""
    from monocap.cli import main
    from monocap.io.npz import save_monocap_npz
    from monocap.repnet.store import load_model
    P, sk = demo_walk()
    f3, f2 = tmp_path / "p3.npz", tmp_path / "p2.npz"
    save_monocap_npz(f3, poses_3d=P, skeleton=sk)
    W = np.concatenate([simulate_observations(P, sk, seed=s).keypoints_2d for s in range(4)])
    save_monocap_npz(f2, keypoints_2d=W, skeleton=sk)
    bvh = Path(__file__).parents[1] / "data" / "cmu_35_01_head.bvh"
    model = tmp_path / "m.safetensors"
    args = ["train", "repnet", "--data-3d", str(f3), "--data-2d", str(f2), "-o", str(model), "--epochs", "0.2",
            "--threads", "1", "--no-progress", "--extra-3d", str(bvh), "--bvh-fps", "30"]
    assert main(args) == 0
    info = load_model(model)[1]["info"]
    from monocap.io.bvh import read_bvh
    n_bvh = len(read_bvh(bvh).resample(30.0).poses_3d)
    assert info["num_3d"] == len(P) + n_bvh and info["num_2d"] == len(W)
    assert info["data"]["extra_3d"] == [bvh.name] and info["data"]["extra_3d_poses"] == n_bvh
    capsys.readouterr()
    bad = ["train", "repnet", "--data-3d", str(f3), "--data-2d", str(f2), "-o", str(tmp_path / "n.safetensors"),
           "--epochs", "0.2", "--no-progress", "--extra-3d", str(f2)]
    assert main(bad) == 2                                    # an npz without poses_3d
    assert "no 'poses_3d'" in capsys.readouterr().err


def _cli_val_3d_run(tmp_path, epochs):
    """Files and arguments of a tiny ``monocap train repnet`` run with ``--val-3d`` / ``--select held-out``:
    ``(3D file, 2D file, model path, argv)``."""
    from monocap.io.npz import save_monocap_npz
    P, sk = demo_walk()
    f3, f2, fv = tmp_path / "p3.npz", tmp_path / "p2.npz", tmp_path / "val.npz"
    save_monocap_npz(f3, poses_3d=P[:60], skeleton=sk)
    save_monocap_npz(fv, poses_3d=P[60:], skeleton=sk)
    W = np.concatenate([simulate_observations(P[:60], sk, seed=s).keypoints_2d for s in range(6)])
    save_monocap_npz(f2, keypoints_2d=W, skeleton=sk)
    model = tmp_path / "m.safetensors"
    args = ["train", "repnet", "--data-3d", str(f3), "--data-2d", str(f2), "-o", str(model), "--epochs", str(epochs),
            "--threads", "1", "--no-progress", "--val-every", "2", "--lr", "2e-3", "--val-3d", str(fv),
            "--select", "held-out", "--float32"]
    return f3, f2, model, args


def test_cli_val_3d_selects_the_best_generator(tmp_path, capsys):
    """``--val-3d`` poses give a second validation number; ``--select`` writes the generator of the
    validation step with the lowest mean, also kept beside the checkpoint, and a resumed run keeps it."""
    from monocap.cli import main
    from monocap.repnet.store import load_model
    f3, f2, model, args = _cli_val_3d_run(tmp_path, epochs=4)
    assert main(args) == 0
    out = capsys.readouterr().out
    h = load_model(model)[1]["info"]
    scores = [r["val_held_out_pa_mpjpe_mm"] for r in h["history"]]
    assert len(scores) == h["steps"] // 2 == 22 and all(r["select"] == r["val_held_out_pa_mpjpe_mm"] for r in h["history"])
    best = int(np.argmin(scores))
    assert h["selected"]["step"] == h["history"][best]["step"] and h["selected"]["score"] == min(scores)
    assert f"selected the generator of step {h['selected']['step']}" in out
    assert h["data"]["val_3d"] == ["val.npz"]
    a, b = load_model(model)[0], load_model(tmp_path / "m.safetensors.ckpt.best")[0]
    for (k, v), (_, v2) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(v, v2), k
    # the checkpoint holds the last generator, not the selected one (unless the last is the best)
    last, _ = load_model(tmp_path / "m.safetensors.ckpt")
    same = all(torch.equal(v, v2) for v, v2 in zip(a.state_dict().values(), last.state_dict().values()))
    assert same == (best == len(scores) - 1)
    # resuming to more epochs keeps the best so far and selects among all steps
    i = args.index("--epochs") + 1
    assert main(args[:i] + ["6"] + args[i + 1:] + ["--resume"]) == 0
    h2 = load_model(model)[1]["info"]
    scores2 = [r["val_held_out_pa_mpjpe_mm"] for r in h2["history"]]
    assert len(scores2) == 33 and scores2[:22] == scores and h2["selected"]["score"] == min(scores2)
    capsys.readouterr()
    # bad combinations are refused with a message naming the fix
    bad = ["train", "repnet", "--data-3d", str(f3), "--data-2d", str(f2), "-o", str(tmp_path / "n.safetensors"),
           "--epochs", "0.2", "--no-progress"]
    assert main(bad + ["--select", "held-out"]) == 2
    assert "needs --val-3d" in capsys.readouterr().err
    assert main(bad + ["--val-3d", str(f3)]) == 2
    assert "also a training file" in capsys.readouterr().err
    assert main(bad + ["--select", "val"]) == 2          # files give no paired validation frames
    assert "not among" in capsys.readouterr().err


def test_simulated_pairs_cycle_projections_and_mark_missing_joints():
    from monocap.repnet.data import simulated_pairs
    P, sk = demo_walk()
    W, V, G = simulated_pairs([P[:40], P[40:]], sk, missing_joints=("Spine",), seeds=(3, 4),
                              projections=("weak", "perspective"))
    n = 2 * len(P)                                   # 2 sequences x 2 seeds, 40 + (len(P) - 40) frames
    assert W.shape == (n, 17, 2) and V.shape == (n, 17) and G.shape == (n, 17, 3)
    assert (V[:, sk.index("Spine")] == 0).all() and V.sum() == n * 16
    weak = simulate_observations(P[:40], sk, seed=3)
    persp = simulate_observations(P[:40], sk, seed=4, projection="perspective")
    np.testing.assert_array_equal(W[:40], weak.keypoints_2d_clean)
    np.testing.assert_array_equal(W[40:80], persp.keypoints_2d_clean)
    np.testing.assert_array_equal(G[40:80], persp.poses_cam)
    Wn, Vn, Gn = simulated_pairs([P[:40], P[40:]], sk, missing_joints=("Spine",), seeds=(3, 4),
                                 projections=("weak", "perspective"), noise_px=5.0)
    d = (Wn - W)[Vn > 0]
    assert abs(d.std() - 5.0) < 0.3 and abs(d.mean()) < 0.3
    np.testing.assert_array_equal(Gn, G)


def test_h36m_training_set_takes_extra_2d_for_the_generator_only(monkeypatch):
    """``extra_2d`` joins the generator's 2D; the validation pairs stay Human3.6M's own."""
    import monocap.repnet.data as rd
    P, sk = demo_walk()
    obs = [simulate_observations(P, sk, seed=s) for s in range(4)]
    fake = rd.H36MSplit(("S1",), [("S1", "Walking", c) for c in range(4)], [o.poses_cam for o in obs],
                        [o.keypoints_2d for o in obs], [o.keypoints_2d for o in obs],
                        [np.ones((len(P), 17), np.float32) for _ in obs])
    monkeypatch.setattr(rd, "h36m_split", lambda data_dir, subjects, actions=None: fake)
    extra = simulate_observations(P[:30], sk, seed=9)
    base = rd.h36m_training_set("unused", ("S1",), n_val=50)
    ts = rd.h36m_training_set("unused", ("S1",), n_val=50, extra_3d=[P[:30]],
                              extra_2d=(extra.keypoints_2d, extra.confidence))
    assert len(ts.keypoints_2d) == len(base.keypoints_2d) + 30 and len(ts.poses_3d) == len(base.poses_3d) + 30
    for a, b in zip(ts.validation, base.validation):
        np.testing.assert_array_equal(a, b)
    assert "30 more 2D poses" in ts.description
    with pytest.raises(InputError, match="extra_2d"):
        rd.h36m_training_set("unused", ("S1",), extra_2d=(extra.keypoints_2d[:, :16], extra.confidence))


def test_cli_extra_3d_views_needs_extra_3d_and_h36m(tmp_path, capsys):
    from monocap.cli import main
    from monocap.io.npz import save_monocap_npz
    P, sk = demo_walk()
    f3, f2 = tmp_path / "p3.npz", tmp_path / "p2.npz"
    save_monocap_npz(f3, poses_3d=P, skeleton=sk)
    save_monocap_npz(f2, keypoints_2d=simulate_observations(P, sk, seed=0).keypoints_2d, skeleton=sk)
    base = ["train", "repnet", "--data-3d", str(f3), "--data-2d", str(f2), "-o", str(tmp_path / "m.safetensors"),
            "--no-progress", "--extra-3d-views", "2"]
    assert main(base) == 2
    assert "needs --extra-3d" in capsys.readouterr().err
    assert main(base + ["--extra-3d", str(f3)]) == 2
    assert "works with --h36m" in capsys.readouterr().err


def test_cli_ema_half_life_selects_among_averaged_generators(tmp_path, capsys):
    """``--ema-half-life``: the log shows the averaged and the raw generator's validation numbers, the
    selection and the model file use the average, and a checkpoint written without an average
    resumes with one started at its step."""
    from monocap.cli import main
    f3, f2, model, args = _cli_val_3d_run(tmp_path, epochs=2)
    assert main(args) == 0                                   # no average
    i = args.index("--epochs") + 1
    assert main(args[:i] + ["4"] + args[i + 1:] + ["--resume", "--ema-half-life", "4"]) == 0
    out = capsys.readouterr().out
    assert "the checkpoint has no weight average: it starts at step 22" in out
    h = load_model(model)[1]["info"]
    assert h["train"]["ema_half_life"] == 4.0
    later = [r for r in h["history"] if r["step"] > 22]
    assert later and all("raw_val_held_out_pa_mpjpe_mm" in r for r in later)
    assert f"selected the {'averaged ' if h['selected']['step'] > 22 else ''}generator of step" in out
    a, b = load_model(model)[0], load_model(tmp_path / "m.safetensors.ckpt.best")[0]
    for (k, v), (_, v2) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(v, v2), k
