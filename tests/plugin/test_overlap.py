"""Largest overlap, entry 5 of ``compute pair hertz/capillary``, against NumPy.

The plugin reports the largest overlap ``delta = -s`` of the last energy
evaluation, divided by the rupture distance ``s_c`` of its type pair (in
length units for a type pair without bridges, ``s_c = 0``), reduced with
``MPI_MAX`` over ranks.  The reference is the maximum over all pairs of the
same configuration (:func:`reference.pair_geometry`), on 1 and 2 ranks: of
a static configuration (``run 0``) and at every sampled step of a relaxing
packing, where the value must be the snapshot of that step, not a running
maximum.  Both sides compute ``delta`` from the same double-precision
positions, so they agree to round-off (``TOL``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import correctness_decks as decks
from lammps_helpers import setup_commands, write_data
from reference import HertzCapillary, pair_geometry
from test_forces import RADII, make_box, random_configuration
from test_gear import read_frames

TOL = 1e-12

COEFFS = {
    # different s_c per type pair (0.01, 0.04 and the mixed 0.02): units of s_c
    "bridges": {(1, 1): (1000.0, 1.0, 0.01), (2, 2): (1000.0, 1.0, 0.04)},
    # s_c = 0 everywhere: length units
    "dry": {(1, 1): (1000.0, 1.0, 0.0), (2, 2): (1000.0, 1.0, 0.0)},
}


def reference_max_overlap(x: np.ndarray, radius: np.ndarray, types: np.ndarray, box,
                          params: HertzCapillary) -> float:
    """max over overlapping pairs of delta / s_c (delta where s_c = 0); 0 without overlaps."""
    geom = pair_geometry(x, radius, types, box, reach=2.0 * max(RADII) + float(params.sc.max()))
    sc = params.sc[geom.ti, geom.tj]
    delta = -geom.s
    over = delta > 0
    scaled = np.where(sc > 0, delta / np.where(sc > 0, sc, 1.0), delta)
    return float(scaled[over].max(initial=0.0))


@pytest.mark.parametrize("nprocs", [1, pytest.param(2, marks=pytest.mark.mpi, id="2ranks")])
@pytest.mark.parametrize("kind", sorted(COEFFS))
def test_max_overlap_matches_reference(tmp_path: Path, kind: str, nprocs: int) -> None:
    rng = np.random.default_rng(41)
    box = make_box(2, tilted=True)
    x, radius, types = random_configuration(rng, box, 30)
    coeffs = COEFFS[kind]
    params = HertzCapillary.from_pair_coeffs(2, coeffs, 0.5)
    expected = reference_max_overlap(x, radius, types, box, params)

    data = write_data(tmp_path / "conf.data", box, x, radius, types, 2)
    out = tmp_path / "maxoverlap.txt"
    stage = [*setup_commands(data, 2, coeffs, 0.5).strip().splitlines(), "run 0",
             f'print "$(c_p[5]:%.17g)" file {out}']
    decks.run([stage], tmp_path, nprocs)
    got = float(out.read_text().split()[0])
    # real overlaps: up to OVERLAP_MAX = 0.05 D, i.e. several s_c with bridges
    assert expected > (1.0 if kind == "bridges" else 0.02)
    assert got == pytest.approx(expected, rel=TOL)


RELAX_STEPS = 40
"""Steps of the relaxing packing: its largest overlap falls from 4.8 s_c to ~0.7 s_c
(with bridges) and to zero at times, in a damped (``fix viscous 5``) NVE run at
dt = 0.002."""

RELAX_CASES = [
    pytest.param("bridges", 1, 1, id="bridges-every1"),
    pytest.param("bridges", 4, 1, id="bridges-every4"),
    pytest.param("dry", 1, 1, id="dry-every1"),
    pytest.param("dry", 4, 1, id="dry-every4"),
    pytest.param("bridges", 4, 2, marks=pytest.mark.mpi, id="bridges-every4-2ranks"),
]


def relaxation_run(workdir: Path, kind: str, every: int,
                   nprocs: int) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Relax the packing of :func:`test_max_overlap_matches_reference` for :data:`RELAX_STEPS`.

    ``c_p[5]`` is sampled every ``every`` steps by ``fix ave/time`` (which
    alone makes those steps energy steps: ``thermo 0`` and a dump of
    positions request no energy); the positions are dumped at every step.

    Returns
    -------
    steps, max_overlap
        The sampled steps and ``c_p[5]`` at them.
    frames
        Positions (N, 3) at every step 0 .. :data:`RELAX_STEPS`, in atom-ID order.
    """
    box = make_box(2, tilted=True)
    x, radius, types = random_configuration(np.random.default_rng(41), box, 30)
    workdir.mkdir(parents=True, exist_ok=True)
    data = write_data(workdir / "conf.data", box, x, radius, types, 2)
    samples, positions = workdir / "maxoverlap.txt", workdir / "positions.dump"
    stage = [
        *setup_commands(data, 2, COEFFS[kind], 0.5).strip().splitlines(),
        "thermo 0",
        "fix integrate all nve",
        "fix damp all viscous 5.0",
        "fix twod all enforce2d",
        "timestep 0.002",
        f"dump pos all custom 1 {positions} id x y z",
        "dump_modify pos sort id format float %.17g",
        f'fix mo all ave/time 1 1 {every} c_p[5] file {samples} format " %.17g"',
        f"run {RELAX_STEPS}",
    ]
    decks.run([stage], workdir, nprocs)
    table = np.loadtxt(samples, ndmin=2)
    return table[:, 0].astype(np.int64), table[:, 1], read_frames(positions, len(x))


@pytest.mark.parametrize(("kind", "every", "nprocs"), RELAX_CASES)
def test_max_overlap_is_a_snapshot_of_each_step(tmp_path: Path, kind: str, every: int,
                                                nprocs: int) -> None:
    """``c_ID[5]`` at every sampled step of a relaxing packing equals that step's maximum.

    The random packing of :func:`test_max_overlap_matches_reference` (overlaps
    up to 0.05) relaxes under its repulsion with viscous damping, so its
    largest overlap shrinks (and vanishes at times: then ``c_ID[5]`` must be
    0).  At every sampled step the plugin's value must equal
    :func:`reference_max_overlap` of the positions of that step, to ``TOL``.
    The run is checked to tell the snapshot apart from the wrong rules:

    * a running maximum over the run: the largest overlap of the second half
      is below half of that at step 0;
    * a maximum over the steps since the previous sample (reset only at
      energy steps, updated at every force evaluation), for ``every > 1``:
      at several sampled steps it exceeds the snapshot;
    * a stale value from the previous sample: the snapshot changes between
      consecutive samples at most sampled steps.

    Fails when the plugin's values are replaced by their running maximum (the
    plugin without ``if (EVFLAG) maxoverlap = 0.0`` in ``eval_body``), by
    the value of the previous sample (a value read on a step whose force
    evaluation skipped the energy branch), or, for ``every = 4``, by the
    maximum since the previous sample (the update outside ``if (EVFLAG)``),
    checked (running maximum: 40 of 41 samples differ at ``every = 1``; previous
    sample: 36 of 41; maximum since the previous sample: 8 of 11).
    """
    workdir = tmp_path / "relax"
    steps, got, frames = relaxation_run(workdir, kind, every, nprocs)
    np.testing.assert_array_equal(steps, np.arange(0, RELAX_STEPS + 1, every))
    assert len(frames) == RELAX_STEPS + 1
    box = make_box(2, tilted=True)
    _, radius, types = random_configuration(np.random.default_rng(41), box, 30)
    params = HertzCapillary.from_pair_coeffs(2, COEFFS[kind], 0.5)
    per_step = np.array([reference_max_overlap(x, radius, types, box, params) for x in frames])
    expected = per_step[steps]

    sep = 1e3 * TOL * per_step[0]
    assert per_step[RELAX_STEPS // 2:].max() < 0.5 * per_step[0], "the packing does not relax"
    assert np.count_nonzero(np.abs(np.diff(expected)) > sep) >= len(expected) // 2
    if every > 1:
        since_last = np.array([per_step[max(k - every + 1, 0):k + 1].max() for k in steps])
        assert np.count_nonzero(since_last > expected + sep) >= 2
    assert np.count_nonzero(expected == 0.0) < len(expected) // 2
    np.testing.assert_allclose(got, expected, rtol=TOL, atol=0.0)
