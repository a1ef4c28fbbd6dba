"""Cost per step of ``fix nve/gear`` against ``fix nve`` (velocity Verlet).

The same sheared 2D bidisperse packing at phi = 0.8 with bridges as
``bench_pair.py`` (its packing, pre-shear, deck and log parsing are reused):
``pair_style hertz/capillary exponent 1.5``, C = ``bench_pair.HARDNESS`` (1e4; the
stored ``results/bench_gear.json`` was measured with C = 1000, as its settings say),
Fc = 1, eps = 0.01,
``neighbor 0.3 bin``, ``neigh_modify every 1 delay 0 check yes``, Lees-Edwards
shear at rate 0.01 with ``fix deform ... remap v flip yes``, ``fix enforce2d``,
dt = 0.002.  Only the time-integration fix differs.  Every measurement is a
fresh ``lmp`` process on one rank; repeats alternate between the two
integrators and the medians are compared.  Reported per size:

* the time per step of each integrator and their ratio (gear / nve) from
  LAMMPS's ``Loop time``, also multiplied by LAMMPS's ``% CPU use`` (CPU
  time per step, less sensitive to other work on the machine);
* the ``Modify`` section of LAMMPS's timing breakdown (all fixes: the
  integrator, ``fix deform``, ``fix enforce2d``) per step, whose difference
  is the extra cost of the predictor-corrector.

Run from the project root (about 20 s on a quiet machine; ``--quick``: a few seconds)::

    .venv/bin/python benchmarks/bench_gear.py [--quick] [--repeats 3]

No assertions: it prints a table and writes ``benchmarks/results/bench_gear.json``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from bench_pair import (
    DT,
    PHI,
    RATE,
    RESULTS,
    SKIN,
    STYLES,
    Measurement,
    Size,
    bench_deck,
    command_line,
    machine,
    measure,
    median,
    prepare,
    write_result,
)

INTEGRATORS = ("nve", "nve/gear")
"""The reference (velocity Verlet) first."""

STYLE = "hertz/capillary"

FULL = (Size(20.0, 1000, 20000, 0.5), Size(80.0, 200, 2000, 0.2))
QUICK = (Size(20.0, 500, 4000, 0.2),)


def per_step(ms: list[Measurement], min_cpu_share: float) -> dict[str, Any]:
    """Median seconds per step (whole run and Modify section) of the uncontended runs."""
    good = [m for m in ms if m.cpu_share >= min_cpu_share]
    use = good or ms
    return {
        "atoms": use[0].atoms, "steps": use[0].steps,
        "step_s": median([m.loop_time / m.steps for m in use]),
        "cpu_step_s": median([m.loop_time * m.cpu_share / m.steps for m in use]),
        "modify_step_s": median([m.sections.get("Modify", 0.0) / m.steps for m in use]),
        "pair_step_s": median([m.sections.get("Pair", 0.0) / m.steps for m in use]),
        "cpu_share": median([m.cpu_share for m in use]),
        "runs_used": len(use), "contended": not good,
        "runs": [asdict(m) for m in ms],
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one small system, short runs")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per integrator")
    parser.add_argument("--min-cpu-share", type=float, default=0.9,
                        help="a run that got less of the CPU is repeated once (default 0.9)")
    parser.add_argument("--out", type=Path, default=RESULTS / "bench_gear.json",
                        help="JSON output (default benchmarks/results/bench_gear.json)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    start = time.perf_counter()
    info = machine()
    print(f"# {info['cpu_model']}, nproc {info['nproc']}, LAMMPS {info['lammps']}, "
          f"load average {info['loadavg_start'][0]:.2f}", flush=True)
    table: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="wetgran-bench-gear-") as tmp:
        workdir = Path(tmp)
        for size in sizes:
            sheared, _ = prepare(size, workdir)
            runs: dict[str, list[Measurement]] = {name: [] for name in INTEGRATORS}
            for rep in range(args.repeats):
                for name in INTEGRATORS:
                    label = f"L{size.length:g}_{name.replace('/', '_')}_{rep}"
                    runs[name] += measure(bench_deck(sheared, STYLE, size, integrator=name),
                                          workdir, label, 1, STYLE, args.min_cpu_share, 1)
            row = {name: per_step(ms, args.min_cpu_share) for name, ms in runs.items()}
            ref, gear = row["nve"], row["nve/gear"]
            row["ratio_step"] = gear["step_s"] / ref["step_s"]
            row["ratio_cpu_step"] = gear["cpu_step_s"] / ref["cpu_step_s"]
            row["extra_modify_step_s"] = gear["modify_step_s"] - ref["modify_step_s"]
            table[f"L={size.length:g}"] = row

    print(f"\n{'size':<7} {'N':>6} {'integrator':<10} {'us/step':>9} {'CPU us/step':>12} "
          f"{'Modify us/step':>15} {'Pair us/step':>13} {'CPU':>5}")
    for key, row in table.items():
        for name in INTEGRATORS:
            s = row[name]
            print(f"{key:<7} {s['atoms']:>6} {name:<10} {1e6 * s['step_s']:>9.2f} "
                  f"{1e6 * s['cpu_step_s']:>12.2f} "
                  f"{1e6 * s['modify_step_s']:>15.2f} {1e6 * s['pair_step_s']:>13.2f} "
                  f"{s['cpu_share']:>5.2f}{'  (contended)' if s['contended'] else ''}")
        print(f"{key:<7} nve/gear / nve per step: {row['ratio_step']:.3f} (wall), "
              f"{row['ratio_cpu_step']:.3f} (CPU time); extra Modify time "
              f"{1e9 * row['extra_modify_step_s'] / row['nve']['atoms']:.1f} ns per atom-step")
    info["loadavg_end"] = list(os.getloadavg())
    elapsed = time.perf_counter() - start
    print(f"# total {elapsed:.0f} s; load average at end {info['loadavg_end'][0]:.2f}")
    command = command_line() if argv is None else "bench_gear.main()"
    result = {
        "results": table, "machine": info, "command": command, "quick": args.quick,
        "repeats": args.repeats, "elapsed_s": elapsed,
        "settings": {"phi": PHI, "dt": DT, "skin": SKIN, "rate": RATE, "style": STYLES[STYLE],
                     "sizes": [asdict(s) for s in sizes], "min_cpu_share": args.min_cpu_share},
    }
    write_result(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
