"""Phase-diagram scaling fits: the yield stress against packing fraction and capillary energy.

Phase diagram (paper, Eqs. 6 and 7)
-----------------------------------
``sigma_y = K * eq6_scaling(phi)`` with ``eq6_scaling(phi) = (phi / (phi_rcp - phi))**(2/3)
* phi**2`` (:func:`fit_eq6`), ``sigma_y = B * eps**(1/2) * eq6_scaling(phi)``
(:func:`fit_eq7`, paper: ``B = 9.1 +- 1.1``), ``sigma_y = C * eps**a``
(:func:`fit_eps_exponent`, paper: ``a = 1/2``) and Eq. 7 with free exponents,
``sigma_y = B * eps**a * (phi / (phi_rcp - phi))**b * phi**2`` over all points, with
``phi_rcp`` fixed or free (:func:`fit_eq7_free`, paper: ``a = 1/2``, ``b = 2/3``,
``phi_rcp = 0.84``).

All fits are weighted least squares with absolute errors (``chi2`` is meaningful,
``scipy.optimize.curve_fit(..., absolute_sigma=True)``).  :attr:`ScalingFit.param_errors`
are these statistical errors; :meth:`ScalingFit.scaled_error` multiplies them by
``sqrt(chi2 / dof)`` when that exceeds 1 (the scatter is larger than the errors say,
so the errors are inflated until the reduced chi-square is 1; they are never shrunk).

The phase diagram of a set of measurements
------------------------------------------
:func:`fit_phase_diagram` is the one place where the fits above are applied to stored
measurements: by the sweep (``/phase_diagram`` of a results file), the report and the
phase-diagram document.  Which measurements count is decided once, by
:func:`counts_in_scaling`: a finite, positive yield stress with a finite, positive
error, ``0 < phi < phi_rcp``, ``eps > 0`` and no :data:`wetgran.flags.SHEAR_BANDING`
flag (other flags do not exclude a point that has a number).  Its points are of one
scene (:func:`wetgran.scene.one_scene` of their names: points of several are refused),
and ``phi_rcp`` is that scene's (:attr:`wetgran.scene.Scene.phi_rcp`: 0.84 for disks,
0.640 for spheres).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from ..constants import PHI_RCP
from ..flags import SHEAR_BANDING
from ..scene import PAPER_SCENE, Scene, one_scene
from .offsets import FloatArray, p_value

__all__ = [
    "EQ7_EXPONENTS",
    "PHI_RCP",
    "GroupFit",
    "PhaseDiagramFits",
    "ScalingFit",
    "ScalingPoint",
    "counts_in_scaling",
    "eq6_or_nan",
    "eq6_scaling",
    "eq7_basis",
    "fit_eps_exponent",
    "fit_eq6",
    "fit_eq7",
    "fit_eq7_free",
    "fit_phase_diagram",
    "value_key",
]


@dataclass(frozen=True)
class ScalingFit:
    """Result of a phase-diagram scaling fit.

    Attributes
    ----------
    model : str
        ``"eq6"``, ``"eq7"`` or ``"eps_power_law"``.
    params, param_errors : Mapping[str, float]
        ``{"prefactor": ...}`` (plus ``"exponent"`` for :func:`fit_eps_exponent`).
    chi2 : float
        Weighted sum of squared residuals.
    dof : int
        Degrees of freedom.
    p_value : float
        Chi-square p-value (NaN if ``dof == 0``).
    correlation : Mapping[str, Mapping[str, float]]
        Correlation coefficients of the parameters (empty for one parameter).
    """

    model: str
    params: Mapping[str, float]
    param_errors: Mapping[str, float]
    chi2: float
    dof: int
    p_value: float
    correlation: Mapping[str, Mapping[str, float]] = field(
        default_factory=lambda: MappingProxyType({}))

    @property
    def reduced_chi2(self) -> float:
        """``chi2 / dof`` (NaN for ``dof == 0``)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def error_scale(self) -> float:
        """``sqrt(chi2 / dof)`` if above 1, else 1 (also 1 for ``dof == 0``)."""
        red = self.reduced_chi2
        return math.sqrt(red) if math.isfinite(red) and red > 1.0 else 1.0

    def scaled_error(self, name: str) -> float:
        """``param_errors[name] * error_scale``: the error inflated to ``chi2/dof = 1``."""
        return self.param_errors[name] * self.error_scale

    @property
    def prefactor(self) -> float:
        """Fitted prefactor (``K``, ``B`` or ``C``)."""
        return self.params["prefactor"]

    @property
    def prefactor_err(self) -> float:
        """Standard error of the prefactor."""
        return self.param_errors["prefactor"]

    def z_score(self, name: str, value: float) -> float:
        """Deviation ``(params[name] - value) / param_errors[name]``, e.g. to test ``a = 1/2``."""
        return (self.params[name] - value) / self.param_errors[name]


def _check_phi(phi: ArrayLike, phi_rcp: float) -> FloatArray:
    if not 0.0 < phi_rcp <= 1.0:
        raise ValueError(f"phi_rcp must lie in (0, 1], got {phi_rcp}")
    p = np.asarray(phi, dtype=float)
    if not np.all(np.isfinite(p)) or np.any(p <= 0.0) or np.any(p >= phi_rcp):
        raise ValueError(f"phi must lie in the open interval (0, phi_rcp={phi_rcp})")
    return p


def eq6_scaling(phi: ArrayLike, phi_rcp: float = PHI_RCP) -> FloatArray | float:
    """Packing-fraction dependence of the yield stress (paper, Eq. 6).

    .. math:: f(\\phi) = \\left(\\frac{\\phi}{\\phi_{rcp} - \\phi}\\right)^{2/3} \\phi^2

    Parameters
    ----------
    phi : array_like
        Packing fraction(s) in ``(0, phi_rcp)``.
    phi_rcp : float, optional
        Random close packing fraction (default 0.84).

    Returns
    -------
    float or ndarray

    Raises
    ------
    ValueError
        If any ``phi`` lies outside ``(0, phi_rcp)``.
    """
    p = _check_phi(phi, phi_rcp)
    out = (p / (phi_rcp - p)) ** (2.0 / 3.0) * p**2
    return float(out) if out.ndim == 0 else out


def eq6_or_nan(phi: float, phi_rcp: float = PHI_RCP) -> float:
    """``eq6_scaling(phi, phi_rcp)``, NaN outside its domain ``0 < phi < phi_rcp``."""
    try:
        return float(eq6_scaling(phi, phi_rcp))
    except ValueError:
        return math.nan


def eq7_basis(phi: float, eps: float, phi_rcp: float = PHI_RCP) -> float:
    """``eps**(1/2) * eq6_scaling(phi, phi_rcp)``; NaN outside ``0 < phi < phi_rcp``,
    ``eps > 0``."""
    return math.sqrt(eps) * eq6_or_nan(phi, phi_rcp) if eps > 0 else math.nan


def _points(name: str, a: ArrayLike, n: int | None = None, positive: bool = False) -> FloatArray:
    arr = np.atleast_1d(np.asarray(a, dtype=float))
    if arr.ndim != 1 or (n is not None and arr.size != n):
        raise ValueError(f"{name} must be 1-D with {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be positive")
    return arr


def _fit_prefactor(model: str, basis: FloatArray, y: FloatArray, err: FloatArray) -> ScalingFit:
    """Weighted linear fit ``y = K * basis`` (closed form)."""
    w = 1.0 / err**2
    fisher = float(np.sum(w * basis**2))
    k = float(np.sum(w * basis * y)) / fisher
    chi2 = float(np.sum(w * (y - k * basis) ** 2))
    dof = y.size - 1
    return ScalingFit(
        model,
        MappingProxyType({"prefactor": k}),
        MappingProxyType({"prefactor": 1.0 / math.sqrt(fisher)}),
        chi2,
        dof,
        p_value(chi2, dof),
    )


def fit_eq6(
    phi: ArrayLike, sigma_y: ArrayLike, err: ArrayLike, phi_rcp: float = PHI_RCP
) -> ScalingFit:
    """Fit ``sigma_y = K * eq6_scaling(phi)`` (paper, Eq. 6) at fixed capillary energy.

    Parameters
    ----------
    phi : array_like
        Packing fractions in ``(0, phi_rcp)``.
    sigma_y, err : array_like
        Yield stresses and their standard errors (> 0).
    phi_rcp : float, optional
        Random close packing fraction (default 0.84).

    Returns
    -------
    ScalingFit
        ``prefactor`` is ``K``.
    """
    p = _points("phi", phi)
    f = np.asarray(eq6_scaling(p, phi_rcp), dtype=float)
    y = _points("sigma_y", sigma_y, p.size)
    e = _points("err", err, p.size, positive=True)
    return _fit_prefactor("eq6", f, y, e)


def fit_eq7(
    phi: ArrayLike,
    eps: ArrayLike,
    sigma_y: ArrayLike,
    err: ArrayLike,
    phi_rcp: float = PHI_RCP,
) -> ScalingFit:
    """Fit ``sigma_y = B * eps**(1/2) * eq6_scaling(phi)`` (paper, Eq. 7; ``B = 9.1 +- 1.1``).

    Parameters
    ----------
    phi : array_like
        Packing fractions in ``(0, phi_rcp)``.
    eps : array_like
        Capillary bridge energies (> 0).
    sigma_y, err : array_like
        Yield stresses and their standard errors (> 0).
    phi_rcp : float, optional
        Random close packing fraction (default 0.84).

    Returns
    -------
    ScalingFit
        ``prefactor`` is ``B``.
    """
    p = _points("phi", phi)
    e_cap = _points("eps", eps, p.size, positive=True)
    f = np.sqrt(e_cap) * np.asarray(eq6_scaling(p, phi_rcp), dtype=float)
    y = _points("sigma_y", sigma_y, p.size)
    e = _points("err", err, p.size, positive=True)
    return _fit_prefactor("eq7", f, y, e)


def fit_eps_exponent(eps: ArrayLike, sigma_y: ArrayLike, err: ArrayLike) -> ScalingFit:
    """Fit ``sigma_y = C * eps**a`` at fixed packing fraction (paper, Fig. 4: ``a = 1/2``).

    Weighted nonlinear least squares, started from the weighted fit of
    ``log(sigma_y)`` against ``log(eps)``.

    Parameters
    ----------
    eps : array_like
        Capillary bridge energies (> 0), at least 3 distinct values.
    sigma_y, err : array_like
        Yield stresses (> 0) and their standard errors (> 0).

    Returns
    -------
    ScalingFit
        ``params`` holds ``"prefactor"`` (``C``) and ``"exponent"`` (``a``); test
        ``a = 1/2`` with ``fit.z_score("exponent", 0.5)``.

    Raises
    ------
    ValueError
        On invalid input or fewer than 3 distinct ``eps``.
    RuntimeError
        If the fit does not converge.
    """
    x = _points("eps", eps, positive=True)
    y = _points("sigma_y", sigma_y, x.size, positive=True)
    e = _points("err", err, x.size, positive=True)
    if np.unique(x).size < 3:
        raise ValueError("eps must contain at least 3 distinct values")
    slope, intercept = np.polyfit(np.log(x), np.log(y), 1, w=y / e)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        p, cov = optimize.curve_fit(
            lambda t, c, a: c * t**a, x, y, p0=(math.exp(intercept), slope), sigma=e,
            absolute_sigma=True,
        )
    if not np.all(np.isfinite(cov)):
        raise RuntimeError("fit of sigma_y = C * eps**a did not converge")
    chi2 = float(np.sum(((y - p[0] * x ** p[1]) / e) ** 2))
    dof = x.size - 2
    errs = np.sqrt(np.diag(cov))
    return ScalingFit(
        "eps_power_law",
        MappingProxyType({"prefactor": float(p[0]), "exponent": float(p[1])}),
        MappingProxyType({"prefactor": float(errs[0]), "exponent": float(errs[1])}),
        chi2,
        dof,
        p_value(chi2, dof),
    )


EQ7_EXPONENTS: Mapping[str, float] = MappingProxyType(
    {"eps_exponent": 0.5, "phi_exponent": 2.0 / 3.0})
"""The paper's exponents of ``eps`` and of ``phi / (phi_rcp - phi)`` in Eq. 7."""
PHI_RCP_MAX: float = 1.0
"""Upper bound of a free ``phi_rcp`` in :func:`fit_eq7_free`."""


def _eq7_general(phi: FloatArray, eps: FloatArray, b: float, a: float, c: float,
                 rcp: float) -> FloatArray:
    """``B eps**a (phi/(phi_rcp - phi))**c phi**2`` (Eq. 7 with free exponents)."""
    return b * eps**a * (phi / (rcp - phi)) ** c * phi**2


def _eq7_loglinear(phi: FloatArray, eps: FloatArray, y: FloatArray, e: FloatArray,
                   rcp: float) -> tuple[FloatArray, float]:
    """Weighted linear fit of ``log(sigma_y / phi**2)``: start values and their chi2."""
    design = np.column_stack([np.ones_like(phi), np.log(eps), np.log(phi / (rcp - phi))])
    w = y / e  # 1 / error of log(sigma_y)
    coef, *_ = np.linalg.lstsq(design * w[:, None], np.log(y / phi**2) * w, rcond=None)
    p = np.array([math.exp(coef[0]), coef[1], coef[2]])
    chi2 = float(np.sum(((y - _eq7_general(phi, eps, *p, rcp)) / e) ** 2))
    return p, chi2


def fit_eq7_free(
    phi: ArrayLike,
    eps: ArrayLike,
    sigma_y: ArrayLike,
    err: ArrayLike,
    phi_rcp: float = PHI_RCP,
    *,
    free_phi_rcp: bool = False,
) -> ScalingFit:
    """Fit Eq. 7 with free exponents, ``sigma_y = B eps**a (phi/(phi_rcp - phi))**b phi**2``.

    Joint weighted nonlinear least squares over all points (absolute errors, so
    ``chi2`` is meaningful), started from the weighted linear fit of
    ``log(sigma_y / phi**2)`` against ``log(eps)`` and ``log(phi / (phi_rcp - phi))``
    (for a free ``phi_rcp``: the best of a grid of ``phi_rcp`` above the largest
    ``phi``).  The paper has ``a = 1/2``, ``b = 2/3`` (:data:`EQ7_EXPONENTS`) and
    ``phi_rcp = 0.84``; test them with :meth:`ScalingFit.z_score`, using
    :meth:`ScalingFit.scaled_error` if ``chi2/dof > 1``.

    Parameters
    ----------
    phi : array_like
        Packing fractions in ``(0, phi_rcp)``, at least 2 distinct values (3 with a
        free ``phi_rcp``).
    eps : array_like
        Capillary bridge energies (> 0), at least 2 distinct values.
    sigma_y, err : array_like
        Yield stresses (> 0) and their standard errors (> 0).
    phi_rcp : float, optional
        Random close packing fraction: fixed value, or the start value of a free one
        (default 0.84).
    free_phi_rcp : bool, optional
        Fit ``phi_rcp`` too, bounded to ``(max(phi), 1]``.

    Returns
    -------
    ScalingFit
        ``model`` is ``"eq7_free"`` or ``"eq7_free_rcp"``; ``params`` hold
        ``"prefactor"`` (``B``), ``"eps_exponent"`` (``a``), ``"phi_exponent"`` (``b``)
        and, if free, ``"phi_rcp"``, with ``param_errors`` and ``correlation``.

    Raises
    ------
    ValueError
        On invalid input, too few distinct ``phi`` or ``eps``, or fewer points than
        parameters plus one (no degree of freedom left to judge the fit).
    RuntimeError
        If the fit does not converge.
    """
    if free_phi_rcp:
        if not 0.0 < phi_rcp <= PHI_RCP_MAX:
            raise ValueError(f"phi_rcp must lie in (0, {PHI_RCP_MAX:g}], got {phi_rcp}")
        p = _points("phi", phi)
        if np.any(p <= 0.0) or np.any(p >= PHI_RCP_MAX):
            raise ValueError(f"phi must lie in the open interval (0, {PHI_RCP_MAX:g})")
    else:
        p = _check_phi(_points("phi", phi), phi_rcp)
    x = _points("eps", eps, p.size, positive=True)
    y = _points("sigma_y", sigma_y, p.size, positive=True)
    e = _points("err", err, p.size, positive=True)
    names = ["prefactor", "eps_exponent", "phi_exponent"] + (["phi_rcp"] if free_phi_rcp
                                                              else [])
    need_phi = 3 if free_phi_rcp else 2
    if np.unique(p).size < need_phi or np.unique(x).size < 2:
        raise ValueError(f"the fit of {len(names)} parameters needs at least {need_phi} "
                         f"distinct phi and 2 distinct eps, got {np.unique(p).size} and "
                         f"{np.unique(x).size}: add state points")
    if p.size <= len(names):
        raise ValueError(f"the fit of {len(names)} parameters needs at least "
                         f"{len(names) + 1} points with a yield stress, got {p.size}")
    top = float(p.max())
    if free_phi_rcp:
        grid = np.linspace(top + 1e-3 * (PHI_RCP_MAX - top), PHI_RCP_MAX, 60)
        starts = [(*_eq7_loglinear(p, x, y, e, float(r)), float(r)) for r in grid]
        start, _, rcp0 = min(starts, key=lambda item: item[1])
        p0 = [*start, rcp0]
        lower = [0.0, -np.inf, -np.inf, top + 1e-9]
        upper = [np.inf, np.inf, np.inf, PHI_RCP_MAX]

        def model(_: FloatArray, b: float, a: float, c: float, rcp: float) -> FloatArray:
            return _eq7_general(p, x, b, a, c, rcp)
    else:
        start, _ = _eq7_loglinear(p, x, y, e, phi_rcp)
        p0 = list(start)
        lower, upper = [0.0, -np.inf, -np.inf], [np.inf, np.inf, np.inf]

        def model(_: FloatArray, b: float, a: float, c: float) -> FloatArray:
            return _eq7_general(p, x, b, a, c, phi_rcp)
    p0[0] = max(p0[0], 1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            best, cov = optimize.curve_fit(model, np.arange(p.size, dtype=float), y, p0=p0,
                                           sigma=e, absolute_sigma=True,
                                           bounds=(lower, upper), max_nfev=20000)
        except (RuntimeError, ValueError) as exc:
            raise RuntimeError(f"fit of Eq. 7 with free exponents did not converge: "
                               f"{exc}") from None
    if not (np.all(np.isfinite(best)) and np.all(np.isfinite(cov))):
        raise RuntimeError("fit of Eq. 7 with free exponents did not converge (singular "
                           "covariance: the points do not constrain all parameters)")
    resid = (y - model(p, *best)) / e
    chi2 = float(resid @ resid)
    dof = p.size - len(names)
    errs = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(errs, errs)
    return ScalingFit(
        "eq7_free_rcp" if free_phi_rcp else "eq7_free",
        MappingProxyType(dict(zip(names, map(float, best), strict=True))),
        MappingProxyType(dict(zip(names, map(float, errs), strict=True))),
        chi2,
        dof,
        p_value(chi2, dof),
        MappingProxyType({n: MappingProxyType({m: float(corr[i, j])
                                               for j, m in enumerate(names)})
                          for i, n in enumerate(names)}),
    )


# --------------------------------------------------------------------------------------
# the phase diagram of a set of measurements: one selection rule, one set of fits
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScalingPoint:
    """What the scaling fits need of one measurement.

    Attributes
    ----------
    key : str
        Its name, e.g. ``"phi0.8_eps0.01_L20"`` (listed in each fit's ``keys``).
    phi, eps : float
        Packing fraction and capillary bridge energy.
    sigma_y, sigma_y_err : float
        Yield stress and its standard error (NaN: none).
    flags : tuple[str, ...]
        The measurement's flags.
    """

    key: str
    phi: float
    eps: float
    sigma_y: float
    sigma_y_err: float
    flags: tuple[str, ...] = ()


def counts_in_scaling(point: ScalingPoint, phi_rcp: float | None = None) -> bool:
    """Whether ``point`` enters the fits of :func:`fit_phase_diagram` (the one rule).

    A point counts if its yield stress is finite and positive, its error finite and
    positive (a weight of the least squares), ``0 < phi < phi_rcp`` and ``eps > 0`` (the
    domain of Eqs. 6 and 7), and it is not flagged
    :data:`~wetgran.flags.SHEAR_BANDING` (a banded flow has no homogeneous yield
    stress).  Other flags do not exclude a point that has a number.  ``phi_rcp``
    defaults to that of the scene of the point's name (:meth:`wetgran.scene.Scene.of_key`).
    """
    if phi_rcp is None:
        phi_rcp = Scene.of_key(point.key).phi_rcp
    return (math.isfinite(point.sigma_y) and point.sigma_y > 0
            and math.isfinite(point.sigma_y_err) and point.sigma_y_err > 0
            and 0.0 < point.phi < phi_rcp and point.eps > 0
            and SHEAR_BANDING not in point.flags)


def value_key(value: float) -> float:
    """``value`` to 10 significant digits: the key that groups points by ``phi`` or ``eps``."""
    return float(f"{value:.10g}")


@dataclass(frozen=True)
class GroupFit:
    """A scaling fit and the keys of the points it used (in their given order)."""

    fit: ScalingFit
    keys: tuple[str, ...]


@dataclass(frozen=True)
class PhaseDiagramFits:
    """Eqs. 6 and 7 fitted to the points that count (:func:`fit_phase_diagram`).

    Attributes
    ----------
    points : tuple[ScalingPoint, ...]
        The points that count, in their given order.
    eq7 : GroupFit or None
        ``B`` of Eq. 7 over all points (at least 2).
    eq6 : Mapping[float, GroupFit]
        ``K`` of Eq. 6 by ``eps`` (at least 2 distinct ``phi``).
    eq7_at_phi : Mapping[float, GroupFit]
        ``B`` of Eq. 7 at one ``phi`` (at least 2 distinct ``eps``): ``C(phi) = B
        eq6_scaling(phi)`` of ``sigma_y = C eps**(1/2)`` (paper, Fig. 4).
    eps_exponent : Mapping[float, GroupFit]
        ``sigma_y = C eps**a`` by ``phi`` (at least 3 distinct ``eps``).
    free_exponents, free_exponents_phi_rcp : GroupFit or None
        Eq. 7 with free exponents, with ``phi_rcp`` fixed or free (None if not asked
        for or not possible).
    not_fitted : Mapping[str, str]
        Why a fit that was attempted is missing, by name (``"eq7"``, ``"eq6@0.01"``,
        ``"eps_exponent@0.8"``, ``"free_exponents"``, ...).
    scene : wetgran.scene.Scene
        The scene of the points.
    phi_rcp : float
        The ``phi_rcp`` of the fits (the scene's unless given).
    """

    points: tuple[ScalingPoint, ...]
    eq7: GroupFit | None
    eq6: Mapping[float, GroupFit]
    eq7_at_phi: Mapping[float, GroupFit]
    eps_exponent: Mapping[float, GroupFit]
    free_exponents: GroupFit | None
    free_exponents_phi_rcp: GroupFit | None
    not_fitted: Mapping[str, str]
    scene: Scene = PAPER_SCENE
    phi_rcp: float = PHI_RCP


def _groups(points: Sequence[ScalingPoint], attr: str) -> dict[float, list[ScalingPoint]]:
    groups: dict[float, list[ScalingPoint]] = {}
    for p in points:
        groups.setdefault(value_key(getattr(p, attr)), []).append(p)
    return dict(sorted(groups.items()))


def _distinct(points: Sequence[ScalingPoint], attr: str) -> int:
    return len({value_key(getattr(p, attr)) for p in points})


def fit_phase_diagram(points: Sequence[ScalingPoint], phi_rcp: float | None = None, *,
                      free_exponents: bool = True) -> PhaseDiagramFits:
    """Fit Eqs. 6 and 7 to the points that count (:func:`counts_in_scaling`).

    Parameters
    ----------
    points : sequence of ScalingPoint
        The measurements, of one scene (that of their names,
        :meth:`wetgran.scene.Scene.of_key`); the order is kept within each fit.
    phi_rcp : float, optional
        Random close packing of Eqs. 6 and 7 (also the start of the free fit); default
        the scene's (:attr:`wetgran.scene.Scene.phi_rcp`).
    free_exponents : bool, optional
        Also fit Eq. 7 with free exponents, with ``phi_rcp`` fixed and free.

    Returns
    -------
    PhaseDiagramFits
        A fit that the points do not allow is missing; one that was attempted and
        failed is named with its reason in ``not_fitted``.

    Raises
    ------
    ValueError
        If the points are of more than one scene (:func:`wetgran.scene.one_scene`).
    """
    scene = one_scene((p.key for p in points), "the phase-diagram fit",
                      "fit the measurements of each scene on their own")
    rcp = scene.phi_rcp if phi_rcp is None else phi_rcp
    usable = [p for p in points if counts_in_scaling(p, rcp)]
    notes: dict[str, str] = {}

    def attempt(name: str, sel: Sequence[ScalingPoint],
                run: Callable[[list[float], list[float], list[float], list[float]],
                              ScalingFit]) -> GroupFit | None:
        try:
            fit = run([p.phi for p in sel], [p.eps for p in sel], [p.sigma_y for p in sel],
                      [p.sigma_y_err for p in sel])
        except (ValueError, RuntimeError) as exc:
            notes[name] = str(exc).splitlines()[0]
            return None
        return GroupFit(fit, tuple(p.key for p in sel))

    eq7 = None
    if len(usable) >= 2:
        eq7 = attempt("eq7", usable, lambda ph, ep, s, e: fit_eq7(ph, ep, s, e, rcp))
    else:
        notes["eq7"] = f"needs at least 2 points with a yield stress, got {len(usable)}"
    eq6: dict[float, GroupFit] = {}
    for e_key, sel in _groups(usable, "eps").items():
        if _distinct(sel, "phi") >= 2:
            fit = attempt(f"eq6@{e_key:g}", sel,
                          lambda ph, ep, s, e: fit_eq6(ph, s, e, rcp))
            if fit is not None:
                eq6[e_key] = fit
    at_phi: dict[float, GroupFit] = {}
    exponent: dict[float, GroupFit] = {}
    for p_key, sel in _groups(usable, "phi").items():
        if _distinct(sel, "eps") >= 2:
            fit = attempt(f"eq7@{p_key:g}", sel,
                          lambda ph, ep, s, e: fit_eq7(ph, ep, s, e, rcp))
            if fit is not None:
                at_phi[p_key] = fit
        if _distinct(sel, "eps") >= 3:
            fit = attempt(f"eps_exponent@{p_key:g}", sel,
                          lambda ph, ep, s, e: fit_eps_exponent(ep, s, e))
            if fit is not None:
                exponent[p_key] = fit
    free: dict[str, GroupFit | None] = {"free_exponents": None, "free_exponents_phi_rcp": None}
    if free_exponents:
        for name, free_rcp in (("free_exponents", False), ("free_exponents_phi_rcp", True)):
            if not usable:
                notes[name] = "no point with a yield stress"
                continue
            free[name] = attempt(name, usable, lambda ph, ep, s, e, free_rcp=free_rcp:
                                 fit_eq7_free(ph, ep, s, e, rcp, free_phi_rcp=free_rcp))
    return PhaseDiagramFits(tuple(usable), eq7, MappingProxyType(eq6),
                            MappingProxyType(at_phi), MappingProxyType(exponent),
                            free["free_exponents"], free["free_exponents_phi_rcp"],
                            MappingProxyType(notes), scene, rcp)
