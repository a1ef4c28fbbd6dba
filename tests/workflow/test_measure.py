"""End-to-end measurements through the real LAMMPS with the real plugin."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from tiny_setup import TINY_CLI
from wetgran.analyse.balance import ENERGY_ACCOUNTING
from wetgran.analyse.ladder import ACCOUNTING_KEY
from wetgran.constants import PHI_RCP, PHI_RCP_3D
from wetgran.measure import StatePoint, measure, sweep
from wetgran.orchestrate.aggregate import series_balances
from wetgran.params import ModelParams, RunParams
from wetgran.reduce.scaling import fit_eq6, fit_eq7
from wetgran.reduce.stress import von_mises_from_components
from wetgran.results import load_measurements, measurement_key
from wetgran.results.schema import PhaseDiagram
from wetgran.storage import ResultsFile


def test_measurement_end_to_end(tmp_path: Path, tiny: dict[str, object]) -> None:
    out = tmp_path / "m.h5"
    m = measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1, 2), **tiny)

    # one run per seed in the file, each with its parameters and versions
    rf = ResultsFile(out)
    assert rf.finished_runs() == set(m.run_ids)
    run = rf.read_run(m.run_ids[0])
    assert run["params"]["system"]["phi"] == 0.8
    assert {"lammps", "wetgran", "plugin"} <= set(run["versions"])
    # the cost of the run: CPU seconds of LAMMPS in its process, at most its wall time
    # on one rank (plus the few threads of the MPI runtime)
    assert 0 < run["data"]["cpu_time"] <= 2 * run["data"]["wall_time"]
    summary = run["data"]["summary"]
    assert np.allclose(summary["rate"], [0.1, 0.05, 0.02])
    # a cohesive dense packing: bridges exist and rupture under shear
    assert np.all(summary["z_bridge"] > 0.5)
    assert np.all(summary["rupture_rate"] > 0)
    # the granular temperature falls with the shear rate (Fig. 2, inset)
    assert summary["T_G"][0] > summary["T_G"][-1]

    # the measurement is consistent with Eqs. 1 and 2 of its own offsets; the
    # 6 x 6 box's velocity profile from 5 frames may look banded, and then the
    # number is withheld (flag) but the extrapolation is kept
    o = {c: v for c, (v, _) in m.offsets.items()}
    if "shear_banding" in m.flags:
        assert np.isnan(m.yield_stress.sigma_y)
        sigma_y = m.extra["extrapolated_sigma_y"]
    else:
        sigma_y = m.yield_stress.sigma_y
        assert m.yield_stress.sigma_y_err > 0
    assert sigma_y == pytest.approx(
        von_mises_from_components(o["Sxx"], o["Syy"], o["Sxy"]), rel=1e-12)
    assert sigma_y > 0
    # shear stress resists the imposed shear (pressure sign convention)
    assert m.curves["Sxy"][0][0] < 0

    with h5py.File(out, "r") as f:
        g = f[f"measurements/{m.point.key}"]
        assert g.attrs["sigma_y"] == pytest.approx(m.yield_stress.sigma_y, nan_ok=True)
        assert json.loads(g.attrs["run_ids"]) == list(m.run_ids)
        assert "profile" in f[f"runs/{m.run_ids[0]}"]


def test_rerun_skips_finished_runs(tmp_path: Path, tiny: dict[str, object],
                                   request: pytest.FixtureRequest) -> None:
    out = tmp_path / "m.h5"
    first = measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1,), **tiny)
    stamp = ResultsFile(out).read_run(first.run_ids[0])["finished_utc"]

    calls = request.getfixturevalue("count_runs")
    second = measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1, 2), **tiny)
    assert calls == [2]  # seed 1 was already in the file
    assert ResultsFile(out).read_run(first.run_ids[0])["finished_utc"] == stamp
    assert second.run_ids[0] == first.run_ids[0]


def test_frictional_balance_of_an_older_accounting_is_recomputed(
        tmp_path: Path, tiny: dict[str, object]) -> None:
    """A frictional run stores its balance with the accounting's version, and that
    balance is the one its stored series give; a run stored with an older accounting
    (no version) is balanced again from its series when it is aggregated, while a
    current one is read as stored."""
    out = tmp_path / "m.h5"
    point = StatePoint(0.74, 0.01, 6.0)  # below the frictional jamming of mu = 0.1
    model = tiny["model"]
    assert isinstance(model, ModelParams)
    kwargs = {**tiny, "model": replace(model, friction=0.1)}
    first = measure(point, out, seeds=(1,), **kwargs)
    run_id = first.run_ids[0]
    stored = ResultsFile(out).read_run(run_id)
    assert stored["data"].get("status") != "failed", stored["data"].get("failure")
    summary = stored["data"]["summary"]
    assert summary[ACCOUNTING_KEY] == ENERGY_ACCOUNTING
    params = RunParams.from_dict(stored["params"])
    again = [b.ratio for b in series_balances(stored["data"], params)]
    np.testing.assert_allclose(summary["energy_ratio"], again, rtol=1e-12)
    ratios = [b.ratio for b in first.energy_balance]

    def tamper(drop_version: bool) -> list[float]:
        with h5py.File(out, "r+") as f:
            g = f[f"runs/{run_id}/summary"]
            g["energy_ratio"][...] = 2.0 * np.asarray(again)
            if drop_version and ACCOUNTING_KEY in g.attrs:
                del g.attrs[ACCOUNTING_KEY]
        return [b.ratio for b in measure(point, out, seeds=(1,), **kwargs).energy_balance]

    np.testing.assert_allclose(tamper(drop_version=False), 2.0 * np.asarray(ratios))
    np.testing.assert_allclose(tamper(drop_version=True), ratios, rtol=1e-12)


def test_two_scenes_at_one_point_keep_both_measurements(tmp_path: Path,
                                                        tiny: dict[str, object]) -> None:
    # the paper's disks and frictional disks at the same (phi, eps, L), one file: each
    # measurement is stored under its own name and neither overwrites the other
    out = tmp_path / "m.h5"
    point = StatePoint(0.8, 0.01, 6.0)
    model = tiny["model"]
    assert isinstance(model, ModelParams)
    paper = measure(point, out, seeds=(1,), **tiny)
    rough = measure(point, out, seeds=(1,), **{**tiny, "model": replace(model, friction=0.5)})
    assert (paper.key, rough.key) == ("phi0.8_eps0.01_L6", "phi0.8_eps0.01_L6_mu0.5")
    stored = {m.key: m for m in load_measurements(out)}
    assert set(stored) == {paper.key, rough.key}
    assert stored[paper.key].run_ids == paper.run_ids != rough.run_ids
    assert stored[rough.key].run_ids == rough.run_ids


@pytest.mark.parametrize(("kwargs", "key"), [
    ({}, "phi0.8_eps0.01_L20"),
    ({"dimension": 3}, "phi0.8_eps0.01_L20_3d"),
    ({"friction": 0.1}, "phi0.8_eps0.01_L20_mu0.1"),
    ({"restitution": 0.9}, "phi0.8_eps0.01_L20_e0.9"),
    ({"dimension": 3, "friction": 0.5, "restitution": 0.7}, "phi0.8_eps0.01_L20_3d_mu0.5_e0.7"),
])
def test_the_measurement_name_carries_the_scene(kwargs: dict[str, float], key: str) -> None:
    assert measurement_key(0.8, 0.01, 20.0, **kwargs) == key


def test_concurrent_sweeps_share_a_file(tmp_path: Path, tiny: dict[str, object],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Two sweeps on one results file: runs the other one stored meanwhile are kept.

    The first run of this sweep is also stored "by another process" while it
    computes (a deterministic run, same id): the sweep must neither fail nor
    store it twice, and must skip the second run, stored before its turn.
    """
    import wetgran.orchestrate.executor as wm

    out = tmp_path / "shared.h5"
    point = StatePoint(0.8, 0.01, 6.0)
    real = wm.execute_run
    other = ResultsFile(out)
    seen: list[int] = []

    def racing(params_dict: dict[str, object], *args: object, **kwargs: object
               ) -> dict[str, object]:
        seen.append(params_dict["system"]["seed"])
        result = real(params_dict, *args, **kwargs)
        if len(seen) == 1:  # the other sweep finishes seed 1 and then seed 2
            other.add_run(result["run_id"], result["params"], result["data"])
            twin = dict(params_dict, system=dict(params_dict["system"], seed=2))
            res2 = real(twin, *args, **kwargs)
            other.add_run(res2["run_id"], res2["params"], res2["data"])
        return result

    monkeypatch.setattr(wm, "execute_run", racing)
    m = measure(point, out, seeds=(1, 2), **tiny)
    assert seen == [1]  # seed 2 was skipped, stored meanwhile
    assert ResultsFile(out).finished_runs() == set(m.run_ids)


def test_killed_sweep_resumes(tmp_path: Path) -> None:
    """SIGKILL a sweep once a run is stored; the rerun keeps it and finishes the rest."""
    out = tmp_path / "sweep.h5"
    cmd = [sys.executable, "-m", "wetgran.cli", "sweep", "--phi", "0.8", "--eps", "0.01,0.05",
           "--seeds", "2", "--out", str(out), *TINY_CLI]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if out.exists() and len(ResultsFile(out).finished_runs()) >= 1:
                break
            if proc.poll() is not None:
                pytest.fail(f"sweep ended early: {proc.stderr.read().decode()}")
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    kept = ResultsFile(out).finished_runs()
    assert 1 <= len(kept) < 4
    stamps = {rid: ResultsFile(out).read_run(rid)["finished_utc"] for rid in kept}

    done = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert len(result["measurements"]) == 2
    rf = ResultsFile(out)
    assert len(rf.finished_runs()) == 4
    for rid, stamp in stamps.items():
        assert rf.read_run(rid)["finished_utc"] == stamp


def test_sweep_fits_phase_diagram(tmp_path: Path, tiny: dict[str, object]) -> None:
    diagram = sweep([StatePoint(0.75, 0.01, 6.0), StatePoint(0.8, 0.01, 6.0)],
                    tmp_path / "s.h5", seeds=(1,), **tiny)
    assert len(diagram.measurements) == 2
    assert 0.01 in diagram.eq6 and diagram.eq7 is not None
    assert diagram.eq7.prefactor > 0
    with h5py.File(tmp_path / "s.h5", "r") as f:
        assert f["phase_diagram"].attrs["eq7_B"] == pytest.approx(diagram.eq7.prefactor)


def test_a_sweep_of_spheres_fits_with_their_phi_rcp(spheres: tuple[Path, PhaseDiagram]) -> None:
    """Eqs. 6 and 7 of a sweep of spheres take their 0.640, not the disks' 0.84, and
    store it in ``/phase_diagram`` (a sweep of disks stores none: its layout stays)."""
    path, diagram = spheres
    ms = diagram.measurements
    assert [m.key for m in ms] == [f"{p.key}_3d" for p in (m.point for m in ms)]
    args = ([m.phi for m in ms], [m.eps for m in ms], [m.sigma_y for m in ms],
            [m.sigma_y_err for m in ms])
    assert diagram.phi_rcp == PHI_RCP_3D
    assert diagram.eq7 is not None and diagram.eq7 == fit_eq7(*args, PHI_RCP_3D)
    assert diagram.B != pytest.approx(fit_eq7(*args, PHI_RCP).prefactor, rel=0.05)
    at = [i for i, m in enumerate(ms) if m.eps == 0.02]
    assert diagram.eq6[0.02] == fit_eq6(*([a[i] for i in at] for a in (args[0], *args[2:])),
                                        PHI_RCP_3D)
    with h5py.File(path, "r") as f:
        stored = dict(f["phase_diagram"].attrs)
    assert stored["phi_rcp"] == PHI_RCP_3D and stored["eq7_B"] == diagram.B
    assert PhaseDiagram.from_tree({"eq6": {}, **stored}).phi_rcp == PHI_RCP_3D
    assert "phi_rcp" not in PhaseDiagram(phi_rcp=PHI_RCP).to_tree()


def test_runs_on_a_dask_cluster(tmp_path: Path, tiny: dict[str, object]) -> None:
    import distributed  # part of the test extras

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        m = measure(StatePoint(0.8, 0.01, 6.0), tmp_path / "d.h5", seeds=(1, 2),
                    dask_scheduler=cluster.scheduler_address, **tiny)
    assert ResultsFile(tmp_path / "d.h5").finished_runs() == set(m.run_ids)
    # offsets measured from the workers' runs; shear stress resists the shear
    assert all(np.isfinite(v) and e > 0 for v, e in m.offsets.values())
    assert m.curves["Sxy"][0][0] < 0


def test_unreachable_dask_scheduler(tmp_path: Path, tiny: dict[str, object],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import wetgran.orchestrate.executor as wm

    monkeypatch.setattr(wm, "DASK_CONNECT_TIMEOUT", 2.0)
    with pytest.raises(RuntimeError, match="cannot reach the Dask scheduler"):
        measure(StatePoint(0.8, 0.01, 6.0), tmp_path / "d.h5", seeds=(1, 2),
                dask_scheduler="tcp://127.0.0.1:9", **tiny)


def _store_synthetic_runs(out: Path, sxy: np.ndarray, rates: np.ndarray,
                          banded: bool = False) -> list:
    """Runs whose Sxx, Syy approach offsets but whose Sxy follows ``sxy``.

    ``banded`` marks the velocity profile of the first seed's slowest rate as banded.
    """
    from wetgran.params import LadderParams, RunParams, SystemParams

    ladder = LadderParams(rates=tuple(rates), strain_per_rate=1.0, sample_every=10,
                          transient_strain=0.1)
    rf = ResultsFile(out)
    runs = []
    rng = np.random.default_rng(5)
    for seed in (1, 2, 3):
        p = RunParams(system=SystemParams(phi=0.8, length=20.0, seed=seed), ladder=ladder)
        err = np.full(rates.size, 1e-3)
        summary = {"rate": rates, "rupture_rate": rates, "start_index": np.zeros(rates.size)}
        curves = {"Sxx": 0.1 + 2 * rates, "Syy": 0.09 + 2 * rates, "Sxy": sxy,
                  "T_G": rates, "z_bridge": np.full(rates.size, 3.0)}
        for name, values in curves.items():
            summary[name] = values + rng.normal(0, 1e-3, rates.size)
            summary[f"{name}_err"] = err
        data = {"summary": summary, "n_atoms": 400, "phi_realised": 0.8}
        if seed == 1:
            dev = 0.5 if banded else 0.0
            data["profile"] = {"rate07": {"banded": banded, "max_deviation": dev}}
        rf.add_run(p.run_id, p.to_dict(), data)
        runs.append(p)
    return runs


def test_no_plateau_reports_no_yield_stress(tmp_path: Path) -> None:
    from wetgran.measure import aggregate

    rates = np.geomspace(0.05, 0.0005, 8)
    runs = _store_synthetic_runs(tmp_path / "s.h5", -0.05 * np.log(rates / 0.1), rates)
    m = aggregate(StatePoint(0.8, 0.01, 20.0), runs, ResultsFile(tmp_path / "s.h5"), n_boot=50)
    assert "Sxy:no_plateau" in m.flags
    assert np.isnan(m.yield_stress.sigma_y)
    out = m.to_json()
    assert out["sigma_y"] is None and out["offsets"]["Sxy"]["value"] is None
    assert out["offsets"]["Sxx"]["value"] == pytest.approx(0.1, abs=0.01)
    json.dumps(out, allow_nan=False)  # strict JSON


def test_plateau_gives_yield_stress(tmp_path: Path) -> None:
    from wetgran.measure import aggregate

    rates = np.geomspace(0.05, 0.0005, 8)
    runs = _store_synthetic_runs(tmp_path / "s.h5", -0.04 - 3 * rates, rates)
    m = aggregate(StatePoint(0.8, 0.01, 20.0), runs, ResultsFile(tmp_path / "s.h5"), n_boot=50)
    assert not any("no_plateau" in f for f in m.flags)
    expected = von_mises_from_components(0.1, 0.09, -0.04)
    assert m.yield_stress.sigma_y == pytest.approx(expected, abs=4 * m.yield_stress.sigma_y_err)


@pytest.mark.parametrize("banded", [False, True])
def test_shear_bands_give_no_yield_stress(tmp_path: Path, banded: bool) -> None:
    """A banded velocity profile in any run: flag, and no number (paper, Fig. 3)."""
    from wetgran.measure import aggregate

    rates = np.geomspace(0.05, 0.0005, 8)
    runs = _store_synthetic_runs(tmp_path / "s.h5", -0.04 - 3 * rates, rates, banded=banded)
    m = aggregate(StatePoint(0.8, 0.01, 20.0), runs, ResultsFile(tmp_path / "s.h5"), n_boot=50)
    assert ("shear_banding" in m.flags) == banded
    out = m.to_json()
    if banded:
        assert out["sigma_y"] is None and out["principal"]["sigma1"] is None
        assert out["extrapolated_sigma_y"] == pytest.approx(
            von_mises_from_components(0.1, 0.09, -0.04), rel=0.1)
    else:
        assert out["sigma_y"] == pytest.approx(von_mises_from_components(0.1, 0.09, -0.04),
                                               rel=0.1)


def test_energy_balance_through_lammps(tmp_path: Path, tiny: dict[str, object]) -> None:
    """Shear work = rupture dissipation + Delta(KE + PE), run by run, through LAMMPS.

    The balance is exact but for the integrator: at dt = 0.001 it misses by about
    1 % (it falls with dt: 0.9926, 0.9975 at dt = 0.001, 0.00025, L = 10, rate
    0.02), well inside the 5 % the flag allows.  At rate 0.05 the tiny run covers a
    strain of 0.4 (8 tau), many rupture times, after the 0.1 rate before it.
    """
    from wetgran.analyse.balance import BALANCE_TOLERANCE
    from wetgran.measure import aggregate
    from wetgran.params import RunParams

    out = tmp_path / "m.h5"
    point = StatePoint(0.8, 0.01, 6.0)
    m = measure(point, out, seeds=(1, 2), **tiny)
    at = {b.rate: b for b in m.energy_balance}
    assert sorted(at) == [0.02, 0.05, 0.1]
    b = at[0.05]
    assert b.n_seeds == 2 and b.missing == ()
    for ratio, err in zip(b.per_seed, b.per_seed_err, strict=True):
        assert 0 < err < 0.02
        assert abs(ratio - 1.0) < 0.03
    assert abs(b.ratio - 1.0) < BALANCE_TOLERANCE
    assert not any(f.startswith("energy_imbalance") for f in m.flags)

    # per run in the summary, combined in the measurement group and in the JSON
    rf = ResultsFile(out)
    run = rf.read_run(m.run_ids[0])["data"]
    assert run["summary"]["energy_ratio"][1] == pytest.approx(b.per_seed[0])
    assert run["summary"]["energy_missing"] == ""
    assert {"dissipated", "pe", "ke"} <= set(run["series"]["01"])
    group = rf.read_group(f"measurements/{point.key}")["energy_balance"]
    assert np.allclose(group["ratio"], [x.ratio for x in m.energy_balance])
    assert group["per_seed"].shape == (2, 3) and group["n_seeds"] == 2
    entry = json.loads(json.dumps(m.to_json()))["energy_balance"][1]
    assert entry["rate"] == 0.05 and entry["ratio"] == pytest.approx(b.ratio)
    assert entry["n_seeds"] == 2

    # a file stored before the balance existed: no energy arrays in the summary,
    # no dissipated, pe and ke series.  The balance is recomputed from eps times the
    # rupture count, without Delta U, and says so.
    old = tmp_path / "old.h5"
    with h5py.File(out, "r") as src, h5py.File(old, "w") as dst:
        for key, value in src.attrs.items():
            dst.attrs[key] = value
        src.copy("runs", dst)
        for rid in m.run_ids:
            g = dst[f"runs/{rid}"]
            for key in [k for k in g["summary"] if k.startswith("energy_")]:
                del g["summary"][key]
            del g["summary"].attrs["energy_missing"]
            for series in g["series"].values():
                for key in ("dissipated", "pe", "ke"):
                    del series[key]
    params = [RunParams.from_dict(ResultsFile(old).read_run(r)["params"]) for r in m.run_ids]
    legacy = aggregate(point, params, ResultsFile(old), n_boot=50)
    lb = {x.rate: x for x in legacy.energy_balance}[0.05]
    assert lb.missing == ("delta_u", "dissipated")
    assert np.all(np.isfinite(lb.per_seed_err)) and lb.error > 0
    # without Delta U the ratio is noisier, but consistent with the complete one
    assert abs(lb.ratio - b.ratio) < 3 * lb.error


def test_time_step_per_rate_through_lammps(tmp_path: Path) -> None:
    """With dt_rate, LAMMPS runs every rung at dt_at(rate): the strain per sample
    interval is rate * sample_every * dt_at(rate), the energy still balances."""
    from tiny_setup import TINY_LADDER, TINY_MODEL
    from wetgran.analyse.ladder import LadderAnalysis
    from wetgran.params import IntegrationParams, RunParams, SystemParams
    from wetgran.simulate.run import run_ladder

    integ = IntegrationParams(dt=1e-3, dt_rate=0.05, dt_exponent=1.0)
    params = RunParams(model=TINY_MODEL, system=SystemParams(phi=0.8, length=6.0, seed=1),
                       integration=integ, ladder=TINY_LADDER)
    run = run_ladder(params, tmp_path)
    for rs in run.series:
        dt = integ.dt_at(rs.rate)
        assert rs.steps == TINY_LADDER.steps_at(rs.rate, dt)
        step = np.diff(rs.data["strain"])
        step = step[np.abs(step) < 0.5]  # leave out the box flips
        assert np.median(step) == pytest.approx(rs.rate * TINY_LADDER.sample_every * dt,
                                                rel=1e-3)
    assert [integ.dt_at(rs.rate) for rs in run.series] == pytest.approx([1e-3, 1e-3, 4e-4])
    summary = LadderAnalysis(run).run()
    assert abs(summary.balance[-1].ratio - 1.0) < 0.05


@pytest.mark.parametrize(("dimension", "flagged"), [(2, True), (3, False)])
def test_the_low_phi_flag_is_the_papers_bound_for_disks(dimension: int, flagged: bool,
                                                        tmp_path: Path) -> None:
    """phi 0.5 is below the paper's 0.54 for disks; spheres have no such bound."""
    import warnings

    from tiny_setup import TINY_INTEGRATION, TINY_LADDER, TINY_MODEL

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = measure(StatePoint(0.5, 0.05, 5.0), tmp_path / "low.h5", seeds=(1,),
                    ladder=TINY_LADDER, model=replace(TINY_MODEL, dimension=dimension),
                    integration=TINY_INTEGRATION, n_boot=20)
    assert ("low_phi" in m.flags) is flagged
