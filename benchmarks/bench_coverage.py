"""Coverage of the target mode off its calibration grid: are its error bars true?

At state points that are not calibration points of the shipped error model, spread over
phi in [0.70, 0.82] and eps in [0.01, 0.1], the target mode measures sigma_y to +-5 %
(``wetgran measure --target-error 0.05``, L = 20, seeds from 1; where the planner refuses
+-5 %, the refusal is recorded and the target is the floor it names, rounded up to the next
whole percent) and an independent long
reference measures the same point: Gear, dt 0.001, C 300, seven rates from 0.05 down to
0.0024 with strain 4 per rate (the calibration's long reference ladder), 8 seeds from
101 (no seed in common with the target run).  A point is **covered** when

    |sigma_target - sigma_ref| <= 2 sqrt(err_target^2 + err_ref^2)

with ``err_target`` the target mode's total error (statistics, extrapolation and the
systematic terms) and ``err_ref`` the reference's statistical error.  The reference is at
L = 20 as well: it tests the statistics, the extrapolation and the model term, not the
finite-size term.  The goal is a covered fraction of at least 90 %; the benchmark reports
it as measured.  A point where either measurement withholds sigma_y (the target run
finds shear bands, say) is not judged: its row says which withheld it and why.

Every measurement is one ``wetgran measure`` command (recorded with its result) into its
own results file under ``--runs`` (not in git): an interrupted benchmark resumes where it
stopped, finished runs are not redone.

    .venv/bin/python benchmarks/bench_coverage.py --runs coverage_runs --jobs 2 --part references
    .venv/bin/python benchmarks/bench_coverage.py --runs coverage_runs --jobs 2 --part targets
    .venv/bin/python benchmarks/bench_coverage.py --runs coverage_runs --part report

``--part all`` (the default) does the three in turn.  Writes
``benchmarks/results/bench_coverage.json`` (with the machine, the versions and the
commit) when every point has both results, or with the points so far and
``"complete": false``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import re
import shlex
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bench_pair import RESULTS as RESULTS_DIR
from bench_pair import machine

from wetgran.phase_data import write_json_atomic
from wetgran.results.schema import json_safe
from wetgran.versions import versions

POINTS: tuple[tuple[float, float], ...] = (
    (0.72, 0.1), (0.75, 0.05), (0.76, 0.03), (0.79, 0.01), (0.8, 0.02), (0.81, 0.07))
"""Off-grid state points (the calibration grid is phi 0.7, 0.74, 0.78, 0.8, 0.82 by eps
0.01, 0.05, 0.1)."""
TARGET = 0.05
LENGTH = 20.0
REFERENCE_RATES = "0.05,0.0302,0.0182,0.011,0.00663,0.004,0.0024"
REFERENCE_OPTIONS = ("--integrator", "gear", "--dt", "0.001", "--C", "300",
                     "--rates", REFERENCE_RATES, "--strain-per-rate", "4",
                     "--transient-strain", "1", "--sample-every", "200",
                     "--seeds", "8", "--first-seed", "101")
"""The long reference: Gear, dt 0.001, C 300, the calibration's long ladder, 8 seeds."""
COVERAGE_SIGMAS = 2.0
OUT = RESULTS_DIR / "bench_coverage.json"


def key(phi: float, eps: float) -> str:
    """``phi0.79_eps0.01``."""
    return f"phi{phi:g}_eps{eps:g}"


def command(kind: str, phi: float, eps: float, runs: Path, jobs: int,
            target: float = TARGET) -> list[str]:
    """The ``wetgran measure`` command of one measurement (``kind``: reference or target)."""
    options = (REFERENCE_OPTIONS if kind == "reference"
               else ("--target-error", f"{target:g}"))
    return ["wetgran", "measure", "--phi", f"{phi:g}", "--eps", f"{eps:g}",
            "--length", f"{LENGTH:g}", *options, "--jobs", str(jobs),
            "--out", str(runs / f"{kind}_{key(phi, eps)}.h5"), "--json", "--quiet"]


EXIT_TARGET_NOT_MET = 4
"""The exit code of ``wetgran measure`` whose target was not met (its JSON is printed)."""
REFUSED = re.compile(r"raise --target-error above ([0-9.]+)")
"""The floor a refused target names; the benchmark then asks for the next percent."""


def _run(argv: list[str]) -> dict[str, Any]:
    exe = Path(sys.executable).with_name("wetgran")
    proc = subprocess.run([str(exe), *argv[1:]], capture_output=True, text=True, check=False)
    record: dict[str, Any] = {"command": shlex.join(argv), "exit": proc.returncode}
    lines = proc.stdout.strip().splitlines()
    if proc.returncode in (0, EXIT_TARGET_NOT_MET) and lines:
        record["result"] = json.loads(lines[-1])  # a target not met is still a result
    else:
        record["error"] = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
    return record


MAX_RETRIES = 5
"""How often a refused target is raised to the floor its refusal names."""


def measure(kind: str, phi: float, eps: float, runs: Path, jobs: int) -> dict[str, Any]:
    """Run (or resume) one measurement; its JSON result, saved next to its results file.

    A target of +-5 % that the planner refuses is recorded as refused, and the target
    mode then runs at the floor it names, rounded up to the next whole percent, so that
    its error bars are tested at that point too; a floor that is refused again is raised
    in the same way, at most :data:`MAX_RETRIES` times, and every refusal is kept.
    """
    saved = runs / f"{kind}_{key(phi, eps)}.json"
    if saved.exists():
        done = dict(json.loads(saved.read_text()))
        if "result" in done or kind != "target" or not REFUSED.search(
                done.get("error", "")):
            return done
    record = _run(command(kind, phi, eps, runs, jobs))
    refusals: list[dict[str, Any]] = []
    target = TARGET
    while kind == "target" and len(refusals) < MAX_RETRIES:
        match = REFUSED.search(record.get("error", ""))
        if not match:
            break
        refusals.append({"target": target, "error": record["error"]})
        target = math.ceil(float(match.group(1)) * 100 + 1e-9) / 100
        record = _run(command(kind, phi, eps, runs, jobs, target=target))
    if refusals:
        record = {**record, "refused_at_target": refusals[0], "refusals": refusals,
                  "target": target}
    write_json_atomic(record, saved)
    return record


def _num(x: Any) -> float:
    return float(x) if isinstance(x, int | float) else math.nan


def _cpu(result: Mapping[str, Any]) -> float:
    runs = result.get("runs") or []
    total = sum(_num(r.get("cpu_seconds")) for r in runs if isinstance(r, Mapping))
    return total if runs else _num(result.get("cpu_seconds"))


def compare(phi: float, eps: float, ref: Mapping[str, Any],
            tgt: Mapping[str, Any]) -> dict[str, Any]:
    """One row: both results, their distance in units of the joint error, covered or not."""
    row: dict[str, Any] = {"key": key(phi, eps), "phi": phi, "eps": eps,
                           "target": tgt.get("target", TARGET),
                           "refused_at_target": tgt.get("refused_at_target"),
                           "reference_command": ref.get("command"),
                           "target_command": tgt.get("command")}
    if "result" not in ref or "result" not in tgt:
        row["error"] = ref.get("error") or tgt.get("error")
        return row
    r, t = ref["result"], tgt["result"]
    s_ref, e_ref = _num(r.get("sigma_y")), _num(r.get("sigma_y_err"))
    s_tgt = _num(t.get("sigma_y"))
    if not (math.isfinite(s_ref) and math.isfinite(s_tgt)):
        row.update({"withheld": "target" if not math.isfinite(s_tgt) else "reference",
                    "target_flags": list(t.get("flags", [])),
                    "reference_flags": list(r.get("flags", [])),
                    "banding": t.get("banding"),
                    "sigma_target_above_onset": t.get("sigma_y_above_onset")})
        return row
    e_tgt = _num(t.get("sigma_y_total_err", t.get("sigma_y_err")))
    joint = math.hypot(e_tgt, e_ref)
    distance = abs(s_tgt - s_ref) / joint if joint > 0 else math.nan
    # the part of the target's error this comparison can test: the reference is the same
    # contact model at the same box, so only statistics (+) extrapolation are seen
    e_seen = _num(t.get("sigma_y_stat_err", t.get("sigma_y_err")))
    joint_seen = math.hypot(e_seen, e_ref)
    seen = abs(s_tgt - s_ref) / joint_seen if joint_seen > 0 else math.nan
    target = t.get("target") or {}
    row.update({
        "sigma_ref": s_ref, "sigma_ref_err": e_ref,
        "sigma_target": s_tgt, "sigma_target_err": e_tgt,
        "target_rel_err": e_tgt / s_tgt if s_tgt > 0 else math.nan,
        "deviation": s_tgt / s_ref - 1 if s_ref > 0 else math.nan,
        "distance_sigmas": distance,
        "covered": bool(math.isfinite(distance) and distance <= COVERAGE_SIGMAS),
        "sigma_target_seen_err": e_seen,
        "distance_seen_sigmas": seen,
        "covered_seen": bool(math.isfinite(seen) and seen <= COVERAGE_SIGMAS),
        "target_flags": list(t.get("flags", [])),
        "target_split": target.get("split"),
        "target_cpu_seconds": _num(target.get("cpu_seconds", _cpu(t))),
        "reference_flags": list(r.get("flags", [])),
    })
    return row


def report(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The benchmark's record: rows, the covered fraction and where it ran."""
    judged = [r for r in rows if "covered" in r]
    covered = sum(1 for r in judged if r["covered"])
    seen = sum(1 for r in judged if r["covered_seen"])
    return {
        "benchmark": "coverage of the target mode off the calibration grid",
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine(), "versions": versions(),
        "target_error": TARGET, "length": LENGTH, "coverage_sigmas": COVERAGE_SIGMAS,
        "reference": shlex.join(REFERENCE_OPTIONS),
        "complete": len(rows) == len(POINTS),
        "points": len(POINTS), "judged": len(judged), "covered": covered,
        "withheld": [r["key"] for r in rows if "withheld" in r],
        "covered_fraction": covered / len(judged) if judged else None,
        "covered_seen": seen,
        "covered_seen_fraction": seen / len(judged) if judged else None,
        "rows": list(rows),
    }


def table(doc: Mapping[str, Any]) -> str:
    """The record as the Markdown table of the validation page."""
    def pct(x: Any) -> str:
        return f"{100 * x:+.1f} %" if isinstance(x, int | float) and math.isfinite(x) else "-"

    out = ["| phi | eps | target | sigma_ref | sigma_target | total error | deviation | "
           "distance | covered | stat (+) extr | distance | covered | target CPU s |",
           "|" + " --- |" * 13]
    for r in doc["rows"]:
        tgt = f"{100 * r['target']:g} %" + (" (5 % refused)" if r.get("refused_at_target")
                                            else "")
        if "withheld" in r:
            onset = (r.get("banding") or {}).get("onset_rate")
            out.append(f"| {r['phi']:g} | {r['eps']:g} | {tgt} | "
                       f"withheld by the {r['withheld']}: "
                       f"{', '.join(f for f in r[r['withheld'] + '_flags'] if ':' not in f)}"
                       + (f" (onset {onset:g})" if onset else "") + " | | | | | | | | | |")
            continue
        if "covered" not in r:
            out.append(f"| {r['phi']:g} | {r['eps']:g} | {tgt} | {r.get('error', '-')} "
                       "| | | | | | | | | |")
            continue
        out.append(
            f"| {r['phi']:g} | {r['eps']:g} | {tgt} | {r['sigma_ref']:.4f} +- "
            f"{r['sigma_ref_err']:.4f} | {r['sigma_target']:.4f} | "
            f"{r['sigma_target_err']:.4f} ({100 * r['target_rel_err']:.1f} %) | "
            f"{pct(r['deviation'])} | {r['distance_sigmas']:.2f} | "
            f"{'yes' if r['covered'] else 'no'} | {r['sigma_target_seen_err']:.4f} | "
            f"{r['distance_seen_sigmas']:.2f} | {'yes' if r['covered_seen'] else 'no'} | "
            f"{r['target_cpu_seconds']:.0f} |")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=Path("coverage_runs"),
                    help="folder of the results files (default coverage_runs)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel LAMMPS runs (default 2)")
    ap.add_argument("--part", choices=("references", "targets", "report", "all", "table"),
                    default="all", help="what to do ('table': print the Markdown table of "
                                        "the record --out)")
    ap.add_argument("--out", type=Path, default=OUT, help=f"record (default {OUT.name})")
    args = ap.parse_args(argv)
    if args.part == "table":
        print(table(json.loads(args.out.read_text())))
        return 0
    args.runs.mkdir(parents=True, exist_ok=True)
    for kind in ("reference", "target"):
        if args.part in (f"{kind}s", "all"):
            for phi, eps in POINTS:
                rec = measure(kind, phi, eps, args.runs, args.jobs)
                print(f"{kind} {key(phi, eps)}: exit {rec['exit']}", flush=True)
    if args.part in ("report", "all"):
        rows = []
        for phi, eps in POINTS:
            saved = [args.runs / f"{k}_{key(phi, eps)}.json" for k in ("reference", "target")]
            if all(p.exists() for p in saved):
                ref, tgt = (json.loads(p.read_text()) for p in saved)
                rows.append(compare(phi, eps, ref, tgt))
        doc = report(rows)
        write_json_atomic(json_safe(doc), args.out)
        print(f"covered {doc['covered']} of {doc['judged']} judged points "
              f"({len(POINTS)} in all) -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
