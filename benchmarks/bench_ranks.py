"""One run on 1 and 2 MPI ranks: wetgran's speed-up against the bare plugin's, and the
Python side of a run against LAMMPS's own time.

For each size (N ~ 400, 6,000, 25,000 disks at phi = 0.8, eps = 0.01, seed 1, the
default model) one rate (0.05) of ``--steps`` steps runs

* through wetgran: :func:`wetgran.simulate.worker.run_on_ranks` on 1 and 2 ranks (the
  run's ``wall_time``: packing excluded, samples, guards and the deck included);
* as the bare plugin: the deck ``wetgran deck`` prints for the same run, with the
  wheel's ``lmp`` under ``mpiexec -n 1`` and ``-n 2``; its time is LAMMPS's
  ``Loop time`` (the time steps alone).

Reported: the speed-up 1 -> 2 ranks of each (ratios, not absolute times: the cores
are shared), and the Python side of a one-rank run, ``wall_time`` of wetgran over the
bare ``Loop time`` (packing excluded from both).

    .venv/bin/python benchmarks/bench_ranks.py [--sizes 400,6000,25000] [--steps 2000]

Prints the results and writes benchmarks/results/bench_ranks.json (with the machine,
versions and commit of the run).
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.decks import render_standalone
from wetgran.params import GuardParams, LadderParams, RunParams, SystemParams, n_particles
from wetgran.simulate.guard import deck_variables
from wetgran.simulate.packing import Packing
from wetgran.simulate.run import packing_of, setup_variables
from wetgran.simulate.worker import mpiexec, run_on_ranks

RATE = 0.05
LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs")


def length_for(n: int, phi: float = 0.8) -> float:
    """The box length whose packing at ``phi`` holds about ``n`` disks."""
    length = math.sqrt(n * math.pi * 0.5 * (0.5 / 1.2) ** 2 * (1 + 1.4**2) / phi)
    while n_particles(phi, length) < n:
        length *= 1.01
    return round(length, 1)


def params_for(n: int, steps: int) -> RunParams:
    ladder = LadderParams(rates=(RATE,), strain_per_rate=steps * RATE * 1e-3,
                          sample_every=100, transient_strain=0.0)
    return RunParams(system=SystemParams(phi=0.8, length=length_for(n), seed=1),
                     ladder=ladder)


def wetgran_wall(params: RunParams, packing: Packing, ranks: int) -> float:
    """``wall_time`` of the rate through wetgran, from a packing built beforehand."""
    with tempfile.TemporaryDirectory() as tmp:
        return run_on_ranks(ranks, params, Path(tmp), packing=packing).wall_time


def bare_loop(params: RunParams, packing: Packing, ranks: int) -> float:
    """LAMMPS's ``Loop time`` of the same rate from the standalone deck."""
    with tempfile.TemporaryDirectory() as tmp:
        data = packing.write_data(Path(tmp) / "packing.data")
        lad = params.ladder
        values = {**setup_variables(params, Path(data)),
                  **deck_variables(GuardParams(), params.model, params.integration.dt),
                  "rate": lad.rates, "strain_per_rate": lad.strain_per_rate[0],
                  "sample": lad.sample_every}
        deck = Path(tmp) / "run.lmp"
        deck.write_text(render_standalone(values))
        lmp = Path(sys.executable).with_name("lmp")
        out = subprocess.run([mpiexec(), "-n", str(ranks), str(lmp), "-in", str(deck), "-log",
                              "none"], capture_output=True, text=True, cwd=tmp, check=True)
    return sum(float(m.group(1)) for m in LOOP.finditer(out.stdout))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="400,6000,25000")
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    host = machine()
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        params = params_for(n, args.steps)
        t0 = time.perf_counter()
        packing = packing_of(params)
        w1, w2 = (wetgran_wall(params, packing, r) for r in (1, 2))
        b1, b2 = (bare_loop(params, packing, r) for r in (1, 2))
        row = {"n": n_particles(0.8, params.system.length), "length": params.system.length,
               "steps": args.steps, "wetgran_1": w1, "wetgran_2": w2, "bare_1": b1,
               "bare_2": b2, "speedup_wetgran": w1 / w2, "speedup_bare": b1 / b2,
               "python_side_1rank": w1 / b1, "seconds": time.perf_counter() - t0}
        rows.append(row)
        print(f"N = {row['n']:6d}: speed-up 1 -> 2 ranks wetgran {row['speedup_wetgran']:.2f}, "
              f"bare plugin {row['speedup_bare']:.2f}; one rank: wetgran wall / LAMMPS loop "
              f"{row['python_side_1rank']:.2f}", flush=True)
    write_result(RESULTS / "bench_ranks.json", {"machine": host, "command": command_line(),
                                                 "rows": rows})


if __name__ == "__main__":
    main()
