"""Cost of building a packing (random placement, compression, relaxation).

Replaces the timed test that asked for ``build_packing(0.8, 20)`` < 5 s:
timings belong here, not in assertions.  For L = 10, 20 (the paper's size)
and 40 at phi = 0.8, three seeds each, reports the median wall time, the
CPU share the process got, and the ratio of each size to L = 10 measured
in the same run (the number to compare across machines and loads).

    nice .venv/bin/python benchmarks/bench_packing.py

Prints a table and writes benchmarks/results/bench_packing.json
(with the machine, versions and commit of the run).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.simulate.packing import build_packing

PHI = 0.8
LENGTHS = (10.0, 20.0, 40.0)
SEEDS = (1, 2, 3)


def time_one(length: float, seed: int, workdir: Path) -> tuple[float, float, int]:
    """Wall and CPU seconds of one ``build_packing`` and its number of disks."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    packing = build_packing(PHI, length, seed=seed, workdir=workdir)
    return time.perf_counter() - wall0, time.process_time() - cpu0, packing.n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "bench_packing.json",
                    help="JSON output (default benchmarks/results/bench_packing.json)")
    args = ap.parse_args()
    info = machine()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for length in LENGTHS:
            walls, cpus, n = [], [], 0
            for seed in SEEDS:
                wall, cpu, n = time_one(length, seed, Path(tmp) / f"L{length:g}_s{seed}")
                walls.append(wall)
                cpus.append(cpu)
            rows.append({"length": length, "n": n, "seeds": list(SEEDS),
                         "wall_s": walls, "cpu_s": cpus,
                         "median_wall_s": statistics.median(walls),
                         "cpu_share": sum(cpus) / sum(walls)})
    ref = rows[0]["median_wall_s"]
    for row in rows:
        row["ratio_to_L10"] = row["median_wall_s"] / ref
    print(f"{'L':>5} {'N':>6} {'median wall/s':>14} {'CPU share':>10} {'ratio to L=10':>14}")
    for row in rows:
        print(f"{row['length']:5g} {row['n']:6d} {row['median_wall_s']:14.3f} "
              f"{row['cpu_share']:10.2f} {row['ratio_to_L10']:14.2f}")
    write_result(args.out, {"command": command_line(), "machine": info, "phi": PHI,
                            "lammps": info["lammps"], "rows": rows})


if __name__ == "__main__":
    main()
