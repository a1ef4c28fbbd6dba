"""Throughput of ``pair_style hertz/capillary`` against LAMMPS's granular Hertz styles.

All variants run side by side, one after another, on the same sheared 2D
bidisperse packing at phi = 0.8 (:func:`wetgran.simulate.packing.build_packing`, then
pre-sheared with bridges so that contacts and bridges exist), with the same
time step, neighbour settings (``neighbor 0.3 bin``,
``neigh_modify every 1 delay 0 check yes``), ``comm_modify vel yes``
(required by the granular styles) and Lees-Edwards shear
(``fix deform 1 all deform 1 xy erate 0.01 remap v flip yes``), each under a
``newton on`` and a ``newton off`` script:

``hertz/capillary``
    the wetgran plugin with bridges: exponent 1.5, C = 1e4, Fc = 1, eps = 0.01;
``hertz/capillary dry``
    the same without bridges (eps = 0): the same force law as the two below;
``gran/hertz/history``
    frictionless and undamped: kn = 1e4, kt = 0, gamma_n = gamma_t = 0, xmu = 0
    (the reference of the ratios);
``granular``
    ``pair_coeff * * hertz 1e4 0 tangential linear_nohistory 0 0``;
``zero``
    the floor, ``pair_style zero <2 R_max>`` (the cutoff of the dry styles): a
    neighbour list, communication and the fixes, no force;
``hertz/capillary nve/gear``
    ``hertz/capillary`` with ``fix nve/gear`` instead of ``fix nve`` (Gear
    against Verlet per step, same pair style).

With ``kn = C`` the three dry styles compute the same force,
``kn sqrt(R_i R_j / (R_i + R_j)) delta^1.5``: their trajectories agree (checked
below from the final kinetic energy).  Every measurement is a fresh ``lmp``
process (the wheel's executable, which loads the plugin itself) under
``mpiexec``, that reads the pre-sheared state, runs ``warmup`` steps and then
``steps`` timed steps; the time is LAMMPS's own ``Loop time`` of the timed run,
and the throughput is ``atoms * steps / Loop time`` (atom-steps per second).
LAMMPS also reports the CPU share of the run (``% CPU use``): the CPU-time
throughput ``atoms * steps / (Loop time * CPU share)`` is the number to use on
a machine shared with other work, and the ratios are formed from it.  Where
the time goes is LAMMPS's own breakdown (Pair, Neigh, Comm, Modify, Output,
Other, in per cent of the loop time).  Repeats are interleaved over the
variants and newton settings, and the median is reported.  Finally (``--part
mpi``) the 2-rank MPI speed-up of ``hertz/capillary`` at the largest size.

``--part 3d`` measures the same way, in its own file ``bench_pair_3d.json``, sheared
packings of spheres (phi = 0.58, N = 524 and 30 462): the frictionless styles above,
and wetgran's frictional scene, ``hybrid/overlay granular hertz/capillary`` with
mu = 0.3, against ``granular`` alone (``pair_scene_3d.py``; about 5 minutes, 8 with
``--repeats 5``, ``--quick`` under a minute).

Run from the project root (about 5-8 minutes; ``--quick``: about a minute)::

    nice .venv/bin/python benchmarks/bench_pair.py [--quick] [--repeats 3]
    nice .venv/bin/python benchmarks/bench_pair.py --part 3d [--quick]

No assertions: it prints a table and writes ``benchmarks/results/bench_pair.json``
(the numbers of ``docs/validation/performance.md``).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import lammps
from pair_scene_3d import (
    EARLY,
    EARLY_TOLERANCE,
    FRICTIONLESS_3D,
    GOALS,
    SAME_TRAJECTORY_3D,
    SCENE_COST,
    SHADOW,
    friction_styles,
    print_scenes,
)

from wetgran.engine import lammps_version, mpi_library, plugin_path
from wetgran.params import ModelParams, granular_contact
from wetgran.simulate.packing import build_packing

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
"""Where every benchmark writes its latest result, ``<bench>.json``."""
BIN = Path(sys.executable).parent
REFERENCE = "gran/hertz/history"

PHI = 0.8
SEED = 1
DT = 0.002
SKIN = 0.3
RATE = 0.01
PRESHEAR_RATE = 0.1

HARDNESS = 1.0e4
"""C of hertz/capillary and kn of the granular styles."""

NEWTONS = ("on", "off")
"""``newton`` settings of the scripts."""

FLOOR = "zero"
"""The floor: ``pair_style zero`` with the cutoff of the dry styles."""

STYLES: dict[str, list[str]] = {
    "hertz/capillary": ["pair_style hertz/capillary exponent 1.5",
                        f"pair_coeff * * {HARDNESS} 1.0 0.01"],
    "hertz/capillary dry": ["pair_style hertz/capillary exponent 1.5",
                            f"pair_coeff * * {HARDNESS} 0.0 0.0"],
    "gran/hertz/history": [f"pair_style gran/hertz/history {HARDNESS} 0.0 0.0 0.0 0.0 0",
                           "pair_coeff * *"],
    "granular": ["pair_style granular",
                 f"pair_coeff * * hertz {HARDNESS} 0.0 tangential linear_nohistory 0.0 0.0"],
    FLOOR: ["pair_style zero {cutoff:.10g}", "pair_coeff * *"],
}
"""Pair style commands of every benchmarked style (``{cutoff}``: 2 R_max of the packing)."""

VARIANTS: dict[str, tuple[str, str, bool]] = {
    "hertz/capillary": ("hertz/capillary", "nve", True),
    "hertz/capillary dry": ("hertz/capillary dry", "nve", True),
    "gran/hertz/history": ("gran/hertz/history", "nve", True),
    "granular": ("granular", "nve", True),
    FLOOR: (FLOOR, "nve", True),
    "hertz/capillary nve/gear": ("hertz/capillary", "nve/gear", True),
    "hertz/capillary vel no": ("hertz/capillary", "nve", False),
    "hertz/capillary nve/gear vel no": ("hertz/capillary", "nve/gear", False),
    "zero vel no": (FLOOR, "nve", False),
}
"""Measured variants: name -> (style of :data:`STYLES`, integrator, ghost velocities).

The granular styles need the velocities of ghost atoms (``comm_modify vel
yes``), so every variant has them; ``hertz/capillary`` does not (its forces
depend on positions only): the ``vel no`` variants are what its own decks
run (``inputs/shear_setup.lmp``), with the floor of the same setting."""


@dataclass(frozen=True)
class Size:
    """One system size and its run lengths.

    Attributes
    ----------
    length : float
        Box side (N ~ length^2 at phi = 0.8 in 2D, ~ length^3 at phi = 0.58 in 3D).
    warmup : int
        Untimed steps before the timed run.
    steps : int
        Timed steps.
    preshear_strain : float
        Strain of the pre-shear with bridges at rate ``PRESHEAR_RATE``.
    """

    length: float
    warmup: int
    steps: int
    preshear_strain: float


FULL = (Size(20.0, 2000, 20000, 0.5), Size(160.0, 200, 1000, 0.2))
QUICK = (Size(20.0, 500, 5000, 0.2), Size(40.0, 200, 1500, 0.2))

# ------------------------------------------------------------------ 3D (--part 3d)

PHI_3D = 0.58
"""Volume fraction of the sphere packings of ``--part 3d``."""

FULL_3D = (Size(8.0, 1000, 10000, 0.5), Size(31.0, 100, 500, 0.2))
QUICK_3D = (Size(8.0, 200, 2000, 0.2), Size(12.0, 100, 1000, 0.2))

MODEL_3D = ModelParams(C=HARDNESS, exponent=1.5, Fc=1.0, eps=0.01, friction=0.3, dimension=3)
"""The model of ``hertz/capillary`` (:data:`STYLES`) with friction mu = 0.3, in 3D."""

FRICTION = granular_contact(MODEL_3D)
"""The granular contacts wetgran runs for it (:func:`wetgran.params.granular_contact`):
``kn = C`` (exponent 3/2), ``kt = Fc / delta_c``, restitution 1 (no damping)."""

FRICTION_STYLES = friction_styles(FRICTION, MODEL_3D.Fc, MODEL_3D.eps)
"""Pair commands of the frictional variants (:func:`pair_scene_3d.friction_styles`)."""

VARIANTS_3D = {**{name: VARIANTS[name] for name in FRICTIONLESS_3D},
               **{name: (name, "nve/sphere", True) for name in FRICTION_STYLES}}
"""Measured variants of ``--part 3d``, as :data:`VARIANTS`: the frictionless ones of the
2D table, then the frictional ones, which rotate (``fix nve/sphere``, as wetgran's
granular runs of spheres)."""


@dataclass
class Measurement:
    """One timed run, parsed from the LAMMPS log.

    Attributes
    ----------
    atoms, steps, procs : int
        As in LAMMPS's ``Loop time of T on P procs for S steps with N atoms``.
    loop_time : float
        Wall-clock seconds of the timed run.
    cpu_share : float
        LAMMPS's ``% CPU use`` / 100 of the timed run.
    sections : dict of str to float
        Average seconds per rank in Pair, Neigh, Comm, Output, Modify, Other.
    neighbor_builds : int
        Neighbour list builds during the timed run.
    ke_final : float
        Kinetic energy at the end (same trajectory check).
    ke_early : float
        Kinetic energy at the first thermo output of the warm-up after its start: after
        ``early`` steps (17 digits) in a deck with ``early`` set, else at its end.
    contacts_per_atom, bridges_per_atom : float
        Mean contacts (``compute contact/atom``) and, for hertz/capillary,
        bridges per particle at the end.
    """

    atoms: int
    steps: int
    procs: int
    loop_time: float
    cpu_share: float
    sections: dict[str, float] = field(default_factory=dict)
    neighbor_builds: int = 0
    ke_final: float = float("nan")
    ke_early: float = float("nan")
    contacts_per_atom: float = float("nan")
    bridges_per_atom: float = float("nan")

    @property
    def throughput(self) -> float:
        """Atom-steps per second of wall-clock time."""
        return self.atoms * self.steps / self.loop_time

    @property
    def cpu_throughput(self) -> float:
        """Atom-steps per second of CPU time (per rank, summed over ranks)."""
        return self.atoms * self.steps / (self.loop_time * self.cpu_share * self.procs)


# ------------------------------------------------------------------ decks


def header(datafile: Path, newton: str = "off", ghost_velocities: bool = True,
           dimension: int = 2) -> list[str]:
    """Common set-up: spheres read from ``datafile`` (relative to the work directory),
    in the plane (``dimension`` 2, disks) or in 3D."""
    return [
        "units lj", f"dimension {dimension}", "atom_style sphere", "boundary p p p",
        f"newton {newton}", f"comm_modify vel {'yes' if ghost_velocities else 'no'}",
        f"read_data {datafile.name}",
    ]


def pair_lines(style: str, cutoff: float) -> list[str]:
    """The pair commands of ``style`` (of :data:`STYLES` or :data:`FRICTION_STYLES`);
    ``cutoff`` is that of the floor."""
    return [line.format(cutoff=cutoff) for line in (STYLES | FRICTION_STYLES)[style]]


def plane(dimension: int) -> list[str]:
    """``fix enforce2d`` in 2D, nothing in 3D."""
    return ["fix plane all enforce2d"] if dimension == 2 else []


def dynamics(integrator: str = "nve", dimension: int = 2) -> list[str]:
    """Integrator (``fix integrate all <integrator>``) and Lees-Edwards shear."""
    return [
        f"neighbor {SKIN} bin", "neigh_modify every 1 delay 0 check yes",
        f"timestep {DT}", f"fix integrate all {integrator}",
        f"fix 1 all deform 1 xy erate {RATE} remap v flip yes",
        *plane(dimension), "thermo_modify norm no",
    ]


def preshear_deck(datafile: Path, outfile: Path, size: Size, dimension: int = 2) -> str:
    """Shear the relaxed packing with bridges so that contacts and bridges exist."""
    steps = round(size.preshear_strain / (PRESHEAR_RATE * DT))
    lines = header(datafile, dimension=dimension) + STYLES["hertz/capillary"] + [
        f"neighbor {SKIN} bin", "neigh_modify every 1 delay 0 check yes", f"timestep {DT}",
        # streaming profile of the shear flow, then Lees-Edwards shear
        f"velocity all ramp vx 0.0 $({PRESHEAR_RATE}*ly) y $(ylo) $(yhi) sum yes units box",
        "fix integrate all nve", f"fix 1 all deform 1 xy erate {PRESHEAR_RATE} remap v flip yes",
        *plane(dimension),
        "thermo_modify norm no", f"thermo {steps}", f"run {steps}",
        # back to the benchmark rate: rescale the streaming profile
        f"velocity all ramp vx 0.0 $({RATE - PRESHEAR_RATE}*ly) y $(ylo) $(yhi) sum yes "
        "units box",
        f"write_data {outfile.name} nocoeff",
    ]
    return "\n".join(lines) + "\n"


def bench_deck(datafile: Path, style: str, size: Size, integrator: str = "nve",
               newton: str = "off", cutoff: float = 0.0, ghost_velocities: bool = True,
               dimension: int = 2, early: int = 0) -> str:
    """Warm-up, timed run, then contact (and bridge) counts in a ``run 0``.

    ``cutoff`` is the cutoff of the floor style (unused by the others).  ``early > 0``
    prints the kinetic energy to 17 digits every ``early`` steps of the warm-up (for the
    check of identical trajectories: ``ke_early`` of :class:`Measurement`).
    """
    warmup = ([f"thermo {early}", "thermo_modify format float %.17g", f"run {size.warmup}",
               f"thermo {size.steps}"] if early
              else [f"thermo {size.steps}", f"run {size.warmup}"])
    lines = (header(datafile, newton, ghost_velocities, dimension) + pair_lines(style, cutoff)
             + dynamics(integrator, dimension)) + [
        "thermo_style custom step atoms ke", "thermo_modify norm no", *warmup,
        f"run {size.steps}",
        "compute cn all contact/atom", "compute cnsum all reduce sum c_cn",
        "variable z equal c_cnsum/atoms",
    ]
    pair = pair_lines(style, cutoff)
    if any("hertz/capillary" in line for line in pair):
        first = " 1" if pair[0].count("hertz/capillary") > 1 else ""  # of two instances
        lines += [f"compute bridges all pair hertz/capillary{first}",
                  "variable zb equal 2.0*c_bridges[1]/atoms",
                  "thermo_style custom step atoms ke v_z v_zb"]
    else:
        lines += ["thermo_style custom step atoms ke v_z"]
    lines += ["thermo_modify norm no", "run 0 post no"]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ running


LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
CPU = re.compile(r"^(\S+)% CPU use with", re.M)
SECTION = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|([^\n]*)$", re.M)
BUILDS = re.compile(r"^Neighbor list builds = (\d+)", re.M)
SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")
"""Sections of LAMMPS's timing breakdown."""


LMP_BINARY = Path(lammps.__file__).resolve().parent / "lmp"
"""The wheel's LAMMPS executable itself, without the plugin entry point of ``BIN/lmp``."""


def run_lammps(deck: str, workdir: Path, name: str, procs: int = 1,
               plugin_dir: Path | None = None) -> str:
    """Run ``deck`` with ``mpiexec -n procs lmp`` in ``workdir``; return the log text.

    ``plugin_dir``: run :data:`LMP_BINARY` with only the plugin build in that
    directory (``LAMMPS_PLUGIN_PATH``) instead of the installed plugin.
    """
    deck_file = workdir / f"{name}.lmp"
    log_file = workdir / f"{name}.log"
    deck_file.write_text(deck)
    lmp = BIN / "lmp" if plugin_dir is None else LMP_BINARY
    cmd = [str(BIN / "mpiexec"), "-n", str(procs), str(lmp), "-in", str(deck_file),
           "-log", str(log_file), "-screen", "none"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    if plugin_dir is not None:
        env["LAMMPS_PLUGIN_PATH"] = str(plugin_dir)
        mpi = mpi_library()
        if mpi is not None:
            env["LD_LIBRARY_PATH"] = f"{mpi.parent}:{env.get('LD_LIBRARY_PATH', '')}"
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True,
                          timeout=1800)
    if proc.returncode != 0:
        tail = log_file.read_text()[-2000:] if log_file.exists() else proc.stderr[-2000:]
        raise RuntimeError(f"LAMMPS failed ({' '.join(cmd)}):\n{tail}")
    return log_file.read_text()


def parse(log: str, style: str) -> Measurement:
    """The timed run (the second ``Loop time`` block) of a benchmark log."""
    loops = list(LOOP.finditer(log))
    if len(loops) < 3:
        raise RuntimeError(f"{style}: expected 3 runs in the log, found {len(loops)}")
    timed, after = loops[1], loops[2]
    block = log[timed.start():after.start()]
    sections = {}
    for match in SECTION.finditer(block):
        cells = [c.strip() for c in match.group(2).split("|")]
        sections[match.group(1)] = float(cells[1])  # avg time over ranks
    cpu = CPU.search(block)
    builds = BUILDS.search(block)
    rows = _thermo_rows(log[timed.end():after.start()])
    row = rows[-1] if rows else None
    warmup = _thermo_rows(log[:loops[0].start()])
    m = Measurement(
        atoms=int(timed.group(4)), steps=int(timed.group(3)), procs=int(timed.group(2)),
        loop_time=float(timed.group(1)), cpu_share=float(cpu.group(1)) / 100 if cpu else 1.0,
        sections=sections, neighbor_builds=int(builds.group(1)) if builds else 0,
    )
    if len(warmup) > 1:  # step 0, the first output, ..., the end of the warm-up
        m.ke_early = warmup[1][2]
    if row:
        m.ke_final = row[2]
        if len(row) > 3:
            m.contacts_per_atom = row[3]
        if len(row) > 4:
            m.bridges_per_atom = row[4]
    return m


def _thermo_rows(text: str) -> list[list[float]]:
    """Numeric columns of the thermo lines (``step atoms ke ...``) in ``text``."""
    rows = []
    for line in text.splitlines():
        if re.match(r"^\s*\d+\s+\d+\s+[-+0-9.eE]+", line):
            try:
                rows.append([float(v) for v in line.split()])
            except ValueError:
                continue
    return rows


def machine() -> dict[str, Any]:
    """nproc, CPU model, load, versions, source commit: what every benchmark records.

    No absolute path: the plugin is named by :func:`portable_path`.
    """
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    flags = ""
    try:
        text = Path("/proc/cpuinfo").read_text()
        flags = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    except OSError:
        pass
    simd = [f for f in ("sse4_2", "avx", "avx2", "avx512f", "fma") if f" {f}" in flags]
    return {
        "nproc": os.cpu_count(), "cpu_model": model, "simd": simd,
        "platform": platform.platform(), "python": platform.python_version(),
        "lammps": lammps_version(), "wetgran": package_version("wetgran"),
        "plugin": portable_path(plugin_path()), "commit": source_commit(),
        "wetgran_kernel": os.environ.get("WETGRAN_KERNEL", "auto"),
        "loadavg_start": list(os.getloadavg()),
    }


def package_version(name: str) -> str:
    """The installed version of the distribution ``name``, ``unknown`` if none."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def portable_path(path: str | Path) -> str:
    """``path`` without the machine's directories, for a results file.

    Relative to the repository if it is inside it; inside the Python environment
    (the installed plugin) as ``<env>/...``; anywhere else only its name.
    """
    path = Path(path).resolve()
    for base, prefix in ((ROOT, ""), (Path(sys.prefix).resolve(), "<env>/")):
        try:
            return prefix + path.relative_to(base).as_posix()
        except ValueError:
            continue
    return path.name


def command_line(argv: list[str] | None = None) -> str:
    """The command that ran, ``python benchmarks/<script>.py ...``, without absolute paths."""
    args = sys.argv if argv is None else argv
    words = ["python"]
    for word in args:
        if "=" in word and word.startswith("--"):
            key, value = word.split("=", 1)
            words.append(f"{key}={portable_path(value)}" if Path(value).is_absolute()
                         else word)
        else:
            words.append(portable_path(word) if Path(word).is_absolute() else word)
    return " ".join(words)


def source_commit() -> str:
    """Git commit of this checkout, ``+dirty`` if the plugin sources differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "lammps_plugin",
                                "CMakeLists.txt"], cwd=ROOT, capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


# ------------------------------------------------------------------ main


FLOOR_CUTOFF: dict[float, float] = {}
"""Cutoff of the floor per box length: 2 R_max of the packing, set by :func:`prepare`."""


def prepare(size: Size, workdir: Path, dimension: int = 2) -> tuple[Path, int]:
    """Build the packing of ``size`` (at :data:`PHI` in 2D, :data:`PHI_3D` in 3D) and
    pre-shear it; return the data file and N.

    Also records the floor's cutoff in :data:`FLOOR_CUTOFF`.
    """
    t0 = time.perf_counter()
    phi = PHI if dimension == 2 else PHI_3D
    packing = build_packing(phi, size.length, SEED, dimension=dimension)
    FLOOR_CUTOFF[size.length] = 2.0 * float(packing.radii.max())
    tag = f"L{size.length:g}" if dimension == 2 else f"3d_L{size.length:g}"
    relaxed = packing.write_data(workdir / f"relaxed_{tag}.data")
    sheared = workdir / f"sheared_{tag}.data"
    procs = min(2, os.cpu_count() or 1)
    run_lammps(preshear_deck(relaxed, sheared, size, dimension), workdir, f"preshear_{tag}",
               procs=procs)
    print(f"# {dimension}D, L = {size.length:g}: N = {packing.n}, packing + pre-shear (strain "
          f"{size.preshear_strain:g} at rate {PRESHEAR_RATE:g}) in "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    return sheared, packing.n


RETRY_DEADLINE = [float("inf")]
"""``time.perf_counter()`` after which contended runs are no longer repeated."""


def measure(deck: str, workdir: Path, name: str, procs: int, style: str,
            min_cpu_share: float, retries: int) -> list[Measurement]:
    """Run one measurement; run it again (up to ``retries`` times, and only before
    :data:`RETRY_DEADLINE`) while the share of the CPU that LAMMPS got is below
    ``min_cpu_share`` (other work on the machine, or time stolen by the hypervisor).

    Returns every run made, the last one last.
    """
    runs = []
    for attempt in range(retries + 1):
        runs.append(parse(run_lammps(deck, workdir, f"{name}_a{attempt}", procs), style))
        if runs[-1].cpu_share >= min_cpu_share or time.perf_counter() > RETRY_DEADLINE[0]:
            break
    return runs


def bench_styles(size: Size, sheared: Path, repeats: int, workdir: Path, min_cpu_share: float,
                 retries: int, dimension: int = 2) -> dict[str, dict[str, list[Measurement]]]:
    """Time every variant (of :data:`VARIANTS`, in 3D of :data:`VARIANTS_3D`) under every
    newton setting ``repeats`` times (interleaved)."""
    variants = VARIANTS if dimension == 2 else VARIANTS_3D
    early = 0 if dimension == 2 else EARLY
    results: dict[str, dict[str, list[Measurement]]] = {
        newton: {variant: [] for variant in variants} for newton in NEWTONS}
    cutoff = FLOOR_CUTOFF[size.length]
    for rep in range(repeats):
        for newton in NEWTONS:
            for variant, (style, integrator, vel) in variants.items():
                tag = variant.replace("/", "_").replace(" ", "_")
                prefix = "" if dimension == 2 else "3d_"
                name = f"{prefix}L{size.length:g}_newton{newton}_{tag}_{rep}"
                deck = bench_deck(sheared, style, size, integrator, newton, cutoff, vel,
                                  dimension, early)
                results[newton][variant] += measure(deck, workdir, name, 1, variant,
                                                    min_cpu_share, retries)
    return results


def bench_mpi(size: Size, sheared: Path, repeats: int, workdir: Path, min_cpu_share: float,
              retries: int) -> dict[int, list[Measurement]]:
    """hertz/capillary on 1 and 2 ranks (interleaved) on the pre-sheared state."""
    out: dict[int, list[Measurement]] = {1: [], 2: []}
    for rep in range(repeats):
        for procs in (1, 2):
            out[procs] += measure(bench_deck(sheared, "hertz/capillary", size), workdir,
                                  f"mpi{procs}_L{size.length:g}_{rep}", procs,
                                  "hertz/capillary", min_cpu_share, retries)
    return out


def median(values: list[float]) -> float:
    """Median of a non-empty list."""
    return float(statistics.median(values))


def summarise(ms: list[Measurement], min_cpu_share: float,
              statistic: str = "median") -> dict[str, Any]:
    """One style at one size: the medians of its runs, or its fastest run.

    Only the runs that got at least ``min_cpu_share`` of the CPU enter when there
    are any (``contended`` is then false); otherwise all runs do.  ``statistic``
    ``"best"`` reports the run with the highest CPU-time throughput (every number
    from that one run): on a VM whose neighbours slow a run without taking its
    CPU share (shared caches and memory bandwidth), the fastest of interleaved
    repeats is the closest to the cost of the code itself.
    """
    good = [m for m in ms if m.cpu_share >= min_cpu_share]
    use = good or ms
    if statistic == "best":
        use = [max(use, key=lambda m: m.cpu_throughput)]
    return {
        "atoms": ms[0].atoms, "steps": ms[0].steps, "procs": ms[0].procs,
        "statistic": statistic,
        "throughput": median([m.throughput for m in use]),
        "cpu_throughput": median([m.cpu_throughput for m in use]),
        "loop_time": median([m.loop_time for m in use]),
        "cpu_share": median([m.cpu_share for m in use]),
        "runs_used": len(use), "contended": not good,
        "cpu_time": median([m.loop_time * m.cpu_share * m.procs for m in use]),
        "sections": {k: median([m.sections.get(k, 0.0) for m in use]) for k in SECTIONS},
        "percent": {k: median([100.0 * m.sections.get(k, 0.0) / m.loop_time for m in use])
                    for k in SECTIONS},
        "neighbor_builds": ms[0].neighbor_builds,
        "ke_final": ms[0].ke_final,
        "contacts_per_atom": ms[0].contacts_per_atom,
        "bridges_per_atom": ms[0].bridges_per_atom,
        "runs": [asdict(m) | {"throughput": m.throughput, "cpu_throughput": m.cpu_throughput}
                 for m in ms],
    }


def floor_of(variant: str) -> str:
    """The floor of ``variant``: the :data:`FLOOR` variant with the same ghost velocities."""
    vel = VARIANTS[variant][2]
    return next(name for name, (style, _, v) in VARIANTS.items() if style == FLOOR and v == vel)


def print_styles(table: dict[str, dict[str, dict[str, Any]]]) -> None:
    """The side-by-side table; adds to ``table`` the CPU-time ratios against the
    reference and the floor, the nanoseconds per atom-step, and Gear against Verlet."""
    print()
    print(f"{'newton':<6} {'size':<6} {'N':>6} {'variant':<32} {'CPU Mat-st/s':>12} "
          f"{'/gran':>6} {'/floor':>6} {'CPU':>5} {'ns/at-st':>8} {'-floor':>7} "
          + " ".join(f"{k[:5] + '%':>6}" for k in SECTIONS if k != "Output")
          + f" {'z':>5} {'z_b':>5}")
    for newton, sizes in table.items():
        for size_key, variants in sizes.items():
            ref = variants[REFERENCE]
            for variant, s in variants.items():
                if variant.startswith("_"):
                    continue
                floor = variants[floor_of(variant)]
                s["cpu_ratio"] = s["cpu_throughput"] / ref["cpu_throughput"]
                s["ratio"] = s["throughput"] / ref["throughput"]
                s["cpu_ratio_floor"] = s["cpu_throughput"] / floor["cpu_throughput"]
                s["ns_per_atom_step"] = 1e9 / s["cpu_throughput"]
                s["ns_above_floor"] = s["ns_per_atom_step"] - 1e9 / floor["cpu_throughput"]
                pct = " ".join(f"{s['percent'][k]:>6.1f}" for k in SECTIONS if k != "Output")
                print(f"{newton:<6} {size_key:<6} {s['atoms']:>6} {variant:<32} "
                      f"{s['cpu_throughput'] / 1e6:>12.3f} {s['cpu_ratio']:>6.2f} "
                      f"{s['cpu_ratio_floor']:>6.2f} {s['cpu_share']:>5.2f} "
                      f"{s['ns_per_atom_step']:>8.1f} {s['ns_above_floor']:>7.1f} {pct} "
                      f"{s['contacts_per_atom']:>5.2f} {s['bridges_per_atom']:>5.2f}"
                      f"{'  (contended)' if s.get('contended') else ''}")
            dry = [variants[k]["ke_final"] for k in ("hertz/capillary dry", REFERENCE, "granular")]
            spread = (max(dry) - min(dry)) / abs(dry[1])
            variants["_dry_final_ke_spread"] = spread
            verlet, gear = variants["hertz/capillary"], variants["hertz/capillary nve/gear"]
            steps = verlet["steps"]
            per_step = {"nve_us": 1e6 * verlet["cpu_time"] / steps,
                        "gear_us": 1e6 * gear["cpu_time"] / gear["steps"]}
            per_step["ratio"] = per_step["gear_us"] / per_step["nve_us"]
            per_step["modify_us"] = {
                k: 1e6 * v["sections"]["Modify"] * v["cpu_share"] / v["steps"]
                for k, v in (("nve", verlet), ("gear", gear))}
            variants["_gear_vs_nve"] = per_step
            print(f"{newton:<6} {size_key:<6} final KE of the 3 dry styles (same force law): "
                  f"{', '.join(f'{v:.10g}' for v in dry)} (relative spread {spread:.1e}); "
                  f"CPU us/step nve {per_step['nve_us']:.2f}, nve/gear "
                  f"{per_step['gear_us']:.2f}: gear/nve {per_step['ratio']:.2f}")


def print_mpi(mpi: dict[str, Any]) -> None:
    """The MPI speed-up line."""
    one, two = mpi["ranks"]["1"], mpi["ranks"]["2"]
    print(f"\nMPI: hertz/capillary at N = {one['atoms']}: 1 rank "
          f"{one['throughput'] / 1e6:.3f}, 2 ranks {two['throughput'] / 1e6:.3f} "
          f"Matom-step/s: speed-up {mpi['speedup_2_ranks']:.2f} (CPU share "
          f"{one['cpu_share']:.2f} / {two['cpu_share']:.2f})"
          f"{'  (contended)' if one.get('contended') or two.get('contended') else ''}")


def write_result(path: Path, result: dict[str, Any]) -> None:
    """Write the benchmark's ``result`` as indented JSON to ``path`` and say so."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"# wrote {path}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smaller systems and shorter runs (under a minute)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per measurement")
    parser.add_argument("--statistic", choices=("median", "best"), default="median",
                        help="per variant, the median of the repeats (default) or the "
                             "fastest repeat (for a VM with noisy neighbours)")
    parser.add_argument("--part", choices=("all", "styles", "mpi", "3d"), default="all",
                        help="measure only the style table or only the MPI speed-up; the "
                             "result is merged into an existing --out file; 3d: the 3D "
                             "and frictional scenes (pair_scene_3d.py), in their own file")
    parser.add_argument("--min-cpu-share", type=float, default=0.9,
                        help="a run that got less of the CPU (machine busy) is repeated "
                             "(default 0.9)")
    parser.add_argument("--retries", type=int, default=1,
                        help="repeats of a run with too small a CPU share (default 1)")
    parser.add_argument("--retry-budget", type=float, default=150.0,
                        help="seconds after the start after which no run is repeated "
                             "(default 150, keeps the benchmark near 5 minutes)")
    parser.add_argument("--out", type=Path, default=None,
                        help="JSON output (default benchmarks/results/bench_pair.json, "
                             "with --part 3d bench_pair_3d.json)")
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep decks and logs in this directory")
    args = parser.parse_args(argv)
    dimension = 3 if args.part == "3d" else 2
    if args.out is None:
        args.out = RESULTS / ("bench_pair.json" if dimension == 2 else "bench_pair_3d.json")
    sizes = (QUICK if args.quick else FULL) if dimension == 2 else (
        QUICK_3D if args.quick else FULL_3D)
    start = time.perf_counter()
    RETRY_DEADLINE[0] = start + args.retry_budget
    info = machine()
    command = command_line() if argv is None else "bench_pair.main()"
    print(f"# {info['cpu_model']}, nproc {info['nproc']}, LAMMPS {info['lammps']}, "
          f"load average {info['loadavg_start'][0]:.2f}", flush=True)
    if info["loadavg_start"][0] > 0.5:
        print("# WARNING: the machine is busy (load average > 0.5): timings are noisy",
              flush=True)

    result: dict[str, Any] = {}
    if args.part != "all" and args.out.exists():
        result = json.loads(args.out.read_text())
    tmp_ctx = tempfile.TemporaryDirectory(prefix="wetgran-bench-")
    workdir = Path(tmp_ctx.name)
    try:
        sheared = {}
        for size in sizes if args.part != "mpi" else sizes[-1:]:
            sheared[size] = prepare(size, workdir, dimension)[0]
        if args.part in ("all", "styles", "3d"):
            table: dict[str, dict[str, Any]] = {newton: {} for newton in NEWTONS}
            for size in sizes:
                res = bench_styles(size, sheared[size], args.repeats, workdir,
                                   args.min_cpu_share, args.retries, dimension)
                for newton in NEWTONS:
                    table[newton][f"L={size.length:g}"] = {
                        variant: summarise(ms, args.min_cpu_share, args.statistic)
                        for variant, ms in res[newton].items()}
            result["results"] = table
            result["styles_machine"] = info
        if args.part in ("all", "mpi"):
            big = sizes[-1]
            mpi = bench_mpi(big, sheared[big], args.repeats, workdir, args.min_cpu_share,
                            args.retries)
            ranks = {str(p): summarise(ms, args.min_cpu_share, args.statistic)
                     for p, ms in mpi.items()}
            result["mpi"] = {"size": asdict(big), "ranks": ranks,
                             "speedup_2_ranks": ranks["2"]["throughput"]
                             / ranks["1"]["throughput"], "machine": info}
        if args.keep:
            shutil.copytree(workdir, args.keep, dirs_exist_ok=True)
    finally:
        tmp_ctx.cleanup()

    if "results" in result and dimension == 3:
        result["verdicts"] = print_scenes(result["results"])
    elif "results" in result:
        print_styles(result["results"])
    if "mpi" in result:
        print_mpi(result["mpi"])
    info["loadavg_end"] = list(os.getloadavg())
    elapsed = time.perf_counter() - start
    print(f"# total {elapsed:.0f} s; load average at end {info['loadavg_end'][0]:.2f}")
    result.update({
        "machine": info, "command": command, "part": args.part, "quick": args.quick,
        "repeats": args.repeats, "statistic": args.statistic, "elapsed_s": elapsed,
        "settings": {"phi": PHI, "seed": SEED, "dt": DT, "skin": SKIN, "rate": RATE,
                     "preshear_rate": PRESHEAR_RATE, "sizes": [asdict(s) for s in sizes],
                     "styles": STYLES, "variants": VARIANTS, "newtons": NEWTONS,
                     "reference": REFERENCE, "floor": FLOOR, "floor_cutoff": FLOOR_CUTOFF,
                     "min_cpu_share": args.min_cpu_share, "retries": args.retries,
                     "retry_budget_s": args.retry_budget},
    })
    if dimension == 3:
        result["settings"].update({
            "dimension": 3, "phi": PHI_3D, "variants": VARIANTS_3D, "floor": None,
            "styles": {style: pair_lines(style, 0.0) for style, _, _ in VARIANTS_3D.values()},
            "model": asdict(MODEL_3D), "friction": asdict(FRICTION), "early": EARLY,
            "same_trajectory": SAME_TRAJECTORY_3D, "early_tolerance": EARLY_TOLERANCE,
            "scene_cost": SCENE_COST, "shadow": SHADOW, "goals": GOALS})
    write_result(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
