"""Training the supervised baseline on paired data (Martinez et al. 2017's recipe): the mean squared
error on standardised 3D coordinates, Adam with continuous exponential learning-rate decay, on the
loop RepNet's trainer uses (:class:`monocap.repnet.loop.TrainingLoop`: shuffling, schedule,
validation, checkpoints, resume, time limit)."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..errors import InputError
from ..metrics import mpjpe, pa_mpjpe
from ..repnet.loop import RunOptions, TrainingLoop
from ..repnet.store import load_state, model_header, read_checkpoint, save_state
from ..skeleton import Skeleton
from .model import SupervisedConfig, SupervisedNet
from .store import FORMAT, KIND, VERSION, save_supervised

__all__ = ["SupervisedTrainConfig", "train_supervised"]


@dataclass
class SupervisedTrainConfig(RunOptions):
    """Training hyper-parameters.  Martinez et al.: Adam, lr 1e-3, ``lr * 0.96 ** (step / 100000)``
    (continuous exponential decay), batch 64, 200 epochs, max-norm 1.  ``max_norm`` here renormalises
    each linear layer's weight rows to at most that L2 norm after every step (Srivastava et al. 2014;
    0 = off)."""

    epochs: float = 200
    batch_size: int = 64
    lr: float = 1e-3
    lr_decay_rate: float = 0.96
    lr_decay_steps: int = 100000
    max_norm: float = 0.0

    def __post_init__(self):
        if self.batch_size < 2 or self.epochs <= 0 or self.lr <= 0 or self.lr_decay_steps < 1 or self.max_norm < 0:
            raise ValueError(f"invalid SupervisedTrainConfig {self}")


def _check_pairs(W, V, P, J):
    W, V, P = np.asarray(W), np.asarray(V), np.asarray(P)
    if W.ndim != 3 or W.shape[1:] != (J, 2) or not np.isfinite(W).all():
        raise InputError(f"keypoints_2d: expected finite (N, {J}, 2), got shape {W.shape}")
    if P.shape != (len(W), J, 3) or not np.isfinite(P).all():
        raise InputError(f"poses_3d: expected finite {(len(W), J, 3)} paired with keypoints_2d, got shape {P.shape}")
    if V.shape != W.shape[:2]:
        raise InputError(f"visible: expected {W.shape[:2]}, got {V.shape}")
    return W, V, P


def train_supervised(keypoints_2d: np.ndarray, visible: np.ndarray, poses_3d: np.ndarray, skeleton: Skeleton,
                     out_path: str | Path, *, model_cfg: SupervisedConfig | None = None,
                     cfg: SupervisedTrainConfig | None = None, checkpoint: str | Path | None = None,
                     resume: bool = False, validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                     eval_joints: np.ndarray | None = None, ignored_joints=(), info: dict | None = None,
                     log: Callable[[str], None] = print) -> dict:
    """Train the supervised baseline on paired data; writes the model to ``out_path``, returns a summary.

    Args:
        keypoints_2d, visible: ``(N, J, 2)`` normalised 2D (:func:`~monocap.repnet.data.normalise_2d`)
            and ``(N, J)`` visibility.
        poses_3d: ``(N, J, 3)`` the paired root-relative camera-frame 3D poses, metres.
        validation: optional ``(normalised 2D, visibility, 3D)`` for the log only.
        eval_joints: joints scored in validation (default all).
        checkpoint: default ``out_path`` + ``.ckpt``; ``resume`` continues from it.
    """
    model_cfg = model_cfg or SupervisedConfig(num_joints=skeleton.num_joints, root=skeleton.root)
    cfg = cfg or SupervisedTrainConfig()
    J = skeleton.num_joints
    if model_cfg.num_joints != J:
        raise InputError(f"model has {model_cfg.num_joints} joints, skeleton {skeleton.name!r} {J}")
    W, V, P = _check_pairs(keypoints_2d, visible, poses_3d, J)
    if len(W) < cfg.batch_size:
        raise InputError(f"need at least batch_size={cfg.batch_size} training pairs, got {len(W)}")
    out_path, ckpt = cfg.start(out_path, checkpoint)
    vis = torch.as_tensor(V > 0, dtype=torch.float32)
    ign = [skeleton.index(n) for n in ignored_joints]
    vis[:, ign] = 0.0
    x = torch.as_tensor(W, dtype=torch.float32) * vis[..., None]
    P = P - P[:, model_cfg.root:model_cfg.root + 1]
    y = torch.as_tensor(P.reshape(len(P), -1), dtype=torch.float32)
    keep = torch.ones(3 * J, dtype=torch.bool)
    keep[3 * model_cfg.root:3 * model_cfg.root + 3] = False
    mean, std = y.mean(0), y.std(0)
    std = torch.where(std > 1e-6, std, torch.ones_like(std))
    net = SupervisedNet(model_cfg)
    net.out_mean.copy_(mean * keep)
    net.out_std.copy_(std * keep)      # std 0: the root's untrained outputs map to exactly 0 (Martinez omits them)
    yz = (y - mean) / std
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    loop = TrainingLoop(cfg, len(x), ckpt, log=log)
    info = dict(info or {})
    state = ({"net": net}, {"opt": ("groups", opt)})

    def load(path) -> dict:
        h = read_checkpoint(path, model_cfg.to_dict(), (FORMAT,), kind=KIND, version=VERSION)
        torch.set_rng_state(load_state(path, h, *state))
        return h

    if resume:
        loop.resume(load)

    def lr_at(s: int) -> float:
        return cfg.lr * cfg.lr_decay_rate ** (s / cfg.lr_decay_steps)

    def validate() -> dict:
        assert validation is not None                  # the loop is given validate only with a validation set
        Wv, Vv, Gv = validation
        net.eval()
        with torch.inference_mode():
            mv = torch.as_tensor(np.asarray(Vv) > 0, dtype=torch.float32)
            mv[:, ign] = 0.0
            X = net(torch.as_tensor(Wv, dtype=torch.float32) * mv[..., None]).double().numpy()
        net.train()
        G = np.asarray(Gv, dtype=np.float64)
        G = G - G[:, model_cfg.root:model_cfg.root + 1]
        ej = np.arange(J) if eval_joints is None else np.asarray(eval_joints)
        return {"val_mpjpe_mm": round(float(mpjpe(X[:, ej], G[:, ej], root=None).mean()), 2),
                "val_pa_mpjpe_mm": round(float(pa_mpjpe(X[:, ej], G[:, ej]).mean()), 2)}

    def write_checkpoint() -> None:
        header = model_header(FORMAT + "-checkpoint", VERSION, model_cfg.to_dict(), skeleton, ignored_joints, "float32",
                              position=loop.position(), info={**info, "train": asdict(cfg), "history": loop.history})
        save_state(ckpt, header, *state, torch.get_rng_state())

    def train_step(step: int, idx: torch.Tensor) -> dict[str, float]:
        loss = ((net.standardised(x[idx]) - yz[idx])[:, keep] ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if cfg.max_norm > 0:
            with torch.no_grad():
                for m in linears:
                    m.weight.copy_(torch.renorm(m.weight, 2, 0, cfg.max_norm))
        lv = float(loss.detach())
        if not math.isfinite(lv):
            raise RuntimeError(f"training diverged at step {step} (loss {lv}); lower --lr or resume from the checkpoint")
        return {"loss": lv}

    net.train()
    loop.run(train_step, optimizers=(opt,), lr_at=lr_at, validate=None if validation is None else validate,
             save_checkpoint=write_checkpoint, lr_digits=8)
    info.update(loop.summary(asdict(cfg)))
    info.update({"num_pairs": len(x), "parameters": sum(p.numel() for p in net.parameters())})
    net.eval()
    save_supervised(out_path, net, skeleton=skeleton, ignored_joints=ignored_joints, info=info, half=cfg.half)
    loop.wrote(out_path)
    return info
