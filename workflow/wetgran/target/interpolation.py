"""A systematic term interpolated over the (phi, eps) plane, with its own uncertainty.

The error model measures each systematic term (model, finite size, protocol) at a few
state points.  Between them, :class:`TermSurface` interpolates the term with a small
Gaussian process (numpy only) fitted to the calibrated points of that term:

* the variable is ``ln(term)``, ``term = sqrt(bias^2 + noise^2)`` of each calibrated
  point (the number the planner uses where it is measured): the terms are positive and
  span two decades (0.2 % to 24 %), and they grow multiplicatively toward ``phi_rcp``
  and near the banding boundary, which a fit of the signed bias would average away;
* the coordinates are ``u = ln(phi / (phi_rcp - phi))``, the logarithm of the variable
  of Eq. 6 that diverges at random close packing, and ``w = eps^(1/2)`` (Eq. 7): the
  calibration rows phi 0.70 ... 0.82 are about evenly spaced in ``u``, and the dense
  row is far from the others, so its large terms are not smoothed into its neighbours;
* squared-exponential covariance, a constant mean estimated with the data (ordinary
  kriging: its uncertainty is part of the prediction's), a homoscedastic nugget (the
  scatter of the measured terms about the smooth surface: their own noise); the length
  scales and the nugget maximise the restricted likelihood on a fixed grid
  (:data:`LENGTHS_U`, :data:`LENGTHS_W`, :data:`NUGGETS`), the amplitude is profiled:
  the fit is deterministic.

:meth:`TermSurface.predict` gives ``ln(term)`` with two standard deviations: of the
smooth surface (``latent``: the planner counts ``exp(mean + latent)``, one standard
deviation above, as a measured term counts its noise) and of a new measurement there
(``total``, with the nugget: what the leave-one-out check, :meth:`leave_one_out`,
compares with the held-out measured term).  Both grow away from the data.

The interpolation is used only inside :meth:`TermSurface.outside` = ``None``: the
convex hull of the calibrated points in (phi, eps), above the neighbourhood of the
banding boundary (:data:`BANDS_OBSERVED`, :data:`BANDING_MARGIN`).
:meth:`TermSurface.region` says why a point is not in it (:class:`Outside`: next to the
banding boundary, inside the hull or not), and :func:`enclosing_cell` gives the
calibrated points around a point, for the conservative bound there.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..constants import PHI_RCP, PHI_SHEAR_BANDS

MIN_POINTS = 6
"""Fewest calibrated points of a term for an interpolation (the mean, the amplitude,
two length scales and the nugget are estimated from them)."""
TERM_FLOOR = 1e-3
"""Terms below this (0.1 %) enter the logarithm as this (the shipped terms are all
above 0.5 %); a term that is zero at every point is interpolated as zero."""
BANDS_OBSERVED = ((0.01, 0.66), (0.05, 0.74), (0.1, 0.78))
"""``(eps, phi)``: the densest packing of each eps row of the shipped phase diagram
(``docs/data/phase_diagram.json``, L 20) whose flow splits into shear bands (flagged
``shear_banding``; the paper's bound is :data:`wetgran.constants.PHI_SHEAR_BANDS`, 0.54).
At eps 0.01 every point at phi <= 0.66 bands and none denser; at eps 0.05 the row bands
up to phi 0.74, at eps 0.1 up to phi 0.78."""
BANDING_MARGIN = 0.04
"""No term is interpolated below ``max(PHI_SHEAR_BANDS, phi_bands_observed(eps)) +
BANDING_MARGIN``: the neighbourhood of the banding boundary, one calibration row wide,
where the terms grow (the reference's noise there is about 20 %) and a smooth surface
is not to be trusted."""
LENGTHS_U = tuple(float(x) for x in np.geomspace(0.4, 4.0, 9))
"""Length scales in ``u = ln(phi / (phi_rcp - phi))`` the fit chooses from (the
calibration rows are 0.4 to 0.7 apart)."""
LENGTHS_W = tuple(float(x) for x in np.geomspace(0.1, 0.8, 9))
"""Length scales in ``w = eps^(1/2)`` the fit chooses from (the rows eps 0.01, 0.05,
0.1 are at 0.1, 0.22, 0.32)."""
NUGGETS = tuple(float(x) for x in np.geomspace(0.01, 4.0, 10))
"""Nugget variances, as fractions of the amplitude's, the fit chooses from."""


def coordinates(phi: float, eps: float) -> tuple[float, float]:
    """``(ln(phi / (phi_rcp - phi)), eps^(1/2))``: the plane the terms are interpolated in."""
    return math.log(phi / (PHI_RCP - phi)), math.sqrt(eps)


def phi_bands_observed(eps: float) -> float:
    """The densest banded packing of :data:`BANDS_OBSERVED` at ``eps``: the row's, and
    between two rows the larger of the two (the boundary is known only on the rows);
    beyond the rows, the nearest row's."""
    rows = sorted(BANDS_OBSERVED)
    below = [phi for e, phi in rows if e <= eps * (1 + 1e-9)]
    above = [phi for e, phi in rows if e >= eps * (1 - 1e-9)]
    near = [below[-1]] if below else []
    near += [above[0]] if above else []
    return max(near)


def banding_limit(eps: float) -> float:
    """The packing below which no term is interpolated at ``eps`` (the banding
    neighbourhood)."""
    return max(PHI_SHEAR_BANDS, phi_bands_observed(eps)) + BANDING_MARGIN


def enclosing_cell(points: Sequence[tuple[float, float]], phi: float,
                   eps: float) -> tuple[int, ...]:
    """The indices of the ``points`` at the corners of the cell of the calibration grid
    around ``(phi, eps)``.

    The cell is the calibrated phi values nearest below and above ``phi`` (a calibrated
    value equal to ``phi`` is both) crossed with the calibrated eps values nearest below
    and above ``eps``; only the corners that are among ``points`` are given (a corner
    without a point is left out), none where ``(phi, eps)`` is beyond the calibrated
    values.
    """
    def around(values: set[float], x: float) -> tuple[float, ...]:
        same = [v for v in values if math.isclose(v, x, rel_tol=1e-9, abs_tol=1e-12)]
        below = same or [v for v in values if v < x]
        above = same or [v for v in values if v > x]
        return (max(below), min(above)) if below and above else ()

    phis = around({p for p, _ in points}, phi)
    epss = around({e for _, e in points}, eps)
    return tuple(i for i, (p, e) in enumerate(points) if p in phis and e in epss)


@dataclass(frozen=True)
class Outside:
    """Why a point is not in the calibrated region of a :class:`TermSurface`.

    Attributes
    ----------
    why : str
        The reason, as a term's source says it.
    banding : bool
        Whether the point is next to the banding boundary (below :func:`banding_limit`).
    in_hull : bool
        Whether the point is inside the convex hull of the calibrated points.
    """

    why: str
    banding: bool
    in_hull: bool

    @property
    def near_banding(self) -> bool:
        """Whether only the banding neighbourhood keeps the point out: inside the hull,
        next to the banding boundary."""
        return self.banding and self.in_hull


@dataclass(frozen=True)
class Prediction:
    """``ln(term)`` predicted at a point: its mean and two standard deviations.

    Attributes
    ----------
    mean : float
        Mean of ``ln(term)`` (``-inf`` for a term that is zero everywhere).
    latent : float
        Standard deviation of the smooth surface there.
    total : float
        Standard deviation of a new measurement there (``latent`` and the nugget).
    """

    mean: float
    latent: float
    total: float

    @property
    def term(self) -> float:
        """The central term, ``exp(mean)``."""
        return math.exp(self.mean)

    @property
    def value(self) -> float:
        """The term the planner counts: one standard deviation above, ``exp(mean +
        latent)``."""
        return math.exp(self.mean + self.latent)


@dataclass(frozen=True)
class LeftOut:
    """One calibrated point predicted from all the others (:meth:`TermSurface.leave_one_out`)."""

    phi: float
    eps: float
    measured: float
    prediction: Prediction

    @property
    def z(self) -> float:
        """``(ln measured - mean) / total``: the held-out term in standard deviations."""
        return (math.log(max(self.measured, TERM_FLOOR)) - self.prediction.mean) \
            / self.prediction.total


@dataclass(frozen=True)
class TermSurface:
    """One systematic term over the (phi, eps) plane, fitted to its calibrated points.

    Build it with :meth:`fit`.  Attributes: the calibrated ``points`` (phi, eps) and
    their ``terms``; the chosen ``length_u``, ``length_w``, ``nugget`` (a fraction of
    ``amplitude``, the variance of ``ln(term)`` about the ``mean``).
    """

    points: tuple[tuple[float, float], ...]
    terms: tuple[float, ...]
    length_u: float = math.nan
    length_w: float = math.nan
    nugget: float = math.nan
    amplitude: float = 0.0
    mean: float = math.nan

    @classmethod
    def fit(cls, points: Sequence[tuple[float, float]],
            terms: Sequence[float]) -> TermSurface | None:
        """The surface through ``terms`` (``sqrt(bias^2 + noise^2)``) at ``points``, or
        ``None`` with fewer than :data:`MIN_POINTS` distinct points."""
        key = tuple(sorted(zip(((float(p), float(e)) for p, e in points),
                               (float(t) for t in terms), strict=True)))
        if len({p for p, _ in key}) < MIN_POINTS or len({p for p, _ in key}) < len(key):
            return None
        return _fit(key)

    @property
    def zero(self) -> bool:
        """Whether the term is zero at every calibrated point (then zero everywhere)."""
        return all(t == 0 for t in self.terms)

    def outside(self, phi: float, eps: float) -> str | None:
        """Why ``(phi, eps)`` is not in the calibrated region, or ``None`` when it is."""
        region = self.region(phi, eps)
        return None if region is None else region.why

    def region(self, phi: float, eps: float) -> Outside | None:
        """Why ``(phi, eps)`` is not in the calibrated region (:class:`Outside`: next to
        the banding boundary first, else outside the convex hull), or ``None`` when it is."""
        limit = banding_limit(eps)
        in_hull = _in_hull(self.points, (phi, eps))
        if phi < limit - 1e-12:
            return Outside(f"phi {phi:g} is next to the banding boundary (shear bands at phi "
                           f"<= {phi_bands_observed(eps):g} at eps {eps:g}; no interpolation "
                           f"below {limit:g})", True, in_hull)
        if not in_hull:
            return Outside(f"(phi {phi:g}, eps {eps:g}) is outside the calibrated region (the "
                           f"convex hull of the {len(self.points)} calibrated points: phi "
                           f"{min(p for p, _ in self.points):g}-"
                           f"{max(p for p, _ in self.points):g}, eps "
                           f"{min(e for _, e in self.points):g}-"
                           f"{max(e for _, e in self.points):g})", False, False)
        return None

    def predict(self, phi: float, eps: float) -> Prediction:
        """``ln(term)`` at ``(phi, eps)`` (anywhere; use it inside :meth:`outside` only)."""
        if self.zero:
            return Prediction(-math.inf, 0.0, 0.0)
        x, y = _design(self.points, self.terms)
        corr = _correlation(x, x, self.length_u, self.length_w) \
            + self.nugget * np.eye(len(y))
        inv = np.linalg.inv(corr)
        ones = np.ones(len(y))
        k = _correlation(np.array([coordinates(phi, eps)]), x, self.length_u,
                         self.length_w)[0]
        mean = self.mean + float(k @ inv @ (y - self.mean))
        gap = 1.0 - float(ones @ inv @ k)
        latent = self.amplitude * (1.0 - float(k @ inv @ k) + gap * gap
                                   / float(ones @ inv @ ones))
        latent = max(latent, 0.0)
        return Prediction(mean, math.sqrt(latent),
                          math.sqrt(latent + self.amplitude * self.nugget))

    def leave_one_out(self) -> tuple[LeftOut, ...]:
        """Each calibrated point predicted by the surface refitted without it (points
        whose remaining set is too small are left out)."""
        out = []
        for i, (point, term) in enumerate(zip(self.points, self.terms, strict=True)):
            rest = [j for j in range(len(self.points)) if j != i]
            surface = TermSurface.fit([self.points[j] for j in rest],
                                      [self.terms[j] for j in rest])
            if surface is not None and not surface.zero:
                out.append(LeftOut(point[0], point[1], term, surface.predict(*point)))
        return tuple(out)


def _design(points: Sequence[tuple[float, float]],
            terms: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates (n x 2) and ``ln(max(term, TERM_FLOOR))`` of the calibrated points."""
    x = np.array([coordinates(p, e) for p, e in points])
    y = np.log(np.maximum(np.array(terms, dtype=float), TERM_FLOOR))
    return x, y


def _correlation(a: np.ndarray, b: np.ndarray, length_u: float,
                 length_w: float) -> np.ndarray:
    """Squared-exponential correlation between the rows of ``a`` and ``b``."""
    du = (a[:, None, 0] - b[None, :, 0]) / length_u
    dw = (a[:, None, 1] - b[None, :, 1]) / length_w
    return np.exp(-0.5 * (du * du + dw * dw))


@lru_cache(maxsize=64)
def _fit(key: tuple[tuple[tuple[float, float], float], ...]) -> TermSurface:
    """The restricted-likelihood fit (cached: every plan asks for the same few surfaces)."""
    points = tuple(p for p, _ in key)
    terms = tuple(t for _, t in key)
    if all(t == 0 for t in terms):
        return TermSurface(points, terms, mean=-math.inf)
    x, y = _design(points, terms)
    n = len(y)
    ones = np.ones(n)
    best: tuple[float, float, float, float, float, float] | None = None
    for lu, lw in itertools.product(LENGTHS_U, LENGTHS_W):
        base = _correlation(x, x, lu, lw)
        for nugget in NUGGETS:
            corr = base + nugget * np.eye(n)
            chol = np.linalg.cholesky(corr)
            inv = np.linalg.inv(corr)
            weight = float(ones @ inv @ ones)
            mean = float(ones @ inv @ y) / weight
            res = y - mean
            amplitude = float(res @ inv @ res) / (n - 1)
            if amplitude <= 0:
                return TermSurface(points, terms, lu, lw, nugget, 0.0, mean)
            score = ((n - 1) * math.log(amplitude) + 2 * float(np.log(np.diag(chol)).sum())
                     + math.log(weight))
            if best is None or score < best[0]:
                best = (score, lu, lw, nugget, amplitude, mean)
    assert best is not None
    return TermSurface(points, terms, *best[1:])


def _in_hull(points: Sequence[tuple[float, float]], at: tuple[float, float]) -> bool:
    """Whether ``at`` is in the convex hull of ``points`` (its boundary included), in
    (phi, eps) scaled by their ranges."""
    pts = np.array(points, dtype=float)
    lo, span = pts.min(axis=0), np.ptp(pts, axis=0)
    if np.any(span <= 0):
        return False
    scaled = (pts - lo) / span
    p = (np.array(at, dtype=float) - lo) / span
    hull = _hull(scaled)
    tol = 1e-9
    for a, b in itertools.pairwise(hull + hull[:1]):
        cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        if cross < -tol:
            return False
    return len(hull) >= 3


def _hull(pts: np.ndarray) -> list[tuple[float, float]]:
    """The convex hull, counter-clockwise (Andrew's monotone chain)."""
    order = sorted({(float(a), float(b)) for a, b in pts})

    def half(seq: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(order), half(order[::-1])
    return lower[:-1] + upper[:-1]
