"""2D keypoints as read: one person over frames (:class:`Keypoints2D`), every person of every frame
(:class:`People2D`), and the pick of one person per frame (:meth:`People2D.largest`: the largest
confident bounding box in the first frame, then the person nearest to the previous pick)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...observations import Observations

__all__ = ["Keypoints2D", "People2D"]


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

    def observations(self) -> Observations:
        """These keypoints as :class:`~monocap.observations.Observations` (a Skeleton object; a
        missing joint NaN with confidence 0, the one convention)."""
        return Observations.from_arrays(self.keypoints_2d, self.skeleton, self.confidence, self.fps)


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
