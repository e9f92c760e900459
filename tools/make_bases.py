"""Build the shipped pose bases monocap/data/basis_{walk,run,jump}.npz (thesis Sec. 4.1.6.1) and the
walking style set monocap/data/styles_walk.npz (monocap.methods.pca.styles).

PCA (monocap.methods.pca.basis.fit_basis, k = 6: the optimum of thesis Fig. 4.8 / Sec. 4.1.6.3) of h36m17
poses at 30 Hz, each made root-relative and turned to the canonical heading (hip line on +X,
Y up), from the CMU data in ../shared/data/cmu:

* walk: every BVH walk in cmu/bvh of subjects other than 35 (52 trials).  Subject 35 is the
  benchmark subject, so no benchmark or demo trial (35_01) is in the shipped walk basis; the
  benchmark builds its own leave-one-trial-out bases.
* run:  cmu/positions/{train,test}/running (6 sequences; the identified ones are subject-35 runs
  35_17, 35_23, 35_24, 35_25).  The subject-35 jogs of cmu/asfamc (35_17-35_26) are not used: the
  ASF skeleton has no joint map to h36m17.
* jump: cmu/positions/{train,test}/jumping except train/jumping_1 (= 13_11, the benchmark trial).
* walk-styles: the walk basis's trials grouped by subject, one k-basis per subject, plus the pooled
  walk basis (named "all").
* walk-wide: the walk basis's trials with k = 30 base poses and the coefficient prior WIDE_PRIOR, every
  subject weighing the same and every pose also mirrored left-right (monocap.methods.pca.basis.fit_wide_basis):
  the form that transfers to people the basis never saw (docs/bench_unseen.md).

CMU data: free for all uses (mocap.cs.cmu.edu, NSF EIA-0196217).

Run:  python tools/make_bases.py [--data ../shared/data] [-k 6]
"""
from __future__ import annotations

import argparse
import glob
import os
from pathlib import Path

import numpy as np

from monocap.methods.pca.basis import fit_basis, fit_wide_basis, save_basis
from monocap.methods.pca.styles import fit_style_bases, save_style_bases
from monocap.io.bvh import read_bvh
from monocap.skeleton import convert, get_skeleton


def positions_npz(path: str) -> np.ndarray:
    """cmu/positions npz (cmu38, 120 Hz, metres, Y up) -> h36m17 at 30 Hz."""
    z = np.load(path)
    return convert(z["positions"].astype(np.float64)[::4], "cmu38", "h36m17")[0]


def training_sets(data: str) -> dict[str, list[tuple[str, np.ndarray]]]:
    cmu = Path(data) / "cmu"
    walk = [(Path(f).stem, read_bvh(f).resample(30.0).convert("h36m17").poses_3d)
            for f in sorted(glob.glob(str(cmu / "bvh" / "*.bvh"))) if not Path(f).name.startswith("35_")]
    pos = lambda action, skip=(): [(os.path.relpath(f, cmu), positions_npz(f))
                                   for f in sorted(glob.glob(str(cmu / "positions" / "*" / action / "*.npz")))
                                   if os.path.relpath(f, cmu) not in skip]
    return {"walk": walk, "run": pos("running"),
            "jump": pos("jumping", skip=(os.path.join("positions", "train", "jumping", "jumping_1.npz"),))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
    ap.add_argument("-k", type=int, default=6)
    ap.add_argument("-o", "--outdir", default=str(Path(__file__).resolve().parents[1] / "monocap" / "data"))
    args = ap.parse_args()
    sk = get_skeleton("h36m17")
    for name, items in training_sets(args.data).items():
        if not items:
            raise SystemExit(f"no CMU training data for {name!r} under {args.data}/cmu")
        b = fit_basis([p for _, p in items], sk, args.k, sources=[s for s, _ in items])
        out = Path(args.outdir) / f"basis_{name}.npz"
        save_basis(b, out)
        n = sum(len(p) for _, p in items)
        print(f"wrote {out} ({out.stat().st_size / 1024:.1f} KB): {len(items)} sequences, {n} poses at 30 Hz, "
              f"k={b.k}, {100 * b.explained_variance.sum() / b.total_variance:.1f} % of the variance")
        if name == "walk":
            wide = fit_wide_basis([p for _, p in items], sk, [s.split("_")[0] for s, _ in items],
                                  sources=[s for s, _ in items])
            out = save_basis(wide, Path(args.outdir) / "basis_walk_wide.npz")
            print(f"wrote {out} ({out.stat().st_size / 1024:.1f} KB): walk-wide, k={wide.k}, prior {wide.prior:g}, "
                  f"{len({s.split('_')[0] for s, _ in items})} subjects weighed the same, mirrored, "
                  f"{100 * wide.explained_variance.sum() / wide.total_variance:.1f} % of the variance")
            groups: dict[str, list[np.ndarray]] = {}
            for trial, p in items:
                groups.setdefault(trial.split("_")[0], []).append(p)
            st = fit_style_bases(groups, sk, args.k)
            out = save_style_bases(st, Path(args.outdir) / "styles_walk.npz")
            print(f"wrote {out} ({out.stat().st_size / 1024:.1f} KB): {len(st.names)} styles ({', '.join(st.names)})")


if __name__ == "__main__":
    main()
