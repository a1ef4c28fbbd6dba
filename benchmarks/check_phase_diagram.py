"""Rerun the exported commands of the phase diagram and compare.

The rule: "any number in the JSON must come out again, within its error, from its
command".  This script takes ``docs/data/phase_diagram.json``, runs the ``command``
of every chosen point (``--run``; the ``--out`` of each command is replaced by
``DIR/<key>.h5``, so reruns are resumable: ``wetgran measure`` skips stored runs), then
exports each rerun with :func:`wetgran.phase_data.build_document` and compares it with
the published entry, field by field:

* ``identical``: the same flags and run ids, and every number of ``sigma_y``,
  ``sigma_y_err``, ``offsets``, ``principal``, the per-seed ``energy_balance`` and the
  seed-averaged ``curves`` equal to the last bit;
* otherwise ``max_relative_difference``, the largest ``|a - b| / max(|a|, |b|)`` over
  those numbers (``null`` when a flag, a run id or a shape differs: a fit's error that
  differs in its last bits shows as about 1e-16), and ``sigma_y_delta_sigma``:
  ``|sigma_y(rerun) - sigma_y(published)|`` over the quadrature sum of both errors, and
  ``within_error`` (at most 1).

Writes ``docs/data/phase_diagram_check.json`` (atomically): per point the key, the
command as published and as rerun, both numbers, the verdict, the rerun's CPU seconds
and date, the versions, and the machine and commit of the check (``machine``; no
absolute paths).  It is the published check of the phase diagram, cited by
``docs/validation/results.md`` and ``docs/validation/performance.md``.  Commands::

    nice .venv/bin/python benchmarks/check_phase_diagram.py --run /path/to/dir --jobs 2
    .venv/bin/python benchmarks/check_phase_diagram.py --compare-only /path/to/dir

``--points KEY ...`` restricts both to some points (default every point with a yield
stress).  Points checked earlier stay in the output file unless they are checked again.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import shlex
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bench_pair import machine, portable_path

from wetgran.phase_data import build_document, write_json_atomic
from wetgran.versions import versions

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PHASE = ROOT / "docs" / "data" / "phase_diagram.json"
CHECK = ROOT / "docs" / "data" / "phase_diagram_check.json"
COMPARED = ("sigma_y", "sigma_y_err", "offsets", "principal", "curves", "run_ids", "flags")
"""Fields of a point that must be equal for ``identical`` (with the per-seed energy
balance, compared separately)."""


def rerun_command(command: str, out: Path, jobs: int) -> list[str]:
    """The published command with ``--out`` replaced by ``out`` and ``--jobs`` added (the
    results do not depend on the number of parallel runs: each run is one serial LAMMPS
    process with its own stable id)."""
    argv = shlex.split(command)
    if argv[:2] != ["wetgran", "measure"] or "--out" not in argv:
        raise ValueError(f"not a 'wetgran measure ... --out FILE' command: {command!r}")
    i = argv.index("--out")
    argv[i + 1] = str(out)
    argv[0] = str(Path(sys.executable).with_name("wetgran"))
    return [*argv, "--jobs", str(jobs)]


def _diff(a: Any, b: Any, path: str = "") -> list[str]:
    """Paths where ``a`` and ``b`` differ (numbers compared exactly, NaN equal to NaN)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = [f"{path}.{k}" for k in set(a) ^ set(b)]
        for k in set(a) & set(b):
            out += _diff(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return [f"{path} (length {len(a)} against {len(b)})"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _diff(x, y, f"{path}[{i}]")]
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return []
    return [] if a == b else [path]


def _relative(a: Any, b: Any) -> float:
    """The largest ``|a - b| / max(|a|, |b|)`` over the numbers of two equal-shaped trees
    (0 where both are equal, infinity where the shapes or other values differ)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        if set(a) != set(b):
            return math.inf
        return max((_relative(a[k], b[k]) for k in a), default=0.0)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return math.inf
        return max((_relative(x, y) for x, y in zip(a, b, strict=True)), default=0.0)
    if isinstance(a, bool) or isinstance(b, bool) or not (
            isinstance(a, int | float) and isinstance(b, int | float)):
        return 0.0 if a == b else math.inf
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if math.isfinite(scale) and scale > 0 else math.inf


def compare(published: Mapping[str, Any], rerun: Mapping[str, Any]) -> dict[str, Any]:
    """The verdict of one point (see the module docstring)."""
    diffs = []
    for name in COMPARED:
        diffs += _diff(published.get(name), rerun.get(name), name)
    eb_p, eb_r = published.get("energy_balance") or {}, rerun.get("energy_balance") or {}
    for name in ("rate", "ratio", "error", "per_seed", "per_seed_err"):
        diffs += _diff(eb_p.get(name), eb_r.get(name), f"energy_balance.{name}")
    s_p, s_r = published.get("sigma_y"), rerun.get("sigma_y")
    e_p, e_r = published.get("sigma_y_err"), rerun.get("sigma_y_err")
    delta = None
    if None not in (s_p, s_r, e_p, e_r):
        delta = abs(s_r - s_p) / math.hypot(e_p, e_r)
    rel = max([_relative(published.get(n), rerun.get(n)) for n in COMPARED]
              + [_relative(eb_p.get(n), eb_r.get(n))
                 for n in ("rate", "ratio", "error", "per_seed", "per_seed_err")])
    return {"identical": not diffs, "differences": sorted(diffs)[:20],
            "n_differences": len(diffs),
            "max_relative_difference": rel if math.isfinite(rel) else None,
            "sigma_y_published": s_p, "sigma_y_rerun": s_r,
            "sigma_y_err_published": e_p, "sigma_y_err_rerun": e_r,
            "sigma_y_delta_sigma": delta,
            "within_error": (delta is not None and delta <= 1.0) or not diffs,
            "flags_published": published.get("flags"), "flags_rerun": rerun.get("flags")}


def check_point(point: Mapping[str, Any], out: Path, jobs: int, run: bool) -> dict[str, Any]:
    """Rerun (if ``run``) and compare one point; the row of the output file."""
    argv = rerun_command(point["command"], out, jobs)
    shown = ["wetgran", *argv[1:]]
    shown[shown.index("--out") + 1] = portable_path(out)
    row: dict[str, Any] = {"key": point["key"], "command": point["command"],
                           "rerun_command": shlex.join(shown),
                           "results_file": portable_path(out)}
    if run:
        t0 = time.time()
        proc = subprocess.run(argv, capture_output=True, text=True)
        row.update(exit_code=proc.returncode, wall_seconds=time.time() - t0,
                   stderr_tail=proc.stderr.strip().splitlines()[-3:])
    if not out.exists():
        return {**row, "verdict": "not run"}
    doc = build_document([out])
    mine = next((p for p in doc["points"] if p["key"] == point["key"]), None)
    if mine is None:
        return {**row, "verdict": f"no measurement {point['key']} in {out}"}
    verdict = compare(point, mine)
    row.update(verdict, cpu_seconds_rerun=mine["cpu_seconds"],
               rerun_utc=max(r["finished_utc"] for r in mine["runs"]),
               versions_rerun=doc["versions"],
               verdict="identical" if verdict["identical"]
               else ("within error" if verdict["within_error"] else "DIFFERS"))
    return row


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--run", type=Path, metavar="DIR", help="rerun into DIR, then compare")
    mode.add_argument("--compare-only", type=Path, metavar="DIR",
                      help="compare the reruns stored in DIR")
    ap.add_argument("--phase", type=Path, default=PHASE, help="the published JSON")
    ap.add_argument("--out", type=Path, default=CHECK, help="the check file to write")
    ap.add_argument("--points", nargs="*", default=(), metavar="KEY",
                    help="only these points (default: every point with a yield stress)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel runs per command")
    args = ap.parse_args(argv)
    folder = args.run or args.compare_only
    if not folder.is_dir():
        print(f"check_phase_diagram: {folder} is not a directory: create it or give another",
              file=sys.stderr)
        return 2
    published = json.loads(args.phase.read_text())
    points = [p for p in published["points"]
              if (p["key"] in args.points if args.points else p["sigma_y"] is not None)]
    unknown = set(args.points) - {p["key"] for p in published["points"]}
    if unknown:
        print(f"check_phase_diagram: no point {', '.join(sorted(unknown))} in {args.phase}",
              file=sys.stderr)
        return 2
    old = json.loads(args.out.read_text()).get("points", {}) if args.out.exists() else {}
    rows = dict(old)
    for p in points:
        row = check_point(p, folder / f"{p['key']}.h5", args.jobs, run=args.run is not None)
        rows[p["key"]] = row
        print(f"{p['key']:24s} {row['verdict']}", flush=True)
        doc = {"source": f"python benchmarks/check_phase_diagram.py against {args.phase.name}",
               "checked_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
               "published_created_utc": published.get("created_utc"),
               "versions": versions(), "machine": machine(),
               "points": dict(sorted(rows.items()))}
        write_json_atomic(doc, args.out)
    bad = [k for k, r in rows.items() if r["verdict"] not in ("identical", "within error")]
    print(f"{len(rows) - len(bad)} of {len(rows)} point(s) reproduced; written {args.out}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
