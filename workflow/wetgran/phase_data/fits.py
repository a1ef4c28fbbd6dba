"""The scaling fits of the phase-diagram document (Eqs. 6 and 7).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from ..flags import SHEAR_BANDING as FLAG_SHEAR_BANDING
from ..reduce.scaling import (
    EQ7_EXPONENTS,
    ScalingFit,
    fit_eps_exponent,
    fit_eq6,
    fit_eq7,
    fit_eq7_free,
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


def _attempt(name: str, run: Any, notes: dict[str, str]) -> Any:
    try:
        return run()
    except (ValueError, RuntimeError) as exc:
        notes[name] = str(exc).splitlines()[0]
        return None


def scaling_fits(points: Sequence[Mapping[str, Any]],
                 phi_rcp: float = PHI_RCP) -> dict[str, Any]:
    """Eq. 6 per ``eps``, Eq. 7 (``B``), ``eps`` exponents per ``phi`` and the free fits.

    Parameters
    ----------
    points
        Mappings with ``key, phi, eps, sigma_y, sigma_y_err`` (NaN or None: no number);
        the fits use the points with a finite ``sigma_y``, a positive error,
        ``0 < phi < phi_rcp``, ``eps > 0`` and without the flag ``shear_banding`` in
        ``flags`` (other flagged points with a number are included).
    phi_rcp
        Random close packing of Eqs. 6 and 7 (also the start of the free fit).

    Returns
    -------
    dict
        ``{"eq7": fit, "eq6": {eps: fit}, "eps_exponent": {phi: fit}, "free_exponents":
        fit, "free_exponents_phi_rcp": fit, "paper": {...}, "error_scaling": text,
        "not_fitted": {name: reason}}``, each fit as ``{"model", "params", "errors",
        "errors_scaled", "error_scale", "chi2", "dof", "reduced_chi2", "p_value",
        "correlation", "points"}``; a fit that is not possible is null, with its
        reason in ``not_fitted``.
    """
    usable = [p for p in points
              if math.isfinite(number(p.get("sigma_y"))) and number(p["sigma_y"]) > 0
              and math.isfinite(number(p.get("sigma_y_err"))) and number(p["sigma_y_err"]) > 0
              and 0.0 < float(p["phi"]) < phi_rcp and float(p["eps"]) > 0
              and FLAG_SHEAR_BANDING not in p.get("flags", ())]
    notes: dict[str, str] = {}

    def arrays(sel: Sequence[Mapping[str, Any]]) -> tuple[list[float], ...]:
        return ([float(p["phi"]) for p in sel], [float(p["eps"]) for p in sel],
                [float(p["sigma_y"]) for p in sel], [float(p["sigma_y_err"]) for p in sel])

    def keys(sel: Sequence[Mapping[str, Any]]) -> list[str]:
        return [str(p["key"]) for p in sel]

    out: dict[str, Any] = {"paper": {"B": PAPER_B, "B_err": PAPER_B_ERR, "phi_rcp": PHI_RCP,
                                     **EQ7_EXPONENTS}}
    phi, eps, sig, err = arrays(usable)
    eq7 = (_attempt("eq7", lambda: fit_eq7(phi, eps, sig, err, phi_rcp), notes)
           if len(usable) >= 2 else None)
    if len(usable) < 2:
        notes["eq7"] = f"needs at least 2 points with a yield stress, got {len(usable)}"
    out["eq7"] = _fit_json(eq7, keys(usable)) if eq7 is not None else None
    out["eq6"] = {}
    for e in sorted({p["eps"] for p in usable}):
        sel = [p for p in usable if p["eps"] == e]
        if len({p["phi"] for p in sel}) >= 2:
            a = arrays(sel)
            fit = _attempt(f"eq6@{e:g}", lambda a=a: fit_eq6(a[0], a[2], a[3], phi_rcp),
                           notes)
            if fit is not None:
                out["eq6"][f"{e:g}"] = _fit_json(fit, keys(sel))
    out["eps_exponent"] = {}
    for ph in sorted({p["phi"] for p in usable}):
        sel = [p for p in usable if p["phi"] == ph]
        if len({p["eps"] for p in sel}) >= 3:
            a = arrays(sel)
            fit = _attempt(f"eps_exponent@{ph:g}",
                           lambda a=a: fit_eps_exponent(a[1], a[2], a[3]), notes)
            if fit is not None:
                out["eps_exponent"][f"{ph:g}"] = _fit_json(fit, keys(sel))
    for name, free in (("free_exponents", False), ("free_exponents_phi_rcp", True)):
        fit = (_attempt(name, lambda free=free: fit_eq7_free(
            phi, eps, sig, err, phi_rcp, free_phi_rcp=free), notes) if usable else None)
        if not usable:
            notes[name] = "no point with a yield stress"
        out[name] = _fit_json(fit, keys(usable)) if fit is not None else None
    out["error_scaling"] = (
        "errors: statistical (weighted least squares with the absolute sigma_y errors); "
        "errors_scaled = errors * error_scale, error_scale = sqrt(chi2/dof) if that "
        "exceeds 1, else 1 (scatter beyond the stated errors inflates them; never shrunk)")
    out["not_fitted"] = notes
    return out


