"""Reduce the raw time series of one ladder run to per-rate averages.

:class:`LadderAnalysis` owns the loop over the rates of a
:class:`~wetgran.run.LadderRun` (in the manner of MDAnalysis' ``AnalysisBase``):
at each rate it drops the prescribed transient strain, lets
:class:`~wetgran.analysis.StationaryAverages` find the rest of the transient
and block-average the stresses, the granular temperature and the bridge
coordination, measures the rupture rate and the energy balance
(:mod:`wetgran.balance`) over the same window.  The result is a
:class:`LadderSummary` of plain arrays, one value per rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .analysis import StationaryAverages, block_average
from .balance import EnergyBalance, energy_balance
from .run import LadderRun

__all__ = ["AVERAGED", "BALANCE_KEYS", "DRIFT_LIMIT", "LadderAnalysis", "LadderSummary", "drift_z"]

BALANCE_KEYS = {"ratio": "energy_ratio", "error": "energy_ratio_err", "work": "energy_work",
                "dissipated": "energy_dissipated", "delta_u": "energy_delta_u",
                "duration": "energy_duration"}
"""Fields of :class:`~wetgran.balance.EnergyBalance` and their arrays in the ``summary/``
group; ``energy_missing`` holds the missing terms (comma-separated, empty if none)."""

AVERAGED = ("Sxx", "Syy", "Sxy", "T_G", "z_bridge")
"""Quantities averaged at every rate (``z_bridge``: bridges per particle, times 2)."""

DRIFT_LIMIT = 4.0
"""Largest |difference of the two half-window means| / its error before a rate's
stationary window is flagged as drifting (``not_stationary``)."""


def drift_z(x: np.ndarray) -> float:
    """Difference of the means of the two halves of ``x`` in units of its error.

    Each half is block-averaged, so the error accounts for correlation; a value
    well above 1 means the window still drifts (a transient not discarded, or a
    slow relaxation such as ageing).
    """
    half = x.size // 2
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

    def to_tree(self) -> dict[str, Any]:
        """Flat ``name -> array`` mapping for the results file (``summary/`` group)."""
        tree: dict[str, Any] = {"rate": self.rate, "rupture_rate": self.rupture_rate,
                                "start_index": self.start_index, "drift": self.drift}
        for name in self.mean:
            tree[name] = self.mean[name]
            tree[f"{name}_err"] = self.error[name]
            tree[f"{name}_tau"] = self.tau_int[name]
        if self.balance:
            for name, key in BALANCE_KEYS.items():
                tree[key] = np.array([getattr(b, name) for b in self.balance])
            missing = sorted({m for b in self.balance for m in b.missing})
            tree["energy_missing"] = ",".join(missing)
        return tree


class LadderAnalysis:
    """Stationary averages at every rate of a ladder run.

    Parameters
    ----------
    run
        Output of :func:`~wetgran.run.run_ladder`.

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
        ladder = p.ladder
        n_atoms = self._run.n_atoms
        area = p.system.length**2  # the box is L x L; the tilt keeps the area
        means: dict[str, list[float]] = {k: [] for k in AVERAGED}
        errors: dict[str, list[float]] = {k: [] for k in AVERAGED}
        taus: dict[str, list[float]] = {k: [] for k in AVERAGED}
        ruptures, starts, drifts, balances = [], [], [], []
        for rs in self._run.series:
            dt = p.integration.dt_at(rs.rate)
            sample_dt = ladder.sample_interval(dt)
            skip = ladder.transient_samples(rs.rate, dt)
            d = {k: v[skip:] for k, v in rs.data.items()}
            series = {"Sxx": d["Sxx"], "Syy": d["Syy"], "Sxy": d["Sxy"], "T_G": d["T_G"],
                      "z_bridge": 2.0 * d["bridges"] / n_atoms}
            res = StationaryAverages(series, dt=sample_dt).run()
            for k in AVERAGED:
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
        )
        return self.results
