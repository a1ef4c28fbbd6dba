"""The one phase-diagram fit (:func:`wetgran.reduce.scaling.fit_phase_diagram`): its
selection rule, its fits, and the same numbers wherever the package fits Eqs. 6 and 7."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from wetgran.flags import SHEAR_BANDING
from wetgran.phase_data import load_phase_json, scaling_fits
from wetgran.reduce.scaling import (
    ScalingPoint,
    counts_in_scaling,
    eq6_scaling,
    fit_phase_diagram,
)
from wetgran.report.common import scaling

PHASE_JSON = Path(__file__).resolve().parents[2] / "docs" / "data" / "phase_diagram.json"
B_TRUE = 2.0


def _point(phi: float, eps: float, *, factor: float = 1.0, err: float = 0.01,
           flags: tuple[str, ...] = ()) -> ScalingPoint:
    sigma = factor * B_TRUE * math.sqrt(eps) * float(eq6_scaling(phi))
    return ScalingPoint(f"phi{phi:g}_eps{eps:g}", phi, eps, sigma, err * sigma, flags)


GOOD = _point(0.8, 0.01)


@pytest.mark.parametrize(("change", "counts"), [
    ({}, True),
    ({"flags": ("Sxy:no_plateau", "low_phi")}, True),
    ({"flags": (SHEAR_BANDING,)}, False),
    ({"sigma_y": math.nan}, False),
    ({"sigma_y": 0.0}, False),
    ({"sigma_y": -0.1}, False),
    ({"sigma_y_err": math.nan}, False),
    ({"sigma_y_err": 0.0}, False),
    ({"phi": 0.84}, False),
    ({"phi": 0.0}, False),
    ({"eps": 0.0}, False),
])
def test_the_selection_rule(change: dict[str, object], counts: bool) -> None:
    assert counts_in_scaling(dataclasses.replace(GOOD, **change)) is counts


def test_exact_points_give_the_known_prefactors() -> None:
    points = [_point(phi, eps) for phi in (0.7, 0.76, 0.8) for eps in (0.01, 0.05, 0.1)]
    fits = fit_phase_diagram(points)
    assert fits.eq7 is not None
    assert fits.eq7.fit.prefactor == pytest.approx(B_TRUE, rel=1e-12)
    assert fits.eq7.keys == tuple(p.key for p in points)
    assert sorted(fits.eq6) == [0.01, 0.05, 0.1]
    for eps, g in fits.eq6.items():
        assert g.fit.prefactor == pytest.approx(B_TRUE * math.sqrt(eps), rel=1e-12)
    assert sorted(fits.eq7_at_phi) == sorted(fits.eps_exponent) == [0.7, 0.76, 0.8]
    for g in fits.eps_exponent.values():
        assert g.fit.params["exponent"] == pytest.approx(0.5, rel=1e-6)
    assert fits.free_exponents is not None
    assert fits.free_exponents.fit.params["phi_exponent"] == pytest.approx(2 / 3, rel=1e-6)
    assert not fits.not_fitted


def test_points_outside_the_rule_do_not_move_the_fits() -> None:
    points = [_point(phi, eps) for phi in (0.7, 0.8) for eps in (0.01, 0.1)]
    wild = [_point(0.74, 0.05, factor=5.0, flags=(SHEAR_BANDING,)),
            dataclasses.replace(_point(0.74, 0.05, factor=5.0), sigma_y_err=0.0)]
    a = fit_phase_diagram(points)
    b = fit_phase_diagram(points + wild)
    assert a.eq7 is not None and b.eq7 is not None
    assert b.eq7.fit == a.eq7.fit and b.eq7.keys == a.eq7.keys
    assert b.points == a.points


def test_too_few_points_are_named() -> None:
    fits = fit_phase_diagram([GOOD], free_exponents=False)
    assert fits.eq7 is None and not fits.eq6
    assert "needs at least 2 points" in fits.not_fitted["eq7"]
    assert fits.free_exponents is None and "free_exponents" not in fits.not_fitted


def test_the_document_and_the_report_fit_the_same_points(tmp_path: Path) -> None:
    """A banded point that carries a number counts nowhere: not in the document's fits,
    not in the report's."""
    doc = json.loads(PHASE_JSON.read_text())
    before = scaling_fits(doc["points"])
    banded = next(p for p in doc["points"] if SHEAR_BANDING in p["flags"]
                  and 0 < p["phi"] < doc["phi_rcp"] and p["eps"] > 0)
    banded["sigma_y"], banded["sigma_y_err"] = 1.0, 0.01
    after = scaling_fits(doc["points"])
    assert after["eq7"] == before["eq7"]
    path = tmp_path / "phase.json"
    path.write_text(json.dumps(doc))
    ms = load_phase_json(path).measurements
    assert any(m.key == banded["key"] and m.sigma_y == 1.0 for m in ms)
    sc = scaling(ms, None)
    assert sc.B_refit is not None
    assert sc.B_refit.value == after["eq7"]["params"]["prefactor"]
    for eps, k in sc.K.items():
        assert k.value == after["eq6"][f"{eps:g}"]["params"]["prefactor"]
    for phi, a in sc.exponent.items():
        assert a.value == after["eps_exponent"][f"{phi:g}"]["params"]["exponent"]
