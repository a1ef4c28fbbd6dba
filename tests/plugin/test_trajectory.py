"""NVE dynamics of a few wet disks: plugin against the NumPy velocity Verlet.

Eleven disks in a periodic 2D box, arranged as independent little
experiments (radii 0.5 and 0.7, masses m = pi rho R^2 with rho = 1):

* A: head-on collision, fast enough to rupture the bridge on the rebound;
* B: a pair that starts overlapping (bridged at setup) and flies apart;
* C: a slow approach that stays bound (kinetic energy < eps);
* D: an oblique collision;
* E: three disks colliding at once.

so that bridges form and rupture during the run.  ``fix nve`` is the same
velocity-Verlet scheme as :meth:`reference.System.run`, with the bridge
update before every force evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lammps_helpers import (
    atom_array,
    global_scalar,
    global_vector,
    peratom_compute,
    setup_commands,
    write_data,
)
from reference import Box, HertzCapillary, System

MakeLmp = Callable[..., Any]

BOX = Box((0.0, 0.0, -0.5), (14.0, 14.0, 0.5), dimension=2)
COEFFS = {(1, 1): (1000.0, 1.0, 0.05), (2, 2): (1000.0, 1.0, 0.05)}  # s_c = 0.05
DT = 0.005
NSTEPS = 400
CHUNK = 25

# x, y, radius, vx, vy (velocities deliberately not "round": with round
# numbers a contact can fall exactly on a time step, s = 0 up to round-off)
DISKS = np.array(
    [
        (2.0, 2.0, 0.5, 0.6137, 0.0213),  # A
        (3.5, 2.03, 0.7, -0.5893, 0.0),
        (2.0, 6.0, 0.5, -0.4129, 0.0),  # B, s = -0.009
        (3.191, 6.0, 0.7, 0.3871, 0.0),
        (2.0, 10.0, 0.5, 0.0537, 0.0),  # C
        (3.3, 10.0, 0.7, -0.0461, 0.0),
        (8.0, 2.0, 0.7, 0.7, 0.3),  # D
        (9.9, 2.7, 0.5, -0.5, 0.0),
        (8.0, 8.0, 0.5, 0.3, 0.5),  # E
        (9.0, 9.3, 0.5, 0.0, -0.4),
        (9.6, 8.3, 0.7, -0.3, 0.1),
    ]
)


def initial_state() -> System:
    """The reference system at t = 0 (no bridges yet; setup forms them)."""
    n = len(DISKS)
    x = np.column_stack([DISKS[:, 0], DISKS[:, 1], np.zeros(n)])
    v = np.column_stack([DISKS[:, 3], DISKS[:, 4], np.zeros(n)])
    radius = DISKS[:, 2].copy()
    return System(
        x=x,
        v=v,
        radius=radius,
        mass=np.pi * radius**2,
        types=np.where(radius == 0.5, 1, 2),
        box=BOX,
        params=HertzCapillary.from_pair_coeffs(2, COEFFS),
    )


def start_lammps(make_lmp: MakeLmp, tmp_path: Path, dt: float, integrator: str = "nve") -> Any:
    """LAMMPS with the same disks, masses pi rho R^2 (``density/disc``).

    ``integrator`` is the style of the time-integration fix ``integrate``
    (``nve``, or ``nve/gear`` for :mod:`test_gear`).
    """
    ref = initial_state()
    data = write_data(tmp_path / "disks.data", BOX, ref.x, ref.radius, ref.types, 2, ref.v)
    lmp = make_lmp()
    lmp.commands_string(setup_commands(data, 2, COEFFS))
    lmp.commands_string(
        f"""
set atom * density/disc 1.0
fix integrate all {integrator}
fix twod all enforce2d
timestep {dt!r}
compute xu all property/atom xu yu zu
compute ke all ke
compute pe all pe
"""
    )
    np.testing.assert_allclose(atom_array(lmp, "rmass"), ref.mass, rtol=1e-15)
    return lmp


def test_2d_mass_conventions(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """In 2D ``set density`` still gives the sphere mass 4/3 pi rho R^3.

    The paper's disks have m = pi rho R^2, which is what ``set density/disc``
    gives; the trajectory test relies on it.
    """
    lmp = start_lammps(make_lmp, tmp_path, DT)
    radius = initial_state().radius
    lmp.command("set atom * density 1.0")
    np.testing.assert_allclose(atom_array(lmp, "rmass"), 4.0 / 3.0 * np.pi * radius**3, rtol=1e-15)
    lmp.command("set atom * density/disc 1.0")
    np.testing.assert_allclose(atom_array(lmp, "rmass"), np.pi * radius**2, rtol=1e-15)


def test_trajectory_matches_reference(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """Positions, velocities, energies and bridge counters along 400 NVE steps.

    Compared every 25 steps (``run 25`` repeatedly; the setup of each run
    re-evaluates the forces at unchanged positions, which leaves the bridges
    unchanged because the rule is idempotent).

    Tolerance: unwrapped positions to ``1e-9`` of the box length, velocities
    to ``1e-9`` of the largest speed.  The two sides differ only by round-off
    (~1e-16 per operation, different summation order of the pair forces),
    which the dynamics amplifies: each disk-disk collision multiplies a small
    perturbation by a factor of a few (defocusing), stiff contacts
    (omega dt ~ 0.2) add growth per step, and there are ~10 collisions in
    400 steps, so ~1e-13 is expected (measured: ~1e-15).  ``1e-9`` keeps a
    wide margin for that growth while staying far below any real difference:
    a bridge event one step early or late already changes positions by
    ~Fc dt^2 / m ~ 3e-5.  For the comparison to be meaningful no event may
    sit on a threshold within round-off; the reference checks this via its
    threshold margin.
    """
    lmp = start_lammps(make_lmp, tmp_path, DT)
    ref = initial_state()
    lmp.command(f"thermo {CHUNK}")
    lmp.command("run 0")
    ref.run(0, DT)
    worst_x = worst_v = 0.0
    for _ in range(NSTEPS // CHUNK):
        lmp.command(f"run {CHUNK}")
        ref.run(CHUNK, DT)
        assert ref.last is not None
        xu = peratom_compute(lmp, "xu", 3)
        v = atom_array(lmp, "v")
        worst_x = max(worst_x, float(np.abs(xu - ref.x).max()) / BOX.lengths[0])
        worst_v = max(worst_v, float(np.abs(v - ref.v).max() / np.abs(ref.v).max()))
        c = global_vector(lmp, "p")
        assert (c[0], c[1], c[2]) == (len(ref.bridges), ref.ruptured, ref.formed)
        assert c[3] == pytest.approx(ref.dissipated, rel=1e-9, abs=1e-14)
        assert lmp.get_thermo("pe") == pytest.approx(ref.last.energy, rel=1e-9, abs=1e-12)
        assert global_scalar(lmp, "ke") == pytest.approx(ref.kinetic_energy, rel=1e-9)
    assert worst_x <= 1e-9
    assert worst_v <= 1e-9
    assert ref.margin > 1e-8, "an event sits on a bridge threshold: the comparison is ill-posed"
    # the run must contain both kinds of events, and more than the setup ones
    assert ref.formed >= 5 and ref.ruptured >= 3
    assert c[2] > 0 and c[1] > 0


def energy_series(make_lmp: MakeLmp, tmp_path: Path, dt: float, tend: float) -> np.ndarray:
    """Per-step ``(ke, pe, c_ID[4])`` of an NVE run of duration ``tend``."""
    lmp = start_lammps(make_lmp, tmp_path, dt)
    out = tmp_path / f"energy_{dt:g}.txt"
    lmp.command(f'fix ev all ave/time 1 1 1 c_ke c_pe c_p[4] file {out} format " %.17g"')
    lmp.command(f"run {round(tend / dt)}")
    lmp.command("unfix ev")
    return np.loadtxt(out)[:, 1:4]


def test_energy_balance_first_order(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """``etotal + c_ID[4]`` is conserved up to a first-order integration error.

    Drift = max over the run of ``|E(t) - E(0)|`` with ``E = ke + pe + c_ID[4]``,
    sampled every step, at ``dt`` and ``dt/4`` over the same time span.  The
    force jumps at formation (by ``-Fc``) and rupture (by ``+Fc``), so the
    error is O(dt): a rupture adds ``Fc u dt / 2`` (u the separation speed;
    the dissipated ``Fc s`` is booked at the overshoot s > s_c), a formation
    ``Fc u (dt/2 - tau)`` with tau the time since contact.  Asserted:

    * the drift decreases by at least 2.5 from dt to dt/4 (first order: 4);
    * at dt/4 it is below ``0.2 eps``, a fifth of the energy of one bridge
      (the error of a wrong bookkeeping of a single event would be ~eps);
    * without the ``c_ID[4]`` term the energy is not conserved: it falls by
      the dissipated energy, ~eps per rupture.
    """
    eps = COEFFS[(1, 1)][2]
    tend = NSTEPS * DT
    drifts = []
    for dt in (DT, DT / 4):
        e = energy_series(make_lmp, tmp_path, dt, tend)
        total = e.sum(axis=1)
        drifts.append(float(np.abs(total - total[0]).max()))
        dissipated = e[-1, 2]
        mechanical = e[:, 0] + e[:, 1]
        assert dissipated > 3 * eps  # several ruptures
        assert mechanical[0] - mechanical[-1] == pytest.approx(dissipated, rel=0.1)
    assert drifts[0] / drifts[1] >= 2.5, drifts
    assert drifts[1] < 0.2 * eps, drifts
