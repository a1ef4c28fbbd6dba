"""Tests of wetgran.analysis on synthetic series with known statistics."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
from scipy.signal import lfilter

from wetgran.analyse.timeseries import (
    MIN_SAMPLES,
    StationaryAverages,
    block_average,
    detect_transient,
    integrated_autocorrelation_time,
)


def ar1(a: float, n: int, rng: np.random.Generator, sigma: float = 1.0) -> np.ndarray:
    """Stationary AR(1) series x_t = a x_{t-1} + e_t with marginal standard deviation sigma."""
    noise = rng.normal(0.0, sigma * math.sqrt(1.0 - a * a), n)
    x0 = rng.normal(0.0, sigma)  # start in the stationary distribution
    x, _ = lfilter([1.0], [1.0, -a], noise, zi=[a * x0])
    return x


def ar1_tau(a: float) -> float:
    """tau_int = 1 + 2 sum_t a^t = (1 + a) / (1 - a)."""
    return (1.0 + a) / (1.0 - a)


def ar1_exact_sem(a: float, n: int, sigma: float = 1.0) -> float:
    """Exact standard error of the mean of n AR(1) samples."""
    lags = np.arange(1, n)
    return sigma * math.sqrt((1.0 + 2.0 * np.sum((1.0 - lags / n) * a**lags)) / n)


@pytest.mark.parametrize("a", [0.0, 0.5, 0.9])
@pytest.mark.parametrize("seed", [11, 12])
def test_blocking_error_matches_analytic_ar1(a: float, seed: int) -> None:
    """The blocking error agrees with the exact AR(1) value within 4 of its own errors.

    ``error_err = error / sqrt(2 (n_blocks - 1))`` is the statistical uncertainty of the
    blocking estimate; the systematic bias at the chosen block size is O(tau / B) << 1.
    """
    n = 2**16
    x = ar1(a, n, np.random.default_rng(seed))
    res = block_average(x)
    exact = ar1_exact_sem(a, n)
    assert res.converged
    assert res.n_samples == n
    assert res.mean == pytest.approx(np.mean(x))
    assert abs(res.error - exact) < 4.0 * res.error_err
    # tau_B = N error^2 / var: twice the relative uncertainty of the error
    rel_tol = 8.0 * res.error_err / res.error
    assert res.statistical_inefficiency == pytest.approx(ar1_tau(a), rel=rel_tol)
    assert res.n_eff == pytest.approx(n / res.statistical_inefficiency)


@pytest.mark.parametrize("a", [0.0, 0.5, 0.9])
def test_sokal_tau_matches_analytic_ar1(a: float) -> None:
    """Sokal's estimate within 4 x its relative error sqrt(2 (2M + 1) / N), M ~ 5 tau."""
    n = 2**16
    x = ar1(a, n, np.random.default_rng(5))
    tau = ar1_tau(a)
    rel_err = math.sqrt(2.0 * (2.0 * 5.0 * tau + 1.0) / n)
    assert integrated_autocorrelation_time(x) == pytest.approx(tau, rel=4.0 * rel_err)


def test_constant_series() -> None:
    x = np.full(100, 3.0)
    res = block_average(x)
    assert (res.mean, res.error, res.converged) == (3.0, 0.0, True)
    assert integrated_autocorrelation_time(x) == 1.0
    assert detect_transient(x) == 0


def test_short_correlated_series_is_not_converged() -> None:
    """tau ~ 200 >> N / min_blocks: no plateau; the largest error is returned."""
    x = ar1(0.99, 256, np.random.default_rng(3))
    res = block_average(x)
    assert not res.converged
    assert res.n_blocks >= 16
    assert res.error < ar1_exact_sem(0.99, 256)  # a lower bound, as documented


@pytest.mark.parametrize("a", [0.0, 0.5, 0.8])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exponential_transient_is_detected_near_its_end(a: float, seed: int) -> None:
    """x = 3 + 10 exp(-t / 100) + noise (unit variance).

    The transient sinks below the noise level at t* = 100 ln 10 ~ 230; the detected start
    must lie in [0.7 t*, t* + 2 * 100] and the retained mean must be unbiased (4 errors).
    """
    n, relax, amp = 4000, 100.0, 10.0
    rng = np.random.default_rng(seed)
    x = 3.0 + amp * np.exp(-np.arange(n) / relax) + ar1(a, n, rng)
    start = detect_transient(x)
    t_end = relax * math.log(amp)
    assert 0.7 * t_end <= start <= t_end + 2.0 * relax
    tail = block_average(x[start:])
    assert abs(tail.mean - 3.0) < 4.0 * tail.error


def test_stationary_series_keeps_almost_everything() -> None:
    starts = [detect_transient(np.random.default_rng(s).normal(size=4000)) for s in range(20)]
    assert max(starts) <= 0.05 * 4000


@pytest.mark.parametrize("max_fraction", [0.5, 0.3, 0.1, 0.0])
def test_detect_transient_never_discards_more_than_max_fraction(max_fraction: float) -> None:
    """A drift over the whole run pushes MSER to the largest allowed truncation."""
    n = 2000
    x = np.linspace(0.0, 20.0, n) + np.random.default_rng(4).normal(size=n)
    start = detect_transient(x, max_fraction=max_fraction)
    assert start <= max_fraction * n
    assert start >= max_fraction * n - 5 - 1  # at the cap (within one MSER-5 batch)


def test_detect_transient_keeps_min_samples() -> None:
    x = np.linspace(0.0, 10.0, 40)
    assert len(x) - detect_transient(x, max_fraction=0.9) >= MIN_SAMPLES


@pytest.mark.parametrize(
    ("func", "x", "kwargs", "match"),
    [
        (block_average, np.zeros(MIN_SAMPLES - 1), {}, "too short"),
        (block_average, np.r_[np.zeros(40), np.nan], {}, "NaN"),
        (block_average, np.zeros((40, 2)), {}, "1-D"),
        (block_average, np.zeros(64), {"min_blocks": 1}, "min_blocks"),
        (detect_transient, np.zeros(10), {}, "too short"),
        (detect_transient, np.zeros(64), {"max_fraction": 1.0}, "max_fraction"),
        (detect_transient, np.zeros(64), {"batch_size": 0}, "batch_size"),
        (integrated_autocorrelation_time, np.r_[np.inf, np.zeros(40)], {}, "infinite"),
        (integrated_autocorrelation_time, np.zeros(64), {"c": 0.0}, "c must be positive"),
    ],
)
def test_invalid_input_raises(
    func: Callable[..., object], x: np.ndarray, kwargs: dict, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        func(x, **kwargs)


def _ladder_point(n: int = 4000, seed: int = 7) -> dict[str, np.ndarray]:
    """Sxx and Syy relax on different time scales, Sxy is stationary; T_G relaxes slowest."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    return {
        "Sxx": -2.0 + 8.0 * np.exp(-t / 50.0) + ar1(0.5, n, rng, 0.1) * 10,
        "Syy": -1.5 + 8.0 * np.exp(-t / 150.0) + ar1(0.5, n, rng, 0.1) * 10,
        "Sxy": 0.3 + ar1(0.5, n, rng),
        "T_G": 1e-3 + 8.0 * np.exp(-t / 400.0) + ar1(0.9, n, rng),
        "bridges_per_particle": 2.0 + ar1(0.2, n, rng, 0.05),
    }


def test_stationary_averages_share_latest_stress_window() -> None:
    series = _ladder_point()
    dt = 0.5
    res = StationaryAverages(series, dt=dt).run()
    starts = {k: detect_transient(v) for k, v in series.items()}
    assert res.start_index == max(starts["Sxx"], starts["Syy"], starts["Sxy"])
    assert res.start_index == starts["Syy"]  # the slowest stress component sets the window
    assert starts["T_G"] > res.start_index  # T_G does not, by default
    assert res.n_samples == 4000 - res.start_index
    assert res.t_start == res.start_index * dt
    for name, x in series.items():
        window = x[res.start_index :]
        blocks = block_average(window)
        assert res[name].mean == pytest.approx(window.mean())
        assert res[name].error == pytest.approx(blocks.error)
        assert res[name].tau_int == pytest.approx(dt * integrated_autocorrelation_time(window))
        assert res[name].start_index == starts[name]
    assert res.names == tuple(series)


def test_stationary_averages_transient_keys() -> None:
    series = _ladder_point()
    res = StationaryAverages(series, dt=1.0, transient_keys=["T_G"]).run()
    assert res.start_index == detect_transient(series["T_G"])
    no_stress = {"T_G": series["T_G"], "bridges_per_particle": series["bridges_per_particle"]}
    res2 = StationaryAverages(no_stress, dt=1.0).run()
    assert res2.start_index == max(detect_transient(v) for v in no_stress.values())


def test_stationary_result_to_dict_and_immutability() -> None:
    ana = StationaryAverages(_ladder_point(), dt=0.25)
    assert ana.results is None
    res = ana.run()
    assert ana.results is res
    d = res.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert type(d["start_index"]) is int and type(d["Sxy_mean"]) is float
    assert d["Sxy_err"] == res["Sxy"].error and d["T_G_tau"] == res["T_G"].tau_int
    assert {f"Syy_{k}" for k in ("mean", "err", "tau", "n_eff")} <= set(d)
    with pytest.raises(FrozenInstanceError):
        res.start_index = 0  # type: ignore[misc]
    with pytest.raises(TypeError):
        res.stats["Sxx"] = res.stats["Sxy"]  # type: ignore[index]


def test_stationary_averages_recover_known_means() -> None:
    """Means of the stationary parts agree with the true values within 4 errors."""
    res = StationaryAverages(_ladder_point(n=8000, seed=9), dt=1.0).run()
    truth = {"Sxx": -2.0, "Syy": -1.5, "Sxy": 0.3, "bridges_per_particle": 2.0}
    for name, value in truth.items():
        assert abs(res[name].mean - value) < 4.0 * res[name].error


@pytest.mark.parametrize(
    ("series", "dt", "kwargs", "match"),
    [
        ({"Sxx": np.zeros(100), "Syy": np.zeros(99)}, 1.0, {}, "mismatched lengths"),
        ({"Sxx": np.r_[np.zeros(99), np.nan]}, 1.0, {}, r"series\['Sxx'\] contains"),
        ({"Sxx": np.zeros(10)}, 1.0, {}, r"series\['Sxx'\] is too short"),
        ({}, 1.0, {}, "at least one"),
        ({"Sxx": np.zeros(100)}, 0.0, {}, "dt must be"),
        ({"Sxx": np.zeros(100)}, 1.0, {"transient_keys": ["Syy"]}, "transient_keys"),
    ],
)
def test_stationary_averages_invalid_input(
    series: dict, dt: float, kwargs: dict, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        StationaryAverages(series, dt, **kwargs)


def test_drift_z_detects_a_drifting_window() -> None:
    from wetgran.analyse.ladder import DRIFT_LIMIT, drift_z

    rng = np.random.default_rng(11)
    noise = rng.normal(0.0, 1.0, 4000)
    assert drift_z(noise) < DRIFT_LIMIT
    assert drift_z(noise + np.linspace(0.0, 2.0, 4000)) > DRIFT_LIMIT


@pytest.mark.parametrize("n", [2, 40, 63])
def test_drift_z_of_a_window_too_short_to_halve_is_nan(n: int) -> None:
    """A fast rung can leave fewer than 2 x MIN_SAMPLES samples in its stationary
    window: its drift is unknown (NaN, which no limit flags), not an error that loses
    the runs of the measurement."""
    from wetgran.analyse.ladder import DRIFT_LIMIT, drift_z

    z = drift_z(np.linspace(0.0, 5.0, n))
    assert np.isnan(z) and not z > DRIFT_LIMIT
    assert drift_z(np.linspace(0.0, 5.0, 64)) > DRIFT_LIMIT
