"""The ``monocap lift`` options of a batch: checked and made JSON-able once in the driver
(:func:`lift_options`, stored in every ledger line), turned back into :func:`monocap.pipeline.run_lift`
arguments in each worker (:func:`run_lift_kwargs`)."""
from __future__ import annotations

from pathlib import Path

from ..cliargs import check_lift_options, filter_spec, lifter_options
from ..errors import InputError

__all__ = ["lift_options", "run_lift_kwargs"]


def lift_options(args) -> dict:
    """The ``monocap lift`` options of parsed ``args`` as a JSON-able dict (paths made absolute, so that
    every worker, on any node, reads the same file); the same checks as ``monocap lift``."""
    check_lift_options(args)
    model = basis = None
    if args.model:
        if not Path(args.model).is_file():
            raise InputError(f"--model {args.model}: no such file")
        model = str(Path(args.model).resolve())
    if args.basis:
        from ..methods.pca.basis import SHIPPED_BASES
        if Path(args.basis).exists():
            basis = str(Path(args.basis).resolve())
        elif args.basis in SHIPPED_BASES:
            basis = args.basis
        else:
            raise InputError(f"--basis {args.basis!r}: no such file, and not a shipped basis "
                             f"({', '.join(SHIPPED_BASES)})")
    opts = {"method": args.method, "model": model, "basis": basis, "mode": args.mode, "refine": args.refine,
            "fit_2d": args.fit_2d, "focal": args.focal, "fps": args.fps, "render": args.render,
            "tracking": args.tracking, "people": args.people, "track_gap": args.track_gap, "track_min": args.track_min}
    if getattr(args, "mirror_average", "auto") != "auto":     # only when set: earlier ledgers stay valid
        opts["mirror_average"] = args.mirror_average
    if getattr(args, "detector_3d", None) is not None:     # only when given: earlier ledgers stay valid
        opts["detector_3d"] = args.detector_3d
    if getattr(args, "formats", None):      # only when given: a ledger of the default outputs stays valid
        opts["formats"] = list(args.formats)
    spec = filter_spec(args)
    if spec is not None:        # only when set: the ledgers of runs without a filter stay valid
        opts["filter"] = {"name": spec.name, "on": spec.on, "params": dict(spec.params)}
    return opts


def _tri(v: str):
    return None if v == "auto" else v == "on"


def run_lift_kwargs(opts: dict) -> dict:
    return {"method": opts["method"], "model": opts["model"],
            "method_options": {**({"basis": opts["basis"]} if opts["basis"] else {}),
                               **lifter_options(opts.get("mirror_average"))},
            "refine": _tri(opts["refine"]), "fit_2d": _tri(opts["fit_2d"]), "mode": opts["mode"],
            "focal": opts["focal"], "fps": opts["fps"], "render": opts["render"], "tracking": _tri(opts["tracking"]),
            "formats": opts.get("formats"),
            "people": opts.get("people", "auto"), "track_gap": opts.get("track_gap"), "track_min": opts.get("track_min"),
            "filter_spec": _filter_spec(opts.get("filter")), "detector_3d": opts.get("detector_3d")}


def _filter_spec(d: dict | None):
    if not d:
        return None
    from ..filters import FilterSpec
    return FilterSpec(d["name"], d["on"], dict(d["params"]))
