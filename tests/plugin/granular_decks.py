"""Decks of LAMMPS's own granular workflows with ``hertz/capillary`` swapped in.

The scenes are those a LAMMPS granular user starts from (the ``examples/granular``
decks): grains poured into an empty box with ``fix pour``, walls from ``fix
wall/gran``, ``delete_atoms`` and ``reset_atoms id``, restart files, ``fix
balance`` on several ranks, and friction from ``pair_style granular`` composed
with the bridges through ``hybrid/overlay``.  Runs go through
:func:`correctness_decks.run` (in this process, or under ``mpiexec``), and their
results come back through files that LAMMPS writes:

* ``<name>.trace``: one line per step from ``fix ave/time`` with the columns of
  :data:`TRACE_COLUMNS`,
* ``<name>.dump``: ``write_dump`` of ``id type radius x y z``, sorted by ID.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

Stage = list[str]

TRACE_COLUMNS = (
    "step",
    "atoms",
    "ke",
    "erot",
    "bridges",
    "ruptured",
    "formed",
    "dissipated",
    "overlap",
)
"""Columns of a trace: step, number of atoms, translational and rotational
kinetic energy, and ``c_ID[1..5]`` of ``compute pair hertz/capillary`` (bridges
now, ruptured, formed, dissipated energy, largest overlap in units of s_c)."""

COUNTS = ("atoms", "bridges", "ruptured", "formed")
"""Trace columns that equivalent runs must reproduce exactly."""

FC = 1.0
"""Bridge force of every type pair of the scenes."""

EPS = 0.05
"""Rupture energy of every type pair (s_c = EPS / FC = 0.05)."""


@dataclass(frozen=True)
class Scene:
    """Grains of two types poured into a box with a floor.

    Parameters
    ----------
    dimension
        2 (disks in the xy plane, gravity along -y) or 3 (spheres, gravity -z).
    per_type
        Grains ``fix pour`` inserts of each type.
    friction
        ``True``: contact mechanics from ``pair_style granular`` (Hertz with
        Mindlin friction and Tsuji damping) and the bridges from
        ``hertz/capillary`` with C = 0, through ``hybrid/overlay``.
    gravity
        Magnitude of gravity.
    seed
        Seed of the first ``fix pour`` (the second uses ``seed + 1``).
    """

    dimension: int = 3
    per_type: int = 100
    friction: bool = False
    gravity: float = 5.0
    seed: int = 4321

    @property
    def up(self) -> str:
        """Axis of the floor's normal."""
        return "z" if self.dimension == 3 else "y"


# diameters poured: type 1 small, type 2 large (ratio 1.4 of the means)
DIAMETERS = {1: (0.55, 0.75), 2: (0.85, 1.05)}
# C of Eq. 3 per type (exponent 3/2 in 3D, 1/2 in 2D)
HARDNESS = {3: (1e5, 2e5), 2: (3000.0, 6000.0)}
WIDTH = {3: 7.0, 2: 20.0}
HEIGHT = 14.0


def contact(scene: Scene) -> Stage:
    """The pair style, its coefficients and the neighbor settings of ``scene``."""
    c1, c2 = HARDNESS[scene.dimension]
    n = 1.5 if scene.dimension == 3 else 0.5
    if not scene.friction:
        return [
            f"pair_style hertz/capillary exponent {n}",
            f"pair_coeff * * {c1} {FC} {EPS}",
            f"pair_coeff 2 2 {c2} {FC} {EPS}",
            "neighbor 0.2 bin",
            "neigh_modify delay 0 every 1 check yes",
        ]
    return [
        "comm_modify vel yes",
        "pair_style hybrid/overlay granular hertz/capillary",
        "pair_coeff * * granular hertz/material 1e5 0.3 0.3 tangential mindlin NULL 1.0 0.5 "
        "damping tsuji",
        f"pair_coeff * * hertz/capillary 0.0 {FC} {EPS}",
        "neighbor 0.2 bin",
        "neigh_modify delay 0 every 1 check yes",
    ]


def box(scene: Scene) -> Stage:
    """An empty box with two atom types: periodic sideways, a floor and a lid."""
    w = WIDTH[scene.dimension]
    if scene.dimension == 3:
        geometry = [
            "dimension 3",
            "boundary p p f",
            f"region box block 0 {w} 0 {w} 0 {HEIGHT}",
        ]
    else:
        geometry = [
            "dimension 2",
            "boundary p f p",
            f"region box block 0 {w} 0 {HEIGHT} -0.5 0.5",
        ]
    return ["units lj", "atom_style sphere", "atom_modify map array", *geometry,
            "create_box 2 box"]


def fixes(scene: Scene) -> Stage:
    """Integration, gravity and the floor and lid (``fix wall/gran``, damped)."""
    vector = "0 0 -1" if scene.dimension == 3 else "0 -1 0"
    cmds = [
        "fix nve all nve/sphere",
        f"fix grav all gravity {scene.gravity} vector {vector}",
        "fix floor all wall/gran granular hertz/material 1e5 0.3 0.3 "
        f"tangential linear_nohistory 0.0 0.0 damping tsuji {scene.up}plane 0.0 {HEIGHT}",
        "timestep 0.001",
    ]
    if scene.dimension == 2:
        cmds.append("fix plane all enforce2d")
    return cmds


def pour(scene: Scene) -> Stage:
    """``fix pour`` of both types into the upper half of the box."""
    w = WIDTH[scene.dimension]
    lo, hi = 0.5 * HEIGHT, HEIGHT - 0.5
    if scene.dimension == 3:
        region = f"region ins block 0.5 {w - 0.5} 0.5 {w - 0.5} {lo} {hi}"
    else:
        region = f"region ins block 0.5 {w - 0.5} {lo} {hi} -0.5 0.5"
    cmds = [region]
    for t in (1, 2):
        dlo, dhi = DIAMETERS[t]
        cmds.append(
            f"fix pour{t} all pour {scene.per_type} {t} {scene.seed + t - 1} region ins "
            f"diam range {dlo} {dhi} dens 1.0 1.0"
        )
    return cmds


def observe(workdir: Path, name: str) -> Stage:
    """Computes and a per-step trace ``workdir/<name>.trace`` (:data:`TRACE_COLUMNS`).

    A trace defined before a ``run`` records the setup of that run too.
    """
    return [
        "compute cap all pair hertz/capillary",
        "compute ke all ke",
        "compute erot all erotate/sphere",
        "variable natoms equal atoms",
        *trace(workdir, name),
    ]


def trace(workdir: Path, name: str) -> Stage:
    """(Re)define the trace fix of :func:`observe`, writing ``workdir/<name>.trace``."""
    return [
        "fix trace all ave/time 1 1 1 v_natoms c_ke c_erot c_cap[1] c_cap[2] c_cap[3] "
        f"c_cap[4] c_cap[5] file {workdir / (name + '.trace')} format \" %.17g\"",
    ]


def snapshot(workdir: Path, name: str) -> Stage:
    """``write_dump`` of ``id type radius x y z`` into ``workdir/<name>.dump``."""
    return [
        f"write_dump all custom {workdir / (name + '.dump')} id type radius x y z "
        "modify sort id format float %.17g"
    ]


def poured(scene: Scene, workdir: Path, steps: int = 6000) -> Stage:
    """An empty box, filled by ``fix pour`` over ``steps`` steps, traced as ``pour``."""
    return [*box(scene), *contact(scene), *fixes(scene), *pour(scene),
            *observe(workdir, "pour"), f"run {steps}", "unfix pour1", "unfix pour2"]


def read_trace(path: Path) -> dict[str, NDArray[np.float64]]:
    """All rows of one trace file (a run's setup step included), by column."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    return {name: data[:, k] for k, name in enumerate(TRACE_COLUMNS)}


def read_dump(path: Path) -> dict[str, NDArray[np.float64]]:
    """A :func:`snapshot` dump by column, and the box bounds under ``"bounds"``."""
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("ITEM: BOX BOUNDS"))
    bounds = np.array([[float(v) for v in lines[k + 1 + d].split()[:2]] for d in range(3)])
    start = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS")) + 1
    header = lines[start - 1].split()[2:]
    table = np.array([[float(v) for v in line.split()] for line in lines[start:]], ndmin=2)
    out = {name: table[:, header.index(name)] for name in header}
    out["bounds"] = bounds
    return out


def separations(atoms: dict[str, NDArray[np.float64]], scene: Scene) -> NDArray[np.float64]:
    """Surface separations s = r - R_i - R_j of all pairs i < j, minimum image sideways."""
    dims = ("x", "y", "z")[: scene.dimension]
    pos = np.column_stack([atoms[d] for d in dims])
    length = atoms["bounds"][:, 1] - atoms["bounds"][:, 0]
    periodic = [True, True, False] if scene.dimension == 3 else [True, False]
    d = pos[:, None, :] - pos[None, :, :]
    for k, per in enumerate(periodic):
        if per:
            d[..., k] -= length[k] * np.round(d[..., k] / length[k])
    r = np.sqrt(np.einsum("abk,abk->ab", d, d))
    rad = atoms["radius"]
    iu = np.triu_indices(len(pos), k=1)
    return (r - rad[:, None] - rad[None, :])[iu]
