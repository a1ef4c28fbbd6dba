"""Shear banding of one run at one rate, tested against the profile's own noise.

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
sign-flip test alone finds it significant more often than ``alpha`` (a fifth to a
third of the seed-rates of phi = 0.8 at L = 10 and 20, ``benchmarks/bench_banding.py``).
Its amplitude falls with the number of particles as ``1 / sqrt(N)`` (the median of
the largest bin of the mean residual is about ``0.5 / sqrt(N)`` of ``rate * L_y``, the
largest of 114 seed-rates ``1.0 / sqrt(N)``).  So a run **bands at a rate** when both

- ``p < alpha`` (:data:`ALPHA`): the deviation is not sampling noise, and
- the largest bin of the mean residual exceeds ``AMPLITUDE_SCALE / sqrt(N)`` of
  ``rate * L_y`` (:data:`AMPLITUDE_SCALE`): it is larger than the slow fluctuation
  of a homogeneous flow of that size (0.15 at L = 10, 0.075 at L = 20; a band moves
  parts of the box as blocks, 0.2-0.6).

The slope is not fitted: a band that sits at the periodic boundary leaves a flat
profile inside the box, which a free straight line would fit.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "ALPHA",
    "AMPLITUDE_SCALE",
    "FRAME_COUNT",
    "FRAME_STRAIN",
    "FRAME_VX",
    "MIN_BLOCKS",
    "N_BLOCKS",
    "STATISTIC",
    "ProfileTest",
    "block_residuals",
    "profile_test",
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
    """

    statistic: float
    dof: int
    p_value: float
    alpha: float
    n_blocks: int
    n_frames: int
    amplitude: float = math.nan
    floor: float = 0.0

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
                "amplitude": self.amplitude, "floor": self.floor, "banded": self.banded}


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
    if n < MIN_BLOCKS or dof == 0:
        return ProfileTest(math.nan, dof, math.nan, alpha, n, vx.shape[0], floor=floor)
    chi2 = _chi2(_signs(n), resid)
    observed = float(chi2[0])  # the first pattern keeps every sign
    p_value = float(np.mean(chi2 >= observed * (1.0 - 1e-12)))
    y = np.asarray(y, dtype=float)
    span = abs(float(rate)) * 2.0 * y.size * float(y[0])
    amplitude = float(np.max(np.abs(resid.mean(axis=0))) / span) if span > 0 else math.nan
    return ProfileTest(observed, dof, p_value, alpha, n, vx.shape[0], amplitude, floor)
