"""Cost of the shear-rate ladder against independent runs per rate.

The ladder runs the rates from fast to slow, each continuing from the state
reached at the previous one; the alternative starts every rate afresh from
the packing.  Both protocols run the same strain at each rate, and the
stationary window is detected in the same way (MSER on the stress
components, after no prescribed transient), so what differs is how much of
each run is transient.  The cost is the wall time per stationary sample.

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

from wetgran.ladder import LadderAnalysis
from wetgran.params import LadderParams, RunParams, SystemParams
from wetgran.run import run_ladder


def _measure(params: RunParams) -> tuple[list[float], list[int], list[int], float]:
    """Transient strain, stationary samples and total samples per rate, and wall time."""
    start = time.perf_counter()
    run = run_ladder(params)
    wall = time.perf_counter() - start
    summary = LadderAnalysis(run).run()
    strain_per_sample = [r * params.ladder.sample_interval(params.integration.dt)
                         for r in summary.rate]
    trans = [float(s * k) for s, k in zip(strain_per_sample, summary.start_index, strict=True)]
    total = [rs.data["Sxx"].size for rs in run.series]
    stationary = [n - int(k) for n, k in zip(total, summary.start_index, strict=True)]
    return trans, stationary, total, wall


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
        lt, ls, ln, lw = _measure(base)
        ind = [_measure(replace(base, ladder=replace(ladder, rates=(r,),
                                                     strain_per_rate=(args.strain,))))
               for r in ladder.rates]
        rows.append({
            "seed": seed,
            "ladder": {"transient_strain": lt, "stationary": ls, "samples": ln, "wall": lw},
            "independent": {"transient_strain": [i[0][0] for i in ind],
                            "stationary": [i[1][0] for i in ind],
                            "samples": [i[2][0] for i in ind],
                            "wall": float(sum(i[3] for i in ind))},
        })

    def cost(proto: str) -> float:
        wall = sum(r[proto]["wall"] for r in rows)
        stat = sum(sum(r[proto]["stationary"]) for r in rows)
        return wall / stat

    print(f"phi={args.phi} eps={args.eps} L={args.length} seeds={args.seeds} "
          f"strain/rate={args.strain}")
    print(f"{'rate':>8} {'ladder transient':>17} {'independent transient':>22}")
    for k, rate in enumerate(ladder.rates):
        lt = np.mean([r["ladder"]["transient_strain"][k] for r in rows])
        it = np.mean([r["independent"]["transient_strain"][k] for r in rows])
        print(f"{rate:8.3g} {lt:17.3f} {it:22.3f}")
    cl, ci = cost("ladder"), cost("independent")
    print(f"wall time per stationary sample: ladder {cl * 1e3:.3f} ms, independent "
          f"{ci * 1e3:.3f} ms, ratio independent/ladder = {ci / cl:.2f}")
    out = Path(__file__).with_name("ladder_results.json")
    out.write_text(json.dumps({"args": vars(args), "runs": rows, "cost_ladder": cl,
                               "cost_independent": ci, "ratio": ci / cl}, indent=1))
    print(f"written {out}")


if __name__ == "__main__":
    main()
