"""``monocap reconstruct`` (a monocap npz of 2D keypoints -> 3D with one ``--method``) and
``monocap evaluate`` (metrics of a prediction against a ground truth).

The method flags are not written here: :func:`add_parser` builds them from the methods' option
dataclasses (:data:`METHOD_OPTIONS`, :func:`monocap.options.add_method_options`) and :func:`run`
turns the parsed flags back into the chosen method's keyword arguments
(:func:`monocap.options.method_kwargs`).
"""
from __future__ import annotations

import json
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cliargs import check_output
from ..errors import InputError
from ..methods import OPTIONS as SEQUENCE_OPTIONS
from ..options import add_method_options, method_kwargs, option

__all__ = ["LifterOptions", "LIFTER_OPTIONS", "METHOD_OPTIONS", "add_parser", "run", "run_evaluate", "last_value"]

log = logging.getLogger("monocap.cli")


@dataclass(frozen=True)
class LifterOptions:
    """The option of the learned single-frame lifters (``repnet``, ``supervised``) a user sets.
    (Here rather than beside the lifters in monocap/repnet and monocap/supervised, which this
    change leaves alone.)"""
    model: str | None = option(None, "model file from `monocap train repnet` or `monocap train supervised` "
                                     "(default: the method's shipped model, trained on Human3.6M; see "
                                     "monocap/models/MODEL_CARD.md)")


#: the lifters' options (the sequence methods' are :data:`monocap.methods.OPTIONS`)
LIFTER_OPTIONS: dict[str, type] = {"repnet": LifterOptions, "supervised": LifterOptions}
#: every ``--method`` name -> its option dataclass (a method not listed takes none)
METHOD_OPTIONS: dict[str, type] = {**SEQUENCE_OPTIONS, **LIFTER_OPTIONS}


def last_value(values) -> float | None:
    """The final entry of a diagnostics series (a list, an array or one number), or None."""
    a = np.atleast_1d(np.asarray(values if values is not None else [], dtype=np.float64))
    return float(a[-1]) if a.size else None


def add_parser(sub) -> None:
    """``monocap reconstruct`` and ``monocap evaluate``."""
    from ..registry import METHODS
    p = sub.add_parser("reconstruct", help="lift a monocap npz of 2D keypoints to 3D")
    p.add_argument("input", help="monocap .npz with keypoints_2d (T, J, 2), optional confidence, skeleton")
    p.add_argument("--method", choices=sorted(METHODS), default="kcs")
    p.add_argument("--skeleton", help="built-in skeleton (default: the input's); see `monocap skeletons`")
    p.add_argument("--skeleton-file", help="custom skeleton JSON (joints, parents, left, right, extra_bones, rest_pose)")
    p.add_argument("-o", "--output", required=True, help="output .npz (written atomically)")
    add_method_options(p, SEQUENCE_OPTIONS)
    p.add_argument("--person-fit", action="store_true",
                   help="refine the result for a person the basis never saw: their own constant bone lengths, a "
                        "strong tie to the 2D, a weak pull to the method's poses (monocap.refine.fit_person: the tie "
                        "to the 2D as strong as its noise allows; `monocap bench unseen`); not for repnet/supervised")
    add_method_options(p, LIFTER_OPTIONS)
    p.add_argument("-q", "--quiet", action="store_true", help="warnings only")
    p.add_argument("-v", "--verbose", action="store_true", help="also debug messages")

    p = sub.add_parser("evaluate", help="metrics of a predicted npz against a ground-truth npz")
    p.add_argument("prediction")
    p.add_argument("ground_truth")
    p.add_argument("--json", action="store_true", help="one machine-readable JSON line")
    p.add_argument("--allow-reflection", action="store_true", help="PA alignment may reflect (author's code)")


def _skeleton_from_args(args, default):
    from ..skeleton import get_skeleton, load_skeleton_file
    if getattr(args, "skeleton_file", None):
        return load_skeleton_file(args.skeleton_file)
    if getattr(args, "skeleton", None):
        return get_skeleton(args.skeleton)
    return default


def run(args) -> int:
    """``monocap reconstruct``."""
    from ..io.npz import load_monocap_npz, save_monocap_npz
    from ..registry import LIFTERS, METHODS
    from ..skeleton import convert

    inp = Path(args.input)
    out = Path(args.output)
    check_output(args.output, inp)
    d = load_monocap_npz(inp)
    if d["keypoints_2d"] is None:
        raise InputError(f"{inp}: no 'keypoints_2d' to reconstruct from")
    skel = _skeleton_from_args(args, d["skeleton"])
    W, conf = d["keypoints_2d"], d["confidence"]
    if (skel.name != d["skeleton"].name or skel.num_joints != d["skeleton"].num_joints) \
            and skel.joints != d["skeleton"].joints:
        try:
            W, conf = convert(W, d["skeleton"].name, skel.name, conf)
        except KeyError as e:
            raise InputError(f"input skeleton {d['skeleton'].name!r} does not match --skeleton {skel.name!r} and "
                             f"{e.args[0]}") from None
    if args.person_fit and args.method in LIFTERS:
        raise InputError(f"--person-fit applies to the sequence methods, not {args.method} (single frames)")
    kwargs = method_kwargs(args, args.method, METHOD_OPTIONS.get(args.method))
    t0 = time.perf_counter()
    rec = METHODS[args.method](W, skel, conf, **kwargs)
    if args.person_fit:
        from ..refine import fit_person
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
    rep = last_value(diag.get("reprojection_px"))
    T = W.shape[0]
    log.info(f"{args.method}: {T} frames, {skel.num_joints} joints ({skel.name}) in {dt:.3f} s "
             f"({T / max(dt, 1e-9):.0f} frames/s)" + (f"; reprojection error {rep:.2f} px" if rep is not None else "")
             + f" -> {out}")
    return 0


def run_evaluate(args) -> int:
    """``monocap evaluate``."""
    from ..io.npz import load_monocap_npz
    from ..metrics import evaluate_all
    p = load_monocap_npz(args.prediction)
    g = load_monocap_npz(args.ground_truth)
    for name, d in ((args.prediction, p), (args.ground_truth, g)):
        if d["poses_3d"] is None:
            raise InputError(f"{name}: no 'poses_3d' to evaluate")
    ps, gs = p["skeleton"], g["skeleton"]
    if ps.joints != gs.joints or tuple(ps.parents) != tuple(gs.parents):
        raise InputError(f"prediction skeleton {ps.name!r} ({ps.num_joints} joints) differs from the ground truth's "
                         f"{gs.name!r} ({gs.num_joints} joints); metrics need the same joints in both: convert one "
                         f"(monocap.skeleton.convert, `monocap skeletons --map FROM TO`) and evaluate again")
    if p["poses_3d"].shape != g["poses_3d"].shape:
        raise InputError(f"prediction poses {p['poses_3d'].shape} and ground truth {g['poses_3d'].shape} differ in "
                         f"shape")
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
