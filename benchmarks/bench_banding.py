"""Calibration of the shear-banding test: false positives on homogeneous flows, detection
of clear bands.

Real runs of the quick ladder with per-frame velocity profiles (``--dump-frames 20``):

- a homogeneous flow: the dense point phi = 0.80, eps = 0.01 at every rate (16 seeds
  at L = 6 and 10, 12 at L = 20, 6 at L = 40);
- in large boxes, the dense points phi = 0.80 and 0.82 at eps = 0.01 of the reference
  model (Gear, C = 300, dt = 0.001; 3 seeds at L = 40 and 80, 2 MPI ranks per run at
  L = 80): the runs of the error model's finite-size study;
- the two fastest rates (0.05 and 0.0302 /tau) of phi = 0.62, eps = 0.05 (4 seeds,
  L = 10), where the flow was expected to be fluid and homogeneous (reported apart);
- clear bands: phi = 0.45 and 0.50 at eps = 0.05 (blocks moving as solids; 4 seeds
  at L = 10, 2 at L = 20).

Each case is one ``wetgran measure`` into its own results file below ``--work``; a case
whose runs are stored is not rerun (the script resumes).  Then every run is tested at
every rate (:func:`wetgran.analyse.banding.profile_test`) and every point by the
binomial rule (:func:`wetgran.analyse.banding.point_banding`), and counted:

- per seed and rate: the fraction of tests with ``p < alpha`` (false positives on the
  homogeneous case, detections on the banded ones), with its binomial error;
- per point: whether the point bands at some rate, and for the homogeneous case the
  fraction of points of 4 and 12 seeds, drawn from its seeds, that band.

    python benchmarks/bench_banding.py [--length 10] [--cases dense,fast62,band45,band50]
        [--work benchmarks/work] [--jobs 2] [--analyse-only]

Writes benchmarks/results/bench_banding.json (one entry per length: a run at L = 20
keeps the L = 10 entry; give all of a length's cases in one run) with the command,
machine and versions, and its summary into the package data
workflow/wetgran/data/banding_calibration.json
(:func:`wetgran.analyse.banding_calibration.calibration_summary`), which the
phase-diagram export carries as its ``banding_detector`` record.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from bench_pair import RESULTS, ROOT, command_line, machine, write_result

from wetgran.analyse.banding import (
    ALPHA,
    AMPLITUDE_SCALE,
    NULL_RATE,
    POINT_ALPHA,
    STATISTIC,
    critical_count,
    point_banding,
    rate_level,
    seed_tests,
)
from wetgran.analyse.banding_calibration import CALIBRATION_RESOURCE, calibration_summary
from wetgran.params import RunParams
from wetgran.storage import ResultsFile

REFERENCE = ("--integrator", "gear", "--C", "300", "--dt", "0.001")
"""The reference model's settings (those of the error model's calibration studies)."""
CASES: dict[str, dict[str, Any]] = {
    "dense": {"phi": 0.80, "eps": 0.01, "seeds": 16, "kind": "homogeneous", "rates": None},
    "ref80": {"phi": 0.80, "eps": 0.01, "seeds": 3, "kind": "homogeneous", "rates": None,
              "model": REFERENCE},
    "ref82": {"phi": 0.82, "eps": 0.01, "seeds": 3, "kind": "homogeneous", "rates": None,
              "model": REFERENCE},
    "fast62": {"phi": 0.62, "eps": 0.05, "seeds": 4, "kind": "fast",
               "rates": "0.05,0.0302"},
    "band45": {"phi": 0.45, "eps": 0.05, "seeds": 4, "kind": "banded", "rates": None},
    "band50": {"phi": 0.50, "eps": 0.05, "seeds": 4, "kind": "banded", "rates": None},
}
"""The calibration cases at L = 10 (seeds 1..N); above it :data:`SEEDS_LARGE`.  The
``ref`` cases are the dense points of the reference model at L = 40 and 80: the runs of
the finite-size calibration study (``wetgran calibrate``), which a copy of its results
file serves (a case reads only the runs of its own point and length)."""
SEEDS_LARGE = {20.0: {"dense": 12, "band45": 2, "band50": 2},
               40.0: {"dense": 6, "ref80": 3, "ref82": 3},
               80.0: {"ref80": 3, "ref82": 3}}
"""Seeds per case above L = 10 (the other cases are not run there)."""
RANKS_LARGE = {80.0: 2}
"""MPI ranks per run where one rank is too slow (``--ranks-per-run``; one run at a time)."""
RESAMPLED = (4, 12)
"""Seeds of the points resampled from the seeds of a homogeneous case."""


def wetgran_cli() -> str:
    """The ``wetgran`` command next to this interpreter."""
    return str(Path(sys.executable).with_name("wetgran"))


def case_command(name: str, length: float, out: Path, jobs: int) -> list[str]:
    """The ``wetgran measure`` command of one case."""
    case = CASES[name]
    if length <= 10:
        seeds = case["seeds"]
    else:
        by_case = SEEDS_LARGE.get(float(length), {})
        if name not in by_case:
            known = ", ".join(f"{c} at L {L:g}" for L, cs in SEEDS_LARGE.items() for c in cs)
            raise SystemExit(f"bench_banding: case {name} is not run at L = {length:g} "
                             f"(above L = 10: {known}); choose another --cases")
        seeds = by_case[name]
    ranks = RANKS_LARGE.get(float(length), 1)
    cmd = [wetgran_cli(), "measure", "--phi", f"{case['phi']:g}", "--eps", f"{case['eps']:g}",
           "--length", f"{length:g}", *case.get("model", ()), "--seeds", str(seeds),
           "--preset", "quick", "--dump-frames", "20"]
    if ranks > 1:
        cmd += ["--ranks-per-run", str(ranks)]
    cmd += ["--jobs", str(jobs if ranks == 1 else 1), "--out", str(out), "--quiet"]
    if case["rates"]:
        cmd += ["--rates", case["rates"]]
    return cmd


def binomial_error(k: int, n: int) -> float:
    """Standard error of the fraction ``k / n``."""
    if n == 0:
        return math.nan
    f = k / n
    return math.sqrt(max(f * (1 - f), 1.0 / n) / n)


def resampled_points(seed_banded: np.ndarray, n: int, rng: np.random.Generator,
                     draws: int = 2000) -> dict[str, Any]:
    """Points of ``n`` seeds drawn (without replacement) from the seeds of a case: the
    fraction that band at some rate by the rule (:data:`NULL_RATE`, :data:`POINT_ALPHA`)."""
    seeds, n_rates = seed_banded.shape
    if seeds < n:
        return {"seeds": n, "draws": 0}
    level = rate_level(POINT_ALPHA, n_rates)
    critical = critical_count(n, NULL_RATE, level)
    banded = 0
    for _ in range(draws):
        rows = seed_banded[rng.choice(seeds, size=n, replace=False)]
        banded += critical is not None and bool(np.any(rows.sum(axis=0) >= critical))
    return {"seeds": n, "draws": draws, "critical_count": critical,
            "fraction_banded": banded / draws}


def analyse_case(path: Path, kind: str, phi: float, eps: float,
                 length: float) -> dict[str, Any]:
    """The per-seed-rate and per-point verdicts of the runs of the point ``(phi, eps)``
    at ``length`` stored in ``path``."""
    rf = ResultsFile(path)
    meta = rf.run_metadata()
    runs = sorted((p for p in (RunParams.from_dict(m["params"]) for m in meta.values())
                   if math.isclose(p.system.phi, phi) and math.isclose(p.model.eps, eps)
                   and math.isclose(p.system.length, length)),
                  key=lambda p: p.system.seed)
    if not runs:
        return {"runs": 0}
    stored = [rf.read_run(p.run_id)["data"] for p in runs]
    stored = [s for s in stored if s.get("status") != "failed"]
    if not stored:
        return {"runs": 0}
    rates = [float(r) for r in runs[0].ladder.rates]
    tests = [seed_tests(s, rates, runs[0].ladder.transient_strain) or [None] * len(rates)
             for s in stored]
    banding = point_banding(rates, [p.system.seed for p in runs][:len(stored)], stored,
                            runs[0].ladder.transient_strain)
    decided = [[t for t in per_seed if t is not None and t.decided] for per_seed in tests]
    flat = [t for per_seed in decided for t in per_seed]
    k = sum(t.banded for t in flat)
    per_rate = []
    for j, rate in enumerate(rates):
        col = [per_seed[j] for per_seed in tests if per_seed[j] is not None]
        per_rate.append({
            "rate": rate, "seeds": len(col), "seeds_banded": sum(t.banded for t in col),
            "critical_count": banding.critical[j],
            "p_values": [t.p_value for t in col],
            "reduced_chi2": [t.reduced for t in col],
            "amplitude": [t.amplitude for t in col], "floor": [t.floor for t in col],
            "old_rule_banded": [bool(s["profile"][key]["banded"]) for s in stored
                                for key in sorted(s["profile"])[j:j + 1]]})
    rng = np.random.default_rng(1)
    resampled = [resampled_points(banding.seed_banded, n, rng) for n in RESAMPLED]
    return {"kind": kind, "runs": len(stored), "seed_rate_tests": len(flat),
            "resampled_points": resampled if kind == "homogeneous" else [],
            "seed_rate_banded": k, "fraction": k / len(flat) if flat else math.nan,
            "fraction_err": binomial_error(k, len(flat)),
            "point_bands": banding.banded, "onset_rate": banding.onset_rate,
            "old_rule_point_banded": any(r for row in per_rate for r in row["old_rule_banded"]),
            "per_rate": per_rate,
            "cpu_seconds": sum(float(s.get("cpu_time", math.nan)) for s in stored)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--length", type=float, default=10.0)
    parser.add_argument("--cases", default=",".join(CASES),
                        help=f"comma-separated, of {', '.join(CASES)}")
    parser.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "work",
                        help="directory of the results files (default benchmarks/work)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--analyse-only", action="store_true",
                        help="only analyse the runs already stored")
    parser.add_argument("--out", type=Path, default=RESULTS / "bench_banding.json")
    args = parser.parse_args()
    names = [c for c in args.cases.split(",") if c]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        parser.error(f"--cases: unknown case(s) {', '.join(unknown)}; known: "
                     f"{', '.join(CASES)}")
    args.work.mkdir(parents=True, exist_ok=True)
    cases: dict[str, Any] = {}
    for name in names:
        path = args.work / f"bench_banding_{name}_L{args.length:g}.h5"
        cmd = case_command(name, args.length, path, args.jobs)
        if not args.analyse_only:
            print("#", " ".join(Path(c).name if i == 0 else c for i, c in enumerate(cmd)),
                  flush=True)
            subprocess.run(cmd, check=True)
        if not path.exists():
            continue
        case = CASES[name]
        res = analyse_case(path, case["kind"], case["phi"], case["eps"], args.length)
        if not res["runs"]:
            continue
        res["command"] = " ".join(["wetgran", *cmd[1:]]).replace(str(path), path.name)
        cases[name] = res
        print(f"{name:8s} L={args.length:g} {res['kind']:12s} seed-rate banded "
              f"{res['seed_rate_banded']}/{res['seed_rate_tests']} "
              f"({res['fraction']:.3f} +- {res['fraction_err']:.3f}); point bands: "
              f"{res['point_bands']} (onset {res['onset_rate']}); old rule: "
              f"{res['old_rule_point_banded']}", flush=True)
    homog = [c for c in cases.values() if c.get("kind") == "homogeneous"]
    fast = [c for c in cases.values() if c.get("kind") == "fast"]
    banded = [c for c in cases.values() if c.get("kind") == "banded"]

    def pooled(group: list[dict[str, Any]]) -> dict[str, Any]:
        k = sum(c["seed_rate_banded"] for c in group)
        n = sum(c["seed_rate_tests"] for c in group)
        return {"banded": k, "tests": n, "fraction": k / n if n else math.nan,
                "fraction_err": binomial_error(k, n),
                "points_banded": sum(bool(c["point_bands"]) for c in group),
                "points": len(group)}

    entry = {"command": command_line(), "machine": machine(), "statistic": STATISTIC,
             "alpha": ALPHA, "amplitude_scale": AMPLITUDE_SCALE, "null_rate": NULL_RATE,
             "point_alpha": POINT_ALPHA,
             "false_positive": pooled(homog), "fast_rates": pooled(fast),
             "detection": pooled(banded), "cases": cases}
    doc: dict[str, Any] = {}
    if args.out.exists():
        doc = json.loads(args.out.read_text())
    doc.setdefault("lengths", {})[f"L{args.length:g}"] = entry
    write_result(args.out, doc)
    if args.out == RESULTS / "bench_banding.json":  # the package's copy of the summary
        package = ROOT / "workflow" / "wetgran" / "data" / CALIBRATION_RESOURCE
        package.write_text(json.dumps(calibration_summary(doc), indent=1, allow_nan=False)
                           + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
