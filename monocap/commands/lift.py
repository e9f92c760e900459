"""``monocap lift``: an image, a folder, a video or a keypoint file -> 3D and every output
(:func:`monocap.pipeline.run_lift`); its options are :func:`monocap.cliargs.add_lift_options`,
shared with ``monocap batch``."""
from __future__ import annotations

import logging
from pathlib import Path

from ..cliargs import add_lift_options, check_lift_options, check_output, filter_spec, lifter_options

__all__ = ["add_parser", "run"]

log = logging.getLogger("monocap.cli")


def add_parser(sub) -> None:
    """``monocap lift``."""
    p = sub.add_parser("lift", help="image / folder of images / video / keypoint file -> 3D (npz, JSON, CSV, BVH, "
                                    "HTML viewer, rendered video; TRC, C3D, joint angles with --formats)")
    p.add_argument("input", nargs="+", help="an image, several images (a photo set), a folder of images, a video, an "
                                            "OpenPose JSON file or folder, a COCO keypoint-results JSON, or a monocap "
                                            ".npz of 2D keypoints")
    p.add_argument("-o", "--output", required=True, help="output folder (created; files in it are replaced atomically)")
    add_lift_options(p)


def run(args) -> int:
    """``monocap lift``: the pipeline's report, logged."""
    from ..pipeline import run_lift
    check_output(args.output, args.input, folder=True)
    refine = None if args.refine == "auto" else args.refine == "on"
    fit_2d = None if args.fit_2d == "auto" else args.fit_2d == "on"
    check_lift_options(args)
    opts = {**({"basis": args.basis} if args.basis else {}), **lifter_options(args.mirror_average)}
    inputs = args.input if len(args.input) > 1 else args.input[0]
    rep = run_lift(inputs, args.output, method=args.method, model=args.model, method_options=opts,
                   refine=refine, fit_2d=fit_2d, mode=args.mode, focal=args.focal,
                   fps=args.fps, render=args.render, tracking=None if args.tracking == "auto" else args.tracking == "on",
                   people=args.people, track_gap=args.track_gap, track_min=args.track_min, formats=args.formats,
                   progress=not args.quiet, log=log.info, filter_spec=filter_spec(args),
                   detector_3d=args.detector_3d)
    ts = rep["timings_s"]
    parts = [f"{k[:-2]} {v:.2f} s" for k, v in ts.items() if k != "total_s"]
    d3 = (rep.get("diagnostics") or {}).get("detector_3d")
    extras = [x for x, on in ((" + temporal refinement", rep["refined"]),
                              (f" + BlazePose's 3D (weight {d3['weight']:g})" if d3 else "", d3),
                              (" + fit to the 2D", rep.get("fit_2d"))) if on]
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
