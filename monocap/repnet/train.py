"""RepNet training (thesis Sec. 5.7): improved Wasserstein GAN with gradient penalty (Gulrajani
et al. 2017) on unpaired 2D and 3D poses, plus the reprojection and camera losses.

Each step takes a batch of 2D poses (in the epoch's shuffled order) and, independently, a random
batch of 3D poses; it makes ``critic_steps`` critic updates, then one generator update:

* critic: ``D(fake) - D(real) + gp_weight * (||grad D(mix)|| - 1)^2``;
* generator: ``-D(X) + w_rep L_rep(W, K X) + w_cam L_cam(K) + w_sym L_sym(X)``, where ``L_sym`` is
  the mean absolute difference of the left and right bone lengths (0 by default, as in the thesis);
* with ``input_noise`` > 0 the generator sees each 2D pose with Gaussian noise of a standard deviation
  drawn per pose between 0 and ``input_noise`` (in the normalised 2D's units, where a standing person
  is about 5 tall), while the reprojection loss still compares with the 2D pose as given: the
  network learns to lift jittered detections to poses that fit the detection (a denoising task);
* with ``mirror``, half of each batch of 2D poses and half of each batch of real 3D poses are
  mirrored left-right (x negated, left and right joints swapped): a person's mirror image is a
  person, so the data double and neither side of the body is preferred.

An epoch is one pass over the 2D poses.  The learning rate is multiplied by ``lr_decay`` after each
epoch in ``lr_decay_epochs``.  The loop (:class:`monocap.repnet.loop.TrainingLoop`, shared with the
supervised baseline) is seeded and deterministic on one thread, checkpoints every
``checkpoint_every`` steps (and when it stops), and can resume from the checkpoint; validation
numbers (PA-MPJPE on held-aside sets that the caller chooses) go to the log.

**Model selection** (``select``, a tuple of validation keys): the written model is the generator
at the validation step where the mean of those keys was lowest, not the last one (a GAN's last
step is one draw of a fluctuating process).  The best generator so far is also written next to
the checkpoint (``<checkpoint>.best``) each time it improves, so a run that is stopped or resumed
keeps it.  Choose the keys before training, on validation data, never on test subjects.

**Weight averaging** (``ema_half_life`` > 0, steps): the trainer also keeps an exponential moving
average of the generator's weights (``torch.optim.swa_utils.AveragedModel``, updated after every
generator step, decay ``0.5 ** (1 / ema_half_life)``), the usual remedy for a GAN generator that
keeps moving around a good solution (Yazıcı et al., ICLR 2019).  Validation, model selection and
the written model then use the averaged generator; the log also shows the raw generator's
numbers (``raw_val_...``).  The average is part of the checkpoint; resuming a checkpoint written
without one starts the average at the resumed step.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from ..metrics import pa_mpjpe, symmetry_error
from ..errors import InputError
from ..skeleton import Skeleton
from .model import Critic, PoseCameraNet, RepNetConfig, camera_loss, reprojection_loss
from .loop import RunOptions, TrainingLoop
from .store import load_checkpoint, load_model, save_checkpoint, save_model

__all__ = ["RunOptions", "TrainConfig", "train_repnet", "joint_weights"]


@dataclass
class TrainConfig(RunOptions):
    """Training hyper-parameters; defaults follow the author's released code where the thesis is
    silent (Adam 1e-4, betas (0.5, 0.9), gradient penalty 10, one critic step per generator step,
    lr / 10 after epochs 5, 10, 15, L1 losses with joint weights)."""

    epochs: float = 20
    batch_size: int = 32
    lr: float = 1e-4
    betas: tuple[float, float] = (0.5, 0.9)
    lr_decay_epochs: tuple[float, ...] = (5, 10, 15)
    lr_decay: float = 0.1
    gp_weight: float = 10.0
    critic_steps: int = 1
    w_adv: float = 1.0
    w_rep: float = 1.0
    w_cam: float = 1.0
    norm: str = "l1"
    joint_weights: str = "released"
    dropout: float = 0.2
    w_sym: float = 0.0
    mirror: bool = False
    input_noise: float = 0.0
    select: tuple[str, ...] = ()
    ema_half_life: float = 0.0

    def __post_init__(self):
        if self.norm not in ("l1", "fro"):
            raise ValueError(f"norm must be 'l1' or 'fro', got {self.norm!r}")
        if self.joint_weights not in ("released", "uniform"):
            raise ValueError(f"joint_weights must be 'released' or 'uniform', got {self.joint_weights!r}")
        if self.batch_size < 2 or self.epochs <= 0 or self.critic_steps < 1 or self.w_sym < 0 or self.ema_half_life < 0 \
                or not 0 <= self.input_noise < 1:
            raise ValueError(f"invalid TrainConfig {self}")
        self.select = tuple(self.select)


def joint_weights(skeleton: Skeleton, kind: str) -> np.ndarray:
    """Per-joint 2D-loss weights: ``"released"`` = 0 for the root, 0.1 for Neck/Nose and Head
    (the released code's weights; these joints' 2D definitions differ most between datasets),
    1 elsewhere; ``"uniform"`` = 1 everywhere but the root (always 0 after centring)."""
    w = np.ones(skeleton.num_joints)
    w[skeleton.root] = 0.0
    if kind == "released":
        for n in ("Neck/Nose", "Head"):
            if n in skeleton.joints:
                w[skeleton.index(n)] = 0.1
    return w


def _mirror(x: torch.Tensor, flip: torch.Tensor, which: torch.Tensor) -> torch.Tensor:
    """Poses ``x (B, J, d)`` with the rows in ``which (B,)`` mirrored: x negated, left/right swapped."""
    m = x[:, flip].clone()
    m[..., 0] = -m[..., 0]
    return torch.where(which.view(-1, *([1] * (x.dim() - 1))), m, x)


def _symmetry_loss(X: torch.Tensor, bones: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """Per pose the mean ``| |left bone| - |right bone| |`` over the skeleton's symmetric bone pairs."""
    L = (X[:, bones[:, 1]] - X[:, bones[:, 0]]).norm(dim=-1)
    return (L[:, pairs[:, 0]] - L[:, pairs[:, 1]]).abs().mean(1)


def _renormalise(w: torch.Tensor, vis: torch.Tensor) -> torch.Tensor:
    """Zero the invisible joints of root-centred 2D poses and rescale to unit std of the visible
    coordinates (what :func:`monocap.repnet.data.normalise_2d` does at test time)."""
    w = w * vis[..., None]
    cnt = (2 * vis.sum(1)).clamp_min(1)
    mu = w.sum((1, 2)) / cnt
    var = (((w - mu[:, None, None]) * vis[..., None]) ** 2).sum((1, 2)) / cnt
    return w / var.clamp_min(1e-12).sqrt()[:, None, None]


@dataclass
class _Data:
    w2d: torch.Tensor      # (M, J, 2) normalised
    vis: torch.Tensor      # (M, J) 1 = visible
    poses3d: torch.Tensor  # (N, J, 3) aligned


def train_repnet(poses_3d: np.ndarray, keypoints_2d: np.ndarray, visible: np.ndarray, skeleton: Skeleton,
                 out_path: str | Path, *, model_cfg: RepNetConfig | None = None, cfg: TrainConfig | None = None,
                 checkpoint: str | Path | None = None, resume: bool = False,
                 validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                 extra_validation: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
                 eval_joints: np.ndarray | None = None, ignored_joints=(), info: dict | None = None,
                 output_scale: float = 1.0,
                 log: Callable[[str], None] = print, progress: bool = True) -> dict:
    """Train RepNet; writes the model to ``out_path`` and returns a summary dict.

    Args:
        poses_3d: ``(N, J, 3)`` 3D training poses already aligned (:func:`~monocap.repnet.data.align_to_template`).
        keypoints_2d, visible: ``(M, J, 2)`` normalised 2D poses (:func:`~monocap.repnet.data.normalise_2d`)
            and ``(M, J)`` visibility; unpaired with ``poses_3d``.
        validation: optional ``(normalised 2D, visibility, 3D ground truth)``
            (:func:`~monocap.repnet.data.validation_set`), scored as ``val_pa_mpjpe_mm`` and
            ``val_symmetry_mm`` in every log line.
        extra_validation: more such sets by name, scored as ``val_<name>_pa_mpjpe_mm`` (e.g. poses
            of people the critic never saw, :func:`~monocap.repnet.data.simulated_pairs`).
        eval_joints: joints scored in validation (default all).
        checkpoint: checkpoint path (default ``out_path`` + ``.ckpt``); ``resume`` continues from it.
        output_scale: stored in the model; the lifter multiplies template-scale poses by it
            (:attr:`monocap.repnet.data.TrainingSet.output_scale`).
    """
    model_cfg = model_cfg or RepNetConfig(num_joints=skeleton.num_joints)
    cfg = cfg or TrainConfig()
    J = skeleton.num_joints
    if model_cfg.num_joints != J:
        raise InputError(f"model has {model_cfg.num_joints} joints, skeleton {skeleton.name!r} {J}")
    for name, a, last in (("poses_3d", poses_3d, 3), ("keypoints_2d", keypoints_2d, 2)):
        if a.ndim != 3 or a.shape[1:] != (J, last) or not np.isfinite(a).all():
            raise InputError(f"{name}: expected finite (n, {J}, {last}), got shape {a.shape}")
    if visible.shape != keypoints_2d.shape[:2]:
        raise InputError(f"visible: expected {keypoints_2d.shape[:2]}, got {visible.shape}")
    if len(poses_3d) < cfg.batch_size or len(keypoints_2d) < cfg.batch_size:
        raise InputError(f"need at least batch_size={cfg.batch_size} 2D and 3D training poses")
    out_path, ckpt = cfg.start(out_path, checkpoint)

    data = _Data(torch.as_tensor(keypoints_2d, dtype=torch.float32), torch.as_tensor(visible > 0, dtype=torch.float32),
                 torch.as_tensor(poses_3d, dtype=torch.float32) * model_cfg.pose_scale)
    jw = torch.as_tensor(joint_weights(skeleton, cfg.joint_weights), dtype=torch.float32)
    ign = [skeleton.index(n) for n in ignored_joints]
    if ign:
        data.vis[:, ign] = 0.0
        data.w2d[:, ign] = 0.0
    flip = torch.as_tensor(skeleton.flip_indices(), dtype=torch.long)
    bones_t = torch.as_tensor(skeleton.bones, dtype=torch.long)
    pairs_t = torch.as_tensor(skeleton.bone_pairs, dtype=torch.long).reshape(-1, 2)
    if cfg.w_sym > 0 and len(pairs_t) == 0:
        raise InputError(f"w_sym > 0 needs left/right bone pairs; skeleton {skeleton.name!r} has none")
    gen = PoseCameraNet(model_cfg)
    critic = Critic(model_cfg, skeleton.C)
    betas = (cfg.betas[0], cfg.betas[1])
    opt_g = torch.optim.Adam(gen.parameters(), lr=cfg.lr, betas=betas)
    opt_d = torch.optim.Adam(critic.parameters(), lr=cfg.lr, betas=betas)
    rng = torch.Generator().manual_seed(cfg.seed)
    ema = _averaged(gen, cfg.ema_half_life)
    M, N, B = len(data.w2d), len(data.poses3d), cfg.batch_size
    loop = TrainingLoop(cfg, M, ckpt, log=log, progress=progress)
    info = dict(info or {})
    best_path = Path(str(ckpt) + ".best")
    best: dict = {}
    if resume:
        h = loop.resume(lambda path: load_checkpoint(path, gen, critic, opt_g, opt_d, rng, ema=ema))
        best = dict(h["info"].get("best") or {})
        if best and not best_path.is_file():
            raise InputError(f"--resume: the checkpoint's best model {best_path} is missing")
        if ema is not None and not h.get("ema"):          # start it at the resumed weights, not the initial ones
            ema = _averaged(gen, cfg.ema_half_life)
            log(f"the checkpoint has no weight average: it starts at step {loop.step}")
    vsets = {"": validation} if validation is not None else {}
    vsets.update({f"{k}_": v for k, v in (extra_validation or {}).items()})
    keys = [f"val_{k}pa_mpjpe_mm" for k in vsets]
    if cfg.select and not set(cfg.select) <= set(keys):
        raise InputError(f"select {list(cfg.select)}: not among this run's validation numbers {keys}")

    def lr_at(s: int) -> float:
        ep = s / loop.steps_per_epoch
        return cfg.lr * cfg.lr_decay ** sum(ep >= e for e in cfg.lr_decay_epochs)

    ej = np.arange(J) if eval_joints is None else np.asarray(eval_joints)

    def scores(net: PoseCameraNet, prefix: str = "") -> dict:
        rec: dict = {}
        was_training = net.training
        net.eval()
        for name, (Wv, Vv, Gv) in vsets.items():
            with torch.inference_mode():
                X = net(torch.as_tensor(Wv, dtype=torch.float32)
                        * torch.as_tensor(Vv > 0, dtype=torch.float32)[..., None])[0]
            X = X.double().numpy() / model_cfg.pose_scale
            rec[f"{prefix}val_{name}pa_mpjpe_mm"] = float(pa_mpjpe(X[:, ej], Gv[:, ej]).mean())
            if not name:
                rec[f"{prefix}val_symmetry_mm"] = float(symmetry_error(X, skeleton).mean())
        net.train(was_training)
        return rec

    def validate() -> dict:
        # with weight averaging the averaged generator is the one scored, selected and written
        rec = scores(final_generator())
        if ema is not None:
            rec.update(scores(gen, "raw_"))
        if cfg.select:
            score = float(np.mean([rec[k] for k in cfg.select]))
            rec["select"] = score
            if not best or score < best["score"]:
                best.update(step=loop.step, score=score, averaged=ema is not None)
                save_model(best_path, final_generator(), skeleton=skeleton, ignored_joints=ignored_joints,
                           output_scale=output_scale,
                           info={**info, "selected": {"step": loop.step, "keys": list(cfg.select), "score": score}})
        return rec

    def final_generator() -> PoseCameraNet:
        return gen if ema is None else ema.module

    def write_checkpoint() -> None:
        save_checkpoint(ckpt, gen, critic, opt_g, opt_d, rng, ema=ema, skeleton=skeleton, ignored_joints=ignored_joints,
                        position=loop.position(),
                        info={**info, "train": _cfg_dict(cfg), "history": loop.history, "best": best})

    def train_step(step: int, idx: torch.Tensor) -> dict[str, float]:
        w, vis = data.w2d[idx], data.vis[idx].clone()
        if cfg.mirror:
            which = torch.rand(B, generator=rng) < 0.5
            w, vis = _mirror(w, flip, which), torch.where(which[:, None], vis[:, flip], vis)
        if cfg.dropout > 0:
            drop = (torch.rand(B, 1, generator=rng) < cfg.dropout) & (torch.rand(B, J, generator=rng) < 0.2)
            drop[:, skeleton.root] = False
            vis = vis * (~drop)
            w = _renormalise(w, vis)
        wts = vis * jw
        w_in = w
        if cfg.input_noise > 0:      # the target of the reprojection stays w
            sd = torch.rand(B, 1, 1, generator=rng) * cfg.input_noise
            w_in = w + sd * torch.randn(w.shape, generator=rng) * vis[..., None]
            w_in[:, skeleton.root] = 0.0
        X, K = gen(w_in)
        for _ in range(cfg.critic_steps):
            real = data.poses3d[torch.randint(0, N, (B,), generator=rng)]
            if cfg.mirror:
                real = _mirror(real, flip, torch.rand(B, generator=rng) < 0.5)
            fake = X.detach()
            alpha = torch.rand(B, 1, 1, generator=rng)
            mix = (alpha * real + (1 - alpha) * fake).requires_grad_(True)
            grad = torch.autograd.grad(critic(mix).sum(), mix, create_graph=True)[0]
            gp = ((grad.reshape(B, -1).norm(dim=1) - 1) ** 2).mean()
            d_real, d_fake = critic(real).mean(), critic(fake).mean()
            loss_d = d_fake - d_real + cfg.gp_weight * gp
            opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            opt_d.step()
        for p in critic.parameters():
            p.requires_grad_(False)
        rep = reprojection_loss(w, X, K, wts, cfg.norm).mean()
        cam = camera_loss(K, cfg.norm).mean()
        loss_g = -cfg.w_adv * critic(X).mean() + cfg.w_rep * rep + cfg.w_cam * cam
        if cfg.w_sym > 0:
            sym = _symmetry_loss(X, bones_t, pairs_t).mean()
            loss_g = loss_g + cfg.w_sym * sym
        opt_g.zero_grad(set_to_none=True)
        loss_g.backward()
        opt_g.step()
        if ema is not None:
            ema.update_parameters(gen)
        for p in critic.parameters():
            p.requires_grad_(True)
        if not all(math.isfinite(float(v.detach())) for v in (loss_d, loss_g)):
            raise RuntimeError(f"training diverged at step {step} (loss_d={float(loss_d)}, loss_g={float(loss_g)}); "
                               f"lower --lr or resume from the last checkpoint")
        return {"d": float(loss_d.detach()), "wdist": float((d_real - d_fake).detach()), "gp": float(gp.detach()),
                "rep": float(rep.detach()), "cam": float(cam.detach())}

    gen.train()
    stopped = loop.run(train_step, optimizers=(opt_g, opt_d), lr_at=lr_at,
                       validate=validate if vsets else None,
                       save_checkpoint=write_checkpoint)
    info.update(loop.summary(_cfg_dict(cfg)))
    info.update({"num_2d": M, "num_3d": N, "stopped": stopped})
    out_gen = final_generator()
    if best:             # the checkpoint keeps the last state; the model is the selected one
        out_gen = load_model(best_path)[0]
        info["selected"] = {"step": best["step"], "epoch": round(best["step"] / loop.steps_per_epoch, 3),
                            "keys": list(cfg.select), "score": best["score"], "averaged": bool(best.get("averaged"))}
        log(f"selected the {'averaged ' if best.get('averaged') else ''}generator of step {best['step']} "
            f"(mean of {', '.join(cfg.select)}: {best['score']:.2f})")
    save_model(out_path, out_gen, skeleton=skeleton, ignored_joints=ignored_joints, info=info, half=cfg.half,
               output_scale=output_scale)
    loop.wrote(out_path)
    return info


def _averaged(gen: PoseCameraNet, half_life: float):
    """The exponential moving average of ``gen``'s weights (None for ``half_life`` 0), started at its
    current weights."""
    if half_life <= 0:
        return None
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn
    ema = AveragedModel(gen, multi_avg_fn=get_ema_multi_avg_fn(0.5 ** (1.0 / half_life)))
    ema.update_parameters(gen)
    return ema


def _cfg_dict(cfg: TrainConfig) -> dict:
    d = asdict(cfg)
    d["betas"] = list(d["betas"])
    d["lr_decay_epochs"] = list(d["lr_decay_epochs"])
    d["select"] = list(d["select"])
    return d
