"""Synthetic scenes with several people for the tracking tests: the CMU walk 35_01 (embedded),
projected in a three-quarter side view and moved along given image paths, as coco17 keypoints.

Ground truth is the person index of each detection; detections are written in a shuffled order per
frame, so that a test cannot pass by keeping the file's order.
"""
from __future__ import annotations

import numpy as np

from monocap.data import demo_walk
from monocap.skeleton import COCO17_NAMES

#: coco17 joint -> h36m17 joint it is taken from (eyes and ears from the head)
_FROM_H36M = dict(nose="Neck/Nose", left_eye="Head", right_eye="Head", left_ear="Head", right_ear="Head",
                  left_shoulder="LShoulder", right_shoulder="RShoulder", left_elbow="LElbow", right_elbow="RElbow",
                  left_wrist="LWrist", right_wrist="RWrist", left_hip="LHip", right_hip="RHip", left_knee="LKnee",
                  right_knee="RKnee", left_ankle="LFoot", right_ankle="RFoot")


def walkers(x_px: np.ndarray, feet_y_px, height_px, *, seed: int = 0, noise_px: float = 1.0,
            view_deg: float = 30.0) -> np.ndarray:
    """People walking along image paths: ``x_px`` ``(N, T)`` the root's image x per person and frame;
    ``feet_y_px`` and ``height_px`` ``(N,)``.  Each faces the way it moves.  Returns ``(T, N, 17, 2)`` px."""
    P, sk = demo_walk()
    x_px = np.asarray(x_px, float)
    N, T = x_px.shape
    rel = P - P[:, sk.root:sk.root + 1]
    rel = rel - [0.0, P[..., 1].min(), 0.0] + [0.0, P[:, sk.root, 1].mean(), 0.0]   # feet at y = 0
    idx = [sk.index(_FROM_H36M[n]) for n in COCO17_NAMES]
    rng = np.random.default_rng(seed)
    out = np.zeros((T, N, 17, 2))
    th = np.deg2rad(view_deg)
    for i in range(N):
        frames = (np.arange(T) + 11 * i) % len(P)            # each person at another phase of the walk
        X = rel[frames][:, idx]                               # (T, 17, 3), walking along +z
        facing = np.sign(np.gradient(x_px[i]))
        facing[facing == 0] = 1
        horiz = np.cos(th) * X[..., 2] + np.sin(th) * X[..., 0]
        s = height_px[i] / 1.75
        out[:, i, :, 0] = x_px[i][:, None] + s * facing[:, None] * horiz
        out[:, i, :, 1] = feet_y_px[i] - s * X[..., 1]
    return out + rng.normal(0, noise_px, out.shape)


def crossing(T: int = 60, seed: int = 0) -> np.ndarray:
    """Two people walking towards each other and past each other over ``T`` frames: person 0 from
    the left (300 px tall), person 1 from the right (260 px tall, further back), 9 px / frame each
    (about 1.3 m/s at 30 fps); their boxes overlap in the middle frames.  ``(T, 2, 17, 2)`` px."""
    t = np.arange(T)
    x = np.stack([200 + 9.0 * t, 200 + 9.0 * (T - 1) - 9.0 * t])
    return walkers(x, [700.0, 660.0], [300.0, 260.0], seed=seed)


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(T,)`` whether the boxes of ``(T, J, 2)`` keypoints ``a`` and ``b`` overlap."""
    lo = np.maximum(a.min(1), b.min(1))
    hi = np.minimum(a.max(1), b.max(1))
    return (hi > lo).all(-1)


def coco_rows(W: np.ndarray, present: np.ndarray | None = None, seed: int = 0, extra=()) -> list[dict]:
    """COCO keypoint results of ``(T, N, 17, 2)`` people (``present`` ``(T, N)``: written or not), in
    a shuffled order per frame; ``extra``: more ``(frame, (17, 2) points)`` detections."""
    T, N = W.shape[:2]
    present = np.ones((T, N), bool) if present is None else present
    rng = np.random.default_rng(seed)
    rows = []
    for t in range(T):
        dets = [W[t, i] for i in range(N) if present[t, i]] + [p for f, p in extra if f == t]
        for k in rng.permutation(len(dets)):
            kp = np.concatenate([dets[k], np.full((17, 1), 0.9)], 1)
            rows.append({"image_id": t, "category_id": 1, "keypoints": np.round(kp, 3).reshape(-1).tolist(),
                         "score": 0.9})
    return rows


def truth_of(points: np.ndarray, W_t: np.ndarray) -> int:
    """The ground-truth person (index into ``W_t`` ``(N, 17, 2)``) whose keypoints ``(17, 2)`` these are."""
    return int(np.argmin(np.linalg.norm(W_t - points, axis=-1).mean(-1)))
