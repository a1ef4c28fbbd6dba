"""Cost of the shear-rate ladder against independent runs per rate.

The ladder runs the rates from fast to slow, each continuing from the state
reached at the previous one; the alternative starts every rate afresh from
the packing.  Both protocols run the same strain at each rate.  The
transient is measured on S_xy, the slowest component to settle, as the strain
at which its running mean (windows of 0.02 strain) first enters the band
|S - S_stat| < max(0.2 |S_stat|, 2 SE) around the stationary value S_stat
of the second half of the run.  (The MSER rule of wetgran.analysis is blind
to these transients: their amplitude is within the stress noise, which is why
the presets also discard a prescribed strain.)  The cost of a protocol is the
wall time per unit of stationary strain, the strain left after the transient.

    .venv/bin/python benchmarks/bench_ladder.py [--length 14] [--seeds 2]

Prints a table and writes benchmarks/ladder_results.json.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from wetgran.params import LadderParams, RunParams, SystemParams
from wetgran.run import run_ladder

WINDOW_STRAIN = 0.02


def transient_strain(sxy: np.ndarray, strain_per_sample: float) -> float:
    """Strain until the running mean of S_xy first enters the stationary band."""
    w = max(1, int(round(WINDOW_STRAIN / strain_per_sample)))
    n = sxy.size // w
    means = sxy[: n * w].reshape(n, w).mean(axis=1)
    stat = means[n // 2:]
    s_stat, se = stat.mean(), stat.std(ddof=1)
    band = max(0.2 * abs(s_stat), 2 * se)
    inside = np.flatnonzero(np.abs(means - s_stat) < band)
    return float(inside[0] * w * strain_per_sample) if inside.size else float("nan")


def _measure(params: RunParams) -> tuple[list[float], list[float], float]:
    """Transient strain and stationary strain per rate, and the wall time."""
    start = time.perf_counter()
    run = run_ladder(params)
    wall = time.perf_counter() - start
    trans, stationary = [], []
    for rs in run.series:
        per_sample = rs.rate * params.ladder.sample_interval(params.integration.dt)
        t = transient_strain(rs.data["Sxy"], per_sample)
        trans.append(t)
        stationary.append(rs.data["Sxy"].size * per_sample - t)
    return trans, stationary, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=14.0)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--phi", type=float, default=0.8)
    ap.add_argument("--eps", type=float, default=0.01)
    ap.add_argument("--strain", type=float, default=2.0)
    args = ap.parse_args()

    ladder = LadderParams(rates=(0.05, 0.02, 0.01, 0.005), strain_per_rate=args.strain,
                          sample_every=100, transient_strain=0.0)
    rows = []
    for seed in range(1, args.seeds + 1):
        base = RunParams(system=SystemParams(phi=args.phi, length=args.length, seed=seed),
                         ladder=ladder)
        base = replace(base, model=replace(base.model, eps=args.eps))
        lt, ls, lw = _measure(base)
        ind = [_measure(replace(base, ladder=replace(ladder, rates=(r,),
                                                     strain_per_rate=(args.strain,))))
               for r in ladder.rates]
        rows.append({
            "seed": seed,
            "ladder": {"transient_strain": lt, "stationary_strain": ls, "wall": lw},
            "independent": {"transient_strain": [i[0][0] for i in ind],
                            "stationary_strain": [i[1][0] for i in ind],
                            "wall": float(sum(i[2] for i in ind))},
        })

    def cost(proto: str) -> float:
        wall = sum(r[proto]["wall"] for r in rows)
        stat = sum(sum(r[proto]["stationary_strain"]) for r in rows)
        return wall / stat

    print(f"phi={args.phi} eps={args.eps} L={args.length} seeds={args.seeds} "
          f"strain/rate={args.strain}")
    print(f"{'rate':>8} {'ladder transient':>17} {'independent transient':>22}")
    for k, rate in enumerate(ladder.rates):
        lt = np.mean([r["ladder"]["transient_strain"][k] for r in rows])
        it = np.mean([r["independent"]["transient_strain"][k] for r in rows])
        print(f"{rate:8.3g} {lt:17.3f} {it:22.3f}")
    cl, ci = cost("ladder"), cost("independent")
    print(f"wall time per unit stationary strain: ladder {cl:.2f} s, independent "
          f"{ci:.2f} s, ratio independent/ladder = {ci / cl:.2f}")
    out = Path(__file__).with_name("ladder_results.json")
    out.write_text(json.dumps({"args": vars(args), "runs": rows, "cost_ladder": cl,
                               "cost_independent": ci, "ratio": ci / cl}, indent=1))
    print(f"written {out}")


if __name__ == "__main__":
    main()
