"""A systematic term's number, where it comes from, and its conservative bound.

:class:`ErrorTerm` is one relative error term of sigma_y with its status and source;
:class:`BiasEntry` a bias measured at one state point (an entry of the error model,
:mod:`wetgran.target.error_model`).  Away from its calibrated points a term that is not
interpolated (:class:`NotInterpolated`) is *estimated* by the conservative bound
:func:`bound_term`, the largest ``|bias| + noise`` over the calibrated points: all of
them, or, inside their convex hull next to the banding boundary, those around the point
(:func:`local_bound`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .interpolation import enclosing_cell


def close(a: float, b: float) -> bool:
    """Whether two settings or coordinates are the same number (relative 1e-9,
    absolute 1e-12)."""
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def quadrature(*terms: float) -> float:
    """Independent relative errors added in quadrature: ``sqrt(sum(t**2))``."""
    return math.sqrt(sum(t * t for t in terms))


@dataclass(frozen=True)
class ErrorTerm:
    """One relative error term of sigma_y and where its number comes from.

    Attributes
    ----------
    name : str
        One of :data:`~wetgran.target.error_model.TERMS`.
    value : float
        The relative error (fraction of sigma_y) counted in the total.
    bias, noise : float
        The measured (or estimated) bias and the noise of that number (NaN for
        statistics and extrapolation).
    status : str
        ``"measured"`` (at this point; for statistics and extrapolation: by this
        measurement), ``"interpolated"`` (between the calibrated points of the term,
        inside its calibrated region: :mod:`wetgran.target.interpolation`),
        ``"estimated"`` (by a conservative rule from other points or models; rule in
        ``source``), or ``"predicted"`` (a planner's prediction before any run).
    source : str
        Where the number comes from, or the rule that estimated it.
    where : str
        A short form of ``source`` for a refusal (empty: the status says it).
    """

    name: str
    value: float
    status: str
    source: str
    bias: float = math.nan
    noise: float = math.nan
    where: str = ""

    @property
    def measured(self) -> bool:
        """Whether the number was measured (not estimated or predicted)."""
        return self.status == "measured"

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible form (NaN as ``None``)."""
        out: dict[str, Any] = {"value": self.value, "status": self.status,
                               "measured": self.measured, "source": self.source}
        if math.isfinite(self.bias):
            out.update(bias=self.bias, noise=self.noise)
        return out


@dataclass(frozen=True)
class NotInterpolated:
    """Why a term was not interpolated at a point (:meth:`ErrorModel.interpolated`).

    Attributes
    ----------
    text : str
        ``"not interpolated: ..."``, as a source says it; empty where the entries are not
        interpolated anywhere (placeholder numbers, too few points).
    local : ErrorTerm or None
        At a point inside the convex hull of the entries but next to the banding
        boundary: the *estimated* bound of the calibrated points around it (the cell of
        :func:`~wetgran.target.interpolation.enclosing_cell`); else ``None``, and the
        term is the bound over all the calibrated points.
    """

    text: str = ""
    local: ErrorTerm | None = None


@dataclass(frozen=True)
class BiasEntry:
    """A bias measured at one state point (relative, fraction of sigma_y)."""

    phi: float
    eps: float
    length: float
    value: float
    noise: float
    seeds: int = 0
    against: float = math.nan
    measured: bool = True
    strain_per_rate: float = math.nan
    transient_strain: float = math.nan

    def at(self, phi: float, eps: float, length: float) -> bool:
        """Whether the entry was measured at ``(phi, eps, length)``."""
        return close(self.phi, phi) and close(self.eps, eps) and close(self.length, length)

    def on_ladder(self, strain: float, transient: float) -> bool:
        """Whether the entry (of ``ladder_bias``) was measured on this strain per rate and
        transient."""
        return close(self.strain_per_rate, strain) and close(self.transient_strain, transient)

    @property
    def combined(self) -> float:
        """``sqrt(value^2 + noise^2)``: the bias together with the noise of its measurement."""
        return quadrature(self.value, self.noise)

    @property
    def bound(self) -> float:
        """``|value| + noise``: the conservative estimate used away from this point."""
        return abs(self.value) + self.noise


def bound_term(name: str, entries: Sequence[BiasEntry], rule: str,
               why: str = "", around: str = "") -> ErrorTerm:
    """The *estimated* term ``max(|bias| + noise)`` over ``entries``, with its rule and, if
    given, why it was not interpolated; ``around``: the entries are those around the
    point, in these ranges (else all the calibrated points of the term)."""
    worst = max(entries, key=lambda e: e.bound)
    against = f", against L {worst.against:g}" if math.isfinite(worst.against) else ""
    placeholder = "" if worst.measured else " (placeholder number, not measured)"
    largest = f"at phi {worst.phi:g}, eps {worst.eps:g}, L {worst.length:g}{against}"
    reason = f"; {why}" if why else ""
    points = f"the {len(entries)} calibrated point(s) around it ({around})" if around \
        else f"its {len(entries)} calibrated point(s)"
    return ErrorTerm(name, worst.bound, "estimated",
                     f"estimated: {rule} (largest {largest}){placeholder}{reason}",
                     worst.value, worst.noise,
                     where=f"estimated: the largest |bias| + noise of {points}, {largest}"
                           f"{reason}")


def local_bound(name: str, entries: Sequence[BiasEntry], phi: float, eps: float,
                what: str, why: str) -> ErrorTerm | None:
    """The *estimated* term ``max(|bias| + noise)`` of ``what`` over the ``entries`` at the
    corners of the cell around ``(phi, eps)``
    (:func:`~wetgran.target.interpolation.enclosing_cell`), ``None`` where there is none;
    ``why``: why it was not interpolated."""
    cell = [entries[i] for i in enclosing_cell([(e.phi, e.eps) for e in entries], phi, eps)]
    if not cell:
        return None

    def span(values: set[float]) -> str:
        return f"{min(values):g}" if len(values) == 1 else f"{min(values):g}-{max(values):g}"

    around = f"phi {span({e.phi for e in cell})}, eps {span({e.eps for e in cell})}"
    return bound_term(name, cell, f"largest |bias| + noise of {what} over the {len(cell)} "
                      f"calibrated point(s) around phi {phi:g}, eps {eps:g} ({around})", why,
                      around)
