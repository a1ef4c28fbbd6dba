"""Known answers of the target controller's decision after a round, one case per exit.

The decision function (``wetgran.target.controller._decide``) is driven with synthetic
measurements: a statistical error, an extrapolation change with its noise, flags,
the seeds and the ladder so far, and runs stored with a given ``cpu_time`` (a real
results file).  The extrapolation change is given directly (its own rule has the
known-answer test :func:`test_extrapolation_change_noise_rule`).

The plan is the test error model's at +-20 % (``test_target.ERROR_MODEL``): model
and box terms 1.41 % each, no protocol term, so the statistics and the
extrapolation get ``sqrt(0.2^2 - 4e-4) / sqrt(2) = 14.07 %`` each; 3 seeds; the
ladder 0.05, 0.025, 0.0125 extends by halves down to the floor 0.00625.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import wetgran.target.controller as controller
from test_target import ERROR_MODEL, POINT
from wetgran.reduce import offsets
from wetgran.reduce.stress import COMPONENTS, YieldStress
from wetgran.results.schema import ComponentFit, Measurement, StatePoint
from wetgran.storage import ResultsFile
from wetgran.target import MAX_ROUNDS, ErrorModel, Plan, Round, plan

SHARE = math.sqrt(0.2**2 - 4e-4) / math.sqrt(2)
"""The statistical (and extrapolation) share of the plan at +-20 %."""
SYSTEMATIC = 4e-4
"""model^2 + finite size^2 of the plan (1.41 % each)."""


@pytest.fixture
def em() -> ErrorModel:
    return ErrorModel.from_dict(ERROR_MODEL)


def _plan(em: ErrorModel, **kwargs: Any) -> Plan:
    p = plan(POINT, 0.2, error_model=em, **kwargs)
    assert p.shares["statistics"] == pytest.approx(SHARE)
    return p


def decide(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, p: Plan, *, stat: float,
           change: float, noise: float, flags: tuple[str, ...] = (), failed: bool = False,
           seeds: int | None = None, extra_rates: tuple[float, ...] = (),
           cpu_per_run: float | None = None, rounds: int = 0) -> controller._Track:
    """Run the decision after a round on a synthetic measurement; return the track.

    ``stat``: relative statistical error; ``change``, ``noise``: the extrapolation
    change and its noise; ``seeds``: runs so far (default the plan's); ``extra_rates``:
    rates the ladder was extended by; ``cpu_per_run``: stored ``cpu_time`` of each run
    (default its predicted cost); ``rounds``: rounds already recorded.
    """
    ladder = p.ladder.extended(extra_rates) if extra_rates else p.ladder
    n = len(p.seeds) if seeds is None else seeds
    runs = {s: p.run_params(s, ladder) for s in range(1, n + 1)}
    results = ResultsFile(tmp_path / "decide.h5")
    for r in runs.values():
        cpu = p.seed_cost(r.ladder) if cpu_per_run is None else cpu_per_run
        results.add_run(r.run_id, r.to_dict(), {"cpu_time": cpu})
    sigma = 0.1
    m = Measurement(point=p.point, run_ids=tuple(r.run_id for r in runs.values()),
                    seeds=tuple(runs), rates=np.asarray(ladder.rates), curves={}, fits={},
                    offsets={}, yield_stress=YieldStress(sigma, stat * sigma, *(math.nan,) * 4),
                    flags=flags, extra={"failed_runs": [{"seed": 1}]} if failed else {})
    monkeypatch.setattr(controller, "extrapolation_change", lambda _: (change, noise))
    track = controller._Track(plan=p, ladder=ladder, runs=runs, measurement=m)
    track.rounds = [Round(k, ladder.rates, tuple(runs), sigma, {}, 0.0, "add_seeds", "")
                    for k in range(rounds)]
    controller._decide(track, results)
    assert len(track.rounds) == rounds + 1
    return track


def _total(stat: float, change: float, noise: float) -> float:
    return math.sqrt(stat**2 + change**2 + noise**2 + SYSTEMATIC)


def test_met_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, em: ErrorModel) -> None:
    """Total 5.57 % <= 20 %: stop, met (no flag), nothing added."""
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.05, change=0.01, noise=0.01)
    assert t.stop == "stop" and t.flag is None
    assert (t.new_seeds, t.new_rate) == ([], None)
    assert t.rounds[-1].decision == "stop"
    assert t.rounds[-1].reason == (f"total error {100 * _total(0.05, 0.01, 0.01):.3g} % <= "
                                   "target 20 %")
    assert t.rounds[-1].errors["total"] == pytest.approx(_total(0.05, 0.01, 0.01))


def test_no_plateau_is_never_met(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                 em: ErrorModel) -> None:
    """Every term small, but Sxy has no plateau: a lower rate, not a stop."""
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.05, change=0.01, noise=0.01,
               flags=("Sxy:no_plateau",))
    assert t.stop is None and t.new_rate == 0.00625 and t.new_seeds == []
    assert t.rounds[-1].decision == "extend"
    assert t.rounds[-1].reason == "no plateau (Sxy:no_plateau): add rate 0.00625"


@pytest.mark.parametrize(("stat", "change", "want"), [
    (0.25, 0.01, 6),  # 3 x (0.25 / 0.1407)^2 = 9.5, at most twice the seeds: 6
    (0.18, 0.1, 5),   # 3 x (0.18 / 0.1407)^2 = 4.9 -> 5 (total 22.6 %)
])
def test_statistics_above_their_share_add_seeds(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                em: ErrorModel, stat: float, change: float,
                                                want: int) -> None:
    """Seeds as predicted from error ~ 1/sqrt(seeds), at most twice those so far; the
    extrapolation (``change`` +- 9 %) within its share."""
    t = decide(tmp_path, monkeypatch, _plan(em), stat=stat, change=change, noise=0.09)
    assert t.stop is None and t.new_rate is None
    assert t.new_seeds == list(range(4, want + 1))
    assert t.rounds[-1].decision == "add_seeds"
    assert t.rounds[-1].reason == (f"statistics {100 * stat:.3g} % > {100 * SHARE:.3g} %: "
                                   f"3 -> {want} seeds")


def test_extrapolation_within_its_noise_adds_seeds(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch,
                                                   em: ErrorModel) -> None:
    """Extrapolation sqrt(0.1^2 + 0.15^2) = 18 % > 14.07 %, but the change is within its
    noise: seeds, sized by the extrapolation term (further above its share than the
    statistics' 9 %): 3 x (0.18 / 0.1407)^2 = 4.9 -> 5."""
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.09, change=0.1, noise=0.15)
    ext = math.hypot(0.1, 0.15)
    assert t.stop is None and t.new_rate is None and t.new_seeds == [4, 5]
    assert t.rounds[-1].decision == "add_seeds"
    assert t.rounds[-1].reason == (f"extrapolation (within its noise) {100 * ext:.3g} % > "
                                   f"{100 * SHARE:.3g} %: 3 -> 5 seeds")


def test_extrapolation_above_its_noise_adds_a_lower_rate(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch,
                                                         em: ErrorModel) -> None:
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.05, change=0.2, noise=0.01)
    assert t.stop is None and t.new_rate == 0.00625 and t.new_seeds == []
    assert t.rounds[-1].decision == "extend"
    ext = math.hypot(0.2, 0.01)
    assert t.rounds[-1].reason == (f"extrapolation {100 * ext:.3g} % > {100 * SHARE:.3g} % "
                                   "(change 20 % above its noise 1 %): add rate 0.00625")


def test_a_lower_rate_and_seeds_in_one_round(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             em: ErrorModel) -> None:
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.25, change=0.2, noise=0.01)
    assert t.new_rate == 0.00625 and t.new_seeds == [4, 5, 6]
    assert t.rounds[-1].decision == "extend + add_seeds"
    assert t.rounds[-1].reason.endswith("add rate 0.00625; statistics 25 % > 14.1 %: "
                                        "3 -> 6 seeds")


def test_fixed_seeds_turn_a_noisy_extrapolation_into_a_rate(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch,
                                                            em: ErrorModel) -> None:
    """The change within its noise asks for seeds; with --seeds fixed, a lower rate."""
    t = decide(tmp_path, monkeypatch, _plan(em, fixed={"seeds": 3}), stat=0.09, change=0.1,
               noise=0.15)
    assert t.stop is None and t.new_rate == 0.00625 and t.new_seeds == []
    assert t.rounds[-1].decision == "extend"


@pytest.mark.parametrize(("fixed", "where"), [
    ({}, "the floor 0.00625"),
    ({"rates": (0.05, 0.025, 0.0125)}, "the end of the fixed ladder"),
])
def test_the_rate_floor_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, em: ErrorModel,
                              fixed: dict[str, Any], where: str) -> None:
    """A lower rate is needed but the next (0.00313) is below the floor, or the ladder is
    fixed: stop, not met, saying where."""
    extra = () if fixed else (0.00625,)
    t = decide(tmp_path, monkeypatch, _plan(em, fixed=fixed), stat=0.05, change=0.2,
               noise=0.01, extra_rates=extra)
    ext = math.hypot(0.2, 0.01)
    why = (f"extrapolation {100 * ext:.3g} % > {100 * SHARE:.3g} % (change 20 % above its "
           f"noise 1 %) at {where}")
    assert t.stop == "stop" and (t.new_seeds, t.new_rate) == ([], None)
    assert t.rounds[-1].reason == why and t.flag == f"target_not_met: {why}"


def test_fixed_seeds_stop_on_the_statistics(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            em: ErrorModel) -> None:
    t = decide(tmp_path, monkeypatch, _plan(em, fixed={"seeds": 3}), stat=0.25, change=0.01,
               noise=0.01)
    assert t.stop == "stop" and t.new_seeds == []
    assert t.rounds[-1].reason == "statistics 25 % > 14.1 % with the fixed 3 seeds"
    assert t.flag == "target_not_met: statistics 25 % above 14.1 % with the fixed --seeds 3"


def test_the_seed_cap_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                            em: ErrorModel) -> None:
    """A budget of 3.5 seeds caps them at 3: more are needed, none may be added."""
    per_seed = _plan(em).cpu_seconds_per_seed
    p = _plan(em, max_cpu_hours=3.5 * per_seed / 3600)
    assert p.seed_cap == 3
    t = decide(tmp_path, monkeypatch, p, stat=0.25, change=0.01, noise=0.01)
    assert t.stop == "stop" and t.new_seeds == []
    assert t.rounds[-1].reason == "seed cap 3 reached"
    assert t.flag == ("target_not_met: statistics 25 % above 14.1 % at the 3 seeds the "
                      "budget allows")


@pytest.mark.parametrize(("measured", "stops"), [(1.0, False), (1.2, True)])
def test_the_budget_stops_before_a_round_that_would_exceed_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, em: ErrorModel, measured: float,
        stops: bool) -> None:
    """Budget 5.5 seeds (cap 5), 3 seeds stored, 2 to add.  The runs took ``measured`` x
    their prediction, and so is the next round predicted: 3 + 2 = 5 seeds fit the budget,
    3.6 + 2.4 = 6 do not."""
    per_seed = _plan(em).cpu_seconds_per_seed
    p = _plan(em, max_cpu_hours=5.5 * per_seed / 3600)
    assert p.seed_cap == 5
    t = decide(tmp_path, monkeypatch, p, stat=0.25, change=0.01, noise=0.01,
               cpu_per_run=measured * per_seed)
    if not stops:
        assert t.stop is None and t.new_seeds == [4, 5]
        assert t.rounds[-1].decision == "add_seeds"
        return
    cost = 2 * measured * per_seed
    assert t.stop == "stop" and t.rounds[-1].reason == (
        f"next round ({cost / 3600:.3g} CPU-h) would exceed the budget")
    assert t.flag == (f"target_not_met: budget: the next round ({cost / 3600:.2g} CPU-h) "
                      f"would take the {3 * measured * per_seed / 3600:.2g} CPU-h used "
                      f"beyond --max-cpu-hours {5.5 * per_seed / 3600:g}")
    assert t.rounds[-1].cpu_seconds == pytest.approx(3 * measured * per_seed)


def test_nothing_left_to_add_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   em: ErrorModel) -> None:
    """No statistical error to size seeds by (sigma_y not positive: infinite) with the
    seeds fixed and the extrapolation within its share: nothing can be added."""
    t = decide(tmp_path, monkeypatch, _plan(em, fixed={"seeds": 3}), stat=math.inf,
               change=0.01, noise=0.01)
    assert t.stop == "stop" and (t.new_seeds, t.new_rate) == ([], None)
    assert t.rounds[-1].reason == "total inf % above the target, nothing left to add"
    assert t.flag == "target_not_met: total inf % above 20 %"


def test_shear_bands_stop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                          em: ErrorModel) -> None:
    """Banding stops even a measurement that would meet the target."""
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.05, change=0.01, noise=0.01,
               flags=("shear_banding",))
    assert t.stop == "stop" and t.rounds[-1].reason == "shear bands: no single yield stress"
    assert t.flag == "target_not_met: shear banding"


def test_a_failed_run_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                            em: ErrorModel) -> None:
    """A run stopped by a guard: stop without sigma_y (the guard's flag is the
    measurement's, no target flag)."""
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.05, change=0.01, noise=0.01,
               flags=("shear_banding",), failed=True)
    assert t.stop == "stop" and t.flag is None
    assert t.rounds[-1].reason == "a run guard stopped a run: no sigma_y"


def test_the_round_limit_stops(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               em: ErrorModel) -> None:
    t = decide(tmp_path, monkeypatch, _plan(em), stat=0.25, change=0.01, noise=0.01,
               rounds=MAX_ROUNDS - 1)
    assert t.stop == "stop" and t.new_seeds == []
    assert t.rounds[-1].reason == f"{MAX_ROUNDS} rounds"
    assert t.flag == f"target_not_met: {MAX_ROUNDS} rounds"


# ------------------------------------------------------------ extrapolation_change


def test_extrapolation_change_noise_rule() -> None:
    """Sxx = Syy = 0 and Sxy = 1.4, 1.2, 1.2 at rates 0.4, 0.2, 0.1 (errors 0.1): sigma_y
    = sqrt(3) |Sxy offset|.  The linear fit of all three has the offset 1.1 with error
    sqrt(0.015); without the lowest rate the line through two points has 1.0 with error
    sqrt(0.05).  So the change is |1.1 - 1.0| / 1.1 and its noise
    sqrt(0.05 - 0.015) / 1.1 (the difference of the variances), not the quadrature sum
    sqrt(0.05 + 0.015) / 1.1 nor the cut fit's own error sqrt(0.05) / 1.1.

    Fails when the noise is the sum of the variances or the cut fit's error (checked)."""
    rates = np.array([0.4, 0.2, 0.1])
    err = np.full(3, 0.1)
    values = {"Sxx": np.zeros(3), "Syy": np.zeros(3), "Sxy": np.array([1.4, 1.2, 1.2])}
    curves = {c: (values[c], err) for c in COMPONENTS}
    fits = {c: offsets.fit_offset(rates, values[c], err) for c in COMPONENTS}
    assert fits["Sxy"].model == "linear"
    assert fits["Sxy"].offset == pytest.approx(1.1)
    assert fits["Sxy"].offset_err == pytest.approx(math.sqrt(0.015))
    m = Measurement(point=StatePoint(*POINT, 6.0), run_ids=(), seeds=(1, 2, 3), rates=rates,
                    curves=curves,
                    fits={c: ComponentFit.of_fit(c, f, (math.nan, math.nan))
                          for c, f in fits.items()}, offsets={},
                    yield_stress=YieldStress(*(math.nan,) * 6), flags=())
    change, noise = controller.extrapolation_change(m)
    assert change == pytest.approx(0.1 / 1.1, rel=1e-9)
    assert noise == pytest.approx(math.sqrt(0.035) / 1.1, rel=1e-9)
    assert controller.extrapolation_error(m) == pytest.approx(math.hypot(0.1, math.sqrt(0.035))
                                                              / 1.1, rel=1e-9)
