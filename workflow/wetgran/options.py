"""The options of the ``wetgran`` command and the run parameters they stand for.

One place maps the options of ``wetgran measure | sweep | deck`` (and the keys of a
``--config`` file) to the parameter sections of :mod:`wetgran.params` and to the
inputs of the target-mode planner (:func:`wetgran.target.plan`):
:func:`build_parser` defines the options, :func:`merged` joins a config file and the
command line, :func:`ladder_params`, :func:`model_params`,
:func:`integration_params` and :func:`guard_params` build the parameter sections, and
:func:`target_plans` the plans of the target mode.  :func:`target_options` reads the
``wetgran measure --target-error ...`` line stored with an exported target point back
into the same options, so that its plan is rebuilt by the same planner
(:func:`wetgran.phase_data.replan`).  :mod:`wetgran.cli` runs the commands and prints.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import shlex
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .constants import PHI_RCP
from .params import (
    INTEGRATORS,
    PRESETS,
    GuardParams,
    IntegrationParams,
    LadderParams,
    ModelParams,
    preset,
)

if TYPE_CHECKING:  # the planner is imported where it is used: --help stays fast
    from .target import ErrorModel, Plan

__all__ = [
    "CONFIG_FORMATS",
    "CONFIG_KEYS",
    "EXIT_USAGE",
    "NOT_WITH_TARGET",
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


def _run_options(p: argparse.ArgumentParser, *, lists: bool, target: bool = False) -> None:
    many = "comma-separated list" if lists else "value"
    state = p.add_argument_group("state point")
    state.add_argument("--phi", type=_floats if lists else float, required=not lists,
                       help=f"packing fraction(s) in (0, {PHI_RCP:g}) ({many})")
    state.add_argument("--eps", type=_floats if lists else float, required=not lists,
                       help=f"capillary energy/energies eps >= 0, in units Fc*D ({many})")
    state.add_argument("--length", type=float, default=None, help="box length L in D (default 20)")
    state.add_argument("--seeds", type=_positive_int, default=None,
                       help="number of initial conditions (seeds 1..N; default 1)")
    state.add_argument("--first-seed", type=_positive_int, default=None,
                       help="first seed (default 1)")
    protocol = p.add_argument_group("protocol (the shear-rate ladder)")
    protocol.add_argument("--preset", choices=sorted(PRESETS), default=None,
                          help="rate ladder and averaging lengths (default quick)")
    protocol.add_argument("--rates", type=_floats, default=None,
                          help="shear rates in 1/tau, strictly decreasing, e.g. 0.1,0.05,0.02")
    protocol.add_argument("--strain-per-rate", type=float, default=None,
                          help="strain run at each rate")
    protocol.add_argument("--sample-every", type=_positive_int, default=None,
                          help="time steps between samples")
    protocol.add_argument("--transient-strain", type=float, default=None,
                          help="strain discarded at each rate before transient detection")
    model = p.add_argument_group("contact model")
    model.add_argument("--C", type=float, default=None, dest="C", help="hardness C of Eq. 3b")
    model.add_argument("--exponent", type=float, default=None, help="force exponent n of Eq. 3a")
    integration = p.add_argument_group("integration")
    integration.add_argument("--dt", type=float, default=None, help="time step in tau")
    integration.add_argument("--skin", type=float, default=None, help="neighbour skin in D")
    integration.add_argument("--dt-rate", type=float, default=None,
                             help="shear rate below which dt shrinks as (rate/dt_rate)^dt_exponent "
                                  "(default 0: one dt for all rates)")
    integration.add_argument("--dt-exponent", type=float, default=None,
                             help="exponent of the time-step scaling (default 0.5)")
    integration.add_argument("--integrator", choices=INTEGRATORS, default=None,
                             help="time integrator: verlet (fix nve, default) or gear "
                                  "(fix nve/gear, fifth-order Gear predictor-corrector)")
    guards = p.add_argument_group("run guards")
    guards.add_argument("--guard-sample", type=float, default=None,
                        help="run guards: time between samples of the shear work in tau "
                             "(default 0.1)")
    guards.add_argument("--guard-every", type=float, default=None,
                        help="run guards: time between checks in tau (default 0.1)")
    guards.add_argument("--guard-trace", type=float, default=None,
                        help="run guards: time between recorded checks in tau (default 1)")
    guards.add_argument("--guard-overlap", type=float, default=None,
                        help="run guards: largest overlap in D (default 0.05)")
    guards.add_argument("--guard-drift", type=float, default=None,
                        help="run guards: largest energy drift per particle, F_c D/tau "
                             "(default 0.01)")
    guards.add_argument("--guard-window", type=float, default=None,
                        help="run guards: time before the drift is judged, tau (default 3)")
    guards.add_argument("--retry-failed", action="store_true",
                        help="rerun runs stored as failed (stopped by a run guard)")
    if target:
        _target_options(p)
    execution = p.add_argument_group("execution")
    execution.add_argument("--jobs", type=_positive_int, default=None,
                           help="parallel runs (default 1)")
    execution.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                           help="send runs to an existing Dask distributed scheduler")
    output = p.add_argument_group("output")
    output.add_argument("--dump-frames", type=int, default=None,
                        help="trajectory frames per rate for the velocity profile (0: none; "
                             "default 20)")
    output.add_argument("--out", type=Path, default=None, help="results file (HDF5)")
    output.add_argument("--figures", type=Path, default=None, metavar="DIR",
                        help="also write the figures and report.md to DIR")
    output.add_argument("--json", action="store_true", help="print the result as one JSON object")
    output.add_argument("--quiet", action="store_true", help="no progress bar")


def _target_options(parser: argparse.ArgumentParser) -> None:
    p = parser.add_argument_group("target mode")
    p.add_argument("--target-error", type=float, default=None, metavar="REL",
                   help="target mode: measure sigma_y to this relative error (e.g. 0.05 for "
                        "+-5 %%) at least cost; settings not given are chosen from the error "
                        "model, given ones are kept")
    p.add_argument("--max-cpu-hours", type=float, default=None, metavar="H",
                   help="target mode: CPU budget per state point (default: no limit)")
    p.add_argument("--dry-run", action="store_true",
                   help="target mode: print the chosen settings, the predicted error split "
                        "and the cost, and exit without running")
    p.add_argument("--error-model", type=Path, default=None, metavar="JSON",
                   help="target mode: error model file (default: the one shipped with wetgran)")
    p.add_argument("--min-seeds", type=int, default=None, metavar="N",
                   help="target mode: the first round runs at least N >= 3 seeds; more may be "
                        "added (not with --seeds, which fixes the number)")
    p.add_argument("--systematics", choices=("count", "report"), default=None,
                   help="target mode: 'count' (default) puts the model and finite-size errors "
                        "into the target; 'report' bounds statistics + extrapolation only and "
                        "reports the model and finite-size errors beside it")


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
                        "with wetgran); statistics and extrapolation stay as measured "
                        "(default: nothing is re-evaluated)")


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
                        "wetgran/data/error_model.json only when named here); use it with "
                        "'wetgran measure --target-error ... --error-model FILE'")
    p.add_argument("--results-out", type=Path, default=None, metavar="TABLE",
                   help="also write the table of the reduction (every study's sigma_y, error, "
                        "seeds, flags, CPU time), which --rows-from reads back")
    point = p.add_argument_group(
        "at one state point", "calibrate the model (and finite-size) term at your own point "
        "and add it to your error model FILE (a new FILE starts from the shipped model); "
        "--out, --jobs and --reduce-only apply, the options above do not")
    point.add_argument("--phi", type=float, default=None, help="packing fraction of the point")
    point.add_argument("--eps", type=float, default=None, help="capillary energy of the point")
    point.add_argument("--save-error-model", type=Path, default=None, metavar="FILE",
                       help="the error model to add the point to (never the shipped one); "
                            "use it with 'wetgran measure --target-error ... --error-model "
                            "FILE'")
    point.add_argument("--models", nargs="+", default=None, metavar="NAME",
                       help="contact models to calibrate against the reference (default "
                            "default: Verlet C 300 dt 0.001)")
    point.add_argument("--finite-size", action="store_true",
                       help="also the finite-size term: the reference at L = 40 (3 seeds)")


# ----------------------------------------------------------------- options


CONFIG_KEYS = {
    "phi", "eps", "length", "seeds", "first_seed", "preset", "rates", "strain_per_rate",
    "sample_every", "transient_strain", "C", "exponent", "dt", "skin", "integrator", "jobs",
    "dt_rate", "dt_exponent",
    "dask_scheduler", "dump_frames", "out", "figures", "json", "quiet",
    *GuardParams.__dataclass_fields__, "retry_failed",
    "target_error", "max_cpu_hours", "dry_run", "error_model", "min_seeds", "systematics",
}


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
    for key in ("phi", "eps", "rates"):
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


def ladder_params(opts: dict[str, Any]) -> LadderParams:
    """The rate ladder of ``opts``: ``--preset`` (default quick) with the ladder options given."""
    base = preset(opts.get("preset", "quick"))
    changes: dict[str, Any] = {}
    if "rates" in opts:
        changes["rates"] = tuple(float(r) for r in opts["rates"])
    if "strain_per_rate" in opts:
        changes["strain_per_rate"] = float(opts["strain_per_rate"])
    elif "rates" in opts:
        changes["strain_per_rate"] = base.strain_per_rate[-1]
    for key in ("sample_every", "transient_strain"):
        if key in opts:
            changes[key] = opts[key]
    return LadderParams(**{**base.to_dict(), **changes}) if changes else base


def model_params(opts: dict[str, Any]) -> ModelParams:
    """The contact model of ``opts`` (``eps`` is set per state point)."""
    return ModelParams(**{k: opts[k] for k in ("C", "exponent") if k in opts})


def integration_params(opts: dict[str, Any]) -> IntegrationParams:
    """The integration settings of ``opts``."""
    return IntegrationParams(**{k: opts[k] for k in ("integrator", "dt", "skin", "dt_rate",
                                                  "dt_exponent") if k in opts})


def guard_params(opts: dict[str, Any]) -> GuardParams:
    """The run-guard bounds of ``opts``."""
    return GuardParams(**{k: opts[k] for k in GuardParams.__dataclass_fields__ if k in opts})


TARGET_ONLY = ("max_cpu_hours", "dry_run", "error_model", "min_seeds", "systematics")
"""Options that need --target-error."""
NOT_WITH_TARGET = ("dask_scheduler", "retry_failed")
"""Options the target mode does not take."""


def option_name(key: str) -> str:
    """The command-line option of an options key: ``"max_cpu_hours"`` -> ``"--max-cpu-hours"``."""
    return "--" + key.replace("_", "-")


def target_mode(opts: dict[str, Any]) -> bool:
    """Whether the options ask for the target mode; refuses options that do not fit."""
    if "target_error" not in opts:
        given = [option_name(k) for k in TARGET_ONLY if opts.get(k)]
        if given:
            raise CLIError(f"{', '.join(given)} needs --target-error: give e.g. "
                           "--target-error 0.05")
        return False
    clash = [option_name(k) for k in NOT_WITH_TARGET if opts.get(k)]
    if clash:
        raise CLIError(f"{', '.join(clash)} is not supported with --target-error: leave it out")
    return True


def target_plans(opts: dict[str, Any], phis: Sequence[float],
                 epss: Sequence[float], error_model: ErrorModel | None = None
                 ) -> list[Plan]:
    """The :class:`wetgran.target.Plan` of every point of target-mode options ``opts``
    (the merged options of ``measure`` or ``sweep``).

    ``error_model`` (a :class:`wetgran.target.ErrorModel`), if given, is used instead of
    the one ``opts`` names (``wetgran export --error-model`` re-plans exported points
    with it)."""
    from .target import TARGET_FIXABLE, load_error_model, plan

    em = error_model if error_model is not None else load_error_model(opts.get("error_model"))
    fixed = {k: opts[k] for k in TARGET_FIXABLE if k in opts}
    if "rates" in fixed:
        fixed["rates"] = tuple(float(r) for r in fixed["rates"])
    return [plan((float(phi), float(eps)), opts["target_error"], fixed=fixed,
                 error_model=em, jobs=int(opts.get("jobs", 1)),
                 max_cpu_hours=opts.get("max_cpu_hours"), min_seeds=opts.get("min_seeds"),
                 systematics=str(opts.get("systematics", "count")))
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
