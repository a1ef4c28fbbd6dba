r"""The granular contacts of a model with friction or restitution: the mapping to LAMMPS.

With ``friction > 0`` or ``restitution < 1`` (:attr:`ModelParams.granular`) the
contacts are those of LAMMPS's ``granular`` pair style, composed with the bridges of
``hertz/capillary`` through ``pair_style hybrid/overlay``; ``hertz/capillary`` then
runs with ``C = 0`` (bridges only) and ``granular`` gives the normal repulsion, the
tangential force and the normal damping:

* normal: ``hertz`` with :math:`F_n = k_n \sqrt{R_{ij}}\,\delta^{3/2}`,
  :math:`R_{ij} = R_i R_j / (R_i + R_j)`.  Eq. 3 of the paper is
  :math:`F_n = C \sqrt{R_{ij}}\,\delta^{n}`: the prefactor :math:`\sqrt{R_{ij}}` of
  Eq. 3b is the same, the exponent is not (LAMMPS's normal models are linear,
  Hertz's 3/2, or Hertz's with adhesion).  :func:`hertz_stiffness` takes the
  :math:`k_n` that gives the same force ``Fc`` at the same overlap for a pair of
  two particles of the mean diameter (:math:`R_{ij} = D/4`): at the overlap
  :math:`\delta_c = (F_c / (C \sqrt{D/4}))^{1/n}`,
  :math:`k_n = C\,\delta_c^{\,n - 3/2}`.  At ``n = 3/2`` the two laws are the same;
  at the paper's ``n = 1/2`` the Hertz law is softer below ``Fc`` (its overlap grows
  as :math:`F^{2/3}`, not :math:`F^2`) and stiffer above, and a pair of other radii
  reaches ``Fc`` at an overlap :math:`(R_{ij}/(D/4))^{-1/3}\,\delta_c` instead of
  :math:`(R_{ij}/(D/4))^{-1}\,\delta_c`.

  The mapping is the same for disks and spheres, because both laws are: the pair loop
  of ``hertz/capillary`` computes Eq. 3 with the same :math:`R_{ij}` in two and three
  dimensions, and ``granular hertz`` is :math:`F_n = k_n\,a\,\delta` with the contact
  radius :math:`a = \sqrt{R_{ij}\delta}` in both, a force, not a force per length
  (there is no line-contact form for disks).  Two spheres of the mean diameter
  therefore feel ``Fc`` at the same :math:`\delta_c` as two disks, with the same
  :math:`k_n` and :math:`k_t`; only the masses (per volume instead of per area) and
  the moments of inertia differ.
* tangential: ``linear_history`` with stiffness :math:`k_t = F_c / \delta_c` (the
  secant normal stiffness at ``Fc``, 2/3 of the tangent one, within Mindlin's ratio
  :math:`2(1-\nu)/(2-\nu)` of 2/3 to 1), no tangential damping, and the Coulomb
  limit :math:`|F_t| \le \mu F_n`; :math:`F_t = -k_t \xi` at every step, so the
  energy stored in the tangential spring is :math:`|F_t|^2 / (2 k_t)`.
* damping: ``coeff_restitution`` with the restitution ``e`` (a head-on collision
  rebounds with ``e`` times its approach speed); ``e = 1`` gives no damping force.

The particles rotate: disks with ``fix nve/sphere disc`` (moment of inertia
:math:`m R^2 / 2`, about z alone), spheres with ``fix nve/sphere`` (:math:`2 m R^2 / 5`,
about every axis); the ghost atoms carry velocities (``comm_modify vel yes``), and the
bridge cutoff ``R_i + R_j + s_c`` of ``hertz/capillary`` sets the neighbour list of both
styles.
"""

import math
from dataclasses import dataclass

from .sections import ModelParams

__all__ = ["GranularContact", "granular_contact", "hertz_stiffness", "matched_overlap"]


def matched_overlap(model: ModelParams) -> float:
    """The overlap :math:`\\delta_c` at which Eq. 3 gives the force ``Fc`` for two disks
    (or spheres) of the mean diameter (module docstring)."""
    r_ref = model.mean_diameter / 4.0
    return (model.Fc / (model.C * math.sqrt(r_ref))) ** (1.0 / model.exponent)


def hertz_stiffness(model: ModelParams) -> float:
    """The ``k_n`` of LAMMPS's ``hertz`` normal model matched to Eq. 3 (module docstring)."""
    return model.C * matched_overlap(model) ** (model.exponent - 1.5)


@dataclass(frozen=True)
class GranularContact:
    """The coefficients of ``pair_coeff * * granular ...`` of a model.

    Attributes
    ----------
    kn : float
        Hertz stiffness ``k_n`` (:func:`hertz_stiffness`).
    kt : float
        Tangential stiffness of ``linear_history``.
    friction : float
        Coulomb coefficient ``mu``.
    restitution : float
        Coefficient of restitution ``e`` (``coeff_restitution``).
    """

    kn: float
    kt: float
    friction: float
    restitution: float

    def variables(self) -> dict[str, object]:
        """Variables of ``shear_setup.lmp`` that switch it to the granular contacts."""
        return {"contact": "granular", "kn": self.kn, "kt": self.kt,
                "friction": self.friction, "restitution": self.restitution}


def granular_contact(model: ModelParams) -> GranularContact:
    """The granular contacts of ``model`` (which must have :attr:`ModelParams.granular`).

    Raises
    ------
    ValueError
        For a model with the paper's contacts (no friction, elastic).
    """
    if not model.granular:
        raise ValueError("granular_contact: the model has friction = 0 and restitution = 1, "
                         "the frictionless elastic contacts of Eq. 3; give friction > 0 or "
                         "restitution < 1, e.g. ModelParams(friction=0.3)")
    delta_c = matched_overlap(model)
    return GranularContact(kn=hertz_stiffness(model), kt=model.Fc / delta_c,
                           friction=model.friction, restitution=model.restitution)
