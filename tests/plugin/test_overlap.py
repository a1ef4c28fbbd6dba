"""Largest overlap, entry 5 of ``compute pair hertz/capillary``, against NumPy.

The plugin reports the largest overlap ``delta = -s`` of the last energy
evaluation, divided by the rupture distance ``s_c`` of its type pair (in
length units for a type pair without bridges, ``s_c = 0``), reduced with
``MPI_MAX`` over ranks.  The reference is the maximum over all pairs of the
same configuration (:func:`reference.pair_geometry`), on 1 and 2 ranks.
Both sides compute ``delta`` from the same double-precision positions, so
they agree to round-off (``TOL``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import correctness_decks as decks
from lammps_helpers import setup_commands, write_data
from reference import HertzCapillary, pair_geometry
from test_forces import RADII, make_box, random_configuration

TOL = 1e-12

COEFFS = {
    # different s_c per type pair (0.01, 0.04 and the mixed 0.02): units of s_c
    "bridges": {(1, 1): (1000.0, 1.0, 0.01), (2, 2): (1000.0, 1.0, 0.04)},
    # s_c = 0 everywhere: length units
    "dry": {(1, 1): (1000.0, 1.0, 0.0), (2, 2): (1000.0, 1.0, 0.0)},
}


def reference_max_overlap(x: np.ndarray, radius: np.ndarray, types: np.ndarray, box,
                          params: HertzCapillary) -> float:
    """max over overlapping pairs of delta / s_c (delta where s_c = 0)."""
    geom = pair_geometry(x, radius, types, box, reach=2.0 * max(RADII) + float(params.sc.max()))
    sc = params.sc[geom.ti, geom.tj]
    delta = -geom.s
    over = delta > 0
    scaled = np.where(sc > 0, delta / np.where(sc > 0, sc, 1.0), delta)
    return float(scaled[over].max())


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
