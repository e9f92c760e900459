"""BlazePose 2D on the 400 LSP images (../shared/data/lsp): detection rate, PCK@0.2, and RepNet 3D.

Per image: BlazePose full (no tracking) on the photo, optionally upscaled so its shorter side is
``--min-side`` px (LSP photos are small: median person 103 px); landmarks mapped to the 14 LSP
joints (ankles, knees, hips, wrists, elbows, shoulders; neck = shoulder midpoint; BlazePose has no
head top, so the head top is not scored).  PCK@0.2: a labelled-visible joint is correct within
0.2 x the torso size (label distance left shoulder - right hip, the usual LSP convention);
reported over the detected images and over all 400 (a missed image scores 0).  Every detected
image is lifted by every shipped lifter next to BlazePose's own 3D (``pose_world_landmarks`` of
the same detection call, the baseline a user has for free), and as ``monocap lift`` lifts photos
(RepNet's pose blended with BlazePose's 3D, then fitted to the 2D: :func:`monocap.repnet.fit2d.blend_detector_3d`),
with ground-truth-free metrics:

* symmetry error (Sec. 5.8.3: |left - right| over upper/lower arms, thighs, shins), mm, each pose
  first scaled to the total bone length of the h36m17 rest pose (one size for every method);
* reprojection to the LSP *labels* (not the detections): the 12 limb joints after the best
  weak-perspective camera (least squares, :func:`monocap.camera.estimate_weak_perspective`), mean
  joint distance in torso lengths (label left shoulder - right hip);
* left/right depth order: for the 6 joint pairs (shoulders ... ankles), how often a method puts
  the same side nearer the camera as BlazePose does (no ground truth: agreement, not accuracy);
* a panel PNG (``--panel``) of example photos: the photo with its labels, then front and side
  views of every method.  It shows LSP photos, which are research-only: write it outside the
  repository and do not publish it.

    monocap bench lsp [--min-side 0] [--limit 400] [--panel /tmp/lsp_panel.png] [--examples 8]
"""
from __future__ import annotations

import time

import numpy as np

from ..cliargs import OneLineParser, count, non_negative_count
from ..errors import InputError
from .common import command_line, print_preamble, print_table, require_data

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


def build_parser() -> OneLineParser:
    """The options of ``monocap bench lsp``."""
    ap = OneLineParser(prog="monocap bench lsp", description=__doc__.splitlines()[0])
    ap.add_argument("--min-side", type=non_negative_count, default=0, help="upscale images so the shorter side is at least this "
                                                          "(0 = as they are)")
    ap.add_argument("--limit", type=count, default=400)
    ap.add_argument("--panel", help="write a panel PNG of example photos (front / side view of every method); it "
                    "holds LSP photos (research-only): keep it outside the repository")
    ap.add_argument("--examples", type=count, default=8, help="photos in the panel (random, seed 0)")
    ap.add_argument("--min-confidence", type=float, default=0.0, help="drop BlazePose landmarks below this "
                    "visibility before lifting (0 = keep all, what monocap lift does; 0.2 = the default before 2026-12-17)")
    return ap


def run(argv: list[str] | None = None) -> int:
    import cv2
    from scipy.io import loadmat

    from ..detect import BlazePoseDetector, blazepose_to_coco17
    ap = build_parser()
    args = ap.parse_args(argv)
    if not 0.0 <= args.min_confidence <= 1.0:
        ap.error(f"--min-confidence must be in [0, 1] (a BlazePose visibility), got {args.min_confidence}")
    cmd = command_line("lsp", argv)
    d = require_data("lsp")
    J = loadmat(d / "joints.mat")["joints"]             # (14, 3, N)
    n = min(args.limit, J.shape[2])
    print_preamble("monocap bench lsp", cmd)
    hits, total, det_ok = np.zeros(13), np.zeros(13), []
    coco, cocoC, world, kept = [], [], [], []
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
            p, c = blazepose_to_coco17(P33, V33, args.min_confidence)
            coco.append(p)
            cocoC.append(c)
            world.append(det.last_world)
            kept.append(k)
    t_det = time.perf_counter() - t0
    detected = np.array(det_ok)
    # PCK over detected images only: recount the labelled joints of the detected images
    tot_det = np.zeros(13)
    for k in np.flatnonzero(detected).tolist():
        lab, vis = J[:, :2, k], J[:, 2, k] > 0
        tot_det += vis[:13] & (np.linalg.norm(lab[9] - lab[2]) > 0)
    rows = [[LSP_NAMES[j], 100 * hits[j] / max(tot_det[j], 1), 100 * hits[j] / max(total[j], 1)] for j in range(13)]
    rows.append(["all 13", 100 * hits.sum() / max(tot_det.sum(), 1), 100 * hits.sum() / max(total.sum(), 1)])
    print(f"detected: {int(detected.sum())} of {n} images ({100 * detected.mean():.1f} %); detection {t_det:.1f} s "
          f"({n / t_det:.1f} images/s){'; upscaled to min side ' + str(args.min_side) if args.min_side else ''}\n")
    print_table("PCK@0.2 (torso) of BlazePose mapped to LSP joints, %", ["joint", "detected images", "all images"],
                rows)
    if coco:
        compare_lifters(np.array(coco), np.array(cocoC), np.array(world), J[:, :, kept], kept, d, args)
    return 0


#: LSP label joints (first 12, the limbs) as h36m17 joint names
LSP_LIMBS_H36M = ("RFoot", "RKnee", "RHip", "LHip", "LKnee", "LFoot", "RWrist", "RElbow", "RShoulder", "LShoulder",
                  "LElbow", "LWrist")
_PAIRS = (("LShoulder", "RShoulder"), ("LElbow", "RElbow"), ("LWrist", "RWrist"), ("LHip", "RHip"),
          ("LKnee", "RKnee"), ("LFoot", "RFoot"))


def _one_size(X: np.ndarray, sk) -> np.ndarray:
    """Each pose scaled so that its total bone length is the h36m17 rest pose's."""
    from ..skeleton import bone_lengths
    ref = bone_lengths(sk.rest_pose[None], sk).sum()
    return X * (ref / np.maximum(bone_lengths(X, sk).sum(-1), 1e-9))[:, None, None]


def label_reprojection(X: np.ndarray, labels: np.ndarray, sk) -> np.ndarray:
    """Per image: mean distance (torso lengths) of the 12 labelled limb joints to the projection of
    ``X (N, 17, 3)`` through the least-squares weak-perspective camera; ``labels (14, 3, N)`` LSP."""
    from ..camera import estimate_weak_perspective
    idx = [sk.index(n) for n in LSP_LIMBS_H36M]
    lab = np.transpose(labels[:12, :2], (2, 0, 1)).astype(np.float64)
    vis = (np.transpose(labels[:12, 2], (1, 0)) > 0).astype(np.float64)
    torso = np.linalg.norm(labels[9, :2] - labels[2, :2], axis=0)
    Xl = X[:, idx]
    K, t = estimate_weak_perspective(lab, Xl, vis)
    err = np.linalg.norm(Xl @ np.swapaxes(K, 1, 2) + t[:, None] - lab, axis=-1)
    out = (err * vis).sum(1) / np.maximum(vis.sum(1), 1) / np.maximum(torso, 1e-9)
    return np.where((vis.sum(1) >= 4) & (torso > 0), out, np.nan)


def depth_order(Xc: np.ndarray, sk) -> np.ndarray:
    """``(N, 6)`` True where the left joint of each pair is nearer the camera (camera frame, z away)."""
    return np.stack([Xc[:, sk.index(a), 2] < Xc[:, sk.index(b), 2] for a, b in _PAIRS], 1)


def compare_lifters(coco, cocoC, world, labels, kept, data_dir, args) -> dict:
    """Every shipped lifter, alone and with the per-image fit to its 2D, and BlazePose's own 3D on the
    detected images; prints the table (module docstring) and optionally the panel."""
    import time

    from ..detect import blazepose_world_to_h36m17
    from ..metrics import symmetry_error
    from ..repnet.fit2d import DETECTOR_3D_WEIGHT, blend_detector_3d, fit_reconstruction
    from ..lifters import reconstruct_repnet, reconstruct_supervised
    from ..lifters import default_model_path
    from ..skeleton import convert, get_skeleton
    from ..lifters import default_supervised_path
    sk = get_skeleton("h36m17")
    W, m = convert(coco, "coco17", "h36m17", cocoC)
    keep = ((m > 0).sum(1) >= 2) & np.isfinite(world).all((1, 2))
    W, m, world, labels = W[keep], m[keep], world[keep], labels[:, :, keep]
    kept = [k for k, ok in zip(kept, keep) if ok]
    poses, timing = {}, {}
    # (row, lift, the row of its fit to the 2D or None); monocap lift does "RepNet + mirror average + BlazePose 3D
    # + fit to 2D" (below)
    runs = (("RepNet (shipped)", lambda: reconstruct_repnet(W, sk, m, model=default_model_path(), mirror_average=False),
             "RepNet + fit to 2D"),
            ("RepNet + mirror average", lambda: reconstruct_repnet(W, sk, m, model=default_model_path()),
             "RepNet + mirror average + fit to 2D"),
            ("supervised (shipped)", lambda: reconstruct_supervised(W, sk, m, model=default_supervised_path()),
             "supervised + fit to 2D"))
    recs = {}
    for label, lift, fit_label in runs:
        t0 = time.perf_counter()
        rec = recs[label] = lift()
        timing[label] = (time.perf_counter() - t0) / len(W)
        poses[label] = rec.poses_camera
        if fit_label:
            t0 = time.perf_counter()
            fit = fit_reconstruction(rec, W, m)
            timing[fit_label] = timing[label] + (time.perf_counter() - t0) / len(W)
            poses[fit_label] = fit.poses_camera
    bp = poses["BlazePose world landmarks"] = blazepose_world_to_h36m17(world)
    timing["BlazePose world landmarks"] = 0.0
    # what monocap lift does with photos: the lifter's pose blended with the detector's own 3D, then the fit;
    # and the fit alone on BlazePose's 3D (weight 1), to show what the blend adds to each of its parts
    ma = "RepNet + mirror average"
    for label, w in ((f"{ma} + BlazePose 3D ({DETECTOR_3D_WEIGHT:g}) + fit to 2D (lift)", DETECTOR_3D_WEIGHT),
                     ("BlazePose world landmarks + fit to 2D", 1.0)):
        t0 = time.perf_counter()
        fit = fit_reconstruction(blend_detector_3d(recs[ma], bp, w), W, m)
        timing[label] = (timing[ma] if w < 1 else 0.0) + (time.perf_counter() - t0) / len(W)
        poses[label] = fit.poses_camera
    ref = depth_order(poses["BlazePose world landmarks"], sk)
    rows, out = [], {}
    for label, X in poses.items():
        X = X - X[:, :1]
        sym = symmetry_error(_one_size(X, sk), sk)
        rep = label_reprojection(X, labels, sk)
        agree = 100 * (depth_order(X, sk) == ref).mean()
        out[label] = {"sym": sym, "rep": rep}
        rows.append([label, f"{np.nanmean(rep):.4f}", f"{np.nanmedian(rep):.4f}", float(sym.mean()), float(np.median(sym)),
                     agree, 1000 * timing[label]])
    print_table(f"3D on the {len(W)} detected LSP photos (no 3D ground truth; poses scaled to one size)",
                ["method", "label reprojection, torso lengths: mean", "median", "symmetry mm: mean", "median",
                 "L/R depth order = BlazePose %", "ms per image"], rows)
    print("reprojection: the 12 labelled limb joints after the best weak-perspective camera; BlazePose's depth order "
          "is the reference of the agreement column (100 % for itself by definition).\n")
    if args.panel:
        _panel(args.panel, kept, poses, data_dir, labels, args.examples, sk)
    return out


def _panel(path, kept, poses, data_dir, labels, n, sk) -> None:
    """Photo + labels, then front (x, y) and side (z, y) views of each method, for ``n`` random photos."""
    import cv2

    from ..io.atomic import atomic_write
    from ..plots import _pyplot
    plt = _pyplot()
    rng = np.random.default_rng(0)
    pick = np.sort(rng.choice(len(kept), size=min(n, len(kept)), replace=False))
    methods = list(poses)
    fig, axes = plt.subplots(len(pick), 1 + 2 * len(methods), figsize=(2.0 * (1 + 2 * len(methods)), 2.2 * len(pick)))
    axes = np.atleast_2d(axes)
    for r, i in enumerate(pick):
        bgr = cv2.imread(str(data_dir / "images" / f"im{kept[i] + 1:05d}.jpg"))
        if bgr is None:
            raise InputError(f"{data_dir / 'images'}: image im{kept[i] + 1:05d}.jpg cannot be read")
        img = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        ax = axes[r, 0]
        ax.imshow(img)
        lab = labels[:, :, i]
        ax.scatter(lab[:12, 0], lab[:12, 1], s=4, c="yellow")
        ax.set_title(f"im{kept[i] + 1:05d}", fontsize=7)
        for c, label in enumerate(methods):
            X = poses[label][i] - poses[label][i][:1]
            for v, (a, b) in enumerate(((0, 1), (2, 1))):
                ax = axes[r, 1 + 2 * c + v]
                for j, p in enumerate(sk.parents):
                    if p < 0:
                        continue
                    col = "#1f5fbf" if j in sk.left else ("#c8322d" if j in sk.right else "#333")
                    ax.plot([X[p, a], X[j, a]], [X[p, b], X[j, b]], c=col, lw=1.2)
                ax.set_aspect("equal")
                ax.invert_yaxis()
                if r == 0:
                    ax.set_title(f"{label}\n{'front' if v == 0 else 'side'}", fontsize=6)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()))
    print(f"panel: {path} ({len(pick)} photos, random seed 0)")
