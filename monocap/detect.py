"""Offline 2D keypoint detection with MediaPipe BlazePose "full" (the ``detect`` extra).

``pip install 'monocap[detect]'`` installs ``mediapipe==0.10.14``, the last release whose wheel
carries the BlazePose *full* landmark model (``pose_landmark_full.tflite``) and the person
detector; nothing is downloaded at run time.  Only ``model_complexity=1`` (full) is used: the
lite and heavy models are not in the wheel and would be downloaded.

Landmarks come out in BlazePose's 33-point order (:data:`monocap.io.keypoints.BLAZEPOSE33_NAMES`),
in pixels, with BlazePose's *visibility* (probability the landmark is visible, in [0, 1]) as
confidence.  :func:`blazepose_to_coco17` picks the 17 COCO joints.  Visibility is the chance that a
landmark is not occluded, not the accuracy of its position: BlazePose still places occluded and
out-of-frame landmarks, and its own 3D uses them.  So by default every landmark is kept, with its
visibility (at least :data:`MIN_KEPT_CONFIDENCE`) as confidence: the single-image lifters treat it
as observed, the temporal refinement weights it by that confidence.  On the 358 LSP photos BlazePose
detects, dropping the landmarks below visibility 0.2 (the default before 2026-12-17) and letting the
lifter fill them in raised the label reprojection of ``monocap lift``'s default (RepNet + fit to the
2D) from 0.144 to 0.157 torso lengths (thresholds 0 / 0.05 / 0.1 / 0.2: 0.1433 / 0.1457 / 0.1525 /
0.1573 on the even-numbered photos, 0.1440 / 0.1473 / 0.1489 / 0.1564 on the odd-numbered ones).
``min_confidence`` > 0 drops the landmarks below it (confidence 0: unobserved).
"""
from __future__ import annotations

import logging
import os
import sys
from importlib import util as _importlib_util
from pathlib import Path

import numpy as np

from .console import native_stderr_to_log
from .io.keypoints import BLAZEPOSE33_NAMES, to_coco17
from .errors import InputError

__all__ = ["BlazePoseDetector", "blazepose_to_coco17", "blazepose_world_to_h36m17", "detector_available",
           "missing_mediapipe_message"]

log = logging.getLogger(__name__)
_KEYPOINT_FILES = "OpenPose --write_json output, a COCO keypoint-results JSON (MMPose, Detectron2, AlphaPose) or a " \
                  "monocap .npz of 2D keypoints"


def detector_available() -> bool:
    """True when mediapipe (the ``detect`` extra) is installed."""
    return _importlib_util.find_spec("mediapipe") is not None


def missing_mediapipe_message(what: str = "2D detection", python: tuple[int, int] | None = None) -> str:
    """Why ``what`` cannot run without mediapipe, and what to do, for this Python (or ``python``)."""
    version = tuple(python or sys.version_info[:2])
    py = f"{version[0]}.{version[1]}"
    if version >= (3, 13):
        return (f"{what} needs MediaPipe, and mediapipe 0.10.14 (the last release whose wheel holds the BlazePose "
                f"full model) has no wheel for Python {py}: give a keypoint file instead ({_KEYPOINT_FILES}), or "
                f"install monocap in a Python 3.10-3.12 environment with pip install 'monocap[detect]'")
    return (f"{what} needs MediaPipe: pip install 'monocap[detect]' (mediapipe==0.10.14), or give a keypoint file "
            f"({_KEYPOINT_FILES})")


def _quiet_native_logs() -> None:
    """What settings can do against MediaPipe's native chatter, before it is imported (the rest is
    taken off the console by :func:`monocap.console.native_stderr_to_log`)."""
    os.environ.setdefault("GLOG_minloglevel", "2")          # glog: errors and fatal only
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")      # TensorFlow / TFLite
    try:
        import absl.logging
        absl.logging.set_verbosity(absl.logging.ERROR)
    except ImportError:     # pragma: no cover - absl comes with mediapipe
        pass


#: Confidence given to a kept landmark whose visibility is lower (0 would mean "missing").
MIN_KEPT_CONFIDENCE = 1e-3


def blazepose_to_coco17(landmarks: np.ndarray, visibility: np.ndarray, min_confidence: float = 0.0):
    """``(..., 33, 2)`` px + ``(..., 33)`` visibility -> coco17 ``(..., 17, 2)``, ``(..., 17)``: the
    confidence is the visibility, at least :data:`MIN_KEPT_CONFIDENCE`, and 0 (missing) where it is
    below ``min_confidence`` or the landmark is not finite (module docstring)."""
    P, C = to_coco17(landmarks, visibility, BLAZEPOSE33_NAMES)
    C = np.nan_to_num(np.asarray(C, dtype=np.float64), nan=-1.0)
    finite = np.isfinite(P).all(-1)
    C = np.where((C >= min_confidence) & (C >= 0) & finite, np.maximum(C, MIN_KEPT_CONFIDENCE), 0.0)
    return np.where(C[..., None] > 0, P, 0.0), C


def blazepose_world_to_h36m17(world33: np.ndarray) -> np.ndarray:
    """BlazePose's own 3D (``pose_world_landmarks``, ``(..., 33, 3)`` metres, origin between the
    hips, x right, y down, z away from the camera) -> h36m17 ``(..., 17, 3)`` root-relative, in the
    camera-aligned frame monocap's lifters use (x right, y down, z away), by the same coco17 ->
    h36m17 map as the 2D (:func:`monocap.skeleton.convert`)."""
    from .skeleton import convert
    W = np.asarray(world33, dtype=np.float64)
    P, _ = to_coco17(W, np.ones(W.shape[:-1]), BLAZEPOSE33_NAMES)
    X = convert(P, "coco17", "h36m17")[0]
    return X - X[..., :1, :]


class BlazePoseDetector:
    """One person per image, BlazePose full.

    Args:
        tracking: video mode: landmarks of the previous frame seed the next one (faster, steadier);
            False runs the person detector on every image (unrelated photos).
        min_detection_confidence, min_tracking_confidence: MediaPipe's thresholds.

    Calling it on an ``(H, W, 3)`` uint8 RGB image returns ``(landmarks (33, 2) px, visibility (33,))``
    or ``None`` when no person is found; :attr:`last_world` then holds BlazePose's own 3D estimate
    of that person, ``pose_world_landmarks`` ``(33, 3)`` metres (NaN when there is none), from the
    same call (:func:`blazepose_world_to_h36m17` maps it to h36m17, ``lift --method blazepose``).
    """

    def __init__(self, tracking: bool = True, min_detection_confidence: float = 0.5,
                 min_tracking_confidence: float = 0.5):
        if not detector_available():
            raise InputError(missing_mediapipe_message())
        _quiet_native_logs()
        import warnings
        warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype", category=UserWarning)
        with native_stderr_to_log(log, "mediapipe"):
            from mediapipe.python.solutions import pose as mp_pose
            model = Path(mp_pose.__file__).parents[2] / "modules" / "pose_landmark" / "pose_landmark_full.tflite"
            if not model.is_file():
                raise InputError(f"this mediapipe ({_mp_version()}) has no BlazePose full model in its wheel "
                                 f"({model}); pip install mediapipe==0.10.14")
            self._pose = mp_pose.Pose(static_image_mode=not tracking, model_complexity=1, smooth_landmarks=tracking,
                                      enable_segmentation=False, min_detection_confidence=min_detection_confidence,
                                      min_tracking_confidence=min_tracking_confidence)
            # the graph opens its calculators (which print, e.g. TFLite's XNNPACK line) on its own threads
            # after start-up: one blank frame inside the capture waits until all of them are open (a fresh
            # clone once showed that line with -q); no person in it, so no tracking state is left behind
            self._pose.process(np.zeros((64, 64, 3), np.uint8))
        self.tracking = tracking
        self.last_world = np.full((33, 3), np.nan)
        self._started = False           # the graph's calculators start (and print) on the first image

    def __call__(self, image: np.ndarray):
        img = np.ascontiguousarray(image)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise InputError(f"detector: expected an (H, W, 3) uint8 RGB image, got {img.shape} {img.dtype}")
        if self._started:
            res = self._pose.process(img)
        else:
            with native_stderr_to_log(log, "mediapipe"):
                res = self._pose.process(img)
            self._started = True
        self.last_world = np.full((33, 3), np.nan)
        if res.pose_landmarks is None:
            return None
        if res.pose_world_landmarks is not None:
            self.last_world = np.array([[p.x, p.y, p.z] for p in res.pose_world_landmarks.landmark], dtype=np.float64)
        h, w = img.shape[:2]
        lm = res.pose_landmarks.landmark
        P = np.array([[p.x * w, p.y * h] for p in lm], dtype=np.float64)
        V = np.array([p.visibility for p in lm], dtype=np.float64)
        return P, np.clip(V, 0.0, 1.0)

    def close(self) -> None:
        self._pose.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _mp_version() -> str:
    try:
        import mediapipe
        return mediapipe.__version__
    except Exception:   # pragma: no cover - only for the message
        return "unknown version"
