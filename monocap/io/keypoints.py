"""Keypoint files other 2D detectors write, read into ``coco17`` keypoints ``(T, 17, 2)`` px and
confidence ``(T, 17)`` (0 = missing).

* **OpenPose** per-frame JSON (``<name>_000000000000_keypoints.json``, one per frame, as written
  by ``--write_json``): ``{"people": [{"pose_keypoints_2d": [x, y, c, ...]}, ...]}`` with the
  BODY_25 (75 numbers) or COCO-18 (54 numbers) layout.  A folder of them is a sequence, in name
  order; a single file is one frame.
* **COCO keypoint results** (``[{"image_id", "category_id", "keypoints": [x, y, v] * 17,
  "score"}, ...]``), the format MMPose, Detectron2 and AlphaPose write for COCO evaluation.  Frames
  are the distinct ``image_id`` values in ascending order (numbers) or name order (strings).

Several people in a frame: :func:`read_keypoint_people` (and ``read_openpose_people``,
``read_coco_people``) return every person of every frame (:class:`People2D`), for
:mod:`monocap.tracking`.  The single-person readers (:func:`read_openpose`,
:func:`read_coco_results`, :func:`read_keypoint_file`) pick one person from those
(:meth:`People2D.largest`): the first frame takes the person with the largest confident bounding
box; later frames take the person whose keypoints are nearest to the previous pick (a single
person is followed through a multi-person file; track ids, where present, are not needed).
A frame with nobody in it has confidence 0 everywhere, and is listed in ``failed``.

The joint orders are kept here as plain data: :data:`BODY25_NAMES`, :data:`COCO18_NAMES`,
:data:`BLAZEPOSE33_NAMES` and the named mapping onto ``coco17`` (:func:`to_coco17`).
"""
from __future__ import annotations

import json
import re
import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, describe_value
from ..skeleton import COCO17_NAMES
from .atomic import atomic_write

__all__ = ["Keypoints2D", "People2D", "read_openpose", "read_coco_results", "read_keypoint_file",
           "read_openpose_people", "read_coco_people", "read_keypoint_people", "write_openpose",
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
    world: np.ndarray | None = None     # the detector's own 3D (T, n, 3) metres, NaN where none (BlazePose)
    image_sizes: list | None = None     # the distinct (height, width) of the frames read (detection only)
    interrupted: int | None = None      # detection stopped (Ctrl-C) after this many frames
    people: People2D | None = None      # every person of every frame as read (keypoint files; for tracking)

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


@dataclass
class People2D:
    """Every person of every frame of a keypoint file, as read (before one is picked or tracked).

    Attributes:
        people: per frame, a list of ``(points (17, 2) px, confidence (17,))``, coco17 order, in the
            file's order (a person with fewer than 2 confident joints is kept here, and ignored by
            the selection and the tracker).
        frame_names: one name per frame (file name or image id).
        failed: ``{frame index: reason}`` for frames that could not be read.
        source, layout: as in :class:`Keypoints2D`.
    """

    people: list[list[tuple[np.ndarray, np.ndarray]]]
    frame_names: list[str]
    failed: dict[int, str] = field(default_factory=dict)
    source: str = ""
    layout: str = "coco17"

    @property
    def num_frames(self) -> int:
        return len(self.people)

    @property
    def max_per_frame(self) -> int:
        """The most people (with at least 2 confident joints) in one frame."""
        return max((sum(int((c > 0).sum() >= 2) for _, c in ppl) for ppl in self.people), default=0)

    def arrays(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per frame ``(n_t, 17, 2)`` px and ``(n_t, 17)`` confidence (``n_t`` may be 0)."""
        P = [np.array([p for p, _ in ppl]).reshape(-1, 17, 2) for ppl in self.people]
        C = [np.array([c for _, c in ppl]).reshape(-1, 17) for ppl in self.people]
        return P, C

    def largest(self) -> Keypoints2D:
        """One person per frame: the largest of the first frame, then the nearest (module doc)."""
        P, C, failed = _select_people(self.people)
        failed.update(self.failed)
        return Keypoints2D(P, C, list(self.frame_names), dict(sorted(failed.items())), self.source, self.layout,
                           people=self)

    def person(self, frames, index, first: int, last: int, source: str | None = None) -> Keypoints2D:
        """One person over frames ``first .. last``: in frame ``frames[i]`` detection ``index[i]``
        (a :class:`monocap.tracking.Track`); the other frames are failed, with the reason (unreadable,
        ``no person``, or ``person not detected`` where someone else is)."""
        L = last - first + 1
        P, C = np.zeros((L, 17, 2)), np.zeros((L, 17))
        have = np.zeros(L, bool)
        for f, d in zip(frames, index):
            if first <= f <= last:
                P[f - first], C[f - first] = self.people[f][d]
                have[f - first] = True
        failed = {}
        for t in np.flatnonzero(~have):
            f = first + int(t)
            anyone = any((c > 0).sum() >= 2 for _, c in self.people[f])
            failed[int(t)] = self.failed.get(f) or ("person not detected" if anyone else "no person")
        return Keypoints2D(P, C, list(self.frame_names[first:last + 1]), failed, source or self.source, self.layout)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numbers(values, where: str, key: str) -> np.ndarray:
    """A flat JSON list of numbers as float64 ``(n,)``; InputError naming ``key`` otherwise."""
    if not isinstance(values, list):
        raise InputError(f"{where}: {key} must be a flat list of numbers (x, y, confidence triples), "
                         f"got {describe_value(values)}")
    bad = next((k for k, v in enumerate(values) if not _is_number(v)), None)
    if bad is not None:
        raise InputError(f"{where}: {key}[{bad}] must be a number (a flat list of x, y, confidence triples), "
                         f"got {describe_value(values[bad])}")
    try:
        return np.asarray(values, dtype=np.float64)
    except OverflowError:       # an integer beyond float64, e.g. 1e400 written without a point
        raise InputError(f"{where}: {key} holds a number too large for a pixel coordinate") from None


def _triples(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(n*3,)`` x, y, c numbers -> points ``(n, 2)`` (0 where missing) and confidence ``(n,)``."""
    a = a.reshape(-1, 3)
    xy, c = a[:, :2], np.clip(np.nan_to_num(a[:, 2]), 0.0, 1.0)
    c = np.where(np.isfinite(xy).all(-1), c, 0.0)
    return np.where(c[:, None] > 0, np.nan_to_num(xy), 0.0), c


def _flat_keypoints(values, where: str, key: str) -> tuple[np.ndarray, np.ndarray, int]:
    a = _numbers(values, where, key)
    if a.size % 3 or a.size // 3 not in _LAYOUTS:
        raise InputError(f"{where}: {key} has {a.size} numbers; expected x, y, c triples of a known layout "
                         f"(BODY_25: 75, COCO-18: 54, COCO-17: 51, BlazePose: 99)")
    xy, c = _triples(a)
    return xy, c, len(xy)


def _load_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise InputError(f"cannot read {path}: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not valid JSON ({e})") from None


def _natural_key(s: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]


def _openpose_people(d, where: str) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """``(points (J, 2), confidence (J,), J)`` of each person in one parsed OpenPose file."""
    if not isinstance(d, dict):
        raise InputError(f"{where}: top level must be an object with a \"people\" list (OpenPose --write_json "
                         f"output), got {describe_value(d)}")
    if "people" not in d:
        raise InputError(f"{where}: no \"people\" key; is this OpenPose --write_json output?")
    people = d["people"]
    if not isinstance(people, list):
        raise InputError(f"{where}: \"people\" must be a list of objects, got {describe_value(people)}")
    out = []
    for k, person in enumerate(people):
        if not isinstance(person, dict):
            raise InputError(f"{where}: \"people\"[{k}] must be an object (one person), got {describe_value(person)}")
        kp = person.get("pose_keypoints_2d")
        if kp is None or kp == []:      # OpenPose writes [] when the body model is off
            continue
        out.append(_flat_keypoints(kp, where, f'"people"[{k}]["pose_keypoints_2d"]'))
    return out


def read_openpose(path: str | Path) -> Keypoints2D:
    """Read OpenPose ``--write_json`` output: one ``*.json`` file or a folder of them (one per frame);
    one person per frame (:meth:`People2D.largest`).  See :func:`read_openpose_people`."""
    return read_openpose_people(path).largest()


def read_openpose_people(path: str | Path) -> People2D:
    """Every person of OpenPose ``--write_json`` output: one ``*.json`` file or a folder of them.

    In a folder, a file that cannot be read as an OpenPose frame (unreadable, not JSON, or with
    malformed content) is reported per frame in ``failed`` with the reason, as a frame without a
    person is; the read fails only when no file is usable, or when the files mix layouts.

    Raises:
        InputError: no JSON files, a single file (or every file of a folder) that is not OpenPose
            output, or files of different or unknown layouts.
    """
    path = Path(path)
    files = sorted(path.glob("*.json"), key=lambda p: _natural_key(p.name)) if path.is_dir() else [path]
    if not files:
        raise InputError(f"{path}: no *.json files (expected OpenPose --write_json output)")
    cands: list[list[tuple[np.ndarray, np.ndarray]]] = []
    layout_j = None
    failed_read: dict[int, str] = {}
    for t, f in enumerate(files):
        try:
            found = _openpose_people(_load_json(f), str(f))
        except InputError as e:
            if len(files) == 1:
                raise
            cands.append([])
            failed_read[t] = str(e)
            continue
        people = []
        for xy, c, J in found:
            if layout_j is not None and J != layout_j:
                raise InputError(f"{f}: {J} joints, earlier frames have {layout_j}")
            layout_j = J
            people.append(to_coco17(xy, c, _LAYOUTS[J][1]))
        cands.append(people)
    if len(failed_read) == len(files):
        raise InputError(f"{path}: none of the {len(files)} *.json files is readable OpenPose output; "
                         f"first: {failed_read[0]}")
    layout = _LAYOUTS[layout_j][0] if layout_j else "openpose"
    return People2D(cands, [f.name for f in files], failed_read, str(path), layout)


_COCO_ENTRY = '{"image_id", "category_id", "keypoints", "score"}'


def _coco_entries(d, where: str) -> list:
    if isinstance(d, dict) and "annotations" in d:      # a COCO ground-truth style file
        d = d["annotations"]
        if not isinstance(d, list):
            raise InputError(f"{where}: \"annotations\" must be a list of {_COCO_ENTRY} objects, got {describe_value(d)}")
    if not isinstance(d, list):
        hint = " without \"annotations\" or \"people\"" if isinstance(d, dict) else ""
        raise InputError(f"{where}: top level must be a list of {_COCO_ENTRY} objects (COCO keypoint results), "
                         f"got {describe_value(d)}{hint}")
    for k, r in enumerate(d):
        if not isinstance(r, dict):
            raise InputError(f"{where}: entry {k} must be a {_COCO_ENTRY} object (COCO keypoint results), "
                             f"got {describe_value(r)}")
        missing = [key for key in ("image_id", "keypoints") if key not in r]
        if missing:
            raise InputError(f"{where}: entry {k} has no {' or '.join(map(repr, missing))}; expected a list of "
                             f"{_COCO_ENTRY} entries (COCO keypoint results)")
    return d


def read_coco_results(path: str | Path, category_id: int = 1) -> Keypoints2D:
    """Read a COCO keypoint-results JSON list (MMPose, Detectron2, AlphaPose), person category only;
    one person per frame (:meth:`People2D.largest`).  See :func:`read_coco_people`."""
    return read_coco_people(path, category_id).largest()


def read_coco_people(path: str | Path, category_id: int = 1) -> People2D:
    """Every person of a COCO keypoint-results JSON list (MMPose, Detectron2, AlphaPose), person
    category only; frames are the distinct ``image_id`` values (module doc).

    Raises:
        InputError: naming the file, the entry and the key, for content that is not COCO keypoint
            results (``image_id`` a number or string, ``keypoints`` 51 numbers, ``score`` a number).
    """
    path = Path(path)
    where = str(path)
    entries = _coco_entries(_load_json(path), where)
    rows = []           # (image_id, points (17, 2), confidence (17,)) of the person entries
    for k, r in enumerate(entries):
        if r.get("category_id", category_id) != category_id:
            continue    # other categories may have other keypoint counts: not read
        iid = r["image_id"]
        if not (_is_number(iid) or isinstance(iid, str)):
            raise InputError(f"{where}: entry {k}: \"image_id\" must be a number or a string, got {describe_value(iid)}")
        a = _numbers(r["keypoints"], where, f'entry {k}: "keypoints"')
        if a.size != 51:
            raise InputError(f"{where}: entry {k}: \"keypoints\" has {a.size} numbers; COCO results have 17 "
                             f"x, y, score triples (51 numbers)")
        score = r.get("score", 1.0)
        if not _is_number(score):
            raise InputError(f"{where}: entry {k}: \"score\" must be a number, got {describe_value(score)}")
        xy, c = _triples(a)
        raw = a.reshape(-1, 3)[:, 2]
        if np.isin(raw, (0, 1, 2)).all():   # COCO visibility flags, not scores: use the person's score
            try:
                score = float(score)
            except OverflowError:       # an integer beyond float64 is no score either
                score = np.nan
            score = score if np.isfinite(score) else 1.0
            c = (raw > 0) * float(np.clip(score, 0.0, 1.0))
        rows.append((iid, np.where(c[:, None] > 0, xy, 0.0), c))
    ids = sorted({iid for iid, _, _ in rows}, key=lambda i: (isinstance(i, str), _natural_key(str(i))))
    if not ids:
        raise InputError(f"{path}: no person detections (category_id {category_id})")
    at = {i: k for k, i in enumerate(ids)}
    cands: list[list] = [[] for _ in ids]
    for iid, xy, c in rows:
        cands[at[iid]].append((xy, c))
    return People2D(cands, [str(i) for i in ids], {}, str(path), "coco17")


def read_keypoint_file(path: str | Path) -> Keypoints2D:
    """OpenPose JSON (file or folder) or COCO results JSON, told apart by their content; one person
    per frame (:meth:`People2D.largest`; every person read is in its ``people``)."""
    return read_keypoint_people(path).largest()


def read_keypoint_people(path: str | Path) -> People2D:
    """Every person of an OpenPose JSON (file or folder) or a COCO results JSON."""
    path = Path(path)
    if path.is_dir():
        return read_openpose_people(path)
    d = _load_json(path)
    if isinstance(d, dict) and "people" in d:
        return read_openpose_people(path)
    return read_coco_people(path)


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
