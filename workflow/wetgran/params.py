"""Parameters of one wetgran run, as frozen dataclasses with a stable id.

A run is described by four sections, each a frozen dataclass:

* :class:`ModelParams` -- the interaction model (soft-core repulsion, Eq. 3 of the
  paper, plus the minimal capillary model with force ``Fc`` and energy ``eps``),
* :class:`SystemParams` -- packing fraction, box length and random seed,
* :class:`IntegrationParams` -- integrator, time step and neighbour-list skin,
* :class:`LadderParams` -- the decreasing ladder of shear rates.

:class:`RunParams` bundles them.  Every section validates itself on construction
and raises a one-line :class:`ValueError` naming the parameter, the value, the
allowed range and a suggested fix (phrased as a command-line flag, ``--name``
with underscores turned into dashes).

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
every Python session.  Adding a field to a section changes every id.
"""

import hashlib
import json
import math
import numbers
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from functools import partial
from typing import Any, ClassVar, Self

from .constants import PHI_RCP, PHI_SHEAR_BANDS

__all__ = [
    "PHI_RCP",
    "PHI_SHEAR_BANDS",
    "PRESETS",
    "INTEGRATORS",
    "GuardParams",
    "IntegrationParams",
    "LadderParams",
    "ModelParams",
    "RunParams",
    "SystemParams",
    "canonical_json",
    "interaction_cutoff",
    "n_particles",
    "preset",
    "radii",
    "realised_phi",
    "stable_id",
]

INTEGRATORS = ("verlet", "gear")
"""Time integrators: velocity Verlet (``fix nve``) and Gear (``fix nve/gear``)."""

ID_LENGTH = 16
"""Number of hex characters of the sha256 digest kept in a run id."""

_LAMMPS_MAX_SEED = 900_000_000


# --------------------------------------------------------------------------- ids


def canonical_json(obj: Any) -> str:
    """Serialise ``obj`` as canonical JSON, the input of :func:`stable_id`.

    Parameters
    ----------
    obj
        JSON-compatible data (dicts with string keys, lists/tuples, str, int,
        float, bool, None).

    Returns
    -------
    str
        JSON with sorted keys, no whitespace, ASCII only; floats are rendered by
        ``repr`` (Python's ``json`` uses ``float.__repr__``).

    Raises
    ------
    ValueError
        If ``obj`` contains NaN or infinity.
    TypeError
        If ``obj`` contains a value that is not JSON serialisable.
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def stable_id(params: Mapping[str, Any]) -> str:
    """Return the stable id of a parameter dict.

    Parameters
    ----------
    params
        Nested JSON-compatible parameter dict, e.g. :meth:`RunParams.to_dict`.

    Returns
    -------
    str
        The first :data:`ID_LENGTH` hex characters of the sha256 digest of
        :func:`canonical_json` of ``params``.
    """
    return hashlib.sha256(canonical_json(params).encode("utf-8")).hexdigest()[:ID_LENGTH]


# ---------------------------------------------------------------------- geometry


def radii(size_ratio: float, mean_diameter: float) -> tuple[float, float]:
    """Return the radii of the small and large disks of the 1:1 mixture.

    The mean diameter of a 1:1 mixture is ``D = (2 R_s + 2 R_l) / 2 = R_s + R_l``
    and ``R_l = size_ratio * R_s``, hence ``R_s = D / (1 + size_ratio)``.

    Parameters
    ----------
    size_ratio
        ``R_large / R_small`` (1.4 in the paper).
    mean_diameter
        Mean disk diameter ``D`` (the length unit of the paper).

    Returns
    -------
    tuple of float
        ``(R_small, R_large)``.
    """
    r_small = mean_diameter / (1.0 + size_ratio)
    return r_small, size_ratio * r_small


def interaction_cutoff(size_ratio: float, mean_diameter: float, eps: float, Fc: float) -> float:
    """Return the largest centre distance at which two disks interact.

    Two large disks touch at ``2 R_large``; a capillary bridge of constant force
    ``Fc`` and energy ``eps`` ruptures at the surface separation ``eps / Fc``.

    Parameters
    ----------
    size_ratio, mean_diameter
        Disk geometry, see :func:`radii`.
    eps
        Capillary bridge energy (0 for dry disks).
    Fc
        Capillary force; must be positive when ``eps > 0``.

    Returns
    -------
    float
        ``2 R_large + eps / Fc`` (``2 R_large`` when ``eps == 0``).
    """
    _, r_large = radii(size_ratio, mean_diameter)
    rupture = 0.0 if eps == 0 else eps / Fc
    return 2.0 * r_large + rupture


def _pair_area(size_ratio: float, mean_diameter: float) -> float:
    """Area of one small plus one large disk."""
    r_small, r_large = radii(size_ratio, mean_diameter)
    return math.pi * (r_small**2 + r_large**2)


def n_particles(phi: float, length: float, size_ratio: float = 1.4,
                mean_diameter: float = 1.0) -> int:
    """Return the number of disks of a 1:1 mixture at packing fraction ``phi``.

    ``phi = sum_i pi R_i^2 / L^2`` with ``N/2`` small and ``N/2`` large disks,
    so ``N/2 = phi L^2 / (pi (R_s^2 + R_l^2))``, rounded to the nearest integer
    (at least 1).  The realised packing fraction (:func:`realised_phi`) differs
    from ``phi`` by at most ``pi (R_s^2 + R_l^2) / (2 L^2)`` (0.002 for the
    paper's L = 20, D = 1).

    Parameters
    ----------
    phi
        Target packing fraction.
    length
        Side of the square box.
    size_ratio, mean_diameter
        Disk geometry, see :func:`radii`.

    Returns
    -------
    int
        Even number of disks, at least 2.
    """
    pairs = max(1, round(phi * length**2 / _pair_area(size_ratio, mean_diameter)))
    return 2 * pairs


def realised_phi(n: int, length: float, size_ratio: float = 1.4,
                 mean_diameter: float = 1.0) -> float:
    """Return the packing fraction of ``n`` disks (1:1 mixture) in a box of side ``length``.

    Parameters
    ----------
    n
        Even number of disks, e.g. from :func:`n_particles`.
    length, size_ratio, mean_diameter
        As in :func:`n_particles`.

    Returns
    -------
    float
        ``(n / 2) pi (R_s^2 + R_l^2) / L^2``.

    Raises
    ------
    ValueError
        If ``n`` is odd or not positive.
    """
    if n < 2 or n % 2:
        raise ValueError(f"n = {n!r} is not a positive even number: a 1:1 mixture needs "
                         "pairs of disks; choose e.g. n_particles(phi, length)")
    return (n // 2) * _pair_area(size_ratio, mean_diameter) / length**2


# -------------------------------------------------------------------- validation


def _param(default: Any = MISSING, *, why: str, example: str, lo: float | None = None,
           hi: float | None = None, lo_open: bool = True, hi_open: bool = True,
           choices: tuple[Any, ...] | None = None) -> Any:
    """Declare a dataclass field with its allowed range and help texts.

    Parameters
    ----------
    default
        Default value (none: the parameter is required).
    why
        Explanation shown in error messages.
    example
        Valid value suggested in error messages (``--name example``).
    lo, hi
        Bounds of the allowed interval (None: unbounded); for tuples they apply
        to every element.
    lo_open, hi_open
        Whether the bounds are excluded.
    choices
        Allowed values (instead of an interval).
    """
    meta = {"why": why, "example": example, "lo": lo, "hi": hi, "lo_open": lo_open,
            "hi_open": hi_open, "choices": choices}
    return field(default=default, metadata=meta)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _error(f: Field, label: str, value: Any, problem: str, example: str | None = None,
           why: str | None = None) -> ValueError:
    """Build the one-line error ``label = value problem: why; choose e.g. --flag example``.

    ``why`` and ``example`` default to the field's metadata.
    """
    example = f.metadata["example"] if example is None else example
    why = f.metadata["why"] if why is None else why
    return ValueError(f"{label} = {value!r} {problem}: {why}; "
                      f"choose e.g. {_flag(f.name)} {example}")


def _number(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _interval(meta: Mapping[str, Any]) -> str:
    lo = "-inf" if meta["lo"] is None else _number(meta["lo"])
    hi = "inf" if meta["hi"] is None else _number(meta["hi"])
    return f"{'(' if meta['lo_open'] else '['}{lo}, {hi}{')' if meta['hi_open'] else ']'}"


def _in_interval(value: float, meta: Mapping[str, Any]) -> bool:
    lo, hi = meta["lo"], meta["hi"]
    above = lo is None or (value > lo if meta["lo_open"] else value >= lo)
    below = hi is None or (value < hi if meta["hi_open"] else value <= hi)
    return above and below


def _as_float(f: Field, label: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _error(f, label, value, "is not a number")
    result = float(value)
    if not math.isfinite(result):
        raise _error(f, label, result, "is not a finite number")
    return result


def _as_int(f: Field, label: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise _error(f, label, value, "is not an integer")
    return int(value)


def _as_float_tuple(f: Field, value: Any) -> tuple[float, ...]:
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
        raise _error(f, f.name, value, "is not a sequence of numbers")
    return tuple(_as_float(f, f"{f.name}[{i}]", v) for i, v in enumerate(value))


def _coerce(f: Field, value: Any) -> Any:
    """Convert ``value`` to the declared type of field ``f`` (or raise ValueError)."""
    if f.type is float:
        return _as_float(f, f.name, value)
    if f.type is int:
        return _as_int(f, f.name, value)
    if f.type is str:
        if not isinstance(value, str):
            raise _error(f, f.name, value, "is not a string")
        return value
    if f.type == tuple[float, ...]:
        return _as_float_tuple(f, value)
    if f.type == tuple[float, ...] | float:
        if isinstance(value, numbers.Number):
            return _as_float(f, f.name, value)
        return _as_float_tuple(f, value)
    raise TypeError(f"field {f.name!r} has unsupported type {f.type!r}")


def _check_field(f: Field, value: Any) -> None:
    """Check ``value`` (every element of a tuple) against the range of field ``f``."""
    meta = f.metadata
    items = ((f"{f.name}[{i}]", v) for i, v in enumerate(value)) if isinstance(value, tuple) \
        else [(f.name, value)]
    for label, v in items:
        if meta["choices"] is not None:
            if v not in meta["choices"]:
                allowed = ", ".join(repr(c) for c in meta["choices"])
                raise _error(f, label, v, f"is not one of {allowed}")
        elif not _in_interval(v, meta):
            raise _error(f, label, v, f"is outside {_interval(meta)}")


def _field(cls: type, name: str) -> Field:
    return cls.__dataclass_fields__[name]


def _ceil(x: float) -> int:
    """Round up, but treat values within 1e-9 (relative) of an integer as that integer."""
    nearest = round(x)
    return nearest if math.isclose(x, nearest, rel_tol=1e-9, abs_tol=1e-12) else math.ceil(x)


# ---------------------------------------------------------------------- sections


@dataclass(frozen=True)
class _Section:
    """Base of the parameter sections: coercion, validation and dict conversion."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _coerce(f, getattr(self, f.name)))
        self._normalize()
        self.validate()

    def _normalize(self) -> None:
        """Hook: bring coerced values into canonical form (before validation)."""

    def validate(self) -> None:
        """Check every value against its allowed range.

        Raises
        ------
        ValueError
            One-line message naming the parameter, the value, the allowed range
            and a suggested fix.
        """
        for f in fields(self):
            _check_field(f, getattr(self, f.name))
        self._validate_relations()

    def _validate_relations(self) -> None:
        """Hook: checks that involve several fields."""

    def to_dict(self) -> dict[str, Any]:
        """Return the section as a plain JSON-compatible dict (tuples become lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
                for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        """Build the section from a dict; missing optional keys take their defaults.

        Raises
        ------
        ValueError
            For unknown or missing keys, or invalid values.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"section {cls.SECTION!r} is {data!r}, not a mapping of "
                             "parameter names to values")
        names = [f.name for f in fields(cls)]
        unknown = [key for key in data if key not in names]
        if unknown:
            raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(repr(k) for k in unknown)} in section "
                             f"{cls.SECTION!r}; allowed: {', '.join(names)}")
        required = [f.name for f in fields(cls)
                    if f.default is MISSING and f.default_factory is MISSING]
        missing = [name for name in required if name not in data]
        if missing:
            raise ValueError(f"missing parameter{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(repr(k) for k in missing)} in section "
                             f"{cls.SECTION!r}; required: {', '.join(required)}")
        return cls(**data)


@dataclass(frozen=True)
class ModelParams(_Section):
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
        Mass per area ``rho``; disk masses are ``pi rho R_i^2``.
    dimension : int
        Spatial dimension (only 2).
    """

    SECTION: ClassVar[str] = "model"

    C: float = _param(300.0, lo=0.0, example="300",
                      why="the hardness C of the soft-core repulsion (Eq. 3b) must be positive")
    exponent: float = _param(0.5, lo=0.0, example="0.5",
                             why="the exponent of the soft-core repulsion (1/2 in Eq. 3a) "
                                 "must be positive")
    Fc: float = _param(1.0, lo=0.0, lo_open=False, example="1.0",
                       why="the capillary force Fc must be non-negative, and positive if eps > 0")
    eps: float = _param(0.01, lo=0.0, lo_open=False, example="0.01",
                        why="the capillary bridge energy must be non-negative (0 for dry disks)")
    size_ratio: float = _param(1.4, lo=1.0, lo_open=False, example="1.4",
                               why="the size ratio R_large/R_small must be at least 1")
    mean_diameter: float = _param(1.0, lo=0.0, example="1.0",
                                  why="the mean disk diameter must be positive")
    density: float = _param(1.0, lo=0.0, example="1.0",
                            why="the mass per area must be positive")
    dimension: int = _param(2, choices=(2,), example="2",
                            why="only two-dimensional disks are implemented")

    def _validate_relations(self) -> None:
        if self.eps > 0 and self.Fc == 0:
            raise _error(_field(ModelParams, "Fc"), "Fc", self.Fc,
                         f"is zero while eps = {self.eps!r} > 0 (the bridge would never "
                         "rupture)", example="1.0 (or --eps 0 for dry disks)")

    @property
    def radii(self) -> tuple[float, float]:
        """``(R_small, R_large)``, see :func:`radii`."""
        return radii(self.size_ratio, self.mean_diameter)

    @property
    def cutoff(self) -> float:
        """Interaction cutoff ``2 R_large + eps / Fc``, see :func:`interaction_cutoff`."""
        return interaction_cutoff(self.size_ratio, self.mean_diameter, self.eps, self.Fc)


@dataclass(frozen=True)
class SystemParams(_Section):
    """The simulated system.

    Attributes
    ----------
    phi : float
        Target packing fraction, in (0, 0.84); a :class:`UserWarning` is issued
        below 0.54 where shear bands make the yield stress history dependent.
    length : float
        Side of the square periodic box.
    seed : int
        Random seed of the initial configuration (LAMMPS range 1..900000000).
    """

    SECTION: ClassVar[str] = "system"

    phi: float = _param(0.80, lo=0.0, hi=PHI_RCP, example="0.8",
                        why="the packing fraction must be below random close packing")
    length: float = _param(20.0, lo=0.0, example="20",
                           why="the box length must be positive")
    seed: int = _param(1, lo=1, hi=_LAMMPS_MAX_SEED, lo_open=False, hi_open=False,
                       example="1", why="LAMMPS random seeds must lie in 1..900000000")

    def _validate_relations(self) -> None:
        if self.phi < PHI_SHEAR_BANDS:
            warnings.warn(f"phi = {self.phi!r} is below {PHI_SHEAR_BANDS}: the disks may "
                          "condense into counter-moving shear bands, which makes the yield "
                          "stress history dependent", UserWarning, stacklevel=5)


@dataclass(frozen=True)
class IntegrationParams(_Section):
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

    integrator: str = _param("verlet", choices=INTEGRATORS, example="gear",
                             why="the integrator is velocity Verlet (fix nve) or the "
                                 "fifth-order Gear predictor-corrector (fix nve/gear)")
    dt: float = _param(1e-3, lo=0.0, example="0.001", why="the time step must be positive")
    skin: float = _param(0.3, lo=0.0, example="0.3",
                         why="the neighbour-list skin must be positive")
    dt_rate: float = _param(0.0, lo=0.0, lo_open=False, example="0.005",
                            why="the rate below which the time step shrinks must be "
                                "non-negative (0: one time step for all rates)")
    dt_exponent: float = _param(0.5, lo=0.0, hi=2.0, hi_open=False, example="0.5",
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
class LadderParams(_Section):
    """The ladder of shear rates, run one after another from fast to slow.

    Attributes
    ----------
    rates : tuple of float
        Shear rates, positive and strictly decreasing.
    strain_per_rate : tuple of float
        Strain run at each rate; a single number given on construction applies to
        all rates and is stored as a tuple (so both spellings have the same id).
    sample_every : int
        Time steps between two samples of the time series.
    transient_strain : float
        Strain discarded at each rate before the automatic transient detection;
        below the strain run at every rate.
    block_error : float
        Target *relative* blocking error of a rung's stationary means (0: every
        rung runs exactly its ``strain_per_rate``, the fixed-strain ladder).
        When positive, ``strain_per_rate[k]`` is the *minimum* strain of rung
        ``k``: after it, the run analyses the rung's samples as
        :class:`~wetgran.analyse.ladder.LadderAnalysis` does and, while the relative
        blocking error of the mean of ``Sxy`` or of the pressure
        ``(Sxx + Syy) / 2`` is above ``block_error`` (or the blocking has not
        converged) and less than :attr:`max_strain_per_rate` has been run at
        this rate, it runs another :attr:`strain_chunk` at the same rate
        (:func:`wetgran.simulate.run.run_ladder`).
    strain_chunk : float
        Strain added per extension of a rung (only with ``block_error > 0``).
    max_strain_per_rate : float
        Largest strain run at one rate (only with ``block_error > 0``; at least
        every ``strain_per_rate``).
        The three adaptive fields are left out of :meth:`to_dict` (and so of the
        run id) while ``block_error`` is 0, so fixed-strain ladders keep their ids.
    """

    SECTION: ClassVar[str] = "ladder"
    _ADAPTIVE: ClassVar[tuple[str, ...]] = ("block_error", "strain_chunk", "max_strain_per_rate")

    rates: tuple[float, ...] = _param(lo=0.0, example="0.1 0.03 0.01",
                                      why="the shear rates must be positive and strictly "
                                          "decreasing (from fast to slow)")
    strain_per_rate: tuple[float, ...] | float = _param(
        lo=0.0, example="5", why="the strain run at each rate must be positive: "
                                 "one value per rate or a single number for all")
    sample_every: int = _param(lo=1, lo_open=False, example="100",
                               why="the number of time steps between samples must be at least 1")
    transient_strain: float = _param(lo=0.0, lo_open=False, example="0.5",
                                     why="the strain discarded at each rate must be "
                                         "non-negative and below the strain run at that rate")
    block_error: float = _param(0.0, lo=0.0, hi=1.0, lo_open=False, example="0.02",
                                why="the target relative blocking error of a rung's means "
                                    "must lie in [0, 1) (0: fixed strain per rate)")
    strain_chunk: float = _param(0.5, lo=0.0, example="0.5",
                                 why="the strain added per extension of a rung must be positive")
    max_strain_per_rate: float = _param(0.0, lo=0.0, lo_open=False, example="20",
                                        why="the largest strain run at one rate must be at "
                                            "least every strain_per_rate when block_error > 0")

    def _normalize(self) -> None:
        if isinstance(self.strain_per_rate, float):
            object.__setattr__(self, "strain_per_rate",
                               (self.strain_per_rate,) * len(self.rates))
        if self.block_error == 0.0:  # fixed strain: the adaptive fields have no meaning
            for name in self._ADAPTIVE:
                object.__setattr__(self, name, _field(LadderParams, name).default)

    def _validate_relations(self) -> None:
        rates_field = _field(LadderParams, "rates")
        if not self.rates:
            raise _error(rates_field, "rates", self.rates, "is empty")
        for i in range(1, len(self.rates)):
            if self.rates[i] >= self.rates[i - 1]:
                raise _error(rates_field, "rates", self.rates,
                             f"is not strictly decreasing (rates[{i}] = {self.rates[i]!r} "
                             f">= rates[{i - 1}] = {self.rates[i - 1]!r})")
        if len(self.strain_per_rate) != len(self.rates):
            raise _error(_field(LadderParams, "strain_per_rate"), "strain_per_rate",
                         self.strain_per_rate, f"has {len(self.strain_per_rate)} values "
                         f"but rates has {len(self.rates)}")
        shortest = min(self.strain_per_rate)
        if self.transient_strain >= shortest:
            rate = self.rates[self.strain_per_rate.index(shortest)]
            raise _error(_field(LadderParams, "transient_strain"), "transient_strain",
                         self.transient_strain,
                         f"is not below the strain {shortest!r} run at rate {rate!r}",
                         example=f"{shortest / 4:g}")
        longest = max(self.strain_per_rate)
        if self.adaptive and self.max_strain_per_rate < longest:
            raise _error(_field(LadderParams, "max_strain_per_rate"), "max_strain_per_rate",
                         self.max_strain_per_rate,
                         f"is outside [{longest:g}, inf) with block_error = "
                         f"{self.block_error!r} (the longest strain_per_rate is {longest!r})",
                         example=f"{4 * longest:g}")

    @property
    def adaptive(self) -> bool:
        """Whether rungs are extended until :attr:`block_error` is met (``block_error > 0``)."""
        return self.block_error > 0.0

    def to_dict(self) -> dict[str, Any]:
        """As for every section, without the adaptive fields while ``block_error`` is 0."""
        d = super().to_dict()
        if not self.adaptive:
            for name in self._ADAPTIVE:
                del d[name]
        return d

    def extended(self, rates: Sequence[float],
                 strain_per_rate: float | None = None) -> Self:
        """Return the same ladder with the lower ``rates`` appended.

        Parameters
        ----------
        rates
            New rates, strictly decreasing and below the last rate of this ladder.
        strain_per_rate
            (Minimum) strain of the new rungs; default the last rung's.

        Returns
        -------
        LadderParams
            Every other field unchanged; the run continued from this ladder's final
            state by :func:`wetgran.measure.extend_runs`.

        Raises
        ------
        ValueError
            If ``rates`` is empty or the extended ladder is invalid (e.g. a new rate
            not below the last one).
        """
        new = tuple(rates)
        if not new:
            raise _error(_field(LadderParams, "rates"), "rates", new,
                         "is empty: give at least one lower rate to extend the ladder with",
                         example=f"{self.rates[-1] / 2:g}")
        strain = self.strain_per_rate[-1] if strain_per_rate is None else strain_per_rate
        return replace(self, rates=self.rates + new,
                       strain_per_rate=self.strain_per_rate + (strain,) * len(new))

    def index(self, rate: float) -> int:
        """Return the position of ``rate`` in :attr:`rates` (relative tolerance 1e-12).

        Raises
        ------
        ValueError
            If ``rate`` is not on the ladder.
        """
        for i, r in enumerate(self.rates):
            if math.isclose(r, rate, rel_tol=1e-12):
                return i
        raise ValueError(f"rate {rate!r} is not on the ladder {self.rates}: "
                         "use one of the ladder's rates")

    def strain_at(self, rate: float) -> float:
        """Return the strain first run at ``rate``: all of it for a fixed-strain ladder,
        the minimum when :attr:`adaptive` (see :meth:`max_strain_at`)."""
        return self.strain_per_rate[self.index(rate)]

    def max_strain_at(self, rate: float) -> float:
        """Return the largest strain run at ``rate``: :meth:`strain_at` for a
        fixed-strain ladder, :attr:`max_strain_per_rate` when :attr:`adaptive`."""
        return self.max_strain_per_rate if self.adaptive else self.strain_at(rate)

    def sample_interval(self, dt: float) -> float:
        """Return the time between two samples, ``sample_every * dt``."""
        if not dt > 0:
            raise ValueError(f"dt = {dt!r} is outside (0, inf): the time step must be "
                             "positive; choose e.g. --dt 0.002")
        return self.sample_every * dt

    def _strain_per_sample(self, rate: float, dt: float) -> float:
        return rate * self.sample_interval(dt)

    def _samples_for(self, strain: float, rate: float, dt: float) -> int:
        return max(1, _ceil(strain / self._strain_per_sample(rate, dt)))

    def n_samples(self, rate: float, dt: float) -> int:
        """Return the number of samples of the first run at ``rate`` (at least 1).

        The strain :meth:`strain_at` is rounded up to whole sample intervals.
        For a fixed-strain ladder these are all samples of the rung; when
        :attr:`adaptive` the minimum, and :meth:`max_samples` the maximum.
        """
        return self._samples_for(self.strain_at(rate), rate, dt)

    def max_samples(self, rate: float, dt: float) -> int:
        """Return the largest number of samples taken at ``rate`` (:meth:`max_strain_at`)."""
        return max(self.n_samples(rate, dt),
                   self._samples_for(self.max_strain_at(rate), rate, dt))

    def steps_at(self, rate: float, dt: float) -> int:
        """Return the number of time steps first run at ``rate``.

        At least ``strain_at(rate) / (rate dt)`` steps, rounded up to a multiple of
        :attr:`sample_every` so that every sample interval is complete: the
        whole rung of a fixed-strain ladder, the minimum when :attr:`adaptive`
        (the realised number is stored with the run).
        """
        return self.n_samples(rate, dt) * self.sample_every

    def max_steps_at(self, rate: float, dt: float) -> int:
        """Return the largest number of time steps run at ``rate`` (whole sample intervals)."""
        return self.max_samples(rate, dt) * self.sample_every

    def chunk_steps(self, rate: float, dt: float) -> int:
        """Return the time steps of one extension by :attr:`strain_chunk` at ``rate``
        (rounded up to whole sample intervals)."""
        return self._samples_for(self.strain_chunk, rate, dt) * self.sample_every

    def transient_samples(self, rate: float, dt: float) -> int:
        """Return the number of leading samples covering :attr:`transient_strain` at ``rate``."""
        return _ceil(self.transient_strain / self._strain_per_sample(rate, dt))


@dataclass(frozen=True)
class GuardParams(_Section):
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

    guard_sample: float = _param(0.1, lo=0.0, example="0.1",
                                 why="the drift needs a positive sample interval (tau)")
    guard_every: float = _param(0.1, lo=0.0, example="0.1",
                                why="the guards need a positive check interval (tau)")
    guard_trace: float = _param(1.0, lo=0.0, example="1.0",
                                why="the guard file needs a positive row interval (tau)")
    guard_overlap: float = _param(0.05, lo=0.0, example="0.05",
                                  why="the largest overlap allowed must be positive (units of D)")
    guard_drift: float = _param(1e-2, lo=0.0, example="0.01",
                                why="the largest energy drift allowed must be positive "
                                    "(F_c D / tau per particle)")
    guard_window: float = _param(3.0, lo=0.0, example="3.0",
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


# ------------------------------------------------------------------------- a run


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

    SECTIONS: ClassVar[dict[str, type[_Section]]] = {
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
        length, cutoff = self.system.length, self.model.cutoff
        if length < 4 * cutoff:
            raise _error(_field(SystemParams, "length"), "length", length,
                         f"is outside [{4 * cutoff:.3g}, inf)",
                         why=f"the box must be at least 4 x the interaction cutoff "
                             f"2 R_large + eps/Fc = {cutoff:.3g} long",
                         example=f"{math.ceil(4 * cutoff)}")
        ladder = self.ladder
        for rate, strain in zip(ladder.rates, ladder.strain_per_rate, strict=True):
            dt = self.integration.dt_at(rate)
            if ladder.n_samples(rate, dt) <= ladder.transient_samples(rate, dt):
                finer = max(1, int((strain - ladder.transient_strain) / (10 * rate * dt)))
                raise _error(_field(LadderParams, "sample_every"), "sample_every",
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
                           self.model.mean_diameter)

    @property
    def realised_phi(self) -> float:
        """Packing fraction of :attr:`n_particles` disks, see :func:`realised_phi`."""
        return realised_phi(self.n_particles, self.system.length, self.model.size_ratio,
                            self.model.mean_diameter)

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


# ----------------------------------------------------------------------- presets


def _geometric(fast: float, slow: float, n: int) -> tuple[float, ...]:
    """Return ``n`` geometrically spaced rates from ``fast`` to ``slow``, 3 significant digits.

    Rounding keeps the values (and hence the run ids) independent of the floating
    point details of the power function.
    """
    return tuple(float(f"{fast * (slow / fast) ** (i / (n - 1)):.3g}") for i in range(n))


PRESETS: dict[str, Callable[[], LadderParams]] = {
    "quick": partial(LadderParams, rates=_geometric(0.05, 0.004, 6), strain_per_rate=2.0,
                     sample_every=100, transient_strain=0.5),
    "standard": partial(LadderParams, rates=_geometric(0.05, 0.001, 8), strain_per_rate=5.0,
                        sample_every=200, transient_strain=1.0),
    "paper": partial(LadderParams, rates=_geometric(0.05, 0.0005, 10), strain_per_rate=20.0,
                     sample_every=500, transient_strain=2.0),
}
"""Named rate ladders (factories).

All start at 0.05/tau: at 0.1/tau the dense wet packing is fluidised (the
granular temperature jumps six-fold and the stresses grow like rate^3.5
between 0.05 and 0.1), a different regime that no approach-to-offset model
describes.  ``quick`` takes about 3 minutes per seed at L = 20 (N = 396) on one core."""


def preset(name: str) -> LadderParams:
    """Return the rate ladder of preset ``name``.

    Parameters
    ----------
    name
        One of the keys of :data:`PRESETS`: ``"quick"``, ``"standard"``, ``"paper"``.

    Raises
    ------
    ValueError
        For an unknown name, listing the allowed ones.
    """
    try:
        factory = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}") from None
    return factory()
