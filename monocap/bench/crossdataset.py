"""Weak vs full supervision across datasets: RepNet against a supervised baseline (Martinez et al. 2017).

The thesis (Ch. 5, Sec. 5.8.2) claims that weakly supervised RepNet generalises better to unseen
poses and viewpoints than supervised training on 2D-3D pairs, which memorises the training set.
Both models here are trained on Human3.6M S1/5/6/7/8 Stacked-Hourglass 2D (RepNet unpaired, the
baseline paired) with the same input normalisation and joint set, and are tested on

* Human3.6M S9/S11 (the training distribution): all actions, 4 cameras, SH detections, the code
  path of ``monocap bench repnet``;
* CMU MoCap (unseen subjects, motions and viewpoints): the subject-35 walks, other subjects' walks,
  runs and jumps (13_11 among them), 30 Hz, projected by simulated cameras (PROTOCOLS.md: azimuth
  U(0, 360), elevation U(-10, 30), seeds 0..19), weak perspective and perspective, clean and with
  N(0, 5 px) noise on a 200 px person; plus an elevation sweep up to 75 degrees.

The CMU 2D is built in the SH joint set the models were trained on: h36m17 with the joints that the
mpii16 -> h36m17 map leaves missing (Spine) marked missing.  Metrics on the 16 evaluation joints
(all but Spine): PA-MPJPE (proper rotations; PROTOCOLS.md) and Protocol-I MPJPE against the
root-relative pose in the camera frame.  CMU numbers are means over sequences (each the mean
over its frames and camera paths), Human3.6M numbers the mean of the 15 per-action means.

    monocap bench crossdataset [--model-repnet FILE] [--model-supervised FILE] [--quick] [--seeds 20]
    python -m monocap.bench.crossdataset ...     (until the CLI has the subcommand)
"""
from __future__ import annotations

import shlex
import sys
import time
from typing import Any
from dataclasses import dataclass

import numpy as np

from ..cliargs import OneLineParser, count
from ..metrics import mpjpe, pa_mpjpe
from ..simulate import simulate_observations
from ..skeleton import (
    bone_lengths,
    bones_from_poses,
    convert,
    get_joint_map,
    get_skeleton,
    poses_from_bones,
)
from .common import Sequence3D, cmu_walk35, machine_line, print_table, require_data
from .thesis import MARTINEZ_P1, MARTINEZ_P2

#: CMU columns, in print order.
GROUPS = ("walk35", "walk (other subjects)", "run/jog", "jump", "jump 13_11")
NOISE_PX = 5.0
PERSON_PX = 200.0
ELEVATIONS = (-10.0, 0.0, 15.0, 30.0, 45.0, 60.0, 75.0)


def cmu_sequences(quick: bool = False) -> list[Sequence3D]:
    """Subject-35 walks (cmu/bvh) and the walking/running/jumping sequences of cmu/positions
    (120 -> 30 Hz, h36m17, Y up); the positions copy of 35_01 is left out (it is in walk35)."""
    walks = cmu_walk35()
    out = walks[:3] if quick else walks
    d = require_data("cmu/positions")
    cls = {"walking": "walk (other subjects)", "running": "run/jog", "jumping": "jump"}
    for f in sorted(d.rglob("*.npz")):
        z = np.load(f)
        trial = str(z["cmu_trial"]) if "cmu_trial" in z.files else ""
        if trial == "35_01":
            continue
        group = cls.get(f.parent.name)
        if group is None:
            continue
        name = f"{f.parent.parent.name}/{f.stem}" + (f" ({trial})" if trial else "")
        P = convert(z["positions"].astype(np.float64)[::4], "cmu38", "h36m17")[0]
        if quick and any(s.group == group for s in out):
            continue
        out.append(Sequence3D(name, group, P))
        if trial == "13_11":
            out.append(Sequence3D(name, "jump 13_11", P))
    return out


def h36m_train_bone_lengths() -> np.ndarray:
    """Median h36m17 bone lengths ``(16,)`` (m) of the Human3.6M training subjects S1/5/6/7/8."""
    from ..io.videopose3d import h36m_sequences, load_h36m_3d
    d3 = load_h36m_3d(require_data("h36m") / "data_3d_h36m.npz")
    sk = get_skeleton("h36m17")
    P = np.concatenate([convert(p[::10], "h36m32", "h36m17")[0]
                        for _, _, p in h36m_sequences(d3, ["S1", "S5", "S6", "S7", "S8"], None)])
    return np.median(bone_lengths(P, sk), axis=0)


def retarget(poses: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """h36m17 ``poses (T, J, 3)`` with every bone direction kept and its length set to ``lengths (b,)``
    (root position kept): the same motion on another body, so that a test isolates poses and views
    from the datasets' different joint definitions and proportions."""
    sk = get_skeleton("h36m17")
    B = bones_from_poses(poses, sk)
    B = B / np.maximum(np.linalg.norm(B, axis=-1, keepdims=True), 1e-9) * np.asarray(lengths)[:, None]
    return poses_from_bones(B, sk) + poses[:, sk.root:sk.root + 1]


@dataclass
class _Cond:
    label: str
    projection: str = "weak"
    noise_px: float = 0.0
    elevation: float | None = None
    retargeted: bool = False


def _sh_missing() -> np.ndarray:
    """h36m17 joints that Stacked-Hourglass (mpii16) detections do not have (mask 0 after convert)."""
    sk = get_skeleton("h36m17")
    return np.isin(sk.joints, get_joint_map("mpii16", "h36m17").missing)


def _cmu_eval(seqs, lifters: dict, cond: _Cond, seeds, ej, lengths=None) -> dict:
    """Per model and group: mean over sequences of (PA-MPJPE, MPJPE) in mm; one lift per model."""
    sk = get_skeleton("h36m17")
    miss = _sh_missing()
    Ws, Gs, owners = [], [], []
    for k, s in enumerate(seqs):
        P = retarget(s.poses, lengths) if cond.retargeted else s.poses
        for seed in seeds:
            obs = simulate_observations(P, sk, seed=seed, projection=cond.projection,
                                        person_height_px=PERSON_PX, elevation=cond.elevation)
            W = obs.keypoints_2d_clean
            if cond.noise_px > 0:
                W = W + np.random.default_rng(10000 + seed).normal(0.0, cond.noise_px, W.shape)
            Ws.append(W)
            Gs.append(obs.poses_cam)
            owners.append(np.full(len(W), k))
    W, G, owner = np.concatenate(Ws), np.concatenate(Gs), np.concatenate(owners)
    vis = np.ones(W.shape[:2])
    vis[:, miss] = 0.0
    out = {}
    for name, lf in lifters.items():
        if lf is None:
            X, p1 = _mean_pose(len(G), lengths if cond.retargeted else None), np.full(len(G), np.nan)
        else:
            X, K, _, _ = lf.lift(W, vis)
            p1 = mpjpe(lf.poses_camera_frame(X, K)[:, ej], G[:, ej], root=None)
        pa = pa_mpjpe(X[:, ej], G[:, ej])
        refl = pa_mpjpe(X[:, ej], G[:, ej], allow_reflection=True)
        per_seq = {k: tuple(m[owner == k].mean() for m in (pa, p1, refl)) for k in range(len(seqs))}
        res = {}
        for g in GROUPS:
            ks = [k for k, s in enumerate(seqs) if s.group == g]
            if ks:
                res[g] = tuple(float(np.mean([per_seq[k][i] for k in ks])) for i in range(3))
        res["mean"] = tuple(float(np.mean([res[g][i] for g in GROUPS if g in res and g != "jump 13_11"]))
                            for i in range(3))
        out[name] = res
    return out


def _mean_pose(n: int, lengths=None) -> np.ndarray:
    """The h36m17 rest pose (the mean of CMU walks of subjects other than 35) for every frame."""
    sk = get_skeleton("h36m17")
    P = np.asarray(sk.rest_pose, dtype=np.float64)[None]
    P = retarget(P, lengths) if lengths is not None else P
    return np.broadcast_to(P[0] - P[0, sk.root], (n, *P.shape[1:]))


def _h36m(lifters: dict, quick: bool) -> dict:
    from .repnet import (
        _SHORT,
        TH_ACTIONS,
        THESIS,
        _evaluate,
        _per_action,
        _row,
        _TestSet,
    )
    ts = _TestSet(quick)
    print(f"Human3.6M {'S9 (quick: 4 actions)' if quick else 'S9, S11'}: {len(ts.sp.names)} sequence-camera pairs, "
          f"{len(ts.gt)} frames, {len(ts.actions)} actions; evaluation joints: all h36m17 but Spine (16)\n")
    acts = ts.actions
    short = [s for a, s in zip(TH_ACTIONS, _SHORT) if a in acts]
    res = {name: _evaluate(ts, lf, ts.sh2d, ts.shm) for name, lf in lifters.items()}
    res_gt = {name: _evaluate(ts, lf, ts.gt2d, None) for name, lf in lifters.items()}
    mart2 = dict(zip((*TH_ACTIONS, "Avg."), MARTINEZ_P2))
    mart1 = dict(zip((*TH_ACTIONS, "Avg."), MARTINEZ_P1))
    th1 = {"RepNet": "5.1 RepNet"}
    rows = [_row("thesis RepNet (Table 5.2)", THESIS["5.2 RepNet"], acts),
            _row("thesis Martinez et al. [51] (Table 5.2)", mart2, acts)]
    rows += [_row(f"monocap {n} (SH)", _per_action(ts, r["pa"]), acts) for n, r in res.items()]
    rows += [_row(f"monocap {n}, GT 2D input", _per_action(ts, r["pa"]), acts) for n, r in res_gt.items()]
    rows += [_row(f"monocap {n} (SH), reflections allowed", _per_action(ts, r["pa_refl"]), acts) for n, r in res.items()]
    print_table("Human3.6M S9/S11: Protocol II (PA-MPJPE, mm)", ["PA-MPJPE mm"] + short + ["Avg."], rows)
    rows = [_row("thesis RepNet (Table 5.1)", THESIS[th1["RepNet"]], acts),
            _row("thesis Martinez et al. [51] (Table 5.1)", mart1, acts)]
    rows += [_row(f"monocap {n} (SH)", _per_action(ts, r["p1"]), acts) for n, r in res.items()]
    print_table("Human3.6M S9/S11: Protocol I (MPJPE, mm; RepNet rotated by its estimated camera, the baseline "
                "predicts the camera frame)", ["MPJPE mm"] + short + ["Avg."], rows)
    return {n: (_per_action(ts, r["pa"])["Avg."], _per_action(ts, r["p1"])["Avg."]) for n, r in res.items()}


def build_parser() -> OneLineParser:
    """The options of ``monocap bench crossdataset``."""
    ap = OneLineParser(prog="monocap bench crossdataset", description=__doc__.splitlines()[0])
    ap.add_argument("--model-repnet", help="RepNet model (default: the shipped one)")
    ap.add_argument("--model-supervised", help="supervised-baseline model (default: the shipped one)")
    ap.add_argument("--quick", action="store_true", help="Human3.6M S9 four actions; 3 walks + 1 sequence per "
                    "CMU class; 2 camera seeds (about 1-2 minutes)")
    ap.add_argument("--seeds", type=count, default=20, help="camera paths per CMU sequence (seeds 0..N-1)")
    ap.add_argument("--no-h36m", action="store_true", help="skip the Human3.6M part")
    return ap


def run(argv: list[str] | None = None) -> int:
    from ..lifters import default_model_path, default_supervised_path, load_lifter
    ap = build_parser()
    args = ap.parse_args(argv)
    t_all = time.perf_counter()
    argv_used = sys.argv[1:] if argv is None else argv
    print(f"command: python -m monocap.bench.crossdataset {' '.join(shlex.quote(a) for a in argv_used)}".rstrip())
    print(machine_line())
    rp = load_lifter(args.model_repnet or default_model_path())
    sup = load_lifter(args.model_supervised or default_supervised_path())
    from ..repnet.lifter import MirrorAveraged
    # "RepNet + mirror average": what monocap lift and reconstruct_repnet run (MIRROR_AVERAGE)
    lifters: dict[str, Any] = {"RepNet": rp, "RepNet + mirror average": MirrorAveraged(rp), "supervised": sup}
    for n, lf in lifters.items():
        print(f"model {n}: {lf.path} (format {lf.header['format']}; ignored joints {lf.header.get('ignored_joints')})")
    import torch
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads\n")
    sk = get_skeleton("h36m17")
    miss = _sh_missing()
    ej = np.flatnonzero(~miss)
    h36m = {} if args.no_h36m else _h36m(lifters, args.quick)

    t0 = time.perf_counter()
    seqs = cmu_sequences(args.quick)
    seeds = list(range(2 if args.quick else args.seeds))
    by_group = {g: [s for s in seqs if s.group == g] for g in GROUPS}
    counts = ", ".join(f"{g}: {len(v)} seq / {sum(len(s.poses) for s in v)} frames" for g, v in by_group.items())
    print(f"CMU: {len(seqs)} sequence entries, 30 Hz ({counts}); camera seeds {seeds[0]}..{seeds[-1]} per sequence; "
          f"person {PERSON_PX:.0f} px tall; noise N(0, {NOISE_PX:g} px) with seed 10000 + camera seed; 2D joints "
          f"{', '.join(sk.joints[j] for j in np.flatnonzero(miss))} missing as in the SH detections "
          f"({time.perf_counter() - t0:.1f} s to load)\n")
    nz = f"+N(0,{NOISE_PX:g}px)"
    conds = [_Cond("weak, clean"), _Cond(f"weak, {nz}", noise_px=NOISE_PX),
             _Cond("perspective 5 m, clean", "perspective"), _Cond(f"perspective 5 m, {nz}", "perspective", NOISE_PX)]
    lengths = None
    if not args.no_h36m:
        lengths = h36m_train_bone_lengths()
        conds += [_Cond("H36M bones: weak, clean", retargeted=True),
                  _Cond(f"H36M bones: weak, {nz}", noise_px=NOISE_PX, retargeted=True),
                  _Cond("H36M bones: perspective 5 m, clean", "perspective", retargeted=True),
                  _Cond(f"H36M bones: perspective 5 m, {nz}", "perspective", NOISE_PX, retargeted=True)]
        print("'H36M bones' rows: every CMU pose retargeted to the median bone lengths of the Human3.6M training "
              f"subjects ({', '.join(f'{v:.3f}' for v in lengths)} m), bone directions kept: the same unseen "
              "motions and views without the two datasets' different joint definitions and proportions.\n")
    all_lifters = {**lifters, "CMU mean walk pose (no lifting)": None}
    results = {c.label: _cmu_eval(seqs, all_lifters, c, seeds, ej, lengths) for c in conds}
    groups = [g for g in GROUPS if by_group[g]]
    for i, title in ((0, "CMU MoCap, simulated cameras: PA-MPJPE (mm)"),
                     (1, "CMU MoCap, simulated cameras: Protocol-I MPJPE (mm, camera frame)"),
                     (2, ("CMU MoCap, simulated cameras: PA-MPJPE with reflections allowed (mm; depth-mirrored "
                         "outputs forgiven, as in the author's evaluation code)"))):
        rows = []
        for c in conds:
            for n, lifter in all_lifters.items():
                if i > 0 and lifter is None:
                    continue
                r = results[c.label][n]
                rows.append([c.label, n] + [r[g][i] for g in groups] + [r["mean"][i]])
        print_table(title, ["2D input", "model"] + groups + ["mean of classes*"], rows)
    print("* mean of the walk35, walk (other subjects), run/jog and jump columns (13_11 is inside 'jump').\n")

    el_seeds = seeds[:max(1, len(seeds) // 2)]
    sweep: dict[str, list] = {n: [n] for n in all_lifters}
    for el in (ELEVATIONS[1::2] if args.quick else ELEVATIONS):
        r = _cmu_eval(seqs, all_lifters, _Cond(f"el {el}", elevation=el, retargeted=lengths is not None), el_seeds,
                      ej, lengths)
        for n in all_lifters:
            sweep[n].append(r[n]["mean"][0])
    print_table(f"CMU MoCap, elevation sweep ({'H36M bones, ' if lengths is not None else ''}weak perspective, clean, "
                f"random azimuth, seeds {el_seeds[0]}..{el_seeds[-1]}): PA-MPJPE (mm), mean of classes",
                ["model"] + [f"el {e:g}°" for e in (ELEVATIONS[1::2] if args.quick else ELEVATIONS)],
                list(sweep.values()))
    print("Human3.6M's four cameras see the pelvis from 6-9 degrees above (median per camera and subject, "
          "4.3-5.9 m away; cameras.h5), so every training view is near el 0-15; PROTOCOLS.md's CMU range is "
          "-10..30 degrees.\n")

    if h36m:
        rows = []
        for n in lifters:
            row = [n, h36m[n][0]]
            for cname in ("weak, clean", f"weak, {nz}", "H36M bones: weak, clean", f"H36M bones: weak, {nz}"):
                v = results[cname][n]["mean"][0]
                row += [v, v / h36m[n][0]]
            rows.append(row + [h36m[n][1], results["H36M bones: weak, clean"][n]["mean"][1]])
        print_table("Summary: Human3.6M S9/S11 (training distribution) vs CMU (unseen poses and views), PA-MPJPE mm "
                    "and ratio to Human3.6M", ["model", "H36M", "CMU", "ratio", f"CMU {nz}", "ratio", "CMU H36M-bones",
                                               "ratio", f"CMU H36M-bones {nz}", "ratio", "H36M MPJPE",
                                               "CMU H36M-bones MPJPE"], rows)
    print(f"bench crossdataset: {time.perf_counter() - t_all:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(run())
