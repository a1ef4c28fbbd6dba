"""Command-line interface: ``wetgran measure | sweep | report | export | deck``.

Every command prints ``--help``; bad input ends with one readable line on
stderr and exit status 2, never a traceback.  A measurement or sweep with a
run stopped by a run guard prints its results, then one line on stderr naming
the unstable runs, and ends with exit status 3.  A target measurement
(``--target-error``) that stops without meeting its target prints its results
and the ``target_not_met`` flag, and ends with exit status 4; ``--dry-run``
prints the plan and exits 0 without running.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .params import (
    INTEGRATORS,
    PRESETS,
    GuardParams,
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    preset,
)

if TYPE_CHECKING:
    from .target import ErrorModel

__all__ = ["main"]

EXIT_USAGE = 2
EXIT_UNSTABLE = 3
EXIT_TARGET_NOT_MET = 4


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


def _run_options(p: argparse.ArgumentParser, *, lists: bool) -> None:
    many = "comma-separated list" if lists else "value"
    p.add_argument("--phi", type=_floats if lists else float, required=not lists,
                   help=f"packing fraction(s) in (0, 0.84) ({many})")
    p.add_argument("--eps", type=_floats if lists else float, required=not lists,
                   help=f"capillary energy/energies eps >= 0, in units Fc*D ({many})")
    p.add_argument("--length", type=float, default=None, help="box length L in D (default 20)")
    p.add_argument("--seeds", type=_positive_int, default=None,
                   help="number of initial conditions (seeds 1..N; default 1)")
    p.add_argument("--first-seed", type=_positive_int, default=None, help="first seed (default 1)")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="rate ladder and averaging lengths (default quick)")
    p.add_argument("--rates", type=_floats, default=None,
                   help="shear rates in 1/tau, strictly decreasing, e.g. 0.1,0.05,0.02")
    p.add_argument("--strain-per-rate", type=float, default=None, help="strain run at each rate")
    p.add_argument("--sample-every", type=_positive_int, default=None,
                   help="time steps between samples")
    p.add_argument("--transient-strain", type=float, default=None,
                   help="strain discarded at each rate before transient detection")
    p.add_argument("--C", type=float, default=None, dest="C", help="hardness C of Eq. 3b")
    p.add_argument("--exponent", type=float, default=None, help="force exponent n of Eq. 3a")
    p.add_argument("--dt", type=float, default=None, help="time step in tau")
    p.add_argument("--skin", type=float, default=None, help="neighbour skin in D")
    p.add_argument("--dt-rate", type=float, default=None,
                   help="shear rate below which dt shrinks as (rate/dt_rate)^dt_exponent "
                        "(default 0: one dt for all rates)")
    p.add_argument("--dt-exponent", type=float, default=None,
                   help="exponent of the time-step scaling (default 0.5)")
    p.add_argument("--integrator", choices=INTEGRATORS, default=None,
                   help="time integrator: verlet (fix nve, default) or gear (fix nve/gear, "
                        "fifth-order Gear predictor-corrector)")
    p.add_argument("--guard-sample", type=float, default=None,
                   help="run guards: time between samples of the shear work in tau "
                        "(default 0.1)")
    p.add_argument("--guard-every", type=float, default=None,
                   help="run guards: time between checks in tau (default 0.1)")
    p.add_argument("--guard-trace", type=float, default=None,
                   help="run guards: time between recorded checks in tau (default 1)")
    p.add_argument("--guard-overlap", type=float, default=None,
                   help="run guards: largest overlap in D (default 0.05)")
    p.add_argument("--guard-drift", type=float, default=None,
                   help="run guards: largest energy drift per particle, F_c D/tau (default 0.01)")
    p.add_argument("--guard-window", type=float, default=None,
                   help="run guards: time before the drift is judged, tau (default 3)")
    p.add_argument("--retry-failed", action="store_true",
                   help="rerun runs stored as failed (stopped by a run guard)")
    p.add_argument("--jobs", type=_positive_int, default=None, help="parallel runs (default 1)")
    p.add_argument("--dask-scheduler", default=None, metavar="ADDRESS",
                   help="send runs to an existing Dask distributed scheduler")
    p.add_argument("--dump-frames", type=int, default=None,
                   help="trajectory frames per rate for the velocity profile (0: none; default 20)")
    p.add_argument("--out", type=Path, default=None, help="results file (HDF5)")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR",
                   help="also write the figures and report.md to DIR")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _target_options(p: argparse.ArgumentParser) -> None:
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
    _run_options(p, lists=False)
    _target_options(p)

    p = sub.add_parser("sweep", help="a grid of measurements and the phase diagram",
                       description="Measure sigma_y on a grid of phi and eps; fit Eqs. 6 and 7. "
                       "Rerunning the same command skips finished runs.")
    _run_options(p, lists=True)
    _target_options(p)
    p.add_argument("--config", type=Path, default=None,
                   help="TOML (.toml) or JSON (.json) file with the same options "
                   "(command line wins)")

    p = sub.add_parser("report", help="figures and a Markdown report of a results file")
    p.add_argument("file", type=Path,
                   help="results file (HDF5) or phase-diagram JSON written by 'wetgran export'")
    p.add_argument("--outdir", "--out", type=Path, default=None,
                   help="output directory (default: FILE_report)")
    _export_parser(sub)

    p = sub.add_parser("deck", help="print the LAMMPS input deck of a run",
                       description="Build the packing, write it to --data, and print a deck that "
                       "runs the whole ladder with 'lmp -in'.")
    _run_options(p, lists=False)
    p.add_argument("--data", type=Path, default=Path("packing.data"),
                   help="where to write the packing (default packing.data)")
    return parser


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


def _load_config(path: Path) -> dict[str, Any]:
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


def _merged(args: argparse.Namespace) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    config = getattr(args, "config", None)
    if config is not None:
        opts.update(_load_config(config))
    opts.update({k: v for k, v in vars(args).items() if v is not None and v is not False})
    return opts


def _ladder(opts: dict[str, Any]) -> LadderParams:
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


def _model(opts: dict[str, Any]) -> ModelParams:
    return ModelParams(**{k: opts[k] for k in ("C", "exponent") if k in opts})


def _integration(opts: dict[str, Any]) -> IntegrationParams:
    return IntegrationParams(**{k: opts[k] for k in ("integrator", "dt", "skin", "dt_rate",
                                                  "dt_exponent") if k in opts})


def _guard(opts: dict[str, Any]) -> GuardParams:
    return GuardParams(**{k: opts[k] for k in GuardParams.__dataclass_fields__ if k in opts})


def _progress(quiet: bool) -> Any:
    if quiet:
        return None
    from tqdm import tqdm

    bar = tqdm(total=0, unit="rate", desc="ladder rates", file=sys.stderr, leave=False)

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()
        if done == total:
            bar.close()

    return update


def _measure_like(opts: dict[str, Any], phis: Sequence[float], epss: Sequence[float],
                  default_out: str) -> Any:
    from .measure import StatePoint, sweep

    length = float(opts.get("length", 20.0))
    n_seeds, first = int(opts.get("seeds", 1)), int(opts.get("first_seed", 1))
    ladder, model, integration = _ladder(opts), _model(opts), _integration(opts)
    guard = _guard(opts)
    points = [StatePoint(float(phi), float(eps), length) for phi in phis for eps in epss]
    # validate every point before any run starts
    for pt in points:
        RunParams(model=replace(model, eps=pt.eps), integration=integration, ladder=ladder,
                  system=RunParams.SECTIONS["system"](phi=pt.phi, length=pt.length, seed=first))
    out = Path(opts.get("out", default_out))
    out.parent.mkdir(parents=True, exist_ok=True)
    diagram = sweep(points, out, seeds=tuple(range(first, first + n_seeds)), ladder=ladder,
                    model=model, integration=integration, jobs=int(opts.get("jobs", 1)),
                    dask_scheduler=opts.get("dask_scheduler"),
                    dump_frames=int(opts.get("dump_frames", 20)),
                    progress=_progress(bool(opts.get("quiet"))), guard=guard,
                    retry_failed=bool(opts.get("retry_failed")))
    if opts.get("figures"):
        from .report import make_report

        make_report(out, opts["figures"])
    return diagram, out


TARGET_ONLY = ("max_cpu_hours", "dry_run", "error_model", "min_seeds", "systematics")
"""Options that need --target-error."""
NOT_WITH_TARGET = ("dask_scheduler", "retry_failed")
"""Options the target mode does not take."""


def _flag(key: str) -> str:
    return "--" + key.replace("_", "-")


def _target_mode(opts: dict[str, Any]) -> bool:
    """Whether the options ask for the target mode; refuses options that do not fit."""
    if "target_error" not in opts:
        given = [_flag(k) for k in TARGET_ONLY if opts.get(k)]
        if given:
            raise CLIError(f"{', '.join(given)} needs --target-error: give e.g. "
                           "--target-error 0.05")
        return False
    clash = [_flag(k) for k in NOT_WITH_TARGET if opts.get(k)]
    if clash:
        raise CLIError(f"{', '.join(clash)} is not supported with --target-error: leave it out")
    return True


def target_plans(opts: dict[str, Any], phis: Sequence[float],
                 epss: Sequence[float], error_model: ErrorModel | None = None) -> list[Any]:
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


def _cmd_target(opts: dict[str, Any], command: str, phis: Sequence[float],
                epss: Sequence[float], default_out: str) -> int:
    """``measure`` or ``sweep`` with ``--target-error``: plan, then run or print the plan."""
    from .target import sweep_to_target

    jobs = int(opts.get("jobs", 1))
    plans = target_plans(opts, phis, epss)
    if opts.get("dry_run"):
        if opts.get("json"):
            print(json.dumps({"plans": [p.to_dict() for p in plans]} if command == "sweep"
                             else plans[0].to_dict(), allow_nan=False))
        else:
            print("\n\n".join(p.describe() for p in plans))
            if len(plans) > 1:
                cpu = sum(p.cpu_seconds for p in plans)
                print(f"\nall {len(plans)} points, first round: {cpu / 3600:.3g} CPU-h")
            print("dry run: nothing was run")
        return 0
    out = Path(opts.get("out", default_out))
    out.parent.mkdir(parents=True, exist_ok=True)
    results = sweep_to_target([], out, opts["target_error"], plans=plans, jobs=jobs,
                              progress=_progress(bool(opts.get("quiet"))), guard=_guard(opts),
                              dump_frames=int(opts.get("dump_frames", 20)))
    if opts.get("figures"):
        from .report import make_report

        make_report(out, opts["figures"])
    if opts.get("json"):
        print(json.dumps(results[0].to_json() if command == "measure" else
                         {"measurements": [r.to_json() for r in results]}, allow_nan=False))
    else:
        for r in results:
            print(_target_text(r))
        print(f"results: {out}")
    failed = [r.measurement for r in results if r.measurement.failed_runs]
    if failed:
        _report_unstable(command, failed, len(results), results[0].plan.integration.dt, out)
        return EXIT_UNSTABLE
    if not all(r.met for r in results):
        return EXIT_TARGET_NOT_MET
    return 0


def _target_text(r: Any) -> str:
    """Human-readable outcome of one target measurement."""
    p = r.plan
    lines = [f"phi = {p.phi:g}, eps = {p.eps:g}, L = {p.length:g}, "
             f"{len(r.measurement.seeds)} seed(s), {len(r.measurement.rates)} rates down to "
             f"{r.measurement.rates[-1]:g}, {p.contact.describe()}; target "
             f"+-{100 * p.target:.3g} %"]
    for rd in r.rounds:
        lines.append(f"  round {rd.index}: {len(rd.seeds)} seeds, lowest rate "
                     f"{rd.rates[-1]:g}: {'total' if p.systematics == 'count' else 'precision'} "
                     f"{100 * rd.errors['counted']:.3g} % -> "
                     f"{rd.decision}: {rd.reason}")
    if math.isfinite(r.sigma_y):
        split = ", ".join(f"{t.replace('_', ' ')} {100 * r.split[t].value:.2g} % "
                          f"({r.split[t].status})" for t in r.split)
        if p.systematics == "count":
            lines.append(f"sigma_y = {r.sigma_y:.4g} +- {r.sigma_y_err:.2g}  (F_c/D; total "
                         f"error {100 * r.total:.2g} %: {split}; statistical error alone "
                         f"{r.stat_err:.2g})")
        else:
            lines.append(f"sigma_y = {r.sigma_y:.4g} +- {r.sigma_y_err:.2g} (statistics + "
                         f"extrapolation, {100 * r.counted:.2g} %) +- {r.sys_err:.2g} "
                         f"(systematic: model + finite size + protocol, "
                         f"{100 * r.systematic:.2g} %)  "
                         f"(F_c/D; total {r.total_err:.2g}, {100 * r.total:.2g} %: {split})")
    else:
        lines.append("sigma_y not measured (see flags)")
    lines.append(f"target {'met' if r.met else 'not met'}; CPU time {r.cpu_seconds / 3600:.3g} "
                 f"CPU-h (predicted first round {p.cpu_seconds / 3600:.3g})")
    if r.flags:
        lines.append(f"flags: {', '.join(r.flags)}")
    return "\n".join(lines)


def _cmd_measure(args: argparse.Namespace) -> int:
    opts = _merged(args)
    if _target_mode(opts):
        return _cmd_target(opts, "measure", [opts["phi"]], [opts["eps"]], "wetgran-measure.h5")
    diagram, out = _measure_like(opts, [opts["phi"]], [opts["eps"]], "wetgran-measure.h5")
    m = diagram.measurements[0]
    if opts.get("json"):
        print(json.dumps(m.to_json(), allow_nan=False))
    else:
        ys = m.yield_stress
        print(f"phi = {m.point.phi:g}, eps = {m.point.eps:g}, L = {m.point.length:g}, "
              f"{len(m.seeds)} seed(s)")
        for comp, (v, e) in m.offsets.items():
            model = m.fits[comp].model if comp in m.fits else "no fit"
            print(f"  offset {comp} = {v:.5g} +- {e:.2g}  ({model})")
        print(f"  sigma1 = {ys.sigma1:.5g} +- {ys.sigma1_err:.2g}, "
              f"sigma2 = {ys.sigma2:.5g} +- {ys.sigma2_err:.2g}")
        if math.isfinite(ys.sigma_y):
            print(f"sigma_y = {ys.sigma_y:.5g} +- {ys.sigma_y_err:.2g}  (F_c/D)")
        elif m.failed_runs:
            print("sigma_y not measured: a run guard stopped a run (see flags)")
        else:
            print("sigma_y not measured: a stress component shows no plateau at the lowest "
                  "rates (extend the ladder to lower rates; see flags)")
        if m.energy_balance:
            print("energy balance, shear work / (dissipation + dU): " + ", ".join(
                f"{b.ratio:.3f} +- {b.error:.2g} at {b.rate:g}" for b in m.energy_balance))
        if m.flags:
            print(f"flags: {', '.join(m.flags)}")
        print(f"results: {out}")
    if m.failed_runs:
        _report_unstable("measure", [m], 1, _integration(opts).dt, out)
        return EXIT_UNSTABLE
    return 0


def _failure_text(failure: dict[str, Any]) -> str:
    return (f"{failure['reason']} at step {failure['step']} (rate {failure['rate']:g}, "
            f"seed {failure['seed']})")


def _report_unstable(command: str, failed: Sequence[Any], n_points: int, dt: float,
                     out: Path) -> None:
    """One line on stderr naming every state point with a run stopped by a run guard."""
    parts = [f"phi {m.point.phi:g} eps {m.point.eps:g} L {m.point.length:g}: "
             + "; ".join(_failure_text(f) for f in m.failed_runs) for m in failed]
    print(f"wetgran {command}: error: unstable run(s) at {len(failed)} of {n_points} state "
          f"point(s), no sigma_y there: {' | '.join(parts)}; reduce --dt (now {dt:g}) or "
          f"relax the --guard-* bounds (results: {out})", file=sys.stderr)


def _cmd_sweep(args: argparse.Namespace) -> int:
    opts = _merged(args)
    for key in ("phi", "eps"):
        if key not in opts:
            raise CLIError(f"--{key} is required (on the command line or in --config)")
    if _target_mode(opts):
        return _cmd_target(opts, "sweep", opts["phi"], opts["eps"], "wetgran-sweep.h5")
    diagram, out = _measure_like(opts, opts["phi"], opts["eps"], "wetgran-sweep.h5")
    if opts.get("json"):
        print(json.dumps({"measurements": [m.to_json() for m in diagram.measurements],
                          "eq7_B": diagram.eq7.prefactor if diagram.eq7 else None,
                          "eq7_B_err": diagram.eq7.param_errors["prefactor"]
                          if diagram.eq7 else None}, allow_nan=False))
    else:
        for m in diagram.measurements:
            ys = m.yield_stress
            value = (f"{ys.sigma_y:.5g} +- {ys.sigma_y_err:.2g}" if math.isfinite(ys.sigma_y)
                     else "none")
            print(f"phi = {m.point.phi:<5g} eps = {m.point.eps:<6g} sigma_y = {value}  "
                  f"{' '.join(m.flags)}")
        if diagram.eq7 is not None:
            print(f"Eq. 7: B = {diagram.eq7.prefactor:.4g} +- "
                  f"{diagram.eq7.param_errors['prefactor']:.2g} (paper: 9.1 +- 1.1)")
        print(f"results: {out}")
    failed = [m for m in diagram.measurements if m.failed_runs]
    if failed:
        _report_unstable("sweep", failed, len(diagram.measurements), _integration(opts).dt, out)
        return EXIT_UNSTABLE
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import make_report

    outdir = args.outdir or args.file.with_name(args.file.stem + "_report")
    result = make_report(args.file, outdir)
    print(f"report: {result.markdown}")
    return 0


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


def _cmd_export(args: argparse.Namespace) -> int:
    from .phase_data import export_phase_diagram

    doc = export_phase_diagram(args.files, args.out, error_model=args.error_model)
    for r in doc.get("replaced", []):
        print(f"wetgran export: note: {r['key']} of '{r['source']}' replaced by the one in "
              f"'{r['by']}'", file=sys.stderr)
    points = doc["points"]
    with_number = sum(p["sigma_y"] is not None for p in points)
    print(f"{len(points)} point(s), {with_number} with a yield stress: {args.out}")
    em = doc.get("error_model")
    if em is not None:
        left = em["not_re_evaluated"]
        changed = em["sigma_y_err_changed"]
        reasons = [f"{list(left.values()).count(why)} {why}" for why in sorted(set(left.values()))]
        print(f"error model {em['path']}: systematic terms re-evaluated at "
              f"{len(em['re_evaluated'])} target point(s), {len(left)} left as they were"
              + (f" ({'; '.join(reasons)})" if left else "")
              + f"; sigma_y_err changed at {len(changed)} (it changes only with "
              "--systematics count)")
    return 0


def _cmd_deck(args: argparse.Namespace) -> int:
    from .decks import render_standalone
    from .packing import build_packing
    from .simulate.guard import deck_variables
    from .simulate.run import setup_variables

    opts = _merged(args)
    params = RunParams(model=replace(_model(opts), eps=float(opts["eps"])),
                       system=RunParams.SECTIONS["system"](
                           phi=float(opts["phi"]), length=float(opts.get("length", 20.0)),
                           seed=int(opts.get("first_seed", 1))),
                       integration=_integration(opts), ladder=_ladder(opts))
    if params.integration.dt_rate > 0:
        raise ValueError(f"dt_rate = {params.integration.dt_rate!r} is not supported by "
                         "'wetgran deck': ladder.lmp runs every rate with one time step; "
                         "run it with 'wetgran measure --dt-rate ...', or leave --dt-rate out")
    if params.ladder.adaptive:
        raise ValueError(f"block_error = {params.ladder.block_error!r} is not supported by "
                         "'wetgran deck': ladder.lmp runs a fixed strain per rate; run "
                         "adaptive rungs with 'wetgran measure', or leave the target out")
    m, s = params.model, params.system
    packing = build_packing(s.phi, s.length, s.seed, size_ratio=m.size_ratio,
                            mean_diameter=m.mean_diameter, density=m.density, C=m.C,
                            exponent=m.exponent)
    data = packing.write_data(args.data)
    lad = params.ladder
    values = {**setup_variables(params, Path(data).resolve()),
              **deck_variables(_guard(opts), params.model, params.integration.dt),
              "rate": lad.rates, "strain_per_rate": lad.strain_per_rate[0],
              "sample": lad.sample_every}
    print(f"# run id {params.run_id}: {json.dumps(params.to_dict())}")
    print(render_standalone(values))
    return 0


COMMANDS = {"measure": _cmd_measure, "sweep": _cmd_sweep, "report": _cmd_report,
            "deck": _cmd_deck, "export": _cmd_export}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wetgran`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("wetgran: interrupted; finished runs are kept in the results file", file=sys.stderr)
        return 130
    except (CLIError, ValueError, OSError, RuntimeError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"wetgran {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
