"""Build monocap/data/cmu_35_01_walk.npz, the embedded demo/test sequence (CMU, free for all uses).

CMU trial 35_01 (subject 35, walk) from ../shared/data/cmu/bvh/35_01.bvh, 120 Hz -> 30 Hz (every
4th frame), joints mapped cmu38 -> h36m17 (monocap.skeleton), metres, Y up, as a monocap npz with
``poses_3d`` only.  "The data used in this project was obtained from mocap.cs.cmu.edu.  The
database was created with funding from NSF EIA-0196217."

Run:  python tools/make_demo_data.py [--data ../shared/data]
"""
from __future__ import annotations

import argparse
from pathlib import Path

from monocap.io.bvh import read_bvh
from monocap.io.npz import save_monocap_npz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
    ap.add_argument("-o", "--output", default=str(Path(__file__).resolve().parents[1] / "monocap" / "data" / "cmu_35_01_walk.npz"))
    args = ap.parse_args()
    mo = read_bvh(Path(args.data) / "cmu" / "bvh" / "35_01.bvh").resample(30.0).convert("h36m17")
    save_monocap_npz(args.output, poses_3d=mo.poses_3d.astype("float32"), skeleton="h36m17", fps=30.0,
                     source="CMU MoCap 35_01 (mocap.cs.cmu.edu), 30 Hz, h36m17")
    print(f"wrote {args.output}: {mo.poses_3d.shape}")


if __name__ == "__main__":
    main()
