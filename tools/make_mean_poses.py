"""Build monocap/data/mean_poses.npz: the mean pose of every built-in human skeleton, from CMU.

Source: every CMU walk BVH in ../shared/data/cmu/bvh except subject 35 (the benchmark subject,
so the KCS initial pose never contains the test trials), at 30 Hz.  Each frame is made
root-relative and turned about the vertical axis so the hip line (right -> left) is +X
(Y up, facing +Z), then the poses are averaged in the cmu38 joint set and mapped to the others.
coco17's eyes and ears have no CMU marker: they are placed at fixed offsets from the head
(approximate anthropometry, documented below).  CMU data: free for all uses
(mocap.cs.cmu.edu, NSF EIA-0196217).

Run:  python tools/make_mean_poses.py [--data ../shared/data]
"""
from __future__ import annotations

import argparse
import glob
import os
from pathlib import Path

import numpy as np

from monocap.geometry import rotation_y
from monocap.io.atomic import atomic_write
from monocap.io.bvh import read_bvh
from monocap.skeleton import convert, get_skeleton


def canonical(P: np.ndarray, lhip: int, rhip: int, root: int = 0) -> np.ndarray:
    """Root-relative, hip line (R->L) turned onto +X about Y."""
    P = P - P[:, root:root + 1]
    hip = P[:, lhip] - P[:, rhip]
    ang = np.arctan2(-hip[:, 2], hip[:, 0])
    return P @ np.swapaxes(rotation_y(-ang), 1, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
    ap.add_argument("-o", "--output", default=str(Path(__file__).resolve().parents[1] / "monocap" / "data" / "mean_poses.npz"))
    args = ap.parse_args()
    files = sorted(f for f in glob.glob(os.path.join(args.data, "cmu", "bvh", "*.bvh")) if not Path(f).name.startswith("35_"))
    if not files:
        raise SystemExit(f"no CMU BVH files under {args.data}/cmu/bvh")
    sk38 = get_skeleton("cmu38")
    poses = []
    for f in files:
        mo = read_bvh(f)
        poses.append(canonical(mo.poses_3d[::4], sk38.index("LeftHip"), sk38.index("RightHip")))
    P = np.concatenate(poses)
    mean38 = P.mean(0)
    out = {"cmu38": mean38}
    keep31 = [i for i, n in enumerate(sk38.joints) if not n.endswith("_end")]
    out["cmu31"] = mean38[keep31]
    out["h36m32"] = convert(mean38, "cmu38", "h36m32")[0]
    out["h36m17"] = convert(mean38, "cmu38", "h36m17")[0]
    out["mpii16"] = convert(out["h36m17"], "h36m17", "mpii16")[0]
    h = out["h36m17"]
    H = get_skeleton("h36m17")
    nose = h[H.index("Neck/Nose")]
    head = h[H.index("Head")]
    # COCO face points: offsets in metres from the H36M nose point (person faces +Z, left = +X).
    face = {"nose": nose + [0.0, 0.0, 0.08], "left_eye": nose + [0.035, 0.035, 0.06],
            "right_eye": nose + [-0.035, 0.035, 0.06], "left_ear": nose + [0.075, 0.02, -0.02],
            "right_ear": nose + [-0.075, 0.02, -0.02]}
    del head
    C = get_skeleton("coco17")
    coco = np.zeros((17, 3))
    src = {"left_shoulder": "LShoulder", "right_shoulder": "RShoulder", "left_elbow": "LElbow", "right_elbow": "RElbow",
           "left_wrist": "LWrist", "right_wrist": "RWrist", "left_hip": "LHip", "right_hip": "RHip",
           "left_knee": "LKnee", "right_knee": "RKnee", "left_ankle": "LFoot", "right_ankle": "RFoot"}
    for i, n in enumerate(C.joints):
        coco[i] = face[n] if n in face else h[H.index(src[n])]
    out["coco17"] = coco - coco[C.root]
    out = {k: np.asarray(v, dtype=np.float32) for k, v in out.items()}

    def write(tmp):
        np.savez(tmp, **out)
    atomic_write(args.output, write)
    print(f"wrote {args.output} from {len(files)} CMU walk trials ({len(P)} frames at 30 Hz)")


if __name__ == "__main__":
    main()
