"""The flags of a measurement: made and recognised here, stored as text.

A flag qualifies a stored measurement or one of its fits.  It is stored as text, in
the results file and in the phase-diagram JSON, so the texts are a stored format: the
functions here make exactly the texts that earlier versions wrote, and recognise them.

``<component>:<fit flag>``
    A flag of the offset fit of one stress component (:func:`of_component`):
    :data:`NO_PLATEAU`, :data:`POOR_FIT`, :data:`FEW_POINTS`, :data:`BOOTSTRAP_FAILED`;
    and ``Sxy:turnover`` (:data:`TURNOVER`), the shear stress weakening at the slow
    rates of a point that does not band.
``shear_banding``, ``above_onset``, ``low_phi``
    The flow split into shear bands (:data:`SHEAR_BANDING`); the yield stress of such
    a point was fitted on the rates above its banding onset (:data:`ABOVE_ONSET`); a
    packing fraction below :data:`wetgran.constants.PHI_SHEAR_BANDS` (:data:`LOW_PHI`).
``not_stationary@<rate>``, ``energy_imbalance@<rate>``, ``banding_undecided@<rate>``
    A rate whose stationary window drifts (:func:`not_stationary`), whose energy
    balance is off (:func:`energy_imbalance`), or where more seeds band than a
    homogeneous flow of a small box would let band, in a box whose own null rate is too
    large for the banding test to decide (:func:`banding_undecided`).
``unstable: <reason> at step <N>``
    A run stopped by a run guard (:func:`unstable`).
``target_not_met: <why>``
    A target measurement that stopped without meeting its target
    (:func:`target_not_met`, :func:`is_target_not_met`).
"""

from __future__ import annotations

__all__ = [
    "ABOVE_ONSET",
    "BANDING_UNDECIDED",
    "BOOTSTRAP_FAILED",
    "ENERGY_IMBALANCE",
    "FEW_POINTS",
    "LOW_PHI",
    "NOT_STATIONARY",
    "NO_PLATEAU",
    "POOR_FIT",
    "SHEAR_BANDING",
    "TARGET_NOT_MET",
    "TURNOVER",
    "UNSTABLE",
    "at_rate",
    "banding_undecided",
    "energy_imbalance",
    "is_no_plateau",
    "is_target_not_met",
    "not_stationary",
    "of_component",
    "target_not_met",
    "unstable",
]

NO_PLATEAU = "no_plateau"
"""Fit flag: the component has no plateau at the lowest rates (no offset to extrapolate to)."""
POOR_FIT = "poor_fit"
"""Fit flag: the offset model does not describe the points within their errors."""
FEW_POINTS = "few_points"
"""Fit flag: too few rates for the model."""
BOOTSTRAP_FAILED = "bootstrap_failed"
"""Fit flag: the bootstrap of the offset over the seeds failed (the fit's error is used)."""
SHEAR_BANDING = "shear_banding"
"""The flow split into shear bands: no single yield stress (it depends on the history)."""
ABOVE_ONSET = "above_onset"
"""A banded point's ``sigma_y_above_onset``: offsets fitted on the rates faster than the
banding onset only (at least three); ``sigma_y`` itself stays withheld."""
TURNOVER = "turnover"
"""Component flag (``"Sxy:turnover"``): the magnitude of the component falls
monotonically and significantly over the slowest rates of a point that does not band
(:func:`wetgran.reduce.stress.turnover`) and whose fit of it has no plateau."""
LOW_PHI = "low_phi"
"""The packing fraction of disks (dimension 2) is below
:data:`wetgran.constants.PHI_SHEAR_BANDS`, the paper's bound; spheres have no such
bound, and their bands are found by the banding test alone."""
NOT_STATIONARY = "not_stationary"
"""Kind of :func:`not_stationary`."""
BANDING_UNDECIDED = "banding_undecided"
"""Kind of :func:`banding_undecided`."""
ENERGY_IMBALANCE = "energy_imbalance"
"""Kind of :func:`energy_imbalance`."""
UNSTABLE = "unstable"
"""Kind of :func:`unstable`."""
TARGET_NOT_MET = "target_not_met"
"""Kind of :func:`target_not_met`."""


def of_component(component: str, flag: str) -> str:
    """The flag of one component's fit as a measurement flag: ``"Sxy:no_plateau"``."""
    return f"{component}:{flag}"


def at_rate(kind: str, rate: float) -> str:
    """A flag of one shear rate: ``"<kind>@<rate>"`` (the rate with ``:g``)."""
    return f"{kind}@{rate:g}"


def not_stationary(rate: float) -> str:
    """``"not_stationary@<rate>"``: the stationary window of this rate drifts."""
    return at_rate(NOT_STATIONARY, rate)


def banding_undecided(rate: float) -> str:
    """``"banding_undecided@<rate>"``: seeds band at this rate, as many as would make a
    small box's point band, but the box's own null rate lets no count decide
    (:attr:`wetgran.analyse.banding.Banding.unresolved_rates`)."""
    return at_rate(BANDING_UNDECIDED, rate)


def energy_imbalance(rate: float) -> str:
    """``"energy_imbalance@<rate>"``: the energy balance of this rate is off."""
    return at_rate(ENERGY_IMBALANCE, rate)


def unstable(reason: str, step: int) -> str:
    """``"unstable: <reason> at step <step>"``: a run guard stopped a run."""
    return f"{UNSTABLE}: {reason} at step {step}"


def target_not_met(why: str) -> str:
    """``"target_not_met: <why>"``: a target measurement stopped short of its target."""
    return f"{TARGET_NOT_MET}: {why}"


def is_no_plateau(flag: object) -> bool:
    """Whether ``flag`` is the ``no_plateau`` flag of a component (``"<component>:no_plateau"``)."""
    return str(flag).endswith(f":{NO_PLATEAU}")


def is_target_not_met(flag: object) -> bool:
    """Whether ``flag`` is a ``target_not_met`` flag."""
    return str(flag).startswith(TARGET_NOT_MET)
