"""Static configurations: plugin ``hertz/capillary`` against the NumPy reference.

Compared quantities (all after ``run 0``, i.e. one bridge update followed by
one force evaluation): per-atom forces, total pair energy (``compute pair``
scalar and thermo ``pe``), per-atom energy (``compute pe/atom``), the global
virial (``compute pressure NULL virial`` times the volume) and the per-atom
stress (``compute stress/atom NULL``), plus the bridge counters of
``compute pair``.

Error criterion (``rel_err``): ``max |plugin - reference| / max |reference|``
over all components of the array, so that components that are nearly zero
(cancelling contact forces, atoms without contacts, ``zz`` in 2D) are judged
on the scale of the whole quantity.  For the total energy, which can be
close to zero when bridge energies (negative) and repulsion cancel, the
scale is the sum of the absolute pair energies.  Tolerance ``TOL = 1e-10``:
both sides are double precision with different summation orders, so the
expected error is ~1e-15; any modelling difference (a missing factor,
wrong mixing, a missing bridge) is of order 1e-3 or more.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lammps_helpers import (
    Coeffs,
    atom_array,
    global_scalar,
    global_vector,
    peratom_compute,
    rel_err,
    setup_commands,
    write_data,
)
from reference import (
    Box,
    HertzCapillary,
    PairGeometry,
    evaluate,
    pair_geometry,
    update_bridges,
    voigt,
)

TOL = 1e-10
RADII = (0.5, 0.7)  # radius of atom type 1 and 2
OVERLAP_MAX = 0.05  # deepest overlap in the random configurations
SC_NEAR = 0.01  # near-miss pairs are placed at 0 < s < SC_NEAR

MakeLmp = Callable[..., Any]


# ------------------------------------------------------------------ configurations


def make_box(dim: int, tilted: bool) -> Box:
    """Periodic test box: 8 x 8 in 2D, 6 x 6 x 6 in 3D, optionally tilted.

    Both are wider than twice the pair cutoff plus skin (1.41 + 0.3) also at
    the largest tilt, so each pair has a single image within range.
    """
    if dim == 2:
        tilt = (2.48, 0.0, 0.0) if tilted else (0.0, 0.0, 0.0)
        return Box((0.0, 0.0, -0.5), (8.0, 8.0, 0.5), tilt, dimension=2)
    tilt = (1.86, -1.2, 1.02) if tilted else (0.0, 0.0, 0.0)
    return Box((0.0, 0.0, 0.0), (6.0, 6.0, 6.0), tilt, dimension=3)


def random_configuration(
    rng: np.random.Generator, box: Box, natoms: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bidisperse random packing with contacts and near misses.

    Atoms are added one by one; a new atom is placed, with probability 0.45,
    in contact with a random earlier atom (overlap uniform in
    ``(0, OVERLAP_MAX)``), with probability 0.15 at a near miss
    (``0.1 SC_NEAR < s < 0.9 SC_NEAR``), otherwise uniformly at random.  A
    placement is rejected if it overlaps any atom by more than ``OVERLAP_MAX``.

    Parameters
    ----------
    rng
        Random generator.
    box
        Periodic box.
    natoms
        Number of atoms wanted.

    Returns
    -------
    x, radius, types
        Positions (N, 3) inside the box, radii and 1-based types.
    """
    dim = box.dimension
    xs: list[np.ndarray] = []
    rs: list[float] = []
    for _ in range(200 * natoms):
        if len(xs) == natoms:
            break
        rad = RADII[int(rng.integers(2))]
        kind = rng.random()
        if xs and kind < 0.6:
            k = int(rng.integers(len(xs)))
            u = np.zeros(3)
            u[:dim] = rng.normal(size=dim)
            u /= np.linalg.norm(u)
            gap = -rng.uniform(0.0, OVERLAP_MAX) if kind < 0.45 else rng.uniform(0.1, 0.9) * SC_NEAR
            cand = xs[k] + (rs[k] + rad + gap) * u
        else:
            f = rng.random(3)
            if dim == 2:
                f[2] = 0.5
            cand = box.from_fractional(f)
        f = box.to_fractional(cand)
        f[:dim] %= 1.0
        cand = box.from_fractional(f)
        if xs:
            d = box.minimum_image(cand - np.array(xs))
            s = np.linalg.norm(d, axis=1) - (np.array(rs) + rad)
            if s.min() < -OVERLAP_MAX:
                continue
        xs.append(cand)
        rs.append(rad)
    assert len(xs) == natoms, "could not place all atoms"
    radius = np.array(rs)
    types = np.where(radius == RADII[0], 1, 2)
    return np.array(xs), radius, types


def uniform_coeffs(c: float, fc: float, eps: float) -> Coeffs:
    """The same ``C Fc eps`` for both atom types (``pair_coeff * *``)."""
    return {(1, 1): (c, fc, eps), (2, 2): (c, fc, eps)}


# ------------------------------------------------------------------ comparison core


def run_static(
    make_lmp: MakeLmp,
    tmp_path: Path,
    box: Box,
    x: np.ndarray,
    radius: np.ndarray,
    types: np.ndarray,
    coeffs: Coeffs,
    exponent: float | None,
) -> Any:
    """Set up LAMMPS with the configuration and do ``run 0``."""
    data = write_data(tmp_path / "conf.data", box, x, radius, types, 2)
    lmp = make_lmp()
    lmp.commands_string(setup_commands(data, box.dimension, coeffs, exponent))
    lmp.command("run 0")
    return lmp


def compare_static(
    make_lmp: MakeLmp,
    tmp_path: Path,
    box: Box,
    x: np.ndarray,
    radius: np.ndarray,
    types: np.ndarray,
    coeffs: Coeffs,
    exponent: float | None,
    ref_exponent: float = 1.5,
) -> dict[str, float]:
    """Run the plugin once and compare everything with the reference.

    Returns
    -------
    dict
        Relative errors per quantity, plus reference counts (``contacts``,
        ``bridges``, ``near``) and the plugin bridge counters (``c1`` .. ``c4``).
    """
    lmp = run_static(make_lmp, tmp_path, box, x, radius, types, coeffs, exponent)
    n = ref_exponent if exponent is None else exponent
    params = HertzCapillary.from_pair_coeffs(2, coeffs, n)
    reach = 2.0 * max(RADII) + float(params.sc.max())
    geom = pair_geometry(x, radius, types, box, reach=reach)
    upd = update_bridges(geom, params, frozenset())
    ref = evaluate(geom, radius, params, upd.bridges)
    assert upd.margin > 1e-9, "configuration too close to a bridge threshold"

    epair_scale = float(np.abs(ref.pair_energy).sum())
    cvec = global_vector(lmp, "p")
    sc = params.sc[geom.ti, geom.tj]
    return {
        "force": rel_err(atom_array(lmp, "f"), ref.forces),
        "energy_pair": abs(global_scalar(lmp, "p") - ref.energy) / epair_scale,
        "energy_pe": abs(lmp.get_thermo("pe") - ref.energy) / epair_scale,
        "atom_energy": rel_err(peratom_compute(lmp, "pea"), ref.atom_energy),
        "virial": rel_err(global_vector(lmp, "pv") * box.volume, voigt(ref.virial)),
        "atom_stress": rel_err(-peratom_compute(lmp, "sa", 6), voigt(ref.atom_virial)),
        "contacts": ref.contacts,
        "bridges": len(upd.bridges),
        "near": int(np.count_nonzero((geom.s > 0) & (geom.s < sc))),
        "c1": cvec[0],
        "c2": cvec[1],
        "c3": cvec[2],
        "c4": cvec[3],
    }


def assert_within(errors: dict[str, float]) -> None:
    """All relative errors are below ``TOL``."""
    for key in ("force", "energy_pair", "energy_pe", "atom_energy", "virial", "atom_stress"):
        assert errors[key] <= TOL, f"{key}: relative error {errors[key]:.3e} > {TOL}"


# ------------------------------------------------------------------------- tests


@pytest.mark.parametrize("tilted", [False, True], ids=["ortho", "triclinic"])
@pytest.mark.parametrize("eps", [0.01, 0.0], ids=["bridges", "dry"])
@pytest.mark.parametrize("exponent", [1.5, 0.5, 1.0, 1.23])
@pytest.mark.parametrize("dim", [2, 3])
def test_random_configuration(
    make_lmp: MakeLmp, tmp_path: Path, dim: int, exponent: float, eps: float, tilted: bool
) -> None:
    """Forces, energies and stresses of a random bidisperse packing.

    With ``eps > 0`` every overlapping pair is bridged after ``run 0`` and
    the near misses (``0 < s < s_c``, never touched) are not; with
    ``eps = 0`` there are no bridges at all.
    """
    seed = 1000 * dim + int(100 * exponent) + (7 if tilted else 0) + (3 if eps else 0)
    rng = np.random.default_rng(seed)
    box = make_box(dim, tilted)
    x, radius, types = random_configuration(rng, box, 30 if dim == 2 else 60)
    coeffs = uniform_coeffs(1000.0, 1.0, eps)
    err = compare_static(make_lmp, tmp_path, box, x, radius, types, coeffs, exponent)
    assert err["contacts"] >= 10
    assert_within(err)
    if eps > 0:
        assert err["near"] >= 3
        assert err["bridges"] == err["contacts"]
        ncontact = err["contacts"]
        assert (err["c1"], err["c2"], err["c3"], err["c4"]) == (ncontact, 0, ncontact, 0)
    else:
        assert (err["c1"], err["c2"], err["c3"], err["c4"]) == (0, 0, 0, 0)


@pytest.mark.parametrize("dim", [2, 3])
def test_default_exponent_is_hertz(make_lmp: MakeLmp, tmp_path: Path, dim: int) -> None:
    """Without the ``exponent`` keyword the plugin uses n = 1.5.

    The same configuration compared with a reference at n = 0.5 must fail,
    so the comparison does distinguish exponents.
    """
    rng = np.random.default_rng(77 + dim)
    box = make_box(dim, False)
    x, radius, types = random_configuration(rng, box, 30 if dim == 2 else 60)
    coeffs = uniform_coeffs(1000.0, 1.0, 0.01)
    err = compare_static(make_lmp, tmp_path, box, x, radius, types, coeffs, None, 1.5)
    assert_within(err)
    wrong = compare_static(make_lmp, tmp_path, box, x, radius, types, coeffs, None, 0.5)
    assert wrong["force"] > 1e-3


MIXED_11 = (1000.0, 1.0, 0.01)
MIXED_22 = (400.0, 4.0, 0.09)
MIXED_12 = (800.0, 1.5, 0.045)  # geometric mixing would give (632.5, 2.0, 0.03)


@pytest.mark.parametrize("explicit", [True, False], ids=["pair_coeff_12", "geometric"])
@pytest.mark.parametrize("dim", [2, 3])
def test_mixed_coefficients(make_lmp: MakeLmp, tmp_path: Path, dim: int, explicit: bool) -> None:
    """Unlike-type coefficients: explicit ``pair_coeff 1 2`` and geometric mixing.

    Each case is also compared against the reference of the other mixing
    rule, which must disagree (the explicit 1-2 values differ from the
    geometric means).
    """
    rng = np.random.default_rng(555 + dim)
    box = make_box(dim, True)
    x, radius, types = random_configuration(rng, box, 30 if dim == 2 else 60)
    coeffs: dict[tuple[int, int], tuple[float, float, float]] = {(1, 1): MIXED_11, (2, 2): MIXED_22}
    if explicit:
        coeffs[(1, 2)] = MIXED_12
    other = dict(coeffs)
    if explicit:
        del other[(1, 2)]
    else:
        other[(1, 2)] = MIXED_12

    data = write_data(tmp_path / "conf.data", box, x, radius, types, 2)
    lmp = make_lmp()
    lmp.commands_string(setup_commands(data, dim, coeffs, 1.5))
    lmp.command("run 0")
    results = {}
    for name, cf in (("same", coeffs), ("other", other)):
        params = HertzCapillary.from_pair_coeffs(2, cf, 1.5)
        geom = pair_geometry(x, radius, types, box, reach=1.4 + float(params.sc.max()))
        upd = update_bridges(geom, params, frozenset())
        ref = evaluate(geom, radius, params, upd.bridges)
        unlike = np.count_nonzero((geom.ti != geom.tj) & (geom.s < 0))
        results[name] = (
            rel_err(atom_array(lmp, "f"), ref.forces),
            rel_err(peratom_compute(lmp, "pea"), ref.atom_energy),
            rel_err(global_vector(lmp, "pv") * box.volume, voigt(ref.virial)),
            rel_err(-peratom_compute(lmp, "sa", 6), voigt(ref.atom_virial)),
        )
    assert unlike >= 5
    assert max(results["same"]) <= TOL, results["same"]
    assert min(results["other"]) > 1e-3, results["other"]


def test_type_pairs_without_bridges(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """Fc = 0 for type 1 switches off bridges of 1-1 and (mixed) 1-2 pairs only."""
    rng = np.random.default_rng(4243)
    box = make_box(2, False)
    x, radius, types = random_configuration(rng, box, 30)
    coeffs = {(1, 1): (1000.0, 0.0, 0.01), (2, 2): (1000.0, 1.0, 0.01)}
    err = compare_static(make_lmp, tmp_path, box, x, radius, types, coeffs, 1.5)
    assert_within(err)
    params = HertzCapillary.from_pair_coeffs(2, coeffs)
    geom = pair_geometry(x, radius, types, box)
    n22 = int(np.count_nonzero((geom.ti == 1) & (geom.tj == 1) & (geom.s < 0)))
    assert 0 < n22 < err["contacts"]
    assert err["c1"] == err["bridges"] == n22
    assert params.sc[0, 0] == params.sc[0, 1] == 0.0


# ------------------------------------------------------------- bridge rule, static


# type 1 (R = 0.5) and type 2 (R = 0.7), sc(1-2) = 0.03 explicit, 0.015 geometric
BRIDGE_STAGES = (-0.004, 0.5, 0.999, 0.999, 1.5, 1.5, 0.5, -1e-6, 0.9, 1.2)
"""Surface separations of the sequence, in units of s_c except the contacts."""


@pytest.mark.parametrize("explicit", [True, False], ids=["pair_coeff_12", "geometric"])
@pytest.mark.parametrize("across", [False, True], ids=["inside", "periodic"])
def test_bridge_rule_sequence(
    make_lmp: MakeLmp, tmp_path: Path, across: bool, explicit: bool
) -> None:
    """Form on contact, hold up to s_c, rupture beyond, no bridge without contact.

    One 1-2 pair is moved (``set atom 2 x``) through a sequence of surface
    separations, with ``run 0`` at each: touching forms a bridge, stretching
    to 0.999 s_c keeps it (attraction Fc, energy Fc s), 1.5 s_c ruptures it
    (dissipating Fc * 1.5 s_c), coming back to 0.5 s_c without contact does
    not re-form it (hysteresis), touching again does.  Repeating an
    evaluation at the same position changes nothing.  A spectator pair (1-1)
    sits at 0 < s < s_c all the time and never bridges.  With ``across``
    the pair straddles the periodic x boundary (bridge held by two ranks'
    worth of ghost bookkeeping in one process).  The contact values are
    absolute separations; the others are multiples of the 1-2 s_c.
    """
    box = Box((0.0, 0.0, -0.5), (8.0, 8.0, 0.5), dimension=2)
    coeffs: dict[tuple[int, int], tuple[float, float, float]] = {(1, 1): MIXED_11, (2, 2): MIXED_22}
    if explicit:
        coeffs[(1, 2)] = MIXED_12
    params = HertzCapillary.from_pair_coeffs(2, coeffs)
    sc12 = float(params.sc[0, 1])
    assert sc12 == pytest.approx(0.03 if explicit else 0.015)
    x1 = 0.2 if across else 3.0
    radius = np.array([0.5, 0.7, 0.5, 0.5])
    types = np.array([1, 2, 1, 1])
    spectator_s = 0.5 * float(params.sc[0, 0])

    def positions(s: float) -> np.ndarray:
        x2 = (x1 + 1.2 + s) % 8.0 if not across else (x1 - 1.2 - s) % 8.0
        spectators = [[3.0, 6.0, 0.0], [4.0 + spectator_s, 6.0, 0.0]]
        return np.array([[x1, 3.0, 0.0], [x2, 3.0, 0.0], *spectators])

    stages = [s if s < 0 else s * sc12 for s in BRIDGE_STAGES]
    data = write_data(tmp_path / "pair.data", box, positions(stages[0]), radius, types, 2)
    lmp = make_lmp()
    lmp.commands_string(setup_commands(data, 2, coeffs, 1.5))

    bridges: frozenset[tuple[int, int]] = frozenset()
    formed = ruptured = 0
    dissipated = 0.0
    history = []
    for s in stages:
        x = positions(s)
        lmp.command(f"set atom 2 x {float(x[1, 0])!r}")
        lmp.command("run 0")
        geom = pair_geometry(x, radius, types, box)
        upd = update_bridges(geom, params, bridges)
        bridges = upd.bridges
        formed += len(upd.formed)
        ruptured += len(upd.ruptured)
        dissipated += upd.dissipated
        ref = evaluate(geom, radius, params, bridges)
        c = global_vector(lmp, "p")
        f = atom_array(lmp, "f")
        history.append((0, 1) in bridges)
        assert (c[0], c[1], c[2]) == (len(bridges), ruptured, formed)
        assert c[3] == pytest.approx(dissipated, rel=TOL, abs=1e-15)
        if (0, 1) in bridges or s < 0:
            assert rel_err(f, ref.forces) <= TOL
        else:
            assert np.all(f == 0.0)
        if (0, 1) in bridges and s > 0:  # pure bridge: attraction Fc along the line
            np.testing.assert_allclose(np.linalg.norm(f[0]), params.Fc[0, 1], rtol=1e-14)
        # energy scale: the bridge energy eps (at s = -1e-6 the pair energy itself is
        # ~1e-6 and carries the ~1e-16 absolute round-off of s = r - (R_i + R_j))
        escale = max(float(np.abs(ref.pair_energy).sum()), float(params.eps[0, 1]))
        assert abs(global_scalar(lmp, "p") - ref.energy) <= TOL * escale
        assert np.all(f[2:] == 0.0)  # the spectators never bridge

    # the sequence really exercises the rule: T = bridged after that stage
    assert history == [True, True, True, True, False, False, False, True, True, False]
    assert ruptured == 2 and formed == 2
    assert dissipated == pytest.approx(params.Fc[0, 1] * (1.5 + 1.2) * sc12, rel=1e-9)


# ------------------------------------------------------ the reference, on its own


def test_reference_single_pair_by_hand() -> None:
    """Two disks, overlap 0.01: force and energy from Eqs. (3a), (3b) by hand."""
    box = Box((0.0, 0.0, -0.5), (10.0, 10.0, 0.5), dimension=2)
    x = np.array([[1.0, 1.0, 0.0], [1.0 + 1.19 * 0.6, 1.0 + 1.19 * 0.8, 0.0]])
    radius = np.array([0.5, 0.7])
    types = np.array([1, 2])
    params = HertzCapillary.from_pair_coeffs(2, uniform_coeffs(1000.0, 2.0, 0.02), 0.5)
    geom = pair_geometry(x, radius, types, box)
    upd = update_bridges(geom, params, frozenset())
    ev = evaluate(geom, radius, params, upd.bridges)
    cij = 1000.0 * np.sqrt(0.35 / 1.2)
    fmag = cij * 0.01**0.5 - 2.0  # repulsion minus bridge, positive = repulsive
    np.testing.assert_allclose(ev.forces[0], -fmag * np.array([0.6, 0.8, 0.0]), rtol=1e-12)
    np.testing.assert_allclose(ev.forces[1], -ev.forces[0], rtol=1e-15)
    assert ev.energy == pytest.approx(cij * 0.01**1.5 / 1.5 + 2.0 * (-0.01), rel=1e-10)
    r = 1.19
    virial = fmag / r * np.outer([0.6 * r, 0.8 * r, 0.0], [0.6 * r, 0.8 * r, 0.0])
    np.testing.assert_allclose(ev.virial, virial, rtol=1e-12, atol=1e-14)
    assert upd.bridges == {(0, 1)}


def test_reference_minimum_image_brute_force() -> None:
    """Minimum image in a strongly tilted 3D box equals a brute-force image search."""
    box = make_box(3, True)
    rng = np.random.default_rng(3)
    d = rng.uniform(-9.0, 9.0, size=(500, 3))
    mi = box.minimum_image(d)
    shifts = np.array(list(itertools.product(range(-3, 4), repeat=3)), dtype=float)
    cand = d[:, None, :] + (shifts @ box.h.T)[None]
    best = cand[np.arange(len(d)), np.argmin(np.linalg.norm(cand, axis=2), axis=1)]
    np.testing.assert_allclose(mi, best, atol=1e-12)
    # and it differs from d by a lattice vector
    frac = np.linalg.solve(box.h, (mi - d).T).T
    np.testing.assert_allclose(frac, np.round(frac), atol=1e-9)


def _energy(geom: PairGeometry, radius: np.ndarray, params: HertzCapillary, bridges: Any) -> float:
    return evaluate(geom, radius, params, bridges).energy


def test_reference_forces_and_virial_are_energy_derivatives() -> None:
    """Reference forces = -dE/dx and virial W_ab = -dE/d(strain_ba), bridges fixed.

    Central finite differences on a tilted 3D configuration (n = 1.5, so the
    energy is twice differentiable at contact).
    """
    rng = np.random.default_rng(11)
    box = make_box(3, True)
    x, radius, types = random_configuration(rng, box, 25)
    params = HertzCapillary.from_pair_coeffs(2, uniform_coeffs(1000.0, 1.0, 0.01), 1.5)
    geom = pair_geometry(x, radius, types, box)
    bridges = update_bridges(geom, params, frozenset()).bridges
    ev = evaluate(geom, radius, params, bridges)
    h = 1e-7

    grad = np.zeros_like(x)
    for i, k in itertools.product(range(len(x)), range(3)):
        xp, xm = x.copy(), x.copy()
        xp[i, k] += h
        xm[i, k] -= h
        ep = _energy(pair_geometry(xp, radius, types, box), radius, params, bridges)
        em = _energy(pair_geometry(xm, radius, types, box), radius, params, bridges)
        grad[i, k] = (ep - em) / (2 * h)
    assert rel_err(-grad, ev.forces) < 1e-6

    def strained(eps: np.ndarray) -> PairGeometry:
        d = geom.d @ (np.eye(3) + eps).T
        r = np.linalg.norm(d, axis=1)
        return replace(geom, d=d, r=r, s=r - geom.rsum)

    dwde = np.zeros((3, 3))
    for a, b in itertools.product(range(3), range(3)):
        e = np.zeros((3, 3))
        e[a, b] = h
        dwde[a, b] = (
            _energy(strained(e), radius, params, bridges)
            - _energy(strained(-e), radius, params, bridges)
        ) / (2 * h)
    assert rel_err(-dwde.T, ev.virial) < 1e-6
    assert rel_err(ev.atom_virial.sum(axis=0), ev.virial) < 1e-14
