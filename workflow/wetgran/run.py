"""Run one shear-rate ladder through LAMMPS and collect its time series.

:func:`run_ladder` builds the packing of a :class:`~wetgran.params.RunParams`,
starts LAMMPS with the plugin, includes ``shear_setup.lmp`` and then
``shear_rate.lmp`` once per rate, from fast to slow, each rate continuing from
the state reached at the previous one.  The samples of every rate come back
as a :class:`RateSeries`; nothing is analysed here.

Every rate runs under the run guards of :mod:`wetgran.guard`: a bound broken
inside LAMMPS stops the run there, a LAMMPS error that means an unstable run
(lost atoms, non-numeric coordinates) is caught, and the rate checks run after
each rate.  Either way the ladder ends at that rate and the
:class:`LadderRun` carries the :class:`~wetgran.guard.Violation` as ``failure``.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .decks import SERIES_COLUMNS, deck_path, read_columns, set_variables
from .engine import launch
from .guard import (
    RATE_CHECKS,
    RateCheck,
    Violation,
    apply_rate_checks,
    decide,
    deck_variables,
    lammps_failure,
    last_check,
    read_guard_file,
)
from .packing import build_packing
from .params import GuardParams, RunParams

__all__ = ["LadderRun", "RateSeries", "run_ladder", "setup_variables"]

ProgressCallback = Callable[[int, int, float], None]
"""Called as ``progress(done_rates, n_rates, rate)`` after each rate."""


@dataclass(frozen=True)
class RateSeries:
    """Samples taken at one shear rate.

    Attributes
    ----------
    rate : float
        Shear rate (1/tau).
    steps : int
        Time steps run at this rate.
    data : dict of str to ndarray
        One array per column of :data:`~wetgran.decks.SERIES_COLUMNS`; the
        stresses use the pressure sign convention of the paper.
    dump : Path or None
        Trajectory file written at this rate, if any.
    guard : dict of str to ndarray
        The run-guard checks of this rate, one array per column of
        :data:`~wetgran.guard.GUARD_COLUMNS`.
    """

    rate: float
    steps: int
    data: dict[str, np.ndarray]
    dump: Path | None = None
    guard: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class LadderRun:
    """Raw output of one ladder run.

    Attributes
    ----------
    params : RunParams
    n_atoms : int
    series : tuple of RateSeries
        In ladder order (fast to slow); a failed run ends with the rate that
        failed (its samples up to the failure).
    wall_time : float
        Seconds spent in LAMMPS for the whole ladder (packing included).
    failure : Violation or None
        The run guard that stopped the run, ``None`` for a complete ladder.
    guard : GuardParams
        The bounds the run was checked against.
    cpu_time : float
        CPU seconds of this process over the same span (``time.process_time``,
        all threads): the cost of the run, independent of the load of the machine.
    """

    params: RunParams
    n_atoms: int
    series: tuple[RateSeries, ...]
    wall_time: float
    extra: dict[str, float] = field(default_factory=dict)
    failure: Violation | None = None
    guard: GuardParams = field(default_factory=GuardParams)
    cpu_time: float = float("nan")


def setup_variables(params: RunParams, datafile: Path) -> dict[str, object]:
    """Variables of ``shear_setup.lmp`` for a run."""
    m, integ = params.model, params.integration
    return {
        "datafile": str(datafile),
        "C": m.C,
        "exponent": m.exponent,
        "Fc": m.Fc,
        "eps": m.eps,
        "dt": integ.dt,
        "skin": integ.skin,
        "integrator": integ.integrator,
    }


def run_ladder(
    params: RunParams,
    workdir: Path | None = None,
    *,
    dump_every: int = 0,
    progress: ProgressCallback | None = None,
    guard: GuardParams | None = None,
    rate_checks: tuple[RateCheck, ...] = RATE_CHECKS,
) -> LadderRun:
    """Run the whole shear-rate ladder of ``params``.

    Parameters
    ----------
    params
        The run.  The packing is rebuilt from ``params.system.seed``.
    workdir
        Directory for the data file, sample files and dumps; a temporary
        directory (deleted afterwards) when ``None``.
    dump_every
        Write a trajectory dump every this many steps at each rate (0: none).
    progress
        Optional callback after each rate.
    guard
        Bounds of the run guards (default :class:`~wetgran.params.GuardParams`).
    rate_checks
        Checks applied to the samples of each complete rate
        (default :data:`wetgran.guard.RATE_CHECKS`).

    Returns
    -------
    LadderRun
        With ``failure`` set if a guard stopped the run; the ladder ends there.

    Raises
    ------
    Exception
        A LAMMPS error that does not mean an unstable run (bad input, a bug).
    """
    guard = guard or GuardParams()
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="wetgran-") as tmp:
            return run_ladder(params, Path(tmp), dump_every=dump_every, progress=progress,
                              guard=guard, rate_checks=rate_checks)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    start, cpu_start = time.perf_counter(), time.process_time()

    m, s = params.model, params.system
    packing = build_packing(
        s.phi, s.length, s.seed, size_ratio=m.size_ratio, mean_diameter=m.mean_diameter,
        density=m.density, C=m.C, exponent=m.exponent,
    )
    datafile = workdir / "packing.data"
    packing.write_data(datafile)

    ladder, integ = params.ladder, params.integration
    series: list[RateSeries] = []
    failure: Violation | None = None
    lmp = launch()
    try:
        set_variables(lmp, setup_variables(params, datafile))
        lmp.command(f"include {deck_path('shear_setup.lmp')}")
        n_atoms = int(lmp.get_natoms())
        prev = 0.0
        for k, rate in enumerate(ladder.rates):
            dt = integ.dt_at(rate)
            steps = ladder.steps_at(rate, dt)
            # the guards count steps: convert their times with this rate's time step
            set_variables(lmp, deck_variables(guard, m, dt))
            end = int(lmp.extract_global("ntimestep")) + steps
            out = workdir / f"series_{k:02d}.dat"
            guard_file = workdir / f"guard_{k:02d}.dat"
            dump = workdir / f"traj_{k:02d}.lammpstrj" if dump_every > 0 else None
            set_variables(lmp, {
                "rate": rate,
                "prev_rate": prev,
                "steps": steps,
                "sample": ladder.sample_every,
                "series": str(out),
                "dumpfile": str(dump) if dump else "traj.lammpstrj",
                "dump_every": dump_every,
                "thermo_every": max(steps // 10, 1),
                "guardfile": str(guard_file),
                # a time step per rung only when it scales with the rate
                "rung_dt": dt if integ.dt_rate > 0.0 else 0.0,
            })
            try:
                lmp.command(f"include {deck_path('shear_rate.lmp')}")
            except Exception as exc:  # the lammps module raises plain Exception
                failure = lammps_failure(exc, int(lmp.extract_global("ntimestep")), rate)
                if failure is None:
                    raise
            step = int(lmp.extract_global("ntimestep"))
            rows = read_guard_file(guard_file)
            last = last_check(rows, step)
            if failure is None and last is not None:
                failure = decide(last, guard, m, n_atoms, rate)
            if failure is None and step < end:
                failure = Violation("guard", "a run guard stopped the run", step, rate)
            data = read_columns(out, SERIES_COLUMNS)
            # drop the sample at the first step: it belongs to the previous rate
            data = {key: val[1:] for key, val in data.items()}
            rs = RateSeries(rate=rate, steps=steps, data=data, dump=dump, guard=rows)
            if failure is None:
                failure = apply_rate_checks(rate_checks, rs, params, end)
            series.append(rs)
            if failure is not None:
                break
            prev = rate
            if progress is not None:
                progress(k + 1, len(ladder.rates), rate)
    finally:
        lmp.close()
    return LadderRun(params=params, n_atoms=n_atoms, series=tuple(series),
                     wall_time=time.perf_counter() - start, failure=failure, guard=guard,
                     cpu_time=time.process_time() - cpu_start)
