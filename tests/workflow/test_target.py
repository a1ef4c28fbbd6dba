"""Target-precision mode: planner, dry run, adaptive controller, resume, bad input.

Every test uses its own small error model (``ERROR_MODEL``, L = 6, a ladder of three
rates from 0.05 with one extension), never the shipped numbers; the controller tests
run the real LAMMPS with the real plugin (a few seconds each).
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from wetgran.cli import main
from wetgran.params import GuardParams, n_particles
from wetgran.storage import ResultsFile
from wetgran.target import (
    ErrorModel,
    extrapolation_action,
    load_error_model,
    measure_to_target,
    plan,
)

POINT = (0.8, 0.01)
KEY = "phi0.8_eps0.01_L6"

ERROR_MODEL: dict[str, Any] = {
    "format": "wetgran-error-model", "format_version": 1, "source": "test model",
    "reference": {"integrator": "verlet", "dt": 0.0005, "C": 300, "exponent": 0.5,
                  "ladder": "test", "length": 6, "strain_per_rate": 0.4,
                  "transient_strain": 0.1},
    "models": [
        {"name": "cheap", "integrator": "verlet", "dt": 0.001, "C": 300, "exponent": 0.5,
         "cpu_per_atom_step": 2e-7,
         "bias": [{"phi": 0.8, "eps": 0.01, "length": 6, "value": 0.01, "noise": 0.01,
                   "seeds": 8}]},
        {"name": "sharp", "integrator": "gear", "dt": 0.001, "C": 300, "exponent": 0.5,
         "cpu_per_atom_step": 3e-7,
         "bias": [{"phi": 0.8, "eps": 0.01, "length": 6, "value": 0.002, "noise": 0.003,
                   "seeds": 8}]},
    ],
    "finite_size": [{"phi": 0.8, "eps": 0.01, "length": 6, "against": 12, "value": 0.01,
                     "noise": 0.01}],
    "seed_scatter": [{"phi": 0.8, "eps": 0.01, "length": 6, "strain_per_rate": 0.4,
                      "rel_sd": 0.2}],
    "ladder_bias": [{"phi": 0.8, "eps": 0.01, "length": 6, "strain_per_rate": 0.8,
                     "transient_strain": 0.2, "value": 0.005, "noise": 0.005, "seeds": 8},
                    {"phi": 0.7, "eps": 0.05, "length": 6, "strain_per_rate": 0.8,
                     "transient_strain": 0.2, "value": -0.02, "noise": 0.01, "seeds": 8}],
    "ladder": {"fast": 0.05, "ratio": 0.5, "initial_lowest": 0.0125, "floor": 0.00625,
               "strain_min": 0.4, "transient": 0.1, "strain_chunk": 0.2, "strain_max": 0.6,
               "sample_time": 0.02, "min_rates": 3},
}
"""A small error model for tests: L = 6 (N = 36), rates 0.05, 0.025, 0.0125 (+ 0.00625);
the reference ladder is the planner's (strain 0.4, transient 0.1: protocol term zero), and
strain 0.8, transient 0.2 has a small ladder bias."""

RUN = {"dump_frames": 0, "n_boot": 50}
"""Controller keywords of the fast runs (no trajectories, a short bootstrap)."""


@pytest.fixture
def em() -> ErrorModel:
    return ErrorModel.from_dict(ERROR_MODEL)


@pytest.fixture
def em_file(tmp_path: Path) -> Path:
    path = tmp_path / "em.json"
    path.write_text(json.dumps(ERROR_MODEL))
    return path


# ---------------------------------------------------------------------- planner


@pytest.mark.parametrize(("target", "model", "integrator"),
                         [(0.2, "cheap", "verlet"), (0.02, "sharp", "gear")])
def test_planner_takes_cheapest_model_within_half_the_target(em: ErrorModel, target: float,
                                                            model: str,
                                                            integrator: str) -> None:
    """cheap: sqrt(0.01^2 + 0.01^2) = 1.4 % is <= 10 % but not <= 1 %; sharp: 0.36 %."""
    p = plan(POINT, target, error_model=em)
    assert p.contact.name == model and p.integration.integrator == integrator
    assert p.terms["model"].value <= target / 2
    assert p.terms["model"].measured and p.terms["finite_size"].measured
    assert p.length == 6  # the error model's reference length


def test_planner_cost_prediction(em: ErrorModel) -> None:
    """CPU s = cpu_per_atom_step x N x sum of steps x seeds; wall time at --jobs."""
    p = plan(POINT, 0.2, error_model=em, jobs=2)
    # strain 0.4 at 0.05, 0.025, 0.0125 with dt 0.001: 8000 + 16000 + 32000 steps
    steps = sum(round(0.4 / (rate * 0.001)) for rate in (0.05, 0.025, 0.0125))
    assert p.ladder.rates == (0.05, 0.025, 0.0125)
    assert p.ladder.sample_every == 20  # sample_time 0.02 / dt 0.001
    per_seed = 2e-7 * n_particles(0.8, 6.0) * steps
    assert p.cpu_seconds_per_seed == pytest.approx(per_seed, rel=1e-9)
    assert p.cpu_seconds == pytest.approx(per_seed * len(p.seeds), rel=1e-9)
    assert p.wall_seconds == pytest.approx(per_seed * math.ceil(len(p.seeds) / 2), rel=1e-9)
    # adaptive rungs may run up to strain_max = 0.6
    assert p.cpu_seconds_per_seed_max == pytest.approx(per_seed * 0.6 / 0.4, rel=1e-6)


@pytest.mark.parametrize(("target", "seeds"), [(0.5, 3), (0.1, 9)])
def test_planner_seeds_from_the_seed_scatter(em: ErrorModel, target: float,
                                             seeds: int) -> None:
    """Seeds = (rel_sd / share)^2, at least 3: at 10 % the share is
    sqrt(0.1^2 - 2 x 0.0141^2) / sqrt(2) = 6.93 %, so (0.2 / 0.0693)^2 = 8.3 -> 9."""
    p = plan(POINT, target, error_model=em)
    assert p.seeds == tuple(range(1, seeds + 1))
    assert p.terms["statistics"].value == pytest.approx(0.2 / math.sqrt(seeds))
    assert p.predicted_total <= target * (1 + 1e-9)
    # block error per rung: the statistical share per seed, at most 0.5
    assert p.ladder.block_error == pytest.approx(
        min(0.5, p.shares["statistics"] * math.sqrt(seeds)))


def test_seed_scatter_of_the_nearest_strain(em: ErrorModel) -> None:
    """Two entries at the point: the one at the nearest strain, scaled as 1/sqrt(strain)."""
    data = copy.deepcopy(ERROR_MODEL)
    data["seed_scatter"].append({"phi": 0.8, "eps": 0.01, "length": 6,
                                 "strain_per_rate": 2.0, "rel_sd": 0.05})
    em2 = ErrorModel.from_dict(data)
    assert em2.seed_scatter_at(0.8, 0.01, 6.0, 0.5)[0] == pytest.approx(0.2 * math.sqrt(0.8))
    assert em2.seed_scatter_at(0.8, 0.01, 6.0, 1.5)[0] == pytest.approx(0.05 * math.sqrt(2 / 1.5))
    # elsewhere the largest entry, scaled to the box as L_entry / L
    assert em2.seed_scatter_at(0.7, 0.05, 12.0, 0.4)[0] == pytest.approx(0.1)


@pytest.mark.parametrize(("target", "strain", "adaptive", "seeds"),
                         [(0.2, 0.4, True, 3), (0.05, 0.8, False, 10)])
def test_planner_takes_the_cheapest_strain_per_rung(target: float, strain: float,
                                                    adaptive: bool, seeds: int) -> None:
    """A second measured scatter entry (strain 0.8, transient 0.2, 10 % per seed) is a
    fixed-strain option: at +-20 % both need the least 3 seeds and the adaptive rungs
    from 0.4 cost half; at +-5 % (share 3.24 %) strain 0.4 needs (0.2 / 0.0324)^2 -> 39
    seeds, strain 0.8 (0.1 / 0.0324)^2 -> 10 at twice the cost per seed: 20 against 39."""
    data = copy.deepcopy(ERROR_MODEL)
    data["seed_scatter"].append({"phi": 0.8, "eps": 0.01, "length": 6, "strain_per_rate": 0.8,
                                 "transient_strain": 0.2, "rel_sd": 0.1})
    p = plan(POINT, target, error_model=ErrorModel.from_dict(data))
    assert len(p.seeds) == seeds and p.ladder.strain_per_rate[0] == pytest.approx(strain)
    assert (p.ladder.block_error > 0) is adaptive
    assert p.ladder.transient_strain == pytest.approx(0.1 if adaptive else 0.2)
    options = p.to_dict()["ladder_options"]
    assert [(o["strain_per_rate"], o["adaptive"]) for o in options] == [(0.4, True),
                                                                        (0.8, False)]
    chosen = [o for o in options if o["chosen"]]
    assert len(chosen) == 1 and chosen[0]["cpu_seconds"] == pytest.approx(p.cpu_seconds)
    assert p.cpu_seconds == pytest.approx(min(o["cpu_seconds"] for o in options))
    assert "strain per rung, by predicted cost" in p.describe() and "(chosen)" in p.describe()
    # an entry without its transient (the test model's own) is no fixed option
    assert len(plan(POINT, target, error_model=ErrorModel.from_dict(ERROR_MODEL))
               .ladder_options) == 1


def test_fixed_strain_wins_a_tie_with_the_adaptive_rungs() -> None:
    """The entry at strain_min with its transient: a fixed strain 0.4 predicts the same
    error as the adaptive rungs from 0.4 at the same (for the adaptive: the least) cost."""
    data = copy.deepcopy(ERROR_MODEL)
    data["seed_scatter"][0]["transient_strain"] = 0.1
    p = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data))
    assert [(o["adaptive"], o["chosen"]) for o in p.ladder_options] == [(True, False),
                                                                       (False, True)]
    assert p.ladder.block_error == 0.0 and p.ladder.strain_per_rate[0] == pytest.approx(0.4)
    # a fixed --strain-per-rate leaves one option
    fixed = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data),
                 fixed={"strain_per_rate": 0.8})
    assert len(fixed.ladder_options) == 1


@pytest.mark.parametrize(("change", "noise", "no_plateau", "action"), [
    (0.01, 0.005, False, None),        # within the 2 % share: nothing
    (0.05, 0.01, False, "rate"),       # above the share, well beyond its noise: a rate
    (0.03, 0.04, False, "seeds"),      # above the share but within its noise: seeds
    (0.001, 0.001, True, "rate"),      # no plateau: a rate, whatever the numbers
    (math.inf, math.inf, False, "rate"),  # a failed fit: a rate
])
def test_extrapolation_within_its_noise_asks_for_seeds(change: float, noise: float,
                                                       no_plateau: bool,
                                                       action: str | None) -> None:
    assert extrapolation_action(change, noise, 0.02, no_plateau) == action


def test_budget_caps_the_seeds(em: ErrorModel) -> None:
    per_seed = plan(POINT, 0.1, error_model=em).cpu_seconds_per_seed
    p = plan(POINT, 0.1, error_model=em, max_cpu_hours=5.5 * per_seed / 3600)
    assert p.seed_cap == 5 and len(p.seeds) == 5


def test_budget_below_the_seeds_needed_is_said_before_the_run(em: ErrorModel) -> None:
    """A cap below the seeds the target needs predicts a miss: the plan says so, with
    the budget that would plan the whole run; a cap above them says nothing."""
    full = plan(POINT, 0.02, error_model=em)
    need = len(full.seeds)
    capped = plan(POINT, 0.02, error_model=em,
                  max_cpu_hours=(need // 3) * full.cpu_seconds_per_seed / 3600)
    assert capped.seed_cap is not None and capped.seed_cap < need
    short = capped.budget_shortfall()
    assert short is not None and f"of the {need} seeds" in short
    assert "warning: the budget" in capped.describe()
    assert capped.to_dict()["cost"]["budget_shortfall"] == short
    roomy = plan(POINT, 0.02, error_model=em,
                 max_cpu_hours=2 * need * full.cpu_seconds_per_seed / 3600)
    assert roomy.budget_shortfall() is None and "warning" not in roomy.describe()


def test_terms_away_from_the_calibrated_point_are_estimated() -> None:
    """Elsewhere the largest |bias| + noise over the calibrated points.  Three entries
    each, in an order where the largest bound is neither the first, the nearest to
    (0.75, 0.01), the mean, the largest |bias| nor the largest sqrt(bias^2 + noise^2):
    model 2 + 2 = 2 %, 4 + 0 = 4 %, 2 + 3 = 5 % -> 5 %; box 1 + 1, 3 + 0, 1 + 2.5 ->
    3.5 %.

    Fails when the bound is taken from the first entry, the mean, or ranked by
    |bias| (checked)."""
    data = copy.deepcopy(ERROR_MODEL)
    cheap = data["models"][0]
    cheap["bias"] += [
        {"phi": 0.7, "eps": 0.05, "length": 6, "value": -0.04, "noise": 0.0, "seeds": 8},
        {"phi": 0.9, "eps": 0.05, "length": 6, "value": 0.02, "noise": 0.03, "seeds": 8}]
    cheap["bias"][0].update(value=0.01, noise=0.01)
    data["finite_size"] += [
        {"phi": 0.7, "eps": 0.05, "length": 6, "against": 12, "value": 0.03, "noise": 0.0},
        {"phi": 0.9, "eps": 0.05, "length": 6, "against": 12, "value": -0.01, "noise": 0.025}]
    p = plan((0.75, 0.01), 0.2, error_model=ErrorModel.from_dict(data))
    assert p.contact.name == "cheap" and p.length == 6
    expected = {"model": (0.05, 0.02, 0.03), "finite_size": (0.035, -0.01, 0.025)}
    for name, (value, bias, noise) in expected.items():
        term = p.terms[name]
        assert term.status == "estimated" and not term.measured
        assert term.value == pytest.approx(value)
        assert (term.bias, term.noise) == pytest.approx((bias, noise))
        assert "estimated" in term.source and "largest at phi 0.9, eps 0.05" in term.source


def test_reference_distance_from_converged_is_folded_into_the_model_term() -> None:
    """reference.converged adds in quadrature to the model term (same for every model,
    so the choice is made without it) and makes it estimated when not measured."""
    data = copy.deepcopy(ERROR_MODEL)
    data["reference"]["converged"] = {"value": -0.03, "noise": 0.04, "measured": False}
    p = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data))
    assert p.contact.name == "cheap"  # 1.4 % against the reference is within 10 %
    assert p.terms["model"].value == pytest.approx(math.sqrt(2e-4 + 0.03**2 + 0.04**2))
    assert p.terms["model"].status == "estimated"
    assert "converged model, -3 +- 4 % (estimated, not measured)" in p.terms["model"].source


CONVERGED_POINTS = {"measured": True, "points": [
    {"phi": 0.8, "eps": 0.01, "length": 6, "value": -0.01, "noise": 0.02, "seeds": 8},
    {"phi": 0.7, "eps": 0.05, "length": 6, "value": 0.03, "noise": 0.01, "seeds": 8}]}
"""reference.converged measured at two points (the per-point schema)."""


@pytest.mark.parametrize(("point", "status", "ref_value", "ref_noise", "how"), [
    (POINT, "measured", -0.01, 0.02, "measured here, 8 seeds"),
    ((0.75, 0.01), "estimated", 0.04, 0.0, "largest |bias| + noise over its 2 calibrated"),
])
def test_converged_per_point_is_measured_there_and_bounded_elsewhere(
        point: tuple[float, float], status: str, ref_value: float, ref_noise: float,
        how: str) -> None:
    """Per-point reference.converged: its entry at a calibrated point (measured when the
    model's bias is too), elsewhere the largest |value| + noise, 3 + 1 = 4 % (estimated)."""
    data = copy.deepcopy(ERROR_MODEL)
    data["reference"]["converged"] = copy.deepcopy(CONVERGED_POINTS)
    p = plan(point, 0.2, error_model=ErrorModel.from_dict(data))
    model = p.terms["model"]
    own = 0.01 * math.sqrt(2) if point == POINT else 0.02  # the model's own term
    assert model.value == pytest.approx(math.sqrt(own**2 + ref_value**2 + ref_noise**2))
    assert model.status == status
    assert how in model.source


def test_converged_points_must_not_be_empty() -> None:
    data = copy.deepcopy(ERROR_MODEL)
    data["reference"]["converged"] = {"measured": True, "points": []}
    with pytest.raises(ValueError, match="reference.converged.points is empty"):
        ErrorModel.from_dict(data)


def test_placeholder_numbers_are_never_measured() -> None:
    data = copy.deepcopy(ERROR_MODEL)
    data["measured"] = False
    p = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data))
    assert p.terms["model"].status == "estimated"
    assert "placeholder" in p.terms["model"].source
    prot = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data),
                fixed={"strain_per_rate": 0.8, "transient_strain": 0.2}).terms["protocol"]
    assert prot.status == "estimated" and "placeholder" in prot.source


@pytest.mark.parametrize(("integrator", "nearest", "value"), [
    ("verlet", "cheap", 0.05),  # cheap's entries: 1 + 1 % here, 3 + 2 % at phi 0.7
    ("gear", "sharp", 0.005),   # sharp's one entry, 0.2 + 0.3 %
])
def test_uncalibrated_model_takes_the_largest_bound_of_the_nearest(integrator: str,
                                                                   nearest: str,
                                                                   value: float) -> None:
    """An uncalibrated dt and C (verlet or gear fixed): the model term is the largest
    |bias| + noise of the nearest calibrated model (another integrator counts as a
    factor e), not its first entry (2 % for cheap) nor the other model's.

    Fails when the bound is the first entry's, or the farther model's (checked)."""
    data = copy.deepcopy(ERROR_MODEL)
    data["models"][0]["bias"].append({"phi": 0.7, "eps": 0.05, "length": 6, "value": 0.03,
                                      "noise": 0.02, "seeds": 8})
    p = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data),
             fixed={"integrator": integrator, "C": 1000.0, "dt": 0.0005})
    term = p.terms["model"]
    assert p.contact.name == "custom" and p.integration.integrator == integrator
    assert term.status == "estimated" and f"nearest calibrated model {nearest}" in term.source
    assert term.value == pytest.approx(value)


def test_fixed_settings_are_kept_and_their_terms_reported(em: ErrorModel) -> None:
    """An uncalibrated C and dt: kept, the model term estimated from the nearest model
    (cheap, |ln 2| + |ln 0.3| away; sharp is a factor e farther): its 1 + 1 %."""
    p = plan(POINT, 0.2, error_model=em, fixed={"C": 1000.0, "dt": 0.0005, "seeds": 4,
                                                "strain_per_rate": 0.5})
    assert (p.model.C, p.integration.dt) == (1000.0, 0.0005)
    assert p.fixed == ("dt", "C", "seeds", "strain_per_rate")
    assert p.terms["model"].status == "estimated"
    assert "not calibrated" in p.terms["model"].source
    assert "nearest calibrated model cheap" in p.terms["model"].source
    assert p.terms["model"].value == pytest.approx(0.02)  # cheap: 1 + 1 %
    assert p.seeds == (1, 2, 3, 4) and not p.add_seeds
    assert p.ladder.block_error == 0.0 and p.ladder.strain_per_rate[0] == 0.5  # fixed strain


def test_initial_ladder_has_enough_rates_for_the_plateau_test(em: ErrorModel) -> None:
    """min_rates continues the ladder below initial_lowest, never below the floor."""
    data = copy.deepcopy(ERROR_MODEL)
    data["ladder"].update(min_rates=6, floor=0.003)
    p = plan(POINT, 0.2, error_model=ErrorModel.from_dict(data))
    assert p.ladder.rates == (0.05, 0.025, 0.0125, 0.00625, 0.00313)


def test_unstable_or_uncalibrated_models_are_never_chosen() -> None:
    """A cheaper model marked unstable, and one without bias entries, are skipped;
    fixing the unstable one is refused."""
    data = copy.deepcopy(ERROR_MODEL)
    data["models"] += [
        {"name": "broken", "integrator": "verlet", "dt": 0.008, "C": 10, "exponent": 0.5,
         "cpu_per_atom_step": 1e-8, "stable": False, "note": "lost atoms"},
        {"name": "unknown", "integrator": "verlet", "dt": 0.004, "C": 30, "exponent": 0.5,
         "cpu_per_atom_step": 1e-8}]
    em = ErrorModel.from_dict(data)
    assert plan(POINT, 0.2, error_model=em).contact.name == "cheap"
    with pytest.raises(ValueError, match=r"verlet dt 0\.008, C 10, n 0\.5 is unstable in the "
                                         r"error model \(lost atoms\)"):
        plan(POINT, 0.2, error_model=em, fixed={"integrator": "verlet", "dt": 0.008, "C": 10})
    fixed = plan(POINT, 0.2, error_model=em, fixed={"dt": 0.004, "C": 30})
    assert fixed.contact.name == "custom" and fixed.terms["model"].status == "estimated"
    # the nearest calibrated model is cheap (1 + 1 %), not sharp (0.2 + 0.3 %)
    assert fixed.terms["model"].value == pytest.approx(0.02)
    assert "nearest calibrated model cheap" in fixed.terms["model"].source


def test_uncalibrated_point_starts_at_the_least_seeds(em: ErrorModel) -> None:
    """Without a seed scatter measured at the point, the first round runs the least number
    of seeds (3, or --min-seeds) and the controller adds more from the measured bootstrap;
    the predicted statistics still use the largest scatter of the model (20 %)."""
    p = plan((0.7, 0.05), 0.1, error_model=em, systematics="report")
    assert p.seeds == (1, 2, 3) and p.add_seeds
    assert p.terms["statistics"].value == pytest.approx(0.2 / math.sqrt(3))
    assert "largest seed scatter" in p.terms["statistics"].source
    assert plan((0.7, 0.05), 0.1, error_model=em, systematics="report",
                min_seeds=5).seeds == tuple(range(1, 6))
    # where it is measured the planner predicts the number (9 at +-10 %, as above)
    assert len(plan(POINT, 0.1, error_model=em).seeds) == 9


def test_min_seeds_is_the_least_of_the_first_round(em: ErrorModel) -> None:
    """--min-seeds raises the first round (3 -> 7 at +-50 %) but never lowers the planner's
    number (9 at +-10 %); seeds may still be added, unlike a fixed --seeds."""
    p = plan(POINT, 0.5, error_model=em, min_seeds=7)
    assert p.seeds == tuple(range(1, 8)) and p.add_seeds and "seeds" not in p.fixed
    assert p.to_dict()["settings"]["min_seeds"] == 7
    assert plan(POINT, 0.1, error_model=em, min_seeds=4).seeds == tuple(range(1, 10))
    assert plan(POINT, 0.5, error_model=em).to_dict()["settings"]["min_seeds"] is None
    per_seed = p.cpu_seconds_per_seed
    with pytest.raises(ValueError, match=r"allows 6 seed\(s\).*but 7 are needed"):
        plan(POINT, 0.5, error_model=em, min_seeds=7, max_cpu_hours=6.5 * per_seed / 3600)


def test_systematics_report_bounds_the_precision_only(em: ErrorModel) -> None:
    """At +-1 % with verlet fixed, `count` is refused (the model term alone is 1.4 %);
    `report` keeps it: statistics and extrapolation share the whole target, the model and
    finite-size terms are reported (measured) but get no share."""
    with pytest.raises(ValueError, match=r"target_error = 0\.01 is unreachable"):
        plan(POINT, 0.01, error_model=em, fixed={"integrator": "verlet"})
    p = plan(POINT, 0.01, error_model=em, fixed={"integrator": "verlet"}, systematics="report")
    assert p.contact.name == "cheap" and p.counted == ("statistics", "extrapolation")
    assert p.shares["statistics"] == pytest.approx(0.01 / math.sqrt(2))
    assert p.terms["model"].value == pytest.approx(math.hypot(0.01, 0.01))
    assert p.terms["model"].measured and p.terms["finite_size"].measured
    assert p.predicted_counted <= 0.01 * (1 + 1e-9) < p.predicted_total
    d = p.to_dict()
    assert d["systematics"] == "report" and d["shares"]["model"] is None
    assert d["predicted"]["systematic"] == pytest.approx(p.predicted_systematic)
    assert "(reported, not counted)" in p.describe()
    assert "statistics (+) extrapolation; --systematics report" in p.describe()
    # unfixed settings: chosen by the count rule (the sharp model within half the target)
    assert plan(POINT, 0.02, error_model=em, systematics="report").contact.name == "sharp"


@pytest.mark.parametrize(("strain", "transient", "point", "adaptive", "value", "status", "rule"), [
    (0.4, 0.1, POINT, False, 0.0, "measured", "zero by definition"),
    (0.8, 0.2, POINT, False, math.hypot(0.005, 0.005), "measured", "measured at phi 0.8"),
    # another point: the largest |bias| + noise of the ladder (0.02 + 0.01 at phi 0.7)
    (0.8, 0.2, (0.75, 0.01), False, 0.03, "estimated", "largest |bias| + noise"),
    # no entry of the ladder: the nearest calibrated strain (0.8; 0.4 is the reference)
    (1.0, 0.2, POINT, False, 0.03, "estimated", "nearest calibrated strain, 0.8"),
    (0.5, 0.1, POINT, False, 0.0, "estimated", "nearest calibrated strain, 0.4"),
    # adaptive rungs: the fixed ladder's term at their least strain, never measured
    (0.8, 0.2, POINT, True, math.hypot(0.005, 0.005), "estimated", "adaptive rungs"),
])
def test_protocol_term_measured_estimated_or_zero(em: ErrorModel, strain: float,
                                                  transient: float,
                                                  point: tuple[float, float], adaptive: bool,
                                                  value: float, status: str,
                                                  rule: str) -> None:
    term = em.protocol_term(strain, transient, *point, 6.0, adaptive)
    assert term.name == "protocol" and term.value == pytest.approx(value)
    assert term.status == status and rule in term.source


def test_protocol_term_counted_or_reported(em: ErrorModel) -> None:
    """A fixed strain 0.8, transient 0.2 (protocol 0.71 %, measured): with `count` it
    takes its part of the target (the statistical share shrinks); with `report` it is
    reported beside the target, in the systematic sum, without a share."""
    fixed = {"strain_per_rate": 0.8, "transient_strain": 0.2}
    prot = math.hypot(0.005, 0.005)
    p = plan(POINT, 0.2, error_model=em, fixed=fixed)
    assert p.terms["protocol"].measured and p.terms["protocol"].value == pytest.approx(prot)
    assert "protocol" in p.counted and p.shares["protocol"] == pytest.approx(0.1)
    assert p.shares["statistics"] == pytest.approx(
        math.sqrt(0.2**2 - 2 * 2e-4 - prot**2) / math.sqrt(2))
    assert p.predicted_total == pytest.approx(math.sqrt(
        sum(p.terms[t].value ** 2 for t in ("statistics", "extrapolation")) + 4e-4 + prot**2))
    d = p.to_dict()
    assert d["predicted"]["protocol"]["status"] == "measured"
    r = plan(POINT, 0.2, error_model=em, fixed=fixed, systematics="report")
    assert "protocol" not in r.counted and r.to_dict()["shares"]["protocol"] is None
    assert r.shares["statistics"] == pytest.approx(0.2 / math.sqrt(2))
    assert r.predicted_systematic == pytest.approx(math.sqrt(4e-4 + prot**2))
    line = [x for x in r.describe().splitlines() if x.startswith("  protocol")]
    assert len(line) == 1 and "(reported, not counted)" in line[0] and "measured" in line[0]


def test_fixed_ladder_whose_protocol_term_reaches_the_target_is_refused() -> None:
    """A ladder bias of 20 % at the fixed strain: `count` refuses +-10 % naming the ladder
    options; `report` keeps the ladder and reports the term."""
    data = copy.deepcopy(ERROR_MODEL)
    data["ladder_bias"][0]["value"] = 0.2
    em = ErrorModel.from_dict(data)
    fixed = {"strain_per_rate": 0.8, "transient_strain": 0.2}
    with pytest.raises(ValueError, match=r"target_error = 0\.1 is unreachable: the protocol "
                                         r"error 20 % \(measured\).*leave out "
                                         r"--strain-per-rate --transient-strain"):
        plan(POINT, 0.1, error_model=em, fixed=fixed)
    r = plan(POINT, 0.1, error_model=em, fixed=fixed, systematics="report")
    assert r.terms["protocol"].value == pytest.approx(math.hypot(0.2, 0.005))


def _two_ladders(bias: float, scatter_of_both: bool = True) -> ErrorModel:
    """The reference ladder at strain 0.8 (transient 0.2, 10 % per seed) and the cheaper
    strain 0.4 (transient 0.1, 20 % per seed) with a ladder bias of ``bias`` +- 1 %."""
    data = copy.deepcopy(ERROR_MODEL)
    data["reference"].update(strain_per_rate=0.8, transient_strain=0.2)
    data["ladder_bias"] = [{"phi": 0.8, "eps": 0.01, "length": 6, "strain_per_rate": 0.4,
                            "transient_strain": 0.1, "value": bias, "noise": 0.01}]
    if scatter_of_both:
        data["seed_scatter"] = [
            {"phi": 0.8, "eps": 0.01, "length": 6, "strain_per_rate": 0.4,
             "transient_strain": 0.1, "rel_sd": 0.2},
            {"phi": 0.8, "eps": 0.01, "length": 6, "strain_per_rate": 0.8,
             "transient_strain": 0.2, "rel_sd": 0.1}]
    return ErrorModel.from_dict(data)


def test_planner_prefers_the_reference_ladder_when_the_cheaper_is_biased() -> None:
    """At +-20 % both ladders need the least 3 seeds, so strain 0.4 costs half; with a
    ladder bias of 0.1 % it is chosen (its term counted, measured), with 20 % (above its
    share of 10 %) it is not: the reference ladder, at twice the cost."""
    small = plan(POINT, 0.2, error_model=_two_ladders(0.001))
    assert small.ladder.strain_per_rate[0] == pytest.approx(0.4)
    assert small.terms["protocol"].value == pytest.approx(math.hypot(0.001, 0.01))
    assert small.terms["protocol"].measured
    big = plan(POINT, 0.2, error_model=_two_ladders(0.2))
    assert big.ladder.strain_per_rate[0] == pytest.approx(0.8)
    assert big.ladder.transient_strain == pytest.approx(0.2)
    assert big.terms["protocol"].value == 0 and "zero by definition" in \
        big.terms["protocol"].source
    options = big.to_dict()["ladder_options"]
    assert [(o["strain_per_rate"], o["adaptive"], o["chosen"]) for o in options] == [
        (0.4, True, False), (0.4, False, False), (0.8, False, True)]
    assert options[1]["protocol"] == pytest.approx(math.hypot(0.2, 0.01))
    assert big.cpu_seconds == pytest.approx(2 * options[1]["cpu_seconds"])
    assert "protocol 20 % (measured)" in big.describe()
    # report mode chooses the ladder by the same rule (the term is only reported)
    assert plan(POINT, 0.2, error_model=_two_ladders(0.2),
                systematics="report").ladder.strain_per_rate[0] == pytest.approx(0.8)


@pytest.mark.parametrize("point", [POINT, (0.75, 0.01)], ids=["calibrated", "elsewhere"])
def test_reference_ladder_is_the_fallback(point: tuple[float, float]) -> None:
    """Only the adaptive rungs are priced (no seed scatter with a transient): their
    protocol term (20 % at the point, 21 % elsewhere) breaks its share, so the planner
    adds the reference ladder and takes it."""
    p = plan(point, 0.2, error_model=_two_ladders(0.2, scatter_of_both=False))
    assert [(o["strain_per_rate"], o["adaptive"], o["chosen"]) for o in p.ladder_options] == [
        (0.4, True, False), (0.8, False, True)]
    assert p.ladder.block_error == 0 and p.terms["protocol"].value == 0


def test_shipped_error_model_loads() -> None:
    """The package data file is found through importlib.resources and is valid."""
    em = load_error_model()
    assert em.models and em.default_length == 20
    p = plan(POINT, 0.05, error_model=em)
    assert p.length == 20 and len(p.seeds) >= 3


BAD_PLANS = [
    ({"target": 0.0}, r"target_error = 0\.0 is outside \(0, 1\).*--target-error 0\.05"),
    ({"target": 1.0}, r"target_error = 1\.0 is outside \(0, 1\)"),
    ({"target": -0.05}, r"target_error = -0\.05 is outside"),
    ({"max_cpu_hours": -1.0}, r"max_cpu_hours = -1\.0 is outside \(0, inf\).*--max-cpu-hours"),
    ({"max_cpu_hours": 1e-9}, r"max_cpu_hours = 1e-09 allows 0 seed\(s\).*3 are needed"),
    ({"fixed": {"seeds": 2}}, r"seeds = 2 is below 3.*--seeds 3"),
    ({"fixed": {"rates": (0.05, 0.02)}}, r"rates = \(0\.05, 0\.02\) has 2 value.*at least 3"),
    ({"fixed": {"exponent": 1.5}}, r"exponent = 1\.5 is not calibrated.*leave --exponent out"),
    ({"fixed": {"length": 5.0}}, r"length = 5 is below every box length calibrated.*--length 6"),
    ({"fixed": {"shape": "round"}}, r"cannot fix shape in target mode; allowed:"),
    ({"target": 0.01, "fixed": {"integrator": "verlet"}},
     r"target_error = 0\.01 is unreachable: the model error 1\.4 %.*--integrator"),
    ({"min_seeds": 2}, r"min_seeds = 2 is below 3.*--min-seeds 3 or more"),
    ({"min_seeds": 4, "fixed": {"seeds": 5}},
     r"min_seeds = 4 and seeds = 5 are both given.*give only one"),
    ({"systematics": "ignore"}, r"systematics = 'ignore' is not one of count, report"),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD_PLANS)
def test_planner_refuses_bad_input(em: ErrorModel, kwargs: dict[str, Any],
                                   message: str) -> None:
    args = {"target": 0.2, **kwargs}
    with pytest.raises(ValueError, match=message):
        plan(POINT, args.pop("target"), error_model=em, **args)


# -------------------------------------------------------------------------- CLI


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "wetgran.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_dry_run_prints_the_plan(tmp_path: Path, em_file: Path, em: ErrorModel) -> None:
    res = _cli("measure", "--phi", "0.8", "--eps", "0.01", "--target-error", "0.1",
               "--error-model", str(em_file), "--jobs", "2", "--dry-run", "--out", "x.h5",
               cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    expected = plan(POINT, 0.1, error_model=em, jobs=2)
    out = res.stdout
    assert "contact model: verlet dt 0.001, C 300" in out
    assert "seeds: 9 to start" in out
    most = expected.cpu_seconds * expected.cpu_seconds_per_seed_max \
        / expected.cpu_seconds_per_seed
    assert f"first round: {expected.cpu_seconds / 3600:.3g} to {most / 3600:.3g} CPU-h" in out
    for term in ("statistics", "extrapolation", "model", "finite_size", "protocol", "total"):
        assert term in out
    assert "at --jobs 2" in out and "dry run: nothing was run" in out
    assert not (tmp_path / "x.h5").exists()

    res = _cli("sweep", "--phi", "0.8,0.75", "--eps", "0.01", "--target-error", "0.1",
               "--error-model", str(em_file), "--dry-run", "--json", "--C", "300",
               cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    plans = json.loads(res.stdout)["plans"]
    assert [p["settings"]["n_particles"] for p in plans] == [36, 34]
    assert plans[0]["fixed"] == ["C"]
    assert plans[0]["predicted"]["model"]["status"] == "measured"
    assert plans[1]["predicted"]["model"]["status"] == "estimated"

    config = tmp_path / "sweep.toml"
    config.write_text(f'phi = [0.8]\neps = [0.01]\ntarget_error = 0.1\ndry_run = true\n'
                      f'error_model = "{em_file}"\nseeds = 5\n')
    res = _cli("sweep", "--config", str(config), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "seeds: 5 to start (fixed)" in res.stdout


BAD_CLI = [
    (["--target-error", "0"], r"target_error = 0\.0 is outside \(0, 1\)"),
    (["--target-error", "1.5"], r"target_error = 1\.5 is outside \(0, 1\)"),
    (["--target-error", "0.1", "--max-cpu-hours", "-2"], r"max_cpu_hours = -2\.0 is outside"),
    (["--dry-run"], r"--dry-run, --error-model needs --target-error: give e\.g\."),
    (["--target-error", "0.01", "--C", "300", "--integrator", "verlet"],
     r"target_error = 0\.01 is unreachable.*leave out --integrator --C"),
    (["--target-error", "0.1", "--dask-scheduler", "tcp://x:1"],
     r"--dask-scheduler is not supported with --target-error"),
    (["--target-error", "0.1", "--min-seeds", "2"], r"min_seeds = 2 is below 3"),
    (["--target-error", "0.1", "--min-seeds", "4", "--seeds", "5"],
     r"min_seeds = 4 and seeds = 5 are both given"),
    (["--min-seeds", "4", "--systematics", "report"],
     r"--min-seeds, --systematics needs --target-error"),
]


@pytest.mark.parametrize(("args", "message"), BAD_CLI)
def test_cli_bad_target_input_one_line(tmp_path: Path, em_file: Path, args: list[str],
                                       message: str, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process (the same ``main`` as the command; one subprocess case below)."""
    monkeypatch.chdir(tmp_path)
    code = main(["measure", "--phi", "0.8", "--eps", "0.01", "--error-model", str(em_file),
                 *args])
    assert code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("wetgran measure: error: ")
    assert re.search(message, lines[0]), lines[0]
    assert not list(tmp_path.glob("*.h5"))


def test_cli_bad_target_exits_2_without_traceback(tmp_path: Path, em_file: Path) -> None:
    res = _cli("measure", "--phi", "0.8", "--eps", "0.01", "--error-model", str(em_file),
               "--target-error", "1.5", cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "wetgran measure: error: target_error = 1.5 is outside (0, 1): the target is the "
        "relative error of sigma_y (0.05 for +-5 %); choose e.g. --target-error 0.05"]


# ------------------------------------------------------------------- controller


def test_target_met_stops_and_records(tmp_path: Path, em: ErrorModel) -> None:
    """At +-90 % the total error is under the target after a few rounds: stop, met, and
    the stored record and JSON carry the total error and the split.  (The 36 disks of the
    test box on a 3-rate ladder: dropping the slowest rate moves sigma_y by about 50 %,
    with a noise of about as much, so +-50 % is not reached once that noise is counted.)"""
    out = tmp_path / "t.h5"
    r = measure_to_target(POINT, out, 0.9, error_model=em, **RUN)
    assert r.met and not [f for f in r.flags if f.startswith("target_not_met")]
    assert r.rounds[-1].decision == "stop" and "<= target 90 %" in r.rounds[-1].reason
    extends = sum("extend" in rd.decision for rd in r.rounds[:-1])
    assert len(r.measurement.rates) == 3 + extends
    assert r.total <= 0.9
    assert r.sigma_y_err == pytest.approx(r.total * r.sigma_y)
    assert r.sigma_y_err >= r.stat_err  # the total, never only the statistics
    assert r.split["extrapolation"].measured and r.split["model"].measured
    rf = ResultsFile(out)
    # the runs' own cpu_time (a continued run's includes its parent's)
    cpu = sum(rf.read_run(rid)["data"]["cpu_time"] for rid in r.run_ids)
    assert r.cpu_seconds == pytest.approx(cpu) and cpu > 0
    stored = rf.read_group(f"targets/{KEY}")
    record = json.loads(stored["record"])
    assert stored["sigma_y_err"] == pytest.approx(r.sigma_y_err)
    assert record["met"] and len(record["rounds"]) == len(r.rounds)
    assert record["achieved"]["model"]["status"] == "measured"
    assert set(record["achieved"]["protocol"]) >= {"value", "status", "source"}
    assert record["predicted"]["statistics"]["status"] == "predicted"
    assert rf.read_group(f"measurements/{KEY}")["sigma_y_err"] == pytest.approx(r.sigma_y_err)
    # the exported point: the total error, and no fixed-strain command posing as its rerun
    from wetgran.phase_data import export_phase_diagram

    point = export_phase_diagram([out], tmp_path / "pd.json")["points"][0]
    assert point["sigma_y_err"] == pytest.approx(r.sigma_y_err)
    assert point["command"] is None and "error model was passed as an object" in \
        point["command_note"]
    js = r.to_json()
    json.dumps(js, allow_nan=False)
    assert js["sigma_y_err"] == pytest.approx(r.sigma_y_err)
    assert js["sigma_y_stat_err"] == pytest.approx(r.stat_err)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """+-5 % with 3 fixed seeds: the 3-rate ladder has no plateau within the 3.2 % share
    (dropping 0.0125 moves sigma_y by far more), so every seed gets 0.00625, the floor;
    there the extrapolation is still above its share (or, failing that, the statistics
    with the fixed seeds): two rounds, not met."""
    out = tmp_path_factory.mktemp("reference") / "ref.h5"
    return measure_to_target(POINT, out, 0.05, error_model=ErrorModel.from_dict(ERROR_MODEL),
                             fixed={"seeds": 3}, **RUN)


def test_extension_to_the_floor_then_a_flag(reference: Any) -> None:
    r = reference
    assert not r.met
    assert [rd.decision for rd in r.rounds] == ["extend", "stop"]
    assert "add rate 0.00625" in r.rounds[0].reason
    assert tuple(r.measurement.rates) == (0.05, 0.025, 0.0125, 0.00625)
    flag = [f for f in r.flags if f.startswith("target_not_met")]
    assert len(flag) == 1
    assert "at the floor 0.00625" in flag[0] or "fixed --seeds 3" in flag[0]
    assert r.split["extrapolation"].measured and math.isfinite(r.sigma_y)
    # the extrapolation term is the change with its noise, never below the noise
    ext = r.split["extrapolation"]
    assert ext.value == pytest.approx(math.hypot(ext.bias, ext.noise)) and ext.noise > 0


def test_budget_stops_before_a_round_that_would_exceed_it(tmp_path: Path,
                                                          em: ErrorModel) -> None:
    """A budget of 3 seeds of the first round: the extension round is not started.

    Ladder 0.05, 0.01, 0.002 (ratio 0.2): the extension to 0.0004 costs 4 x the whole
    first round, and the prediction is scaled by measured / predicted CPU time, so
    used + next = 5 x used exceeds the budget (1.02 x the predicted first round) as
    long as the first round's CPU time is above 0.2 x its prediction (0.6 x here)."""
    data = copy.deepcopy(ERROR_MODEL)
    data["ladder"].update(ratio=0.2, initial_lowest=0.002, floor=0.0004)
    em = ErrorModel.from_dict(data)
    per_seed = plan(POINT, 0.05, error_model=em).cpu_seconds_per_seed
    r = measure_to_target(POINT, tmp_path / "t.h5", 0.05, error_model=em, fixed={"seeds": 3},
                          max_cpu_hours=3.05 * per_seed / 3600, **RUN)
    assert not r.met and len(r.rounds) == 1
    flag = [f for f in r.flags if f.startswith("target_not_met")]
    assert len(flag) == 1 and "budget" in flag[0] and "--max-cpu-hours" in flag[0]
    assert r.rounds[0].decision == "stop" and "add rate 0.0004" not in r.rounds[0].reason
    assert len(ResultsFile(tmp_path / "t.h5").finished_runs()) == 3  # nothing more ran


def test_unstable_run_stops_without_sigma_y(tmp_path: Path, em: ErrorModel) -> None:
    r = measure_to_target(POINT, tmp_path / "t.h5", 0.5, error_model=em,
                          guard=GuardParams(guard_overlap=1e-4), **RUN)
    assert not r.met and math.isnan(r.sigma_y) and math.isnan(r.sigma_y_err)
    assert any(f.startswith("unstable:") for f in r.flags)
    assert len(r.rounds) == 1 and "run guard" in r.rounds[0].reason
    assert r.to_json()["sigma_y"] is None


class _Interrupt(Exception):
    pass


def _stored(out: Path) -> dict[str, tuple[str, float]]:
    """``finished_utc`` and ``cpu_time`` of every run stored in ``out``."""
    meta = ResultsFile(out).run_metadata() if out.exists() else {}
    return {rid: (m["finished_utc"], float(m["attrs"]["cpu_time"])) for rid, m in meta.items()}


@pytest.mark.parametrize("stop_after", [1, 4], ids=["first-run", "first-extension"])
def test_interrupted_target_run_resumes_to_the_same_result(tmp_path: Path, em: ErrorModel,
                                                           stop_after: int, reference: Any,
                                                           count_runs: list[int]) -> None:
    """Interrupt once ``stop_after`` runs are stored (1: in round 0; 4: the first child of
    the extension round), rerun the same call: the result equals an uninterrupted run in
    another file to the last digit, and the rerun computes only the runs that were not
    stored (the stored ones keep their ``finished_utc`` and ``cpu_time``).

    Fails when the resume recomputes the stored runs (``run_all`` and ``extend_runs``
    treating nothing as stored), checked."""
    out = tmp_path / "t.h5"

    def interrupt(done: int, total: int) -> None:
        if out.exists() and len(ResultsFile(out).finished_runs()) >= stop_after:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        measure_to_target(POINT, out, 0.05, error_model=em, fixed={"seeds": 3},
                          progress=interrupt, **RUN)
    before = _stored(out)
    assert len(before) == stop_after
    count_runs.clear()
    resumed = measure_to_target(POINT, out, 0.05, error_model=em, fixed={"seeds": 3}, **RUN)
    assert resumed.sigma_y == reference.sigma_y
    assert resumed.sigma_y_err == reference.sigma_y_err
    assert resumed.run_ids == reference.run_ids
    assert [r.to_dict()["decision"] for r in resumed.rounds] == \
        [r.to_dict()["decision"] for r in reference.rounds]
    after = _stored(out)
    assert {rid: after[rid] for rid in before} == before
    new = ResultsFile(out).run_metadata()
    computed = sorted(new[rid]["params"]["system"]["seed"] for rid in set(after) - set(before))
    assert sorted(count_runs) == computed and computed


MET_CLI = ("measure", "--phi", "0.8", "--eps", "0.01", "--target-error", "0.9",
           "--dump-frames", "0", "--quiet", "--json", "--jobs", "2", "--out", "t.h5")
"""The met run of :func:`test_target_met_stops_and_records` through the CLI on 2 workers
(``--error-model`` added): rounds of 3, 6 and 12 seeds, the last two adding seeds."""


@pytest.fixture(scope="module")
def met_cli(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """The uninterrupted :data:`MET_CLI` run: its ``--json`` output and its results file."""
    cwd = tmp_path_factory.mktemp("met_cli")
    em_path = cwd / "em.json"
    em_path.write_text(json.dumps(ERROR_MODEL))
    res = _cli(*MET_CLI, "--error-model", str(em_path), cwd=cwd)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout), cwd / "t.h5"


def _stored_count(out: Path) -> int:
    return len(ResultsFile(out).finished_runs()) if out.exists() else 0


def _kill_when_stored(cmd: list[str], cwd: Path, out: Path, count: int) -> None:
    """Start ``cmd`` in its own process group and SIGKILL the group (the command and its
    workers) as soon as ``out`` holds ``count`` runs."""
    with (cwd / "killed.stderr").open("w") as err:
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while _stored_count(out) < count:
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, "no runs stored in time"
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL


@pytest.mark.parametrize(("kill_at", "round_seeds"), [(1, (0, 3)), (7, (6, 12))],
                         ids=["first-round", "add-seeds-round"])
def test_killed_target_run_resumes_without_recomputing(tmp_path: Path, em_file: Path,
                                                       met_cli: tuple[dict[str, Any], Path],
                                                       kill_at: int,
                                                       round_seeds: tuple[int, int]) -> None:
    """SIGKILL a ``wetgran measure --target-error ... --jobs 2`` (and its workers) inside a
    round (``round_seeds``: strictly between the seeds before the round and after it;
    the second case is in the round that adds seeds 7 to 12), rerun the same command:
    it computes exactly the runs that were not stored (recorded in every process by
    ``logged_cli.py``), the stored runs keep their ``finished_utc`` and ``cpu_time``, and
    the result equals the uninterrupted run's to the last digit.

    Fails when the resume recomputes stored runs (``run_all`` treating nothing as stored:
    the record of computed runs), and when it stores them again (the pool's outputs
    always overwriting: ``finished_utc`` and ``cpu_time`` change), both checked."""
    reference, ref_file = met_cli
    assert [r["n_seeds"] for r in reference["target"]["rounds"]] == [3, 6, 12]
    out = tmp_path / "t.h5"
    args = [*MET_CLI, "--error-model", str(em_file)]
    _kill_when_stored([sys.executable, "-m", "wetgran.cli", *args], tmp_path, out, kill_at)
    before = _stored(out)
    assert round_seeds[0] < len(before) < round_seeds[1], "killed outside the round"

    log = tmp_path / "computed.log"
    res = subprocess.run([sys.executable, str(Path(__file__).with_name("logged_cli.py")),
                          str(log), *args], capture_output=True, text=True, cwd=tmp_path,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    computed = log.read_text().split() if log.exists() else []
    every = ResultsFile(ref_file).finished_runs()
    assert len(computed) == len(set(computed)), "a run was computed twice"
    assert set(computed) == every - set(before)
    after = _stored(out)
    assert set(after) == every
    assert {rid: after[rid] for rid in before} == before

    resumed = json.loads(res.stdout)
    for key in ("sigma_y", "sigma_y_err", "sigma_y_stat_err", "offsets", "seeds", "run_ids"):
        assert resumed[key] == reference[key], key

    def rounds(out: dict[str, Any]) -> list[tuple[Any, ...]]:
        return [(r["n_seeds"], r["sigma_y"], r["errors"], r["decision"], r["reason"])
                for r in out["target"]["rounds"]]

    assert rounds(resumed) == rounds(reference)
    assert resumed["target"]["met"] and resumed["target"]["achieved"] == \
        reference["target"]["achieved"]


def test_sweep_runs_points_in_lockstep(tmp_path: Path, em: ErrorModel,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Two points, one results file: each gets its own record; the second point is
    away from the calibration, so its model and box terms are estimated.  Lockstep: every
    round runs the new seeds of all points still going in one call of the worker pool
    (``run_all``), so the first call holds both points' first seeds, and there are as
    many calls as rounds of the longer point.

    Fails when the points are measured one after the other (checked)."""
    import wetgran.target.controller as wt
    from wetgran.target import sweep_to_target

    calls: list[list[tuple[float, int]]] = []
    real = wt.run_all

    def spy(params: list[Any], *args: Any, **kwargs: Any) -> list[str]:
        calls.append([(p.system.phi, p.system.seed) for p in params])
        return real(params, *args, **kwargs)

    monkeypatch.setattr(wt, "run_all", spy)
    out = tmp_path / "s.h5"
    results = sweep_to_target([(0.8, 0.01), (0.75, 0.01)], out, 0.5, error_model=em, **RUN)
    first = [s for r in results for s in r.plan.seeds]
    assert sorted(calls[0]) == sorted([(0.75, s) for s in results[1].plan.seeds]
                                      + [(0.8, s) for s in results[0].plan.seeds])
    assert len(first) == len(calls[0])
    assert len(calls) == max(len(r.rounds) for r in results)
    for k, call in enumerate(calls):  # a point takes part while it has not stopped
        assert {phi for phi, _ in call} <= {r.point.phi for r in results
                                             if len(r.rounds) > k}
    assert [r.point.key for r in results] == [KEY, "phi0.75_eps0.01_L6"]
    rf = ResultsFile(out)
    for r in results:
        assert r.rounds[-1].decision == "stop"
        assert set(r.run_ids) <= rf.finished_runs()
        assert json.loads(rf.read_group(f"targets/{r.point.key}")["record"])["target"] == 0.5
    assert results[0].split["model"].status == "measured"
    assert results[1].split["model"].status == "estimated"
    assert not set(results[0].run_ids) & set(results[1].run_ids)


def test_cli_target_run_json(met_cli: tuple[dict[str, Any], Path]) -> None:
    """A met run (+-90 %, as in test_target_met_stops_and_records) through the CLI."""
    out = met_cli[0]
    target = out["target"]
    assert target["met"] and target["target"] == 0.9
    assert out["sigma_y_err"] == pytest.approx(target["achieved"]["total"] * out["sigma_y"])
    assert set(target["achieved"]) == {"statistics", "extrapolation", "model", "finite_size",
                                       "protocol", "counted", "systematic", "total"}
    # --systematics count (the default): the error bounded is the total of all four
    assert out["systematics"] == target["systematics"] == "count"
    assert out["sigma_y_total_err"] == pytest.approx(out["sigma_y_err"])
    assert out["sigma_y_sys_err"] == pytest.approx(
        target["achieved"]["systematic"] * out["sigma_y"])
    assert target["settings"]["contact_model"] == "cheap"


def test_exported_target_point_reproduces_its_plan(tmp_path: Path, em_file: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """A target run with --systematics report and --min-seeds: the record says which error
    is which; the export carries the split and a command that, parsed by the CLI, gives
    the stored plan; `wetgran report` reads the exported file."""
    import shlex

    from wetgran.options import build_parser, merged, target_plans
    from wetgran.phase_data import export_phase_diagram, replan

    monkeypatch.chdir(tmp_path)
    res = _cli("measure", "--phi", "0.8", "--eps", "0.01", "--target-error", "0.5",
               "--systematics", "report", "--min-seeds", "4", "--C", "300",
               "--error-model", str(em_file), "--dump-frames", "0", "--quiet", "--json",
               "--jobs", "2", "--out", "t.h5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    rec = out["target"]
    achieved = rec["achieved"]
    assert rec["systematics"] == out["systematics"] == "report" and rec["met"]
    assert rec["rounds"][0]["n_seeds"] == 4  # the first round: at least --min-seeds
    assert out["sigma_y_err"] == pytest.approx(achieved["counted"] * out["sigma_y"])
    assert achieved["counted"] == pytest.approx(math.hypot(achieved["statistics"]["value"],
                                                           achieved["extrapolation"]["value"]))
    assert out["sigma_y_sys_err"] == pytest.approx(achieved["systematic"] * out["sigma_y"])
    assert out["sigma_y_total_err"] == pytest.approx(math.hypot(out["sigma_y_err"],
                                                                out["sigma_y_sys_err"]))
    assert "statistics (+) extrapolation" in rec["sigma_y_err_is"]

    doc = export_phase_diagram([tmp_path / "t.h5"], tmp_path / "pd.json")
    point = doc["points"][0]
    for name in ("phi", "eps", "length", "seeds", "sigma_y", "sigma_y_err", "offsets",
                 "principal", "energy_balance", "flags", "cpu_seconds", "command"):
        assert name in point, name
    assert point["sigma_y_err"] == pytest.approx(out["sigma_y_err"])
    assert point["sigma_y_sys_err"] == pytest.approx(out["sigma_y_sys_err"])
    assert point["sigma_y_total_err"] == pytest.approx(out["sigma_y_total_err"])
    split = point["target"]["split"]
    assert set(split) == {"statistics", "extrapolation", "model", "finite_size", "protocol"}
    assert split["model"]["status"] == "measured" and split["statistics"]["measured"]
    # the adaptive rungs on the reference ladder's strain and transient: zero, estimated
    assert split["protocol"]["value"] == 0 and split["protocol"]["status"] == "estimated"
    assert point["target"]["systematics"] == "report"

    cmd = shlex.split(point["command"])
    assert cmd[:2] == ["wetgran", "measure"] and cmd[-2:] == ["--out", f"{KEY}.h5"]
    for option in ("--target-error", "--systematics", "--min-seeds", "--first-seed", "--C",
                   "--error-model"):
        assert option in cmd, option
    assert cmd[cmd.index("--dump-frames") + 1] == "0"  # as run: the banding flag needs them
    opts = merged(build_parser().parse_args(cmd[1:]))
    first = target_plans(opts, [opts["phi"]], [opts["eps"]])[0]
    again = first.to_dict()
    for key in ("target", "settings", "systematics", "shares", "predicted", "error_model"):
        assert again[key] == rec[key], key
    assert set(again["fixed"]) == set(rec["fixed"]) | {"first_seed"}
    assert {first.run_params(s).run_id for s in first.seeds} <= \
        ResultsFile(tmp_path / "t.h5").finished_runs()
    # the planner's inputs are stored with the point; replanned from them or, for a point
    # exported without them, from its command: the same plan (jobs only in the inputs)
    assert point["target"]["plan_inputs"] == {
        "target": 0.5, "fixed": {"C": 300.0}, "jobs": 2, "max_cpu_hours": None,
        "min_seeds": 4, "systematics": "report", "error_model": str(em_file)}
    em = load_error_model(em_file)
    stored = replan(point, em).to_dict()
    older = dict(point, target={k: v for k, v in point["target"].items() if k != "plan_inputs"})
    from_command = replan(older, em).to_dict()
    assert stored["cost"].pop("jobs") == 2 and from_command["cost"].pop("jobs") == 1
    for d in (stored, from_command):
        d["cost"].pop("wall_seconds")
    # the stored inputs fix what the measurement fixed; the command also names the first seed
    assert stored.pop("fixed") == rec["fixed"] == ["C"]
    assert from_command.pop("fixed") == ["C", "first_seed"]
    assert stored.pop("fixed_values") == rec["fixed_values"]
    assert from_command.pop("fixed_values") == {**rec["fixed_values"], "first_seed": 1}
    assert stored == from_command

    assert main(["report", str(tmp_path / "pd.json"), "--outdir", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "report.md").exists()


@pytest.mark.parametrize("ranks", [1, 2, 4])
def test_ranks_per_run_divide_the_wall_time_not_the_cpu_time(em: ErrorModel,
                                                               ranks: int) -> None:
    """A run on R ranks costs its wall time x R CPU seconds: the predicted CPU seconds stay,
    the wall time is divided by R; the record names the ranks only when > 1."""
    from dataclasses import replace

    one = plan(POINT, 0.2, error_model=em, jobs=2)
    p = replace(one, ranks_per_run=ranks)
    assert p.cpu_seconds == one.cpu_seconds
    assert p.wall_seconds == pytest.approx(one.wall_seconds / ranks, rel=1e-12)
    cost = p.to_dict()["cost"]
    assert cost.get("ranks_per_run", 1) == ranks and ("ranks_per_run" in cost) == (ranks > 1)
    assert ("--ranks-per-run" in p.describe()) == (ranks > 1)


def test_dry_run_with_ranks_per_run(em_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["measure", "--phi", "0.8", "--eps", "0.01", "--target-error", "0.2",
                 "--error-model", str(em_file), "--jobs", "1", "--ranks-per-run", "2",
                 "--dry-run", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    cost, seeds = doc["cost"], doc["settings"]["seeds"]
    assert cost["ranks_per_run"] == 2 and cost["jobs"] == 1
    assert cost["wall_seconds"] == pytest.approx(len(seeds) * cost["cpu_seconds_per_seed"] / 2,
                                                 rel=1e-12)


# ----------------------------------------------- a larger box: model entries of the smaller


def test_a_larger_box_takes_the_model_entries_of_the_smaller(em: ErrorModel) -> None:
    """The model term is a property of the contacts: at L 12 the entries of L 6 stand,
    measured, and the source says so; the finite-size term of L 12 is the bound of L 6
    until an entry of L 12 (against a larger box) is calibrated, then it is measured."""
    cheap = next(m for m in em.models if m.name == "cheap")
    term = em.model_term(cheap, *POINT, 12.0)
    assert term is not None and term.status == "measured"
    assert term.value == pytest.approx(math.hypot(0.01, 0.01))
    assert "L 6" in term.source and "independent of the box" in term.source
    assert em.finite_size_term(*POINT, 12.0).status == "estimated"
    data = copy.deepcopy(ERROR_MODEL)
    data["finite_size"].append({"phi": 0.8, "eps": 0.01, "length": 12, "against": 24,
                                "value": 0.002, "noise": 0.002})
    fs = ErrorModel.from_dict(data).finite_size_term(*POINT, 12.0)
    assert fs.status == "measured" and fs.value == pytest.approx(math.hypot(0.002, 0.002))
    p = plan(POINT, 0.05, fixed={"length": 12.0}, error_model=ErrorModel.from_dict(data))
    assert p.length == 12.0
    assert {p.terms[t].status for t in ("model", "finite_size")} == {"measured"}


def test_a_target_out_of_reach_in_the_default_box_moves_to_a_measured_larger_one() -> None:
    em = load_error_model()
    # +-2 % at (0.8, 0.01): L 20's finite-size term alone is about 4 %, L 40's (against
    # L 80) is measured at about 1 %: the plan takes L 40
    p = plan((0.8, 0.01), 0.02, error_model=em)
    assert p.length == 40 and p.terms["finite_size"].status == "measured"
    assert p.terms["finite_size"].value < 0.02 < em.finite_size_term(0.8, 0.01, 20).value
    # a box that reaches the target keeps it: +-5 % stays at L 20
    assert plan((0.8, 0.01), 0.05, error_model=em).length == 20
    # where the larger box's term is only estimated, the target is refused as before
    with pytest.raises(ValueError, match=r"target_error = 0\.1 is unreachable: the model "
                                         r"error 9\.\d % \(measured\)"):
        plan((0.8, 0.1), 0.1, error_model=em)
    with pytest.raises(ValueError, match=r"unreachable: .*finite-size error 4 % \(measured\)"):
        plan((0.8, 0.01), 0.02, error_model=em, fixed={"length": 20})
