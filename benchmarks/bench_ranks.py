"""One run on 1 and 2 MPI ranks: wetgran's speed-up against the bare plugin's, and the
Python side of a run against LAMMPS's own time.

For each size (N ~ 400, 6,000, 25,000 disks at phi = 0.8, eps = 0.01, seed 1, the
default model) one rate (0.05) of ``--steps`` steps runs

* through wetgran: :func:`wetgran.simulate.worker.run_on_ranks` on 1 and 2 ranks (the
  run's ``wall_time``: packing excluded, samples, guards and the deck included);
* as the bare plugin: the deck ``wetgran deck`` prints for the same run, with the
  wheel's ``lmp`` under ``mpiexec -n 1`` and ``-n 2``; its time is LAMMPS's
  ``Loop time`` (the time steps alone).

Each case is timed ``--repeat`` times and the shortest time kept (the others were
slowed by the machine), at two lengths of the rate (``--steps``, e.g. 2000 and 20000
steps), and fitted as ``time = fixed + per_step * steps``: the fixed part is the rate's set-up
(wetgran: reading the packing, the deck, the first neighbour lists, the files after the
rate; bare: nothing, ``Loop time`` leaves the set-up out), the per-step part is what a
long rung costs.  Reported: the speed-up 1 -> 2 ranks of each at every length and of
the per-step part (ratios, not absolute times), the fixed part on 1 and 2 ranks, and
the Python side of a one-rank run, ``wall_time`` of wetgran over the bare ``Loop time``
(packing excluded from both).

    .venv/bin/python benchmarks/bench_ranks.py [--sizes 400,6000,25000] [--steps 2000,20000]
        [--repeat 2]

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


def per_step_fit(steps: list[int], times: list[float]) -> tuple[float, float]:
    """``(fixed, per_step)`` of ``time = fixed + per_step * steps`` through the points."""
    (s0, t0), (s1, t1) = (steps[0], times[0]), (steps[-1], times[-1])
    per_step = (t1 - t0) / (s1 - s0)
    return t0 - per_step * s0, per_step


def ratio(timed: dict[str, list[float]], a: str, b: str) -> list[float]:
    """``timed[a] / timed[b]`` length by length."""
    return [x / y for x, y in zip(timed[a], timed[b], strict=True)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="400,6000,25000")
    parser.add_argument("--steps", default="2000,20000",
                        help="two (or one) lengths of the rate in steps, comma-separated")
    parser.add_argument("--repeat", type=int, default=2,
                        help="time each case this many times and keep the shortest")
    args = parser.parse_args()
    lengths = sorted(int(s) for s in args.steps.split(","))
    host = machine()
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        t0 = time.perf_counter()
        packing = packing_of(params_for(n, lengths[0]))
        timed: dict[str, list[float]] = {"wetgran_1": [], "wetgran_2": [], "bare_1": [],
                                         "bare_2": []}
        for steps in lengths:
            params = params_for(n, steps)
            for r in (1, 2):
                timed[f"wetgran_{r}"].append(min(wetgran_wall(params, packing, r)
                                                 for _ in range(args.repeat)))
                timed[f"bare_{r}"].append(min(bare_loop(params, packing, r)
                                              for _ in range(args.repeat)))
        row: dict[str, object] = {"n": n_particles(0.8, params.system.length),
                                  "length": params.system.length, "steps": lengths, **timed,
                                  "speedup_wetgran": ratio(timed, "wetgran_1", "wetgran_2"),
                                  "speedup_bare": ratio(timed, "bare_1", "bare_2"),
                                  "python_side_1rank": ratio(timed, "wetgran_1", "bare_1")}
        if len(lengths) > 1:
            fits = {key: per_step_fit(lengths, val) for key, val in timed.items()}
            row.update({"fixed_wetgran_1": fits["wetgran_1"][0],
                        "fixed_wetgran_2": fits["wetgran_2"][0],
                        "per_step_speedup_wetgran": fits["wetgran_1"][1] / fits["wetgran_2"][1],
                        "per_step_speedup_bare": fits["bare_1"][1] / fits["bare_2"][1]})
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        for i, steps in enumerate(lengths):
            print(f"N = {row['n']:6d}, {steps:6d} steps: speed-up 1 -> 2 ranks wetgran "
                  f"{row['speedup_wetgran'][i]:.2f}, bare plugin {row['speedup_bare'][i]:.2f}; "
                  f"one rank: wetgran wall / LAMMPS loop {row['python_side_1rank'][i]:.2f}",
                  flush=True)
        if len(lengths) > 1:
            print(f"N = {row['n']:6d}, per step: speed-up wetgran "
                  f"{row['per_step_speedup_wetgran']:.2f}, bare plugin "
                  f"{row['per_step_speedup_bare']:.2f}; fixed part of a rate 1 rank "
                  f"{row['fixed_wetgran_1']:.2f} s, 2 ranks {row['fixed_wetgran_2']:.2f} s",
                  flush=True)
    write_result(RESULTS / "bench_ranks.json", {"machine": host, "command": command_line(),
                                                 "rows": rows})


if __name__ == "__main__":
    main()
