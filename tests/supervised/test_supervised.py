"""Supervised 2D->3D baseline (Martinez et al. 2017) next to RepNet: training, model files, lifter."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from monocap.data import demo_walk
from monocap.io.paths import shared_data_dir
from monocap.errors import InputError
from monocap.metrics import mpjpe, pa_mpjpe
from monocap.repnet.data import normalise_2d
from monocap.lifters import default_model_path, load_lifter
from monocap.supervised.data import h36m_paired_set
from monocap.supervised.lift import SupervisedLifter
from monocap.supervised.model import SupervisedConfig, SupervisedNet
from monocap.supervised.store import load_supervised, save_supervised
from monocap.supervised.train import SupervisedTrainConfig, train_supervised
from monocap.simulate import simulate_observations

TINY = SupervisedConfig(num_joints=17, hidden=64, blocks=1, dropout=0.1)
SHIPPED = default_model_path("supervised")
H36M = (shared_data_dir() or __import__("pathlib").Path("/nonexistent")) / "h36m"


def _pairs(seeds, noise=0.0):
    """Demo walk 35_01 through simulated weak-perspective cameras: (normalised 2D, vis, camera-frame 3D)."""
    P, sk = demo_walk()
    W, G = [], []
    for s in seeds:
        obs = simulate_observations(P, sk, seed=s, noise_pct=noise)
        W.append(obs.keypoints_2d)
        G.append(obs.poses_cam)
    W, G = np.concatenate(W), np.concatenate(G)
    V = np.ones(W.shape[:2])
    Wn, _, _ = normalise_2d(W, V, sk.root)
    return Wn.astype(np.float32), V.astype(np.float32), G, sk


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    Wt, Vt, Gt, sk = _pairs(range(8))
    val = _pairs(range(100, 104))[:3]
    out = tmp_path_factory.mktemp("sup") / "tiny.safetensors"
    cfg = SupervisedTrainConfig(epochs=15, batch_size=64, lr=1e-3, seed=0, val_every=10**6, threads=1, half=False)
    info = train_supervised(Wt, Vt, Gt, sk, out, model_cfg=TINY, cfg=cfg, validation=val, log=lambda m: None)
    return out, info, val, sk


def test_tiny_training_lowers_the_validation_error(tiny_model):
    out, info, (Wv, _, Gv), _ = tiny_model
    torch.manual_seed(0)
    untrained = SupervisedNet(TINY).eval()
    untrained.out_std.zero_()                      # predicts the zero pose: a floor any training must beat
    trained, _ = load_supervised(out)
    with torch.inference_mode():
        X0 = untrained(torch.as_tensor(Wv)).double().numpy()
        X1 = trained(torch.as_tensor(Wv)).double().numpy()
    G = Gv - Gv[:, :1]
    e0, e1 = mpjpe(X0, G, root=None).mean(), mpjpe(X1, G, root=None).mean()
    assert e1 < 0.5 * e0, (e0, e1)
    assert pa_mpjpe(X1, G).mean() < 100.0                  # mm, unseen camera paths of the same walk
    hist = info["history"]
    assert hist[-1]["val_mpjpe_mm"] == pytest.approx(e1, abs=0.01)
    assert info["steps"] == 15 * (8 * len(demo_walk()[0]) // 64)


def test_lifter_interface_matches_repnet(tiny_model):
    out, _, _, sk = tiny_model
    lf = load_lifter(out)
    assert isinstance(lf, SupervisedLifter) and lf.skeleton.joints == sk.joints
    P, _ = demo_walk()
    obs = simulate_observations(P, sk, seed=7)
    X, K, centre, scale = lf.lift(obs.keypoints_2d)
    assert X.shape == (len(P), 17, 3) and K.shape == (len(P), 2, 3) and centre.shape == (len(P), 2)
    assert np.allclose(X[:, sk.root], 0.0)
    np.testing.assert_array_equal(lf.poses_camera_frame(X, K), X)
    # the camera reprojects the output's x, y onto the input (weak perspective, least squares)
    rep = X @ np.swapaxes(K * scale[:, None, None], -1, -2) + centre[:, None]
    assert np.median(np.linalg.norm(rep - obs.keypoints_2d, axis=-1)) < 20.0        # px, on a 200 px person


@pytest.mark.parametrize("half", [False, True])
def test_save_load_round_trip_is_exact(tmp_path, half):
    torch.manual_seed(1)
    net = SupervisedNet(TINY)
    net.out_mean.normal_()
    net.out_std.uniform_(0.1, 1.0)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.normal_()
                m.running_var.uniform_(0.5, 2.0)
    net.eval()
    path = tmp_path / "m.safetensors"
    save_supervised(path, net, skeleton=demo_walk()[1], ignored_joints=("Spine",), info={"x": 1}, half=half)
    back, h = load_supervised(path)
    assert h["dtype"] == ("float16" if half else "float32") and h["ignored_joints"] == ["Spine"]
    params = {k for k, _ in net.named_parameters()}
    for k, v in net.state_dict().items():
        if k.endswith("num_batches_tracked"):
            continue
        want = v.half().float() if half and k in params else v
        assert torch.equal(back.state_dict()[k], want), k
    x = torch.randn(5, 17, 2)
    if not half:
        with torch.inference_mode():
            assert torch.equal(back(x), net(x))


def test_resume_continues_exactly(tmp_path):
    Wt, Vt, Gt, sk = _pairs(range(3))
    base = {"batch_size": 32, "seed": 3, "val_every": 10**6, "threads": 1, "half": False}
    full, part = tmp_path / "full.safetensors", tmp_path / "part.safetensors"
    train_supervised(Wt, Vt, Gt, sk, full, model_cfg=TINY, cfg=SupervisedTrainConfig(epochs=2, **base), log=lambda m: None)
    train_supervised(Wt, Vt, Gt, sk, part, model_cfg=TINY, cfg=SupervisedTrainConfig(epochs=1, **base), log=lambda m: None)
    train_supervised(Wt, Vt, Gt, sk, part, model_cfg=TINY, cfg=SupervisedTrainConfig(epochs=2, **base), resume=True,
                     log=lambda m: None)
    a, b = load_supervised(full)[0].state_dict(), load_supervised(part)[0].state_dict()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_bad_input_errors(tmp_path):
    Wt, Vt, Gt, sk = _pairs(range(1))
    cfg = SupervisedTrainConfig(epochs=1, batch_size=16, threads=1)
    out = tmp_path / "x.safetensors"
    with pytest.raises(InputError, match="keypoints_2d"):
        train_supervised(Wt[:, :16], Vt, Gt, sk, out, model_cfg=TINY, cfg=cfg)
    with pytest.raises(InputError, match="poses_3d"):
        train_supervised(Wt, Vt, Gt[:-1], sk, out, model_cfg=TINY, cfg=cfg)
    bad = Gt.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(InputError, match="poses_3d"):
        train_supervised(Wt, Vt, bad, sk, out, model_cfg=TINY, cfg=cfg)
    with pytest.raises(InputError, match="visible"):
        train_supervised(Wt, Vt[:, :3], Gt, sk, out, model_cfg=TINY, cfg=cfg)
    with pytest.raises(InputError, match="batch_size"):
        train_supervised(Wt[:8], Vt[:8], Gt[:8], sk, out, model_cfg=TINY, cfg=cfg)
    with pytest.raises(ValueError, match="expected"):
        SupervisedNet(TINY)(torch.zeros(2, 16, 2))
    with pytest.raises(ValueError):
        SupervisedConfig(dropout=1.5)
    with pytest.raises(InputError, match="test subjects"):
        h36m_paired_set(tmp_path, ("S1", "S9"))
    assert not out.exists()


def test_file_type_errors(tmp_path):
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model" * 20)
    with pytest.raises(InputError, match="not a monocap"):
        load_supervised(junk)
    with pytest.raises(InputError, match="not a monocap"):
        load_lifter(junk)
    with pytest.raises(InputError, match="format 'monocap-repnet'"):
        load_supervised(default_model_path())          # a RepNet file is not a supervised one
    from monocap.repnet.store import load_model
    net = SupervisedNet(TINY)
    p = tmp_path / "sup.safetensors"
    save_supervised(p, net, skeleton=demo_walk()[1])
    with pytest.raises(InputError, match="format 'monocap-supervised'"):
        load_model(p)                                   # and the RepNet loader refuses a supervised file


@pytest.mark.skipif(not SHIPPED.is_file(), reason="shipped supervised model not present")
def test_shipped_supervised_model_header_and_demo_walk():
    lf = load_lifter(SHIPPED)
    h = lf.header
    assert h["format"] == "monocap-supervised" and h["dtype"] == "float16"
    assert h["info"]["data"]["subjects"] == ["S1", "S5", "S6", "S7", "S8"] and h["info"]["data"]["paired"]
    assert "research" in h["info"]["data"]["licence"] and h["ignored_joints"] == ["Spine"]
    assert SHIPPED.stat().st_size < 10e6
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0)
    X = lf.lift(obs.keypoints_2d)[0]
    ej = [j for j in range(17) if sk.joints[j] != "Spine"]
    assert pa_mpjpe(X[:, ej], obs.poses_cam[:, ej]).mean() < 200.0        # mm


@pytest.mark.skipif(not (H36M / "data_3d_h36m.npz").is_file(), reason="Human3.6M shared data absent")
def test_h36m_paired_set_holds_out_whole_sequences():
    ps = h36m_paired_set(H36M, ("S1",), n_val_sequences=2, seed=0)
    assert ps.keypoints_2d.shape[1:] == (17, 2) and ps.poses_3d.shape == (len(ps.keypoints_2d), 17, 3)
    assert ps.ignored_joints == ("Spine",) and len(ps.val_sequences) == 2
    assert all(s.startswith("S1/") for s in ps.val_sequences)
    assert np.allclose(ps.poses_3d[:, 0], 0.0) and ps.validation is not None
    # S1 has 12,433 frames x 4 cameras; the held-out sequences are not in the training part
    assert len(ps.keypoints_2d) + len(ps.validation[0]) == 4 * 12433


def test_crossdataset_retarget_sets_lengths_keeps_directions():
    from monocap.bench.crossdataset import _sh_missing, retarget
    from monocap.skeleton import bone_lengths, bones_from_poses
    P, sk = demo_walk()
    L = np.linspace(0.1, 0.5, sk.num_bones)
    R = retarget(P, L)
    np.testing.assert_allclose(bone_lengths(R, sk), np.broadcast_to(L, (len(P), sk.num_bones)), atol=1e-12)
    B0, B1 = bones_from_poses(P, sk), bones_from_poses(R, sk)
    cos = (B0 * B1).sum(-1) / np.linalg.norm(B0, axis=-1) / np.linalg.norm(B1, axis=-1)
    assert np.allclose(cos, 1.0) and np.allclose(R[:, sk.root], P[:, sk.root])
    assert [sk.joints[j] for j in np.flatnonzero(_sh_missing())] == ["Spine"]   # the SH detections' gap
