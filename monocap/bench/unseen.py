"""``monocap bench unseen``: the sequence methods on people they never saw (leave one subject out).

Protocol (../shared/PROTOCOLS.md, "Unseen people"): every CMU subject of cmu/bvh with walks is a
test subject in turn; its walks (120 -> 30 Hz, h36m17) are seen through the CMU camera protocol
(``--paths`` weak-perspective camera paths, seeds 0..N-1) under each condition (clean, 10 %
missing, 5 % noise).  The pose bases are fitted on the walks of every *other* subject except
subject 35 -- the recipe of the shipped ``walk`` basis (``tools/make_bases.py``) minus the test
subject, so for subject 35 the basis is the shipped one.  Nothing is tuned on the test subject.

Rows:

* Sec. 4.1 non-periodic (beta = 3) and periodic with k = 6 base poses: the thesis's form, as shipped;
* the same with k = 10 (the first 6 components are the k = 6 basis: PCA components are nested);
* the ``walk-wide`` form (:func:`~monocap.methods.pca.basis.fit_wide_basis`): k = 30 with the
  coefficient prior :data:`~monocap.methods.pca.basis.WIDE_PRIOR`, every training subject weighing the same
  and every pose also mirrored left-right, started from the KCS reconstruction of the same 2D
  (``reconstruct_pca``'s ``init="auto"`` for a basis with a prior);
* ``+ person fit``: the Sec. 4.1 result refined with :func:`monocap.refine.fit_person` (the
  person's own constant bone lengths, a tie to the 2D as strong as its noise allows, a weak pull to
  the basis poses);
* ``4.1 styles`` (only with ``--rows styles``: it costs one reconstruction per style): the mixture
  over styles of :mod:`monocap.methods.pca.styles` -- one k = 6 basis per training subject plus
  the pooled k = 6 basis, the best-reprojecting one kept -- alone and + person fit;
* KCS (Sec. 4.2, learning-free, so the same on every subject), and KCS + person fit;
* the constant-pose and mean-pose-depth baselines (:mod:`monocap.methods.baselines`).

Reported: per condition the mean over subjects (each subject = mean over its walks and paths) and
the worst subject, beside the thesis's in-subject walk35 number (Table 4.2, bases from subject 35's
other walks); and a per-subject table for the first condition.  The person fit's weights were
chosen on subjects 02, 07, 08 and 133 (clean and 5 % noise, path 0), so the table also gives the mean over the
other subjects.  Metric: PA-MPJPE (mm, proper rotations), mean over frames.
"""
from __future__ import annotations

import sys
import time
from collections import defaultdict

import numpy as np

from ..methods.pca.basis import fit_basis, fit_wide_basis
from ..methods.pca.styles import StyleBases, fit_style_bases, reconstruct_pca_styles
from ..cliargs import OneLineParser, count
from ..metrics import pa_mpjpe
from ..methods import (reconstruct_kcs, reconstruct_mean_depth, reconstruct_mean_pose, reconstruct_pca,
                       reconstruct_pca_periodic)
from ..refine import fit_person
from ..simulate import simulate_observations
from ..skeleton import get_skeleton
from .common import command_line, parallel_map, parse_with_conditions, pick, print_preamble, print_table, subject_walks
from .thesis import TABLE_4_2

#: Thesis Table 4.2, walk35 (in-subject: bases from subject 35's other walks).
THESIS_WALK35 = {k: TABLE_4_2[k]["walk35"] for k in ("4.1", "KCS")}
#: The subjects the person fit's weights were chosen on.
TUNING_SUBJECTS = ("02", "07", "08", "133")
CONDITIONS = {"clean": dict(noise_pct=0.0, occlusion=0.0), "10% missing": dict(noise_pct=0.0, occlusion=0.1),
              "noise 5%": dict(noise_pct=5.0, occlusion=0.0)}
WIDE = "4.1 non-periodic k=30 + prior (walk-wide)"
WIDE_FIT = "4.1 non-periodic k=30 + prior + person fit"
ROWS = ("4.1 non-periodic k=6 (thesis, shipped)", "4.1 periodic k=6 (thesis, shipped)",
        "4.1 non-periodic k=10", "4.1 non-periodic k=6 + person fit", "4.1 non-periodic k=10 + person fit",
        WIDE, WIDE_FIT,
        "4.1 styles k=6", "4.1 styles k=6 + person fit",
        "KCS", "KCS + person fit", "baseline: mean pose aligned", "baseline: mean-pose depth, fitted x/y")
#: rows run only when ``--rows`` asks for them (one reconstruction per style: about 25x the 4.1 row)
OPT_IN_ROWS = ("4.1 styles k=6", "4.1 styles k=6 + person fit")


def loso_basis(walks: dict[str, dict[str, np.ndarray]], subject: str, k: int = 10):
    """The pose bases for test subject ``subject`` from the walks of every other subject except subject 35:
    ``(thesis form, k base poses; walk-wide form)``, the shipped ``walk`` and ``walk-wide`` bases' recipes
    without the test subject."""
    train = {n: (t, P) for t, d in walks.items() if t not in (subject, "35") for n, P in d.items()}
    seqs, groups = [P for _, P in train.values()], [t for t, _ in train.values()]
    sk = get_skeleton("h36m17")
    return fit_basis(seqs, sk, k, sources=list(train)), fit_wide_basis(seqs, sk, groups, sources=list(train))


def loso_styles(walks: dict[str, dict[str, np.ndarray]], subject: str, k: int = 6) -> StyleBases:
    """The style set for test subject ``subject``: one basis per other subject except 35 and the
    pooled basis of them (the shipped ``walk-styles`` recipe without the test subject)."""
    groups = {t: list(d.values()) for t, d in walks.items() if t not in (subject, "35")}
    return fit_style_bases(groups, get_skeleton("h36m17"), k)


def _task(item):
    subject, trial, P, (basis, wide), styles, view, cond, rows = item
    sk = get_skeleton("h36m17")
    obs = simulate_observations(P, sk, seed=view, **CONDITIONS[cond])
    W, m = obs.keypoints_2d, obs.confidence
    out = {"subject": subject, "trial": trial, "view": view, "cond": cond, "frames": len(P)}
    done = {}

    def run(label, fn):
        if label not in rows:
            return None
        t0 = time.perf_counter()
        r = fn()
        out[label] = (float(pa_mpjpe(r.poses_3d, P).mean()), time.perf_counter() - t0)
        done[label] = r
        return r

    def fit(base):
        return lambda: fit_person(W, sk, done[base] if base in done else base_fn[base](), m)

    b6 = basis.truncated(6)
    base_fn = {"4.1 non-periodic k=6 (thesis, shipped)": lambda: reconstruct_pca(W, sk, m, basis=b6),
               "4.1 non-periodic k=10": lambda: reconstruct_pca(W, sk, m, basis=basis.truncated(10)),
               WIDE: lambda: reconstruct_pca(W, sk, m, basis=wide),
               "4.1 styles k=6": lambda: reconstruct_pca_styles(W, sk, m, styles=styles),
               "KCS": lambda: reconstruct_kcs(W, sk, m)}
    for label, fn in base_fn.items():
        run(label, fn)
    run("4.1 periodic k=6 (thesis, shipped)", lambda: reconstruct_pca_periodic(W, sk, m, basis=b6))
    run("4.1 non-periodic k=6 + person fit", fit("4.1 non-periodic k=6 (thesis, shipped)"))
    run("4.1 non-periodic k=10 + person fit", fit("4.1 non-periodic k=10"))
    run(WIDE_FIT, fit(WIDE))
    run("4.1 styles k=6 + person fit", fit("4.1 styles k=6"))
    run("KCS + person fit", fit("KCS"))
    run("baseline: mean pose aligned", lambda: reconstruct_mean_pose(W, sk, m))
    run("baseline: mean-pose depth, fitted x/y", lambda: reconstruct_mean_depth(W, sk, m))
    return out


def subject_means(results: list[dict], label: str, cond: str) -> dict[str, float]:
    """``{subject: mean error of method label over its walks and paths}`` for one condition."""
    acc: dict[str, list[float]] = defaultdict(list)
    for r in results:
        if r["cond"] == cond and label in r:
            acc[r["subject"]].append(r[label][0])
    return {s: float(np.mean(v)) for s, v in acc.items()}


def run_with_rows(argv: list[str] | None, rows: str) -> int:
    """``monocap bench kcs|pca --unseen ARGS``: this benchmark with ARGS (``--unseen`` dropped), its
    rows ``rows`` unless ARGS give ``--rows``."""
    rest = [a for a in (argv if argv is not None else sys.argv[3:]) if a != "--unseen"]
    return run(rest if "--rows" in rest else ["--rows", rows, *rest])


def build_parser() -> OneLineParser:
    """The options of ``monocap bench unseen``."""
    ap = OneLineParser(prog="monocap bench unseen", description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=count, default=2, help="simulated camera paths (seeds 0..N-1) per walk")
    ap.add_argument("--conditions", default=",".join(CONDITIONS),
                    help=("comma list of: " + ", ".join(CONDITIONS)).replace("%", "%%"))
    ap.add_argument("--rows", default=None, help="comma list of substrings; only rows whose label contains one")
    ap.add_argument("--subjects", default=None, help="comma list of CMU subjects to test (default: all)")
    ap.add_argument("--walks", type=count, default=None, help="at most this many walks per subject")
    ap.add_argument("--quick", action="store_true", help="1 path, clean only, at most 2 walks per subject")
    ap.add_argument("--workers", type=count, default=None, help="processes (default: all cores)")
    return ap


def run(argv: list[str] | None = None) -> int:
    ap, args, conds = parse_with_conditions(build_parser, argv, CONDITIONS)
    rows = pick(ap, args.rows, ROWS, "rows", exact=False) if args.rows else [r for r in ROWS if r not in OPT_IN_ROWS]
    paths, nwalk = args.paths, args.walks
    if args.quick:
        paths, conds, nwalk = 1, ["clean"], min(nwalk or 2, 2)
    walks = subject_walks()
    subjects = sorted(walks, key=lambda s: int(s))
    if args.subjects:
        want = [s.strip() for s in args.subjects.split(",") if s.strip()]
        bad = [s for s in want if s not in walks]
        if bad:
            ap.error(f"--subjects: no walks of {', '.join(bad)} in cmu/bvh; subjects: {', '.join(subjects)}")
        subjects = [s for s in subjects if s in want]
    cmd = command_line("unseen", argv)
    print_preamble("monocap bench unseen", cmd, f"camera paths 0..{paths - 1} per walk")
    items = []
    for s in subjects:
        basis = loso_basis(walks, s)
        styles = loso_styles(walks, s) if any(r in OPT_IN_ROWS for r in rows) else None
        for trial, P in list(walks[s].items())[:nwalk]:
            items += [(s, trial, P, basis, styles, v, c, rows) for c in conds for v in range(paths)]
    print(f"{len(subjects)} test subjects, {len({(i[0], i[1]) for i in items})} walks, {paths} path(s), "
          f"conditions: {', '.join(conds)}; bases: every other subject's walks except subject 35's\n")
    t0 = time.perf_counter()
    results = parallel_map(_task, items, args.workers, progress="unseen bench")
    wall = time.perf_counter() - t0

    others = [s for s in subjects if s not in TUNING_SUBJECTS]
    summary = []
    for cond in conds:
        for label in rows:
            per = subject_means(results, label, cond)
            worst = max(per, key=lambda s: per[s])
            rest = [per[s] for s in others if s in per]
            summary.append([label, cond, float(np.mean(list(per.values()))), f"{per[worst]:.2f} ({worst})",
                            float(np.mean(rest)) if rest else float("nan"), per.get("35", float("nan"))])
    summary.append(["thesis 4.1, in-subject walk35 (Table 4.2)", "clean", "-", "-", "-", THESIS_WALK35["4.1"]])
    summary.append(["thesis KCS, walk35 (Table 4.2)", "clean", "-", "-", "-", THESIS_WALK35["KCS"]])
    print_table("PA-MPJPE (mm) on unseen subjects: mean over subjects, worst subject",
                ["method", "condition", "mean", "worst (subject)",
                 f"mean without {','.join(TUNING_SUBJECTS)}", "subject 35"], summary)

    cond = conds[0]
    by_label = {label: subject_means(results, label, cond) for label in rows}
    table = [[s, sum(1 for r in results if r["subject"] == s and r["cond"] == cond and r["view"] == 0)]
             + [by_label[label].get(s, float("nan")) for label in rows] for s in subjects]
    print_table(f"PA-MPJPE (mm) per unseen subject, {cond}", ["subject", "walks"] + list(rows), table)

    tab = []
    for label in rows:
        sel = [r for r in results if label in r]
        dt = np.array([r[label][1] for r in sel])
        tab.append([label, float(dt.mean()), float(sum(r["frames"] for r in sel) / dt.sum())])
    print_table("runtime (a `+ person fit` row: the fit alone)", ["method", "s per walk", "frames per s"], tab)
    print(f"mean frames per walk: {np.mean([r['frames'] for r in results]):.0f}; {len(results)} runs in "
          f"{wall:.0f} s wall\n")
    return 0
