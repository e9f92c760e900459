"""``monocap train repnet``: argument parsing and the data assembly for :func:`train_repnet`."""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from ..cliargs import count, fraction, non_negative, non_negative_count, positive
from ..errors import InputError
from .trainargs import H36M_LICENCE, add_train_arguments, check_train_output, eval_joints, last_line, subjects, train_log

__all__ = ["add_train_parser", "cmd_train"]

#: ``--select`` choices: the validation keys whose mean picks the model (none: the last generator).
SELECT = {"last": (), "val": ("val_pa_mpjpe_mm",), "held-out": ("val_held_out_pa_mpjpe_mm",),
          "both": ("val_pa_mpjpe_mm", "val_held_out_pa_mpjpe_mm")}


def add_train_parser(sub) -> None:
    p = sub.add_parser("train", help="train a model (RepNet, thesis Ch. 5; needs torch)")
    tsub = p.add_subparsers(dest="train_command", required=True)
    # its own parser (monocap.supervised.cli.build_parser) takes the arguments: see cli.main
    tsub.add_parser("supervised", add_help=False,
                    help="supervised baseline (Martinez et al. 2017) on paired Human3.6M data; "
                         "`monocap train supervised --help` for its options")
    q = tsub.add_parser("repnet", help="weakly supervised RepNet training (WGAN-GP, unpaired 2D and 3D)",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    src = q.add_argument_group("data (either --h36m, or --data-3d with --data-2d)")
    add_train_arguments(q, src, h36m_required=False, epochs=20.0, epochs_help="passes over the 2D poses",
                        batch_size=32, lr=1e-4, threads=None)
    src.add_argument("--data-3d", nargs="+", help="3D poses: BVH or monocap .npz files with poses_3d (h36m17 or "
                     "convertible)")
    src.add_argument("--data-2d", nargs="+", help="monocap .npz files with keypoints_2d (+ confidence)")
    src.add_argument("--extra-3d", nargs="+", metavar="FILE",
                     help="more 3D poses for the critic only, with either source (e.g. CMU MoCap walks; "
                          "BVH or monocap .npz with poses_3d)")
    src.add_argument("--extra-3d-views", type=non_negative_count, default=0, metavar="N",
                     help="also give the generator the 2D of every --extra-3d sequence seen through N random camera "
                          "paths (PROTOCOLS.md; weak and perspective in turn; the joints the training 2D lacks "
                          "marked missing), unpaired like the rest: the weak supervision needs 2D of the poses "
                          "people photograph, not their 3D")
    src.add_argument("--extra-3d-views-noise", type=non_negative, default=0.0, metavar="PX",
                     help="std of Gaussian noise (px, on a 200 px tall person) added to the --extra-3d-views 2D")
    src.add_argument("--val-3d", nargs="+", metavar="FILE",
                     help="3D poses of people kept out of training (BVH or monocap .npz with poses_3d): seen through "
                          "random cameras (PROTOCOLS.md, seeds 0-2) they are a second validation set, "
                          "val_held_out_pa_mpjpe_mm in the log, that --select can choose the model on")
    src.add_argument("--bvh-fps", type=positive, default=30.0,
                     help="rate BVH files of --data-3d, --extra-3d and --val-3d are resampled to "
                          "(each 3D pose is used once)")
    q.add_argument("--select", choices=list(SELECT), default="last",
                   help="which generator the model file holds: the last one, or the one of the validation step "
                        "with the lowest PA-MPJPE on the training data's validation frames (val), on --val-3d "
                        "(held-out) or the mean of both (both)")
    q.add_argument("--ema-half-life", type=non_negative, default=0.0, metavar="STEPS",
                   help="keep an exponential moving average of the generator's weights with this half-life in "
                        "steps, and validate, select and write it instead of the raw generator (0 = off)")
    q.add_argument("--lr-decay-epochs", default="5,10,15", help="divide the learning rate by 10 after these epochs")
    q.add_argument("--critic-steps", type=count, default=1, help="critic updates per generator update")
    q.add_argument("--no-kcs", action="store_true", help="critic without the KCS path (thesis ablation)")
    q.add_argument("--architecture", choices=["released", "thesis"], default="released",
                   help="shared residual block (author's code) or separate branches (thesis text)")
    q.add_argument("--kcs-hidden", type=count, default=100, help="width of the layers after the KCS layer")
    q.add_argument("--pose-scale", type=positive, default=1.0, help="3D poses enter the networks in metres x this")
    q.add_argument("--norm", choices=["l1", "fro"], default="l1", help="loss norm: released code's L1 or the "
                   "thesis's Frobenius norm")
    q.add_argument("--joint-weights", choices=["released", "uniform"], default="released",
                   help="2D-loss weights: 0.1 for Neck/Nose and Head (released code) or uniform")
    q.add_argument("--dropout", type=fraction, default=0.2, help="fraction of 2D samples with random joints dropped")
    q.add_argument("--upright", action="store_true",
                   help="turn each 2D input upright (torso up) before the network and the camera back after: "
                        "exact invariance to in-plane rotation of the image")
    q.add_argument("--mirror", action="store_true",
                   help="mirror half of every 2D and 3D batch left-right (data augmentation)")
    q.add_argument("--w-sym", type=non_negative, default=0.0,
                   help="weight of a generator loss on left/right bone-length differences (0 = the thesis's losses)")
    q.add_argument("--input-noise", type=non_negative, default=0.0, metavar="SD",
                   help="Gaussian noise on the generator's 2D input, std drawn per pose from [0, SD] in units of the "
                        "normalised 2D (a standing person is about 5 tall); the reprojection loss keeps the 2D as "
                        "given (0 = off)")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")


def _read_3d(files, fps: float | None) -> list[np.ndarray]:
    """h36m17 3D poses of each of ``files`` (BVH or monocap npz, :func:`monocap.io.poses3d.read_poses_3d`)."""
    from ..io.poses3d import read_poses_3d
    from ..skeleton import get_skeleton
    sk = get_skeleton("h36m17")
    return [read_poses_3d(f, sk, fps) for f in files]


def _npz_training_set(files_3d, files_2d, seed, upright=False, extra_3d=(), bvh_fps=None):
    from ..io.npz import load_observations
    from ..skeleton import get_skeleton
    from .data import make_training_set
    sk = get_skeleton("h36m17")
    P = _read_3d(files_3d, bvh_fps) + list(extra_3d)
    obs = [load_observations(f).converted(sk) for f in files_2d]
    W = np.concatenate([o.keypoints_2d for o in obs])
    V = np.concatenate([o.confidence for o in obs])
    return make_training_set(np.concatenate(P), W, V, sk, seed=seed, upright=upright,
                             description=f"{len(files_3d)} 3D file(s), {len(files_2d)} 2D file(s)")


def cmd_train(args) -> int:
    try:
        import torch  # noqa: F401
    except ImportError:
        raise InputError("RepNet training needs PyTorch: pip install torch==2.13.0") from None
    from ..skeleton import get_joint_map, get_skeleton
    from .data import h36m_training_set
    from .model import RepNetConfig
    from .train import TrainConfig, train_repnet

    out = check_train_output(args)
    t0 = time.perf_counter()
    extra = _read_3d(args.extra_3d or (), args.bvh_fps)
    if args.extra_3d_views and not extra:
        raise InputError("--extra-3d-views needs --extra-3d (the 3D poses whose views the generator sees)")
    if args.extra_3d_views and not args.h36m:
        raise InputError("--extra-3d-views works with --h36m (with --data-2d, give the 2D you want as files)")
    if args.h36m:
        subj = subjects(args)
        views = None
        if args.extra_3d_views:
            from .data import simulated_pairs
            # the joints the Human3.6M 2D lacks: those SH detections (mpii16) do not have; none for GT
            miss = get_joint_map("mpii16", "h36m17").missing if args.input_2d == "sh" else ()
            views = simulated_pairs(extra, get_skeleton("h36m17"), missing_joints=miss,
                                    seeds=range(1000, 1000 + args.extra_3d_views),
                                    projections=("weak", "perspective"),
                                    noise_px=args.extra_3d_views_noise)[:2]
        ts = h36m_training_set(args.h36m, subj, args.input_2d, seed=args.seed, upright=args.upright,
                               extra_3d=extra, extra_2d=views)
        data_info = {"dataset": "Human3.6M", "subjects": list(subj), "input_2d": args.input_2d,
                     "licence": H36M_LICENCE}
    elif args.data_3d and args.data_2d:
        ts = _npz_training_set(args.data_3d, args.data_2d, args.seed, args.upright, extra, args.bvh_fps)
        data_info = {"dataset": "files", "data_3d": [Path(f).name for f in args.data_3d],
                     "data_2d": [Path(f).name for f in args.data_2d]}
    else:
        raise InputError("give --h36m DIR, or both --data-3d and --data-2d")
    if extra:
        data_info["extra_3d"] = [Path(f).name for f in args.extra_3d]
        data_info["extra_3d_poses"] = int(sum(len(p) for p in extra))
        if args.extra_3d_views:
            data_info["extra_3d_views"] = args.extra_3d_views
            data_info["extra_3d_views_noise_px"] = args.extra_3d_views_noise
    held_out = None
    if args.val_3d:
        from .data import simulated_pairs, validation_set
        shared = set(map(str, args.val_3d)) & set(map(str, [*(args.extra_3d or ()), *(args.data_3d or ())]))
        if shared:
            raise InputError(f"--val-3d {sorted(shared)[0]} is also a training file; held-out poses must be "
                             f"kept out of --data-3d and --extra-3d")
        pairs = simulated_pairs(_read_3d(args.val_3d, args.bvh_fps), get_skeleton("h36m17"),
                                missing_joints=ts.ignored_joints)
        held_out = validation_set(*pairs, get_skeleton("h36m17"), seed=args.seed, upright=args.upright)
        data_info["val_3d"] = [Path(f).name for f in args.val_3d]
    if extra or held_out is not None:
        data_info["bvh_fps"] = args.bvh_fps
    if "val_held_out_pa_mpjpe_mm" in SELECT[args.select] and held_out is None:
        raise InputError(f"--select {args.select} needs --val-3d")
    log = train_log(args.log, sys.stdout if args.no_progress else sys.stderr)
    log(f"data: {ts.description}; ignored joints {list(ts.ignored_joints)} ({time.perf_counter() - t0:.1f} s)")
    sk = get_skeleton("h36m17")
    mcfg = RepNetConfig(num_joints=sk.num_joints, architecture=args.architecture, kcs=not args.no_kcs,
                        kcs_hidden=args.kcs_hidden, pose_scale=args.pose_scale,
                        upright=args.upright)
    decay = tuple(float(x) for x in args.lr_decay_epochs.split(",") if x.strip())
    tcfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, lr_decay_epochs=decay,
                       critic_steps=args.critic_steps, norm=args.norm, joint_weights=args.joint_weights,
                       dropout=args.dropout, w_sym=args.w_sym, mirror=args.mirror, input_noise=args.input_noise, seed=args.seed, max_minutes=args.max_minutes, val_every=args.val_every,
                       checkpoint_every=args.checkpoint_every, threads=args.threads, half=not args.float32,
                       select=SELECT[args.select], ema_half_life=args.ema_half_life)
    info = {"data": data_info, "command": "monocap " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
            "torch": __import__("torch").__version__}
    summary = train_repnet(ts.poses_3d, ts.keypoints_2d, ts.visible, sk, out, model_cfg=mcfg, cfg=tcfg,
                           resume=args.resume, validation=ts.validation,
                           extra_validation=None if held_out is None else {"held_out": held_out}, eval_joints=eval_joints(sk, ts.ignored_joints),
                           ignored_joints=ts.ignored_joints, info=info, log=log, progress=not args.no_progress,
                           output_scale=ts.output_scale)
    log(last_line(summary, ("step", "epoch", "val_pa_mpjpe_mm", "val_symmetry_mm", "val_held_out_pa_mpjpe_mm")))
    return 0
