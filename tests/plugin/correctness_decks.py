"""LAMMPS decks, an (MPI) runner and output readers for ``test_correctness.py``.

Every deck string of the correctness tests lives here, built from small
parametrised pieces, so that the tests differ only in the parameters they
pass.  A run is a list of *stages*; every stage is executed in a fresh LAMMPS
instance (a restart test reads in stage 2 what stage 1 wrote).  Results are
exchanged through files only, written by LAMMPS itself (rank 0), so that
the same readers serve in-process runs and runs under ``mpiexec``:

* ``<name>.trace``: one line per time step from ``fix ave/time`` with the
  columns of :data:`TRACE_COLUMNS`,
* ``<name>.dump``: ``write_dump`` of per-atom data sorted by atom ID,
* ``<name>.box``: the box bounds and tilt written by ``print``,
* ``log<k>.lammps``: the LAMMPS log of stage ``k``.

Run as a script (``python correctness_decks.py spec.json``), the module
executes the stages of a JSON spec; this is how the tests use ``mpiexec``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

Stage = list[str]
"""LAMMPS commands executed, in order, in one fresh LAMMPS instance."""

Coeff = tuple[str, str, float, float, float]
"""One ``pair_coeff I J C Fc eps`` line."""

TRACE_COLUMNS = (
    "step",
    "epair",
    "bridges",
    "ruptured",
    "formed",
    "dissipated",
    "xy",
    "temp",
    "pxx",
    "pyy",
    "pxy",
)
"""Columns of a trace file: step, ``c_ID``, ``c_ID[1..4]``, the tilt ``xy``, the
temperature relative to the shear flow (``compute temp/deform``, which, unlike
the lab-frame kinetic energy, does not depend on when ``remap v`` wraps an
atom) and the virial stress components."""

DUMP_COLUMNS = ("id", "type", "proc", "radius", "x", "y", "xu", "yu", "vx", "vy")
"""Per-atom columns of a dump file."""

D_SMALL = 1.0 / 1.2
"""Diameter of the small disks (ratio 1.4 to the large ones, mean diameter 1)."""

D_LARGE = 1.4 / 1.2
"""Diameter of the large disks."""

LATTICE_DENSITY = 0.9
"""Number density of the hexagonal starting lattice (as ``lattice hex 0.9``)."""

MPI_TIMEOUT = 120.0
"""Seconds an ``mpiexec`` run may take before it counts as hung."""


# ------------------------------------------------------------------ deck pieces


@dataclass(frozen=True)
class Shear:
    """Parameters of the sheared, cohesive, bidisperse 2D system.

    A hexagonal lattice of ``2 * nx * ny`` sites (168 atoms by default, area
    fraction about 0.73) is filled 1:1 at random with small and large disks,
    given a small random velocity and sheared with ``fix deform xy erate``
    on a triclinic box (Lees-Edwards via ``remap v``).  Contacts present on
    the lattice start as bridges at step 0; shearing ruptures and forms
    hundreds more within a few hundred steps.

    Parameters
    ----------
    skin
        Neighbor skin.
    erate
        Engineering shear rate of ``fix deform``.
    flip
        ``flip yes`` (True) or ``flip no`` of ``fix deform``.
    newton
        Global ``newton`` setting.
    processors
        Argument of ``processors``.
    timestep
        Time step.
    nx, ny
        Lattice cells along x and y.
    coeffs
        ``pair_coeff`` lines ``(I, J, C, Fc, eps)``.
    exponent
        Exponent n of the repulsion.
    temperature
        Initial temperature (``velocity create``, geometric loop: rank independent).
    seed
        Seed of the random type assignment.
    flip_remap
        ``flip_remap yes`` (True, the default) or ``no`` of the pair style:
        the exact ``remap v`` at box flips, or plain LAMMPS.
    integrator
        Style of the time-integration fix: ``nve`` (velocity Verlet) or
        ``nve/gear`` (fifth-order Gear predictor-corrector).
    sort
        Arguments of ``atom_modify sort`` (``None``: the LAMMPS default).
    """

    skin: float = 0.3
    erate: float = 0.1
    flip: bool = True
    newton: bool = True
    processors: str = "* * 1"
    timestep: float = 0.01
    nx: int = 12
    ny: int = 7
    coeffs: tuple[Coeff, ...] = (("*", "*", 200.0, 1.0, 0.05),)
    exponent: float = 1.5
    temperature: float = 0.01
    seed: int = 12345
    flip_remap: bool = True
    integrator: str = "nve"
    sort: str | None = None


def shear_lattice(p: Shear) -> tuple[float, float, list[tuple[float, float, int]]]:
    """Sites and types of the sheared system.

    The atoms are created one by one (``create_atoms single``), so that atom
    IDs do not depend on the number of MPI ranks, as they would with
    ``create_atoms box``.

    Parameters
    ----------
    p
        System parameters.

    Returns
    -------
    tuple
        Box lengths ``lx``, ``ly`` and ``(x, y, type)`` per atom (ID = index + 1).
    """
    a = math.sqrt(2.0 / (LATTICE_DENSITY * math.sqrt(3.0)))
    dy = 0.5 * math.sqrt(3.0) * a
    nsites = 2 * p.nx * p.ny
    types = np.random.default_rng(p.seed).permutation([1, 2] * (nsites // 2))
    sites = [
        ((i + 0.25 + 0.5 * (j % 2)) * a, (j + 0.25) * dy)
        for j in range(2 * p.ny)
        for i in range(p.nx)
    ]
    return p.nx * a, 2 * p.ny * dy, [(x, y, int(t)) for (x, y), t in zip(sites, types, strict=True)]


def shear_system(p: Shear) -> Stage:
    """Box, atoms, radii and velocities of the sheared system (no interactions).

    Parameters
    ----------
    p
        System parameters.

    Returns
    -------
    Stage
        Commands up to, not including, the pair style.
    """
    lx, ly, atoms = shear_lattice(p)
    return [
        "units lj",
        "dimension 2",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p p p",
        f"newton {'on' if p.newton else 'off'}",
        f"processors {p.processors}",
        f"region box prism 0 {lx!r} 0 {ly!r} -0.5 0.5 0 0 0",
        "create_box 2 box",
        *(f"create_atoms {t} single {x!r} {y!r} 0.0" for x, y, t in atoms),
        f"set type 1 diameter {D_SMALL!r}",
        f"set type 2 diameter {D_LARGE!r}",
        "set group all density 1.0",
        f"velocity all create {p.temperature!r} 4928 loop geom",
    ]


def interaction(
    coeffs: Sequence[Coeff], exponent: float = 1.5, with_coeffs: bool = True,
    flip_remap: bool = True,
) -> Stage:
    """``pair_style hertz/capillary`` and its ``pair_coeff`` lines.

    Parameters
    ----------
    coeffs
        ``(I, J, C, Fc, eps)`` per ``pair_coeff`` line.
    exponent
        Exponent n.
    with_coeffs
        False gives the pair style alone (coefficients from a data file).
    flip_remap
        False switches the style's exact ``remap v`` at box flips off.

    Returns
    -------
    Stage
        The commands.
    """
    cmds = [f"pair_style hertz/capillary exponent {exponent!r}"
            + ("" if flip_remap else " flip_remap no")]
    if with_coeffs:
        cmds += [f"pair_coeff {i} {j} {c!r} {fc!r} {e!r}" for i, j, c, fc, e in coeffs]
    return cmds


def shear_dynamics(p: Shear) -> Stage:
    """Neighbor settings, time step and fixes of the sheared system.

    These are not (all) stored in restart files and are re-issued after
    ``read_restart``.

    Parameters
    ----------
    p
        System parameters.

    Returns
    -------
    Stage
        The commands.
    """
    return [
        *([f"atom_modify sort {p.sort}"] if p.sort is not None else []),
        f"neighbor {p.skin!r} bin",
        "neigh_modify every 1 delay 0 check yes",
        f"timestep {p.timestep!r}",
        f"fix integrate all {p.integrator}",
        f"fix shear all deform 1 xy erate {p.erate!r} remap v flip {'yes' if p.flip else 'no'}",
        "fix 2d all enforce2d",
        "thermo_modify norm no",
    ]


def shear_deck(p: Shear) -> Stage:
    """The complete, ready-to-run sheared system (without observers)."""
    return (
        shear_system(p)
        + interaction(p.coeffs, p.exponent, flip_remap=p.flip_remap)
        + shear_dynamics(p)
    )


def observe(workdir: Path, name: str) -> Stage:
    """``compute cp all pair hertz/capillary``, helpers, and a per-step trace file.

    Parameters
    ----------
    workdir
        Directory of the output files.
    name
        Trace file stem; the file is ``workdir/<name>.trace``.

    Returns
    -------
    Stage
        The commands (the compute and the trace fix are called ``cp``, ``trace``;
        ``tflow`` and ``pvir`` are the flow temperature and the virial).
    """
    return [
        "compute cp all pair hertz/capillary",
        "compute tflow all temp/deform",
        "compute pvir all pressure NULL virial",
        "variable xy equal xy",
        *trace(workdir, name),
    ]


def trace(workdir: Path, name: str) -> Stage:
    """(Re)define the trace fix of :func:`observe`, writing ``workdir/<name>.trace``.

    A newly defined trace also records the setup of the next run (a fix that
    continues from an earlier run does not).

    Parameters
    ----------
    workdir
        Directory of the output files.
    name
        Trace file stem.

    Returns
    -------
    Stage
        The commands (``unfix`` of a previous trace, if any, is up to the caller).
    """
    return [
        "fix trace all ave/time 1 1 1 c_cp c_cp[1] c_cp[2] c_cp[3] c_cp[4] v_xy c_tflow "
        "c_pvir[1] c_pvir[2] c_pvir[4] "
        f'file {workdir / name}.trace format " %.17g"',
    ]


def snapshot(workdir: Path, name: str) -> Stage:
    """Dump of the atoms (sorted by ID) and of the box.

    Parameters
    ----------
    workdir
        Directory of the output files.
    name
        File stem: ``<name>.dump`` and ``<name>.box``.

    Returns
    -------
    Stage
        The commands.
    """
    cols = " ".join(DUMP_COLUMNS)
    box = " ".join(f"$({v}:%.17g)" for v in ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi", "xy"))
    return [
        f"write_dump all custom {workdir / name}.dump {cols} modify sort id format float %.17g",
        f'print "{box}" file {workdir / name}.box screen no',
    ]


def cluster_system(
    nsmall: int, big_radius: float, small_radius: float, overlap: float, processors: str = "* * 1"
) -> Stage:
    """One big disk with a ring of ``nsmall`` small disks touching it.

    The big disk (type 1, atom 1) sits at (10, 15) in a 30 x 30 periodic box;
    the small ones (type 2) are placed on a ring at distance
    ``big_radius + small_radius - overlap`` from its centre.  Starting at
    rest with a slight overlap, every small disk stays in contact with the
    big one (the bridge force pulls it in, the repulsion pushes it back, and
    energy conservation keeps it from ever separating).

    Parameters
    ----------
    nsmall
        Number of small disks.
    big_radius, small_radius
        Radii.
    overlap
        Initial overlap of every big-small pair.
    processors
        Argument of ``processors``.

    Returns
    -------
    Stage
        Commands up to, not including, the pair style.
    """
    ring = big_radius + small_radius - overlap
    cmds = [
        "units lj",
        "dimension 2",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p p p",
        f"processors {processors}",
        "region box block 0 30 0 30 -0.5 0.5",
        "create_box 2 box",
        "create_atoms 1 single 10.0 15.0 0.0",
    ]
    for k in range(nsmall):
        phi = 2.0 * math.pi * k / nsmall
        cmds.append(
            f"create_atoms 2 single {10.0 + ring * math.cos(phi)!r} "
            f"{15.0 + ring * math.sin(phi)!r} 0.0"
        )
    return cmds + [
        f"set type 1 diameter {2.0 * big_radius!r}",
        f"set type 2 diameter {2.0 * small_radius!r}",
        "set group all density 1.0",
    ]


def data_system(path: Path, exponent: float = 1.5) -> Stage:
    """Read a 2D ``atom_style sphere`` data file after defining the pair style.

    No ``pair_coeff`` is issued: the coefficients must come from the file.

    Parameters
    ----------
    path
        Data file (from ``write_data``).
    exponent
        Exponent n of ``pair_style hertz/capillary``.

    Returns
    -------
    Stage
        The commands.
    """
    return [
        "units lj",
        "dimension 2",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p p p",
        *interaction([], exponent, with_coeffs=False),
        f"read_data {path}",
    ]


def cluster_dynamics(drift: float, timestep: float) -> Stage:
    """Move the whole cluster rigidly along +x at speed ``drift`` (NVE).

    Parameters
    ----------
    drift
        Initial x velocity of every atom.
    timestep
        Time step.

    Returns
    -------
    Stage
        The commands.
    """
    return [
        f"velocity all set {drift!r} 0.0 0.0",
        "neighbor 0.3 bin",
        "neigh_modify every 1 delay 0 check yes",
        f"timestep {timestep!r}",
        "fix nve all nve",
        "fix 2d all enforce2d",
        "thermo_modify norm no",
    ]


def pair_system(box: float, gap: float, skin: float, velocity: float = 0.0,
                atom_map: bool = True, axis: str = "x", at: float = 0.5,
                processors: str = "* * 1", integrator: str = "nve", timestep: float = 0.01,
                coeff: Coeff = ("*", "*", 100.0, 1.0, 0.05)) -> Stage:
    """Two unit-diameter disks at surface separation ``gap`` in a square periodic box.

    Parameters
    ----------
    box
        Box edge length (the box is [0, box]^2).
    gap
        Initial surface separation (negative: overlap).
    skin
        Neighbor skin.
    velocity
        The disks move apart along ``axis`` with relative speed ``2 * velocity``.
    atom_map
        Define an atom map (``atom_modify map array``); without one the style
        finds a partner that left the neighbor list by a search.
    axis
        ``"x"`` or ``"y"``: the line of centres.
    at
        Coordinate of disk 1 along ``axis`` (disk 2 is at ``at + 1 + gap``);
        the other coordinate is ``box / 2``.
    processors
        Argument of ``processors``.
    integrator
        Style of the time-integration fix (``nve`` or ``nve/gear``).
    timestep
        Time step.
    coeff
        The ``pair_coeff`` line ``(I, J, C, Fc, eps)``; exponent 1.5.

    Returns
    -------
    Stage
        A ready-to-run deck with the pair style (by default ``C = 100``,
        ``Fc = 1``, ``eps = 0.05``).
    """
    along = (at, at + 1.0 + gap)
    pos = [(a, 0.5 * box) if axis == "x" else (0.5 * box, a) for a in along]
    v = "vx" if axis == "x" else "vy"
    return [
        "units lj",
        "dimension 2",
        "atom_style sphere",
        *(["atom_modify map array"] if atom_map else []),
        "boundary p p p",
        f"processors {processors}",
        f"region box block 0 {box!r} 0 {box!r} -0.5 0.5",
        "create_box 1 box",
        *(f"create_atoms 1 single {x!r} {y!r} 0.0" for x, y in pos),
        "set group all diameter 1.0",
        "set group all density 1.0",
        "velocity all set 0.0 0.0 0.0",
        f"set atom 1 {v} {-velocity!r}",
        f"set atom 2 {v} {velocity!r}",
        *interaction([coeff]),
        f"neighbor {skin!r} bin",
        "neigh_modify every 1 delay 0 check yes",
        f"timestep {timestep!r}",
        f"fix integrate all {integrator}",
        "fix 2d all enforce2d",
        "thermo_modify norm no",
    ]


def bad_input_base(atom_style: str = "sphere", box: float = 10.0) -> Stage:
    """Two atoms of two types, 2D, no pair style yet (for the bad-input tests).

    Parameters
    ----------
    atom_style
        ``sphere`` (radius) or e.g. ``atomic`` (no radius).
    box
        Edge of the square periodic box.

    Returns
    -------
    Stage
        The commands.
    """
    cmds = [
        "units lj",
        "dimension 2",
        f"atom_style {atom_style}",
        "boundary p p p",
        f"region box block 0 {box!r} 0 {box!r} -0.5 0.5",
        "create_box 2 box",
        f"create_atoms 1 single {0.25 * box!r} {0.5 * box!r} 0.0",
        f"create_atoms 2 single {0.75 * box!r} {0.5 * box!r} 0.0",
    ]
    if atom_style == "sphere":
        return [*cmds, "set group all diameter 1.0"]
    return [*cmds, "mass * 1.0"]


# ----------------------------------------------------------------------- runner


def execute(
    stages: Sequence[Sequence[str]], workdir: Path, finalize: bool = False
) -> int:
    """Run ``stages`` in this process, each in a fresh LAMMPS instance.

    Parameters
    ----------
    stages
        Command lists; stage ``k`` logs to ``workdir/log<k>.lammps``.
    workdir
        Directory of the log files.
    finalize
        Call ``MPI_Finalize`` after the last stage (only in a process of its
        own, under ``mpiexec``: MPI cannot be used again afterwards).

    Returns
    -------
    int
        The MPI rank of this process.

    Raises
    ------
    Exception
        The LAMMPS error of a failing command.
    """
    import wetgran  # noqa: PLC0415  (deferred: loads MPI and LAMMPS)

    rank = 0
    for k, stage in enumerate(stages):
        lmp = wetgran.launch(log=str(workdir / f"log{k}.lammps"))
        try:
            rank = int(lmp.extract_setting("world_rank"))
            lmp.commands_list(list(stage))
        finally:
            lmp.close()
        if finalize and k == len(stages) - 1:
            lmp.finalize()  # after close(): only the MPI (and plugin) shutdown
    return rank


def run(stages: Sequence[Sequence[str]], workdir: Path, nprocs: int = 1) -> None:
    """Run ``stages`` on ``nprocs`` MPI ranks (1: in this process).

    Under ``mpiexec`` every rank finalises MPI and then leaves a marker
    ``done.<rank>``; a run counts as complete only if all markers exist.
    Without ``MPI_Finalize``, MPICH's ``mpiexec`` ends the job as soon as the
    first rank exits and SIGKILLs the others, which on a loaded machine may
    still be closing their output files: usually silently (exit code 0,
    truncated files), sometimes as "KILLED BY SIGNAL: 9".

    Parameters
    ----------
    stages
        Command lists, one fresh LAMMPS instance each.
    workdir
        Directory of the spec and log files.
    nprocs
        Number of MPI ranks; more than 1 runs ``mpiexec`` in a subprocess.

    Raises
    ------
    RuntimeError
        If the ``mpiexec`` run fails or a rank did not finish; the message
        has its output.  The ``mpiexec`` next to the running Python (the
        venv's) is preferred.
    TimeoutError
        If it takes longer than :data:`MPI_TIMEOUT`; the whole process group
        of ``mpiexec`` (launcher and ranks) is killed first.
    """
    workdir.mkdir(parents=True, exist_ok=True)
    if nprocs == 1:
        execute(stages, workdir)
        return
    spec = workdir / "spec.json"
    spec.write_text(json.dumps({"stages": [list(s) for s in stages], "workdir": str(workdir)}))
    markers = [workdir / f"done.{rank}" for rank in range(nprocs)]
    for marker in markers:
        marker.unlink(missing_ok=True)
    mpiexec = Path(sys.executable).parent / "mpiexec"
    launcher = str(mpiexec) if mpiexec.exists() else shutil.which("mpiexec") or "mpiexec"
    cmd = [launcher, "-n", str(nprocs), sys.executable, __file__, str(spec)]
    # a session of its own, so that a timeout can end the ranks too, not only mpiexec
    with subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ), start_new_session=True,
    ) as proc:
        try:
            stdout, stderr = proc.communicate(timeout=MPI_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            stdout, stderr = proc.communicate()
            raise TimeoutError(
                f"{' '.join(cmd)} took more than MPI_TIMEOUT = {MPI_TIMEOUT} s and was killed\n"
                f"stdout:\n{stdout[-4000:]}\nstderr:\n{stderr[-4000:]}"
            ) from None
    missing = [m.name for m in markers if not m.exists()]
    if proc.returncode != 0 or missing:
        raise RuntimeError(
            f"{' '.join(cmd)} failed with code {proc.returncode}"
            + (f", no marker {', '.join(missing)} (a rank did not finish)" if missing else "")
            + f"\nstdout:\n{stdout[-4000:]}\nstderr:\n{stderr[-4000:]}"
        )


# ---------------------------------------------------------------------- readers


def read_trace(*paths: Path) -> dict[str, NDArray[np.float64]]:
    """Read trace files (in order) into columns; a repeated step keeps its last line.

    Parameters
    ----------
    *paths
        Trace files of consecutive runs.

    Returns
    -------
    dict
        ``{column: array}`` for :data:`TRACE_COLUMNS`, sorted by step.
    """
    rows: dict[int, NDArray[np.float64]] = {}
    for path in paths:
        data = np.loadtxt(path, comments="#", ndmin=2)
        for row in data:
            rows[int(row[0])] = row
    table = np.array([rows[s] for s in sorted(rows)])
    return {name: table[:, k] for k, name in enumerate(TRACE_COLUMNS)}


def read_dump(path: Path) -> dict[str, NDArray[np.float64]]:
    """Read a :func:`snapshot` dump into columns (rows sorted by atom ID).

    Parameters
    ----------
    path
        Dump file.

    Returns
    -------
    dict
        ``{column: array}`` for :data:`DUMP_COLUMNS`.
    """
    lines = path.read_text().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")) + 1
    header = lines[start - 1].split()[2:]
    table = np.array([[float(v) for v in line.split()] for line in lines[start:]])
    return {name: table[:, header.index(name)] for name in DUMP_COLUMNS}


@dataclass(frozen=True)
class Box2D:
    """Periodic 2D (possibly tilted) box of a :func:`snapshot`.

    Parameters
    ----------
    lo
        ``(xlo, ylo)``.
    lx, ly
        Edge lengths.
    xy
        Tilt factor.
    """

    lo: tuple[float, float]
    lx: float
    ly: float
    xy: float = 0.0

    def images(self) -> NDArray[np.float64]:
        """The 3 x 3 periodic image shifts, shape (9, 2)."""
        return np.array(
            [(i * self.lx + j * self.xy, j * self.ly) for i, j in product((-1, 0, 1), repeat=2)]
        )


def read_box(path: Path) -> Box2D:
    """Read the box written by :func:`snapshot`."""
    xlo, xhi, ylo, yhi, _zlo, _zhi, xy = (float(v) for v in path.read_text().split())
    return Box2D(lo=(xlo, ylo), lx=xhi - xlo, ly=yhi - ylo, xy=xy)


def separations(atoms: dict[str, NDArray[np.float64]], box: Box2D) -> NDArray[np.float64]:
    """Surface separations ``s = r - R_i - R_j`` of all pairs, nearest periodic image.

    Parameters
    ----------
    atoms
        A dump from :func:`read_dump` (wrapped positions ``x``, ``y``).
    box
        Its box; the nearest of the 3 x 3 images is taken, which is exact for
        pairs closer than half the smallest box width.

    Returns
    -------
    numpy.ndarray
        ``s`` of every pair ``i < j`` (in dump order), flattened.
    """
    pos = np.column_stack([atoms["x"], atoms["y"]])
    rad = atoms["radius"]
    d = pos[:, None, None, :] - pos[None, :, None, :] + box.images()[None, None, :, :]
    r = np.sqrt(np.min(np.einsum("abkd,abkd->abk", d, d), axis=2))
    iu = np.triu_indices(len(pos), k=1)
    return (r - rad[:, None] - rad[None, :])[iu]


def main(argv: Sequence[str]) -> int:
    """Execute the stages of the JSON spec ``argv[0]`` (used under ``mpiexec``).

    MPI is finalised before the rank leaves its marker ``done.<rank>`` and
    exits (see :func:`run`).
    """
    spec = json.loads(Path(argv[0]).read_text())
    workdir = Path(spec["workdir"])
    rank = execute(spec["stages"], workdir, finalize=True)
    (workdir / f"done.{rank}").write_text("finished\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
