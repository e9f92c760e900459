"""Motion classification by the periodic model's 2D error, and automatic periodic / non-periodic
switching (thesis Sec. 4.1.6.9, Figs. 4.19-4.20).

The thesis reconstructs "10 frames wide sections over the whole sequence" with the periodic model
(Sec. 4.1.3) and a basis of one periodic motion class (there: CMU runs 35_17-26); the 2D
(reprojection) error rises where the motion is not of that class, and "by setting a threshold for
the 2D error a classification in running and non-running motion is possible".  For those parts it
switches to the less constrained non-periodic model (Sec. 4.1.4).

Here (:func:`periodic_error_curve`):

1. windows of ``window`` frames (default 10, as the thesis) every ``stride`` frames (default
   ``window // 2``), the last one flush with the end; each is reconstructed on its own with
   :func:`~monocap.methods.pca.reconstruct_pca_periodic`;
2. per frame, the RMS reprojection error (px, visible joints) of each window that covers it,
   averaged over those windows (the smoothing over a window);
3. normalised by the person's 2D size: the running median (over ``2 * 30 + 1`` frames) of the
   per-frame height of the 2D keypoints' bounding box, so the threshold is a fraction of the
   person's height and does not depend on the image resolution;
4. frames above ``threshold`` are "non-periodic"; runs shorter than ``min_length`` frames
   (default ``max(window // 2, 4)``) are merged into their neighbours (:func:`classify_motion`).

The thesis gives no value for the threshold (Fig. 4.19 is only a plot).  The default,
:data:`DEFAULT_THRESHOLD` = 0.049, is calibrated on walks only (``tools/calibrate_classify.py``):
the shipped ``walk`` basis (no subject-35 trial in it) on the 21 subject-35 BVH walks other than
35_01 and 35_02 (the walks of the test splice), 3 simulated camera paths each (seeds 0..2),
noise-free 2D: 6645 frames, per-frame normalised error median 0.013, 99th percentile 0.023, max
0.0324; threshold = 1.5 x max.  It was never tuned on a sequence with a non-walking part.  The
error includes the 2D noise: with 5 % noise (Sec. 4.1.6.8) the same walks reach 0.072 (median
0.020), so noisy input needs its own threshold (the script prints it: 0.107 for 5 % noise) --
and the jump of the test splice (peak ~0.06 noise-free) would then not stand out.  For other
bases or real detections, calibrate again (the script takes ``--basis``).

:func:`reconstruct_pca_auto` does the switching: periodic segments with the periodic model and
their basis, the others with the non-periodic model (``beta``) and ``nonperiodic_basis`` (the
thesis uses a basis of all motions there, Sec. 4.1.6.6); segment boundaries are not smoothed.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from . import basis as _basis
from ...errors import InputError
from ...options import non_negative, option
from ..base import Reconstruction, check_observations
from .periodic import reconstruct_pca_periodic
from .reconstruct import BASIS_HELP, BETA_HELP, reconstruct_pca
from ...skeleton import Skeleton

__all__ = ["Segment", "periodic_error_curve", "classify_motion", "reconstruct_pca_auto", "PCAAutoOptions",
           "DEFAULT_THRESHOLD", "DEFAULT_WINDOW", "PERIODIC", "NON_PERIODIC"]

PERIODIC = "periodic"
NON_PERIODIC = "non-periodic"
#: Frames per periodic reconstruction window (thesis Sec. 4.1.6.9: "10 frames wide sections").
DEFAULT_WINDOW = 10
#: Per-frame periodic-model RMS reprojection error / person's 2D height above which a frame is
#: "non-periodic"; calibrated on walks with the shipped walk basis (module docstring,
#: tools/calibrate_classify.py).
DEFAULT_THRESHOLD = 0.049
_SIZE_MEDIAN_FRAMES = 61


@dataclass(frozen=True)
class Segment:
    """Frames ``start .. end - 1`` (half-open, 0-based) of one label.

    Attributes:
        start, end: first frame and one past the last.
        label: ``"periodic"`` (the periodic model of the basis explains the 2D motion) or
            ``"non-periodic"``.
        error_px: mean over the segment's frames of the windowed periodic-model RMS
            reprojection error, pixels.
        error_rel: the same normalised by the person's 2D height (what the threshold compares).
    """

    start: int
    end: int
    label: str
    error_px: float
    error_rel: float = float("nan")

    @property
    def frames(self) -> int:
        return self.end - self.start

    def __str__(self) -> str:
        return (f"{self.start:5d}-{self.end - 1:<5d} {self.label:<12s} error {self.error_px:7.2f} px "
                f"({100 * self.error_rel:.2f} % of height)")


def _person_height_px(W: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Per-frame running median ``(T,)`` of the visible keypoints' bounding-box height (px)."""
    from scipy.ndimage import median_filter
    y = np.where(m > 0, W[..., 1], np.nan)
    with np.errstate(all="ignore"):
        h = np.nanmax(y, 1) - np.nanmin(y, 1)
    h = np.where(np.isfinite(h) & (h > 0), h, np.nan)
    if not np.isfinite(h).any():
        raise InputError("keypoints_2d: no frame has visible keypoints of non-zero height")
    h = np.where(np.isfinite(h), h, np.nanmedian(h))
    size = min(_SIZE_MEDIAN_FRAMES, len(h))
    return median_filter(h, size=size, mode="nearest")


def _window_starts(T: int, window: int, stride: int) -> list[int]:
    starts = list(range(0, T - window + 1, stride))
    if starts[-1] != T - window:
        starts.append(T - window)
    return starts


def periodic_error_curve(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                         basis: _basis.PoseBasis | str, window: int = DEFAULT_WINDOW, stride: int | None = None,
                         k: int | None = None, iterations: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Windowed 2D error of the periodic model (Sec. 4.1.6.9, Fig. 4.19).

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels, ``T >= window``.
        confidence: ``(T, J)``, 0 = missing.
        basis: basis of the periodic motion class (a :class:`~monocap.methods.pca.basis.PoseBasis`, a file or a
            shipped name).
        window: frames per periodic reconstruction (>= 4).
        stride: frames between window starts (default ``window // 2``).
        k, iterations: passed to :func:`~monocap.methods.pca.reconstruct_pca_periodic`.
    Returns:
        ``(error_px (T,), error_rel (T,))``: per frame, the mean over the windows covering it of the
        window's RMS reprojection error at that frame (px), and that divided by the person's 2D
        height (running median of the bounding-box height).
    """
    W, m = check_observations(keypoints_2d, skeleton, confidence)
    T = W.shape[0]
    if isinstance(window, bool) or int(window) != window or window < 4:
        raise InputError(f"window must be an integer >= 4 (the periodic model needs 4 frames), got {window!r}")
    window = int(window)
    if T < window:
        raise InputError(f"keypoints_2d: {T} frames, fewer than the classification window ({window})")
    stride = max(1, window // 2) if stride is None else stride
    if isinstance(stride, bool) or int(stride) != stride or not 1 <= stride <= window:
        raise InputError(f"stride must be an integer in 1..window ({window}), got {stride!r}")
    basis = _basis.load_basis(basis)
    acc = np.zeros(T)
    cnt = np.zeros(T)
    for s in _window_starts(T, window, int(stride)):
        sl = slice(s, s + window)
        try:
            rec = reconstruct_pca_periodic(W[sl], skeleton, m[sl], basis=basis, k=k, iterations=iterations)
        except InputError:       # e.g. a window where every frame has < 2 visible joints
            continue
        d2 = ((rec.reprojection() - W[sl]) ** 2).sum(-1)                 # (window, J)
        e = np.sqrt((d2 * m[sl]).sum(1) / np.maximum(m[sl].sum(1), 1e-12))
        acc[sl] += e
        cnt[sl] += 1
    if not cnt.any():
        raise InputError("keypoints_2d: no window could be reconstructed (too few visible joints)")
    err = np.where(cnt > 0, acc / np.maximum(cnt, 1), np.nan)
    if np.isnan(err).any():          # frames of skipped windows: nearest reconstructed value
        idx = np.flatnonzero(~np.isnan(err))
        err = err[idx[np.abs(np.arange(T)[:, None] - idx[None]).argmin(1)]]
    return err, err / _person_height_px(W, m)


def _runs(labels: np.ndarray) -> list[tuple[int, int]]:
    cut = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    b = np.concatenate([[0], cut, [len(labels)]])
    return list(zip(b[:-1].tolist(), b[1:].tolist()))


def _merge_short(labels: np.ndarray, min_length: int) -> np.ndarray:
    """Flip runs shorter than ``min_length`` (shortest first) until none is left or one run remains."""
    labels = labels.copy()
    while True:
        runs = _runs(labels)
        if len(runs) == 1:
            return labels
        short = [(e - s, s, e) for s, e in runs if e - s < min_length]
        if not short:
            return labels
        _, s, e = min(short)
        labels[s:e] = ~labels[s]


def segments_from_curve(error_px: np.ndarray, error_rel: np.ndarray, threshold: float,
                        min_length: int) -> list[Segment]:
    """Threshold a per-frame error curve into :class:`Segment` s (short runs merged)."""
    labels = _merge_short(np.asarray(error_rel) > threshold, int(min_length))
    return [Segment(s, e, NON_PERIODIC if labels[s] else PERIODIC, float(np.mean(error_px[s:e])),
                    float(np.mean(error_rel[s:e]))) for s, e in _runs(labels)]


def _check_threshold(threshold, window, min_length):
    threshold = DEFAULT_THRESHOLD if threshold is None else threshold
    if not (np.isfinite(threshold) and threshold > 0):
        raise InputError(f"threshold must be a positive fraction of the person's height, got {threshold!r}")
    min_length = max(int(window) // 2, 4) if min_length is None else min_length
    if isinstance(min_length, bool) or int(min_length) != min_length or min_length < 4:
        raise InputError(f"min_length must be an integer >= 4, got {min_length!r}")
    return float(threshold), int(min_length)


def classify_motion(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                    basis: _basis.PoseBasis | str, window: int = DEFAULT_WINDOW, threshold: float | None = None,
                    stride: int | None = None, min_length: int | None = None,
                    k: int | None = None) -> list[Segment]:
    """Split a 2D sequence into segments the periodic model of ``basis`` explains and segments it
    does not (thesis Sec. 4.1.6.9).

    Args:
        keypoints_2d: ``(T, J, 2)`` pixels; confidence ``(T, J)`` (0 = missing).
        basis: basis of the periodic class (``'walk'``, ``'run'``, a file, a PoseBasis).
        window, stride, k: as :func:`periodic_error_curve`.
        threshold: normalised error (fraction of the person's 2D height) above which a frame is
            non-periodic; default :data:`DEFAULT_THRESHOLD` (calibrated on walks, module docstring).
        min_length: shortest segment kept (default ``max(window // 2, 4)``); shorter runs join their
            neighbours.
    Returns:
        Consecutive :class:`Segment` s covering frames ``0..T-1``.

    Example:
        >>> from monocap.data import demo_walk
        >>> from monocap.simulate import simulate_observations
        >>> P, sk = demo_walk()
        >>> obs = simulate_observations(P, sk, seed=0)
        >>> [s.label for s in classify_motion(obs.keypoints_2d, sk, basis="walk")]
        ['periodic']
    """
    threshold, min_length = _check_threshold(threshold, window, min_length)
    err, rel = periodic_error_curve(keypoints_2d, skeleton, confidence, basis=basis, window=window, stride=stride,
                                    k=k)
    return segments_from_curve(err, rel, threshold, min_length)


@dataclass(frozen=True)
class PCAAutoOptions:
    """The options of :func:`reconstruct_pca_auto` a user sets (``monocap reconstruct --method
    pca-auto``; ``monocap classify`` has the classification's own); ``basis`` is required."""
    basis: str = option(help=BASIS_HELP)
    beta: float = option(3.0, BETA_HELP, type=non_negative)


def reconstruct_pca_auto(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                         basis: _basis.PoseBasis | str, nonperiodic_basis: _basis.PoseBasis | str | None = None,
                         beta: float = 3.0, window: int = DEFAULT_WINDOW, threshold: float | None = None,
                         stride: int | None = None, min_length: int | None = None,
                         segments: list[Segment] | None = None) -> Reconstruction:
    """Periodic reconstruction where the periodic model fits, non-periodic elsewhere (the thesis's
    automatic switching, Sec. 4.1.6.9 / Fig. 4.20).

    Args:
        keypoints_2d, skeleton, confidence, basis, window, threshold, stride, min_length: as
            :func:`classify_motion` (``basis`` = the periodic class's basis).
        nonperiodic_basis: basis of the non-periodic segments (default ``basis``; the thesis uses
            one trained on all motions, Sec. 4.1.6.6).  Must have ``basis``'s skeleton.
        beta: bone-length variance weight of the non-periodic segments (Eq. 4.21).
        segments: a classification to use instead of computing one.
    Returns:
        :class:`~monocap.methods.base.Reconstruction` over all ``T`` frames (each segment
        reconstructed independently, so poses may jump at segment boundaries); diagnostics:
        ``method`` ``"pca-auto"``, ``segments`` (list of dicts: start, end, label, error_px,
        error_rel, method, reprojection_px, runtime_s), ``threshold``, ``window``, ``runtime_s``.
    """
    t0 = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence)
    threshold, min_length = _check_threshold(threshold, window, min_length)
    basis = _basis.load_basis(basis)
    npb = basis if nonperiodic_basis is None else _basis.load_basis(nonperiodic_basis)
    if segments is None:
        segments = classify_motion(W, skeleton, m, basis=basis, window=window, threshold=threshold, stride=stride,
                                   min_length=min_length)
    T = W.shape[0]
    if not segments or segments[0].start != 0 or segments[-1].end != T or any(
            a.end != b.start for a, b in zip(segments[:-1], segments[1:])):
        raise InputError(f"segments must cover frames 0..{T - 1} consecutively")
    poses, cams, trans, seg_diag = [], [], [], []
    for sg in segments:
        sl = slice(sg.start, sg.end)
        ts = time.perf_counter()
        if sg.label == PERIODIC and sg.frames >= 4:
            rec = reconstruct_pca_periodic(W[sl], skeleton, m[sl], basis=basis)
        else:
            rec = reconstruct_pca(W[sl], skeleton, m[sl], basis=npb, beta=beta)
        poses.append(rec.poses_3d)
        cams.append(rec.cameras)
        trans.append(rec.translations)
        seg_diag.append(dict(asdict(sg), method=rec.diagnostics["method"],
                             reprojection_px=float(rec.diagnostics["reprojection_px"][-1]),
                             runtime_s=time.perf_counter() - ts))
    diag = {"method": "pca-auto", "segments": seg_diag, "threshold": threshold, "window": window,
            "reprojection_px": [float(np.sqrt(np.average([d["reprojection_px"] ** 2 for d in seg_diag],
                                                         weights=[d["end"] - d["start"] for d in seg_diag])))],
            "runtime_s": time.perf_counter() - t0,
            "options": {"beta": beta, "window": window, "threshold": threshold, "stride": stride,
                        "min_length": min_length}}
    return Reconstruction(poses_3d=np.concatenate(poses), cameras=np.concatenate(cams),
                          translations=np.concatenate(trans), skeleton=skeleton, diagnostics=diag)
