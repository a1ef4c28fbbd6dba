"""The jamming fraction of the 1:1 mixture (R_l/R_s = 1.4), spheres and disks.

Measures phi_J by the compression protocol of the packings
(:func:`wetgran.simulate.jamming.measure_jamming`: ``build_packing`` with its
defaults, dry, C = 300, n = 1/2, ``compress_steps`` 1000, ``relax_max`` 20000):
N grains per packing, one configuration per seed compressed to every phi of a
grid, the onset of jamming per seed (``z >= d`` contacts per grain after the
relaxation) refined by bisection, phi_J the mean onset with the standard error
over the seeds; the pressure fit P = A (phi - phi_J)^alpha per seed as a
cross-check.  Then the onset of two seeds at a 4x faster and a 4x slower
compression (``compress_steps`` 250 and 4000; the protocol's rate is fixed,
this only shows how much the number depends on it).

    nice .venv/bin/python benchmarks/bench_jamming.py

About 6.5 minutes of CPU (4 with --no-rates).  Prints a table and writes
benchmarks/results/bench_jamming.json (phi grid, per-seed pressures, fits,
phi_J +- err, machine, versions, command).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.constants import PHI_RCP, PHI_RCP_3D
from wetgran.simulate.jamming import JammingResult, measure_jamming

N = 1000
"""Grains per packing (3D: L = 9.6, 2D: L = 31 at the onset)."""

SEEDS = (1, 2, 3, 4)
GRIDS = {3: (0.630, 0.670, 0.0025), 2: (0.825, 0.865, 0.0025)}
"""(first, last, step) of the phi grid per dimension."""
REFINE = 3
RATE_SEEDS = (1, 2)
RATE_GRIDS = {3: (0.62, 0.66, 0.01), 2: (0.815, 0.855, 0.01)}
RATE_REFINE = 5
RATE_STEPS = (250, 4000)
BOUNDS = {3: PHI_RCP_3D, 2: PHI_RCP}


def grid(first: float, last: float, step: float) -> tuple[float, ...]:
    """``first, first + step, ..., last`` rounded to 1e-6."""
    count = round((last - first) / step) + 1
    return tuple(float(x) for x in np.round(first + step * np.arange(count), 6))


def summary(result: JammingResult, cpu_s: float, fits: bool = True) -> dict[str, Any]:
    """The JSON record of one measurement (without the pressure fits if not ``fits``)."""
    fit_mean, fit_err = result.fit_phi_j if fits else (None, None)
    return {
        "dimension": result.dimension, "n": result.n, "phis": list(result.phis),
        "deck_vars": result.deck_vars,
        "seeds": [{"seed": s.seed, "bracket": list(s.bracket), "onset": s.onset,
                   "fit": None if s.fit is None or not fits else asdict(s.fit),
                   "points": [asdict(r) | {"jammed": r.jammed} for r in s.residuals]}
                  for s in result.scans],
        "onsets": list(result.onsets), "phi_j": result.phi_j, "phi_j_err": result.phi_j_err,
        "scatter": result.scatter, "resolution": result.resolution,
        "fit_phi_j": fit_mean, "fit_phi_j_err": fit_err,
        "bound_in_package": BOUNDS[result.dimension], "cpu_s": cpu_s,
    }


def run(dimension: int, seeds: tuple[int, ...], phis: tuple[float, ...], refine: int,
        deck_vars: dict[str, Any] | None = None) -> dict[str, Any]:
    """Measure one case and print its lines.

    With ``deck_vars`` (another compression rate) only the onsets are kept: the coarse
    grid of those runs has too few jammed points for a pressure fit.
    """
    cpu0 = time.process_time()
    result = measure_jamming(phis, N, seeds, dimension=dimension, refine=refine,
                             deck_vars=deck_vars)
    fits = not deck_vars
    record = summary(result, time.process_time() - cpu0, fits)
    label = f"{dimension}D" + (f" {deck_vars}" if deck_vars else "")
    for s in result.scans:
        fit = "" if s.fit is None or not fits else (
            f"  fit phi_J {s.fit.phi_j:.4f} +- {s.fit.phi_j_err:.4f} alpha {s.fit.alpha:.2f}")
        print(f"{label} seed {s.seed}: onset {s.onset:.4f} (bracket {s.bracket[0]:.5f}.."
              f"{s.bracket[1]:.5f}){fit}", flush=True)
    fit = f"; fit {record['fit_phi_j']:.4f} +- {record['fit_phi_j_err']:.4f}" if fits else ""
    print(f"{label}: phi_J = {result.phi_j:.4f} +- {result.phi_j_err:.4f} (seed scatter "
          f"{result.scatter:.4f}, bracket half-width <= {result.resolution:.4f}){fit}; "
          f"CPU {record['cpu_s']:.0f} s", flush=True)
    return record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "bench_jamming.json",
                    help="JSON output (default benchmarks/results/bench_jamming.json)")
    ap.add_argument("--no-rates", action="store_true",
                    help="skip the onsets at the faster and slower compressions")
    args = ap.parse_args()
    info = machine()
    cases = {f"{d}d": run(d, SEEDS, grid(*GRIDS[d]), REFINE) for d in (3, 2)}
    rates: dict[str, Any] = {}
    if not args.no_rates:
        for d in (3, 2):
            for steps in RATE_STEPS:
                rates[f"{d}d_compress_steps_{steps}"] = run(
                    d, RATE_SEEDS, grid(*RATE_GRIDS[d]), RATE_REFINE,
                    {"compress_steps": steps})
    write_result(args.out, {"command": command_line(), "machine": info,
                            "lammps": info["lammps"], "seeds": list(SEEDS),
                            "refine": REFINE, "cases": cases, "rates": rates})


if __name__ == "__main__":
    main()
