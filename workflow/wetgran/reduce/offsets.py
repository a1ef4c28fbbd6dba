"""Stress offsets at vanishing shear rate: the extrapolation of a rate ladder.

Offsets (paper, Fig. 2)
-----------------------
Under Lees--Edwards driving every stress component ``S(rate)`` decays to an *offset*
``S0 = S(rate -> 0)`` that marks a point on the yield envelope.  :func:`fit_offset`
extrapolates a shear-rate ladder with one of the models (all of the form
``S0 + A * g(rate)`` with ``g(0) = 0``, so ``S0`` is the offset; the sign of ``A`` is free)

* ``"exponential"``: ``S(rate) = S0 + A * (1 - exp(-rate / gamma0))``, ``gamma0 > 0``;
* ``"power_law"`` (Herschel--Bulkley): ``S(rate) = S0 + A * rate**b``, ``0 < b <= 2``
  (``b`` is bounded to ``[0.01, 2]``);
* ``"constant"``: ``S(rate) = S0`` -- the measured rates already lie on the plateau
  (rate-independent, quasi-static stress); without it AICc would have to choose between
  degenerate three-parameter fits of flat data;
* ``"linear"``: ``S(rate) = S0 + A * rate``, a fallback used only when there are too
  few rates for the three-parameter models (fewer than 5, see :func:`fit_offset`).

:func:`bootstrap_offsets` gives the error of the seed-averaged offset by resampling
seeds (or, for one seed, by a parametric bootstrap from the block errors).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, stats

from ..flags import FEW_POINTS as FLAG_FEW_POINTS
from ..flags import NO_PLATEAU as FLAG_NO_PLATEAU
from ..flags import POOR_FIT as FLAG_POOR_FIT
from .stress import seed_average

__all__ = [
    "DEFAULT_MODELS",
    "FLAG_FEW_POINTS",
    "FLAG_NO_PLATEAU",
    "FLAG_POOR_FIT",
    "MIN_POINTS",
    "MODELS",
    "FloatArray",
    "ModelFit",
    "OffsetFit",
    "bootstrap_offsets",
    "fit_offset",
    "p_value",
]

FloatArray = NDArray[np.float64]


POOR_FIT_P_VALUE: float = 1e-3
"""``poor_fit`` when the chi-square p-value of the selected model is below this."""
FEW_POINTS: int = 4
"""``few_points`` when fewer rates than this are given."""
PLATEAU_FRACTION: float = 0.5
"""Largest admissible unresolved fraction of the approach to the offset (criterion b)."""
PLATEAU_Z: float = 2.0
"""Significance (in standard errors) of the unresolved approach (criterion b)."""
RESIDUAL_Z: float = 3.0
"""Largest admissible normalised residual at the lowest rate (criterion c)."""
B_BOUNDS: tuple[float, float] = (0.01, 2.0)
"""Bounds of the power-law exponent ``b``."""
GAMMA0_RANGE: float = 1e3
"""``gamma0`` is bounded to ``[rate_min / GAMMA0_RANGE, rate_max * GAMMA0_RANGE]``."""


# --------------------------------------------------------------------------------------
# offset models
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Model:
    """``S = S0 + A * g(x; theta)`` in scaled units ``x = rate / x_scale``, ``y = S / y_scale``.

    Internal parameters are ``(S0,)`` (no ``shape``), ``(S0, A)`` or ``(S0, A, theta)``;
    ``public`` maps them to the reported parameters and returns the Jacobian of that map.
    """

    name: str
    param_names: tuple[str, ...]
    shape: Callable[[FloatArray, float], FloatArray] | None
    dshape: Callable[[FloatArray, float], FloatArray] | None
    theta_grid: Callable[[FloatArray], FloatArray] | None
    theta_bounds: Callable[[FloatArray], tuple[float, float]] | None
    public: Callable[[FloatArray, float, float], tuple[FloatArray, FloatArray]]
    evaluate: Callable[..., FloatArray]

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    def func(self, x: FloatArray, *p: float) -> FloatArray:
        out = np.full_like(x, p[0])
        if self.shape is not None:
            out += p[1] * self.shape(x, p[2] if len(p) > 2 else 0.0)
        return out

    def jac(self, x: FloatArray, *p: float) -> FloatArray:
        theta = p[2] if len(p) > 2 else 0.0
        cols = [np.ones_like(x)]
        if self.shape is not None:
            cols.append(self.shape(x, theta))
        if self.dshape is not None:
            cols.append(p[1] * self.dshape(x, theta))
        return np.column_stack(cols)


# constant (the data already lie on the plateau)
def _const_public(p: FloatArray, xs: float, ys: float) -> tuple[FloatArray, FloatArray]:
    return np.array([ys * p[0]]), np.array([[ys]])


def _const_evaluate(rate: FloatArray, s0: float) -> FloatArray:
    return np.full_like(rate, s0)


# exponential, theta = ln(gamma0 / x_scale)
def _exp_shape(x: FloatArray, theta: float) -> FloatArray:
    return -np.expm1(-x * np.exp(-theta))


def _exp_dshape(x: FloatArray, theta: float) -> FloatArray:
    u = x * np.exp(-theta)
    return -u * np.exp(-u)


def _exp_bounds(x: FloatArray) -> tuple[float, float]:
    return math.log(float(x.min()) / GAMMA0_RANGE), math.log(float(x.max()) * GAMMA0_RANGE)


def _exp_grid(x: FloatArray) -> FloatArray:
    lo, hi = _exp_bounds(x)
    return np.linspace(lo + 0.5, hi - 0.5, 61)


def _exp_public(p: FloatArray, xs: float, ys: float) -> tuple[FloatArray, FloatArray]:
    gamma0 = xs * math.exp(p[2])
    return np.array([ys * p[0], ys * p[1], gamma0]), np.diag([ys, ys, gamma0])


def _exp_evaluate(rate: FloatArray, s0: float, a: float, gamma0: float) -> FloatArray:
    return s0 - a * np.expm1(-rate / gamma0)


# power law, theta = b
def _pow_shape(x: FloatArray, b: float) -> FloatArray:
    return x**b


def _pow_dshape(x: FloatArray, b: float) -> FloatArray:
    return x**b * np.log(x)


def _pow_bounds(x: FloatArray) -> tuple[float, float]:
    return B_BOUNDS


def _pow_grid(x: FloatArray) -> FloatArray:
    return np.linspace(B_BOUNDS[0] + 0.01, B_BOUNDS[1] - 0.01, 40)


def _pow_public(p: FloatArray, xs: float, ys: float) -> tuple[FloatArray, FloatArray]:
    b = float(p[2])
    a_pub = ys * p[1] * xs**-b
    jac = np.array([[ys, 0.0, 0.0], [0.0, ys * xs**-b, -a_pub * math.log(xs)], [0.0, 0.0, 1.0]])
    return np.array([ys * p[0], a_pub, b]), jac


def _pow_evaluate(rate: FloatArray, s0: float, a: float, b: float) -> FloatArray:
    return s0 + a * rate**b


# linear
def _lin_shape(x: FloatArray, theta: float) -> FloatArray:
    return x


def _lin_public(p: FloatArray, xs: float, ys: float) -> tuple[FloatArray, FloatArray]:
    return np.array([ys * p[0], ys * p[1] / xs]), np.diag([ys, ys / xs])


def _lin_evaluate(rate: FloatArray, s0: float, a: float) -> FloatArray:
    return s0 + a * rate


MODELS: Mapping[str, _Model] = MappingProxyType(
    {
        "constant": _Model(
            "constant", ("S0",), None, None, None, None, _const_public, _const_evaluate
        ),
        "exponential": _Model(
            "exponential", ("S0", "A", "gamma0"), _exp_shape, _exp_dshape, _exp_grid,
            _exp_bounds, _exp_public, _exp_evaluate,
        ),
        "power_law": _Model(
            "power_law", ("S0", "A", "b"), _pow_shape, _pow_dshape, _pow_grid, _pow_bounds,
            _pow_public, _pow_evaluate,
        ),
        "linear": _Model(
            "linear", ("S0", "A"), _lin_shape, None, None, None, _lin_public, _lin_evaluate
        ),
    }
)
"""Available offset models by name."""

DEFAULT_MODELS: tuple[str, ...] = ("constant", "exponential", "power_law")
"""Candidate models of :func:`fit_offset` by default."""
MIN_POINTS: int = 5
"""Fewer rates than this: only the linear fallback is fitted."""
_FALLBACK_MODEL = "linear"


@dataclass(frozen=True, eq=False)
class _Data:
    """Validated, sorted (ascending rate) and scaled ladder."""

    x: FloatArray
    y: FloatArray
    sigma: FloatArray
    x_scale: float
    y_scale: float
    order: NDArray[np.intp]
    values: FloatArray  # sorted, unscaled
    errors: FloatArray  # sorted, unscaled

    @property
    def n(self) -> int:
        return int(self.x.size)

    def scaled(self, values: FloatArray) -> FloatArray:
        """Sort and scale another set of values measured at the same rates."""
        return values[self.order] / self.y_scale


@dataclass(frozen=True, eq=False)
class _RawFit:
    model: _Model
    p: FloatArray
    cov: FloatArray
    chi2: float


def _as_vector(a: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _prepare(rates: ArrayLike, values: ArrayLike, errors: ArrayLike) -> _Data:
    r = _as_vector(rates, "rates")
    v = _as_vector(values, "values")
    e = _as_vector(errors, "errors")
    if r.size < 2:
        raise ValueError(f"rates must hold at least 2 shear rates, got {r.size}")
    if v.shape != r.shape or e.shape != r.shape:
        raise ValueError(
            f"rates, values and errors must have the same length, got {r.size}, {v.size}, "
            f"{e.size}"
        )
    if np.any(r <= 0):
        raise ValueError("rates must be positive")
    steps = np.diff(r)
    if not (np.all(steps > 0) or np.all(steps < 0)):
        raise ValueError("rates must be strictly increasing or strictly decreasing")
    if np.any(e <= 0):
        raise ValueError("errors must be positive")
    order = np.argsort(r)
    r, v, e = r[order], v[order], e[order]
    x_scale = float(r[-1])
    y_scale = float(np.max(np.abs(v))) or 1.0
    return _Data(r / x_scale, v / y_scale, e / y_scale, x_scale, y_scale, order, v, e)


def _start_values(model: _Model, x: FloatArray, y: FloatArray, sigma: FloatArray) -> FloatArray:
    """Best grid point of the nonlinear parameter with (S0, A) solved linearly."""
    thetas = model.theta_grid(x) if model.theta_grid is not None else np.zeros(1)
    starts: list[tuple[float, FloatArray]] = []
    for theta in thetas:
        cols = [np.ones_like(x)]
        if model.shape is not None:
            cols.append(model.shape(x, float(theta)))
        design = np.column_stack(cols) / sigma[:, None]
        coef, *_ = np.linalg.lstsq(design, y / sigma, rcond=None)
        chi2 = float(np.sum((design @ coef - y / sigma) ** 2))
        starts.append((chi2, np.append(coef, theta) if model.theta_grid is not None else coef))
    return min(starts, key=lambda item: item[0])[1]


def _fit_model(
    model: _Model, data: _Data, y: FloatArray | None = None, p0: FloatArray | None = None
) -> _RawFit | None:
    """Weighted least-squares fit of one model; None if it did not converge."""
    yy = data.y if y is None else y
    start = _start_values(model, data.x, yy, data.sigma) if p0 is None else p0
    lower = [-np.inf, -np.inf]
    upper = [np.inf, np.inf]
    if model.theta_bounds is not None:
        lo, hi = model.theta_bounds(data.x)
        lower.append(lo)
        upper.append(hi)
        start = np.append(start[:2], np.clip(start[2], lo + 1e-9, hi - 1e-9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            p, cov = optimize.curve_fit(
                model.func, data.x, yy, p0=start, sigma=data.sigma, absolute_sigma=True,
                bounds=(lower, upper), jac=model.jac,
            )
        except (RuntimeError, ValueError):
            return None
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(cov))):
        return None
    resid = (yy - model.func(data.x, *p)) / data.sigma
    return _RawFit(model, p, cov, float(resid @ resid))


def _aicc(chi2: float, k: int, n: int) -> float:
    """Corrected Akaike criterion for Gaussian errors, ``chi2 + 2k + 2k(k+1)/(n-k-1)``."""
    if n - k - 1 <= 0:
        return math.inf
    return chi2 + 2 * k + 2 * k * (k + 1) / (n - k - 1)


def p_value(chi2: float, dof: int) -> float:
    """The chi-square p-value of a fit, NaN without degrees of freedom."""
    return float(stats.chi2.sf(chi2, dof)) if dof > 0 else math.nan


@dataclass(frozen=True)
class ModelFit:
    """Summary of one candidate model of :func:`fit_offset`.

    Attributes
    ----------
    model : str
        Model name (a key of :data:`MODELS`).
    converged : bool
        Whether the fit converged with a finite covariance.
    params, param_errors : Mapping[str, float]
        Best-fit parameters and standard errors (empty if not converged).
    chi2 : float
        Weighted sum of squared residuals (NaN if not converged).
    dof : int
        ``n_points - n_params``.
    aicc : float
        Corrected Akaike information criterion (``inf`` if undefined or not converged).
    p_value : float
        Chi-square survival function ``P(chi2' >= chi2)`` (NaN if ``dof == 0``).
    """

    model: str
    converged: bool
    params: Mapping[str, float]
    param_errors: Mapping[str, float]
    chi2: float
    dof: int
    aicc: float
    p_value: float


def _summarise(model: _Model, raw: _RawFit | None, data: _Data) -> ModelFit:
    dof = data.n - model.n_params
    if raw is None:
        empty: Mapping[str, float] = MappingProxyType({})
        return ModelFit(model.name, False, empty, empty, math.nan, dof, math.inf, math.nan)
    values, jac = model.public(raw.p, data.x_scale, data.y_scale)
    errs = np.sqrt(np.maximum(np.diag(jac @ raw.cov @ jac.T), 0.0))
    return ModelFit(
        model=model.name,
        converged=True,
        params=MappingProxyType(dict(zip(model.param_names, map(float, values), strict=True))),
        param_errors=MappingProxyType(dict(zip(model.param_names, map(float, errs), strict=True))),
        chi2=raw.chi2,
        dof=dof,
        aicc=_aicc(raw.chi2, model.n_params, data.n),
        p_value=p_value(raw.chi2, dof),
    )


@dataclass(frozen=True)
class OffsetFit:
    """Extrapolated offset ``S(rate -> 0)`` of one stress component.

    Attributes
    ----------
    model : str
        Selected model.
    offset, offset_err : float
        ``S0`` and its standard error.
    params, param_errors : Mapping[str, float]
        All parameters of the selected model with standard errors.
    chi2, dof, p_value, aicc : float, int, float, float
        Goodness of fit of the selected model (see :class:`ModelFit`).
    n_points : int
        Number of shear rates.
    approach_fraction : float
        ``|S(rate_min) - S0| / max_i |S(rate_i) - S0|`` of the fitted curve: the part of
        the approach to the offset that lies below the lowest measured rate.
    all_models : Mapping[str, ModelFit]
        Every candidate model that was tried.
    flags : tuple[str, ...]
        Subset of ``("no_plateau", "poor_fit", "few_points")``, see :func:`fit_offset`.
    """

    model: str
    offset: float
    offset_err: float
    params: Mapping[str, float]
    param_errors: Mapping[str, float]
    chi2: float
    dof: int
    p_value: float
    aicc: float
    n_points: int
    approach_fraction: float
    all_models: Mapping[str, ModelFit]
    flags: tuple[str, ...]

    @property
    def reduced_chi2(self) -> float:
        """``chi2 / dof`` (NaN for ``dof == 0``)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def evaluate(self, rates: ArrayLike) -> FloatArray:
        """The selected model curve at ``rates``."""
        return MODELS[self.model].evaluate(np.asarray(rates, dtype=float), *self.params.values())

    def to_dict(self) -> dict[str, float | int | str]:
        """Plain-scalar summary for JSON/HDF5 attributes (flags joined by commas)."""
        out: dict[str, float | int | str] = {
            "model": self.model,
            "offset": float(self.offset),
            "offset_err": float(self.offset_err),
            "chi2": float(self.chi2),
            "dof": int(self.dof),
            "p_value": float(self.p_value),
            "aicc": float(self.aicc),
            "n_points": int(self.n_points),
            "approach_fraction": float(self.approach_fraction),
            "flags": ",".join(self.flags),
        }
        for name, value in self.params.items():
            out[f"param_{name}"] = float(value)
            out[f"param_{name}_err"] = float(self.param_errors[name])
        return out


def _candidates(models: Sequence[str] | None, n: int) -> tuple[_Model, ...]:
    names = tuple(DEFAULT_MODELS if models is None else models)
    unknown = [m for m in names if m not in MODELS]
    if unknown or not names:
        raise ValueError(f"models must be a non-empty subset of {sorted(MODELS)}, got {names}")
    if n < MIN_POINTS:
        return (MODELS[_FALLBACK_MODEL],)
    return tuple(MODELS[m] for m in names)


def _approach(raw: _RawFit, data: _Data) -> tuple[float, float, float]:
    """Unresolved approach ``g = S(rate_min) - S0``, its error and ``approach_fraction``."""
    model, p = raw.model, raw.p
    if model.shape is None:
        return 0.0, 0.0, 0.0
    theta = float(p[2]) if p.size > 2 else 0.0
    g_all = p[1] * model.shape(data.x, theta)
    grad = model.jac(data.x[:1], *p)[0]
    grad[0] = 0.0  # d(S(x) - S0)/dS0 = 0
    gap = float(g_all[0])
    gap_err = float(np.sqrt(max(grad @ raw.cov @ grad, 0.0)))
    largest = float(np.max(np.abs(g_all)))
    fraction = abs(gap) / largest if largest > 0 else 0.0
    return gap, gap_err, fraction


def _fit_ladder(
    data: _Data, models: Sequence[str] | None
) -> tuple[_RawFit, dict[str, _RawFit | None]]:
    """Fit every candidate model; return the one with the smallest AICc and all fits."""
    fits = {m.name: _fit_model(m, data) for m in _candidates(models, data.n)}
    converged = [f for f in fits.values() if f is not None]
    if not converged:
        raise RuntimeError(f"no offset model converged (tried {sorted(fits)})")
    best = min(converged, key=lambda f: (_aicc(f.chi2, f.model.n_params, data.n), f.chi2))
    return best, fits


def fit_offset(
    rates: ArrayLike,
    values: ArrayLike,
    errors: ArrayLike,
    *,
    models: Sequence[str] | None = None,
) -> OffsetFit:
    """Offset of a stress component at vanishing shear rate.

    Every candidate model (module docstring) is fitted by weighted nonlinear least
    squares (``curve_fit``, ``absolute_sigma=True``, bounds on ``gamma0``/``b``), started
    from the best point of a grid in the nonlinear parameter with ``(S0, A)`` solved
    linearly.  **Model choice: the smallest AICc among the models that converged**,
    ``AICc = chi2 + 2k + 2k(k+1)/(n-k-1)`` (``k`` parameters, ``n`` rates; ties go to
    the smaller chi2).  The three-parameter models need ``n >= 5`` for a finite AICc;
    with fewer rates only the linear fallback ``S0 + A * rate`` is fitted, whatever
    ``models`` says.

    Parameters
    ----------
    rates : array_like
        Positive shear rates, strictly increasing or strictly decreasing (sorted
        internally), at least 2.
    values, errors : array_like
        Stress component and its standard error (> 0) at each rate.
    models : Sequence[str], optional
        Candidate models, keys of :data:`MODELS` (default :data:`DEFAULT_MODELS`,
        ``("constant", "exponential", "power_law")``).

    Returns
    -------
    OffsetFit

    Raises
    ------
    ValueError
        On invalid ``rates``, ``values``, ``errors`` or ``models``.
    RuntimeError
        If no candidate model converged.

    Notes
    -----
    Flags (see also the module constants ``POOR_FIT_P_VALUE``, ``PLATEAU_FRACTION``,
    ``PLATEAU_Z``, ``RESIDUAL_Z``):

    ``"few_points"``
        fewer than 4 rates.
    ``"poor_fit"``
        chi-square p-value of the selected model below ``1e-3`` (needs ``dof >= 1``).
    ``"no_plateau"``
        the data give no evidence of an approach to a finite offset, i.e. any of

        (a) ``offset_err`` is not finite or exceeds the spread of the data,
            ``max(ptp(values), 3 * median(errors))`` -- the offset is not constrained;
        (b) the approach to ``S0`` happens mostly below the lowest measured rate: the
            fitted ``g = S(rate_min) - S0`` is significant, ``|g| > 2 err(g)``, and
            ``approach_fraction = |g| / max_i |S(rate_i) - S0| > 0.5`` (e.g. an
            exponential with ``gamma0`` far below ``rate_min`` or a power law with
            ``b -> 0``, i.e. a logarithmic divergence);
        (c) the lowest-rate point is not described by the model,
            ``|values(rate_min) - S(rate_min)| > 3 errors(rate_min)`` -- the data at the
            low end have not converged to the fitted approach.
    """
    data = _prepare(rates, values, errors)
    best, fits = _fit_ladder(data, models)
    return _offset_fit(best, fits, data)


def _offset_fit(best: _RawFit, fits: Mapping[str, _RawFit | None], data: _Data) -> OffsetFit:
    summaries = {name: _summarise(MODELS[name], raw, data) for name, raw in fits.items()}
    chosen = summaries[best.model.name]
    offset, offset_err = chosen.params["S0"], chosen.param_errors["S0"]
    gap, gap_err, fraction = _approach(best, data)
    resid_low = abs(data.y[0] - float(best.model.func(data.x[:1], *best.p)[0])) / data.sigma[0]
    spread = max(float(np.ptp(data.values)), 3.0 * float(np.median(data.errors)))
    no_plateau = (
        not math.isfinite(offset_err)
        or offset_err > spread
        or (abs(gap) > PLATEAU_Z * gap_err and fraction > PLATEAU_FRACTION)
        or resid_low > RESIDUAL_Z
    )
    flags: list[str] = []
    if no_plateau:
        flags.append(FLAG_NO_PLATEAU)
    if chosen.dof > 0 and chosen.p_value < POOR_FIT_P_VALUE:
        flags.append(FLAG_POOR_FIT)
    if data.n < FEW_POINTS:
        flags.append(FLAG_FEW_POINTS)
    return OffsetFit(
        model=chosen.model,
        offset=offset,
        offset_err=offset_err,
        params=chosen.params,
        param_errors=chosen.param_errors,
        chi2=chosen.chi2,
        dof=chosen.dof,
        p_value=chosen.p_value,
        aicc=chosen.aicc,
        n_points=data.n,
        approach_fraction=fraction,
        all_models=MappingProxyType(summaries),
        flags=tuple(flags),
    )


def bootstrap_offsets(
    rates: ArrayLike,
    samples_per_seed: ArrayLike,
    errors: ArrayLike | None = None,
    *,
    n_boot: int = 1000,
    rng: np.random.Generator | int | None = None,
    models: Sequence[str] | None = None,
) -> tuple[float, float]:
    """Seed-averaged offset and its bootstrap standard error.

    The offset is :func:`fit_offset` of the seed-averaged curve (errors from
    :func:`wetgran.reduce.stress.seed_average`).  Its error is the standard deviation of the
    offsets refitted to ``n_boot`` replicas of that curve, all with the model selected on
    the original curve and the original weights:

    * ``n_seeds >= 2``: non-parametric bootstrap over seeds -- ``n_seeds`` seeds drawn
      with replacement, their mean curve refitted;
    * ``n_seeds == 1``: parametric bootstrap -- the curve plus Gaussian noise with the
      per-rate block ``errors``.

    Replicas whose fit fails are discarded (with a ``RuntimeWarning``).  The error is
    half the width of the central 68.27 % interval of the replica offsets, which
    equals the standard deviation for a Gaussian spread but, unlike it, is not
    dominated by the few replicas in which a three-parameter model degenerates
    (for the power law, ``b -> 0`` trades ``S0`` against ``A``).

    Parameters
    ----------
    rates : array_like
        Shear rates, as in :func:`fit_offset`.
    samples_per_seed : array_like
        Time-averaged component, shape ``(n_seeds, n_rates)`` (1-D means one seed).
    errors : array_like, optional
        Block errors of ``samples_per_seed`` (same shape); required for one seed.
    n_boot : int, optional
        Number of bootstrap replicas (default 1000, at least 2).
    rng : numpy.random.Generator or int or None, optional
        Random generator or seed (reproducible for a given seed).
    models : Sequence[str], optional
        Candidate models for the fit of the mean curve, as in :func:`fit_offset`.

    Returns
    -------
    offset, error : float

    Raises
    ------
    ValueError
        On inconsistent shapes or invalid inputs.
    RuntimeError
        If fewer than half of the replicas could be fitted.
    """
    s = np.asarray(samples_per_seed, dtype=float)
    if s.ndim == 1:
        s = s[np.newaxis, :]
    n_rates = np.asarray(rates).size
    if s.ndim != 2 or s.shape[1] != n_rates:
        raise ValueError(
            f"samples_per_seed must have shape (n_seeds, n_rates={n_rates}), got {s.shape}"
        )
    if n_boot < 2:
        raise ValueError(f"n_boot must be at least 2, got {n_boot}")
    err_arr = None
    if errors is not None:
        err_arr = np.asarray(errors, dtype=float)
        if err_arr.size != s.size:
            raise ValueError(
                f"errors must have the shape of samples_per_seed {s.shape}, got {err_arr.shape}"
            )
        err_arr = err_arr.reshape(s.shape)
    # the same weights as the measurement's own fit: with few seeds the scatter
    # can be accidentally tiny at one rate, and a fit weighted by it runs away
    # (2 seeds: an S_xy offset of +0.53 against -0.026 with floored errors)
    mean, mean_err = seed_average(s, err_arr, floor=err_arr is not None)
    data = _prepare(rates, mean, mean_err)
    best, _ = _fit_ladder(data, models)
    offset = float(best.p[0]) * data.y_scale
    generator = np.random.default_rng(rng)
    n_seeds = s.shape[0]
    boot: list[float] = []
    for _ in range(n_boot):
        if n_seeds >= 2:
            replica = data.scaled(s[generator.integers(0, n_seeds, n_seeds)].mean(axis=0))
        else:
            replica = data.y + data.sigma * generator.standard_normal(data.n)
        raw = _fit_model(best.model, data, y=replica, p0=best.p)
        if raw is not None:
            boot.append(float(raw.p[0]) * data.y_scale)
    n_failed = n_boot - len(boot)
    if 2 * len(boot) < n_boot:
        raise RuntimeError(f"bootstrap failed: only {len(boot)} of {n_boot} replicas converged")
    if n_failed:
        warnings.warn(f"{n_failed} of {n_boot} bootstrap fits failed", RuntimeWarning, stacklevel=2)
    lo, hi = np.percentile(boot, [15.865525393145708, 84.13447460685429])
    return offset, float(0.5 * (hi - lo))
