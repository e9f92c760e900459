"""``monocap basis fit`` (a PCA pose basis of 3D training sequences) and ``monocap classify``
(periodic / non-periodic segments, optionally reconstructed with automatic switching): the learned
pose bases of thesis Sec. 4.1."""
from __future__ import annotations

import json
import time
from pathlib import Path

from ..cliargs import check_output, count, non_negative, number, positive
from ..errors import InputError

__all__ = ["add_parser", "run", "run_classify"]


def add_parser(sub) -> None:
    """``monocap basis fit`` and ``monocap classify``."""
    p = sub.add_parser("basis", help="learned pose bases for --method pca / pca-periodic (thesis Sec. 4.1)")
    bsub = p.add_subparsers(dest="basis_command", required=True)
    q = bsub.add_parser("fit", help="PCA pose basis of 3D training sequences")
    q.add_argument("files", nargs="+", help="BVH files (CMU joint set) or monocap .npz files with poses_3d")
    q.add_argument("--skeleton", default="h36m17", help="joint set of the basis (default h36m17); inputs are "
                   "converted to it")
    q.add_argument("-k", type=count, default=6, help="number of base poses (default 6, thesis Fig. 4.8; "
                   "30 with --prior for people the basis never saw, like the shipped walk-wide)")
    q.add_argument("--prior", type=non_negative, default=0.0,
                   help="coefficient prior weight (m^2) stored with the basis, the reconstruction's default "
                        "(default 0 = the thesis; walk-wide: 1e-4)")
    q.add_argument("--balance", choices=("none", "file", "prefix"), default="none",
                   help="weigh every file (file) or every group of files whose names share the part before the first "
                        "'_' (prefix: CMU's subject, 07 in 07_03.bvh) the same, however many poses it has (default none: "
                        "every pose the same, the thesis; walk-wide: prefix)")
    q.add_argument("--mirror", action="store_true", help="also use every pose's left-right mirror image (walk-wide does)")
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


def run(args) -> int:
    """``monocap basis fit``."""
    from ..methods.pca.basis import fit_basis, save_basis
    from ..skeleton import get_skeleton
    skel = get_skeleton(args.skeleton)
    out = Path(args.output)
    check_output(args.output)
    files = [Path(f) for f in args.files]
    if any(out.resolve() == f.resolve() for f in files):
        raise InputError(f"output {str(out)!r} is one of the inputs; choose another name")
    from ..io.poses3d import read_poses_3d
    seqs = [read_poses_3d(f, skel, args.fps) for f in files]
    groups = {"none": None, "file": [str(f) for f in files],
              "prefix": [f.name.split("_")[0] for f in files]}[args.balance]
    b = fit_basis(seqs, skel, args.k, align=not args.no_align, sources=[f.name for f in files], prior=args.prior,
                  groups=groups, mirror=args.mirror)
    save_basis(b, out)
    n = sum(len(s) for s in seqs)
    how = "".join([f", {len(set(groups))} group(s) weighed the same" if groups else "", ", mirrored" if args.mirror else ""])
    print(f"basis: {len(files)} file(s), {n} poses{how}, {skel.name}, k={b.k}{f', prior {b.prior:g}' if b.prior else ''} "
          f"({100 * b.explained_variance.sum() / b.total_variance:.1f} % of the variance) -> {out}")
    return 0


def run_classify(args) -> int:
    """``monocap classify``."""
    from ..io.npz import load_monocap_npz, save_monocap_npz
    from ..methods.pca.classify import DEFAULT_THRESHOLD, classify_motion, reconstruct_pca_auto
    inp = Path(args.input)
    out = Path(args.output) if args.output is not None else None
    if out is not None:
        check_output(args.output, inp)
    d = load_monocap_npz(inp)
    if d["keypoints_2d"] is None:
        raise InputError(f"{inp}: no 'keypoints_2d' to classify")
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
    if out is not None:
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
