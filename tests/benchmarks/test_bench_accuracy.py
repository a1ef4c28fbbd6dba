"""Tests of benchmarks/bench_accuracy.py: the studies of the scenes (files, models,
settings) and the pure functions of its tables.

No LAMMPS: the run ids are computed, not run.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace
from typing import Any

import bench_accuracy as acc
import pytest

from wetgran.measure import StatePoint, run_params
from wetgran.params import ModelParams


@pytest.mark.parametrize(("name", "suffix", "command"), [
    ("2d", "", "nice -n 15 .venv/bin/python benchmarks/bench_accuracy.py"),
    ("3d", "_3d", "nice -n 10 .venv/bin/python benchmarks/bench_accuracy.py --scene 3d"),
    ("mu0.5", "_mu0.5",
     "nice -n 10 .venv/bin/python benchmarks/bench_accuracy.py --scene mu0.5"),
    ("3d_phi0.62", "_3d_phi0.62",
     "nice -n 10 .venv/bin/python benchmarks/bench_accuracy.py --scene 3d_phi0.62"),
    ("mu0.1", "_mu0.1",
     "nice -n 10 .venv/bin/python benchmarks/bench_accuracy.py --scene mu0.1"),
])
def test_files_of_a_study(name: str, suffix: str, command: str) -> None:
    """Each scene has its own files; the paper's disks keep the names they always had."""
    study = acc.STUDIES[name]
    assert study.name == name
    assert study.results.name == f"bench_accuracy{suffix}.json"
    assert study.runs.name == f"accuracy_runs{suffix}.h5"
    assert study.doc.name == f"bench_accuracy{suffix}.md"
    assert study.figure.name == f"accuracy_pareto{suffix}.png"
    assert study.figure.parent.name == "figures"
    assert study.command == command
    assert study.nve_check == (name == "2d")


@pytest.mark.parametrize(("name", "dimension", "friction", "length", "n"), [
    ("2d", 2, 0.0, 10.0, 100), ("3d", 3, 0.0, 6.0, 220), ("mu0.5", 2, 0.5, 10.0, 100),
    ("3d_phi0.62", 3, 0.0, 6.0, 236), ("mu0.1", 2, 0.1, 10.0, 92)])
def test_model_and_box_of_a_study(name: str, dimension: int, friction: float, length: float,
                                  n: int) -> None:
    study = acc.STUDIES[name]
    base = acc.settings(name)[0]
    model = study.model(base)
    assert (model.dimension, model.friction, model.eps) == (dimension, friction, study.eps)
    assert model.granular == (friction > 0)
    assert base.name == "base" and base.length == study.length == length
    assert study.n_particles(study.length) == n
    assert study.describe()["dimension"] == dimension
    assert study.describe()["friction"] == friction


def test_spheres_at_L8_are_524() -> None:
    assert acc.STUDIES["3d"].n_particles(8.0) == 524


def test_disks_keep_their_run_ids() -> None:
    """The model of the 2D study is the paper's: its base runs have the ids stored in
    the published results."""
    study = acc.STUDIES["2d"]
    published = json.loads(study.results.read_text())["settings"]["base"]["run_ids"]
    base = acc.settings("2d")[0]
    assert study.model(base) == ModelParams(C=300.0, exponent=0.5, eps=0.01)
    ids = [run_params(StatePoint(study.phi, study.eps, base.length), seed, base.ladder,
                      study.model(base), base.integration).run_id for seed in base.seeds]
    assert ids == published


@pytest.mark.parametrize("name", sorted(acc.STUDIES))
def test_settings_of_a_study(name: str) -> None:
    """Base first; the reference's seeds contain the base's (so that the settings at its
    time step reuse its runs); every setting but the L knob at the base's box."""
    s = acc.settings(name)
    names = [x.name for x in s]
    assert names[0] == "base" and acc.REFERENCE in names
    assert len(names) == len(set(names))
    ref = s[names.index(acc.REFERENCE)]
    assert set(s[0].seeds) <= set(ref.seeds) and len(ref.seeds) > len(s[0].seeds)
    study = acc.STUDIES[name]
    assert all(x.length == study.length for x in s if x.knob != "L")
    assert all(x.length != study.length for x in s if x.knob == "L")


def test_frictional_settings_have_no_gear() -> None:
    """fix nve/gear has no rotations: the frictional study is Verlet only."""
    assert {x.integrator for x in acc.settings("mu0.5")} == {"verlet"}
    assert "gear" in {x.integrator for x in acc.settings("3d")}


def test_contacts_of_the_frictional_disks() -> None:
    text = acc.contacts(acc.STUDIES["mu0.5"])
    assert "k_n = 6.75e+06" in text and "mu = 0.5" in text
    assert acc.contacts(acc.STUDIES["3d"]) == "velocity Verlet at dt = 0.001, C = 300, n = 1/2"


@pytest.mark.parametrize(("name", "length", "n"), [("2d", 10.0, 100), ("3d", 6.0, 220)])
def test_shear_power_per_particle(name: str, length: float, n: int) -> None:
    """-rate V S_xy / N, with V = L^2 for disks and L^3 for spheres."""
    m = SimpleNamespace(rates=(0.05, 0.01), curves={"Sxy": ((-0.02, -0.01),)})
    s = acc.Setting("x", length=length)
    power = acc.shear_power(m, s, acc.STUDIES[name])
    dim = acc.STUDIES[name].scene.dimension
    assert power == pytest.approx([0.05 * 0.02 * length**dim / n,
                                   0.01 * 0.01 * length**dim / n])


def _row(name: str, rates: list[float], balance: list[float]) -> dict[str, Any]:
    return {"setting": {"name": name}, "rates": rates, "balance": balance,
            "balance_err": [0.01] * len(rates)}


def test_balance_table() -> None:
    rows = [_row("base", [0.05, 0.004], [1.0, 0.982]),
            _row("other", [0.05, 0.002], [0.99, math.nan])]
    lines = acc.balance_table(rows)
    assert lines[1] == "## Energy balance per rate"
    assert lines[-4] == "| setting | rate 0.05 | rate 0.004 |"
    assert lines[-3] == "| --- | --- | --- |"
    assert lines[-2] == "| base | 1.000 +- 0.010 | 0.982 +- 0.010 |"
    assert lines[-1] == "| other | 0.990 +- 0.010 at 0.05 | n/a at 0.002 |"
    assert acc.balance_table([]) == []
    # a setting whose runs failed has no balance
    assert acc.balance_table([*rows, _row("failed", [], [])])[-1] == "| failed | n/a | n/a |"


@pytest.mark.parametrize(("x", "text"), [(0.052, "5.2"), (0.0, "0.0"), (math.nan, "n/a"),
                                         (math.inf, "n/a")])
def test_percent_size(x: float, text: str) -> None:
    """A non-negative error in per cent without a sign; none for a setting without
    sigma_y."""
    assert acc.percent_size(x) == text


@pytest.mark.parametrize(("name", "page"), [("2d", "docs/validation/accuracy.md"),
                                            ("3d", "docs/validation/accuracy_scenes.md"),
                                            ("mu0.5", "docs/validation/accuracy_scenes.md"),
                                            ("mu0.1", "docs/validation/accuracy_scenes.md")])
def test_page_of_a_study(name: str, page: str) -> None:
    assert acc.STUDIES[name].page == page


def test_report_refuses_a_reference_without_sigma_y() -> None:
    """A study whose reference has no yield stress has no bias to report: one line."""
    study = acc.STUDIES["mu0.1"]
    ref = {"setting": {"label": "reference: Verlet dt 5e-4, 6 seeds"},
           "sigma_y": float("nan"), "sigma_y_err": float("nan"), "flags": ["Syy:no_plateau"]}
    with pytest.raises(SystemExit, match="has no sigma_y .flags Syy:no_plateau."):
        acc.report({"settings": {acc.REFERENCE: ref}}, study)
