"""All parameters of one run: the sections bundled, their coupling rules and the run id."""

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Self

from ..constants import PHI_RCP_3D, PHI_SHEAR_BANDS
from .fields import Section, field_error, field_of
from .geometry import n_particles, realised_phi
from .ids import stable_id
from .ladder import LadderParams
from .sections import IntegrationParams, ModelParams, SystemParams

__all__ = ["RunParams"]


@dataclass(frozen=True, kw_only=True)
class RunParams:
    """All parameters of one run (keyword-only; ``ladder`` is required).

    Attributes
    ----------
    model : ModelParams
    system : SystemParams
    integration : IntegrationParams
    ladder : LadderParams
    """

    SECTIONS: ClassVar[dict[str, type[Section]]] = {
        "model": ModelParams, "system": SystemParams,
        "integration": IntegrationParams, "ladder": LadderParams,
    }

    model: ModelParams = field(default_factory=ModelParams)
    system: SystemParams = field(default_factory=SystemParams)
    integration: IntegrationParams = field(default_factory=IntegrationParams)
    ladder: LadderParams

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check the sections' types and the rules that couple sections.

        The box must be at least four interaction cutoffs long, and every rate must
        leave at least one sample after the transient.

        Raises
        ------
        ValueError
            One-line message naming the parameter, the value and the fix.
        """
        for name, cls in self.SECTIONS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ValueError(f"{name} = {value!r} is not a {cls.__name__}: build it with "
                                 f"{cls.__name__}(...) or use RunParams.from_dict")
        if self.model.granular and self.integration.integrator != "verlet":
            raise field_error(field_of(IntegrationParams, "integrator"), "integrator",
                              self.integration.integrator,
                              f"does not take friction = {self.model.friction!r}, "
                              f"restitution = {self.model.restitution!r}",
                              why="fix nve/gear has no rotational degrees of freedom; the "
                                  "granular contacts run with fix nve/sphere (velocity "
                                  "Verlet)",
                              example="verlet (or --friction 0 --restitution 1)")
        if self.model.dimension == 3 and not self.system.phi < PHI_RCP_3D:
            raise field_error(field_of(SystemParams, "phi"), "phi", self.system.phi,
                              f"is outside (0, {PHI_RCP_3D}) for dimension = 3",
                              why=f"the volume fraction of the spheres must be below the "
                                  f"jamming fraction {PHI_RCP_3D} of the 1.4 bidisperse "
                                  "sphere mixture (measured with the packings' compression "
                                  "by benchmarks/bench_jamming.py)",
                              example="0.58")
        if self.model.dimension == 2 and self.system.phi < PHI_SHEAR_BANDS:
            warnings.warn(f"phi = {self.system.phi!r} is below {PHI_SHEAR_BANDS}: the disks "
                          "may condense into counter-moving shear bands, which makes the "
                          "yield stress history dependent", UserWarning, stacklevel=4)
        length, cutoff = self.system.length, self.model.cutoff
        if length < 4 * cutoff:
            raise field_error(field_of(SystemParams, "length"), "length", length,
                              f"is outside [{4 * cutoff:.3g}, inf)",
                         why=f"the box must be at least 4 x the interaction cutoff "
                             f"2 R_large + eps/Fc = {cutoff:.3g} long",
                         example=f"{math.ceil(4 * cutoff)}")
        ladder = self.ladder
        for rate, strain in zip(ladder.rates, ladder.strain_per_rate, strict=True):
            dt = self.integration.dt_at(rate)
            if ladder.n_samples(rate, dt) <= ladder.transient_samples(rate, dt):
                finer = max(1, int((strain - ladder.transient_strain) / (10 * rate * dt)))
                raise field_error(field_of(LadderParams, "sample_every"), "sample_every",
                                  ladder.sample_every,
                                  f"leaves no sample after the transient at rate {rate!r} "
                                  f"(strain {strain:g}, transient_strain "
                                  f"{ladder.transient_strain:g}, dt {dt:g})",
                                  why="samples must be dense enough to average after the transient",
                                  example=f"{finer}")

    @property
    def run_id(self) -> str:
        """Stable 16-hex-character id: :func:`stable_id` of :meth:`to_dict`."""
        return stable_id(self.to_dict())

    @property
    def n_particles(self) -> int:
        """Number of disks, see :func:`n_particles`."""
        return n_particles(self.system.phi, self.system.length, self.model.size_ratio,
                           self.model.mean_diameter, self.model.dimension)

    @property
    def realised_phi(self) -> float:
        """Packing fraction of :attr:`n_particles` disks, see :func:`realised_phi`."""
        return realised_phi(self.n_particles, self.system.length, self.model.size_ratio,
                            self.model.mean_diameter, self.model.dimension)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Return ``{"model": {...}, "system": {...}, "integration": {...}, "ladder": {...}}``."""
        return {name: getattr(self, name).to_dict() for name in self.SECTIONS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        """Inverse of :meth:`to_dict`; missing sections other than ``ladder`` take defaults.

        Raises
        ------
        ValueError
            For unknown sections or parameters, missing required ones, or invalid
            values.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"run parameters {data!r} are not a mapping of section names "
                             f"to sections; sections: {', '.join(cls.SECTIONS)}")
        unknown = [key for key in data if key not in cls.SECTIONS]
        if unknown:
            raise ValueError(f"unknown section{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(repr(k) for k in unknown)}; allowed: "
                             f"{', '.join(cls.SECTIONS)}")
        if "ladder" not in data:
            raise ValueError("missing section 'ladder'; give it or use a preset, e.g. "
                             "{'ladder': preset('quick').to_dict()}")
        return cls(**{name: section.from_dict(data[name])
                      for name, section in cls.SECTIONS.items() if name in data})
