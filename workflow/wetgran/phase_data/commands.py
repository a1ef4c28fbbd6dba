"""The commands that reproduce a point of the phase-diagram document.

:func:`measure_command` writes the ``wetgran measure`` line of the runs of a point,
:func:`target_command` the ``wetgran measure --target-error ...`` line of a target
measurement, and :func:`target_fields` the export's ``target`` of a target point.
"""

from __future__ import annotations

import shlex
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, fields
from typing import Any

from ..option_table import OPTIONS, TARGET_FIXABLE, option
from ..params import PRESETS, RunParams
from ..scene import PAPER_SCENE, Scene
from ..target.shipped import shipped_name

__all__ = [
    "SHIPPED_ERROR_MODEL",
    "measure_command",
    "plan_inputs_of",
    "target_command",
    "target_fields",
]

_RUN_OPTIONS = tuple(o for o in OPTIONS if o.section in RunParams.SECTIONS
                     and o.field is not None)
"""The options that set a run parameter; a parameter without one (and not the seed) must
have its default value for a point to have a command."""
_SET_BY_OPTION = {(o.section, o.field) for o in _RUN_OPTIONS}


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
            return [option("preset").flag, name], None
    if float(ladder.get("block_error", 0.0)) > 0:
        return [], ("the ladder's rungs are adaptive (block_error, e.g. of a target "
                    "measurement), which the options of 'wetgran measure' cannot express")
    strains = {float(s) for s in ladder["strain_per_rate"]}
    if len(strains) != 1:
        return [], ("the ladder runs different strains per rate, which --strain-per-rate "
                    "cannot express")
    values = {**ladder, "strain_per_rate": strains.pop()}
    args: list[str] = []
    for o in _RUN_OPTIONS:
        if o.section == "ladder":
            args += [o.flag, o.text(values[str(o.field)])]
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
    for o in _RUN_OPTIONS:
        if o.written == "always" and o.section != "ladder" and o.field != "seed":
            args += [o.flag, o.text(base[str(o.section)][str(o.field)])]
    args += [option("seeds").flag, str(len(seeds)), option("first_seed").flag, str(seeds[0])]
    ladder_args, note = _ladder_args(base["ladder"])
    if note is not None:
        return None, note
    args += ladder_args
    for o in _RUN_OPTIONS:
        section, name = str(o.section), str(o.field)
        if o.written == "changed" and name in base[section] \
                and base[section][name] != _default(section, name):
            args += [o.flag, o.text(base[section][name])]
    for section, values in base.items():
        for name, value in values.items():
            if (section, name) in _SET_BY_OPTION:
                continue
            if value != _default(section, name):
                return None, (f"{section}.{name} = {value!r} differs from its default and "
                              "has no option of 'wetgran measure'")
    from ..results.schema import measurement_key

    model = base["model"]
    key = measurement_key(base["system"]["phi"], model["eps"], base["system"]["length"],
                          dimension=int(model.get("dimension", 2)),
                          friction=float(model.get("friction", 0.0)),
                          restitution=float(model.get("restitution", 1.0)))
    args += [option("out").flag, out or f"{key}.h5"]
    return shlex.join(args), None


SHIPPED_ERROR_MODEL = shipped_name(PAPER_SCENE)
"""How a target record names the error model shipped for the paper's scene (that of any
scene: :func:`wetgran.target.shipped.shipped_name`)."""


def target_command(record: Mapping[str, Any], phi: float, eps: float,
                   out: str | None = None) -> tuple[str | None, str | None]:
    """The ``wetgran measure --target-error ...`` line that reruns a target measurement.

    The controller is deterministic (module :mod:`wetgran.target`), so the same
    options give the same plan, rounds and runs: ``--phi``, ``--eps``,
    ``--target-error``, every fixed setting as given, ``--first-seed``,
    ``--min-seeds``, ``--systematics``, ``--max-cpu-hours``, ``--dump-frames``,
    the error model
    (``--error-model`` unless it is one shipped with this wetgran version, which the
    command then reads for the scene of its options) and,
    for a scene other than the paper's (the record's ``scene``), the options of the
    scene (:attr:`wetgran.scene.Scene.flags`).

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
    from ..results.schema import measurement_key
    from ..target.shipped import names_shipped

    if "fixed_values" not in record:
        return None, ("the target record predates fixed_values (the values of the fixed "
                      "settings): rerun it with this wetgran to record them")
    model_file = str(record.get("error_model") or "")
    if not model_file:
        return None, ("the target measurement's error model was passed as an object, not a "
                      "file: no command line can name it")
    settings, fixed = record["settings"], record["fixed_values"]
    given = {"phi": phi, "eps": eps, "target_error": record["target"],
             **{k: fixed[k] for k in TARGET_FIXABLE if k in fixed and k != "first_seed"},
             "first_seed": settings["seeds"][0], "min_seeds": settings.get("min_seeds"),
             "systematics": record.get("systematics", "count"),
             "max_cpu_hours": record.get("max_cpu_hours"),
             # the shear-banding flag (a stop) depends on the frames
             "dump_frames": record.get("dump_frames"),
             "error_model": None if names_shipped(model_file) else model_file}
    args = ["wetgran", "measure"]
    for key, value in given.items():
        if value is not None:
            args += [option(key).flag, option(key).text(value)]
    scene = Scene.from_json(record["scene"]) if record.get("scene") else PAPER_SCENE
    args += shlex.split(scene.flags)  # the error model's scene, that of the runs
    key = measurement_key(phi, eps, float(settings["length"]), **scene.model_fields())
    args += [option("out").flag, out or f"{key}.h5"]
    return shlex.join(args), None


def plan_inputs_of(record: Mapping[str, Any]) -> dict[str, Any] | None:
    """The planner's inputs of a target measurement (:data:`wetgran.options.PLAN_INPUTS`),
    from its record; None for a record that does not hold them all (one before
    ``fixed_values``, or one whose error model was passed as an object, not a file).

    ``error_model`` is the file the record names, None for one shipped with the wetgran
    version that measured it (that of the record's scene, as in :func:`target_command`).
    """
    from ..target.shipped import names_shipped

    model_file = str(record.get("error_model") or "")
    if "fixed_values" not in record or not model_file:
        return None
    return {"target": record["target"], "fixed": dict(record["fixed_values"]),
            "jobs": int(record.get("predicted_cost", {}).get("jobs", 1)),
            "max_cpu_hours": record.get("max_cpu_hours"),
            "min_seeds": record["settings"].get("min_seeds"),
            "systematics": str(record.get("systematics", "count")),
            "error_model": None if names_shipped(model_file) else model_file}


def target_fields(record: Mapping[str, Any]) -> dict[str, Any]:
    """The export's ``target`` of a target point: target, met, systematics, the achieved
    error split (each term's value and measured/estimated status) and its sums, and the
    planner's inputs (``plan_inputs``, :func:`plan_inputs_of`; left out where the record
    does not hold them)."""
    from ..target import TERMS

    achieved = record["achieved"]
    terms = [t for t in TERMS if t in achieved]  # a record before the protocol term: four
    out: dict[str, Any] = {
        "target": record["target"], "met": record["met"],
        "systematics": record.get("systematics", "count"),
        "sigma_y_err_is": record.get("sigma_y_err_is", "total"),
        "split": {t: {k: achieved[t].get(k) for k in ("value", "status", "measured",
                                                      "source")} for t in terms},
        **{k: achieved.get(k) for k in ("counted", "systematic", "total")},
        "flags": record.get("flags", []), "n_rounds": len(record.get("rounds", []))}
    inputs = plan_inputs_of(record)
    if inputs is not None:
        out["plan_inputs"] = inputs
    return out


