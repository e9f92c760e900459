"""From images, video or keypoint files to 3D: ``monocap lift INPUT -o OUTDIR`` (thesis Fig. 1.2).

detect 2D (BlazePose, :mod:`monocap.detect`) or read it (OpenPose / COCO JSON, monocap npz)
-> coco17 -> h36m17 (:func:`monocap.skeleton.convert`) -> lift (RepNet per frame, refined over the
sequence by :mod:`monocap.refine`; or KCS / PCA NRSfM) -> outputs in OUTDIR:

* ``<stem>_2d.npz`` the detected coco17 2D (written before lifting; ``monocap lift`` takes it again);
* ``<stem>.npz``   monocap npz: h36m17 2D + confidence, ``poses_3d`` root-relative (metres, Y up,
  camera-aligned: x right, y up, z towards the camera), ``root_trajectory`` (T, 3), the raw
  coco17 detections, cameras, per-frame status;
* ``<stem>.json``  named joints per frame (3D with root motion, and the 2D), with each frame's status;
* ``<stem>.csv``   one row per frame: ``frame, name, status, <joint>_x, <joint>_y, <joint>_z, ...``;
* ``<stem>.bvh``   joint rotations of a constant-length skeleton, root motion kept (:mod:`monocap.kinematics`);
* ``<stem>_viewer.html``  the interactive viewer (:mod:`monocap.viewer`);
* ``<stem>_render.mp4`` (``.png`` for one image)  frame + 2D | 3D (:mod:`monocap.render`);
* ``report.json``  timings, counts and every frame that failed, with the reason.

A frame where nothing could be read or no person was found is reported and skipped; its 3D is
interpolated from its neighbours for the BVH / viewer / render (status ``interpolated``) and left
empty (NaN / null) in the JSON / CSV positions (``lifted`` marks them in the npz).  A long run
never stops on one bad frame; Ctrl-C during detection lifts and writes the frames detected so far.

Root motion: a weak-perspective camera gives the person's image position ``c_t`` and scale ``s_t``
(px per metre); with a focal length ``f`` (px; default the larger image side, a ~53 degree field
of view; ``--focal`` to set it) the root is at ``((c_t - pp) / s_t, f / s_t)`` in camera
coordinates, ``pp`` = image centre.  Its depth is as good as the scale estimate (noisy for one
frame; the refinement smooths it).
"""
from __future__ import annotations

import csv
import io
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .io.keypoints import Keypoints2D
from .methods.base import InputError, Reconstruction
from .skeleton import convert, get_skeleton

__all__ = ["LiftResult", "detect_frames", "lift_keypoints", "run_lift", "read_input_keypoints"]

_Y_UP = np.array([1.0, -1.0, -1.0])     # camera axes (y down, z away) -> x right, y up, z towards the camera
_KEYPOINT_SUFFIXES = {".json", ".npz"}


@dataclass
class LiftResult:
    skeleton: object
    keypoints_2d: np.ndarray            # (T, 17, 2) h36m17, px
    confidence: np.ndarray              # (T, 17)
    poses_cam: np.ndarray               # (T, 17, 3) root-relative camera frame (y down), NaN where not lifted
    scale: np.ndarray                   # (T,) px per metre
    centre: np.ndarray                  # (T, 2) px, root image position
    status: list[str]
    method: str
    refined: bool
    timings: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)

    def filled_poses(self) -> np.ndarray:
        """``poses_cam`` with frames that were not lifted interpolated from their neighbours."""
        return _interpolate(self.poses_cam)


def _interpolate(X: np.ndarray) -> np.ndarray:
    X = np.array(X, dtype=np.float64)
    ok = np.isfinite(X).all(axis=tuple(range(1, X.ndim)))
    if ok.all() or not ok.any():
        return np.nan_to_num(X)
    t = np.arange(len(X))
    flat = X.reshape(len(X), -1)
    for k in range(flat.shape[1]):
        flat[~ok, k] = np.interp(t[~ok], t[ok], flat[ok, k])
    return flat.reshape(X.shape)


def _detect_one(det, fr):
    """coco17 points, confidence, the 33 raw landmarks and an error message (or None) of one frame."""
    from .detect import blazepose_to_coco17
    p, c, r33 = np.zeros((17, 2)), np.zeros(17), np.full((33, 3), np.nan)
    if fr.image is None:
        return p, c, r33, fr.error or "unreadable"
    try:
        out = det(fr.image)
    except Exception as e:        # a detector failure on one frame must not stop the run
        return p, c, r33, f"detector error: {e}"
    if out is None:
        return p, c, r33, "no person detected"
    r33 = np.concatenate([out[0], out[1][:, None]], 1)
    p, c = blazepose_to_coco17(out[0], out[1])
    return p, c, r33, None if (c > 0).sum() >= 2 else "fewer than 2 confident joints"


def detect_frames(source, tracking: bool | None = None, progress: bool = True) -> tuple[Keypoints2D, float]:
    """BlazePose on every frame of a :class:`monocap.io.media.FrameSource`.

    Returns coco17 :class:`Keypoints2D` (failed frames have confidence 0 and a reason in ``failed``;
    ``raw`` = the 33 BlazePose landmarks) and the detection time in seconds.
    """
    from .detect import BlazePoseDetector
    tracking = source.kind != "image" if tracking is None else tracking
    P, C, names, failed, raw33 = [], [], [], {}, []
    try:
        from tqdm import tqdm
        bar = tqdm(total=len(source) or None, desc="detecting 2D", unit="frame", disable=not progress, file=sys.stderr)
    except ImportError:     # pragma: no cover - tqdm is a dependency
        bar = None
    t0 = time.perf_counter()
    interrupted = None
    with BlazePoseDetector(tracking=tracking) as det:
        try:
            for fr in source:
                p, c, r33, err = _detect_one(det, fr)
                if err:
                    failed[fr.index] = err
                names.append(fr.name)
                P.append(p)
                C.append(c)
                raw33.append(r33)
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt:     # keep what was detected: those frames are lifted and written
            n = min(len(P), len(C), len(names), len(raw33))
            P, C, names, raw33 = P[:n], C[:n], names[:n], raw33[:n]
            failed = {k: v for k, v in failed.items() if k < n}
            interrupted = n
    if bar is not None:
        bar.close()
    kp = Keypoints2D(np.array(P).reshape(-1, 17, 2), np.array(C).reshape(-1, 17), names, failed, str(source.path),
                     "blazepose33")
    kp.raw = np.array(raw33).reshape(-1, 33, 3)
    kp.interrupted = interrupted
    return kp, time.perf_counter() - t0


def read_input_keypoints(path: Path) -> Keypoints2D:
    """A keypoint file: OpenPose JSON (file or folder), COCO results JSON or a monocap npz."""
    from .io.keypoints import read_keypoint_file
    if path.suffix.lower() == ".npz":
        from .io.npz import load_monocap_npz
        d = load_monocap_npz(path)
        if d["keypoints_2d"] is None:
            raise InputError(f"{path}: no 'keypoints_2d' to lift")
        W = d["keypoints_2d"]
        C = d["confidence"] if d["confidence"] is not None else np.ones(W.shape[:2])
        return Keypoints2D(W, C, [f"{t:06d}" for t in range(len(W))], {}, str(path), d["skeleton"].name,
                           skeleton=d["skeleton"].name, fps=d["fps"])
    return read_keypoint_file(path)


def lift_keypoints(kp: Keypoints2D, method: str = "auto", *, model=None, refine: bool | None = None,
                   refine_config=None, method_options: dict | None = None) -> LiftResult:
    """Lift one person's 2D keypoints (any built-in skeleton with a map to h36m17) to h36m17 3D."""
    from .methods import METHODS
    sk = get_skeleton("h36m17")
    if kp.skeleton == "h36m17":
        W, m = np.asarray(kp.keypoints_2d, float), np.asarray(kp.confidence, float)
    else:
        try:
            W, m = convert(kp.keypoints_2d, kp.skeleton, "h36m17", kp.confidence)
        except KeyError as e:
            raise InputError(f"{kp.source}: keypoints on {kp.skeleton!r} cannot be lifted: {e.args[0]}") from None
    T = len(W)
    status = ["ok"] * T
    for t, why in kp.failed.items():
        status[t] = why
    good = np.array([(m[t] > 0).sum() >= 2 and status[t] == "ok" for t in range(T)])
    for t in np.flatnonzero(~good):
        if status[t] == "ok":
            status[t] = "fewer than 2 visible joints"
    if not good.any():
        raise InputError(f"{kp.source}: no frame with a person to lift ({T} frame(s); "
                         f"{', '.join(sorted(set(status)))})")
    if method == "auto":
        method = "repnet"
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose from auto, {', '.join(sorted(METHODS))}")
    if refine is None:
        refine = method == "repnet" and good.sum() >= 3
    timings = {}
    t0 = time.perf_counter()
    Wg, mg = W[good], m[good]
    kwargs = dict(method_options or {})
    if method == "repnet" and model:
        kwargs["model"] = model
    if method != "repnet":
        if good.sum() < 2:
            raise InputError(f"--method {method} needs a sequence (at least 2 frames with a person); use repnet")
        never = [sk.joints[j] for j in np.flatnonzero((mg > 0).sum(0) == 0)]
        if never:
            raise InputError(f"--method {method} needs every h36m17 joint seen in some frame; never seen: "
                             f"{', '.join(never)}. --method repnet (the default) lifts frames with missing joints")
    rec: Reconstruction = METHODS[method](Wg, sk, mg, **kwargs)
    timings["lift_s"] = time.perf_counter() - t0
    if rec.skeleton.joints != sk.joints:
        raise InputError(f"method {method} returned {rec.skeleton.name!r}, expected h36m17")
    Xc = rec.poses_camera
    Xc = Xc - Xc[:, sk.root:sk.root + 1]
    from .camera import camera_scale
    s, c = camera_scale(rec.cameras), np.asarray(rec.translations, float)
    diag = {"method": method, "reprojection_px": rec.diagnostics.get("reprojection_px")}
    refined = False
    if refine and good.sum() >= 3:
        from .refine import refine_sequence
        t0 = time.perf_counter()
        # the frames without a person are gaps: refine the lifted frames as one sequence
        ref = refine_sequence(Wg, sk, rec, mg, refine_config)
        timings["refine_s"] = time.perf_counter() - t0
        Xc, s, c = ref.poses_3d, camera_scale(ref.cameras), ref.translations
        diag["mirrored_frames"] = ref.diagnostics["mirrored_frames"]
        refined = True
    full = np.full((T, sk.num_joints, 3), np.nan)
    full[good] = Xc
    S, Cc = np.full(T, np.nan), np.full((T, 2), np.nan)
    S[good], Cc[good] = s, c
    return LiftResult(sk, W, m, full, S, Cc, status, method, refined, timings, diag)


def root_trajectory(res: LiftResult, image_size, focal: float | None) -> np.ndarray:
    """Root positions ``(T, 3)`` in camera coordinates (metres, y down, z away); see module doc."""
    S = _interpolate(res.scale[:, None])[:, 0]
    C = _interpolate(res.centre)
    if image_size is not None:
        pp = np.array(image_size, dtype=float) / 2
        f = float(focal) if focal else float(max(image_size))
    else:
        ok = res.confidence > 0
        v = res.keypoints_2d[ok]
        pp = (v.min(0) + v.max(0)) / 2 if len(v) else np.zeros(2)
        f = float(focal) if focal else float(max(np.ptp(v, 0).max() * 2, 1.0)) if len(v) else 1000.0
    S = np.maximum(S, 1e-9)
    return np.concatenate([(C - pp) / S[:, None], (f / S)[:, None]], 1)


def _write_json(path, res: LiftResult, world, names, fps, source):
    from .io.atomic import atomic_write
    sk = res.skeleton
    frames = []
    for t in range(len(world)):
        lifted = np.isfinite(res.poses_cam[t]).all()
        frames.append({
            "index": t, "name": names[t] if t < len(names) else str(t), "status": res.status[t],
            "joints_3d": {n: np.round(world[t, j], 5).tolist() for j, n in enumerate(sk.joints)} if lifted else None,
            "joints_2d": {n: [round(float(res.keypoints_2d[t, j, 0]), 2), round(float(res.keypoints_2d[t, j, 1]), 2),
                              round(float(res.confidence[t, j]), 3)] for j, n in enumerate(sk.joints)},
        })
    doc = {"format": "monocap lift 1", "source": str(source), "method": res.method, "refined": res.refined,
           "skeleton": sk.name, "joints": list(sk.joints), "parents": list(sk.parents), "fps": fps,
           "units": "metres (3D), pixels (2D)",
           "coordinates": "camera-aligned, x right, y up, z towards the camera; root motion included",
           "frames": frames}
    atomic_write(path, lambda fh: json.dump(doc, fh), text=True)


def _write_csv(path, res: LiftResult, world, names):
    from .io.atomic import atomic_write
    sk = res.skeleton
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["frame", "name", "status"] + [f"{n}_{a}" for n in sk.joints for a in "xyz"])
    for t in range(len(world)):
        lifted = np.isfinite(res.poses_cam[t]).all()
        vals = [f"{v:.5f}" for v in world[t].reshape(-1)] if lifted else [""] * (3 * sk.num_joints)
        w.writerow([t, names[t] if t < len(names) else t, res.status[t]] + vals)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()), text=True)


def run_lift(input_path, outdir, *, method: str = "auto", model=None, method_options: dict | None = None,
             refine: bool | None = None,
             focal: float | None = None, fps: float | None = None, render: str = "auto", tracking=None,
             progress: bool = True, log=print) -> dict:
    """The whole ``monocap lift`` (see module doc).  Returns the report dict (also in report.json)."""
    from .io.atomic import atomic_write
    from .io.bvh import write_bvh
    from .io.npz import save_monocap_npz
    from .kinematics import fit_kinematics
    from .viewer import write_viewer
    inp = Path(input_path)
    out = Path(outdir)
    if not inp.exists():
        raise InputError(f"{inp}: no such file or folder")
    if out.exists() and not out.is_dir():
        raise InputError(f"-o {out}: exists and is not a folder; give a folder for the outputs")
    if inp.resolve() == out.resolve():
        raise InputError(f"-o {out}: is the input folder; give another folder so no input is overwritten")
    out.mkdir(parents=True, exist_ok=True)
    stem = inp.stem if inp.is_file() else inp.name
    t_start = time.perf_counter()
    timings: dict = {}
    frames_for_render = None
    image_size = None
    is_keypoints = (inp.is_file() and inp.suffix.lower() in _KEYPOINT_SUFFIXES) or (
        inp.is_dir() and any(inp.glob("*.json")) and not any(p.suffix.lower() in {".jpg", ".png", ".jpeg"}
                                                             for p in inp.iterdir()))
    if is_keypoints:
        kp = read_input_keypoints(inp)
        kind = "keypoints"
        src_fps = kp.fps
    else:
        from .io.media import open_frames
        src = open_frames(inp)
        kind = src.kind
        kp, timings["detect_s"] = detect_frames(src, tracking=tracking, progress=progress)
        image_size = src.size
        src_fps = src.fps
        frames_for_render = src
    fps = float(fps or src_fps or 30.0)
    T = kp.num_frames
    if T == 0:
        raise InputError(f"{inp}: no frames")
    if not is_keypoints:
        # the 2D first, so that it survives whatever happens later (and can be lifted again without
        # detecting: `monocap lift OUTDIR/<stem>_2d.npz`)
        save_monocap_npz(out / f"{stem}_2d.npz", keypoints_2d=kp.keypoints_2d, confidence=kp.confidence,
                         skeleton="coco17", fps=fps, frame_names=np.asarray([str(n) for n in kp.frame_names]),
                         detections_blazepose33=kp.raw)
        if kp.interrupted is not None:
            log(f"interrupted after {kp.interrupted} frame(s): lifting and writing those")
    res = lift_keypoints(kp, method, model=model, refine=refine, method_options=method_options)
    timings.update(res.timings)
    t0 = time.perf_counter()
    cam = res.filled_poses()
    root = root_trajectory(res, image_size, focal)
    world_cam = cam + root[:, None]
    world = world_cam * _Y_UP
    lifted = np.isfinite(res.poses_cam).all((1, 2))
    status = [s if lifted[t] or s != "ok" else "not lifted" for t, s in enumerate(res.status)]
    status_out = [s if lifted[t] else f"{s} (interpolated)" for t, s in enumerate(status)]
    files = {}
    extra = {"root_trajectory": root * _Y_UP, "scale_px_per_m": res.scale, "centre_px": res.centre,
             "detections_coco17": kp.keypoints_2d, "detections_confidence": kp.confidence,
             "frame_names": np.asarray([str(n) for n in kp.frame_names]),
             "frame_status": np.asarray(res.status)}
    if kp.raw is not None:
        extra["detections_blazepose33"] = kp.raw
    # the npz validator wants finite poses: store the interpolated ones and a 'lifted' mask
    extra["lifted"] = lifted
    files["npz"] = save_monocap_npz(out / f"{stem}.npz", keypoints_2d=res.keypoints_2d, confidence=res.confidence,
                                    poses_3d=np.nan_to_num(cam * _Y_UP), skeleton=res.skeleton, fps=fps, **extra)
    _write_json(out / f"{stem}.json", res, world, kp.frame_names, fps, inp)
    files["json"] = out / f"{stem}.json"
    _write_csv(out / f"{stem}.csv", res, world, kp.frame_names)
    files["csv"] = out / f"{stem}.csv"
    fit = fit_kinematics(world, res.skeleton)
    files["bvh"] = write_bvh(out / f"{stem}.bvh", fit, fps)
    files["viewer"] = write_viewer(out / f"{stem}_viewer.html", world, res.skeleton, fps=fps, title=stem,
                                   frame_names=status_out)
    timings["export_s"] = time.perf_counter() - t0
    render_note = None
    if render != "none":
        t0 = time.perf_counter()
        try:
            suffix = ".png" if T == 1 else (".gif" if render == "gif" else ".mp4")
            imgs = ((fr.image for fr in frames_for_render) if frames_for_render is not None else (None for _ in range(T)))
            from .render import render_sequence
            files["render"] = render_sequence(
                out / f"{stem}_render{suffix}", imgs, res.keypoints_2d, res.confidence, res.skeleton, cam,
                res.skeleton, fps=fps, status=status_out, image_size=image_size)
        except (InputError, OSError, ValueError) as e:
            render_note = f"render skipped: {e}"
            log(render_note)
        timings["render_s"] = time.perf_counter() - t0
    timings["total_s"] = time.perf_counter() - t_start
    failed = {int(t): s for t, s in enumerate(res.status) if s != "ok"}
    report = {"input": str(inp), "kind": kind, "frames": T, "interrupted_after": kp.interrupted, "lifted": int(lifted.sum()), "failed": failed,
              "method": res.method, "refined": res.refined, "fps": fps, "image_size": image_size,
              "timings_s": {k: round(v, 4) for k, v in timings.items()},
              "frames_per_s": {k[:-2]: round(T / v, 2) for k, v in timings.items() if v > 0},
              "bvh_fit_error_mm": {"mean": float(fit.fit_error_mm[lifted].mean()) if lifted.any() else None,
                                   "max": float(fit.fit_error_mm[lifted].max()) if lifted.any() else None},
              "diagnostics": {k: v for k, v in res.diagnostics.items() if k != "reprojection_px"},
              "outputs": {k: str(v) for k, v in files.items()}}
    if render_note:
        report["render_note"] = render_note
    atomic_write(out / "report.json", lambda fh: json.dump(report, fh, indent=1, default=float), text=True)
    return report
