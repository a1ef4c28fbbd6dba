"""Reduce the raw time series of one ladder run to per-rate averages.

:class:`LadderAnalysis` owns the loop over the rates of a
:class:`~wetgran.simulate.series.LadderRun` (in the manner of MDAnalysis' ``AnalysisBase``):
at each rate it drops the prescribed transient strain, lets
:class:`~wetgran.analyse.timeseries.StationaryAverages` find the rest of the transient
and block-average the stresses, the granular temperature and the bridge
coordination, measures the rupture rate and the energy balance
(:mod:`wetgran.analyse.balance`) over the same window.  The result is a
:class:`LadderSummary` of plain arrays, one value per rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..decks import STRESS_3D_COLUMNS
from ..params import RunParams
from ..simulate.series import LadderRun, RateSeries
from .balance import ENERGY_ACCOUNTING, EnergyBalance, energy_balance
from .timeseries import MIN_SAMPLES, StationaryAverages, StationaryResult, block_average

__all__ = ["ACCOUNTING_KEY", "AVERAGED", "AVERAGED_3D", "BALANCE_KEYS", "CONTACT_KEYS",
           "DRIFT_LIMIT", "LadderAnalysis", "LadderSummary", "StationaryWindow", "averaged",
           "balance_tree", "drift_z", "rung_converged", "rung_errors", "stationary_window"]

BALANCE_KEYS = {"ratio": "energy_ratio", "error": "energy_ratio_err", "work": "energy_work",
                "dissipated": "energy_dissipated", "delta_u": "energy_delta_u",
                "duration": "energy_duration"}
"""Fields of :class:`~wetgran.analyse.balance.EnergyBalance` and their arrays in the ``summary/``
group; ``energy_missing`` holds the missing terms (comma-separated, empty if none)."""

CONTACT_KEYS = {"friction": "energy_friction", "damping": "energy_damping"}
"""The friction and damping dissipation of a run with granular contacts and their
arrays in the ``summary/`` group (only in such a run's summary)."""

ACCOUNTING_KEY = "energy_accounting"
"""The ``summary/`` entry of a run with granular contacts that names the version of the
contact terms' accounting its balance was computed with
(:data:`~wetgran.analyse.balance.ENERGY_ACCOUNTING`; a summary without it is of version 1)."""

AVERAGED = ("Sxx", "Syy", "Sxy", "T_G", "z_bridge")
"""Quantities averaged at every rate (``z_bridge``: bridges per particle, times 2)."""

AVERAGED_3D = (*AVERAGED, *STRESS_3D_COLUMNS)
"""Those of spheres (``model.dimension = 3``): the other components of the stress too."""


def averaged(dimension: int) -> tuple[str, ...]:
    """The quantities averaged at every rate in ``dimension`` 2 or 3."""
    return AVERAGED_3D if dimension == 3 else AVERAGED

DRIFT_LIMIT = 4.0
"""Largest absolute difference of the two half-window means over its error before a rate's
stationary window is flagged as drifting (``not_stationary``)."""


def drift_z(x: np.ndarray) -> float:
    """Difference of the means of the two halves of ``x`` in units of its error.

    Each half is block-averaged, so the error accounts for correlation; a value
    well above 1 means the window still drifts (a transient not discarded, or a
    slow relaxation such as ageing).  A window whose halves are shorter than
    :data:`~wetgran.analyse.timeseries.MIN_SAMPLES` (a fast rung of few samples) cannot
    be judged: NaN, which no drift limit flags.
    """
    half = x.size // 2
    if half < MIN_SAMPLES:
        return math.nan
    a, b = block_average(x[:half], min_blocks=8), block_average(x[half:], min_blocks=8)
    err = float(np.hypot(a.error, b.error))
    return abs(a.mean - b.mean) / err if err > 0 else 0.0


@dataclass(frozen=True)
class LadderSummary:
    """Per-rate averages of one run, in ladder order (fast to slow).

    Attributes
    ----------
    rate : ndarray
    mean, error : dict of str to ndarray
        For each name of :data:`AVERAGED`.
    tau_int : dict of str to ndarray
        Integrated autocorrelation times (time units).
    rupture_rate : ndarray
        Ruptures per particle per unit time in the stationary window.
    start_index : ndarray of int
        First sample of the stationary window at each rate.
    drift : ndarray
        :func:`drift_z` of S_xy in the stationary window at each rate.
    balance : tuple of EnergyBalance
        Energy balance over the stationary window at each rate.
    strain_run : ndarray
        Strain realised at each rate (``strain_per_rate``, or more for an
        adaptive rung; see :class:`~wetgran.params.LadderParams`).
    """

    rate: np.ndarray
    mean: dict[str, np.ndarray]
    error: dict[str, np.ndarray]
    tau_int: dict[str, np.ndarray]
    rupture_rate: np.ndarray
    start_index: np.ndarray
    drift: np.ndarray
    balance: tuple[EnergyBalance, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    strain_run: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def to_tree(self) -> dict[str, Any]:
        """Flat ``name -> array`` mapping for the results file (``summary/`` group)."""
        tree: dict[str, Any] = {"rate": self.rate, "rupture_rate": self.rupture_rate,
                                "start_index": self.start_index, "drift": self.drift}
        if self.strain_run.size:
            tree["strain_run"] = self.strain_run
        for name in self.mean:
            tree[name] = self.mean[name]
            tree[f"{name}_err"] = self.error[name]
            tree[f"{name}_tau"] = self.tau_int[name]
        if self.balance:
            tree.update(balance_tree(self.balance))
        return tree


def balance_tree(balance: Sequence[EnergyBalance]) -> dict[str, Any]:
    """The ``summary/`` entries of the energy balance of every rate: :data:`BALANCE_KEYS`,
    with granular contacts :data:`CONTACT_KEYS` and :data:`ACCOUNTING_KEY`, and
    ``energy_missing``."""
    tree: dict[str, Any] = {key: np.array([getattr(b, name) for b in balance])
                            for name, key in BALANCE_KEYS.items()}
    if any(b.contacts for b in balance):
        for name, key in CONTACT_KEYS.items():
            tree[key] = np.array([getattr(b, name) for b in balance])
        tree[ACCOUNTING_KEY] = ENERGY_ACCOUNTING
    tree["energy_missing"] = ",".join(sorted({m for b in balance for m in b.missing}))
    return tree


@dataclass(frozen=True)
class StationaryWindow:
    """The analysed samples of one rung (see :func:`stationary_window`).

    Attributes
    ----------
    skip : int
        Leading samples dropped as the prescribed transient.
    data : dict of str to ndarray
        The rung's samples after ``skip``.
    series : dict of str to ndarray
        The averaged series (:data:`AVERAGED`) after ``skip``.
    result : StationaryResult
        Their stationary window (``result.start_index`` counts from ``skip``) and averages.
    sample_dt : float
        Time between two samples.
    """

    skip: int
    data: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    result: StationaryResult
    sample_dt: float


def stationary_window(rs: RateSeries, params: RunParams, n_atoms: int) -> StationaryWindow:
    """Drop the prescribed transient of a rung and average it over its stationary window.

    The analysis of one rate by :class:`LadderAnalysis`, and the one by which
    :func:`rung_converged` decides whether an adaptive rung is long enough.
    """
    ladder = params.ladder
    dt = params.integration.dt_at(rs.rate)
    sample_dt = ladder.sample_interval(dt)
    skip = ladder.transient_samples(rs.rate, dt)
    d = {k: v[skip:] for k, v in rs.data.items()}
    series = {"Sxx": d["Sxx"], "Syy": d["Syy"], "Sxy": d["Sxy"], "T_G": d["T_G"],
              "z_bridge": 2.0 * d["bridges"] / n_atoms}
    if params.model.dimension == 3:
        series |= {k: d[k] for k in STRESS_3D_COLUMNS}
    res = StationaryAverages(series, dt=sample_dt).run()
    return StationaryWindow(skip=skip, data=d, series=series, result=res, sample_dt=sample_dt)


def rung_errors(rs: RateSeries, params: RunParams, n_atoms: int) -> dict[str, float]:
    """Relative blocking errors of the means of ``Sxy`` and of the pressure of a rung.

    The window is the one of :func:`stationary_window`; the pressure is
    ``P = (Sxx + Syy) / 2``, block averaged (:func:`~wetgran.analyse.timeseries.block_average`)
    over the same window (``P = (Sxx + Syy + Szz) / 3`` for spheres).  These are the
    errors :class:`LadderAnalysis` stores
    (and the offset fits weight by), also where the blocking has not converged
    (then a lower bound of the true error, as everywhere in the summary); a
    mean of zero or a non-finite error counts as infinite.

    Returns
    -------
    dict
        ``{"Sxy": |err/mean|, "P": |err/mean|}``.
    """
    win = stationary_window(rs, params, n_atoms)
    start = win.result.start_index
    if params.model.dimension == 3:
        pressure = (win.series["Sxx"][start:] + win.series["Syy"][start:]
                    + win.series["Szz"][start:]) / 3.0
    else:
        pressure = 0.5 * (win.series["Sxx"][start:] + win.series["Syy"][start:])
    blocks = {"Sxy": win.result["Sxy"], "P": block_average(pressure)}
    out = {}
    for name, b in blocks.items():
        ok = b.mean != 0.0 and math.isfinite(b.error)
        out[name] = abs(b.error / b.mean) if ok else math.inf
    return out


def rung_converged(rs: RateSeries, params: RunParams, n_atoms: int) -> bool:
    """The rung-stopping rule of an adaptive ladder, passed to
    :func:`wetgran.simulate.run.run_ladder`.

    Returns
    -------
    bool
        Whether every error of :func:`rung_errors` of the rung's samples so far is at or
        below ``params.ladder.block_error``; ``False`` while they are too few to analyse.
    """
    try:
        errors = rung_errors(rs, params, n_atoms)
    except ValueError:  # too few samples to analyse yet: run on
        return False
    return max(errors.values()) <= params.ladder.block_error


class LadderAnalysis:
    """Stationary averages at every rate of a ladder run.

    Parameters
    ----------
    run
        Output of :func:`~wetgran.simulate.run.run_ladder`.

    Examples
    --------
    >>> summary = LadderAnalysis(run).run()          # doctest: +SKIP
    >>> summary.mean["Sxy"], summary.error["Sxy"]    # doctest: +SKIP
    """

    def __init__(self, run: LadderRun) -> None:
        self._run = run
        self.results: LadderSummary | None = None

    def run(self) -> LadderSummary:
        """Analyse every rate; the result is also stored as :attr:`results`."""
        p = self._run.params
        n_atoms = self._run.n_atoms
        # the box is L x L (L x L x L for spheres); the tilt keeps the area (volume)
        area = p.system.length**p.model.dimension
        keys = averaged(p.model.dimension)
        means: dict[str, list[float]] = {k: [] for k in keys}
        errors: dict[str, list[float]] = {k: [] for k in keys}
        taus: dict[str, list[float]] = {k: [] for k in keys}
        ruptures, starts, drifts, balances = [], [], [], []
        for rs in self._run.series:
            win = stationary_window(rs, p, n_atoms)
            skip, d, series, res, sample_dt = (win.skip, win.data, win.series, win.result,
                                               win.sample_dt)
            for k in keys:
                means[k].append(res[k].mean)
                errors[k].append(res[k].error)
                taus[k].append(res[k].tau_int)
            start = res.start_index
            ruptured = d["ruptured"][start:]
            span = (ruptured.size - 1) * sample_dt
            ruptures.append((ruptured[-1] - ruptured[0]) / (n_atoms * span) if span > 0 else 0.0)
            starts.append(skip + start)
            drifts.append(drift_z(series["Sxy"][start:]))
            balances.append(energy_balance({k: v[start:] for k, v in d.items()}, rate=rs.rate,
                                           area=area, sample_dt=sample_dt, eps=p.model.eps))
        self.results = LadderSummary(
            rate=np.array([rs.rate for rs in self._run.series]),
            mean={k: np.array(v) for k, v in means.items()},
            error={k: np.array(v) for k, v in errors.items()},
            tau_int={k: np.array(v) for k, v in taus.items()},
            rupture_rate=np.array(ruptures),
            start_index=np.array(starts, dtype=int),
            drift=np.array(drifts),
            balance=tuple(balances),
            strain_run=np.array([rs.strain_run for rs in self._run.series]),
        )
        return self.results
