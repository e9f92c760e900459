"""Per-frame RepNet vs temporally refined RepNet (:mod:`monocap.refine`) on Human3.6M.

Stacked-Hourglass 2D of every (sequence, camera) of the chosen subjects (default S9/S11, all actions,
4 cameras, the 10 Hz copy), lifted by the shipped RepNet model frame by frame, then refined over
each sequence.  Metrics on the 16 evaluation joints (all h36m17 but Spine): PA-MPJPE (mm, proper
rotations), bone-length std over a sequence (mm, per-frame scale normalised, mean over bones),
mean acceleration error (mm / frame^2, camera frame, root-relative, poses scaled per sequence to
the ground truth's mean bone length since weak perspective leaves the size open), and the share of
depth-mirrored frames.  Weights were chosen on S1 (``--subjects S1``), never on S9/S11.

    monocap bench refine [--subjects S9,S11] [--quick] [--workers N]
"""
from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, count
from ..metrics import acceleration_error, pa_mpjpe
from ..skeleton import bone_lengths
from ..skeleton import get_skeleton
from .common import machine_line, parallel_map, print_table, require_data

_TRAIN = ("S1", "S5", "S6", "S7", "S8")


def _task(item):
    import torch
    torch.set_num_threads(1)
    from ..methods import reconstruct_repnet
    from ..refine import RefineConfig, refine_sequence
    name, W, m, G, cfg, model = item
    sk = get_skeleton("h36m17")
    ej = np.array([j for j, n in enumerate(sk.joints) if n != "Spine"])
    rec = reconstruct_repnet(W, sk, m, model=model)
    t0 = time.perf_counter()
    ref = refine_sequence(W, sk, rec, m, RefineConfig(**cfg))
    dt = time.perf_counter() - t0
    G = G - G[:, :1]
    gl = bone_lengths(G, sk).sum(-1).mean()
    out = {"name": name, "frames": len(W), "refine_s": dt, "mirrored": ref.diagnostics["mirrored_frames"]}
    for label, X in (("per-frame", rec.poses_camera), ("refined", ref.poses_3d)):
        X = X - X[:, :1]
        X = X * (gl / bone_lengths(X, sk).sum(-1).mean())
        L = bone_lengths(X[:, ej], _eval_skeleton(sk, ej))
        out[label] = {"pa": float(pa_mpjpe(X[:, ej], G[:, ej]).mean()),
                      "bone_std": float((L.std(0)).mean() * 1000),
                      "accel": float(acceleration_error(X[:, ej], G[:, ej]).mean()) if len(X) > 2 else float("nan")}
    return out


def _eval_skeleton(sk, ej):
    """h36m17 without Spine: Thorax hangs from the pelvis (the SH joint set)."""
    from ..skeleton import Skeleton
    names = [sk.joints[j] for j in ej]
    parents = []
    for j in ej:
        p = sk.parents[j]
        while p >= 0 and p not in ej:
            p = sk.parents[p]
        parents.append(-1 if p < 0 else names.index(sk.joints[p]))
    return Skeleton(name="h36m16", joints=tuple(names), parents=tuple(parents))


def run(argv: list[str] | None = None) -> int:
    from ..refine import RefineConfig
    from ..repnet.data import h36m_split
    ap = OneLineParser(prog="monocap bench refine", description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", default="S9,S11")
    ap.add_argument("--actions", help="comma list of actions (default all)")
    ap.add_argument("--quick", action="store_true", help="S9 Walking/Directions/Posing/Photo only")
    ap.add_argument("--workers", type=count, default=None)
    ap.add_argument("--model", help="lifter model file (default: the shipped RepNet; e.g. the shipped supervised "
                    "baseline, monocap/models/supervised_h36m_sh.safetensors)")
    for k, v in RefineConfig().__dict__.items():
        ap.add_argument("--" + k.replace("_", "-"), type=type(v) if not isinstance(v, bool) else int, default=v)
    args = ap.parse_args(argv)
    cfg = {k: (bool(getattr(args, k)) if isinstance(v, bool) else getattr(args, k))
           for k, v in RefineConfig().__dict__.items()}
    subjects = ["S9"] if args.quick else [s.strip() for s in args.subjects.split(",")]
    actions = ["Walking", "Directions", "Posing", "Photo"] if args.quick else (
        [a.strip() for a in args.actions.split(",")] if args.actions else None)
    cmd = "monocap bench refine " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[3:]))
    print(f"# monocap bench refine\n\ncommand: `{cmd.strip()}`  \n{machine_line()}  \nconfig: {cfg}\n")
    if set(subjects) & {"S9", "S11"} and not set(subjects) <= {"S9", "S11"}:
        raise SystemExit("mix of training and test subjects; tune on S1 (etc.), report on S9,S11")
    sp = h36m_split(require_data("h36m"), subjects, actions)
    items = [(f"{s}/{a}/cam{c}", W.astype(np.float64), mk.astype(np.float64), G.astype(np.float64), cfg, args.model)
             for (s, a, c), W, mk, G in zip(sp.names, sp.sh_2d, sp.sh_mask, sp.poses_cam)]
    t0 = time.perf_counter()
    res = parallel_map(_task, items, args.workers, progress="refine bench")
    wall = time.perf_counter() - t0
    n = np.array([r["frames"] for r in res], dtype=float)
    rows = []
    for label in ("per-frame", "refined"):
        rows.append([f"{'RepNet' if not args.model else Path(args.model).stem} {label}"] + [float(np.average([r[label][k] for r in res], weights=n))
                                            for k in ("pa", "bone_std", "accel")])
    print_table(f"Human3.6M {','.join(subjects)} SH 2D: {len(res)} sequence-camera pairs, {int(n.sum())} frames "
                f"(frame-weighted means)", ["method", "PA-MPJPE mm", "bone-length std mm", "accel. error mm/f^2"],
                rows)
    mir = sum(r["mirrored"] for r in res)
    print(f"frames depth-mirrored by the Viterbi pass: {mir} of {int(n.sum())} ({100 * mir / n.sum():.1f} %)  \n"
          f"refinement time: {sum(r['refine_s'] for r in res):.1f} s in all ({n.sum() / sum(r['refine_s'] for r in res):.0f}"
          f" frames/s, one thread); wall {wall:.0f} s")
    return 0
