"""Temporal filters (monocap.filters): frequency response, lag / jitter, missing data, short input."""
import numpy as np
import pytest

from monocap.errors import InputError
from monocap.filters import (FILTERS, FilterSpec, butterworth, fill_missing, filter_lift, filter_sequence,
                             gaussian, one_euro, savgol, smooth)

FPS = 30.0
T = 600


def _sine(f_hz, T=T, J=3, D=2):
    t = np.arange(T) / FPS
    return np.sin(2 * np.pi * f_hz * t)[:, None, None] * np.ones((1, J, D))


def _gain(y):
    """Peak amplitude away from the edges (a unit sine went in)."""
    return float(np.abs(y[90:-90]).max())


@pytest.mark.parametrize("name, params, f_pass, f_stop, stop_gain", [
    ("butterworth", {"cutoff": 2.0, "order": 4}, 0.5, 5.0, 0.01),
    ("gaussian", {"sigma": 2.0}, 0.5, 6.0, 0.06),        # gain exp(-2 pi^2 (sigma f / fps)^2)
    ("savgol", {"window": 15, "order": 2}, 0.5, 6.0, 0.15),
    ("one-euro", {"cutoff": 1.0, "beta": 0.0, "d_cutoff": 1.0}, 0.2, 8.0, 0.15),   # a first-order low-pass
])
def test_low_frequencies_pass_high_ones_are_attenuated(name, params, f_pass, f_stop, stop_gain):
    assert _gain(smooth(_sine(f_pass), FPS, name, **params)) > 0.95
    assert _gain(smooth(_sine(f_stop), FPS, name, **params)) < stop_gain


def test_butterworth_is_zero_phase_and_halves_at_its_cutoff():
    x = _sine(1.0)
    y = butterworth(x, FPS, cutoff=1.0, order=2)
    # forwards + backwards: the squared magnitude, 1/2 at the cutoff, no delay
    assert abs(_gain(y) - 0.5) < 0.02
    assert np.corrcoef(y[90:-90, 0, 0], x[90:-90, 0, 0])[0, 1] > 0.999


def test_gaussian_matches_its_analytic_gain():
    for f in (1.0, 2.0, 4.0):
        expect = np.exp(-2 * np.pi ** 2 * (2.0 * f / FPS) ** 2)
        assert abs(_gain(gaussian(_sine(f), FPS, sigma=2.0)) - expect) < 0.01


def test_savgol_preserves_polynomials_up_to_its_order():
    t = np.linspace(-1, 1, 80)[:, None, None]
    cubic = 0.3 + 2 * t - 1.5 * t ** 2 + 4 * t ** 3
    np.testing.assert_allclose(savgol(cubic * np.ones((1, 4, 3)), FPS, window=11, order=3), cubic * np.ones((1, 4, 3)),
                               atol=1e-9)
    # a lower order does not preserve it (the test above could not pass by doing nothing)
    assert np.abs(savgol(cubic, FPS, window=11, order=1) - cubic).max() > 1e-2


def _step(rng, T=200, noise=0.01):
    x = np.where(np.arange(T) >= 100, 1.0, 0.0)[:, None, None] + rng.normal(0, noise, (T, 1, 1))
    return x


def _lag_and_jitter(y):
    lag = int(np.argmax(y[100:, 0, 0] > 0.9))          # frames until 90 % of the step
    jitter = float(np.std(np.diff(y[20:95, 0, 0])))      # frame-to-frame noise while still
    return lag, jitter


def test_one_euro_trades_lag_for_jitter_and_beta_removes_lag():
    rng = np.random.default_rng(0)
    x = _step(rng)
    lag_raw, jit_raw = _lag_and_jitter(x)
    slow = _lag_and_jitter(one_euro(x, FPS, cutoff=0.5, beta=0.0))
    fast = _lag_and_jitter(one_euro(x, FPS, cutoff=5.0, beta=0.0))
    adaptive = _lag_and_jitter(one_euro(x, FPS, cutoff=0.5, beta=2.0))
    # a low cutoff: little jitter, much lag; a high cutoff the other way round
    assert slow[1] < 0.3 * fast[1] and slow[0] > 3 * fast[0] >= 3
    assert fast[1] < jit_raw
    # speed raises the cutoff: the step comes through almost at once, stillness stays as smooth
    assert adaptive[0] <= 2 < slow[0] and adaptive[1] < 1.5 * slow[1]
    # causal: nothing moves before the step
    assert np.abs(one_euro(x, FPS, cutoff=0.5, beta=2.0)[95:100]).max() < 0.05


@pytest.mark.parametrize("name", [f for f in FILTERS if f != "none"])
def test_missing_samples_are_bridged_and_put_back(name):
    rng = np.random.default_rng(1)
    full = _sine(0.5, T=120, J=4, D=3) + rng.normal(0, 0.01, (120, 4, 3))
    x = full.copy()
    x[40:55, 1] = np.nan               # a gap in one joint
    x[:, 3] = np.nan                   # a joint never seen
    x[0, 2] = np.nan                   # a missing first sample
    y = smooth(x, FPS, name)
    np.testing.assert_array_equal(np.isnan(y), np.isnan(x))
    # the gap neither drags its neighbours to 0 nor spreads: next to it joint 1 is filtered about as
    # without the gap (the bridge is a straight line where the sine bends), the other joints exactly so
    y_full = smooth(full, FPS, name)
    assert np.abs(y[30:40, 1] - y_full[30:40, 1]).max() < 0.05
    assert np.abs(y[5:, 0] - y_full[5:, 0]).max() < 1e-12
    assert np.isfinite(y[:, :3]).sum() == np.isfinite(x[:, :3]).sum()


def test_a_mask_marks_missing_samples_that_stay_as_given():
    x = 2 + _sine(0.5, T=90, J=2, D=2)
    x[30:40, 0] = 0.0                  # a detector's "missing" is (0, 0) with confidence 0
    conf = np.ones((90, 2))
    conf[30:40, 0] = 0.0
    y = gaussian(x, FPS, sigma=2.0, mask=conf)
    assert (y[30:40, 0] == 0).all()
    # without the mask the zeros would be smoothed into the neighbours
    assert np.abs(y[27:30, 0] - x[27:30, 0]).max() < 0.02
    assert np.abs(gaussian(x, FPS, sigma=2.0)[27:30, 0] - x[27:30, 0]).max() > 0.5
    with pytest.raises(InputError, match="mask"):
        gaussian(x, FPS, mask=conf[:10])


def test_fill_missing_interpolates_linearly_and_holds_the_ends():
    x = np.array([np.nan, 1.0, np.nan, np.nan, 4.0, np.nan])[:, None, None]
    np.testing.assert_allclose(fill_missing(x, np.isfinite(x[..., 0]))[:, 0, 0], [1, 1, 2, 3, 4, 4])


@pytest.mark.parametrize("T", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("name", [f for f in FILTERS if f != "none"])
def test_short_sequences_do_not_fail(name, T):
    x = np.random.default_rng(2).normal(size=(T, 3, 2))
    y = smooth(x, FPS, name)
    assert y.shape == x.shape and np.isfinite(y).all()
    if T < 3:
        np.testing.assert_array_equal(y, x)


def test_parameters_are_checked():
    x = _sine(1.0, T=30)
    with pytest.raises(InputError, match="below half the frame rate"):
        butterworth(x, FPS, cutoff=15.0)
    with pytest.raises(InputError, match="odd"):
        savgol(x, FPS, window=8)
    with pytest.raises(InputError, match="order"):
        savgol(x, FPS, window=5, order=5)
    with pytest.raises(InputError, match="takes window, order, not beta"):
        smooth(x, FPS, "savgol", beta=1.0)
    with pytest.raises(InputError, match=r"\(T, J, D\)"):
        gaussian(x[:, 0], FPS)
    with pytest.raises(InputError, match="unknown filter"):
        FilterSpec("kalman")
    with pytest.raises(InputError, match="takes cutoff, order, not sigma"):
        FilterSpec("butterworth", params={"sigma": 2.0})


def test_spec_defaults_are_durations_that_scale_with_the_frame_rate():
    s = FilterSpec("gaussian")
    assert s.resolved(30.0)["sigma"] == pytest.approx(3 * s.resolved(10.0)["sigma"])
    w10, w30 = FilterSpec("savgol").resolved(10.0)["window"], FilterSpec("savgol").resolved(30.0)["window"]
    assert w10 % 2 == w30 % 2 == 1 and w30 > 2 * w10
    assert FilterSpec("savgol", params={"window": 5}).resolved(30.0)["window"] == 5
    assert FilterSpec().resolved(30.0) == {}


def test_2d_filtering_is_independent_of_the_image_resolution():
    rng = np.random.default_rng(3)
    x = 200 + 100 * _sine(1.0, T=90, J=5, D=2) + rng.normal(0, 2, (90, 5, 2))
    x[:, :, 1] += np.arange(5) * 40.0          # a person about 160 px tall
    spec = FilterSpec("one-euro", "2d", {"cutoff": 1.0, "beta": 5.0})
    np.testing.assert_allclose(filter_sequence(3 * x, FPS, spec), 3 * filter_sequence(x, FPS, spec), rtol=1e-9)


def test_filter_lift_acts_before_or_after_the_lift():
    from types import SimpleNamespace

    from monocap.io.keypoints import Keypoints2D
    rng = np.random.default_rng(4)
    W = 100 + rng.normal(0, 3, (40, 17, 2))
    kp = Keypoints2D(W, np.ones((40, 17)), [str(t) for t in range(40)])
    seen = {}

    def lift(k):
        seen["W"] = k.keypoints_2d
        P = np.repeat(k.keypoints_2d[..., :1], 3, -1) / 100
        P[5] = np.nan                           # a frame that was not lifted
        return SimpleNamespace(poses_cam=P, diagnostics={}, refined=False)

    r3 = filter_lift(FilterSpec("gaussian", "3d", {"sigma": 2.0}), FPS, _as_result(lift), kp)
    assert seen["W"] is kp.keypoints_2d and np.isnan(r3.poses_cam[5]).all()
    assert np.nanstd(np.diff(r3.poses_cam[:, 0, 0])) < 0.3 * np.nanstd(np.diff(W[:, 0, 0] / 100))
    assert r3.diagnostics["filter"] == {"name": "gaussian", "on": "3d", "fps": 30.0, "sigma": 2.0}
    r2 = filter_lift(FilterSpec("gaussian", "2d", {"sigma": 2.0}), FPS, _as_result(lift), kp)
    assert np.std(np.diff(seen["W"][:, 0, 0])) < 0.3 * np.std(np.diff(W[:, 0, 0]))
    assert r2.diagnostics["filter"]["on"] == "2d"
    assert filter_lift(None, FPS, _as_result(lift), kp).diagnostics == {}


def _as_result(fn):
    """``fn``'s namespace as a dataclass, which filter_lift replaces fields of."""
    from dataclasses import make_dataclass
    R = make_dataclass("R", ["poses_cam", "diagnostics", "refined"])

    def lift(k):
        r = fn(k)
        return R(r.poses_cam, r.diagnostics, r.refined)
    return lift


def test_defaults_are_the_parameters_bench_refine_chose():
    """monocap.filters.TUNED at 10 Hz is the table of docs/bench_refine.md (training subjects only)."""
    from pathlib import Path
    doc = (Path(__file__).resolve().parents[1] / "docs" / "bench_refine.md").read_text(encoding="utf-8")
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in doc.splitlines()
            if line.startswith("| 3d ") or line.startswith("| 2d ")]
    rows = [r for r in rows if r[1] != "none"]
    assert len(rows) == 12
    for place, name, params, *_ in rows:
        spec = FilterSpec(name, place.split()[0])
        chosen = {k: float(v) for k, v in (p.split() for p in params.split(", "))}
        assert spec.resolved(10.0, refined=place == "3d refined") == pytest.approx(chosen), (place, name)


def _noisy_walkers(noise, seed=0, T=300, J=4):
    """Slow 2D trajectories (px) plus white noise of std ``noise``: (noisy, truth)."""
    t = np.arange(T)[:, None, None] / FPS
    truth = 20 * np.sin(2 * np.pi * 0.3 * t + np.arange(J)[None, :, None] + np.array([0.0, 1.0]))
    return truth + noise * np.random.default_rng(seed).normal(size=truth.shape), truth


def test_gaussian_sure_smooths_white_noise_and_reports_what_is_left():
    from monocap.filters import SURE_SIGMAS, gaussian_sure
    x, truth = _noisy_walkers(3.0)
    y, sigma, left = gaussian_sure(x, 3.0)
    assert sigma.shape == (4,) and set(sigma) <= set(SURE_SIGMAS)
    before, after = float(np.sqrt(((x - truth) ** 2).mean())), float(np.sqrt(((y - truth) ** 2).mean()))
    assert after < 0.6 * before
    # the noise left: white noise through the kernels (their L2 norms), within the bias of the smoothing
    assert left < 3.0 and abs(left - after) < 0.25 * after
    for j, s in enumerate(sigma):
        np.testing.assert_array_equal(y[:, j], gaussian(x[:, j:j + 1], sigma=s)[:, 0])


def test_gaussian_sure_picks_a_width_per_joint():
    """A slow joint is smoothed more than a fast one; a joint whose motion is all fast is left alone."""
    from monocap.filters import gaussian_sure
    t = np.arange(300)[:, None] / FPS
    rng = np.random.default_rng(2)
    x = np.stack([20 * np.sin(2 * np.pi * 0.2 * t) + np.zeros((1, 2)),
                  20 * np.sin(2 * np.pi * 0.8 * t) + np.zeros((1, 2)),
                  60 * np.sin(2 * np.pi * 6.0 * t) + np.zeros((1, 2))], 1) + rng.normal(size=(300, 3, 2))
    _, sigma, left = gaussian_sure(x, 1.0)
    assert sigma[0] > sigma[1] > 0 and sigma[2] == 0.0
    assert left < 1.0


def test_gaussian_sure_leaves_clean_and_short_input_alone_and_keeps_missing_samples():
    from monocap.filters import gaussian_sure
    x, truth = _noisy_walkers(0.0)
    for noise in (0.0, 0.01):
        y, sigma, left = gaussian_sure(x, noise)
        assert not sigma.any() and left == noise and y is not x
        np.testing.assert_array_equal(y, x)
    short = x[:4] + np.random.default_rng(1).normal(size=x[:4].shape)
    assert not gaussian_sure(short, 1.0)[1].any()
    noisy, _ = _noisy_walkers(3.0)
    mask = np.ones(noisy.shape[:2])
    mask[50:60, 1] = 0
    noisy[50:60, 1] = np.nan
    y, sigma, _ = gaussian_sure(noisy, 3.0, mask=mask)
    assert sigma.all() and np.isnan(y[50:60, 1]).all() and np.isfinite(np.delete(y, 1, axis=1)).all()
    # a joint never observed stays as given
    mask[:, 2] = 0
    y, sigma, _ = gaussian_sure(noisy, 3.0, mask=mask)
    assert sigma[2] == 0.0 and np.array_equal(y[:, 2], noisy[:, 2])


def test_gaussian_sure_smooths_nothing_unless_most_joints_look_noisy():
    """Clean 2D whose estimated "noise" is mostly motion: a lone slow joint that passes the gain test is
    left alone (min_share), and smoothed when the share required is lowered."""
    from monocap.filters import gaussian_sure
    t = np.arange(300)[:, None] / FPS
    slow = 20 * np.sin(2 * np.pi * 0.2 * t) + np.zeros((1, 2)) + np.random.default_rng(3).normal(size=(300, 2))
    fast = [60 * np.sin(2 * np.pi * f * t) + np.zeros((1, 2)) for f in (5.0, 6.0, 7.0)]
    x = np.stack([slow] + fast, 1)
    y, sigma, left = gaussian_sure(x, 1.0)
    assert not sigma.any() and left == 1.0
    np.testing.assert_array_equal(y, x)
    _, sigma, left = gaussian_sure(x, 1.0, min_share=0.25)
    assert sigma[0] > 0 and not sigma[1:].any() and left < 1.0


@pytest.mark.parametrize("kw", [dict(noise=-1.0), dict(noise=float("nan")), dict(noise=float("inf")),
                                dict(noise=1.0, min_gain=1.0), dict(noise=1.0, min_gain=-0.1),
                                dict(noise=1.0, min_share=1.5)])
def test_gaussian_sure_refuses_bad_parameters(kw):
    from monocap.filters import gaussian_sure
    with pytest.raises(InputError, match="noise|min_gain|min_share"):
        gaussian_sure(_noisy_walkers(1.0)[0], **kw)
