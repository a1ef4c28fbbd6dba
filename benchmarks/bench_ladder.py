"""Cost of the shear-rate ladder against independent runs per rate.

The ladder runs the rates from fast to slow, each continuing from the state
reached at the previous one; the alternative starts every rate afresh from a
new packing.  Both protocols run the same strain at each rate.  For each rate
and protocol the benchmark reports the seed-averaged S_xy over successive
strain windows after the start, against its stationary value (the second
half of the run), so the length of the transient -- the strain that must be
discarded -- can be read off; and the wall time of each protocol, packing
included.  (The MSER rule of wetgran.analyse.timeseries is blind to these transients,
whose amplitude is within the stress noise of one run; this is why the
presets discard a prescribed strain.)

    .venv/bin/python benchmarks/bench_ladder.py [--length 14] [--seeds 2]

Prints a table and writes benchmarks/results/bench_ladder.json
(with the machine, versions and commit of the run).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.analyse.ladder import rung_converged
from wetgran.params import LadderParams, RunParams, SystemParams
from wetgran.simulate.run import run_ladder

WINDOWS = ((0.0, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.5))
"""Strain windows after the start of a rate in which S_xy is averaged."""


def _profile(sxy: np.ndarray, strain_per_sample: float) -> list[float]:
    """Mean S_xy in each of WINDOWS, then the stationary mean (second half)."""
    strain = (np.arange(sxy.size) + 1) * strain_per_sample
    out = [float(sxy[(strain > a) & (strain <= b)].mean()) for a, b in WINDOWS]
    return [*out, float(sxy[sxy.size // 2:].mean())]


def _measure(params: RunParams) -> tuple[list[list[float]], float]:
    """Windowed S_xy per rate and the wall time (packing included)."""
    start = time.perf_counter()
    run = run_ladder(params, rung_done=rung_converged)
    wall = time.perf_counter() - start
    if run.failure is not None:  # a partial ladder would be compared as a whole one
        raise RuntimeError(f"run {params.run_id}: {run.failure.flag}")
    profiles = [_profile(rs.data["Sxy"], rs.rate * params.ladder.sample_interval(
        params.integration.dt)) for rs in run.series]
    return profiles, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=14.0)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--phi", type=float, default=0.8)
    ap.add_argument("--eps", type=float, default=0.01)
    ap.add_argument("--strain", type=float, default=2.0)
    ap.add_argument("--out", type=Path, default=RESULTS / "bench_ladder.json",
                    help="JSON output (default benchmarks/results/bench_ladder.json)")
    args = ap.parse_args()
    info = machine()

    ladder = LadderParams(rates=(0.05, 0.02, 0.01, 0.005), strain_per_rate=args.strain,
                          sample_every=100, transient_strain=0.0)
    rows = []
    for seed in range(1, args.seeds + 1):
        base = RunParams(system=SystemParams(phi=args.phi, length=args.length, seed=seed),
                         ladder=ladder)
        base = replace(base, model=replace(base.model, eps=args.eps))
        lp, lw = _measure(base)
        ind = [_measure(replace(base, ladder=replace(ladder, rates=(r,),
                                                     strain_per_rate=(args.strain,))))
               for r in ladder.rates]
        rows.append({"seed": seed, "ladder": {"profiles": lp, "wall": lw},
                     "independent": {"profiles": [i[0][0] for i in ind],
                                     "wall": float(sum(i[1] for i in ind))}})

    print(f"phi={args.phi} eps={args.eps} L={args.length} seeds={args.seeds} "
          f"strain/rate={args.strain}")
    head = " ".join(f"{f'{a:g}-{b:g}':>9}" for a, b in WINDOWS)
    print(f"S_xy / S_xy(stationary) in strain windows after the start of each rate\n"
          f"{'rate':>7} {'protocol':>12} {head} {'stat S_xy':>10}")
    for k, rate in enumerate(ladder.rates):
        for proto in ("ladder", "independent"):
            prof = np.mean([r[proto]["profiles"][k] for r in rows], axis=0)
            ratios = " ".join(f"{v / prof[-1]:9.2f}" for v in prof[:-1])
            print(f"{rate:7.3g} {proto:>12} {ratios} {prof[-1]:10.4f}")
    wl = sum(r["ladder"]["wall"] for r in rows)
    wi = sum(r["independent"]["wall"] for r in rows)
    print(f"wall time for the same strain: ladder {wl:.1f} s, independent {wi:.1f} s "
          f"(ratio {wi / wl:.2f})")
    settings = {k: v for k, v in vars(args).items() if k != "out"}
    write_result(args.out, {"command": command_line(), "machine": info, "args": settings,
                            "windows": WINDOWS, "runs": rows,
                            "wall_ladder": wl, "wall_independent": wi})


if __name__ == "__main__":
    main()
