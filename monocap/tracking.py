"""Several people in a 2D keypoint sequence: one track per person, from the detections of each frame.

Input: per frame ``t`` the detections ``points[t]`` ``(n_t, J, 2)`` px and ``confidence[t]``
``(n_t, J)`` (0 = joint missing); a detection with fewer than 2 confident joints is ignored.
Output: :class:`Track` s, each the detections of one person (frame, index in that frame's list).

The tracker is online, frame by frame (the tracking-by-detection scheme of SORT, Bewley et al.
2016, on keypoints instead of boxes):

1. **Prediction** (constant velocity): a track last updated at frame ``t_k`` with keypoints
   ``x_k`` ``(J, 2)`` and velocity ``v_k`` (px / frame) is expected at frame ``t`` at
   ``x̂_k = x_k + v_k (t - t_k)``.  ``v_k`` is one translation per track, not per-joint velocities:
   swinging limbs average out and only the person's motion through the image is extrapolated,
   which is what keeps two people apart while they cross.
2. **Update** of a matched track by its detection ``y`` (an alpha-beta filter, the steady-state
   Kalman filter of constant velocity): ``x_k <- x̂_k + alpha (y - x̂_k)`` for the joints known
   before and now, ``y`` for newly seen ones, ``x̂_k`` for those missed;
   ``v_k <- v_k + beta / (t - t_k) * mean_j (y_j - x̂_kj)``.  Filtering the keypoints (alpha < 1)
   rather than keeping the last detection about halves the id swaps of two look-alikes overtaking
   each other under 8-12 px keypoint noise (12 px: 10 instead of 19 of 50 scenes).
3. **Cost** of track ``k`` and detection ``d`` (OKS-like: a keypoint distance relative to the
   person's size)::

       c_kd = 1/|V| * sum_{j in V} ||x̂_kj - y_dj|| / s_k,    V = joints confident in both,

   ``s_k`` = the diagonal of the bounding box of the track's last confident joints (px, smoothed);
   ``c_kd = inf`` when ``|V| < 2``.  So ``c = 0.1`` is a mean joint error of a tenth of the
   person's size.
4. **Gating and assignment**: ``c_kd`` above ``gate * (1 + gate_growth * (t - t_k - 1))`` (the
   gate widens by ``gate_growth`` per missed frame, as the prediction grows less certain) is no
   match; the rest is a minimum-cost one-to-one assignment (Hungarian method,
   :func:`scipy.optimize.linear_sum_assignment`), the tracks seen most recently first (the matching
   cascade of DeepSORT, Wojke et al. 2017): a track unseen for a while cannot take the detection of
   one seen in the last frame.  Without the cascade, a hidden person's track took the detection of
   the other one passing its predicted place (8 of 20 overtaking scenes swapped, tests/test_tracking.py).
5. **Gaps**: a track not matched for more than ``max_gap`` frames ends; until then it can be
   re-acquired at its predicted place (the frames between are its *bridged gap*).
6. **New tracks** start from the unmatched detections (largest first), except a near copy
   (``c < duplicate`` relative to the copy's size) of a detection already taken in the same frame,
   as detectors sometimes report one person twice.
7. **Noise**: tracks with fewer than ``min_length`` detections are dropped at the end.  The rest
   are numbered 1, 2, ... in order of first appearance (the larger first within a frame).

Example:
    >>> import numpy as np
    >>> pose = np.random.default_rng(0).uniform(0, 100, (17, 2))
    >>> pts = [np.stack([pose + [2.0 * t, 0], pose + [400 - 2.0 * t, 50]]) for t in range(10)]
    >>> tracks = track_people(pts, [np.ones((2, 17))] * 10, min_length=3)
    >>> [(tr.id, tr.frames.tolist()[:3], tr.index.tolist()[:3]) for tr in tracks]
    [(1, [0, 1, 2], [0, 0, 0]), (2, [0, 1, 2], [1, 1, 1])]
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .errors import InputError

if TYPE_CHECKING:
    from .io.keypoints import Keypoints2D

__all__ = ["Track", "track_people", "track_arrays", "gaps", "people_to_lift", "PEOPLE_OPTIONS", "DEFAULT_MIN_LENGTH",
           "DEFAULT_GAP_S"]

#: ``--people`` values: ``all`` = one result per tracked person, ``largest`` = the largest person of
#: the first frame, followed (:meth:`monocap.io.keypoints.People2D.largest`), ``auto`` = ``all`` for
#: keypoint files (a detector finds one person anyway)
PEOPLE_OPTIONS = ("auto", "all", "largest")

#: a track needs this many detections (frames) to be kept (shorter ones are taken for noise)
DEFAULT_MIN_LENGTH = 5
#: a track unseen for up to this many seconds can be re-acquired (``max_gap = round(DEFAULT_GAP_S * fps)``)
DEFAULT_GAP_S = 1.0
_MIN_JOINTS = 2


@dataclass
class Track:
    """One person's detections.

    Attributes:
        id: 1, 2, ... in order of first appearance.
        frames: ``(n,)`` increasing frame indices where the person was detected.
        index: ``(n,)`` the detection's index in that frame's list.
    """

    id: int
    frames: np.ndarray
    index: np.ndarray

    @property
    def first(self) -> int:
        return int(self.frames[0])

    @property
    def last(self) -> int:
        return int(self.frames[-1])

    @property
    def bridged(self) -> int:
        """Frames between ``first`` and ``last`` without a detection (gaps bridged)."""
        return self.last - self.first + 1 - len(self.frames)


def gaps(track: Track) -> list[tuple[int, int]]:
    """The bridged gaps of ``track`` as ``(first missing frame, last missing frame)`` pairs."""
    f = track.frames
    at = np.flatnonzero(np.diff(f) > 1)
    return [(int(f[k] + 1), int(f[k + 1] - 1)) for k in at]


def _bbox_diagonal(points: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``(n,)`` diagonal (px) of the box around the confident joints of ``(n, J, 2)`` points, >= 1."""
    lo = np.where(ok[..., None], points, np.inf).min(-2)
    hi = np.where(ok[..., None], points, -np.inf).max(-2)
    d = np.linalg.norm(np.where(np.isfinite(hi - lo), hi - lo, 0.0), axis=-1)
    return np.maximum(d, 1.0)


def _costs(pred: np.ndarray, pred_ok: np.ndarray, size: np.ndarray, det: np.ndarray, det_ok: np.ndarray) -> np.ndarray:
    """``(K, n)`` mean distance over jointly confident joints of ``(K, J, 2)`` and ``(n, J, 2)``
    keypoints, divided by ``size`` ``(K,)`` px; inf where fewer than 2 joints are in both."""
    both = pred_ok[:, None] & det_ok[None]                                         # (K, n, J)
    dist = np.linalg.norm(pred[:, None] - det[None], axis=-1)                      # (K, n, J)
    n = both.sum(-1)
    mean = np.where(both, dist, 0.0).sum(-1) / np.maximum(n, 1)
    return np.where(n >= _MIN_JOINTS, mean / size[:, None], np.inf)


def _cascade(cost: np.ndarray, allowed: np.ndarray, age: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Matched ``(rows, cols)`` of a ``(K, n)`` cost matrix: the tracks seen most recently first
    (``age`` ``(K,)`` frames since), each age a minimum-cost assignment among the detections left."""
    from scipy.optimize import linear_sum_assignment
    if (age == age[0]).all():            # the usual frame: every track seen last time, one assignment
        rows, cols = linear_sum_assignment(np.where(allowed, cost, 1e6))
        keep = allowed[rows, cols]
        return rows[keep], cols[keep]
    free = np.ones(cost.shape[1], bool)
    rows, cols = [], []
    for a in np.unique(age):
        tr, dc = np.flatnonzero(age == a), np.flatnonzero(free)
        if not len(dc):
            break
        ok = allowed[np.ix_(tr, dc)]
        if not ok.any():
            continue
        rr, cc = linear_sum_assignment(np.where(ok, cost[np.ix_(tr, dc)], 1e6))
        keep = ok[rr, cc]
        rows.append(tr[rr[keep]])
        cols.append(dc[cc[keep]])
        free[dc[cc[keep]]] = False
    return (np.concatenate(rows), np.concatenate(cols)) if rows else (np.zeros(0, int), np.zeros(0, int))


def _check(points, confidence, max_gap, min_length, gate, alpha, beta) -> tuple[list[np.ndarray], list[np.ndarray]]:
    if len(points) != len(confidence):
        raise InputError(f"track_people: {len(points)} frames of points but {len(confidence)} of confidence")
    P = [np.asarray(p, dtype=np.float64) for p in points]
    C = [np.asarray(c, dtype=np.float64) for c in confidence]
    J = next((p.shape[1] for p in P if p.ndim == 3 and len(p)), None)
    for t, (p, c) in enumerate(zip(P, C)):
        if len(p) == 0 and len(c) == 0:
            continue
        if p.ndim != 3 or p.shape[2] != 2 or p.shape[1] != J or c.shape != p.shape[:2]:
            raise InputError(f"track_people: frame {t} has points {p.shape} and confidence {c.shape}; expected "
                             f"(n, {J}, 2) and (n, {J})")
    if int(max_gap) != max_gap or max_gap < 0:
        raise InputError(f"track_people: max_gap must be a whole number of frames >= 0, got {max_gap!r}")
    if int(min_length) != min_length or min_length < 1:
        raise InputError(f"track_people: min_length must be a whole number of frames >= 1, got {min_length!r}")
    if not gate > 0:
        raise InputError(f"track_people: gate must be > 0, got {gate!r}")
    if not (0 < alpha <= 1 and 0 < beta <= 1):
        raise InputError(f"track_people: alpha and beta must be in (0, 1], got {alpha!r}, {beta!r}")
    return P, C


def track_people(points: Sequence[np.ndarray], confidence: Sequence[np.ndarray], *, max_gap: int = 30,
                 min_length: int = DEFAULT_MIN_LENGTH, gate: float = 0.5, gate_growth: float = 0.1,
                 alpha: float = 0.6, beta: float = 0.5, duplicate: float = 0.05) -> list[Track]:
    """Tracks of the people in per-frame detections (see the module doc for the method and the cost).

    Args:
        points: per frame ``(n_t, J, 2)`` px (``n_t`` may be 0).
        confidence: per frame ``(n_t, J)``; a joint with confidence <= 0 is missing.
        max_gap: frames a track may go unseen and still be re-acquired.
        min_length: detections a track needs to be kept.
        gate: the largest cost of a match in the next frame (fraction of the person's size).
        gate_growth: the gate's relative widening per missed frame.
        alpha, beta: the filter's gains for the keypoints and the velocity (0..1], module doc.
        duplicate: an unmatched detection this close to a detection taken in the same frame
            starts no track.

    Returns:
        the kept tracks, ``id`` 1, 2, ... in order of first appearance.

    Raises:
        InputError: shapes that disagree, or an option out of range.
    """
    P, C = _check(points, confidence, max_gap, min_length, gate, alpha, beta)
    J = next((p.shape[1] for p in P if len(p)), 0)
    hits: list[list[tuple[int, int]]] = []      # per track ever started: (frame, detection index)
    # the live tracks' state, one row each: last keypoints (px) and which are known, velocity
    # (px / frame), size (px), last frame seen, detections so far, index into `hits`
    X, OK, V = np.zeros((0, J, 2)), np.zeros((0, J), bool), np.zeros((0, 2))
    S, SEEN, N, ID = np.zeros(0), np.zeros(0, int), np.zeros(0, int), np.zeros(0, int)
    for t in range(len(P)):
        keep = t - SEEN <= max_gap + 1
        if not keep.all():
            X, OK, V, S, SEEN, N, ID = X[keep], OK[keep], V[keep], S[keep], SEEN[keep], N[keep], ID[keep]
        if not len(P[t]):
            continue
        ok = C[t] > 0
        usable = np.flatnonzero(ok.sum(-1) >= _MIN_JOINTS)
        if not len(usable):
            continue
        det, det_ok = P[t][usable], ok[usable]
        det_size = _bbox_diagonal(det, det_ok)
        matched = np.zeros(len(usable), bool)
        if len(ID):
            dt = t - SEEN
            cost = _costs(X + V[:, None] * dt[:, None, None], OK, S, det, det_ok)
            allowed = cost <= gate * (1.0 + gate_growth * (dt - 1))[:, None]
            r, c = _cascade(cost, allowed, dt)
            if len(r):
                pred = X[r] + V[r, None] * dt[r, None, None]
                both = OK[r] & det_ok[c]                                              # (m, J)
                n = both.sum(-1)
                step = np.where(both[..., None], det[c] - X[r], 0.0).sum(1) / np.maximum(n, 1)[:, None]
                v = np.where((n > 0)[:, None], step / dt[r, None], V[r])
                # beta step / dt + (1 - beta) v = v + beta / dt * mean innovation; a track's second detection sets v
                V[r] = np.where((N[r] == 1)[:, None], v, beta * v + (1 - beta) * V[r])
                seen, known = det_ok[c][..., None], OK[r][..., None]
                # joints seen before and now: filtered; newly seen: the detection; missed: the prediction
                X[r] = np.where(seen & known, pred + alpha * (det[c] - pred), np.where(seen, det[c], pred))
                OK[r] |= det_ok[c]
                S[r] = 0.5 * S[r] + 0.5 * det_size[c]
                SEEN[r], N[r] = t, N[r] + 1
                for k, d in zip(ID[r], usable[c]):
                    hits[k].append((t, int(d)))
                matched[c] = True
        taken = list(np.flatnonzero(matched))
        new = []
        for cand in sorted(np.flatnonzero(~matched), key=lambda cand: -det_size[cand]):
            if taken:
                near = _costs(det[taken], det_ok[taken], det_size[taken], det[cand:cand + 1], det_ok[cand:cand + 1])[:, 0]
                if (near < duplicate).any():
                    continue
            taken.append(cand)
            new.append(cand)
            hits.append([(t, int(usable[cand]))])
        if new:
            X, OK = np.concatenate([X, det[new]]), np.concatenate([OK, det_ok[new]])
            V, S = np.concatenate([V, np.zeros((len(new), 2))]), np.concatenate([S, det_size[new]])
            SEEN, N = np.concatenate([SEEN, np.full(len(new), t)]), np.concatenate([N, np.ones(len(new), int)])
            ID = np.concatenate([ID, np.arange(len(hits) - len(new), len(hits))])
    kept = [h for h in hits if len(h) >= min_length]
    # tracks were started in order of first frame, the larger first within a frame: that is the numbering
    return [Track(i + 1, np.array([f for f, _ in h]), np.array([d for _, d in h])) for i, h in enumerate(kept)]


def track_arrays(track: Track, points: Sequence[np.ndarray], confidence: Sequence[np.ndarray],
                 first: int | None = None, last: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The track's keypoints over frames ``first .. last`` (default its own span) as ``(L, J, 2)`` px
    and ``(L, J)`` confidence, 0 in the frames where it was not detected."""
    first = track.first if first is None else int(first)
    last = track.last if last is None else int(last)
    J = np.asarray(points[track.first]).shape[1]
    X, M = np.zeros((last - first + 1, J, 2)), np.zeros((last - first + 1, J))
    for f, d in zip(track.frames, track.index):
        if first <= f <= last:
            X[f - first], M[f - first] = np.asarray(points[f])[d], np.asarray(confidence[f])[d]
    return X, M


def people_to_lift(kp: Keypoints2D, option: str = "auto", *, photos: bool = False, fps: float = 30.0,
                   max_gap: int | None = None, min_length: int = DEFAULT_MIN_LENGTH
                   ) -> tuple[list[tuple[str, Keypoints2D]], dict | None]:
    """The people of ``kp`` to lift, each with the suffix of its output names (``""`` or
    ``"_person<N>"``), and what ``report.json`` says about them (``None``: nothing to say).

    One result, ``[("", kp)]`` with today's pick (:meth:`People2D.largest`), for ``option="largest"``,
    a detector's or a monocap npz's keypoints (``kp.people`` is None: one person), ``photos`` (no
    sequence to track over) and a file with at most one person in every frame.  Otherwise the
    people are tracked (:func:`track_people`; ``max_gap`` frames, default :data:`DEFAULT_GAP_S` at
    ``fps``; ``min_length`` detections, at most the number of frames): one track is lifted over
    every frame under the plain name, several one each over its own span (``first .. last``),
    numbered in order of first appearance.  Tracking that keeps no track falls back to
    today's pick, with a note.

    Raises:
        InputError: an ``option`` not in :data:`PEOPLE_OPTIONS`.
    """
    if option not in PEOPLE_OPTIONS:
        raise InputError(f"--people must be one of {', '.join(PEOPLE_OPTIONS)}, got {option!r}")
    people = getattr(kp, "people", None)
    if people is None:
        if option == "all":
            note = ("--people all: the detector (BlazePose) finds one person per frame, so one person is lifted; "
                    "keypoint files (OpenPose, COCO results) give one result per person")
            return [("", kp)], {"option": option, "tracked": 1, "note": note}
        return [("", kp)], None
    most = people.max_per_frame
    if option == "largest" or most <= 1:
        return [("", kp)], ({"option": option, "max_in_a_frame": most, "tracked": 1,
                             "note": "--people largest: the largest person of the first frame, followed"}
                            if most > 1 else None)
    if photos:
        return [("", kp)], {"option": option, "max_in_a_frame": most, "tracked": 1,
                            "note": "photos are not tracked: the largest person of the first photo, followed "
                                    "(--mode sequence tracks every person)"}
    T = people.num_frames
    gap = int(round(DEFAULT_GAP_S * fps)) if max_gap is None else int(max_gap)
    need = min(int(min_length), T)
    P, C = people.arrays()
    tracks = track_people(P, C, max_gap=gap, min_length=need)
    info = {"option": option, "max_in_a_frame": most, "max_gap_frames": gap, "min_track_frames": need,
            "tracked": len(tracks),
            "detections_not_tracked": int(sum(((c > 0).sum(-1) >= _MIN_JOINTS).sum() for c in C)
                                          - sum(len(tr.frames) for tr in tracks))}
    if not tracks:
        info["tracked"] = 1
        info["note"] = (f"no person was tracked for {need} frames (--track-min): the largest person of the first "
                        f"frame, followed, is lifted")
        return [("", kp)], info
    rows = []
    for tr in tracks:
        rows.append({"person": tr.id, "first_frame": tr.first, "last_frame": tr.last,
                     "first_name": people.frame_names[tr.first], "last_name": people.frame_names[tr.last],
                     "frames_detected": len(tr.frames), "gaps": [list(g) for g in gaps(tr)],
                     "frames_bridged": tr.bridged})
    info["tracks"] = rows
    if len(tracks) == 1:
        tr = tracks[0]
        out = [("", people.person(tr.frames, tr.index, 0, T - 1))]
    else:
        out = [(f"_person{tr.id}", people.person(tr.frames, tr.index, tr.first, tr.last,
                                                 f"{people.source} (person {tr.id})")) for tr in tracks]
    for _, k in out:
        k.fps = kp.fps
    return out, info
