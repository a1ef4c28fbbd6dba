"""A/B of two builds of the plugin: the same decks, the same LAMMPS binary, interleaved.

``bench_pair.py`` measures the installed plugin against LAMMPS's own styles; this
script measures two builds of the plugin against each other, which is how a kernel
change is judged on a machine whose neighbours make single runs noisy.  Each case
is one of ``bench_pair``'s decks (the same pre-sheared packings at L = 20 and
L = 160, C = 1e4, n = 3/2, dt = 0.002, bridges) or the workflow's contact (n = 1/2,
C = 300, dt = 0.001), under ``newton on``/``off``, Verlet or Gear, with or
without ghost velocities.  Every (case, build) runs ``--repeats`` times, interleaved,
as a fresh ``lmp`` process of the wheel, the executable itself without the plugin
entry point: ``LAMMPS_PLUGIN_PATH`` names a directory that holds only the build.
The minimum over the repeats of the timed run's loop time and Pair time is reported
(interference only adds time), with the change of the new build against the old.
The decks print the final thermo output (step, atoms, ke, pe, press) to 17 digits;
``same`` says whether the two builds gave the same digits.

To build the old plugin, compile the old sources in the build directory and copy
the result, e.g. for the kernel before commit e8f6bd3::

    git checkout deb8b29 -- lammps_plugin && cmake --build build \\
        && cp build/wetgranplugin.so /tmp/old/ && git checkout HEAD -- lammps_plugin \\
        && cmake --build build
    .venv/bin/python benchmarks/bench_ab.py --old /tmp/old/wetgranplugin.so --repeats 9

``--new-kernel baseline`` runs the new build's baseline copy of its loops
(``WETGRAN_KERNEL``, see ``lammps_plugin/kernel_isa.h``), e.g. to see what a
CPU without x86-64-v3 gets.

No assertions: prints a table and writes ``--out`` (JSON; default
``benchmarks/results/bench_ab.json``).  The builds are recorded by name and by the
source commit of the new one, never by their paths.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import bench_pair as bp

from wetgran.engine import plugin_path

WORKFLOW_CONTACT = ("pair_style hertz/capillary exponent 0.5", "pair_coeff * * 300.0 1.0 0.01")
"""The workflow's default contact (n = 1/2, C = 300), run at dt = 0.001."""


@dataclass(frozen=True)
class Case:
    """One deck: size, newton setting, integrator, ghost velocities, contact."""

    length: float
    newton: str
    integrator: str = "nve"
    ghost_velocities: bool = True
    workflow_contact: bool = False

    @property
    def label(self) -> str:
        """Short description for the table."""
        parts = [f"L={self.length:g}", f"newton {self.newton}", self.integrator]
        if not self.ghost_velocities:
            parts.append("vel no")
        if self.workflow_contact:
            parts.append("n=1/2 C=300 dt=0.001")
        return ", ".join(parts)


CASES = tuple(
    [Case(L, newton) for L in (20.0, 160.0) for newton in ("off", "on")]
    + [Case(L, newton, ghost_velocities=False) for L in (20.0, 160.0) for newton in ("off", "on")]
    + [Case(L, newton, "nve/gear") for L in (20.0, 160.0) for newton in ("off", "on")]
    + [Case(20.0, "off", "nve/gear", False), Case(160.0, "off", "nve/gear", False)]
    + [Case(20.0, "off", "nve", False, True), Case(20.0, "off", "nve/gear", False, True),
       Case(160.0, "off", "nve", False, True)]
)
"""The cases of the A/B runs behind ``docs/validation/performance.md`` (its kernel section)."""


def deck(case: Case, datafile: Path, size: bp.Size) -> str:
    """``bench_pair``'s deck of ``case`` with the final thermo output to 17 digits."""
    text = bp.bench_deck(datafile, "hertz/capillary", size, case.integrator, case.newton,
                         0.0, case.ghost_velocities)
    if case.workflow_contact:
        for old, new in zip(bp.STYLES["hertz/capillary"], WORKFLOW_CONTACT, strict=True):
            text = text.replace(old, new)
        text = text.replace(f"timestep {bp.DT}", "timestep 0.001")
    text = text.replace("thermo_style custom step atoms ke\n",
                        "thermo_style custom step atoms ke pe press\n", 1)
    return text.replace("thermo_modify norm no", "thermo_modify norm no format float %.17g")


def run(case: Case, deck_text: str, workdir: Path, name: str,
        plugin_dir: Path, kernel: str | None = None) -> tuple[float, float, str]:
    """Loop time, Pair time and the last thermo line before the timed run's timing.

    ``kernel``: ``WETGRAN_KERNEL`` for this run (``None``: as in the environment).
    """
    saved = os.environ.get("WETGRAN_KERNEL")
    if kernel is not None:
        os.environ["WETGRAN_KERNEL"] = kernel
    try:
        log = bp.run_lammps(deck_text, workdir, name, plugin_dir=plugin_dir)
    finally:
        if saved is None:
            os.environ.pop("WETGRAN_KERNEL", None)
        else:
            os.environ["WETGRAN_KERNEL"] = saved
    m = bp.parse(log, case.label)
    timed = list(bp.LOOP.finditer(log))[1]
    thermo = log[:timed.start()].strip().splitlines()[-1].strip()
    return m.loop_time, m.sections.get("Pair", float("nan")), thermo


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old", type=Path, required=True, help="the old wetgranplugin.so")
    ap.add_argument("--new", type=Path, default=None,
                    help="the new wetgranplugin.so (default: the installed plugin)")
    ap.add_argument("--new-kernel", choices=("auto", "baseline", "x86-64-v3"), default=None,
                    help="WETGRAN_KERNEL for the new build's runs: which copy of its loops "
                         "(default: as in the environment)")
    ap.add_argument("--repeats", type=int, default=9, help="interleaved repeats (default 9)")
    ap.add_argument("--out", type=Path, default=bp.RESULTS / "bench_ab.json",
                    help="JSON output (default benchmarks/results/bench_ab.json)")
    args = ap.parse_args(argv)
    builds = {"old": args.old, "new": args.new or plugin_path()}
    for name, path in builds.items():
        if not path.is_file():
            print(f"bench_ab: --{name} {path} is not a file: give a built wetgranplugin.so",
                  file=sys.stderr)
            return 2

    with tempfile.TemporaryDirectory(prefix="wetgran-ab-") as tmp:
        work = Path(tmp)
        dirs = {}
        for name, path in builds.items():
            dirs[name] = work / f"plugin_{name}"
            dirs[name].mkdir()
            shutil.copy2(path, dirs[name] / "wetgranplugin.so")
        sizes = {s.length: s for s in bp.FULL}
        data = {length: bp.prepare(size, work)[0] for length, size in sizes.items()}
        decks = {case: deck(case, data[case.length], sizes[case.length]) for case in CASES}
        runs: dict[tuple[Case, str], list[tuple[float, float, str]]] = {}
        for rep in range(args.repeats):
            for k, case in enumerate(CASES):
                for name in builds:
                    runs.setdefault((case, name), []).append(
                        run(case, decks[case], work, f"case{k}_{name}_{rep}", dirs[name],
                            args.new_kernel if name == "new" else None))

    rows: list[dict[str, Any]] = []
    print(f"\n{'case':<48} {'old loop':>9} {'new loop':>9} {'change':>7} "
          f"{'old Pair':>9} {'new Pair':>9} {'change':>7}  same")
    for case in CASES:
        old, new = runs[(case, "old")], runs[(case, "new")]
        row = {"case": case.label, "old_loop": min(r[0] for r in old),
               "new_loop": min(r[0] for r in new), "old_pair": min(r[1] for r in old),
               "new_pair": min(r[1] for r in new),
               "same": all(r[2] == old[0][2] for r in old + new), "thermo": old[0][2]}
        rows.append(row)
        print(f"{case.label:<48} {row['old_loop']:>9.4f} {row['new_loop']:>9.4f} "
              f"{100 * (row['new_loop'] / row['old_loop'] - 1):>+6.1f}% "
              f"{row['old_pair']:>9.4f} {row['new_pair']:>9.4f} "
              f"{100 * (row['new_pair'] / row['old_pair'] - 1):>+6.1f}%  {row['same']}")
    if args.out:
        info = bp.machine()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"command": bp.command_line(
                                            None if argv is None
                                            else ["benchmarks/bench_ab.py", *argv]),
                                        "repeats": args.repeats, "machine": info,
                                        "new_kernel": args.new_kernel,
                                        "builds": {k: bp.portable_path(v)
                                                   for k, v in builds.items()},
                                        "rows": rows}, indent=1) + "\n")
        print(f"# wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
