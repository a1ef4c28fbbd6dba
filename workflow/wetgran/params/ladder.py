"""The ladder of shear rates and its named presets."""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import Any, ClassVar, Self

from .fields import Section, ceil_close, field_error, field_of, param

__all__ = ["PRESETS", "LadderParams", "geometric_rates", "preset"]


@dataclass(frozen=True)
class LadderParams(Section):
    """The ladder of shear rates, run one after another from fast to slow.

    Attributes
    ----------
    rates : tuple of float
        Shear rates, positive and strictly decreasing.
    strain_per_rate : tuple of float
        Strain run at each rate; a single number given on construction applies to
        all rates and is stored as a tuple (so both spellings have the same id).
    sample_every : int
        Time steps between two samples of the time series.
    transient_strain : float
        Strain discarded at each rate before the automatic transient detection;
        below the strain run at every rate.
    block_error : float
        Target *relative* blocking error of a rung's stationary means (0: every
        rung runs exactly its ``strain_per_rate``, the fixed-strain ladder).
        When positive, ``strain_per_rate[k]`` is the *minimum* strain of rung
        ``k``: after it, the run analyses the rung's samples as
        :class:`~wetgran.analyse.ladder.LadderAnalysis` does and, while the relative
        blocking error of the mean of ``Sxy`` or of the pressure
        ``(Sxx + Syy) / 2`` is above ``block_error`` (or the blocking has not
        converged) and less than :attr:`max_strain_per_rate` has been run at
        this rate, it runs another :attr:`strain_chunk` at the same rate
        (:func:`wetgran.simulate.run.run_ladder`).
    strain_chunk : float
        Strain added per extension of a rung (only with ``block_error > 0``).
    max_strain_per_rate : float
        Largest strain run at one rate (only with ``block_error > 0``; at least
        every ``strain_per_rate``).
        The three adaptive fields are left out of :meth:`to_dict` (and so of the
        run id) while ``block_error`` is 0, so fixed-strain ladders keep their ids.
    """

    SECTION: ClassVar[str] = "ladder"
    _ADAPTIVE: ClassVar[tuple[str, ...]] = ("block_error", "strain_chunk", "max_strain_per_rate")

    rates: tuple[float, ...] = param(lo=0.0, example="0.1 0.03 0.01",
                                     why="the shear rates must be positive and strictly "
                                         "decreasing (from fast to slow)")
    strain_per_rate: tuple[float, ...] | float = param(
        lo=0.0, example="5", why="the strain run at each rate must be positive: "
                                 "one value per rate or a single number for all")
    sample_every: int = param(lo=1, lo_open=False, example="100",
                              why="the number of time steps between samples must be at least 1")
    transient_strain: float = param(lo=0.0, lo_open=False, example="0.5",
                                    why="the strain discarded at each rate must be "
                                        "non-negative and below the strain run at that rate")
    block_error: float = param(0.0, lo=0.0, hi=1.0, lo_open=False, example="0.02",
                               why="the target relative blocking error of a rung's means "
                                   "must lie in [0, 1) (0: fixed strain per rate)")
    strain_chunk: float = param(0.5, lo=0.0, example="0.5",
                                why="the strain added per extension of a rung must be positive")
    max_strain_per_rate: float = param(0.0, lo=0.0, lo_open=False, example="20",
                                       why="the largest strain run at one rate must be at "
                                           "least every strain_per_rate when block_error > 0")

    def _normalize(self) -> None:
        if isinstance(self.strain_per_rate, float):
            object.__setattr__(self, "strain_per_rate",
                               (self.strain_per_rate,) * len(self.rates))
        if self.block_error == 0.0:  # fixed strain: the adaptive fields have no meaning
            for name in self._ADAPTIVE:
                object.__setattr__(self, name, field_of(LadderParams, name).default)

    def _validate_relations(self) -> None:
        rates_field = field_of(LadderParams, "rates")
        if not self.rates:
            raise field_error(rates_field, "rates", self.rates, "is empty")
        for i in range(1, len(self.rates)):
            if self.rates[i] >= self.rates[i - 1]:
                raise field_error(rates_field, "rates", self.rates,
                                  f"is not strictly decreasing (rates[{i}] = {self.rates[i]!r} "
                                  f">= rates[{i - 1}] = {self.rates[i - 1]!r})")
        if len(self.strain_per_rate) != len(self.rates):
            raise field_error(field_of(LadderParams, "strain_per_rate"), "strain_per_rate",
                              self.strain_per_rate, f"has {len(self.strain_per_rate)} values "
                              f"but rates has {len(self.rates)}")
        shortest = min(self.strain_per_rate)
        if self.transient_strain >= shortest:
            rate = self.rates[self.strain_per_rate.index(shortest)]
            raise field_error(field_of(LadderParams, "transient_strain"), "transient_strain",
                              self.transient_strain,
                              f"is not below the strain {shortest!r} run at rate {rate!r}",
                              example=f"{shortest / 4:g}")
        longest = max(self.strain_per_rate)
        if self.adaptive and self.max_strain_per_rate < longest:
            raise field_error(field_of(LadderParams, "max_strain_per_rate"), "max_strain_per_rate",
                              self.max_strain_per_rate,
                              f"is outside [{longest:g}, inf) with block_error = "
                         f"{self.block_error!r} (the longest strain_per_rate is {longest!r})",
                         example=f"{4 * longest:g}")

    @property
    def adaptive(self) -> bool:
        """Whether rungs are extended until :attr:`block_error` is met (``block_error > 0``)."""
        return self.block_error > 0.0

    def to_dict(self) -> dict[str, Any]:
        """As for every section, without the adaptive fields while ``block_error`` is 0."""
        d = super().to_dict()
        if not self.adaptive:
            for name in self._ADAPTIVE:
                del d[name]
        return d

    def extended(self, rates: Sequence[float],
                 strain_per_rate: float | None = None) -> Self:
        """Return the same ladder with the lower ``rates`` appended.

        Parameters
        ----------
        rates
            New rates, strictly decreasing and below the last rate of this ladder.
        strain_per_rate
            (Minimum) strain of the new rungs; default the last rung's.

        Returns
        -------
        LadderParams
            Every other field unchanged; the run continued from this ladder's final
            state by :func:`wetgran.measure.extend_runs`.

        Raises
        ------
        ValueError
            If ``rates`` is empty or the extended ladder is invalid (e.g. a new rate
            not below the last one).
        """
        new = tuple(rates)
        if not new:
            raise field_error(field_of(LadderParams, "rates"), "rates", new,
                              "is empty: give at least one lower rate to extend the ladder with",
                              example=f"{self.rates[-1] / 2:g}")
        strain = self.strain_per_rate[-1] if strain_per_rate is None else strain_per_rate
        return replace(self, rates=self.rates + new,
                       strain_per_rate=self.strain_per_rate + (strain,) * len(new))

    def index(self, rate: float) -> int:
        """Return the position of ``rate`` in :attr:`rates` (relative tolerance 1e-12).

        Raises
        ------
        ValueError
            If ``rate`` is not on the ladder.
        """
        for i, r in enumerate(self.rates):
            if math.isclose(r, rate, rel_tol=1e-12):
                return i
        raise ValueError(f"rate {rate!r} is not on the ladder {self.rates}: "
                         "use one of the ladder's rates")

    def strain_at(self, rate: float) -> float:
        """Return the strain first run at ``rate``: all of it for a fixed-strain ladder,
        the minimum when :attr:`adaptive` (see :meth:`max_strain_at`)."""
        return self.strain_per_rate[self.index(rate)]

    def max_strain_at(self, rate: float) -> float:
        """Return the largest strain run at ``rate``: :meth:`strain_at` for a
        fixed-strain ladder, :attr:`max_strain_per_rate` when :attr:`adaptive`."""
        return self.max_strain_per_rate if self.adaptive else self.strain_at(rate)

    def sample_interval(self, dt: float) -> float:
        """Return the time between two samples, ``sample_every * dt``."""
        if not dt > 0:
            raise ValueError(f"dt = {dt!r} is outside (0, inf): the time step must be "
                             "positive; choose e.g. --dt 0.002")
        return self.sample_every * dt

    def _strain_per_sample(self, rate: float, dt: float) -> float:
        return rate * self.sample_interval(dt)

    def _samples_for(self, strain: float, rate: float, dt: float) -> int:
        return max(1, ceil_close(strain / self._strain_per_sample(rate, dt)))

    def n_samples(self, rate: float, dt: float) -> int:
        """Return the number of samples of the first run at ``rate`` (at least 1).

        The strain :meth:`strain_at` is rounded up to whole sample intervals.
        For a fixed-strain ladder these are all samples of the rung; when
        :attr:`adaptive` the minimum, and :meth:`max_samples` the maximum.
        """
        return self._samples_for(self.strain_at(rate), rate, dt)

    def max_samples(self, rate: float, dt: float) -> int:
        """Return the largest number of samples taken at ``rate`` (:meth:`max_strain_at`)."""
        return max(self.n_samples(rate, dt),
                   self._samples_for(self.max_strain_at(rate), rate, dt))

    def steps_at(self, rate: float, dt: float) -> int:
        """Return the number of time steps first run at ``rate``.

        At least ``strain_at(rate) / (rate dt)`` steps, rounded up to a multiple of
        :attr:`sample_every` so that every sample interval is complete: the
        whole rung of a fixed-strain ladder, the minimum when :attr:`adaptive`
        (the realised number is stored with the run).
        """
        return self.n_samples(rate, dt) * self.sample_every

    def max_steps_at(self, rate: float, dt: float) -> int:
        """Return the largest number of time steps run at ``rate`` (whole sample intervals)."""
        return self.max_samples(rate, dt) * self.sample_every

    def chunk_steps(self, rate: float, dt: float) -> int:
        """Return the time steps of one extension by :attr:`strain_chunk` at ``rate``
        (rounded up to whole sample intervals)."""
        return self._samples_for(self.strain_chunk, rate, dt) * self.sample_every

    def transient_samples(self, rate: float, dt: float) -> int:
        """Return the number of leading samples covering :attr:`transient_strain` at ``rate``."""
        return ceil_close(self.transient_strain / self._strain_per_sample(rate, dt))


def geometric_rates(fast: float, slow: float, n: int) -> tuple[float, ...]:
    """Return ``n`` geometrically spaced rates from ``fast`` to ``slow``, 3 significant digits.

    Rounding keeps the values (and hence the run ids) independent of the floating
    point details of the power function.
    """
    return tuple(float(f"{fast * (slow / fast) ** (i / (n - 1)):.3g}") for i in range(n))


PRESETS: dict[str, Callable[[], LadderParams]] = {
    "quick": partial(LadderParams, rates=geometric_rates(0.05, 0.004, 6), strain_per_rate=2.0,
                     sample_every=100, transient_strain=0.5),
    "standard": partial(LadderParams, rates=geometric_rates(0.05, 0.001, 8), strain_per_rate=5.0,
                        sample_every=200, transient_strain=1.0),
    "paper": partial(LadderParams, rates=geometric_rates(0.05, 0.0005, 10), strain_per_rate=20.0,
                     sample_every=500, transient_strain=2.0),
}
"""Named rate ladders (factories).

All start at 0.05/tau: at 0.1/tau the dense wet packing is fluidised (the
granular temperature jumps six-fold and the stresses grow like rate^3.5
between 0.05 and 0.1), a different regime that no approach-to-offset model
describes.  ``quick`` takes about 3 minutes per seed at L = 20 (N = 396) on one core."""


def preset(name: str) -> LadderParams:
    """Return the rate ladder of preset ``name``.

    Parameters
    ----------
    name
        One of the keys of :data:`PRESETS`: ``"quick"``, ``"standard"``, ``"paper"``.

    Raises
    ------
    ValueError
        For an unknown name, listing the allowed ones.
    """
    try:
        factory = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}") from None
    return factory()
