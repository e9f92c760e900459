"""One person's 2D keypoints to h36m17 3D (:func:`lift_keypoints`): the method (``--method``; RepNet
or the supervised lifter per frame, KCS / PCA NRSfM over the sequence, or BlazePose's own 3D), the
per-image fit to the 2D for photos, then the temporal refinement or the person fit
(:mod:`monocap.refine`); the result in camera coordinates with each frame's status (:class:`LiftResult`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .export import interpolate_frames
from .io.keypoints import Keypoints2D
from .methods.base import Reconstruction
from .registry import LIFTERS as _REGISTRY_LIFTERS
from .skeleton import get_skeleton

__all__ = ["LiftResult", "lift_keypoints", "PIPELINE_METHODS", "LIFTERS", "PERSON_FIT_METHODS", "AUTO_LIFTER"]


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


#: ``--method`` values of ``monocap lift`` beyond :data:`monocap.registry.METHODS`
PIPELINE_METHODS = ("auto", "blazepose")
#: the single-frame learned lifters (refined over time for sequences, fitted to their 2D for photos)
LIFTERS = tuple(_REGISTRY_LIFTERS)
#: Sequence methods whose result ``refine`` (default on) fits to the person: their own bone lengths, a tie to
#: the 2D as strong as its noise allows (:func:`monocap.refine.fit_person`).  `monocap bench unseen` (CMU
#: walks of subjects the basis never saw, mean over 25 subjects): pca 40.8 -> 30.0 mm clean, 44.8 -> 36.8
#: at 5 % noise; KCS 37.2 -> 36.5 clean, 51.8 -> 46.9 at 5 % noise
PERSON_FIT_METHODS = ("pca", "pca-periodic", "pca-auto", "kcs")
#: what ``--method auto`` lifts with: the lifter the benchmarks of data unlike its training data show
#: best (README, "Which lifter"): CMU subjects, motions and cameras never seen, PA-MPJPE 36.3 mm
#: (RepNet with the mirror average) vs 83.4 (supervised; constant walking pose 77.6), LSP photos, label
#: reprojection after the fit to the 2D 0.142 vs 0.155 torso lengths; on Human3.6M S9/S11 the supervised
#: baseline is better (60.0 vs 71.7 mm) and stays one flag away (``--method supervised``)
AUTO_LIFTER = "repnet"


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
    (:mod:`monocap.repnet.fit2d`), for photos where no temporal constraint applies; where ``kp``
    holds the detector's own 3D (``kp.world``, BlazePose) the fit starts from the lifter's pose
    blended with it (``fit_2d_config.detector_3d``, :data:`monocap.repnet.fit2d.DETECTOR_3D_WEIGHT`).
    """
    from .registry import METHODS, get_method
    sk = get_skeleton("h36m17")
    try:
        obs = kp.observations().converted(sk)
    except InputError as e:
        raise InputError(f"{kp.source}: keypoints on {kp.skeleton!r} cannot be lifted: {e}") from None
    W, m = np.nan_to_num(obs.keypoints_2d), np.array(obs.confidence)     # missing joints at 0, as the methods take them
    T = len(W)
    status = ["ok"] * T
    for t, why in kp.failed.items():
        status[t] = why
    good = ((m > 0).sum(1) >= 2) & (np.array(status) == "ok")
    for t in np.flatnonzero(~good).tolist():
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
        from .repnet.fit2d import Fit2DConfig, blend_detector_3d, fit_reconstruction
        cfg = fit_2d_config or Fit2DConfig()
        if kp.world is not None and cfg.detector_3d > 0:     # the detector's own 3D too (BlazePose)
            from .detect import blazepose_world_to_h36m17
            rec = blend_detector_3d(rec, blazepose_world_to_h36m17(kp.world[good]), cfg.detector_3d)
            if "detector_3d_weight" in rec.diagnostics:
                diag["detector_3d"] = {"weight": cfg.detector_3d, "frames": rec.diagnostics["detector_3d_frames"],
                                       "source": "MediaPipe BlazePose full, pose_world_landmarks"}
        rec = fit_reconstruction(rec, Wg, mg, cfg)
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
