"""Run one shear-rate ladder through LAMMPS and collect its time series.

:func:`run_ladder` builds the packing of a :class:`~wetgran.params.RunParams`,
starts LAMMPS with the plugin, includes ``shear_setup.lmp`` and then
``shear_rate.lmp`` once per rate, from fast to slow, each rate continuing from
the state reached at the previous one.  The samples of every rate come back
as a :class:`RateSeries`; nothing is analysed here.

Every rate runs under the run guards of :mod:`wetgran.simulate.guard`: a bound broken
inside LAMMPS stops the run there, a LAMMPS error that means an unstable run
(lost atoms, non-numeric coordinates) is caught, and the rate checks run after
each rate.  Either way the ladder ends at that rate and the
:class:`~wetgran.simulate.series.LadderRun` carries the
:class:`~wetgran.simulate.series.Violation` as ``failure``.

Adaptive rungs
--------------
With ``ladder.block_error > 0`` each rung first runs its ``strain_per_rate``;
then, while the rung-stopping rule passed as ``rung_done`` says no (the
package's rule, :func:`wetgran.analyse.ladder.rung_converged`: the relative errors of
:func:`wetgran.analyse.ladder.rung_errors` of its samples so far at or below
``block_error``) and less than ``max_strain_per_rate`` has been run at this
rate, ``shear_rate.lmp`` runs another ``strain_chunk`` at the same rate
(``prev_rate = rate``: no velocity changes).  The chunks of a rate are one
:class:`~wetgran.simulate.series.RateSeries` (samples, guard rows and steps
concatenated); its ``strain_run`` is the strain realised.  The decision depends
only on the samples, so the same parameters give the same rungs.  The rule is
passed in, not imported: the simulation does not depend on the analysis.

Many ranks
----------
Under ``mpiexec`` (:mod:`wetgran.simulate.worker`) every rank calls :func:`run_ladder`
with the same ``workdir`` and LAMMPS runs on all of them: rank 0 writes the input files
(LAMMPS reads them there) and LAMMPS writes its files from rank 0; after each rate every
rank reads them once all ranks are past the rate (:func:`sync_ranks`), so the guards
and the adaptive rungs decide the same on every rank.  Only rank 0 reads the final
state.  On one rank the run is the same as without MPI, to the last bit.

Final state and continuation
----------------------------
A complete ladder ends with ``write_restart``; its bytes are
:attr:`~wetgran.simulate.series.LadderRun.state`.  ``run_ladder(..., restart=state, first_rung=k)``
continues such a state with rungs ``k, k+1, ...`` of ``params.ladder`` (the
first ``k`` being the rungs that produced the state): ``shear_setup.lmp``
reads the restart file instead of a packing and defines again what a restart
file does not hold (computes, the fixes with the same IDs, so that the bridge
store and ``fix nve/gear`` get their per-atom state back, variables).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..decks import deck_path, read_columns, series_columns, set_variables
from ..engine import launch
from ..params import GuardParams, RunParams, granular_contact
from .contact import ContactPower
from .guard import (
    DRIFT_OFF,
    RATE_CHECKS,
    RateCheck,
    apply_rate_checks,
    decide,
    deck_variables,
    lammps_failure,
    last_check,
    read_guard_file,
)
from .packing import Packing, build_packing
from .series import LadderRun, RateSeries, RungRule, Violation

__all__ = ["ProgressCallback", "packing_of", "run_ladder", "setup_variables", "sync_ranks"]

ProgressCallback = Callable[[int, int, float], None]
"""Called as ``progress(done_rates, n_rates, rate)`` after each rate."""


def setup_variables(params: RunParams, datafile: Path) -> dict[str, object]:
    """Variables of ``shear_setup.lmp`` for a run.

    A model with friction or restitution adds those of its granular contacts
    (:meth:`wetgran.params.GranularContact.variables`) and ``contact_every``, the
    sample interval, at which :class:`~wetgran.simulate.contact.ContactPower`
    measures their dissipation.
    """
    m, integ = params.model, params.integration
    variables: dict[str, object] = {
        "datafile": str(datafile),
        "C": m.C,
        "exponent": m.exponent,
        "Fc": m.Fc,
        "eps": m.eps,
        "dt": integ.dt,
        "skin": integ.skin,
        "integrator": integ.integrator,
    }
    if m.dimension != 2:  # set only for spheres: the decks of disks are as they were
        variables["dimension"] = m.dimension
    if m.granular:
        variables |= {**granular_contact(m).variables(),
                      "contact_every": params.ladder.sample_every}
    return variables


def packing_of(params: RunParams) -> Packing:
    """The initial packing of the run ``params`` (built from ``params.system.seed``)."""
    m, s = params.model, params.system
    return build_packing(s.phi, s.length, s.seed, size_ratio=m.size_ratio,
                         mean_diameter=m.mean_diameter, density=m.density, C=m.C,
                         exponent=m.exponent, dimension=m.dimension)


def sync_ranks(lmp: Any) -> None:
    """Return on every rank only when all ranks of ``lmp`` got here.

    Rank 0 alone writes the sample and guard files of a rate (and closes them at the
    end of ``shear_rate.lmp``); every rank reads them to take the same decisions
    (guards, adaptive rungs), so none may read before rank 0 is done with them.  The
    immediate evaluation of ``count(all)`` is a collective operation (an
    ``MPI_Allreduce``) of LAMMPS: no rank leaves it before every rank has entered it.
    """
    lmp.command("variable wetgran_sync equal $(count(all))")


def _concat(parts: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Join the columns of consecutive chunks of one rate."""
    if len(parts) == 1:
        return parts[0]
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def run_ladder(
    params: RunParams,
    workdir: Path | None = None,
    *,
    dump_every: int = 0,
    progress: ProgressCallback | None = None,
    guard: GuardParams | None = None,
    rate_checks: tuple[RateCheck, ...] = RATE_CHECKS,
    restart: bytes | None = None,
    first_rung: int = 0,
    rung_done: RungRule | None = None,
    packing: Packing | None = None,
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
        Write a trajectory dump every this many steps at each rate (0: none);
        an adaptive rung dumps only during its first ``strain_per_rate``.
    progress
        Optional callback after each rate.
    guard
        Bounds of the run guards (default :class:`~wetgran.params.GuardParams`).
    rate_checks
        Checks applied to the samples of each complete rate
        (default :data:`wetgran.simulate.guard.RATE_CHECKS`).
    restart
        Bytes of a restart file (:attr:`LadderRun.state` of a complete run of the
        first ``first_rung`` rungs of ``params.ladder``): continue from it instead
        of building the packing, and run only rungs ``first_rung, ...``.
    first_rung
        Ladder index of the first rung to run (only with ``restart``, then in
        ``1 .. len(rates) - 1``).
    rung_done
        The rung-stopping rule of an adaptive ladder (``params.ladder.block_error >
        0``), asked after each chunk of a rung (e.g. :func:`wetgran.analyse.ladder.rung_converged`);
        needed for an adaptive ladder, unused for fixed rungs.
    packing
        The packing to start from, :func:`packing_of` ``params`` (default: built here;
        unused with ``restart``).

    Returns
    -------
    LadderRun
        With ``failure`` set if a guard stopped the run; the ladder ends there.
        A complete ladder carries its final ``state``.

    Raises
    ------
    ValueError
        For a ``first_rung`` that does not fit ``restart`` and the ladder, or an
        adaptive ladder without ``rung_done``.
    Exception
        A LAMMPS error that does not mean an unstable run (bad input, a bug).
    """
    guard = guard or GuardParams()
    if params.model.granular:  # friction and damping are not in the guard's energy
        guard = replace(guard, guard_drift=DRIFT_OFF)
    n_rates = len(params.ladder.rates)
    if restart is None and first_rung != 0:
        raise ValueError(f"first_rung = {first_rung!r} needs the restart state of the rungs "
                         "before it: pass restart=<state bytes>, or first_rung=0")
    if restart is not None and not 1 <= first_rung < n_rates:
        raise ValueError(f"first_rung = {first_rung!r} is outside [1, {n_rates - 1}] for a "
                         f"continuation of a ladder of {n_rates} rates: give the number of "
                         "rungs of the run that wrote the state")
    if params.ladder.adaptive and rung_done is None:
        raise ValueError(f"the ladder's rungs are adaptive (block_error = "
                         f"{params.ladder.block_error:g}): pass the rung-stopping rule as "
                         "rung_done, e.g. wetgran.analyse.ladder.rung_converged")
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="wetgran-") as tmp:
            return run_ladder(params, Path(tmp), dump_every=dump_every, progress=progress,
                              guard=guard, rate_checks=rate_checks, restart=restart,
                              first_rung=first_rung, rung_done=rung_done, packing=packing)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    start, cpu_start = time.perf_counter(), time.process_time()

    m = params.model
    ladder, integ = params.ladder, params.integration
    datafile = workdir / "packing.data"
    variables = setup_variables(params, datafile)
    series: list[RateSeries] = []
    failure: Violation | None = None
    state: bytes | None = None
    if restart is None and packing is None:
        # under mpiexec the compression runs on every rank (it is LAMMPS too)
        packing = packing_of(params)
    lmp = launch()
    try:
        # on many ranks (under mpiexec) rank 0 alone writes the input files, which
        # LAMMPS reads on rank 0 only
        lead = int(lmp.extract_setting("world_rank")) == 0
        many = int(lmp.extract_setting("world_size")) > 1
        if restart is None:
            if lead:
                assert packing is not None
                packing.write_data(datafile)
        else:
            restart_file = workdir / "parent.restart"
            if lead:
                restart_file.write_bytes(restart)
            # the time step the parent ended with (the restart file holds it too)
            variables |= {"restart": 1, "restartfile": str(restart_file),
                          "dt": integ.dt_at(ladder.rates[first_rung - 1])}
        set_variables(lmp, variables)
        lmp.command(f"include {deck_path('shear_setup.lmp')}")
        contacts = ContactPower(lmp, m) if m.granular else None
        n_atoms = int(lmp.get_natoms())
        prev = ladder.rates[first_rung - 1] if first_rung else 0.0
        for k in range(first_rung, n_rates):
            rate = ladder.rates[k]
            dt = integ.dt_at(rate)
            # the guards count steps: convert their times with this rate's time step
            set_variables(lmp, deck_variables(guard, m, dt))
            steps, done, most = ladder.steps_at(rate, dt), 0, ladder.max_steps_at(rate, dt)
            chunks: list[dict[str, np.ndarray]] = []
            guards: list[dict[str, np.ndarray]] = []
            dump: Path | None = None
            while True:
                c = len(chunks)
                end = int(lmp.extract_global("ntimestep")) + steps
                tag = f"{k:02d}" if c == 0 else f"{k:02d}_{c:02d}"
                out = workdir / f"series_{tag}.dat"
                guard_file = workdir / f"guard_{tag}.dat"
                dumping = dump_every > 0 and c == 0
                if dumping:
                    dump = workdir / f"traj_{k:02d}.lammpstrj"
                set_variables(lmp, {
                    "rate": rate,
                    "prev_rate": prev,
                    "steps": steps,
                    "sample": ladder.sample_every,
                    "series": str(out),
                    "dumpfile": str(dump) if dumping else "traj.lammpstrj",
                    "dump_every": dump_every if dumping else 0,
                    "thermo_every": max(steps // 10, 1),
                    "guardfile": str(guard_file),
                    # a time step per rung only when it scales with the rate
                    "rung_dt": dt if integ.dt_rate > 0.0 else 0.0,
                })
                if contacts is not None:
                    contacts.rate = rate
                try:
                    lmp.command(f"include {deck_path('shear_rate.lmp')}")
                except Exception as exc:  # the lammps module raises plain Exception
                    failure = lammps_failure(exc, int(lmp.extract_global("ntimestep")), rate)
                    if failure is None:
                        raise
                if many:
                    sync_ranks(lmp)
                step = int(lmp.extract_global("ntimestep"))
                rows = read_guard_file(guard_file)
                last = last_check(rows, step)
                if failure is None and last is not None:
                    failure = decide(last, guard, m, n_atoms, rate)
                if failure is None and step < end:
                    failure = Violation("guard", "a run guard stopped the run", step, rate)
                data = read_columns(out, series_columns(m.dimension))
                if contacts is not None:
                    data |= contacts.columns(data["step"])
                # drop the sample at the first step: it belongs to the previous run
                chunks.append({key: val[1:] for key, val in data.items()})
                guards.append(rows)
                done += steps
                prev = rate
                if failure is not None or not ladder.adaptive or done >= most:
                    break
                rs = RateSeries(rate=rate, steps=done, data=_concat(chunks))
                if rung_done is not None and rung_done(rs, params, n_atoms):
                    break
                steps = min(ladder.chunk_steps(rate, dt), most - done)
            rs = RateSeries(rate=rate, steps=done, data=_concat(chunks), dump=dump,
                            guard=_concat(guards), strain_run=done * rate * dt,
                            chunks=len(chunks))
            if failure is None:
                failure = apply_rate_checks(rate_checks, rs, params, end)
            series.append(rs)
            if failure is not None:
                break
            if progress is not None:
                progress(k + 1, n_rates, rate)
        if failure is None:
            final = workdir / "final.restart"
            lmp.command(f"write_restart {final}")
            state = final.read_bytes() if lead else None
    finally:
        lmp.close()
    return LadderRun(params=params, n_atoms=n_atoms, series=tuple(series),
                     wall_time=time.perf_counter() - start, failure=failure, guard=guard,
                     cpu_time=time.process_time() - cpu_start, state=state,
                     first_rung=first_rung)
