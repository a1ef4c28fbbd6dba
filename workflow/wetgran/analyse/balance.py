r"""Energy balance of a sheared run: injected work against rupture dissipation.

Collisions are elastic; the only dissipation is the energy ``eps`` lost at every
rupture of a capillary bridge (paper, text after Eq. 5).  Over a window of the
stationary state of a rate ``gamma_dot`` the work done by the shear, with the stress
``S_xy`` of Eq. 5 per area (LAMMPS's 2D pressure tensor, pressure sign convention),

.. math:: W = -\\dot\\gamma A \\int S_{xy}\\,dt ,

therefore equals the dissipated energy ``D`` plus the change ``Delta U`` of the
kinetic energy relative to the shear profile and of the potential energy (repulsion
and bridges):

.. math:: R = \\frac{W}{D + \\Delta U} = 1 .

The ratio has no free parameter, so it checks the stress normalisation (a stress
per area, in ``F_c/D``), the units and the dissipation at once.

Error
-----
``W`` is the trapezoidal integral of the sampled power, ``D`` and ``Delta U`` are
differences of the cumulative dissipation and of the energies between the window's
ends.  The error of ``R`` is the delta-method error of a ratio,
``err(W - R (D + Delta U)) / (D + Delta U)``, with

.. math:: W - R(D + \Delta U) = (W - R D - \Delta U) - (R - 1)\,\Delta U .

The first part is the sum over the sample intervals of ``p_k - R d_k - u_k``
(power, dissipation rate and rate of change of the energy in interval ``k``, times
the interval); by energy conservation it holds only the quadrature and integration
errors and the fluctuation of the dissipation, and its error is the blocking error
(:func:`wetgran.analyse.timeseries.block_average`, which accounts for the correlations) times
the window length.  The second part is the fluctuation of the energy at the two
ends, ``|R - 1| sqrt(2 var(U))``.  Without the energy columns ``u_k = 0`` and the
blocking error also carries the change of the unmeasured energy: an upper bound.

Flag
----
A rate is flagged ``energy_imbalance@<rate>`` when :func:`imbalanced`,
``|R - 1| > BALANCE_TOLERANCE + BALANCE_SIGMAS * error``: more than 5 % off beyond two
standard errors.  The 5 % cover the systematic error of the integrator, which the
statistical error does not contain: at the default time step the energy drift of
NVE is 4.4e-6 per particle per tau (``benchmarks/bench_timestep.py``), about 3 % of
the injected power at the slowest rate of the ``quick`` ladder.

Friction and damping
--------------------
With granular contacts (``friction > 0`` or ``restitution < 1``) collisions are no
longer elastic, and ``D`` counts the friction and damping dissipation as measured
quantities (:mod:`wetgran.simulate.contact`), not as what is left over: the series
then hold the friction and damping powers at every sample (``friction_power``,
``damping_power``), integrated over the window like the shear power, and the
energies of the contacts (``normal_energy`` of the Hertz springs,
``tangential_energy`` of the tangential springs) and of the rotations
(``rotational_ke``).  The friction dissipation is the integral of its power less the
change of the tangential spring energy (the work that went into the springs,
:func:`wetgran.simulate.contact.contact_dissipation`); the Hertz, tangential-spring
and rotational energies enter ``Delta U``, each counted once:

.. math:: R = \frac{W}{D_\mathrm{rupture} + D_\mathrm{friction} + D_\mathrm{damping}
          + \Delta U} = 1 .

Older results
-------------
Runs stored before the ``pe`` and ``ke`` columns existed have no ``Delta U`` term,
and their stored series hold the rupture count but not the dissipated energy.
:func:`energy_balance` then uses what is there (``eps`` times the number of ruptures
for ``D``, no ``Delta U``) and says so in :attr:`EnergyBalance.missing`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..flags import energy_imbalance as imbalance_flag
from ..reduce.stress import seed_average
from ..simulate.contact import CONTACT_COLUMNS, STORED_COLUMNS, contact_dissipation
from .timeseries import MIN_SAMPLES, block_average

__all__ = [
    "BALANCE_SIGMAS",
    "BALANCE_TOLERANCE",
    "ENERGY_ACCOUNTING",
    "NO_DELTA_U",
    "NO_DISSIPATED",
    "NO_SERIES",
    "EnergyBalance",
    "RateBalance",
    "combine_seeds",
    "energy_balance",
    "imbalance_flag",
    "imbalanced",
]

BALANCE_TOLERANCE: float = 0.05
"""Largest ``|R - 1|`` beyond :data:`BALANCE_SIGMAS` errors before a rate is flagged."""
BALANCE_SIGMAS: float = 2.0
"""Number of standard errors of R added to :data:`BALANCE_TOLERANCE`."""
ENERGY_ACCOUNTING: int = 2
"""Version of the accounting of the granular contacts' terms in :func:`energy_balance`.
Version 2 counts the tangential springs' energy once, in ``Delta U``; version 1 left it
out of ``Delta U`` while subtracting it from the friction's work.  A stored run of an
older version is balanced again from its series when it is aggregated
(:func:`wetgran.orchestrate.aggregate.current_balance`)."""

NO_DELTA_U = "delta_u"
"""Entry of :attr:`EnergyBalance.missing`: no ``pe``/``ke`` columns, ``Delta U`` left out."""
NO_DISSIPATED = "dissipated"
"""Entry of :attr:`EnergyBalance.missing`: no ``dissipated`` column, ``D = eps * ruptures``."""
NO_SERIES = "series"
"""Entry of :attr:`RateBalance.missing`: a run stored without its series, no balance."""


@dataclass(frozen=True)
class EnergyBalance:
    """Energy balance of one rate of one run over its stationary window.

    Attributes
    ----------
    ratio, error : float
        ``R = W / (D + Delta U)`` and its standard error (NaN if ``D + Delta U = 0``).
    work : float
        Work done by the shear on the whole box, ``W``.
    dissipated : float
        Energy dissipated by bridge ruptures in the window, ``D``.
    delta_u : float
        Change of the kinetic (relative to the shear profile) plus potential energy
        over the window, ``Delta U`` (0 when it could not be measured); with granular
        contacts also of the Hertz and tangential-spring energies and the rotational
        kinetic energy.
    duration : float
        Length of the window (time units).
    missing : tuple of str
        What the series lacked: :data:`NO_DELTA_U` (left out), :data:`NO_DISSIPATED`
        (``D`` from ``eps`` times the rupture count, without the overshoot beyond
        ``s_c`` at rupture).  Empty for a complete balance.
    friction, damping : float
        Energy dissipated by the friction and by the normal damping of granular
        contacts in the window (0 without them); ``dissipated`` is the rupture
        dissipation alone.
    contacts : bool
        Whether the series held the measured dissipation of granular contacts.
    """

    ratio: float
    error: float
    work: float
    dissipated: float
    delta_u: float
    duration: float
    missing: tuple[str, ...] = ()
    friction: float = 0.0
    damping: float = 0.0
    contacts: bool = False


def _column(data: Mapping[str, ArrayLike], name: str, n: int) -> np.ndarray:
    arr = np.asarray(data[name], dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"series {name!r} has shape {arr.shape}, expected ({n},) like 'Sxy'")
    return arr


def energy_balance(data: Mapping[str, ArrayLike], *, rate: float, area: float,
                   sample_dt: float, eps: float | None = None) -> EnergyBalance:
    """Energy balance of one stationary window (see the module docstring).

    Parameters
    ----------
    data
        Series of the window, equally spaced by ``sample_dt``: ``Sxy`` (per area,
        pressure sign convention) and ``dissipated`` (cumulative, whole box), or
        ``ruptured`` (cumulative count) with ``eps``; optionally ``pe`` and ``ke``
        (whole box) for ``Delta U``, and the
        :data:`~wetgran.simulate.contact.CONTACT_COLUMNS` of granular contacts.
    rate
        Shear rate of the window (1/tau), > 0.
    area
        Box area ``L_x L_y`` that divides the stress, > 0.
    sample_dt
        Time between samples, > 0.
    eps
        Rupture energy, used only when ``dissipated`` is missing.

    Returns
    -------
    EnergyBalance

    Raises
    ------
    ValueError
        If a parameter is out of range, ``Sxy`` is missing or shorter than 2
        samples, the series differ in length, or neither ``dissipated`` nor
        ``ruptured`` with ``eps`` is given.  A window shorter than
        :data:`~wetgran.analyse.timeseries.MIN_SAMPLES` + 1 samples gets a NaN error.
    """
    for name, value in (("rate", rate), ("area", area), ("sample_dt", sample_dt)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"energy balance: {name} = {value!r} is outside (0, inf); "
                             "give a positive number")
    if "Sxy" not in data:
        raise ValueError("energy balance needs the series 'Sxy'")
    sxy = np.asarray(data["Sxy"], dtype=float)
    n = sxy.size
    if sxy.ndim != 1 or n < 2:
        raise ValueError(f"energy balance: 'Sxy' has shape {sxy.shape}, a 1-D window of at "
                         "least 2 samples is needed; run a longer window")
    missing: list[str] = []
    if "dissipated" in data:
        cumulative = _column(data, "dissipated", n)
    elif "ruptured" in data and eps is not None and eps >= 0:
        cumulative = float(eps) * _column(data, "ruptured", n)
        missing.append(NO_DISSIPATED)
    else:
        raise ValueError("energy balance needs the series 'dissipated', or 'ruptured' and "
                         "eps >= 0")
    if "pe" in data and "ke" in data:
        energy = _column(data, "pe", n) + _column(data, "ke", n)
    else:
        energy = np.zeros(n)
        missing.append(NO_DELTA_U)

    power = -rate * area * sxy
    p = 0.5 * (power[1:] + power[:-1])          # trapezoid: power of each interval
    d = np.diff(cumulative) / sample_dt          # dissipation rate of each interval
    contacts = all(name in data for name in CONTACT_COLUMNS)
    d_fric = d_damp = np.zeros(n - 1)
    if contacts:
        # friction and damping, measured: their powers of each interval, less the
        # work stored in the tangential springs; the energies of the Hertz and the
        # tangential springs and of the rotations join U
        fric, damp = contact_dissipation(*(_column(data, name, n) for name in
                                           ("friction_power", "damping_power",
                                            "tangential_energy")), sample_dt)
        d_fric, d_damp = fric / sample_dt, damp / sample_dt
        energy = energy + sum(_column(data, name, n) for name in STORED_COLUMNS)
    u = np.diff(energy) / sample_dt              # energy change rate of each interval
    duration = (n - 1) * sample_dt
    work = float(p.sum() * sample_dt)
    dissipated = float(cumulative[-1] - cumulative[0])
    friction = float(d_fric.sum() * sample_dt)
    damping = float(d_damp.sum() * sample_dt)
    delta_u = float(energy[-1] - energy[0])
    out = dissipated + friction + damping + delta_u
    d = d + d_fric + d_damp
    if out == 0.0:
        nan = float("nan")
        return EnergyBalance(nan, nan, work, dissipated, delta_u, duration, tuple(missing),
                             friction, damping, contacts)
    ratio = work / out
    if p.size < MIN_SAMPLES:  # too short for blocking: a ratio without an error
        error = math.nan
    else:
        # W - R (D + dU) = (W - R D - dU) - (R - 1) dU: the first part by blocking,
        # the second from the fluctuation of U at the two ends of the window
        blocked = block_average(p - ratio * d - u).error * duration
        ends = abs(ratio - 1.0) * math.sqrt(2.0 * float(np.var(energy)))
        error = math.hypot(blocked, ends) / abs(out)
    return EnergyBalance(ratio, float(error), work, dissipated, delta_u, duration,
                         tuple(missing), friction, damping, contacts)


def imbalanced(ratio: float, error: float) -> bool:
    """Whether ``ratio`` is off by more than 5 % beyond two errors (module docstring).

    A ratio or error that is not finite (no dissipation, a single seed without
    error) is never flagged: there is nothing to compare.
    """
    if not (math.isfinite(ratio) and math.isfinite(error)):
        return False
    return abs(ratio - 1.0) > BALANCE_TOLERANCE + BALANCE_SIGMAS * error


@dataclass(frozen=True)
class RateBalance:
    """Energy balance of one rate of a measurement, combined over seeds.

    Attributes
    ----------
    rate : float
    ratio, error : float
        Seed mean of the per-run ratios and its error
        (:func:`wetgran.reduce.stress.seed_average` with ``floor=True``: the seed scatter,
        never less than the combined per-run errors).
    per_seed, per_seed_err : tuple of float
        The per-run ratios and errors, in seed order.
    missing : tuple of str
        Terms missing in any run (:attr:`EnergyBalance.missing`).
    """

    rate: float
    ratio: float
    error: float
    per_seed: tuple[float, ...]
    per_seed_err: tuple[float, ...]
    missing: tuple[str, ...] = ()

    @property
    def n_seeds(self) -> int:
        """Number of runs combined."""
        return len(self.per_seed)

    @property
    def flagged(self) -> bool:
        """Whether the combined ratio is :func:`imbalanced`."""
        return imbalanced(self.ratio, self.error)

    def to_json(self) -> dict[str, Any]:
        """One entry of ``energy_balance`` in ``wetgran measure --json``."""
        return {"rate": float(self.rate), "ratio": float(self.ratio),
                "error": float(self.error), "n_seeds": self.n_seeds,
                "per_seed": [float(v) for v in self.per_seed],
                "per_seed_err": [float(v) for v in self.per_seed_err],
                "missing": list(self.missing)}


def combine_seeds(rates: ArrayLike, ratios: ArrayLike, errors: ArrayLike,
                  missing: Sequence[Sequence[str]] = ()) -> tuple[RateBalance, ...]:
    """Combine per-run ratios, shape ``(n_seeds, n_rates)``, into one entry per rate.

    Seeds whose ratio at a rate is not finite are left out at that rate; a rate
    without any finite ratio gets NaN.
    """
    r = np.atleast_1d(np.asarray(rates, dtype=float))
    vals = np.atleast_2d(np.asarray(ratios, dtype=float))
    errs = np.atleast_2d(np.asarray(errors, dtype=float))
    if vals.shape != errs.shape or vals.shape[1] != r.size:
        raise ValueError(f"ratios {vals.shape} and errors {errs.shape} must both be "
                         f"(n_seeds, {r.size})")
    terms = tuple(sorted({m for run in missing for m in run}))
    out = []
    for k, rate in enumerate(r):
        ok = np.isfinite(vals[:, k]) & np.isfinite(errs[:, k])
        if np.any(ok):
            mean, err = seed_average(vals[ok, k], errs[ok, k], floor=True)
        else:
            mean = err = float("nan")
        out.append(RateBalance(float(rate), float(mean), float(err),
                               tuple(float(v) for v in vals[:, k]),
                               tuple(float(v) for v in errs[:, k]), terms))
    return tuple(out)
