"""The pieces of the report shared by its figures and its markdown.

The formatting of ``value +- error`` and the phase-diagram analysis (Eqs. 6 and 7):
the prefactors ``K``, ``C`` and ``B`` and the exponent ``a``, read from the results
file's ``/phase_diagram`` or fitted here with :mod:`wetgran.reduce.scaling`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from ..reduce.scaling import ScalingFit, ScalingPoint, eq6_or_nan, eq7_basis, fit_phase_diagram
from ..results.schema import Measurement, PhaseDiagram
from ..scene import PAPER_SCENE, Scene

__all__ = [
    "FITTED",
    "FROM_FILE",
    "Prefactor",
    "Scaling",
    "eq7_prediction",
    "format_pm",
    "group_by",
    "is_flagged",
    "scaling",
]


# --------------------------------------------------------------------------------------
# formatting
# --------------------------------------------------------------------------------------


def format_pm(value: float, error: float, digits: int = 2) -> str:
    """Format ``value +- error`` with ``digits`` significant digits of the error.

    The value is rounded to the decimal place of the error's last shown digit, e.g.
    ``format_pm(9.1234, 1.1) == "9.1 ± 1.1"`` and ``format_pm(4.4803, 0.03) ==
    "4.480 ± 0.030"``.  Magnitudes below ``1e-3`` or from ``1e5`` on use a common power
    of ten, ``"(1.23 ± 0.12)e-05"``.

    Parameters
    ----------
    value, error : float
        The number and its standard error.
    digits : int, optional
        Significant digits of the error (default 2).

    Returns
    -------
    str
        ``"n/a"`` for a non-finite value; the value alone (4 significant digits) for a
        non-finite or negative error; ``"<value> ± 0"`` for a zero error.
    """
    if not math.isfinite(value):
        return "n/a"
    if not math.isfinite(error) or error < 0:
        return f"{value:.4g}"
    if error == 0:
        return f"{value:.4g} ± 0"
    error_exponent = math.floor(math.log10(error))
    exponent = math.floor(math.log10(max(abs(value), error)))
    if exponent < -3 or exponent >= 5:
        decimals = max(0, digits - 1 - (error_exponent - exponent))
        scale = 10.0**exponent
        return f"({value / scale:.{decimals}f} ± {error / scale:.{decimals}f})e{exponent:+03d}"
    decimals = max(0, digits - 1 - error_exponent)
    return f"{value:.{decimals}f} ± {error:.{decimals}f}"



def is_flagged(m: Measurement) -> bool:
    """Whether ``m`` carries a flag of its own or of one of its fits (open symbols, Figs. 3--5)."""
    return bool(m.all_flags)


# --------------------------------------------------------------------------------------
# scaling analysis (Eqs. 6 and 7)
# --------------------------------------------------------------------------------------


def eq7_prediction(phi: float, eps: float, B: float = PAPER_B,
                   B_err: float = PAPER_B_ERR, phi_rcp: float = PHI_RCP) -> tuple[float, float]:
    """Yield stress predicted by Eq. 7, ``B eps**(1/2) (phi/(phi_rcp - phi))**(2/3) phi**2``.

    Parameters
    ----------
    phi, eps : float
        Packing fraction and capillary bridge energy.
    B, B_err : float, optional
        Prefactor and its error (default the paper's ``9.1 +- 1.1``).
    phi_rcp : float, optional
        Random close packing of the scene (default the paper's 0.84).

    Returns
    -------
    prediction, error : float
        The error is that of ``B`` alone; both are NaN unless ``0 < phi < phi_rcp`` and
        ``eps > 0``.
    """
    basis = eq7_basis(phi, eps, phi_rcp)
    return B * basis, B_err * basis


@dataclass(frozen=True)
class Prefactor:
    """A scaling prefactor with its error and where it comes from.

    Attributes
    ----------
    value, error : float
    source : str
        ``"phase_diagram"`` (read from the file) or ``"fitted here"``
        (:mod:`wetgran.reduce.scaling`).
    chi2 : float
        Chi-square of the fit (NaN if unknown).
    dof : int
        Degrees of freedom (-1 if unknown).
    """

    value: float
    error: float
    source: str
    chi2: float = math.nan
    dof: int = -1

    def chi2_text(self) -> str:
        """``"χ²/dof = 1.23 / 4"``, ``"χ² = 1.23"`` (dof unknown) or ``"χ² n/a"``."""
        if not math.isfinite(self.chi2):
            return "χ² n/a"
        if self.dof < 0:
            return f"χ² = {self.chi2:.2f}"
        return f"χ²/dof = {self.chi2:.2f} / {self.dof}"


FROM_FILE = "phase_diagram"
FITTED = "fitted here"


def _prefactor(fit: ScalingFit, source: str = FITTED) -> Prefactor:
    return Prefactor(fit.prefactor, fit.prefactor_err, source, fit.chi2, fit.dof)


def group_by(ms: Sequence[Measurement], attr: str) -> dict[float, list[Measurement]]:
    """The measurements by their value of ``attr`` (10 significant digits), in its order.

    Parameters
    ----------
    ms : sequence of Measurement
    attr : str
        ``"phi"`` or ``"eps"``.

    Returns
    -------
    dict[float, list[Measurement]]
        Sorted by the value; each list in the order of ``ms``.
    """
    groups: dict[float, list[Measurement]] = {}
    for m in ms:
        groups.setdefault(float(f"{getattr(m, attr):.10g}"), []).append(m)
    return dict(sorted(groups.items()))


@dataclass(frozen=True, eq=False)
class Scaling:
    """The phase-diagram analysis shared by the figures and the markdown."""

    by_eps: dict[float, list[Measurement]]  # eps groups with >= 2 distinct phi
    by_phi: dict[float, list[Measurement]]  # phi groups with >= 2 distinct eps > 0
    K: dict[float, Prefactor]  # Eq. 6 prefactor by eps
    C: dict[float, Prefactor]  # sigma_y = C eps^(1/2) by phi
    exponent: dict[float, Prefactor]  # sigma_y = C eps^a by phi (>= 3 eps)
    B: Prefactor | None  # used in Fig. 5 (phase diagram, else fitted)
    B_refit: Prefactor | None  # always fitted here
    scene: Scene = PAPER_SCENE  # of the measurements; its phi_rcp is that of the fits


def scaling(ms: Sequence[Measurement], pd: PhaseDiagram | None) -> Scaling:
    """The phase-diagram analysis of ``ms``: prefactors read from ``pd`` or fitted here.

    Parameters
    ----------
    ms : sequence of Measurement
        The measurements of the report, of one scene (that of their names).
    pd : PhaseDiagram or None
        The stored phase-diagram fit (``/phase_diagram`` or the JSON export), if any;
        its ``K`` and ``B`` take precedence over those fitted here if it was fitted
        with the ``phi_rcp`` of the measurements' scene (a group fitted with another,
        e.g. the 0.84 of disks for spheres before the scene's was used, is not taken).

    Returns
    -------
    Scaling

    Raises
    ------
    ValueError
        If the measurements are of more than one scene.
    """
    by_eps = {e: g for e, g in group_by(ms, "eps").items() if len({m.phi for m in g}) >= 2}
    by_phi = {p: g for p, g in group_by(ms, "phi").items()
              if len({m.eps for m in g if m.eps > 0}) >= 2}
    fits = fit_phase_diagram([ScalingPoint(m.key, m.phi, m.eps, m.sigma_y, m.sigma_y_err,
                                           m.flags) for m in ms], free_exponents=False)
    if pd is not None and pd.phi_rcp != fits.phi_rcp:
        pd = None
    K: dict[float, Prefactor] = {}
    for eps in group_by(ms, "eps"):
        stored = pd.K_for(eps) if pd is not None else None
        if stored is not None:
            K[eps] = Prefactor(*stored, FROM_FILE)
        elif eps in fits.eq6:
            K[eps] = _prefactor(fits.eq6[eps].fit)
    C: dict[float, Prefactor] = {}
    for phi, g in fits.eq7_at_phi.items():
        f = eq6_or_nan(phi, fits.phi_rcp)
        C[phi] = Prefactor(g.fit.prefactor * f, g.fit.prefactor_err * f, FITTED, g.fit.chi2,
                           g.fit.dof)
    exponent = {phi: Prefactor(g.fit.params["exponent"], g.fit.param_errors["exponent"],
                               FITTED, g.fit.chi2, g.fit.dof)
                for phi, g in fits.eps_exponent.items()}
    refit = _prefactor(fits.eq7.fit) if fits.eq7 is not None else None
    B = refit
    if pd is not None and math.isfinite(pd.B):
        B = Prefactor(pd.B, pd.B_err, FROM_FILE, pd.chi2)
    return Scaling(by_eps, by_phi, K, C, exponent, B, refit, fits.scene)
