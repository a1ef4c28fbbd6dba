"""The systematic terms interpolated over the (phi, eps) plane (wetgran.target.interpolation).

The leave-one-out checks use the shipped error model (its 15 points of the reference
against a converged model, its 14 finite-size points); the planner tests use it too,
for the labels and the refusals at points between its grid.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from wetgran.target import load_error_model, plan
from wetgran.target.interpolation import (
    BANDING_MARGIN,
    BANDS_OBSERVED,
    MIN_POINTS,
    TermSurface,
    banding_limit,
    phi_bands_observed,
)

PHASE_DIAGRAM = Path(__file__).resolve().parents[2] / "docs" / "data" / "phase_diagram.json"

K = 2.0
"""The held-out term must lie within K standard deviations (of a new measurement) ..."""
WITHIN = 0.75
"""... at this fraction of the points at least (the shipped model: 13/15 and 11/14)."""


def _surfaces() -> dict[str, TermSurface]:
    em = load_error_model()
    sets = {"converged": em.reference["converged"]["points"],
            "finite_size": em.finite_size_entries(20.0)}
    out = {}
    for name, entries in sets.items():
        surface = TermSurface.fit([(e.phi, e.eps) for e in entries],
                                  [e.combined for e in entries])
        assert surface is not None
        out[name] = surface
    return out


SURFACES = _surfaces()


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_left_out_term_lies_within_k_sigma(name: str) -> None:
    """Every calibrated point predicted from the others: within K sigma for most."""
    loo = SURFACES[name].leave_one_out()
    assert len(loo) == len(SURFACES[name].points)
    within = sum(abs(p.z) <= K for p in loo) / len(loo)
    assert within >= WITHIN, [(p.phi, p.eps, round(p.z, 2)) for p in loo]
    assert max(abs(p.z) for p in loo) < 2 * K  # none is wildly off
    full = SURFACES[name]
    # each is predicted without itself, not by the surface through it
    assert all(abs(p.prediction.mean - full.predict(p.phi, p.eps).mean) > 1e-6 for p in loo)


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_uncertainty_grows_away_from_the_data(name: str) -> None:
    """On a calibrated point < between two of them < beyond the densest row."""
    s = SURFACES[name]
    on = s.predict(0.78, 0.05).latent
    between = s.predict(0.76, 0.03).latent
    beyond = s.predict(0.835, 0.05).latent
    assert on < between < beyond
    here = s.predict(0.76, 0.03)
    assert here.value == pytest.approx(here.term * math.exp(between)) and here.value > here.term


def test_a_term_zero_everywhere_is_interpolated_as_zero() -> None:
    pts = [(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1), (0.75, 0.05), (0.78, 0.03)]
    s = TermSurface.fit(pts, [0.0] * len(pts))
    assert s is not None and s.zero and s.predict(0.76, 0.04).value == 0


def test_too_few_points_are_not_interpolated() -> None:
    pts = [(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1), (0.75, 0.05)]
    assert len(pts) < MIN_POINTS
    assert TermSurface.fit(pts, [0.01] * len(pts)) is None


@pytest.mark.parametrize(("point", "why"), [
    ((0.83, 0.05), "outside the calibrated region"),
    ((0.82, 0.12), "outside the calibrated region"),
    ((0.69, 0.05), "next to the banding boundary"),
    # the rows eps 0.05 and 0.1 band up to phi 0.74 and 0.78: no interpolation below
    # 0.78 and 0.82 there, nor between the rows (the larger of the two boundaries)
    ((0.76, 0.1), "next to the banding boundary"),
    ((0.81, 0.07), "next to the banding boundary"),
    ((0.77, 0.03), "next to the banding boundary"),
])
def test_outside_the_calibrated_region_the_rule_is_conservative(point: tuple[float, float],
                                                                why: str) -> None:
    """Outside the hull or next to the banding boundary: estimated, and it says why."""
    assert SURFACES["converged"].outside(*point) is not None
    p = plan(point, 0.5)
    assert p.terms["model"].status == "estimated"
    assert why in p.terms["model"].source


def test_between_calibrated_points_the_terms_are_interpolated() -> None:
    """phi 0.79, eps 0.01 (between 0.78 and 0.80) is planned for +-5 %, its model and
    finite-size terms interpolated, each between the bounds of its neighbours."""
    p = plan((0.79, 0.01), 0.05)
    for name in ("model", "finite_size"):
        assert p.terms[name].status == "interpolated" and not p.terms[name].measured
    assert 0.013 < p.terms["model"].value < 0.05
    assert 0.026 < p.terms["finite_size"].value < 0.05


def test_calibrated_point_keeps_its_measured_terms() -> None:
    p = plan((0.8, 0.01), 0.05)
    assert {p.terms[t].status for t in ("model", "finite_size", "protocol")} == {"measured"}
    # the reference's own L 20 against L 40 (3 seeds at L 40), ahead of the soft model's
    assert p.terms["finite_size"].value == pytest.approx(math.hypot(-0.03815076080521462,
                                                                    0.010426788551163949))


def test_refusal_names_the_interpolated_term_there() -> None:
    """At phi 0.81, eps 0.04 the finite-size term of L 20, interpolated, is large (about
    6 %, next to the measured 13 % of phi 0.82, eps 0.01): the refusal names it, not the
    largest point of the plane."""
    with pytest.raises(ValueError, match=r"finite-size error [5-9]\.\d % \(interpolated at phi "
                                         r"0\.81, eps 0\.04 from the 14 calibrated points"):
        plan((0.81, 0.04), 0.05)


def test_next_to_the_banding_boundary_the_refusal_says_so() -> None:
    """At phi 0.72, eps 0.1 the flow bands (the row eps 0.1 bands up to phi 0.78): the
    refusal says the point is next to the banding boundary and counts the conservative
    bound."""
    with pytest.raises(ValueError, match=r"model error \d+ % \(.*estimated.*not interpolated: "
                                         r"phi 0\.72 is next to the banding boundary \(shear "
                                         r"bands at phi <= 0\.78 at eps 0\.1"):
        plan((0.72, 0.1), 0.05)


@pytest.mark.parametrize(("eps", "phi"), [(0.01, 0.66), (0.005, 0.66), (0.03, 0.74),
                                          (0.05, 0.74), (0.07, 0.78), (0.1, 0.78),
                                          (0.2, 0.78)])
def test_the_banding_boundary_follows_the_rows(eps: float, phi: float) -> None:
    assert phi_bands_observed(eps) == phi
    assert banding_limit(eps) == pytest.approx(phi + BANDING_MARGIN)


def test_the_banding_boundary_is_that_of_the_shipped_phase_diagram() -> None:
    """Each row of :data:`BANDS_OBSERVED` is the densest point of its eps row in
    ``docs/data/phase_diagram.json`` flagged ``shear_banding``, and every point at or
    below it in the row is flagged."""
    doc = json.loads(PHASE_DIAGRAM.read_text())
    for eps, phi in BANDS_OBSERVED:
        row = [p for p in doc["points"] if p["eps"] == eps and p["length"] == 20]
        banded = [p["phi"] for p in row if "shear_banding" in p["flags"]]
        assert max(banded) == phi
        assert all("shear_banding" in p["flags"] for p in row if p["phi"] <= phi)


@pytest.mark.parametrize("point", [(0.72, 0.1), (0.75, 0.05), (0.76, 0.03), (0.81, 0.07)])
def test_a_target_above_the_named_floor_is_planned(point: tuple[float, float]) -> None:
    """A refusal names a floor; one percent above it the planner accepts.  Where the
    reference's own term is large, a cheap model whose own term fits its share must not
    push the folded term past the target again."""
    floor = None
    try:
        plan(point, 0.05)
    except ValueError as exc:
        m = re.search(r"raise --target-error above ([0-9.]+)", str(exc))
        assert m, str(exc)
        floor = float(m.group(1))
    target = 0.05 if floor is None else floor + 0.01
    p = plan(point, target)
    assert p.predicted_systematic < target
