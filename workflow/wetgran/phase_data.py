"""The phase diagram as data: results files -> one small JSON file, and back.

:func:`export_phase_diagram` (``wetgran export``) reads the measurements of one or
more results files (:class:`wetgran.storage.ResultsFile`) and writes one JSON
document, atomically (temporary file in the same directory, fsync, rename):

``format``, ``format_version``
    ``"wetgran-phase-diagram"``, :data:`FORMAT_VERSION`.
``created_utc``, ``exported_with``, ``sources``
    Time of the export, the versions of the exporting software, and per results
    file its path, number of runs and of measurements.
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
    achieved split: statistics, extrapolation, model, finite size, each with its
    measured/estimated status, and the sums ``counted``, ``systematic``, ``total``)
    and ``sigma_y_stat_err``, ``sigma_y_sys_err``, ``sigma_y_total_err``; ``curves``
    (seed-averaged ``Sxx, Syy, Sxy, T_G, z_bridge`` with errors per rate) and
    ``fits`` (the offset fit per component: model, parameters, flags) -- all that
    :mod:`wetgran.report` needs to redraw the figures; ``runs`` (id, seed, finish
    time, wall time, status, version set); ``failed_runs`` (runs stopped by a run
    guard, never counted into ``sigma_y``); ``phi_realised``, ``n_atoms``; ``source``.
``fits``
    :func:`scaling_fits` of the points with a number.

Strict JSON: a number that was not measured is ``null``.  **No number without a
plateau or with shear banding**: a point flagged ``shear_banding`` gets
``sigma_y = null`` (and null principal stresses) in the export even where the
results file holds a value, since a yield stress of a banded packing depends on
its history; its offsets stay (they are measured stresses).  No time series is
exported; the file stays at a few kB per point.

:func:`load_phase_json` reads such a document back into the objects of
:mod:`wetgran.report` (``wetgran report FILE.json``).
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
from typing import Any

import numpy as np

from . import fitting
from .params import PRESETS, RunParams
from .storage import MEASUREMENTS, ResultsFile, ResultsFileError
from .stress import COMPONENTS
from .versions import versions as current_versions

__all__ = [
    "FLAG_SHEAR_BANDING",
    "FORMAT",
    "FORMAT_VERSION",
    "PhaseJSON",
    "build_document",
    "export_phase_diagram",
    "load_phase_json",
    "measure_command",
    "scaling_fits",
    "target_command",
    "write_json_atomic",
]

TARGETS = "targets"
"""Group of the target records (:mod:`wetgran.target`)."""
FORMAT = "wetgran-phase-diagram"
FORMAT_VERSION = 1
FLAG_SHEAR_BANDING = "shear_banding"
"""A point with this flag is exported without a yield stress."""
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
# scaling fits (Eqs. 6 and 7)
# --------------------------------------------------------------------------------------


def _fit_json(fit: fitting.ScalingFit, keys: Sequence[str]) -> dict[str, Any]:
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
                 phi_rcp: float = fitting.PHI_RCP) -> dict[str, Any]:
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

    out: dict[str, Any] = {"paper": {"B": 9.1, "B_err": 1.1, "phi_rcp": 0.84,
                                     **fitting.EQ7_EXPONENTS}}
    phi, eps, sig, err = arrays(usable)
    eq7 = (_attempt("eq7", lambda: fitting.fit_eq7(phi, eps, sig, err, phi_rcp), notes)
           if len(usable) >= 2 else None)
    if len(usable) < 2:
        notes["eq7"] = f"needs at least 2 points with a yield stress, got {len(usable)}"
    out["eq7"] = _fit_json(eq7, keys(usable)) if eq7 is not None else None
    out["eq6"] = {}
    for e in sorted({p["eps"] for p in usable}):
        sel = [p for p in usable if p["eps"] == e]
        if len({p["phi"] for p in sel}) >= 2:
            a = arrays(sel)
            fit = _attempt(f"eq6@{e:g}", lambda a=a: fitting.fit_eq6(a[0], a[2], a[3], phi_rcp),
                           notes)
            if fit is not None:
                out["eq6"][f"{e:g}"] = _fit_json(fit, keys(sel))
    out["eps_exponent"] = {}
    for ph in sorted({p["phi"] for p in usable}):
        sel = [p for p in usable if p["phi"] == ph]
        if len({p["eps"] for p in sel}) >= 3:
            a = arrays(sel)
            fit = _attempt(f"eps_exponent@{ph:g}",
                           lambda a=a: fitting.fit_eps_exponent(a[1], a[2], a[3]), notes)
            if fit is not None:
                out["eps_exponent"][f"{ph:g}"] = _fit_json(fit, keys(sel))
    for name, free in (("free_exponents", False), ("free_exponents_phi_rcp", True)):
        fit = (_attempt(name, lambda free=free: fitting.fit_eq7_free(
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


def build_document(sources: Iterable[str | os.PathLike[str]]) -> dict[str, Any]:
    """The phase-diagram document of one or more results files (see the module docstring).

    Raises
    ------
    ResultsFileError
        If a file is missing, foreign, or a measurement lacks a required entry.
    ValueError
        If no file holds a measurement, or two files hold the same state point.
    """
    paths = [Path(s) for s in sources]
    if not paths:
        raise ValueError("no results file given: name at least one RESULTS.h5")
    version_sets: list[dict[str, str]] = []
    version_counts: list[int] = []
    version_index: dict[str, int] = {}
    points: dict[str, dict[str, Any]] = {}
    described = []
    for path in paths:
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
            text = json.dumps(meta[rid]["versions"], sort_keys=True)
            if text not in version_index:
                version_index[text] = len(version_sets)
                version_sets.append(dict(meta[rid]["versions"]))
                version_counts.append(0)
            version_counts[version_index[text]] += 1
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
        "phi_rcp": fitting.PHI_RCP, "units": UNITS,
        "points": ordered,
        "fits": scaling_fits(ordered),
    }
    return _clean(doc)


def export_phase_diagram(sources: Iterable[str | os.PathLike[str]],
                         out: str | os.PathLike[str]) -> dict[str, Any]:
    """Export the measurements of ``sources`` to the JSON file ``out`` (atomically).

    Returns
    -------
    dict
        The document written.
    """
    doc = build_document(sources)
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
    """A phase-diagram document read back into the objects of :mod:`wetgran.report`.

    Attributes
    ----------
    path : Path
    document : dict
        The parsed JSON.
    measurements : list[wetgran.report.Measurement]
    phase_diagram : wetgran.report.PhaseDiagram or None
        Eq. 7 ``B`` and Eq. 6 ``K`` of ``fits`` (None if Eq. 7 was not fitted).
    runs : list[wetgran.report.RunInfo]
    """

    path: Path
    document: dict[str, Any]
    measurements: list[Any]
    phase_diagram: Any
    runs: list[Any]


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


def load_phase_json(path: str | os.PathLike[str]) -> PhaseJSON:
    """Read a document written by :func:`export_phase_diagram`.

    Raises
    ------
    ResultsFileError
        If the file is missing, not JSON, not a wetgran phase-diagram document, of a
        newer format version, or a point lacks a required entry.
    """
    from .report import Measurement, PhaseDiagram, RunInfo

    source = Path(path)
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
