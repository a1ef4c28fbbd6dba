"""Shear banding tested against the profile's own noise: one run at one rate, and a point.

Under homogeneous Lees-Edwards shear the streamwise velocity is linear across the
gradient direction with the imposed slope, ``v_x = rate * y + c`` (a uniform drift
``c`` is free); a shear band makes parts of the box move as blocks.  The per-frame
binned profiles of a rate (:class:`wetgran.analyse.trajectory.VelocityProfile`,
stored as :data:`FRAME_VX`, :data:`FRAME_COUNT` and :data:`FRAME_STRAIN`) give that
line's sampling error:

1. frames within the first ``transient_strain`` of the rung are dropped (the flow
   still relaxes from the previous rate);
2. the remaining frames are cut into :data:`N_BLOCKS` consecutive blocks of nearly
   equal length (all frames, one per block, if there are fewer); a block's profile
   is the count-weighted mean of its frames, and its residual ``r_b`` is that
   profile minus the imposed line, minus its mean over the bins (the free drift);
3. the statistic (:data:`STATISTIC`) is the chi-square of the mean residual against
   the error of the mean of each bin over the blocks,
   ``chi2 = sum_i rbar_i**2 / (s_i**2 / B)``, with ``nbins - 1`` degrees of freedom;
4. its p-value is a sign-flip randomisation test: under homogeneous flow each block
   residual is as likely to be ``-r_b`` as ``r_b``, so ``chi2`` is compared with its
   values under all ``2**B`` sign patterns of the blocks (exact, without assuming
   Gaussian noise or independent bins; blocks of consecutive frames absorb the
   correlation of neighbouring frames).

A homogeneous dense flow also carries a slow, long-wavelength fluctuation of its
profile (a sine across the box) that outlives the blocks of one rung, so the
sign-flip test alone finds it significant more often than ``alpha`` (62 of 264
seed-rates of phi = 0.8, eps = 0.01 at L = 6, 10 and 20, ``benchmarks/bench_banding.py``).
Its amplitude falls with the number of particles as ``1 / sqrt(N)`` (the median of
the largest bin of the mean residual is about ``0.6 / sqrt(N)`` of ``rate * L_y`` at
each size, the largest of the 264 seed-rates ``1.4 / sqrt(N)``).  So a run **bands at a
rate** when both

- ``p < alpha`` (:data:`ALPHA`): the deviation is not sampling noise, and
- the largest bin of the mean residual exceeds ``AMPLITUDE_SCALE / sqrt(N)`` of
  ``rate * L_y`` (:data:`AMPLITUDE_SCALE`): it is larger than the slow fluctuation
  of a homogeneous flow of that size (0.25 at L = 6, 0.15 at L = 10, 0.075 at L = 20;
  a band moves parts of the box as blocks, 0.2-0.6).

The slope is not fitted: a band that sits at the periodic boundary leaves a flat
profile inside the box, which a free straight line would fit.

**A point.** Each seed is tested at each rate against its own sampling error
(:func:`wetgran.analyse.banding.profile_test`): it bands when ``p < alpha`` and its
deviation exceeds the slow fluctuation of a homogeneous flow.  The rate at which a
seed of a homogeneous flow bands so was measured (``benchmarks/bench_banding.py``);
:data:`NULL_RATE` bounds it in boxes up to L = 20.  In larger boxes the slow
fluctuation of a homogeneous profile is larger than the floor allows for, and more
seeds band by chance; each box therefore takes the null rate measured at its size
(:func:`wetgran.analyse.banding_calibration.null_rate_at`, at least :data:`NULL_RATE`).

Under homogeneous flow the number of banded seeds out of ``n`` tested is then at most
binomial ``(n, null_rate)``; the point **bands at a rate** when that count ``k`` is
improbable, ``P(X >= k | n, null_rate) <= point_alpha / n_rates``.  Over its
``n_rates`` rates the point then bands by chance with probability at most
``point_alpha`` (the union bound: it holds whatever the correlation between the rates
of one seed).  The count that suffices is :func:`critical_count`; with too few seeds
no count does, and the point cannot band (a rate at which seeds band then is listed
in :attr:`Banding.undecided_rates`).

The **onset rate** is the highest rate at which the point bands (None when none).

**The width of the sheared region** (:func:`band_width`).  Of the time-averaged
profile of a rate (the frames after the transient, count-weighted), the velocity
increments between neighbouring bins, with the periodic image of the bottom bin
above the top one (Lees-Edwards: ``v_x(y + L_y) = v_x(y) + rate * L_y``), sum to the
imposed jump ``rate * L_y`` whatever the drift.  Taking the intervals in order of
their local shear rate, steepest first, the width is the smallest fraction of the box
that carries the share :data:`WIDTH_SHARE` (80 %) of that jump, divided by the
share: 1 when the whole gap shears evenly, ``1 / nbins`` when one bin interval
carries all of it (a plug flow with one thin band), about the band's thickness over
``L_y`` in between.  :class:`Banding` keeps it per seed and rate
(:attr:`Banding.seed_width`) and its mean over the seeds per rate
(:attr:`Banding.width`).

A results file stored before the per-frame profiles existed falls back to the old
rule: a seed bands at a rate when its profile deviates from the imposed line by more
than ``BANDING_THRESHOLD`` of ``rate * L_y``, the point when any seed does; the
object says so (:attr:`Banding.rule`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import binom

__all__ = [
    "ALPHA",
    "AMPLITUDE_SCALE",
    "BANDING_THRESHOLD",
    "BINOMIAL_RULE",
    "FRAME_COUNT",
    "FRAME_STRAIN",
    "FRAME_VX",
    "MIN_BLOCKS",
    "NO_PROFILES_RULE",
    "NULL_RATE",
    "N_BLOCKS",
    "OLD_RULE",
    "OLD_STATISTIC",
    "POINT_ALPHA",
    "STATISTIC",
    "WIDTH_SHARE",
    "Banding",
    "ProfileTest",
    "band_width",
    "block_residuals",
    "critical_count",
    "mean_profile",
    "point_banding",
    "profile_test",
    "rate_level",
    "seed_tests",
]

FRAME_VX = "vx_frames"
"""Name in a run's profile group of the per-frame mean ``v_x`` per bin ``(frames, bins)``."""
FRAME_COUNT = "count_frames"
"""Name of the per-frame particle counts per bin ``(frames, bins)``."""
FRAME_STRAIN = "frame_strain"
"""Name of the strain of each frame since the start of its rung."""
STATISTIC = "chi2_imposed_line"
"""Name of the statistic: chi-square of the block-mean profile about the imposed line."""
N_BLOCKS = 10
"""Blocks of consecutive frames (fewer if there are fewer frames)."""
MIN_BLOCKS = 6
"""Fewest blocks for a verdict: with ``B`` blocks the smallest p-value is ``2 / 2**B``."""
ALPHA = 0.05
"""Significance level of the test of one run at one rate."""
AMPLITUDE_SCALE = 1.5
"""The smallest banded deviation, ``AMPLITUDE_SCALE / sqrt(N)`` of ``rate * L_y``."""
BANDING_THRESHOLD = 0.2
"""Largest allowed deviation of the binned profile from the imposed line, in
units of the velocity difference across the box, before shear banding is flagged
by the old rule (:data:`OLD_RULE`: a results file without per-frame profiles)."""

WIDTH_SHARE = 0.8
"""Share of the velocity jump across the box whose sheared width :func:`band_width` gives."""

_MAX_EXACT = 12
"""Up to this many blocks every sign pattern is enumerated; beyond, a fixed sample."""
_N_RANDOM = 4096


@dataclass(frozen=True)
class ProfileTest:
    """The linearity test of one run at one rate.

    Attributes
    ----------
    statistic : float
        ``chi2`` of the block-mean profile about the imposed line (NaN without a
        verdict).
    dof : int
        Its degrees of freedom, the bins used minus one (the drift).
    p_value : float
        Sign-flip p-value (NaN with fewer than :data:`MIN_BLOCKS` blocks).
    alpha : float
        Significance level.
    n_blocks, n_frames : int
        Blocks and frames used (after the transient).
    amplitude : float
        Largest bin of the mean residual over ``rate * L_y``.
    floor : float
        The smallest banded amplitude, ``AMPLITUDE_SCALE / sqrt(N)`` (0 when ``N`` is
        not given).
    width : float
        :func:`band_width` of the time-averaged profile (NaN without frames).
    """

    statistic: float
    dof: int
    p_value: float
    alpha: float
    n_blocks: int
    n_frames: int
    amplitude: float = math.nan
    floor: float = 0.0
    width: float = math.nan

    @property
    def reduced(self) -> float:
        """``statistic / dof`` (NaN without degrees of freedom)."""
        return self.statistic / self.dof if self.dof > 0 else math.nan

    @property
    def decided(self) -> bool:
        """Whether there were enough blocks for a verdict."""
        return math.isfinite(self.p_value)

    @property
    def banded(self) -> bool:
        """``p_value < alpha`` and ``amplitude > floor`` (False without a verdict)."""
        return self.decided and self.p_value < self.alpha and self.amplitude > self.floor

    def to_dict(self) -> dict[str, Any]:
        """Plain types for JSON and HDF5 attributes."""
        return {"statistic": self.statistic, "dof": self.dof, "p_value": self.p_value,
                "alpha": self.alpha, "n_blocks": self.n_blocks, "n_frames": self.n_frames,
                "amplitude": self.amplitude, "floor": self.floor, "width": self.width,
                "banded": self.banded}


def block_residuals(y: ArrayLike, vx_frames: ArrayLike, count_frames: ArrayLike, rate: float,
                    n_blocks: int = N_BLOCKS) -> np.ndarray:
    """Residuals of the block-mean profiles from the imposed line, ``(blocks, bins used)``.

    Bins empty in some block are left out; each row has zero mean over its bins.
    """
    vx = np.atleast_2d(np.asarray(vx_frames, dtype=float))
    counts = np.atleast_2d(np.asarray(count_frames, dtype=float))
    if vx.shape != counts.shape:
        raise ValueError(f"vx_frames has shape {vx.shape} but count_frames {counts.shape}: "
                         "give the per-frame means and counts of the same bins")
    if n_blocks < 1:
        raise ValueError(f"n_blocks = {n_blocks} is below 1: give a positive number of blocks")
    sums = np.where(counts > 0, np.nan_to_num(vx) * counts, 0.0)
    parts = np.array_split(np.arange(vx.shape[0]), min(n_blocks, vx.shape[0]))
    block_sum = np.array([sums[p].sum(axis=0) for p in parts if p.size])
    block_count = np.array([counts[p].sum(axis=0) for p in parts if p.size])
    if block_sum.size == 0:
        return np.zeros((0, vx.shape[1]))
    used = np.all(block_count > 0, axis=0)
    means = block_sum[:, used] / block_count[:, used]
    resid = means - float(rate) * np.asarray(y, dtype=float)[used]
    return resid - resid.mean(axis=1, keepdims=True)


def mean_profile(vx_frames: ArrayLike, count_frames: ArrayLike) -> np.ndarray:
    """The count-weighted mean ``v_x`` per bin over the frames (NaN in a bin never occupied)."""
    vx = np.atleast_2d(np.asarray(vx_frames, dtype=float))
    counts = np.atleast_2d(np.asarray(count_frames, dtype=float))
    if vx.shape != counts.shape:
        raise ValueError(f"vx_frames has shape {vx.shape} but count_frames {counts.shape}: "
                         "give the per-frame means and counts of the same bins")
    total = counts.sum(axis=0)
    weighted = np.where(counts > 0, np.nan_to_num(vx) * counts, 0.0).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, weighted / total, np.nan)


def band_width(y: ArrayLike, vx: ArrayLike, rate: float, share: float = WIDTH_SHARE) -> float:
    """Fraction of the box, over ``share``, that carries ``share`` of the velocity jump.

    Parameters
    ----------
    y
        Bin centres from the bottom of the box (equal bins: ``L_y = 2 nbins y[0]``).
    vx
        Time-averaged ``v_x`` per bin (NaN bins are left out).
    rate
        Imposed shear rate; the jump across the box is ``rate * L_y``.
    share
        Share of the jump, ``0 < share <= 1`` (:data:`WIDTH_SHARE`).

    Returns
    -------
    float
        The increments of ``v_x`` between neighbouring bins (the last one to the
        periodic image of the first, ``v_x[0] + rate * L_y``) sum to the jump; taken
        steepest first, the intervals that reach ``share`` of it (the last one in
        part, in proportion to its increment) span the returned fraction of ``L_y``
        times ``share``: 1 for an evenly sheared box, ``1 / nbins`` when one interval
        carries it all.  NaN with fewer than two occupied bins or a zero rate.
    """
    if not 0.0 < share <= 1.0:
        raise ValueError(f"share = {share} is outside (0, 1]: give the share of the velocity "
                         f"jump, such as {WIDTH_SHARE}")
    y = np.asarray(y, dtype=float)
    vx = np.asarray(vx, dtype=float)
    if y.shape != vx.shape or y.ndim != 1:
        raise ValueError(f"y has shape {y.shape} but vx {vx.shape}: give one value per bin")
    length = 2.0 * y.size * float(y[0]) if y.size else 0.0
    jump = float(rate) * length
    used = np.isfinite(vx)
    if np.count_nonzero(used) < 2 or jump == 0.0 or not math.isfinite(jump):
        return math.nan
    yu, vu = y[used], vx[used]
    dy = np.diff(np.append(yu, yu[0] + length))
    dv = np.diff(np.append(vu, vu[0] + jump)) * math.copysign(1.0, jump)
    order = np.argsort(-dv / dy, kind="stable")
    dy, dv = dy[order], dv[order]
    target = share * abs(jump)
    reached = np.cumsum(dv)
    k = int(np.argmax(reached >= target * (1.0 - 1e-12)))  # where the share is reached
    part = min(max((target - (reached[k] - dv[k])) / dv[k], 0.0), 1.0)
    width = float(np.sum(dy[:k]) + dy[k] * part)
    return width / (share * length)


def _chi2(signs: np.ndarray, resid: np.ndarray) -> np.ndarray:
    """``chi2`` for each row of ``signs`` applied to the block residuals."""
    n = resid.shape[0]
    mean = signs @ resid / n
    sumsq = np.sum(resid**2, axis=0)  # unchanged by a flip of signs
    var = (sumsq - n * mean**2) / (n - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(var > 0, n * mean**2 / var, np.where(mean**2 > 0, np.inf, 0.0))
    return np.sum(terms, axis=1)


def _signs(n: int) -> np.ndarray:
    """Every sign pattern of ``n`` blocks (a fixed sample beyond :data:`_MAX_EXACT`)."""
    if n <= _MAX_EXACT:
        return np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    rng = np.random.default_rng(n)
    return np.vstack([np.ones(n), rng.choice((1.0, -1.0), size=(_N_RANDOM - 1, n))])


def profile_test(y: ArrayLike, vx_frames: ArrayLike, count_frames: ArrayLike, rate: float, *,
                 n_atoms: int | None = None, frame_strain: ArrayLike | None = None,
                 transient_strain: float = 0.0, n_blocks: int = N_BLOCKS,
                 alpha: float = ALPHA) -> ProfileTest:
    """Test the per-frame profiles of one rate for linearity with the imposed slope.

    Parameters
    ----------
    y
        Bin centres from the bottom of the box (equal bins: ``L_y = 2 nbins y[0]``).
    vx_frames, count_frames
        Per-frame mean ``v_x`` and particle count per bin, ``(frames, bins)``.
    rate
        Imposed shear rate.
    n_atoms
        Particles in the box ``N``, for the amplitude floor (none without it).
    frame_strain, transient_strain
        Strain of each frame since the start of the rung; frames below
        ``transient_strain`` are dropped (all kept without ``frame_strain``).
    n_blocks
        Blocks of consecutive frames (:data:`N_BLOCKS`).
    alpha
        Significance level, ``0 < alpha < 1`` (:data:`ALPHA`).
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha = {alpha} is outside (0, 1): give a significance level "
                         "such as 0.05")
    vx = np.atleast_2d(np.asarray(vx_frames, dtype=float))
    counts = np.atleast_2d(np.asarray(count_frames, dtype=float))
    if frame_strain is not None:
        keep = np.asarray(frame_strain, dtype=float) >= transient_strain
        vx, counts = vx[keep], counts[keep]
    resid = block_residuals(y, vx, counts, rate, n_blocks)
    n, bins = resid.shape
    dof = max(bins - 1, 0)
    floor = AMPLITUDE_SCALE / math.sqrt(n_atoms) if n_atoms else 0.0
    width = band_width(y, mean_profile(vx, counts), rate) if vx.shape[0] else math.nan
    if n < MIN_BLOCKS or dof == 0:
        return ProfileTest(math.nan, dof, math.nan, alpha, n, vx.shape[0], floor=floor,
                           width=width)
    chi2 = _chi2(_signs(n), resid)
    observed = float(chi2[0])  # the first pattern keeps every sign
    p_value = float(np.mean(chi2 >= observed * (1.0 - 1e-12)))
    y = np.asarray(y, dtype=float)
    span = abs(float(rate)) * 2.0 * y.size * float(y[0])
    amplitude = float(np.max(np.abs(resid.mean(axis=0))) / span) if span > 0 else math.nan
    return ProfileTest(observed, dof, p_value, alpha, n, vx.shape[0], amplitude, floor, width)


# ------------------------------------------------------------------ a point

POINT_ALPHA = 0.05
"""Largest probability that a homogeneous point bands at some rate by chance."""
NULL_RATE = ALPHA
"""Probability that one seed of a homogeneous flow bands at one rate in a box up to
L = 20: ``ALPHA``, above the rate measured by ``benchmarks/bench_banding.py`` (0 of 264
seed-rates of phi = 0.8, eps = 0.01 at L = 6, 10 and 20; below 0.012 at 95 %
confidence).  The base of the null rate of every box
(:func:`wetgran.analyse.banding_calibration.null_rate_at`)."""
BINOMIAL_RULE = "binomial"
"""Rule of the per-seed test and the binomial count."""
OLD_RULE = (f"old: max_deviation > {BANDING_THRESHOLD:g} of rate*L_y in any seed "
            "(no per-frame profiles stored)")
"""Rule of a results file without per-frame profiles."""
NO_PROFILES_RULE = "none: no velocity profiles stored"
"""Rule of runs without profiles (``--dump-frames 0``): nothing is tested."""
OLD_STATISTIC = "max_deviation"
"""Statistic of :data:`OLD_RULE`."""


def rate_level(point_alpha: float, n_rates: int) -> float:
    """The level of the count at one rate, ``point_alpha / n_rates`` (the union bound over
    the rates; ``point_alpha`` for an empty ladder)."""
    return point_alpha / n_rates if n_rates else point_alpha


def critical_count(n: int, null_rate: float, level: float) -> int | None:
    """Fewest banded seeds out of ``n`` with ``P(X >= k | n, null_rate) <= level``, or None."""
    for k in range(1, n + 1):
        if float(binom.sf(k - 1, n, null_rate)) <= level:
            return k
    return None


def _rate_index(rates: Sequence[float], key: str, prof: Mapping[str, Any]) -> int:
    """The ladder index of a stored profile group: the rate closest to its ``rate``; else
    the number its name ends with (``"03"``), else the slowest rate."""
    if "rate" in prof:
        return int(np.argmin(np.abs(np.asarray(rates, dtype=float) - float(prof["rate"]))))
    digits = str(key)[len(str(key).rstrip("0123456789")):]
    return int(digits) if digits and int(digits) < len(rates) else len(rates) - 1


def seed_tests(data: Mapping[str, Any], rates: Sequence[float], transient_strain: float,
               alpha: float = ALPHA) -> list[ProfileTest | None] | None:
    """The test of one stored run at each rate (None where a rate has no profile).

    Returns None when the run stored profiles without per-frame data (an older file).
    """
    out: list[ProfileTest | None] = [None] * len(rates)
    for key, prof in (data.get("profile") or {}).items():
        if FRAME_VX not in prof:
            return None
        out[_rate_index(rates, key, prof)] = profile_test(
            prof["y"], prof[FRAME_VX], prof[FRAME_COUNT], float(prof["rate"]),
            n_atoms=int(data["n_atoms"]) if "n_atoms" in data else None,
            frame_strain=prof[FRAME_STRAIN], transient_strain=transient_strain, alpha=alpha)
    return out


@dataclass(frozen=True, eq=False)
class Banding:
    """The banding verdict of a state point (the ``banding`` group / JSON object).

    Attributes
    ----------
    rates : tuple of float
        The ladder.
    seeds : tuple of int
        The seeds, the rows of the per-seed arrays.
    seed_statistic, seed_p_value : ndarray
        ``(seeds, rates)``: the statistic (:attr:`statistic`) and its p-value (NaN
        where not tested, and for :data:`OLD_RULE`).
    seed_banded : ndarray of bool
        ``(seeds, rates)``: the verdict of each seed at each rate.
    seeds_tested : tuple of int
        Per rate, the seeds with a verdict.
    critical : tuple of int or None
        Per rate, the banded seeds that make the point band.
    statistic : str
        :data:`wetgran.analyse.banding.STATISTIC`, or :data:`OLD_STATISTIC`.
    alpha : float
        Level of the per-seed test (NaN for the old rule).
    null_rate : float
        Probability that a seed of a homogeneous flow bands at a rate (NaN for the
        old rule).
    point_alpha : float
        Bound of the point's false-positive rate over its rates.
    rule : str
        :data:`BINOMIAL_RULE`, :data:`OLD_RULE` or :data:`NO_PROFILES_RULE`.
    seed_amplitude : ndarray or None
        ``(seeds, rates)``: the largest bin of the mean residual over ``rate * L_y``
        (None for the old rule).
    seed_width : ndarray or None
        ``(seeds, rates)``: the width of the sheared region, :func:`band_width` of the
        time-averaged profile (NaN where not measured; None for the old rule and for
        a file stored before it existed).
    width_share : float
        The share of the velocity jump of :attr:`seed_width` (:data:`WIDTH_SHARE`).
    """

    rates: tuple[float, ...]
    seeds: tuple[int, ...]
    seed_statistic: np.ndarray
    seed_p_value: np.ndarray
    seed_banded: np.ndarray
    seeds_tested: tuple[int, ...]
    critical: tuple[int | None, ...]
    statistic: str = STATISTIC
    alpha: float = ALPHA
    null_rate: float = NULL_RATE
    point_alpha: float = POINT_ALPHA
    rule: str = BINOMIAL_RULE
    seed_amplitude: np.ndarray | None = None
    seed_width: np.ndarray | None = None
    width_share: float = WIDTH_SHARE

    @property
    def width(self) -> tuple[float, ...]:
        """Per rate, the mean of :attr:`seed_width` over the seeds measured (NaN where
        none is, and at every rate without :attr:`seed_width`)."""
        return self._width_stats()[0]

    @property
    def width_err(self) -> tuple[float, ...]:
        """Per rate, the standard error of :attr:`width` over the seeds (NaN below two)."""
        return self._width_stats()[1]

    def _width_stats(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        if self.seed_width is None:
            nan = (math.nan,) * len(self.rates)
            return nan, nan
        means, errs = [], []
        for column in np.asarray(self.seed_width, dtype=float).reshape(-1, len(self.rates)).T:
            v = column[np.isfinite(column)]
            means.append(float(np.mean(v)) if v.size else math.nan)
            errs.append(float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1
                        else math.nan)
        return tuple(means), tuple(errs)

    @property
    def seeds_banded(self) -> tuple[int, ...]:
        """Per rate, the seeds that band."""
        return tuple(int(v) for v in np.sum(self.seed_banded, axis=0, dtype=int))

    @property
    def banded_at(self) -> tuple[bool, ...]:
        """Per rate, whether the point bands."""
        return tuple(c is not None and k >= c
                     for k, c in zip(self.seeds_banded, self.critical, strict=True))

    @property
    def banded(self) -> bool:
        """Whether the point bands at some rate."""
        return any(self.banded_at)

    @property
    def undecided_rates(self) -> tuple[float, ...]:
        """Rates at which some seed bands but too few seeds were tested for the rule to
        decide (no :attr:`critical` count)."""
        return tuple(r for r, k, c in zip(self.rates, self.seeds_banded, self.critical,
                                          strict=True) if c is None and k > 0)

    @property
    def unresolved_rates(self) -> tuple[float, ...]:
        """Rates at which the point does not band, though as many seeds band as would
        make it band at the base null rate :data:`NULL_RATE`: the box's own null rate
        (:attr:`null_rate`, measured at its size) is too large for that count.  Empty
        where the null rate is the base one."""
        if not math.isfinite(self.null_rate) or self.null_rate <= NULL_RATE:
            return ()
        level = rate_level(self.point_alpha, len(self.rates))
        out = []
        for r, k, n, at in zip(self.rates, self.seeds_banded, self.seeds_tested,
                               self.banded_at, strict=True):
            base = critical_count(n, NULL_RATE, level)
            if not at and base is not None and k >= base:
                out.append(r)
        return tuple(out)

    @property
    def onset_rate(self) -> float | None:
        """The highest rate at which the point bands, None when none."""
        rates = [r for r, b in zip(self.rates, self.banded_at, strict=True) if b]
        return max(rates) if rates else None

    def to_json(self) -> dict[str, Any]:
        """The ``banding`` object of a measurement's JSON (NaN as null)."""
        def nums(a: np.ndarray) -> list[list[float | None]]:
            return [[float(v) if math.isfinite(v) else None for v in row] for row in a]

        return {"statistic": self.statistic,
                "alpha": self.alpha if math.isfinite(self.alpha) else None,
                "null_rate": self.null_rate if math.isfinite(self.null_rate) else None,
                "point_alpha": self.point_alpha, "rule": self.rule,
                "onset_rate": self.onset_rate, "rates": list(self.rates),
                "seeds": list(self.seeds), "seeds_banded": list(self.seeds_banded),
                "seeds_tested": list(self.seeds_tested), "critical_count": list(self.critical),
                "banded_at": list(self.banded_at),
                "undecided_rates": list(self.undecided_rates),
                "seed_statistic": nums(self.seed_statistic),
                "seed_p_value": nums(self.seed_p_value),
                "seed_banded": [[bool(v) for v in row] for row in self.seed_banded],
                **({"seed_amplitude": nums(self.seed_amplitude)}
                   if self.seed_amplitude is not None else {}),
                **({"width_share": self.width_share, "width": nums([self.width])[0],
                    "width_err": nums([self.width_err])[0],
                    "seed_width": nums(self.seed_width)}
                   if self.seed_width is not None else {})}

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> Banding:
        """Build from :meth:`to_json` (null read as NaN)."""
        def arr(rows: Any, n_rates: int) -> np.ndarray:
            a = np.array([[math.nan if v is None else float(v) for v in row] for row in rows],
                         dtype=float)
            return a.reshape(-1, n_rates)

        rates = tuple(float(r) for r in obj["rates"])
        return cls(rates=rates, seeds=tuple(int(s) for s in obj["seeds"]),
                   seed_statistic=arr(obj["seed_statistic"], len(rates)),
                   seed_p_value=arr(obj["seed_p_value"], len(rates)),
                   seed_banded=np.array(obj["seed_banded"], dtype=bool).reshape(-1, len(rates)),
                   seeds_tested=tuple(int(v) for v in obj["seeds_tested"]),
                   critical=tuple(None if c is None else int(c) for c in obj["critical_count"]),
                   statistic=str(obj["statistic"]),
                   alpha=math.nan if obj.get("alpha") is None else float(obj["alpha"]),
                   null_rate=(math.nan if obj.get("null_rate") is None
                              else float(obj["null_rate"])),
                   point_alpha=float(obj["point_alpha"]), rule=str(obj["rule"]),
                   seed_amplitude=(arr(obj["seed_amplitude"], len(rates))
                                   if "seed_amplitude" in obj else None),
                   seed_width=(arr(obj["seed_width"], len(rates))
                               if obj.get("seed_width") is not None else None),
                   width_share=float(obj.get("width_share") or WIDTH_SHARE))

    def to_tree(self) -> dict[str, Any]:
        """Layout of ``/measurements/<key>/banding`` (None as NaN, counts as a float array)."""
        onset = self.onset_rate
        return {"statistic": self.statistic, "alpha": self.alpha, "null_rate": self.null_rate,
                "point_alpha": self.point_alpha, "rule": self.rule,
                "onset_rate": math.nan if onset is None else onset,
                "rates": np.array(self.rates, dtype=float),
                "seeds": np.array(self.seeds, dtype=np.int64),
                "seeds_banded": np.array(self.seeds_banded, dtype=np.int64),
                "seeds_tested": np.array(self.seeds_tested, dtype=np.int64),
                "critical_count": np.array([math.nan if c is None else c
                                            for c in self.critical], dtype=float),
                "seed_statistic": self.seed_statistic, "seed_p_value": self.seed_p_value,
                "seed_banded": self.seed_banded.astype(np.int8),
                **({"seed_amplitude": self.seed_amplitude}
                   if self.seed_amplitude is not None else {}),
                **({"width_share": self.width_share,
                    "width": np.array(self.width, dtype=float),
                    "width_err": np.array(self.width_err, dtype=float),
                    "seed_width": self.seed_width}
                   if self.seed_width is not None else {})}

    @classmethod
    def from_tree(cls, tree: Mapping[str, Any]) -> Banding:
        """Build from the group of :meth:`to_tree` as read by :func:`~wetgran.storage.read_tree`."""
        rates = tuple(float(r) for r in np.atleast_1d(tree["rates"]))
        shape = (-1, len(rates))
        return cls(rates=rates, seeds=tuple(int(s) for s in np.atleast_1d(tree["seeds"])),
                   seed_statistic=np.asarray(tree["seed_statistic"], dtype=float).reshape(shape),
                   seed_p_value=np.asarray(tree["seed_p_value"], dtype=float).reshape(shape),
                   seed_banded=np.asarray(tree["seed_banded"]).astype(bool).reshape(shape),
                   seeds_tested=tuple(int(v) for v in np.atleast_1d(tree["seeds_tested"])),
                   critical=tuple(None if not math.isfinite(c) else int(c)
                                  for c in np.atleast_1d(tree["critical_count"])),
                   statistic=str(tree["statistic"]), alpha=float(tree["alpha"]),
                   null_rate=float(tree["null_rate"]),
                   point_alpha=float(tree["point_alpha"]), rule=str(tree["rule"]),
                   seed_amplitude=(np.asarray(tree["seed_amplitude"], dtype=float)
                                   .reshape(shape) if "seed_amplitude" in tree else None),
                   seed_width=(np.asarray(tree["seed_width"], dtype=float).reshape(shape)
                               if "seed_width" in tree else None),
                   width_share=float(tree.get("width_share", WIDTH_SHARE)))


def point_banding(rates: Sequence[float], seeds: Sequence[int],
                  stored: Sequence[Mapping[str, Any]], transient_strain: float, *,
                  alpha: float = ALPHA, null_rate: float = NULL_RATE,
                  point_alpha: float = POINT_ALPHA) -> Banding:
    """The banding verdict of a point from the stored data of its runs (module docstring).

    Parameters
    ----------
    rates
        The ladder.
    seeds, stored
        The seeds and the stored data of their finished runs (``data["profile"]``).
    transient_strain
        Strain dropped at the start of each rung.
    alpha, null_rate, point_alpha
        Level of the per-seed test, the probability that a seed of a homogeneous flow
        bands at a rate (that of the box,
        :func:`wetgran.analyse.banding_calibration.null_rate_at`; 1 when no count
        decides), and the bound of the point's false-positive rate.
    """
    if not 0.0 < point_alpha < 1.0:
        raise ValueError(f"point_alpha = {point_alpha} is outside (0, 1): give a "
                         "probability such as 0.05")
    if not 0.0 < null_rate <= 1.0:
        raise ValueError(f"null_rate = {null_rate} is outside (0, 1]: give a probability "
                         "such as 0.05 (1: no count of banded seeds decides)")
    n_rates, n_seeds = len(rates), len(stored)
    tests = [seed_tests(s, rates, transient_strain, alpha) for s in stored]
    stat = np.full((n_seeds, n_rates), np.nan)
    p_value = np.full((n_seeds, n_rates), np.nan)
    banded = np.zeros((n_seeds, n_rates), dtype=bool)
    profiled = any(s.get("profile") for s in stored)
    if profiled and any(t is None for t in tests):  # an older file: the old rule
        for i, s in enumerate(stored):
            for key, prof in (s.get("profile") or {}).items():
                j = _rate_index(rates, key, prof)
                stat[i, j] = max(float(prof.get("max_deviation", math.nan)),
                                 np.nan_to_num(stat[i, j]))
                banded[i, j] |= bool(prof["banded"])
        tested = np.sum(np.isfinite(stat), axis=0)
        return Banding(tuple(float(r) for r in rates), tuple(int(s) for s in seeds), stat,
                       p_value, banded, tuple(int(v) for v in tested), (1,) * n_rates,
                       statistic=OLD_STATISTIC, alpha=math.nan, null_rate=math.nan,
                       point_alpha=point_alpha,
                       rule=OLD_RULE)
    amplitude = np.full((n_seeds, n_rates), np.nan)
    width = np.full((n_seeds, n_rates), np.nan)
    for i, per_seed in enumerate(tests):
        for j, t in enumerate(per_seed or ()):
            if t is not None:
                width[i, j] = t.width
            if t is not None and t.decided:
                stat[i, j], p_value[i, j], banded[i, j] = t.statistic, t.p_value, t.banded
                amplitude[i, j] = t.amplitude
    tested = tuple(int(v) for v in np.sum(np.isfinite(p_value), axis=0))
    level = rate_level(point_alpha, n_rates)
    critical = tuple(critical_count(n, null_rate, level) for n in tested)
    return Banding(tuple(float(r) for r in rates), tuple(int(s) for s in seeds), stat,
                   p_value, banded, tested, critical,
                   alpha=alpha, null_rate=null_rate, point_alpha=point_alpha,
                   rule=BINOMIAL_RULE if profiled else NO_PROFILES_RULE,
                   seed_amplitude=amplitude, seed_width=width)
