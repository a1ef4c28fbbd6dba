"""The per-point table of ``docs/validation/results.md`` from ``docs/data/phase_diagram.json``.

    .venv/bin/python benchmarks/phase_table.py [docs/data/phase_diagram.json]

One row per point: the contact model (from its command), the seeds, sigma_y with the
precision the target bounds (statistics (+) extrapolation), each systematic term with
``m`` (measured at this point), ``i`` (interpolated between calibrated points) or ``e``
(estimated), the total, the outcome and the CPU seconds.  Prints Markdown; writes nothing.
"""

from __future__ import annotations

import json
import shlex
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wetgran import options

ROOT = Path(__file__).resolve().parent.parent


def _model(command: str | None) -> str:
    """The contact model of a ``wetgran measure`` line, read by the CLI's parser (the
    defaults are those of :class:`wetgran.params.IntegrationParams` and ``ModelParams``)."""
    if not command:
        return "-"
    opts = options.merged(options.build_parser().parse_args(shlex.split(command)[1:]))
    integ, model = options.integration_params(opts), options.model_params(opts)
    return f"{integ.integrator} C {model.C:g}, dt {integ.dt:g}"


def _term(split: Mapping[str, Any], name: str) -> str:
    t = split.get(name)
    if not t or t.get("value") is None:
        return "-"
    code = "m" if t.get("measured") else "i" if t.get("status") == "interpolated" else "e"
    return f"{100 * t['value']:.1f} {code}"


def row(p: Mapping[str, Any]) -> str:
    """The Markdown row of one point."""
    tgt = p.get("target") or {}
    split = tgt.get("split", {})
    sy = p.get("sigma_y")
    if sy is not None:
        value = f"{sy:.4f} ± {p['sigma_y_err']:.4f}"
        prec = f"{100 * p['sigma_y_err'] / sy:.1f}"
        total = f"{100 * p['sigma_y_total_err'] / sy:.1f}" if p.get("sigma_y_total_err") else "-"
    else:
        value = prec = total = "—"
    outcome = "met" if sy is not None and tgt.get("met") else \
        "; ".join(f for f in p.get("flags", []) if "banding" in f or "plateau" in f
                  or f.startswith("unstable") or f.startswith("target_not_met")) or "-"
    return (f"| {p['phi']:g} | {p['eps']:g} | {_model(p.get('command'))} | {p['n_seeds']} | "
            f"{value} | {prec} | {_term(split, 'model')} | {_term(split, 'finite_size')} | "
            f"{_term(split, 'protocol')} | {total} | {outcome} | {p['cpu_seconds']:.0f} |")


def main(argv: list[str]) -> int:
    if any(a in ("-h", "--help") for a in argv[1:]):
        print(__doc__)
        return 0
    path = Path(argv[1]) if len(argv) > 1 else ROOT / "docs" / "data" / "phase_diagram.json"
    doc = json.loads(path.read_text())
    print("| phi | eps | model | seeds | sigma_y ± precision | precision % | model % | "
          "finite size % | protocol % | total % | outcome | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for p in sorted(doc["points"], key=lambda p: (p["eps"], p["phi"])):
        print(row(p))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
