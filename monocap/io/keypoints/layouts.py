"""The keypoint orders of 2D detectors, as plain data (:data:`BODY25_NAMES`, :data:`COCO18_NAMES`,
:data:`BLAZEPOSE33_NAMES`, ``coco17``), and the named mapping onto ``coco17`` and back."""
from __future__ import annotations

import numpy as np

from ...skeleton import COCO17_NAMES

__all__ = ["BODY25_NAMES", "COCO18_NAMES", "BLAZEPOSE33_NAMES", "LAYOUTS", "to_coco17", "from_coco17"]

BODY25_NAMES = ("nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
                "left_wrist", "mid_hip", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee",
                "left_ankle", "right_eye", "left_eye", "right_ear", "left_ear", "left_big_toe", "left_small_toe",
                "left_heel", "right_big_toe", "right_small_toe", "right_heel")
COCO18_NAMES = ("nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
                "left_wrist", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
                "right_eye", "left_eye", "right_ear", "left_ear")
#: MediaPipe BlazePose's 33 landmarks (mediapipe.solutions.pose.PoseLandmark order).
BLAZEPOSE33_NAMES = ("nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
                     "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
                     "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
                     "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip",
                     "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel",
                     "right_heel", "left_foot_index", "right_foot_index")
LAYOUTS = {25: ("openpose body25", BODY25_NAMES), 18: ("openpose coco18", COCO18_NAMES),
           17: ("coco17", COCO17_NAMES), 33: ("blazepose33", BLAZEPOSE33_NAMES)}


def to_coco17(points: np.ndarray, confidence: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
    """Pick the 17 COCO joints by name from ``(..., J, 2)`` points of the joint order ``names``."""
    idx = [list(names).index(n) for n in COCO17_NAMES]
    return np.asarray(points)[..., idx, :], np.asarray(confidence)[..., idx]


def from_coco17(points: np.ndarray, conf: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
    """``(T, 17, 2)`` coco17 points and ``(T, 17)`` confidence in the joint order ``names`` (0 where
    coco17 lacks a joint)."""
    out, c = np.zeros((len(points), len(names), 2)), np.zeros((len(points), len(names)))
    for k, n in enumerate(COCO17_NAMES):
        if n in names:
            j = names.index(n)
            out[:, j], c[:, j] = points[:, k], conf[:, k]
    return out, c
