"""The phase diagram as data: results files -> one small JSON file, and back.

:func:`export_phase_diagram` (``wetgran export``) reads the measurements of one or
more results files (:class:`wetgran.storage.ResultsFile`) and of phase-diagram
documents it wrote before, and writes one JSON document, atomically (temporary file
in the same directory, fsync, rename):

``format``, ``format_version``
    ``"wetgran-phase-diagram"``, :data:`FORMAT_VERSION`.
``created_utc``, ``exported_with``, ``sources``
    Time of the export, the versions of the exporting software, and per results
    file its path, number of runs and of measurements (per JSON source: its path,
    ``format``, ``n_points``, ``n_replaced``, ``created_utc`` and its ``error_model``
    if it had one).
``replaced``
    Only with a JSON source: the points of a JSON source replaced by the same point
    of a results file (``key``, ``source``, ``by``).
``error_model``
    Only with ``error_model`` (``--error-model``): the error model the systematic
    terms were re-evaluated with (``path``, ``sha256``, ``source``) and the keys
    ``re_evaluated``, ``not_re_evaluated`` (with the reason) and
    ``sigma_y_err_changed``.
``versions``
    The distinct sets of versions (LAMMPS, plugin, wetgran, ...) of the runs, each
    with its number of runs; ``points[i].runs[j].versions`` indexes this list.
``phi_rcp``, ``units``
    The random close packing of Eqs. 6--7 and the units of the numbers.
``points``
    One entry per measured state point, sorted by ``(phi, eps, length)``:
    ``key, phi, eps, length, seeds, n_seeds, run_ids``; ``sigma_y, sigma_y_err``
    (Eq. 2); ``offsets`` (``{component: {value, error}}``); ``principal`` (Eq. 1);
    ``energy_balance`` (the measurement's stored energy balance per rate, or null if
    it has none); ``flags``; ``cpu_seconds`` (sum of the stored ``wall_time`` of its
    runs: each run is one serial LAMMPS process, so this is the core time it used,
    including waits on a shared core); ``command`` (the ``wetgran measure`` line
    that reproduces the point from scratch, built from the stored parameters of its
    runs; for a target measurement the ``wetgran measure --target-error ...`` line
    of :func:`target_command`; null with ``command_note`` if the CLI cannot express
    them); for a target measurement also ``target`` (target, met, systematics, the
    achieved split: statistics, extrapolation, model, finite size, protocol, each with its
    measured/estimated status, and the sums ``counted``, ``systematic``, ``total``)
    and ``sigma_y_stat_err``, ``sigma_y_sys_err``, ``sigma_y_total_err``; ``curves``
    (seed-averaged ``Sxx, Syy, Sxy, T_G, z_bridge`` with errors per rate) and
    ``fits`` (the offset fit per component: model, parameters, flags) -- all that
    :mod:`wetgran.report` needs to redraw the figures; ``runs`` (id, seed, finish
    time, wall time, status, version set); ``failed_runs`` (runs stopped by a run
    guard, never counted into ``sigma_y``); ``phi_realised``, ``n_atoms``; ``source``.
``fits``
    :func:`scaling_fits` of the points with a number.

**JSON sources.**  A source with the suffix ``.json``, or whose ``format`` is
:data:`FORMAT`, is a document written before (its HDF5 files need not exist any
more): its points are carried over as they are (``source``, ``runs``, ``command``,
``target``, ...), the version indices of their runs remapped into this document's
``versions``.  A point that is also in a results file is replaced by that one (the
re-measured point wins, whatever the order of the sources; listed in ``replaced``);
the same point in two results files, or in two JSON sources, is an error.  The fits
are recomputed over the final points.

**Re-evaluating the systematic terms** (:func:`resplit`, ``--error-model``).  The plan
of every target point with a ``sigma_y`` is rebuilt from its ``command``: its options
are read back (:func:`wetgran.options.target_options`) and planned as the CLI plans
them (:func:`wetgran.options.target_plans`, the code path of ``--dry-run``) with the
new error model (:func:`replan`); its model, finite-size and protocol terms replace
those of ``target.split`` (the previous split is kept as ``target.split_before``),
statistics and extrapolation stay as measured, and ``target.counted``, ``systematic``,
``total``, ``met``, ``sigma_y_sys_err`` and ``sigma_y_total_err`` are recomputed;
``sigma_y_err`` changes only for ``--systematics count`` (it is the total there).
``target.resplit`` names the error model (``path``, ``sha256``, ``source``), says what
happened to ``sigma_y_err`` and holds the numbers before (with an earlier
re-evaluation's record).  The ``command`` is kept: it names the error model the
measurement ran with, on which its rounds depend.  Points without a target record or
without a ``sigma_y`` are left as they are.

Strict JSON: a number that was not measured is ``null``.  **No number without a
plateau or with shear banding**: a point flagged ``shear_banding`` gets
``sigma_y = null`` (and null principal stresses) in the export even where the
results file holds a value, since a yield stress of a banded packing depends on
its history; its offsets stay (they are measured stresses).  No time series is
exported; the file stays at a few kB per point.

:func:`load_phase_json` reads such a document back into the objects of
:mod:`wetgran.records` that :mod:`wetgran.report` draws (``wetgran report FILE.json``).
"""

from __future__ import annotations

import json
import math
import os
import shlex
import tempfile
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import MISSING, dataclass, fields
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from .flags import SHEAR_BANDING as FLAG_SHEAR_BANDING
from .flags import is_no_plateau, is_target_not_met, target_not_met
from .options import target_options, target_plans
from .params import PRESETS, RunParams
from .records import Measurement, PhaseDiagram, RunInfo
from .reduce.scaling import (
    EQ7_EXPONENTS,
    ScalingFit,
    fit_eps_exponent,
    fit_eq6,
    fit_eq7,
    fit_eq7_free,
)
from .reduce.stress import COMPONENTS
from .storage import MEASUREMENTS, ResultsFile, ResultsFileError
from .versions import versions as current_versions

if TYPE_CHECKING:
    from .target import ErrorModel, Plan

__all__ = [
    "FLAG_SHEAR_BANDING",
    "FORMAT",
    "FORMAT_VERSION",
    "PACKAGE_ERROR_MODEL",
    "PhaseJSON",
    "build_document",
    "error_model_record",
    "export_phase_diagram",
    "load_phase_json",
    "measure_command",
    "replan",
    "resplit",
    "scaling_fits",
    "target_command",
    "write_json_atomic",
]

TARGETS = "targets"
"""Group of the target records (:mod:`wetgran.target`)."""
FORMAT = "wetgran-phase-diagram"
FORMAT_VERSION = 1
CURVE_NAMES = (*COMPONENTS, "T_G", "z_bridge")
"""Seed-averaged curves exported per point (with ``<name>_err``)."""
UNITS = {"stress": "F_c/D", "rate": "1/tau", "eps": "F_c D", "T_G": "F_c D",
         "length": "D", "cpu_seconds": "s"}

# run parameter -> option of 'wetgran measure'; parameters not listed here (and not
# handled below: seed, the ladder, the integrator) must have their default value
_OPTIONS = {("system", "phi"): "--phi", ("model", "eps"): "--eps",
            ("system", "length"): "--length", ("model", "C"): "--C",
            ("model", "exponent"): "--exponent", ("integration", "dt"): "--dt",
            ("integration", "skin"): "--skin"}
_LADDER_OPTIONS = {"sample_every": "--sample-every", "transient_strain": "--transient-strain"}


# --------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------


def _clean(obj: Any) -> Any:
    """JSON-ready copy: numpy to Python, NaN and infinities to None."""
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def _number(value: Any) -> float:
    """A stored number as float; None (JSON null) becomes NaN."""
    return math.nan if value is None else float(value)


def _json_field(value: Any) -> Any:
    """A measurement attribute stored as JSON text (``run_ids``, ``flags``, ...)."""
    if isinstance(value, str):
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return [part for part in value.split(",") if part]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _arg(value: float) -> str:
    """Shortest round-trip text of a number, without a trailing ``.0``."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def write_json_atomic(document: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write ``document`` as strict JSON to ``path`` atomically.

    The text goes to a temporary file in the same directory, which is fsynced and
    renamed over ``path``; a crash leaves the old file or the new one, never a
    partial one.

    Raises
    ------
    ValueError
        If ``document`` holds NaN or infinities (strict JSON has none).
    OSError
        If the directory does not exist or is not writable.
    """
    out = Path(path)
    text = json.dumps(document, indent=1, allow_nan=False) + "\n"
    fd, name = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(name, 0o644)
        os.replace(name, out)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    dir_fd = os.open(out.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
    return out


# --------------------------------------------------------------------------------------
# the command that reproduces a point
# --------------------------------------------------------------------------------------


def _default(section: str, name: str) -> Any:
    cls = RunParams.SECTIONS[section]
    for f in fields(cls):
        if f.name == name:
            if f.default is not MISSING:
                return f.default
            if f.default_factory is not MISSING:
                return f.default_factory()
    return MISSING


def _ladder_args(ladder: Mapping[str, Any]) -> tuple[list[str], str | None]:
    for name, factory in PRESETS.items():
        if factory().to_dict() == dict(ladder):
            return ["--preset", name], None
    if float(ladder.get("block_error", 0.0)) > 0:
        return [], ("the ladder's rungs are adaptive (block_error, e.g. of a target "
                    "measurement), which the options of 'wetgran measure' cannot express")
    strains = {float(s) for s in ladder["strain_per_rate"]}
    if len(strains) != 1:
        return [], ("the ladder runs different strains per rate, which --strain-per-rate "
                    "cannot express")
    args = ["--rates", ",".join(_arg(r) for r in ladder["rates"]),
            "--strain-per-rate", _arg(strains.pop())]
    for name, option in _LADDER_OPTIONS.items():
        value = ladder[name]
        args += [option, str(value) if isinstance(value, int) else _arg(value)]
    return args, None


def measure_command(params: Sequence[Mapping[str, Any]],
                    out: str | None = None) -> tuple[str | None, str | None]:
    """The ``wetgran measure`` line that reruns the runs of one state point.

    Every parameter the command line can set is written out (not left to the
    defaults, which may change); the ladder as ``--preset`` if it is one, else
    as ``--rates``, ``--strain-per-rate``, ``--sample-every``, ``--transient-strain``.

    Parameters
    ----------
    params
        ``RunParams.to_dict()`` of every run of the point (one per seed).
    out
        Results file of the command (default ``<key>.h5``).

    Returns
    -------
    command, note : str or None
        The command, or None and the reason why the command line cannot express
        the runs (seeds that are not consecutive, runs that differ in more than the
        seed, a parameter without an option that differs from its default).
    """
    if not params:
        return None, "the point has no stored runs"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # low phi: flagged per measurement
        runs = [RunParams.from_dict(p).to_dict() for p in params]
    seeds = sorted(int(r["system"]["seed"]) for r in runs)
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        return None, (f"the seeds {seeds} are not consecutive: 'wetgran measure' runs seeds "
                      "FIRST..FIRST+N-1")
    base = {s: {k: v for k, v in sec.items() if not (s == "system" and k == "seed")}
            for s, sec in runs[0].items()}
    for r in runs[1:]:
        other = {s: {k: v for k, v in sec.items() if not (s == "system" and k == "seed")}
                 for s, sec in r.items()}
        if other != base:
            return None, "the runs of the point differ in more than the seed"
    args = ["wetgran", "measure"]
    for (section, name), option in _OPTIONS.items():
        args += [option, _arg(base[section][name])]
    args += ["--seeds", str(len(seeds)), "--first-seed", str(seeds[0])]
    ladder_args, note = _ladder_args(base["ladder"])
    if note is not None:
        return None, note
    args += ladder_args
    for section, values in base.items():
        for name, value in values.items():
            if (section, name) in _OPTIONS or section == "ladder":
                continue
            if section == "integration" and name == "integrator":
                if value != _default(section, name):
                    args += ["--integrator", str(value)]
                continue
            if value != _default(section, name):
                return None, (f"{section}.{name} = {value!r} differs from its default and "
                              "has no option of 'wetgran measure'")
    from .measure import measurement_key

    key = measurement_key(base["system"]["phi"], base["model"]["eps"], base["system"]["length"])
    args += ["--out", out or f"{key}.h5"]
    return shlex.join(args), None


SHIPPED_ERROR_MODEL = "wetgran/data/error_model.json"
"""How a target record names the error model shipped in the package."""


def _option_value(key: str, value: Any) -> str:
    if key == "rates":
        return ",".join(_arg(r) for r in value)
    if isinstance(value, str):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return _arg(value)


def target_command(record: Mapping[str, Any], phi: float, eps: float,
                   out: str | None = None) -> tuple[str | None, str | None]:
    """The ``wetgran measure --target-error ...`` line that reruns a target measurement.

    The controller is deterministic (module :mod:`wetgran.target`), so the same
    options give the same plan, rounds and runs: ``--phi``, ``--eps``,
    ``--target-error``, every fixed setting as given, ``--first-seed``,
    ``--min-seeds``, ``--systematics``, ``--max-cpu-hours``, ``--dump-frames`` and
    the error model
    (``--error-model`` unless it is the one shipped with this wetgran version).

    Parameters
    ----------
    record
        The ``targets/<key>`` record (:meth:`wetgran.target.TargetResult.record`).
    phi, eps
        The state point.
    out
        Results file of the command (default ``<key>.h5``).

    Returns
    -------
    command, note : str or None
        The command, or None and the reason it cannot be written.
    """
    from .measure import measurement_key
    from .target import TARGET_FIXABLE

    if "fixed_values" not in record:
        return None, ("the target record predates fixed_values (the values of the fixed "
                      "settings): rerun it with this wetgran to record them")
    model_file = str(record.get("error_model") or "")
    if not model_file:
        return None, ("the target measurement's error model was passed as an object, not a "
                      "file: no command line can name it")
    settings, fixed = record["settings"], record["fixed_values"]
    args = ["wetgran", "measure", "--phi", _arg(phi), "--eps", _arg(eps),
            "--target-error", _arg(record["target"])]
    for key in TARGET_FIXABLE:
        if key in fixed and key != "first_seed":
            args += ["--" + key.replace("_", "-"), _option_value(key, fixed[key])]
    args += ["--first-seed", str(int(settings["seeds"][0]))]
    if settings.get("min_seeds") is not None:
        args += ["--min-seeds", str(int(settings["min_seeds"]))]
    args += ["--systematics", str(record.get("systematics", "count"))]
    if record.get("max_cpu_hours") is not None:
        args += ["--max-cpu-hours", _arg(record["max_cpu_hours"])]
    if "dump_frames" in record:  # the shear-banding flag (a stop) depends on them
        args += ["--dump-frames", str(int(record["dump_frames"]))]
    if model_file != SHIPPED_ERROR_MODEL:
        args += ["--error-model", model_file]
    key = measurement_key(phi, eps, float(settings["length"]))
    args += ["--out", out or f"{key}.h5"]
    return shlex.join(args), None


def _target_fields(record: Mapping[str, Any]) -> dict[str, Any]:
    """The export's ``target`` of a target point: target, met, systematics, the achieved
    error split (each term's value and measured/estimated status) and its sums."""
    from .target import TERMS

    achieved = record["achieved"]
    terms = [t for t in TERMS if t in achieved]  # a record before the protocol term: four
    return {"target": record["target"], "met": record["met"],
            "systematics": record.get("systematics", "count"),
            "sigma_y_err_is": record.get("sigma_y_err_is", "total"),
            "split": {t: {k: achieved[t].get(k) for k in ("value", "status", "measured",
                                                          "source")} for t in terms},
            **{k: achieved.get(k) for k in ("counted", "systematic", "total")},
            "flags": record.get("flags", []), "n_rounds": len(record.get("rounds", []))}


# --------------------------------------------------------------------------------------
# re-evaluating the systematic terms with another error model
# --------------------------------------------------------------------------------------

PACKAGE_ERROR_MODEL = "package"
"""The name that selects the error model shipped in the package (``--error-model package``;
a file of that name is given as ``./package``)."""
SPLIT_KEYS = ("value", "status", "measured", "source")
"""The fields of each term of an exported ``target.split``."""
_TERM_SETTINGS = ("integrator", "dt", "C", "exponent", "dt_rate", "dt_exponent", "length")
"""Fixable settings the model and finite-size terms depend on (with the ladder's strain,
transient and adaptivity, which the protocol term depends on)."""


def error_model_record(error_model: ErrorModel | str | os.PathLike[str]
                       ) -> tuple[ErrorModel, dict[str, Any]]:
    """The error model and how a document names it: ``{"path", "sha256", "source"}``.

    Parameters
    ----------
    error_model
        A path, :data:`PACKAGE_ERROR_MODEL` (the one shipped in the package, named
        ``wetgran/data/error_model.json`` as in the target records), or a
        :class:`wetgran.target.ErrorModel` (its ``sha256`` is then null: the object has
        no file).

    Raises
    ------
    ValueError
        If the file cannot be read or is not a valid error model (one line).
    """
    import hashlib
    import importlib.resources

    from .target import ErrorModel, load_error_model

    if isinstance(error_model, ErrorModel):
        return error_model, {"path": error_model.path or None, "sha256": None,
                             "source": error_model.source}
    if str(error_model) == PACKAGE_ERROR_MODEL:
        em = load_error_model(None)
        data = (importlib.resources.files("wetgran") / "data" / "error_model.json").read_bytes()
        name = SHIPPED_ERROR_MODEL
    else:
        em = load_error_model(error_model)  # the readable one-line errors
        data, name = Path(error_model).read_bytes(), str(error_model)
    return em, {"path": name, "sha256": hashlib.sha256(data).hexdigest(), "source": em.source}


def _term_settings(p: Plan) -> tuple[Any, ...]:
    """What a plan's model, finite-size and protocol terms depend on."""
    lad = p.ladder
    return (p.integration.integrator, p.integration.dt, p.integration.dt_rate,
            p.integration.dt_exponent, p.model.C, p.model.exponent, p.length,
            tuple(lad.strain_per_rate), lad.transient_strain, lad.block_error > 0)


def replan(entry: Mapping[str, Any], error_model: ErrorModel) -> Plan:
    """The plan of an exported target point, rebuilt from its ``command`` with ``error_model``.

    The command's options are read back by :func:`wetgran.options.target_options` and
    planned by :func:`wetgran.options.target_plans` (the path of ``--dry-run``), with
    two changes: the
    error model is ``error_model`` instead of the one the command names, and the budget
    (``--max-cpu-hours``) is left out: it caps the seeds only, not the error terms, and
    the costs of another error model could refuse a budget the measurement ran within.
    A setting the command leaves to the planner (the contact model, the box, the ladder)
    must come out as the planner chose it with the point's own error model (the one its
    command names), or the terms would be those of another measurement.

    Parameters
    ----------
    entry
        A point of a phase-diagram document with a target-mode ``command``.
    error_model : wetgran.target.ErrorModel

    Returns
    -------
    wetgran.target.Plan

    Raises
    ------
    ValueError
        If the command is not a target-mode ``wetgran measure`` line, the planner refuses
        it with ``error_model`` (one line naming the point), it plans another point, or a
        setting it chose differs from the measured one.
    """
    from .target import load_error_model

    key = entry.get("key")
    try:
        opts = target_options(str(entry.get("command") or ""))
    except ValueError as exc:
        raise ValueError(f"point {key}: {exc}") from None
    opts.pop("max_cpu_hours", None)
    own = opts.pop("error_model", None)

    def planned(em: ErrorModel) -> Plan:
        try:
            return target_plans(opts, [opts["phi"]], [opts["eps"]], error_model=em)[0]
        except ValueError as exc:
            raise ValueError(f"point {key}: cannot re-plan with the error model "
                             f"'{em.path or '(object)'}': {str(exc).splitlines()[0]}") from None

    p = planned(error_model)
    if not all(math.isclose(a, float(entry[b]), rel_tol=1e-9)
               for a, b in ((p.phi, "phi"), (p.eps, "eps"), (p.length, "length"))):
        raise ValueError(f"point {key}: its command plans phi {p.phi:g}, eps {p.eps:g}, "
                         f"L {p.length:g}, not the point's")
    ladder_fixed = "preset" in p.fixed or {"strain_per_rate", "transient_strain"} <= set(p.fixed)
    if ladder_fixed and set(_TERM_SETTINGS) <= set(p.fixed):
        return p
    # a setting chosen by the planner: it must be the one chosen for the measurement
    try:
        original = load_error_model(own)
    except ValueError as exc:
        raise ValueError(f"point {key}: its command leaves settings to the planner, and its "
                         f"own error model is needed to check them: {exc}") from None
    was = _term_settings(planned(original))
    if _term_settings(p) != was:
        raise ValueError(f"point {key}: with the error model '{error_model.path or '(object)'}' "
                         "the planner chooses other settings (contact model, box or ladder) "
                         "than those measured: its terms cannot be re-evaluated without "
                         "rerunning it; fix them in the command or remeasure")
    return p


def _resplit_point(entry: Mapping[str, Any], em: ErrorModel, info: Mapping[str, Any]
                   ) -> tuple[dict[str, Any], str | None]:
    """``entry`` with its systematic terms from ``em``, and None; or ``entry`` unchanged and
    the reason it is not re-evaluated."""
    from .target import PRECISION_TERMS, SYSTEMATIC_TERMS, TERMS, quadrature

    tgt = entry.get("target")
    if not isinstance(tgt, Mapping):
        return dict(entry), "not a target measurement (no target record)"
    if entry.get("sigma_y") is None:
        why = entry.get("withheld") or "no plateau or a run stopped by a run guard"
        return dict(entry), f"no sigma_y ({why})"
    if not entry.get("command"):
        return dict(entry), ("no command to rebuild its plan from ("
                             f"{entry.get('command_note', 'none exported')})")
    p = replan(entry, em)
    before = tgt["split"]
    split = {t: dict(before[t]) for t in TERMS if t in before}
    for t in SYSTEMATIC_TERMS:
        term = p.terms[t].to_dict()
        split[t] = {k: term.get(k) for k in SPLIT_KEYS}
    split = {t: split[t] for t in TERMS if t in split}
    values = {t: _number(split[t]["value"]) for t in split}
    if not all(math.isfinite(values.get(t, math.nan)) for t in PRECISION_TERMS):
        return dict(entry), "its statistics or extrapolation term is null"
    counted = quadrature(*(values[t] for t in p.counted))
    systematic = quadrature(*(values[t] for t in SYSTEMATIC_TERMS))
    total = quadrature(*(values[t] for t in TERMS))
    sigma = float(entry["sigma_y"])
    no_plateau = any(is_no_plateau(f) for f in entry.get("flags", ()))
    met = counted <= float(tgt["target"]) and not no_plateau
    old = {k: tgt.get(k) for k in ("counted", "systematic", "total", "met", "flags")}
    old.update({k: entry.get(k) for k in ("sigma_y_err", "sigma_y_sys_err",
                                          "sigma_y_total_err")})
    for k in ("split_before", "resplit"):  # an earlier re-evaluation: nothing is lost
        if k in tgt:
            old[k] = tgt[k]
    flags = list(tgt.get("flags", []))
    if met and not tgt.get("met"):
        flags = [f for f in flags if not is_target_not_met(f)]
    elif tgt.get("met") and not met:
        flags.append(target_not_met(f"{100 * counted:.3g} % above the target "
                                    f"{100 * float(tgt['target']):.3g} % with the error "
                                    f"model {info['path']}"))
    out = dict(entry)
    if p.systematics == "count":
        out["sigma_y_err"] = counted * sigma
        note = (f"changed from {old['sigma_y_err']!r} to {out['sigma_y_err']!r}: with "
                "--systematics count it is the total, which holds the re-evaluated terms")
    else:
        note = ("unchanged: with --systematics report it is statistics (+) extrapolation, "
                "which are kept as measured")
    out["sigma_y_sys_err"] = systematic * sigma
    out["sigma_y_total_err"] = total * sigma
    out["target"] = {**tgt, "split": split, "counted": counted, "systematic": systematic,
                     "total": total, "met": met, "flags": flags, "split_before": before,
                     "resplit": {"error_model": dict(info), "sigma_y_err": note,
                                 "before": old}}
    return out, None


def _resplit_points(points: Sequence[Mapping[str, Any]],
                    error_model: ErrorModel | str | os.PathLike[str]
                    ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The points with re-evaluated systematic terms and the document's ``error_model``."""
    em, info = error_model_record(error_model)
    out, skipped, changed = [], {}, []
    for entry in points:
        new, why = _resplit_point(entry, em, info)
        if why is not None:
            skipped[str(entry["key"])] = why
        elif new.get("sigma_y_err") != entry.get("sigma_y_err"):
            changed.append(str(entry["key"]))
        out.append(new)
    record = {**info, "re_evaluated": [str(p["key"]) for p in out
                                       if str(p["key"]) not in skipped],
              "not_re_evaluated": skipped, "sigma_y_err_changed": changed}
    return out, record


def resplit(document: Mapping[str, Any],
            error_model: ErrorModel | str | os.PathLike[str]) -> dict[str, Any]:
    """A phase-diagram document with the systematic terms re-evaluated by ``error_model``.

    Nothing is rerun: the plan of every target point with a ``sigma_y`` is rebuilt from
    its ``command`` (:func:`replan`); its model, finite-size and protocol terms replace
    those of ``target.split`` (the previous split is kept as ``target.split_before``);
    statistics and extrapolation stay as measured.  ``target.counted``, ``systematic``,
    ``total``, ``met`` (counted error at or below the target, no ``no_plateau`` flag),
    ``sigma_y_sys_err`` and ``sigma_y_total_err`` are recomputed; ``sigma_y_err`` changes
    only with ``--systematics count`` (it is then the total).  ``target.resplit`` names
    the error model and holds the numbers before.  Points without a target record or
    without a ``sigma_y`` are left as they are (listed in ``error_model.not_re_evaluated``
    with the reason).  The scaling fits are recomputed.

    Parameters
    ----------
    document
        A phase-diagram document (:func:`build_document`, :func:`load_phase_json`); not
        modified.
    error_model
        As for :func:`error_model_record`.

    Returns
    -------
    dict
        The new document, with the top-level ``error_model``: ``path``, ``sha256``,
        ``source``, ``re_evaluated``, ``not_re_evaluated``, ``sigma_y_err_changed``.

    Raises
    ------
    ValueError
        If the error model cannot be read, or a target point cannot be re-planned with it
        (:func:`replan`).
    """
    import copy

    doc = copy.deepcopy(dict(document))
    points, doc["error_model"] = _resplit_points(doc["points"], error_model)
    doc["points"] = points
    doc["fits"] = scaling_fits(points)
    return _clean(doc)


# --------------------------------------------------------------------------------------
# scaling fits (Eqs. 6 and 7)
# --------------------------------------------------------------------------------------


def _fit_json(fit: ScalingFit, keys: Sequence[str]) -> dict[str, Any]:
    return _clean({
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
              if math.isfinite(_number(p.get("sigma_y"))) and _number(p["sigma_y"]) > 0
              and math.isfinite(_number(p.get("sigma_y_err"))) and _number(p["sigma_y_err"]) > 0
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


# --------------------------------------------------------------------------------------
# export
# --------------------------------------------------------------------------------------


def _energy_balance(tree: Any) -> Any:
    """The measurement's stored energy balance as JSON, or None if it has none."""
    return _clean(tree) if isinstance(tree, Mapping) else None


def _point(key: str, tree: Mapping[str, Any], meta: Mapping[str, Mapping[str, Any]],
           version_index: dict[str, int], source: Path,
           target: Mapping[str, Any] | None = None) -> dict[str, Any]:
    where = f"/{MEASUREMENTS}/{key}"
    for name in ("phi", "eps", "length", "rate", "sigma_y"):
        if name not in tree:
            raise ResultsFileError(f"'{where}' in results file '{source}' lacks {name!r}: "
                                   "rerun 'wetgran measure' or 'wetgran sweep' to rewrite it")
    run_ids = [str(r) for r in _json_field(tree.get("run_ids", "[]"))]
    missing = [r for r in run_ids if r not in meta]
    if missing:
        raise ResultsFileError(f"'{where}' in results file '{source}' names runs that are "
                               f"not stored ({', '.join(missing[:3])}): rerun the sweep")
    runs = [meta[r] for r in run_ids]
    flags = [str(f) for f in _json_field(tree.get("flags", "[]"))]
    banded = FLAG_SHEAR_BANDING in flags
    ys = {n: (math.nan if banded else _number(tree.get(n)))
          for n in ("sigma_y", "sigma_y_err", "sigma1", "sigma1_err", "sigma2", "sigma2_err")}
    fits_tree = tree.get("fits", {})
    fits, offsets = {}, {}
    for comp in COMPONENTS:
        f = fits_tree.get(comp)
        if not isinstance(f, Mapping):
            continue
        params = _json_field(f.get("params", "{}"))
        fits[comp] = {"model": str(f["model"]), "offset": _number(f.get("offset")),
                      "offset_err": _number(f.get("offset_err")),
                      "fit_offset_err": _number(f.get("fit_offset_err")),
                      "params": params if isinstance(params, Mapping) else {},
                      "flags": [str(x) for x in _json_field(f.get("flags", "[]"))],
                      "reduced_chi2": _number(f.get("reduced_chi2"))}
        offsets[comp] = {"value": fits[comp]["offset"], "error": fits[comp]["offset_err"]}
    curves: dict[str, Any] = {"rate": np.asarray(tree["rate"], dtype=float)}
    for name in CURVE_NAMES:
        if name in tree:
            curves[name] = np.asarray(tree[name], dtype=float)
            curves[f"{name}_err"] = np.asarray(tree.get(f"{name}_err", np.nan), dtype=float)
    record = _json_field(target["record"]) if target is not None else None
    if isinstance(record, Mapping):
        command, note = target_command(record, float(tree["phi"]), float(tree["eps"]))
    else:
        command, note = measure_command([r["params"] for r in runs])
    seeds = _json_field(tree.get("seeds")) if "seeds" in tree else \
        [int(r["params"]["system"]["seed"]) for r in runs]
    attrs0 = runs[0]["attrs"] if runs else {}
    entry = {
        "key": key, "phi": float(tree["phi"]), "eps": float(tree["eps"]),
        "length": float(tree["length"]), "seeds": [int(s) for s in seeds],
        "n_seeds": int(tree.get("n_seeds", len(run_ids))), "run_ids": run_ids,
        "sigma_y": ys["sigma_y"], "sigma_y_err": ys["sigma_y_err"],
        "offsets": offsets,
        "principal": {n: ys[n] for n in ("sigma1", "sigma1_err", "sigma2", "sigma2_err")},
        "energy_balance": _energy_balance(tree.get("energy_balance")),
        "flags": flags,
        "cpu_seconds": float(sum(_number(r["attrs"].get("wall_time")) for r in runs)),
        "command": command,
        "curves": curves, "fits": fits,
        "failed_runs": _json_field(tree.get("failed_runs", "[]")),
        "runs": [{"run_id": rid, "seed": int(r["params"]["system"]["seed"]),
                  "status": str(r["attrs"].get("status", "finished")),
                  "finished_utc": str(r["finished_utc"]),
                  "wall_time": _number(r["attrs"].get("wall_time")),
                  "versions": version_index[json.dumps(r["versions"], sort_keys=True)]}
                 for rid, r in zip(run_ids, runs, strict=True)],
        "phi_realised": _number(attrs0.get("phi_realised")),
        "n_atoms": int(attrs0["n_atoms"]) if "n_atoms" in attrs0 else None,
        "source": str(source),
    }
    if note is not None:
        entry["command_note"] = note
    if isinstance(record, Mapping):
        entry["target"] = _target_fields(record)
        for name in ("sigma_y_stat_err", "sigma_y_sys_err", "sigma_y_total_err"):
            entry[name] = math.nan if banded else _number(record.get(name))
    if banded:
        entry["withheld"] = "sigma_y and the principal stresses: shear banding"
    return entry


def _is_phase_json(path: Path) -> bool:
    """Whether ``path`` is a phase-diagram JSON document (suffix ``.json``, or a file that
    starts like JSON and whose ``format`` is :data:`FORMAT`) rather than a results file."""
    if path.suffix.lower() == ".json":
        return True
    try:
        with path.open("rb") as f:
            head = f.read(64).lstrip()
    except OSError:
        return False  # ResultsFile names the problem
    if not head.startswith(b"{"):
        return False
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(doc, dict) and doc.get("format") == FORMAT


def build_document(sources: Iterable[str | os.PathLike[str]], *,
                   error_model: ErrorModel | str | os.PathLike[str] | None = None
                   ) -> dict[str, Any]:
    """The phase-diagram document of results files and exported documents (module docstring).

    Parameters
    ----------
    sources
        Results files (HDF5) and phase-diagram JSON documents written by
        :func:`export_phase_diagram` (suffix ``.json``, or a file whose ``format`` is
        :data:`FORMAT`).  The points of a JSON source are carried over as they are
        (``source``, ``runs``, ``command``, ...; the version indices of their runs
        remapped into this document's ``versions``); a point that is also in a results
        file is replaced by the results file's one (listed in ``replaced``).
    error_model
        ``None`` (default): nothing is re-evaluated.  Otherwise the error model whose
        model, finite-size and protocol terms replace those of every target point
        (:func:`resplit`): a :class:`wetgran.target.ErrorModel`, a path, or
        :data:`PACKAGE_ERROR_MODEL` (``"package"``) for the one shipped in the package.

    Raises
    ------
    ResultsFileError
        If a file is missing, foreign, or a measurement lacks a required entry.
    ValueError
        If no file holds a measurement, two results files (or two JSON documents) hold
        the same state point, or a target point cannot be re-planned with
        ``error_model``.
    """
    paths = [Path(s) for s in sources]
    if not paths:
        raise ValueError("no results file given: name at least one RESULTS.h5")
    version_sets: list[dict[str, str]] = []
    version_counts: list[int] = []
    version_index: dict[str, int] = {}
    points: dict[str, dict[str, Any]] = {}
    described: list[dict[str, Any]] = []
    documents: list[tuple[Path, dict[str, Any], dict[str, Any]]] = []

    def version_of(text: str, versions: Mapping[str, Any]) -> int:
        if text not in version_index:
            version_index[text] = len(version_sets)
            version_sets.append(dict(versions))
            version_counts.append(0)
        return version_index[text]

    for path in paths:
        if _is_phase_json(path):
            doc = _read_document(path)
            entry = {"path": str(path), "format": FORMAT, "n_points": len(doc["points"]),
                     "created_utc": doc.get("created_utc")}
            if "error_model" in doc:
                entry["error_model"] = doc["error_model"]
            described.append(entry)
            documents.append((path, doc, entry))
            continue
        rf = ResultsFile(path)
        meta = rf.run_metadata()  # also raises for a missing file
        try:
            groups = rf.read_group(MEASUREMENTS)
        except ResultsFileError:
            groups = {}
        groups = {k: v for k, v in groups.items() if isinstance(v, Mapping)}
        try:
            targets = rf.read_group(TARGETS)
        except ResultsFileError:
            targets = {}
        used = {r for g in groups.values() for r in _json_field(g.get("run_ids", "[]"))}
        for rid in sorted(used & set(meta)):
            version_counts[version_of(json.dumps(meta[rid]["versions"], sort_keys=True),
                                      meta[rid]["versions"])] += 1
        for key, tree in groups.items():
            tgt = targets.get(key)
            entry = _point(key, tree, meta, version_index, path,
                           tgt if isinstance(tgt, Mapping) else None)
            if key in points:
                raise ValueError(f"state point {key} is in both '{points[key]['source']}' and "
                                 f"'{path}': export them separately or remove one")
            points[key] = entry
        described.append({"path": str(path), "n_runs": len(meta),
                          "n_measurements": len(groups)})
    from_results = set(points)
    carried: dict[str, Path] = {}
    replaced: list[dict[str, str]] = []
    for path, doc, entry in documents:
        sets = [s.get("versions", {}) if isinstance(s, Mapping) else {}
                for s in doc.get("versions", [])]
        kept, counted_runs = 0, set()
        for i, point in enumerate(doc["points"]):
            for name in ("key", "phi", "eps", "length"):
                if not isinstance(point, Mapping) or name not in point:
                    raise ResultsFileError(f"point {i} of phase-diagram file '{path}' lacks "
                                           f"{name!r}: rerun 'wetgran export'")
            key = str(point["key"])
            if key in from_results:
                replaced.append({"key": key, "source": str(path),
                                 "by": str(points[key]["source"])})
                continue
            if key in carried:
                raise ValueError(f"state point {key} is in both '{carried[key]}' and '{path}': "
                                 "export them separately or remove one")
            carried[key] = path
            new = dict(point)
            runs = []
            for run in point.get("runs", []):
                run = dict(run)
                index = run.get("versions")
                if isinstance(index, int) and 0 <= index < len(sets):
                    run["versions"] = version_of(json.dumps(sets[index], sort_keys=True),
                                                 sets[index])
                    if run.get("run_id") not in counted_runs:
                        counted_runs.add(run.get("run_id"))
                        version_counts[run["versions"]] += 1
                runs.append(run)
            new["runs"] = runs
            points[key] = new
            kept += 1
        entry["n_replaced"] = entry["n_points"] - kept
    if not points:
        raise ValueError(f"no measurements in {', '.join(str(p) for p in paths)}: a sweep "
                         "writes them when all of its runs are finished")
    ordered = sorted(points.values(), key=lambda p: (p["phi"], p["eps"], p["length"], p["key"]))
    doc = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "exported_with": current_versions(),
        "sources": described,
        "versions": [{"versions": v, "n_runs": n}
                     for v, n in zip(version_sets, version_counts, strict=True)],
        "phi_rcp": PHI_RCP, "units": UNITS,
    }
    if documents:
        doc["replaced"] = replaced
    if error_model is not None:
        ordered, doc["error_model"] = _resplit_points(ordered, error_model)
    doc.update(points=ordered, fits=scaling_fits(ordered))
    return _clean(doc)


def export_phase_diagram(sources: Iterable[str | os.PathLike[str]],
                         out: str | os.PathLike[str], *,
                         error_model: ErrorModel | str | os.PathLike[str] | None = None
                         ) -> dict[str, Any]:
    """Export the measurements of ``sources`` to the JSON file ``out`` (atomically).

    ``sources`` and ``error_model`` as for :func:`build_document`.

    Returns
    -------
    dict
        The document written.
    """
    doc = build_document(sources, error_model=error_model)
    target = Path(out)
    if not target.parent.is_dir():
        raise ResultsFileError(f"cannot write '{target}': directory '{target.parent}' does not "
                               "exist; create it or choose another --out")
    write_json_atomic(doc, target)
    return doc


# --------------------------------------------------------------------------------------
# reading it back for the report
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PhaseJSON:
    """A phase-diagram document read back into the objects of :mod:`wetgran.records`.

    Attributes
    ----------
    path : Path
    document : dict
        The parsed JSON.
    measurements : list[wetgran.records.Measurement]
    phase_diagram : wetgran.records.PhaseDiagram or None
        Eq. 7 ``B`` and Eq. 6 ``K`` of ``fits`` (None if Eq. 7 was not fitted).
    runs : list[wetgran.records.RunInfo]
    """

    path: Path
    document: dict[str, Any]
    measurements: list[Measurement]
    phase_diagram: PhaseDiagram | None
    runs: list[RunInfo]


def _tree_of(entry: Mapping[str, Any]) -> dict[str, Any]:
    """A measurement entry in the layout of ``/measurements/<key>`` (nulls as NaN)."""
    def nan_for_null(values: Any) -> Any:
        if isinstance(values, list):
            return [nan_for_null(v) for v in values]
        return _number(values)

    def arr(values: Any) -> np.ndarray:
        return np.atleast_1d(np.asarray(nan_for_null(values), dtype=float))

    tree: dict[str, Any] = {
        "phi": entry["phi"], "eps": entry["eps"], "length": entry["length"],
        "n_seeds": entry.get("n_seeds", len(entry.get("run_ids", []))),
        "run_ids": list(entry.get("run_ids", [])), "flags": list(entry.get("flags", [])),
        "sigma_y": _number(entry.get("sigma_y")), "sigma_y_err": _number(entry.get("sigma_y_err")),
        **{n: _number(entry.get("principal", {}).get(n))
           for n in ("sigma1", "sigma1_err", "sigma2", "sigma2_err")},
    }
    for name, values in entry["curves"].items():
        tree[name] = arr(values)
    tree["fits"] = {c: {"model": f["model"], "offset": _number(f.get("offset")),
                        "offset_err": _number(f.get("offset_err")),
                        "params": {k: _number(v) for k, v in f.get("params", {}).items()},
                        "flags": list(f.get("flags", []))}
                    for c, f in entry.get("fits", {}).items()}
    eb = entry.get("energy_balance")
    if isinstance(eb, Mapping):
        tree["energy_balance"] = {k: arr(v) if isinstance(v, list) else v for k, v in eb.items()}
    return tree


def _read_document(source: Path) -> dict[str, Any]:
    """The parsed phase-diagram document at ``source``, checked for its format and points.

    Raises
    ------
    ResultsFileError
        If the file is missing, not JSON, not a wetgran phase-diagram document, or of a
        newer format version.
    ValueError
        If it has no points.
    """
    try:
        text = source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ResultsFileError(f"phase-diagram file '{source}' does not exist: check the path "
                               "or run 'wetgran export' first") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultsFileError(f"cannot read phase-diagram file '{source}': {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsFileError(f"phase-diagram file '{source}' is not JSON ({exc}): rerun "
                               "'wetgran export'") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ResultsFileError(f"'{source}' is not a wetgran phase-diagram file (format "
                               f"{doc.get('format') if isinstance(doc, dict) else None!r}, "
                               f"expected {FORMAT!r}): give the output of 'wetgran export'")
    version = doc.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise ResultsFileError(f"phase-diagram file '{source}' has format_version {version!r}, "
                               f"but this wetgran reads up to {FORMAT_VERSION}: upgrade wetgran")
    points = doc.get("points")
    if not isinstance(points, list) or not points:
        raise ValueError(f"phase-diagram file '{source}' has no points: export a results file "
                         "with measurements")
    return doc


def load_phase_json(path: str | os.PathLike[str]) -> PhaseJSON:
    """Read a document written by :func:`export_phase_diagram`.

    Raises
    ------
    ResultsFileError
        If the file is missing, not JSON, not a wetgran phase-diagram document, of a
        newer format version, or a point lacks a required entry.
    """
    source = Path(path)
    doc = _read_document(source)
    points = doc["points"]
    measurements = []
    for i, entry in enumerate(points):
        for name in ("key", "phi", "eps", "length", "curves"):
            if not isinstance(entry, Mapping) or name not in entry:
                raise ResultsFileError(f"point {i} of phase-diagram file '{source}' lacks "
                                       f"{name!r}: rerun 'wetgran export'")
        measurements.append(Measurement.from_tree(str(entry["key"]), _tree_of(entry), source))
    sets = [s.get("versions", {}) for s in doc.get("versions", [])]
    runs = [RunInfo(str(r["run_id"]), {str(k): str(v) for k, v in sets[r["versions"]].items()}
                    if isinstance(r.get("versions"), int) and r["versions"] < len(sets) else {},
                    str(r.get("finished_utc", "")))
            for p in points for r in p.get("runs", [])]
    fits = doc.get("fits") or {}
    pd = None
    eq7 = fits.get("eq7")
    if isinstance(eq7, Mapping):
        k = {float(e): (_number(f["params"]["prefactor"]), _number(f["errors"]["prefactor"]))
             for e, f in (fits.get("eq6") or {}).items()}
        pd = PhaseDiagram(_number(eq7["params"]["prefactor"]), _number(eq7["errors"]["prefactor"]),
                          _number(eq7.get("chi2")), k)
    ms = sorted(measurements, key=lambda m: (m.phi, m.eps, m.length, m.key))
    return PhaseJSON(source, doc, ms, pd, runs)
