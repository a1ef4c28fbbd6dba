"""The stored measurements, read back: what a report draws and a phase-diagram export holds.

A measurement group of a results file (``/measurements/<key>``, written by
:func:`wetgran.measure.aggregate`) and a point of a phase-diagram document
(:mod:`wetgran.phase_data`, converted to the same tree) are read into one
:class:`Measurement` with its :class:`ComponentFit` per stress component; the
``/phase_diagram`` group into a :class:`PhaseDiagram`, and the metadata of each run
into a :class:`RunInfo`.  :func:`read_results` reads all of them from a results
file; :mod:`wetgran.report` draws them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .analyse.balance import RateBalance, combine_seeds
from .flags import of_component
from .reduce.offsets import MODELS
from .reduce.scaling import eq6_scaling
from .reduce.stress import COMPONENTS, YieldStress
from .storage import MEASUREMENTS, ResultsFile, ResultsFileError

__all__ = [
    "MODEL_ALIASES",
    "PHASE_DIAGRAM",
    "ComponentFit",
    "FloatArray",
    "Measurement",
    "PhaseDiagram",
    "RunInfo",
    "eq6_or_nan",
    "eq7_basis",
    "load_measurements",
    "read_results",
]

FloatArray = NDArray[np.float64]

PHASE_DIAGRAM = "phase_diagram"
"""Group of the phase-diagram fits written by a sweep."""
MODEL_ALIASES: Mapping[str, str] = {"power": "power_law"}
"""Model names accepted in ``fits/<component>/model`` besides the keys of ``MODELS``."""


def _json_list(value: Any) -> tuple[str, ...]:
    """A list attribute: JSON text, comma-separated text, or a dataset of strings."""
    if value is None:
        return ()
    if isinstance(value, np.ndarray | list | tuple):
        return tuple(str(v) for v in np.asarray(value).ravel())
    text = str(value).strip()
    if not text:
        return ()
    try:
        parsed = json.loads(text)
    except json.JSONDecodeError:
        return tuple(part.strip() for part in text.split(",") if part.strip())
    if isinstance(parsed, list):
        return tuple(str(v) for v in parsed)
    return (str(parsed),)


def _json_dict(value: Any, where: str, source: Path) -> dict[str, float]:
    if value is None:
        return {}
    if isinstance(value, Mapping):  # written as a subgroup instead of JSON text
        return {str(k): float(v) for k, v in value.items()}
    try:
        parsed = json.loads(str(value))
    except json.JSONDecodeError as exc:
        raise ResultsFileError(f"attribute {where!r} in results file '{source}' is not JSON "
                               f"({exc}): rewrite the measurement") from exc
    if not isinstance(parsed, dict):
        raise ResultsFileError(f"attribute {where!r} in results file '{source}' is not a JSON "
                               "object of parameter names to values: rewrite the measurement")
    return {str(k): float(v) for k, v in parsed.items()}


def _require(tree: Mapping[str, Any], name: str, where: str, source: Path) -> Any:
    if name not in tree:
        raise ResultsFileError(f"'{where}' in results file '{source}' lacks {name!r}: rerun "
                               "'wetgran measure' or 'wetgran sweep' to rewrite it")
    return tree[name]


def _float(tree: Mapping[str, Any], name: str, default: float = math.nan) -> float:
    value = tree.get(name)
    return default if value is None else float(value)


@dataclass(frozen=True)
class ComponentFit:
    """The stored offset fit of one stress component (``fits/<component>/``).

    Attributes
    ----------
    component : str
        ``"Sxx"``, ``"Syy"`` or ``"Sxy"``.
    model : str
        Model name as stored (a key of :data:`wetgran.reduce.offsets.MODELS` or of
        :data:`MODEL_ALIASES`).
    offset, offset_err : float
        ``S0`` and its standard error.
    params : Mapping[str, float]
        Model parameters by the names of :data:`wetgran.reduce.offsets.MODELS`.
    flags : tuple[str, ...]
        Fit flags, e.g. ``"no_plateau"``.
    """

    component: str
    model: str
    offset: float
    offset_err: float
    params: Mapping[str, float]
    flags: tuple[str, ...]

    @property
    def problem(self) -> str | None:
        """Why the model curve cannot be evaluated, or None."""
        name = MODEL_ALIASES.get(self.model, self.model)
        if name not in MODELS:
            return f"unknown model {self.model!r}; known: {', '.join(sorted(MODELS))}"
        missing = [p for p in MODELS[name].param_names if p != "S0" and p not in self.params]
        if missing:
            return f"model {self.model!r} lacks the parameter(s) {', '.join(missing)}"
        return None

    def evaluate(self, rates: ArrayLike) -> FloatArray:
        """The fitted model at ``rates`` (``S0`` defaults to :attr:`offset`).

        Raises
        ------
        ValueError
            If the model is unknown or a parameter is missing (see :attr:`problem`).
        """
        problem = self.problem
        if problem is not None:
            raise ValueError(f"cannot evaluate the {self.component} fit: {problem}")
        model = MODELS[MODEL_ALIASES.get(self.model, self.model)]
        values = {"S0": self.offset, **self.params}
        args = [float(values[name]) for name in model.param_names]
        return np.asarray(model.evaluate(np.asarray(rates, dtype=float), *args), dtype=float)

    @classmethod
    def from_tree(cls, component: str, tree: Mapping[str, Any], where: str,
                  source: Path) -> ComponentFit:
        """Build from a ``fits/<component>`` group as read by :func:`~wetgran.storage.read_tree`."""
        params = _json_dict(tree.get("params"), f"{where}/params", source)
        if not params:  # OffsetFit.to_dict() style: param_<name>, param_<name>_err
            params = {k[6:]: float(v) for k, v in tree.items()
                      if k.startswith("param_") and not k.endswith("_err")}
        return cls(component=component,
                   model=str(_require(tree, "model", where, source)),
                   offset=float(_require(tree, "offset", where, source)),
                   offset_err=_float(tree, "offset_err"),
                   params=params,
                   flags=_json_list(tree.get("flags")))


@dataclass(frozen=True, eq=False)
class Measurement:
    """One aggregated measurement (``/measurements/<key>``).

    Attributes
    ----------
    key : str
        Group name, e.g. ``"phi0.8_eps0.01_L20"``.
    phi, eps, length : float
        Packing fraction, capillary bridge energy and box length.
    n_seeds : int
        Number of seeds averaged.
    run_ids : tuple[str, ...]
        Runs that entered the averages.
    flags : tuple[str, ...]
        Flags of the measurement.
    stress : wetgran.reduce.stress.YieldStress
        Yield stress (Eq. 2) and principal stresses (Eq. 1) with standard errors.
    rate : ndarray
        Shear rates of the seed-averaged curves (ladder order).
    values, errors : Mapping[str, ndarray]
        Seed-averaged ``Sxx``, ``Syy``, ``Sxy`` and (if stored) ``T_G`` with errors.
    fits : Mapping[str, ComponentFit]
        Offset fits by component (those stored).
    energy_balance : tuple[wetgran.analyse.balance.RateBalance, ...]
        Energy balance per rate (empty if not stored: older files).
    """

    key: str
    phi: float
    eps: float
    length: float
    n_seeds: int
    run_ids: tuple[str, ...]
    flags: tuple[str, ...]
    stress: YieldStress
    rate: FloatArray
    values: Mapping[str, FloatArray]
    errors: Mapping[str, FloatArray]
    fits: Mapping[str, ComponentFit]
    energy_balance: tuple[RateBalance, ...] = ()

    @property
    def sigma_y(self) -> float:
        """Yield stress, ``stress.sigma_y``."""
        return self.stress.sigma_y

    @property
    def sigma_y_err(self) -> float:
        """Its standard error, ``stress.sigma_y_err``."""
        return self.stress.sigma_y_err

    @property
    def label(self) -> str:
        """``"φ = 0.8, ε = 0.01, L = 20"``."""
        return f"φ = {self.phi:g}, ε = {self.eps:g}, L = {self.length:g}"

    @property
    def all_flags(self) -> tuple[str, ...]:
        """Measurement flags, then fit flags ``"<component>:<flag>"`` not already among them."""
        extra = tuple(of_component(c, flag) for c, fit in self.fits.items()
                      for flag in fit.flags)
        return self.flags + tuple(f for f in extra if f not in self.flags)

    @property
    def eq7_basis(self) -> float:
        """``eps**(1/2) * eq6_scaling(phi)``; NaN outside ``0 < phi < 0.84``, ``eps > 0``."""
        return eq7_basis(self.phi, self.eps)

    @property
    def has_error(self) -> bool:
        """Whether ``sigma_y_err`` is finite and positive (usable as a fit weight)."""
        return math.isfinite(self.sigma_y_err) and self.sigma_y_err > 0

    @classmethod
    def from_tree(cls, key: str, tree: Mapping[str, Any], source: Path) -> Measurement:
        """Build from a measurement group as read by :func:`~wetgran.storage.read_tree`."""
        where = f"/{MEASUREMENTS}/{key}"
        rate = np.asarray(_require(tree, "rate", where, source), dtype=float).ravel()
        values: dict[str, FloatArray] = {}
        errors: dict[str, FloatArray] = {}
        for name in (*COMPONENTS, "T_G"):
            if name not in tree and name == "T_G":
                continue
            values[name] = np.asarray(_require(tree, name, where, source), dtype=float).ravel()
            errors[name] = np.asarray(tree.get(f"{name}_err", np.full(rate.size, np.nan)),
                                      dtype=float).ravel()
            if values[name].size != rate.size or errors[name].size != rate.size:
                raise ResultsFileError(f"'{where}' in results file '{source}': {name} has "
                                       f"{values[name].size} values and {errors[name].size} "
                                       f"errors for {rate.size} rates; rewrite it")
        fits_tree = tree.get("fits", {})
        fits = {c: ComponentFit.from_tree(c, fits_tree[c], f"{where}/fits/{c}", source)
                for c in COMPONENTS if isinstance(fits_tree.get(c), Mapping)}
        run_ids = _json_list(tree.get("run_ids"))
        energy = _energy_balance(tree.get("energy_balance"), f"{where}/energy_balance", source)
        return cls(
            key=key,
            phi=float(_require(tree, "phi", where, source)),
            eps=float(_require(tree, "eps", where, source)),
            length=float(_require(tree, "length", where, source)),
            n_seeds=int(tree.get("n_seeds", len(run_ids))),
            run_ids=run_ids,
            flags=_json_list(tree.get("flags")),
            stress=YieldStress(
                sigma_y=float(_require(tree, "sigma_y", where, source)),
                sigma_y_err=_float(tree, "sigma_y_err"),
                sigma1=_float(tree, "sigma1"), sigma1_err=_float(tree, "sigma1_err"),
                sigma2=_float(tree, "sigma2"), sigma2_err=_float(tree, "sigma2_err")),
            rate=rate, values=values, errors=errors, fits=fits, energy_balance=energy,
        )


def _energy_balance(tree: Any, where: str, source: Path) -> tuple[RateBalance, ...]:
    """The ``energy_balance`` group of a measurement, or ``()`` if it has none."""
    if not isinstance(tree, Mapping):
        return ()
    rate = np.asarray(_require(tree, "rate", where, source), dtype=float).ravel()
    per_seed = np.atleast_2d(np.asarray(_require(tree, "per_seed", where, source), dtype=float))
    per_seed_err = np.atleast_2d(np.asarray(_require(tree, "per_seed_err", where, source),
                                            dtype=float))
    if per_seed.shape[1:] != rate.shape or per_seed_err.shape != per_seed.shape:
        raise ResultsFileError(f"'{where}' in results file '{source}': per-seed ratios of "
                               f"shape {per_seed.shape} for {rate.size} rates; rewrite it")
    missing = [m for m in str(tree.get("missing", "")).split(",") if m]
    return combine_seeds(rate, per_seed, per_seed_err, [missing])


@dataclass(frozen=True)
class PhaseDiagram:
    """The optional ``/phase_diagram`` group of a sweep.

    Attributes
    ----------
    B, B_err, chi2 : float
        Eq. 7 prefactor, its error and the chi-square of the fit (NaN if absent).
    K : Mapping[float, tuple[float, float]]
        Eq. 6 prefactor ``(K, K_err)`` by ``eps``.
    """

    B: float
    B_err: float
    chi2: float
    K: Mapping[float, tuple[float, float]]

    def K_for(self, eps: float) -> tuple[float, float] | None:
        """``(K, K_err)`` of the Eq. 6 fit at ``eps`` (``math.isclose``), or None."""
        for value, k in self.K.items():
            if math.isclose(value, eps, rel_tol=1e-9, abs_tol=1e-15):
                return k
        return None

    @classmethod
    def from_tree(cls, tree: Mapping[str, Any]) -> PhaseDiagram:
        """Build from the ``/phase_diagram`` group as read by :func:`~wetgran.storage.read_tree`."""
        eq6 = tree.get("eq6", {})
        k = {float(g["eps"]): (_float(g, "K"), _float(g, "K_err"))
             for g in eq6.values() if isinstance(g, Mapping) and "eps" in g}
        return cls(_float(tree, "eq7_B"), _float(tree, "eq7_B_err"), _float(tree, "eq7_chi2"), k)


@dataclass(frozen=True)
class RunInfo:
    """Metadata of one stored run: id, software versions and completion time."""

    run_id: str
    versions: Mapping[str, str]
    finished_utc: str


def _read_optional(rf: ResultsFile, path: str) -> dict[str, Any] | None:
    """The group at ``path``, or None if the (already validated) file has no such group."""
    try:
        return rf.read_group(path)
    except ResultsFileError:
        if not rf.exists():
            raise
        return None


def _open(path: str | Path) -> ResultsFile:
    """A validated results file (raises :class:`ResultsFileError` if missing or foreign)."""
    rf = ResultsFile(path)
    rf.finished_runs()  # also raises for a file that does not exist
    return rf


def _measurements(rf: ResultsFile) -> list[Measurement]:
    tree = _read_optional(rf, MEASUREMENTS) or {}
    groups = {k: v for k, v in tree.items() if isinstance(v, Mapping)}
    if not groups:
        raise ValueError(f"results file '{rf.path}' has no measurements: run 'wetgran "
                         "measure' or 'wetgran sweep' first")
    ms = [Measurement.from_tree(key, group, rf.path) for key, group in groups.items()]
    return sorted(ms, key=lambda m: (m.phi, m.eps, m.length, m.key))


def load_measurements(path: str | Path) -> list[Measurement]:
    """Read all measurements of a results file, sorted by ``(phi, eps, L, key)``.

    Raises
    ------
    ResultsFileError
        If the file is missing, not a wetgran results file, or a measurement lacks
        a required entry.
    ValueError
        If the file has no measurements.
    """
    return _measurements(_open(path))


def _runs(rf: ResultsFile) -> list[RunInfo]:
    """Versions of every stored run (reads each run in full: cost grows with the file)."""
    infos = []
    for run_id in sorted(rf.finished_runs()):
        run = rf.read_run(run_id)
        infos.append(RunInfo(run_id, {str(k): str(v) for k, v in run["versions"].items()},
                             str(run["finished_utc"])))
    return infos


def eq6_or_nan(phi: float) -> float:
    """``eq6_scaling(phi)``, NaN outside its domain ``0 < phi < phi_rcp``."""
    try:
        return float(eq6_scaling(phi))
    except ValueError:
        return math.nan


def eq7_basis(phi: float, eps: float) -> float:
    """``eps**(1/2) * eq6_scaling(phi)``; NaN outside ``0 < phi < phi_rcp``, ``eps > 0``."""
    return math.sqrt(eps) * eq6_or_nan(phi) if eps > 0 else math.nan


def read_results(path: str | Path) -> tuple[Path, list[Measurement], PhaseDiagram | None,
                                            list[RunInfo]]:
    """Measurements, phase-diagram fit and runs of a results file.

    Returns
    -------
    path, measurements, phase_diagram, runs
        The file's path; its measurements as by :func:`load_measurements`; its
        ``/phase_diagram`` group (None if it has none); every finished run (reading
        each run in full: the cost grows with the file).

    Raises
    ------
    ResultsFileError
        As for :func:`load_measurements`.
    ValueError
        If the file has no measurements.
    """
    rf = _open(path)
    ms = _measurements(rf)
    pd_tree = _read_optional(rf, PHASE_DIAGRAM)
    pd = PhaseDiagram.from_tree(pd_tree) if pd_tree is not None else None
    return rf.path, ms, pd, _runs(rf)
