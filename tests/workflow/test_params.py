"""Tests of wetgran.params: validation, stable ids, dict round trips, presets."""

import dataclasses
import hashlib
import json
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import wetgran
from wetgran.params import (
    PRESETS,
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    SystemParams,
    canonical_json,
    n_particles,
    preset,
    radii,
    realised_phi,
    stable_id,
)

LADDER = {"rates": (0.1, 0.03, 0.01), "strain_per_rate": 2.0, "sample_every": 50,
          "transient_strain": 0.5}


def make_run(**sections: object) -> RunParams:
    """A valid run with an explicit ladder (independent of the preset numbers)."""
    sections.setdefault("ladder", LadderParams(**LADDER))
    return RunParams(**sections)


# ------------------------------------------------------------------------- ids


def test_stable_id_golden_value() -> None:
    # Pinned: changing the recipe would silently orphan every stored run.
    assert stable_id({"b": [0.1, 2], "a": {"y": "s", "x": 1.0}}) == "2dd67cbe9d459a8e"


def test_verlet_run_id_unchanged_by_gear() -> None:
    # Pinned before the integrator 'gear' existed: 'verlet' runs keep their ids
    # (the integrator field was always hashed; its default did not change).
    assert make_run().run_id == "54bb0e435db14e0b"
    gear = make_run(integration=IntegrationParams(integrator="gear"))
    assert gear.run_id != make_run().run_id
    assert RunParams.from_dict(gear.to_dict()) == gear


def test_run_id_follows_documented_recipe() -> None:
    run = make_run()
    text = json.dumps(run.to_dict(), sort_keys=True, separators=(",", ":"))
    assert run.run_id == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert canonical_json(run.to_dict()) == text


def test_run_id_stable_across_python_sessions() -> None:
    code = ("from wetgran.params import LadderParams, RunParams\n"
            f"print(RunParams(ladder=LadderParams(**{LADDER!r})).run_id)")
    env = {**os.environ, "PYTHONHASHSEED": "12345",
           "PYTHONPATH": str(Path(wetgran.__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, timeout=60)
    assert out.stdout.strip() == make_run().run_id


def test_run_id_independent_of_order_and_spelling() -> None:
    run = make_run()
    reversed_dict = {name: dict(reversed(list(section.items())))
                     for name, section in reversed(list(run.to_dict().items()))}
    assert RunParams.from_dict(reversed_dict).run_id == run.run_id
    respelled = make_run(system=SystemParams(seed=1, length=20, phi=0.8),
                         ladder=LadderParams(transient_strain=0.5, sample_every=50,
                                             strain_per_rate=[2, 2, 2], rates=[0.1, 0.03, 0.01]))
    assert respelled == run
    assert respelled.run_id == run.run_id


# One changed (valid) value for every field of every section.
CHANGES = {
    "model": {"C": 2000.0, "exponent": 1.0, "Fc": 2.0, "eps": 0.05, "size_ratio": 1.2,
              "mean_diameter": 1.1, "density": 2.0, "dimension": None, "friction": 0.3,
              "restitution": 0.9},
    "system": {"phi": 0.7, "length": 30.0, "seed": 2},
    "integration": {"integrator": "gear", "dt": 5e-4, "skin": 0.2, "dt_rate": 0.02,
                    "dt_exponent": None},
    "ladder": {"rates": (0.2, 0.03, 0.01), "strain_per_rate": (2.0, 2.0, 3.0),
               "sample_every": 25, "transient_strain": 0.25, "block_error": None,
               "strain_chunk": None, "max_strain_per_rate": None},
}
"""None: the field has a single allowed value for now, or (dt_exponent, the
adaptive ladder fields) no effect while dt_rate (block_error) is 0 (see
test_dt_exponent_changes_id_only_with_scaling and, in test_rungs.py,
test_adaptive_fields_change_the_id)."""


def test_changes_cover_every_field() -> None:
    for name, cls in RunParams.SECTIONS.items():
        assert set(CHANGES[name]) == {f.name for f in dataclasses.fields(cls)}


@pytest.mark.parametrize(("section", "name", "value"),
                         [(s, n, v) for s, fs in CHANGES.items() for n, v in fs.items()
                          if v is not None])
def test_run_id_changes_with_every_field(section: str, name: str, value: object) -> None:
    run = make_run()
    changed = dataclasses.replace(run, **{
        section: dataclasses.replace(getattr(run, section), **{name: value})})
    assert changed.run_id != run.run_id
    assert len(changed.run_id) == 16
    assert int(changed.run_id, 16) >= 0


def test_dt_scaling_off_keeps_single_dt_ids() -> None:
    # without dt_rate the scaling fields are not hashed: every earlier id stays
    assert set(IntegrationParams().to_dict()) == {"integrator", "dt", "skin"}
    off = IntegrationParams(dt_exponent=1.0)
    assert off == IntegrationParams()
    assert make_run(integration=off).run_id == "54bb0e435db14e0b"


def test_dt_exponent_changes_id_only_with_scaling() -> None:
    half = make_run(integration=IntegrationParams(dt_rate=0.02))
    one = make_run(integration=IntegrationParams(dt_rate=0.02, dt_exponent=1.0))
    assert half.run_id != one.run_id != make_run().run_id
    assert RunParams.from_dict(one.to_dict()) == one
    assert one.to_dict()["integration"]["dt_exponent"] == 1.0


@pytest.mark.parametrize(("dt_rate", "exponent", "rate", "expected"), [
    (0.0, 0.5, 0.001, 1e-3),      # off: the same dt at every rate
    (0.01, 0.5, 0.05, 1e-3),      # above dt_rate: dt itself
    (0.01, 0.5, 0.01, 1e-3),
    (0.01, 0.5, 0.0025, 5e-4),    # dt (1/4)^(1/2)
    (0.01, 1.0, 0.001, 1e-4),     # dt (1/10)^1
])
def test_dt_at_scales_below_dt_rate(dt_rate: float, exponent: float, rate: float,
                                    expected: float) -> None:
    integ = IntegrationParams(dt=1e-3, dt_rate=dt_rate, dt_exponent=exponent)
    assert integ.dt_at(rate) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("changes", "match"), [
    ({"dt_rate": -0.01}, r"dt_rate = -0\.01 is outside \[0, inf\).*--dt-rate 0\.005"),
    ({"dt_rate": 0.01, "dt_exponent": 0.0},
     r"dt_exponent = 0\.0 is outside \(0, 2\].*--dt-exponent 0\.5"),
    ({"dt_rate": 0.01, "dt_exponent": 3.0}, r"dt_exponent = 3\.0 is outside \(0, 2\]"),
])
def test_dt_scaling_rejects_bad_values(changes: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        IntegrationParams(**changes)


def test_validation_uses_the_time_step_of_each_rate() -> None:
    # 5000 steps per sample at rate 0.1: with dt 1e-3 one sample covers the whole
    # strain of 0.5, none is left after the transient; at dt_at(0.1) = 1e-4 there
    # are 10 samples of strain 0.05, 5 of them after the transient
    ladder = LadderParams(rates=(0.1,), strain_per_rate=0.5, sample_every=5000,
                          transient_strain=0.25)
    with pytest.raises(ValueError, match=r"sample_every = 5000 leaves no sample after the "
                                         r"transient at rate 0\.1 .*dt 0\.001\)"):
        make_run(ladder=ladder, integration=IntegrationParams(dt=1e-3))
    integ = IntegrationParams(dt=1e-3, dt_rate=1.0, dt_exponent=1.0)
    run = make_run(ladder=ladder, integration=integ)
    assert run.ladder.n_samples(0.1, integ.dt_at(0.1)) == 10
    assert run.ladder.transient_samples(0.1, integ.dt_at(0.1)) == 5


def test_run_id_same_for_scalar_and_tuple_strain() -> None:
    scalar = LadderParams(**LADDER)
    assert scalar.strain_per_rate == (2.0, 2.0, 2.0)
    assert make_run(ladder=scalar).run_id == make_run(
        ladder=dataclasses.replace(scalar, strain_per_rate=(2.0, 2.0, 2.0))).run_id


# ----------------------------------------------------------------- round trips


def test_to_dict_from_dict_round_trip() -> None:
    run = make_run(model=ModelParams(eps=0.05), system=SystemParams(phi=0.7, seed=7))
    data = run.to_dict()
    assert set(data) == {"model", "system", "integration", "ladder"}
    assert data["ladder"]["rates"] == [0.1, 0.03, 0.01]
    assert RunParams.from_dict(data) == run
    assert RunParams.from_dict(json.loads(json.dumps(data))) == run


def test_from_dict_fills_defaults() -> None:
    run = RunParams.from_dict({"system": {"phi": 0.7}, "ladder": dict(LADDER)})
    assert run.system == SystemParams(phi=0.7)
    assert run.model == ModelParams()


@pytest.mark.parametrize(("data", "match"), [
    ({"system": {"foo": 1}, "ladder": LADDER},
     r"^unknown parameter 'foo' in section 'system'; allowed: phi, length, seed$"),
    ({"model": {"eps": 0.1, "x": 1, "y": 2}, "ladder": LADDER},
     r"unknown parameters 'x', 'y' in section 'model'; allowed: C, exponent"),
    ({"sytem": {}, "ladder": LADDER}, r"unknown section 'sytem'; allowed: model, system"),
    ({"system": {}}, r"missing section 'ladder'"),
    ({"ladder": {"rates": [0.1]}},
     r"missing parameters 'strain_per_rate', 'sample_every', 'transient_strain' "
     r"in section 'ladder'"),
    ({"system": [0.8], "ladder": LADDER}, r"section 'system' is \[0.8\], not a mapping"),
    ([1, 2], r"not a mapping of section names"),
])
def test_from_dict_errors(data: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RunParams.from_dict(data)


def test_sections_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        SystemParams().phi = 0.5  # type: ignore[misc]


# ------------------------------------------------------------------ validation


@pytest.mark.parametrize(("cls", "kwargs", "match"), [
    (SystemParams, {"phi": 0.9},
     r"^phi = 0\.9 is outside \(0, 0\.84\): the packing fraction must be below random close "
     r"packing; choose e\.g\. --phi 0\.8$"),
    (SystemParams, {"phi": 0.84}, r"phi = 0\.84 is outside \(0, 0\.84\)"),
    (SystemParams, {"phi": 0.0}, r"phi = 0\.0 is outside \(0, 0\.84\)"),
    (SystemParams, {"phi": "0.8"}, r"phi = '0\.8' is not a number: .*--phi 0\.8"),
    (SystemParams, {"phi": math.nan}, r"phi = nan is not a finite number"),
    (SystemParams, {"length": -1.0}, r"length = -1\.0 is outside \(0, inf\).*--length 20"),
    (SystemParams, {"seed": 0}, r"seed = 0 is outside \[1, 900000000\].*--first-seed 1$"),
    (SystemParams, {"seed": 1.5}, r"seed = 1\.5 is not an integer"),
    (SystemParams, {"seed": True}, r"seed = True is not an integer"),
    (ModelParams, {"eps": -0.01},
     r"eps = -0\.01 is outside \[0, inf\): the capillary bridge energy must be non-negative"),
    (ModelParams, {"C": 0.0}, r"C = 0\.0 is outside \(0, inf\): the hardness .*--C 300"),
    (ModelParams, {"exponent": -0.5}, r"exponent = -0\.5 is outside \(0, inf\)"),
    (ModelParams, {"Fc": -1.0}, r"Fc = -1\.0 is outside \[0, inf\)"),
    (ModelParams, {"Fc": 0.0},
     r"Fc = 0\.0 is zero while eps = 0\.01 > 0.*; choose e\.g\. Fc=1\.0 \(or --eps 0"),
    (ModelParams, {"size_ratio": 0.9}, r"size_ratio = 0\.9 is outside \[1, inf\)"),
    (ModelParams, {"mean_diameter": 0.0}, r"mean_diameter = 0\.0 is outside \(0, inf\)"),
    (ModelParams, {"density": -1.0}, r"density = -1\.0 is outside \(0, inf\)"),
    (ModelParams, {"dimension": 4}, r"dimension = 4 is not one of 2, 3: the particles are disks"),
    (IntegrationParams, {"integrator": "gear5"},
     r"integrator = 'gear5' is not one of 'verlet', 'gear': .*Gear predictor-corrector "
     r"\(fix nve/gear\); choose e\.g\. --integrator gear$"),
    (IntegrationParams, {"integrator": 5}, r"integrator = 5 is not a string"),
    (IntegrationParams, {"dt": 0.0}, r"dt = 0\.0 is outside \(0, inf\).*--dt 0\.001"),
    (IntegrationParams, {"skin": -0.1}, r"skin = -0\.1 is outside \(0, inf\)"),
    (LadderParams, {"rates": ()}, r"rates = \(\) is empty: .*--rates 0\.1 0\.03 0\.01"),
    (LadderParams, {"rates": 0.1}, r"rates = 0\.1 is not a sequence of numbers"),
    (LadderParams, {"rates": (0.1, -0.01, -0.02)}, r"rates\[1\] = -0\.01 is outside \(0, inf\)"),
    (LadderParams, {"rates": (0.1, 0.1, 0.01)},
     r"rates = \(0\.1, 0\.1, 0\.01\) is not strictly decreasing \(rates\[1\] = 0\.1 >= "
     r"rates\[0\] = 0\.1\)"),
    (LadderParams, {"rates": (0.01, 0.03, 0.1)}, r"is not strictly decreasing"),
    (LadderParams, {"strain_per_rate": (1.0, 2.0)},
     r"strain_per_rate = \(1\.0, 2\.0\) has 2 values but rates has 3"),
    (LadderParams, {"strain_per_rate": 0.0}, r"strain_per_rate\[0\] = 0\.0 is outside"),
    (LadderParams, {"sample_every": 0}, r"sample_every = 0 is outside \[1, inf\)"),
    (LadderParams, {"transient_strain": -0.1}, r"transient_strain = -0\.1 is outside \[0, inf\)"),
    (LadderParams, {"strain_per_rate": (2.0, 0.4, 2.0)},
     r"transient_strain = 0\.5 is not below the strain 0\.4 run at rate 0\.03: .*"
     r"--transient-strain 0\.1$"),
])
def test_validation_errors(cls: type, kwargs: dict, match: str) -> None:
    base = LADDER if cls is LadderParams else {}
    with pytest.raises(ValueError, match=match):
        cls(**{**base, **kwargs})


def test_box_must_hold_four_cutoffs() -> None:
    model = ModelParams(eps=0.5)  # cutoff = 2 * 1.4 / 2.4 + 0.5
    cutoff = 2 * 1.4 / 2.4 + 0.5
    assert model.cutoff == pytest.approx(cutoff)
    make_run(model=model, system=SystemParams(length=4 * cutoff + 1e-9))
    with pytest.raises(ValueError, match=r"^length = 6\.6 is outside \[6\.67, inf\): the box "
                       r"must be at least 4 x the interaction cutoff 2 R_large \+ eps/Fc = "
                       r"1\.67 long; choose e\.g\. --length 7$"):
        make_run(model=model, system=SystemParams(length=6.6))


def test_samples_must_remain_after_transient() -> None:
    ladder = LadderParams(rates=(0.1,), strain_per_rate=1.0, sample_every=10_000,
                          transient_strain=0.5)
    with pytest.raises(ValueError, match=r"sample_every = 10000 leaves no sample after the "
                       r"transient at rate 0\.1 .*--sample-every 500$"):
        make_run(ladder=ladder)


def test_run_rejects_wrong_section_type() -> None:
    with pytest.raises(ValueError, match=r"system = \{'phi': 0\.8\} is not a SystemParams"):
        make_run(system={"phi": 0.8})


def test_low_phi_warns_about_shear_bands() -> None:
    with pytest.warns(UserWarning, match=r"phi = 0\.5 is below 0\.54: the disks .*shear bands"):
        make_run(system=SystemParams(phi=0.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_run(system=SystemParams(phi=0.54))
        # the paper's bound is for disks: spheres at 0.5 do not warn
        make_run(system=SystemParams(phi=0.5, length=8.0),
                 model=ModelParams(dimension=3))


# -------------------------------------------------------------------- geometry


@pytest.mark.parametrize(("ratio", "diameter"), [(1.4, 1.0), (1.0, 2.0), (2.0, 0.5)])
def test_radii(ratio: float, diameter: float) -> None:
    small, large = radii(ratio, diameter)
    assert small + large == pytest.approx(diameter)
    assert large / small == pytest.approx(ratio)


def test_paper_geometry() -> None:
    run = make_run()
    assert run.model.radii == pytest.approx((1 / 2.4, 1.4 / 2.4))
    assert run.model.cutoff == pytest.approx(2 * 1.4 / 2.4 + 0.01)
    assert run.n_particles == 396
    assert run.realised_phi == pytest.approx(0.8, abs=2e-3)


@pytest.mark.parametrize(("phi", "length"), [(0.8, 20.0), (0.6, 13.3), (0.83, 50.0), (0.1, 7.0)])
def test_n_particles_realises_phi(phi: float, length: float) -> None:
    n = n_particles(phi, length)
    assert n >= 2 and n % 2 == 0
    pair_area = math.pi * sum(r**2 for r in radii(1.4, 1.0))
    assert abs(realised_phi(n, length) - phi) <= pair_area / (2 * length**2) + 1e-12


def test_n_particles_at_least_two() -> None:
    assert n_particles(1e-6, 5.0) == 2


@pytest.mark.parametrize("n", [0, 3, -2])
def test_realised_phi_rejects_odd_counts(n: int) -> None:
    with pytest.raises(ValueError, match=rf"n = {n} is not a positive even number"):
        realised_phi(n, 20.0)


# ---------------------------------------------------------------------- ladder


@pytest.mark.parametrize("rate", LADDER["rates"])
@pytest.mark.parametrize("dt", [2e-3, 1e-3, 3e-4])
def test_steps_cover_strain_in_whole_samples(rate: float, dt: float) -> None:
    ladder = LadderParams(**LADDER)
    steps = ladder.steps_at(rate, dt)
    assert steps % ladder.sample_every == 0
    assert steps == ladder.n_samples(rate, dt) * ladder.sample_every
    strain_per_sample = rate * ladder.sample_interval(dt)
    assert 2.0 - 1e-9 <= steps * rate * dt < 2.0 + strain_per_sample
    skipped = ladder.transient_samples(rate, dt)
    assert 0.5 - 1e-9 <= skipped * strain_per_sample < 0.5 + strain_per_sample


def test_steps_exact_when_divisible() -> None:
    ladder = LadderParams(**LADDER)
    assert ladder.steps_at(0.1, 2e-3) == 10_000
    assert ladder.sample_interval(2e-3) == pytest.approx(0.1)


def test_ladder_helpers_errors() -> None:
    ladder = LadderParams(**LADDER)
    with pytest.raises(ValueError, match=r"rate 0\.05 is not on the ladder"):
        ladder.steps_at(0.05, 2e-3)
    with pytest.raises(ValueError, match=r"dt = 0\.0 is outside \(0, inf\)"):
        ladder.steps_at(0.1, 0.0)


# --------------------------------------------------------------------- presets


@pytest.mark.parametrize(("name", "count", "fast", "slow", "strain"), [
    ("quick", 6, 0.05, 0.004, 2.0), ("standard", 8, 0.05, 0.001, 5.0),
    ("paper", 10, 0.05, 0.0005, 20.0)])
def test_presets_are_valid_geometric_ladders(name: str, count: int, fast: float,
                                             slow: float, strain: float) -> None:
    """Each preset is the ladder the README documents (rates and strain per rate)."""
    ladder = preset(name)
    assert isinstance(ladder, LadderParams)
    assert len(ladder.rates) == count
    assert (ladder.rates[0], ladder.rates[-1]) == (fast, slow)
    assert ladder.strain_per_rate == (strain,) * count
    ratios = [b / a for a, b in zip(ladder.rates, ladder.rates[1:], strict=False)]
    assert max(ratios) == pytest.approx(min(ratios), rel=0.05)
    make_run(ladder=ladder)  # valid with the default model, system and integration


def test_preset_names() -> None:
    """Every name gives its own ladder: the one of its factory, unlike the others'."""
    assert list(PRESETS) == ["quick", "standard", "paper"]
    ladders = {name: preset(name) for name in PRESETS}
    for name, ladder in ladders.items():
        assert ladder == PRESETS[name]()
    assert len(set(ladders.values())) == len(PRESETS)


def test_unknown_preset() -> None:
    with pytest.raises(ValueError, match=r"^unknown preset 'fast'; allowed: quick, standard, "
                       r"paper$"):
        preset("fast")


# --------------------------------------------------------------- friction and restitution


@pytest.mark.parametrize("contact", [{}, {"friction": 0.0}, {"restitution": 1.0},
                                     {"friction": 0, "restitution": 1}])
def test_the_paper_contacts_keep_their_run_id(contact: dict) -> None:
    """friction 0 and restitution 1, given or not, leave the stored id unchanged."""
    model = ModelParams(**contact)
    assert not model.granular
    assert "friction" not in model.to_dict() and "restitution" not in model.to_dict()
    assert make_run(model=model).run_id == "54bb0e435db14e0b"


@pytest.mark.parametrize(("contact", "key"), [({"friction": 0.3}, "friction"),
                                              ({"restitution": 0.9}, "restitution")])
def test_friction_or_restitution_enters_the_run_id(contact: dict, key: str) -> None:
    model = ModelParams(**contact)
    assert model.granular and model.to_dict()[key] == contact[key]
    run = make_run(model=model)
    assert run.run_id != "54bb0e435db14e0b"
    assert RunParams.from_dict(run.to_dict()) == run


@pytest.mark.parametrize(("contact", "match"), [
    ({"friction": -0.1}, r"friction = -0\.1 is outside \[0, inf\).*--friction 0\.3"),
    ({"restitution": 0.0}, r"restitution = 0\.0 is outside \(0, 1\].*--restitution 0\.9"),
    ({"restitution": 1.5}, r"restitution = 1\.5 is outside \(0, 1\]"),
    ({"friction": 0.3, "Fc": 0.0, "eps": 0.0}, r"Fc = 0\.0 is zero with friction = 0\.3"),
])
def test_bad_contact_parameters_are_refused(contact: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ModelParams(**contact)


@pytest.mark.parametrize("dimension", [2, 3])
@pytest.mark.parametrize("contact", [{"friction": 0.3}, {"restitution": 0.8}])
def test_gear_is_refused_with_granular_contacts(contact: dict, dimension: int) -> None:
    """fix nve/gear has no rotations: the run names the integrator, the value and the fix."""
    model = ModelParams(dimension=dimension, **contact)
    with pytest.raises(ValueError, match=r"integrator = 'gear' does not take friction.*"
                                         r"fix nve/gear has no rotational.*--integrator verlet"):
        make_run(model=model, system=SystemParams(phi=0.58),
                 integration=IntegrationParams(integrator="gear"))
    assert make_run(model=model, system=SystemParams(phi=0.58)).integration.integrator == \
        "verlet"


@pytest.mark.parametrize("contact", [{"friction": 0.3}, {"restitution": 0.8},
                                     {"friction": 0.5, "restitution": 0.7}])
def test_spheres_take_friction_and_restitution(contact: dict) -> None:
    """Spheres have the granular contacts of disks, with the same coefficients (the
    Hertz law is a force in both); the scene is part of the id."""
    from wetgran.params import granular_contact

    spheres = ModelParams(dimension=3, **contact)
    assert spheres.granular
    assert granular_contact(spheres) == granular_contact(ModelParams(**contact))
    run = make_run(model=spheres, system=SystemParams(phi=0.58))
    assert RunParams.from_dict(run.to_dict()) == run
    others = {make_run(model=ModelParams(**contact), system=SystemParams(phi=0.58)).run_id,
              make_run(model=ModelParams(dimension=3), system=SystemParams(phi=0.58)).run_id}
    assert run.run_id not in others and len(others) == 2


def test_the_hertz_stiffness_matches_eq3_at_fc() -> None:
    """At the matched overlap both laws give Fc for two mean disks; at n = 3/2 k_n = C."""
    from wetgran.params import granular_contact, matched_overlap

    model = ModelParams(friction=0.3)
    delta, r_pair = matched_overlap(model), model.mean_diameter / 4
    contact = granular_contact(model)
    assert model.C * math.sqrt(r_pair) * delta**model.exponent == pytest.approx(model.Fc)
    assert contact.kn * math.sqrt(r_pair) * delta**1.5 == pytest.approx(model.Fc)
    assert contact.kt == pytest.approx(model.Fc / delta)
    assert granular_contact(ModelParams(friction=0.3, exponent=1.5)).kn == pytest.approx(300.0)
    with pytest.raises(ValueError, match="friction = 0 and restitution = 1"):
        granular_contact(ModelParams())


@pytest.mark.parametrize(("phi", "ok"), [(0.58, True), (0.639, True), (0.64, False),
                                         (0.646, False)])
def test_spheres_pack_below_their_random_close_packing(phi: float, ok: bool) -> None:
    """The volume fraction of spheres is bounded by 0.64 (measured by bench_jamming)."""
    kwargs = {"model": ModelParams(dimension=3), "system": SystemParams(phi=phi, length=8.0),
              "ladder": preset("quick")}
    if ok:
        assert RunParams(**kwargs).system.phi == phi
        return
    with pytest.raises(ValueError, match=rf"phi = {phi} is outside \(0, 0\.64\) for "
                                         r"dimension = 3: .*jamming fraction 0\.64 .*"
                                         r"by benchmarks/bench_jamming\.py\); "
                                         r"choose e\.g\. --phi 0\.58$"):
        RunParams(**kwargs)


def test_spheres_number_and_volume_fraction() -> None:
    """N and the realised phi of a run of spheres are those of the volume fraction."""
    run = RunParams(model=ModelParams(dimension=3), system=SystemParams(phi=0.58, length=8.0),
                    ladder=preset("quick"))
    r_s, r_l = 1.0 / 2.4, 1.4 / 2.4
    pair = 4.0 / 3.0 * math.pi * (r_s**3 + r_l**3)
    assert run.n_particles == 2 * round(0.58 * 8.0**3 / pair) == 524
    assert math.isclose(run.realised_phi, 262 * pair / 8.0**3, rel_tol=1e-14)
    assert run.run_id != dataclasses.replace(run, model=ModelParams()).run_id
