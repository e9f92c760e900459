"""Motion classification on a spliced walk + jump + walk sequence (thesis Sec. 4.1.6.9).

    monocap bench classify [--seeds 0] [--window 10] [--threshold X]

Splice (PROTOCOLS.md data, 30 Hz, h36m17): the embedded walk 35_01 (``monocap.data.demo_walk``),
the forward jump 13_11 (cmu/positions/train/jumping/jumping_1.npz, [::4]) and the walk
cmu/bvh/35_02.bvh; each piece is turned about the vertical so that its heading at its first frames
matches the previous piece's at its last frames, and translated so its root starts where the
previous one ended (:func:`splice`).  2D from ``simulate_observations(seed=s)``; classification
with the shipped ``walk`` basis (no subject-35 trial, no jump in it) and the default threshold
(calibrated on other subject-35 walks, :mod:`monocap.methods.pca.classify`).  Prints the detected segments,
the true jump range, and the PA-MPJPE of :func:`~monocap.methods.pca.classify.reconstruct_pca_auto` against
the periodic and non-periodic models on the whole splice.
"""
from __future__ import annotations

import sys

import numpy as np

from ..cliargs import number, positive
from ..methods.pca.basis import hip_pair
from ..geometry import rotation_y
from ..skeleton import Skeleton
from ..cliargs import OneLineParser
from .common import command_line

__all__ = ["splice", "cmu_splice", "run"]


def _heading(P: np.ndarray, skeleton: Skeleton) -> float:
    """Mean hip-line angle (rad, the convention of :func:`monocap.methods.pca.basis.canonical_poses`)."""
    l, r = hip_pair(skeleton)
    hip = (P[:, l] - P[:, r]).mean(0)
    return float(np.arctan2(-hip[2], hip[0]))


def splice(pieces: list[np.ndarray], skeleton: Skeleton, edge: int = 5) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Concatenate Y-up sequences ``(T_i, J, 3)`` (metres) into one continuous motion.

    Piece ``i > 0`` is turned about its first root position so that its mean heading over its first
    ``edge`` frames equals piece ``i - 1``'s over its last ``edge`` frames, then moved horizontally
    so that its first root position is one frame-step (the previous piece's last root velocity)
    beyond the previous piece's last root position; heights are kept (feet stay on the floor).
    Returns ``(poses (sum T_i, J, 3), [(start, end) per piece])``.
    """
    out: list[np.ndarray] = []
    ranges: list[tuple[int, int]] = []
    n = 0
    r0 = skeleton.root
    for P in pieces:
        P = np.asarray(P, dtype=np.float64)
        if out:
            prev = out[-1]
            d = _heading(prev[-edge:], skeleton) - _heading(P[:edge], skeleton)
            R = rotation_y(d)
            c = P[0, r0] * np.array([1.0, 0.0, 1.0])
            P = (P - c) @ R.T + c
            step = prev[-1, r0] - prev[-2, r0]
            shift = prev[-1, r0] + step - P[0, r0]
            shift[1] = 0.0
            P = P + shift
        out.append(P)
        ranges.append((n, n + len(P)))
        n += len(P)
    return np.concatenate(out), ranges


def cmu_splice() -> tuple[np.ndarray, list[tuple[int, int]], list[str]]:
    """demo walk 35_01 + jump 13_11 + walk 35_02 (needs ../shared/data/cmu)."""
    from ..data import demo_walk
    from ..io.bvh import read_bvh
    from ..skeleton import convert
    from .common import require_data
    walk1, sk = demo_walk()
    z = np.load(require_data("cmu/positions/train/jumping/jumping_1.npz"))
    jump = convert(z["positions"].astype(np.float64)[::4], "cmu38", "h36m17")[0]
    walk2 = read_bvh(require_data("cmu/bvh/35_02.bvh")).resample(30.0).convert("h36m17").poses_3d
    P, ranges = splice([walk1, jump, walk2], sk)
    return P, ranges, ["walk 35_01", "jump 13_11", "walk 35_02"]


def build_parser() -> OneLineParser:
    """The options of ``monocap bench classify``."""
    from ..methods.pca.classify import DEFAULT_THRESHOLD, DEFAULT_WINDOW
    ap = OneLineParser(prog="monocap bench classify", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="comma list of camera-path seeds")
    ap.add_argument("--window", type=number(int, lo=2), default=DEFAULT_WINDOW)
    ap.add_argument("--threshold", type=positive, default=DEFAULT_THRESHOLD)
    ap.add_argument("--nonperiodic-basis", default="jump", help="basis of the non-periodic segments (default jump)")
    return ap


def run(argv: list[str] | None = None) -> int:
    from ..methods.pca.classify import reconstruct_pca_auto
    from ..metrics import pa_mpjpe
    from ..methods.pca import reconstruct_pca, reconstruct_pca_periodic
    from ..simulate import simulate_observations
    from ..skeleton import get_skeleton
    args = build_parser().parse_args(argv)
    cmd = command_line("classify", argv)
    sk = get_skeleton("h36m17")
    P, ranges, names = cmu_splice()
    print(f"# motion classification on a splice\n\ncommand: `{cmd.strip()}`\n")
    print("pieces: " + ", ".join(f"{n} frames {a}-{b - 1}" for n, (a, b) in zip(names, ranges)))
    for seed in (int(s) for s in args.seeds.split(",")):
        obs = simulate_observations(P, sk, seed=seed)
        rec = reconstruct_pca_auto(obs.keypoints_2d, sk, obs.confidence, basis="walk",
                                   nonperiodic_basis=args.nonperiodic_basis, window=args.window,
                                   threshold=args.threshold)
        print(f"\nseed {seed}: threshold {args.threshold:g} of the person's height, window {args.window}")
        for d in rec.diagnostics["segments"]:
            print(f"  {d['start']:4d}-{d['end'] - 1:<4d} {d['label']:<12s} error {d['error_px']:6.2f} px "
                  f"({100 * d['error_rel']:.2f} %)  -> {d['method']}")
        a, b = ranges[1]
        det = [(d["start"], d["end"]) for d in rec.diagnostics["segments"] if d["label"] != "periodic"]
        y = P[a:b, sk.root, 1]
        act = a + np.flatnonzero(np.abs(y - y[0]) > 0.05)
        print(f"  true jump piece: {a}-{b - 1} (crouch-flight-landing, root height off standing by > 5 cm: "
              f"{act.min()}-{act.max()}); detected non-periodic: "
              + (", ".join(f"{s}-{e - 1}" for s, e in det) or "none"))
        errs = {"auto": rec.poses_3d,
                "periodic (walk basis)": reconstruct_pca_periodic(obs.keypoints_2d, sk, obs.confidence,
                                                                  basis="walk").poses_3d,
                f"non-periodic ({args.nonperiodic_basis} basis)": reconstruct_pca(
                    obs.keypoints_2d, sk, obs.confidence, basis=args.nonperiodic_basis).poses_3d}
        for label, X in errs.items():
            e = pa_mpjpe(X, P)
            print(f"  PA-MPJPE {label:<26s} all {e.mean():6.1f} mm, jump piece {e[a:b].mean():6.1f} mm, "
                  f"walks {np.r_[e[:a], e[b:]].mean():6.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
