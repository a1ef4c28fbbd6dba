"""Where the target mode reaches +-5 %: the planner's answer over the (phi, eps) plane.

For every point of a grid over phi 0.70 ... 0.82 and eps 0.01 ... 0.1 (``--phis``,
``--epss``) and every box length of ``--lengths`` the planner of the target mode
(:func:`wetgran.target.plan`, the shipped error model, ``--target-error``) either plans
the measurement (its predicted CPU time) or refuses it; a refusal names its floor and
the term that reaches it.  Nothing runs: this is the planner alone, in a few seconds.

Written: ``benchmarks/results/bench_reach.json`` (every point: planned or refused, the
floor, each systematic term with its status, measured / interpolated / estimated, and
the predicted CPU seconds), and with ``--figure FILE`` a map of the floor over the
plane, the points that are planned within ``--cpu-minutes`` marked.

    .venv/bin/python benchmarks/bench_reach.py [--target-error 0.05] [--lengths 20,40]
        [--figure docs/figures/fig_target_reach.png]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from bench_pair import RESULTS, command_line, machine, write_result

from wetgran.target import Unreachable, plan, quadrature

SYSTEMATIC = ("model", "finite_size", "protocol")


def reach(phi: float, eps: float, length: float, target: float) -> dict[str, Any]:
    """The planner's answer at one point: planned (cost) or refused (floor, terms)."""
    row: dict[str, Any] = {"phi": phi, "eps": eps, "length": length}
    try:
        p = plan((phi, eps), target, fixed={"length": length})
    except Unreachable as exc:
        terms = exc.terms
        row.update(planned=False, refusal=str(exc),
                   floor=quadrature(*(t.value for t in terms.values())))
    except ValueError as exc:  # refused before the terms are known
        return {**row, "planned": False, "refusal": str(exc), "floor": None, "terms": {}}
    else:
        terms = {t: p.terms[t] for t in SYSTEMATIC}
        row.update(planned=True, floor=quadrature(*(t.value for t in terms.values())),
                   cpu_seconds=p.cpu_seconds, contact=p.contact.name, seeds=len(p.seeds))
    row["terms"] = {name: {"value": t.value, "status": t.status} for name, t in terms.items()}
    row["largest"] = max(terms, key=lambda k: terms[k].value) if terms else None
    return row


def figure(rows: list[dict[str, Any]], path: Path, cpu_minutes: float, target: float) -> None:
    """The floor over the plane, one panel per length; planned points marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lengths = sorted({r["length"] for r in rows})
    fig, axes = plt.subplots(1, len(lengths), figsize=(5.2 * len(lengths), 4.4),
                             squeeze=False, layout="constrained")
    for ax, length in zip(axes[0], lengths, strict=True):
        sub = [r for r in rows if r["length"] == length]
        phis = sorted({r["phi"] for r in sub})
        epss = sorted({r["eps"] for r in sub})
        grid = np.full((len(epss), len(phis)), np.nan)
        for r in sub:
            if r["floor"] is not None:
                grid[epss.index(r["eps"]), phis.index(r["phi"])] = 100 * r["floor"]
        mesh = ax.pcolormesh(phis, epss, grid, shading="nearest", cmap="magma_r",
                             vmin=0, vmax=min(40.0, float(np.nanmax(grid))))
        fig.colorbar(mesh, ax=ax, label="floor of the systematic terms [%]")
        cheap = [r for r in sub if r["planned"] and r["cpu_seconds"] <= 60 * cpu_minutes]
        dear = [r for r in sub if r["planned"] and r["cpu_seconds"] > 60 * cpu_minutes]
        ax.plot([r["phi"] for r in cheap], [r["eps"] for r in cheap], "o", mfc="white",
                mec="k", label=f"planned, <= {cpu_minutes:g} CPU-min")
        ax.plot([r["phi"] for r in dear], [r["eps"] for r in dear], "s", mfc="0.6",
                mec="k", label=f"planned, > {cpu_minutes:g} CPU-min")
        ax.set_xlabel("packing fraction φ")
        ax.set_ylabel("capillary bridge energy ε [F_c D]")
        ax.set_title(f"L = {length:g}: {len(cheap) + len(dear)} of {len(sub)} planned "
                     f"at ±{100 * target:g} %", fontsize="medium")
        ax.legend(fontsize="x-small", loc="upper left")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target-error", type=float, default=0.05)
    ap.add_argument("--phis", default=",".join(f"{x:.2f}" for x in np.arange(0.70, 0.825, 0.01)))
    ap.add_argument("--epss", default="0.01,0.02,0.03,0.04,0.05,0.06,0.07,0.08,0.09,0.1")
    ap.add_argument("--lengths", default="20,40")
    ap.add_argument("--cpu-minutes", type=float, default=3.0,
                    help="the cost the figure marks as cheap (default 3)")
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=RESULTS / "bench_reach.json")
    args = ap.parse_args(argv)
    phis = [float(x) for x in args.phis.split(",")]
    epss = [float(x) for x in args.epss.split(",")]
    lengths = [float(x) for x in args.lengths.split(",")]
    rows = [reach(phi, eps, length, args.target_error)
            for length in lengths for eps in epss for phi in phis]
    for length in lengths:
        sub = [r for r in rows if r["length"] == length]
        planned = [r for r in sub if r["planned"]]
        cheap = [r for r in planned if r["cpu_seconds"] <= 60 * args.cpu_minutes]
        largest: dict[str, int] = {}
        for r in sub:
            if not r["planned"] and r.get("largest"):
                key = f"{r['largest']} ({r['terms'][r['largest']]['status']})"
                largest[key] = largest.get(key, 0) + 1
        print(f"L {length:g}: {len(planned)} of {len(sub)} points planned at "
              f"+-{100 * args.target_error:g} % ({len(cheap)} within {args.cpu_minutes:g} "
              f"CPU-min); refused by the largest term: "
              + ", ".join(f"{k} {v}" for k, v in sorted(largest.items())))
    write_result(args.out, {"machine": machine(), "command": command_line(),
                            "target_error": args.target_error, "rows": rows})
    if args.figure is not None:
        figure(rows, args.figure, args.cpu_minutes, args.target_error)
        print(f"# wrote {args.figure}")
    return 0 if all(math.isfinite(r["floor"]) for r in rows if r["floor"] is not None) else 1


if __name__ == "__main__":
    sys.exit(main())
