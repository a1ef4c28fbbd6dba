"""Run guards: their margins at the default time step, where they trip, what they cost.

Three measurements on phi = 0.8, eps = 0.01, L = 20 (N = 396), seed 1, the
default model (n = 1/2, C = 300):

* margins: the quick preset's six rates (0.05 -> 0.004) at a strain of 0.5
  each, default dt = 0.001, every check recorded (``guard_trace =
  guard_every``): the largest overlap and the largest |energy drift| per
  rate, against their bounds;
* trip: the first rate (0.05, strain 0.5) at dt = 0.001 ... 0.05: which
  guard stops the run and at which step;
* cost: the first rate (strain 2, 40000 steps) at dt = 0.001 with the
  default guards, with the shear stress sampled every 0.01 tau instead of
  0.1 tau, and with checks and samples every 10^6 tau (none); CPU time of
  this process (the cores are shared), best of ``REPEATS`` interleaved
  runs; the ratios to "none" are the guards' overhead.

    .venv/bin/python benchmarks/bench_guard.py

Prints the results and writes benchmarks/results/bench_guard.json
(with the machine, versions and commit of the run).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.analyse.ladder import rung_converged
from wetgran.params import GuardParams, IntegrationParams, LadderParams, RunParams, SystemParams
from wetgran.params import preset as ladder_preset
from wetgran.simulate.guard import overlap_bound
from wetgran.simulate.run import run_ladder

REPEATS = 5
SYSTEM = SystemParams(phi=0.8, length=20.0, seed=1)
FIRST_RATE = LadderParams(rates=(0.05,), strain_per_rate=0.5, sample_every=100,
                          transient_strain=0.1)


def margins() -> list[dict[str, float]]:
    quick = ladder_preset("quick")
    ladder = replace(quick, strain_per_rate=0.5, transient_strain=0.1)
    params = RunParams(system=SYSTEM, ladder=ladder)
    guard = GuardParams(guard_trace=GuardParams().guard_every)
    run = run_ladder(params, guard=guard, rung_done=rung_converged)
    bound = overlap_bound(guard, params.model)
    rows = []
    for rs in run.series:
        g = rs.guard
        rows.append({"rate": rs.rate, "max_overlap_sc": float(g["max_overlap"].max()),
                     "overlap_bound_sc": bound,
                     "max_abs_drift": float(np.abs(g["drift"]).max()),
                     "final_drift": float(g["drift"][-1]), "drift_bound": guard.guard_drift})
    if run.failure is not None:
        rows.append({"failure": run.failure.flag})
    return rows


def trip() -> list[dict[str, object]]:
    rows = []
    for dt in (1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2):
        params = RunParams(system=SYSTEM, integration=IntegrationParams(dt=dt),
                           ladder=FIRST_RATE)
        run = run_ladder(params, rung_done=rung_converged)
        steps = FIRST_RATE.steps_at(0.05, dt)
        g = run.series[-1].guard
        rows.append({"dt": dt, "steps": steps,
                     "failure": run.failure.flag if run.failure else None,
                     "max_overlap_sc": float(g["max_overlap"].max()),
                     "max_abs_drift": float(np.abs(g["drift"]).max())})
    return rows


def cost() -> dict[str, float]:
    params = RunParams(system=SYSTEM, ladder=replace(FIRST_RATE, strain_per_rate=2.0))
    guards = {"default": GuardParams(), "sample_0.01": GuardParams(guard_sample=0.01),
              "none": GuardParams(guard_sample=1e6, guard_every=1e6, guard_trace=1e6)}
    times: dict[str, list[float]] = {name: [] for name in guards}
    for _ in range(REPEATS):
        for name, guard in guards.items():
            start = time.process_time()
            run = run_ladder(params, guard=guard, rung_done=rung_converged)
            times[name].append(time.process_time() - start)
            assert run.failure is None
    best = {name: min(t) for name, t in times.items()}
    return {**{f"{k}_cpu_s": v for k, v in best.items()},
            **{f"{k}_ratio": best[k] / best["none"] for k in guards if k != "none"}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "bench_guard.json",
                    help="JSON output (default benchmarks/results/bench_guard.json)")
    args = ap.parse_args()
    info = machine()
    results = {"margins": margins(), "trip": trip(), "cost": cost()}
    print(json.dumps(results, indent=1))
    write_result(args.out, {"command": command_line(), "machine": info, **results})


if __name__ == "__main__":
    main()
