"""Tests of wetgran.simulate.jamming: the residual pressure, the onset, the fit."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR

from wetgran.params import n_particles
from wetgran.simulate.jamming import (
    Residual,
    box_length,
    compress,
    fit_jamming,
    onset,
    residual,
)
from wetgran.simulate.packing import Packing, build_packing

PHI_J = 0.6412


def synthetic(phi: float) -> Residual:
    """A configuration that jams at :data:`PHI_J`, with P = 230 (phi - PHI_J)^0.8."""
    jammed = phi > PHI_J
    return Residual(phi=phi, pressure=230.0 * (phi - PHI_J) ** 0.8 if jammed else 0.0,
                    contacts=6.0 if jammed else 0.2, mean_overlap=0.0, relaxed=not jammed,
                    dimension=3)


# ------------------------------------------------------------------------ the fit


@pytest.mark.parametrize("alpha", [None, 0.8])
def test_fit_recovers_the_jamming_fraction(alpha: float | None) -> None:
    phi = np.linspace(0.645, 0.68, 12)
    fit = fit_jamming(phi, [synthetic(p).pressure for p in phi], alpha=alpha)
    assert fit.phi_j == pytest.approx(PHI_J, abs=1e-7)
    assert fit.alpha == pytest.approx(0.8, rel=1e-5)
    assert fit.amplitude == pytest.approx(230.0, rel=1e-4)
    assert fit.points == 12


def test_fit_with_noise_has_an_honest_error() -> None:
    rng = np.random.default_rng(3)
    phi = np.linspace(0.645, 0.68, 15)
    pressure = [synthetic(p).pressure * (1.0 + 0.03 * rng.standard_normal()) for p in phi]
    fit = fit_jamming(phi, pressure)
    assert 0.0 < fit.phi_j_err < 0.005
    assert abs(fit.phi_j - PHI_J) < 4.0 * fit.phi_j_err


@pytest.mark.parametrize(("phi", "pressure", "match"), [
    ((0.65, 0.66, 0.67), (1.0, 2.0, 3.0), r"3 and 3 points; the fit needs 4 pairs"),
    ((0.65, 0.66, 0.67, 0.68), (0.0, 2.0, 3.0, 4.0),
     r"pressure = 0\.0 is outside \(0, inf\).*drop the unjammed ones"),
])
def test_fit_bad_input(phi: tuple[float, ...], pressure: tuple[float, ...],
                       match: str) -> None:
    with pytest.raises(ValueError, match=match):
        fit_jamming(phi, pressure)


# ---------------------------------------------------------------------- the onset


@pytest.mark.parametrize("refine", [0, 3])
def test_onset_brackets_the_jamming(refine: int) -> None:
    grid = (0.63, 0.635, 0.64, 0.645, 0.65)
    (lo, hi), found = onset(synthetic, grid, refine)
    assert lo < PHI_J < hi
    assert hi - lo == pytest.approx(0.005 / 2**refine)
    assert len(found) == len(grid) + refine
    assert [r.phi for r in found] == sorted(r.phi for r in found)


def test_onset_is_where_the_packings_stay_jammed() -> None:
    """A jammed packing below an unjammed one does not set the onset."""
    def flicker(phi: float) -> Residual:
        return synthetic(0.65) if phi == 0.635 else synthetic(phi)

    (lo, hi), _ = onset(flicker, (0.63, 0.635, 0.64, 0.645, 0.65), refine=0)
    assert (lo, hi) == (0.64, 0.645)


@pytest.mark.parametrize(("phis", "match"), [
    ((0.645, 0.65), r"do not bracket the jamming: the packing is jammed at phi = 0\.645; "
                    r"widen the grid"),
    ((0.62, 0.63), r"the packing is unjammed at phi = 0\.63"),
    ((0.64, 0.63), r"not an increasing sequence"),
])
def test_onset_bad_grid(phis: tuple[float, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        onset(synthetic, phis)


# ----------------------------------------------------------- the residual pressure


@pytest.mark.parametrize("dimension", [2, 3])
def test_residual_of_two_overlapping_grains(dimension: int) -> None:
    """P = C_ij delta^n r / (d V) for one contact, z = 2 / n, the overlap delta."""
    r_s, r_l, length, delta = 1.0 / 2.4, 1.4 / 2.4, 6.0, 0.01
    r = r_s + r_l - delta
    pos = np.zeros((2, dimension))
    pos[1, 0] = r
    packing = Packing(positions=pos, radii=np.array([r_s, r_l]), types=np.array([1, 2]),
                      length=length, phi_realised=0.1, seed=1, n=2, dimension=dimension)
    got = residual(packing, C=300.0, exponent=0.5)
    c_ij = 300.0 * math.sqrt(r_s * r_l / (r_s + r_l))
    assert got.pressure == pytest.approx(c_ij * delta**0.5 * r / (dimension
                                                                  * length**dimension))
    assert got.contacts == 1.0
    assert got.mean_overlap == pytest.approx(delta)


@pytest.mark.filterwarnings("ignore:the packing at phi = 0.72 is not relaxed")
@pytest.mark.parametrize("dimension", [2, 3])
def test_residual_pressure_is_that_of_lammps(dimension: int, make_lmp: Callable[..., Any],
                                             tmp_path: Path) -> None:
    """The virial of :func:`residual` is LAMMPS's virial pressure of the same packing."""
    phi = 0.72 if dimension == 3 else 0.9
    packing = build_packing(phi, box_length(phi, 150, dimension), 1, dimension=dimension,
                            allow_jammed=True)
    lmp = make_lmp()
    for line in ("units lj", f"dimension {dimension}", "atom_style sphere",
                 "boundary p p p", f"read_data {packing.write_data(tmp_path / 'p.data')}",
                 "pair_style hertz/capillary exponent 0.5", "pair_coeff * * 300.0 0.0 0.0",
                 "compute virial all pressure NULL virial",
                 "thermo_style custom step c_virial", "run 0"):
        lmp.command(line)
    lammps = lmp.extract_compute("virial", LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR)
    assert lammps > 1.0
    assert residual(packing).pressure == pytest.approx(lammps, rel=1e-10)


def test_box_length_holds_n_grains() -> None:
    for phi in (0.6, 0.64, 0.7):
        assert n_particles(phi, box_length(phi, 1000, 3), dimension=3) == 1000
        assert n_particles(phi, box_length(phi, 1000, 2), dimension=2) == 1000


@pytest.mark.parametrize(("dimension", "below", "above"), [(3, 0.55, 0.72), (2, 0.76, 0.90)])
def test_compression_jams_only_above(dimension: int, below: float, above: float) -> None:
    """The protocol leaves zero pressure well below jamming, a finite one well above."""
    loose = compress(below, 150, 1, dimension=dimension)
    dense = compress(above, 150, 1, dimension=dimension)
    assert loose.pressure == 0.0
    assert loose.relaxed and not loose.jammed
    assert dense.pressure > 1.0
    assert dense.jammed and dense.contacts > 1.5 * dimension


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"phi": 1.2, "allow_jammed": True}, r"phi = 1\.2 is outside \(0, 1\): .*phi=0\.7"),
    ({"phi": 0.9, "dimension": 3}, r"phi = 0\.9 is outside \(0, 0\.64\) for dimension = 3"),
])
def test_allow_jammed_bounds(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build_packing(length=6.0, seed=1, **kwargs)


def test_compress_bad_n() -> None:
    with pytest.raises(ValueError, match=r"n = 151 is not an even integer >= 2.*n=1000"):
        compress(0.6, 151, 1)
