"""Temporal filters for keypoint and pose sequences: ``none``, ``one-euro``, ``savgol``,
``butterworth``, ``gaussian``.

Every filter takes a sequence ``x`` ``(T, J, D)`` (2D keypoints in px, ``D = 2``, or 3D poses in
metres, ``D = 3``), the frame rate ``fps`` (Hz) and an optional per-joint mask ``(T, J)`` (a
confidence: ``> 0`` = observed), and returns an array of the same shape.  Each coordinate of each
joint is filtered along time on its own; the filters are vectorised over joints and coordinates.

Missing samples (masked out or not finite) are linearly interpolated over time from the observed
samples of the same joint (the nearest observed value before the first and after the last one),
the whole sequence is filtered, and the missing samples are then put back as they were (NaN stays
NaN, a masked 0 stays 0): a filter never invents an observation, and a gap does not drag its
neighbours towards zero.  A joint observed in no frame is returned unchanged.  Sequences shorter
than 3 frames are returned unchanged (there is no motion to filter).

* ``one-euro`` (Casiez, Roussel & Vogel, CHI 2012, "1 Euro filter"): a first-order low-pass whose
  cutoff rises with the (low-passed) speed, ``f_c = min_cutoff + beta |dx/dt|``: little jitter when
  still, little lag when moving.  Causal, one pass over time.  ``beta``'s unit is the reciprocal of a
  speed in the data's unit per second, so it depends on the data's scale (:func:`filter_sequence`
  takes 2D in person heights for that reason).
* ``savgol``: Savitzky-Golay (``scipy.signal.savgol_filter``): a least-squares polynomial of degree
  ``order`` over a centred window of ``window`` frames (odd); preserves polynomials up to that degree.
* ``butterworth``: a Butterworth low-pass of ``order`` with ``cutoff`` Hz, run forwards and backwards
  (``scipy.signal.sosfiltfilt``: zero phase, the magnitude response squared); the edge padding is
  shortened for sequences shorter than it.
* ``gaussian``: ``scipy.ndimage.gaussian_filter1d`` with standard deviation ``sigma`` frames
  (zero phase, gain ``exp(-2 pi^2 (sigma f / fps)^2)`` at ``f`` Hz).

:func:`gaussian_sure` is ``gaussian`` with each joint's width chosen from the data for a known white-noise
level (Stein's unbiased risk estimate); KCS applies it to noisy 2D before it reconstructs.

Examples:
    >>> import numpy as np
    >>> t = np.arange(300) / 30.0
    >>> x = np.sin(2 * np.pi * 0.5 * t)[:, None, None] + np.sin(2 * np.pi * 8 * t)[:, None, None]
    >>> y = butterworth(x, 30.0, cutoff=2.0, order=4)
    >>> bool(np.abs(y - x + np.sin(2 * np.pi * 8 * t)[:, None, None])[30:-30].max() < 0.05)
    True
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError

__all__ = ["FILTERS", "FILTER_PARAMETERS", "FilterSpec", "one_euro", "savgol", "butterworth", "gaussian",
           "smooth", "fill_missing", "filter_sequence", "filter_lift", "gaussian_sure", "SURE_SIGMAS", "SURE_MIN_GAIN",
           "SURE_MIN_SHARE"]

FILTERS = ("none", "one-euro", "savgol", "butterworth", "gaussian")

#: the parameters each filter takes (name -> unit), in the order ``--filter-*`` lists them
FILTER_PARAMETERS: dict[str, dict[str, str]] = {
    "none": {},
    "one-euro": {"cutoff": "Hz (min_cutoff)", "beta": "1 / (unit/s)", "d_cutoff": "Hz"},
    "savgol": {"window": "frames, odd", "order": "polynomial degree"},
    "butterworth": {"cutoff": "Hz", "order": "filter order"},
    "gaussian": {"sigma": "frames"},
}


# ------------------------------------------------------------------------------------- missing data
def _observed(x: np.ndarray, mask: ArrayLike | None) -> np.ndarray:
    """``(T, J)`` bool: the joint is given (mask > 0) and every coordinate is finite."""
    ok = np.isfinite(x).all(-1)
    if mask is not None:
        m = np.asarray(mask, dtype=np.float64)
        if m.shape != x.shape[:2]:
            raise InputError(f"filter: mask/confidence is {m.shape}, expected {x.shape[:2]} (frames, joints)")
        ok &= np.nan_to_num(m) > 0
    return ok


def fill_missing(x: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """``x`` ``(T, J, D)`` with the samples where ``observed`` ``(T, J)`` is False linearly interpolated
    in time from the same joint's observed samples (held constant before the first and after the last
    observed one); joints observed in no frame are set to 0.  Vectorised over joints."""
    T = len(x)
    t = np.arange(T)[:, None]
    prev = np.maximum.accumulate(np.where(observed, t, -1), axis=0)           # last observed index <= t
    nxt = np.minimum.accumulate(np.where(observed, t, T)[::-1], axis=0)[::-1]  # first observed index >= t
    never = ~observed.any(0)
    prev_c = np.where(prev < 0, nxt, prev)           # before the first observation: hold it
    nxt_c = np.where(nxt >= T, prev_c, nxt)          # after the last: hold it
    prev_c = np.clip(prev_c, 0, T - 1)
    nxt_c = np.clip(nxt_c, 0, T - 1)
    j = np.arange(x.shape[1])[None]
    span = (nxt_c - prev_c).astype(np.float64)
    w = np.divide(t - prev_c, span, out=np.zeros_like(span), where=span > 0)[..., None]
    xs = np.where(observed[..., None], x, 0.0)
    out = (1 - w) * xs[prev_c, j] + w * xs[nxt_c, j]
    out[:, never] = 0.0
    return out


def _prepare(x: ArrayLike, fps: float | None, mask: ArrayLike | None, who: str) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3:
        raise InputError(f"{who}: expected a sequence (T, J, D), got shape {x.shape}")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InputError(f"{who}: fps must be a positive number, got {fps!r}")
    ok = _observed(x, mask)
    return x, ok


def _finish(x: np.ndarray, filled_filtered: np.ndarray, ok: np.ndarray) -> np.ndarray:
    out = np.where(ok[..., None], filled_filtered, x)
    return out


# ------------------------------------------------------------------------------------------ filters
def _alpha(cutoff_hz: float | np.ndarray, fps: float) -> float | np.ndarray:
    """The exponential smoothing factor of a first-order low-pass at ``cutoff_hz`` (Casiez 2012, Eq. 3
    with tau = 1 / (2 pi f_c), Te = 1 / fps)."""
    r = 2 * np.pi * cutoff_hz / fps
    return r / (r + 1)


def one_euro(x: ArrayLike, fps: float, *, cutoff: float = 1.0, beta: float = 0.0, d_cutoff: float = 1.0,
             mask: ArrayLike | None = None) -> np.ndarray:
    """The 1 Euro filter (Casiez et al. 2012) of ``x`` ``(T, J, D)`` per joint-coordinate.

    ``cutoff`` (the paper's ``f_cmin``, Hz) is the cutoff when still; ``beta`` (per speed, i.e.
    seconds per data unit) raises it with the speed; ``d_cutoff`` (Hz) low-passes the speed
    estimate.  Causal (frame ``t`` sees frames ``<= t``); one pass over time, vectorised over the
    ``J * D`` coordinates.
    """
    x, ok = _prepare(x, fps, mask, "one-euro")
    for name, v, lo in (("cutoff", cutoff, 0.0), ("d_cutoff", d_cutoff, 0.0)):
        if not (np.isfinite(v) and v > lo):
            raise InputError(f"one-euro: {name} must be > 0 Hz, got {v!r}")
    if not (np.isfinite(beta) and beta >= 0):
        raise InputError(f"one-euro: beta must be >= 0, got {beta!r}")
    if len(x) < 3:
        return x.copy()
    f = fill_missing(x, ok)
    out = np.empty_like(f)
    a_d = _alpha(d_cutoff, fps)
    prev = out[0] = f[0]
    dprev = np.zeros_like(f[0])
    for t in range(1, len(f)):
        dx = (f[t] - prev) * fps                     # the reference implementation: speed against the filtered value
        dprev = dprev + a_d * (dx - dprev)
        a = _alpha(cutoff + beta * np.abs(dprev), fps)
        prev = out[t] = prev + a * (f[t] - prev)
    return _finish(x, out, ok)


def savgol(x: ArrayLike, fps: float | None = None, *, window: int = 9, order: int = 2,
           mask: ArrayLike | None = None) -> np.ndarray:
    """Savitzky-Golay smoothing of ``x`` ``(T, J, D)`` along time: degree ``order`` over ``window``
    frames (odd, > order); a sequence shorter than the window gets the longest odd window that fits
    (and the order lowered below it).  ``fps`` is not used (the window is in frames)."""
    from scipy.signal import savgol_filter
    x, ok = _prepare(x, fps, mask, "savgol")
    window, order = int(window), int(order)
    if window < 3 or window % 2 == 0:
        raise InputError(f"savgol: window must be an odd number of frames >= 3, got {window}")
    if not 0 <= order < window:
        raise InputError(f"savgol: order must be in [0, window), got order {order} with window {window}")
    T = len(x)
    w = min(window, T if T % 2 else T - 1)
    if w < 3:
        return x.copy()
    return _finish(x, savgol_filter(fill_missing(x, ok), w, min(order, w - 1), axis=0, mode="interp"), ok)


def butterworth(x: ArrayLike, fps: float, *, cutoff: float = 3.0, order: int = 4,
                mask: ArrayLike | None = None) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` ``(T, J, D)``: ``order``, ``cutoff`` Hz (below the
    Nyquist frequency ``fps / 2``), forwards and backwards (``sosfiltfilt``), the odd-extension edge
    padding shortened to ``T - 1`` frames when the sequence is shorter than scipy's default."""
    from scipy.signal import butter, sosfiltfilt
    x, ok = _prepare(x, fps, mask, "butterworth")
    if fps is None:
        raise InputError("butterworth: needs the frame rate (fps)")
    if not (np.isfinite(cutoff) and 0 < cutoff < fps / 2):
        raise InputError(f"butterworth: cutoff must be in (0, {fps / 2:g}) Hz (below half the frame rate "
                         f"{fps:g}), got {cutoff!r}")
    order = int(order)
    if not 1 <= order <= 10:
        raise InputError(f"butterworth: order must be in [1, 10], got {order}")
    T = len(x)
    if T < 3:
        return x.copy()
    sos = butter(order, cutoff, btype="low", fs=fps, output="sos")
    default_pad = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    y = sosfiltfilt(sos, fill_missing(x, ok), axis=0, padlen=min(default_pad, T - 1))
    return _finish(x, y, ok)


def gaussian(x: ArrayLike, fps: float | None = None, *, sigma: float = 1.5, mask: ArrayLike | None = None) -> np.ndarray:
    """Gaussian smoothing of ``x`` ``(T, J, D)`` along time, standard deviation ``sigma`` frames
    (``scipy.ndimage.gaussian_filter1d``, edges by repeating the end values).  ``fps`` is not used."""
    from scipy.ndimage import gaussian_filter1d
    x, ok = _prepare(x, fps, mask, "gaussian")
    if not (np.isfinite(sigma) and sigma > 0):
        raise InputError(f"gaussian: sigma must be > 0 frames, got {sigma!r}")
    if len(x) < 3:
        return x.copy()
    return _finish(x, gaussian_filter1d(fill_missing(x, ok), float(sigma), axis=0, mode="nearest"), ok)


#: the widths (frames) :func:`gaussian_sure` chooses from; below one frame the estimate of the noise
#: on clean 30 Hz mocap (~0.1 px, mostly motion) made SURE pick 0.5 frames and KCS worse (17.36 -> 17.78 mm)
SURE_SIGMAS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)
#: :func:`gaussian_sure` smooths a joint only where SURE promises at least this fraction less error.  On
#: clean CMU walks the noise estimate (~0.1 px) is mostly motion, and SURE's best promise per joint
#: averaged 0-12 % (at 1 % noise 46-79 % on all but the feet, at 5 % noise 64-99 %); with 0.5, 3 of 96
#: clean sequences (walk35, jump 13_11, the 24 other subjects' first walks; 2 paths) get one joint
#: smoothed (0.25: 22 of 96), at 1 % noise 14.6 of 17 joints are, at 5 % all
SURE_MIN_GAIN = 0.5
#: :func:`gaussian_sure` smooths nothing unless at least this share of the observed joints pass
#: :data:`SURE_MIN_GAIN`: one clean CMU walk with one joint smoothed went from 33.05 to 52.18 mm (KCS's
#: depth signs flip on small changes)
SURE_MIN_SHARE = 0.5


def _gaussian_centre_and_norm(sigma: float) -> tuple[float, float]:
    """The centre weight and the L2 norm of ``gaussian_filter1d``'s kernel: its response to a unit impulse."""
    from scipy.ndimage import gaussian_filter1d
    r = int(4.0 * sigma + 0.5) + 1                     # beyond the kernel's radius (truncate = 4)
    impulse = np.zeros(2 * r + 1)
    impulse[r] = 1.0
    k = gaussian_filter1d(impulse, sigma, mode="constant")
    return float(k[r]), float(np.sqrt((k ** 2).sum()))


def gaussian_sure(x: ArrayLike, noise: float, *, mask: ArrayLike | None = None,
                  sigmas: tuple[float, ...] = SURE_SIGMAS,
                  min_gain: float = SURE_MIN_GAIN,
                  min_share: float = SURE_MIN_SHARE) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`gaussian` with, per joint, the width that Stein's unbiased risk estimate picks for white noise.

    For samples ``x`` ``(T, J, D)`` carrying i.i.d. noise of std ``noise`` (in the unit of ``x``; e.g.
    :func:`monocap.methods.common.estimate_noise_px`) and a linear smoother ``y = H x``, SURE
    ``||y - x||^2 - n noise^2 + 2 noise^2 tr(H)`` (over a joint's ``n`` observed coordinates)
    estimates ``||y - truth||^2`` without the truth (Stein 1981); ``tr(H)`` is ``n`` times the kernel's
    centre weight.  Each joint gets the width in ``sigmas`` (frames) with the lowest estimate (a slow
    hip more than a fast wrist), and none unless that estimate is at least ``min_gain`` below the
    unsmoothed one (``n noise^2``); no joint is smoothed unless at least ``min_share`` of the observed
    joints are (on clean input the "noise" estimated from the data is mostly motion, and a joint that
    happens to pass alone is not evidence of noise).  Returns ``(filtered, sigma per joint (J,),
    residual noise)``: sigma 0.0 = that joint unfiltered; the residual noise is the RMS over joints of
    ``noise`` times the kernel's L2 norm (white noise through the filter; 1 for an unfiltered joint).
    Missing samples stay as they were.
    """
    x, ok = _prepare(x, None, mask, "gaussian_sure")
    if not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"gaussian_sure: noise must be a finite number >= 0, got {noise!r}")
    if not 0 <= min_gain < 1:
        raise InputError(f"gaussian_sure: min_gain must be in [0, 1), got {min_gain!r}")
    if not 0 <= min_share <= 1:
        raise InputError(f"gaussian_sure: min_share must be in [0, 1], got {min_share!r}")
    J = x.shape[1]
    sig, norm = np.zeros(J), np.ones(J)
    n = ok.sum(0) * float(x.shape[-1])                     # (J,) observed coordinates per joint
    if noise == 0 or len(x) < 5 or not n.any():
        return x.copy(), sig, float(noise)
    from scipy.ndimage import gaussian_filter1d
    best = fill_missing(x, ok)
    filled = best.copy()
    best_risk = (1.0 - min_gain) * n * noise ** 2
    for sigma in sigmas:
        y = gaussian_filter1d(filled, float(sigma), axis=0, mode="nearest")
        centre, knorm = _gaussian_centre_and_norm(float(sigma))
        risk = (np.where(ok[..., None], y - x, 0.0) ** 2).sum((0, 2)) - n * noise ** 2 + 2 * noise ** 2 * n * centre
        better = (risk < best_risk) & (n > 0)
        best[:, better] = y[:, better]
        best_risk = np.where(better, risk, best_risk)
        sig[better], norm[better] = float(sigma), knorm
    if (sig > 0).sum() < min_share * (n > 0).sum():
        return x.copy(), np.zeros(J), float(noise)
    return _finish(x, best, ok), sig, float(noise * np.sqrt(np.mean(norm ** 2)))


_FUNCTIONS: dict[str, Callable[..., np.ndarray]] = {"one-euro": one_euro, "savgol": savgol, "butterworth": butterworth, "gaussian": gaussian}


def smooth(x: ArrayLike, fps: float, name: str, mask: ArrayLike | None = None, **params: float) -> np.ndarray:
    """Filter ``x`` ``(T, J, D)`` with the filter ``name`` (one of :data:`FILTERS`) and its ``params``."""
    if name == "none":
        return np.array(x, dtype=np.float64)
    if name not in _FUNCTIONS:
        raise InputError(f"unknown filter {name!r}; choose from {', '.join(FILTERS)}")
    bad = set(params) - set(FILTER_PARAMETERS[name])
    if bad:
        raise InputError(f"filter {name} takes {', '.join(FILTER_PARAMETERS[name]) or 'no parameters'}, "
                         f"not {', '.join(sorted(bad))}")
    return _FUNCTIONS[name](x, fps, mask=mask, **params)


# -------------------------------------------------------------------------- defaults and the pipeline
#: Defaults, chosen on Human3.6M training subjects (S1, S5, S6, S7, S8, camera 0; never S9/S11) by
#: ``monocap bench refine --filters`` (docs/bench_refine.md) for each place: ``2d`` the detections
#: before lifting (in person heights), ``3d`` the per-frame lifted poses (metres), ``3d refined`` the
#: poses after the temporal refinement of :mod:`monocap.refine`.  Windows and widths in frames were
#: tuned at 10 Hz and are kept as durations (``*_s``, seconds) so that they scale with ``fps``.
TUNED: dict[str, dict[str, dict[str, float]]] = {
    "3d": {"one-euro": {"cutoff": 3.0, "beta": 0.0, "d_cutoff": 1.0},
           "savgol": {"window_s": 0.5, "order": 1},
           "butterworth": {"cutoff": 1.0, "order": 2},
           "gaussian": {"sigma_s": 0.15}},
    "3d refined": {"one-euro": {"cutoff": 4.0, "beta": 10.0, "d_cutoff": 1.0},
                   "savgol": {"window_s": 0.3, "order": 1},
                   "butterworth": {"cutoff": 2.0, "order": 2},
                   "gaussian": {"sigma_s": 0.125}},
    "2d": {"one-euro": {"cutoff": 2.0, "beta": 10.0, "d_cutoff": 1.0},
           "savgol": {"window_s": 0.9, "order": 3},
           "butterworth": {"cutoff": 1.5, "order": 2},
           "gaussian": {"sigma_s": 0.1}},
}


@dataclass(frozen=True)
class FilterSpec:
    """A filter, where it acts (``on``: ``"2d"`` the detections before lifting, ``"3d"`` the lifted
    poses) and the parameters given (the others from :data:`TUNED`)."""

    name: str = "none"
    on: str = "3d"
    params: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in FILTERS:
            raise InputError(f"unknown filter {self.name!r}; choose from {', '.join(FILTERS)}")
        if self.on not in ("2d", "3d"):
            raise InputError(f"filter: on must be '2d' or '3d', got {self.on!r}")
        bad = set(self.params) - set(FILTER_PARAMETERS[self.name])
        if bad:
            raise InputError(f"filter {self.name} takes {', '.join(FILTER_PARAMETERS[self.name]) or 'no parameters'}"
                             f", not {', '.join(sorted(bad))}")

    @property
    def active(self) -> bool:
        return self.name != "none"

    def resolved(self, fps: float, refined: bool = False) -> dict[str, float]:
        """The concrete parameters at ``fps``: the given ones, the rest from :data:`TUNED` (for poses
        after the temporal refinement when ``refined``)."""
        if not self.active:
            return {}
        out: dict[str, float] = {}
        place = "3d refined" if self.on == "3d" and refined else self.on
        for k, v in TUNED[place][self.name].items():
            if k == "window_s":
                w = max(3, int(round(v * fps)))
                out["window"] = w if w % 2 else w + 1
            elif k == "sigma_s":
                out["sigma"] = v * fps
            else:
                out[k] = v
        out.update(self.params)
        if self.name == "savgol" and "order" not in self.params:
            out["order"] = min(out["order"], out["window"] - 1)
        return out

    def check(self, fps: float, refined: bool = False) -> None:
        """Raise :class:`InputError` when the parameters are meaningless at ``fps`` (e.g. a
        Butterworth cutoff at or above half the frame rate), before any work is done."""
        if self.active:
            smooth(np.zeros((3, 1, 1)), fps, self.name, **self.resolved(fps, refined))

    def describe(self, fps: float, refined: bool = False) -> dict[str, str | float]:
        """What ``report.json`` records."""
        return {"name": self.name, "on": self.on, "fps": float(fps),
                **{k: (int(v) if k in ("window", "order") else float(v))
                   for k, v in self.resolved(fps, refined).items()}}


def person_height(keypoints_2d: ArrayLike, mask: ArrayLike | None = None) -> float:
    """The median over frames of the observed joints' vertical extent (px); 1 when nothing is seen."""
    x = np.asarray(keypoints_2d, dtype=np.float64)
    ok = _observed(x, mask)
    y = np.nan_to_num(x[..., 1])
    h = np.where(ok, y, -np.inf).max(1) - np.where(ok, y, np.inf).min(1)
    h = h[(ok.sum(1) >= 2) & (h > 0)]
    return float(np.median(h)) if len(h) else 1.0


def filter_sequence(x: ArrayLike, fps: float, spec: FilterSpec, mask: ArrayLike | None = None,
                    refined: bool = False) -> np.ndarray:
    """Filter ``x`` ``(T, J, D)`` as ``spec`` says: 2D keypoints (``spec.on == "2d"``) are filtered in
    units of the person's median 2D height (:func:`person_height`), so that one-euro's ``beta`` means
    the same at any image resolution; 3D poses in their own unit (metres).  ``refined``: ``x`` are
    poses after the temporal refinement (the defaults tuned for that place)."""
    if not spec.active:
        return np.array(x, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    k = person_height(x, mask) if spec.on == "2d" else 1.0
    return smooth(x / k, fps, spec.name, mask=mask, **spec.resolved(fps, refined)) * k


class _Keypoints(Protocol):
    """What :func:`filter_lift` reads of its keypoints (a :class:`monocap.io.keypoints.Keypoints2D`)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]
    keypoints_2d: np.ndarray
    confidence: np.ndarray


class _Lifted(Protocol):
    """What :func:`filter_lift` reads and sets of a lift's result (a :class:`monocap.lifting.LiftResult`)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]
    poses_cam: np.ndarray
    diagnostics: dict[str, Any]


_K = TypeVar("_K", bound=_Keypoints)
_L = TypeVar("_L", bound=_Lifted)


def filter_lift(spec: FilterSpec | None, fps: float, lift: Callable[[_K], _L], kp: _K) -> _L:
    """``lift(kp)`` (a :class:`monocap.lifting.LiftResult`) with ``spec`` applied: to the 2D
    keypoints of ``kp`` (a :class:`monocap.io.keypoints.Keypoints2D`, confidence as the mask) before
    lifting, or to the lifted root-relative poses after it (and after the temporal refinement);
    frames that were not lifted stay empty.  The result's ``diagnostics["filter"]`` says what was done.
    """
    import dataclasses
    if spec is None or not spec.active:
        return lift(kp)
    spec.check(fps)
    if spec.on == "2d":
        W = filter_sequence(kp.keypoints_2d, fps, spec, kp.confidence)
        res = lift(dataclasses.replace(kp, keypoints_2d=W))
        res.diagnostics["filter"] = spec.describe(fps)
    else:
        res = lift(kp)
        refined = bool(getattr(res, "refined", False))
        res = dataclasses.replace(res, poses_cam=filter_sequence(res.poses_cam, fps, spec, refined=refined))
        res.diagnostics["filter"] = spec.describe(fps, refined)
    return res
