"""``monocap plot``: PNG plots of a monocap npz (the optional matplotlib, :mod:`monocap.plots`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cliargs import check_output, count
from ..errors import InputError

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """``monocap plot``."""
    p = sub.add_parser("plot", help="plots (needs the `plot` extra: matplotlib)")
    p.add_argument("what", choices=["convergence", "skeletons", "bones", "errors"],
                   help="convergence: reprojection error per step (Figs. 4.12, 4.29); skeletons: a grid of 3D "
                        "poses; bones: bone lengths over time; errors: per-joint PA-MPJPE against --ground-truth")
    p.add_argument("input", help="a monocap .npz (output of `reconstruct` or `lift`)")
    p.add_argument("-o", "--output", required=True, help="PNG file (written atomically)")
    p.add_argument("--frames", type=count, default=8, help="skeletons: number of frames in the grid (default 8)")
    p.add_argument("--ground-truth", help="errors: monocap .npz with the true poses_3d (same joints and frames)")


def run(args) -> int:
    """``monocap plot``."""
    from .. import plots
    from ..io.npz import load_monocap_npz
    check_output(args.output, args.input)
    d = load_monocap_npz(args.input)
    title = Path(args.input).name
    try:
        if args.what == "convergence":
            rep = d.get("reprojection_px")
            if rep is None or np.asarray(rep).size == 0:
                raise InputError(f"{args.input}: no 'reprojection_px'; plot the output of `monocap reconstruct`")
            out = plots.plot_convergence(args.output, rep, title=f"convergence: {title}")
            print(f"wrote {out} ({np.asarray(rep).size} steps, final reprojection error {float(np.asarray(rep)[-1]):.2f} px)")
            return 0
        if d["poses_3d"] is None:
            raise InputError(f"{args.input}: no 'poses_3d' to plot")
        if args.what == "skeletons":
            out = plots.plot_skeleton_grid(args.output, d["poses_3d"], d["skeleton"], count=args.frames, title=title)
        elif args.what == "bones":
            out = plots.plot_bone_lengths(args.output, d["poses_3d"], d["skeleton"], fps=d["fps"], title=title)
        else:
            if not args.ground_truth:
                raise InputError("plot errors: give --ground-truth GT.npz (a monocap npz with poses_3d)")
            g = load_monocap_npz(args.ground_truth)
            if g["poses_3d"] is None:
                raise InputError(f"{args.ground_truth}: no 'poses_3d'")
            out = plots.plot_joint_errors(args.output, d["poses_3d"], g["poses_3d"], d["skeleton"], title=title)
    except ImportError as e:                    # matplotlib missing: the message names the extra
        raise InputError(str(e)) from None
    print(f"wrote {out}")
    return 0
