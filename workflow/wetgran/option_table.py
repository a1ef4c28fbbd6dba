"""The one table of the options of ``wetgran measure | sweep | deck``.

Every run option is one :class:`Option` of :data:`OPTIONS`: its flag, its key (the
``dest`` of the parser and the key of a ``--config`` file), the parameter field it
sets (``section.field`` of :mod:`wetgran.params`), its help group and text, its kind
of value, whether the target mode can fix it and how a stored command writes it.
Everything else is derived from the table: the parser and the config keys
(:mod:`wetgran.options`), the parameter sections built from options
(:func:`wetgran.options.model_params` and the like), the fixable settings of the
target mode (:data:`TARGET_FIXABLE`, :func:`wetgran.target.plan`), the commands that
reproduce an exported point (:func:`wetgran.phase_data.measure_command`,
:func:`wetgran.phase_data.target_command`) and the option named in the error
message of a parameter (:func:`field_flag`).  The table holds data only: it imports
no parameter section, so that :mod:`wetgran.params` can name the options.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .constants import PHI_RCP

__all__ = [
    "CONFIG_KEYS",
    "KINDS",
    "NOT_WITH_TARGET",
    "OPTIONS",
    "TARGET_FIXABLE",
    "TARGET_GROUP",
    "TARGET_ONLY",
    "Option",
    "field_flag",
    "format_number",
    "option",
]

KINDS = ("float", "floats", "int", "positive_int", "text", "path", "choice", "preset",
         "switch")
"""Kinds of option value: a number, a comma-separated list of numbers, a whole number
(>= 1 for ``positive_int``), a string, a file, one of ``choices`` (of the parameter
field's choices when the option has none), the name of a rate-ladder preset
(:data:`wetgran.params.PRESETS`), or a switch without a value."""
TARGET_GROUP = "target mode"
"""The help group of the options of the target mode (not offered by ``wetgran deck``)."""


@dataclass(frozen=True)
class Option:
    """One option of ``wetgran measure | sweep | deck``.

    Attributes
    ----------
    key : str
        Name of the option's value: the parser's ``dest``, the key of a ``--config``
        file and of the merged options (``first_seed``).
    group : str
        Title of its help group (the groups are shown in the order of their first
        option).
    help : str
        Help text, as argparse reads it (a literal ``%`` is written ``%%``); ``{many}``
        stands for ``value`` or ``comma-separated list``.
    kind : str
        One of :data:`KINDS`.
    section, field : str or None
        The parameter it sets, ``section.field`` of :mod:`wetgran.params`
        (``RunParams.SECTIONS`` or ``guard``); ``field`` None with a section: it sets
        the whole section (``--preset``); both None: no parameter.
    point : bool
        A coordinate of the state point (``--phi``, ``--eps``): required, one value for
        ``measure`` and ``deck``, a list for ``sweep``; set per point, not by the
        section builders.
    choices : tuple of str or None
        Allowed values of a ``choice`` (None: those of the parameter field).
    metavar : str or None
        Name of the value in the help (None: the key in capitals).
    fixable : int or None
        Position among the settings the target mode can fix (their order in
        ``Plan.fixed`` and in a stored target command); None: not fixable.
    target : str
        ``""``: with and without ``--target-error``; ``"needs"``: only with it;
        ``"refuses"``: not with it.
    written : str
        How :func:`wetgran.phase_data.measure_command` writes its parameter:
        ``"always"`` or ``"changed"`` (only when it differs from the default).
    """

    key: str
    group: str
    help: str
    kind: str = "float"
    section: str | None = None
    field: str | None = None
    point: bool = False
    choices: tuple[str, ...] | None = None
    metavar: str | None = None
    fixable: int | None = None
    target: str = ""
    written: str = "always"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"option {self.key!r}: kind {self.kind!r} is not one of "
                             f"{', '.join(KINDS)}")
        if self.target not in ("", "needs", "refuses"):
            raise ValueError(f"option {self.key!r}: target {self.target!r} is not '', "
                             "'needs' or 'refuses'")
        if self.written not in ("always", "changed"):
            raise ValueError(f"option {self.key!r}: written {self.written!r} is not "
                             "'always' or 'changed'")

    @property
    def flag(self) -> str:
        """The command-line option: ``"--"`` and the key with dashes (``--first-seed``)."""
        return "--" + self.key.replace("_", "-")

    def text(self, value: Any) -> str:
        """``value`` as the argument of this option in a command line (numbers as the
        shortest text that reads back to the same value, :func:`format_number`)."""
        if self.kind == "floats":
            return ",".join(format_number(v) for v in value)
        if self.kind in ("int", "positive_int"):
            return str(int(value))
        if self.kind == "float":
            return format_number(value)
        return str(value)


_STATE = "state point"
_PROTOCOL = "protocol (the shear-rate ladder)"
_MODEL = "contact model"
_INTEGRATION = "integration"
_GUARDS = "run guards"
_EXECUTION = "execution"
_OUTPUT = "output"

OPTIONS: tuple[Option, ...] = (
    Option("phi", _STATE, f"packing fraction(s) in (0, {PHI_RCP:g}) ({{many}})",
           section="system", field="phi", point=True),
    Option("eps", _STATE, "capillary energy/energies eps >= 0, in units Fc*D ({many})",
           section="model", field="eps", point=True),
    Option("length", _STATE, "box length L in D (default 20)", section="system",
           field="length", fixable=7),
    Option("seeds", _STATE, "number of initial conditions (seeds 1..N; default 1)",
           kind="positive_int", fixable=8),
    Option("first_seed", _STATE, "first seed (default 1)", kind="positive_int",
           section="system", field="seed", fixable=9),
    Option("preset", _PROTOCOL, "rate ladder and averaging lengths (default quick)",
           kind="preset", section="ladder", fixable=14),
    Option("rates", _PROTOCOL, "shear rates in 1/tau, strictly decreasing, e.g. 0.1,0.05,0.02",
           kind="floats", section="ladder", field="rates", fixable=10),
    Option("strain_per_rate", _PROTOCOL, "strain run at each rate", section="ladder",
           field="strain_per_rate", fixable=11),
    Option("sample_every", _PROTOCOL, "time steps between samples", kind="positive_int",
           section="ladder", field="sample_every", fixable=13),
    Option("transient_strain", _PROTOCOL,
           "strain discarded at each rate before transient detection", section="ladder",
           field="transient_strain", fixable=12),
    Option("C", _MODEL, "hardness C of Eq. 3b", section="model", field="C", fixable=2),
    Option("exponent", _MODEL, "force exponent n of Eq. 3a", section="model",
           field="exponent", fixable=3),
    Option("dimension", _MODEL, "spatial dimension: 2 (disks, default) or 3 (spheres in an "
           "L x L x L box; phi is then the volume fraction, below 0.64)",
           kind="int", section="model", field="dimension", metavar="D",
           written="changed"),
    Option("friction", _MODEL, "Coulomb friction coefficient mu >= 0 of the contacts "
           "(default 0: frictionless; > 0: LAMMPS granular contacts, fix nve/sphere; disks "
           "and spheres)",
           section="model", field="friction", metavar="MU",
           written="changed"),
    Option("restitution", _MODEL, "coefficient of restitution e in (0, 1] (default 1: "
           "elastic; < 1: LAMMPS granular contacts with coeff_restitution damping)",
           section="model", field="restitution", metavar="E",
           written="changed"),
    Option("dt", _INTEGRATION, "time step in tau", section="integration", field="dt",
           fixable=1),
    Option("skin", _INTEGRATION, "neighbour skin in D", section="integration", field="skin",
           fixable=6),
    Option("dt_rate", _INTEGRATION, "shear rate below which dt shrinks as "
           "(rate/dt_rate)^dt_exponent (default 0: one dt for all rates)",
           section="integration", field="dt_rate", fixable=4, written="changed"),
    Option("dt_exponent", _INTEGRATION, "exponent of the time-step scaling (default 0.5)",
           section="integration", field="dt_exponent", fixable=5, written="changed"),
    Option("integrator", _INTEGRATION, "time integrator: verlet (fix nve, default) or gear "
           "(fix nve/gear, fifth-order Gear predictor-corrector)", kind="choice",
           section="integration", field="integrator", fixable=0, written="changed"),
    Option("guard_sample", _GUARDS, "run guards: time between samples of the shear work in "
           "tau (default 0.1)", section="guard", field="guard_sample"),
    Option("guard_every", _GUARDS, "run guards: time between checks in tau (default 0.1)",
           section="guard", field="guard_every"),
    Option("guard_trace", _GUARDS, "run guards: time between recorded checks in tau "
           "(default 1)", section="guard", field="guard_trace"),
    Option("guard_overlap", _GUARDS, "run guards: largest overlap in D (default 0.05)",
           section="guard", field="guard_overlap"),
    Option("guard_drift", _GUARDS, "run guards: largest energy drift per particle, "
           "F_c D/tau (default 0.01)", section="guard", field="guard_drift"),
    Option("guard_window", _GUARDS, "run guards: time before the drift is judged, tau "
           "(default 3)", section="guard", field="guard_window"),
    Option("retry_failed", _GUARDS, "rerun runs stored as failed (stopped by a run guard)",
           kind="switch", target="refuses"),
    Option("target_error", TARGET_GROUP, "target mode: measure sigma_y to this relative error "
           "(e.g. 0.05 for +-5 %%) at least cost; settings not given are chosen from the "
           "error model, given ones are kept", metavar="REL"),
    Option("max_cpu_hours", TARGET_GROUP, "target mode: CPU budget per state point (default: "
           "no limit)", metavar="H", target="needs"),
    Option("dry_run", TARGET_GROUP, "target mode: print the chosen settings, the predicted "
           "error split and the cost, and exit without running", kind="switch",
           target="needs"),
    Option("error_model", TARGET_GROUP, "target mode: error model file (default: the one "
           "shipped with wetgran for the scene)", kind="path", metavar="JSON", target="needs"),
    Option("min_seeds", TARGET_GROUP, "target mode: the first round runs at least N >= 3 "
           "seeds; more may be added (not with --seeds, which fixes the number)", kind="int",
           metavar="N", target="needs"),
    Option("systematics", TARGET_GROUP, "target mode: 'count' (default) puts the model and "
           "finite-size errors into the target; 'report' bounds statistics + extrapolation "
           "only and reports the model and finite-size errors beside it", kind="choice",
           choices=("count", "report"), target="needs"),
    Option("jobs", _EXECUTION, "parallel runs (default 1)", kind="positive_int"),
    Option("ranks_per_run", _EXECUTION, "MPI ranks of each run (default 1: one serial LAMMPS "
           "per run); R > 1 runs each run under 'mpiexec -n R' of the MPI of the lammps "
           "wheel; jobs x R should not exceed the cores", kind="positive_int", metavar="R"),
    Option("dask_scheduler", _EXECUTION, "send runs to an existing Dask distributed scheduler",
           kind="text", metavar="ADDRESS", target="refuses"),
    Option("dump_frames", _OUTPUT, "trajectory frames per rate for the velocity profile "
           "(0: none; default 20)", kind="int"),
    Option("out", _OUTPUT, "results file (HDF5)", kind="path"),
    Option("figures", _OUTPUT, "also write the figures and report.md to DIR", kind="path",
           metavar="DIR"),
    Option("json", _OUTPUT, "print the result as one JSON object", kind="switch"),
    Option("quiet", _OUTPUT, "no progress bar", kind="switch"),
)
"""Every run option, in the order of ``--help``."""

_BY_KEY: Mapping[str, Option] = {o.key: o for o in OPTIONS}


def option(key: str) -> Option:
    """The option of ``key`` (``"first_seed"``).

    Raises
    ------
    KeyError
        If no option has that key (naming the keys).
    """
    try:
        return _BY_KEY[key]
    except KeyError:
        raise KeyError(f"no option has the key {key!r}; keys: {', '.join(_BY_KEY)}") from None


CONFIG_KEYS = frozenset(_BY_KEY)
"""The keys of a ``--config`` file: those of the options."""
TARGET_FIXABLE = tuple(o.key for o in sorted((o for o in OPTIONS if o.fixable is not None),
                                             key=lambda o: o.fixable))
"""Settings a user may fix in target mode (``fixed`` of :func:`wetgran.target.plan`), in
the order of ``Plan.fixed`` and of a stored target command."""
TARGET_ONLY = tuple(o.key for o in OPTIONS if o.target == "needs")
"""Options that need --target-error."""
NOT_WITH_TARGET = tuple(o.key for o in OPTIONS if o.target == "refuses")
"""Options the target mode does not take."""

_FIELD_FLAGS = {o.field: o.flag for o in OPTIONS if o.field is not None}


def field_flag(name: str) -> str | None:
    """The option that sets the parameter field ``name`` (``"seed"`` -> ``"--first-seed"``),
    or None if no option sets it (``"Fc"``).  Field names are unique across the sections
    (checked by the tests), so the name alone names the field."""
    return _FIELD_FLAGS.get(name)


def format_number(value: float) -> str:
    """Shortest round-trip text of a number, without a trailing ``.0``."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text
