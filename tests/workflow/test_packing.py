"""Tests of wetgran.packing: disk numbers, packing fraction, masses, seeds, errors."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR, LMP_TYPE_VECTOR

from wetgran.decks import deck_path, set_variables
from wetgran.simulate.packing import (
    PHI_START,
    Packing,
    build_packing,
    n_particles,
    radii,
    random_placement,
)

R_SMALL, R_LARGE = 1.0 / 2.4, 1.4 / 2.4
PAIR_AREA = math.pi * (R_SMALL**2 + R_LARGE**2)  # one small plus one large disk


def global_vector(lmp: Any, cid: str) -> np.ndarray:
    """Global vector of compute ``cid``."""
    return np.array(lmp.numpy.extract_compute(cid, LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR))


def gathered(lmp: Any, name: str, dtype: int = 1, count: int = 1) -> np.ndarray:
    """A per-atom property of all atoms, ordered by atom ID."""
    return np.ctypeslib.as_array(lmp.gather_atoms(name, dtype, count)).copy()


def read_into_lammps(make_lmp: Callable[..., Any], datafile: Path) -> Any:
    """A LAMMPS instance that has read ``datafile`` as a 2D atom_style sphere system."""
    lmp = make_lmp()
    for line in ("units lj", "dimension 2", "atom_style sphere", "boundary p p p",
                 f"read_data {datafile}"):
        lmp.command(line)
    return lmp


@pytest.fixture(scope="module")
def packing_08(tmp_path_factory: pytest.TempPathFactory) -> tuple[Packing, Path]:
    """The paper's system: phi = 0.8, L = 20, with its work directory."""
    workdir = tmp_path_factory.mktemp("packing08")
    return build_packing(0.8, 20.0, seed=7, workdir=workdir), workdir


# ----------------------------------------------------------------- geometry


def test_radii_ratio_and_mean_diameter() -> None:
    r_small, r_large = radii(1.4, 1.0)
    assert r_large / r_small == pytest.approx(1.4, rel=1e-15)
    assert r_small + r_large == pytest.approx(1.0, rel=1e-15)
    r_small, r_large = radii(1.2, 2.0)
    assert (r_large / r_small, r_small + r_large) == pytest.approx((1.2, 2.0), rel=1e-15)


@pytest.mark.parametrize(("phi", "length", "expected"), [
    (0.8, 20.0, 396),       # 0.8 * 400 / (PAIR_AREA / 2) = 396.4
    (0.6, 20.0, 298),       # 297.3 -> nearest even number
    (0.7, 10.0, 86),        # 86.7
    (0.8, 160.0, 25372),    # 25371.0
    (0.01, 5.0, 2),         # 0.3 -> at least one pair
])
def test_n_particles(phi: float, length: float, expected: int) -> None:
    n = n_particles(phi, length, 1.4, 1.0)
    assert n == expected
    assert n % 2 == 0 and n >= 2
    exact = phi * length**2 / (PAIR_AREA / 2)
    assert abs(n - exact) <= 1.0 or n == 2


# ------------------------------------------------------------------ packings


@pytest.mark.parametrize(("phi", "length", "n_expected"), [
    (0.8, 20.0, 396),
    (0.6, 10.0, 74),
    (0.7, 12.0, 124),
])
def test_packing_number_and_realised_phi(phi: float, length: float, n_expected: int) -> None:
    packing = build_packing(phi, length, seed=3)
    assert packing.n == n_expected == n_particles(phi, length, 1.4, 1.0)
    assert packing.positions.shape == (packing.n, 2)
    assert packing.length == length
    # realised packing fraction: from the disks themselves, and close to the target
    from_disks = np.sum(math.pi * packing.radii**2) / length**2
    assert packing.phi_realised == pytest.approx(from_disks, rel=1e-12)
    assert abs(packing.phi_realised - phi) <= PAIR_AREA / length**2
    # 1:1 mixture, types 1 small and 2 large, centres inside the box
    assert np.count_nonzero(packing.types == 1) == np.count_nonzero(packing.types == 2)
    assert np.allclose(packing.radii[packing.types == 1], R_SMALL, rtol=1e-15)
    assert np.allclose(packing.radii[packing.types == 2], R_LARGE, rtol=1e-15)
    assert packing.positions.min() >= 0.0 and packing.positions.max() < length
    # relaxed below jamming: (practically) no overlaps left
    assert packing.max_overlap() < 1e-6


def test_packing_radii_ratio_and_masses(packing_08: tuple[Packing, Path]) -> None:
    packing, _ = packing_08
    small, large = np.unique(packing.radii)
    assert large / small == pytest.approx(1.4, rel=1e-14)
    assert small + large == pytest.approx(1.0, rel=1e-14)
    assert np.allclose(packing.masses, math.pi * packing.radii**2, rtol=1e-15)


def test_packing_is_immutable(packing_08: tuple[Packing, Path]) -> None:
    packing, _ = packing_08
    with pytest.raises(ValueError, match="read-only"):
        packing.positions[0, 0] = 1.0
    with pytest.raises(AttributeError):
        packing.n = 3  # type: ignore[misc]


@pytest.mark.parametrize("density", [1.0, 2.5])
def test_write_data_masses_read_back(make_lmp: Callable[..., Any], tmp_path: Path,
                                     density: float) -> None:
    """LAMMPS reading the data file sets m = pi rho R^2 (2D), in a tilt-0 triclinic box."""
    packing = build_packing(0.7, 10.0, seed=5, density=density, workdir=tmp_path / "w")
    datafile = packing.write_data(tmp_path / "packing.data")
    lmp = read_into_lammps(make_lmp, datafile)
    assert lmp.get_natoms() == packing.n
    rmass = gathered(lmp, "rmass")
    assert np.allclose(rmass, math.pi * density * packing.radii**2, rtol=1e-13, atol=0.0)
    assert np.allclose(gathered(lmp, "radius"), packing.radii, rtol=1e-15)
    assert np.array_equal(gathered(lmp, "type", 0), packing.types)
    x = gathered(lmp, "x", 1, 3).reshape(-1, 3)
    assert np.array_equal(x[:, :2], packing.positions)
    boxlo, boxhi, xy, yz, xz, periodicity, _ = lmp.extract_box()
    assert lmp.extract_global("triclinic") == 1
    assert (xy, yz, xz) == (0.0, 0.0, 0.0)
    assert boxhi[0] - boxlo[0] == boxhi[1] - boxlo[1] == packing.length
    assert list(periodicity) == [1, 1, 1]


def test_compress_output_masses(make_lmp: Callable[..., Any],
                                packing_08: tuple[Packing, Path]) -> None:
    """The file LAMMPS writes at the end of compress.lmp keeps m = pi rho R^2 too."""
    packing, workdir = packing_08
    lmp = read_into_lammps(make_lmp, workdir / "compress.data")
    assert np.allclose(gathered(lmp, "rmass"), packing.masses, rtol=1e-13, atol=0.0)
    assert lmp.extract_global("triclinic") == 1


def test_packing_can_be_sheared(make_lmp: Callable[..., Any], tmp_path: Path,
                                packing_08: tuple[Packing, Path]) -> None:
    """Lees-Edwards shear with bridges runs on the written file without lost atoms.

    500 steps of 0.002 at erate 0.1: the tilt must have grown by exactly
    erate * L * t = 2 (no flip below L / 2); bridges must have formed (the
    relaxed packing has none) and ruptured by the hundred, with
    bridges = formed - ruptured, and the disks, at rest at the start, must
    move relative to the flow (``temp/deform`` > 0).  ``thermo_modify lost
    error`` stops on a lost atom.
    """
    packing, _ = packing_08
    lmp = read_into_lammps(make_lmp, packing.write_data(tmp_path / "p.data"))
    for line in ("pair_style hertz/capillary exponent 0.5", "pair_coeff * * 1000.0 1.0 0.01",
                 "comm_modify vel yes", "fix 1 all nve", "fix 2 all enforce2d",
                 "fix 3 all deform 1 xy erate 0.1 remap v flip yes", "timestep 0.002",
                 "compute cap all pair hertz/capillary", "compute tflow all temp/deform",
                 "thermo_style custom step c_cap[1] c_cap[2] c_cap[3] c_tflow ke",
                 "thermo_modify norm no lost error", "run 0"):
        lmp.command(line)
    assert global_vector(lmp, "cap")[2] == 0.0  # relaxed below jamming: no contact, no bridge
    lmp.command("run 500")
    assert lmp.get_natoms() == packing.n
    assert lmp.extract_box()[2] == pytest.approx(0.1 * packing.length * 500 * 0.002, rel=1e-12)
    cap = global_vector(lmp, "cap")
    bridges, ruptured, formed = cap[0], cap[1], cap[2]
    assert bridges >= packing.n / 2 and ruptured >= 100  # 404 and 1459 at seed 7
    assert bridges == formed - ruptured
    tflow = float(lmp.extract_compute("tflow", LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR))
    assert tflow > 0.0


# --------------------------------------------------------------- reproducible


def test_same_seed_gives_identical_files(tmp_path: Path) -> None:
    a = build_packing(0.8, 20.0, seed=11, workdir=tmp_path / "a")
    b = build_packing(0.8, 20.0, seed=11, workdir=tmp_path / "b")
    for name in ("loose.data", "compress.data"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert np.array_equal(a.positions, b.positions)
    fa, fb = a.write_data(tmp_path / "a.data"), b.write_data(tmp_path / "b.data")
    assert fa.read_bytes() == fb.read_bytes()


def test_different_seeds_differ() -> None:
    a = build_packing(0.7, 10.0, seed=1)
    b = build_packing(0.7, 10.0, seed=2)
    assert a.n == b.n
    assert not np.allclose(a.positions, b.positions)


def test_random_placement_no_overlap_and_reproducible() -> None:
    r = np.repeat([R_SMALL, R_LARGE], 200)
    box = math.sqrt(np.sum(math.pi * r**2) / PHI_START)
    pos = random_placement(r, box, np.random.default_rng(4))
    again = random_placement(r, box, np.random.default_rng(4))
    assert np.array_equal(pos, again)
    assert pos.min() >= 0.0 and pos.max() < box
    loose = Packing(positions=pos, radii=r, types=np.repeat([1, 2], 200), length=box,
                    phi_realised=PHI_START, seed=4, n=400)
    assert loose.max_overlap() == 0.0


def test_deck_runs_standalone(tmp_path: Path) -> None:
    """``lmp -in inputs/compress.lmp -var ...`` works without the Python driver."""
    r = np.repeat([R_SMALL, R_LARGE], 40)
    box = math.sqrt(np.sum(math.pi * r**2) / PHI_START)
    loose = Packing(positions=random_placement(r, box, np.random.default_rng(1)), radii=r,
                    types=np.repeat([1, 2], 40), length=box, phi_realised=PHI_START, seed=1,
                    n=80)
    loose.write_data(tmp_path / "loose.data")
    lmp_exe = Path(sys.executable).parent / "lmp"
    if not lmp_exe.exists():
        pytest.skip(f"no lmp executable next to {sys.executable}")
    length = math.sqrt(np.sum(math.pi * r**2) / 0.75)
    subprocess.run([str(lmp_exe), "-in", str(deck_path("compress.lmp")), "-log", "none",
                    "-screen", "none", "-var", "length", repr(length)],
                   cwd=tmp_path, check=True, timeout=120)
    lines = (tmp_path / "packing.data").read_text().splitlines()
    assert "80 atoms" in lines
    for axes in ("xlo xhi", "ylo yhi"):
        lo, hi = (float(v) for v in next(ln for ln in lines if ln.endswith(axes)).split()[:2])
        assert hi - lo == pytest.approx(length, rel=1e-12)
    assert any(ln.endswith("xy xz yz") for ln in lines)


# ---------------------------------------------------------------------- errors


@pytest.mark.parametrize("phi", [0.0, -0.1, 0.84, 0.9, 1.0])
def test_phi_out_of_range(phi: float) -> None:
    with pytest.raises(ValueError, match=r"phi = .* outside \(0, 0\.84\).*choose e\.g\. phi=0\.8"):
        build_packing(phi, 20.0, seed=1)


def test_phi_below_shear_band_limit_warns() -> None:
    with pytest.warns(UserWarning, match=r"phi = 0\.5 is below 0\.54.*shear bands"):
        packing = build_packing(0.5, 8.0, seed=1)
    assert packing.n == n_particles(0.5, 8.0, 1.4, 1.0)


def test_phi_above_shear_band_limit_does_not_warn() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        build_packing(0.6, 8.0, seed=1)


@pytest.mark.parametrize(("length", "eps", "fc"), [
    (4.0, 0.0, 1.0),     # 4 x 2 R_large = 4.67
    (4.6, 0.0, 1.0),
    (6.0, 0.5, 1.0),     # 4 x (2 R_large + 0.5) = 6.67
    (6.0, 0.25, 0.5),
])
def test_box_too_small(length: float, eps: float, fc: float) -> None:
    cutoff = 2 * R_LARGE + eps / fc
    with pytest.raises(ValueError, match=rf"length = {length!r} is outside "
                                         rf"\({4 * cutoff:.4g}, inf\).*4 x the interaction "
                                         r"cutoff.*choose e\.g\. length="):
        build_packing(0.8, length, seed=1, eps=eps, Fc=fc)


def test_box_just_large_enough() -> None:
    packing = build_packing(0.8, 4 * 2 * R_LARGE + 0.1, seed=1)
    assert packing.n >= 2


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"seed": -1}, "seed = -1"),
    ({"seed": 1.5}, "seed = 1.5"),
    ({"seed": 1, "density": 0.0}, "density = 0.0"),
    ({"seed": 1, "size_ratio": 0.9}, "size_ratio = 0.9"),
    ({"seed": 1, "C": -1.0}, "C = -1.0"),
    ({"seed": 1, "eps": 0.1, "Fc": 0.0}, "Fc = 0.0"),
    ({"seed": 1, "phi": float("nan")}, "phi = nan"),
])
def test_other_invalid_arguments(kwargs: dict[str, Any], match: str) -> None:
    args = {"phi": 0.8, "length": 20.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        build_packing(**args)


# ------------------------------------------------------------------ spheres (3D)

PAIR_VOLUME = 4.0 / 3.0 * math.pi * (R_SMALL**3 + R_LARGE**3)  # one small plus one large


@pytest.fixture(scope="module")
def spheres(tmp_path_factory: pytest.TempPathFactory) -> tuple[Packing, Path]:
    """A small packing of spheres: phi = 0.55 (a volume fraction), L = 5, density 2."""
    workdir = tmp_path_factory.mktemp("spheres")
    return build_packing(0.55, 5.0, seed=3, density=2.0, workdir=workdir, dimension=3), workdir


def test_spheres_number_volume_fraction_and_overlap(spheres: tuple[Packing, Path]) -> None:
    packing, _ = spheres
    n = 2 * round(0.55 * 5.0**3 / PAIR_VOLUME)
    assert packing.n == n == n_particles(0.55, 5.0, dimension=3)
    assert packing.positions.shape == (n, 3)
    assert math.isclose(packing.phi_realised, (n // 2) * PAIR_VOLUME / 5.0**3, rel_tol=1e-14)
    assert abs(packing.phi_realised - 0.55) < PAIR_VOLUME / (2 * 5.0**3)
    assert packing.max_overlap() < 0.05
    assert np.all((packing.positions >= 0.0) & (packing.positions < 5.0))


def test_spheres_masses_in_lammps(make_lmp: Callable[..., Any], tmp_path: Path,
                                  spheres: tuple[Packing, Path]) -> None:
    """LAMMPS reads m = 4/3 pi rho R^3 from both data files, in a cube with tilt 0."""
    packing, workdir = spheres
    want = 4.0 / 3.0 * math.pi * 2.0 * packing.radii**3
    assert np.allclose(packing.masses, want, rtol=1e-15, atol=0.0)
    for datafile in (packing.write_data(tmp_path / "spheres.data"), workdir / "compress.data"):
        lmp = make_lmp()
        for line in ("units lj", "dimension 3", "atom_style sphere", "boundary p p p",
                     f"read_data {datafile}"):
            lmp.command(line)
        assert np.allclose(gathered(lmp, "rmass"), want, rtol=1e-13, atol=0.0)
        boxlo, boxhi, xy, yz, xz, _, _ = lmp.extract_box()
        assert (xy, yz, xz) == (0.0, 0.0, 0.0) and lmp.extract_global("triclinic") == 1
        assert [hi - lo for lo, hi in zip(boxlo, boxhi, strict=True)] == [5.0, 5.0, 5.0]


def test_spheres_compress_deck(make_lmp: Callable[..., Any], tmp_path: Path,
                               spheres: tuple[Packing, Path]) -> None:
    """compress.lmp with dimension 3: a 3D run without enforce2d, to an L^3 cube."""
    _, workdir = spheres
    lmp = make_lmp()
    set_variables(lmp, {"datafile": str(workdir / "loose.data"), "length": 5.0,
                        "outfile": str(tmp_path / "out.data"), "dimension": 3,
                        "relax_max": 100})
    lmp.file(str(deck_path("compress.lmp")))
    assert lmp.extract_setting("dimension") == 3
    assert not lmp.has_id("fix", "plane")
    boxlo, boxhi, *_ = lmp.extract_box()
    assert np.allclose([hi - lo for lo, hi in zip(boxlo, boxhi, strict=True)], 5.0,
                       rtol=1e-12, atol=0.0)


@pytest.mark.parametrize(("dimension", "phi", "match"), [
    (3, 0.645, r"phi = 0.645 is outside \(0, 0.64\) for dimension = 3: .*jamming fraction "
               r"\(0.64, measured with this compression by benchmarks/bench_jamming.py\).*"
               r"phi=0.58"),
    (4, 0.5, r"dimension = 4 is not one of 2, 3: .*dimension=2"),
])
def test_spheres_bad_input(dimension: int, phi: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build_packing(phi, 5.0, seed=1, dimension=dimension)
