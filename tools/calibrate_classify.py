"""Calibrate the motion-classification threshold of monocap.methods.pca.classify (thesis Sec. 4.1.6.9) on walks.

The thesis sets "a threshold for the 2D error" without giving a value.  This script computes the
windowed periodic-model error curve (monocap.methods.pca.classify.periodic_error_curve, normalised by the
person's 2D height) on subject-35 BVH walks that are not in the test splice (35_01 and 35_02 are
left out), each seen by camera paths with seeds 0..N-1, clean and with 5 % noise, and prints
percentiles and the maximum of the per-frame values; the threshold is `--margin` (default 1.5)
times that maximum, per noise level (the default of monocap.methods.pca.classify is the noise-free one).
No non-walking data enters.

Run:  OPENBLAS_NUM_THREADS=1 python tools/calibrate_classify.py [--basis walk] [--paths 3] [--margin 1.5]
"""
from __future__ import annotations

import argparse

import numpy as np

from monocap.bench.common import cmu_walk35, parallel_map
from monocap.methods.pca.classify import periodic_error_curve
from monocap.simulate import simulate_observations
from monocap.skeleton import get_skeleton

SPLICE_WALKS = ("35_01", "35_02")


def _task(item):
    name, P, seed, noise, basis = item
    sk = get_skeleton("h36m17")
    obs = simulate_observations(P, sk, seed=seed, noise_pct=noise)
    return name, seed, noise, periodic_error_curve(obs.keypoints_2d, sk, obs.confidence, basis=basis)[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--basis", default="walk")
    ap.add_argument("--paths", type=int, default=3)
    ap.add_argument("--margin", type=float, default=1.5)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    walks = [w for w in cmu_walk35() if w.name not in SPLICE_WALKS]
    items = [(w.name, w.poses, s, n, args.basis) for w in walks for s in range(args.paths) for n in (0.0, 5.0)]
    res = parallel_map(_task, items, args.workers, progress="calibration")
    for noise in (0.0, 5.0):
        v = np.concatenate([r for _, _, n, r in res if n == noise])
        print(f"noise {noise:g} %: {len(v)} frames, per-frame error / height: median {np.median(v):.4f}, "
              f"99 % {np.percentile(v, 99):.4f}, max {v.max():.4f}")
    for noise in (0.0, 5.0):
        sel = [r for r in res if r[2] == noise]
        worst = max(sel, key=lambda r: r[3].max())
        print(f"noise {noise:g} %: worst walk {worst[0]} seed {worst[1]}; threshold = {args.margin:g} x max = "
              f"{args.margin * worst[3].max():.4f}  ({len(walks)} walks x {args.paths} paths, basis {args.basis!r})")
    print("monocap.methods.pca.classify.DEFAULT_THRESHOLD is the noise-0 value (noise-free 2D).")


if __name__ == "__main__":
    main()
