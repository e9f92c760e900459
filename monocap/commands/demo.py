"""``monocap demo`` (the embedded CMU walk through a simulated camera, reconstructed and scored) and
``monocap skeletons`` (the built-in skeletons and joint maps)."""
from __future__ import annotations

import time

from ..cliargs import check_output, fraction, non_negative, non_negative_count
from .reconstruct import last_value

__all__ = ["add_parser", "run", "run_skeletons"]

#: Human3.6M S9/S11 PA-MPJPE (mm) from the Stacked-Hourglass 2D (docs/bench_repnet.md); the mean-pose-depth
#: baseline scores 115.7 mm there (all 232 sequence-camera pairs, 16 joints without Spine, Spine's 2D
#: filled midway between Hip and Thorax)
_H36M_PA_MM = {"repnet": 81.2, "supervised": 60.0}
#: the demo's options of a method (the pca methods need a basis: the shipped walk ones; the demo's walker,
#: CMU subject 35, is in neither, so the per-frame model gets walk-wide, the form made for new people)
_DEMO_KW = {"pca": {"basis": "walk-wide"}, "pca-periodic": {"basis": "walk"}, "pca-auto": {"basis": "walk"}}


def add_parser(sub) -> None:
    """``monocap demo`` and ``monocap skeletons``."""
    from ..registry import METHODS
    p = sub.add_parser("demo", help="reconstruct the embedded CMU walk from a simulated camera")
    p.add_argument("--method", choices=sorted(METHODS), default="kcs", help="reconstruction method (pca uses the "
                   "shipped walk-wide basis, pca-periodic and pca-auto walk; repnet the shipped model)")
    p.add_argument("--seed", type=non_negative_count, default=0)
    p.add_argument("--noise", type=non_negative, default=0.0, help="noise, %% of the largest 2D range of motion")
    p.add_argument("--missing", type=fraction, default=0.0, help="fraction of missing joints")
    p.add_argument("-o", "--output", help="also write the reconstruction as a monocap npz")

    p = sub.add_parser("skeletons", help="list built-in skeletons and joint maps")
    p.add_argument("-v", "--verbose", action="store_true")
    p.add_argument("--map", nargs=2, metavar=("FROM", "TO"), help="print the joint-by-joint mapping")


def run(args) -> int:
    """``monocap demo``."""
    from ..data import demo_walk
    from ..io.npz import save_monocap_npz
    from ..methods import reconstruct_mean_depth
    from ..metrics import evaluate_all, pa_mpjpe
    from ..registry import METHODS
    from ..simulate import simulate_observations

    if args.output is not None:
        check_output(args.output)
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=args.seed, noise_pct=args.noise, occlusion=args.missing)
    print(f"demo: CMU 35_01 walk, {len(P)} frames at 30 Hz, {sk.num_joints} joints ({sk.name}); simulated "
          f"weak-perspective camera seed {args.seed}: azimuth {obs.params['azimuth_deg']:.1f} deg, elevation "
          f"{obs.params['elevation_deg']:.1f} deg, drift {obs.params['drift_deg_per_frame']:+.3f} deg/frame, "
          f"noise {args.noise}% , missing {args.missing * 100:.0f}%")
    t0 = time.perf_counter()
    rec = METHODS[args.method](obs.keypoints_2d, sk, obs.confidence, **_DEMO_KW.get(args.method, {}))
    dt = time.perf_counter() - t0
    res = evaluate_all(rec.poses_3d, P, sk)
    base = float(pa_mpjpe(reconstruct_mean_depth(obs.keypoints_2d, sk, obs.confidence).poses_3d, P).mean())
    its = rec.diagnostics.get("iterations")
    rep = last_value(rec.diagnostics.get("reprojection_px"))
    lift_s = rec.diagnostics.get("lift_s")     # repnet: the lifting alone, without importing torch
    timing = (f"{dt:.3f} s, of which {dt - lift_s:.3f} s importing torch and loading the model, {lift_s:.4f} s lifting "
              f"({len(P) / lift_s:.0f} frames/s)" if lift_s else f"{dt:.3f} s ({len(P) / dt:.0f} frames/s)")
    print(f"{args.method} reconstruction: {timing}"
          + (f", {its} iterations" if its is not None else "") + (f", reprojection error {rep:.2f} px" if rep is not None else ""))
    why = ""
    if args.method in _H36M_PA_MM and res["pa_mpjpe_mm"] > base:
        # a learned single-frame lifter off its training data, against a baseline handed the exact x, y
        why = (f"; {args.method} trails the baseline here because it learned from Human3.6M's detected 2D and this is "
               f"a CMU walk through a synthetic camera, where the baseline is given every joint's exact x, y and "
               f"guesses only depth (on Human3.6M S9/S11 with detected 2D that baseline scores 115.7 mm, "
               f"{args.method} {_H36M_PA_MM[args.method]:.1f} mm: README 'Which lifter')")
    print(f"PA-MPJPE {res['pa_mpjpe_mm']:.1f} mm (baseline mean-pose depth: {base:.1f} mm), "
          f"PCK3D {res['pck3d_150mm_pct']:.1f} %, bone-length std {res['bone_length_std_mm']:.1f} mm{why}")
    if args.output:
        save_monocap_npz(args.output, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence,
                         poses_3d=rec.poses_3d, skeleton=sk, fps=30.0, cameras=rec.cameras,
                         translations=rec.translations, ground_truth_poses_3d=P)
        print(f"wrote {args.output}")
    return 0


def run_skeletons(args) -> int:
    """``monocap skeletons``."""
    from ..skeleton import get_joint_map, get_skeleton, list_skeletons
    for n in list_skeletons():
        s = get_skeleton(n)
        print(f"{n}: {s.num_joints} joints, {s.num_bones} bones, rest pose: {'yes' if s.rest_pose is not None else 'no'}")
        if args.verbose:
            print("   " + ", ".join(f"{i} {j}" for i, j in enumerate(s.joints)))
    if args.map:
        src, dst = args.map
        print("\n".join(get_joint_map(src, dst).doc))
    return 0
