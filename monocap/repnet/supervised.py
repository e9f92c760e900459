"""A fully supervised 2D->3D baseline in the style of Martinez et al. 2017, for the thesis's claim
(Ch. 5) that RepNet's weak supervision generalises better than supervised training.

Martinez, Hossain, Romero, Little, "A simple yet effective baseline for 3d human pose estimation",
ICCV 2017: a linear layer to ``hidden`` units, ``blocks`` residual blocks of two
``[linear, batch norm, ReLU, dropout]`` layers, and a linear layer to the 3D pose; trained with the
mean squared error on standardised 3D coordinates, Adam, learning rate 1e-3 with exponential decay.

Unlike RepNet this needs **paired** data: every 2D pose with its own 3D pose in that camera's
frame.  Input and output conventions are RepNet's, so the two lifters are comparable:

* input: the 2D pose normalised as in Sec. 5.6 (:func:`monocap.repnet.data.normalise_2d`: centred
  at the root, divided by the std of its visible coordinates; missing and ignored joints are 0);
* output: a root-relative 3D pose in the **camera frame**, metres (the network learns the training
  people's size: the 2D normalisation removes the image scale).

Model files are safetensors with a JSON header (:mod:`monocap.repnet.store`), format
``monocap-supervised``; :func:`monocap.repnet.lift.load_lifter` opens them as a
:class:`SupervisedLifter` with the same ``lift`` as RepNet's lifter.

    python -m monocap.repnet.supervised --h36m ../shared/data/h36m -o supervised.safetensors --max-minutes 35
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..cliargs import OneLineParser, check_output, count, fraction, non_negative, non_negative_count, number, positive
from ..errors import InputError
from ..metrics import mpjpe, pa_mpjpe
from ..skeleton import Skeleton
from .data import check_train_subjects, h36m_split, normalise_2d, rotate_2d, upright_rotation
from .lifter import Lifter
from .store import _atomic_save, _load_tensors, _opt_state, _opt_tensors, read_header
from .train import RunOptions

__all__ = [
    "FORMAT",
    "PairedSet",
    "SupervisedConfig",
    "SupervisedLifter",
    "SupervisedNet",
    "SupervisedTrainConfig",
    "h36m_paired_set",
    "load_supervised",
    "load_supervised_lifter",
    "main",
    "save_supervised",
    "train_supervised",
]

FORMAT = "monocap-supervised"
VERSION = 1
_KIND = "supervised-baseline"


@dataclass(frozen=True)
class SupervisedConfig:
    """Network hyper-parameters (stored in every model file).

    Attributes:
        num_joints: J (input ``2 J``, output ``3 J``).
        hidden: width of every hidden layer (Martinez: 1024).
        blocks: residual blocks of two ``[linear, BN, ReLU, dropout]`` layers (Martinez: 2).
        dropout: dropout probability (Martinez: 0.5).
        root: root joint; the output is centred on it.
        upright: the 2D input is turned upright first and the output's x, y turned back
            (:func:`monocap.repnet.data.upright_rotation`; as RepNet's option of that name), so an
            in-plane rotation of the image rotates the output about the viewing axis and nothing else.
    """

    num_joints: int = 17
    hidden: int = 1024
    blocks: int = 2
    dropout: float = 0.5
    root: int = 0
    upright: bool = False

    def __post_init__(self):
        if self.num_joints < 2 or self.hidden < 1 or self.blocks < 0 or not 0.0 <= self.dropout < 1.0 \
                or not 0 <= self.root < self.num_joints:
            raise ValueError(f"invalid SupervisedConfig {self}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SupervisedConfig:
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown supervised config key(s): {', '.join(sorted(unknown))}")
        return cls(**d)


def _layer(i: int, o: int, p: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, o), nn.BatchNorm1d(o), nn.ReLU(), nn.Dropout(p))


class _Block(nn.Module):
    """``x + layer2(layer1(x))`` (Martinez Fig. 1)."""

    def __init__(self, h: int, p: float):
        super().__init__()
        self.body = nn.Sequential(_layer(h, h, p), _layer(h, h, p))

    def forward(self, x):
        return x + self.body(x)


class SupervisedNet(nn.Module):
    """Normalised 2D ``(B, J, 2)`` -> root-relative camera-frame 3D ``(B, J, 3)`` metres.

    The last layer predicts standardised coordinates; the buffers ``out_mean``/``out_std``
    ``(3 J,)`` (training-set statistics, stored in the file) map them to metres.
    """

    def __init__(self, cfg: SupervisedConfig):
        super().__init__()
        self.cfg = cfg
        J, h, p = cfg.num_joints, cfg.hidden, cfg.dropout
        self.inp = _layer(2 * J, h, p)
        self.blocks = nn.Sequential(*[_Block(h, p) for _ in range(cfg.blocks)])
        self.out = nn.Linear(h, 3 * J)
        self.register_buffer("out_mean", torch.zeros(3 * J))
        self.register_buffer("out_std", torch.ones(3 * J))

    def standardised(self, w2d: torch.Tensor) -> torch.Tensor:
        """The raw output ``(B, 3 J)`` (standardised coordinates; the training loss acts on these)."""
        if w2d.ndim != 3 or w2d.shape[1:] != (self.cfg.num_joints, 2):
            raise ValueError(f"SupervisedNet: expected (B, {self.cfg.num_joints}, 2) input, got {tuple(w2d.shape)}")
        return self.out(self.blocks(self.inp(w2d.reshape(w2d.shape[0], -1))))

    def forward(self, w2d: torch.Tensor) -> torch.Tensor:
        y = self.standardised(w2d) * self.out_std + self.out_mean
        X = y.reshape(w2d.shape[0], self.cfg.num_joints, 3)
        r = self.cfg.root
        return X - X[:, r:r + 1]


# ====================================================================== data
@dataclass
class PairedSet:
    """Paired training data: normalised 2D ``(N, J, 2)``, visibility ``(N, J)``, root-relative
    camera-frame 3D ``(N, J, 3)`` metres, optionally a held-out validation triple of the same kind."""

    keypoints_2d: np.ndarray
    visible: np.ndarray
    poses_3d: np.ndarray
    ignored_joints: tuple[str, ...]
    validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    description: str
    val_sequences: tuple[str, ...] = ()


def _paired(W, V, P, root, skeleton=None, upright: bool = False):
    """Normalised 2D, visibility and root-relative camera-frame 3D; with ``upright`` both turned by
    each pose's upright rotation (the 2D in the image plane, the 3D about the viewing axis)."""
    P = np.asarray(P, dtype=np.float64)
    if upright:
        R = upright_rotation(W, V, skeleton)
        W = rotate_2d(W, R)
        P = np.concatenate([rotate_2d(P[..., :2], R), P[..., 2:]], -1)
    Wn, _, _ = normalise_2d(W, V, root)
    return Wn.astype(np.float32), (np.asarray(V) > 0).astype(np.float32), (P - P[:, root:root + 1]).astype(np.float32)


def h36m_paired_set(data_dir, subjects=("S1", "S5", "S6", "S7", "S8"), input_2d: str = "sh", *,
                    n_val_sequences: int = 4, seed: int = 0, upright: bool = False) -> PairedSet:
    """Human3.6M paired data of ``subjects`` (all four cameras): each 2D pose (``"sh"``
    Stacked-Hourglass detections mapped to h36m17, Spine missing, or ``"gt"`` projections) with its
    3D pose in that camera's frame.  ``n_val_sequences`` (subject, action) sequences, drawn with
    ``seed``, are held out of training (all their cameras) for the log; they choose nothing."""
    from ..skeleton import get_skeleton
    if input_2d not in ("sh", "gt"):
        raise InputError(f"input_2d must be 'sh' or 'gt', got {input_2d!r}")
    check_train_subjects(subjects)
    sk = get_skeleton("h36m17")
    sp = h36m_split(data_dir, subjects)
    seqs = sorted({f"{s}/{a}" for s, a, _ in sp.names})
    rng = np.random.default_rng(seed)
    val = set(rng.choice(seqs, size=min(n_val_sequences, len(seqs) - 1), replace=False).tolist()) \
        if n_val_sequences > 0 else set()
    parts: dict[bool, list] = {True: [], False: []}
    for i, (s, a, _) in enumerate(sp.names):
        if input_2d == "sh":
            W, V = sp.sh_2d[i], sp.sh_mask[i]
        else:
            W, V = sp.gt_2d[i], np.ones(sp.gt_2d[i].shape[:2], dtype=np.float32)
        parts[f"{s}/{a}" in val].append((W, V, sp.poses_cam[i]))

    def cat(items):
        return tuple(np.concatenate([it[k] for it in items]) for k in range(3))

    W, V, P = cat(parts[False])
    Wt, Vt, Pt = _paired(W, V, P, sk.root, sk, upright)
    validation = _paired(*cat(parts[True]), sk.root, sk, upright) if parts[True] else None
    ignored = tuple(sk.joints[j] for j in np.flatnonzero(Vt.sum(0) == 0))
    desc = (f"Human3.6M {', '.join(subjects)} paired, 4 cameras: {len(Wt)} training pairs "
            f"({'Stacked-Hourglass detections' if input_2d == 'sh' else 'ground-truth projections'}), "
            f"{0 if validation is None else len(validation[0])} held-out validation pairs "
            f"({', '.join(sorted(val)) or 'none'})")
    return PairedSet(Wt, Vt, Pt, ignored, validation, desc, tuple(sorted(val)))


# ====================================================================== model files
def save_supervised(path, net: SupervisedNet, *, skeleton: Skeleton, ignored_joints=(), info: dict | None = None,
                    half: bool = False) -> None:
    """Write the network to ``path`` atomically; ``half`` stores the weights (not the batch-norm
    statistics and output standardisation, which stay float32) as float16."""
    params = {k for k, _ in net.named_parameters()}
    sd = {k: (v.half() if half and k in params else v.float()) for k, v in net.state_dict().items()
          if not k.endswith("num_batches_tracked")}
    header = {"format": FORMAT, "version": VERSION, "config": net.cfg.to_dict(),
              "skeleton": json.loads(skeleton.to_json()), "joints": list(skeleton.joints),
              "ignored_joints": list(ignored_joints), "dtype": "float16" if half else "float32",
              "output": "root-relative 3D in the camera frame, metres", "info": info or {}}
    _atomic_save(sd, header, path)


def _config_from(header: dict, path) -> SupervisedConfig:
    try:
        return SupervisedConfig.from_dict(header["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{path}: bad supervised-baseline config in the header ({e})") from None


def load_supervised(path) -> tuple[SupervisedNet, dict]:
    """``(network in eval mode, float32; header)`` from a model or checkpoint file."""
    header = read_header(path, (FORMAT,), kind=_KIND, version=VERSION)
    cfg = _config_from(header, path)
    tensors = _load_tensors(path)
    prefix = "net." if header["format"].endswith("-checkpoint") else ""
    sd = {k[len(prefix):]: v.float() for k, v in tensors.items() if k.startswith(prefix)}
    net = SupervisedNet(cfg)
    missing = [k for k in net.state_dict() if k not in sd and not k.endswith("num_batches_tracked")]
    extra = [k for k in sd if k not in net.state_dict()]
    if missing or extra:
        raise InputError(f"{path}: weights do not match the supervised-baseline config "
                         f"(missing {missing[:3]}, unexpected {extra[:3]})")
    try:
        net.load_state_dict(sd, strict=False)
    except RuntimeError as e:
        raise InputError(f"{path}: weights do not match the supervised-baseline config ({str(e).splitlines()[0]})") from None
    net.eval()
    return net, header


class SupervisedLifter(Lifter):
    """A loaded supervised baseline with RepNet's lifter interface.

    :meth:`lift` returns poses already in the camera frame, so its cameras ``K`` are
    ``a [I_2 | 0]`` with ``a`` the least-squares scale from the output's x, y to the normalised
    2D input: :meth:`~monocap.repnet.lifter.Lifter.poses_camera_frame` is then the identity.
    """

    def __init__(self, net: SupervisedNet, header: dict, path: str):
        super().__init__(net, header, path, net.cfg.num_joints)

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = 8192):
        """``(T, J, 2)`` pixels -> ``(poses (T, J, 3) camera frame, metres; K (T, 2, 3); centre (T, 2); scale (T,))``;
        the image camera is ``scale * K`` with translation ``centre``."""
        W = np.asarray(keypoints_2d)
        if W.ndim != 3 or W.shape[1:] != (self.skeleton.num_joints, 2):
            raise InputError(f"keypoints_2d: expected (T, {self.skeleton.num_joints}, 2), got {W.shape}")
        R = None
        if self.net.cfg.upright:
            R = upright_rotation(W, self.visibility(W, visible), self.skeleton)
            W = rotate_2d(W, R)
        Wn, centre, scale = self.normalise(W, visible)
        (X,) = self.forward(Wn, batch_size)
        if R is not None:              # back to the image's own orientation: x, y of the output, 2D, centre
            Rt = np.swapaxes(R, -1, -2)
            X = np.concatenate([rotate_2d(X[..., :2], Rt), X[..., 2:]], -1)
            Wn = rotate_2d(Wn, Rt)
            centre = np.einsum("nab,nb->na", Rt, centre)
        vis = (np.abs(Wn).sum(-1) > 0)[..., None]
        num = (Wn * X[..., :2] * vis).sum((1, 2))
        den = np.maximum((X[..., :2] ** 2 * vis).sum((1, 2)), 1e-12)
        a = num / den
        K = np.zeros((len(X), 2, 3))
        K[:, 0, 0] = K[:, 1, 1] = a
        return X, K, centre, scale

    def poses_camera_frame(self, poses: np.ndarray, K: np.ndarray) -> np.ndarray:
        """The poses are in the camera frame already (a negative fitted scale must not flip them)."""
        return np.asarray(poses, dtype=np.float64)


def load_supervised_lifter(path) -> SupervisedLifter:
    net, header = load_supervised(path)
    return SupervisedLifter(net, header, str(path))


# ====================================================================== training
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
    N, B = len(x), cfg.batch_size
    steps_per_epoch = N // B
    total_steps = math.ceil(cfg.epochs * steps_per_epoch)
    step, elapsed0, history = 0, 0.0, []
    info = dict(info or {})
    if resume:
        if not ckpt.is_file():
            raise InputError(f"--resume: no checkpoint at {ckpt}")
        h = read_header(ckpt, (FORMAT,), kind=_KIND, version=VERSION)
        if h["format"] != FORMAT + "-checkpoint":
            raise InputError(f"{ckpt}: a model, not a training checkpoint; --resume needs a checkpoint")
        if h["config"] != model_cfg.to_dict():
            raise InputError(f"{ckpt}: checkpoint config {h['config']} differs from this run's {model_cfg.to_dict()}")
        t = _load_tensors(ckpt)
        net.load_state_dict({k[4:]: v for k, v in t.items() if k.startswith("net.")})
        opt.load_state_dict(_opt_state(t, "opt", h["groups"]))
        torch.set_rng_state(t["rng"])
        step, elapsed0 = int(h["position"]["step"]), float(h["position"]["elapsed_s"])
        history = h["info"].get("history", [])
        log(f"resumed from {ckpt} at step {step} ({step / steps_per_epoch:.2f} epochs, {elapsed0 / 60:.1f} min)")

    def lr_at(s: int) -> float:
        return cfg.lr * cfg.lr_decay_rate ** (s / cfg.lr_decay_steps)

    def validate() -> dict:
        if validation is None:
            return {}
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

    t_start = time.perf_counter()

    def elapsed() -> float:
        return elapsed0 + time.perf_counter() - t_start

    def write_checkpoint() -> None:
        tensors = {f"net.{k}": v for k, v in net.state_dict().items()}
        to, groups = _opt_tensors(opt, "opt")
        tensors.update(to)
        tensors["rng"] = torch.get_rng_state()
        header = {"format": FORMAT + "-checkpoint", "version": VERSION, "config": model_cfg.to_dict(),
                  "skeleton": json.loads(skeleton.to_json()), "joints": list(skeleton.joints),
                  "ignored_joints": list(ignored_joints), "dtype": "float32", "groups": groups,
                  "position": {"step": step, "elapsed_s": elapsed()},
                  "info": {**info, "train": asdict(cfg), "history": history}}
        _atomic_save(tensors, header, ckpt)

    net.train()
    acc, n_acc, stopped = 0.0, 0, "finished"
    perm_epoch, perm = -1, None
    while step < total_steps:
        epoch = step // steps_per_epoch
        if epoch != perm_epoch:
            g = torch.Generator().manual_seed(cfg.seed * 100003 + epoch)
            perm, perm_epoch = torch.randperm(N, generator=g), epoch
        for grp in opt.param_groups:
            grp["lr"] = lr_at(step)
        i = step % steps_per_epoch
        idx = perm[i * B:(i + 1) * B]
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
        acc += lv
        n_acc += 1
        step += 1
        timeout = cfg.max_minutes is not None and elapsed() >= cfg.max_minutes * 60
        if step % cfg.val_every == 0 or step == total_steps or timeout:
            rec = {"step": step, "epoch": round(step / steps_per_epoch, 3), "lr": round(lr_at(step - 1), 8),
                   "elapsed_min": round(elapsed() / 60, 2), "loss": round(acc / max(n_acc, 1), 5), **validate()}
            history.append(rec)
            acc, n_acc = 0.0, 0
            log(" ".join(f"{k}={v}" for k, v in rec.items()))
        if step % cfg.checkpoint_every == 0 or timeout:
            write_checkpoint()
        if timeout:
            stopped = f"stopped at the time limit ({cfg.max_minutes} min)"
            break
    write_checkpoint()
    info.update({"train": asdict(cfg), "steps": step, "epochs": round(step / steps_per_epoch, 3),
                 "train_minutes": round(elapsed() / 60, 2), "history": history[-50:], "num_pairs": N,
                 "stopped": stopped, "torch_threads": torch.get_num_threads(),
                 "parameters": sum(p.numel() for p in net.parameters())})
    net.eval()
    save_supervised(out_path, net, skeleton=skeleton, ignored_joints=ignored_joints, info=info, half=cfg.half)
    log(f"wrote {out_path} ({stopped}; {step} steps, {elapsed() / 60:.1f} min)")
    return info


# ====================================================================== command line
def build_parser(prog: str = "monocap train supervised", add_help: bool = True) -> argparse.ArgumentParser:
    """The arguments of the training command.  For a ``monocap train supervised`` subcommand:
    ``tsub.add_parser("supervised", parents=[build_parser(add_help=False)], ...)``, then :func:`main`'s body."""
    p = OneLineParser(prog=prog, description="train the supervised 2D->3D baseline (Martinez et al. "
                                "2017) on paired Human3.6M data", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                add_help=add_help)
    p.add_argument("--h36m", required=True, help="folder with the VideoPose3D Human3.6M files (train subjects only are read)")
    p.add_argument("--input-2d", choices=["sh", "gt"], default="sh", help="Stacked-Hourglass detections or GT projections")
    p.add_argument("--subjects", default="S1,S5,S6,S7,S8", help="training subjects (S9/S11 are refused)")
    p.add_argument("--val-sequences", type=non_negative_count, default=4, help="training-subject sequences held out for the log")
    p.add_argument("-o", "--output", required=True, help="model file (.safetensors, written atomically)")
    p.add_argument("--resume", action="store_true", help="continue from OUTPUT.ckpt")
    p.add_argument("--epochs", type=positive, default=200.0, help="passes over the training pairs")
    p.add_argument("--max-minutes", type=positive, help="stop (and save) after this much training time")
    p.add_argument("--batch-size", type=number(int, lo=2), default=64)
    p.add_argument("--lr", type=positive, default=1e-3)
    p.add_argument("--lr-decay-rate", type=number(float, lo=0, hi=1, lo_open=True), default=0.96)
    p.add_argument("--lr-decay-steps", type=count, default=100000, help="lr * rate ** (step / this)")
    p.add_argument("--max-norm", type=non_negative, default=0.0, help="max L2 norm of each weight row (0 = off)")
    p.add_argument("--hidden", type=count, default=1024)
    p.add_argument("--blocks", type=non_negative_count, default=2)
    p.add_argument("--dropout", type=fraction, default=0.5)
    p.add_argument("--upright", action="store_true", help="turn every 2D input (and its 3D) upright: exact invariance "
                   "to in-plane rotation of the image")
    p.add_argument("--seed", type=non_negative_count, default=0)
    p.add_argument("--threads", type=count, default=1, help="torch CPU threads")
    p.add_argument("--val-every", type=count, default=1000)
    p.add_argument("--checkpoint-every", type=count, default=2000)
    p.add_argument("--float32", action="store_true", help="store float32 weights (default float16)")
    p.add_argument("--log", help="also append the log lines to this file")
    return p


def main(argv: list[str] | None = None) -> int:
    from ..skeleton import get_skeleton
    args = build_parser().parse_args(argv)
    out = Path(args.output)
    if not (out.exists() and args.resume):
        check_output(args.output)
    if out.exists() and not args.resume:
        raise InputError(f"{out} exists; choose another name or pass --resume (models are never overwritten)")
    def log(msg: str) -> None:
        print(msg, flush=True)
        if args.log:
            with open(args.log, "a") as f:
                f.write(msg + "\n")

    t0 = time.perf_counter()
    subjects = tuple(s.strip() for s in args.subjects.split(",") if s.strip())
    ps = h36m_paired_set(args.h36m, subjects, args.input_2d, n_val_sequences=args.val_sequences, seed=args.seed,
                         upright=args.upright)
    log(f"data: {ps.description}; ignored joints {list(ps.ignored_joints)} ({time.perf_counter() - t0:.1f} s)")
    sk = get_skeleton("h36m17")
    mcfg = SupervisedConfig(num_joints=sk.num_joints, hidden=args.hidden, blocks=args.blocks, dropout=args.dropout,
                            root=sk.root, upright=args.upright)
    tcfg = SupervisedTrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                                 lr_decay_rate=args.lr_decay_rate, lr_decay_steps=args.lr_decay_steps,
                                 max_norm=args.max_norm, seed=args.seed, max_minutes=args.max_minutes,
                                 val_every=args.val_every, checkpoint_every=args.checkpoint_every,
                                 threads=args.threads, half=not args.float32)
    info = {"data": {"dataset": "Human3.6M", "subjects": list(subjects), "input_2d": args.input_2d, "paired": True,
                     "val_sequences": list(ps.val_sequences),
                     "licence": "Human3.6M: research-only, non-commercial (vision.imar.ro/human3.6m)"},
            "command": "python -m monocap.repnet.supervised " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:])),
            "torch": torch.__version__,
            "recipe": "Martinez et al. 2017 (linear, residual blocks of [linear, BN, ReLU, dropout] x2, linear)"}
    eval_joints = np.array([j for j in range(sk.num_joints) if sk.joints[j] not in ps.ignored_joints])
    summary = train_supervised(ps.keypoints_2d, ps.visible, ps.poses_3d, sk, out, model_cfg=mcfg, cfg=tcfg,
                               resume=args.resume, validation=ps.validation, eval_joints=eval_joints,
                               ignored_joints=ps.ignored_joints, info=info, log=log)
    last = summary["history"][-1] if summary["history"] else {}
    log(json.dumps({k: last.get(k) for k in ("step", "epoch", "val_mpjpe_mm", "val_pa_mpjpe_mm")}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
