"""Readers of the keypoint files other 2D detectors write (OpenPose ``--write_json``, COCO keypoint
results), into coco17 :class:`~.people.People2D` / :class:`~.people.Keypoints2D` (formats: the
package doc, :mod:`monocap.io.keypoints`)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ...errors import InputError, describe_value
from .layouts import LAYOUTS, to_coco17
from .people import Keypoints2D, People2D

__all__ = ["read_openpose", "read_coco_results", "read_keypoint_file", "read_openpose_people", "read_coco_people",
           "read_keypoint_people"]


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
    if a.size % 3 or a.size // 3 not in LAYOUTS:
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
            people.append(to_coco17(xy, c, LAYOUTS[J][1]))
        cands.append(people)
    if len(failed_read) == len(files):
        raise InputError(f"{path}: none of the {len(files)} *.json files is readable OpenPose output; "
                         f"first: {failed_read[0]}")
    layout = LAYOUTS[layout_j][0] if layout_j else "openpose"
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

