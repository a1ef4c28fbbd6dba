"""The one table of the run options, tested both ways: every option's value goes to the
parameters, to a stored command line and back through the parser to the same
parameters; every parameter field the command line can set has exactly one option; the
config keys are the option keys."""

from __future__ import annotations

import json
import shlex
import warnings
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest

from wetgran.option_table import (
    CONFIG_KEYS,
    OPTIONS,
    TARGET_FIXABLE,
    TARGET_GROUP,
    field_flag,
    option,
)
from wetgran.options import (
    PLAN_INPUTS,
    build_parser,
    guard_params,
    merged,
    plan_from,
    plan_inputs,
    run_params,
    target_plans,
)
from wetgran.params import (
    GuardParams,
    ModelParams,
    RunParams,
    SystemParams,
    canonical_json,
    preset,
)
from wetgran.phase_data import measure_command, plan_inputs_of, target_command
from wetgran.target import load_error_model

SECTIONS = {**RunParams.SECTIONS, "guard": GuardParams}
"""Every parameter section an option can set."""
NO_OPTION = {("model", "Fc"), ("model", "size_ratio"), ("model", "mean_diameter"),
             ("model", "density"), ("ladder", "block_error"),
             ("ladder", "strain_chunk"), ("ladder", "max_strain_per_rate")}
"""The parameter fields no option sets (the Python API, or the target mode, sets them)."""

VALUES: dict[str, Any] = {
    "phi": 0.7, "eps": 0.05, "length": 24.5, "first_seed": 3, "preset": "standard",
    "rates": (0.05, 0.02, 0.01, 0.005), "strain_per_rate": 3.0, "sample_every": 150,
    "transient_strain": 0.25, "C": 150.123456789, "exponent": 1.5, "dt": 0.0005,
    "skin": 0.25, "dt_rate": 0.01, "dt_exponent": 1.0, "integrator": "gear",
    "guard_sample": 0.05, "guard_every": 0.2, "guard_trace": 2.0, "guard_overlap": 0.04,
    "guard_drift": 0.02, "guard_window": 5.0, "seeds": 4, "friction": 0.3, "restitution": 0.9,
    "dimension": 3,
}
"""A value other than the default of every option that sets a parameter or a fixed
setting of the target mode."""
WITH = {"dt_exponent": {"dt_rate": 0.01}, "dimension": {"phi": 0.58}}
"""What an option needs beside it to have an effect (the exponent scales dt below dt_rate)
or to be valid (spheres pack below 0.64)."""
POINT = {"phi": 0.8, "eps": 0.01}


def _parse(command: str) -> dict[str, Any]:
    argv = shlex.split(command)
    assert argv[:2] == ["wetgran", "measure"], command
    return merged(build_parser().parse_args(argv[1:]))


def _run(opts: dict[str, Any], seed: int | None = None) -> RunParams:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # phi below the shear-band limit
        return run_params(opts, opts["phi"], opts["eps"], seed)


PARAM_OPTIONS = [o for o in OPTIONS if o.section in RunParams.SECTIONS]
GUARD_OPTIONS = [o for o in OPTIONS if o.section == "guard"]


# ------------------------------------------------------------------------ the table


def test_every_parameter_field_the_cli_can_set_has_exactly_one_option() -> None:
    counts: dict[tuple[str, str], int] = {}
    for o in OPTIONS:
        if o.field is not None:
            assert o.section in SECTIONS, o.key
            assert o.field in SECTIONS[str(o.section)].__dataclass_fields__, o.key
            counts[(str(o.section), o.field)] = counts.get((str(o.section), o.field), 0) + 1
    assert {k: n for k, n in counts.items() if n != 1} == {}
    every = {(name, f.name) for name, cls in SECTIONS.items() for f in fields(cls)}
    assert every - set(counts) == NO_OPTION
    assert set(counts) <= every


def test_field_names_are_unique_across_sections() -> None:
    """:func:`field_flag` names a field by its name alone."""
    names = [f.name for cls in SECTIONS.values() for f in fields(cls)]
    assert len(names) == len(set(names))


def test_config_keys_are_the_option_keys() -> None:
    keys = [o.key for o in OPTIONS]
    assert len(keys) == len(set(keys)) and CONFIG_KEYS == set(keys)
    sub = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    dests = {name: {a.dest for a in p._actions} - {"help"} for name, p in sub.items()}
    assert dests["sweep"] == CONFIG_KEYS | {"config"}
    assert dests["measure"] == CONFIG_KEYS
    assert dests["deck"] == {o.key for o in OPTIONS if o.group != TARGET_GROUP} | {"data"}


def test_published_commands_name_the_fixed_settings_in_the_table_order() -> None:
    """The order of ``Plan.fixed`` and of the fixed settings in a stored target command is
    :data:`TARGET_FIXABLE`: that of the commands of the published phase diagram."""
    doc = json.loads((Path(__file__).parents[2] / "docs/data/phase_diagram.json").read_text())
    flags = {option(k).flag: i for i, k in enumerate(TARGET_FIXABLE) if k != "first_seed"}
    for point in doc["points"]:
        order = [flags[a] for a in shlex.split(point["command"]) if a in flags]
        assert len(order) >= 5 and order == sorted(order), point["command"]


def test_an_unknown_key_names_the_keys() -> None:
    assert option("first_seed").flag == "--first-seed"
    with pytest.raises(KeyError, match=r"no option has the key 'seed'; keys: phi, eps, "):
        option("seed")


def test_every_setting_option_has_a_test_value() -> None:
    settable = {o.key for o in OPTIONS if o.section is not None} | set(TARGET_FIXABLE)
    assert settable == set(VALUES)


@pytest.mark.parametrize(("cls", "kwargs", "suggestion"), [
    (SystemParams, {"seed": 0}, "choose e.g. --first-seed 1"),
    (SystemParams, {"length": -1.0}, "choose e.g. --length 20"),
    (ModelParams, {"size_ratio": 0.5}, "choose e.g. size_ratio=1.4"),
])
def test_parameter_errors_name_the_option_of_the_table(cls: type, kwargs: dict[str, Any],
                                                        suggestion: str) -> None:
    with pytest.raises(ValueError, match=rf"; {suggestion}$"):
        cls(**kwargs)
    name = next(iter(kwargs))
    assert field_flag(name) == next((o.flag for o in OPTIONS if o.field == name), None)


# ------------------------------------------------------------ option <-> parameters


@pytest.mark.parametrize("o", PARAM_OPTIONS, ids=lambda o: o.key)
def test_option_to_parameters_to_command_and_back(o: Any) -> None:
    opts = {**POINT, **WITH.get(o.key, {}), o.key: VALUES[o.key]}
    params = _run(opts)
    assert params != _run({**POINT, **WITH.get(o.key, {})})  # the option has an effect
    if o.field is not None:
        value = getattr(getattr(params, str(o.section)), o.field)
        assert value == VALUES[o.key] or value == (VALUES[o.key],) * len(params.ladder.rates)
    else:
        assert params.ladder == preset(VALUES[o.key])
    command, note = measure_command([params.to_dict()])
    assert note is None and command is not None
    again = _run(_parse(command))
    assert again == params and again.run_id == params.run_id


def test_seeds_to_runs_to_command_and_back() -> None:
    opts = {**POINT, "seeds": VALUES["seeds"], "first_seed": VALUES["first_seed"]}
    first = VALUES["first_seed"]
    runs = [_run(opts, s) for s in range(first, first + VALUES["seeds"])]
    command, _ = measure_command([r.to_dict() for r in runs])
    parsed = _parse(str(command))
    assert (parsed["seeds"], parsed["first_seed"]) == (VALUES["seeds"], first)
    assert [_run(parsed, s) for s in range(first, first + parsed["seeds"])] == runs


@pytest.mark.parametrize("o", GUARD_OPTIONS, ids=lambda o: o.key)
def test_guard_option_to_parameters_and_back(o: Any) -> None:
    guard = guard_params({o.key: VALUES[o.key]})
    assert getattr(guard, str(o.field)) == VALUES[o.key] != getattr(GuardParams(), str(o.field))
    command = shlex.join(["wetgran", "measure", "--phi", "0.8", "--eps", "0.01",
                          o.flag, o.text(VALUES[o.key])])
    assert guard_params(_parse(command)) == guard


# --------------------------------------------------- option <-> target-mode planner


@pytest.fixture(scope="module")
def error_model() -> Any:
    return load_error_model(None)


def _target_value(key: str, em: Any) -> Any:
    if key == "exponent":  # a calibrated one: the planner refuses others
        return next(m.exponent for m in em.models if m.exponent != ModelParams().exponent)
    return VALUES[key]


def _record(p: Any) -> dict[str, Any]:
    """What a target record holds of its plan (:meth:`wetgran.target.TargetResult.record`)."""
    d = p.to_dict()
    return {**d, "max_cpu_hours": p.max_cpu_hours, "predicted_cost": d["cost"]}


EXTRA_TARGET = [{"max_cpu_hours": 5.0}, {"min_seeds": 5}, {"systematics": "report"},
                {"jobs": 3}]


@pytest.mark.parametrize("given", [{k: None} for k in TARGET_FIXABLE] + EXTRA_TARGET,
                         ids=lambda g: next(iter(g)))
def test_target_option_to_plan_to_command_and_back(given: dict[str, Any],
                                                   error_model: Any) -> None:
    key, value = next(iter(given.items()))
    value = _target_value(key, error_model) if value is None else value
    opts = {"target_error": 0.5, **WITH.get(key, {}), key: value}
    p = target_plans(opts, [POINT["phi"]], [POINT["eps"]], error_model)[0]
    if key in TARGET_FIXABLE:
        assert key in p.fixed and p.fixed_values[key] == value
    record = _record(p)
    command, note = target_command(record, POINT["phi"], POINT["eps"])
    assert note is None and command is not None
    parsed = _parse(command)
    again = target_plans(parsed, [parsed["phi"]], [parsed["eps"]], error_model)[0].to_dict()
    want = p.to_dict()
    for name in ("fixed", "fixed_values"):  # the command always names the first seed
        assert set(again.pop(name)) == set(want.pop(name)) | {"first_seed"}
    want["cost"].pop("jobs"), again["cost"].pop("jobs")  # not in the command
    want["cost"].pop("wall_seconds"), again["cost"].pop("wall_seconds")
    assert again == want
    # the planner's inputs of the record give the same plan, jobs included
    inputs = plan_inputs_of(record)
    assert inputs is not None and set(inputs) == set(PLAN_INPUTS)
    assert canonical_json(inputs) == canonical_json({**plan_inputs(opts), "error_model": None})
    assert plan_from((POINT["phi"], POINT["eps"]), inputs, error_model).to_dict() == p.to_dict()


@pytest.mark.parametrize(("given", "refused", "shipped"),
                         [({"friction": 0.3}, "mu0.3", False),
                          ({"restitution": 0.9}, "e0.9", False),
                          ({"dimension": 3, "phi": 0.62}, "3d", True),
                          ({"friction": 0.0, "restitution": 1.0}, "", True)])
def test_the_shipped_model_refuses_another_scene(given: dict[str, Any], refused: str,
                                                 shipped: bool, error_model: Any) -> None:
    """The target mode takes the options of a scene; the shipped error model of the
    paper's disks plans their defaults only and refuses another scene, naming it and the
    fix: the shipped model of that scene (spheres), else the calibration that makes one.
    Without a model given, the scene's shipped one plans, or the scene is refused as one
    wetgran ships none of."""
    from wetgran.options import target_mode

    opts = {**POINT, "target_error": 0.05, **given}
    assert target_mode(opts)
    if refused:
        fix = (rf"leave out --error-model \(wetgran ships an error model of scene {refused}\)"
               if shipped else r"run 'wetgran calibrate --(friction|restitution) ")
        with pytest.raises(ValueError, match=rf"scene {refused} \(.*\) is not the scene of "
                                             rf"the error model .*; {fix}"):
            target_plans(opts, [opts["phi"]], [opts["eps"]], error_model)
    else:
        assert target_plans(opts, [opts["phi"]], [opts["eps"]], error_model)
    if shipped:
        (p,) = target_plans(opts, [opts["phi"]], [opts["eps"]])
        assert p.error_model_path == f"wetgran/data/error_model{'_' * bool(refused)}{refused}.json"
    else:
        with pytest.raises(ValueError, match=rf"^no error model of scene {refused} \(.*\) is "
                                             r"shipped with wetgran"):
            target_plans(opts, [opts["phi"]], [opts["eps"]])
