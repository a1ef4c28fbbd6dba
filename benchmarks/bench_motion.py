"""How the pair loop's cost depends on the motion of the packing (the overlap branch).

The same pre-sheared packing of ``bench_pair.py`` (phi = 0.8, bridges, C = 1e4,
n = 3/2), run for the same number of steps under five dynamics that change how
much the atoms move per step, and nothing else:

* ``sheared``: the benchmark's deck (``fix nve``, Lees-Edwards shear);
* ``no deform``: ``fix nve`` without ``fix deform`` (the atoms keep their velocities);
* ``no deform, v = 0``: the same from rest (the atoms move by their forces only);
* ``frozen``: no integrator and no deformation (the atoms never move);
* ``sheared, dt 1e-5``: the benchmark's deck with a 200 times smaller time step.

The instructions per pair are the same in all five; what changes is the data:
how many list pairs touch or hold a bridge, how many bridges are stretched (no
overlap), how often the list is rebuilt.  A loop whose time grows with the
motion at the same pair counts has a data-dependent branch that the motion
makes unpredictable (the overlap branch that ``std::max(-s, 0.0)`` compiled
into; ``Wetgran::positive_part`` in ``lammps_plugin/kernel_isa.h``).  For each
dynamics the script prints the Pair time and the whole step per atom-step
(fastest of ``--repeats`` interleaved runs), the list builds, and, from a
``run 0`` at the end, the contacts and bridges per atom.

No assertions; it writes the table as JSON to ``--out`` (default
``benchmarks/results/bench_motion.json``).  One repeat at N = 25 372 takes about 15 s::

    .venv/bin/python benchmarks/bench_motion.py --repeats 3

``--plugin OLD.so`` runs another build instead of the installed plugin (e.g. one
from before a change; build it as ``bench_ab.py`` says).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import bench_pair as bp

STYLE = "hertz/capillary"

DYNAMICS: dict[str, dict[str, Any]] = {
    "sheared": {},
    "no deform": {"drop": ("fix 1 all deform",)},
    "no deform, v = 0": {"drop": ("fix 1 all deform",), "extra": ("velocity all set 0 0 0",)},
    "frozen": {"drop": ("fix 1 all deform", "fix integrate")},
    "sheared, dt 1e-5": {"replace": ((f"timestep {bp.DT}", "timestep 1e-05"),)},
}
"""Name -> edits of the benchmark deck: lines dropped (by prefix), lines added
after ``fix plane``, text replaced."""


def deck(datafile: Path, size: bp.Size, newton: str, drop: tuple[str, ...] = (),
         extra: tuple[str, ...] = (), replace: tuple[tuple[str, str], ...] = ()) -> str:
    """The benchmark deck of :data:`STYLE` with the edits of one dynamics."""
    lines = bp.bench_deck(datafile, STYLE, size, "nve", newton).splitlines()
    lines = [line for line in lines if not line.startswith(drop)] if drop else lines
    for old, new in replace:
        lines = [line.replace(old, new) for line in lines]
    at = next(k for k, line in enumerate(lines) if line.startswith("fix plane")) + 1
    lines[at:at] = list(extra)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--length", type=float, default=160.0,
                    help="box side (a size of bench_pair.FULL; default 160, N = 25 372)")
    ap.add_argument("--newton", choices=bp.NEWTONS, default="on", help="newton setting (on)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repeats (default 3)")
    ap.add_argument("--plugin", type=Path, default=None,
                    help="another wetgranplugin.so to run (default: the installed plugin)")
    ap.add_argument("--out", type=Path, default=bp.RESULTS / "bench_motion.json",
                    help="JSON output (default benchmarks/results/bench_motion.json)")
    args = ap.parse_args(argv)
    if args.plugin is not None and not args.plugin.is_file():
        ap.error(f"--plugin {args.plugin} is not a file: give the path of a wetgranplugin.so")
    sizes = {s.length: s for s in bp.FULL}
    if args.length not in sizes:
        ap.error(f"--length {args.length:g} is not a size of bench_pair.FULL; "
                 f"choose one of {', '.join(f'{v:g}' for v in sizes)}")
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats} must be at least 1")
    size = sizes[args.length]
    t0 = time.perf_counter()
    runs: dict[str, list[bp.Measurement]] = {name: [] for name in DYNAMICS}
    with tempfile.TemporaryDirectory(prefix="wetgran_motion_") as tmp:
        work = Path(tmp)
        datafile, natoms = bp.prepare(size, work)
        for rep in range(args.repeats):
            for k, (name, edits) in enumerate(DYNAMICS.items()):
                log = bp.run_lammps(deck(datafile, size, args.newton, **edits), work,
                                    f"d{k}_{rep}", 1,
                                    plugin_dir=args.plugin.parent if args.plugin else None)
                runs[name].append(bp.parse(log, STYLE))
    rows = []
    print(f"\n{'dynamics':<20} {'Pair ns':>8} {'step ns':>8} {'builds':>7} "
          f"{'contacts':>9} {'bridges':>8}   (per atom-step; per atom)")
    for name, ms in runs.items():
        per = ms[0].atoms * ms[0].steps
        row = {"dynamics": name, "edits": {k: list(v) for k, v in DYNAMICS[name].items()},
               "pair_ns": 1e9 * min(m.sections["Pair"] for m in ms) / per,
               "step_ns": 1e9 * min(m.loop_time for m in ms) / per,
               "neighbor_builds": ms[0].neighbor_builds,
               "contacts_per_atom": ms[0].contacts_per_atom,
               "bridges_per_atom": ms[0].bridges_per_atom,
               "cpu_share_min": min(m.cpu_share for m in ms)}
        rows.append(row)
        print(f"{name:<20} {row['pair_ns']:8.1f} {row['step_ns']:8.1f} "
              f"{row['neighbor_builds']:7d} {row['contacts_per_atom']:9.3f} "
              f"{row['bridges_per_atom']:8.3f}")
    elapsed = time.perf_counter() - t0
    print(f"# N = {natoms}, newton {args.newton}, {size.steps} steps, fastest of "
          f"{args.repeats}; {elapsed:.0f} s")
    if args.out:
        result = {"command": bp.command_line([sys.argv[0], *(argv or sys.argv[1:])]),
                  "machine": bp.machine(),
                  "plugin": bp.portable_path(args.plugin) if args.plugin else "installed",
                  "atoms": natoms, "newton": args.newton,
                  "steps": size.steps, "repeats": args.repeats, "elapsed_s": elapsed,
                  "rows": rows}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp_out = args.out.with_suffix(args.out.suffix + ".tmp")
        tmp_out.write_text(json.dumps(result, indent=1) + "\n")
        tmp_out.replace(args.out)
        print(f"# wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
