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

The joint orders are kept as plain data: :data:`BODY25_NAMES`, :data:`COCO18_NAMES`,
:data:`BLAZEPOSE33_NAMES` and the named mapping onto ``coco17`` (:func:`to_coco17`).

Modules, lowest first: :mod:`.layouts` (the joint orders), :mod:`.people` (the containers and the
pick of one person), :mod:`.read` (the readers), :mod:`.write` (the writers); this package only hands
their names on.
"""
from __future__ import annotations

from .layouts import BLAZEPOSE33_NAMES, BODY25_NAMES, COCO18_NAMES, to_coco17
from .people import Keypoints2D, People2D
from .read import (
    read_coco_people,
    read_coco_results,
    read_keypoint_file,
    read_keypoint_people,
    read_openpose,
    read_openpose_people,
)
from .write import write_coco_results, write_openpose

__all__ = ["Keypoints2D", "People2D", "read_openpose", "read_coco_results", "read_keypoint_file",
           "read_openpose_people", "read_coco_people", "read_keypoint_people", "write_openpose",
           "write_coco_results", "to_coco17", "BODY25_NAMES", "COCO18_NAMES", "BLAZEPOSE33_NAMES"]
