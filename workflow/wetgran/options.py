"""The options of the ``wetgran`` command and the run parameters they stand for.

The options of ``wetgran measure | sweep | deck`` (and the keys of a ``--config``
file) are the rows of one table, :data:`wetgran.option_table.OPTIONS`; this module
derives from it: :func:`build_parser` defines the options, :func:`merged` joins a
config file and the command line, :func:`ladder_params`, :func:`model_params`,
:func:`integration_params`, :func:`guard_params` and :func:`run_params` build the
parameter sections, and :func:`target_plans` the plans of the target mode.
:func:`target_options` reads the ``wetgran measure --target-error ...`` line stored
with an exported target point back into the same options (the fallback of
:func:`wetgran.phase_data.replan` for a point stored without its planner settings).
:mod:`wetgran.cli` runs the commands and prints.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import shlex
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .option_table import (
    CONFIG_KEYS,
    NOT_WITH_TARGET,
    OPTIONS,
    TARGET_FIXABLE,
    TARGET_GROUP,
    TARGET_ONLY,
    Option,
    option,
)
from .params import (
    PRESETS,
    GuardParams,
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    SystemParams,
    preset,
)
from .scene import Scene

if TYPE_CHECKING:  # the planner is imported where it is used: --help stays fast
    from .target import ErrorModel, Plan

__all__ = [
    "CONFIG_FORMATS",
    "CONFIG_KEYS",
    "EXIT_USAGE",
    "NOT_WITH_TARGET",
    "PLAN_INPUTS",
    "TARGET_ONLY",
    "CLIError",
    "build_parser",
    "guard_params",
    "integration_params",
    "ladder_params",
    "load_config",
    "merged",
    "model_params",
    "option_name",
    "plan_from",
    "plan_inputs",
    "run_params",
    "scene_of",
    "target_mode",
    "target_options",
    "target_plans",
]

EXIT_USAGE = 2
"""Exit status of a usage error (bad options, an unreadable config file)."""


class CLIError(Exception):
    """A user error, reported as one line."""


def _floats(text: str) -> tuple[float, ...]:
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a list of numbers; write e.g. '0.1,0.05,0.02'") from None
    if not values:
        raise argparse.ArgumentTypeError("empty list; write e.g. '0.1,0.05,0.02'")
    return values


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is below 1; give a whole number >= 1")
    return value


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


_TYPES: dict[str, Any] = {"float": float, "floats": _floats, "int": int,
                          "positive_int": _positive_int, "path": Path}
"""The argparse type of each kind of option value (:data:`wetgran.option_table.KINDS`)."""


def _choices(o: Option) -> tuple[str, ...] | list[str] | None:
    """The allowed values of option ``o``: its own, its field's, or the preset names."""
    if o.kind == "preset":
        return sorted(PRESETS)
    if o.kind != "choice":
        return None
    if o.choices is not None:
        return o.choices
    sections = {**RunParams.SECTIONS, GuardParams.SECTION: GuardParams}
    return sections[str(o.section)].__dataclass_fields__[str(o.field)].metadata["choices"]


def _add_option(group: Any, o: Option, *, lists: bool) -> None:
    """Add option ``o`` of the table to the parser ``group``."""
    if o.kind == "switch":
        group.add_argument(o.flag, action="store_true", dest=o.key, help=o.help)
        return
    kwargs: dict[str, Any] = {"default": None, "dest": o.key}
    kind = "floats" if o.point and lists else o.kind
    if kind in _TYPES:
        kwargs["type"] = _TYPES[kind]
    if o.point:
        kwargs["required"] = not lists
    choices = _choices(o)
    if choices is not None:
        kwargs["choices"] = choices
    if o.metavar is not None:
        kwargs["metavar"] = o.metavar
    many = "comma-separated list" if lists else "value"
    group.add_argument(o.flag, help=o.help.replace("{many}", many), **kwargs)


def _run_options(p: argparse.ArgumentParser, *, lists: bool, target: bool = False) -> None:
    """The run options of :data:`wetgran.option_table.OPTIONS` (those of the target mode
    only with ``target``), in groups in the order of the table."""
    groups: dict[str, Any] = {}
    for o in OPTIONS:
        if o.group == TARGET_GROUP and not target:
            continue
        if o.group not in groups:
            groups[o.group] = p.add_argument_group(o.group)
        _add_option(groups[o.group], o, lists=lists)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``wetgran`` command."""
    parser = _Parser(prog="wetgran", description="Direct measurement of the yield stress of wet "
                     "granular matter with LAMMPS (pair style hertz/capillary).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("measure", help="one yield-stress measurement",
                       description="Measure sigma_y at one (phi, eps, L), averaged over seeds; "
                       "with --target-error, to a requested precision at least cost.")
    _run_options(p, lists=False, target=True)

    p = sub.add_parser("sweep", help="a grid of measurements and the phase diagram",
                       description="Measure sigma_y on a grid of phi and eps; fit Eqs. 6 and 7. "
                       "Rerunning the same command skips finished runs.")
    _run_options(p, lists=True, target=True)
    p.add_argument("--config", type=Path, default=None,
                   help="TOML (.toml) or JSON (.json) file with the same options "
                   "(command line wins)")

    p = sub.add_parser("report", help="figures and a Markdown report of a results file")
    p.add_argument("file", type=Path,
                   help="results file (HDF5) or phase-diagram JSON written by 'wetgran export'")
    p.add_argument("--outdir", "--out", type=Path, default=None,
                   help="output directory (default: FILE_report)")
    p.add_argument("--profiles", type=Path, default=None, metavar="FILE.h5",
                   help="results file with per-frame velocity profiles (--dump-frames): "
                   "one figure per measurement of it, v_x(y) of one run at every rate")
    _export_parser(sub)
    _calibrate_parser(sub)

    p = sub.add_parser("deck", help="print the LAMMPS input deck of a run",
                       description="Build the packing, write it to --data, and print a deck that "
                       "runs the whole ladder with 'lmp -in'.")
    _run_options(p, lists=False)
    p.add_argument("--data", type=Path, default=Path("packing.data"),
                   help="where to write the packing (default packing.data)")
    return parser


def _export_parser(sub: Any) -> None:
    p = sub.add_parser("export", help="the phase diagram of results files as one JSON file",
                       description="Write the measurements of one or more results files, the "
                       "commands that reproduce them and the fits of Eqs. 6 and 7 (also with "
                       "free exponents) to one small JSON file, atomically. A phase-diagram "
                       "JSON written before is a source too: its points are carried over, "
                       "and a point also in a results file is replaced by that one. With "
                       "--error-model, the model, finite-size and protocol errors of every "
                       "target point are re-evaluated without rerunning anything.")
    p.add_argument("files", type=Path, nargs="+", metavar="FILE",
                   help="results files (HDF5) of 'wetgran measure' or 'wetgran sweep', or "
                        "phase-diagram JSON files written by 'wetgran export'")
    p.add_argument("--out", type=Path, default=Path("phase_diagram.json"),
                   help="JSON file to write (default phase_diagram.json)")
    p.add_argument("--error-model", default=None, metavar="JSON",
                   help="re-evaluate the model, finite-size and protocol errors of every "
                        "target point with this error model ('package': the one shipped "
                        "with wetgran for the scene); statistics and extrapolation stay as "
                        "measured (default: nothing is re-evaluated)")
    p.add_argument("--scene", default=None, metavar="NAME",
                   help="export the measurements of this scene alone: 2d (the paper's "
                        "disks), or the end of their names after the box length, e.g. 3d, "
                        "mu0.5, 3d_mu0.5_e0.9 (default: all, which must be of one scene: "
                        "one document per scene)")


CALIBRATION_RUNS = "wetgran-calibration.h5"
"""Default results file of ``wetgran calibrate``'s runs."""
CALIBRATED_MODEL = "wetgran-error-model.json"
"""Default error model that ``wetgran calibrate`` writes (never the shipped one)."""


def _calibrate_parser(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="the calibration studies and the error model they make",
                       description="Run the studies not stored yet (a rerun continues a killed "
                       "one), reduce them and write the error model atomically; the shipped "
                       "model is written only when named with --model-out.")
    p.add_argument("--out", type=Path, default=Path(CALIBRATION_RUNS), metavar="RUNS.h5",
                   help=f"results file of the runs (default {CALIBRATION_RUNS}; the record "
                        "studies' files are written next to it, RUNS_<study>.h5)")
    p.add_argument("--jobs", type=_positive_int, default=1, help="parallel runs (default 1)")
    p.add_argument("--only", nargs="+", default=(), metavar="STUDY",
                   help="run only these studies (a prefix such as cheap_L40 or a name such as "
                        "soft30_0.8_0.01); the reduction covers every study")
    p.add_argument("--reduce-only", action="store_true",
                   help="run nothing: reduce what is stored in --out, --runs-from and "
                        "--rows-from")
    p.add_argument("--runs-from", type=Path, nargs="+", default=(), metavar="FILE",
                   help="more results files to read runs from (read only)")
    p.add_argument("--rows-from", type=Path, default=None, metavar="TABLE",
                   help="table of an earlier reduction (the JSON of --results-out, e.g. "
                        "benchmarks/results/bench_calibration.json): the rows of studies "
                        "whose runs are in no runs file are taken from it")
    p.add_argument("--model-out", type=Path, default=None, metavar="FILE",
                   help=f"error model to write (default {CALIBRATED_MODEL}; the shipped "
                        "wetgran/data/error_model.json only when named here, the shipped "
                        "model of another scene never); use it with "
                        "'wetgran measure --target-error ... --error-model FILE'")
    p.add_argument("--results-out", type=Path, default=None, metavar="TABLE",
                   help="also write the table of the reduction (every study's sigma_y, error, "
                        "seeds, flags, CPU time), which --rows-from reads back")
    point = p.add_argument_group(
        "at one state point", "calibrate the model (and finite-size) term at your own point "
        "and add it to your error model FILE (a new FILE starts from the model shipped for "
        "its scene, or empty where wetgran ships none); --out, --jobs and --reduce-only "
        "apply, the options above do not")
    point.add_argument("--phi", type=float, default=None, help="packing fraction of the point")
    point.add_argument("--eps", type=float, default=None, help="capillary energy of the point")
    point.add_argument("--save-error-model", type=Path, default=None, metavar="FILE",
                       help="the error model to add the point to (never a shipped one); "
                            "use it with 'wetgran measure --target-error ... --error-model "
                            "FILE'")
    point.add_argument("--models", nargs="+", default=None, metavar="NAME",
                       help="contact models to calibrate against the reference (default "
                            "default: Verlet C 300 dt 0.001)")
    point.add_argument("--finite-size", action="store_true",
                       help="also the finite-size term: the reference at 2 L (L = 40 for the "
                            "disks' L 20; 3 seeds)")
    point.add_argument("--converged", action="store_true",
                       help="also the reference's own distance from a converged contact "
                            "model: Verlet C 1000 dt 0.0005 against the reference (8 seeds)")
    point.add_argument("--dimension", type=int, default=None, metavar="D",
                       help="the scene: 3 for spheres (default 2, disks); a new FILE "
                            "starts from the model shipped for the scene, or empty, of that "
                            "scene, where wetgran ships none")
    point.add_argument("--friction", type=float, default=None, metavar="MU",
                       help="the scene: Coulomb friction of the contacts (default 0); the "
                            "reference of granular contacts is Verlet dt 0.0005 C 300")
    point.add_argument("--restitution", type=float, default=None, metavar="E",
                       help="the scene: coefficient of restitution (default 1)")
    point.add_argument("--length", type=float, default=None, metavar="L",
                       help="box length of the calibration (default 20 for disks, 8 for "
                            "spheres: 524 spheres at phi 0.58); --finite-size compares it "
                            "with 2 L")


# ----------------------------------------------------------------- options


_LIST_KEYS = tuple(o.key for o in OPTIONS if o.point or o.kind == "floats")
"""Config keys whose value is a list (a single value is read as a list of one)."""
CONFIG_FORMATS = {".toml": "TOML", ".json": "JSON"}
"""Accepted config file extensions and their formats."""


def load_config(path: Path) -> dict[str, Any]:
    fmt = CONFIG_FORMATS.get(path.suffix.lower())
    if fmt is None:
        accepted = " or ".join(f"{name} ({ext})" for ext, name in CONFIG_FORMATS.items())
        raise CLIError(f"--config '{path}' has the extension '{path.suffix}', which is not an "
                       f"accepted format; accepted: {accepted}: rename or convert the file")
    try:
        text = path.read_text()
    except OSError as exc:
        raise CLIError(f"cannot read config file '{path}': {exc.strerror}") from None
    try:
        data = json.loads(text) if fmt == "JSON" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise CLIError(f"config file '{path}' is not valid {fmt}: {exc}") from None
    if not isinstance(data, dict):
        raise CLIError(f"config file '{path}' must hold a table of options, not "
                       f"{type(data).__name__}")
    unknown = sorted(set(data) - CONFIG_KEYS)
    if unknown:
        raise CLIError(f"unknown config key(s) {', '.join(unknown)} in '{path}'; allowed: "
                       f"{', '.join(sorted(CONFIG_KEYS))}")
    for key in _LIST_KEYS:
        if key in data and not isinstance(data[key], list):
            data[key] = [data[key]]
    return data


def merged(args: argparse.Namespace) -> dict[str, Any]:
    """The options of ``args``: those of its ``--config`` file, then those given (which win)."""
    opts: dict[str, Any] = {}
    config = getattr(args, "config", None)
    if config is not None:
        opts.update(load_config(config))
    opts.update({k: v for k, v in vars(args).items() if v is not None and v is not False})
    return opts


def _section_values(opts: Mapping[str, Any], section: str) -> dict[str, Any]:
    """The fields of parameter ``section`` that ``opts`` sets (the table's options of the
    section, without the state point)."""
    return {str(o.field): opts[o.key] for o in OPTIONS
            if o.section == section and o.field is not None and not o.point and o.key in opts}


def ladder_params(opts: dict[str, Any]) -> LadderParams:
    """The rate ladder of ``opts``: ``--preset`` (default quick) with the ladder options given."""
    base = preset(opts.get("preset", "quick"))
    changes = _section_values(opts, "ladder")
    if "rates" in changes:
        changes["rates"] = tuple(float(r) for r in changes["rates"])
    if "strain_per_rate" in changes:
        changes["strain_per_rate"] = float(changes["strain_per_rate"])
    elif "rates" in changes:
        changes["strain_per_rate"] = base.strain_per_rate[-1]
    return LadderParams(**{**base.to_dict(), **changes}) if changes else base


def model_params(opts: dict[str, Any]) -> ModelParams:
    """The contact model of ``opts`` (``eps`` is set per state point)."""
    return ModelParams(**_section_values(opts, "model"))


def integration_params(opts: dict[str, Any]) -> IntegrationParams:
    """The integration settings of ``opts``."""
    return IntegrationParams(**_section_values(opts, "integration"))


def guard_params(opts: dict[str, Any]) -> GuardParams:
    """The run-guard bounds of ``opts``."""
    return GuardParams(**_section_values(opts, "guard"))


def run_params(opts: dict[str, Any], phi: float, eps: float, seed: int | None = None
               ) -> RunParams:
    """The parameters of one run of ``opts`` at the state point ``(phi, eps)``: ``seed``,
    by default the first seed of ``opts``."""
    system = {**_section_values(opts, "system"), "phi": float(phi)}
    if seed is not None:
        system["seed"] = seed
    return RunParams(model=replace(model_params(opts), eps=float(eps)),
                     system=SystemParams(**system), integration=integration_params(opts),
                     ladder=ladder_params(opts))


def option_name(key: str) -> str:
    """The command-line option of an options key: ``"max_cpu_hours"`` -> ``"--max-cpu-hours"``."""
    return option(key).flag


def _at_default(key: str, value: Any) -> bool:
    """Whether option ``key`` gives the default of the parameter it sets (``--restitution 1``)."""
    o = option(key)
    if o.section is None or o.field is None:
        return False
    sections = {**RunParams.SECTIONS, GuardParams.SECTION: GuardParams}
    return bool(value == sections[o.section].__dataclass_fields__[o.field].default)


def target_mode(opts: dict[str, Any]) -> bool:
    """Whether the options ask for the target mode; refuses options that do not fit."""
    if "target_error" not in opts:
        given = [option_name(k) for k in TARGET_ONLY if opts.get(k)]
        if given:
            raise CLIError(f"{', '.join(given)} needs --target-error: give e.g. "
                           "--target-error 0.05")
        return False
    clash = [option_name(k) for k in NOT_WITH_TARGET
             if opts.get(k) and not _at_default(k, opts[k])]
    if clash:
        raise CLIError(f"{', '.join(clash)} is not supported with --target-error: "
                       "leave it out")
    return True


def scene_of(opts: Mapping[str, Any]) -> Scene:
    """The scene of ``opts`` (``--dimension``, ``--friction``, ``--restitution``; the
    paper's where they are not given)."""
    model = ModelParams(**_section_values(dict(opts), "model"))
    return Scene(model.dimension, model.friction, model.restitution)


PLAN_INPUTS = ("target", "fixed", "jobs", "max_cpu_hours", "min_seeds", "systematics",
               "error_model")
"""The inputs of :func:`wetgran.target.plan` besides the state point, as
:func:`plan_inputs` gives them (``error_model``: the file, None for the one shipped for
the scene)."""


def plan_inputs(opts: Mapping[str, Any]) -> dict[str, Any]:
    """The planner's inputs (:data:`PLAN_INPUTS`) of target-mode options ``opts``: the
    target error, the settings fixed (the keys of :data:`TARGET_FIXABLE` given), jobs,
    budget, least number of seeds, systematics and error model file."""
    fixed = {k: opts[k] for k in TARGET_FIXABLE if k in opts}
    if "rates" in fixed:
        fixed["rates"] = tuple(float(r) for r in fixed["rates"])
    return {"target": opts["target_error"], "fixed": fixed, "jobs": int(opts.get("jobs", 1)),
            "max_cpu_hours": opts.get("max_cpu_hours"), "min_seeds": opts.get("min_seeds"),
            "systematics": str(opts.get("systematics", "count")),
            "error_model": opts.get("error_model")}


def plan_from(point: tuple[float, float], inputs: Mapping[str, Any],
              error_model: ErrorModel | None = None, scene: Scene | None = None) -> Plan:
    """The :class:`wetgran.target.Plan` of the state point ``(phi, eps)`` from the planner's
    inputs (:func:`plan_inputs`, or those stored with an exported target point).

    ``error_model`` (a :class:`wetgran.target.ErrorModel`), if given, is used instead of
    the file ``inputs`` names (``None``: the one shipped for ``scene``,
    :func:`wetgran.target.load_error_model`); ``scene``, if given, must be the error
    model's (:meth:`wetgran.target.ErrorModel.require_scene`), else the plan is of the
    error model's scene.
    """
    from .target import load_error_model, plan

    em = (error_model if error_model is not None
          else load_error_model(inputs["error_model"], scene))
    fixed = dict(inputs["fixed"])
    if "rates" in fixed:
        fixed["rates"] = tuple(float(r) for r in fixed["rates"])
    return plan((float(point[0]), float(point[1])), inputs["target"], fixed=fixed,
                error_model=em, jobs=int(inputs["jobs"]), max_cpu_hours=inputs["max_cpu_hours"],
                min_seeds=inputs["min_seeds"], systematics=str(inputs["systematics"]),
                scene=scene)


def target_plans(opts: dict[str, Any], phis: Sequence[float],
                 epss: Sequence[float], error_model: ErrorModel | None = None
                 ) -> list[Plan]:
    """The :class:`wetgran.target.Plan` of every point of target-mode options ``opts``
    (the merged options of ``measure`` or ``sweep``): :func:`plan_from` of
    :func:`plan_inputs`, with the ``ranks_per_run`` of ``opts`` (for the wall time), in
    the scene of ``opts`` (:func:`scene_of`), which must be the error model's.

    ``error_model`` (a :class:`wetgran.target.ErrorModel`), if given, is used instead of
    the one ``opts`` names (without ``--error-model``: the one shipped for the scene,
    :func:`wetgran.target.load_error_model`)."""
    from .target import load_error_model

    inputs = plan_inputs(opts)
    scene = scene_of(opts)
    em = (error_model if error_model is not None
          else load_error_model(inputs["error_model"], scene))
    ranks = int(opts.get("ranks_per_run", 1))
    return [replace(plan_from((phi, eps), inputs, em, scene), ranks_per_run=ranks)
            for phi in phis for eps in epss]


def target_options(command: str) -> dict[str, Any]:
    """The options of a stored ``wetgran measure --target-error ...`` line.

    The line is one that :func:`wetgran.phase_data.target_command` wrote for a target
    point; it is read by the parser of :func:`build_parser`, so that the same options give
    the same plan (:func:`target_plans`).

    Raises
    ------
    ValueError
        If ``command`` is not a ``wetgran measure`` line, the parser refuses it (its
        message, without writing to stderr), or it has no ``--target-error``.
    """
    argv = shlex.split(command)
    if argv[:2] != ["wetgran", "measure"]:
        raise ValueError(f"its command {command!r} is not a 'wetgran measure' line")
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            args = build_parser().parse_args(argv[1:])
    except SystemExit:
        why = (stderr.getvalue().strip().splitlines() or ["invalid options"])[-1]
        raise ValueError(f"its command cannot be parsed ({why})") from None
    opts = merged(args)
    if "target_error" not in opts:
        raise ValueError("its command has no --target-error: not a target measurement")
    return opts
