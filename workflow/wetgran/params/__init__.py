"""Parameters of one wetgran run, as frozen dataclasses with a stable id.

A run is described by four sections, each a frozen dataclass:

* :class:`ModelParams` -- the interaction model (soft-core repulsion, Eq. 3 of the
  paper, plus the minimal capillary model with force ``Fc`` and energy ``eps``),
* :class:`SystemParams` -- packing fraction, box length and random seed,
* :class:`IntegrationParams` -- integrator, time step and neighbour-list skin,
* :class:`LadderParams` -- the decreasing ladder of shear rates.

:class:`RunParams` bundles them.  Every section validates itself on construction
and raises a one-line :class:`ValueError` naming the parameter, the value, the
allowed range and a suggested fix: the option that sets it
(:func:`wetgran.option_table.field_flag`, e.g. ``--first-seed 1``), or ``name=value``
for a parameter no option sets.

The modules: :mod:`~wetgran.params.ids` (:func:`canonical_json`, :func:`stable_id`),
:mod:`~wetgran.params.geometry` (:func:`radii`, :func:`interaction_cutoff`,
:func:`n_particles`, :func:`realised_phi`), :mod:`~wetgran.params.fields` (the
validation machinery and the base of the sections), :mod:`~wetgran.params.sections`
(:class:`ModelParams`, :class:`SystemParams`, :class:`IntegrationParams`,
:class:`GuardParams`), :mod:`~wetgran.params.contact` (:func:`granular_contact`, the
LAMMPS ``granular`` coefficients of a model with friction or restitution),
:mod:`~wetgran.params.ladder` (:class:`LadderParams`,
:data:`PRESETS`) and :mod:`~wetgran.params.run` (:class:`RunParams`); every public
name is importable from :mod:`wetgran.params`.

Stable run id
-------------
:attr:`RunParams.run_id` follows signac's recipe for state-point ids, with
sha256 instead of md5: the nested parameter dict (:meth:`RunParams.to_dict`) is
serialised as canonical JSON (:func:`canonical_json`: keys sorted at every level,
separators ``","`` and ``":"`` without spaces, ASCII only, tuples as lists,
floats rendered by ``repr`` -- the shortest string that round-trips -- and NaN or
infinity rejected), the UTF-8 bytes are hashed with sha256 and the first 16 hex
characters (64 bits) are kept.  Values are coerced to their declared type on
construction (``phi=1`` is stored as ``1.0``), so the id depends only on the
values, not on how or in which order they were given, and it is the same in
every Python process.  Adding a field to a section changes every id.
"""

from ..constants import PHI_RCP, PHI_SHEAR_BANDS
from .contact import GranularContact, granular_contact, hertz_stiffness, matched_overlap
from .geometry import interaction_cutoff, n_particles, radii, realised_phi
from .ids import ID_LENGTH, canonical_json, stable_id
from .ladder import PRESETS, LadderParams, geometric_rates, preset
from .run import RunParams
from .sections import INTEGRATORS, GuardParams, IntegrationParams, ModelParams, SystemParams

__all__ = [
    "ID_LENGTH",
    "PHI_RCP",
    "PHI_SHEAR_BANDS",
    "PRESETS",
    "INTEGRATORS",
    "GranularContact",
    "GuardParams",
    "IntegrationParams",
    "LadderParams",
    "ModelParams",
    "RunParams",
    "SystemParams",
    "canonical_json",
    "geometric_rates",
    "granular_contact",
    "hertz_stiffness",
    "interaction_cutoff",
    "matched_overlap",
    "n_particles",
    "preset",
    "radii",
    "realised_phi",
    "stable_id",
]
