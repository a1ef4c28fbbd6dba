"""Initial packings of the 1:1 bidisperse disk mixture of the paper.

A packing at packing fraction ``phi`` in a square periodic box of side ``L``
is made in two steps:

1. *random placement*: ``N`` disks (:func:`~wetgran.params.n_particles`, half
   of radius ``R_s``, half of ``R_l``) are placed uniformly at random, without
   overlaps, in a larger box where the packing fraction is only
   :data:`PHI_START` (fewer overlaps to resolve, no jamming on the way);
2. *compression*: the LAMMPS deck ``inputs/compress.lmp`` shrinks that box
   affinely to ``L`` with ``fix deform`` while the dry disks repel each other
   (``hertz/capillary`` with ``eps = 0``) under viscous damping, then relaxes
   the packing at fixed box until the kinetic energy per disk is below
   ``ke_tol``, and writes it.

Units are those of the paper: the mean diameter ``D = R_s + R_l``, the mass
per area ``rho`` (``m_i = pi rho R_i^2``) and the capillary force ``F_c``.
The same seed gives the same packing, to the last bit, on one MPI rank.

Packings of spheres
-------------------
With ``dimension=3`` the same two steps make a packing of the 1:1 mixture of
*spheres* in a cubic periodic box ``[0, L)^3``: ``phi`` is the volume fraction
``sum_i (4/3) pi R_i^3 / L^3`` (below :data:`~wetgran.constants.PHI_RCP_3D`),
``rho`` the mass per volume (``m_i = (4/3) pi rho R_i^3``), and
``compress.lmp`` runs with ``dimension 3`` (no ``fix enforce2d``).
Close to random close packing (``phi`` above about 0.83 at L = 20) the
compression may jam, and the relaxation then ends at ``relax_max`` steps with
a :class:`UserWarning`.

:func:`~wetgran.params.radii` and :func:`~wetgran.params.n_particles` are
defined in :mod:`wetgran.params` and re-exported here.

Masses in 2D
------------
With ``atom_style sphere`` the density column of a LAMMPS data file is a mass
per *sphere volume*, ``m = density * 4/3 pi R^3``, in 2D as in 3D (checked for
LAMMPS 22 Jul 2025: ``read_data`` of diameter 1, density 1 gives
``m = pi/6``, not ``pi/4``).  :meth:`Packing.write_data` therefore writes
``density = 3 rho / (4 R)``, so that any deck reading the file gets
``m = pi rho R^2``; ``compress.lmp`` additionally sets the masses with
``set ... density/disc``.

>>> from wetgran.simulate.packing import build_packing
>>> packing = build_packing(0.8, 20.0, seed=1)        # doctest: +SKIP
>>> packing.n, round(packing.phi_realised, 4)         # doctest: +SKIP
(396, 0.7991)
>>> packing.write_data("packing.data")                # doctest: +SKIP
"""

from __future__ import annotations

import math
import numbers
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..constants import PHI_RCP, PHI_RCP_3D, PHI_SHEAR_BANDS
from ..decks import deck_path, set_variables
from ..engine import launch
from ..params import (
    interaction_cutoff,
    n_particles,
    radii,
    realised_phi,
)

__all__ = [
    "PHI_START",
    "PHI_START_3D",
    "Packing",
    "build_packing",
    "n_particles",
    "radii",
    "random_placement",
]

PHI_START = 0.35
"""Packing fraction of the random placement before compression."""

PHI_START_3D = 0.25
"""Volume fraction of the random placement of spheres before compression."""

_MAX_PLACEMENT_ROUNDS = 10_000
_TRIALS = 32


# ----------------------------------------------------------------------- packing


@dataclass(frozen=True, eq=False)
class Packing:
    """A packing of disks in a square periodic box ``[0, length)^2`` (spheres in a cube
    ``[0, length)^3`` for ``dimension = 3``).

    The arrays are read-only; the object is immutable.  Equality is not
    defined (compare the arrays with :func:`numpy.array_equal`).

    Attributes
    ----------
    positions : ndarray of float, shape (n, dimension)
        Disk centres, inside ``[0, length)``; row ``k`` is atom ID ``k + 1``.
    radii : ndarray of float, shape (n,)
        Disk radii.
    types : ndarray of int, shape (n,)
        LAMMPS atom types: 1 for small, 2 for large disks.
    length : float
        Side of the square box.
    phi_realised : float
        Packing fraction ``sum_i pi R_i^2 / length^2`` of these disks.
    seed : int
        Seed of the random placement.
    n : int
        Number of disks.
    density : float
        Mass per area ``rho``; the masses are ``pi rho R_i^2`` (3D: mass per volume,
        ``(4/3) pi rho R_i^3``).
    dimension : int
        2 (disks) or 3 (spheres).
    """

    positions: NDArray[np.float64]
    radii: NDArray[np.float64]
    types: NDArray[np.int64]
    length: float
    phi_realised: float
    seed: int
    n: int
    density: float = 1.0
    dimension: int = 2

    def __post_init__(self) -> None:
        for name, dtype in (("positions", np.float64), ("radii", np.float64),
                            ("types", np.int64)):
            arr = np.array(getattr(self, name), dtype=dtype)  # a private copy
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.positions.shape != (self.n, self.dimension) or self.radii.shape != (self.n,) \
                or self.types.shape != (self.n,):
            raise ValueError(f"inconsistent packing arrays: positions {self.positions.shape}, "
                             f"radii {self.radii.shape}, types {self.types.shape} for n = "
                             f"{self.n}; each must hold one row per disk")

    @property
    def masses(self) -> NDArray[np.float64]:
        """Disk masses ``pi rho R_i^2`` (spheres: ``(4/3) pi rho R_i^3``)."""
        if self.dimension == 3:
            return 4.0 / 3.0 * math.pi * self.density * self.radii**3
        return math.pi * self.density * self.radii**2

    def max_overlap(self) -> float:
        """Largest overlap ``R_i + R_j - r_ij`` of any pair (0 if no disks touch).

        Uses minimum-image distances in the periodic box.
        """
        _pairs, _distance, overlap = self.pair_overlaps()
        if len(overlap) == 0:
            return 0.0
        return max(0.0, float(overlap.max()))

    def pair_overlaps(self) -> tuple[NDArray[np.intp], NDArray[np.float64],
                                     NDArray[np.float64]]:
        """The pairs closer than ``2 R_large``, their distances and overlaps.

        Uses minimum-image distances in the periodic box.

        Returns
        -------
        pairs : ndarray of int, shape (m, 2)
            Indices ``i < j`` of the pairs whose centres are closer than twice the
            largest radius.
        distance : ndarray of float, shape (m,)
            Their centre distances ``r_ij``.
        overlap : ndarray of float, shape (m,)
            ``R_i + R_j - r_ij``: positive for the pairs in contact.
        """
        pos = np.mod(self.positions, self.length)
        pos[pos >= self.length] = 0.0  # np.mod may round up to length
        tree = cKDTree(pos, boxsize=self.length)
        pairs = tree.query_pairs(2.0 * float(self.radii.max()), output_type="ndarray")
        d = _minimum_image(pos[pairs[:, 0]] - pos[pairs[:, 1]], self.length)
        distance = _norm(d)
        overlap = self.radii[pairs[:, 0]] + self.radii[pairs[:, 1]] - distance
        return pairs, distance, overlap

    def write_data(self, path: str | Path) -> Path:
        """Write the packing as a LAMMPS data file for ``atom_style sphere`` in 2D.

        The box is triclinic with zero tilt (ready for Lees-Edwards shear with
        ``fix deform ... xy``), ``[0, length]^2 x [-0.5, 0.5]``.  The density
        column is ``3 rho / (4 R)`` so that LAMMPS, which multiplies it by the
        sphere volume ``4/3 pi R^3``, sets the disk mass ``pi rho R^2``.  Numbers
        are written with ``repr`` and read back bit for bit.  Spheres
        (``dimension = 3``): the box is ``[0, length]^3`` and the density column
        ``rho``, the sphere mass ``(4/3) pi rho R^3``.

        Parameters
        ----------
        path
            File to write (parent directories must exist).

        Returns
        -------
        Path
            ``path``.
        """
        return _write_data(Path(path), self.positions, self.radii, self.types, self.length,
                           self.density,
                           f"wetgran packing: n {self.n} length {self.length!r} phi "
                           f"{self.phi_realised!r} seed {self.seed}")


def _minimum_image(d: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    return d - length * np.rint(d / length)


def _norm(d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Lengths of the rows of ``d`` (2 or 3 columns; ``np.hypot`` for 2)."""
    if d.shape[1] == 2:
        return np.hypot(d[:, 0], d[:, 1])
    return np.sqrt(np.sum(d * d, axis=1))


def _write_data(path: Path, positions: NDArray[np.float64], radii_: NDArray[np.float64],
                types: NDArray[np.int64], length: float, density: float, title: str) -> Path:
    """Write an ``atom_style sphere`` data file (see :meth:`Packing.write_data`); the
    number of columns of ``positions`` is the dimension."""
    def num(x: Any) -> str:
        return repr(float(x))

    if positions.shape[1] == 3:
        return _write_data_3d(path, positions, radii_, types, length, density, title)

    lines = [
        f"LAMMPS data file: {title}",
        "",
        f"{len(radii_)} atoms",
        f"{int(types.max()) if len(types) else 2} atom types",
        "",
        f"0.0 {num(length)} xlo xhi",
        f"0.0 {num(length)} ylo yhi",
        "-0.5 0.5 zlo zhi",
        "0.0 0.0 0.0 xy xz yz",
        "",
        "Atoms # sphere",
        "",
    ]
    lines += [
        f"{k + 1} {int(t)} {num(2.0 * r)} {num(0.75 * density / r)} {num(x)} {num(y)} 0.0"
        for k, (t, r, (x, y)) in enumerate(zip(types, radii_, positions, strict=True))
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def _write_data_3d(path: Path, positions: NDArray[np.float64], radii_: NDArray[np.float64],
                   types: NDArray[np.int64], length: float, density: float,
                   title: str) -> Path:
    """The data file of spheres in the cube ``[0, length]^3`` (density column ``rho``)."""
    def num(x: Any) -> str:
        return repr(float(x))

    lines = [f"LAMMPS data file: {title}", "", f"{len(radii_)} atoms",
             f"{int(types.max()) if len(types) else 2} atom types", ""]
    lines += [f"0.0 {num(length)} {a}lo {a}hi" for a in "xyz"]
    lines += ["0.0 0.0 0.0 xy xz yz", "", "Atoms # sphere", ""]
    lines += [
        f"{k + 1} {int(t)} {num(2.0 * r)} {num(density)} {num(x)} {num(y)} {num(z)}"
        for k, (t, r, (x, y, z)) in enumerate(zip(types, radii_, positions, strict=True))
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------- validation


def _validate(phi: float, length: float, seed: int, size_ratio: float, mean_diameter: float,
              density: float, C: float, exponent: float, eps: float, Fc: float,
              dimension: int = 2, allow_jammed: bool = False) -> None:
    """Check the arguments of :func:`build_packing` (see there)."""
    for name, value in (("phi", phi), ("length", length), ("size_ratio", size_ratio),
                        ("mean_diameter", mean_diameter), ("density", density), ("C", C),
                        ("exponent", exponent), ("eps", eps), ("Fc", Fc)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                or not math.isfinite(value):
            raise ValueError(f"{name} = {value!r} is not a finite number; "
                             f"pass a float, e.g. {name}=1.0")
    if dimension not in (2, 3):
        raise ValueError(f"dimension = {dimension!r} is not one of 2, 3: the particles are "
                         "disks (2) or spheres (3); choose e.g. dimension=2")
    if allow_jammed:
        if not 0.0 < phi < 1.0:
            raise ValueError(f"phi = {phi!r} is outside (0, 1): even a packing allowed to "
                             "jam needs a packing fraction between 0 and 1; choose e.g. "
                             "phi=0.7")
    elif dimension == 3 and not 0.0 < phi < PHI_RCP_3D:
        raise ValueError(f"phi = {phi!r} is outside (0, {PHI_RCP_3D}) for dimension = 3: the "
                         "volume fraction must be positive and below the jamming fraction "
                         f"({PHI_RCP_3D}, measured with this compression by "
                         "benchmarks/bench_jamming.py) of the bidisperse spheres; choose e.g. "
                         "phi=0.58")
    elif dimension == 2 and not 0.0 < phi < PHI_RCP:
        raise ValueError(f"phi = {phi!r} is outside (0, {PHI_RCP}): the packing fraction must "
                         f"be positive and below random close packing ({PHI_RCP}) of the "
                         "bidisperse disks; choose e.g. phi=0.8")
    if dimension == 2 and phi < PHI_SHEAR_BANDS:
        warnings.warn(f"phi = {phi!r} is below {PHI_SHEAR_BANDS}: sheared disks may condense "
                      "into counter-moving shear bands, so the yield stress is history "
                      "dependent (paper, Fig. 3)", UserWarning, stacklevel=3)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed = {seed!r} is not a non-negative integer; choose e.g. seed=1")
    for name, value in (("size_ratio", size_ratio),):
        if value < 1.0:
            raise ValueError(f"{name} = {value!r} is outside [1, inf): R_large/R_small must "
                             "be at least 1; choose e.g. size_ratio=1.4")
    for name, value in (("mean_diameter", mean_diameter), ("density", density), ("C", C),
                        ("exponent", exponent)):
        if not value > 0.0:
            raise ValueError(f"{name} = {value!r} is outside (0, inf): it must be positive; "
                             f"choose e.g. {name}=1.0")
    if eps < 0.0 or Fc < 0.0 or (eps > 0.0 and Fc == 0.0):
        raise ValueError(f"eps = {eps!r}, Fc = {Fc!r}: both must be non-negative and Fc > 0 "
                         "if eps > 0; choose e.g. eps=0.01, Fc=1.0")
    cutoff = interaction_cutoff(size_ratio, mean_diameter, eps, Fc)
    if not length > 4.0 * cutoff:
        raise ValueError(f"length = {length!r} is outside ({4.0 * cutoff:.4g}, inf): the box "
                         f"must exceed 4 x the interaction cutoff 2 R_large + eps/Fc = "
                         f"{cutoff:.4g}; choose e.g. length={math.ceil(4.0 * cutoff + 1.0)}")


# ------------------------------------------------------------ random placement


def random_placement(radii_: NDArray[np.float64], box: float,
                     rng: np.random.Generator, dimension: int = 2) -> NDArray[np.float64]:
    """Place disks uniformly at random in a periodic square box without overlaps
    (spheres in a periodic cube for ``dimension = 3``).

    All centres are drawn at once; of every overlapping pair the disk with the
    larger index becomes a candidate for a new position.  Then, round after
    round, every candidate draws :data:`_TRIALS` uniform positions and takes
    the first that overlaps no settled disk; of two candidates whose new
    positions overlap, the one with the larger index tries again in the next
    round.  The result depends only on the state of ``rng``.

    Parameters
    ----------
    radii_
        Disk radii, shape ``(n,)``.
    box
        Side of the periodic box.
    rng
        Random generator (consumed).
    dimension
        2 (disks, the default) or 3 (spheres).

    Returns
    -------
    ndarray of float, shape (n, dimension)
        Centres in ``[0, box)``.

    Raises
    ------
    RuntimeError
        If candidates remain after many rounds (the box is too full).
    """
    radii_ = np.asarray(radii_, dtype=float)
    n = len(radii_)
    reach = 2.0 * float(radii_.max())
    pos = rng.uniform(0.0, box, size=(n, dimension))
    candidates = _overlap_losers(pos, np.arange(n), radii_, box, reach)
    for _ in range(_MAX_PLACEMENT_ROUNDS):
        if len(candidates) == 0:
            return pos
        settled = np.ones(n, dtype=bool)
        settled[candidates] = False
        settled_idx = np.flatnonzero(settled)
        trials = rng.uniform(0.0, box, size=(len(candidates), _TRIALS, dimension))
        owner = np.repeat(candidates, _TRIALS)
        bad = np.zeros(len(owner), dtype=bool)
        if len(settled_idx):
            near = cKDTree(trials.reshape(-1, dimension), boxsize=box).sparse_distance_matrix(
                cKDTree(pos[settled_idx], boxsize=box), reach, output_type="ndarray")
            hit = near["v"] < radii_[owner[near["i"]]] + radii_[settled_idx[near["j"]]]
            bad[near["i"][hit]] = True
        free = ~bad.reshape(len(candidates), _TRIALS)
        placed = free.any(axis=1)
        first = free.argmax(axis=1)
        moved = candidates[placed]
        pos[moved] = trials[placed, first[placed]]
        losers = _overlap_losers(pos, moved, radii_, box, reach)
        candidates = np.union1d(candidates[~placed], losers)
    raise RuntimeError(f"random placement of {n} disks in a box of side {box:g} still "
                       f"overlaps after {_MAX_PLACEMENT_ROUNDS} rounds: lower PHI_START")


def _overlap_losers(pos: NDArray[np.float64], subset: NDArray[np.intp],
                    radii_: NDArray[np.float64], box: float, reach: float) -> NDArray[np.intp]:
    """Of every overlapping pair within ``subset``, the larger index (sorted, unique)."""
    if len(subset) < 2:
        return np.zeros(0, dtype=np.intp)
    pairs = cKDTree(pos[subset], boxsize=box).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, dtype=np.intp)
    a, b = subset[pairs[:, 0]], subset[pairs[:, 1]]
    d = _minimum_image(pos[a] - pos[b], box)
    hit = _norm(d) < radii_[a] + radii_[b]
    return np.unique(np.maximum(a[hit], b[hit]))


# ------------------------------------------------------------------ compression


def build_packing(
    phi: float,
    length: float,
    seed: int,
    *,
    size_ratio: float = 1.4,
    mean_diameter: float = 1.0,
    density: float = 1.0,
    C: float = 300.0,
    exponent: float = 0.5,
    eps: float = 0.0,
    Fc: float = 1.0,
    workdir: str | Path | None = None,
    deck_vars: dict[str, Any] | None = None,
    dimension: int = 2,
    allow_jammed: bool = False,
) -> Packing:
    """Build a relaxed random packing of the 1:1 bidisperse disk mixture.

    Parameters
    ----------
    phi
        Target packing fraction, in ``(0, 0.84)``; the realised one differs by
        the rounding of ``N`` to an even number (see
        :func:`~wetgran.params.n_particles`).
    length
        Side of the square periodic box; must exceed 4 interaction cutoffs
        ``2 R_large + eps / Fc``.
    seed
        Seed of the random placement (:func:`numpy.random.default_rng`).
    size_ratio
        ``R_large / R_small``.
    mean_diameter
        Mean diameter ``D = R_small + R_large``.
    density
        Mass per area ``rho``: ``m_i = pi rho R_i^2``.
    C, exponent
        Hardness and exponent of the repulsion ``C_ij delta^n`` used during the
        compression (Eq. 3 of the paper: ``n = 1/2``).
    eps, Fc
        Capillary parameters of the run that will use the packing; they only
        enter the check of ``length`` against the cutoff (the compression
        itself is dry).
    workdir
        Directory that keeps ``loose.data`` (the random placement),
        ``compress.data`` (the packing written by LAMMPS) and ``compress.log``;
        a temporary directory, deleted afterwards, when ``None``.
    deck_vars
        Extra variables for ``compress.lmp`` (e.g. ``{"compress_steps": 4000}``).
    dimension
        2 (disks, the default) or 3: spheres in a cube, ``phi`` the volume fraction in
        ``(0, PHI_RCP_3D)`` (:data:`~wetgran.constants.PHI_RCP_3D`) and ``density`` the
        mass per volume (module docstring).
    allow_jammed
        Lift the bound of random close packing: ``phi`` may be anywhere in ``(0, 1)``
        and the packing may jam.  For the measurement of the jamming fraction
        itself (:mod:`wetgran.simulate.jamming`); a run never sets it.

    Returns
    -------
    Packing

    Raises
    ------
    ValueError
        For ``phi`` outside ``(0, 0.84)``, a box of at most 4 cutoffs, a negative
        seed or non-positive parameters; the message names the value, the
        allowed range and a fix.
    RuntimeError
        If LAMMPS does not give the disks the masses ``pi rho R^2``.

    Warns
    -----
    UserWarning
        For ``phi < 0.54``, where shear bands make the yield stress history
        dependent, and if the relaxation ends before the kinetic energy per
        disk is below ``ke_tol``.
    """
    _validate(phi, length, seed, size_ratio, mean_diameter, density, C, exponent, eps, Fc,
              dimension, allow_jammed)
    extra = {"dimension": 3} if dimension == 3 else {}
    args = (float(phi), float(length), int(seed), float(size_ratio), float(mean_diameter),
            float(density), float(C), float(exponent), {**extra, **(deck_vars or {})})
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="wetgran-packing-") as tmp:
            return _build(*args, Path(tmp))
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    return _build(*args, workdir)


def _build(phi: float, length: float, seed: int, size_ratio: float, mean_diameter: float,
           density: float, C: float, exponent: float, deck_vars: dict[str, Any],
           workdir: Path) -> Packing:
    """Random placement and compression in ``workdir`` (arguments already checked)."""
    dim = int(deck_vars.get("dimension", 2))
    r_small, r_large = radii(size_ratio, mean_diameter)
    n = n_particles(phi, length, size_ratio, mean_diameter, dim)
    types = np.repeat(np.array([1, 2], dtype=np.int64), n // 2)
    radius = np.where(types == 1, r_small, r_large)

    # loose random placement at PHI_START (or at phi itself if that is lower)
    phi_now = realised_phi(n, length, size_ratio, mean_diameter, dim)
    if dim == 2:
        box = length * math.sqrt(phi_now / min(PHI_START, phi_now))
    else:  # spheres: start at a lower volume fraction, PHI_START of the 3D scale
        box = length * (phi_now / min(PHI_START_3D, phi_now)) ** (1.0 / 3.0)
    rng = np.random.default_rng(seed)
    loose = random_placement(radius, box, rng, dim)
    loose_file = _write_data(workdir / "loose.data", loose, radius, types, box, density,
                             f"wetgran loose placement: n {n} box {box!r} seed {seed}")

    out_file = workdir / "compress.data"
    variables: dict[str, Any] = {
        "datafile": str(loose_file), "outfile": str(out_file), "length": length,
        "density": density, "C": C, "exponent": exponent, **deck_vars,
    }
    lmp = launch(log=str(workdir / "compress.log"))
    try:
        set_variables(lmp, variables)
        lmp.file(str(deck_path("compress.lmp")))
        ke_disk = float(lmp.extract_variable("ke_disk"))
        ke_tol = float(lmp.extract_variable("ke_tol"))
        boxlo, boxhi, xy, _yz, _xz, _periodic, _change = lmp.extract_box()
        x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(n, 3)[:, :dim].copy()
        got_r = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1)).copy()
        got_m = np.ctypeslib.as_array(lmp.gather_atoms("rmass", 1, 1)).copy()
        got_t = np.ctypeslib.as_array(lmp.gather_atoms("type", 0, 1)).copy()
    finally:
        lmp.close()

    side = tuple(boxhi[k] - boxlo[k] for k in range(dim))
    if not (np.allclose(side, length, rtol=1e-12) and xy == 0.0
            and np.array_equal(got_t, types) and np.allclose(got_r, radius, rtol=1e-12)):
        raise RuntimeError(f"compress.lmp returned box {side}, tilt {xy}, or types/radii that "
                           f"differ from those written; see {workdir / 'compress.log'}")
    want_m = math.pi * density * radius**2 if dim == 2 \
        else 4.0 / 3.0 * math.pi * density * radius**3
    mass_error = float(np.max(np.abs(got_m / want_m - 1.0)))
    if mass_error > 1e-12:
        raise RuntimeError(f"LAMMPS set particle masses that differ from pi rho R^2 (2D) or "
                           f"4/3 pi rho R^3 (3D) (max relative "
                           f"error {mass_error:.3g}); check the density convention of "
                           "read_data and set in this LAMMPS version")
    if ke_disk >= ke_tol:
        warnings.warn(f"the packing at phi = {phi!r} is not relaxed: kinetic energy per disk "
                      f"{ke_disk:.3g} >= ke_tol {ke_tol:.3g} after relax_max steps; raise "
                      "deck_vars['relax_max']", UserWarning, stacklevel=3)
    x = np.mod(x - np.array(boxlo[:dim]), length)
    x[x >= length] = 0.0
    return Packing(positions=x, radii=radius, types=types, length=length,
                   phi_realised=realised_phi(n, length, size_ratio, mean_diameter, dim),
                   seed=seed, n=n, density=density, dimension=dim)
