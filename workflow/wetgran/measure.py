"""Yield-stress measurements and sweeps: run, store, resume, aggregate.

:func:`measure` turns one state point (packing fraction, capillary energy,
box length) into a yield stress: one ladder run per seed, each stored
atomically in the results file the moment it finishes, then the seed
average of every stress component at every rate, the offsets at vanishing
shear rate (:mod:`wetgran.reduce.offsets`), the principal stresses (Eq. 1) and the
von Mises yield stress (Eq. 2, :mod:`wetgran.reduce.stress`), and the energy balance
of every rate (:mod:`wetgran.analyse.balance`).  :func:`sweep` does
this for a grid of state points, runs all of their seeds in one pool of
workers, and fits Eqs. 6 and 7 to the result.

Runs already in the results file (same parameters, hence the same run id)
are never recomputed: rerunning an interrupted measurement resumes it.

Every run is guarded (:mod:`wetgran.simulate.guard`).  A run that breaks a guard is
stored as *failed* (status, the violation with its reason, step and rate,
the guard bounds, parameters and versions, and the samples up to the
failure), is never counted into a yield stress, and makes its measurement
report ``sigma_y = None`` with the flag ``unstable: <reason> at step <N>``.
A failed run is deterministic (same parameters, same failure), so resuming
does not rerun it unless ``retry_failed=True``.
"""

from __future__ import annotations

import json
import math
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .analyse.balance import NO_SERIES, RateBalance, combine_seeds, energy_balance
from .analyse.ladder import BALANCE_KEYS, DRIFT_LIMIT, LadderAnalysis, rung_converged
from .constants import PHI_SHEAR_BANDS
from .flags import (
    BOOTSTRAP_FAILED,
    LOW_PHI,
    NO_PLATEAU,
    SHEAR_BANDING,
    energy_imbalance,
    not_stationary,
    of_component,
)
from .params import (
    GuardParams,
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    SystemParams,
)
from .reduce.offsets import OffsetFit, bootstrap_offsets, fit_offset
from .reduce.scaling import ScalingFit, ScalingPoint, fit_phase_diagram
from .reduce.stress import COMPONENTS, YieldStress, seed_average, yield_stress
from .simulate.run import run_ladder
from .simulate.series import LadderRun, Violation
from .storage import ResultsFile
from .versions import versions

__all__ = [
    "Measurement",
    "PhaseDiagram",
    "StatePoint",
    "execute_run",
    "extend_runs",
    "json_safe",
    "measure",
    "measurement_key",
    "run_params",
    "sweep",
]

CURVES = (*COMPONENTS, "T_G", "z_bridge")
"""Seed-averaged quantities stored with a measurement."""

DASK_CONNECT_TIMEOUT = 30.0
"""Seconds to wait for a Dask scheduler before giving up."""


@dataclass(frozen=True)
class StatePoint:
    """One point of the phase diagram: its runs differ only by the seed."""

    phi: float
    eps: float
    length: float

    @property
    def key(self) -> str:
        """Group name in the results file, e.g. ``phi0.8_eps0.01_L20``."""
        return measurement_key(self.phi, self.eps, self.length)


def measurement_key(phi: float, eps: float, length: float) -> str:
    """Name of a measurement in the results file."""
    return f"phi{phi:g}_eps{eps:g}_L{length:g}"


@dataclass(frozen=True)
class Measurement:
    """A yield-stress measurement at one state point.

    Attributes
    ----------
    point : StatePoint
    run_ids : tuple of str
        One per seed.
    rates : ndarray
        The ladder (fast to slow).
    curves : dict
        ``name -> (mean, error)`` arrays over seeds, for :data:`CURVES`.
    fits : dict of str to OffsetFit
        Offset fit per stress component.
    offsets : dict
        ``component -> (offset, error)``; errors from the bootstrap over seeds.
    yield_stress : stress.YieldStress
    flags : tuple of str
        Warnings: ``"<component>:no_plateau"`` and other fit flags,
        ``"shear_banding"``, ``"low_phi"``, ``"not_stationary@<rate>"``,
        ``"energy_imbalance@<rate>"``, and ``"unstable: <reason> at step <N>"``
        for every run stopped by a run guard (then ``sigma_y`` is NaN).
    energy_balance : tuple of balance.RateBalance
        Shear work over rupture dissipation at each rate, per seed and combined.
    """

    point: StatePoint
    run_ids: tuple[str, ...]
    seeds: tuple[int, ...]
    rates: np.ndarray
    curves: dict[str, tuple[np.ndarray, np.ndarray]]
    fits: dict[str, OffsetFit]
    offsets: dict[str, tuple[float, float]]
    yield_stress: Any
    flags: tuple[str, ...]
    energy_balance: tuple[RateBalance, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def failed_runs(self) -> list[dict[str, Any]]:
        """The runs stopped by a run guard: seed, run id and the violation."""
        return list(self.extra.get("failed_runs", []))

    def to_json(self) -> dict[str, Any]:
        """The JSON object printed by ``wetgran measure --json``.

        Values that could not be measured (NaN: a component without a plateau)
        are ``null``.
        """
        ys = self.yield_stress
        return json_safe({
            "phi": self.point.phi,
            "eps": self.point.eps,
            "length": self.point.length,
            "sigma_y": ys.sigma_y,
            "sigma_y_err": ys.sigma_y_err,
            "offsets": {c: {"value": v, "error": e} for c, (v, e) in self.offsets.items()},
            "principal": {"sigma1": ys.sigma1, "sigma1_err": ys.sigma1_err,
                          "sigma2": ys.sigma2, "sigma2_err": ys.sigma2_err},
            "fits": {c: {"model": f.model, "flags": list(f.flags)} for c, f in self.fits.items()},
            "rates": [float(r) for r in self.rates],
            "seeds": list(self.seeds),
            "run_ids": list(self.run_ids),
            "flags": list(self.flags),
            "energy_balance": [b.to_json() for b in self.energy_balance],
            **self.extra,
        })

    def to_tree(self) -> dict[str, Any]:
        """Layout of ``/measurements/<key>`` in the results file."""
        ys = self.yield_stress
        tree: dict[str, Any] = {
            "phi": self.point.phi, "eps": self.point.eps, "length": self.point.length,
            "n_seeds": len(self.seeds), "run_ids": json.dumps(list(self.run_ids)),
            "seeds": json.dumps(list(self.seeds)), "flags": json.dumps(list(self.flags)),
            **ys.to_dict(), "rate": self.rates,
        }
        for name, (mean, err) in self.curves.items():
            tree[name] = mean
            tree[f"{name}_err"] = err
        if self.energy_balance:
            eb = self.energy_balance
            tree["energy_balance"] = {
                "rate": [b.rate for b in eb], "ratio": [b.ratio for b in eb],
                "error": [b.error for b in eb], "n_seeds": len(self.seeds),
                "per_seed": np.array([b.per_seed for b in eb]).T,
                "per_seed_err": np.array([b.per_seed_err for b in eb]).T,
                "missing": ",".join(eb[0].missing)}
        tree["fits"] = {
            c: {"model": f.model, "offset": self.offsets[c][0], "offset_err": self.offsets[c][1],
                "fit_offset_err": f.offset_err, "params": json.dumps(dict(f.params)),
                "flags": json.dumps(list(f.flags)), "reduced_chi2": f.reduced_chi2}
            for c, f in self.fits.items()
        }
        if self.failed_runs:
            tree["failed_runs"] = json.dumps(self.failed_runs)
        return tree


def json_safe(obj: Any) -> Any:
    """Replace NaN and infinities by ``None`` (strict JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


@dataclass(frozen=True)
class PhaseDiagram:
    """Fits of Eq. 6 (per capillary energy) and Eq. 7 (all points) to a sweep."""

    measurements: tuple[Measurement, ...]
    eq6: dict[float, ScalingFit]
    eq7: ScalingFit | None

    def to_tree(self) -> dict[str, Any]:
        """Layout of ``/phase_diagram`` in the results file."""
        tree: dict[str, Any] = {"eq6": {
            f"eps{eps:g}": {"eps": eps, "K": fit.prefactor, "K_err": fit.param_errors["prefactor"]}
            for eps, fit in self.eq6.items()
        }}
        if self.eq7 is not None:
            tree.update(eq7_B=self.eq7.prefactor, eq7_B_err=self.eq7.param_errors["prefactor"],
                        eq7_chi2=self.eq7.chi2)
        return tree


# ------------------------------------------------------------------ run level


def execute_run(params_dict: dict[str, Any], dump_frames: int = 0,
                on_rate: Callable[[int, int, float], None] | None = None,
                guard_dict: dict[str, Any] | None = None, state: bytes | None = None,
                first_rung: int = 0) -> dict[str, Any]:
    """Run one ladder and reduce it; the unit of work sent to a worker.

    Takes and returns plain data so that it can cross process boundaries.
    ``guard_dict`` is :meth:`GuardParams.to_dict` (default bounds if ``None``).
    With ``state`` (the stored final state of a run of the first ``first_rung``
    rungs), only rungs ``first_rung, ...`` are run, from that state
    (:func:`~wetgran.simulate.run.run_ladder`); the result then holds those rungs only
    (series numbered from ``first_rung``), for :func:`extend_runs` to join.

    Returns
    -------
    dict
        ``{"run_id", "params", "data"}`` with ``data`` ready for
        :meth:`~wetgran.storage.ResultsFile.add_run`; ``data["status"]`` is
        ``"finished"``, or ``"failed"`` for a run stopped by a run guard (then
        ``data["failure"]`` holds the violation and nothing is analysed).
        A finished run carries its final state as ``data["state"]`` (uint8).
    """
    params = RunParams.from_dict(params_dict)
    guard = GuardParams.from_dict(guard_dict or {})
    dump_every = 0
    if dump_frames > 0:
        dt_at = params.integration.dt_at
        shortest = min(params.ladder.steps_at(r, dt_at(r)) for r in params.ladder.rates)
        dump_every = max(params.ladder.sample_every, shortest // dump_frames)
    with tempfile.TemporaryDirectory(prefix="wetgran-run-") as tmp:
        run = run_ladder(params, Path(tmp), dump_every=dump_every, progress=on_rate,
                         guard=guard, restart=state, first_rung=first_rung,
                         rung_done=rung_converged)
        if run.failure is not None:
            return _failed_run(run)
        summary = LadderAnalysis(run).run()
        profiles = _profiles(run) if dump_every else {}
    series = {
        f"{first_rung + k:02d}": {"rate": rs.rate, "steps": rs.steps,
                                  "start_index": int(summary.start_index[k]),
                                  "strain_run": rs.strain_run, "chunks": rs.chunks,
                                  **_raw_series(rs)}
        for k, rs in enumerate(run.series)
    }
    data = {"status": "finished", "guard": guard.to_dict(), "n_atoms": run.n_atoms,
            "wall_time": run.wall_time, "cpu_time": run.cpu_time,
            "phi_realised": params.realised_phi,
            "summary": summary.to_tree(), "series": series,
            "state": np.frombuffer(run.state or b"", dtype=np.uint8)}
    if profiles:
        data["profile"] = profiles
    return {"run_id": params.run_id, "params": params.to_dict(), "data": data}


RAW_SERIES = ("strain", "Sxx", "Syy", "Sxy", "T_G", "bridges", "ruptured", "dissipated", "pe",
              "ke")
"""Time series stored per rate."""


def _raw_series(rs: Any) -> dict[str, Any]:
    """Stored time series of one rate, with the largest overlap and drift its guard recorded."""
    out: dict[str, Any] = {name: rs.data[name] for name in RAW_SERIES}
    rows = rs.guard
    if rows and len(rows["step"]):
        out["guard_max_overlap"] = float(np.max(rows["max_overlap"]))
        out["guard_max_drift"] = float(np.max(np.abs(rows["drift"])))
    return out


def _failed_run(run: LadderRun) -> dict[str, Any]:
    """Stored form of a run stopped by a run guard: the violation and the raw samples."""
    params = run.params
    series = {f"{run.first_rung + k:02d}": {"rate": rs.rate, "steps": rs.steps,
                                           **_raw_series(rs)}
              for k, rs in enumerate(run.series)}
    data = {"status": "failed", "failure": run.failure.to_dict(), "guard": run.guard.to_dict(),
            "n_atoms": run.n_atoms, "wall_time": run.wall_time, "cpu_time": run.cpu_time,
            "phi_realised": params.realised_phi, "series": series}
    return {"run_id": params.run_id, "params": params.to_dict(), "data": data}


def _profiles(run: Any) -> dict[str, Any]:
    """Velocity profile and coordination from the dumps, one group per rate."""
    from .analyse.trajectory import Coordination, VelocityProfile, load_dump

    m = run.params.model
    s_c = m.eps / m.Fc if m.Fc > 0 else 0.0
    out: dict[str, Any] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k, rs in enumerate(run.series, start=run.first_rung):
            if rs.dump is None or not rs.dump.exists():
                continue
            u = load_dump(rs.dump)
            prof = VelocityProfile(u, rate=rs.rate, nbins=8).run()
            coord = Coordination(u, s_c).run()
            out[f"{k:02d}"] = {"rate": rs.rate, "y": prof.results.y, "vx": prof.results.vx,
                               **prof.results.summary.to_dict(),
                               "z_contact": coord.results.z_contact,
                               "z_bridge_max": coord.results.z_bridge_max}
    return out


# ------------------------------------------------------------- orchestration


@contextmanager
def _executor(jobs: int, dask_scheduler: str | None, n_tasks: int) -> Iterator[Executor | None]:
    """A pool for the runs: Dask client, local processes, or ``None`` (in-process)."""
    if dask_scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("--dask-scheduler needs dask.distributed: "
                               "pip install 'wetgran[dask]'") from None
        try:
            client = Client(dask_scheduler, timeout=DASK_CONNECT_TIMEOUT)
        except OSError as exc:
            raise RuntimeError(f"cannot reach the Dask scheduler at {dask_scheduler!r}: "
                               f"{exc}") from None
        try:
            with client.get_executor(pure=False) as executor:
                yield executor
        finally:
            client.close()
    elif jobs > 1 and n_tasks > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, n_tasks)) as executor:
            yield executor
    else:
        yield None


@dataclass(frozen=True)
class _Task:
    """One run for :func:`_compute`: its parameters, the arguments of
    :func:`execute_run` after ``guard_dict`` and what to do with its output."""

    params: RunParams
    tail: tuple[Any, ...] = ()
    first_rung: int = 0
    finish: Callable[[dict[str, Any]], dict[str, Any]] | None = None

    @property
    def units(self) -> int:
        """Rates this task runs (the unit of progress)."""
        return len(self.params.ladder.rates) - self.first_rung


def _compute(tasks: Sequence[_Task], results: ResultsFile, *, jobs: int,
             dask_scheduler: str | None, dump_frames: int,
             progress: Callable[[int, int], None] | None, guard_dict: dict[str, Any],
             overwrite: set[str], total: int, finished: int) -> list[str]:
    """Run ``tasks`` in-process or on a pool; store each output as it arrives.

    ``overwrite`` holds ids that replace a stored run (retries); any other
    run stored meanwhile by another sweep on the same file is kept.
    """
    vers = versions()
    computed: list[str] = []
    if progress:
        progress(finished, total)

    def stored_meanwhile() -> set[str]:
        return results.finished_runs() if results.exists() else set()

    def store(task: _Task, out: dict[str, Any]) -> None:
        nonlocal finished
        if task.finish is not None:
            out = task.finish(out)
        retry = out["run_id"] in overwrite
        # another sweep on the same file may have stored this (deterministic) run
        # since the list was made: keep the stored one
        if retry or out["run_id"] not in stored_meanwhile():
            results.add_run(out["run_id"], out["params"], out["data"], vers, overwrite=retry)
            computed.append(out["run_id"])
        finished += task.units
        if progress:
            progress(finished, total)

    with _executor(jobs, dask_scheduler, len(tasks)) as executor:
        if executor is None:
            for task in tasks:
                p = task.params
                if p.run_id not in overwrite and p.run_id in stored_meanwhile():
                    finished += task.units  # done by another sweep meanwhile
                    continue
                base = finished - task.first_rung

                def on_rate(k: int, n: int, rate: float, base: int = base) -> None:
                    if progress:
                        progress(base + k - 1, total)  # the last rate counts when stored

                store(task, execute_run(p.to_dict(), dump_frames, on_rate, guard_dict,
                                        *task.tail))
        else:
            futures = {executor.submit(execute_run, t.params.to_dict(), dump_frames, None,
                                       guard_dict, *t.tail): t for t in tasks}
            for fut in as_completed(futures):
                store(futures[fut], fut.result())
    return computed


def run_all(
    params: Sequence[RunParams],
    results: ResultsFile,
    *,
    jobs: int = 1,
    dask_scheduler: str | None = None,
    dump_frames: int = 0,
    progress: Callable[[int, int], None] | None = None,
    guard: GuardParams | None = None,
    retry_failed: bool = False,
) -> list[str]:
    """Run every parameter set not yet in ``results``; store each as it finishes.

    A run stopped by a run guard is stored as failed and the others carry on.
    Stored runs are skipped, failed ones too unless ``retry_failed`` (a failed
    run is deterministic: rerunning it with the same parameters and bounds
    fails again; retry after changing the guard bounds).

    Returns
    -------
    list of str
        The run ids that were computed now (finished ones are skipped).
    """
    done = results.finished_runs() if results.exists() else set()
    failed = results.failed_runs() if results.exists() and retry_failed else set()
    done -= failed
    todo = {p.run_id: p for p in params if p.run_id not in done}
    # progress counts rates: a run in this process reports each rate it finishes
    total = sum(len(p.ladder.rates) for p in params)
    finished = total - sum(len(p.ladder.rates) for p in todo.values())
    return _compute([_Task(p) for p in todo.values()], results, jobs=jobs,
                    dask_scheduler=dask_scheduler, dump_frames=dump_frames, progress=progress,
                    guard_dict=(guard or GuardParams()).to_dict(), overwrite=failed,
                    total=total, finished=finished)


def _strain_run(data: dict[str, Any], params: RunParams) -> np.ndarray:
    """Strain realised at each rate of a stored finished run (from its series
    when it was stored before ``summary/strain_run`` existed)."""
    summary = data["summary"]
    if "strain_run" in summary:
        return np.asarray(summary["strain_run"], dtype=float)
    return np.array([float(g["steps"]) * float(g["rate"])
                     * params.integration.dt_at(float(g["rate"]))
                     for _, g in sorted(data["series"].items())])


def _join_child(parent: dict[str, Any], parent_params: RunParams,
                new: dict[str, Any]) -> dict[str, Any]:
    """A child's stored data: the parent's rungs followed by the new ones.

    ``new`` is the output of :func:`execute_run` for the new rungs only.
    """
    pdata, ndata = parent["data"], new["data"]
    data = dict(ndata)
    data["series"] = {**pdata["series"], **ndata["series"]}
    if "profile" in pdata or "profile" in ndata:
        data["profile"] = {**pdata.get("profile", {}), **ndata.get("profile", {})}
    for key in ("wall_time", "cpu_time"):  # the cost of the whole ladder
        data[key] = float(pdata[key]) + float(ndata[key])
    data["continued_from"] = parent_params.run_id
    if "summary" in ndata:
        old = {**pdata["summary"], "strain_run": _strain_run(pdata, parent_params)}
        summary = {}
        for key, value in ndata["summary"].items():
            if key == "energy_missing":
                terms = {t for v in (old.get(key, ""), value) for t in str(v).split(",") if t}
                summary[key] = ",".join(sorted(terms))
            elif key in old:
                summary[key] = np.concatenate([np.atleast_1d(old[key]), np.atleast_1d(value)])
        data["summary"] = summary
    return {**new, "data": data}


def extend_runs(
    parents: Sequence[RunParams],
    rates: Sequence[float],
    results: ResultsFile,
    *,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    guard: GuardParams | None = None,
    strain_per_rate: float | None = None,
    dump_frames: int = 0,
    dask_scheduler: str | None = None,
) -> list[RunParams]:
    """Continue stored runs to lower rates, from their final states.

    For each parent, the child ``replace(parent, ladder=parent.ladder.extended(rates,
    strain_per_rate))`` is computed from the parent's stored state
    (``runs/<parent id>/state``, the restart file written at the end of its
    ladder) by running only the new rungs; it is stored under its own run id
    with the parent's series followed by the new ones, its summary over all
    rates, ``continued_from = <parent id>``, and ``cpu_time`` (and
    ``wall_time``) the parent's plus the new part's.  Up to round-off (the
    order of the force sums after reading the restart file) the child equals
    the run of its ladder from scratch.  Children already stored are skipped,
    so an interrupted extension resumes; children run on ``jobs`` workers
    like :func:`run_all`.

    Parameters
    ----------
    parents
        Stored, complete runs.
    rates
        Lower rates to append, strictly decreasing and below each parent's last rate.
    results
        The results file holding the parents; the children are stored there.
    jobs, progress, guard, dump_frames, dask_scheduler
        As for :func:`run_all` (``progress`` counts the new rates).
    strain_per_rate
        (Minimum) strain of the new rungs; default the last rung's of each parent.

    Returns
    -------
    list of RunParams
        The children, in the order of ``parents``.

    Raises
    ------
    ValueError
        If a parent is not stored, failed, or has no stored state (stored before
        states were kept), or if ``rates`` do not extend its ladder.
    """
    children = [replace(p, ladder=p.ladder.extended(rates, strain_per_rate)) for p in parents]
    stored = results.finished_runs() if results.exists() else set()
    tasks, seen = [], set()
    for parent, child in zip(parents, children, strict=True):
        if child.run_id in stored or child.run_id in seen:
            continue
        if parent.run_id not in stored:
            raise ValueError(f"parent run {parent.run_id} (seed {parent.system.seed}) is not "
                             f"in results file '{results.path}': run it first (run_all or "
                             "wetgran measure) and extend it then")
        record = results.read_run(parent.run_id)
        pdata = record["data"]
        if pdata.get("status") == "failed":
            failure = pdata.get("failure", {})
            raise ValueError(f"parent run {parent.run_id} (seed {parent.system.seed}) failed "
                             f"({failure.get('reason', 'a run guard stopped it')} at step "
                             f"{failure.get('step', '?')}): a failed run has no final state "
                             "to continue; extend only finished runs")
        state = np.asarray(pdata.get("state", np.zeros(0)), dtype=np.uint8)
        if state.size == 0:
            raise ValueError(f"parent run {parent.run_id} (seed {parent.system.seed}) has no "
                             "stored state (runs/<id>/state; runs stored before states were "
                             "kept have none): rerun it into a new results file to extend it")
        seen.add(child.run_id)
        n_parent = len(parent.ladder.rates)
        tasks.append(_Task(child, tail=(state.tobytes(), n_parent), first_rung=n_parent,
                           finish=partial(_join_child, record, parent)))
    total = sum(len(c.ladder.rates) - len(p.ladder.rates)
                for p, c in zip(parents, children, strict=True))
    todo = sum(t.units for t in tasks)
    _compute(tasks, results, jobs=jobs, dask_scheduler=dask_scheduler, dump_frames=dump_frames,
             progress=progress, guard_dict=(guard or GuardParams()).to_dict(), overwrite=set(),
             total=total, finished=total - todo)
    return children


def run_params(point: StatePoint, seed: int, ladder: LadderParams, model: ModelParams,
               integration: IntegrationParams) -> RunParams:
    """The run of one seed of ``point`` (``model`` with the point's ``eps``).

    A packing fraction below :data:`wetgran.constants.PHI_SHEAR_BANDS` does not warn
    here: the measurement carries the ``low_phi`` flag.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # low phi is flagged per measurement
        return RunParams(model=replace(model, eps=point.eps),
                         system=SystemParams(phi=point.phi, length=point.length, seed=seed),
                         integration=integration, ladder=ladder)


def run_balance(data: dict[str, Any], params: RunParams) -> tuple[np.ndarray, np.ndarray,
                                                                   tuple[str, ...]]:
    """Per-rate energy ratios and errors of a stored run, and the missing terms.

    Read from the run's summary; a run stored before the energy balance existed
    gets it from its stored series over the same windows, with the terms those
    series allow (see :func:`wetgran.analyse.balance.energy_balance`); a run without
    stored series gets NaN.
    """
    summary = data["summary"]
    if BALANCE_KEYS["ratio"] in summary:
        missing = str(summary.get("energy_missing", ""))
        return (np.asarray(summary[BALANCE_KEYS["ratio"]], dtype=float),
                np.asarray(summary[BALANCE_KEYS["error"]], dtype=float),
                tuple(m for m in missing.split(",") if m))
    if "series" not in data:  # nothing to compute it from
        nan = np.full(len(params.ladder.rates), np.nan)
        return nan, nan.copy(), (NO_SERIES,)
    ratios, errors, missing_terms = [], [], set()
    for key in sorted(data["series"]):
        group = data["series"][key]
        sample_dt = params.ladder.sample_interval(params.integration.dt_at(float(group["rate"])))
        start = int(group["start_index"])
        window = {k: v[start:] for k, v in group.items() if isinstance(v, np.ndarray)}
        b = energy_balance(window, rate=float(group["rate"]), area=params.system.length**2,
                           sample_dt=sample_dt, eps=params.model.eps)
        ratios.append(b.ratio)
        errors.append(b.error)
        missing_terms.update(b.missing)
    return np.array(ratios), np.array(errors), tuple(sorted(missing_terms))


def aggregate(point: StatePoint, runs: Sequence[RunParams], results: ResultsFile, *,
              n_boot: int = 200, rng_seed: int = 12345) -> Measurement:
    """Seed averages, offsets and the yield stress of the stored runs of one point.

    Runs stopped by a run guard are left out of every average; if there is
    one, the measurement has no yield stress (NaN offsets and ``sigma_y``), a
    flag ``unstable: <reason> at step <N>`` per failed run and their details in
    ``extra["failed_runs"]``.
    """
    stored = [results.read_run(p.run_id)["data"] for p in runs]
    failed = [{"seed": p.system.seed, "run_id": p.run_id, **s["failure"]}
              for p, s in zip(runs, stored, strict=True) if s.get("status") == "failed"]
    if not failed:
        return _aggregate_stable(point, runs, stored, n_boot=n_boot, rng_seed=rng_seed)
    stable = [(p, s) for p, s in zip(runs, stored, strict=True) if s.get("status") != "failed"]
    if stable:
        m = _aggregate_stable(point, [p for p, _ in stable], [s for _, s in stable],
                              n_boot=n_boot, rng_seed=rng_seed)
    else:
        m = _unmeasured(point, runs[0], stored[0])
    flags = list(dict.fromkeys(Violation.from_dict(f).flag for f in failed))
    nan = float("nan")
    return replace(
        m, run_ids=tuple(p.run_id for p in runs), seeds=tuple(p.system.seed for p in runs),
        offsets={c: (nan, nan) for c in COMPONENTS},
        yield_stress=YieldStress(nan, nan, nan, nan, nan, nan),
        flags=(*flags, *m.flags), extra={**m.extra, "failed_runs": failed})


def _unmeasured(point: StatePoint, run: RunParams, data: dict[str, Any]) -> Measurement:
    """A measurement of which every run failed: NaN curves, no fits."""
    rates = np.asarray(run.ladder.rates, dtype=float)
    nan = np.full(rates.size, np.nan)
    return Measurement(point=point, run_ids=(), seeds=(), rates=rates,
                       curves={name: (nan, nan) for name in CURVES}, fits={}, offsets={},
                       yield_stress=YieldStress(*(float("nan"),) * 6), flags=(),
                       extra={"phi_realised": float(data["phi_realised"]),
                              "n_atoms": int(data["n_atoms"])})


def _aggregate_stable(point: StatePoint, runs: Sequence[RunParams],
                      stored: Sequence[dict[str, Any]], *, n_boot: int,
                      rng_seed: int) -> Measurement:
    """:func:`aggregate` of runs that all finished."""
    rates = np.asarray(stored[0]["summary"]["rate"], dtype=float)
    per_seed = {name: np.array([s["summary"][name] for s in stored]) for name in CURVES}
    per_seed_err = {name: np.array([s["summary"][f"{name}_err"] for s in stored])
                    for name in CURVES}
    curves = {}
    for name in CURVES:
        mean, err = seed_average(per_seed[name], per_seed_err[name], floor=True)
        curves[name] = (np.atleast_1d(mean), np.atleast_1d(err))

    flags: list[str] = []
    fits, offsets = {}, {}
    rng = np.random.default_rng(rng_seed)
    for comp in COMPONENTS:
        mean, err = curves[comp]
        fit = fit_offset(rates, mean, err)
        fits[comp] = fit
        flags += [of_component(comp, f) for f in fit.flags]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                value, boot_err = bootstrap_offsets(
                    rates, per_seed[comp], per_seed_err[comp], n_boot=n_boot, rng=rng,
                    models=[fit.model])
        except RuntimeError:  # most replicas could not be fitted
            value, boot_err = fit.offset, float("nan")
            flags.append(of_component(comp, BOOTSTRAP_FAILED))
        # the bootstrap over a few seeds is coarse: never report less than the
        # fit's own error of the offset
        err = max(boot_err, fit.offset_err) if math.isfinite(boot_err) else fit.offset_err
        offsets[comp] = (float(value), float(err))
    ys = yield_stress(offsets)
    no_plateau = [c for c in COMPONENTS if NO_PLATEAU in fits[c].flags]
    banded = any(bool(p["banded"]) for s in stored for p in s.get("profile", {}).values())
    extra_ys: dict[str, Any] = {}
    if no_plateau or banded:
        # without a plateau there is no offset to extrapolate to; a flow that
        # splits into shear bands has no single yield stress (it depends on
        # history, paper Fig. 3): report none, keep the extrapolation in extra
        extra_ys = {"extrapolated_sigma_y": ys.sigma_y,
                    "extrapolated_offsets": {c: offsets[c][0] for c in COMPONENTS}}
        nan = float("nan")
        for c in no_plateau:
            offsets[c] = (nan, nan)
        ys = YieldStress(nan, nan, nan, nan, nan, nan)

    if point.phi < PHI_SHEAR_BANDS:
        flags.append(LOW_PHI)
    for s in stored:
        drift = np.asarray(s["summary"].get("drift", np.zeros(rates.size)))
        for k in np.flatnonzero(drift > DRIFT_LIMIT):
            flag = not_stationary(rates[k])
            if flag not in flags:
                flags.append(flag)
    balances = [run_balance(s, p) for s, p in zip(stored, runs, strict=True)]
    energy = combine_seeds(rates, [b[0] for b in balances], [b[1] for b in balances],
                           [b[2] for b in balances])
    flags += [energy_imbalance(b.rate) for b in energy if b.flagged]
    if banded:
        flags.append(SHEAR_BANDING)
    extra: dict[str, Any] = {
        **extra_ys,
        "phi_realised": float(stored[0]["phi_realised"]),
        "n_atoms": int(stored[0]["n_atoms"]),
        "T_G": [float(v) for v in curves["T_G"][0]],
        "bridges_per_particle": [float(v) / 2 for v in curves["z_bridge"][0]],
        "rupture_rate": [float(np.mean([s["summary"]["rupture_rate"][k] for s in stored]))
                         for k in range(rates.size)],
    }
    return Measurement(point=point, run_ids=tuple(p.run_id for p in runs),
                       seeds=tuple(p.system.seed for p in runs), rates=rates, curves=curves,
                       fits=fits, offsets=offsets, yield_stress=ys, flags=tuple(flags),
                       energy_balance=energy, extra=extra)


def sweep(
    points: Iterable[StatePoint],
    out: str | Path,
    *,
    seeds: Sequence[int] = (1,),
    ladder: LadderParams,
    model: ModelParams | None = None,
    integration: IntegrationParams | None = None,
    jobs: int = 1,
    dask_scheduler: str | None = None,
    dump_frames: int = 20,
    n_boot: int = 200,
    progress: Callable[[int, int], None] | None = None,
    guard: GuardParams | None = None,
    retry_failed: bool = False,
) -> PhaseDiagram:
    """Measure every state point; fit Eqs. 6 and 7 when the points allow it.

    All runs of all points share one pool of ``jobs`` workers; every run is
    written to ``out`` when it finishes, so an interrupted sweep resumes.
    Every run is checked against the run guards ``guard`` (default bounds);
    a point with a failed run has no yield stress and is left out of the fits
    (see :func:`run_all` for ``retry_failed``).
    """
    model = model or ModelParams()
    integration = integration or IntegrationParams()
    points = list(points)
    plan = {pt: [run_params(pt, s, ladder, model, integration) for s in seeds] for pt in points}
    results = ResultsFile(out)
    run_all([p for runs in plan.values() for p in runs], results, jobs=jobs,
            dask_scheduler=dask_scheduler, dump_frames=dump_frames, progress=progress,
            guard=guard, retry_failed=retry_failed)
    measurements = []
    for pt, runs in plan.items():
        m = aggregate(pt, runs, results, n_boot=n_boot)
        results.add_group(f"measurements/{pt.key}", m.to_tree(), overwrite=True)
        measurements.append(m)
    diagram = _phase_diagram(measurements)
    if diagram.eq6 or diagram.eq7 is not None:
        results.add_group("phase_diagram", diagram.to_tree(), overwrite=True)
    return diagram


def measure(point: StatePoint, out: str | Path, **kwargs: Any) -> Measurement:
    """One yield-stress measurement; keyword arguments as for :func:`sweep`."""
    return sweep([point], out, **kwargs).measurements[0]


def _phase_diagram(measurements: Sequence[Measurement]) -> PhaseDiagram:
    """Eqs. 6 and 7 of :func:`wetgran.reduce.scaling.fit_phase_diagram` over ``measurements``."""
    fits = fit_phase_diagram(
        [ScalingPoint(m.point.key, m.point.phi, m.point.eps, m.yield_stress.sigma_y,
                      m.yield_stress.sigma_y_err, m.flags) for m in measurements],
        free_exponents=False)
    return PhaseDiagram(measurements=tuple(measurements),
                        eq6={eps: g.fit for eps, g in fits.eq6.items()},
                        eq7=fits.eq7.fit if fits.eq7 is not None else None)
