"""Adaptive rungs and the continuation of stored runs to lower rates.

Real LAMMPS, boxes of L = 6 (28 disks): every run takes well under a second.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

from tiny_setup import TINY_INTEGRATION, TINY_MODEL
from wetgran.analyse.ladder import rung_converged, rung_errors
from wetgran.decks import deck_path, set_variables
from wetgran.engine import launch
from wetgran.measure import StatePoint, aggregate, extend_runs, run_all
from wetgran.params import GuardParams, LadderParams, RunParams, SystemParams
from wetgran.simulate import run as simulate_run
from wetgran.simulate.run import setup_variables
from wetgran.simulate.series import LadderRun
from wetgran.storage import ResultsFile


def run_ladder(params: RunParams, **kwargs: Any) -> LadderRun:
    """One ladder with the rung-stopping rule of a measurement (``measure.run_all``)."""
    return simulate_run.run_ladder(params, rung_done=rung_converged, **kwargs)


# a parent of two rungs and a short extra rung of 150 steps (75 samples)
PARENT_LADDER = LadderParams(rates=(0.1, 0.05), strain_per_rate=0.2, sample_every=2,
                             transient_strain=0.001)
EXTRA_RATE, EXTRA_STRAIN = 0.02, 0.003


def _run(ladder: LadderParams, integrator: str = "verlet", seed: int = 1,
         dt_rate: float = 0.0) -> RunParams:
    return RunParams(model=TINY_MODEL, system=SystemParams(phi=0.8, length=6, seed=seed),
                     integration=replace(TINY_INTEGRATION, integrator=integrator,
                                         dt_rate=dt_rate),
                     ladder=ladder)


def _observe(state: bytes, params: RunParams, workdir: Path) -> dict[str, np.ndarray]:
    """Positions, velocities (by atom id), stress tensor and bridge count of a state."""
    path = workdir / "observed.restart"
    path.write_bytes(state)
    lmp = launch()
    try:
        set_variables(lmp, {**setup_variables(params, workdir / "none.data"), "restart": 1,
                            "restartfile": str(path)})
        lmp.command(f"include {deck_path('shear_setup.lmp')}")
        lmp.command("run 0")
        n = int(lmp.get_natoms())
        x = np.array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)
        v = np.array(lmp.gather_atoms("v", 1, 3)).reshape(n, 3)
        stress = np.array(lmp.numpy.extract_compute("stress", LMP_STYLE_GLOBAL,
                                                    LMP_TYPE_VECTOR))
        bridges = np.array(lmp.numpy.extract_compute("bridges", LMP_STYLE_GLOBAL,
                                                     LMP_TYPE_VECTOR))
        return {"x": x, "v": v, "stress": stress[[0, 1, 3]], "bridges": bridges[:4],
                "step": np.array(lmp.extract_global("ntimestep"))}
    finally:
        lmp.close()


@pytest.mark.parametrize(("integrator", "dt_rate"), [
    ("verlet", 0.0), ("gear", 0.0),
    ("gear", 0.08),  # dt shrinks with the rate: the restart holds the last rung's dt
])
def test_continuation_equals_the_run_from_scratch(integrator: str, dt_rate: float,
                                                  tmp_path: Path) -> None:
    """Parent + continuation from its restart state = the longer ladder run at once.

    At the start of the new rung the state is the same, so its first samples
    (6 significant digits in the sample files) agree exactly and the bridge
    counters agree all along; 150 steps later the full-precision states
    (positions, velocities, stresses from ``run 0``) agree to 1e-8: the
    restart file keeps the bridge store and the Gear derivatives; only the
    order of the force sums may differ (round-off).
    """
    parent = _run(PARENT_LADDER, integrator, dt_rate=dt_rate)
    full = replace(parent, ladder=PARENT_LADDER.extended([EXTRA_RATE], EXTRA_STRAIN))
    first = run_ladder(parent)
    assert first.failure is None and first.state is not None
    child = run_ladder(full, restart=first.state, first_rung=2)
    scratch = run_ladder(full)
    assert child.failure is None and scratch.failure is None
    assert [rs.rate for rs in child.series] == [EXTRA_RATE]
    new, ref = child.series[0], scratch.series[2]
    steps = full.ladder.steps_at(EXTRA_RATE, full.integration.dt_at(EXTRA_RATE))
    assert new.steps == ref.steps == steps == (150 if dt_rate == 0 else 300)
    assert ref.data["bridges"][0] > 0, "the test needs bridges at the start of the new rung"
    for name in ("step", "strain", "bridges", "ruptured", "formed"):
        np.testing.assert_array_equal(new.data[name], ref.data[name], err_msg=name)
    for name in ("Sxx", "Syy", "Sxy"):
        np.testing.assert_array_equal(new.data[name][:10], ref.data[name][:10], err_msg=name)
    a = _observe(child.state, full, tmp_path)
    b = _observe(scratch.state, full, tmp_path)
    assert a["step"] == b["step"]
    np.testing.assert_array_equal(a["bridges"][:3], b["bridges"][:3])  # counts
    np.testing.assert_allclose(a["bridges"][3], b["bridges"][3], rtol=1e-12)  # dissipated
    for name in ("x", "v", "stress"):
        np.testing.assert_allclose(a[name], b[name], rtol=1e-8, atol=1e-12, err_msg=name)


def test_extend_runs_stores_children_and_resumes(tmp_path: Path,
                                                 count_runs: list[int]) -> None:
    """Children hold the parent's rungs, then the new ones; stored children are skipped."""
    results = ResultsFile(tmp_path / "r.h5")
    parents = [_run(PARENT_LADDER, seed=s) for s in (1, 2)]
    run_all(parents, results)
    assert count_runs == [1, 2]
    children = extend_runs(parents[::-1], [EXTRA_RATE], results, jobs=1)
    assert count_runs == [1, 2, 2, 1]
    assert [c.system.seed for c in children] == [2, 1]
    for parent, child in zip(parents[::-1], children, strict=True):
        assert child == replace(parent, ladder=PARENT_LADDER.extended([EXTRA_RATE]))
        p, c = results.read_run(parent.run_id)["data"], results.read_run(child.run_id)["data"]
        assert c["continued_from"] == parent.run_id
        assert sorted(c["series"]) == ["00", "01", "02"]
        for key in ("00", "01"):
            for name, value in p["series"][key].items():
                np.testing.assert_array_equal(c["series"][key][name], value, err_msg=name)
        for name in ("rate", "Sxy", "Sxy_err", "strain_run", "start_index"):
            assert c["summary"][name].size == 3
            np.testing.assert_array_equal(c["summary"][name][:2], p["summary"][name],
                                          err_msg=name)
        assert c["summary"]["rate"][2] == EXTRA_RATE
        assert c["cpu_time"] > p["cpu_time"] > 0
        assert c["state"].dtype == np.uint8 and c["state"].size > 1000
    assert extend_runs(parents, [EXTRA_RATE], results) == children[::-1]
    assert count_runs == [1, 2, 2, 1], "stored children must not be recomputed"
    # a grandchild continues the child's stored state
    grand = extend_runs(children[:1], [0.01], results)
    assert results.read_run(grand[0].run_id)["data"]["continued_from"] == children[0].run_id
    assert grand[0].ladder.rates == (0.1, 0.05, EXTRA_RATE, 0.01)


def test_aggregate_of_children(tmp_path: Path) -> None:
    """A measurement over continued runs has every rate, and equals the one over the same
    ladders run from scratch (another file): the parents' rates and the first new one
    to the bit (6 significant digits of the samples), the rest within 1e-3 of their
    statistical errors.  Physical reason of the tolerance: a continuation differs from
    the run from scratch by the order of the force sums after reading the restart file
    (round-off), grown by the chaotic dynamics over the 1500 steps of the new rungs
    (strain 0.01 each) to about 3e-6 of the curves; a continuation from a wrong state
    differs by the statistical error.

    Fails when every child continues the first parent's state (checked)."""
    results = ResultsFile(tmp_path / "r.h5")
    parents = [_run(PARENT_LADDER, seed=s) for s in (1, 2)]
    run_all(parents, results)
    children = extend_runs(parents, [EXTRA_RATE, 0.01], results, jobs=2, strain_per_rate=0.01)
    point = StatePoint(0.8, TINY_MODEL.eps, 6.0)
    m = aggregate(point, children, results, n_boot=20)
    np.testing.assert_array_equal(m.rates, [0.1, 0.05, EXTRA_RATE, 0.01])
    assert m.run_ids == tuple(c.run_id for c in children)
    assert all(np.isfinite(m.curves["Sxy"][0]))

    scratch_file = ResultsFile(tmp_path / "scratch.h5")
    run_all(children, scratch_file, jobs=2)
    assert not any("continued_from" in scratch_file.read_run(c.run_id)["data"]
                   for c in children)
    scratch = aggregate(point, children, scratch_file, n_boot=20)
    for name, (mean, err) in scratch.curves.items():
        got = m.curves[name][0]
        np.testing.assert_array_equal(got[:3], mean[:3], err_msg=name)
        assert np.all(np.abs(got - mean) <= 1e-3 * err), name
    for c in ("Sxx", "Syy", "Sxy"):
        assert abs(m.offsets[c][0] - scratch.offsets[c][0]) <= 1e-3 * scratch.offsets[c][1]
    ys, ref = m.yield_stress, scratch.yield_stress
    assert abs(ys.sigma_y - ref.sigma_y) <= 1e-3 * ref.sigma_y_err


def test_extend_runs_refuses_missing_and_failed_parents(tmp_path: Path) -> None:
    results = ResultsFile(tmp_path / "r.h5")
    parent = _run(PARENT_LADDER)
    with pytest.raises(ValueError, match=rf"parent run {parent.run_id} .* is not in results "
                                         "file .*: run it first"):
        extend_runs([parent], [EXTRA_RATE], results)
    run_all([parent], results, guard=GuardParams(guard_overlap=1e-9))
    assert results.failed_runs() == {parent.run_id}
    with pytest.raises(ValueError, match=rf"parent run {parent.run_id} .* failed .*"
                                         "extend only finished runs"):
        extend_runs([parent], [EXTRA_RATE], results)
    with pytest.raises(ValueError, match=r"rates\[2\] = 0\.2 >= rates\[1\] = 0\.05"):
        extend_runs([parent], [0.2], results)


ADAPTIVE = {"rates": (0.1, 0.05), "strain_per_rate": 0.2, "sample_every": 10,
            "transient_strain": 0.05, "strain_chunk": 0.15, "max_strain_per_rate": 0.5}
"""An adaptive ladder without its block_error (while it is 0 the other adaptive
fields are reset to their defaults, so build it with the target)."""


def _adaptive(block_error: float, **changes: float) -> LadderParams:
    return LadderParams(**{**ADAPTIVE, "block_error": block_error, **changes})


@pytest.mark.parametrize(("block_error", "expected"), [
    (0.9, (0.2, 0.2)),   # met at once: the minimum strain
    (1e-6, (0.5, 0.5)),  # never met: up to max_strain_per_rate (0.2 + 0.15 + 0.15)
])
def test_adaptive_rung_length(block_error: float, expected: tuple[float, float],
                              tmp_path: Path) -> None:
    """The rung runs its minimum strain or every chunk up to the maximum, and its chunks
    are one series: sample k of a rung is at the strain run before it plus
    (k + 1) x rate x dt x sample_every (the box flips keep it within [-0.5, 0.5)), to
    1e-6, a five-hundredth of one sample's strain (5e-4 at 0.05).

    Fails when a continuation chunk at 0.05 repeats the previous chunk's last sample and
    drops its own last one (checked; the former tolerance of 1e-3 on the steps let it
    pass)."""
    params = _run(_adaptive(block_error))
    results = ResultsFile(tmp_path / "r.h5")
    run_all([params], results)
    data = results.read_run(params.run_id)["data"]
    np.testing.assert_allclose(data["summary"]["strain_run"], expected, rtol=1e-12)
    before = 0.0  # strain run before the rung
    for key, strain in zip(("00", "01"), expected, strict=True):
        group = data["series"][key]
        rate = float(group["rate"])
        assert int(group["steps"]) == round(strain / (rate * 1e-3))
        n = int(group["steps"]) // ADAPTIVE["sample_every"]
        assert group["Sxy"].size == group["strain"].size == n
        assert group["chunks"] == (1 if strain == 0.2 else 3)
        # the chunks of one rate are one series: every sample where it belongs
        want = before + rate * 1e-3 * ADAPTIVE["sample_every"] * np.arange(1, n + 1)
        off = (group["strain"] - want + 0.5) % 1.0 - 0.5  # modulo the flips
        np.testing.assert_allclose(off, 0.0, atol=1e-6)
        before += strain


def test_adaptive_rung_stops_once_the_target_is_met() -> None:
    """A rung extended beyond its minimum stops at the first chunk that meets the target."""
    target = 0.2
    params = _run(_adaptive(target, max_strain_per_rate=2.0))
    ladder = params.ladder
    run = run_ladder(params)
    for rs in run.series:
        assert max(rung_errors(rs, params, run.n_atoms).values()) <= target
        if rs.chunks > 1:  # one chunk less did not meet it
            n = ladder.chunk_steps(rs.rate, 1e-3) // ladder.sample_every
            shorter = replace(rs, data={k: v[:-n] for k, v in rs.data.items()})
            assert max(rung_errors(shorter, params, run.n_atoms).values()) > target
    extended = [rs for rs in run.series if rs.chunks > 1 and rs.strain_run < 2.0]
    assert extended, "the test needs a rung that was extended and then met the target"
    again = run_ladder(params)  # deterministic
    assert [rs.steps for rs in again.series] == [rs.steps for rs in run.series]
    np.testing.assert_array_equal(again.series[-1].data["Sxy"], run.series[-1].data["Sxy"])


def test_block_error_zero_keeps_the_run_id() -> None:
    fixed = _run(PARENT_LADDER)
    same = _run(replace(PARENT_LADDER, strain_chunk=3.0, max_strain_per_rate=7.0))
    assert same == fixed and same.run_id == fixed.run_id
    assert "block_error" not in fixed.ladder.to_dict()
    adaptive = _run(replace(PARENT_LADDER, block_error=0.05, max_strain_per_rate=1.0))
    assert adaptive.run_id != fixed.run_id
    assert adaptive.ladder.to_dict()["max_strain_per_rate"] == 1.0
    assert RunParams.from_dict(adaptive.to_dict()) == adaptive


@pytest.mark.parametrize("changes", [{"block_error": 0.1}, {"strain_chunk": 0.3},
                                     {"max_strain_per_rate": 2.0}])
def test_adaptive_fields_change_the_id(changes: dict[str, float]) -> None:
    adaptive = _run(replace(PARENT_LADDER, block_error=0.05, max_strain_per_rate=1.0))
    changed = replace(adaptive, ladder=replace(adaptive.ladder, **changes))
    assert changed.run_id != adaptive.run_id


@pytest.mark.parametrize(("changes", "message"), [
    ({"block_error": 0.05}, r"max_strain_per_rate = 0\.0 is outside \[0\.2, inf\) with "
                            r"block_error = 0\.05.*; choose e\.g\. max_strain_per_rate=0\.8$"),
    ({"block_error": -0.1},
     r"block_error = -0\.1 is outside \[0, 1\).*; choose e\.g\. block_error=0\.02$"),
    ({"block_error": 0.05, "max_strain_per_rate": 1.0, "strain_chunk": 0.0},
     r"strain_chunk = 0\.0 is outside \(0, inf\).*; choose e\.g\. strain_chunk=0\.5$"),
])
def test_adaptive_fields_are_validated(changes: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        replace(PARENT_LADDER, **changes)


def test_extended_ladder() -> None:
    longer = PARENT_LADDER.extended([0.02, 0.01], strain_per_rate=0.5)
    assert longer.rates == (0.1, 0.05, 0.02, 0.01)
    assert longer.strain_per_rate == (0.2, 0.2, 0.5, 0.5)
    assert PARENT_LADDER.extended([0.02]).strain_per_rate == (0.2, 0.2, 0.2)
    with pytest.raises(ValueError, match=r"rates = \(\) is empty"):
        PARENT_LADDER.extended([])
    adaptive = _adaptive(0.1)
    assert adaptive.max_steps_at(0.05, 1e-3) == 10_000
    assert adaptive.steps_at(0.05, 1e-3) == 4000
    assert adaptive.chunk_steps(0.05, 1e-3) == 3000
    fixed = _adaptive(0.0)
    assert fixed.strain_chunk == 0.5 and fixed.max_strain_per_rate == 0.0  # reset
    assert fixed.max_steps_at(0.05, 1e-3) == fixed.steps_at(0.05, 1e-3) == 4000
