"""Accuracy and stability of the time step: speed against accuracy.

A wet packing (phi = 0.8, eps = 0.01, L = 14) is sheared at rate 0.02 for a
strain of 0.1, then integrated in NVE for 20 tau (inputs/energy_check.lmp).
The drift of E = etotal + (energy dissipated by ruptures) per particle and
per tau measures the integration error; the wall time measures the cost.
Runs every combination of force exponent n, hardness C and time step dt;
a run whose energy grows without bound is reported as unstable.

    .venv/bin/python benchmarks/bench_timestep.py

Prints a table and writes benchmarks/results/bench_timestep.json (the machine,
versions and commit of the run, and one row per case under ``rows``).
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.decks import deck_path, set_variables
from wetgran.engine import launch
from wetgran.params import IntegrationParams, LadderParams, ModelParams, RunParams, SystemParams
from wetgran.simulate.packing import build_packing
from wetgran.simulate.run import setup_variables

NVE_TIME = 20.0
NO_GUARDS = {"guard_sample": 10**9, "guard_every": 10**9, "guard_trace": 10**9}


def one(exponent: float, C: float, dt: float, workdir: Path,
        integrator: str = "verlet") -> dict[str, float]:
    """NVE drift per particle per tau of one (n, C, dt, integrator) after a short shear."""
    params = RunParams(model=ModelParams(C=C, exponent=exponent),
                       system=SystemParams(phi=0.8, length=14.0, seed=1),
                       integration=IntegrationParams(dt=dt, integrator=integrator),
                       ladder=LadderParams(rates=(0.02,), strain_per_rate=0.1, sample_every=10,
                                           transient_strain=0.0))
    packing = build_packing(0.8, 14.0, 1, C=C, exponent=exponent)
    data = packing.write_data(workdir / f"p_{exponent}_{C}.data")
    lmp = launch()
    try:
        set_variables(lmp, setup_variables(params, data))
        lmp.command(f"include {deck_path('shear_setup.lmp')}")
        shear_steps = int(round(0.1 / (0.02 * dt)))
        set_variables(lmp, {"rate": 0.02, "prev_rate": 0.0, "steps": shear_steps,
                            "sample": max(1, shear_steps // 10),
                            "series": str(workdir / "shear.dat"),
                            "thermo_every": shear_steps,
                            # this benchmark judges stability itself: no run guards, whose
                            # halt would also skip the NVE run below
                            **NO_GUARDS})
        lmp.command(f"include {deck_path('shear_rate.lmp')}")
        steps = int(round(NVE_TIME / dt))
        out = workdir / "energy.dat"
        set_variables(lmp, {"steps": steps, "sample": max(1, steps // 200), "series": str(out)})
        start = time.perf_counter()
        lmp.command(f"include {deck_path('energy_check.lmp')}")
        wall = time.perf_counter() - start
        n = lmp.get_natoms()
    finally:
        lmp.close()
    e = np.loadtxt(out, ndmin=2)[:, 1]
    drift = abs(e[-1] - e[0]) / (n * NVE_TIME)
    spread = float(np.ptp(e)) / n
    return {"exponent": exponent, "C": C, "dt": dt, "drift_per_particle_tau": float(drift),
            "spread_per_particle": spread, "wall_s": wall, "atom_steps_per_s": n * steps / wall,
            "stable": bool(np.all(np.isfinite(e)) and spread < 1.0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "bench_timestep.json",
                    help="JSON output (default benchmarks/results/bench_timestep.json)")
    args = ap.parse_args()
    info = machine()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for exponent, C, dt in itertools.product((0.5, 1.5), (300.0, 1000.0),
                                                 (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)):
            try:
                row = one(exponent, C, dt, Path(tmp))
            except Exception as exc:  # a blown-up run is a result, not a crash
                row = {"exponent": exponent, "C": C, "dt": dt, "stable": False,
                       "error": str(exc).splitlines()[0]}
            rows.append(row)
            drift = row.get("drift_per_particle_tau", float("nan"))
            print(f"n={exponent:<4} C={C:<7g} dt={dt:<8g} drift/(N tau)={drift:.3e} "
                  f"wall={row.get('wall_s', float('nan')):.2f}s stable={row['stable']}",
                  flush=True)
    write_result(args.out, {"command": command_line(), "machine": info, "rows": rows})


if __name__ == "__main__":
    main()
