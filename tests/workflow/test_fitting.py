"""Tests of wetgran.fitting on synthetic shear-rate ladders with known offsets."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from wetgran.reduce.offsets import (
    FLAG_FEW_POINTS,
    FLAG_NO_PLATEAU,
    FLAG_POOR_FIT,
    bootstrap_offsets,
    fit_offset,
)
from wetgran.reduce.scaling import (
    eq6_scaling,
    fit_eps_exponent,
    fit_eq6,
    fit_eq7,
    fit_eq7_free,
)

RATES = np.logspace(-4, -1, 10)


def noisy(
    curve: Callable[[np.ndarray], np.ndarray], seed: int, rel: float = 0.01, rates=RATES
) -> tuple[np.ndarray, np.ndarray]:
    """Curve plus Gaussian noise of 1 % of its largest magnitude; returns (values, errors)."""
    clean = curve(rates)
    err = np.full(rates.size, rel * np.max(np.abs(clean)))
    return clean + err * np.random.default_rng(seed).standard_normal(rates.size), err


def exponential(s0: float, a: float, gamma0: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda r: s0 + a * (1.0 - np.exp(-r / gamma0))


def power_law(s0: float, a: float, b: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda r: s0 + a * r**b


@pytest.mark.parametrize(
    ("s0", "a", "gamma0"), [(2.0, 3.0, 1e-2), (-1.0, -0.5, 3e-3), (0.5, 2.0, 1e-3)]
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exponential_offset_recovered(s0: float, a: float, gamma0: float, seed: int) -> None:
    values, err = noisy(exponential(s0, a, gamma0), seed)
    fit = fit_offset(RATES, values, err)
    assert fit.model == "exponential"
    assert abs(fit.offset - s0) < 3.0 * fit.offset_err
    assert abs(fit.params["gamma0"] - gamma0) < 3.0 * fit.param_errors["gamma0"]
    assert FLAG_NO_PLATEAU not in fit.flags and FLAG_FEW_POINTS not in fit.flags


@pytest.mark.parametrize(("s0", "a", "b"), [(2.0, 5.0, 0.5), (2.0, 50.0, 1.5), (-3.0, -4.0, 0.3)])
@pytest.mark.parametrize("seed", [0, 1])
def test_power_law_offset_recovered(s0: float, a: float, b: float, seed: int) -> None:
    values, err = noisy(power_law(s0, a, b), seed)
    fit = fit_offset(RATES, values, err)
    assert fit.model == "power_law"
    assert abs(fit.offset - s0) < 3.0 * fit.offset_err
    assert abs(fit.params["b"] - b) < 3.0 * fit.param_errors["b"]
    assert abs(fit.params["A"] - a) < 3.0 * fit.param_errors["A"]  # rate units restored
    assert not fit.flags


def test_offset_pulls_have_unit_width() -> None:
    """(offset - truth) / offset_err over 40 seeds has std 1 (tolerance +-0.35, ~3 sigma)."""
    pulls = []
    for seed in range(40):
        values, err = noisy(exponential(2.0, 3.0, 1e-2), 100 + seed)
        fit = fit_offset(RATES, values, err)
        pulls.append((fit.offset - 2.0) / fit.offset_err)
    assert 0.65 < np.std(pulls) < 1.35
    assert abs(np.mean(pulls)) < 3.0 / math.sqrt(40)


def test_constant_model_is_the_weighted_mean() -> None:
    values, err = noisy(lambda r: np.full_like(r, 1.5), seed=3)
    err = err * np.linspace(1.0, 2.0, err.size)
    fit = fit_offset(RATES, values, err, models=["constant"])
    weights = err**-2
    assert fit.offset == pytest.approx(np.sum(weights * values) / np.sum(weights))
    assert fit.offset_err == pytest.approx(1.0 / math.sqrt(np.sum(weights)))
    assert fit.approach_fraction == 0.0


def test_flat_data_select_the_plateau() -> None:
    """AICc prefers the constant for flat data: Delta AICc = 7.5 for n = 10, so the
    three-parameter models win only by chance (~5 %); require >= 16 of 20 seeds."""
    fits = [fit_offset(RATES, *noisy(lambda r: np.full_like(r, 1.5), seed=s)) for s in range(20)]
    assert sum(f.model == "constant" for f in fits) >= 16
    assert sum(FLAG_NO_PLATEAU in f.flags for f in fits) <= 2
    for f in fits:
        if f.model == "constant":
            assert abs(f.offset - 1.5) < 4.0 * f.offset_err


def test_model_choice_is_smallest_aicc() -> None:
    values, err = noisy(exponential(2.0, 3.0, 1e-2), seed=4)
    fit = fit_offset(RATES, values, err)
    converged = {k: m for k, m in fit.all_models.items() if m.converged}
    assert set(fit.all_models) == {"constant", "exponential", "power_law"}
    assert fit.model == min(converged, key=lambda k: converged[k].aicc)
    k, n = 3, RATES.size
    assert fit.aicc == pytest.approx(fit.chi2 + 2 * k + 2 * k * (k + 1) / (n - k - 1))
    np.testing.assert_allclose(fit.evaluate(RATES), values, atol=4 * err[0])


@pytest.mark.parametrize(
    "curve",
    [
        pytest.param(lambda r: np.log(r / 1e-6), id="logarithmic"),
        pytest.param(lambda r: (r / 1e-1) ** -0.5, id="steep_growth"),
        pytest.param(lambda r: 3.0 + (r / 1e-1) ** -0.2, id="weak_divergence"),
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_no_plateau_flagged_for_divergent_data(curve: Callable, seed: int) -> None:
    values, err = noisy(curve, seed)
    fit = fit_offset(RATES, values, err)
    assert FLAG_NO_PLATEAU in fit.flags


def test_no_plateau_when_approach_lies_below_the_data() -> None:
    """Power law with b = 0.05: less than 30 % of the approach happens within the data."""
    values, err = noisy(power_law(1.0, 4.0, 0.05), seed=0, rel=0.001)
    fit = fit_offset(RATES, values, err, models=["power_law"])
    assert fit.approach_fraction > 0.5
    assert FLAG_NO_PLATEAU in fit.flags


def test_poor_fit_flagged_for_underestimated_errors() -> None:
    values, err = noisy(exponential(2.0, 3.0, 1e-2), seed=5, rel=0.05)
    fit = fit_offset(RATES, values, err / 10.0)
    assert FLAG_POOR_FIT in fit.flags
    assert fit.p_value < 1e-3 and fit.reduced_chi2 > 5


@pytest.mark.parametrize("n", [2, 3, 4])
def test_linear_fallback_for_few_points(n: int) -> None:
    """Exact weighted least squares for a line: var(S0) = s^2 sum x^2 / (n sum x^2 - (sum x)^2)."""
    rates = np.array([0.01, 0.02, 0.04, 0.08])[:n]
    err = np.full(n, 0.05)
    fit = fit_offset(rates, 1.0 + 20.0 * rates, err)
    assert fit.model == "linear" and set(fit.all_models) == {"linear"}
    assert fit.offset == pytest.approx(1.0, rel=1e-8)
    assert fit.params["A"] == pytest.approx(20.0, rel=1e-8)
    sx, sxx = rates.sum(), (rates**2).sum()
    assert fit.offset_err == pytest.approx(0.05 * math.sqrt(sxx / (n * sxx - sx**2)), rel=1e-6)
    assert (FLAG_FEW_POINTS in fit.flags) == (n < 4)


def test_decreasing_rates_are_sorted() -> None:
    values, err = noisy(exponential(2.0, 3.0, 1e-2), seed=6)
    up = fit_offset(RATES, values, err)
    down = fit_offset(RATES[::-1], values[::-1], err[::-1])
    assert down.offset == pytest.approx(up.offset, rel=1e-9)
    assert down.offset_err == pytest.approx(up.offset_err, rel=1e-6)


@pytest.mark.parametrize(
    ("rates", "values", "errors", "kwargs", "match"),
    [
        ([1e-3, 3e-3, 2e-3, 4e-3, 5e-3], np.ones(5), np.ones(5), {}, "rates must be strictly"),
        ([1e-3, 1e-3, 2e-3, 4e-3, 5e-3], np.ones(5), np.ones(5), {}, "rates must be strictly"),
        ([-1e-3, 1e-3, 2e-3, 4e-3, 5e-3], np.ones(5), np.ones(5), {}, "rates must be positive"),
        ([1e-3], [1.0], [1.0], {}, "rates must hold at least 2"),
        ([1e-3, 2e-3, 3e-3], [1.0, 2.0], [1.0, 1.0, 1.0], {}, "same length"),
        ([1e-3, 2e-3, 3e-3], [1.0, np.nan, 2.0], [1.0, 1.0, 1.0], {}, "values contains NaN"),
        ([1e-3, 2e-3, 3e-3], [1.0, 1.0, 2.0], [1.0, 0.0, 1.0], {}, "errors must be positive"),
        (RATES, np.ones(10), np.ones(10), {"models": ["spline"]}, "models must be"),
    ],
)
def test_fit_offset_rejects_bad_input(
    rates: list, values: list, errors: list, kwargs: dict, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        fit_offset(rates, values, errors, **kwargs)


def test_bootstrap_over_seeds_known_answer() -> None:
    """Seeds differ by pure offsets c_i: the fit of the mean is S0 + mean(c) exactly, and the
    bootstrap error is std(c, ddof=0) / sqrt(n_seeds) (tolerance 15 %, n_boot = 200)."""
    rates = np.logspace(-4, -1, 8)
    shifts = np.random.default_rng(0).normal(0.0, 0.1, size=8)
    samples = exponential(2.0, 3.0, 1e-2)(rates)[np.newaxis, :] + shifts[:, np.newaxis]
    offset, err = bootstrap_offsets(rates, samples, n_boot=200, rng=1, models=["exponential"])
    assert offset == pytest.approx(2.0 + shifts.mean(), abs=1e-6)
    assert err == pytest.approx(np.std(shifts) / math.sqrt(8), rel=0.15)


def test_parametric_bootstrap_for_one_seed_matches_fit_error() -> None:
    rates = np.logspace(-4, -1, 8)
    values, err = noisy(exponential(2.0, 3.0, 1e-2), seed=7, rates=rates)
    fit = fit_offset(rates, values, err)
    offset, boot_err = bootstrap_offsets(rates, values[np.newaxis, :], err, n_boot=200, rng=2)
    assert offset == pytest.approx(fit.offset, rel=1e-12)
    assert boot_err == pytest.approx(fit.offset_err, rel=0.2)


def test_bootstrap_is_reproducible() -> None:
    rates = np.logspace(-4, -1, 6)
    values, err = noisy(exponential(2.0, 3.0, 1e-2), seed=8, rates=rates)
    first = bootstrap_offsets(rates, values, err, n_boot=30, rng=np.random.default_rng(5))
    second = bootstrap_offsets(rates, values, err, n_boot=30, rng=np.random.default_rng(5))
    other = bootstrap_offsets(rates, values, err, n_boot=30, rng=np.random.default_rng(6))
    assert first == second
    assert first[1] != other[1]


@pytest.mark.parametrize(
    ("samples", "errors", "kwargs", "match"),
    [
        (np.ones((1, 6)), None, {}, "errors is required"),
        (np.ones((3, 5)), None, {}, "samples_per_seed must have shape"),
        (np.ones((1, 6)), np.ones(5), {}, "errors must have the shape"),
        (np.ones((2, 6)), None, {"n_boot": 1}, "n_boot"),
    ],
)
def test_bootstrap_rejects_bad_input(
    samples: np.ndarray, errors: np.ndarray | None, kwargs: dict, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        bootstrap_offsets(np.logspace(-4, -1, 6), samples, errors, **kwargs)


# ---------------------------------------------------------------------- phase diagram


def test_eq6_scaling_hand_value() -> None:
    """At phi = phi_rcp / 2 the ratio phi / (phi_rcp - phi) is 1, so f = phi^2."""
    assert eq6_scaling(0.42) == pytest.approx(0.42**2)
    assert eq6_scaling(0.3, phi_rcp=0.6) == pytest.approx(0.09)
    np.testing.assert_allclose(eq6_scaling([0.42, 0.63]), [0.1764, 3 ** (2 / 3) * 0.63**2])


@pytest.mark.parametrize("phi", [0.0, 0.84, 0.9, -0.1, np.nan])
def test_eq6_scaling_rejects_phi_outside_range(phi: float) -> None:
    with pytest.raises(ValueError, match="phi must lie in the open interval"):
        eq6_scaling(phi)


PHI = np.repeat([0.6, 0.7, 0.8], 3)
EPS = np.tile([0.01, 0.05, 0.1], 3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_eq6_recovers_prefactor(seed: int) -> None:
    phi = np.linspace(0.55, 0.82, 8)
    clean = 1.7 * eq6_scaling(phi)
    err = 0.05 * clean
    fit = fit_eq6(phi, clean + err * np.random.default_rng(seed).standard_normal(phi.size), err)
    assert abs(fit.prefactor - 1.7) < 3.0 * fit.prefactor_err
    assert fit.dof == 7 and fit.model == "eq6"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_eq7_recovers_b(seed: int) -> None:
    clean = 9.1 * np.sqrt(EPS) * eq6_scaling(PHI)
    err = 0.05 * clean
    noisy_y = clean + err * np.random.default_rng(seed).standard_normal(PHI.size)
    fit = fit_eq7(PHI, EPS, noisy_y, err)
    assert abs(fit.prefactor - 9.1) < 3.0 * fit.prefactor_err
    assert fit.p_value > 1e-3


def test_fit_eq7_exact_and_error() -> None:
    """Noise-free data: B exact, chi2 = 0; err(B) = 1 / sqrt(sum f^2 / err^2)."""
    basis = np.sqrt(EPS) * eq6_scaling(PHI)
    err = np.full(PHI.size, 0.1)
    fit = fit_eq7(PHI, EPS, 9.1 * basis, err)
    assert fit.prefactor == pytest.approx(9.1, rel=1e-12)
    assert fit.chi2 == pytest.approx(0.0, abs=1e-18)
    assert fit.prefactor_err == pytest.approx(0.1 / np.sqrt(np.sum(basis**2)), rel=1e-12)


@pytest.mark.parametrize(("exponent", "consistent"), [(0.5, True), (0.3, False)])
def test_fit_eps_exponent(exponent: float, consistent: bool) -> None:
    eps = np.array([0.005, 0.01, 0.02, 0.05, 0.1, 0.2])
    clean = 3.0 * eps**exponent
    err = 0.02 * clean
    y = clean + err * np.random.default_rng(3).standard_normal(eps.size)
    fit = fit_eps_exponent(eps, y, err)
    assert abs(fit.params["exponent"] - exponent) < 3.0 * fit.param_errors["exponent"]
    assert (abs(fit.z_score("exponent", 0.5)) < 3.0) == consistent


@pytest.mark.parametrize(
    ("func", "args", "match"),
    [
        (fit_eq6, ([0.6, 0.9], [1.0, 2.0], [0.1, 0.1]), "phi must lie"),
        (fit_eq6, ([0.6, 0.7], [1.0, 2.0], [0.1, 0.0]), "err must be positive"),
        (fit_eq6, ([0.6, 0.7], [1.0], [0.1, 0.1]), "sigma_y must be 1-D with 2"),
        (fit_eq7, ([0.6, 0.7], [0.01, -0.1], [1.0, 2.0], [0.1, 0.1]), "eps must be positive"),
        (fit_eps_exponent, ([0.01, 0.01, 0.1], [1.0, 1.0, 2.0], [0.1] * 3), "3 distinct"),
        (fit_eps_exponent, ([0.01, 0.02, 0.1], [1.0, -1.0, 2.0], [0.1] * 3), "sigma_y must be"),
    ],
)
def test_scaling_fits_reject_bad_input(func: Callable, args: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        func(*args)


# --------------------------------------------------------------- Eq. 7, free exponents

GRID_PHI, GRID_EPS = (a.ravel() for a in np.meshgrid(
    [0.54, 0.58, 0.62, 0.66, 0.70, 0.74, 0.78, 0.80, 0.82], [0.01, 0.05, 0.1]))
TRUE = {"prefactor": 0.25, "eps_exponent": 0.45, "phi_exponent": 0.7, "phi_rcp": 0.86}


def eq7_general(phi: np.ndarray, eps: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Eq. 7 with free exponents, written out independently of wetgran."""
    return (p["prefactor"] * eps ** p["eps_exponent"]
            * (phi / (p["phi_rcp"] - phi)) ** p["phi_exponent"] * phi**2)


def synthetic(seed: int, rel: float = 0.03, noise: float = 1.0,
              true: dict[str, float] = TRUE) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 7 at the sweep's 27 points; errors ``rel`` of the value, noise ``noise`` times that."""
    clean = eq7_general(GRID_PHI, GRID_EPS, true)
    err = rel * clean
    return clean + noise * err * np.random.default_rng(seed).standard_normal(clean.size), err


@pytest.mark.parametrize("free_rcp", [False, True])
def test_fit_eq7_free_exact(free_rcp: bool) -> None:
    y, err = synthetic(0, noise=0.0)
    fit = fit_eq7_free(GRID_PHI, GRID_EPS, y, err, phi_rcp=0.84 if free_rcp else 0.86,
                       free_phi_rcp=free_rcp)
    assert fit.model == ("eq7_free_rcp" if free_rcp else "eq7_free")
    assert fit.dof == 27 - (4 if free_rcp else 3)
    for name, value in fit.params.items():
        assert value == pytest.approx(TRUE[name], rel=1e-5)
    assert fit.chi2 < 1e-8 and fit.error_scale == 1.0
    assert fit.correlation["prefactor"]["prefactor"] == pytest.approx(1.0)


@pytest.mark.parametrize("free_rcp", [False, True])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fit_eq7_free_recovers_parameters(free_rcp: bool, seed: int) -> None:
    y, err = synthetic(seed)
    fit = fit_eq7_free(GRID_PHI, GRID_EPS, y, err, phi_rcp=0.86, free_phi_rcp=free_rcp)
    for name, value in fit.params.items():
        assert abs(value - TRUE[name]) < 3.5 * fit.param_errors[name], name
    assert 0.2 < fit.reduced_chi2 < 2.5  # chi2/dof of 23..24 dof: 5 sigma range


@pytest.mark.parametrize("free_rcp", [False, True])
def test_fit_eq7_free_errors_are_calibrated(free_rcp: bool) -> None:
    """Over 120 noise realisations the pulls (fit - true)/error have unit spread."""
    pulls: dict[str, list[float]] = {}
    for seed in range(120):
        y, err = synthetic(100 + seed)
        fit = fit_eq7_free(GRID_PHI, GRID_EPS, y, err, phi_rcp=0.86, free_phi_rcp=free_rcp)
        for name, value in fit.params.items():
            pulls.setdefault(name, []).append((value - TRUE[name]) / fit.param_errors[name])
    for name, values in pulls.items():
        # the standard deviation of 120 unit normals is 1 +- 0.065; nonlinearity allowed
        assert 0.8 < np.std(values) < 1.25, name
        assert abs(np.mean(values)) < 0.35, name


def test_fit_eq7_free_scales_errors_only_up() -> None:
    y, err = synthetic(7, noise=3.0)  # errors understated three-fold
    fit = fit_eq7_free(GRID_PHI, GRID_EPS, y, err, phi_rcp=0.86)
    assert fit.error_scale == pytest.approx(math.sqrt(fit.chi2 / fit.dof))
    assert 2.0 < fit.error_scale < 4.0
    for name in fit.params:
        assert fit.scaled_error(name) == pytest.approx(fit.param_errors[name] * fit.error_scale)
        assert abs(fit.params[name] - TRUE[name]) < 3.5 * fit.scaled_error(name)
    y, err = synthetic(7, noise=0.3)  # errors overstated: never shrunk
    fit = fit_eq7_free(GRID_PHI, GRID_EPS, y, err, phi_rcp=0.86)
    assert fit.reduced_chi2 < 1.0 and fit.error_scale == 1.0
    assert fit.scaled_error("eps_exponent") == fit.param_errors["eps_exponent"]


def test_fit_eq7_free_paper_exponents_give_fit_eq7() -> None:
    """With the paper's exponents in the data, the free fit finds them and fit_eq7's B."""
    paper = {"prefactor": 9.1, "eps_exponent": 0.5, "phi_exponent": 2.0 / 3.0, "phi_rcp": 0.84}
    y, err = synthetic(0, noise=0.0, true=paper)
    free = fit_eq7_free(GRID_PHI, GRID_EPS, y, err)
    fixed = fit_eq7(GRID_PHI, GRID_EPS, y, err)
    assert free.params["prefactor"] == pytest.approx(fixed.prefactor, rel=1e-6)
    assert free.params["eps_exponent"] == pytest.approx(0.5, abs=1e-6)
    assert free.params["phi_exponent"] == pytest.approx(2.0 / 3.0, abs=1e-6)


@pytest.mark.parametrize(
    ("phi", "eps", "sigma", "err", "kwargs", "match"),
    [([0.7, 0.8, 0.85, 0.6, 0.7], [0.01, 0.01, 0.05, 0.05, 0.1], [1, 1, 1, 1, 1],
      [0.1] * 5, {}, r"phi must lie in the open interval \(0, phi_rcp=0.84\)"),
     ([0.7, 0.8, 0.7, 0.8, 0.6], [0.01] * 5, [1, 2, 1, 2, 1], [0.1] * 5, {},
      r"needs at least 2 distinct phi and 2 distinct eps, got 3 and 1"),
     ([0.7, 0.8, 0.7, 0.8, 0.7], [0.01, 0.01, 0.1, 0.1, 0.05], [1, 2, 1, 2, 1], [0.1] * 5,
      {"free_phi_rcp": True}, r"needs at least 3 distinct phi"),
     ([0.7, 0.8, 0.7], [0.01, 0.01, 0.1], [1, 2, 1], [0.1] * 3,
      {"free_phi_rcp": False}, r"needs at least 4 points with a yield stress, got 3"),
     ([0.7, 0.8, 0.7, 0.8, 0.6], [0.01, 0.01, 0.1, 0.1, 0.05], [1, -2, 1, 2, 1], [0.1] * 5,
      {}, "sigma_y must be positive"),
     ([0.7, 0.8, 0.7, 0.8, 0.6], [0.01, 0.01, 0.1, 0.1, 0.05], [1, 2, 1, 2, 1],
      [0.1, 0.1, 0, 0.1, 0.1], {}, "err must be positive"),
     ([0.7, 0.8, 0.7, 0.8, 0.6], [0.01, 0.01, 0.1, 0.1], [1, 2, 1, 2, 1], [0.1] * 5, {},
      r"eps must be 1-D with 5 entries"),
     ([0.7, 0.8, 0.7, 0.8, 0.6], [0.01, 0.01, 0.1, 0.1, 0.05], [1, 2, 1, 2, 1], [0.1] * 5,
      {"phi_rcp": 1.5, "free_phi_rcp": True}, r"phi_rcp must lie in \(0, 1\]")],
)
def test_fit_eq7_free_rejects_bad_input(phi: list[float], eps: list[float], sigma: list[float],
                                        err: list[float], kwargs: dict[str, object],
                                        match: str) -> None:
    with pytest.raises(ValueError, match=match):
        fit_eq7_free(phi, eps, sigma, err, **kwargs)


def test_bootstrap_offset_uses_the_floored_weights() -> None:
    """Regression: two real seeds (standard ladder, L = 10, Verlet dt 5e-4).

    Weighted by the bare scatter of two seeds, which is accidentally tiny at
    some rates, the power-law fit ran away to S_xx(0) = -1.26 and
    S_xy(0) = +0.53 (wrong sign), sigma_y = 1.61.  With the floored errors of
    the measurement's own fit, the offsets lie within the data and equal that
    fit.
    """
    from wetgran.reduce.stress import seed_average

    rates = np.array([0.05, 0.0286, 0.0164, 0.00935, 0.00535, 0.00306, 0.00175, 0.001])
    sxx = np.array([[0.3786333, 0.1500484, 0.1492683, 0.1188864, 0.1241024, 0.1178204,
                     0.1224473, 0.1059577],
                    [0.5125363, 0.1855581, 0.172084, 0.1309669, 0.1516352, 0.1259678,
                     0.1273266, 0.1098369]])
    sxx_err = np.array([[0.0341138, 0.0129439, 0.0102612, 0.0100478, 0.0117303, 0.0124563,
                         0.0110538, 0.0068487],
                        [0.0632454, 0.0157861, 0.0145704, 0.0142357, 0.0135347, 0.011884,
                         0.0087263, 0.0082375]])
    sxy = np.array([[-0.1019176, -0.0532828, -0.0563507, -0.0469411, -0.049512, -0.0450691,
                     -0.0444809, -0.0398427],
                    [-0.130147, -0.06418, -0.0570488, -0.0532424, -0.0543717, -0.047302,
                     -0.0440505, -0.0405003]])
    sxy_err = np.array([[0.007217, 0.0050559, 0.0028951, 0.0023384, 0.0021926, 0.0017287,
                         0.001651, 0.001199],
                        [0.0120983, 0.0037295, 0.0027857, 0.0028608, 0.0028342, 0.0018693,
                         0.0016228, 0.0014606]])
    for values, errors in ((sxx, sxx_err), (sxy, sxy_err)):
        mean, err = seed_average(values, errors, floor=True)
        direct = fit_offset(rates, mean, err, models=["power_law"])
        value, _ = bootstrap_offsets(rates, values, errors, n_boot=100,
                                     rng=np.random.default_rng(1), models=["power_law"])
        assert value == pytest.approx(direct.offset, rel=1e-9)
        # within one span of the data (the runaway was 5-10 spans away)
        assert values.min() - np.ptp(values) < value < values.max() + np.ptp(values)
    assert value < 0  # S_xy resists the shear
