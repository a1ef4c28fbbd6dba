"""What one ladder run produces: the samples of each rate, and the run as a whole.

The data types shared by the simulation (:mod:`wetgran.simulate.run`), its run
guards (:mod:`wetgran.simulate.guard`) and the analysis of the samples
(:mod:`wetgran.analyse.ladder`): a :class:`RateSeries` per rate, the :class:`LadderRun`
of a whole ladder, and the :class:`Violation` of a run guard that stopped it.
They hold data only; nothing here runs LAMMPS or analyses a sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..flags import unstable
from ..params import GuardParams, RunParams

__all__ = ["LadderRun", "RateSeries", "RungRule", "Violation"]


@dataclass(frozen=True)
class Violation:
    """A broken run guard: what broke, why, where.

    Attributes
    ----------
    check : str
        ``"non_finite"``, ``"lost_atoms"``, ``"overlap"``, ``"drift"``, the name
        of a rate check, or ``"guard"`` (LAMMPS halted on a value Python
        could not attribute).
    reason : str
        Readable value and bound, e.g. ``"max overlap 8.02 s_c (0.0802 D, bound 0.05 D)"``.
    step : int
        Time step of the check that failed.
    rate : float
        Shear rate running at that step.
    """

    check: str
    reason: str
    step: int
    rate: float

    @property
    def flag(self) -> str:
        """The measurement flag ``"unstable: <reason> at step <step>"``."""
        return unstable(self.reason, self.step)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for the results file and JSON."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Violation:
        """Inverse of :meth:`to_dict`."""
        return cls(check=str(data["check"]), reason=str(data["reason"]),
                   step=int(data["step"]), rate=float(data["rate"]))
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
        :data:`~wetgran.simulate.guard.GUARD_COLUMNS`.
    strain_run : float
        Strain realised at this rate, ``steps * rate * dt`` (NaN if unknown).
    chunks : int
        Runs of ``shear_rate.lmp`` at this rate (1 for a fixed-strain rung).
    """

    rate: float
    steps: int
    data: dict[str, np.ndarray]
    dump: Path | None = None
    guard: dict[str, np.ndarray] = field(default_factory=dict)
    strain_run: float = math.nan
    chunks: int = 1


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
        A run on many ranks counts the cores it held: ``wall_time * ranks``.
    state : bytes or None
        The final state written by ``write_restart`` after a complete ladder
        (``None`` for a failed run); continue it with ``run_ladder(...,
        restart=state, first_rung=len(params.ladder.rates))`` of a longer ladder.
    first_rung : int
        Ladder index of ``series[0]``: 0 for a run from a packing, the number of
        rungs of the parent for a continuation (whose ``series`` holds only the
        new rungs).
    ranks : int
        MPI ranks the run ran on (:func:`wetgran.simulate.worker.run_on_ranks`; 1: one
        serial LAMMPS in the calling process).
    """

    params: RunParams
    n_atoms: int
    series: tuple[RateSeries, ...]
    wall_time: float
    extra: dict[str, float] = field(default_factory=dict)
    failure: Violation | None = None
    guard: GuardParams = field(default_factory=GuardParams)
    cpu_time: float = float("nan")
    state: bytes | None = None
    first_rung: int = 0
    ranks: int = 1


RungRule = Callable[[RateSeries, RunParams, int], bool]
"""Whether an adaptive rung has run long enough: ``rule(series, params, n_atoms)`` on the
samples of the rung so far (:func:`wetgran.analyse.ladder.rung_converged` is the package's rule)."""
