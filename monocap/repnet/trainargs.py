"""The command line every ``monocap train`` trainer shares (RepNet, :mod:`monocap.repnet.cli`; the
supervised baseline, :mod:`monocap.supervised.cli`): the common flags, each trainer with its own
defaults, the output check, the log and the closing summary line."""
from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..cliargs import check_output, count, non_negative_count, number, positive
from ..errors import InputError

__all__ = ["H36M_LICENCE", "add_train_arguments", "check_train_output", "eval_joints", "last_line", "subjects",
           "train_log"]

H36M_LICENCE = "Human3.6M: research-only, non-commercial (vision.imar.ro/human3.6m)"


def add_train_arguments(p, data=None, *, h36m_required: bool, epochs: float, epochs_help: str, batch_size: int,
                        lr: float, threads: int | None) -> None:
    """Add the common training flags to the parser ``p`` (the data flags to ``data``, a group of
    ``p``, when given) with the trainer's defaults; ``threads`` None = torch's own."""
    data = p if data is None else data
    data.add_argument("--h36m", required=h36m_required,
                      help="folder with the VideoPose3D Human3.6M files (train subjects only are read)")
    data.add_argument("--input-2d", choices=["sh", "gt"], default="sh",
                      help="with --h36m: Stacked-Hourglass detections or ground-truth projections")
    data.add_argument("--subjects", default="S1,S5,S6,S7,S8", help="with --h36m: training subjects (S9/S11 are refused)")
    p.add_argument("-o", "--output", required=True, help="model file (.safetensors, written atomically)")
    p.add_argument("--resume", action="store_true", help="continue from OUTPUT.ckpt")
    p.add_argument("--epochs", type=positive, default=epochs, help=epochs_help)
    p.add_argument("--max-minutes", type=positive, help="stop (and save) after this much training time")
    p.add_argument("--batch-size", type=number(int, lo=2), default=batch_size)
    p.add_argument("--lr", type=positive, default=lr)
    p.add_argument("--seed", type=non_negative_count, default=0)
    p.add_argument("--threads", type=count, default=threads,
                   help="torch CPU threads" + (" (default: torch's)" if threads is None else ""))
    p.add_argument("--val-every", type=count, default=1000, help="steps between validation lines in the log")
    p.add_argument("--checkpoint-every", type=count, default=2000, help="steps between checkpoints")
    p.add_argument("--float32", action="store_true", help="store float32 weights (default float16)")
    p.add_argument("--log", help="also append the log lines to this file")


def check_train_output(args) -> Path:
    """``args.output`` as a path, refused when it exists (unless ``--resume``) or cannot be written."""
    out = Path(args.output)
    if not (out.exists() and args.resume):
        check_output(args.output)
    if out.exists() and not args.resume:
        raise InputError(f"{out} exists; choose another name or pass --resume to continue its checkpoint "
                         f"(models are never overwritten)")
    return out


def train_log(path: str | None, stream=None) -> Callable[[str], None]:
    """A log function: each line to ``stream`` (default stdout) and, with ``path``, appended there."""
    def log(msg: str) -> None:
        print(msg, file=stream or sys.stdout, flush=True)
        if path:
            with open(path, "a") as f:
                f.write(msg + "\n")
    return log


def subjects(args) -> tuple[str, ...]:
    """``--subjects`` as a tuple of names."""
    return tuple(s.strip() for s in args.subjects.split(",") if s.strip())


def eval_joints(skeleton, ignored_joints) -> np.ndarray:
    """The joints validation scores: those the training data has."""
    return np.array([j for j in range(skeleton.num_joints) if skeleton.joints[j] not in ignored_joints])


def last_line(summary: dict, keys: tuple[str, ...]) -> str:
    """The closing JSON line: ``keys`` of the last validation record."""
    last = summary["history"][-1] if summary["history"] else {}
    return json.dumps({k: last.get(k) for k in keys})
