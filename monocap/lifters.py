"""The learned single-frame lifters behind ``--method repnet`` and ``--method supervised``: the shipped
model files, the one function that opens any lifter file, and the frame-by-frame adapter to the
common ``reconstruct`` interface.

This module stands above both lifter packages.  Each registers the file format it writes with the
:class:`~monocap.repnet.lifter.Lifter` that opens it (``FORMATS`` of :mod:`monocap.repnet.lift` and
:mod:`monocap.supervised.lift`); :func:`load_lifter` reads a file's header and hands it to the
lifter of its format, so ``--method repnet --model <supervised file>`` works too.  Importing this
module imports no torch (:mod:`monocap.registry` lists its methods); opening a file does.
"""
from __future__ import annotations

import os
import time
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError
from .methods.base import Reconstruction, check_observations
from .skeleton import Skeleton, convert

if TYPE_CHECKING:
    from .repnet.lifter import Lifter

__all__ = ["DEFAULT_MODELS", "default_model_path", "default_supervised_path", "lifter_formats", "load_lifter",
           "reconstruct_repnet", "reconstruct_supervised"]

#: each lifter's shipped model in ``monocap/models`` (trained on Human3.6M S1/5/6/7/8 Stacked-Hourglass
#: 2D; the supervised one with the Martinez et al. 2017 recipe on paired data; see MODEL_CARD.md)
DEFAULT_MODELS = {"repnet": "repnet_h36m_sh.safetensors", "supervised": "supervised_h36m_sh.safetensors"}


def default_model_path(lifter: str = "repnet") -> Path:
    """The shipped model of ``lifter`` (a key of :data:`DEFAULT_MODELS`)."""
    return Path(str(resources.files("monocap") / "models" / DEFAULT_MODELS[lifter]))


def default_supervised_path() -> Path:
    """The shipped supervised baseline: ``default_model_path("supervised")``."""
    return default_model_path("supervised")


def lifter_formats() -> dict[str, type[Lifter]]:
    """Header format -> the :class:`~monocap.repnet.lifter.Lifter` that opens it, as each lifter
    package registers it.  Imports torch (ImportError without it)."""
    from .repnet.lift import FORMATS as repnet_formats
    from .supervised.lift import FORMATS as supervised_formats
    return {**repnet_formats, **supervised_formats}


_CACHE: dict[str, Lifter] = {}


def load_lifter(model: str | os.PathLike | None = None) -> Lifter:
    """Load (and cache) any lifter model or checkpoint file; ``None`` = the shipped RepNet.

    A RepNet file gives a :class:`~monocap.repnet.lift.RepNetLifter`, a supervised-baseline file a
    :class:`~monocap.supervised.lift.SupervisedLifter`; both have the same
    :meth:`~monocap.repnet.lifter.Lifter.lift`.  InputError for a missing file or one that is not
    a monocap lifter file.
    """
    path = Path(model) if model else default_model_path()
    key = str(path.resolve()) if path.exists() else str(path)
    if key not in _CACHE:
        shipped = [name for name in DEFAULT_MODELS if path == default_model_path(name)]
        if shipped and not path.is_file():
            raise InputError(f"the shipped {shipped[0]} model is missing ({path}); reinstall monocap or pass --model")
        formats = lifter_formats()
        from .repnet.store import read_header
        fmt = read_header(path, tuple(formats), kind="RepNet", version=None)["format"]
        _CACHE[key] = formats[fmt.removesuffix("-checkpoint")].load(path)
    return _CACHE[key]


#: Default ``mirror_average`` of :func:`reconstruct_repnet`: chosen on 3,000 frames of held-out
#: sequences of the training subjects (S5 Photo 2, S6 Sitting 1, S8 Eating 1, SH detections; never
#: S9/S11): shipped RepNet PA-MPJPE 78.71 -> 75.28 mm.  The supervised baseline gains nothing there
#: (57.17 -> 57.14), so :func:`reconstruct_supervised` does not average by default.
MIRROR_AVERAGE = True


def reconstruct_repnet(keypoints_2d, skeleton: Skeleton, confidence=None, *, model=None,
                       batch_size: int | None = None, mirror_average: bool = MIRROR_AVERAGE) -> Reconstruction:
    """Lift ``(T, J, 2)`` keypoints frame by frame with a lifter file (default: the shipped RepNet).

    The 2D keypoints are converted to the model's skeleton (h36m17 for the shipped models) when they
    are on another built-in skeleton with a joint map (mpii16, coco17, ...), normalised per frame
    (Sec. 5.6) and lifted in batches.  The result's ``poses_3d`` are in the model's canonical frame
    (metres), and ``cameras`` are the estimated weak-perspective cameras in pixels, so
    ``reprojection()`` is the network's reprojection of each frame.

    Args:
        keypoints_2d: pixels; skeleton: their joint set; confidence: ``(T, J)``, 0 = missing.
        model: a model file from ``monocap train repnet`` (or ``train supervised``); None = the shipped RepNet.
        batch_size: frames per network call; None = the lifter's default (:data:`monocap.repnet.lifter.BATCH_SIZE`).
        mirror_average: average each frame's lift with the lift of its mirror image
            (:meth:`monocap.repnet.lifter.Lifter.lift_mirror_averaged`; twice the network time).
    Raises:
        InputError: no torch, bad input (shape, NaN with confidence > 0, a frame with < 2 visible
            joints), a skeleton the model cannot take, or a file that is not a monocap lifter model.
    """
    return _reconstruct("repnet", keypoints_2d, skeleton, confidence, model, batch_size, mirror_average)


def reconstruct_supervised(keypoints_2d, skeleton: Skeleton, confidence=None, *, model=None,
                           batch_size: int | None = None, mirror_average: bool = False) -> Reconstruction:
    """:func:`reconstruct_repnet` with the shipped supervised baseline (Martinez et al. 2017 recipe,
    trained on paired Human3.6M data; ``monocap/models/MODEL_CARD.md``) unless ``model`` names
    another file: the same input handling and output."""
    return _reconstruct("supervised", keypoints_2d, skeleton, confidence, model, batch_size, mirror_average)


def _reconstruct(method: str, keypoints_2d, skeleton: Skeleton, confidence, model, batch_size: int | None,
                 mirror_average: bool = False) -> Reconstruction:
    try:
        lifter_formats()
    except ImportError as e:
        raise InputError(f"--method {method} needs PyTorch ({e}); pip install torch==2.13.0") from None
    W, m = check_observations(keypoints_2d, skeleton, confidence, min_frames=1, allow_unobserved=True)
    lifter = load_lifter(default_model_path(method) if model is None else model)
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
    kw = {} if batch_size is None else {"batch_size": batch_size}       # None: the lifter's default (BATCH_SIZE)
    X, K, centre, scale = (lifter.lift_mirror_averaged if mirror_average else lifter.lift)(W, m, **kw)
    dt = time.perf_counter() - t0
    cams = K * scale[:, None, None]
    rep = X @ np.swapaxes(cams, -1, -2) + centre[:, None]
    err = np.linalg.norm(rep - W, axis=-1)
    vis = m > 0
    rpx = float((err * vis).sum() / max(vis.sum(), 1))
    return Reconstruction(X, cams, centre, msk, {"reprojection_px": [rpx], "model": lifter.path, "mirror_average": mirror_average,
                                                 "lift_s": dt, "frames_per_s": len(W) / max(dt, 1e-9)})
