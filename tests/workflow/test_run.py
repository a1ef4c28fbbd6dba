"""Tests of wetgran.simulate.run with spheres: the 3D shear deck and short real ladders,
frictionless and with friction and restitution."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wetgran.analyse.ladder import AVERAGED_3D, LadderAnalysis, LadderSummary
from wetgran.decks import SERIES_COLUMNS_3D, deck_path, set_variables
from wetgran.params import LadderParams, ModelParams, RunParams, SystemParams
from wetgran.simulate.run import packing_of, run_ladder, setup_variables

SPHERES = RunParams(model=ModelParams(dimension=3, eps=0.05, C=300.0),
                    system=SystemParams(phi=0.55, length=5.0, seed=2),
                    ladder=LadderParams(rates=(0.1, 0.05), strain_per_rate=0.5,
                                        sample_every=10, transient_strain=0.1))


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> LadderSummary:
    run = run_ladder(SPHERES, tmp_path_factory.mktemp("spheres"))
    assert run.failure is None
    assert set(run.series[0].data) == set(SERIES_COLUMNS_3D)
    return LadderAnalysis(run).run()


def test_shear_deck_of_spheres(make_lmp: Callable[..., Any], tmp_path: Path) -> None:
    """shear_setup.lmp with dimension 3: no enforce2d, the L^3 triclinic box, 3D stress."""
    datafile = packing_of(SPHERES).write_data(tmp_path / "packing.data")
    lmp = make_lmp()
    set_variables(lmp, setup_variables(SPHERES, datafile))
    lmp.command(f"include {deck_path('shear_setup.lmp')}")
    assert lmp.extract_setting("dimension") == 3
    assert not lmp.has_id("fix", "plane")
    assert lmp.extract_global("triclinic") == 1
    boxlo, boxhi, xy, yz, xz, _, _ = lmp.extract_box()
    assert [hi - lo for lo, hi in zip(boxlo, boxhi, strict=True)] == [5.0, 5.0, 5.0]
    assert (xy, yz, xz) == (0.0, 0.0, 0.0)
    assert lmp.extract_variable("stress_3d") == "v_Szz v_Sxz v_Syz"
    lmp.command("variable pressure equal c_stress")  # the scalar: a third of the trace
    lmp.command("velocity all create 1.0 4 loop geom")  # a stress that is not zero
    lmp.command("run 0")
    trace = sum(float(lmp.extract_variable(v)) for v in ("Sxx", "Syy", "Szz"))
    assert math.isclose(trace / 3.0, float(lmp.extract_variable("pressure")), rel_tol=1e-12)


def test_setup_variables_of_disks_have_no_dimension() -> None:
    """The decks of disks get the variables they always got (their default dimension 2)."""
    disks = RunParams(system=SystemParams(phi=0.8, length=6.0), ladder=SPHERES.ladder)
    assert "dimension" not in setup_variables(disks, Path("p.data"))
    assert setup_variables(SPHERES, Path("p.data"))["dimension"] == 3


def test_short_sphere_ladder_stress_and_balance(summary: LadderSummary) -> None:
    """Six components per rate; the shear power -rate V S_xy (V = L^3) balances the
    rupture dissipation (with the change of the energy) within a few per cent."""
    n_rates = len(SPHERES.ladder.rates)
    assert set(summary.mean) == set(AVERAGED_3D)
    for key in AVERAGED_3D:
        assert summary.mean[key].shape == summary.error[key].shape == (n_rates,)
        assert np.all(np.isfinite(summary.mean[key]))
    assert np.all(summary.mean["Sxy"] < 0.0)  # pressure sign: the shear stress is negative
    for b in summary.balance:
        assert math.isfinite(b.ratio) and abs(b.ratio - 1.0) < 0.05, b


FRICTIONAL_SPHERES = dataclasses.replace(
    SPHERES, model=dataclasses.replace(SPHERES.model, friction=0.3, restitution=0.8))


def test_short_frictional_sphere_ladder_balances_with_the_measured_dissipation(
        tmp_path: Path) -> None:
    """Spheres with friction 0.3 and restitution 0.8: the shear power balances the
    rupture dissipation, the friction and damping dissipation measured per contact and
    the change of the energies (Hertz and rotational ones included) within 2 %.

    Friction takes most of the work and damping a few per cent of it, so leaving a
    measured term out, or taking the contacts' vectors in the plane only, moves the
    ratio by more than 2 %; the integration error at dt = 1e-3 is a few 0.1 % (the
    ratios are 1.003 and 1.0003, with errors 0.005 and 0.0013).  The torques' share
    of the friction work sums over the box to the change of the rotational energy, so
    the balance does not see it; the two-sphere tests of ``test_contact.py`` do."""
    run = run_ladder(FRICTIONAL_SPHERES, tmp_path)
    assert run.failure is None
    summary = LadderAnalysis(run).run()
    assert len(summary.balance) == len(FRICTIONAL_SPHERES.ladder.rates)
    for b in summary.balance:
        assert b.contacts and b.missing == ()
        assert b.friction > 0.5 * b.work and b.damping > 0.01 * b.work, b
        assert abs(b.ratio - 1.0) < 0.02, b
