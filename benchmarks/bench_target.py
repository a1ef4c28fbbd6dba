"""Target benchmark: the target mode against the cheapest fixed preset of the same error.

For phi = 0.8, eps = 0.01 and phi = 0.7, eps = 0.05 (L = 20) and the targets
+-5 % and +-2 %, :func:`wetgran.measure_to_target` runs in a fresh results file
per case (``benchmarks/target_runs/<case>.h5``, not in git; rerunning resumes)
with the shipped error model.  Recorded: CPU seconds of the runs used, sigma_y,
its total error and split, seeds, rates, rounds, flags.  A target the planner
refuses (the model and finite-size terms alone reach it) is recorded as refused.

**The fixed preset.**  The quick preset with the default model (Verlet dt 0.001,
C 300, L 20), seeds 1..n for n = 1, 2, 4, 8: subsets of the 8-seed
``default_quick`` runs of the calibration (``--cal``, a copy of ``cal.h5``),
aggregated with :func:`wetgran.measure.aggregate`; cost = sum of the runs'
``cpu_time``.  A setting **reaches +-x** when

1. its error is at most ``x`` (relative), and
2. ``|sigma_y - sigma_long| <= sqrt((x sigma_long)^2 + err_long^2)``: it agrees with
   the independent long reference (``reflong``: Gear C 300, 7 rates down to
   0.0024, strain 4 per rate, 8 seeds) within the target widened by the
   reference's own error.

"Its error" is taken two ways, both recorded: ``stat`` = the error ``aggregate``
reports (statistics only, what a preset user sees) and ``budget`` = the target
mode's total for the same runs (statistics (+) extrapolation (+) the error model's
model term of the default model (+) finite size).  The speed-up is
``cost(cheapest reaching preset) / cpu_seconds(target run)``, for each, and for
``stat`` also among the presets of at least 3 seeds (``stat_3seeds``: with 1 or 2
seeds there is no bootstrap over seeds, and ``aggregate`` reports the fit's error).  When no
quick subset reaches +-x, the standard preset's cost per seed is *estimated* from
the error model (``cpu_per_atom_step x N x steps``) with the seeds its scatter
needs (``rel_sd`` scaled as ``1/sqrt(strain)``), and said to be estimated.

**Achieved error.**  Each target run's ``sigma_y / sigma_long - 1`` with its noise
``sqrt(stat^2 + (err_long/sigma_long)^2)``, against its reported total error.  The
long reference is at L = 20 too: the finite-size term is not tested by it.

With ``--systematics report`` (a separate row per target) the target bounds the
precision only (statistics (+) extrapolation) and the presets are judged by their
precision (``rel_precision``); with ``count`` by the whole budget.  The presets are the
first 1, 2, 3, 4 and 8 seeds.

    nice .venv/bin/python benchmarks/bench_target.py --cal /tmp/cal.h5 \
        --cal-extra benchmarks/calibration_runs.h5 --jobs 2 [--targets 0.05] \
        [--systematics count report] [--max-cpu-hours 0.3]
    .venv/bin/python benchmarks/bench_target.py --cal /tmp/cal.h5 --report   # no runs

Without ``cal.h5``: make the presets' runs with
``wetgran calibrate --only default_quick_0.8_0.01
default_quick_0.7_0.05 --out presets.h5`` (about 450 CPU s), give ``--cal presets.h5``
and take the long references from the calibration's table with ``--rows-from
benchmarks/results/bench_calibration.json`` (the record says so).  ``--max-cpu-hours`` is per
case: the planner caps the seeds to it and the run stops flagged when it is spent.

Writes ``benchmarks/results/bench_target.json`` (with the machine, versions and commit)
and its generated tables ``benchmarks/results/bench_target.md``; the curated page that
cites them is ``docs/validation/target_benchmark.md``, which a rerun does not touch.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bench_pair import RESULTS as RESULTS_DIR
from bench_pair import machine, portable_path

from wetgran.calibration.reduction import Runs, table_rows
from wetgran.calibration.studies import DEFAULT, LONG, QUICK, REFERENCE, Study
from wetgran.measure import StatePoint, aggregate
from wetgran.params import n_particles, preset
from wetgran.phase_data import write_json_atomic
from wetgran.results.schema import json_safe
from wetgran.storage import ResultsFile
from wetgran.target import (
    MIN_SEEDS,
    SYSTEMATICS,
    extrapolation_error,
    load_error_model,
    measure_to_target,
    plan,
)
from wetgran.versions import versions

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RUNS_DIR = HERE / "target_runs"
RESULTS = RESULTS_DIR / "bench_target.json"
DOC = RESULTS_DIR / "bench_target.md"
"""The generated tables (not a docs page: ``docs/validation/target_benchmark.md`` cites them)."""

POINTS = ((0.8, 0.01), (0.7, 0.05))
TARGETS = (0.05, 0.02)
LENGTH = 20.0
PRESET_SEEDS = (1, 2, 3, 4, 8)
GOAL = 3.0


def case_name(phi: float, eps: float, target: float, systematics: str = "count") -> str:
    """E.g. ``phi0.8_eps0.01_t0.05`` (``_report`` appended with ``--systematics report``)."""
    return f"phi{phi:g}_eps{eps:g}_t{target:g}" + ("" if systematics == "count" else
                                                    f"_{systematics}")


def _rel(x: float, ref: float) -> float | None:
    return x / ref if math.isfinite(x) and math.isfinite(ref) and ref > 0 else None


def run_target(phi: float, eps: float, target: float, jobs: int,
               systematics: str = "count", max_cpu_hours: float | None = None
               ) -> dict[str, Any]:
    """One target measurement in its own results file (resumes if stored).

    A case the planner refuses (the systematic terms alone reach the target, or
    ``max_cpu_hours`` affords fewer than 3 seeds) is recorded as refused, with its
    reason; otherwise the budget caps the seeds and the run stops flagged when spent.
    """
    out = RUNS_DIR / f"{case_name(phi, eps, target, systematics)}.h5"
    point = StatePoint(phi, eps, LENGTH)
    head = {"phi": phi, "eps": eps, "target": target, "systematics": systematics,
            "max_cpu_hours": max_cpu_hours}
    try:
        plan(point, target, jobs=jobs, systematics=systematics, max_cpu_hours=max_cpu_hours)
    except ValueError as exc:
        return {**head, "refused": str(exc)}
    out.parent.mkdir(parents=True, exist_ok=True)
    res = measure_to_target(point, out, target, jobs=jobs, systematics=systematics,
                            max_cpu_hours=max_cpu_hours)
    rec = res.record()
    m = res.measurement
    return {**head, "file": str(out.relative_to(ROOT)),
            "met": res.met, "sigma_y": res.sigma_y, "sigma_y_err": res.sigma_y_err,
            "rel_total": res.total, "rel_counted": res.counted, "stat_err": res.stat_err,
            "ladder_options": res.plan.to_dict()["ladder_options"],
            "split": rec["achieved"], "predicted": rec["predicted"],
            "settings": rec["settings"], "seeds": len(m.seeds),
            "rates": [float(r) for r in m.rates], "rounds": rec["rounds"],
            "cpu_seconds": res.cpu_seconds, "predicted_cost": rec["predicted_cost"],
            "flags": list(res.flags)}


def long_reference(phi: float, eps: float, cal: Runs,
                   table: Mapping[str, Mapping[str, Any]] | None = None,
                   table_path: str = "") -> dict[str, Any] | None:
    """The independent long reference at a point: from its runs when stored, else from
    the row of an earlier reduction (``table``, the rows of ``--rows-from``, said so);
    ``None`` when neither has it."""
    s = Study("reflong", phi, eps, REFERENCE, LONG, 8)
    runs = s.runs()
    if all(cal.has_run(p.run_id) for p in runs):
        m = aggregate(s.point, runs, cal)  # type: ignore[arg-type]
        return {"sigma_y": m.yield_stress.sigma_y, "sigma_y_err": m.yield_stress.sigma_y_err,
                "seeds": len(runs), "rates": list(LONG.rates),
                "strain_per_rate": LONG.strain_per_rate[0], "flags": list(m.flags)}
    row = (table or {}).get(s.name)
    if not row or row.get("sigma_y") is None:
        return None
    return {"sigma_y": row["sigma_y"], "sigma_y_err": row["sigma_y_err"],
            "seeds": row["seeds"], "rates": list(row["rates"]),
            "strain_per_rate": row["strain_per_rate"], "flags": list(row.get("flags", [])),
            "from_table": table_path or "table"}


def _terms(phi: float, eps: float) -> tuple[float, float]:
    """The error model's model term of the default model (with the reference's own
    distance from converged, as the target mode counts it) and the finite-size term."""
    em = load_error_model()
    contact = next((c for c in em.models if c.name == DEFAULT.name), None)
    model = em.model_term(contact, phi, eps, LENGTH) if contact else None
    model = em.with_reference(model, phi, eps, LENGTH) if model else None  # as planned
    finite = em.finite_size_term(phi, eps, LENGTH)
    return (model.value if model else math.nan), (finite.value if finite else math.nan)


def presets(phi: float, eps: float, cal: Runs) -> list[dict[str, Any]]:
    """The quick preset with the default model over the first n of the 8 stored seeds."""
    study = Study("default_quick", phi, eps, DEFAULT, QUICK, max(PRESET_SEEDS))
    runs = study.runs()
    if not all(cal.has_run(p.run_id) for p in runs):
        return []
    model, finite = _terms(phi, eps)
    rows = []
    for n in PRESET_SEEDS:
        sub = runs[:n]
        m = aggregate(study.point, sub, cal)  # type: ignore[arg-type]
        sy, err = m.yield_stress.sigma_y, m.yield_stress.sigma_y_err
        stat = _rel(err, sy)
        extra = extrapolation_error(m)
        budget = (math.sqrt(stat**2 + extra**2 + model**2 + finite**2)
                  if stat is not None else None)
        precision = math.hypot(stat, extra) if stat is not None else None
        cpu = sum(float(cal.read_run(p.run_id)["data"].get("cpu_time") or math.nan)
                  for p in sub)
        rows.append({"seeds": n, "sigma_y": sy, "sigma_y_err": err, "rel_stat": stat,
                     "rel_extrapolation": extra, "rel_model": model, "rel_finite_size": finite,
                     "rel_budget": budget, "rel_precision": precision, "cpu_seconds": cpu,
                     "flags": list(m.flags)})
    return rows


def reaches(sigma: float, rel_err: float | None, x: float, ref: Mapping[str, Any]) -> bool:
    """The rule of the module docstring: error <= x and agreement with the long reference."""
    if rel_err is None or not math.isfinite(rel_err) or not math.isfinite(sigma):
        return False
    sl, el = ref["sigma_y"], ref["sigma_y_err"]
    return rel_err <= x and abs(sigma - sl) <= math.hypot(x * sl, el)


def standard_estimate(phi: float, eps: float, x: float,
                      systematics: str = "count") -> dict[str, Any]:
    """Estimated cost of the standard preset (default model) reaching +-x: seeds from the
    seed scatter scaled as 1/sqrt(strain), CPU from the error model's cost per atom-step."""
    em = load_error_model()
    contact = next(c for c in em.models if c.name == DEFAULT.name)
    std = preset("standard")
    steps = sum(std.steps_at(r, DEFAULT.dt) for r in std.rates)
    per_seed = contact.cpu_per_atom_step * n_particles(phi, LENGTH) * steps
    rel_sd, how = em.seed_scatter_at(phi, eps, LENGTH, std.strain_per_rate[0])
    model, finite = _terms(phi, eps)
    room = x**2 - (model**2 + finite**2 if systematics == "count" else 0.0)
    seeds = max(3, math.ceil(rel_sd**2 / room)) if room > 0 else None
    return {"estimated": True, "cpu_seconds_per_seed": per_seed, "seeds": seeds,
            "cpu_seconds": per_seed * seeds if seeds else None,
            "rule": f"{how}; seeds = ceil(rel_sd^2 / (x^2 - model^2 - finite^2)) (report: "
                    "x^2 alone), at least 3; "
                    "CPU = cpu_per_atom_step x N x steps of the standard ladder at dt 0.001"}


def compare(case: Mapping[str, Any], fixed: Sequence[Mapping[str, Any]],
            ref: Mapping[str, Any] | None) -> dict[str, Any]:
    """Cheapest reaching preset, the speed-ups and the achieved error of one case."""
    x = case["target"]
    out: dict[str, Any] = {}
    if ref is None:
        return {"note": "long reference not stored yet"}
    sl, el = ref["sigma_y"], ref["sigma_y_err"]
    if "refused" not in case and math.isfinite(case.get("sigma_y") or math.nan):
        dev = case["sigma_y"] / sl - 1
        noise = math.hypot(case["stat_err"] / case["sigma_y"], el / sl)
        counted = case.get("rel_counted", case["rel_total"])
        out["achieved"] = {"deviation": dev, "noise": noise, "reported_total": case["rel_total"],
                           "within_reported": abs(dev) <= math.hypot(case["rel_total"], el / sl),
                           "reaches": reaches(case["sigma_y"], counted, x, ref)}
    # presets are judged by the rule of the case: the budget (all four terms) with
    # --systematics count, the precision (statistics (+) extrapolation) with report
    judged = "budget" if case.get("systematics", "count") == "count" else "precision"
    for kind in ("stat", judged, "stat_3seeds"):
        rel = f"rel_{kind.split('_')[0]}"
        ok = [r for r in fixed if reaches(r["sigma_y"], r[rel], x, ref)
              and (kind != "stat_3seeds" or r["seeds"] >= MIN_SEEDS)]
        best = min(ok, key=lambda r: r["cpu_seconds"]) if ok else None
        entry: dict[str, Any] = {"cheapest": best and {"seeds": best["seeds"],
                                                       "cpu_seconds": best["cpu_seconds"]}}
        if best is None:
            entry["standard_estimate"] = standard_estimate(case["phi"], case["eps"], x,
                                                           case.get("systematics", "count"))
        cost = best["cpu_seconds"] if best else entry["standard_estimate"]["cpu_seconds"]
        if cost and case.get("cpu_seconds") and case.get("met"):
            entry["speedup"] = cost / case["cpu_seconds"]
            entry["speedup_estimated"] = best is None
        out[kind] = entry
    return out


def _num(x: Any) -> str:
    return f"{x:.4f}" if isinstance(x, int | float) and math.isfinite(x) else "-"


def _pct(x: Any, digits: int = 2) -> str:
    return f"{100 * x:.{digits}f} %" if isinstance(x, int | float) and math.isfinite(x) else "-"


def markdown(doc: Mapping[str, Any]) -> str:
    """The tables of ``results/bench_target.md`` from the results."""
    lines = ["# Target mode against the fixed presets", "",
             f"Generated by `benchmarks/bench_target.py` ({doc['date']}; do not edit; the "
             "curated page is `docs/validation/target_benchmark.md`); numbers in "
             "`benchmarks/results/bench_target.json`; error model: "
             "`workflow/wetgran/data/error_model.json` (regenerated by "
             "`benchmarks/bench_calibration.py`).  Command:", "",
             f"    {doc['command']}", "",
             "Rules (module docstring of `bench_target.py`): a setting *reaches* +-x when its "
             "relative error is <= x and `|sigma_y - sigma_long| <= sqrt((x sigma_long)^2 + "
             "err_long^2)` against the independent long reference (Gear C 300, L 20, rates "
             "0.05 ... 0.0024, strain 4, 8 seeds).  For the presets the error is taken two "
             "ways: `stat` = the error `aggregate` reports (statistics only), `budget` = the "
             "target mode's total for the same runs (statistics, extrapolation, the error "
             "model's model and finite-size terms).  Preset = quick ladder, Verlet dt 0.001 "
             "C 300, L 20, the first n of the calibration's 8 `default_quick` seeds; cost = "
             "their `cpu_time`.  The long reference is at L 20: the finite-size term is not "
             "checked by it.", ""]
    for key, point in doc["points"].items():
        ref = point["long_reference"]
        lines += [f"## {key}", ""]
        lines.append("Long reference: " + (f"sigma_y = {ref['sigma_y']:.4f} +- "
                                           f"{ref['sigma_y_err']:.4f}" if ref else
                                           "not stored yet"))
        lines += ["", "| preset seeds | sigma_y | stat | precision (stat (+) extr) | budget | "
                  "CPU s | flags |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in point["presets"]:
            lines.append(f"| {r['seeds']} | {r['sigma_y']:.4f} +- {r['sigma_y_err']:.4f} | "
                         f"{_pct(r['rel_stat'])} | {_pct(r.get('rel_precision'))} | "
                         f"{_pct(r['rel_budget'])} | "
                         f"{r['cpu_seconds']:.0f} | {', '.join(r['flags'][:2])} |")
        lines += ["", "| target (systematics) | result | sigma_y | counted: total (stat, extr, "
                  "model, L) or precision (stat, extr) | seeds, strain per rung | "
                  "rates | rounds | CPU s | vs long ref | cheapest preset (stat / stat, "
                  ">= 3 seeds / same rule: budget or precision) | speed-up (same order) |",
                  "| --- |" + " --- |" * 10]
        for c in point["cases"]:
            cmp_ = c.get("compare", {})

            def cheap(kind: str, cmp_: Mapping[str, Any] = cmp_) -> str:
                e = cmp_.get(kind, {})
                if e.get("cheapest"):
                    return f"{e['cheapest']['seeds']} seed(s), {e['cheapest']['cpu_seconds']:.0f} s"
                est = e.get("standard_estimate")
                if est and est.get("cpu_seconds"):
                    return f"none; standard ~{est['cpu_seconds']:.0f} s (estimated)"
                return "none"

            def speed(kind: str, cmp_: Mapping[str, Any] = cmp_) -> str:
                e = cmp_.get(kind, {})
                if "speedup" not in e:
                    return "-"
                return f"{e['speedup']:.1f}x" + (" (est.)" if e["speedup_estimated"] else "")

            mode = c.get("systematics", "count")
            rule = "budget" if mode == "count" else "precision"
            label = f"{_pct(c['target'], 0)} ({mode})"
            if "refused" in c:
                lines.append(f"| {label} | refused: {c['refused']} |"
                             + " |" * 7 + f" {cheap('stat')} / {cheap('stat_3seeds')} / "
                             f"{cheap(rule)} | - |")
                continue
            sp, ach = c["split"], cmp_.get("achieved", {})
            terms = (f"{_pct(c['rel_total'])} ({_pct(sp['statistics']['value'])}, "
                     f"{_pct(sp['extrapolation']['value'])}, {_pct(sp['model']['value'])}, "
                     f"{_pct(sp['finite_size']['value'])})" if mode == "count" else
                     f"{_pct(c.get('rel_counted'))} ({_pct(sp['statistics']['value'])}, "
                     f"{_pct(sp['extrapolation']['value'])}); model {_pct(sp['model']['value'])}"
                     f", L {_pct(sp['finite_size']['value'])} reported")
            strain = c["settings"]["strain_per_rate"][0]
            how = ("adaptive from " if c["settings"].get("block_error") else "fixed ") + \
                f"{strain:g}"
            lines.append(
                f"| {label} | {'met' if c['met'] else 'not met'} | "
                f"{_num(c['sigma_y'])} | {terms} | {c['seeds']}, {how} | {len(c['rates'])} | "
                f"{len(c['rounds'])} | {c['cpu_seconds']:.0f} | "
                f"{_pct(ach.get('deviation'))} +- {_pct(ach.get('noise'))} | "
                f"{cheap('stat')} / {cheap('stat_3seeds')} / {cheap(rule)} | "
                f"{speed('stat')} / {speed('stat_3seeds')} / {speed(rule)} |")
        lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cal", type=Path, required=True,
                    help="the calibration's results file (a copy of cal.h5): presets and "
                    "long references")
    ap.add_argument("--cal-extra", type=Path, nargs="*", default=(),
                    help="more results files to read calibration runs from")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--targets", type=float, nargs="*", default=TARGETS)
    ap.add_argument("--systematics", nargs="*", choices=SYSTEMATICS, default=SYSTEMATICS,
                    help="the target mode's --systematics of the cases to run: count (the "
                    "target bounds all four terms; presets judged by the same budget) and/or "
                    "report (precision only: statistics (+) extrapolation; presets judged by "
                    "their precision); separate rows")
    ap.add_argument("--rows-from", type=Path, default=None,
                    help="table of an earlier calibration reduction (e.g. "
                    "benchmarks/results/bench_calibration.json): the long references are "
                    "taken from it when their runs are in no --cal file")
    ap.add_argument("--max-cpu-hours", type=float, default=None,
                    help="CPU budget per case: it caps the seeds (a case it affords fewer than "
                    "3 seeds is recorded as refused) and a run that spends it stops flagged "
                    "(default: no limit)")
    ap.add_argument("--report", action="store_true",
                    help="run nothing: rebuild the JSON and the page from stored results")
    args = ap.parse_args(argv)
    if not args.cal.exists():
        print(f"bench_target: --cal {args.cal} does not exist: give a copy of the "
              "calibration's cal.h5", file=sys.stderr)
        return 2
    if args.rows_from is not None and not args.rows_from.is_file():
        print(f"bench_target: --rows-from {args.rows_from} is not a file: give the table of "
              "an earlier calibration reduction", file=sys.stderr)
        return 2
    if args.max_cpu_hours is not None and not args.max_cpu_hours > 0:
        print(f"bench_target: --max-cpu-hours {args.max_cpu_hours:g} is not above 0: give a "
              "positive budget or leave it out", file=sys.stderr)
        return 2
    cal = Runs([ResultsFile(p) for p in (args.cal, *args.cal_extra)])
    table = table_rows(args.rows_from)
    old = json.loads(RESULTS.read_text()) if RESULTS.exists() else {"points": {}}
    doc: dict[str, Any] = {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": "nice .venv/bin/python benchmarks/bench_target.py --cal <presets file> "
                   f"--jobs {args.jobs} --systematics {' '.join(args.systematics)}"
                   + (f" --rows-from {portable_path(args.rows_from)}"
                      if args.rows_from else "")
                   + (f" --max-cpu-hours {args.max_cpu_hours:g}"
                      if args.max_cpu_hours is not None else ""),
        "versions": versions(), "machine": machine(),
        "error_model_source": load_error_model().source, "goal_speedup": GOAL,
        "points": {}}
    for phi, eps in POINTS:
        key = f"phi {phi:g}, eps {eps:g}, L {LENGTH:g}"
        fixed = presets(phi, eps, cal)
        ref = long_reference(phi, eps, cal, table,
                             portable_path(args.rows_from) if args.rows_from else "")
        cases = []
        stored = {(c["target"], c.get("systematics", "count")): c
                  for c in old["points"].get(key, {}).get("cases", [])}
        for mode, x in ((m, x) for m in SYSTEMATICS for x in TARGETS):
            if x in args.targets and mode in args.systematics and not args.report:
                print(f"{case_name(phi, eps, x, mode)} ...", file=sys.stderr, flush=True)
                case = run_target(phi, eps, x, args.jobs, mode, args.max_cpu_hours)
            elif (x, mode) in stored:
                case = {k: v for k, v in stored[(x, mode)].items() if k != "compare"}
            else:
                continue
            case["compare"] = compare(case, fixed, ref)
            cases.append(case)
        doc["points"][key] = {"presets": fixed, "long_reference": ref, "cases": cases}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(json_safe(doc), RESULTS)
    text = markdown(doc)
    DOC.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
