"""Tests of wetgran.stress: Eqs. 1 and 2, error propagation and seed averages."""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from wetgran.reduce.stress import (
    COMPONENTS,
    COMPONENTS_3D,
    YieldStress,
    principal_stresses,
    principal_stresses_3d,
    seed_average,
    von_mises,
    von_mises_3d,
    von_mises_from_components,
    yield_stress,
    yield_stress_3d,
)

SQRT3 = math.sqrt(3.0)


@pytest.mark.parametrize(
    ("sxx", "syy", "sxy", "sigma1", "sigma2", "sigma_y"),
    [
        (2.0, 0.0, 0.0, 2.0, 0.0, 2.0),  # uniaxial tension
        (-2.0, 0.0, 0.0, 0.0, -2.0, 2.0),  # uniaxial compression
        (0.0, 0.0, 1.5, 1.5, -1.5, SQRT3 * 1.5),  # pure shear: sigma_y = sqrt(3) tau
        (-1.0, -1.0, 0.0, -1.0, -1.0, 1.0),  # isotropic (hydrostatic) stress
        (3.0, 1.0, SQRT3, 4.0, 0.0, 4.0),  # centre 2, Mohr radius sqrt(1 + 3) = 2
        (1.0, -1.0, 0.0, 1.0, -1.0, SQRT3),  # pure shear in principal axes
    ],
)
def test_hand_worked_cases(
    sxx: float, syy: float, sxy: float, sigma1: float, sigma2: float, sigma_y: float
) -> None:
    s1, s2 = principal_stresses(sxx, syy, sxy)
    assert isinstance(s1, float) and isinstance(s2, float)
    assert s1 == pytest.approx(sigma1, abs=1e-12)
    assert s2 == pytest.approx(sigma2, abs=1e-12)
    assert von_mises(s1, s2) == pytest.approx(sigma_y, abs=1e-12)
    assert von_mises_from_components(sxx, syy, sxy) == pytest.approx(sigma_y, abs=1e-12)


def _random_tensors(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    sxx, syy, sxy = rng.normal(scale=2.0, size=(3, n))
    return sxx, syy, sxy


def test_principal_stresses_vectorised_invariants() -> None:
    sxx, syy, sxy = _random_tensors(1000, seed=1)
    s1, s2 = principal_stresses(sxx, syy, sxy)
    assert np.shape(s1) == (1000,)
    assert np.all(s1 >= s2)
    np.testing.assert_allclose(s1 + s2, sxx + syy, atol=1e-12)  # trace
    np.testing.assert_allclose(s1 * s2, sxx * syy - sxy**2, atol=1e-10)  # determinant


def test_principal_stresses_broadcast() -> None:
    s1, s2 = principal_stresses(np.array([1.0, 2.0]), 0.0, 0.0)
    np.testing.assert_allclose(s1, [1.0, 2.0])
    np.testing.assert_allclose(s2, [0.0, 0.0])


def test_von_mises_identity_from_components() -> None:
    """sigma_y^2 = Sxx^2 + Syy^2 - Sxx Syy + 3 Sxy^2 equals Eq. 2 applied to Eq. 1."""
    sxx, syy, sxy = _random_tensors(1000, seed=2)
    via_principal = von_mises(*principal_stresses(sxx, syy, sxy))
    direct = von_mises_from_components(sxx, syy, sxy)
    np.testing.assert_allclose(via_principal, direct, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(direct**2, sxx**2 + syy**2 - sxx * syy + 3 * sxy**2, rtol=1e-12)


@pytest.mark.parametrize("angle", [0.3, 1.0, 2.5])
def test_von_mises_is_rotation_invariant(angle: float) -> None:
    sxx, syy, sxy = 1.3, -0.4, 0.7
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    tensor = rot @ np.array([[sxx, sxy], [sxy, syy]]) @ rot.T
    rotated = von_mises_from_components(tensor[0, 0], tensor[1, 1], tensor[0, 1])
    assert rotated == pytest.approx(von_mises_from_components(sxx, syy, sxy), rel=1e-12)
    assert principal_stresses(tensor[0, 0], tensor[1, 1], tensor[0, 1]) == pytest.approx(
        principal_stresses(sxx, syy, sxy), rel=1e-12
    )


def _monte_carlo(
    mean: np.ndarray, cov: np.ndarray, n: int = 200_000, seed: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    draws = rng.multivariate_normal(mean, cov, size=n)
    s1, s2 = principal_stresses(draws[:, 0], draws[:, 1], draws[:, 2])
    return von_mises_from_components(*draws.T), np.asarray(s1), np.asarray(s2)


@pytest.mark.parametrize("correlation", [0.0, 0.6])
def test_yield_stress_error_matches_monte_carlo(correlation: float) -> None:
    """Linear propagation vs Monte Carlo; 1-2 % input errors, tolerance rtol = 3 %.

    With 2e5 draws the Monte-Carlo standard deviations are known to ~0.2 %; the rest of
    the tolerance covers the second-order terms neglected by linear propagation.
    """
    value = np.array([-2.0, -1.5, 0.4])
    err = np.array([0.02, 0.03, 0.01])
    corr = np.array([[1.0, correlation, 0.0], [correlation, 1.0, 0.0], [0.0, 0.0, 1.0]])
    cov = corr * np.outer(err, err)
    offsets = {k: (v, e) for k, v, e in zip(("Sxx", "Syy", "Sxy"), value, err, strict=True)}
    ys = yield_stress(offsets, cov=cov if correlation else None)
    mc_y, mc_1, mc_2 = _monte_carlo(value, cov)
    assert ys.sigma_y == pytest.approx(von_mises_from_components(*value), rel=1e-12)
    assert ys.sigma_y_err == pytest.approx(np.std(mc_y), rel=0.03)
    assert ys.sigma1_err == pytest.approx(np.std(mc_1), rel=0.03)
    assert ys.sigma2_err == pytest.approx(np.std(mc_2), rel=0.03)


@pytest.mark.parametrize("rho", [-0.9, 0.0, 0.9])
def test_yield_stress_error_hand_worked(rho: float) -> None:
    """s = (-2, -2, 0.1): grad sigma_y = (-1, -1, 0.3) / sigma_y, sigma_y^2 = 4.03.

    Hence var = (e^2 (2 + 2 rho) + 0.09 e_xy^2) / 4.03 with corr(Sxx, Syy) = rho.
    """
    e, e_xy = 0.05, 0.01
    offsets = {"Sxx": (-2.0, e), "Syy": (-2.0, e), "Sxy": (0.1, e_xy)}
    cov = np.diag([e**2, e**2, e_xy**2])
    cov[0, 1] = cov[1, 0] = rho * e**2
    ys = yield_stress(offsets, cov=cov)
    assert ys.sigma_y == pytest.approx(math.sqrt(4.03), rel=1e-12)
    expected = math.sqrt((e**2 * (2 + 2 * rho) + 0.09 * e_xy**2) / 4.03)
    assert ys.sigma_y_err == pytest.approx(expected, rel=1e-10)


def test_zero_stress_uses_rms_error() -> None:
    """At sigma_y = 0 the gradient is undefined; the error is the RMS sqrt(E[sigma_y^2])."""
    err = np.array([0.1, 0.2, 0.05])
    ys = yield_stress({"Sxx": (0.0, 0.1), "Syy": (0.0, 0.2), "Sxy": (0.0, 0.05)})
    mc_y, _, _ = _monte_carlo(np.zeros(3), np.diag(err**2))
    assert ys.sigma_y == 0.0
    assert ys.sigma_y_err == pytest.approx(np.sqrt(np.mean(mc_y**2)), rel=0.02)


def test_yield_stress_to_dict_and_frozen() -> None:
    ys = yield_stress({"Sxx": (0.0, 0.0), "Syy": (0.0, 0.0), "Sxy": (2.0, 0.1), "T_G": (1, 1)})
    d = ys.to_dict()
    assert set(d) == {"sigma_y", "sigma_y_err", "sigma1", "sigma1_err", "sigma2", "sigma2_err"}
    assert all(type(v) is float for v in d.values())
    assert d["sigma_y"] == pytest.approx(2 * SQRT3)
    assert d["sigma_y_err"] == pytest.approx(SQRT3 * 0.1)  # d sigma_y / d Sxy = sqrt(3)
    assert d["sigma1"] == pytest.approx(2.0) and d["sigma2"] == pytest.approx(-2.0)
    with pytest.raises(FrozenInstanceError):
        ys.sigma_y = 1.0  # type: ignore[misc]
    assert isinstance(ys, YieldStress)


@pytest.mark.parametrize(
    ("offsets", "cov", "match"),
    [
        ({"Sxx": (1.0, 0.1), "Syy": (1.0, 0.1)}, None, "missing the stress component"),
        ({"Sxx": (1.0, -0.1), "Syy": (1.0, 0.1), "Sxy": (0.0, 0.1)}, None, "non-negative"),
        ({"Sxx": (np.nan, 0.1), "Syy": (1.0, 0.1), "Sxy": (0.0, 0.1)}, None, "finite"),
        ({"Sxx": 1.0, "Syy": (1.0, 0.1), "Sxy": (0.0, 0.1)}, None, "pair"),
        ({"Sxx": (1.0, 0.1), "Syy": (1.0, 0.1), "Sxy": (0.0, 0.1)}, np.eye(2), "3x3"),
        ({"Sxx": (1.0, 0.1), "Syy": (1.0, 0.1), "Sxy": (0.0, 0.1)}, np.eye(3), "diagonal"),
        (
            {"Sxx": (1.0, 1.0), "Syy": (1.0, 1.0), "Sxy": (0.0, 1.0)},
            np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            "positive semi-definite",
        ),
    ],
)
def test_yield_stress_rejects_bad_input(offsets: dict, cov: np.ndarray | None, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        yield_stress(offsets, cov=cov)


def test_seed_average_uses_seed_scatter() -> None:
    values = np.array([[1.0, 10.0], [2.0, 12.0], [3.0, 14.0], [6.0, 16.0]])
    mean, err = seed_average(values, errors=np.full(values.shape, 100.0))
    np.testing.assert_allclose(mean, [3.0, 13.0])
    np.testing.assert_allclose(err, np.std(values, axis=0, ddof=1) / 2.0)


def test_seed_average_single_seed_uses_block_errors() -> None:
    mean, err = seed_average(np.array([[1.0, 2.0, 3.0]]), errors=np.array([[0.1, 0.2, 0.3]]))
    np.testing.assert_allclose(mean, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(err, [0.1, 0.2, 0.3])
    scalar_mean, scalar_err = seed_average([4.0], errors=[0.5])
    assert (scalar_mean, scalar_err) == (4.0, 0.5)


@pytest.mark.parametrize(
    ("values", "errors", "match"),
    [
        ([[1.0, 2.0]], None, "errors is required"),
        ([], None, "at least one seed"),
        ([1.0, np.nan], None, "NaN"),
        ([[1.0, 2.0]], [[0.1, 0.2, 0.3]], "does not broadcast"),
        ([1.0, 2.0], [-0.1, 0.1], "non-negative"),
    ],
)
def test_seed_average_rejects_bad_input(values: list, errors: list | None, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        seed_average(values, errors)


def test_seed_average_floor_takes_the_larger_error() -> None:
    values = np.array([[1.0, 5.0], [1.1, 9.0], [0.9, 1.0]])
    errors = np.array([[0.5, 0.01], [0.5, 0.01], [0.5, 0.01]])
    _, scatter = seed_average(values, errors)
    _, floored = seed_average(values, errors, floor=True)
    block = 0.5 * np.sqrt(3) / 3
    assert floored[0] == pytest.approx(block) and scatter[0] < block
    assert floored[1] == pytest.approx(scatter[1]) and scatter[1] > 0.01


# ------------------------------------------------------------------ three dimensions


@pytest.mark.parametrize(
    ("tensor", "principal", "sigma_y"),
    [
        # by hand: diagonal, sigma_y^2 = ((3-2)^2 + (2-1)^2 + (1-3)^2) / 2 = 3
        ((1.0, 2.0, 3.0, 0.0, 0.0, 0.0), (3.0, 2.0, 1.0), SQRT3),
        # uniaxial tension: sigma_y = sigma
        ((0.0, 0.0, 2.0, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0), 2.0),
        # pure shear in xz: principal +-tau, 0; sigma_y = sqrt(3) tau
        ((0.0, 0.0, 0.0, 0.0, 1.5, 0.0), (1.5, 0.0, -1.5), SQRT3 * 1.5),
        # hydrostatic: no deviatoric part
        ((-1.0, -1.0, -1.0, 0.0, 0.0, 0.0), (-1.0, -1.0, -1.0), 0.0),
        # xx = 2, yy = zz = 0, xy = 1: eigenvalues 1 +- sqrt(2) and 0;
        # sigma_y^2 = 4 + 3 = 7 from the components
        ((2.0, 0.0, 0.0, 1.0, 0.0, 0.0), (1.0 + math.sqrt(2.0), 0.0, 1.0 - math.sqrt(2.0)),
         math.sqrt(7.0)),
    ],
)
def test_von_mises_3d_hand_examples(tensor: tuple[float, ...], principal: tuple[float, ...],
                                    sigma_y: float) -> None:
    """``tensor`` is (Sxx, Syy, Szz, Sxy, Sxz, Syz)."""
    got = principal_stresses_3d(*tensor)
    assert np.allclose(got, principal, rtol=0.0, atol=1e-14)
    assert math.isclose(von_mises_3d(*got), sigma_y, rel_tol=1e-14, abs_tol=1e-14)
    xx, yy, zz, xy, xz, yz = tensor
    offsets = dict(zip(COMPONENTS_3D, ((v, 0.0) for v in (xx, yy, xy, zz, xz, yz)),
                       strict=True))
    ys3 = yield_stress_3d(offsets)
    assert math.isclose(ys3.yield_stress.sigma_y, sigma_y, rel_tol=1e-14, abs_tol=1e-14)
    assert np.allclose((ys3.yield_stress.sigma1, ys3.yield_stress.sigma2, ys3.sigma3),
                       principal, rtol=0.0, atol=1e-14)


@pytest.mark.parametrize(("sxx", "syy", "sxy"), [(3.0, 1.0, SQRT3), (-0.4, -0.7, 0.2)])
def test_plane_stress_is_the_3d_criterion_with_sigma3_zero(sxx: float, syy: float,
                                                           sxy: float) -> None:
    """Eq. 2 of the disks is the 3D von Mises stress with Szz = Sxz = Syz = 0, errors too."""
    errs = (0.01, 0.02, 0.005)
    ys2 = yield_stress({c: (v, e) for c, v, e in zip(COMPONENTS, (sxx, syy, sxy), errs,
                                                      strict=True)})
    ys3 = yield_stress_3d({**{c: (v, e) for c, v, e in zip(COMPONENTS, (sxx, syy, sxy), errs,
                                                           strict=True)},
                           "Szz": (0.0, 0.0), "Sxz": (0.0, 0.0), "Syz": (0.0, 0.0)})
    s1, s2 = principal_stresses(sxx, syy, sxy)
    assert math.isclose(von_mises_3d(s1, s2, 0.0), von_mises(s1, s2), rel_tol=1e-14)
    assert math.isclose(ys3.yield_stress.sigma_y, ys2.sigma_y, rel_tol=1e-13)
    assert math.isclose(ys3.yield_stress.sigma_y_err, ys2.sigma_y_err, rel_tol=1e-12)
    # the principal stresses of the plane, sorted with the third (zero) one
    got = sorted([(ys3.yield_stress.sigma1, ys3.yield_stress.sigma1_err),
                  (ys3.yield_stress.sigma2, ys3.yield_stress.sigma2_err),
                  (ys3.sigma3, ys3.sigma3_err)])
    want = sorted([(ys2.sigma1, ys2.sigma1_err), (ys2.sigma2, ys2.sigma2_err), (0.0, 0.0)])
    assert np.allclose(got, want, rtol=1e-12, atol=1e-13)


def test_yield_stress_3d_errors_and_bad_input() -> None:
    """The error of sigma_y is sqrt(3) err(Sxz) for a pure xz shear; missing components."""
    zero = {c: (0.0, 0.0) for c in COMPONENTS_3D}
    ys3 = yield_stress_3d({**zero, "Sxz": (1.0, 0.1)})
    assert math.isclose(ys3.yield_stress.sigma_y_err, SQRT3 * 0.1, rel_tol=1e-13)
    with pytest.raises(ValueError, match=r"missing the stress component\(s\) \['Szz'"):
        yield_stress_3d({c: zero[c] for c in COMPONENTS})
    with pytest.raises(ValueError, match=r"cov must be a finite symmetric 6x6 matrix"):
        yield_stress_3d(zero, cov=np.zeros((3, 3)))
