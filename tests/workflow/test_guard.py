"""Run guards: the decision on synthetic values, and real runs that break them.

The real runs use the tiny set-up of the workflow tests (36 disks, L = 6,
rates 0.1, 0.05, 0.02 for a strain of 0.4 each).  At dt = 0.05 the default
model (C = 300) puts disks 0.08 D into each other within two steps, far
beyond the overlap bound of 0.05 D; at the default dt = 0.001 the largest
overlap of the same ladder is 0.018 D.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tiny_setup import TINY_CLI, TINY_INTEGRATION, TINY_LADDER, TINY_MODEL, run_deck
from wetgran.cli import main
from wetgran.measure import StatePoint, measure, sweep
from wetgran.params import GuardParams, IntegrationParams, ModelParams, RunParams, SystemParams
from wetgran.simulate.guard import (
    GuardSample,
    decide,
    deck_variables,
    lammps_failure,
    last_check,
    overlap_bound,
)
from wetgran.simulate.run import run_ladder
from wetgran.simulate.series import Violation
from wetgran.storage import ResultsFile

GUARD = GuardParams()
WET = ModelParams(eps=0.01)  # s_c = 0.01 D
DRY = ModelParams(eps=0.0)  # no bridges: overlaps in D
N = 36
UNSTABLE_DT = IntegrationParams(dt=0.05)


def sample(**changes: float) -> GuardSample:
    """A row within every bound, with ``changes`` applied."""
    base = {"step": 1200, "max_overlap": 1.0, "atoms": N, "t": 2.0, "drift": 1e-4, "finite": 1}
    return GuardSample(**{**base, **changes})


# ------------------------------------------------------------------- decision


def test_within_bounds() -> None:
    assert decide(sample(), GUARD, WET, N, 0.05) is None


BROKEN = [
    ({"max_overlap": 6.0}, "overlap", r"^max overlap 6 s_c \(0\.06 D, bound 0\.05 D\)$"),
    ({"max_overlap": 5.0 + 1e-9}, "overlap", r"^max overlap 5 s_c"),
    ({"atoms": N - 2}, "lost_atoms", rf"^lost atoms: {N - 2} of {N} left$"),
    ({"drift": 0.02}, "drift", r"^energy drift 0\.02 F_c D/tau per particle \(bound 0\.01\)$"),
    ({"drift": -0.02}, "drift", r"^energy drift -0\.02"),
    ({"finite": 0}, "non_finite", r"^non-finite stress or energy$"),
    ({"max_overlap": math.nan}, "non_finite", r"non-finite"),
    ({"drift": math.inf}, "non_finite", r"non-finite"),
    # non-finite values make the other checks meaningless: reported first
    ({"finite": 0, "max_overlap": 60.0, "atoms": 3}, "non_finite", r"non-finite"),
    ({"atoms": 3, "max_overlap": 60.0}, "lost_atoms", r"lost atoms"),
    ({"max_overlap": 60.0, "drift": 1.0}, "overlap", r"max overlap 60 s_c"),
]


@pytest.mark.parametrize(("changes", "check", "reason"), BROKEN)
def test_broken_bound(changes: dict[str, float], check: str, reason: str) -> None:
    found = decide(sample(**changes), GUARD, WET, N, 0.05)
    assert found is not None
    assert found.check == check
    assert found.step == 1200 and found.rate == 0.05
    assert re.search(reason, found.reason), found.reason
    assert found.flag == f"unstable: {found.reason} at step 1200"


def test_bounds_at_the_limit_hold() -> None:
    assert decide(sample(max_overlap=5.0, drift=0.01), GUARD, WET, N, 0.05) is None


def test_overlap_units_follow_s_c() -> None:
    # the bound is 0.05 D: 5 s_c with s_c = 0.01 D, 0.5 s_c with s_c = 0.1 D, 0.05 D dry
    assert overlap_bound(GUARD, WET) == pytest.approx(5.0)
    assert overlap_bound(GUARD, ModelParams(eps=0.1)) == pytest.approx(0.5)
    assert overlap_bound(GUARD, DRY) == pytest.approx(0.05)
    found = decide(sample(max_overlap=0.08), GUARD, DRY, N, 0.05)
    assert found is not None and found.reason == "max overlap 0.08 D (bound 0.05 D)"
    assert decide(sample(max_overlap=0.04), GUARD, DRY, N, 0.05) is None


@pytest.mark.parametrize(("dt", "sample", "every", "trace"), [
    (1e-3, 100, 100, 1000), (0.05, 2, 2, 20), (3e-3, 33, 33, 330), (0.2, 1, 1, 5)])
def test_intervals_in_steps(dt: float, sample: int, every: int, trace: int) -> None:
    variables = deck_variables(GUARD, WET, dt)
    steps = (variables["guard_sample"], variables["guard_every"], variables["guard_trace"])
    assert steps == (sample, every, trace)
    assert variables["guard_overlap"] == pytest.approx(5.0)
    assert variables["guard_drift"] == GUARD.guard_drift


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"guard_overlap": 0.0}, r"guard_overlap = 0\.0 is outside \(0, inf\).*--guard-overlap"),
    ({"guard_drift": -1.0}, r"guard_drift = -1\.0 is outside \(0, inf\)"),
    ({"guard_every": 0.0}, r"guard_every = 0\.0 is outside \(0, inf\).*--guard-every"),
    ({"guard_window": math.nan}, r"guard_window = nan is not a finite number"),
])
def test_bad_guard_params(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GuardParams(**kwargs)


def test_last_check_only_at_the_final_step() -> None:
    rows = {"step": np.array([0.0, 1000.0, 1230.0]), "max_overlap": np.array([0, 1, 7.0]),
            "atoms": np.full(3, N), "t": np.array([0, 1, 1.23]), "drift": np.zeros(3),
            "finite": np.ones(3)}
    last = last_check(rows, 1230)
    assert last is not None and last.max_overlap == 7.0
    assert last_check(rows, 1234) is None


@pytest.mark.parametrize(("message", "check"), [
    ("ERROR: Lost atoms: original 36 current 34\nFor more information", "lost_atoms"),
    ("ERROR on proc 0: Non-numeric atom coords - simulation unstable (src/nbin.cpp)",
     "non_finite"),
    ("ERROR: Unknown fix style nve/foo", None),
])
def test_lammps_errors(message: str, check: str | None) -> None:
    found = lammps_failure(Exception(message), 80, 0.1)
    if check is None:
        assert found is None
    else:
        assert found is not None and found.check == check and found.step == 80
        assert "\n" not in found.reason and found.reason.startswith("LAMMPS: ")


def test_violation_round_trip() -> None:
    v = Violation("overlap", "max overlap 8 s_c (0.08 D)", 2, 0.1)
    assert Violation.from_dict(json.loads(json.dumps(v.to_dict()))) == v


# ------------------------------------------------------------------ real runs


def tiny_params(integration: IntegrationParams = TINY_INTEGRATION) -> RunParams:
    return RunParams(model=TINY_MODEL, system=SystemParams(phi=0.8, length=6.0, seed=1),
                     integration=integration, ladder=TINY_LADDER)


def test_large_time_step_stops_early(tmp_path: Path) -> None:
    params = tiny_params(UNSTABLE_DT)
    run = run_ladder(params, tmp_path)
    assert run.failure is not None
    assert run.failure.check == "overlap"
    assert run.failure.reason.startswith("max overlap ")
    # stopped within the first rate, long before the end of the ladder
    first = TINY_LADDER.steps_at(0.1, UNSTABLE_DT.dt)
    assert run.failure.rate == 0.1 and 0 < run.failure.step < first
    assert len(run.series) == 1
    # the overlap that stopped it is beyond the bound, as the deck saw it
    last = run.series[0].guard["max_overlap"][-1]
    assert last > overlap_bound(GUARD, TINY_MODEL)


def test_default_time_step_passes(tmp_path: Path) -> None:
    """Within every bound, and the checked values are measured, not zero: the drift is 0
    before ``guard_window`` (3 tau) and then the sampling noise of the shear work, at
    least 0.02 of its bound at every rate (0.05 to 0.14 measured); the largest overlap
    at least 0.2 of its bound over the ladder (0.35 measured: the disks touch).

    Fails when the recorded drift is zero (checked)."""
    run = run_ladder(tiny_params(), tmp_path)
    assert run.failure is None
    assert len(run.series) == len(TINY_LADDER.rates)
    bound = overlap_bound(GUARD, TINY_MODEL)
    for rs in run.series:
        rows = rs.guard
        assert rows["step"].size > 2  # checks were recorded
        assert np.all(rows["finite"] == 1) and np.all(rows["atoms"] == run.n_atoms)
        # margins (docs/reference/guards.md): the largest overlap stays below half
        # its bound (0.36 measured), the drift below 0.3 of its bound (0.14
        # measured: sampling noise of the shear work in this small box)
        assert rows["max_overlap"].max() < 0.5 * bound
        drift = np.abs(rows["drift"])
        assert drift.max() < 0.3 * GUARD.guard_drift
        judged = rows["t"] >= GUARD.guard_window
        assert np.all(drift[~judged] == 0) and judged.any()
        assert drift[judged].max() > 0.02 * GUARD.guard_drift
    assert max(rs.guard["max_overlap"].max() for rs in run.series) > 0.2 * bound


def test_tight_drift_bound_stops_the_run(tmp_path: Path) -> None:
    """A drift bound of 1e-4 (below the 4.3e-4 of the first judged check) stops the run at
    that check, the first after ``guard_window`` = 3 tau (step 3000 at rate 0.1), named
    as the drift with its value.

    Fails when the deck does not get the drift bound (checked: with a bound of 1e9
    passed to LAMMPS the rate runs to its end, step 4000, where only the Python check
    of its last row stops the run)."""
    guard = replace(GUARD, guard_drift=1e-4)
    run = run_ladder(tiny_params(), tmp_path, guard=guard)
    assert run.failure is not None and run.failure.check == "drift"
    assert (run.failure.step, run.failure.rate) == (3000, 0.1)
    assert re.fullmatch(r"energy drift -?\d\.\d+(e-0\d)? F_c D/tau per particle "
                        r"\(bound 0\.0001\)", run.failure.reason), run.failure.reason
    rows = run.series[0].guard
    assert len(run.series) == 1 and int(rows["step"][-1]) == 3000
    assert abs(rows["drift"][-1]) > guard.guard_drift
    assert np.all(np.abs(rows["drift"][rows["step"] < 3000]) <= guard.guard_drift)
    assert rows["max_overlap"][-1] <= overlap_bound(guard, TINY_MODEL)  # not the overlap


def test_rate_check_hook_stops_the_ladder(tmp_path: Path) -> None:
    """A check on a complete rate (e.g. the energy balance) fails the run like a bound."""
    seen: list[float] = []

    def slow_rate_check(series: object, params: RunParams) -> str | None:
        seen.append(series.rate)
        return "energy balance 0.5 (bound 0.9)" if series.rate < 0.1 else None

    run = run_ladder(tiny_params(), tmp_path, rate_checks=(slow_rate_check,))
    assert seen == [0.1, 0.05]
    assert run.failure == Violation("slow_rate_check", "energy balance 0.5 (bound 0.9)",
                                    TINY_LADDER.steps_at(0.1, 1e-3)
                                    + TINY_LADDER.steps_at(0.05, 1e-3), 0.05)
    assert len(run.series) == 2


def test_failed_run_is_stored_and_not_rerun(tmp_path: Path, tiny: dict[str, object],
                                            request: pytest.FixtureRequest) -> None:
    out = tmp_path / "m.h5"
    kwargs = {**tiny, "integration": UNSTABLE_DT}
    m = measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1,), **kwargs)
    rf = ResultsFile(out)
    assert rf.failed_runs() == set(m.run_ids) == rf.finished_runs()
    run = rf.read_run(m.run_ids[0])
    assert run["data"]["status"] == "failed"
    failure = run["data"]["failure"]
    assert failure["check"] == "overlap" and failure["rate"] == 0.1 and failure["step"] > 0
    assert run["params"]["integration"]["dt"] == 0.05
    assert {"lammps", "wetgran", "plugin"} <= set(run["versions"])
    assert run["data"]["guard"]["guard_overlap"] == GUARD.guard_overlap

    # no yield stress: null in JSON, flagged with reason and step
    assert math.isnan(m.yield_stress.sigma_y)
    flag = f"unstable: {failure['reason']} at step {failure['step']}"
    assert flag in m.flags
    data = m.to_json()
    assert data["sigma_y"] is None and data["offsets"]["Sxy"]["value"] is None
    assert data["failed_runs"][0]["seed"] == 1
    json.dumps(data, allow_nan=False)

    calls = request.getfixturevalue("count_runs")
    again = measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1,), **kwargs)
    assert calls == [] and flag in again.flags  # resume keeps the failed run
    measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1,), retry_failed=True, **kwargs)
    assert calls == [1]  # unless asked
    assert ResultsFile(out).failed_runs() == set(m.run_ids)


def test_sweep_carries_on_past_a_failed_point(tmp_path: Path, tiny: dict[str, object],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """One point's runs break a (tight) overlap bound; the other point is measured."""
    import wetgran.orchestrate.executor as wm

    real = wm.run_ladder

    def tight_for_eps005(params: RunParams, workdir: Path, **kwargs: object) -> object:
        if params.model.eps == 0.05:
            kwargs["guard"] = replace(GUARD, guard_overlap=1e-4)
        return real(params, workdir, **kwargs)

    monkeypatch.setattr(wm, "run_ladder", tight_for_eps005)
    points = [StatePoint(0.8, 0.05, 6.0), StatePoint(0.8, 0.01, 6.0)]
    diagram = sweep(points, tmp_path / "s.h5", seeds=(1,), **tiny)
    bad, good = diagram.measurements
    assert math.isnan(bad.yield_stress.sigma_y)
    assert any(f.startswith("unstable: max overlap") for f in bad.flags)
    assert good.yield_stress.sigma_y > 0 and not good.failed_runs
    assert ResultsFile(tmp_path / "s.h5").failed_runs() == set(bad.run_ids)


# ------------------------------------------------------------------------ CLI


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``wetgran`` in a subprocess (for output that a plain ``lmp`` then reads)."""
    return subprocess.run([sys.executable, "-m", "wetgran.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_cli_measure_unstable_exits_with_one_line(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.h5"
    code = main(["measure", "--phi", "0.8", "--eps", "0.01", "--out", str(out), "--json",
                 *TINY_CLI, "--dt", "0.05"])
    captured = capsys.readouterr()
    assert code == 3
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("wetgran measure: error: unstable run(s)")
    for part in ("max overlap", "bound 0.05 D", "at step", "seed 1", "--dt (now 0.05)"):
        assert part in lines[0]
    data = json.loads(captured.out)
    assert data["sigma_y"] is None
    assert any(f.startswith("unstable: max overlap") for f in data["flags"])


def test_cli_sweep_reports_failed_points_at_the_end(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sweep", "--phi", "0.8", "--eps", "0.01,0.05", "--out",
                 str(tmp_path / "s.h5"), *TINY_CLI, "--dt", "0.05"])
    captured = capsys.readouterr()
    assert code == 3
    # both points were run and printed, then one line lists the failed ones
    assert captured.out.count("sigma_y = none") == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "at 2 of 2 state point(s)" in lines[0]
    assert "eps 0.01" in lines[0] and "eps 0.05" in lines[0]


def test_standalone_deck_halts(tmp_path: Path) -> None:
    """The printed deck carries the bounds: plain lmp stops at the broken guard."""
    res = _cli("deck", "--phi", "0.8", "--eps", "0.01", "--data", str(tmp_path / "p.data"),
               "--length", "6", "--rates", "0.1,0.05", "--strain-per-rate", "0.4",
               "--sample-every", "10", "--transient-strain", "0.1", "--dt", "0.05")
    assert res.returncode == 0, res.stderr
    assert "variable guard_overlap index 5.0" in res.stdout
    ran = run_deck(res.stdout, tmp_path)
    assert ran.returncode == 0, ran.stdout[-2000:] + ran.stderr
    assert "Fix halt condition for fix-id guard met on step 2 " in ran.stdout
    rows = np.loadtxt(tmp_path / "series_0.1.guard", ndmin=2)
    assert rows[-1, 0] == 2 and rows[-1, 1] > 5.0  # the check that stopped it
