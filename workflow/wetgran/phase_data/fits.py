"""The scaling fits of the phase-diagram document (Eqs. 6 and 7).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from ..reduce.scaling import (
    EQ7_EXPONENTS,
    GroupFit,
    ScalingFit,
    ScalingPoint,
    fit_phase_diagram,
)
from .common import clean, number

__all__ = [
    "scaling_fits",
]


# --------------------------------------------------------------------------------------
# scaling fits (Eqs. 6 and 7)
# --------------------------------------------------------------------------------------


def _fit_json(fit: ScalingFit, keys: Sequence[str]) -> dict[str, Any]:
    return clean({
        "model": fit.model,
        "params": dict(fit.params),
        "errors": dict(fit.param_errors),
        "errors_scaled": {n: fit.scaled_error(n) for n in fit.params},
        "error_scale": fit.error_scale,
        "chi2": fit.chi2, "dof": fit.dof, "reduced_chi2": fit.reduced_chi2,
        "p_value": fit.p_value,
        "correlation": {n: dict(row) for n, row in fit.correlation.items()},
        "points": list(keys),
    })


def _point(p: Mapping[str, Any]) -> ScalingPoint:
    """A point of the document as the scaling fits read it (null numbers are NaN)."""
    return ScalingPoint(str(p["key"]), float(p["phi"]), float(p["eps"]),
                        number(p.get("sigma_y")), number(p.get("sigma_y_err")),
                        tuple(p.get("flags", ())))


def _fits_json(fits: Mapping[float, GroupFit]) -> dict[str, Any]:
    return {f"{value:g}": _fit_json(g.fit, g.keys) for value, g in fits.items()}


def scaling_fits(points: Sequence[Mapping[str, Any]],
                 phi_rcp: float | None = None) -> dict[str, Any]:
    """Eq. 6 per ``eps``, Eq. 7 (``B``), ``eps`` exponents per ``phi`` and the free fits.

    The fits are those of :func:`wetgran.reduce.scaling.fit_phase_diagram`, over the
    points that count by its one rule (:func:`wetgran.reduce.scaling.counts_in_scaling`).

    Parameters
    ----------
    points
        Mappings with ``key, phi, eps, sigma_y, sigma_y_err`` and ``flags`` (NaN or
        None: no number), of one scene (that of their ``key``).
    phi_rcp
        Random close packing of Eqs. 6 and 7 (also the start of the free fit); default
        that of the points' scene (:attr:`wetgran.scene.Scene.phi_rcp`).

    Returns
    -------
    dict
        ``{"eq7": fit, "eq6": {eps: fit}, "eps_exponent": {phi: fit}, "free_exponents":
        fit, "free_exponents_phi_rcp": fit, "paper": {...}, "error_scaling": text,
        "not_fitted": {name: reason}}``, each fit as ``{"model", "params", "errors",
        "errors_scaled", "error_scale", "chi2", "dof", "reduced_chi2", "p_value",
        "correlation", "points"}``; a fit that is not possible is null, with its
        reason in ``not_fitted``.

    Raises
    ------
    ValueError
        If the points are of more than one scene.
    """
    fits = fit_phase_diagram([_point(p) for p in points], phi_rcp)

    def one(g: GroupFit | None) -> dict[str, Any] | None:
        return _fit_json(g.fit, g.keys) if g is not None else None

    out: dict[str, Any] = {"paper": {"B": PAPER_B, "B_err": PAPER_B_ERR, "phi_rcp": PHI_RCP,
                                     **EQ7_EXPONENTS}}
    out["eq7"] = one(fits.eq7)
    out["eq6"] = _fits_json(fits.eq6)
    out["eps_exponent"] = _fits_json(fits.eps_exponent)
    out["free_exponents"] = one(fits.free_exponents)
    out["free_exponents_phi_rcp"] = one(fits.free_exponents_phi_rcp)
    out["error_scaling"] = (
        "errors: statistical (weighted least squares with the absolute sigma_y errors); "
        "errors_scaled = errors * error_scale, error_scale = sqrt(chi2/dof) if that "
        "exceeds 1, else 1 (scatter beyond the stated errors inflates them; never shrunk)")
    out["not_fitted"] = {k: v for k, v in fits.not_fitted.items() if not k.startswith("eq7@")}
    return out


