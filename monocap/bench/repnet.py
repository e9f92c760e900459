"""RepNet on Human3.6M S9/S11 (thesis Tables 5.1, 5.2, 5.3, 5.5, 5.6), thesis numbers beside ours.

All actions, all four cameras, every frame of the 10 Hz copy (PROTOCOLS.md).  Evaluation joints:
the 16 joints that the Stacked-Hourglass detections share with h36m17 (all but Spine); the
network's 17th joint is reported separately.  Per-action numbers pool every take, camera and
subject of an action; the average is the mean of the 15 per-action means.

    monocap bench repnet [--model SH.safetensors] [--model-gt GT.safetensors]
                         [--model-nokcs NOKCS.safetensors] [--quick] [--seed 0]
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, non_negative_count
from ..geometry import rotation_2d
from ..methods.base import Reconstruction
from ..metrics import mpjpe, pa_mpjpe, pck3d, symmetry_error
from ..skeleton import get_skeleton
from .common import machine_line, print_table, require_data
from .thesis import H36M_ACTIONS, TABLE_5_1_5_2_5_6, TABLE_5_3, TABLE_5_5_5_6_SYMMETRY

#: Thesis column order of Tables 5.1/5.2/5.6, the short names of the printed columns.
TH_ACTIONS = H36M_ACTIONS
_SHORT = ("Dir.", "Disc.", "Eat", "Greet", "Phone", "Photo", "Pose", "Purch.", "Sit", "SitD", "Smoke", "Wait",
          "Walk", "WalkD", "WalkT")
#: Thesis Tables 5.1/5.2/5.6 per action; Table 5.3 (mean, median, PCK3D) and the symmetry columns of
#: Tables 5.5/5.6 (mean, std, max).
THESIS, THESIS_53, THESIS_SYM = TABLE_5_1_5_2_5_6, TABLE_5_3, TABLE_5_5_5_6_SYMMETRY
#: The row of the shipped SH model averaged with its lift of the mirrored 2D (``reconstruct_repnet``'s
#: default, what ``monocap lift`` runs), and that after ``monocap lift``'s single-image fit to the 2D
#: (its default for photos).
AVG_LABEL = "monocap RepNet (SH) + mirror average"
FIT_LABEL = "monocap RepNet (SH) + mirror average + fit to 2D"
#: S9 sequences whose ground truth is misaligned with the video (h36m/README.md).
BAD_S9 = ("Greeting", "SittingDown 1", "Waiting 1")


class _TestSet:
    def __init__(self, quick: bool):
        from ..io.videopose3d import base_action
        from ..repnet.data import h36m_split
        d = require_data("h36m")
        subjects = ("S9",) if quick else ("S9", "S11")
        sp = h36m_split(d, subjects, ["Walking", "Directions", "Posing", "Photo"] if quick else None)
        self.sp = sp
        lens = [len(p) for p in sp.poses_cam]
        self.action = np.concatenate([[base_action(a)] * n for (_, a, _), n in zip(sp.names, lens)])
        self.seq = np.concatenate([[f"{s}/{a}"] * n for (s, a, _), n in zip(sp.names, lens)])
        G = np.concatenate(sp.poses_cam).astype(np.float64)
        self.gt = G - G[:, :1]
        self.gt2d = np.concatenate(sp.gt_2d).astype(np.float64)
        self.sh2d = np.concatenate(sp.sh_2d).astype(np.float64)
        self.shm = np.concatenate(sp.sh_mask).astype(np.float64)
        self.actions = [a for a in TH_ACTIONS if (self.action == a).any()]
        sk = get_skeleton("h36m17")
        self.skeleton = sk
        self.eval_joints = np.array([j for j, n in enumerate(sk.joints) if n != "Spine"])


def _per_action(ts: _TestSet, per_frame: np.ndarray) -> dict:
    out = {a: float(per_frame[ts.action == a].mean()) for a in ts.actions}
    out["Avg."] = float(np.mean([out[a] for a in ts.actions]))
    return out


def _scores(ts: _TestSet, X: np.ndarray, Xc: np.ndarray) -> dict:
    """PA-MPJPE, Protocol-I MPJPE (camera-frame poses ``Xc``), symmetry and PCK3D of root-relative poses ``X``."""
    ej = ts.eval_joints
    return {"pa": pa_mpjpe(X[:, ej], ts.gt[:, ej]), "p1": mpjpe(Xc[:, ej], ts.gt[:, ej], root=None),
            "sym": symmetry_error(X, ts.skeleton), "pck": pck3d(X[:, ej], ts.gt[:, ej])}


def _evaluate(ts: _TestSet, lifter, W, m) -> dict:
    X, K, centre, scale = lifter.lift(W, m)
    ej = ts.eval_joints
    return {**_scores(ts, X, lifter.poses_camera_frame(X, K)), "pa17": pa_mpjpe(X, ts.gt), "X": X,
            "pa_refl": pa_mpjpe(X[:, ej], ts.gt[:, ej], allow_reflection=True),
            "lift": Reconstruction(X, K * scale[:, None, None], centre, lifter.skeleton, {})}


def _evaluate_fit(ts: _TestSet, res: dict, W, m) -> dict:
    """:func:`_scores` of an :func:`_evaluate` result's poses after the single-image fit to their own 2D
    (:func:`monocap.repnet.fit2d.fit_reconstruction`, what ``monocap lift`` does to photos by default)."""
    from ..repnet.fit2d import fit_reconstruction
    t0 = time.perf_counter()
    rec = fit_reconstruction(res["lift"], W, m)
    dt = time.perf_counter() - t0
    r = ts.skeleton.root
    Xc = rec.poses_camera
    return {**_scores(ts, rec.poses_3d - rec.poses_3d[:, r:r + 1], Xc - Xc[:, r:r + 1]), "seconds": dt}


def _row(label, res: dict, actions) -> list:
    return [label] + [res.get(a, float("nan")) for a in actions] + [res["Avg."]]


def build_parser() -> OneLineParser:
    """The options of ``monocap bench repnet``."""
    ap = OneLineParser(prog="monocap bench repnet", description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model trained on Stacked-Hourglass 2D (default: the shipped model)")
    ap.add_argument("--model-gt", help="model trained on ground-truth 2D (RepNet+2DGT rows, Table 5.6)")
    ap.add_argument("--model-nokcs", help="model trained without the KCS layer (RepNet-noKCS rows, Table 5.5)")
    ap.add_argument("--quick", action="store_true", help="S9, four actions only")
    ap.add_argument("--noise", default="5,10,15,20", help="Table 5.6 noise levels, px")
    ap.add_argument("--seed", type=non_negative_count, default=0, help="seed of the Table 5.6 noise")
    ap.add_argument("--rotations", default="0,45,90,180", help="in-plane rotations of the 2D input (degrees) for "
                    "the rotation table ('' = none)")
    ap.add_argument("--supervised", help="supervised baseline model for the rotation table (default: the shipped one)")
    return ap


def run(argv: list[str] | None = None) -> int:
    from ..lifters import default_model_path, load_lifter
    from ..repnet.lifter import MirrorAveraged
    ap = build_parser()
    args = ap.parse_args(argv)
    t_all = time.perf_counter()
    print(machine_line())
    ts = _TestSet(args.quick)
    n = len(ts.gt)
    print(f"Human3.6M {'S9' if args.quick else 'S9, S11'}: {len(ts.sp.names)} sequence-camera pairs, {n} frames, "
          f"{len(ts.actions)} actions; evaluation joints: all h36m17 but Spine (16)\n")
    acts, short = ts.actions, [s for a, s in zip(TH_ACTIONS, _SHORT) if a in ts.actions]
    sh = load_lifter(args.model or default_model_path())
    print(f"model (SH): {sh.path}")
    res_sh = _evaluate(ts, sh, ts.sh2d, ts.shm)
    t0 = time.perf_counter()
    sh_avg = MirrorAveraged(sh)
    res_avg = _evaluate(ts, sh_avg, ts.sh2d, ts.shm)
    t_avg = time.perf_counter() - t0
    res_fit = _evaluate_fit(ts, res_avg, ts.sh2d, ts.shm)
    res_gt = res_nokcs = None
    gt = None
    if args.model_gt:
        gt = load_lifter(args.model_gt)
        print(f"model (GT 2D): {gt.path}")
        res_gt = _evaluate(ts, gt, ts.gt2d, None)
    if args.model_nokcs:
        nk = load_lifter(args.model_nokcs)
        print(f"model (no KCS): {nk.path}")
        res_nokcs = _evaluate(ts, nk, ts.sh2d, ts.shm)
    print()
    hdr = ["Protocol-II (PA-MPJPE mm)"] + short + ["Avg."]
    rows = [_row("thesis RepNet", THESIS["5.2 RepNet"], acts), _row("monocap RepNet (SH)", _per_action(ts, res_sh["pa"]), acts)]
    if res_nokcs:
        rows += [_row("thesis RepNet-noKCS", THESIS["5.2 RepNet-noKCS"], acts),
                 _row("monocap RepNet-noKCS (SH)", _per_action(ts, res_nokcs["pa"]), acts)]
    rows += [_row(AVG_LABEL, _per_action(ts, res_avg["pa"]), acts), _row(FIT_LABEL, _per_action(ts, res_fit["pa"]), acts)]
    rows.append(_row("monocap SH model, GT 2D input", _per_action(ts, _evaluate(ts, sh, ts.gt2d, None)["pa"]), acts))
    if res_gt:
        rows += [_row("thesis RepNet+2DGT", THESIS["5.2 RepNet+2DGT"], acts),
                 _row("monocap RepNet+2DGT", _per_action(ts, res_gt["pa"]), acts)]
    rows.append(_row("monocap RepNet (SH), reflections allowed*", _per_action(ts, res_sh["pa_refl"]), acts))
    if res_gt:
        rows.append(_row("monocap RepNet+2DGT, reflections allowed*", _per_action(ts, res_gt["pa_refl"]), acts))
    print_table("Table 5.2: Protocol II (PA-MPJPE, mm)", hdr, rows)
    print("* Procrustes may also reflect (as the author's released evaluation code does); every other row uses "
          "proper rotations only (PROTOCOLS.md). The gap is the share of depth-mirrored outputs.")
    print(f"{AVG_LABEL}: each frame's lift averaged with the lift of its mirror image (Lifter.lift_mirror_averaged; "
          f"{1000 * t_avg / n:.3f} ms per frame incl. scoring, batched).")
    print(f"{FIT_LABEL}: each frame's pose refined towards its own SH 2D with left/right-symmetric bone lengths "
          f"(monocap.repnet.fit2d; {1000 * res_fit['seconds'] / n:.2f} ms per frame, batched).\n")
    rows = [_row("thesis RepNet", THESIS["5.1 RepNet"], acts), _row("monocap RepNet (SH)", _per_action(ts, res_sh["p1"]), acts),
            _row(AVG_LABEL, _per_action(ts, res_avg["p1"]), acts), _row(FIT_LABEL, _per_action(ts, res_fit["p1"]), acts)]
    if res_gt:
        rows += [_row("thesis RepNet+2DGT", THESIS["5.1 RepNet+2DGT"], acts),
                 _row("monocap RepNet+2DGT", _per_action(ts, res_gt["p1"]), acts)]
    print_table("Table 5.1: Protocol I (MPJPE, mm; rotation from the estimated camera, no alignment)",
                ["Protocol-I (MPJPE mm)"] + short + ["Avg."], rows)
    rows = []
    for label, res, key in (("RepNet (SH)", res_sh, "SH"), ("RepNet (SH) + mirror average", res_avg, "SH"),
                            ("RepNet (SH) + mirror average + fit to 2D", res_fit, "SH"),
                            ("RepNet+2DGT", res_gt, "GT")):
        if res is None:
            continue
        th = THESIS_53[key]
        rows.append([label, th[0], _per_action(ts, res["pa"])["Avg."], th[1], float(np.median(res["pa"])), th[2],
                     res["pck"]])
    print_table("Table 5.3: mean / median PA-MPJPE (mm) and PCK3D@150 (%)",
                ["", "thesis mean", "mean", "thesis median", "median", "thesis PCK3D", "PCK3D"], rows)
    rows = []
    for label, res, key in (("H36M KCS (SH)", res_sh, "KCS"), ("H36M KCS (SH) + mirror average", res_avg, "KCS"),
                            ("H36M KCS (SH) + mirror average + fit to 2D", res_fit, "KCS"),
                            ("H36M noKCS (SH)", res_nokcs, "noKCS"),
                            ("H36M KCS (GT 2D)", res_gt, "GT")):
        if res is None:
            continue
        s = res["sym"]
        rows.append([label, *THESIS_SYM[key], float(s.mean()), float(s.std()), float(s.max())])
    gsym = symmetry_error(ts.gt, ts.skeleton)
    rows.append(["ground truth (S9/S11)", 0.7, 0.8, 2.6, float(gsym.mean()), float(gsym.std()), float(gsym.max())])
    print_table("Table 5.5: symmetry error (mm)", ["", "thesis mean", "thesis std", "thesis max", "mean", "std", "max"],
                rows)
    if res_gt:
        rng = np.random.default_rng(args.seed)
        rows = [_row("thesis GT", THESIS["5.2 RepNet+2DGT"], acts) + list(THESIS_SYM["GT"]),
                _row("monocap GT", _per_action(ts, res_gt["pa"]), acts) +
                [float(res_gt["sym"].mean()), float(res_gt["sym"].std()), float(res_gt["sym"].max())]]
        for sigma in (float(s) for s in args.noise.split(",") if s.strip()):
            r = _evaluate(ts, gt, ts.gt2d + rng.normal(0.0, sigma, ts.gt2d.shape), None)
            sig = int(sigma) if sigma.is_integer() else sigma
            if f"5.6 +N(0,{sig})" in THESIS:
                rows.append(_row(f"thesis GT+N(0,{sig})", THESIS[f"5.6 +N(0,{sig})"], acts) + list(THESIS_SYM[sig]))
            rows.append(_row(f"monocap GT+N(0,{sig})", _per_action(ts, r["pa"]), acts) +
                        [float(r["sym"].mean()), float(r["sym"].std()), float(r["sym"].max())])
        print_table(f"Table 5.6: ground-truth 2D + Gaussian noise (PA-MPJPE mm; symmetry mm), noise seed {args.seed}",
                    ["Protocol-II"] + short + ["Avg.", "sym mean", "sym std", "sym max"], rows)
    # the 17th joint and the known-bad S9 sequences, for the record
    bad = np.isin(ts.seq, [f"S9/{a}" for a in BAD_S9])
    print(f"SH model, all 17 joints: PA-MPJPE {_per_action(ts, res_sh['pa17'])['Avg.']:.2f} mm (16 joints: "
          f"{_per_action(ts, res_sh['pa'])['Avg.']:.2f})")
    if bad.any():
        print(f"SH model on the S9 sequences with misaligned ground truth ({', '.join(BAD_S9)}): "
              f"{res_sh['pa'][bad].mean():.2f} mm vs {res_sh['pa'][~bad].mean():.2f} mm on the other frames "
              f"(kept in every number above)")
    angles = [float(a) for a in args.rotations.split(",") if a.strip()]
    if angles:
        from ..lifters import default_supervised_path
        lifters = {"RepNet (SH)": sh}
        sup = args.supervised or default_supervised_path()
        if Path(sup).is_file():
            lifters["supervised baseline (SH)"] = load_lifter(sup)
        rotation_table(ts, lifters, angles, seed=args.seed)
    _throughput(sh, ts.sh2d, ts.shm)
    _throughput(sh_avg, ts.sh2d, ts.shm, " with the mirror average")
    print(f"\nbench repnet: {time.perf_counter() - t_all:.0f} s wall")
    return 0


def rotate_about_root(W: np.ndarray, degrees: float, root: int = 0) -> np.ndarray:
    """2D poses ``(N, J, 2)`` rotated in the image plane by ``degrees`` about each pose's root."""
    R = rotation_2d(np.deg2rad(degrees))
    c = W[:, root:root + 1]
    return (W - c) @ R.T + c


def rotation_table(ts: _TestSet, lifters: dict, angles, *, n: int = 20000, seed: int = 0) -> None:
    """PA-MPJPE of each lifter on the same ``n`` random test frames with the SH 2D rotated in the
    image plane (PA-MPJPE cannot see that rotation, so an ideal lifter's error does not change)."""
    idx = np.sort(np.random.default_rng(seed).choice(len(ts.gt), size=min(n, len(ts.gt)), replace=False))
    ej = ts.eval_joints
    rows = []
    for label, lifter in lifters.items():
        errs = []
        for a in angles:
            X = lifter.lift(rotate_about_root(ts.sh2d[idx], a, ts.skeleton.root), ts.shm[idx])[0]
            errs.append(float(pa_mpjpe(X[:, ej], ts.gt[idx][:, ej]).mean()))
        upright = errs[angles.index(0.0)] if 0.0 in angles else errs[0]
        rows.append([label, *errs, max(errs) / upright])
    print_table(f"In-plane rotation of the 2D input: PA-MPJPE (mm), {len(idx)} random frames (seed {seed})",
                ["model"] + [f"{a:g} deg" for a in angles] + ["worst / upright"], rows)


def _throughput(lifter, W, m, what: str = "") -> None:
    import torch
    lift = lifter.lift
    N = min(len(W), 20000)
    lift(W[:1000], m[:1000])
    t = time.perf_counter()
    lift(W[:N], m[:N])
    dt = time.perf_counter() - t
    lat = []
    for i in range(200):
        t1 = time.perf_counter()
        lift(W[i:i + 1], m[i:i + 1])
        lat.append(time.perf_counter() - t1)
    print(f"inference{what}: {N / dt:.0f} poses/s batched ({N} poses incl. normalisation, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads); single pose {1000 * np.median(lat):.2f} ms median, "
          f"{1000 * np.percentile(lat, 95):.2f} ms p95")
