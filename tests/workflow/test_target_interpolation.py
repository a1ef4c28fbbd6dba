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

from wetgran.target import ErrorModel, ErrorTerm, Unreachable, load_error_model, plan
from wetgran.target.interpolation import (
    BANDING_MARGIN,
    BANDS_OBSERVED,
    MIN_POINTS,
    TermSurface,
    banding_limit,
    enclosing_cell,
    phi_bands_observed,
)

PHASE_DIAGRAM = Path(__file__).resolve().parents[2] / "docs" / "data" / "phase_diagram.json"
SHIPPED = Path(__file__).resolve().parents[2] / "workflow" / "wetgran" / "data" \
    / "error_model.json"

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


# The conservative bound next to the banding boundary, inside the calibrated hull: the
# calibrated points around the point, computed here from the file itself.

def _rows(doc: dict, term: str) -> list[dict]:
    """The entries of ``term`` at L 20 as the file gives them (the first at each point)."""
    rows = {"converged": doc["reference"]["converged"]["points"],
            "finite_size": doc["finite_size"],
            "default": next(m["bias"] for m in doc["models"] if m["name"] == "default"),
            "protocol": doc["ladder_bias"]}[term]
    out: list[dict] = []
    for r in rows:
        if r["length"] == 20 and not any((o["phi"], o["eps"]) == (r["phi"], r["eps"])
                                         for o in out):
            out.append(r)
    return out


def _bound(row: dict) -> float:
    return abs(row["value"]) + abs(row["noise"])


def _cell(rows: list[dict], phi: float, eps: float) -> list[dict]:
    """The rows at the calibrated phi and eps nearest below and above (phi, eps)."""
    def near(values: set[float], x: float) -> set[float]:
        if any(math.isclose(v, x) for v in values):
            return {v for v in values if math.isclose(v, x)}
        return {max(v for v in values if v < x), min(v for v in values if v > x)}

    phis = near({r["phi"] for r in rows}, phi)
    epss = near({r["eps"] for r in rows}, eps)
    return [r for r in rows if r["phi"] in phis and r["eps"] in epss]


def _every_term_on(doc: dict, rows: list[dict]) -> ErrorModel:
    """The shipped model with ``rows`` (phi, eps, value, noise) as the entries of every
    term: the reference's, the default model's, the finite size's and a strain-1 ladder's."""
    doc = json.loads(json.dumps(doc))
    pts = [{k: r[k] for k in ("phi", "eps", "value", "noise")} | {"length": 20.0, "seeds": 8}
           for r in rows]
    doc["reference"]["converged"]["points"] = pts
    next(m for m in doc["models"] if m["name"] == "default")["bias"] = pts
    doc["finite_size"] = [p | {"against": 40.0} for p in pts]
    doc["ladder_bias"] = [p | {"strain_per_rate": 1.0, "transient_strain": 0.25} for p in pts]
    return ErrorModel.from_dict(doc)


DOC = json.loads(SHIPPED.read_text())
EM = load_error_model()
PROBE = ErrorTerm("model", 0.0, "measured", "")
NEAR_BANDING = [(0.76, 0.03), (0.74, 0.02), (0.77, 0.07), (0.75, 0.05), (0.8, 0.08)]


def _terms(em: ErrorModel, phi: float, eps: float) -> dict[str, ErrorTerm]:
    default = next(m for m in em.models if m.name == "default")
    return {"converged": em.with_reference(PROBE, phi, eps, 20.0),
            "finite_size": em.finite_size_term(phi, eps, 20.0),
            "default": em.model_term(default, phi, eps, 20.0),
            "protocol": em.protocol_term(1.0, 0.25, phi, eps, 20.0)}


@pytest.mark.parametrize(("points", "at", "cell"), [
    ([(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1)], (0.76, 0.03), {0, 1, 2, 3}),
    ([(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1)], (0.7, 0.03), {0, 1}),
    ([(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1)], (0.8, 0.1), {3}),
    ([(0.7, 0.01), (0.75, 0.05), (0.8, 0.01), (0.8, 0.1)], (0.76, 0.03), {1, 2}),
    ([(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1)], (0.83, 0.05), set()),
    ([(0.7, 0.01), (0.7, 0.1), (0.8, 0.01), (0.8, 0.1)], (0.75, 0.005), set()),
])
def test_the_enclosing_cell_is_the_calibrated_values_around(
        points: list[tuple[float, float]], at: tuple[float, float], cell: set[int]) -> None:
    """The nearest calibrated phi and eps below and above (an equal value is both),
    crossed; a corner that is not a calibrated point is left out."""
    assert set(enclosing_cell(points, *at)) == cell


@pytest.mark.parametrize("point", NEAR_BANDING)
@pytest.mark.parametrize("term", ["converged", "finite_size"])
def test_next_to_the_banding_boundary_the_bound_is_that_of_the_points_around(
        point: tuple[float, float], term: str) -> None:
    """Inside the calibrated hull next to the banding boundary the shipped model's term
    is the largest |bias| + noise of the calibrated points around the point, below that
    of the whole plane, and its source says so and why."""
    rows = _rows(DOC, term)
    cell = _cell(rows, *point)
    assert cell
    region = SURFACES[term].region(*point)
    assert region is not None and region.near_banding
    t = _terms(EM, *point)[term]
    assert t.status == "estimated"
    assert t.value == pytest.approx(max(_bound(r) for r in cell), rel=1e-12)
    # the whole plane's: 32.75 % (the reference's, at phi 0.7, eps 0.05)
    assert t.value < max(_bound(r) for r in rows) <= 0.3276
    source = t.source if term == "finite_size" else t.where
    assert f"the {len(cell)} calibrated point(s) around" in source
    assert "next to the banding boundary" in source


@pytest.mark.parametrize("term", ["converged", "default", "finite_size", "protocol"])
def test_every_term_takes_the_bound_of_the_points_around(term: str) -> None:
    """The model term of a contact model, the finite-size and the protocol term (with 15
    entries each here: those of the reference's) take the same local bound as the
    reference's own term."""
    rows = _rows(DOC, "converged")
    em = _every_term_on(DOC, rows)
    t = _terms(em, 0.76, 0.03)[term]
    assert t.status == "estimated"
    assert t.value == pytest.approx(max(_bound(r) for r in _cell(rows, 0.76, 0.03)), rel=1e-12)
    assert "around" in t.source


@pytest.mark.parametrize(("point", "status"), [
    ((0.8, 0.01), "measured"), ((0.82, 0.05), "measured"), ((0.74, 0.05), "measured"),
    ((0.79, 0.01), "interpolated"), ((0.81, 0.04), "interpolated"),
    ((0.78, 0.03), "interpolated"),
])
@pytest.mark.parametrize("term", ["converged", "finite_size"])
def test_a_calibrated_or_interpolated_point_keeps_its_term(
        point: tuple[float, float], status: str, term: str) -> None:
    """Measured at a grid point, interpolated inside the region: as before."""
    t = _terms(EM, *point)[term]
    assert t.status == status
    row = next((r for r in _rows(DOC, term) if (r["phi"], r["eps"]) == point), None)
    expected = (math.hypot(row["value"], row["noise"]) if row is not None
                else SURFACES[term].predict(*point).value)
    assert t.value == pytest.approx(expected, rel=1e-12)
    assert "around" not in t.source


def _without(point: tuple[float, float]) -> ErrorModel:
    """The shipped model without the reference's point ``point``: its hull is cut there."""
    doc = json.loads(SHIPPED.read_text())
    conv = doc["reference"]["converged"]
    conv["points"] = [r for r in conv["points"] if (r["phi"], r["eps"]) != point]
    return ErrorModel.from_dict(doc)


@pytest.mark.parametrize(("em", "point", "points"), [
    (EM, (0.83, 0.05), 15), (EM, (0.82, 0.12), 15), (EM, (0.69, 0.05), 15),
    (EM, (0.75, 0.005), 15),
    # without phi 0.82, eps 0.1 the hull is cut: phi 0.81, eps 0.09 is outside it, next
    # to the banding boundary, with calibrated points around it (their bound 11 %)
    (_without((0.82, 0.1)), (0.81, 0.09), 14),
])
def test_outside_the_hull_the_bound_is_that_of_the_whole_plane(
        em: ErrorModel, point: tuple[float, float], points: int) -> None:
    t = em.with_reference(PROBE, *point, 20.0)
    assert t.status == "estimated"
    assert t.value == pytest.approx(max(e.bound for e in em.reference["converged"]["points"]),
                                    rel=1e-12)
    assert f"the largest |bias| + noise over its {points} calibrated point(s)" in t.source
    assert "around" not in t.source


@pytest.mark.parametrize("point", NEAR_BANDING)
def test_the_refusal_next_to_the_banding_boundary_names_a_point_around(
        point: tuple[float, float]) -> None:
    """The refusal names the reference's term of the points around the point, and the
    largest of them, not the worst point of the plane (phi 0.7, eps 0.05)."""
    with pytest.raises(Unreachable, match=r"the model error \d+ % \(the reference against a "
                                          r"converged model, estimated: the largest \|bias\| "
                                          r"\+ noise of the \d calibrated point\(s\) around "
                                          r"it") as exc:
        plan(point, 0.05)
    m = re.search(r"around it \(phi [0-9.-]+, eps [0-9.-]+\), at phi ([0-9.]+), eps ([0-9.]+)",
                  str(exc.value))
    assert m, str(exc.value)
    cell = _cell(_rows(DOC, "converged"), *point)
    worst = max(cell, key=_bound)
    assert (float(m.group(1)), float(m.group(2))) == (worst["phi"], worst["eps"])
    assert (worst["phi"], worst["eps"]) != (0.7, 0.05)
    assert "next to the banding boundary" in str(exc.value)
