"""Principal stresses, the von Mises yield stress and seed averages.

The offsets ``S_ab(0)`` of the stress components at vanishing shear rate define a point
on the yield envelope (paper, Fig. 1); the yield stress follows from the principal
stresses (Eq. 1) through the von Mises criterion for plane stress (Eq. 2).

Quadratic forms
---------------
With ``s = (Sxx, Syy, Sxy)`` both the von Mises stress and the radius of Mohr's circle
are square roots of positive (semi-)definite quadratic forms,

.. math::

    \\sigma_y^2 = s^T M s = S_{xx}^2 + S_{yy}^2 - S_{xx} S_{yy} + 3 S_{xy}^2,
    \\qquad R^2 = s^T N s = \\left(\\frac{S_{xx} - S_{yy}}{2}\\right)^2 + S_{xy}^2,

and :math:`\\sigma_{1,2} = (S_{xx} + S_{yy})/2 \\pm R`.  The gradients used for linear
error propagation are therefore ``M s / sigma_y`` and ``N s / R``.

Stresses of spheres
-------------------
In three dimensions (``model.dimension = 3``) the stress tensor has six components,
:data:`COMPONENTS_3D`; the principal stresses ``sigma1 >= sigma2 >= sigma3`` are the
eigenvalues of the full symmetric 3x3 tensor (:func:`principal_stresses_3d`) and the
yield stress is the three-dimensional von Mises stress (:func:`von_mises_3d`),

.. math::

    \\sigma_y^2 = \\tfrac12\\left[(\\sigma_1 - \\sigma_2)^2 + (\\sigma_2 - \\sigma_3)^2
    + (\\sigma_3 - \\sigma_1)^2\\right],

again the square root of a quadratic form of the components (:func:`yield_stress_3d`).
With ``sigma3 = 0`` it is Eq. 2: the plane-stress criterion of the disks is the
special case of a vanishing third principal stress.  The error of a principal stress
is propagated with its gradient ``n n^T`` (``n`` its unit eigenvector).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "COMPONENTS",
    "COMPONENTS_3D",
    "TURNOVER_COMPONENT",
    "TURNOVER_RATES",
    "TURNOVER_Z",
    "YieldStress",
    "YieldStress3D",
    "components",
    "principal_stresses",
    "principal_stresses_3d",
    "seed_average",
    "turnover",
    "von_mises",
    "von_mises_3d",
    "von_mises_from_components",
    "yield_stress",
    "yield_stress_3d",
]

COMPONENTS: tuple[str, str, str] = ("Sxx", "Syy", "Sxy")
"""Order of the stress components in vectors and covariance matrices."""
COMPONENTS_3D: tuple[str, ...] = (*COMPONENTS, "Szz", "Sxz", "Syz")
"""Their order in three dimensions: those of the disks, then the other three."""
TURNOVER_COMPONENT = "Sxy"
"""The component whose weakening at the slow rates :func:`turnover` tests."""
TURNOVER_RATES = 3
"""The slowest rates over which :func:`turnover` looks for a monotone fall."""
TURNOVER_Z = 2.0
"""The fall of :func:`turnover` must exceed this many of its standard errors."""

_M_VON_MISES: NDArray[np.float64] = np.array(
    [[1.0, -0.5, 0.0], [-0.5, 1.0, 0.0], [0.0, 0.0, 3.0]]
)
_N_MOHR: NDArray[np.float64] = np.array(
    [[0.25, -0.25, 0.0], [-0.25, 0.25, 0.0], [0.0, 0.0, 1.0]]
)
_MEAN_NORMAL: NDArray[np.float64] = np.array([0.5, 0.5, 0.0])
# sigma_y^2 = xx^2 + yy^2 + zz^2 - xx yy - yy zz - zz xx + 3 (xy^2 + xz^2 + yz^2), in the
# order of COMPONENTS_3D (xx, yy, xy, zz, xz, yz)
_M_VON_MISES_3D: NDArray[np.float64] = np.array([
    [1.0, -0.5, 0.0, -0.5, 0.0, 0.0],
    [-0.5, 1.0, 0.0, -0.5, 0.0, 0.0],
    [0.0, 0.0, 3.0, 0.0, 0.0, 0.0],
    [-0.5, -0.5, 0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 3.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 3.0],
])


def components(dimension: int) -> tuple[str, ...]:
    """The stress components of ``dimension`` 2 (:data:`COMPONENTS`) or 3
    (:data:`COMPONENTS_3D`)."""
    return COMPONENTS_3D if dimension == 3 else COMPONENTS


def _scalar_or_array(a: NDArray[np.float64]) -> NDArray[np.float64] | float:
    return float(a) if a.ndim == 0 else a


def principal_stresses(
    sxx: ArrayLike, syy: ArrayLike, sxy: ArrayLike
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float]:
    """Principal stresses of a 2-D symmetric stress tensor (paper, Eq. 1).

    .. math::

        \\sigma_{1,2} = \\frac{S_{xx} + S_{yy}}{2}
        \\pm \\sqrt{\\left(\\frac{S_{xx} - S_{yy}}{2}\\right)^2 + S_{xy}^2}

    Parameters
    ----------
    sxx, syy, sxy : array_like
        Stress components; broadcast against each other.

    Returns
    -------
    sigma1, sigma2 : float or ndarray
        Principal stresses with ``sigma1 >= sigma2`` (floats for scalar input).
    """
    xx, yy, xy = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (sxx, syy, sxy)))
    centre = 0.5 * (xx + yy)
    radius = np.hypot(0.5 * (xx - yy), xy)
    return _scalar_or_array(centre + radius), _scalar_or_array(centre - radius)


def von_mises(sigma1: ArrayLike, sigma2: ArrayLike) -> NDArray[np.float64] | float:
    """Von Mises stress for plane stress (paper, Eq. 2).

    .. math:: \\sigma_y = \\sqrt{\\sigma_1^2 + \\sigma_2^2 - \\sigma_1 \\sigma_2}

    Parameters
    ----------
    sigma1, sigma2 : array_like
        Principal stresses (broadcast).

    Returns
    -------
    float or ndarray
        ``sigma_y >= 0``.
    """
    s1 = np.asarray(sigma1, dtype=float)
    s2 = np.asarray(sigma2, dtype=float)
    # s1^2 + s2^2 - s1 s2 = (s1 - s2/2)^2 + 3 s2^2 / 4: a sum of squares, never < 0
    return _scalar_or_array(np.sqrt((s1 - 0.5 * s2) ** 2 + 0.75 * s2**2))


def von_mises_from_components(
    sxx: ArrayLike, syy: ArrayLike, sxy: ArrayLike
) -> NDArray[np.float64] | float:
    """Von Mises stress directly from the Cartesian components.

    Uses the identity (Eqs. 1 and 2 combined)

    .. math:: \\sigma_y^2 = S_{xx}^2 + S_{yy}^2 - S_{xx} S_{yy} + 3 S_{xy}^2 .

    Parameters
    ----------
    sxx, syy, sxy : array_like
        Stress components (broadcast).

    Returns
    -------
    float or ndarray
        ``sigma_y >= 0``.
    """
    xx, yy, xy = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (sxx, syy, sxy)))
    return _scalar_or_array(np.sqrt((xx - 0.5 * yy) ** 2 + 0.75 * yy**2 + 3.0 * xy**2))


def principal_stresses_3d(
    sxx: float, syy: float, szz: float, sxy: float, sxz: float, syz: float
) -> tuple[float, float, float]:
    """Principal stresses of a 3-D symmetric stress tensor, ``sigma1 >= sigma2 >= sigma3``.

    The eigenvalues of ``[[Sxx, Sxy, Sxz], [Sxy, Syy, Syz], [Sxz, Syz, Szz]]``.
    """
    values = np.linalg.eigvalsh(_tensor_3d(np.array([sxx, syy, sxy, szz, sxz, syz])))
    return float(values[2]), float(values[1]), float(values[0])


def von_mises_3d(sigma1: ArrayLike, sigma2: ArrayLike,
                 sigma3: ArrayLike) -> NDArray[np.float64] | float:
    """Von Mises stress in three dimensions.

    .. math::

        \\sigma_y = \\sqrt{\\tfrac12\\left[(\\sigma_1 - \\sigma_2)^2
        + (\\sigma_2 - \\sigma_3)^2 + (\\sigma_3 - \\sigma_1)^2\\right]}

    With ``sigma3 = 0`` this is :func:`von_mises` (Eq. 2, plane stress).

    Parameters
    ----------
    sigma1, sigma2, sigma3 : array_like
        Principal stresses (broadcast; any order).

    Returns
    -------
    float or ndarray
        ``sigma_y >= 0``.
    """
    s1, s2, s3 = (np.asarray(a, dtype=float) for a in (sigma1, sigma2, sigma3))
    return _scalar_or_array(np.sqrt(0.5 * ((s1 - s2) ** 2 + (s2 - s3) ** 2 + (s3 - s1) ** 2)))


def _tensor_3d(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """The symmetric 3x3 tensor of a vector in the order of :data:`COMPONENTS_3D`."""
    xx, yy, xy, zz, xz, yz = s
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _norm_gradient(s: NDArray[np.float64], form: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Gradient of ``sqrt(s^T form s)``, or None where it is not differentiable (zero)."""
    norm = float(np.sqrt(s @ form @ s))
    if norm == 0.0:
        return None
    return form @ s / norm


def _propagate(
    cov: NDArray[np.float64],
    s: NDArray[np.float64],
    form: NDArray[np.float64],
    linear: NDArray[np.float64] | None = None,
    sign: float = 1.0,
) -> float:
    """Standard error of ``linear . s + sign * sqrt(s^T form s)`` by linear propagation.

    At ``s^T form s = 0`` the square root is not differentiable; its variance is then
    replaced by the second-order (RMS) value ``tr(form cov)`` and added to the variance
    of the linear part.
    """
    lin = np.zeros(len(s)) if linear is None else linear
    grad = _norm_gradient(s, form)
    if grad is None:
        var = lin @ cov @ lin + float(np.trace(form @ cov))
    else:
        g = lin + sign * grad
        var = g @ cov @ g
    return float(np.sqrt(max(var, 0.0)))


@dataclass(frozen=True)
class YieldStress:
    """Yield stress and principal stresses with their standard errors.

    Attributes
    ----------
    sigma_y, sigma_y_err : float
        Von Mises yield stress (Eq. 2) and its standard error.
    sigma1, sigma1_err, sigma2, sigma2_err : float
        Principal stresses (Eq. 1, ``sigma1 >= sigma2``) and their standard errors.
    """

    sigma_y: float
    sigma_y_err: float
    sigma1: float
    sigma1_err: float
    sigma2: float
    sigma2_err: float

    def to_dict(self) -> dict[str, float]:
        """Plain-float dictionary for JSON or HDF5 attributes."""
        return {
            "sigma_y": float(self.sigma_y),
            "sigma_y_err": float(self.sigma_y_err),
            "sigma1": float(self.sigma1),
            "sigma1_err": float(self.sigma1_err),
            "sigma2": float(self.sigma2),
            "sigma2_err": float(self.sigma2_err),
        }


def yield_stress(
    offsets: Mapping[str, tuple[float, float]], cov: ArrayLike | None = None
) -> YieldStress:
    """Yield stress from the stress offsets at vanishing shear rate.

    Errors are propagated linearly with the analytic gradients (module docstring),
    ``var(f) = grad(f)^T C grad(f)``, valid when the errors are small compared with the
    stresses.  At a non-differentiable point (``sigma_y = 0`` or an isotropic tensor
    for ``sigma_{1,2}``) the second-order RMS value is used instead.

    Parameters
    ----------
    offsets : Mapping[str, tuple[float, float]]
        ``{"Sxx": (value, error), "Syy": (value, error), "Sxy": (value, error)}``;
        further keys are ignored.  Errors must be finite and non-negative.
    cov : array_like, optional
        Full 3x3 covariance of ``(Sxx, Syy, Sxy)``, e.g. when the offsets come from
        fits on the same simulations.  Its diagonal must equal the squared errors
        (relative tolerance 1e-6).  Default: ``diag(error**2)`` (uncorrelated).

    Returns
    -------
    YieldStress

    Raises
    ------
    ValueError
        If ``offsets`` lacks a component or holds non-finite values or negative errors,
        or if ``cov`` is not a symmetric positive semi-definite 3x3 matrix consistent
        with the errors.
    """
    s, c = _offsets_and_cov(offsets, cov, COMPONENTS)
    sigma1, sigma2 = principal_stresses(*s)
    return YieldStress(
        sigma_y=float(von_mises_from_components(*s)),
        sigma_y_err=_propagate(c, s, _M_VON_MISES),
        sigma1=float(sigma1),
        sigma1_err=_propagate(c, s, _N_MOHR, _MEAN_NORMAL, +1.0),
        sigma2=float(sigma2),
        sigma2_err=_propagate(c, s, _N_MOHR, _MEAN_NORMAL, -1.0),
    )


def _offsets_and_cov(offsets: Mapping[str, tuple[float, float]], cov: ArrayLike | None,
                     names: tuple[str, ...]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The vector of the offsets of ``names`` and their covariance, checked (see
    :func:`yield_stress`)."""
    n = len(names)
    missing = [k for k in names if k not in offsets]
    if missing:
        raise ValueError(f"offsets is missing the stress component(s) {missing}")
    try:
        pairs = np.array([[float(v) for v in offsets[k]] for k in names])
    except (TypeError, ValueError) as exc:
        raise ValueError("offsets must map each component to a (value, error) pair") from exc
    if pairs.shape != (n, 2):
        raise ValueError("offsets must map each component to a (value, error) pair")
    s, err = pairs[:, 0], pairs[:, 1]
    if not np.all(np.isfinite(pairs)) or np.any(err < 0):
        raise ValueError(f"offsets must hold finite values and non-negative errors, got {pairs}")
    if cov is None:
        c = np.diag(err**2)
    else:
        c = np.asarray(cov, dtype=float)
        if c.shape != (n, n) or not np.all(np.isfinite(c)) or not np.allclose(c, c.T):
            raise ValueError(f"cov must be a finite symmetric {n}x{n} matrix")
        if np.linalg.eigvalsh(c).min() < -1e-12 * max(float(np.abs(c).max()), 1e-300):
            raise ValueError("cov must be positive semi-definite")
        if not np.allclose(np.diag(c), err**2, rtol=1e-6, atol=0.0):
            raise ValueError("the diagonal of cov must equal the squared errors in offsets")
    return s, c


@dataclass(frozen=True)
class YieldStress3D:
    """Yield stress of spheres: the von Mises stress of three dimensions and all three
    principal stresses.

    Attributes
    ----------
    yield_stress : YieldStress
        ``sigma_y`` (:func:`von_mises_3d`), ``sigma1`` (the largest) and ``sigma2`` (the
        middle principal stress), with their standard errors.
    sigma3, sigma3_err : float
        The smallest principal stress and its standard error.
    """

    yield_stress: YieldStress
    sigma3: float
    sigma3_err: float


def yield_stress_3d(
    offsets: Mapping[str, tuple[float, float]], cov: ArrayLike | None = None
) -> YieldStress3D:
    """Yield stress of spheres from the offsets of the six components at vanishing rate.

    As :func:`yield_stress`, with the components :data:`COMPONENTS_3D` (``cov`` 6x6 in
    that order), the principal stresses of :func:`principal_stresses_3d` and the von
    Mises stress of :func:`von_mises_3d`.  The error of a principal stress is
    propagated with its gradient ``n n^T``; where two principal stresses coincide the
    gradient is that of one eigenvector of the pair (the propagation is then only
    approximate).

    Raises
    ------
    ValueError
        As :func:`yield_stress`.
    """
    s, c = _offsets_and_cov(offsets, cov, COMPONENTS_3D)
    values, vectors = np.linalg.eigh(_tensor_3d(s))
    errors = []
    for k in range(3):
        n = vectors[:, k]
        grad = np.array([n[0] ** 2, n[1] ** 2, 2 * n[0] * n[1], n[2] ** 2, 2 * n[0] * n[2],
                         2 * n[1] * n[2]])
        errors.append(float(np.sqrt(max(grad @ c @ grad, 0.0))))
    sigma_y = float(np.sqrt(max(s @ _M_VON_MISES_3D @ s, 0.0)))
    ys = YieldStress(sigma_y=sigma_y, sigma_y_err=_propagate(c, s, _M_VON_MISES_3D),
                     sigma1=float(values[2]), sigma1_err=errors[2],
                     sigma2=float(values[1]), sigma2_err=errors[1])
    return YieldStress3D(ys, float(values[0]), errors[0])


def seed_average(
    values: ArrayLike, errors: ArrayLike | None = None, *, floor: bool = False
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float]:
    """Mean over independent seeds (initial conditions) with its standard error.

    For ``n >= 2`` seeds the error is the standard error from the seed scatter,
    ``std(values, ddof=1) / sqrt(n)``, which already contains the time-averaging noise
    of each seed.  For a single seed it is that seed's (block) error; in general the
    combined block error ``sqrt(sum(errors**2)) / n`` reduces to it.

    Parameters
    ----------
    values : array_like
        Shape ``(n_seeds, ...)``; seeds along axis 0.
    errors : array_like, optional
        Per-seed standard errors, broadcastable to ``values``.  Required if
        ``n_seeds == 1``.
    floor : bool, optional
        With ``n >= 2`` seeds and ``errors`` given, never report less than the
        combined block error: the scatter of a few seeds is itself very
        uncertain (with 4 seeds its relative error is about 40 %), so the
        larger of the two estimates is the honest one.  Default ``False``.

    Returns
    -------
    mean, error : float or ndarray
        Shape ``values.shape[1:]`` (floats for 1-D input).

    Raises
    ------
    ValueError
        If ``values`` is empty or not finite, or ``errors`` is missing for a single seed,
        does not broadcast or is negative.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim == 0 or v.shape[0] == 0:
        raise ValueError("values must have at least one seed along axis 0")
    if not np.all(np.isfinite(v)):
        raise ValueError("values contains NaN or infinite values")
    n = v.shape[0]
    e: NDArray[np.float64] | None = None
    if errors is not None:
        try:
            e = np.broadcast_to(np.asarray(errors, dtype=float), v.shape)
        except ValueError as exc:
            raise ValueError(f"errors does not broadcast to values shape {v.shape}") from exc
        if not np.all(np.isfinite(e)) or np.any(e < 0):
            raise ValueError("errors must be finite and non-negative")
    mean = v.mean(axis=0)
    if n == 1 and e is None:
        raise ValueError("errors is required when values holds a single seed")
    block = np.sqrt(np.sum(e**2, axis=0)) / n if e is not None else None
    if n >= 2:
        err = v.std(axis=0, ddof=1) / np.sqrt(n)
        if floor and block is not None:
            err = np.maximum(err, block)
    else:
        err = block
    return _scalar_or_array(np.asarray(mean)), _scalar_or_array(np.asarray(err))


def turnover(rates: ArrayLike, values: ArrayLike, errors: ArrayLike, *,
             n_last: int = TURNOVER_RATES, z: float = TURNOVER_Z) -> bool:
    """Whether the magnitude of a stress curve weakens at its slowest rates.

    A yield-stress curve approaches its offset from above and levels off: the fall of
    ``|S|`` per unit of ``ln(rate)`` shrinks towards the slow end.  A curve turns over
    when, of its ``n_last`` slowest rates ordered from fast to slow,

    1. ``|S|`` falls at every step, ``|S_0| > |S_1| > ... > |S_last|``;
    2. the whole fall exceeds ``z`` standard errors of the difference,
       ``|S_0| - |S_last| > z * sqrt(err_0**2 + err_last**2)`` (independent errors
       of the seed averages at the two rates);
    3. it does not level off: the fall per unit of ``ln(rate)`` of the last step is at
       least that of the step before it.

    Parameters
    ----------
    rates, values, errors : array_like
        The rates (any order), the curve and its standard errors.
    n_last : int, optional
        Slowest rates to look at (at least 3; default :data:`TURNOVER_RATES`).
    z : float, optional
        Significance of the fall in standard errors (default :data:`TURNOVER_Z`).

    Returns
    -------
    bool
        False with fewer than ``n_last`` rates or a non-finite value among them.

    Raises
    ------
    ValueError
        If ``n_last < 3`` or the arrays differ in length.
    """
    if n_last < 3:
        raise ValueError(f"n_last = {n_last} is below 3: a turnover needs two steps, "
                         "give 3 or more")
    r, v, e = (np.asarray(a, dtype=float).ravel() for a in (rates, values, errors))
    if not r.size == v.size == e.size:
        raise ValueError(f"rates, values and errors have {r.size}, {v.size} and {e.size} "
                         "entries: give one value and one error per rate")
    if r.size < n_last:
        return False
    order = np.argsort(-r, kind="stable")[-n_last:]  # the slowest, fast to slow
    rate, mag, err = r[order], np.abs(v[order]), e[order]
    if not (np.all(np.isfinite(mag)) and np.all(np.isfinite(err)) and np.all(rate > 0)):
        return False
    falls = -np.diff(mag)
    slopes = falls / np.diff(-np.log(rate))
    significant = float(mag[0] - mag[-1]) > z * math.hypot(err[0], err[-1])
    return bool(np.all(falls > 0) and significant and slopes[-1] >= slopes[-2])
