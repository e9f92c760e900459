"""``monocap`` command line: thin wrappers that parse arguments, call the library and print.

    monocap demo
    monocap reconstruct INPUT.npz --method kcs [--skeleton NAME | --skeleton-file F.json] -o OUT.npz
    monocap evaluate PRED.npz GT.npz [--json]
    monocap reconstruct INPUT.npz --method pca|pca-periodic --basis walk|run|jump|BASIS.npz [--beta B] -o OUT.npz
    monocap basis fit FILES... [--skeleton h36m17] [-k 6] -o BASIS.npz
    monocap bench kcs [--paths N] [--quick] [--scaling]
    monocap bench repnet [--model M] [--model-gt M] [--model-nokcs M] [--quick]
    monocap train repnet --h36m DIR [--input-2d sh|gt] [--no-kcs] -o MODEL.safetensors
    monocap classify INPUT.npz --basis walk|run|BASIS.npz [--window W] [--threshold X] [--json]
                     [-o OUT.npz [--nonperiodic-basis jump|BASIS.npz]]
    monocap skeletons
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from .cliargs import (OneLineParser, add_lift_options, check_lift_options, check_output, count, filter_spec,
                      fraction, non_negative, non_negative_count, number, positive)
from .bench.registry import NAMES as BENCHMARKS
from .errors import InputError, Terminated

__all__ = ["main"]

log = logging.getLogger("monocap.cli")


def _fail(msg: str) -> int:
    print(f"monocap: error: {msg}", file=sys.stderr)
    return 2


def _last(values) -> float | None:
    """The final entry of a diagnostics series (a list, an array or one number), or None."""
    a = np.atleast_1d(np.asarray(values if values is not None else [], dtype=np.float64))
    return float(a[-1]) if a.size else None


def _skeleton_from_args(args, default):
    from .skeleton import get_skeleton, load_skeleton_file
    if getattr(args, "skeleton_file", None):
        return load_skeleton_file(args.skeleton_file)
    if getattr(args, "skeleton", None):
        return get_skeleton(args.skeleton)
    return default


def _method_kwargs(args) -> dict:
    kw = {}
    if args.method == "kcs":
        for name in ("lam", "iterations", "gamma", "length_slack", "camera_regime"):
            v = getattr(args, name, None)
            if v is not None:
                kw[name] = v
        if args.no_bone_step:
            kw["bone_step"] = False
    elif args.method in ("pca", "pca-periodic", "pca-auto"):
        names = (("beta",) if args.method == "pca-auto" else
                 ("iterations", "gamma") + (("beta",) if args.method == "pca" else ()))
        for name in names:
            v = getattr(args, name, None)
            if v is not None:
                kw[name] = v
        if getattr(args, "basis", None):
            kw["basis"] = args.basis
        if getattr(args, "basis_k", None) is not None and args.method != "pca-auto":
            kw["k"] = args.basis_k
        if args.method == "pca" and getattr(args, "relative_variance", False):
            kw["relative_variance"] = True
        if args.method == "pca-periodic" and getattr(args, "offset", False):
            kw["offset"] = True
    elif args.method in ("repnet", "supervised") and getattr(args, "model", None):
        kw["model"] = args.model
    return kw


def cmd_reconstruct(args) -> int:
    from .io.npz import load_monocap_npz, save_monocap_npz
    from .registry import METHODS
    from .skeleton import convert

    inp = Path(args.input)
    out = Path(args.output)
    check_output(args.output, inp)
    d = load_monocap_npz(inp)
    if d["keypoints_2d"] is None:
        return _fail(f"{inp}: no 'keypoints_2d' to reconstruct from")
    skel = _skeleton_from_args(args, d["skeleton"])
    W, conf = d["keypoints_2d"], d["confidence"]
    if skel.name != d["skeleton"].name or skel.num_joints != d["skeleton"].num_joints:
        if skel.joints == d["skeleton"].joints:
            pass
        else:
            try:
                W, conf = convert(W, d["skeleton"].name, skel.name, conf)
            except KeyError as e:
                return _fail(f"input skeleton {d['skeleton'].name!r} does not match --skeleton {skel.name!r} and "
                             f"{e.args[0]}")
    if args.person_fit and args.method in ("repnet", "supervised"):
        return _fail(f"--person-fit applies to the sequence methods, not {args.method} (single frames)")
    fn = METHODS[args.method]
    t0 = time.perf_counter()
    rec = fn(W, skel, conf, **_method_kwargs(args))
    if args.person_fit:
        from .refine import fit_person
        rec = fit_person(W, skel, rec, conf)
        rec.diagnostics.update(method=f"{args.method} + person fit", person_fit=True)
    dt = time.perf_counter() - t0
    if rec.skeleton.joints != skel.joints:      # the method lifted on its own joint set (repnet)
        W, conf = convert(W, skel.name, rec.skeleton.name, conf)
        skel = rec.skeleton
    diag = dict(rec.diagnostics)
    extra = {
        "cameras": rec.cameras, "translations": rec.translations,
        "input_keypoints_2d": d["keypoints_2d"],
        "reprojection_px": np.atleast_1d(np.asarray(diag.get("reprojection_px", []), dtype=np.float64)),
        "diagnostics_json": json.dumps({k: v for k, v in diag.items() if k != "reprojection_px"}, default=float),
    }
    if d["confidence"] is not None:
        extra["input_confidence"] = d["confidence"]
    if d["poses_3d"] is not None:
        extra["input_poses_3d"] = d["poses_3d"]
    save_monocap_npz(out, keypoints_2d=W, confidence=conf, poses_3d=rec.poses_3d, skeleton=skel, fps=d["fps"],
                     **extra)
    rep = _last(diag.get("reprojection_px"))
    T = W.shape[0]
    log.info(f"{args.method}: {T} frames, {skel.num_joints} joints ({skel.name}) in {dt:.3f} s "
             f"({T / max(dt, 1e-9):.0f} frames/s)" + (f"; reprojection error {rep:.2f} px" if rep is not None else "")
             + f" -> {out}")
    return 0


def cmd_evaluate(args) -> int:
    from .io.npz import load_monocap_npz
    from .metrics import evaluate_all
    p = load_monocap_npz(args.prediction)
    g = load_monocap_npz(args.ground_truth)
    for name, d in ((args.prediction, p), (args.ground_truth, g)):
        if d["poses_3d"] is None:
            return _fail(f"{name}: no 'poses_3d' to evaluate")
    ps, gs = p["skeleton"], g["skeleton"]
    if ps.joints != gs.joints or tuple(ps.parents) != tuple(gs.parents):
        return _fail(f"prediction skeleton {ps.name!r} ({ps.num_joints} joints) differs from the ground truth's "
                     f"{gs.name!r} ({gs.num_joints} joints); metrics need the same joints in both: convert one "
                     f"(monocap.skeleton.convert, `monocap skeletons --map FROM TO`) and evaluate again")
    if p["poses_3d"].shape != g["poses_3d"].shape:
        return _fail(f"prediction poses {p['poses_3d'].shape} and ground truth {g['poses_3d'].shape} differ in shape")
    joints = None
    conf = p.get("confidence")
    if conf is not None and np.shape(conf) == p["poses_3d"].shape[:2]:
        never = np.flatnonzero((np.asarray(conf) > 0).sum(0) == 0)
        if never.size:                  # filled from a prior, never observed: not scored as observed
            joints = [j for j in range(gs.num_joints) if j not in set(never.tolist())]
            print(f"evaluate: {', '.join(gs.joints[j] for j in never)} never observed in the prediction's input "
                  f"(confidence 0 in every frame): left out of the error metrics", file=sys.stderr)
    res = evaluate_all(p["poses_3d"], g["poses_3d"], g["skeleton"], allow_reflection=args.allow_reflection,
                       joints=joints)
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:>22}: {v:.3f}" if isinstance(v, float) else f"{k:>22}: {v}")
    return 0


#: Human3.6M S9/S11 PA-MPJPE (mm) from the Stacked-Hourglass 2D (docs/bench_repnet.md); the mean-pose-depth
#: baseline scores 115.7 mm there (all 232 sequence-camera pairs, 16 joints without Spine, Spine's 2D
#: filled midway between Hip and Thorax)
_H36M_PA_MM = {"repnet": 79.8, "supervised": 60.0}
_DEMO_KW = {"pca": {"basis": "walk"}, "pca-periodic": {"basis": "walk"}, "pca-auto": {"basis": "walk"}}


def cmd_demo(args) -> int:
    from .io.npz import save_monocap_npz
    from .methods import reconstruct_mean_depth
    from .registry import METHODS
    from .metrics import evaluate_all, pa_mpjpe
    from .simulate import simulate_observations

    from .data import demo_walk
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
    rep = _last(rec.diagnostics.get("reprojection_px"))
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


def cmd_skeletons(args) -> int:
    from .skeleton import get_joint_map, get_skeleton, list_skeletons
    for n in list_skeletons():
        s = get_skeleton(n)
        print(f"{n}: {s.num_joints} joints, {s.num_bones} bones, rest pose: {'yes' if s.rest_pose is not None else 'no'}")
        if args.verbose:
            print("   " + ", ".join(f"{i} {j}" for i, j in enumerate(s.joints)))
    if args.map:
        src, dst = args.map
        print("\n".join(get_joint_map(src, dst).doc))
    return 0


def _load_training_poses(path: Path, skeleton, fps: float) -> np.ndarray:
    """3D poses ``(T, J, 3)`` on ``skeleton`` from a BVH file or a monocap npz with poses_3d."""
    from .io.npz import load_monocap_npz
    from .errors import InputError
    from .skeleton import convert
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        from .io.bvh import read_bvh
        mo = read_bvh(path)
        if fps and mo.fps != fps:
            mo = mo.resample(fps)
        return mo.convert(skeleton.name).poses_3d
    if suffix == ".npz":
        d = load_monocap_npz(path)
        if d["poses_3d"] is None:
            raise InputError(f"{path}: no 'poses_3d' to learn a basis from")
        src = d["skeleton"]
        if src.joints == skeleton.joints:
            return d["poses_3d"]
        try:
            return convert(d["poses_3d"], src.name, skeleton.name)[0]
        except KeyError as e:
            raise InputError(f"{path}: skeleton {src.name!r} cannot be converted to {skeleton.name!r}: "
                             f"{e.args[0]}") from None
    raise InputError(f"{path}: unsupported training file (use .bvh or a monocap .npz with poses_3d; "
                     f"ASF/AMC: convert to a monocap npz first)")


def cmd_basis(args) -> int:
    from .methods.pca.basis import fit_basis, save_basis
    from .skeleton import get_skeleton
    skel = get_skeleton(args.skeleton)
    out = Path(args.output)
    check_output(args.output)
    files = [Path(f) for f in args.files]
    if any(out.resolve() == f.resolve() for f in files):
        return _fail(f"output {str(out)!r} is one of the inputs; choose another name")
    seqs = [_load_training_poses(f, skel, args.fps) for f in files]
    b = fit_basis(seqs, skel, args.k, align=not args.no_align, sources=[f.name for f in files])
    save_basis(b, out)
    n = sum(len(s) for s in seqs)
    print(f"basis: {len(files)} file(s), {n} poses, {skel.name}, k={b.k} "
          f"({100 * b.explained_variance.sum() / b.total_variance:.1f} % of the variance) -> {out}")
    return 0


def cmd_classify(args) -> int:
    from .methods.pca.classify import DEFAULT_THRESHOLD, classify_motion
    from .io.npz import load_monocap_npz
    inp = Path(args.input)
    out = Path(args.output) if args.output is not None else None
    if out is not None:
        check_output(args.output, inp)
    d = load_monocap_npz(inp)
    if d["keypoints_2d"] is None:
        return _fail(f"{inp}: no 'keypoints_2d' to classify")
    skel = d["skeleton"]
    threshold = DEFAULT_THRESHOLD if args.threshold is None else args.threshold
    t0 = time.perf_counter()
    segs = classify_motion(d["keypoints_2d"], skel, d["confidence"], basis=args.basis, window=args.window,
                           threshold=threshold, stride=args.stride)
    dt = time.perf_counter() - t0
    if args.json:
        print(json.dumps([{"start": s.start, "end": s.end, "label": s.label, "error_px": s.error_px,
                           "error_rel": s.error_rel} for s in segs]))
    else:
        T = d["keypoints_2d"].shape[0]
        print(f"classify: {T} frames, basis {args.basis}, window {args.window}, threshold {threshold:g} of the "
              f"person's 2D height ({dt:.1f} s)")
        print("frames       label        periodic-model 2D error")
        for s in segs:
            print(s)
    if args.output:
        from .methods.pca.classify import reconstruct_pca_auto
        from .io.npz import save_monocap_npz
        rec = reconstruct_pca_auto(d["keypoints_2d"], skel, d["confidence"], basis=args.basis,
                                   nonperiodic_basis=args.nonperiodic_basis, threshold=threshold,
                                   window=args.window, segments=segs)
        extra = {"cameras": rec.cameras, "translations": rec.translations,
                 "diagnostics_json": json.dumps(rec.diagnostics, default=float)}
        if d["poses_3d"] is not None:
            extra["input_poses_3d"] = d["poses_3d"]
        save_monocap_npz(out, keypoints_2d=d["keypoints_2d"], confidence=d["confidence"], poses_3d=rec.poses_3d,
                         skeleton=skel, fps=d["fps"], **extra)
        if not args.json:
            print(f"pca-auto reconstruction ({', '.join(x['method'] for x in rec.diagnostics['segments'])}) -> {out}")
    return 0


def cmd_plot(args) -> int:
    from .io.npz import load_monocap_npz
    from . import plots
    check_output(args.output, args.input)
    d = load_monocap_npz(args.input)
    try:
        if args.what == "convergence":
            rep = d.get("reprojection_px")
            if rep is None or np.asarray(rep).size == 0:
                return _fail(f"{args.input}: no 'reprojection_px'; plot the output of `monocap reconstruct`")
            out = plots.plot_convergence(args.output, rep, title=f"convergence: {Path(args.input).name}")
            print(f"wrote {out} ({np.asarray(rep).size} steps, final reprojection error {float(np.asarray(rep)[-1]):.2f} px)")
            return 0
        if d["poses_3d"] is None:
            return _fail(f"{args.input}: no 'poses_3d' to plot")
        if args.what == "skeletons":
            out = plots.plot_skeleton_grid(args.output, d["poses_3d"], d["skeleton"], count=args.frames,
                                           title=Path(args.input).name)
        elif args.what == "bones":
            out = plots.plot_bone_lengths(args.output, d["poses_3d"], d["skeleton"], fps=d["fps"],
                                          title=Path(args.input).name)
        else:
            if not args.ground_truth:
                return _fail("plot errors: give --ground-truth GT.npz (a monocap npz with poses_3d)")
            g = load_monocap_npz(args.ground_truth)
            if g["poses_3d"] is None:
                return _fail(f"{args.ground_truth}: no 'poses_3d'")
            out = plots.plot_joint_errors(args.output, d["poses_3d"], g["poses_3d"], d["skeleton"],
                                          title=Path(args.input).name)
    except ImportError as e:
        return _fail(str(e))
    print(f"wrote {out}")
    return 0


def cmd_lift(args) -> int:
    from .pipeline import run_lift
    check_output(args.output, args.input, folder=True)
    refine = None if args.refine == "auto" else args.refine == "on"
    fit_2d = None if args.fit_2d == "auto" else args.fit_2d == "on"
    check_lift_options(args)
    opts = {"basis": args.basis} if args.basis else {}
    inputs = args.input if len(args.input) > 1 else args.input[0]
    rep = run_lift(inputs, args.output, method=args.method, model=args.model, method_options=opts,
                   refine=refine, fit_2d=fit_2d, mode=args.mode, focal=args.focal,
                   fps=args.fps, render=args.render, tracking=None if args.tracking == "auto" else args.tracking == "on",
                   people=args.people, track_gap=args.track_gap, track_min=args.track_min, formats=args.formats,
                   progress=not args.quiet, log=log.info, filter_spec=filter_spec(args))
    ts = rep["timings_s"]
    parts = [f"{k[:-2]} {v:.2f} s" for k, v in ts.items() if k != "total_s"]
    extras = [x for x, on in ((" + temporal refinement", rep["refined"]), (" + fit to the 2D", rep.get("fit_2d")))
              if on]
    log.info(f"{len(args.input)} input(s), {rep['frames']} frame(s) as {rep['mode']}, {rep['lifted']} lifted with "
             f"{rep['method']}{''.join(extras)}; {', '.join(parts)}; "
             f"{rep['frames'] / max(ts['total_s'], 1e-9):.1f} frames/s end to end")
    for tr in (rep.get("people") or {}).get("tracks") or ():
        log.info(f"person {tr['person']}: frames {tr['first_frame']}-{tr['last_frame']}, {tr['frames_detected']} "
                 f"detected, {tr['frames_bridged']} bridged, "
                 + (f"{tr['lifted']} lifted" if "lifted" in tr else f"not lifted: {tr.get('error')}"))
    if rep["failed"]:
        shown = list(rep["failed"].items())[:5]
        log.warning(f"{len(rep['failed'])} frame(s) not lifted: " + "; ".join(f"{k}: {v}" for k, v in shown)
                    + (" ..." if len(rep["failed"]) > 5 else "") + " (all in report.json)")
    log.info(f"outputs in {args.output}: " + ", ".join(Path(v).name for v in rep["outputs"].values()) + ", report.json")
    return 0


def _cmd_batch(args) -> int:
    from .batch_cli import cmd_batch
    return cmd_batch(args)


def _cmd_train(args) -> int:
    from .repnet.cli import cmd_train
    return cmd_train(args)


def cmd_bench(args, rest) -> int:
    """``monocap bench NAME ...``: the benchmark's own parser reads everything after NAME."""
    from .bench.registry import get
    return get(args.which).run(rest)


def add_bench_parser(sub) -> None:
    """``monocap bench NAME``, one sub-command per benchmark of :mod:`monocap.bench.registry` (its
    help line says what it reproduces; ``monocap bench NAME -h`` prints the benchmark's options)."""
    from .bench.registry import BENCHMARKS
    p = sub.add_parser("bench", help="reproduce thesis tables (needs ../shared/data); `monocap bench NAME -h` "
                       "lists a benchmark's options")
    names = p.add_subparsers(dest="which", metavar="NAME", required=True)
    for b in BENCHMARKS:
        names.add_parser(b.name, help=b.tables, add_help=False)


def build_parser() -> argparse.ArgumentParser:
    from .registry import METHODS
    ap = OneLineParser(prog="monocap", description="Markerless 3D human motion capture from one "
                                 "uncalibrated camera (Wandt 2020).")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reconstruct", help="lift a monocap npz of 2D keypoints to 3D")
    p.add_argument("input", help="monocap .npz with keypoints_2d (T, J, 2), optional confidence, skeleton")
    p.add_argument("--method", choices=sorted(METHODS), default="kcs")
    p.add_argument("--skeleton", help="built-in skeleton (default: the input's); see `monocap skeletons`")
    p.add_argument("--skeleton-file", help="custom skeleton JSON (joints, parents, left, right, extra_bones, rest_pose)")
    p.add_argument("-o", "--output", required=True, help="output .npz (written atomically)")
    p.add_argument("--lam", type=non_negative, help="KCS: nuclear-norm weight (default 0.05)")
    p.add_argument("--iterations", type=count, help="KCS: camera/shape alternations (default 10)")
    p.add_argument("--gamma", type=non_negative, help="KCS, pca: camera flip regulariser, Eq. 4.12 (default 0)")
    p.add_argument("--length-slack", type=non_negative, help="KCS: softness of the bone-length constraint (default 0.2)")
    p.add_argument("--camera-regime", choices=["auto", "constant", "varying"],
                   help="KCS: is the person's image scale constant (e.g. far away) or varying (default auto)")
    p.add_argument("--no-bone-step", action="store_true", help="KCS: literal Algorithm 2 (no bone-length step)")
    p.add_argument("--basis", help="pca, pca-periodic: pose basis, a shipped one (walk, run, jump) or a file from "
                   "`monocap basis fit`")
    p.add_argument("--beta", type=non_negative, help="pca: bone-length variance weight, Eq. 4.21 (default 3); "
                   "--gamma and --iterations also apply to pca and pca-periodic")
    p.add_argument("--relative-variance", action="store_true", help="pca: relative bone-length variance")
    p.add_argument("--basis-k", type=count, help="pca, pca-periodic: use only the first K base poses of the basis")
    p.add_argument("--offset", action="store_true", help="pca-periodic: also fit a constant per coefficient")
    p.add_argument("--person-fit", action="store_true",
                   help="refine the result for a person the basis never saw: their own constant bone lengths, a "
                        "strong tie to the 2D, a weak pull to the method's poses (monocap.refine.fit_person: the tie to the 2D as strong as its noise allows; "
                        "`monocap bench unseen`); not for repnet/supervised")
    p.add_argument("--model", help="repnet: model file from `monocap train repnet` (default: the shipped model, "
                   "trained on Human3.6M; see monocap/models/MODEL_CARD.md)")
    p.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    p.add_argument("-v", "--verbose", action="store_true", help="also debug messages")

    p = sub.add_parser("evaluate", help="metrics of a predicted npz against a ground-truth npz")
    p.add_argument("prediction")
    p.add_argument("ground_truth")
    p.add_argument("--json", action="store_true", help="one machine-readable JSON line")
    p.add_argument("--allow-reflection", action="store_true", help="PA alignment may reflect (author's code)")

    p = sub.add_parser("demo", help="reconstruct the embedded CMU walk from a simulated camera")
    p.add_argument("--method", choices=sorted(METHODS), default="kcs", help="reconstruction method (pca methods "
                   "use the shipped walk basis; repnet the shipped model)")
    p.add_argument("--seed", type=non_negative_count, default=0)
    p.add_argument("--noise", type=non_negative, default=0.0, help="noise, %% of the largest 2D range of motion")
    p.add_argument("--missing", type=fraction, default=0.0, help="fraction of missing joints")
    p.add_argument("-o", "--output", help="also write the reconstruction as a monocap npz")

    p = sub.add_parser("skeletons", help="list built-in skeletons and joint maps")
    p.add_argument("-v", "--verbose", action="store_true")
    p.add_argument("--map", nargs=2, metavar=("FROM", "TO"), help="print the joint-by-joint mapping")

    p = sub.add_parser("basis", help="learned pose bases for --method pca / pca-periodic (thesis Sec. 4.1)")
    bsub = p.add_subparsers(dest="basis_command", required=True)
    q = bsub.add_parser("fit", help="PCA pose basis of 3D training sequences")
    q.add_argument("files", nargs="+", help="BVH files (CMU joint set) or monocap .npz files with poses_3d")
    q.add_argument("--skeleton", default="h36m17", help="joint set of the basis (default h36m17); inputs are "
                   "converted to it")
    q.add_argument("-k", type=count, default=6, help="number of base poses (default 6, thesis Fig. 4.8)")
    q.add_argument("--fps", type=positive, default=30.0, help="resample BVH files to this rate (default 30)")
    q.add_argument("--no-align", action="store_true", help="do not turn poses to a canonical heading")
    q.add_argument("-o", "--output", required=True, help="output basis .npz (written atomically)")

    p = sub.add_parser("classify", help="periodic / non-periodic motion segments by the periodic model's 2D "
                       "error (thesis Sec. 4.1.6.9)")
    p.add_argument("input", help="monocap .npz with keypoints_2d (T, J, 2), optional confidence, skeleton")
    p.add_argument("--basis", required=True, help="basis of the periodic motion: walk, run or a file from "
                   "`monocap basis fit`")
    p.add_argument("--window", type=number(int, lo=2), default=10, help="frames per periodic reconstruction (default 10, thesis)")
    p.add_argument("--threshold", type=positive, help="2D error / person's 2D height above which a frame is "
                   "non-periodic (default: calibrated on walks, see monocap/methods/pca/classify.py)")
    p.add_argument("--stride", type=count, help="frames between windows (default window // 2)")
    p.add_argument("--json", action="store_true", help="segments as one JSON line (end exclusive)")
    p.add_argument("-o", "--output", help="also reconstruct with automatic switching (periodic model on periodic "
                   "segments, non-periodic elsewhere) and write this monocap .npz (atomically)")
    p.add_argument("--nonperiodic-basis", help="with -o: basis of the non-periodic segments (default --basis; "
                   "the thesis uses one of all motions)")

    p = sub.add_parser("plot", help="plots (needs the `plot` extra: matplotlib)")
    p.add_argument("what", choices=["convergence", "skeletons", "bones", "errors"],
                   help="convergence: reprojection error per step (Figs. 4.12, 4.29); skeletons: a grid of 3D "
                        "poses; bones: bone lengths over time; errors: per-joint PA-MPJPE against --ground-truth")
    p.add_argument("input", help="a monocap .npz (output of `reconstruct` or `lift`)")
    p.add_argument("-o", "--output", required=True, help="PNG file (written atomically)")
    p.add_argument("--frames", type=count, default=8, help="skeletons: number of frames in the grid (default 8)")
    p.add_argument("--ground-truth", help="errors: monocap .npz with the true poses_3d (same joints and frames)")

    p = sub.add_parser("lift", help="image / folder of images / video / keypoint file -> 3D (npz, JSON, CSV, BVH, "
                                    "HTML viewer, rendered video; TRC, C3D, joint angles with --formats)")
    p.add_argument("input", nargs="+", help="an image, several images (a photo set), a folder of images, a video, an "
                                            "OpenPose JSON file or folder, a COCO keypoint-results JSON, or a monocap "
                                            ".npz of 2D keypoints")
    p.add_argument("-o", "--output", required=True, help="output folder (created; files in it are replaced atomically)")
    add_lift_options(p)
    from .batch_cli import add_batch_parser
    add_batch_parser(sub)

    from .repnet.cli import add_train_parser
    add_train_parser(sub)

    add_bench_parser(sub)
    return ap


def _os_error_message(command: str, e: OSError) -> str:
    where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    why = e.strerror or str(e) or type(e).__name__
    return f"{command}: {why}" + (f" ({where})" if where else "")


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """Run one ``monocap`` command; returns the exit status.

    Every failure ends in one stderr line ``monocap: error: ...``: bad input and options (exit 2),
    file-system errors (exit 2, with the path and the system's reason), running out of memory
    (exit 2); Ctrl-C prints ``monocap: interrupted`` (exit 130) and SIGTERM ``monocap: terminated``
    (exit 143).  Both unwind the stack first, so the atomic writers remove their temporary files.
    Any other exception is a bug: one line ``monocap: internal error: ...`` (exit 1), the traceback
    with ``MONOCAP_DEBUG=1``.
    """
    import signal
    argv = sys.argv[1:] if argv is None else argv
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:                 # not the main thread: leave signals alone
        previous = None
    command = argv[0] if argv else "monocap"
    try:
        # floating-point warnings are not the user's business: results are checked for finiteness
        # before they are written (save_monocap_npz), and a degenerate input is an InputError
        with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
            return _dispatch(argv)
    except BrokenPipeError:            # e.g. `monocap skeletons -v | head`
        try:
            sys.stderr.close()
        except OSError:
            pass
        return 0
    except (InputError, ValueError, KeyError) as e:
        msg = e.args[0] if e.args else str(e)
        return _fail(str(msg).splitlines()[0] if msg else type(e).__name__)
    except OSError as e:
        return _fail(_os_error_message(command, e))
    except MemoryError:
        return _fail(f"{command}: out of memory; use a shorter input or a machine with more memory")
    except KeyboardInterrupt:
        print("monocap: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("monocap: terminated", file=sys.stderr)
        return 143
    except Exception as e:          # a bug, not the user's input: one line, the traceback on request
        import os
        if os.environ.get("MONOCAP_DEBUG"):
            raise
        print(f"monocap: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''} "
              f"(a bug: please report it with the command; MONOCAP_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _dispatch(argv: list[str]) -> int:
    ap = build_parser()
    if argv[:1] == ["bench"] and len(argv) >= 2 and argv[1] in BENCHMARKS:
        # everything after `bench NAME` is the benchmark's own (so `monocap bench kcs -h` lists its options)
        return cmd_bench(argparse.Namespace(command="bench", which=argv[1]), argv[2:])
    if argv[:1] == ["bench"]:
        args, rest = ap.parse_known_args(argv)
        return cmd_bench(args, rest)
    if argv[:2] == ["train", "supervised"]:
        from .supervised.cli import main as train_supervised_main
        return train_supervised_main(argv[2:])
    args = ap.parse_args(argv)
    from .console import configure, verbosity_level
    # -q / -v of lift, batch and reconstruct; `skeletons -v` means "list the joints"
    configure(verbosity_level(args.quiet, args.verbose) if args.command in ("lift", "batch", "reconstruct")
              else logging.INFO)
    handlers = {"reconstruct": cmd_reconstruct, "evaluate": cmd_evaluate, "demo": cmd_demo,
                "skeletons": cmd_skeletons, "basis": cmd_basis, "classify": cmd_classify,
                "plot": cmd_plot, "train": _cmd_train, "lift": cmd_lift, "batch": _cmd_batch}
    return handlers[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
