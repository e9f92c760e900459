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

``--table41`` adds thesis Table 4.1: the 3D error e of Eq. 4.26 (``||W_in - W_rec||_F / f``, cm,
:func:`monocap.metrics.thesis_error_e`) of each reconstruction after a per-frame similarity
Procrustes alignment to the ground truth (proper rotations), mean over sequences and paths, on
CMU walk (the 23 subject-35 walks), run (the subject-35 jogs 35_17, 35_23, 35_25, 35_24 =
cmu/positions/train/running_1, _3, _4, _5) and jump (13_11).  Rows: periodic; non-periodic
beta=0; "best" = the non-periodic beta of a grid (``TABLE41_BETAS``) with the lowest column mean
(selected on the test sequences, as the thesis's "best reconstruction result achieved" row); "np
all" = non-periodic with a basis of all motions (subject-35 walks, all cmu/positions runs and
jumps, leave-one-trial-out), best over the same grid plus beta=0.  Two diagnostic tables follow
(:func:`table41_diagnostic`): the ground truth projected onto each class basis (its e and bone-length
variation: what the basis can hold) and the run / jump errors against k and beta.  Below them, the prior-free
baselines of :mod:`monocap.methods.nrsfm` measured on the same sequences and paths (Bregler
2000 = the thesis's [10]; Akhter [2] and Dai [17], which the table does not print) beside the
thesis's [10] and [26] (Gotardo & Martinez, not reimplemented) rows.  Bases are leave-one-trial-out
per class (walk: the other 22 subject-35 walks; run: the other 5 files of cmu/positions/*/running;
jump: the other jumps), k = 6.  e grows with the joint count J and shrinks with the frame count f
(``sqrt(3 J / f)`` x a per-joint error), so it is comparable with the thesis only roughly (its
joint set is not stated in the table).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, count
from ..methods.pca.basis import PoseBasis, fit_basis
from ..geometry import procrustes_align
from ..metrics import pa_mpjpe, thesis_error_e
from ..methods.nrsfm import reconstruct_akhter_dct, reconstruct_bregler, reconstruct_dai
from ..methods.pca import reconstruct_pca, reconstruct_pca_periodic
from ..simulate import simulate_observations
from ..skeleton import bone_lengths, convert, get_skeleton
from .common import (cmu_jump_13_11, cmu_walk35, command_line, group_mean, parallel_map, parse_with_conditions,
                     print_preamble, print_runtime, print_table, require_data, subject_walks)
from .thesis import TABLE_4_1, TABLE_4_1_NRSFM, TABLE_4_2

COLUMNS = ["walk35", "jump"]
#: Thesis Table 4.2 (3D error = PA-MPJPE, mm), row "4.1".
THESIS_41 = {c: TABLE_4_2["4.1"][c] for c in COLUMNS}
K = 6
CONDITIONS = {"clean": dict(noise_pct=0.0, occlusion=0.0), "10% missing": dict(noise_pct=0.0, occlusion=0.1),
              "noise 5%": dict(noise_pct=5.0, occlusion=0.0),
              # the occlusion and noise sweeps of Figs. 4.16 / 4.17
              "5% missing": dict(noise_pct=0.0, occlusion=0.05), "20% missing": dict(noise_pct=0.0, occlusion=0.2),
              "noise 10%": dict(noise_pct=10.0, occlusion=0.0), "noise 20%": dict(noise_pct=20.0, occlusion=0.0)}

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
    """Every walk of cmu/bvh, all subjects, by trial name (30 Hz, h36m17)."""
    return {n: P for d in subject_walks().values() for n, P in d.items()}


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


H36M_COLUMNS = ["h36m walk", "h36m dir.", "h36m pose", "h36m photo"]
THESIS_41_H36M = {c: TABLE_4_2["4.1"][c] for c in H36M_COLUMNS + ["h36m mean"]}
# Z-up world (Human3.6M) -> the Y-up frame of the bases: (x, y, z) -> (x, z, -y)
_Z_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _h36m_bases() -> dict[str, PoseBasis]:
    """One basis per Table 4.2 action from the training subjects S1, S5, S6, S7, S8 (all takes)."""
    from ..io.videopose3d import H36M_TRAIN_SUBJECTS, h36m_sequences, load_h36m_3d
    from .common import H36M_TABLE_ACTIONS
    data = load_h36m_3d(require_data("h36m") / "data_3d_h36m.npz")
    sk = get_skeleton("h36m17")
    out = {}
    for col, action in H36M_TABLE_ACTIONS.items():
        seqs = [convert(p, "h36m32", "h36m17")[0] @ _Z_TO_Y_UP.T
                for _, _, p in h36m_sequences(data, H36M_TRAIN_SUBJECTS, [action])]
        out[f"h36m {col}"] = fit_basis(seqs, sk, K, sources=[f"H36M {s} {action}" for s in H36M_TRAIN_SUBJECTS])
    return out


def _h36m_task(item):
    seq, basis, view = item
    sk = get_skeleton("h36m17")
    W = seq.cameras[view].project(seq.poses)
    out = {"group": seq.group, "name": seq.name, "view": view, "cond": "clean", "frames": len(seq.poses)}
    for label, fn in METHODS.items():
        t0 = time.perf_counter()
        r = fn(W, sk, None, basis)
        out[label] = (float(pa_mpjpe(r.poses_3d, seq.poses).mean()), time.perf_counter() - t0)
    return out


def h36m_columns(workers) -> None:
    """The Human3.6M columns of Table 4.2, row 4.1: S9/S11 through their 4 real cameras, bases
    trained per action on S1, S5, S6, S7, S8 (the basis never sees a test subject)."""
    from .common import h36m_test_sequences
    bases = _h36m_bases()
    items = [(s, bases[s.group], v) for s in h36m_test_sequences() for v in range(4)]
    res = parallel_map(_h36m_task, items, workers, progress="pca bench h36m")
    rows = []
    for label in METHODS:
        vals = [group_mean(res, label, "clean", g) for g in H36M_COLUMNS]
        rows.append([label] + vals + [float(np.mean(vals))])
    rows.append(["thesis 4.1 (Table 4.2)"] + [THESIS_41_H36M[c] for c in H36M_COLUMNS + ["h36m mean"]])
    print_table(f"PA-MPJPE (mm), Human3.6M S9/S11, 4 real cameras ({len(items)} runs), per-action bases from "
                f"S1/S5/S6/S7/S8", ["method"] + H36M_COLUMNS + ["h36m mean"], rows)


def _plot_conditions(results, conds, plot_dir) -> None:
    """Figs. 4.16 / 4.17: PA-MPJPE against the fraction of missing joints and against noise, for
    the conditions that were run (clean counts as 0 %)."""
    from ..plots import plot_series
    for kind, key, fig in (("missing", "occlusion", "Fig. 4.16"), ("noise", "noise_pct", "Fig. 4.17")):
        levels = sorted({(CONDITIONS[c][key] * (100 if key == "occlusion" else 1), c) for c in conds
                         if c == "clean" or kind in c})
        if len(levels) < 2:
            continue
        series = {}
        for label in METHODS:
            for col in COLUMNS:
                ys = [np.mean([r[label][0] for r in results if r["cond"] == c and r["group"] == col]) for _, c in levels]
                series[f"{label}, {col}"] = ([x for x, _ in levels], ys)
        out = plot_series(Path(plot_dir) / f"pca_{kind}.png", series, title=f"{fig}: PA-MPJPE against {kind}",
                          xlabel=f"{kind} (%)", ylabel="PA-MPJPE (mm)")
        print(f"plot: {out}\n")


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


def sweep(walks, jumps, paths: int, workers, plot_dir=None) -> None:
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
        rows: list[list] = []
        for label in labels:
            for g in COLUMNS:
                sel = [r for r in res if r["group"] == g]
                rows.append([f"{label}, {g}"] + [float(np.mean([r[(label, what, v)] for r in sel])) for v in values])
        print_table(f"PA-MPJPE (mm) against {what} (walk35: {len(walks[::4])} walks; {paths} paths each)",
                    ["method, column"] + [f"{what}={v:g}" for v in values], rows)
        if plot_dir is not None:
            from ..plots import plot_series
            fig = {"k": "Fig. 4.8", "beta": "Fig. 4.10"}[what]
            out = plot_series(Path(plot_dir) / f"pca_sweep_{what}.png", {r[0]: (values, r[1:]) for r in rows},
                              title=f"{fig}: PA-MPJPE against {what}", xlabel=what, ylabel="PA-MPJPE (mm)",
                              logx=(what == "beta"))
            print(f"plot: {out}\n")


#: Thesis Table 4.1 (e, Eq. 4.26, cm; CMU columns; None = "-") and its rows of the prior-free
#: methods [10] (Bregler et al.) and [26] (Gotardo & Martinez).
THESIS_TABLE41, THESIS_TABLE41_NRSFM = TABLE_4_1, TABLE_4_1_NRSFM
#: monocap rows beside them: (label, thesis row or None, method)
TABLE41_NRSFM = (("[10] Bregler 2000, K=3 (monocap)", "[10]", reconstruct_bregler),
                 ("[2] Akhter DCT (monocap)", None, reconstruct_akhter_dct),
                 ("[17] Dai 2012, K=3 (monocap)", None, reconstruct_dai),
                 ("[26] Gotardo & Martinez (not implemented)", "[26]", None))
TABLE41_COLUMNS = ["walk", "run", "jump"]
TABLE41_BETAS = (0.3, 1.0, 3.0, 10.0, 30.0)
#: The basis-size diagnostic of Table 4.1 (``table41``): k and beta on the run and jump columns.
TABLE41_DIAG_KS = (6, 10, 15)
TABLE41_DIAG_BETAS = (0.0, 0.3, 1.0, 3.0)
TABLE41_DIAG_COLUMNS = ("run", "jump")
#: The identified subject-35 jogs of cmu/positions (cmu/README.md).
RUNS_35 = {"35_17": "train/running/running_1.npz", "35_23": "train/running/running_3.npz",
           "35_25": "train/running/running_4.npz", "35_24": "train/running/running_5.npz"}


def _positions(rel: str) -> np.ndarray:
    z = np.load(require_data("cmu/positions") / rel)
    return convert(z["positions"].astype(np.float64)[::4], "cmu38", "h36m17")[0]


def _all_positions(action: str) -> dict[str, np.ndarray]:
    d = require_data("cmu/positions")
    return {str(f.relative_to(d)): _positions(str(f.relative_to(d))) for f in sorted(d.glob(f"*/{action}/*.npz"))}


def _e_cm(X: np.ndarray, P: np.ndarray) -> float:
    """Eq. 4.26 in cm of per-frame PA-aligned poses."""
    return 100.0 * thesis_error_e(P, procrustes_align(X, P))


def _table41_task(item):
    seq, b_class, b_all, view = item
    sk = get_skeleton("h36m17")
    obs = simulate_observations(seq.poses, sk, seed=view)
    W, m = obs.keypoints_2d, obs.confidence
    out = {"group": seq.group, ("periodic", None): _e_cm(reconstruct_pca_periodic(W, sk, m, basis=b_class).poses_3d,
                                                         seq.poses)}
    for beta in (0.0,) + TABLE41_BETAS:
        out[("np", beta)] = _e_cm(reconstruct_pca(W, sk, m, basis=b_class, beta=beta).poses_3d, seq.poses)
        out[("np all", beta)] = _e_cm(reconstruct_pca(W, sk, m, basis=b_all, beta=beta).poses_3d, seq.poses)
    for label, _, fn in TABLE41_NRSFM:
        if fn is not None:
            out[(label, None)] = _e_cm(fn(W, sk, m).poses_3d, seq.poses)
    return out


def _bone_length_cv_pct(P: np.ndarray, sk) -> float:
    """Mean over bones of the coefficient of variation of the bone length over time (%)."""
    L = bone_lengths(P, sk)
    return 100.0 * float(np.mean(L.std(axis=0) / L.mean(axis=0)))


def _table41_diag_task(item):
    seq, bases, view = item
    sk = get_skeleton("h36m17")
    obs = simulate_observations(seq.poses, sk, seed=view)
    return {"group": seq.group, **{(k, beta): _e_cm(reconstruct_pca(obs.keypoints_2d, sk, obs.confidence, basis=b,
                                                                     beta=beta).poses_3d, seq.poses)
                                   for k, b in bases.items() for beta in TABLE41_DIAG_BETAS}}


def table41_diagnostic(tests, paths: int, workers) -> None:
    """Why the bone-length regulariser can lose to beta = 0 (Table 4.1 jump): the ground truth projected onto
    the class basis (the best any coefficients can do) and the bone-length variation of that projection, for
    k = 6 and larger bases, beside the reconstruction error at each beta (run and jump columns)."""
    sk = get_skeleton("h36m17")
    oracle_rows, items = [], []
    for g in TABLE41_COLUMNS:
        ks = TABLE41_DIAG_KS if g in TABLE41_DIAG_COLUMNS else (K,)
        cases = [(seq, {k: fit_basis(cls, sk, k) for k in ks}) for seq, _, cls in tests if seq.group == g]
        gt_cv = float(np.mean([_bone_length_cv_pct(seq.poses, sk) for seq, _ in cases]))
        for k in ks:
            proj = [(seq, bases[k].poses(bases[k].coefficients(seq.poses))) for seq, bases in cases]
            es = [_e_cm(X, seq.poses) for seq, X in proj]
            cvs = [_bone_length_cv_pct(X, sk) for _, X in proj]
            oracle_rows.append([g, k, len(cases), f"{np.mean(es):.3f}", f"{np.mean(cvs):.2f}", f"{gt_cv:.2f}"])
        if g in TABLE41_DIAG_COLUMNS:
            items += [(seq, bases, v) for seq, bases in cases for v in range(paths)]
    print_table("Table 4.1 diagnostic: the ground truth projected onto the class basis (no 2D; the best any "
                "coefficients reach) - its e (cm) and bone-length variation (coefficient of variation over time, "
                "mean over bones, %) beside the ground truth's",
                ["column", "k", "sequences", "projection e", "projection bone CV %", "ground truth bone CV %"],
                oracle_rows)
    res = parallel_map(_table41_diag_task, items, workers, progress="table 4.1 diagnostic")
    rows = [[g, k] + [f"{np.mean([r[(k, beta)] for r in res if r['group'] == g]):.3f}" for beta in TABLE41_DIAG_BETAS]
            for g in TABLE41_DIAG_COLUMNS for k in TABLE41_DIAG_KS]
    print_table(f"Table 4.1 diagnostic: non-periodic e (cm) against k and beta, {paths} paths",
                ["column", "k"] + [f"beta={b:g}" for b in TABLE41_DIAG_BETAS], rows)


def table41(walks, paths: int, workers, test_walks=None) -> None:
    """Thesis Table 4.1 (module docstring): e (Eq. 4.26, cm) on CMU walk / run / jump; bases from
    ``walks`` (all subject-35 walks), tested on ``test_walks`` (default: all of them)."""
    from .common import Sequence3D
    sk = get_skeleton("h36m17")
    runs_all = _all_positions("running")
    jumps_all = _all_positions("jumping")
    jump_key = "train/jumping/jumping_1.npz"
    pool = {f"walk {w.name}": w.poses for w in walks}
    pool.update({f"run {k}": v for k, v in runs_all.items()})
    pool.update({f"jump {k}": v for k, v in jumps_all.items()})
    tests = [(Sequence3D(w.name, "walk", w.poses), f"walk {w.name}", [w2.poses for w2 in walks if w2.name != w.name])
             for w in (walks if test_walks is None else test_walks)]
    tests += [(Sequence3D(n, "run", runs_all[rel]), f"run {rel}", [v for k, v in runs_all.items() if k != rel])
              for n, rel in RUNS_35.items()]
    tests += [(Sequence3D("13_11", "jump", jumps_all[jump_key]), f"jump {jump_key}",
               [v for k, v in jumps_all.items() if k != jump_key])]
    items = []
    for seq, key, cls in tests:
        b_class = fit_basis(cls, sk, K)
        b_all = fit_basis([v for k, v in pool.items() if k != key], sk, K)
        items += [(seq, b_class, b_all, v) for v in range(paths)]
    res = parallel_map(_table41_task, items, workers, progress="table 4.1")
    mean = lambda g, key: float(np.mean([r[key] for r in res if r["group"] == g]))
    best_np = {g: min(TABLE41_BETAS, key=lambda b: mean(g, ("np", b))) for g in TABLE41_COLUMNS}
    best_all = {g: min((0.0,) + TABLE41_BETAS, key=lambda b: mean(g, ("np all", b))) for g in TABLE41_COLUMNS}
    ours = {"periodic": {g: mean(g, ("periodic", None)) for g in TABLE41_COLUMNS},
            "np (beta=0)": {g: mean(g, ("np", 0.0)) for g in TABLE41_COLUMNS},
            "best": {g: mean(g, ("np", best_np[g])) for g in TABLE41_COLUMNS},
            "np all": {g: mean(g, ("np all", best_all[g])) for g in TABLE41_COLUMNS}}
    fmt = lambda v: "-" if v is None else f"{v:.3f}"
    rows = []
    for row in THESIS_TABLE41:
        cells = [row]
        for g in TABLE41_COLUMNS:
            cells += [f"{ours[row][g]:.3f}", fmt(THESIS_TABLE41[row][g])]
        rows.append(cells)
    for label, thesis_row, fn in TABLE41_NRSFM:
        cells = [label]
        for g in TABLE41_COLUMNS:
            cells += ["-" if fn is None else f"{mean(g, (label, None)):.3f}",
                      fmt(None if thesis_row is None else THESIS_TABLE41_NRSFM[thesis_row][g])]
        rows.append(cells)
    rows.append(["beta of 'best'"] + sum([[f"{best_np[g]:g}", ""] for g in TABLE41_COLUMNS], []))
    rows.append(["beta of 'np all'"] + sum([[f"{best_all[g]:g}", ""] for g in TABLE41_COLUMNS], []))
    n = {g: sum(1 for s, _, _ in tests if s.group == g) for g in TABLE41_COLUMNS}
    print_table(f"Table 4.1: e (Eq. 4.26, cm) of per-frame PA-aligned reconstructions; walk {n['walk']}, run "
                f"{n['run']}, jump {n['jump']} sequences x {paths} paths; k={K}, leave-one-trial-out bases",
                ["method"] + sum([[g, f"{g} thesis"] for g in TABLE41_COLUMNS], []), rows)
    grid: list[list] = [[f"np beta={b:g}"] + [mean(g, ("np", b)) for g in TABLE41_COLUMNS]
                        for b in (0.0,) + TABLE41_BETAS]
    grid += [[f"np all beta={b:g}"] + [mean(g, ("np all", b)) for g in TABLE41_COLUMNS]
             for b in (0.0,) + TABLE41_BETAS]
    print_table("Table 4.1 beta grid: e (cm)", ["method"] + TABLE41_COLUMNS, grid)
    table41_diagnostic(tests, paths, workers)


def build_parser() -> OneLineParser:
    """The options of ``monocap bench pca``."""
    ap = OneLineParser(prog="monocap bench pca", description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=count, default=20, help="simulated camera paths (seeds 0..N-1) per sequence")
    ap.add_argument("--conditions", default="clean", help=("comma list of: " + ", ".join(CONDITIONS)).replace("%", "%%"))
    ap.add_argument("--walk-pool", choices=["35", "all"], default="35",
                    help="walk bases from the other subject-35 walks (default) or every other CMU walk")
    ap.add_argument("--quick", action="store_true", help="3 walks, 2 paths, clean only")
    ap.add_argument("--workers", type=count, default=None, help="processes (default: all cores)")
    ap.add_argument("--unseen", action="store_true", help="leave-one-subject-out instead (`monocap bench unseen`, its options)")
    ap.add_argument("--sweep", action="store_true", help="also PA-MPJPE against k (Fig. 4.8) and beta (Fig. 4.10), "
                    "3 paths")
    ap.add_argument("--plot-dir", type=Path, default=None, help="also save the sweeps as PNG plots there "
                    "(needs matplotlib: pip install 'monocap[plot]')")
    ap.add_argument("--h36m", action="store_true", help="also the Human3.6M columns of Table 4.2 (per-action "
                    "bases from the training subjects)")
    ap.add_argument("--table41", action="store_true", help="also thesis Table 4.1 (e of Eq. 4.26, cm: walk, run, "
                    "jump; periodic / beta=0 / best beta / all-motions basis), --paths paths")
    return ap


def run(argv: list[str] | None = None) -> int:
    if "--unseen" in (argv if argv is not None else sys.argv[3:]):
        from .unseen import run_with_rows       # leave-one-subject-out, with this benchmark's rows
        return run_with_rows(argv, "4.1,baseline")
    ap, args, conds = parse_with_conditions(build_parser, argv, CONDITIONS)
    cmd = command_line("pca", argv)
    sk = get_skeleton("h36m17")
    walks = cmu_walk35()
    jump = cmu_jump_13_11()
    paths = args.paths
    test_walks = walks
    if args.quick:
        test_walks, paths, conds = walks[:3], min(paths, 2), ["clean"]
    pool = {w.name: w.poses for w in walks} if args.walk_pool == "35" else _other_walks_all()
    print_preamble("monocap bench pca", cmd, f"camera paths 0..{paths - 1}; bases: k={K}, leave-one-trial-out, "
                   f"walk pool {args.walk_pool!r}")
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
            rows.append([label] + [group_mean(results, label, cond, col) for col in COLUMNS])
        rows.append(["thesis 4.1 (Table 4.2)"] + [THESIS_41[c] for c in COLUMNS])
        print_table(f"PA-MPJPE (mm), {cond}", ["method"] + COLUMNS, rows)

    print_runtime(results, METHODS, wall)
    if args.plot_dir is not None:
        _plot_conditions(results, conds, args.plot_dir)
    if args.h36m:
        h36m_columns(args.workers)
    if args.sweep:
        sweep(walks, jump, min(paths, 3), args.workers, args.plot_dir)
    if args.table41:
        table41(walks, paths, args.workers, test_walks)
    return 0
