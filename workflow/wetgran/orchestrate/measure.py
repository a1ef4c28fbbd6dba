"""Yield-stress measurements and sweeps: run, store, resume.

:func:`measure` turns one state point (packing fraction, capillary energy,
box length) into a yield stress: one ladder run per seed, each stored
atomically in the results file the moment it finishes
(:mod:`wetgran.orchestrate.executor`), then the measurement of the stored runs
(:func:`wetgran.orchestrate.aggregate.aggregate`).  :func:`sweep` does this for a grid
of state points, runs all of their seeds in one pool of workers, and fits Eqs. 6
and 7 to the result.

Runs already in the results file (same parameters, hence the same run id)
are never recomputed: rerunning an interrupted measurement resumes it.

Every run is guarded (:mod:`wetgran.simulate.guard`).  A run that breaks a guard is
stored as *failed* (status, the violation with its reason, step and rate,
the guard bounds, parameters and versions, and the samples up to the
failure), is never counted into a yield stress, and makes its measurement
report ``sigma_y = None`` with the flag ``unstable: <reason> at step <N>``.
A failed run is deterministic (same parameters, same failure), so resuming
does not rerun it unless ``retry_failed=True``.
:func:`extend_runs` continues stored runs to lower rates from their final states.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..params import (
    GuardParams,
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    SystemParams,
)
from ..reduce.scaling import ScalingPoint, fit_phase_diagram
from ..results.schema import Measurement, PhaseDiagram, StatePoint
from ..storage import ResultsFile
from .aggregate import aggregate
from .executor import RunTask, compute_tasks

__all__ = ["extend_runs", "measure", "run_all", "run_params", "sweep"]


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
    ranks_per_run: int = 1,
) -> list[str]:
    """Run every parameter set not yet in ``results``; store each as it finishes.

    A run stopped by a run guard is stored as failed and the others carry on.
    Stored runs are skipped, failed ones too unless ``retry_failed`` (a failed
    run is deterministic: rerunning it with the same parameters and bounds
    fails again; retry after changing the guard bounds).  Each run runs on
    ``ranks_per_run`` MPI ranks (:func:`wetgran.simulate.worker.run_on_ranks`); the
    number of ranks is no parameter of a run (the run id does not depend on it), so a
    run stored from any number of ranks counts as done.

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
    return compute_tasks([RunTask(p) for p in todo.values()], results, jobs=jobs,
                    dask_scheduler=dask_scheduler, dump_frames=dump_frames, progress=progress,
                    guard_dict=(guard or GuardParams()).to_dict(), overwrite=failed,
                    total=total, finished=finished, ranks=ranks_per_run)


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
    ranks_per_run: int = 1,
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
    jobs, progress, guard, dump_frames, dask_scheduler, ranks_per_run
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
        tasks.append(RunTask(child, tail=(state.tobytes(), n_parent), first_rung=n_parent,
                           finish=partial(_join_child, record, parent)))
    total = sum(len(c.ladder.rates) - len(p.ladder.rates)
                for p, c in zip(parents, children, strict=True))
    todo = sum(t.units for t in tasks)
    compute_tasks(tasks, results, jobs=jobs, dask_scheduler=dask_scheduler, dump_frames=dump_frames,
             progress=progress, guard_dict=(guard or GuardParams()).to_dict(), overwrite=set(),
             total=total, finished=total - todo, ranks=ranks_per_run)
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
    ranks_per_run: int = 1,
) -> PhaseDiagram:
    """Measure every state point; fit Eqs. 6 and 7 when the points allow it.

    The fits take the ``phi_rcp`` of the scene of ``model``
    (:attr:`wetgran.scene.Scene.phi_rcp`: 0.84 for disks, 0.640 for spheres, whatever
    the friction), recorded in ``/phase_diagram`` (as ``phi_rcp`` where it is not the
    paper's 0.84).

    All runs of all points share one pool of ``jobs`` workers; every run is
    written to ``out`` when it finishes, so an interrupted sweep resumes.
    Every run is checked against the run guards ``guard`` (default bounds);
    a point with a failed run has no yield stress and is left out of the fits
    (see :func:`run_all` for ``retry_failed`` and ``ranks_per_run``, the MPI ranks of
    each run).
    """
    model = model or ModelParams()
    integration = integration or IntegrationParams()
    points = list(points)
    plan = {pt: [run_params(pt, s, ladder, model, integration) for s in seeds] for pt in points}
    results = ResultsFile(out)
    run_all([p for runs in plan.values() for p in runs], results, jobs=jobs,
            dask_scheduler=dask_scheduler, dump_frames=dump_frames, progress=progress,
            guard=guard, retry_failed=retry_failed, ranks_per_run=ranks_per_run)
    measurements = []
    for pt, runs in plan.items():
        m = aggregate(pt, runs, results, n_boot=n_boot)
        results.add_group(f"measurements/{m.key}", m.to_tree(), overwrite=True)
        measurements.append(m)
    diagram = _phase_diagram(measurements)
    if diagram.eq6 or diagram.eq7 is not None:
        results.add_group("phase_diagram", diagram.to_tree(), overwrite=True)
    return diagram


def measure(point: StatePoint, out: str | Path, **kwargs: Any) -> Measurement:
    """One yield-stress measurement; keyword arguments as for :func:`sweep`."""
    return sweep([point], out, **kwargs).measurements[0]


def _phase_diagram(measurements: Sequence[Measurement]) -> PhaseDiagram:
    """Eqs. 6 and 7 of :func:`wetgran.reduce.scaling.fit_phase_diagram` over ``measurements``,
    with the ``phi_rcp`` of their scene (one model, so one scene: that of their names)."""
    fits = fit_phase_diagram(
        [ScalingPoint(m.key, m.point.phi, m.point.eps, m.yield_stress.sigma_y,
                      m.yield_stress.sigma_y_err, m.flags) for m in measurements],
        free_exponents=False)
    return PhaseDiagram(measurements=tuple(measurements),
                        eq6={eps: g.fit for eps, g in fits.eq6.items()},
                        eq7=fits.eq7.fit if fits.eq7 is not None else None,
                        phi_rcp=fits.phi_rcp)
