"""Per-frame RepNet vs temporally refined RepNet (:mod:`monocap.refine`) and the temporal filters
(:mod:`monocap.filters`) on Human3.6M.

Stacked-Hourglass 2D of every (sequence, camera) of the chosen subjects (default S9/S11, all actions,
4 cameras, the 10 Hz copy), lifted by the shipped RepNet model frame by frame, then refined over
each sequence.  Metrics on the 16 evaluation joints (all h36m17 but Spine): PA-MPJPE (mm, proper
rotations), bone-length std over a sequence (mm, per-frame scale normalised, mean over bones),
mean acceleration error (mm / frame^2, camera frame, root-relative, poses scaled per sequence to
the ground truth's mean bone length since weak perspective leaves the size open: the mean over
frames and joints of ``|| a_pred - a_gt ||`` with ``a_t = X_{t+1} - 2 X_t + X_{t-1}``, as in
VideoPose3D and VIBE), and the share of depth-mirrored frames.  Weights were chosen on S1
(``--subjects S1``), never on S9/S11.

``--filters`` adds, on the same frames, every filter of :mod:`monocap.filters` in three places:
on the per-frame 3D, on the refined 3D, and on the 2D before the per-frame lift.  Each filter's
parameters are first chosen on training subjects (``--tune-subjects``, default S1,S5,S6,S7,S8,
camera ``--tune-cameras 0``) as the grid point of lowest frame-weighted PA-MPJPE, printed, and then
used unchanged on the test subjects.  Deterministic (no random numbers).

    monocap bench refine [--subjects S9,S11] [--quick] [--workers N] [--filters]
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, count
from ..metrics import acceleration_error, pa_mpjpe
from ..skeleton import bone_lengths
from ..skeleton import get_skeleton
from .common import command_line, parallel_map, print_preamble, print_table, require_data

_TRAIN = ("S1", "S5", "S6", "S7", "S8")
_FPS = 10.0          # the shared Human3.6M copy is subsampled to 10 Hz
#: the tuning grids (frames and Hz at 10 Hz; one-euro's d_cutoff stays at the paper's 1 Hz); the 2D grid is
#: coarser because every one of its points lifts the whole tuning set again
_GRIDS: dict[str, list[dict[str, float]]] = {
    "one-euro": [{"cutoff": c, "beta": b, "d_cutoff": 1.0} for c in (0.5, 1.0, 2.0, 3.0, 4.0)
                 for b in (0.0, 0.3, 1.0, 3.0, 10.0)],
    "savgol": [{"window": w, "order": o} for w in (3, 5, 7, 9, 11, 15, 19) for o in (1, 2, 3) if o < w],
    "butterworth": [{"cutoff": c, "order": o} for c in (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0) for o in (2, 4)],
    "gaussian": [{"sigma": s} for s in (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)],
}
_GRIDS_2D: dict[str, list[dict[str, float]]] = {
    "one-euro": [{"cutoff": c, "beta": b, "d_cutoff": 1.0} for c in (1.0, 2.0, 4.0) for b in (0.0, 10.0)],
    "savgol": [{"window": w, "order": o} for w, o in ((5, 1), (9, 2), (9, 3), (13, 3))],
    "butterworth": [{"cutoff": c, "order": 2} for c in (1.0, 1.5, 2.0, 3.0)],
    "gaussian": [{"sigma": s} for s in (0.75, 1.0, 1.5, 2.0)],
}
#: where a filter acts: the per-frame 3D, the refined 3D, the 2D before the per-frame lift
_PLACES = ("3d per-frame", "3d refined", "2d")


def _metrics(X, G, gl, sk, ej) -> dict:
    """PA-MPJPE, bone-length std and acceleration error of ``X`` against ``G`` (root-relative,
    ``gl`` = the ground truth's mean summed bone length)."""
    X = X - X[:, :1]
    X = X * (gl / bone_lengths(X, sk).sum(-1).mean())
    L = bone_lengths(X[:, ej], _eval_skeleton(sk, ej))
    return {"pa": float(pa_mpjpe(X[:, ej], G[:, ej]).mean()),
            "bone_std": float((L.std(0)).mean() * 1000),
            "accel": float(acceleration_error(X[:, ej], G[:, ej]).mean()) if len(X) > 2 else float("nan")}


def _task(item):
    import torch
    from threadpoolctl import threadpool_limits
    torch.set_num_threads(1)
    # one BLAS thread also with --workers 1 (the pool's workers get it from their environment): the
    # refinement's small matrix products run 8x slower on 2 contended threads than on one
    with threadpool_limits(1):
        return _task_one_thread(item)


def _task_one_thread(item):
    from ..filters import FilterSpec, filter_sequence
    from ..lifters import reconstruct_repnet
    from ..refine import RefineConfig, refine_sequence
    name, W, m, G, cfg, model, filt = item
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
        out[label] = _metrics(X, G, gl, sk, ej)
    if filt == "arrays":            # tuning: the caller filters and scores
        out["arrays"] = {"per-frame": rec.poses_camera - rec.poses_camera[:, :1], "refined": ref.poses_3d,
                         "G": G, "gl": gl, "W": W, "m": m}
    elif filt:                      # testing: {label: (place, filter, params)}
        for label, (place, fname, params) in filt.items():
            spec = FilterSpec(fname, "2d" if place == "2d" else "3d", params)
            if place == "2d":
                X = reconstruct_repnet(filter_sequence(W, _FPS, spec, m), sk, m, model=model).poses_camera
            else:
                X = filter_sequence(rec.poses_camera if place == "3d per-frame" else ref.poses_3d, _FPS, spec)
            out[label] = _metrics(X, G, gl, sk, ej)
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


def _weighted(res, key, n):
    return {k: float(np.average([r[key][k] for r in res], weights=n)) for k in ("pa", "bone_std", "accel")}


def _param_text(params: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in params.items())


def _tune(res, model) -> dict:
    """Every filter's grid point of lowest frame-weighted PA-MPJPE in every place, on the tuning
    results ``res`` (with their arrays); prints the table.  Returns ``{(place, filter): params}``."""
    from ..filters import FilterSpec, filter_sequence
    from ..lifters import reconstruct_repnet
    from threadpoolctl import threadpool_limits
    sk = get_skeleton("h36m17")
    ej = np.array([j for j, n in enumerate(sk.joints) if n != "Spine"])
    n = np.array([r["frames"] for r in res], dtype=float)
    arrays = [r["arrays"] for r in res]
    cuts = np.cumsum([0] + [len(a["W"]) for a in arrays])
    chosen, rows = {}, []
    t0 = time.perf_counter()
    with threadpool_limits(1):
        for place in _PLACES:
            base = _weighted(res, "per-frame" if place != "3d refined" else "refined", n)
            rows.append([place, "none", "", base["pa"], base["bone_std"], base["accel"]])
            for fname, grid in (_GRIDS_2D if place == "2d" else _GRIDS).items():
                scores = []
                for params in grid:
                    spec = FilterSpec(fname, "2d" if place == "2d" else "3d", params)
                    if place == "2d":      # one batched lift of every sequence's filtered 2D (the lift is per frame)
                        Wf = np.concatenate([filter_sequence(a["W"], _FPS, spec, a["m"]) for a in arrays])
                        Xall = reconstruct_repnet(Wf, sk, np.concatenate([a["m"] for a in arrays]),
                                                  model=model).poses_camera
                        Xs = [Xall[cuts[i]:cuts[i + 1]] for i in range(len(arrays))]
                    else:
                        key = "per-frame" if place == "3d per-frame" else "refined"
                        Xs = [filter_sequence(a[key], _FPS, spec) for a in arrays]
                    ms = [_metrics(X, a["G"], a["gl"], sk, ej) for X, a in zip(Xs, arrays)]
                    scores.append({k: float(np.average([x[k] for x in ms], weights=n)) for k in ms[0]})
                best = int(np.argmin([s["pa"] for s in scores]))
                chosen[(place, fname)] = grid[best]
                s = scores[best]
                rows.append([place, fname, _param_text(grid[best]), s["pa"], s["bone_std"], s["accel"]])
    print_table(f"filter parameters chosen on the tuning subjects: {len(res)} sequence-camera pairs, {int(n.sum())} "
                f"frames; lowest PA-MPJPE over each grid ({sum(len(g) for g in _GRIDS.values())} points per 3D place, "
                f"{sum(len(g) for g in _GRIDS_2D.values())} for 2D; "
                f"{time.perf_counter() - t0:.0f} s)",
                ["filter on", "filter", "parameters (10 Hz)", "PA-MPJPE mm", "bone-length std mm",
                 "accel. error mm/f^2"], rows)
    return chosen


def _split(subjects, actions, cameras, cfg, model, filt):
    from ..repnet.data import h36m_split
    sp = h36m_split(require_data("h36m"), subjects, actions)
    return [(f"{s}/{a}/cam{c}", W.astype(np.float64), mk.astype(np.float64), G.astype(np.float64), cfg, model, filt)
            for (s, a, c), W, mk, G in zip(sp.names, sp.sh_2d, sp.sh_mask, sp.poses_cam)
            if cameras is None or c in cameras]


def build_parser() -> OneLineParser:
    """The options of ``monocap bench refine``."""
    from ..refine import RefineConfig
    ap = OneLineParser(prog="monocap bench refine", description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", default="S9,S11")
    ap.add_argument("--actions", help="comma list of actions (default all)")
    ap.add_argument("--quick", action="store_true", help="S9 Walking/Directions/Posing/Photo only")
    ap.add_argument("--workers", type=count, default=None)
    ap.add_argument("--model", help="lifter model file (default: the shipped RepNet; e.g. the shipped supervised "
                    "baseline, monocap/models/supervised_h36m_sh.safetensors)")
    ap.add_argument("--filters", action="store_true", help="also every filter of monocap.filters, tuned on "
                    "--tune-subjects, in three places (3D per-frame, 3D refined, 2D before lifting)")
    ap.add_argument("--tune-subjects", default=",".join(_TRAIN), help="--filters: training subjects to choose the "
                    "filter parameters on (default S1,S5,S6,S7,S8)")
    ap.add_argument("--tune-cameras", default="0", help="--filters: cameras of the tuning subjects (comma list of "
                    "0-3, default 0)")
    for k, v in RefineConfig().__dict__.items():
        ap.add_argument("--" + k.replace("_", "-"), type=type(v) if not isinstance(v, bool) else int, default=v)
    return ap


def run(argv: list[str] | None = None) -> int:
    from ..refine import RefineConfig
    ap = build_parser()
    args = ap.parse_args(argv)
    cfg = {k: (bool(getattr(args, k)) if isinstance(v, bool) else getattr(args, k))
           for k, v in RefineConfig().__dict__.items()}
    subjects = ["S9"] if args.quick else [s.strip() for s in args.subjects.split(",")]
    actions = ["Walking", "Directions", "Posing", "Photo"] if args.quick else (
        [a.strip() for a in args.actions.split(",")] if args.actions else None)
    cmd = command_line("refine", argv)
    print_preamble("monocap bench refine", cmd, after=[f"config: {cfg}"])
    if set(subjects) & {"S9", "S11"} and not set(subjects) <= {"S9", "S11"}:
        raise SystemExit("mix of training and test subjects; tune on S1 (etc.), report on S9,S11")
    filt = None
    if args.filters:
        tune = [s.strip() for s in args.tune_subjects.split(",")]
        if set(tune) & set(subjects):
            raise SystemExit(f"--tune-subjects {args.tune_subjects} overlap --subjects {','.join(subjects)}: choose "
                             f"the filter parameters on other subjects than those reported")
        try:
            cams = sorted({int(c) for c in args.tune_cameras.split(",")})
        except ValueError:
            raise SystemExit(f"--tune-cameras {args.tune_cameras!r}: a comma list of 0-3") from None
        print(f"seed: none (deterministic); filters tuned on {','.join(tune)} camera(s) {cams}, "
              f"all actions, {_FPS:g} Hz\n")
        t0 = time.perf_counter()
        tres = parallel_map(_task, _split(tune, None, cams, cfg, args.model, "arrays"), args.workers,
                            progress="tuning filters")
        print(f"tuning set lifted and refined in {time.perf_counter() - t0:.0f} s\n")
        chosen = _tune(tres, args.model)
        del tres
        lifter = "RepNet" if not args.model else Path(args.model).stem
        filt = {(f"2D {fname} + {lifter} per-frame" if place == "2d" else
                 f"{lifter} {place.split()[1]} + 3D {fname}"): (place, fname, params)
                for (place, fname), params in chosen.items()}
    items = _split(subjects, actions, None, cfg, args.model, filt)
    t0 = time.perf_counter()
    res = parallel_map(_task, items, args.workers, progress="refine bench")
    wall = time.perf_counter() - t0
    n = np.array([r["frames"] for r in res], dtype=float)
    rows = []
    for label in ("per-frame", "refined"):
        rows.append([f"{'RepNet' if not args.model else Path(args.model).stem} {label}"] + [float(np.average([r[label][k] for r in res], weights=n))
                                            for k in ("pa", "bone_std", "accel")])
    for label, (place, fname, params) in (filt or {}).items():
        s = _weighted(res, label, n)
        rows.append([label, s["pa"], s["bone_std"], s["accel"]])
    print_table(f"Human3.6M {','.join(subjects)} SH 2D: {len(res)} sequence-camera pairs, {int(n.sum())} frames "
                f"(frame-weighted means)", ["method", "PA-MPJPE mm", "bone-length std mm", "accel. error mm/f^2"],
                rows)
    mir = sum(r["mirrored"] for r in res)
    print(f"frames depth-mirrored by the Viterbi pass: {mir} of {int(n.sum())} ({100 * mir / n.sum():.1f} %)  \n"
          f"refinement time: {sum(r['refine_s'] for r in res):.1f} s in all ({n.sum() / sum(r['refine_s'] for r in res):.0f}"
          f" frames/s, one thread); wall {wall:.0f} s")
    return 0
