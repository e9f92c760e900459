"""From images, video or keypoint files to 3D: ``monocap lift INPUT -o OUTDIR`` (thesis Fig. 1.2).

detect 2D (BlazePose, :mod:`monocap.detect`) or read it (OpenPose / COCO JSON, monocap npz)
-> coco17 -> h36m17 (:func:`monocap.skeleton.convert`) -> lift (RepNet per frame, refined over the
sequence by :mod:`monocap.refine`; or KCS / PCA NRSfM) -> outputs in OUTDIR:

* ``<stem>_2d.npz`` the detected coco17 2D (written before lifting; ``monocap lift`` takes it again;
  not written when no frame had a person: such a run fails and leaves nothing, not even a new OUTDIR);
* ``<stem>.npz``   monocap npz: h36m17 2D + confidence, ``poses_3d`` root-relative (metres, Y up,
  camera-aligned: x right, y up, z towards the camera), ``root_trajectory`` (T, 3), the raw
  coco17 detections, cameras, per-frame status;
* ``<stem>.json``  named joints per frame (3D with root motion, and the 2D), with each frame's status;
* ``<stem>.csv``   one row per frame: ``frame, name, status, <joint>_x, <joint>_y, <joint>_z, ...``;
* ``<stem>.bvh``   joint rotations of a constant-length skeleton (T-pose at zero rotations), root
  motion kept, feet on the floor (:mod:`monocap.kinematics`, :func:`monocap.io.bvh.write_bvh`);
* ``<stem>_viewer.html``  the interactive viewer (:mod:`monocap.viewer`);
* ``<stem>_render.mp4`` (``.png`` for one image)  frame + 2D | 3D (:mod:`monocap.render`);
* with ``formats`` (``--formats``) also ``<stem>.trc`` / ``<stem>.c3d`` (markers for OpenSim and
  lab tools, on the floor) and ``<stem>_angles.csv`` (:mod:`monocap.angles`); the dispatch and
  which formats are the default: :func:`monocap.export.write_lift_outputs`;
* ``report.json``  timings, counts and every frame that failed, with the reason, every file written.

Several people in a keypoint file (:mod:`monocap.tracking`, ``--people``): every output above once
per tracked person, ``<stem>_person<N>.*`` over that person's frames, and ``people`` in the report.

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

import json
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .export import interpolate_frames
from .io.keypoints import Keypoints2D
from .errors import InputError
from .methods.base import Reconstruction
from .skeleton import convert, get_skeleton

__all__ = ["LiftResult", "detect_frames", "lift_keypoints", "run_lift", "read_input_keypoints"]

_log = logging.getLogger(__name__)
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
        return interpolate_frames(self.poses_cam)


def _detect_one(det, fr):
    """coco17 points, confidence, the 33 raw landmarks, BlazePose's 33 world landmarks and an error
    message (or None) of one frame."""
    from .detect import blazepose_to_coco17
    p, c, r33, w33 = np.zeros((17, 2)), np.zeros(17), np.full((33, 3), np.nan), np.full((33, 3), np.nan)
    if fr.image is None:
        return p, c, r33, w33, fr.error or "unreadable"
    try:
        out = det(fr.image)
    except Exception as e:        # a detector failure on one frame must not stop the run
        return p, c, r33, w33, f"detector error: {e}"
    if out is None:
        return p, c, r33, w33, "no person detected"
    r33 = np.concatenate([out[0], out[1][:, None]], 1)
    w33 = np.array(getattr(det, "last_world", w33), dtype=np.float64)
    p, c = blazepose_to_coco17(out[0], out[1])
    return p, c, r33, w33, None if (c > 0).sum() >= 2 else "fewer than 2 confident joints"


def detect_frames(source, tracking: bool | None = None, progress: bool = True) -> tuple[Keypoints2D, float]:
    """BlazePose on every frame of a :class:`monocap.io.media.FrameSource`.

    Returns coco17 :class:`Keypoints2D` (failed frames have confidence 0 and a reason in ``failed``;
    ``raw`` = the 33 BlazePose landmarks) and the detection time in seconds.
    """
    from .detect import BlazePoseDetector, detector_available, missing_mediapipe_message
    if not detector_available():        # before the progress bar: the error is the only line
        raise InputError(missing_mediapipe_message())
    tracking = source.kind != "image" if tracking is None else tracking
    P, C, names, failed, raw33, world33, sizes = [], [], [], {}, [], [], set()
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
                p, c, r33, w33, err = _detect_one(det, fr)
                if err:
                    failed[fr.index] = err
                if fr.image is not None:
                    sizes.add(fr.image.shape[:2])
                names.append(fr.name)
                P.append(p)
                C.append(c)
                raw33.append(r33)
                world33.append(w33)
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt:     # keep what was detected: those frames are lifted and written
            n = min(len(P), len(C), len(names), len(raw33), len(world33))
            P, C, names, raw33, world33 = P[:n], C[:n], names[:n], raw33[:n], world33[:n]
            failed = {k: v for k, v in failed.items() if k < n}
            interrupted = n
    if bar is not None:
        bar.close()
    kp = Keypoints2D(np.array(P).reshape(-1, 17, 2), np.array(C).reshape(-1, 17), names, failed, str(source.path),
                     "blazepose33")
    kp.raw = np.array(raw33).reshape(-1, 33, 3)
    kp.world = np.array(world33).reshape(-1, 33, 3)
    kp.interrupted = interrupted
    kp.image_sizes = sorted(sizes)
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


#: ``--method`` values of ``monocap lift`` beyond :data:`monocap.registry.METHODS`
PIPELINE_METHODS = ("auto", "blazepose")
#: the single-frame learned lifters (refined over time for sequences, fitted to their 2D for photos)
LIFTERS = ("repnet", "supervised")
#: Sequence methods whose result ``refine`` (default on) fits to the person: their own bone lengths, a tie to
#: the 2D as strong as its noise allows (:func:`monocap.refine.fit_person`).  `monocap bench unseen` (CMU
#: walks of subjects the basis never saw, mean over 25 subjects): pca 40.8 -> 30.0 mm clean, 44.8 -> 36.8
#: at 5 % noise; KCS 37.2 -> 36.5 clean, 51.8 -> 46.9 at 5 % noise
PERSON_FIT_METHODS = ("pca", "pca-periodic", "pca-auto", "kcs")
#: what ``--method auto`` lifts with: the lifter the benchmarks show best (README, "Which lifter"):
#: Human3.6M S9/S11 PA-MPJPE 60.0 (supervised) vs 79.8 mm (RepNet), CMU simulated cameras 90.6 vs
#: 93.1 mm, LSP label reprojection 0.17 vs 0.16 torso lengths (docs/bench_lsp.md)
AUTO_LIFTER = "supervised"


def _blazepose_reconstruction(kp: Keypoints2D, good: np.ndarray, W: np.ndarray, m: np.ndarray, sk) -> Reconstruction:
    """BlazePose's own 3D (``pose_world_landmarks`` of the same detection call) as a baseline method,
    on h36m17 by the 2D's joint map, with the least-squares weak-perspective camera to the 2D."""
    from .camera import estimate_weak_perspective
    from .detect import blazepose_world_to_h36m17
    if kp.world is None:
        raise InputError(f"{kp.source}: --method blazepose needs BlazePose detections (an image, a folder of images "
                         f"or a video), not a keypoint file")
    X = blazepose_world_to_h36m17(kp.world[good])
    ok = np.isfinite(X).all((1, 2))
    if not ok.all():
        raise InputError(f"{kp.source}: BlazePose gave no 3D landmarks for {int((~ok).sum())} detected frame(s)")
    t0 = time.perf_counter()
    K, t = estimate_weak_perspective(W[good], X, m[good])
    return Reconstruction(X, K, t, sk, {"method": "blazepose", "model": "MediaPipe BlazePose full, pose_world_landmarks",
                                        "runtime_s": time.perf_counter() - t0})


def lift_keypoints(kp: Keypoints2D, method: str = "auto", *, model=None, refine: bool | None = None,
                   refine_config=None, method_options: dict | None = None, fit_2d: bool = False,
                   fit_2d_config=None) -> LiftResult:
    """Lift one person's 2D keypoints (any built-in skeleton with a map to h36m17) to h36m17 3D.

    ``refine``: temporal refinement of per-frame RepNet (None: on for >= 3 frames); ``fit_2d``:
    the single-image refinement of each RepNet pose towards its own 2D
    (:mod:`monocap.repnet.fit2d`), for photos where no temporal constraint applies.
    """
    from .registry import METHODS, get_method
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
        method = AUTO_LIFTER
    if method not in METHODS and method not in PIPELINE_METHODS:
        raise InputError(f"unknown method {method!r}; choose from {', '.join(PIPELINE_METHODS)}, "
                         f"{', '.join(sorted(METHODS))}")
    if refine is None:
        refine = method in (*LIFTERS, *PERSON_FIT_METHODS) and good.sum() >= 3
    timings = {}
    t0 = time.perf_counter()
    Wg, mg = W[good], m[good]
    kwargs = dict(method_options or {})
    if method in LIFTERS and model:
        kwargs["model"] = model
    if method not in (*LIFTERS, "blazepose") and good.sum() < 2:
        raise InputError(f"--method {method} needs a sequence (at least 2 frames with a person); use repnet")
    if method == "blazepose":
        rec = _blazepose_reconstruction(kp, good, W, m, sk)
    else:
        rec = get_method(method)(Wg, sk, mg, **kwargs)
    timings["lift_s"] = time.perf_counter() - t0
    if rec.skeleton.joints != sk.joints:
        raise InputError(f"method {method} returned {rec.skeleton.name!r}, expected h36m17")
    diag = {"method": method, "reprojection_px": rec.diagnostics.get("reprojection_px")}
    never = [sk.joints[j] for j in np.flatnonzero((mg > 0).sum(0) == 0)]
    if never:                          # filled from the method's prior; their confidence stays 0
        diag["unobserved_joints"] = never
    if rec.diagnostics.get("model"):
        diag["model"] = str(rec.diagnostics["model"])
    if fit_2d and method in LIFTERS:
        t0 = time.perf_counter()
        from .repnet.fit2d import fit_reconstruction
        rec = fit_reconstruction(rec, Wg, mg, fit_2d_config)
        timings["fit_2d_s"] = time.perf_counter() - t0
        diag["fit_2d"] = True
    Xc = rec.poses_camera
    Xc = Xc - Xc[:, sk.root:sk.root + 1]
    from .camera import camera_scale
    s, c = camera_scale(rec.cameras), np.asarray(rec.translations, float)
    refined = False
    if refine and good.sum() >= 3 and method != "blazepose":
        from .refine import refine_sequence
        t0 = time.perf_counter()
        # the frames without a person are gaps: refine the lifted frames as one sequence
        if refine_config is None and method in PERSON_FIT_METHODS:
            from .refine import fit_person
            ref = fit_person(Wg, sk, rec, mg)
        else:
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


def _numbered(names) -> bool:
    """True when every name is one common prefix + a frame number (``frame_0001.png``, ``000123.jpg``)."""
    import re
    parts = [re.fullmatch(r"(.*?)(\d+)", Path(n).stem) for n in names]
    return bool(parts) and all(parts) and len({p.group(1) for p in parts}) == 1 and \
        len({int(p.group(2)) for p in parts}) == len(parts)


def _sample_sizes(files, n: int = 5) -> set:
    """The distinct image sizes of up to ``n`` files spread over ``files`` (decoded with OpenCV)."""
    from .io.media import require_cv2
    cv2 = require_cv2()
    idx = sorted({round(i * (len(files) - 1) / max(n - 1, 1)) for i in range(min(n, len(files)))})
    sizes = set()
    for i in idx:
        img = cv2.imread(str(files[i]), cv2.IMREAD_UNCHANGED)
        if img is not None:
            sizes.add(img.shape[:2])
    return sizes


def choose_mode(kind: str, files=(), forced: str = "auto") -> tuple[str, str]:
    """``("sequence" | "photos", why)`` for an input of ``kind`` (``video``, ``keypoints``, ``image``,
    ``images`` = a folder, ``photos`` = image files given one by one).

    A sequence is tracked by the detector and refined over time; photos are detected and lifted one
    by one (no tracking, no smoothing across them).  A folder of images is a sequence when its files
    are numbered frames (one prefix + a number) of one size, else photos.  ``forced`` overrides.
    """
    if forced in ("sequence", "photos"):
        return forced, f"--mode {forced}"
    if forced != "auto":
        raise InputError(f"--mode must be auto, sequence or photos, got {forced!r}")
    if kind == "video":
        return "sequence", "a video"
    if kind == "keypoints":
        return "sequence", "a keypoint file: its frames are taken as one sequence (--mode photos for unrelated images)"
    if kind == "image":
        return "photos", "one image"
    if kind == "photos":
        return "photos", f"{len(files)} image files given one by one"
    if not _numbered([f.name for f in files]):
        return "photos", "a folder of images whose names are not numbered frames (--mode sequence to track them)"
    sizes = _sample_sizes(files)
    if len(sizes) > 1:
        return "photos", "a folder of numbered images of different sizes, so not frames of one video"
    return "sequence", "a folder of numbered frames of one size (--mode photos if they are unrelated photos)"


def _open_input(inputs: list[Path], mode: str, tracking, progress: bool):
    """Read or detect the 2D of ``inputs``: ``(kp, kind, frame source or None, detect seconds, mode, why)``."""
    from .io.media import IMAGE_EXTENSIONS, FrameSource, open_frames
    if len(inputs) > 1:
        bad = [str(p) for p in inputs if not (p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS)]
        if bad:
            raise InputError(f"several inputs must all be image files; not one: {bad[0]}"
                             + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""))
        src = FrameSource(inputs[0].parent, "images", list(inputs))
        kind = "photos"
    else:
        inp = inputs[0]
        is_keypoints = (inp.is_file() and inp.suffix.lower() in _KEYPOINT_SUFFIXES) or (
            inp.is_dir() and any(inp.glob("*.json")) and not any(p.suffix.lower() in {".jpg", ".png", ".jpeg"}
                                                                 for p in inp.iterdir()))
        if is_keypoints:
            mode, why = choose_mode("keypoints", forced=mode)
            return read_input_keypoints(inp), "keypoints", None, None, mode, why
        src = open_frames(inp)
        kind = src.kind
    mode, why = choose_mode(kind, getattr(src, "files", []), mode)
    if tracking is None:
        tracking = mode == "sequence"
    kp, dt = detect_frames(src, tracking=tracking, progress=progress)
    if mode == "sequence" and why.startswith("a folder") and len(kp.image_sizes or ()) > 1:
        mode, why = "photos", "a folder of numbered images of different sizes, so not frames of one video"
    return kp, kind, src, dt, mode, why


def _output_stem(inputs: list[Path]) -> str:
    if len(inputs) > 1:
        return "photos"
    return inputs[0].stem if inputs[0].is_file() else inputs[0].name


def run_lift(input_path, outdir, *, method: str = "auto", model=None, method_options: dict | None = None,
             refine: bool | None = None, fit_2d: bool | None = None, mode: str = "auto",
             focal: float | None = None, fps: float | None = None, render: str = "auto", tracking=None,
             people: str = "auto", track_gap: int | None = None, track_min: int | None = None,
             progress: bool = True, log=_log.info, formats=None, filter_spec=None) -> dict:
    """The whole ``monocap lift`` (see module doc).  Returns the report dict (also in report.json).

    ``input_path``: one path (image, folder, video, keypoint file) or a list of image files (a
    photo set).  ``mode``: ``auto`` | ``sequence`` | ``photos`` (:func:`choose_mode`); photos are
    lifted one by one: no tracking, no temporal refinement, no BVH (unrelated poses are no motion),
    one render PNG per photo.  ``fit_2d``: the per-image refinement towards the 2D
    (:mod:`monocap.repnet.fit2d`); None = on for photos with RepNet.  ``formats``: the outputs to
    write (names or ``"npz,json,..."``, :data:`monocap.export.LIFT_FORMATS`; None = the default ones).
    ``people``, ``track_gap``, ``track_min``: several people in a keypoint file
    (:func:`monocap.tracking.people_to_lift`): one result per tracked person, ``<stem>_person<N>.*``,
    the tracks in the report's ``people``.
    ``filter_spec``: a :class:`monocap.filters.FilterSpec` for sequences (None = no filter).
    """
    from .export import DEFAULT_FORMATS, parse_formats
    from .io.atomic import atomic_write
    formats = parse_formats(DEFAULT_FORMATS if formats is None else formats)
    inputs = [Path(p) for p in (input_path if isinstance(input_path, (list, tuple)) else [input_path])]
    if not inputs:
        raise InputError("no input given")
    out = Path(outdir)
    for inp in inputs:
        if not inp.exists():
            raise InputError(f"{inp}: no such file or folder")
        if inp.resolve() == out.resolve():
            raise InputError(f"-o {out}: is the input folder; give another folder so no input is overwritten")
    if out.exists() and not out.is_dir():
        raise InputError(f"-o {out}: exists and is not a folder; give a folder for the outputs")
    # the folders this run creates, outermost first: removed again if the run writes nothing into them
    created = [d for d in (out, *out.parents) if not d.exists()][::-1]
    out.mkdir(parents=True, exist_ok=True)
    try:
        t_start = time.perf_counter()
        timings: dict = {}
        kp, kind, src, dt, mode, why = _open_input(inputs, mode, tracking, progress)
        if dt is not None:
            timings["detect_s"] = dt
        log(f"{', '.join(map(str, inputs[:3]))}{' ...' if len(inputs) > 3 else ''}: lifted as "
            f"{'a sequence' if mode == 'sequence' else 'photos, one by one'} ({why})")
        from .tracking import DEFAULT_MIN_LENGTH, people_to_lift
        t0 = time.perf_counter()
        persons, people_info = people_to_lift(kp, people, photos=mode == "photos",
                                              fps=float(fps or (src.fps if src is not None else kp.fps) or 30.0),
                                              max_gap=track_gap, min_length=track_min or DEFAULT_MIN_LENGTH)
        if people_info is not None:
            timings["tracking_s"] = time.perf_counter() - t0
            if people_info.get("note"):
                log(people_info["note"])
        lift_args = dict(mode=mode, why=why, method=method, model=model, method_options=method_options, refine=refine,
                         fit_2d=fit_2d, focal=focal, fps=fps, render=render, log=log, formats=formats,
                         filter_spec=filter_spec)
        if len(persons) == 1:
            report = _lift_and_write(persons[0][1], kind, src, inputs, out, timings=timings, **lift_args)
            for row in (people_info or {}).get("tracks", ()):        # one person tracked among noise
                row.update(lifted=report["lifted"], outputs=report["outputs"])
        else:
            report = _lift_people(persons, people_info, kp, kind, src, inputs, out, timings, lift_args, log)
        if people_info is not None:
            report["people"] = people_info
        timings["total_s"] = time.perf_counter() - t_start
        report["timings_s"] = {k: round(v, 4) for k, v in timings.items()}
        report["frames_per_s"] = {k[:-2]: round(report["frames"] / v, 2) for k, v in timings.items() if v > 0}
        atomic_write(out / "report.json", lambda fh: json.dump(report, fh, indent=1, default=float), text=True)
        return report
    except BaseException:
        # BaseException: Ctrl-C outside detection must not leave an empty folder behind either
        for d in reversed(created):
            try:
                d.rmdir()
            except OSError:         # not empty (a 2D file, a partial set of outputs): keep it
                break
        raise


def _lift_people(persons, info, whole, kind, src, inputs, out: Path, timings: dict, lift_args: dict, log) -> dict:
    """:func:`_lift_and_write` for each tracked person (``persons``: ``[(suffix, Keypoints2D)]``,
    ``info``: the tracks, ``whole``: the input's keypoints) into ``<stem><suffix>.*``; one report
    for all, each person's part in ``info["tracks"]``.  A person that cannot be lifted is reported
    and the others go on."""
    stem = _output_stem(inputs)
    reports, lifted, outputs, notes = [], set(), {}, []
    for (suffix, kp), row in zip(persons, info["tracks"]):
        own: dict = {}
        try:
            rep = _lift_and_write(kp, kind, src, inputs, out, timings=own, stem=stem + suffix, **lift_args)
        except InputError as e:
            row["error"] = str(e)
            notes.append(f"person {row['person']}: not lifted: {e}")
            log(notes[-1])
            continue
        for k, v in own.items():
            timings[k] = timings.get(k, 0.0) + v
        lifted.update(row["first_frame"] + t for t in range(rep["frames"]) if t not in rep["failed"])
        outputs.update({f"{suffix[1:]}_{k}": v for k, v in rep["outputs"].items()})
        row.update({k: rep[k] for k in ("lifted", "failed", "bvh_fit_error_mm", "diagnostics", "outputs")})
        notes += [f"person {row['person']}: {n}" for n in rep.get("notes", ())]
        reports.append(rep)
    if not reports:
        raise InputError(f"{inputs[0]}: none of the {len(persons)} people tracked could be lifted; first: "
                         f"{info['tracks'][0]['error']}")
    report = {k: reports[0][k] for k in ("input", "kind", "mode", "mode_reason", "interrupted_after", "method",
                                         "model", "refined", "fit_2d", "fps", "image_size")}
    T = whole.num_frames
    report.update(frames=T, lifted=len(lifted), outputs=outputs,
                  failed={t: whole.failed.get(t, "no person lifted") for t in range(T) if t not in lifted})
    if notes:
        report["notes"] = notes
    return report


def _lift_and_write(kp, kind, src, inputs, out: Path, *, mode, why, method, model, method_options, refine, fit_2d,
                    focal, fps, render, timings, log, formats, stem: str | None = None, filter_spec=None) -> dict:
    from .export import root_trajectory, write_lift_outputs
    from .io.npz import save_monocap_npz
    stem = stem or _output_stem(inputs)
    photos = mode == "photos"
    image_size = src.size if src is not None else None
    fps = float(fps or (src.fps if src is not None else kp.fps) or 30.0)
    T = kp.num_frames
    if T == 0:
        raise InputError(f"{inputs[0]}: no frames")
    files_2d = {}
    if kind != "keypoints" and len(kp.failed) < T:
        # the 2D first, so that it survives whatever happens later (and can be lifted again without
        # detecting: `monocap lift OUTDIR/<stem>_2d.npz`); not when no frame had a person, which
        # lift_keypoints rejects below, so such a run writes nothing
        files_2d["2d"] = out / f"{stem}_2d.npz"
        save_monocap_npz(files_2d["2d"], keypoints_2d=kp.keypoints_2d, confidence=kp.confidence,
                         skeleton="coco17", fps=fps, frame_names=np.asarray([str(n) for n in kp.frame_names]),
                         detections_blazepose33=kp.raw)
    if kind != "keypoints" and kp.interrupted is not None:
        _log.warning(f"interrupted after {kp.interrupted} frame(s): lifting and writing those")
    if photos and refine:
        _log.warning("--refine on ignored: photos are lifted one by one (use --mode sequence for frames of one video)")
    use_fit = (method in ("auto", *LIFTERS)) if fit_2d is None and photos else bool(fit_2d)
    if photos and filter_spec is not None:
        _log.warning("--filter ignored: photos are lifted one by one (use --mode sequence for frames of one video)")
    from .filters import filter_lift
    res = filter_lift(None if photos else filter_spec, fps, lambda k: lift_keypoints(
        k, method, model=model, refine=False if photos else refine, method_options=method_options, fit_2d=use_fit), kp)
    timings.update(res.timings)
    t0 = time.perf_counter()
    cam = res.filled_poses() if not photos else np.nan_to_num(res.poses_cam)
    root = root_trajectory(res, image_size, focal)
    world = (cam + root[:, None]) * _Y_UP
    lifted = np.isfinite(res.poses_cam).all((1, 2))
    status = [s if lifted[t] or s != "ok" else "not lifted" for t, s in enumerate(res.status)]
    status_out = [s if lifted[t] else (f"{s} (interpolated)" if not photos else s) for t, s in enumerate(status)]
    extra = {"root_trajectory": root * _Y_UP, "scale_px_per_m": res.scale, "centre_px": res.centre,
             "detections_coco17": kp.keypoints_2d, "detections_confidence": kp.confidence,
             "frame_names": np.asarray([str(n) for n in kp.frame_names]),
             "frame_status": np.asarray(res.status), "lifted": lifted}
    if kp.raw is not None:
        extra["detections_blazepose33"] = kp.raw
    written, notes, fit = write_lift_outputs(out, stem, formats, res=res, world=world, poses_3d=cam * _Y_UP,
                                             npz_extra=extra, names=kp.frame_names, fps=fps,
                                             source=inputs[0] if len(inputs) == 1 else inputs, status=status,
                                             status_out=status_out, photos=photos)
    files = {**files_2d, **written}
    timings["export_s"] = time.perf_counter() - t0
    if render != "none" and "video" in formats:
        t0 = time.perf_counter()
        note = _render(out, stem, src, res, cam, status_out, fps, image_size, T, photos, render, kp.frame_names, files)
        if note:
            notes.append(note)
            _log.warning(note)
        timings["render_s"] = time.perf_counter() - t0
    lifted_fit = fit.fit_error_mm[lifted] if fit is not None and lifted.any() else None
    report = {"input": str(inputs[0]) if len(inputs) == 1 else [str(p) for p in inputs], "kind": kind,
              "mode": mode, "mode_reason": why, "formats": list(formats), "frames": T,
              "interrupted_after": kp.interrupted,
              "lifted": int(lifted.sum()), "failed": {int(t): s for t, s in enumerate(res.status) if s != "ok"},
              "method": res.method, "model": res.diagnostics.get("model"), "refined": res.refined,
              "fit_2d": bool(res.diagnostics.get("fit_2d")), "fps": fps, "image_size": image_size,
              "bvh_fit_error_mm": {"mean": float(lifted_fit.mean()) if lifted_fit is not None else None,
                                   "max": float(lifted_fit.max()) if lifted_fit is not None else None},
              "diagnostics": {k: v for k, v in res.diagnostics.items() if k != "reprojection_px"},
              "outputs": {k: str(v) for k, v in files.items()}}
    if notes:
        report["notes"] = notes
        report["render_note"] = next((n for n in notes if n.startswith("render")), None)
    return report


def _render(out, stem, src, res, cam, status_out, fps, image_size, T, photos, render, names, files) -> str | None:
    """The side-by-side render (one PNG per photo in ``<stem>_render/`` for photos); a note when skipped."""
    from .render import render_sequence
    try:
        if photos and T > 1:
            folder = out / f"{stem}_render"
            folder.mkdir(exist_ok=True)
            for t, fr in enumerate(src if src is not None else [None] * T):
                img = fr.image if fr is not None else None
                name = Path(str(names[t])).stem if t < len(names) else f"{t:06d}"
                render_sequence(folder / f"{t:06d}_{name[:60]}.png", iter([img]), res.keypoints_2d[t:t + 1],
                                res.confidence[t:t + 1], res.skeleton, cam[t:t + 1], res.skeleton, fps=fps,
                                status=status_out[t:t + 1], image_size=img.shape[1::-1] if img is not None else None)
            files["render"] = folder
            return None
        suffix = ".png" if T == 1 else (".gif" if render == "gif" else ".mp4")
        imgs = ((fr.image for fr in src) if src is not None else (None for _ in range(T)))
        files["render"] = render_sequence(out / f"{stem}_render{suffix}", imgs, res.keypoints_2d, res.confidence,
                                          res.skeleton, cam, res.skeleton, fps=fps, status=status_out,
                                          image_size=image_size)
    except (InputError, OSError, ValueError) as e:
        return f"render skipped: {e}"
    return None
