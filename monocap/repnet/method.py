"""RepNet (thesis Ch. 5) behind the common ``reconstruct`` interface: every frame lifted on its own.

The 2D keypoints are converted to the model's skeleton (h36m17 for the shipped model) when they
are on another built-in skeleton with a joint map (mpii16, coco17, ...), normalised per frame
(Sec. 5.6) and lifted in batches.  The result's ``poses_3d`` are in the model's canonical frame
(at the template's scale, metres), and ``cameras`` are the estimated weak-perspective cameras in
pixels, so ``reprojection()`` is the network's reprojection of each frame.  Needs torch when
called; importing this module imports none (the registry, :mod:`monocap.registry`, lists it).
"""
from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..methods.base import Reconstruction, check_observations
from ..skeleton import Skeleton, convert

__all__ = ["reconstruct_repnet"]


def reconstruct_repnet(keypoints_2d, skeleton: Skeleton, confidence=None, *, model=None,
                       batch_size: int = 8192) -> Reconstruction:
    """Lift ``(T, J, 2)`` keypoints frame by frame with a RepNet model (default: the shipped one).

    Args:
        keypoints_2d: pixels; skeleton: their joint set; confidence: ``(T, J)``, 0 = missing.
        model: a model file from ``monocap train repnet``; None = the shipped model.
    Raises:
        InputError: bad input (shape, NaN with confidence > 0, a frame with < 2 visible joints),
            a skeleton the model cannot take, or a file that is not a monocap RepNet model.
    """
    try:
        from .lift import load_lifter
    except ImportError as e:
        raise InputError(f"--method repnet needs PyTorch ({e}); pip install torch==2.13.0") from None
    W, m = check_observations(keypoints_2d, skeleton, confidence, min_frames=1, allow_unobserved=True)
    lifter = load_lifter(model)
    msk = lifter.skeleton
    if skeleton.joints != msk.joints:
        try:
            W, m = convert(W, skeleton.name, msk.name, m)
        except KeyError as e:
            raise InputError(f"RepNet model works on {msk.name!r}; {e.args[0] if e.args else e}") from None
    few = np.flatnonzero((m > 0).sum(1) < 2)
    if few.size:
        raise InputError(f"frame {int(few[0])}: fewer than 2 visible joints ({few.size} such frame(s)); "
                         f"drop them or mark them with another method")
    t0 = time.perf_counter()
    X, K, centre, scale = lifter.lift(W, m, batch_size=batch_size)
    dt = time.perf_counter() - t0
    cams = K * scale[:, None, None]
    rep = X @ np.swapaxes(cams, -1, -2) + centre[:, None]
    err = np.linalg.norm(rep - W, axis=-1)
    vis = m > 0
    rpx = float((err * vis).sum() / max(vis.sum(), 1))
    return Reconstruction(X, cams, centre, msk, {"reprojection_px": [rpx], "model": lifter.path,
                                                 "lift_s": dt, "frames_per_s": len(W) / max(dt, 1e-9)})
