"""Statistics of stationary time series.

One point of a shear-rate ladder is a long time series of, e.g., the stress components
``Sxx``, ``Syy``, ``Sxy``, the granular temperature ``T_G`` and the number of capillary
bridges per particle, recorded at a constant sample spacing ``dt``.  Its value at that
shear rate is the time average over the *dynamic stationary state* (paper, Fig. 2), so
this module provides

* :func:`detect_transient` -- where the stationary part begins (MSER-m rule),
* :func:`block_average` -- mean and correlation-aware standard error
  (Flyvbjerg--Petersen blocking with the Wolff/Lee optimal-block criterion),
* :func:`integrated_autocorrelation_time` -- Sokal's automatically windowed estimator,
* :class:`StationaryAverages` -- the three applied to a set of series sharing one window.

Conventions
-----------
Throughout, the integrated autocorrelation time is the *statistical inefficiency*

.. math:: \\tau_{\\mathrm{int}} = 1 + 2 \\sum_{t \\ge 1} \\rho(t),

in units of samples, so that the variance of the mean of ``N`` correlated samples is
:math:`\\sigma^2 \\tau_{\\mathrm{int}} / N` and :math:`N_{\\mathrm{eff}} = N/\\tau_{\\mathrm{int}}`.
For an AR(1) process with lag-one coefficient ``a``, :math:`\\tau_{\\mathrm{int}} = (1+a)/(1-a)`.
The blocking error is the primary uncertainty; ``tau_int`` is reported alongside it and
follows the same convention, so ``error**2 ~ var(x) * tau_int / N``.

References
----------
- K. P. White, "An effective truncation heuristic for bias reduction in
  simulation output", Simulation 69, 323 (1997); MSER-5: White, Cobb & Spratt,
  Proc. Winter Simulation Conference (2000).
- H. Flyvbjerg and H. G. Petersen, "Error estimates on averages of correlated
  data", J. Chem. Phys. 91, 461 (1989).
- U. Wolff, "Monte Carlo errors with less errors", Comput. Phys. Commun.
  156, 143 (2004), Eq. 47.
- R. M. Lee, G. J. Conduit, N. Nemec, P. Lopez Rios and N. D. Drummond,
  Phys. Rev. E 83, 066706 (2011), Eq. 14.
- A. D. Sokal, "Monte Carlo methods in statistical mechanics: foundations
  and new algorithms", in Functional Integration (Springer, 1997), Sec. 3.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "MIN_SAMPLES",
    "STRESS_KEYS",
    "BlockAverage",
    "SeriesStatistics",
    "StationaryAverages",
    "StationaryResult",
    "block_average",
    "detect_transient",
    "integrated_autocorrelation_time",
]

MIN_SAMPLES: int = 32
"""Shortest series (in samples) accepted by the functions of this module."""

STRESS_KEYS: tuple[str, ...] = ("Sxx", "Syy", "Sxy")
"""Series names that define the common stationary window by default."""


def _as_series(
    x: ArrayLike, name: str = "x", min_samples: int = MIN_SAMPLES
) -> NDArray[np.float64]:
    """Validate a time series and return it as a 1-D float array.

    Raises
    ------
    ValueError
        If ``x`` is not one-dimensional, has fewer than ``min_samples`` samples or
        contains NaN or infinite values.  The message names ``name``.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if arr.size < min_samples:
        raise ValueError(
            f"{name} is too short: {arr.size} samples, at least {min_samples} are required"
        )
    if not np.all(np.isfinite(arr)):
        n_bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ValueError(f"{name} contains {n_bad} NaN or infinite value(s)")
    return arr


def detect_transient(
    x: ArrayLike, *, batch_size: int = 5, max_fraction: float = 0.5
) -> int:
    """Index at which the stationary part of a time series begins (MSER-m rule).

    The marginal standard error rule (White 1997) chooses the truncation point ``d`` that
    minimises the squared standard error of the mean of the retained data,

    .. math:: \\mathrm{MSER}(d) = \\frac{1}{(n-d)^2} \\sum_{j=d}^{n-1} (y_j - \\bar y_d)^2,

    which balances the bias of keeping transient data against the variance of
    discarding stationary data.  Following MSER-5, the rule is applied to the means
    ``y`` of non-overlapping batches of ``batch_size`` samples (a trailing incomplete
    batch is ignored), which smooths the statistic; ``batch_size=1`` gives plain MSER.

    Parameters
    ----------
    x : array_like
        1-D time series, at least :data:`MIN_SAMPLES` samples.
    batch_size : int, optional
        Number of samples per batch (default 5, i.e. MSER-5).
    max_fraction : float, optional
        Largest fraction of the series that may be discarded, ``0 <= max_fraction < 1``
        (default 0.5, the usual MSER restriction to the first half).  In addition, at
        least :data:`MIN_SAMPLES` samples are always kept.

    Returns
    -------
    int
        Index of the first stationary sample, a multiple of ``batch_size``.

    Raises
    ------
    ValueError
        If ``x`` is not 1-D, shorter than :data:`MIN_SAMPLES` or not finite, or if
        ``batch_size``/``max_fraction`` are out of range.
    """
    arr = _as_series(x, "x")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if not 0.0 <= max_fraction < 1.0:
        raise ValueError(f"max_fraction must satisfy 0 <= max_fraction < 1, got {max_fraction}")
    n_batches = arr.size // batch_size
    y = arr[: n_batches * batch_size].reshape(n_batches, batch_size).mean(axis=1)
    max_start = min(int(max_fraction * arr.size), arr.size - MIN_SAMPLES)
    d_max = min(max_start // batch_size, n_batches - 2)
    if d_max <= 0:
        return 0
    y = y - y.mean()  # improves the conditioning of the running sums
    # tail sums over y[d:] for every d via reversed cumulative sums
    s1 = np.cumsum(y[::-1])[::-1]
    s2 = np.cumsum((y * y)[::-1])[::-1]
    n_tail = n_batches - np.arange(n_batches, dtype=float)
    ssd = np.maximum(s2 - s1 * s1 / n_tail, 0.0)
    mser = ssd[: d_max + 1] / n_tail[: d_max + 1] ** 2
    return int(np.argmin(mser)) * batch_size


def integrated_autocorrelation_time(x: ArrayLike, *, c: float = 5.0) -> float:
    """Integrated autocorrelation time with Sokal's automatic windowing.

    The normalised autocorrelation function :math:`\\rho(t)` is estimated with the
    FFT (biased estimator, normalised by ``N``), and

    .. math:: \\hat\\tau(M) = 1 + 2 \\sum_{t=1}^{M} \\hat\\rho(t)

    is evaluated at the smallest window ``M`` with ``M >= c * tau(M)`` (Sokal 1997).
    ``c = 5`` is appropriate for roughly exponential decay; the relative statistical
    error is about ``sqrt(2 (2M + 1) / N)``.  If no window satisfies the condition the
    series is too short for a reliable estimate and ``tau(N - 1)`` is returned.

    Parameters
    ----------
    x : array_like
        1-D time series, at least :data:`MIN_SAMPLES` samples.
    c : float, optional
        Window factor (default 5).

    Returns
    -------
    float
        :math:`\\tau_{\\mathrm{int}}` in units of samples (1 for uncorrelated data; a
        constant series is treated as uncorrelated).

    Raises
    ------
    ValueError
        If ``x`` is invalid or ``c <= 0``.
    """
    arr = _as_series(x, "x")
    if c <= 0:
        raise ValueError(f"c must be positive, got {c}")
    dev = arr - arr.mean()
    n = dev.size
    n_fft = 1 << int(2 * n - 1).bit_length()
    spectrum = np.fft.rfft(dev, n=n_fft)
    acov = np.fft.irfft(spectrum * np.conj(spectrum), n=n_fft)[:n]
    if acov[0] <= 0.0:
        return 1.0
    rho = acov / acov[0]
    taus = 2.0 * np.cumsum(rho) - 1.0
    windows = np.arange(n)
    ok = windows >= c * taus
    m = int(np.argmax(ok)) if np.any(ok) else n - 1
    return float(taus[m])


@dataclass(frozen=True)
class BlockAverage:
    """Mean of a correlated series with its blocking standard error.

    Attributes
    ----------
    mean : float
        Sample mean of the series.
    error : float
        Standard error of the mean at the chosen blocking level.
    error_err : float
        Statistical uncertainty of ``error``, ``error / sqrt(2 (n_blocks - 1))``.
    block_size : int
        Samples per block at the chosen level (a power of two).
    n_blocks : int
        Number of blocks at the chosen level.
    n_samples : int
        Length of the series.
    variance : float
        Sample variance of the series (``ddof=1``).
    converged : bool
        Whether the optimal-block criterion was met (see :func:`block_average`).
    """

    mean: float
    error: float
    error_err: float
    block_size: int
    n_blocks: int
    n_samples: int
    variance: float
    converged: bool

    @property
    def statistical_inefficiency(self) -> float:
        """Blocking estimate of ``tau_int`` (samples), ``N error**2 / variance``."""
        if self.variance <= 0.0:
            return 1.0
        return self.n_samples * self.error**2 / self.variance

    @property
    def n_eff(self) -> float:
        """Effective number of uncorrelated samples, ``N / statistical_inefficiency``."""
        return self.n_samples / self.statistical_inefficiency


def block_average(x: ArrayLike, *, min_blocks: int = 16) -> BlockAverage:
    """Mean and correlation-aware standard error by Flyvbjerg--Petersen blocking.

    The series is repeatedly coarse-grained by averaging neighbouring pairs (an odd
    last sample is dropped; Flyvbjerg and Petersen 1989).  At level ``k`` (block size
    ``B = 2**k``, ``n_k`` blocks) the standard error estimate is
    ``SE_k = std(y_k, ddof=1) / sqrt(n_k)``; it grows with ``B`` until the blocks are
    uncorrelated and then plateaus.

    Plateau criterion: the chosen level is the smallest ``B`` with

    .. math:: B^3 > 2 N \\left(SE_B / SE_1\\right)^4,

    the optimal block size ``B_opt^3 = 2 N tau_int^2`` of Wolff (2004) and Lee et al. (2011)
    (as in ``pyblock``), which balances the bias ``O(tau/B)`` of too small blocks
    against the noise ``O(sqrt(B/N))`` of too few blocks.  Only levels with at least
    ``min_blocks`` blocks are considered.  If none satisfies the criterion the series
    is too short compared with its correlation time; the level with the largest
    ``SE_B`` is returned (a lower bound of the true error) and ``converged`` is False.

    Parameters
    ----------
    x : array_like
        1-D time series, at least :data:`MIN_SAMPLES` samples, no NaN.
    min_blocks : int, optional
        Smallest admissible number of blocks (default 16, ``2 <= min_blocks <= N``).

    Returns
    -------
    BlockAverage

    Raises
    ------
    ValueError
        If ``x`` is not 1-D, too short or not finite, or ``min_blocks`` is out of range.
    """
    arr = _as_series(x, "x")
    n = arr.size
    if not 2 <= min_blocks <= n:
        raise ValueError(
            f"min_blocks must satisfy 2 <= min_blocks <= len(x) = {n}, got {min_blocks}"
        )
    y = arr
    errors: list[float] = []
    counts: list[int] = []
    while y.size >= min_blocks:
        errors.append(float(np.std(y, ddof=1) / np.sqrt(y.size)))
        counts.append(y.size)
        half = y.size // 2
        y = 0.5 * (y[: 2 * half : 2] + y[1 : 2 * half : 2])
    se = np.asarray(errors)
    block_sizes = 2.0 ** np.arange(se.size)
    if se[0] > 0.0:
        ok = block_sizes**3 > 2.0 * n * (se / se[0]) ** 4
    else:  # constant series: every level is exact
        ok = np.ones(se.size, dtype=bool)
    converged = bool(np.any(ok))
    level = int(np.argmax(ok)) if converged else int(np.argmax(se))
    return BlockAverage(
        mean=float(arr.mean()),
        error=float(se[level]),
        error_err=float(se[level] / np.sqrt(2.0 * (counts[level] - 1))),
        block_size=int(block_sizes[level]),
        n_blocks=counts[level],
        n_samples=n,
        variance=float(np.var(arr, ddof=1)),
        converged=converged,
    )


@dataclass(frozen=True)
class SeriesStatistics:
    """Stationary statistics of one named series.

    Attributes
    ----------
    mean, error : float
        Time average and its blocking standard error (:func:`block_average`).
    tau_int : float
        Sokal integrated autocorrelation time in *time units* (samples times ``dt``).
    n_eff : float
        Effective number of uncorrelated samples, ``n_samples * dt / tau_int``.
    block_size : int
        Block size (samples) chosen by the blocking analysis.
    converged : bool
        Whether the blocking plateau criterion was met.
    start_index : int
        Start of the stationary part detected on this series alone.
    """

    mean: float
    error: float
    tau_int: float
    n_eff: float
    block_size: int
    converged: bool
    start_index: int


@dataclass(frozen=True)
class StationaryResult:
    """Results of :meth:`StationaryAverages.run`.

    Attributes
    ----------
    stats : Mapping[str, SeriesStatistics]
        Per-series statistics (read-only mapping, insertion order of the input).
    start_index : int
        First sample of the common stationary window.
    n_samples : int
        Number of samples in the window.
    dt : float
        Sample spacing.
    """

    stats: Mapping[str, SeriesStatistics]
    start_index: int
    n_samples: int
    dt: float

    def __getitem__(self, name: str) -> SeriesStatistics:
        return self.stats[name]

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the analysed series."""
        return tuple(self.stats)

    @property
    def t_start(self) -> float:
        """Time of the first stationary sample, ``start_index * dt``."""
        return self.start_index * self.dt

    def to_dict(self) -> dict[str, float | int | bool]:
        """Flat dictionary of plain Python scalars, for JSON or HDF5 attributes.

        Keys are ``start_index``, ``n_samples``, ``dt``, ``t_start`` and, per series
        ``name``: ``{name}_mean``, ``{name}_err``, ``{name}_tau``, ``{name}_n_eff``,
        ``{name}_block_size``, ``{name}_converged``.
        """
        out: dict[str, float | int | bool] = {
            "start_index": int(self.start_index),
            "n_samples": int(self.n_samples),
            "dt": float(self.dt),
            "t_start": float(self.t_start),
        }
        for name, st in self.stats.items():
            out[f"{name}_mean"] = float(st.mean)
            out[f"{name}_err"] = float(st.error)
            out[f"{name}_tau"] = float(st.tau_int)
            out[f"{name}_n_eff"] = float(st.n_eff)
            out[f"{name}_block_size"] = int(st.block_size)
            out[f"{name}_converged"] = bool(st.converged)
        return out


class StationaryAverages:
    """Stationary averages of several time series of one shear rate.

    Modelled on MDAnalysis' ``AnalysisBase``: configure in the constructor, call
    :meth:`run`, read :attr:`results`.  :meth:`run` detects the transient of each series
    with :func:`detect_transient`; the common window starts at the *latest* start index
    over the ``transient_keys`` series, so that all series (including e.g. ``T_G``) are
    averaged over the same stationary window.  Each series is then block averaged
    (:func:`block_average`, primary error) and its Sokal ``tau_int`` is reported.

    Parameters
    ----------
    series : Mapping[str, array_like]
        Name -> 1-D series, all of the same length (>= :data:`MIN_SAMPLES`), no NaN.
    dt : float
        Sample spacing (time units), > 0.
    transient_keys : Sequence[str] or None, optional
        Series that define the window.  ``None`` (default) uses the stress components
        :data:`STRESS_KEYS` present in ``series``, or all series if none is present.
    max_fraction : float, optional
        Largest fraction of the series discarded as transient (default 0.5).
    batch_size : int, optional
        MSER batch size (default 5).
    min_blocks : int, optional
        Smallest number of blocks in the blocking analysis (default 16).

    Raises
    ------
    ValueError
        On empty ``series``, mismatched lengths, invalid series, ``dt <= 0`` or unknown
        ``transient_keys``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> ana = StationaryAverages({"Sxy": rng.normal(size=1000)}, dt=0.1)
    >>> res = ana.run()
    >>> sorted(res.to_dict())[:2]
    ['Sxy_block_size', 'Sxy_converged']
    """

    def __init__(
        self,
        series: Mapping[str, ArrayLike],
        dt: float,
        *,
        transient_keys: Sequence[str] | None = None,
        max_fraction: float = 0.5,
        batch_size: int = 5,
        min_blocks: int = 16,
    ) -> None:
        if len(series) == 0:
            raise ValueError("series must contain at least one named time series")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number, got {dt}")
        data = {name: _as_series(x, f"series[{name!r}]") for name, x in series.items()}
        lengths = {name: arr.size for name, arr in data.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"series have mismatched lengths: {lengths}")
        if transient_keys is None:
            keys = tuple(k for k in STRESS_KEYS if k in data) or tuple(data)
        else:
            keys = tuple(transient_keys)
            missing = [k for k in keys if k not in data]
            if not keys or missing:
                raise ValueError(
                    f"transient_keys must name series present in series, missing {missing}"
                )
        self._data = data
        self.dt = float(dt)
        self.transient_keys = keys
        self.max_fraction = max_fraction
        self.batch_size = batch_size
        self.min_blocks = min_blocks
        self.results: StationaryResult | None = None

    def _prepare(self) -> None:
        self._starts = {
            name: detect_transient(
                arr, batch_size=self.batch_size, max_fraction=self.max_fraction
            )
            for name, arr in self._data.items()
        }
        self._start = max(self._starts[k] for k in self.transient_keys)
        self._stats: dict[str, SeriesStatistics] = {}

    def _single_series(self, name: str) -> None:
        window = self._data[name][self._start :]
        blocks = block_average(window, min_blocks=self.min_blocks)
        tau = integrated_autocorrelation_time(window)
        self._stats[name] = SeriesStatistics(
            mean=blocks.mean,
            error=blocks.error,
            tau_int=tau * self.dt,
            n_eff=window.size / tau,
            block_size=blocks.block_size,
            converged=blocks.converged,
            start_index=self._starts[name],
        )

    def _conclude(self) -> StationaryResult:
        n_total = next(iter(self._data.values())).size
        return StationaryResult(
            stats=MappingProxyType(dict(self._stats)),
            start_index=self._start,
            n_samples=n_total - self._start,
            dt=self.dt,
        )

    def run(self) -> StationaryResult:
        """Detect the common stationary window and average every series over it.

        Returns
        -------
        StationaryResult
            Also stored as :attr:`results`.
        """
        self._prepare()
        for name in self._data:
            self._single_series(name)
        self.results = self._conclude()
        return self.results
