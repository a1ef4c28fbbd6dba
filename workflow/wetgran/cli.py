"""Command-line interface: ``wetgran measure | sweep | report | export | calibrate | deck``.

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
import contextlib
import json
import math
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .constants import PAPER_B, PAPER_B_ERR
from .options import (
    CALIBRATED_MODEL,
    EXIT_USAGE,
    CLIError,
    build_parser,
    guard_params,
    integration_params,
    ladder_params,
    merged,
    model_params,
    plan_inputs,
    run_params,
    scene_of,
    target_mode,
    target_plans,
)

__all__ = ["build_parser", "main"]

EXIT_UNSTABLE = 3
EXIT_TARGET_NOT_MET = 4


# ----------------------------------------------------------------- options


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
    from .orchestrate.measure import sweep
    from .results.schema import StatePoint

    length = float(opts.get("length", 20.0))
    n_seeds, first = int(opts.get("seeds", 1)), int(opts.get("first_seed", 1))
    ladder, model, integration = ladder_params(opts), model_params(opts), integration_params(opts)
    guard = guard_params(opts)
    points = [StatePoint(float(phi), float(eps), length) for phi in phis for eps in epss]
    # validate every point before any run starts
    for pt in points:
        run_params(opts, pt.phi, pt.eps)
    out = Path(opts.get("out", default_out))
    out.parent.mkdir(parents=True, exist_ok=True)
    diagram = sweep(points, out, seeds=tuple(range(first, first + n_seeds)), ladder=ladder,
                    model=model, integration=integration, jobs=int(opts.get("jobs", 1)),
                    dask_scheduler=opts.get("dask_scheduler"),
                    dump_frames=int(opts.get("dump_frames", 20)),
                    progress=_progress(bool(opts.get("quiet"))), guard=guard,
                    retry_failed=bool(opts.get("retry_failed")),
                    ranks_per_run=int(opts.get("ranks_per_run", 1)))
    if opts.get("figures"):
        from .report import make_report

        make_report(out, opts["figures"])
    return diagram, out


def _cmd_target(opts: dict[str, Any], command: str, phis: Sequence[float],
                epss: Sequence[float], default_out: str) -> int:
    """``measure`` or ``sweep`` with ``--target-error``: plan, then run or print the plan."""
    from .target import sweep_to_target

    jobs = int(opts.get("jobs", 1))
    if opts.get("dry_run"):
        return _dry_run(opts, command, phis, epss)
    plans = target_plans(opts, phis, epss)
    out = Path(opts.get("out", default_out))
    out.parent.mkdir(parents=True, exist_ok=True)
    results = sweep_to_target([], out, opts["target_error"], plans=plans, jobs=jobs,
                              progress=_progress(bool(opts.get("quiet"))), guard=guard_params(opts),
                              dump_frames=int(opts.get("dump_frames", 20)),
                              ranks_per_run=int(opts.get("ranks_per_run", 1)))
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


def _dry_run(opts: dict[str, Any], command: str, phis: Sequence[float],
             epss: Sequence[float]) -> int:
    """Print the plan of every point, each with the calibration of its point where it
    uses a model or finite-size term that is not measured
    (:func:`wetgran.calibration.point.calibration_offer`), and the calibration of a point
    whose target is refused (the first refusal then ends the command, exit status 2)."""
    from .calibration.point import calibration_offer
    from .target import Unreachable, load_error_model

    file = plan_inputs(opts)["error_model"]
    em = load_error_model(file, scene_of(opts))
    points: list[tuple[Any, Any]] = []  # (plan or refusal, calibration or None), in order
    for phi in phis:
        for eps in epss:
            try:
                at: Any = target_plans(opts, [phi], [eps], em)[0]
            except Unreachable as exc:
                at = exc
            points.append((at, calibration_offer(at, em, file, CALIBRATED_MODEL)))
    refused = [at for at, _ in points if isinstance(at, Unreachable)]
    # a refused point is shown only with its calibration (the refusal is the error line)
    shown = [(at, cal) for at, cal in points if cal is not None or at not in refused]
    plans = [at for at, _ in points if at not in refused]

    def record(at: Any, cal: Any) -> dict[str, Any]:
        if at in refused:
            return {"phi": at.phi, "eps": at.eps, "refused": str(at),
                    "calibration": cal.to_dict()}
        return {**at.to_dict(), **({"calibration": cal.to_dict()} if cal else {})}

    if opts.get("json") and shown:
        docs = [record(*ac) for ac in shown]
        print(json.dumps({"plans": docs} if command == "sweep" else docs[0], allow_nan=False))
    elif shown:
        print("\n\n".join(
            cal.describe() if at in refused else
            at.describe() + (f"\n{cal.describe(at.cpu_seconds)}" if cal else "")
            for at, cal in shown))
        if len(plans) > 1 and not refused:
            cpu = sum(p.cpu_seconds for p in plans)
            print(f"\nall {len(plans)} points, first round: {cpu / 3600:.3g} CPU-h")
        print("dry run: nothing was run")
    if refused:
        raise refused[0]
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
    opts = merged(args)
    if target_mode(opts):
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
        _report_unstable("measure", [m], 1, integration_params(opts).dt, out)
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
    opts = merged(args)
    for key in ("phi", "eps"):
        if key not in opts:
            raise CLIError(f"--{key} is required (on the command line or in --config)")
    if target_mode(opts):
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
                  f"{diagram.eq7.param_errors['prefactor']:.2g} (paper: {PAPER_B:g} +- "
                  f"{PAPER_B_ERR:g})")
        print(f"results: {out}")
    failed = [m for m in diagram.measurements if m.failed_runs]
    if failed:
        _report_unstable("sweep", failed, len(diagram.measurements),
                         integration_params(opts).dt, out)
        return EXIT_UNSTABLE
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import make_report

    outdir = args.outdir or args.file.with_name(args.file.stem + "_report")
    result = make_report(args.file, outdir, profiles=args.profiles)
    print(f"report: {result.markdown}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .phase_data import export_phase_diagram
    from .scene import Scene

    scene = None if args.scene is None else Scene.of_name(args.scene)
    doc = export_phase_diagram(args.files, args.out, error_model=args.error_model, scene=scene)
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


POINT_ONLY = ("phi", "eps", "save_error_model", "models", "finite_size", "converged",
              "dimension", "friction", "restitution", "length")
"""Options of ``wetgran calibrate`` at one state point."""
NOT_AT_A_POINT = ("only", "runs_from", "rows_from", "model_out", "results_out")
"""Options of ``wetgran calibrate`` that the point mode does not take."""


def _calibrate_flag(key: str) -> str:
    """The option of ``wetgran calibrate`` of an argument name (not a run option)."""
    return "--" + key.replace("_", "-")


def _cmd_calibrate_point(args: argparse.Namespace) -> int:
    from .calibration.point import POINT_MODELS, calibrate_point
    from .scene import Scene

    missing = [_calibrate_flag(k) for k in ("phi", "eps", "save_error_model")
               if getattr(args, k) is None]
    if missing:
        raise CLIError(f"{', '.join(missing)} missing: the calibration at one state point "
                       "takes --phi P --eps E --save-error-model FILE")
    clash = [_calibrate_flag(k) for k in NOT_AT_A_POINT if getattr(args, k)]
    if clash:
        raise CLIError(f"{', '.join(clash)} is not taken with --phi/--eps (the calibration at "
                       "one state point): leave it out")
    scene = Scene(2 if args.dimension is None else args.dimension,
                  0.0 if args.friction is None else args.friction,
                  1.0 if args.restitution is None else args.restitution)
    em, added = calibrate_point(args.phi, args.eps, args.out, args.save_error_model,
                                jobs=args.jobs, models=args.models or POINT_MODELS,
                                finite_size=args.finite_size, converged=args.converged,
                                reduce_only=args.reduce_only, scene=scene, length=args.length)
    print(f"phi = {args.phi:g}, eps = {args.eps:g}: added {', '.join(added)}; error model: "
          f"{args.save_error_model} ("
          + (f"scene {em.scene.name}, " if em.scene != Scene() else "")
          + f"{len(em.models)} models, {len(em.finite_size)} finite-size entries)")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibration import calibrate
    from .calibration.reduction import describe_rows

    if any(getattr(args, k) not in (None, False) for k in POINT_ONLY):
        return _cmd_calibrate_point(args)
    model_out = args.model_out if args.model_out is not None else Path(CALIBRATED_MODEL)
    cal = calibrate(args.out, model_out, jobs=args.jobs, only=args.only,
                    reduce_only=args.reduce_only, runs_from=args.runs_from,
                    rows_from=args.rows_from, results_out=args.results_out,
                    allow_shipped=args.model_out is not None)
    print("\n".join(describe_rows(cal.rows)))
    done = sum(r is not None for r in cal.rows.values())
    print(f"{done} of {len(cal.rows)} studies reduced; error model: {model_out}"
          + (f"; table: {args.results_out}" if args.results_out is not None else ""))
    return 0


def _cmd_deck(args: argparse.Namespace) -> int:
    from .decks import render_standalone
    from .simulate.guard import deck_variables
    from .simulate.run import packing_of, setup_variables

    opts = merged(args)
    params = run_params(opts, float(opts["phi"]), float(opts["eps"]))
    if params.integration.dt_rate > 0:
        raise ValueError(f"dt_rate = {params.integration.dt_rate!r} is not supported by "
                         "'wetgran deck': ladder.lmp runs every rate with one time step; "
                         "run it with 'wetgran measure --dt-rate ...', or leave --dt-rate out")
    if params.ladder.adaptive:
        raise ValueError(f"block_error = {params.ladder.block_error!r} is not supported by "
                         "'wetgran deck': ladder.lmp runs a fixed strain per rate; run "
                         "adaptive rungs with 'wetgran measure', or leave the target out")
    data = packing_of(params).write_data(args.data)
    lad = params.ladder
    values = {**setup_variables(params, Path(data).resolve()),
              **deck_variables(guard_params(opts), params.model, params.integration.dt),
              "rate": lad.rates, "strain_per_rate": lad.strain_per_rate[0],
              "sample": lad.sample_every}
    print(f"# run id {params.run_id}: {json.dumps(params.to_dict())}")
    print(render_standalone(values))
    return 0


COMMANDS = {"measure": _cmd_measure, "sweep": _cmd_sweep, "report": _cmd_report,
            "deck": _cmd_deck, "export": _cmd_export, "calibrate": _cmd_calibrate}


@contextlib.contextmanager
def _one_line_warnings(command: str) -> Iterator[None]:
    """Show an :class:`~wetgran.orchestrate.executor.OversubscribedWarning` as one line
    ``wetgran <command>: warning: ...`` on stderr (other warnings as Python shows them)."""
    shown = warnings.showwarning
    if command not in ("measure", "sweep"):
        yield
        return
    from .orchestrate.executor import OversubscribedWarning

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, OversubscribedWarning):
            print(f"wetgran {command}: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, *args, **kwargs)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wetgran`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with _one_line_warnings(args.command):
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
