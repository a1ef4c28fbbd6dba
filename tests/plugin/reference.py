"""NumPy reference implementation of pair style ``hertz/capillary``.

This module re-implements, independently of the C++ plugin, the model of
Ebrahimnazhad Rahbari et al. (Eqs. 3a, 3b, 4) with the hysteretic minimal
capillary bridge of Herminghaus:

* pair geometry with the periodic minimum image of orthogonal and triclinic
  (LAMMPS ``prism``) boxes in 2D and 3D,
* the repulsion ``C_ij delta**n`` with ``C_ij = C sqrt(R_i R_j / (R_i + R_j))``
  and its energy ``C_ij delta**(n+1) / (n+1)``,
* the constant bridge attraction ``Fc`` with energy ``Fc s``,
* the bridge rule (form on contact ``s <= 0``, rupture beyond ``s_c = eps/Fc``),
* forces, per-pair / per-atom / total energies, the global and per-atom
  virial tensors in the LAMMPS sign convention, and
* a velocity-Verlet integrator that updates the bridges before every force
  evaluation, exactly as the pair style does, and
* the fifth-order Gear predictor-corrector of ``fix nve/gear`` (bridges
  updated and forces evaluated at the predicted positions).

Everything is O(N^2) over all pairs and meant for a few hundred atoms at most.
Atoms are indexed 0..N-1; atom types are 1-based as in LAMMPS.  A set of
bridges is a ``frozenset`` of index pairs ``(i, j)`` with ``i < j``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

Bridges = frozenset[tuple[int, int]]
"""Bridged pairs as 0-based atom index pairs ``(i, j)`` with ``i < j``."""

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# --------------------------------------------------------------------------- box


@dataclass(frozen=True)
class Box:
    """A LAMMPS simulation box (orthogonal or triclinic).

    Parameters
    ----------
    lo, hi
        Lower and upper bounds ``(xlo, ylo, zlo)``, ``(xhi, yhi, zhi)``.
    tilt
        Tilt factors ``(xy, xz, yz)``; all zero for an orthogonal box.
    periodic
        Periodicity per direction.
    dimension
        2 or 3.  In 2D only x and y enter the minimum image and the
        "volume" is the area ``lx * ly``, as in LAMMPS.

    Notes
    -----
    The edge vectors are the columns of :attr:`h`:
    ``a = (lx, 0, 0)``, ``b = (xy, ly, 0)``, ``c = (xz, yz, lz)``.
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    tilt: tuple[float, float, float] = (0.0, 0.0, 0.0)
    periodic: tuple[bool, bool, bool] = (True, True, True)
    dimension: int = 3

    @property
    def lengths(self) -> FloatArray:
        """Edge lengths ``(lx, ly, lz)``."""
        return np.asarray(self.hi, dtype=float) - np.asarray(self.lo, dtype=float)

    @property
    def triclinic(self) -> bool:
        """Whether any tilt factor is non-zero."""
        return any(t != 0.0 for t in self.tilt)

    @property
    def h(self) -> FloatArray:
        """Matrix whose columns are the edge vectors a, b, c."""
        lx, ly, lz = self.lengths
        xy, xz, yz = self.tilt
        return np.array([[lx, xy, xz], [0.0, ly, yz], [0.0, 0.0, lz]])

    @property
    def volume(self) -> float:
        """Box volume in 3D, area ``lx * ly`` in 2D (what LAMMPS divides by)."""
        lx, ly, lz = self.lengths
        return float(lx * ly) if self.dimension == 2 else float(lx * ly * lz)

    def widths(self) -> FloatArray:
        """Exact distances between opposite faces, per direction.

        For direction k this is ``V / |face area vector|`` with the face spanned
        by the two other edge vectors; in 2D the z entry is ``inf``.
        """
        a, b, c = self.h.T
        vol = abs(float(np.linalg.det(self.h)))
        w = np.array(
            [
                vol / np.linalg.norm(np.cross(b, c)),
                vol / np.linalg.norm(np.cross(c, a)),
                vol / np.linalg.norm(np.cross(a, b)),
            ]
        )
        if self.dimension == 2:
            lx, ly, _ = self.lengths
            xy = self.tilt[0]
            w = np.array([lx * ly / np.hypot(ly, xy), ly, np.inf])
        return w

    def to_fractional(self, x: ArrayLike) -> FloatArray:
        """Fractional coordinates ``H^-1 (x - lo)`` of positions ``x`` (..., 3)."""
        x = np.asarray(x, dtype=float) - np.asarray(self.lo, dtype=float)
        return np.linalg.solve(self.h, x.reshape(-1, 3).T).T.reshape(x.shape)

    def from_fractional(self, f: ArrayLike) -> FloatArray:
        """Cartesian positions ``lo + H f`` of fractional coordinates ``f`` (..., 3)."""
        f = np.asarray(f, dtype=float)
        return f @ self.h.T + np.asarray(self.lo, dtype=float)

    def periodic_dims(self) -> list[int]:
        """Indices of the periodic directions within the dimension."""
        return [k for k in range(self.dimension) if self.periodic[k]]

    def minimum_image(self, d: ArrayLike) -> FloatArray:
        """Shortest periodic image of separation vectors ``d`` (..., 3).

        The fractional components along periodic directions are first reduced
        to [-1/2, 1/2]; then all neighbouring images (shifts -1, 0, 1 along
        each periodic direction) are compared and the shortest is kept, which
        is exact for tilted boxes too (plain rounding is not).
        """
        d = np.array(d, dtype=float)
        shape = d.shape
        d = d.reshape(-1, 3)
        dims = self.periodic_dims()
        if not dims:
            return d.reshape(shape)
        h = self.h
        f = np.linalg.solve(h, d.T).T
        f[:, dims] -= np.round(f[:, dims])
        d = f @ h.T
        shifts = np.array(list(itertools.product((-1, 0, 1), repeat=len(dims))), dtype=float)
        offsets = shifts @ h[:, dims].T  # (nshift, 3)
        cand = d[:, None, :] + offsets[None, :, :]
        best = np.argmin(np.einsum("psk,psk->ps", cand, cand), axis=1)
        return cand[np.arange(len(d)), best].reshape(shape)

    def unwrap(self, x: ArrayLike, image: ArrayLike) -> FloatArray:
        """Unwrapped positions ``x + H image`` from image flags (N, 3)."""
        return np.asarray(x, dtype=float) + np.asarray(image, dtype=float) @ self.h.T


# ---------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class HertzCapillary:
    """Coefficients of ``pair_style hertz/capillary``.

    Parameters
    ----------
    C, Fc, eps
        Symmetric ``(ntypes, ntypes)`` tables, index ``[I-1, J-1]``.
    exponent
        Exponent n of the repulsion (``pair_style ... exponent n``).
    """

    C: FloatArray
    Fc: FloatArray
    eps: FloatArray
    exponent: float = 1.5

    @classmethod
    def from_pair_coeffs(
        cls,
        ntypes: int,
        coeffs: Mapping[tuple[int, int], tuple[float, float, float]],
        exponent: float = 1.5,
    ) -> HertzCapillary:
        """Build the tables from ``pair_coeff I J C Fc eps`` lines.

        Parameters
        ----------
        ntypes
            Number of atom types.
        coeffs
            ``{(I, J): (C, Fc, eps)}`` with 1-based types; every ``(I, I)``
            must be present.  Unlike pairs that are absent are mixed as the
            geometric means of C, Fc and eps.
        exponent
            Exponent n.

        Returns
        -------
        HertzCapillary
            The completed, symmetric tables.
        """
        tables = np.full((3, ntypes, ntypes), np.nan)
        for (i, j), values in coeffs.items():
            tables[:, i - 1, j - 1] = values
            tables[:, j - 1, i - 1] = values
        diag = np.array([tables[:, k, k] for k in range(ntypes)]).T  # (3, ntypes)
        if np.isnan(diag).any():
            raise ValueError("every like pair (I, I) needs coefficients")
        mixed = np.sqrt(diag[:, :, None] * diag[:, None, :])
        tables = np.where(np.isnan(tables), mixed, tables)
        return cls(C=tables[0], Fc=tables[1], eps=tables[2], exponent=exponent)

    @property
    def sc(self) -> FloatArray:
        """Rupture distance ``s_c = eps / Fc``; 0 (no bridges) if Fc or eps is 0."""
        ok = (self.Fc > 0.0) & (self.eps > 0.0)
        return np.where(ok, self.eps / np.where(ok, self.Fc, 1.0), 0.0)


# ------------------------------------------------------------------------ geometry


@dataclass(frozen=True)
class PairGeometry:
    """All pairs ``i < j`` of a configuration.

    Attributes
    ----------
    i, j
        Atom indices of each pair, ``i < j``.
    d
        Minimum-image separation ``x_i - x_j``, shape (P, 3).
    r
        Centre distance ``|d|``.
    s
        Surface separation ``r - (R_i + R_j)``.
    rsum
        ``R_i + R_j``.
    ti, tj
        0-based type indices of the two atoms.
    """

    i: IntArray
    j: IntArray
    d: FloatArray
    r: FloatArray
    s: FloatArray
    rsum: FloatArray
    ti: IntArray
    tj: IntArray

    def index(self) -> dict[tuple[int, int], int]:
        """Map ``(i, j)`` to the position of that pair in the arrays."""
        return {(int(a), int(b)): k for k, (a, b) in enumerate(zip(self.i, self.j, strict=True))}

    def mask(self, bridges: Bridges) -> NDArray[np.bool_]:
        """Boolean mask of the pairs contained in ``bridges``."""
        n = int(max(self.j.max(initial=0), self.i.max(initial=0))) + 1
        keys = self.i * n + self.j
        wanted = np.array([a * n + b for a, b in bridges], dtype=np.int64)
        return np.isin(keys, wanted)


def pair_geometry(
    x: ArrayLike,
    radius: ArrayLike,
    types: ArrayLike,
    box: Box,
    reach: float | None = None,
) -> PairGeometry:
    """Geometry of every pair ``i < j`` with the minimum-image convention.

    Parameters
    ----------
    x
        Positions (N, 3).
    radius
        Radii (N,).
    types
        1-based atom types (N,).
    box
        The simulation box.
    reach
        Largest centre distance at which atoms can interact (e.g.
        ``2 max(R) + max(s_c)``).  If given, the box is checked to be wider
        than twice this along every periodic direction, so that the minimum
        image is the only image in range.

    Returns
    -------
    PairGeometry
        Arrays over all N(N-1)/2 pairs.
    """
    x = np.asarray(x, dtype=float)
    radius = np.asarray(radius, dtype=float)
    types = np.asarray(types, dtype=np.int64)
    if reach is not None:
        w = box.widths()
        for k in box.periodic_dims():
            if w[k] <= 2.0 * reach:
                raise ValueError(f"box width {w[k]} along {'xyz'[k]} <= 2 x reach {reach}")
    i, j = np.triu_indices(len(x), 1)
    d = box.minimum_image(x[i] - x[j])
    if box.dimension == 2:
        d[:, 2] = x[i, 2] - x[j, 2]
    r = np.sqrt(np.einsum("pk,pk->p", d, d))
    rsum = radius[i] + radius[j]
    return PairGeometry(
        i=i.astype(np.int64),
        j=j.astype(np.int64),
        d=d,
        r=r,
        s=r - rsum,
        rsum=rsum,
        ti=types[i] - 1,
        tj=types[j] - 1,
    )


# -------------------------------------------------------------------- bridge rule


@dataclass(frozen=True)
class BridgeUpdate:
    """Result of one application of the bridge rule.

    Attributes
    ----------
    bridges
        Bridged pairs after the update.
    formed, ruptured
        Pairs whose bridge formed / ruptured in this update.
    dissipated
        Sum of ``Fc s`` over the ruptured pairs, at their current s.
    margin
        Smallest distance of any relevant s to its threshold: ``|s|`` for
        unbridged pairs that can bridge, ``|s - s_c|`` for bridged pairs.  A
        tiny margin means round-off could flip the event.
    """

    bridges: Bridges
    formed: Bridges
    ruptured: Bridges
    dissipated: float
    margin: float


def update_bridges(geom: PairGeometry, params: HertzCapillary, bridges: Bridges) -> BridgeUpdate:
    """Apply the hysteretic bridge rule once, before a force evaluation.

    A pair without bridge forms one if ``s <= 0`` (and ``s_c > 0``); a bridged
    pair loses it if ``s > s_c``.  Pairs at ``0 < s <= s_c`` keep their state.

    Parameters
    ----------
    geom
        Current pair geometry.
    params
        Coefficients.
    bridges
        Bridged pairs before the update.

    Returns
    -------
    BridgeUpdate
        New state, events, dissipated energy and the threshold margin.
    """
    sc = params.sc[geom.ti, geom.tj]
    fc = params.Fc[geom.ti, geom.tj]
    old = geom.mask(bridges)
    form = ~old & (geom.s <= 0.0) & (sc > 0.0)
    rupture = old & (geom.s > sc)
    new = (old & ~rupture) | form

    def pairs(m: NDArray[np.bool_]) -> Bridges:
        return frozenset(zip(geom.i[m].tolist(), geom.j[m].tolist(), strict=True))

    can = ~old & (sc > 0.0)
    margins = np.concatenate([np.abs(geom.s[can]), np.abs(geom.s[old] - sc[old])])
    return BridgeUpdate(
        bridges=pairs(new),
        formed=pairs(form),
        ruptured=pairs(rupture),
        dissipated=float(np.sum(fc[rupture] * geom.s[rupture])),
        margin=float(margins.min(initial=np.inf)),
    )


# --------------------------------------------------------------- forces, energies


@dataclass(frozen=True)
class Evaluation:
    """Forces, energies and virials of one configuration.

    Attributes
    ----------
    forces
        Per-atom forces (N, 3).
    pair_force
        Scalar pair force, positive for repulsion: ``C_ij delta^n - Fc [bridged]``.
    pair_energy
        Pair energies ``C_ij delta^(n+1)/(n+1) + Fc s [bridged]`` (P,).
    atom_energy
        Per-atom energies, half of every pair energy to each partner (N,).
    energy
        Total pair energy.
    virial
        Global virial ``sum_pairs d_ij (x) F_ij`` (3, 3), with ``d_ij = x_i - x_j``
        and ``F_ij`` the force on i from j (the LAMMPS convention: positive
        for repulsion, pressure ``P = (N k T + trace(W)/d) / V``).
    atom_virial
        Per-atom virial, half of every pair's tensor to each partner (N, 3, 3).
        ``compute stress/atom NULL`` reports ``-atom_virial``.
    bridges
        Bridged pairs used.
    contacts
        Number of overlapping pairs (``s < 0``).
    """

    forces: FloatArray
    pair_force: FloatArray
    pair_energy: FloatArray
    atom_energy: FloatArray
    energy: float
    virial: FloatArray
    atom_virial: FloatArray
    bridges: Bridges
    contacts: int


def evaluate(
    geom: PairGeometry, radius: ArrayLike, params: HertzCapillary, bridges: Bridges
) -> Evaluation:
    """Forces, energies and virials for a given set of bridges (no update).

    Parameters
    ----------
    geom
        Pair geometry.
    radius
        Radii (N,).
    params
        Coefficients.
    bridges
        Bridged pairs (already updated).

    Returns
    -------
    Evaluation
        All per-pair, per-atom and global quantities.
    """
    radius = np.asarray(radius, dtype=float)
    natoms = len(radius)
    n = params.exponent
    ri, rj = radius[geom.i], radius[geom.j]
    cij = params.C[geom.ti, geom.tj] * np.sqrt(ri * rj / (ri + rj))
    fc = params.Fc[geom.ti, geom.tj]
    delta = np.maximum(0.0, -geom.s)
    frep = cij * delta**n
    erep = cij * delta ** (n + 1.0) / (n + 1.0)
    bridged = geom.mask(bridges)
    fpair = frep - np.where(bridged, fc, 0.0)
    epair = erep + np.where(bridged, fc * geom.s, 0.0)

    with np.errstate(divide="ignore", invalid="ignore"):
        unit = np.where(geom.r[:, None] > 0.0, geom.d / geom.r[:, None], 0.0)
    fvec = unit * fpair[:, None]  # force on i from j
    forces = np.zeros((natoms, 3))
    np.add.at(forces, geom.i, fvec)
    np.add.at(forces, geom.j, -fvec)

    atom_energy = np.zeros(natoms)
    np.add.at(atom_energy, geom.i, 0.5 * epair)
    np.add.at(atom_energy, geom.j, 0.5 * epair)

    wpair = geom.d[:, :, None] * fvec[:, None, :]
    atom_virial = np.zeros((natoms, 3, 3))
    np.add.at(atom_virial, geom.i, 0.5 * wpair)
    np.add.at(atom_virial, geom.j, 0.5 * wpair)

    return Evaluation(
        forces=forces,
        pair_force=fpair,
        pair_energy=epair,
        atom_energy=atom_energy,
        energy=float(epair.sum()),
        virial=wpair.sum(axis=0),
        atom_virial=atom_virial,
        bridges=bridges,
        contacts=int(np.count_nonzero(geom.s < 0.0)),
    )


def voigt(tensor: ArrayLike) -> FloatArray:
    """LAMMPS 6-vector ``(xx, yy, zz, xy, xz, yz)`` of (..., 3, 3) tensors."""
    t = np.asarray(tensor, dtype=float)
    return np.stack(
        [t[..., 0, 0], t[..., 1, 1], t[..., 2, 2], t[..., 0, 1], t[..., 0, 2], t[..., 1, 2]],
        axis=-1,
    )


# ---------------------------------------------------------------------- integrator


@dataclass
class System:
    """Particles of the reference model.

    Attributes
    ----------
    x, v
        Unwrapped positions and velocities (N, 3).
    radius, mass
        Per-atom radius and mass (N,).
    types
        1-based atom types (N,).
    box, params
        Box and coefficients.
    bridges
        Current bridged pairs.
    formed, ruptured, dissipated
        Cumulative event counters (as ``c_ID[3]``, ``c_ID[2]``, ``c_ID[4]``).
    margin
        Smallest threshold margin met in any bridge update so far.
    gear
        Scaled derivatives ``r_k = dt^k / k! d^k x / dt^k`` for k = 2..5,
        shape (4, N, 3), of :meth:`run_gear` (``None`` before its first call).
    """

    x: FloatArray
    v: FloatArray
    radius: FloatArray
    mass: FloatArray
    types: IntArray
    box: Box
    params: HertzCapillary
    bridges: Bridges = frozenset()
    formed: int = 0
    ruptured: int = 0
    dissipated: float = 0.0
    margin: float = np.inf
    last: Evaluation | None = field(default=None, repr=False)
    gear: FloatArray | None = field(default=None, repr=False)

    def compute(self) -> Evaluation:
        """Bridge update followed by a force evaluation at the current positions."""
        geom = pair_geometry(self.x, self.radius, self.types, self.box)
        upd = update_bridges(geom, self.params, self.bridges)
        self.bridges = upd.bridges
        self.formed += len(upd.formed)
        self.ruptured += len(upd.ruptured)
        self.dissipated += upd.dissipated
        self.margin = min(self.margin, upd.margin)
        self.last = evaluate(geom, self.radius, self.params, self.bridges)
        return self.last

    @property
    def kinetic_energy(self) -> float:
        """Translational kinetic energy ``sum m v^2 / 2``."""
        return float(0.5 * np.sum(self.mass[:, None] * self.v**2))

    def run(self, nsteps: int, dt: float) -> None:
        """Advance ``nsteps`` velocity-Verlet steps, as ``fix nve``.

        The first call evaluates the forces at the initial positions (as the
        setup of a LAMMPS run, including its bridge update).  Every step is
        half kick, drift, bridge update + forces, half kick.

        Parameters
        ----------
        nsteps
            Number of steps.
        dt
            Time step.
        """
        if self.last is None:
            self.compute()
        assert self.last is not None
        dtfm = (0.5 * dt) / self.mass
        for _ in range(nsteps):
            self.v += dtfm[:, None] * self.last.forces
            self.x += dt * self.v
            self.compute()
            self.v += dtfm[:, None] * self.last.forces

    def run_gear(self, nsteps: int, dt: float) -> None:
        """Advance ``nsteps`` steps of the six-value Gear predictor-corrector.

        The scheme of ``fix nve/gear`` (Gear 1971; Allen & Tildesley, Sec. 3.2),
        written independently of it on the Nordsieck vector
        ``(x, dt v, r_2, r_3, r_4, r_5)``: predict with the Taylor series, apply
        the bridge rule and evaluate the forces at the predicted positions,
        correct every ``r_k`` by ``c_k (dt^2 / 2 f / m - r_2^p)``.  The first call
        evaluates the forces at the initial positions and starts with
        ``r_2 = dt^2 / 2 f / m`` and ``r_3 = r_4 = r_5 = 0``.

        Parameters
        ----------
        nsteps
            Number of steps.
        dt
            Time step (fixed for all calls).
        """
        half = 0.5 * dt * dt / self.mass[:, None]
        if self.gear is None:
            first = self.compute() if self.last is None else self.last
            self.gear = np.zeros((4, *self.x.shape))
            self.gear[0] = half * first.forces
        nordsieck = np.concatenate([self.x[None], dt * self.v[None], self.gear])
        for _ in range(nsteps):
            nordsieck = GEAR_PREDICTOR @ nordsieck.reshape(6, -1)
            nordsieck = nordsieck.reshape(6, *self.x.shape)
            self.x = nordsieck[0].copy()
            delta = half * self.compute().forces - nordsieck[2]
            nordsieck = nordsieck + GEAR_CORRECTOR[:, None, None] * delta[None]
        self.x = nordsieck[0].copy()
        self.v = nordsieck[1] / dt
        self.gear = nordsieck[2:].copy()


GEAR_CORRECTOR = np.array([3 / 16, 251 / 360, 1.0, 11 / 18, 1 / 6, 1 / 60])
"""Gear's corrector coefficients for ``x'' = f(x)/m`` with six values."""

GEAR_PREDICTOR = np.array(
    [[math.comb(j, k) for j in range(6)] for k in range(6)], dtype=float
)
"""Predictor matrix ``P[k, j] = binom(j, k)``: the Taylor series of the scaled derivatives."""
