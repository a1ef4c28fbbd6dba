"""The sections of a run: the contact model, the system, the integration, the run guards."""

from dataclasses import dataclass
from typing import Any, ClassVar

from ..constants import PHI_RCP
from .fields import Section, field_error, field_of, param
from .geometry import interaction_cutoff, radii

__all__ = ["INTEGRATORS", "GuardParams", "IntegrationParams", "ModelParams", "SystemParams"]

INTEGRATORS = ("verlet", "gear")
"""Time integrators: velocity Verlet (``fix nve``) and Gear (``fix nve/gear``)."""

_LAMMPS_MAX_SEED = 900_000_000


@dataclass(frozen=True)
class ModelParams(Section):
    """Interaction model of the wet disks (paper, Eqs. 3a and 3b).

    Attributes
    ----------
    C : float
        Hardness of the soft-core repulsion, Eq. 3b.
    exponent : float
        Exponent of the overlap in the repulsion, Eq. 3a (1/2).
    Fc : float
        Constant capillary force of the minimal capillary model (force unit).
    eps : float
        Capillary bridge energy; the bridge ruptures at separation ``eps / Fc``.
    size_ratio : float
        ``R_large / R_small`` of the 1:1 mixture.
    mean_diameter : float
        Mean disk diameter ``D`` (length unit).
    density : float
        Mass per area ``rho``; disk masses are ``pi rho R_i^2``.  In three dimensions
        the mass per volume: sphere masses are ``(4/3) pi rho R_i^3``.
    dimension : int
        Spatial dimension: 2 (disks, the paper's model) or 3 (spheres).  The time
        unit is LAMMPS's ``tau = sqrt(M D / F_c)`` of the mass unit ``M``, the length
        ``D`` and the force ``F_c`` in both: with ``density = 1``,
        ``M = rho D^2`` and ``tau = sqrt(rho D^3 / F_c)`` in 2D, ``M = rho D^3`` and
        ``tau = sqrt(rho D^4 / F_c)`` in 3D (a particle of the mean diameter has mass
        ``pi/4`` and ``pi/6`` of ``M``).  The field is part of the run id at every
        value, so the ids of the two-dimensional runs are those they always had.
    friction : float
        Coulomb friction coefficient mu of the contacts (0: frictionless, the paper's
        model), of disks and spheres alike.
    restitution : float
        Normal coefficient of restitution e of a collision, in (0, 1] (1: elastic, the
        paper's model).
        Both are left out of :meth:`to_dict` (and so of the run id) at their defaults,
        so the runs of the paper's model keep their ids.  Away from them the contacts
        are those of LAMMPS's ``granular`` pair style (:attr:`granular`,
        :mod:`wetgran.params.contact`).
    """

    SECTION: ClassVar[str] = "model"
    _CONTACT: ClassVar[dict[str, float]] = {"friction": 0.0, "restitution": 1.0}

    C: float = param(300.0, lo=0.0, example="300",
                     why="the hardness C of the soft-core repulsion (Eq. 3b) must be positive")
    exponent: float = param(0.5, lo=0.0, example="0.5",
                            why="the exponent of the soft-core repulsion (1/2 in Eq. 3a) "
                                "must be positive")
    Fc: float = param(1.0, lo=0.0, lo_open=False, example="1.0",
                      why="the capillary force Fc must be non-negative, and positive if eps > 0")
    eps: float = param(0.01, lo=0.0, lo_open=False, example="0.01",
                       why="the capillary bridge energy must be non-negative (0 for dry disks)")
    size_ratio: float = param(1.4, lo=1.0, lo_open=False, example="1.4",
                              why="the size ratio R_large/R_small must be at least 1")
    mean_diameter: float = param(1.0, lo=0.0, example="1.0",
                                 why="the mean disk diameter must be positive")
    density: float = param(1.0, lo=0.0, example="1.0",
                           why="the mass per area must be positive")
    dimension: int = param(2, choices=(2, 3), example="3",
                           why="the particles are disks (2) or spheres (3)")
    friction: float = param(0.0, lo=0.0, lo_open=False, example="0.3",
                            why="the Coulomb friction coefficient mu must be non-negative "
                                "(0: frictionless contacts)")
    restitution: float = param(1.0, lo=0.0, hi=1.0, hi_open=False, example="0.9",
                               why="the coefficient of restitution e must lie in (0, 1] "
                                   "(1: elastic collisions)")

    def _validate_relations(self) -> None:
        if self.eps > 0 and self.Fc == 0:
            raise field_error(field_of(ModelParams, "Fc"), "Fc", self.Fc,
                              f"is zero while eps = {self.eps!r} > 0 (the bridge would never "
                              "rupture)", example="1.0 (or --eps 0 for dry disks)")
        if self.granular and self.Fc == 0:
            raise field_error(field_of(ModelParams, "Fc"), "Fc", self.Fc,
                              f"is zero with friction = {self.friction!r}, restitution = "
                              f"{self.restitution!r}",
                              why="the Hertz stiffness of the granular contacts is matched "
                                  "to Eq. 3 at the force Fc, which must be positive",
                              example="1.0")

    @property
    def granular(self) -> bool:
        """Whether the contacts are LAMMPS's ``granular`` ones (friction > 0 or restitution
        < 1) instead of the frictionless, elastic repulsion of Eq. 3."""
        return any(getattr(self, name) != value for name, value in self._CONTACT.items())

    def to_dict(self) -> dict[str, Any]:
        """As for every section, without ``friction`` and ``restitution`` at their defaults."""
        d = super().to_dict()
        for name, value in self._CONTACT.items():
            if d[name] == value:
                del d[name]
        return d

    @property
    def radii(self) -> tuple[float, float]:
        """``(R_small, R_large)``, see :func:`radii`."""
        return radii(self.size_ratio, self.mean_diameter)

    @property
    def cutoff(self) -> float:
        """Interaction cutoff ``2 R_large + eps / Fc``, see :func:`interaction_cutoff`."""
        return interaction_cutoff(self.size_ratio, self.mean_diameter, self.eps, self.Fc)


@dataclass(frozen=True)
class SystemParams(Section):
    """The simulated system.

    Attributes
    ----------
    phi : float
        Target packing fraction, in (0, 0.84); a :class:`UserWarning` is issued
        below 0.54 where shear bands make the yield stress history dependent.
        With spheres (``model.dimension = 3``) the volume fraction, in (0, 0.64)
        (:data:`~wetgran.constants.PHI_RCP_3D`, checked by
        :class:`~wetgran.params.RunParams`).
    length : float
        Side of the square (cubic in 3D) periodic box.
    seed : int
        Random seed of the initial configuration (LAMMPS range 1..900000000).
    """

    SECTION: ClassVar[str] = "system"

    phi: float = param(0.80, lo=0.0, hi=PHI_RCP, example="0.8",
                       why="the packing fraction must be below random close packing")
    length: float = param(20.0, lo=0.0, example="20",
                          why="the box length must be positive")
    seed: int = param(1, lo=1, hi=_LAMMPS_MAX_SEED, lo_open=False, hi_open=False,
                      example="1", why="LAMMPS random seeds must lie in 1..900000000")



@dataclass(frozen=True)
class IntegrationParams(Section):
    """Time integration.

    Attributes
    ----------
    integrator : str
        ``"verlet"`` (velocity Verlet, ``fix nve``) or ``"gear"`` (the paper's
        fifth-order Gear predictor-corrector, ``fix nve/gear``).  The field
        has always been part of the run id, so the ids of ``"verlet"`` runs are
        the same as before ``"gear"`` was added.
    dt : float
        Time step in units of ``tau = sqrt(rho D^3 / Fc)``.
    skin : float
        Neighbour-list skin distance.
    dt_rate : float
        Shear rate below which the time step shrinks with the rate (0: the same
        ``dt`` at every rate, the default).  At rate ``r`` the ladder runs with
        :meth:`dt_at`, ``dt * min(1, (r / dt_rate) ** dt_exponent)``: the
        integration error per time falls with the step while the shear power
        ``-r A S_xy`` falls with the rate, so a fixed ``dt`` lets the error
        grow relative to the signal at the slow rates that fix the offsets.
    dt_exponent : float
        Exponent of that scaling (1/2 by default: ``dt ~ rate^(1/2)``).
        Both fields are left out of :meth:`to_dict` (and so of the run id)
        while ``dt_rate`` is 0, so runs with one time step keep their ids.
    """

    SECTION: ClassVar[str] = "integration"
    _SCALING: ClassVar[tuple[str, str]] = ("dt_rate", "dt_exponent")

    integrator: str = param("verlet", choices=INTEGRATORS, example="gear",
                            why="the integrator is velocity Verlet (fix nve) or the "
                                "fifth-order Gear predictor-corrector (fix nve/gear)")
    dt: float = param(1e-3, lo=0.0, example="0.001", why="the time step must be positive")
    skin: float = param(0.3, lo=0.0, example="0.3",
                        why="the neighbour-list skin must be positive")
    dt_rate: float = param(0.0, lo=0.0, lo_open=False, example="0.005",
                           why="the rate below which the time step shrinks must be "
                               "non-negative (0: one time step for all rates)")
    dt_exponent: float = param(0.5, lo=0.0, hi=2.0, hi_open=False, example="0.5",
                               why="the exponent of dt ~ rate^a must lie in (0, 2]")

    def _normalize(self) -> None:
        if self.dt_rate == 0.0:  # no scaling: the exponent has no meaning
            object.__setattr__(self, "dt_exponent", 0.5)

    def dt_at(self, rate: float) -> float:
        """Return the time step at shear ``rate``: ``dt * min(1, (rate/dt_rate)^dt_exponent)``."""
        if self.dt_rate == 0.0 or rate >= self.dt_rate:
            return self.dt
        return self.dt * (rate / self.dt_rate) ** self.dt_exponent

    def to_dict(self) -> dict[str, Any]:
        """As for every section, without the scaling fields while ``dt_rate`` is 0."""
        d = super().to_dict()
        if self.dt_rate == 0.0:
            for name in self._SCALING:
                del d[name]
        return d



@dataclass(frozen=True)
class GuardParams(Section):
    """Bounds of the run guards (:mod:`wetgran.simulate.guard`), checked while LAMMPS runs.

    Not part of :class:`RunParams`: the guards do not change a run that stays
    within them (they only read energies and stresses), so they do not enter
    the run id; they are stored with every run instead.  See
    ``docs/reference/guards.md`` for why each default is what it is.

    Attributes
    ----------
    guard_sample : float
        Time (tau) between two samples of the shear stress for the work done
        by the shear, rounded to whole steps (at least one).  Sampling below
        the contact time (about 0.04 tau at C = 300) makes the drift precise
        but costs a virial every few steps.
    guard_every : float
        Time (tau) between two checks, rounded to a whole number of samples.
    guard_trace : float
        Time (tau) between two rows of the guard file (the record of the
        checked values), rounded to a whole number of checks.
    guard_overlap : float
        Largest overlap allowed, in units of D (the mean diameter); reported in
        units of s_c.
    guard_drift : float
        Largest absolute energy drift allowed, in F_c D / tau per particle.
    guard_window : float
        Time (tau) after the start of a rate before the drift is judged.
    """

    SECTION: ClassVar[str] = "guard"

    guard_sample: float = param(0.1, lo=0.0, example="0.1",
                                why="the drift needs a positive sample interval (tau)")
    guard_every: float = param(0.1, lo=0.0, example="0.1",
                               why="the guards need a positive check interval (tau)")
    guard_trace: float = param(1.0, lo=0.0, example="1.0",
                               why="the guard file needs a positive row interval (tau)")
    guard_overlap: float = param(0.05, lo=0.0, example="0.05",
                                 why="the largest overlap allowed must be positive (units of D)")
    guard_drift: float = param(1e-2, lo=0.0, example="0.01",
                               why="the largest energy drift allowed must be positive "
                                   "(F_c D / tau per particle)")
    guard_window: float = param(3.0, lo=0.0, example="3.0",
                                why="the drift must be judged over a positive time (tau)")

    def sample_steps(self, dt: float) -> int:
        """Time steps between two samples of the shear stress at time step ``dt``."""
        return max(1, round(self.guard_sample / dt))

    def check_steps(self, dt: float) -> int:
        """Time steps between two checks (a multiple of :meth:`sample_steps`)."""
        every = self.sample_steps(dt)
        return every * max(1, round(self.guard_every / (every * dt)))

    def trace_steps(self, dt: float) -> int:
        """Time steps between two rows of the guard file (a multiple of :meth:`check_steps`)."""
        every = self.check_steps(dt)
        return every * max(1, round(self.guard_trace / (every * dt)))
