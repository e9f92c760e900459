"""Keypoint files other 2D detectors write, read into ``coco17`` keypoints ``(T, 17, 2)`` px and
confidence ``(T, 17)`` (0 = missing).

* **OpenPose** per-frame JSON (``<name>_000000000000_keypoints.json``, one per frame, as written
  by ``--write_json``): ``{"people": [{"pose_keypoints_2d": [x, y, c, ...]}, ...]}`` with the
  BODY_25 (75 numbers) or COCO-18 (54 numbers) layout.  A folder of them is a sequence, in name
  order; a single file is one frame.
* **COCO keypoint results** (``[{"image_id", "category_id", "keypoints": [x, y, v] * 17,
  "score"}, ...]``), the format MMPose, Detectron2 and AlphaPose write for COCO evaluation.  Frames
  are the distinct ``image_id`` values in ascending order (numbers) or name order (strings).

Several people in a frame: the first frame takes the person with the largest confident bounding
box; later frames take the person whose keypoints are nearest to the previous pick (a single
person is followed through a multi-person file; track ids, where present, are not needed).
A frame with nobody in it has confidence 0 everywhere, and is listed in ``failed``.

The joint orders are kept here as plain data: :data:`BODY25_NAMES`, :data:`COCO18_NAMES`,
:data:`BLAZEPOSE33_NAMES` and the named mapping onto ``coco17`` (:func:`to_coco17`).
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..methods.base import InputError
from ..skeleton import COCO17_NAMES
from .atomic import atomic_write

__all__ = ["Keypoints2D", "read_openpose", "read_coco_results", "read_keypoint_file", "write_openpose",
           "write_coco_results", "to_coco17", "BODY25_NAMES", "COCO18_NAMES", "BLAZEPOSE33_NAMES"]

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
_LAYOUTS = {25: ("openpose body25", BODY25_NAMES), 18: ("openpose coco18", COCO18_NAMES),
            17: ("coco17", COCO17_NAMES), 33: ("blazepose33", BLAZEPOSE33_NAMES)}


def to_coco17(points: np.ndarray, confidence: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
    """Pick the 17 COCO joints by name from ``(..., J, 2)`` points of the joint order ``names``."""
    idx = [list(names).index(n) for n in COCO17_NAMES]
    return np.asarray(points)[..., idx, :], np.asarray(confidence)[..., idx]


@dataclass
class Keypoints2D:
    """2D keypoints of one person over frames.

    Attributes:
        keypoints_2d: ``(T, 17, 2)`` pixels, coco17 order; 0 where missing.
        confidence: ``(T, 17)`` in [0, 1]; 0 = missing (also every joint of a failed frame).
        frame_names: one name per frame (file name or image id).
        failed: ``{frame index: reason}`` for frames without a person (or unreadable).
        source: what was read (for messages); layout: the detector's joint layout.
    """

    keypoints_2d: np.ndarray
    confidence: np.ndarray
    frame_names: list[str]
    failed: dict[int, str] = field(default_factory=dict)
    source: str = ""
    layout: str = "coco17"
    skeleton: str = "coco17"
    fps: float | None = None
    raw: np.ndarray | None = None       # the detector's own landmarks (T, n, 3): x, y, confidence
    interrupted: int | None = None      # detection stopped (Ctrl-C) after this many frames

    @property
    def num_frames(self) -> int:
        return int(self.keypoints_2d.shape[0])


def _select_people(candidates: list[list[tuple[np.ndarray, np.ndarray]]]) -> tuple[np.ndarray, np.ndarray, dict]:
    """One person per frame from ``candidates[t] = [(points (J, 2), conf (J,)), ...]`` (see module doc)."""
    T = len(candidates)
    J = next((len(c[0][0]) for c in candidates if c), 17)
    P, C = np.zeros((T, J, 2)), np.zeros((T, J))
    failed: dict[int, str] = {}
    prev = None
    for t, people in enumerate(candidates):
        people = [(p, c) for p, c in people if (c > 0).sum() >= 2]
        if not people:
            failed[t] = "no person"
            continue
        if prev is None:
            def score(pc):
                p, c = pc
                v = p[c > 0]
                return float(np.prod(v.max(0) - v.min(0) + 1.0) * c[c > 0].mean())
            best = max(people, key=score)
        else:
            def dist(pc):
                p, c = pc
                both = (c > 0) & (prev[1] > 0)
                return float(np.median(np.linalg.norm(p[both] - prev[0][both], axis=-1))) if both.any() else np.inf
            best = min(people, key=dist)
        P[t], C[t] = best
        prev = best
    return P, C, failed


def _flat_keypoints(values, where: str) -> tuple[np.ndarray, np.ndarray, int]:
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    if a.size % 3 or a.size // 3 not in _LAYOUTS:
        raise InputError(f"{where}: {a.size} keypoint numbers; expected x, y, c triples of a known layout "
                         f"(BODY_25: 75, COCO-18: 54, COCO-17: 51, BlazePose: 99)")
    a = a.reshape(-1, 3)
    xy, c = a[:, :2], np.clip(np.nan_to_num(a[:, 2]), 0.0, 1.0)
    c = np.where(np.isfinite(xy).all(-1), c, 0.0)
    return np.where(c[:, None] > 0, np.nan_to_num(xy), 0.0), c, len(a)


def _load_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise InputError(f"cannot read {path}: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not valid JSON ({e})") from None


def _natural_key(s: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]


def read_openpose(path: str | Path) -> Keypoints2D:
    """Read OpenPose ``--write_json`` output: one ``*.json`` file or a folder of them (one per frame).

    Raises:
        InputError: no JSON files, a file that is not OpenPose output, or an unknown layout.
    """
    path = Path(path)
    files = sorted(path.glob("*.json"), key=lambda p: _natural_key(p.name)) if path.is_dir() else [path]
    if not files:
        raise InputError(f"{path}: no *.json files (expected OpenPose --write_json output)")
    cands, layout_j = [], None
    failed_read: dict[int, str] = {}
    for t, f in enumerate(files):
        try:
            d = _load_json(f)
        except InputError as e:
            if len(files) == 1:
                raise
            cands.append([])
            failed_read[t] = str(e)
            continue
        if not isinstance(d, dict) or "people" not in d:
            raise InputError(f"{f}: no 'people' list; is this OpenPose JSON?")
        people = []
        for person in d["people"]:
            kp = person.get("pose_keypoints_2d")
            if not kp:
                continue
            xy, c, J = _flat_keypoints(kp, str(f))
            if layout_j is not None and J != layout_j:
                raise InputError(f"{f}: {J} joints, earlier frames have {layout_j}")
            layout_j = J
            people.append(to_coco17(xy, c, _LAYOUTS[J][1]))
        cands.append(people)
    P, C, failed = _select_people(cands)
    failed.update(failed_read)
    layout = _LAYOUTS[layout_j][0] if layout_j else "openpose"
    return Keypoints2D(P, C, [f.name for f in files], dict(sorted(failed.items())), str(path), layout)


def read_coco_results(path: str | Path, category_id: int = 1) -> Keypoints2D:
    """Read a COCO keypoint-results JSON list (MMPose, Detectron2, AlphaPose), person category only."""
    path = Path(path)
    d = _load_json(path)
    if isinstance(d, dict) and "annotations" in d:      # a COCO ground-truth style file
        d = d["annotations"]
    if not isinstance(d, list) or not all(isinstance(r, dict) and "keypoints" in r and "image_id" in r for r in d):
        raise InputError(f"{path}: expected a list of {{'image_id', 'keypoints', ...}} entries (COCO keypoint results)")
    d = [r for r in d if r.get("category_id", category_id) == category_id]
    ids = sorted({r["image_id"] for r in d}, key=lambda i: (isinstance(i, str), _natural_key(str(i))))
    if not ids:
        raise InputError(f"{path}: no person detections (category_id {category_id})")
    at = {i: k for k, i in enumerate(ids)}
    cands: list[list] = [[] for _ in ids]
    for r in d:
        xy, c, J = _flat_keypoints(r["keypoints"], str(path))
        if J != 17:
            raise InputError(f"{path}: {J} keypoints per entry; COCO results have 17")
        raw = np.asarray(r["keypoints"], dtype=np.float64).reshape(-1, 3)[:, 2]
        if np.isin(raw, (0, 1, 2)).all():   # COCO visibility flags, not scores: use the person's score
            score = float(r.get("score", 1.0)) if np.isfinite(r.get("score", 1.0)) else 1.0
            c = (raw > 0) * float(np.clip(score, 0.0, 1.0))
        xy = np.where(c[:, None] > 0, xy, 0.0)
        cands[at[r["image_id"]]].append((xy, c))
    P, C, failed = _select_people(cands)
    return Keypoints2D(P, C, [str(i) for i in ids], failed, str(path), "coco17")


def read_keypoint_file(path: str | Path) -> Keypoints2D:
    """OpenPose JSON (file or folder) or COCO results JSON, told apart by their content."""
    path = Path(path)
    if path.is_dir():
        return read_openpose(path)
    d = _load_json(path)
    if isinstance(d, dict) and "people" in d:
        return read_openpose(path)
    return read_coco_results(path)


def _from_coco17(points: np.ndarray, conf: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
    out, c = np.zeros((len(points), len(names), 2)), np.zeros((len(points), len(names)))
    for k, n in enumerate(COCO17_NAMES):
        if n in names:
            j = names.index(n)
            out[:, j], c[:, j] = points[:, k], conf[:, k]
    return out, c


def write_openpose(folder: str | Path, keypoints_2d: np.ndarray, confidence: np.ndarray, *,
                   layout: str = "body25", stem: str = "frame") -> list[Path]:
    """Write coco17 keypoints as OpenPose JSON, one file per frame (joints OpenPose has and COCO
    lacks, e.g. the neck, are written as 0, as OpenPose writes undetected joints)."""
    names = BODY25_NAMES if layout == "body25" else COCO18_NAMES
    P, C = _from_coco17(np.asarray(keypoints_2d, float), np.asarray(confidence, float), names)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for t in range(len(P)):
        flat = np.concatenate([P[t], C[t, :, None]], -1).reshape(-1)
        doc = {"version": 1.3, "people": [] if C[t].max() <= 0 else [{"person_id": [-1],
                                                                     "pose_keypoints_2d": np.round(flat, 4).tolist()}]}
        f = folder / f"{stem}_{t:012d}_keypoints.json"
        atomic_write(f, lambda fh, doc=doc: json.dump(doc, fh), text=True)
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
