"""The jamming fraction of the bidisperse mixture, measured with the packing protocol.

:data:`~wetgran.constants.PHI_RCP_3D`, the bound of the volume fraction of spheres, is
the jamming fraction ``phi_J`` that this module measures, by the compression that makes
every packing of a run: :func:`~wetgran.simulate.packing.build_packing` with its
defaults (random placement, ``inputs/compress.lmp``: the affine compression of
``compress_steps = 1000`` steps with dry, damped contacts of ``hertz/capillary`` at
``eps = 0``, then the relaxation at fixed box until the kinetic energy per grain is below
``ke_tol`` or ``relax_max`` steps have passed), only allowed past the bound
(``allow_jammed=True``).

Method
------
*One configuration per seed.*  The packings of a seed hold a fixed number ``n`` of
grains, in a box of side ``L = (n v / phi)^(1/d)`` (``v`` the mean grain volume, area in
2D): the random placement at :data:`~wetgran.simulate.packing.PHI_START` then fills a
box whose size depends on ``n`` alone, so it is the same placement (to round-off) for
every ``phi``, and the packings of one seed are one configuration compressed to
different final boxes.  Whether it jams is then a property of the configuration and the
protocol, and its onset is well defined.

*What the relaxation leaves* (:func:`residual`).  After the relaxation, the pressure of
the repulsion (the virial ``P = sum_c F_c r_c / (d V)`` of the contacts, ``F_c = C_ij
delta^n`` of Eqs. 3a, 3b), the number of contacts per grain ``z`` and the mean overlap.
Below jamming the grains separate and the pressure relaxes to exactly 0.  Near and above
it the relaxation ends at ``relax_max`` (the stiff ``delta^(1/2)`` contacts keep a
kinetic energy of order 1e-6 per grain), with a few isolated contacts just below the
onset (``z`` mostly below 1, ``P`` at most a few tenths) and a contact network near
isostaticity
(``z`` near ``2 d``) above it.  A packing counts as *jammed* when ``z >= d``, half the
isostatic ``2 d`` of frictionless grains, which falls in the gap between the two groups
(in the benchmark's scans of 1000 grains: unjammed ``z <= 2.1``, jammed ``z >= 3.5`` for
spheres; ``z <= 1.5`` and ``z >= 3.0`` for disks).

*The onset per seed* (:func:`onset`).  On a grid of ``phi`` the first jammed point above
which every point is jammed, bracketed by the grid point below it, then ``refine``
bisections of that bracket; the onset is the middle of the final bracket.  ``phi_J`` is
the mean of the seeds' onsets, its error the standard error over the seeds (the seed
scatter over the square root of their number); the half-width of the bracket is
reported beside it.

*The pressure fit* (:func:`fit_jamming`), a cross-check: ``P = A (phi - phi_J)^alpha``
fitted to the jammed points of each seed.  For ``F ~ delta^n`` the leading order is
``alpha = n`` (the overlaps grow as ``phi - phi_J``), but the number of contacts grows
too, as ``(phi - phi_J)^(1/2)``, which raises the effective exponent over a range of a
few percent in ``phi``; ``alpha`` is therefore fitted, not fixed to ``n``.

The compression rate is that of the protocol (the box shrinks in ``compress_steps``
steps); ``deck_vars`` changes it (e.g. ``{"compress_steps": 4000}``) to see how the
onset depends on it, but the bound is the value at the protocol's rate.

>>> from wetgran.simulate.jamming import measure_jamming
>>> result = measure_jamming((0.63, 0.635, 0.64, 0.645, 0.65), 1000, seeds=(1, 2),
...                          dimension=3)                        # doctest: +SKIP
>>> round(result.phi_j, 2)                                       # doctest: +SKIP
0.64
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import curve_fit

from ..params import realised_phi
from .packing import Packing, build_packing

__all__ = [
    "JammingResult",
    "PowerLawFit",
    "Residual",
    "SeedScan",
    "box_length",
    "compress",
    "fit_jamming",
    "measure_jamming",
    "onset",
    "residual",
]

_NOT_RELAXED = "is not relaxed"
"""Part of the warning of :func:`~wetgran.simulate.packing.build_packing` when the
relaxation ends at ``relax_max``."""


@dataclass(frozen=True)
class Residual:
    """What the relaxation of one packing leaves.

    Attributes
    ----------
    phi : float
        Packing fraction of the packing.
    pressure : float
        Virial pressure of the repulsion ``sum_c F_c r_c / (d V)``.
    contacts : float
        Contacts per grain ``z = 2 (number of overlapping pairs) / n``.
    mean_overlap : float
        Mean overlap of the contacts (0 without contacts).
    relaxed : bool
        Whether the relaxation reached ``ke_tol`` before ``relax_max``.
    dimension : int
        2 (disks) or 3 (spheres).
    """

    phi: float
    pressure: float
    contacts: float
    mean_overlap: float
    relaxed: bool
    dimension: int

    @property
    def jammed(self) -> bool:
        """``z >= d``: a contact network of at least half the isostatic ``2 d``."""
        return self.contacts >= self.dimension


@dataclass(frozen=True)
class PowerLawFit:
    """The fit ``P = amplitude (phi - phi_j)^alpha`` of jammed pressures.

    Attributes
    ----------
    phi_j, phi_j_err : float
        The jamming fraction and its standard error from the fit's covariance.
    amplitude : float
        ``A``.
    alpha, alpha_err : float
        The exponent and its error (error 0 if it was fixed).
    points : int
        Number of points fitted.
    """

    phi_j: float
    phi_j_err: float
    amplitude: float
    alpha: float
    alpha_err: float
    points: int


@dataclass(frozen=True)
class SeedScan:
    """The packings of one seed and the onset of their jamming.

    Attributes
    ----------
    seed : int
        Seed of the random placement.
    residuals : tuple of Residual
        Every packing built (grid and bisection), sorted by ``phi``.
    bracket : tuple of float
        ``(unjammed, jammed)``: the final bracket of the onset.
    fit : PowerLawFit or None
        The pressure fit of the jammed packings (``None`` with fewer than 4).
    """

    seed: int
    residuals: tuple[Residual, ...]
    bracket: tuple[float, float]
    fit: PowerLawFit | None

    @property
    def onset(self) -> float:
        """The middle of :attr:`bracket`."""
        return 0.5 * (self.bracket[0] + self.bracket[1])


@dataclass(frozen=True)
class JammingResult:
    """The jamming fraction measured over several seeds.

    Attributes
    ----------
    dimension : int
        2 (disks) or 3 (spheres).
    n : int
        Grains per packing.
    phis : tuple of float
        The grid of packing fractions.
    scans : tuple of SeedScan
        One per seed.
    deck_vars : dict
        Variables of ``compress.lmp`` other than the protocol's (empty: the protocol).
    """

    dimension: int
    n: int
    phis: tuple[float, ...]
    scans: tuple[SeedScan, ...]
    deck_vars: dict[str, Any]

    @property
    def onsets(self) -> tuple[float, ...]:
        """The onset of each seed."""
        return tuple(s.onset for s in self.scans)

    @property
    def phi_j(self) -> float:
        """The mean onset over the seeds."""
        return float(np.mean(self.onsets))

    @property
    def scatter(self) -> float:
        """Standard deviation of the onsets over the seeds (0 for one seed)."""
        return float(np.std(self.onsets, ddof=1)) if len(self.scans) > 1 else 0.0

    @property
    def phi_j_err(self) -> float:
        """Standard error of :attr:`phi_j`: :attr:`scatter` over the root of the seeds."""
        return self.scatter / math.sqrt(len(self.scans))

    @property
    def resolution(self) -> float:
        """The largest half-width of a seed's final bracket."""
        return max(0.5 * (s.bracket[1] - s.bracket[0]) for s in self.scans)

    @property
    def fit_phi_j(self) -> tuple[float, float]:
        """Mean and standard error over the seeds of the pressure fits' ``phi_j``
        (``nan`` without fits)."""
        values = [s.fit.phi_j for s in self.scans if s.fit is not None]
        if not values:
            return math.nan, math.nan
        err = float(np.std(values, ddof=1)) / math.sqrt(len(values)) if len(values) > 1 \
            else math.nan
        return float(np.mean(values)), err


# ------------------------------------------------------------------ one packing


def residual(packing: Packing, C: float = 300.0, exponent: float = 0.5) -> Residual:
    """The pressure, contacts and overlap that a packing holds.

    Parameters
    ----------
    packing
        A packing (its ``relaxed`` flag is set to ``True``; :func:`compress` sets it).
    C, exponent
        Hardness and exponent of the repulsion ``C_ij delta^n``, ``C_ij = C sqrt(R_i R_j
        / (R_i + R_j))`` (Eqs. 3a, 3b): those the packing was compressed with.

    Returns
    -------
    Residual
    """
    pairs, distance, overlap = packing.pair_overlaps()
    touch = overlap > 0.0
    ri, rj = packing.radii[pairs[touch, 0]], packing.radii[pairs[touch, 1]]
    force = C * np.sqrt(ri * rj / (ri + rj)) * overlap[touch] ** exponent
    volume = packing.length ** packing.dimension
    pressure = float(np.sum(force * distance[touch])) / (packing.dimension * volume)
    contacts = int(np.count_nonzero(touch))
    mean_overlap = float(np.mean(overlap[touch])) if contacts else 0.0
    return Residual(phi=packing.phi_realised, pressure=pressure,
                    contacts=2.0 * contacts / packing.n, mean_overlap=mean_overlap,
                    relaxed=True, dimension=packing.dimension)


def box_length(phi: float, n: int, dimension: int, size_ratio: float = 1.4,
               mean_diameter: float = 1.0) -> float:
    """Side of the box that holds ``n`` grains of the mixture at packing fraction ``phi``.

    :func:`~wetgran.params.n_particles` of ``phi`` and this length is ``n`` again.
    """
    return (realised_phi(n, 1.0, size_ratio, mean_diameter, dimension) / phi) \
        ** (1.0 / dimension)


def compress(phi: float, n: int, seed: int, *, dimension: int = 3, C: float = 300.0,
             exponent: float = 0.5, deck_vars: dict[str, Any] | None = None) -> Residual:
    """Build the packing of ``n`` grains at ``phi`` by the protocol and read what it holds.

    Parameters
    ----------
    phi
        Packing fraction, in ``(0, 1)`` (the bound of random close packing is lifted).
    n
        Number of grains (even).
    seed
        Seed of the random placement.
    dimension
        2 (disks) or 3 (spheres, the default).
    C, exponent
        The repulsion (defaults: those of :class:`~wetgran.params.ModelParams`).
    deck_vars
        Extra variables of ``compress.lmp``; ``None`` for the protocol.

    Returns
    -------
    Residual
        At the requested ``phi`` (the realised one equals it to round-off), with
        ``relaxed`` false if the relaxation ended at ``relax_max``.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 2 or n % 2:
        raise ValueError(f"n = {n!r} is not an even integer >= 2: the mixture is 1:1 by "
                         "number; choose e.g. n=1000")
    length = box_length(float(phi), int(n), dimension)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        packing = build_packing(float(phi), length, int(seed), C=C, exponent=exponent,
                                deck_vars=deck_vars, dimension=dimension, allow_jammed=True)
    relaxed = True
    for w in caught:
        if issubclass(w.category, UserWarning) and _NOT_RELAXED in str(w.message):
            relaxed = False
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    found = residual(packing, C, exponent)
    return Residual(phi=float(phi), pressure=found.pressure, contacts=found.contacts,
                    mean_overlap=found.mean_overlap, relaxed=relaxed, dimension=dimension)


# ------------------------------------------------------------------- the onset


def onset(probe: Callable[[float], Residual], phis: Sequence[float],
          refine: int = 3) -> tuple[tuple[float, float], tuple[Residual, ...]]:
    """Bracket the onset of jamming of one configuration.

    Parameters
    ----------
    probe
        The packing at a packing fraction (e.g. :func:`compress` of one seed).
    phis
        Increasing grid; its first point must be unjammed and its last jammed.
    refine
        Bisections of the grid's bracket (each halves it).

    Returns
    -------
    bracket : tuple of float
        ``(unjammed, jammed)``: the largest unjammed ``phi`` below the first jammed
        ``phi`` above which every grid point is jammed.
    residuals : tuple of Residual
        Every probe, sorted by ``phi``.

    Raises
    ------
    ValueError
        If ``phis`` is not increasing or does not bracket the onset.
    """
    grid = [float(p) for p in phis]
    if len(grid) < 2 or any(b <= a for a, b in zip(grid, grid[1:], strict=False)):
        raise ValueError(f"phis = {phis!r} is not an increasing sequence of at least 2 "
                         "packing fractions; choose e.g. phis=(0.63, 0.64, 0.65)")
    if isinstance(refine, bool) or not isinstance(refine, numbers.Integral) or refine < 0:
        raise ValueError(f"refine = {refine!r} is not a non-negative integer; choose e.g. "
                         "refine=3")
    found = [probe(p) for p in grid]
    jammed = [r.jammed for r in found]
    if jammed[0] or not jammed[-1]:
        raise ValueError(f"phis = ({grid[0]}, ..., {grid[-1]}) do not bracket the jamming: "
                         f"the packing is {'jammed' if jammed[0] else 'unjammed'} at phi = "
                         f"{grid[0] if jammed[0] else grid[-1]}; widen the grid, e.g. "
                         f"phis from {grid[0] - 0.02:.3f} to {grid[-1] + 0.02:.3f}")
    first = max(k for k, j in enumerate(jammed) if not j) + 1
    lo, hi = grid[first - 1], grid[first]
    for _ in range(int(refine)):
        mid = 0.5 * (lo + hi)
        r = probe(mid)
        found.append(r)
        lo, hi = (lo, mid) if r.jammed else (mid, hi)
    return (lo, hi), tuple(sorted(found, key=lambda r: r.phi))


# ---------------------------------------------------------------------- the fit


def fit_jamming(phi: Sequence[float], pressure: Sequence[float],
                alpha: float | None = None) -> PowerLawFit:
    """Fit ``P = A (phi - phi_J)^alpha`` to pressures of jammed packings.

    Parameters
    ----------
    phi, pressure
        Packing fractions and pressures (all positive), at least 4 points (3 with
        ``alpha`` fixed).
    alpha
        Fixed exponent; ``None`` (the default) fits it.

    Returns
    -------
    PowerLawFit
        ``phi_j`` below the smallest ``phi``; errors from the covariance of the
        least-squares fit.

    Raises
    ------
    ValueError
        For too few points, or non-positive pressures.
    """
    x = np.asarray(phi, dtype=float)
    y = np.asarray(pressure, dtype=float)
    need = 4 if alpha is None else 3
    if x.shape != y.shape or len(x) < need:
        raise ValueError(f"phi, pressure: {len(x)} and {len(y)} points; the fit needs "
                         f"{need} pairs of equal length; add jammed packings")
    if not np.all(y > 0.0):
        raise ValueError(f"pressure = {float(y.min())!r} is outside (0, inf): only jammed packings "
                         "enter the fit; drop the unjammed ones")
    top = float(x.min())
    span = float(x.max() - x.min())
    # start: the x-intercept of the line through P^(1/alpha) (alpha 1 if free)
    a0 = 1.0 if alpha is None else float(alpha)
    slope, cut = np.polyfit(x, y ** (1.0 / a0), 1)
    p0_j = min(-cut / slope, top - 1e-3 * span) if slope > 0 else top - 0.1 * span
    p0_j = max(p0_j, top - 10.0 * span)
    amp0 = float(np.max(y)) / (float(x.max()) - p0_j) ** a0
    lower_j, upper_j = top - 10.0 * span, top - 1e-9 * span
    if alpha is None:
        def model(xx: np.ndarray, amp: float, pj: float, al: float) -> np.ndarray:
            return amp * (xx - pj) ** al
        popt, pcov = curve_fit(model, x, y, p0=[amp0, p0_j, a0],
                               bounds=([0.0, lower_j, 0.05], [np.inf, upper_j, 5.0]))
        err = np.sqrt(np.diag(pcov))
        return PowerLawFit(phi_j=float(popt[1]), phi_j_err=float(err[1]),
                           amplitude=float(popt[0]), alpha=float(popt[2]),
                           alpha_err=float(err[2]), points=len(x))

    def model_fixed(xx: np.ndarray, amp: float, pj: float) -> np.ndarray:
        return amp * (xx - pj) ** a0
    popt, pcov = curve_fit(model_fixed, x, y, p0=[amp0, p0_j],
                           bounds=([0.0, lower_j], [np.inf, upper_j]))
    err = np.sqrt(np.diag(pcov))
    return PowerLawFit(phi_j=float(popt[1]), phi_j_err=float(err[1]),
                       amplitude=float(popt[0]), alpha=a0, alpha_err=0.0, points=len(x))


# -------------------------------------------------------------- the measurement


def measure_jamming(phis: Sequence[float], n: int, seeds: Sequence[int], *,
                    dimension: int = 3, refine: int = 3, C: float = 300.0,
                    exponent: float = 0.5,
                    deck_vars: dict[str, Any] | None = None) -> JammingResult:
    """Measure the jamming fraction of the mixture by the packing protocol.

    Parameters
    ----------
    phis
        Increasing grid of packing fractions that brackets the onset of every seed.
    n
        Grains per packing (even); the box follows from ``phi`` (:func:`box_length`).
    seeds
        Seeds of the random placement, one configuration each.
    dimension
        2 (disks) or 3 (spheres, the default).
    refine
        Bisections of each seed's bracket.
    C, exponent
        The repulsion of the compression (the defaults of the runs).
    deck_vars
        Extra variables of ``compress.lmp``; ``None`` for the protocol.

    Returns
    -------
    JammingResult
    """
    scans = []
    for seed in seeds:
        def probe(phi: float, seed: int = int(seed)) -> Residual:
            return compress(phi, n, seed, dimension=dimension, C=C, exponent=exponent,
                            deck_vars=deck_vars)
        bracket, found = onset(probe, phis, refine)
        jam = [r for r in found if r.jammed and r.phi >= bracket[1]]
        fit = fit_jamming([r.phi for r in jam], [r.pressure for r in jam]) \
            if len(jam) >= 4 else None
        scans.append(SeedScan(seed=int(seed), residuals=found, bracket=bracket, fit=fit))
    return JammingResult(dimension=dimension, n=int(n), phis=tuple(float(p) for p in phis),
                         scans=tuple(scans), deck_vars=dict(deck_vars or {}))
