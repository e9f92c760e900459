"""The training loop skeleton every monocap lifter trainer shares (RepNet, :mod:`monocap.repnet.train`;
the supervised baseline, :mod:`monocap.supervised.train`).

A trainer supplies one optimisation step on a batch of sample indices, its learning-rate schedule,
its validation and its checkpoint writer; :class:`TrainingLoop` does the rest the same way for
both: the epoch's seeded shuffle (``seed * 100003 + epoch``), the learning rate of every step,
validation (and a log line) every ``val_every`` steps, a checkpoint every ``checkpoint_every``
steps and when it stops, the time limit, resuming, the progress bar and the summary.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from ..errors import InputError

__all__ = ["RunOptions", "TrainingLoop"]


@dataclass
class RunOptions:
    """What every trainer here takes besides its hyper-parameters: passes over the data, the batch
    size, the seed, a time budget, how often to validate and checkpoint (steps), torch threads
    (None = torch's default) and whether the saved model is float16.  Each trainer's config
    subclasses this with its own defaults."""

    epochs: float = 1
    batch_size: int = 32
    seed: int = 0
    max_minutes: float | None = None
    val_every: int = 1000
    checkpoint_every: int = 2000
    threads: int | None = None
    half: bool = True

    def start(self, out_path, checkpoint=None) -> tuple[Path, Path]:
        """Set torch's thread count and seed; return the model path and its checkpoint path
        (default ``<model>.ckpt``)."""
        if self.threads:
            torch.set_num_threads(self.threads)
        torch.manual_seed(self.seed)
        out_path = Path(out_path)
        return out_path, Path(checkpoint) if checkpoint else out_path.with_name(out_path.name + ".ckpt")


class TrainingLoop:
    """Step counting, shuffling, schedule, validation, checkpoints and the time limit of one run.

    Args:
        cfg: the run's options (``epochs``, ``batch_size``, ``seed``, ``max_minutes``, ``val_every``,
            ``checkpoint_every``).
        num_samples: samples per epoch; an epoch is ``num_samples // batch_size`` steps.
        checkpoint: the checkpoint path (for :meth:`resume` and the log).
        log: where the log lines go; progress: a tqdm bar (when tqdm is installed).
    """

    def __init__(self, cfg: RunOptions, num_samples: int, checkpoint: Path, *,
                 log: Callable[[str], None] = print, progress: bool = False):
        self.cfg, self.num_samples, self.checkpoint, self.log, self.progress = cfg, num_samples, checkpoint, log, progress
        self.steps_per_epoch = num_samples // cfg.batch_size
        self.total_steps = math.ceil(cfg.epochs * self.steps_per_epoch)
        self.step, self.elapsed0 = 0, 0.0
        self.history: list[dict] = []
        self.stopped = "finished"
        self._t_start = time.perf_counter()

    def resume(self, load: Callable[[Path], dict]) -> dict:
        """Restore the trainer's state with ``load(checkpoint) -> header`` and the loop's position
        and history from that header; returns the header."""
        if not self.checkpoint.is_file():
            raise InputError(f"--resume: no checkpoint at {self.checkpoint}")
        h = load(self.checkpoint)
        self.step, self.elapsed0 = int(h["position"]["step"]), float(h["position"]["elapsed_s"])
        self.history = h["info"].get("history", [])
        self.log(f"resumed from {self.checkpoint} at step {self.step} ({self.step / self.steps_per_epoch:.2f} epochs, "
                 f"{self.elapsed0 / 60:.1f} min)")
        return h

    def elapsed(self) -> float:
        """Training seconds, including the runs this one resumed."""
        return self.elapsed0 + time.perf_counter() - self._t_start

    def position(self) -> dict:
        """The checkpoint header's ``position``."""
        return {"step": self.step, "elapsed_s": self.elapsed()}

    def run(self, train_step: Callable[[int, torch.Tensor], dict[str, float]], *,
            optimizers: Sequence[torch.optim.Optimizer], lr_at: Callable[[int], float],
            validate: Callable[[], dict] | None, save_checkpoint: Callable[[], None],
            lr_digits: int | None = None) -> str:
        """Run to ``epochs`` or the time limit; returns (and keeps in :attr:`stopped`) why it stopped.

        ``train_step(step, indices)`` makes one update on the samples ``indices (batch_size,)`` and
        returns its losses (floats), averaged between log lines; it raises on divergence.
        ``lr_at(step)`` is set on every param group of ``optimizers`` before each step; the log line
        shows the last step's (rounded to ``lr_digits`` when given).  ``validate()`` (None: no
        validation set) adds its numbers to each log line; ``save_checkpoint()`` writes the state (:meth:`position`,
        :attr:`history`) and is called at the end too.
        """
        cfg, spe, B = self.cfg, self.steps_per_epoch, self.cfg.batch_size
        self._t_start = time.perf_counter()
        bar = self._bar()
        acc: dict[str, float] = {}
        n = 0
        perm_epoch, perm = -1, torch.empty(0, dtype=torch.long)          # set on the first step (epoch 0)
        while self.step < self.total_steps:
            epoch = self.step // spe
            if epoch != perm_epoch:
                g = torch.Generator().manual_seed(cfg.seed * 100003 + epoch)
                perm, perm_epoch = torch.randperm(self.num_samples, generator=g), epoch
            for opt in optimizers:
                for grp in opt.param_groups:
                    grp["lr"] = lr_at(self.step)
            i = self.step % spe
            for k, v in train_step(self.step, perm[i * B:(i + 1) * B]).items():
                acc[k] = acc.get(k, 0.0) + v
            n += 1
            self.step += 1
            if bar is not None:
                bar.update(1)
            timeout = cfg.max_minutes is not None and self.elapsed() >= cfg.max_minutes * 60
            if self.step % cfg.val_every == 0 or self.step == self.total_steps or timeout:
                lr = lr_at(self.step - 1)
                rec = {"step": self.step, "epoch": round(self.step / spe, 3),
                       "lr": lr if lr_digits is None else round(lr, lr_digits),
                       "elapsed_min": round(self.elapsed() / 60, 2),
                       **{k: round(v / max(n, 1), 5) for k, v in acc.items()}, **(validate() if validate else {})}
                self.history.append(rec)
                acc, n = {}, 0
                msg = " ".join(f"{k}={v}" for k, v in rec.items())
                if bar is not None:
                    bar.write(msg)
                if bar is None or self.log is not print:
                    self.log(msg)
            if self.step % cfg.checkpoint_every == 0 or timeout:
                save_checkpoint()
            if timeout:
                self.stopped = f"stopped at the time limit ({cfg.max_minutes} min)"
                break
        if bar is not None:
            bar.close()
        save_checkpoint()
        return self.stopped

    def summary(self, train: dict) -> dict:
        """The model header's training facts every trainer records; ``train`` = its config as a dict."""
        return {"train": train, "steps": self.step, "epochs": round(self.step / self.steps_per_epoch, 3),
                "train_minutes": round(self.elapsed() / 60, 2), "history": self.history[-50:],
                "stopped": self.stopped, "torch_threads": torch.get_num_threads()}

    def wrote(self, out_path) -> None:
        """The last log line: the model file written."""
        self.log(f"wrote {out_path} ({self.stopped}; {self.step} steps, {self.elapsed() / 60:.1f} min)")

    def _bar(self):
        if not self.progress:
            return None
        try:
            from tqdm import tqdm
        except ImportError:
            return None
        return tqdm(total=self.total_steps, initial=self.step, unit="step", dynamic_ncols=True, mininterval=2.0)
