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

The steps, each in its own module: :mod:`monocap.mode` (sequence or photos) and
:mod:`monocap.inputs` (the 2D, detected or read), :mod:`monocap.tracking` (several people),
:mod:`monocap.lifting` (one person's 2D -> 3D), :mod:`monocap.export` (the writers); this module runs
them, one result per person, and writes the report.
"""
from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from .errors import InputError
from .inputs import open_input
from .lifting import LIFTERS, lift_keypoints

__all__ = ["run_lift"]

_log = logging.getLogger(__name__)
_Y_UP = np.array([1.0, -1.0, -1.0])     # camera axes (y down, z away) -> x right, y up, z towards the camera


def _output_stem(inputs: list[Path]) -> str:
    if len(inputs) > 1:
        return "photos"
    return inputs[0].stem if inputs[0].is_file() else inputs[0].name


def run_lift(input_path, outdir, *, method: str = "auto", model=None, method_options: dict | None = None,
             refine: bool | None = None, fit_2d: bool | None = None, mode: str = "auto",
             focal: float | None = None, fps: float | None = None, render: str = "auto", tracking=None,
             people: str = "auto", track_gap: int | None = None, track_min: int | None = None,
             progress: bool = True, log=_log.info, formats=None, filter_spec=None,
             detector_3d: float | None = None) -> dict:
    """The whole ``monocap lift`` (see module doc).  Returns the report dict (also in report.json).

    ``input_path``: one path (image, folder, video, keypoint file) or a list of image files (a
    photo set).  ``mode``: ``auto`` | ``sequence`` | ``photos`` (:func:`monocap.mode.choose_mode`); photos are
    lifted one by one: no tracking, no temporal refinement, no BVH (unrelated poses are no motion),
    one render PNG per photo.  ``fit_2d``: the per-image refinement towards the 2D
    (:mod:`monocap.repnet.fit2d`); None = on for photos with RepNet.  ``formats``: the outputs to
    write (names or ``"npz,json,..."``, :data:`monocap.export.LIFT_FORMATS`; None = the default ones).
    ``people``, ``track_gap``, ``track_min``: several people in a keypoint file
    (:func:`monocap.tracking.people_to_lift`): one result per tracked person, ``<stem>_person<N>.*``,
    the tracks in the report's ``people``.
    ``filter_spec``: a :class:`monocap.filters.FilterSpec` for sequences (None = no filter).
    ``detector_3d``: with the fit to the 2D, the weight of the detector's own 3D (BlazePose's world
    landmarks) in the pose the fit starts from, in [0, 1] (None = :data:`monocap.repnet.fit2d.DETECTOR_3D_WEIGHT`; 0 = off).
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
        kp, kind, src, dt, mode, why = open_input(inputs, mode, tracking, progress)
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
                         filter_spec=filter_spec, detector_3d=detector_3d)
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
    reports, outputs, notes = [], {}, []
    lifted: set[int] = set()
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
                    focal, fps, render, timings, log, formats, stem: str | None = None, filter_spec=None,
                    detector_3d: float | None = None) -> dict:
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
                         detections_blazepose33=kp.raw,
                         **({"detections_blazepose33_world": kp.world} if kp.world is not None else {}))
    if kind != "keypoints" and kp.interrupted is not None:
        _log.warning(f"interrupted after {kp.interrupted} frame(s): lifting and writing those")
    if photos and refine:
        _log.warning("--refine on ignored: photos are lifted one by one (use --mode sequence for frames of one video)")
    use_fit = (method in ("auto", *LIFTERS)) if fit_2d is None and photos else bool(fit_2d)
    if photos and filter_spec is not None:
        _log.warning("--filter ignored: photos are lifted one by one (use --mode sequence for frames of one video)")
    from .filters import filter_lift
    fit_cfg = None
    if detector_3d is not None:
        from .repnet.fit2d import Fit2DConfig
        fit_cfg = Fit2DConfig(detector_3d=detector_3d)
    res = filter_lift(None if photos else filter_spec, fps, lambda k: lift_keypoints(
        k, method, model=model, refine=False if photos else refine, method_options=method_options, fit_2d=use_fit,
        fit_2d_config=fit_cfg), kp)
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
