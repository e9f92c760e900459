"""``monocap bench kcs``: the KCS row of thesis Table 4.2, two trivial baselines, noise/occlusion, scaling.

Protocol (../shared/PROTOCOLS.md): CMU walk35 (all 23 subject-35 walks) and jump 13_11 at 30 Hz,
each seen by ``--paths`` simulated weak-perspective camera paths (seeds 0..paths-1; random
azimuth, elevation U(-10, 30) deg, azimuth drift U(-0.2, 0.2) deg/frame, person 200 px tall);
Human3.6M S9/S11 Walking/Directions/Posing/Photo through their 4 real cameras (full perspective
with distortion).  Metric: PA-MPJPE (mm, proper rotations), mean over frames per sequence, mean
over sequences and paths per column (Human3.6M: mean over subjects, takes and cameras).

Rows: monocap's KCS, the trivial baselines, and the classical prior-free NRSfM baselines of
:mod:`monocap.methods.nrsfm` (Bregler 2000 [10], Akhter 2008/2011 [2], Dai 2012 [17]) beside the
thesis's printed rows for [2] and [26] (Gotardo & Martinez, not reimplemented).  The condition
``large motion`` (not in the default set) checks the baselines' own assumption: the same CMU
sequences with a camera orbiting at ``LARGE_DRIFT_DEG`` deg/frame (>= 180 deg over every
sequence of >= 90 frames; random start azimuth and elevation as in the protocol); it cannot be
run through the fixed Human3.6M cameras, so those columns stay empty there.  ``--methods``
selects rows by label substring to keep a run short.  Below the methods, a reference row on the
simulated CMU columns: every joint at its true depth and at its observed image position (what the
2D noise alone costs a method that takes the 2D as given; 0 on clean input).
"""
from __future__ import annotations

import sys
import time

import numpy as np

from ..cliargs import OneLineParser, count
from ..camera import camera_scale
from ..metrics import pa_mpjpe
from ..methods import reconstruct_kcs, reconstruct_mean_depth, reconstruct_mean_pose
from ..methods.nrsfm import reconstruct_akhter_dct, reconstruct_bregler, reconstruct_dai
from ..simulate import corrupt_keypoints, simulate_observations
from ..skeleton import get_skeleton
from .common import (cmu_jump_13_11, cmu_walk35, command_line, group_mean, h36m_test_sequences, parallel_map,
                     parse_with_conditions, pick, print_preamble, print_runtime, print_table)
from .thesis import TABLE_4_2

#: Thesis Table 4.2 (3D error = PA-MPJPE, mm): KCS, 4.1 and the prior-free baselines [2] (Akhter
#: et al.) and [26] (Gotardo & Martinez).
THESIS_KCS, THESIS_41, THESIS_AKHTER, THESIS_GOTARDO = (TABLE_4_2[k] for k in ("KCS", "4.1", "[2]", "[26]"))
COLUMNS = ["walk35", "jump", "h36m walk", "h36m dir.", "h36m pose", "h36m photo", "h36m mean"]

METHODS = {
    "KCS (monocap)": lambda W, sk, m: reconstruct_kcs(W, sk, m),
    "KCS literal Alg. 2 (no bone step)": lambda W, sk, m: reconstruct_kcs(W, sk, m, bone_step=False, gamma=0.0),
    "baseline: mean pose aligned": lambda W, sk, m: reconstruct_mean_pose(W, sk, m),
    "baseline: mean-pose depth, fitted x/y": lambda W, sk, m: reconstruct_mean_depth(W, sk, m),
    "[10] Bregler 2000, K=3 (monocap)": lambda W, sk, m: reconstruct_bregler(W, sk, m),
    "[2] Akhter DCT, k=T/10 (monocap)": lambda W, sk, m: reconstruct_akhter_dct(W, sk, m),
    "[17] Dai 2012, K=3 (monocap)": lambda W, sk, m: reconstruct_dai(W, sk, m),
}
#: azimuth drift (deg/frame) of the "large motion" condition
LARGE_DRIFT_DEG = 2.0
CONDITIONS = {"clean": dict(noise_pct=0.0, occlusion=0.0), "10% missing": dict(noise_pct=0.0, occlusion=0.1),
              "noise 5%": dict(noise_pct=5.0, occlusion=0.0),
              "large motion": dict(noise_pct=0.0, occlusion=0.0, drift_deg_per_frame=LARGE_DRIFT_DEG)}
DEFAULT_CONDITIONS = ("clean", "10% missing", "noise 5%")
#: The reference row: the ground-truth depth with the observed (noisy) image-plane positions.
REFERENCE = "reference: true depth, observed x/y"


def _task(item):
    seq, view, cond, methods = item
    sk = get_skeleton("h36m17")
    c = CONDITIONS[cond]
    if seq.cameras:
        cam = seq.cameras[view]
        clean = cam.project(seq.poses)
        W, m = corrupt_keypoints(clean, seed=view, **c)
    else:
        obs = simulate_observations(seq.poses, sk, seed=view, up_axis=seq.up_axis, **c)
        W, m = obs.keypoints_2d, obs.confidence
    out = {"group": seq.group, "name": seq.name, "view": view, "cond": cond, "frames": len(seq.poses)}
    if not seq.cameras:
        # what the 2D noise alone costs: every joint at its true depth and its observed image position
        # (weak perspective: pixels / scale in the camera frame; a missing joint at its true position)
        d = np.nan_to_num((W - obs.keypoints_2d_clean) / camera_scale(obs.cameras)[:, None, None])
        ref = obs.poses_cam + np.concatenate([d, np.zeros_like(d[..., :1])], axis=-1)
        out[REFERENCE] = (float(pa_mpjpe(ref, obs.poses_cam).mean()), 0.0)
    for label in methods:
        fn = METHODS[label]
        t0 = time.perf_counter()
        r = fn(W, sk, m)
        dt = time.perf_counter() - t0
        out[label] = (float(pa_mpjpe(r.poses_3d, seq.poses).mean()), dt)
    return out


def build_parser() -> OneLineParser:
    """The options of ``monocap bench kcs``."""
    ap = OneLineParser(prog="monocap bench kcs", description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=count, default=20, help="simulated camera paths (seeds 0..N-1) per CMU sequence")
    ap.add_argument("--conditions", default=",".join(DEFAULT_CONDITIONS),
                    help=("comma list of: " + ", ".join(CONDITIONS) + f" (default: {', '.join(DEFAULT_CONDITIONS)})")
                    .replace("%", "%%"))
    ap.add_argument("--methods", default=None, help="comma list of substrings; only rows whose label contains "
                    "one of them (default: all rows)")
    ap.add_argument("--no-h36m", action="store_true", help="skip the Human3.6M columns")
    ap.add_argument("--quick", action="store_true", help="3 walks, 2 paths, clean only, Human3.6M S9 walking only")
    ap.add_argument("--workers", type=count, default=None, help="processes (default: all cores)")
    ap.add_argument("--unseen", action="store_true", help="leave-one-subject-out instead (`monocap bench unseen`, its options)")
    ap.add_argument("--scaling", action="store_true", help="also time 100 / 1000 / 10000 frames")
    ap.add_argument("--h36m-sh", action="store_true", help="only the Human3.6M S9/S11 Stacked-Hourglass detections "
                    "of the four Table 4.2 actions (real detector 2D), beside the mean-pose-depth baseline")
    return ap


def run(argv: list[str] | None = None) -> int:
    if "--unseen" in (argv if argv is not None else sys.argv[3:]):
        from .unseen import run_with_rows       # leave-one-subject-out, with this benchmark's rows
        return run_with_rows(argv, "KCS,baseline")
    ap, args, conds = parse_with_conditions(build_parser, argv, CONDITIONS)
    methods = pick(ap, args.methods, METHODS, "methods", exact=False)
    cmd = command_line("kcs", argv)
    if args.h36m_sh:
        return h36m_detections(cmd, args.workers, quick=args.quick)
    walks = cmu_walk35()
    jump = cmu_jump_13_11()
    h36m = [] if args.no_h36m else h36m_test_sequences()
    paths = args.paths
    if args.quick:
        walks, paths, conds = walks[:3], min(paths, 2), ["clean"]
        h36m = [s for s in h36m if s.group == "h36m walk" and s.name.startswith("S9/")][:1]
    print_preamble("monocap bench kcs", cmd, f"camera paths 0..{paths - 1} (CMU); Human3.6M: cameras 0..3, "
                   "noise/occlusion seed = camera index")
    items = [(s, v, c, methods) for c in conds for s in walks + jump for v in range(paths)]
    # the fixed Human3.6M cameras cannot follow a simulated camera path
    items += [(s, v, c, methods) for c in conds if "drift_deg_per_frame" not in CONDITIONS[c]
              for s in h36m for v in range(4)]
    t0 = time.perf_counter()
    results = parallel_map(_task, items, args.workers, progress="kcs bench")
    wall = time.perf_counter() - t0

    for cond in conds:
        rows: list[list] = []
        for label in methods:
            vals = [group_mean(results, label, cond, col) for col in COLUMNS[:-1]]
            # h36m mean of the four action columns (NaN if one is missing)
            rows.append([label, *vals, float(np.mean(vals[2:6]))])
        ref = [group_mean(results, REFERENCE, cond, col) if col in ("walk35", "jump") else float("nan")
               for col in COLUMNS[:-1]]
        rows.append([REFERENCE, *ref, float("nan")])
        rows.append(["thesis KCS (Table 4.2)"] + [THESIS_KCS[c] for c in COLUMNS])
        rows.append(["thesis 4.1 (Table 4.2)"] + [THESIS_41[c] for c in COLUMNS])
        rows.append(["thesis [2] (Table 4.2)"] + [THESIS_AKHTER[c] for c in COLUMNS])
        rows.append(["thesis [26] (Table 4.2)"] + [THESIS_GOTARDO[c] for c in COLUMNS])
        title = f"PA-MPJPE (mm), {cond}"
        if "drift_deg_per_frame" in CONDITIONS[cond]:
            title += (f" (camera orbiting at {CONDITIONS[cond]['drift_deg_per_frame']:g} deg/frame; thesis rows are "
                      f"for little or no camera motion)")
        print_table(title, ["method"] + COLUMNS, rows)

    print_runtime(results, methods, wall)

    if args.scaling:
        scaling()
    return 0


def scaling(frames=(100, 1000, 10000), seed: int = 0) -> None:
    """KCS runtime against sequence length (the embedded walk tiled, one simulated camera); every
    method, with memory: ``monocap bench scaling``."""
    from .scaling import tiled_walk
    rows = []
    for T in frames:
        seq, sk = tiled_walk(T)
        obs = simulate_observations(seq, sk, seed=seed)
        t0 = time.perf_counter()
        r = reconstruct_kcs(obs.keypoints_2d, sk, obs.confidence)
        dt = time.perf_counter() - t0
        rows.append([T, dt, T / dt, r.diagnostics["iterations"], float(pa_mpjpe(r.poses_3d, seq).mean())])
    print_table(f"KCS runtime vs frames (17 joints, seed {seed})", ["frames", "seconds", "frames per s",
                                                                    "iterations", "PA-MPJPE mm"], rows)


#: rows of :func:`h36m_detections`: (label, method, person fit after it)
SH_ROWS = (("KCS (monocap)", "kcs", False), ("KCS + person fit (lift default)", "kcs", True),
           ("baseline: mean-pose depth, fitted x/y", "mean-depth", False),
           ("baseline: mean pose aligned", "mean-pose", False))


def _sh_task(item):
    from ..refine import fit_person
    from ..registry import METHODS
    name, group, W, m, G = item
    sk = get_skeleton("h36m17")
    ej = np.array([j for j, n in enumerate(sk.joints) if n != "Spine"])    # the SH joints (no Spine)
    out, done = {"name": name, "group": group, "frames": len(W), "cond": "sh"}, {}
    for label, method, fit in SH_ROWS:
        t0 = time.perf_counter()
        r = done.get(method) or METHODS[method](W, sk, m)
        done[method] = r
        if fit:
            r = fit_person(W, sk, r, m)
        out[label] = (float(pa_mpjpe(r.poses_3d[:, ej], G[:, ej]).mean()), time.perf_counter() - t0)
    return out


def h36m_detections(cmd: str, workers, quick: bool = False) -> int:
    """KCS on the Human3.6M S9/S11 Stacked-Hourglass detections (mpii16 -> h36m17, Spine never seen and
    filled from the prior, not scored) of the four Table 4.2 actions, 4 cameras, against the ground
    truth on the 16 SH joints; PA-MPJPE mm, mean over sequences and cameras per action."""
    from ..repnet.data import h36m_split
    from .common import H36M_TABLE_ACTIONS, require_data
    actions = dict(list(H36M_TABLE_ACTIONS.items())[:1]) if quick else H36M_TABLE_ACTIONS
    sp = h36m_split(require_data("h36m"), ["S9"] if quick else ["S9", "S11"], list(actions.values()))
    group_of = {v: f"h36m {k}" for k, v in actions.items()}
    items = [(f"{s}/{a}/cam{c}", group_of[a.split(" ")[0]], W.astype(np.float64), mk.astype(np.float64),
              G.astype(np.float64)) for (s, a, c), W, mk, G in zip(sp.names, sp.sh_2d, sp.sh_mask, sp.poses_cam)]
    print_preamble("monocap bench kcs --h36m-sh", cmd, "none (real detections, 4 cameras)")
    t0 = time.perf_counter()
    results = parallel_map(_sh_task, items, workers, progress="kcs h36m-sh")
    wall = time.perf_counter() - t0
    cols = [f"h36m {k}" for k in actions]
    rows: list[list] = []
    means: list[list[float]] = []          # per row: the columns, then their mean
    for label, _, _ in SH_ROWS:
        vals = [group_mean(results, label, "sh", c) for c in cols]
        means.append(vals + [float(np.mean(vals))])
        rows.append([label, *means[-1]])
    base = means[2]
    rows.append(["KCS + person fit / mean-pose depth"] + [a / b for a, b in zip(means[1], base)])
    print_table(f"PA-MPJPE (mm), Human3.6M S9/S11 Stacked-Hourglass detections ({len(items)} sequence-camera pairs, "
                f"16 joints)", ["method"] + cols + ["mean"], rows)
    print_runtime(results, [r[0] for r in SH_ROWS], wall)
    return 0
