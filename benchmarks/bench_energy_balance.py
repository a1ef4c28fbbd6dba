"""Energy balance against the time step and the sample spacing.

One small ladder (phi = 0.8, eps = 0.01, L = 10 by default; rates 0.05, 0.02,
0.005, strain 1 per rate) is run at several time steps with samples every
0.01 tau, and at dt = 0.001 with samples every step.  The ratio of shear work
to rupture dissipation plus Delta U (wetgran.analyse.balance) is 1 up to the errors of
the integrator and of the quadrature of the sampled stress: the first falls
with dt, the second with the sample spacing.

    .venv/bin/python benchmarks/bench_energy_balance.py [--length 10] [--seed 1]

Prints a table and writes benchmarks/results/bench_energy_balance.json
(with the machine, versions and commit of the run).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.analyse.ladder import LadderAnalysis, rung_converged
from wetgran.params import IntegrationParams, LadderParams, ModelParams, RunParams, SystemParams
from wetgran.simulate.run import run_ladder

RATES = (0.05, 0.02, 0.005)
CASES = ((1e-3, 10), (1e-3, 1), (5e-4, 20), (2.5e-4, 40))
"""(dt, sample_every): samples every 0.01 tau, and every step at dt = 0.001."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--length", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=RESULTS / "bench_energy_balance.json",
                        help="JSON output (default benchmarks/results/bench_energy_balance.json)")
    args = parser.parse_args()
    info = machine()
    rows = []
    print(f"L = {args.length:g}, seed {args.seed}; R = W / (D + dU) +- error at each rate")
    print("dt        sample_dt  " + "  ".join(f"rate {r:<13g}" for r in RATES))
    for dt, every in CASES:
        params = RunParams(model=ModelParams(eps=0.01),
                           system=SystemParams(phi=0.8, length=args.length, seed=args.seed),
                           integration=IntegrationParams(dt=dt),
                           ladder=LadderParams(rates=RATES, strain_per_rate=1.0,
                                               sample_every=every, transient_strain=0.2))
        summary = LadderAnalysis(run_ladder(params, rung_done=rung_converged)).run()
        cells = [f"{b.ratio:.4f} +- {b.error:.4f}" for b in summary.balance]
        print(f"{dt:<9g} {dt * every:<10g} " + "  ".join(f"{c:<18}" for c in cells))
        rows.append({"dt": dt, "sample_every": every, "rates": list(RATES),
                     "ratio": [b.ratio for b in summary.balance],
                     "error": [b.error for b in summary.balance]})
    write_result(args.out, {"command": command_line(), "machine": info,
                            "length": args.length, "seed": args.seed, "runs": rows})


if __name__ == "__main__":
    main()
