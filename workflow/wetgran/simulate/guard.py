"""Run guards: the bounds every ladder run checks while LAMMPS runs, and their verdict.

The checks run inside LAMMPS (``inputs/shear_rate.lmp``): every
``guard_every`` (tau) an equal-style variable combines the bounds and
``fix halt ... error soft`` stops the run at the first broken one; every
``guard_trace`` ``fix ave/time`` writes the checked values to a guard
file (:data:`GUARD_COLUMNS`), the record of the margins.  This module holds
the same bounds in Python: :func:`deck_variables` turns
:class:`~wetgran.params.GuardParams` into the deck's variables,
:func:`last_check` reads the checked values where the run stopped (the
deck ends the guard file with the last check of the rate), and
:func:`decide` names the first broken bound (the reason and the step stored
with a failed run).  ``docs/reference/guards.md`` explains each bound.

Checks after a rate
-------------------
Quantities that need a whole rate (such as the energy balance, shear power
against rupture dissipation) plug in as *rate checks*: a callable
``check(series, params) -> str | None`` that returns the reason of a failure
(or ``None``), listed in :data:`RATE_CHECKS` or passed to
:func:`wetgran.simulate.run.run_ladder`.  A failing rate check fails the run at the
last step of that rate, exactly like a bound broken inside LAMMPS.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..decks import read_columns
from ..params import GuardParams, ModelParams, RunParams
from .series import RateSeries, Violation

__all__ = [
    "DRIFT_OFF",
    "GUARD_COLUMNS",
    "INSTABILITY_ERRORS",
    "RATE_CHECKS",
    "GuardSample",
    "RateCheck",
    "apply_rate_checks",
    "decide",
    "deck_variables",
    "lammps_failure",
    "last_check",
    "overlap_bound",
    "read_guard_file",
    "rupture_distance",
]

GUARD_COLUMNS = ("step", "max_overlap", "atoms", "t", "drift", "finite")
"""Columns of a guard file: step, largest overlap (units of s_c; length units when
s_c = 0), atom count, time since the first check of the rate, energy drift per
particle per tau (0 before ``guard_window``), 1 if stresses and energies are finite."""

INSTABILITY_ERRORS = {
    "Lost atoms": "lost_atoms",
    "Non-numeric atom coords": "non_finite",
    "Out of range atoms": "non_finite",
}
"""LAMMPS errors that mean an unstable run, by the check they stand for; any
other LAMMPS error is a bug or bad input and is raised."""

RateCheck = Callable[[RateSeries, RunParams], str | None]
"""A check on the complete samples of one rate: the reason of a failure, or None."""

DRIFT_OFF = 1.0e300
"""The drift bound of a run with granular contacts: no bound.  Their friction and
damping dissipate energy that the guard's balance (energies, rupture dissipation and
shear work, inside LAMMPS) does not hold; the energy balance of the analysis counts
it (:mod:`wetgran.simulate.contact`)."""

RATE_CHECKS: tuple[RateCheck, ...] = ()
"""Rate checks applied by default after every rate (the energy balance plugs in here)."""


@dataclass(frozen=True)
class GuardSample:
    """One row of a guard file (see :data:`GUARD_COLUMNS`)."""

    step: int
    max_overlap: float
    atoms: float
    t: float
    drift: float
    finite: float


def rupture_distance(model: ModelParams) -> float:
    """s_c = eps / Fc, or 0 without bridges (as the plugin defines it)."""
    return model.eps / model.Fc if model.Fc > 0 and model.eps > 0 else 0.0


def overlap_bound(guard: GuardParams, model: ModelParams) -> float:
    """The overlap bound in the plugin's units: of s_c, or of length when s_c = 0."""
    bound = guard.guard_overlap * model.mean_diameter
    s_c = rupture_distance(model)
    return bound / s_c if s_c > 0 else bound


def deck_variables(guard: GuardParams, model: ModelParams, dt: float) -> dict[str, object]:
    """Variables of ``shear_rate.lmp`` that set the guard bounds (not ``guardfile``)."""
    # the fields of GuardParams are named as the deck's variables
    return {**guard.to_dict(), "guard_sample": guard.sample_steps(dt),
            "guard_every": guard.check_steps(dt),
            "guard_trace": guard.trace_steps(dt), "guard_overlap": overlap_bound(guard, model)}


def _overlap_text(value: float, guard: GuardParams, model: ModelParams) -> str:
    s_c = rupture_distance(model)
    bound = f"bound {guard.guard_overlap:g} D"
    if s_c > 0:
        return f"{value:.3g} s_c ({value * s_c / model.mean_diameter:.3g} D, {bound})"
    return f"{value / model.mean_diameter:.3g} D ({bound})"


def decide(sample: GuardSample, guard: GuardParams, model: ModelParams, n_atoms: int,
           rate: float) -> Violation | None:
    """The first bound a guard-file row breaks, in the order of the deck's checks.

    Parameters
    ----------
    sample
        One row of the guard file.
    guard, model
        The bounds and the model (for the units of the overlap).
    n_atoms
        Atom count at the start of the run.
    rate
        Shear rate of the row.

    Returns
    -------
    Violation or None
        Non-finite values first (they make the other checks meaningless), then
        lost atoms, the overlap and the energy drift; ``None`` within bounds.
    """
    step = int(sample.step)
    values = (sample.max_overlap, sample.atoms, sample.t, sample.drift)
    if not sample.finite or not all(math.isfinite(v) for v in values):
        return Violation("non_finite", "non-finite stress or energy", step, rate)
    if sample.atoms != n_atoms:
        return Violation("lost_atoms", f"lost atoms: {sample.atoms:.0f} of {n_atoms} left",
                         step, rate)
    if sample.max_overlap > overlap_bound(guard, model):
        text = _overlap_text(sample.max_overlap, guard, model)
        return Violation("overlap", f"max overlap {text}", step, rate)
    if abs(sample.drift) > guard.guard_drift:
        return Violation("drift", f"energy drift {sample.drift:.3g} F_c D/tau per particle "
                         f"(bound {guard.guard_drift:g})", step, rate)
    return None


def read_guard_file(path: Path) -> dict[str, np.ndarray]:
    """Columns of a guard file (empty arrays if it has no rows yet)."""
    if not path.exists():
        return {name: np.zeros(0) for name in GUARD_COLUMNS}
    return read_columns(path, GUARD_COLUMNS)


def last_check(rows: Mapping[str, np.ndarray], step: int) -> GuardSample | None:
    """The guard-file row of the check at ``step`` (the deck ends the file with the
    last check of a rate), or ``None`` if the rate did not end on a check."""
    if not len(rows["step"]) or int(rows["step"][-1]) != step:
        return None
    return GuardSample(**{name: float(rows[name][-1]) for name in GUARD_COLUMNS})


def apply_rate_checks(checks: Sequence[RateCheck], series: RateSeries, params: RunParams,
                      step: int) -> Violation | None:
    """Run the rate checks on a complete rate; the first failure as a violation."""
    for check in checks:
        reason = check(series, params)
        if reason:
            name = getattr(check, "__name__", type(check).__name__)
            return Violation(name, reason, step, series.rate)
    return None


def lammps_failure(exc: BaseException, step: int, rate: float) -> Violation | None:
    """A violation for a LAMMPS error that means an unstable run, else ``None``."""
    text = str(exc).strip()
    for pattern, check in INSTABILITY_ERRORS.items():
        if pattern in text:
            line = text.splitlines()[0].removeprefix("ERROR: ")
            return Violation(check, f"LAMMPS: {line}", step, rate)
    return None
