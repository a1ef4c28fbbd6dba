"""The unit of work of a measurement and the pool that runs it.

:func:`execute_run` runs one ladder and reduces it to plain data (the unit sent to a
worker); :func:`compute_tasks` runs a list of :class:`RunTask` in-process, on a local
process pool or on a Dask cluster, and stores each output in the results file the
moment it arrives.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analyse.banding import FRAME_COUNT, FRAME_STRAIN, FRAME_VX
from ..analyse.ladder import LadderAnalysis, rung_converged
from ..decks import STRESS_3D_COLUMNS
from ..params import GuardParams, RunParams
from ..simulate.contact import CONTACT_COLUMNS
from ..simulate.run import run_ladder
from ..simulate.series import LadderRun
from ..simulate.worker import check_ranks, run_on_ranks
from ..storage import ResultsFile
from ..versions import versions

__all__ = [
    "DASK_CONNECT_TIMEOUT",
    "RAW_SERIES",
    "OversubscribedWarning",
    "RunTask",
    "compute_tasks",
    "execute_run",
    "oversubscription",
]

DASK_CONNECT_TIMEOUT = 30.0
"""Seconds to wait for a Dask scheduler before giving up."""


def execute_run(params_dict: dict[str, Any], dump_frames: int = 0,
                on_rate: Callable[[int, int, float], None] | None = None,
                guard_dict: dict[str, Any] | None = None, state: bytes | None = None,
                first_rung: int = 0, *, ranks: int = 1) -> dict[str, Any]:
    """Run one ladder and reduce it; the unit of work sent to a worker.

    Takes and returns plain data so that it can cross process boundaries.
    ``guard_dict`` is :meth:`GuardParams.to_dict` (default bounds if ``None``).
    With ``state`` (the stored final state of a run of the first ``first_rung``
    rungs), only rungs ``first_rung, ...`` are run, from that state
    (:func:`~wetgran.simulate.run.run_ladder`); the result then holds those rungs only
    (series numbered from ``first_rung``), for
    :func:`~wetgran.orchestrate.measure.extend_runs` to join.  With ``ranks`` > 1 the
    ladder runs on that many MPI ranks (:func:`wetgran.simulate.worker.run_on_ranks`);
    the analysis runs here.

    Returns
    -------
    dict
        ``{"run_id", "params", "data"}`` with ``data`` ready for
        :meth:`~wetgran.storage.ResultsFile.add_run`; ``data["status"]`` is
        ``"finished"``, or ``"failed"`` for a run stopped by a run guard (then
        ``data["failure"]`` holds the violation and nothing is analysed).
        A finished run carries its final state as ``data["state"]`` (uint8);
        ``data["ranks"]`` is the number of MPI ranks the run ran on.
    """
    params = RunParams.from_dict(params_dict)
    guard = GuardParams.from_dict(guard_dict or {})
    dump_every = 0
    if dump_frames > 0:
        dt_at = params.integration.dt_at
        shortest = min(params.ladder.steps_at(r, dt_at(r)) for r in params.ladder.rates)
        dump_every = max(params.ladder.sample_every, shortest // dump_frames)
    with tempfile.TemporaryDirectory(prefix="wetgran-run-") as tmp:
        ladder = {"dump_every": dump_every, "progress": on_rate, "guard": guard,
                  "restart": state, "first_rung": first_rung, "rung_done": rung_converged}
        run = (run_ladder(params, Path(tmp), **ladder) if check_ranks(ranks) == 1
               else run_on_ranks(ranks, params, Path(tmp), **ladder))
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
            "wall_time": run.wall_time, "cpu_time": run.cpu_time, "ranks": run.ranks,
            "phi_realised": params.realised_phi,
            "summary": summary.to_tree(), "series": series,
            "state": np.frombuffer(run.state or b"", dtype=np.uint8)}
    if profiles:
        data["profile"] = profiles
    return {"run_id": params.run_id, "params": params.to_dict(), "data": data}


RAW_SERIES = ("strain", "Sxx", "Syy", "Sxy", "T_G", "bridges", "ruptured", "dissipated", "pe",
              "ke")
"""Time series stored per rate (and :data:`wetgran.simulate.contact.CONTACT_COLUMNS` in a run
with granular contacts)."""


def _raw_series(rs: Any) -> dict[str, Any]:
    """Stored time series of one rate, with the largest overlap and drift its guard recorded."""
    out: dict[str, Any] = {name: rs.data[name] for name in RAW_SERIES}
    # spheres: the other components of the stress
    out |= {name: rs.data[name] for name in STRESS_3D_COLUMNS if name in rs.data}
    out |= {name: rs.data[name] for name in CONTACT_COLUMNS if name in rs.data}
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
            "ranks": run.ranks, "phi_realised": params.realised_phi, "series": series}
    return {"run_id": params.run_id, "params": params.to_dict(), "data": data}


def _profiles(run: Any) -> dict[str, Any]:
    """Velocity profile and coordination from the dumps, one group per rate."""
    from ..analyse.trajectory import Coordination, VelocityProfile, load_dump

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
            coord = Coordination(u, s_c, m.dimension).run()
            # the strain of each frame since the start of the rung (the sample at
            # the first step was dropped: it belongs to the previous rung)
            start = int(rs.data["step"][0]) - run.params.ladder.sample_every
            dt = run.params.integration.dt_at(rs.rate)
            out[f"{k:02d}"] = {"rate": rs.rate, "y": prof.results.y, "vx": prof.results.vx,
                               **prof.results.summary.to_dict(),
                               FRAME_VX: prof.results.vx_frames,
                               FRAME_COUNT: prof.results.count_frames,
                               FRAME_STRAIN: (prof.results.steps - start) * dt * rs.rate,
                               "z_contact": coord.results.z_contact,
                               "z_bridge_max": coord.results.z_bridge_max}
    return out


# ------------------------------------------------------------- the pool


class OversubscribedWarning(UserWarning):
    """The parallel runs ask for more cores than the machine has."""


def oversubscription(jobs: int, ranks: int, cores: int | None = None) -> str | None:
    """Why ``jobs`` parallel runs of ``ranks`` MPI ranks each overload this machine
    (``cores``, default ``os.cpu_count()``), or None if they fit."""
    cores = cores if cores is not None else os.cpu_count() or 1
    if jobs * ranks <= cores:
        return None
    return (f"--jobs {jobs} x --ranks-per-run {ranks} = {jobs * ranks} processes on "
            f"{cores} cores: the runs share cores and each runs slower; give "
            "jobs x ranks <= the number of cores")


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
class RunTask:
    """One run for :func:`compute_tasks`: its parameters, the arguments of
    :func:`execute_run` after ``guard_dict`` and what to do with its output."""

    params: RunParams
    tail: tuple[Any, ...] = ()
    first_rung: int = 0
    finish: Callable[[dict[str, Any]], dict[str, Any]] | None = None

    @property
    def units(self) -> int:
        """Rates this task runs (the unit of progress)."""
        return len(self.params.ladder.rates) - self.first_rung


def compute_tasks(tasks: Sequence[RunTask], results: ResultsFile, *, jobs: int,
             dask_scheduler: str | None, dump_frames: int,
             progress: Callable[[int, int], None] | None, guard_dict: dict[str, Any],
             overwrite: set[str], total: int, finished: int, ranks: int = 1) -> list[str]:
    """Run ``tasks`` in-process or on a pool; store each output as it arrives.

    ``overwrite`` holds ids that replace a stored run (retries); any other
    run stored meanwhile by another sweep on the same file is kept.  Each run runs on
    ``ranks`` MPI ranks (:func:`execute_run`); more local processes than cores
    (``jobs x ranks``, without Dask) warn with an :class:`OversubscribedWarning`.
    """
    ranks = check_ranks(ranks)
    if not dask_scheduler and tasks:
        why = oversubscription(min(jobs, len(tasks)), ranks)
        if why is not None:
            warnings.warn(why, OversubscribedWarning, stacklevel=2)
    vers = versions()
    computed: list[str] = []
    if progress:
        progress(finished, total)

    def stored_meanwhile() -> set[str]:
        return results.finished_runs() if results.exists() else set()

    def store(task: RunTask, out: dict[str, Any]) -> None:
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
                                        *task.tail, ranks=ranks))
        else:
            futures = {executor.submit(execute_run, t.params.to_dict(), dump_frames, None,
                                       guard_dict, *t.tail, ranks=ranks): t for t in tasks}
            for fut in as_completed(futures):
                store(futures[fut], fut.result())
    return computed


