"""BlazePose 2D on the 400 LSP images (../shared/data/lsp): detection rate, PCK@0.2, and RepNet 3D.

Per image: BlazePose full (no tracking) on the photo, optionally upscaled so its shorter side is
``--min-side`` px (LSP photos are small: median person 103 px); landmarks mapped to the 14 LSP
joints (ankles, knees, hips, wrists, elbows, shoulders; neck = shoulder midpoint; BlazePose has no
head top, so the head top is not scored).  PCK@0.2: a labelled-visible joint is correct within
0.2 x the torso size (label distance left shoulder - right hip, the usual LSP convention);
reported over the detected images and over all 400 (a missed image scores 0).  Every detected
image is lifted by the shipped RepNet model (coco17 -> h36m17) and its 3D symmetry error
(Sec. 5.8.3: |left - right| over upper/lower arms, thighs, shins, mm) is reported.

    monocap bench lsp [--min-side 0] [--limit 400]
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time

import numpy as np

from ..cliargs import count, non_negative_count
from .common import machine_line, print_table, require_data

#: LSP joint order -> BlazePose landmark names (neck: mean of the shoulders; head top: none)
LSP_FROM_BLAZEPOSE = ("right_ankle", "right_knee", "right_hip", "left_hip", "left_knee", "left_ankle",
                      "right_wrist", "right_elbow", "right_shoulder", "left_shoulder", "left_elbow",
                      "left_wrist", ("left_shoulder", "right_shoulder"), None)
LSP_NAMES = ("RAnkle", "RKnee", "RHip", "LHip", "LKnee", "LAnkle", "RWrist", "RElbow", "RShoulder", "LShoulder",
             "LElbow", "LWrist", "Neck", "HeadTop")


def blazepose_to_lsp(P33: np.ndarray, V33: np.ndarray):
    from ..io.keypoints import BLAZEPOSE33_NAMES
    idx = {n: i for i, n in enumerate(BLAZEPOSE33_NAMES)}
    P, V = np.zeros((14, 2)), np.zeros(14)
    for k, src in enumerate(LSP_FROM_BLAZEPOSE):
        if src is None:
            continue
        names = (src,) if isinstance(src, str) else src
        P[k] = np.mean([P33[idx[n]] for n in names], 0)
        V[k] = min(V33[idx[n]] for n in names)
    return P, V


def run(argv: list[str] | None = None) -> int:
    import cv2
    from scipy.io import loadmat

    from ..detect import BlazePoseDetector, blazepose_to_coco17
    from ..metrics import symmetry_error
    from ..methods import reconstruct_repnet
    from ..skeleton import convert, get_skeleton
    ap = argparse.ArgumentParser(prog="monocap bench lsp", description=__doc__.splitlines()[0])
    ap.add_argument("--min-side", type=non_negative_count, default=0, help="upscale images so the shorter side is at least this "
                                                          "(0 = as they are)")
    ap.add_argument("--limit", type=count, default=400)
    args = ap.parse_args(argv)
    cmd = "monocap bench lsp " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[3:]))
    d = require_data("lsp")
    J = loadmat(d / "joints.mat")["joints"]             # (14, 3, N)
    n = min(args.limit, J.shape[2])
    print(f"# monocap bench lsp\n\ncommand: `{cmd.strip()}`  \n{machine_line()}\n")
    hits, total, det_ok = np.zeros(13), np.zeros(13), []
    coco, cocoC = [], []
    t0 = time.perf_counter()
    with BlazePoseDetector(tracking=False) as det:
        for k in range(n):
            img = cv2.imread(str(d / "images" / f"im{k + 1:05d}.jpg"))
            if img is None:
                det_ok.append(False)
                continue
            s = 1.0
            if args.min_side and min(img.shape[:2]) < args.min_side:
                s = args.min_side / min(img.shape[:2])
                img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_CUBIC)
            out = det(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
            lab, vis = J[:, :2, k], J[:, 2, k] > 0
            torso = np.linalg.norm(lab[9] - lab[2])
            scored = vis[:13] & (torso > 0)
            total += scored
            det_ok.append(out is not None)
            if out is None:
                continue
            P33, V33 = out[0] / s, out[1]
            P, _ = blazepose_to_lsp(P33, V33)
            ok = np.linalg.norm(P[:13] - lab[:13], axis=-1) <= 0.2 * torso
            hits += ok & scored
            p, c = blazepose_to_coco17(P33, V33)
            coco.append(p)
            cocoC.append(c)
    t_det = time.perf_counter() - t0
    det_ok = np.array(det_ok)
    # PCK over detected images only: recount the labelled joints of the detected images
    tot_det = np.zeros(13)
    for k in np.flatnonzero(det_ok):
        lab, vis = J[:, :2, k], J[:, 2, k] > 0
        tot_det += vis[:13] & (np.linalg.norm(lab[9] - lab[2]) > 0)
    rows = [[LSP_NAMES[j], 100 * hits[j] / max(tot_det[j], 1), 100 * hits[j] / max(total[j], 1)] for j in range(13)]
    rows.append(["all 13", 100 * hits.sum() / max(tot_det.sum(), 1), 100 * hits.sum() / max(total.sum(), 1)])
    print(f"detected: {int(det_ok.sum())} of {n} images ({100 * det_ok.mean():.1f} %); detection {t_det:.1f} s "
          f"({n / t_det:.1f} images/s){'; upscaled to min side ' + str(args.min_side) if args.min_side else ''}\n")
    print_table("PCK@0.2 (torso) of BlazePose mapped to LSP joints, %", ["joint", "detected images", "all images"],
                rows)
    if coco:
        sk = get_skeleton("h36m17")
        W, m = convert(np.array(coco), "coco17", "h36m17", np.array(cocoC))
        keep = (m > 0).sum(1) >= 2
        t1 = time.perf_counter()
        rec = reconstruct_repnet(W[keep], sk, m[keep])
        sym = symmetry_error(rec.poses_3d, sk)
        print_table(f"RepNet 3D of the {int(keep.sum())} detected images (shipped model; no 3D ground truth)",
                    ["symmetry error mm: mean", "std", "max", "median", "lift s"],
                    [[float(sym.mean()), float(sym.std()), float(sym.max()), float(np.median(sym)),
                      time.perf_counter() - t1]])
    return 0
