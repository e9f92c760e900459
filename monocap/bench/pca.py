"""``monocap bench pca``: the "4.1" row of thesis Table 4.2 (learned pose bases, Sec. 4.1).

Protocol (../shared/PROTOCOLS.md): CMU walk35 (all 23 subject-35 walks) and jump 13_11 at 30 Hz,
each seen by ``--paths`` simulated weak-perspective camera paths (seeds 0..paths-1).  Bases are
trained leave-one-trial-out on other trials of the same motion class, k = 6 (Fig. 4.8):

* walk35: for each test walk, the other 22 subject-35 walks (``--walk-pool 35``, default) or every
  other CMU walk in cmu/bvh, all subjects (``--walk-pool all``);
* jump 13_11: the other jumps of cmu/positions (train/jumping_2..5, test/jumping_1).

Metric: PA-MPJPE (mm, proper rotations), mean over frames, then over sequences and paths.  The
Human3.6M columns of Table 4.2 need bases trained on Human3.6M and are not reproduced here.
``--sweep`` adds the error against the number of base poses k (Fig. 4.8) and against beta
(Fig. 4.10).
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time

import numpy as np

from ..basis import fit_basis
from ..metrics import pa_mpjpe
from ..methods.pca import reconstruct_pca, reconstruct_pca_periodic
from ..simulate import simulate_observations
from ..skeleton import convert, get_skeleton
from .common import cmu_jump_13_11, cmu_walk35, machine_line, parallel_map, print_table, require_data

#: Thesis Table 4.2 (3D error = PA-MPJPE, mm), row "4.1".
THESIS_41 = {"walk35": 11.22, "jump": 45.49}
COLUMNS = ["walk35", "jump"]
K = 6
CONDITIONS = {"clean": dict(noise_pct=0.0, occlusion=0.0), "10% missing": dict(noise_pct=0.0, occlusion=0.1),
              "noise 5%": dict(noise_pct=5.0, occlusion=0.0)}
METHODS = {
    "4.1 non-periodic, beta=3 (monocap)": lambda W, sk, m, b: reconstruct_pca(W, sk, m, basis=b),
    "4.1 non-periodic, beta=0": lambda W, sk, m, b: reconstruct_pca(W, sk, m, basis=b, beta=0.0),
    "4.1 periodic (monocap)": lambda W, sk, m, b: reconstruct_pca_periodic(W, sk, m, basis=b),
}


def _other_jumps() -> list[np.ndarray]:
    d = require_data("cmu/positions")
    out = []
    for f in sorted(d.glob("*/jumping/*.npz")):
        if f.parent.parent.name == "train" and f.name == "jumping_1.npz":      # 13_11, the test trial
            continue
        z = np.load(f)
        out.append(convert(z["positions"].astype(np.float64)[::4], "cmu38", "h36m17")[0])
    return out


def _other_walks_all() -> dict[str, np.ndarray]:
    from ..io.bvh import read_bvh
    d = require_data("cmu/bvh")
    return {f.stem: read_bvh(f).resample(30.0).convert("h36m17").poses_3d for f in sorted(d.glob("*.bvh"))}


def _task(item):
    seq, basis, view, cond = item
    sk = get_skeleton("h36m17")
    obs = simulate_observations(seq.poses, sk, seed=view, **CONDITIONS[cond])
    out = {"group": seq.group, "name": seq.name, "view": view, "cond": cond, "frames": len(seq.poses)}
    for label, fn in METHODS.items():
        t0 = time.perf_counter()
        r = fn(obs.keypoints_2d, sk, obs.confidence, basis)
        out[label] = (float(pa_mpjpe(r.poses_3d, seq.poses).mean()), time.perf_counter() - t0)
    return out


SWEEP_K = (2, 4, 6, 8, 10)
SWEEP_BETA = (0.0, 0.3, 1.0, 3.0, 10.0, 30.0)


def _sweep_task(item):
    seq, basis, view = item
    sk = get_skeleton("h36m17")
    obs = simulate_observations(seq.poses, sk, seed=view)
    W, m = obs.keypoints_2d, obs.confidence
    err = lambda r: float(pa_mpjpe(r.poses_3d, seq.poses).mean())
    out = {"group": seq.group}
    for k in SWEEP_K:
        out[("non-periodic, beta=3", "k", k)] = err(reconstruct_pca(W, sk, m, basis=basis, k=k))
        out[("periodic", "k", k)] = err(reconstruct_pca_periodic(W, sk, m, basis=basis, k=k))
    for beta in SWEEP_BETA:
        out[("non-periodic, k=6", "beta", beta)] = err(reconstruct_pca(W, sk, m, basis=basis, k=K, beta=beta))
    return out


def sweep(walks, jumps, paths: int, workers) -> None:
    """Fig. 4.8 (number of base poses) and Fig. 4.10 (beta) as tables: every 4th subject-35 walk and
    13_11, seeds 0..paths-1, leave-one-trial-out bases with 10 components truncated to k."""
    sk = get_skeleton("h36m17")
    items = []
    for w in walks[::4]:
        b = fit_basis([x.poses for x in walks if x.name != w.name], sk, max(SWEEP_K))
        items += [(w, b, v) for v in range(paths)]
    bj = fit_basis(_other_jumps(), sk, max(SWEEP_K))
    items += [(s, bj, v) for s in jumps for v in range(paths)]
    res = parallel_map(_sweep_task, items, workers, progress="pca sweep")
    for what, values in (("k", SWEEP_K), ("beta", SWEEP_BETA)):
        labels = sorted({key[0] for r in res for key in r if isinstance(key, tuple) and key[1] == what})
        rows = []
        for label in labels:
            for g in COLUMNS:
                sel = [r for r in res if r["group"] == g]
                rows.append([f"{label}, {g}"] + [float(np.mean([r[(label, what, v)] for r in sel])) for v in values])
        print_table(f"PA-MPJPE (mm) against {what} (walk35: {len(walks[::4])} walks; {paths} paths each)",
                    ["method, column"] + [f"{what}={v:g}" for v in values], rows)


def run(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="monocap bench pca", description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=20, help="simulated camera paths (seeds 0..N-1) per sequence")
    ap.add_argument("--conditions", default="clean", help="comma list of: " + ", ".join(CONDITIONS))
    ap.add_argument("--walk-pool", choices=["35", "all"], default="35",
                    help="walk bases from the other subject-35 walks (default) or every other CMU walk")
    ap.add_argument("--quick", action="store_true", help="3 walks, 2 paths, clean only")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    ap.add_argument("--sweep", action="store_true", help="also PA-MPJPE against k (Fig. 4.8) and beta (Fig. 4.10), "
                    "3 paths")
    args = ap.parse_args(argv)
    conds = [c.strip() for c in args.conditions.split(",") if c.strip()]
    for c in conds:
        if c not in CONDITIONS:
            ap.error(f"unknown condition {c!r}; choose from {', '.join(CONDITIONS)}")
    cmd = "monocap bench pca " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[3:]))
    sk = get_skeleton("h36m17")
    walks = cmu_walk35()
    jump = cmu_jump_13_11()
    paths = args.paths
    test_walks = walks
    if args.quick:
        test_walks, paths, conds = walks[:3], min(paths, 2), ["clean"]
    pool = {w.name: w.poses for w in walks} if args.walk_pool == "35" else _other_walks_all()
    print(f"# monocap bench pca\n\ncommand: `{cmd.strip()}`  \nseeds: camera paths 0..{paths - 1}; "
          f"bases: k={K}, leave-one-trial-out, walk pool {args.walk_pool!r}  \n{machine_line()}\n")
    items = []
    for w in test_walks:
        b = fit_basis([p for n, p in pool.items() if n != w.name], sk, K, sources=[n for n in pool if n != w.name])
        items += [(w, b, v, c) for c in conds for v in range(paths)]
    bj = fit_basis(_other_jumps(), sk, K)
    items += [(s, bj, v, c) for c in conds for s in jump for v in range(paths)]
    t0 = time.perf_counter()
    results = parallel_map(_task, items, args.workers, progress="pca bench")
    wall = time.perf_counter() - t0

    for cond in conds:
        rows = []
        for label in METHODS:
            row = [label]
            for col in COLUMNS:
                sel = [r[label][0] for r in results if r["cond"] == cond and r["group"] == col]
                row.append(float(np.mean(sel)) if sel else float("nan"))
            rows.append(row)
        rows.append(["thesis 4.1 (Table 4.2)"] + [THESIS_41[c] for c in COLUMNS])
        print_table(f"PA-MPJPE (mm), {cond}", ["method"] + COLUMNS, rows)

    rows = []
    sel = [r for r in results if r["cond"] == "clean"] or results
    for label in METHODS:
        dts = np.array([r[label][1] for r in sel])
        frames = np.array([r["frames"] for r in sel])
        rows.append([label, float(dts.mean()), float(frames.sum() / dts.sum())])
    print_table("runtime", ["method", "s per sequence", "frames per s"], rows)
    print(f"mean frames per sequence: {np.mean([r['frames'] for r in results]):.0f}; "
          f"{len(results)} runs in {wall:.0f} s wall\n")
    if args.sweep:
        sweep(walks, jump, min(paths, 3), args.workers)
    return 0
