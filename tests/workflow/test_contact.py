"""The granular contacts of a model with friction or restitution, with the real LAMMPS.

Two disks of the mean diameter run through ``shear_setup.lmp`` (no shear), with the
dissipation measured every step by :class:`wetgran.simulate.contact.ContactPower`,
against the analytic cases: a pair that slides under the normal load of its bridge
dissipates ``m_t u0^2 / 2`` (``m_t`` the tangential effective mass) until it rolls,
and a head-on collision with restitution ``e`` loses ``(1 - e^2)`` of its relative
kinetic energy.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wetgran.decks import deck_path, set_variables
from wetgran.engine import launch
from wetgran.params import (
    IntegrationParams,
    ModelParams,
    RunParams,
    SystemParams,
    matched_overlap,
    preset,
)
from wetgran.simulate.contact import ContactPower
from wetgran.simulate.run import setup_variables

R = 0.5  # both disks of the mean diameter D = 1
MASS = math.pi * R**2  # rho = 1


def _pair_data(path: Path, gap: float) -> Path:
    """Two disks of diameter 1 on the x axis, surfaces ``gap`` apart, in a box of 10."""
    rows = [f"{k + 1} 1 1.0 {0.75 / R!r} {x!r} 5.0 0.0" for k, x in
            enumerate((4.0, 4.0 + 2 * R + gap))]
    path.write_text("\n".join(["pair", "", "2 atoms", "2 atom types", "", "0.0 10.0 xlo xhi",
                               "0.0 10.0 ylo yhi", "-0.5 0.5 zlo zhi", "0.0 0.0 0.0 xy xz yz",
                               "", "Atoms # sphere", "", *rows]) + "\n")
    return path


def _run_pair(model: ModelParams, tmp_path: Path, gap: float, v1: tuple[float, float],
              steps: int, dt: float) -> tuple[dict[int, dict[str, float]], np.ndarray]:
    """Run the pair with ``v1`` on disk 1 and ``-v1`` on disk 2; the recorded sums and
    the final velocities (rows: disk 1, disk 2)."""
    params = RunParams(model=model, system=SystemParams(phi=0.8, length=20),
                       integration=IntegrationParams(dt=dt), ladder=preset("quick"))
    variables = setup_variables(params, _pair_data(tmp_path / "pair.data", gap))
    lmp = launch()
    try:
        set_variables(lmp, {**variables, "contact_every": 1})
        lmp.command(f"include {deck_path('shear_setup.lmp')}")
        contacts = ContactPower(lmp, model)
        lmp.command(f"set atom 1 vx {v1[0]!r} vy {v1[1]!r}")
        lmp.command(f"set atom 2 vx {-v1[0]!r} vy {-v1[1]!r}")
        lmp.command(f"run {steps}")
        contacts.columns([])  # raises the error of a failed call
        v = np.array(lmp.gather_atoms("v", 1, 3)).reshape(2, 3)
    finally:
        lmp.close()
    return contacts.rows, v


def _integral(rows: dict[int, dict[str, float]], name: str, dt: float) -> float:
    """Trapezoidal integral of a recorded power over all steps."""
    steps = sorted(rows)
    return float(np.trapezoid([rows[s][name] for s in steps], dx=dt))


@pytest.mark.parametrize("mu", [0.1, 0.3])
def test_a_sliding_pair_dissipates_its_tangential_energy(mu: float, tmp_path: Path) -> None:
    """Sliding at the contact speed u0 under the bridge's load Fc, friction dissipates
    m_t u0^2 / 2, m_t = 1 / (2/m + 2 R^2/I) = m/6 for two equal disks, until they roll."""
    model = ModelParams(friction=mu)
    u0, dt = 0.1, 1e-4  # a time step coarse enough to see a power half a step off
    # at the overlap delta_c the Hertz force of two mean disks balances the bridge's Fc
    rows, _ = _run_pair(model, tmp_path, -matched_overlap(model), (0.0, u0 / 2), 20000, dt)
    friction = _integral(rows, "friction_power", dt)
    stored = rows[max(rows)]["tangential_energy"] - rows[min(rows)]["tangential_energy"]
    expected = 0.5 * (MASS / 6.0) * u0**2
    assert friction - stored == pytest.approx(expected, rel=0.02)
    assert all(r["damping_power"] == pytest.approx(0.0, abs=1e-9) for r in rows.values())


@pytest.mark.parametrize("e", [0.5, 0.8])
def test_a_head_on_collision_loses_one_minus_e_squared(e: float, tmp_path: Path) -> None:
    """Dry disks (eps = 0) meet head-on at relative speed v0: the damping dissipates
    (1 - e^2) m_eff v0^2 / 2 and they part at e v0."""
    model = ModelParams(restitution=e, eps=0.0)
    v0, dt = 1.0, 1e-5
    rows, v = _run_pair(model, tmp_path, 0.001, (v0 / 2, 0.0), 6000, dt)
    kinetic = 0.5 * (MASS / 2.0) * v0**2
    assert _integral(rows, "damping_power", dt) == pytest.approx((1 - e**2) * kinetic,
                                                                 rel=0.02)
    assert v[1, 0] - v[0, 0] == pytest.approx(e * v0, rel=0.02)
    assert all(abs(r["friction_power"]) < 1e-9 for r in rows.values())
