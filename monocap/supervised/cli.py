"""``monocap train supervised``: train the supervised baseline on paired Human3.6M data, with the
training flags every ``monocap train`` trainer shares (:mod:`monocap.repnet.trainargs`).

    monocap train supervised --h36m ../shared/data/h36m -o supervised.safetensors --max-minutes 35
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time

from ..cliargs import OneLineParser, count, fraction, non_negative, non_negative_count, number
from ..errors import InputError
from ..repnet.trainargs import (H36M_LICENCE, add_train_arguments, check_train_output, eval_joints, last_line,
                                subjects, train_log)

__all__ = ["build_parser", "main"]


def build_parser(prog: str = "monocap train supervised", add_help: bool = True) -> argparse.ArgumentParser:
    """The arguments of the training command.  For a ``monocap train supervised`` subcommand:
    ``tsub.add_parser("supervised", parents=[build_parser(add_help=False)], ...)``, then :func:`main`'s body."""
    p = OneLineParser(prog=prog, description="train the supervised 2D->3D baseline (Martinez et al. "
                      "2017) on paired Human3.6M data", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                      add_help=add_help)
    add_train_arguments(p, h36m_required=True, epochs=200.0, epochs_help="passes over the training pairs",
                        batch_size=64, lr=1e-3, threads=1)
    p.add_argument("--val-sequences", type=non_negative_count, default=4, help="training-subject sequences held out for the log")
    p.add_argument("--lr-decay-rate", type=number(float, lo=0, hi=1, lo_open=True), default=0.96)
    p.add_argument("--lr-decay-steps", type=count, default=100000, help="lr * rate ** (step / this)")
    p.add_argument("--max-norm", type=non_negative, default=0.0, help="max L2 norm of each weight row (0 = off)")
    p.add_argument("--hidden", type=count, default=1024)
    p.add_argument("--blocks", type=non_negative_count, default=2)
    p.add_argument("--dropout", type=fraction, default=0.5)
    p.add_argument("--upright", action="store_true", help="turn every 2D input (and its 3D) upright: exact invariance "
                   "to in-plane rotation of the image")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        import torch
    except ImportError:
        raise InputError("supervised training needs PyTorch: pip install torch==2.13.0") from None
    from ..skeleton import get_skeleton
    from .data import h36m_paired_set
    from .model import SupervisedConfig
    from .train import SupervisedTrainConfig, train_supervised
    out = check_train_output(args)
    log = train_log(args.log)
    t0 = time.perf_counter()
    subj = subjects(args)
    ps = h36m_paired_set(args.h36m, subj, args.input_2d, n_val_sequences=args.val_sequences, seed=args.seed,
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
    info = {"data": {"dataset": "Human3.6M", "subjects": list(subj), "input_2d": args.input_2d, "paired": True,
                     "val_sequences": list(ps.val_sequences), "licence": H36M_LICENCE},
            "command": "monocap train supervised " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:])),
            "torch": torch.__version__,
            "recipe": "Martinez et al. 2017 (linear, residual blocks of [linear, BN, ReLU, dropout] x2, linear)"}
    summary = train_supervised(ps.keypoints_2d, ps.visible, ps.poses_3d, sk, out, model_cfg=mcfg, cfg=tcfg,
                               resume=args.resume, validation=ps.validation, eval_joints=eval_joints(sk, ps.ignored_joints),
                               ignored_joints=ps.ignored_joints, info=info, log=log)
    log(last_line(summary, ("step", "epoch", "val_mpjpe_mm", "val_pa_mpjpe_mm")))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
