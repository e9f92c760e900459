"""Writers of coco17 keypoints as OpenPose JSON (one file per frame) and as COCO keypoint results."""
from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from .layouts import BODY25_NAMES, COCO18_NAMES, from_coco17

__all__ = ["write_openpose", "write_coco_results"]


def write_openpose(folder: str | Path, keypoints_2d: np.ndarray, confidence: np.ndarray, *,
                   layout: str = "body25", stem: str = "frame") -> list[Path]:
    """Write coco17 keypoints as OpenPose JSON, one file per frame (joints OpenPose has and COCO
    lacks, e.g. the neck, are written as 0, as OpenPose writes undetected joints)."""
    names = BODY25_NAMES if layout == "body25" else COCO18_NAMES
    P, C = from_coco17(np.asarray(keypoints_2d, float), np.asarray(confidence, float), names)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for t in range(len(P)):
        flat = np.concatenate([P[t], C[t, :, None]], -1).reshape(-1)
        doc = {"version": 1.3, "people": [] if C[t].max() <= 0 else [{"person_id": [-1],
                                                                     "pose_keypoints_2d": np.round(flat, 4).tolist()}]}
        f = folder / f"{stem}_{t:012d}_keypoints.json"
        atomic_write(f, functools.partial(json.dump, doc), text=True)
        out.append(f)
    return out


def write_coco_results(path: str | Path, keypoints_2d: np.ndarray, confidence: np.ndarray,
                       image_ids=None) -> Path:
    """Write coco17 keypoints as a COCO keypoint-results list (one entry per frame with a person)."""
    P, C = np.asarray(keypoints_2d, float), np.asarray(confidence, float)
    ids = list(range(len(P))) if image_ids is None else list(image_ids)
    rows = []
    for t in range(len(P)):
        if C[t].max() <= 0:
            continue
        flat = np.concatenate([P[t], C[t, :, None]], -1).reshape(-1)
        rows.append({"image_id": ids[t], "category_id": 1, "keypoints": np.round(flat, 4).tolist(),
                     "score": float(C[t][C[t] > 0].mean())})
    return atomic_write(Path(path), lambda fh: json.dump(rows, fh), text=True)
