"""The target mode in a scene other than the paper's: the error model's ``scene``, the
refusal of another scene, and the scene in the plans (dimension, friction, Verlet, box).

Every error model here is a small synthetic one (:func:`_error_model`), never a real
calibration; one test runs a tiny target measurement of spheres (LAMMPS, seconds).
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path
from typing import Any

import pytest

from wetgran.cli import main
from wetgran.options import plan_from
from wetgran.params import n_particles
from wetgran.phase_data import plan_inputs_of, replan, target_command
from wetgran.scene import PAPER_SCENE, Scene
from wetgran.target import ErrorModel, load_error_model, plan
from wetgran.target.shipped import shipped_error_model

SPHERES = Scene(3)
FRICTION = Scene(2, 0.5)
POINT_3D = (0.58, 0.05)


def _error_model(scene: Scene = SPHERES, length: float = 8.0,
                 point: tuple[float, float] = POINT_3D) -> dict[str, Any]:
    """An error model of ``scene`` calibrated at one point in the box ``length`` (against
    twice it): a Verlet model 1 % off the reference, a reference of Gear (Verlet dt
    0.0005 for granular contacts), seed scatter 6 % at strain 2."""
    phi, eps = point
    ref = ("verlet", 0.0005) if scene.granular else ("gear", 0.001)
    at = {"phi": phi, "eps": eps, "length": length}
    return {
        "format": "wetgran-error-model", "format_version": 1, "source": "test",
        "scene": scene.to_json(),
        "reference": {"integrator": ref[0], "dt": ref[1], "C": 300.0, "exponent": 0.5,
                      "ladder": "quick", "length": length, "strain_per_rate": 2.0,
                      "transient_strain": 0.5},
        "models": [
            {"name": "default", "integrator": "verlet", "dt": 0.001, "C": 300.0,
             "exponent": 0.5, "cpu_per_atom_step": 1e-7,
             "bias": [{**at, "value": 0.01, "noise": 0.005, "seeds": 8}]},
            {"name": "ref", "integrator": ref[0], "dt": ref[1], "C": 300.0,
             "exponent": 0.5, "cpu_per_atom_step": 1.2e-7,
             "bias": [{**at, "value": 0.0, "noise": 0.0, "seeds": 12}]}],
        "finite_size": [{**at, "against": 2 * length, "value": 0.01, "noise": 0.01,
                         "seeds": 3}],
        "seed_scatter": [{**at, "strain_per_rate": 2.0, "transient_strain": 0.5,
                          "rel_sd": 0.06, "seeds": 12}],
        "ladder": {"fast": 0.05, "ratio": 0.6, "initial_lowest": 0.00663, "floor": 0.001,
                   "strain_min": 2.0, "transient": 0.5, "strain_chunk": 0.5,
                   "strain_max": 4.0}}


def _write(tmp_path: Path, doc: dict[str, Any], name: str = "em.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


# ------------------------------------------------------------ the error model's scene


def test_a_file_without_a_scene_is_the_papers() -> None:
    """The shipped file has no ``scene``: it is of the paper's disks, and the same file
    with the paper's scene written out reads the same."""
    shipped = load_error_model()
    assert shipped.scene == PAPER_SCENE
    doc = _error_model()
    del doc["scene"]
    assert ErrorModel.from_dict(doc).scene == PAPER_SCENE
    doc["scene"] = PAPER_SCENE.to_json()
    assert ErrorModel.from_dict(doc).scene == PAPER_SCENE


@pytest.mark.parametrize("scene", [SPHERES, FRICTION, Scene(2, 0.0, 0.9), Scene(3, 0.3)],
                         ids=lambda s: s.name)
def test_the_scene_is_read_and_written(scene: Scene, tmp_path: Path) -> None:
    """The scene of a file is read back as written, through the file the target mode
    reads."""
    em = load_error_model(_write(tmp_path, _error_model(scene)))
    assert em.scene == scene
    assert Scene.from_json(json.loads((tmp_path / "em.json").read_text())["scene"]) == scene


BAD_SCENES = [
    ("3d", r"scene = '3d' is not an object: give \{\"dimension\": 3"),
    ({"dimension": 4}, r"dimension = 4 is not one of 2, 3"),
]


@pytest.mark.parametrize(("scene", "message"), BAD_SCENES, ids=["text", "dimension 4"])
def test_a_bad_scene_is_one_line(scene: Any, message: str) -> None:
    doc = {**_error_model(), "scene": scene}
    with pytest.raises(ValueError, match=r"^error model \(dict\): " + message):
        ErrorModel.from_dict(doc)


def test_a_gear_model_in_a_granular_scene_is_refused() -> None:
    """Gear has no rotations: an error model of frictional grains cannot hold it."""
    doc = _error_model(FRICTION)
    doc["models"][1]["integrator"] = "gear"
    with pytest.raises(ValueError, match=r"is of scene mu0\.5 \(dimension 2, friction 0\.5, "
                                         r"restitution 1\) but has the Gear model\(s\) ref: "
                                         r"fix nve/gear has no rotations"):
        ErrorModel.from_dict(doc)


# --------------------------------------------------------------- the planner's scene


@pytest.mark.parametrize(("em_scene", "asked", "fix"), [
    (PAPER_SCENE, SPHERES, r"leave out --error-model \(wetgran ships an error model of "
                           r"scene 3d\) or give a file that 'wetgran calibrate --dimension 3 "
                           r"--phi P --eps E --save-error-model FILE' wrote$"),
    (PAPER_SCENE, FRICTION, r"run 'wetgran calibrate --friction 0\.5 --phi P --eps E "
                            r"--save-error-model FILE' at your points, then give "
                            r"--error-model FILE$"),
    (SPHERES, PAPER_SCENE, r"leave out --error-model \(wetgran ships an error model of "
                           r"scene 2d\)"),
    (SPHERES, Scene(3, 0.5), r"run 'wetgran calibrate --dimension 3 --friction 0\.5 "
                             r"--phi P"),
], ids=["2d model, 3d", "2d model, mu0.5", "3d model, 2d", "3d model, 3d_mu0.5"])
def test_the_planner_refuses_an_error_model_of_another_scene(em_scene: Scene, asked: Scene,
                                                             fix: str) -> None:
    em = (load_error_model() if em_scene == PAPER_SCENE
          else ErrorModel.from_dict(_error_model(em_scene)))
    with pytest.raises(ValueError, match=rf"^scene {asked.name} \(.*\) is not the scene of "
                                         rf"the error model .*, {em_scene.name} \(.*; {fix}"):
        plan(POINT_3D if asked.dimension == 3 else (0.8, 0.01), 0.1, error_model=em,
             scene=asked)


def test_a_plan_of_spheres_runs_spheres_in_the_error_models_box() -> None:
    """The plan's runs are of the error model's scene, in its reference box (L 8, 524
    spheres at phi 0.58), not the disks' L 20."""
    em = ErrorModel.from_dict(_error_model())
    p = plan(POINT_3D, 0.1, error_model=em, scene=SPHERES)
    assert p.length == 8.0 and p.scene == SPHERES
    assert p.n_particles == 524 == n_particles(0.58, 8.0, dimension=3)
    run = p.run_params(1)
    assert run.model.dimension == 3 and run.n_particles == 524
    assert p.to_dict()["scene"] == SPHERES.to_json()
    assert p.describe().splitlines()[0].endswith("(scene 3d: dimension 3, friction 0, "
                                                  "restitution 1)")
    assert plan(POINT_3D, 0.1, error_model=em).scene == SPHERES  # no scene asked: the model's


@pytest.mark.parametrize(("scene", "length"), [(SPHERES, 8.0), (PAPER_SCENE, 20.0)],
                         ids=["3d", "2d"])
def test_without_a_reference_box_the_plan_takes_the_scenes(scene: Scene,
                                                           length: float) -> None:
    """An error model that names no reference box plans in the scene's calibration box:
    a cube of L 8 for spheres (L 20 would hold about 8,000), L 20 for disks."""
    doc = _error_model(scene, length)
    del doc["reference"]["length"]
    p = plan(POINT_3D, 0.1, error_model=ErrorModel.from_dict(doc))
    assert p.length == length


def test_a_plan_of_frictional_grains_runs_verlet_with_friction() -> None:
    """Friction goes into the runs' model, and the integrator is Verlet (the reference
    of granular contacts is Verlet dt 0.0005, chosen at a tight target)."""
    em = ErrorModel.from_dict(_error_model(FRICTION, 20.0, (0.8, 0.01)))
    for target in (0.1, 0.02):
        p = plan((0.8, 0.01), target, error_model=em, scene=FRICTION)
        run = p.run_params(1)
        assert run.model.friction == 0.5 and run.model.granular
        assert run.integration.integrator == "verlet"
    assert p.contact.name == "ref" and run.integration.dt == 0.0005


def test_a_plan_of_the_papers_scene_records_no_scene() -> None:
    """A plan of disks writes no ``scene`` (its records are those they always were)."""
    p = plan((0.8, 0.01), 0.05, scene=PAPER_SCENE)
    assert "scene" not in p.to_dict() and "scene" not in p.describe()
    assert p.run_params(1).model.dimension == 2


def test_the_seed_scatter_of_spheres_scales_with_their_number() -> None:
    """One seed's scatter is an average over N ~ L^d grains: (L_entry / L)^(3/2) for
    spheres, L_entry / L for disks."""
    for scene, power in ((SPHERES, 1.5), (PAPER_SCENE, 1.0)):
        em = ErrorModel.from_dict(_error_model(scene))
        at_8, _ = em.seed_scatter_at(*POINT_3D, 8.0, 2.0)
        at_16, _ = em.seed_scatter_at(*POINT_3D, 16.0, 2.0)
        assert at_8 == pytest.approx(0.06)
        assert at_16 == pytest.approx(0.06 * 0.5**power, rel=1e-12)


def test_an_error_model_without_a_finite_size_entry_names_the_calibration() -> None:
    doc = _error_model()
    doc["finite_size"] = []
    with pytest.raises(ValueError, match=r"length = 8: the error model \(dict\) has no "
                                         r"finite-size entry.*'wetgran calibrate --dimension 3 "
                                         r"--phi P --eps E --finite-size --save-error-model "
                                         r"FILE'$"):
        plan(POINT_3D, 0.1, error_model=ErrorModel.from_dict(doc))


def test_the_command_of_a_target_point_of_spheres_names_the_scene() -> None:
    """The stored command of a target measurement of spheres reruns spheres (into the
    file of their key), with the error model it ran with."""
    em = ErrorModel.from_dict(_error_model(), path="em3d.json")
    p = plan(POINT_3D, 0.1, error_model=em)
    record = {**p.to_dict(), "max_cpu_hours": None, "predicted_cost": p.to_dict()["cost"]}
    command, note = target_command(record, *POINT_3D)
    assert note is None and command is not None
    argv = shlex.split(command)
    assert argv[argv.index("--dimension") + 1] == "3"
    assert argv[argv.index("--out") + 1] == "phi0.58_eps0.05_L8_3d.h5"
    assert argv[argv.index("--error-model") + 1] == "em3d.json"


def test_the_command_of_a_point_planned_from_the_shipped_spheres_names_no_file() -> None:
    """A target point of spheres planned from their shipped model reruns with the scene's
    options and no --error-model (the rerun reads the shipped model of its scene); its
    planner inputs name none and plan it again from that model."""
    p = plan((0.62, 0.05), 0.1, error_model=load_error_model(scene=SPHERES), scene=SPHERES)
    record = {**p.to_dict(), "max_cpu_hours": None, "predicted_cost": p.to_dict()["cost"]}
    assert record["error_model"] == "wetgran/data/error_model_3d.json"
    command, note = target_command(record, 0.62, 0.05)
    assert note is None and command is not None
    argv = shlex.split(command)
    assert argv[argv.index("--dimension") + 1] == "3" and "--error-model" not in argv
    inputs = plan_inputs_of(record)
    assert inputs is not None and inputs["error_model"] is None
    assert plan_from((0.62, 0.05), inputs, scene=SPHERES).to_dict() == p.to_dict()
    # re-evaluated with a copy of that model: the settings left to the planner are checked
    # against the point's own model, the shipped one of its scene
    entry = {"key": "phi0.62_eps0.05_L8_3d", "phi": 0.62, "eps": 0.05, "length": 8.0,
             "target": {"plan_inputs": inputs}}
    copy = ErrorModel.from_dict(json.loads(shipped_error_model(SPHERES).read_text()),
                                path="copy.json")
    again = replan(entry, copy)
    assert again.error_model_path == "copy.json"
    assert {t: again.terms[t].value for t in again.terms} == \
        {t: p.terms[t].value for t in p.terms}


# ---------------------------------------------------------------------- the dry run


def test_the_dry_run_of_spheres_plans_with_their_error_model(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, _error_model())
    code = main(["measure", "--dimension", "3", "--phi", "0.58", "--eps", "0.05", "--length",
                 "8", "--target-error", "0.05", "--error-model", str(path), "--dry-run"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "box: L 8 (N = 524) (fixed)" in out and "(scene 3d: dimension 3" in out
    assert "dry run: nothing was run" in out


@pytest.mark.parametrize(("args", "message"), [
    (["--dimension", "3", "--phi", "0.58", "--error-model", "SHIPPED"],
     r"scene 3d .* is not the scene of the error model .*error_model\.json, 2d"),
    (["--friction", "0.5", "--phi", "0.8"],
     r"^wetgran measure: error: no error model of scene mu0\.5 \(dimension 2, friction 0\.5, "
     r"restitution 1\) is shipped with wetgran \(it ships those of scenes 2d, 3d[^)]*\): the "
     r"target mode needs an error model of scene mu0\.5; run 'wetgran calibrate --friction "
     r"0\.5 --phi P --eps E --save-error-model FILE' at your points, then give "
     r"--error-model FILE$"),
    (["--phi", "0.8", "--error-model", "EM3D"], r"scene 2d .* is not the scene of the error "
                                                r"model .*em\.json, 3d"),
    (["--friction", "0.5", "--phi", "0.8", "--error-model", "EM3D"],
     r"scene mu0\.5 .* is not the scene of the error model .*em\.json, 3d"),
], ids=["3d, disks' model", "mu0.5, none shipped", "2d, 3d model", "mu0.5, 3d model"])
def test_the_dry_run_refuses_another_scene_in_one_line(
        args: list[str], message: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, _error_model())
    files = {"EM3D": str(path), "SHIPPED": str(shipped_error_model())}
    args = [files.get(a, a) for a in args]
    code = main(["measure", *args, "--eps", "0.05", "--target-error", "0.05", "--dry-run"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(message, err), err


@pytest.mark.parametrize("args", [[], ["--error-model", "SHIPPED_3D"]],
                         ids=["shipped", "named"])
def test_the_dry_run_of_spheres_plans_from_their_shipped_model(
        args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Without --error-model, spheres plan from ``wetgran/data/error_model_3d.json``: at
    its calibrated point (phi 0.62, eps 0.05, L 8) the model and finite-size terms are
    measured, as with the file named."""
    files = {"SHIPPED_3D": str(shipped_error_model(SPHERES))}
    code = main(["measure", "--dimension", "3", "--phi", "0.62", "--eps", "0.05", "--length",
                 "8", "--target-error", "0.05", "--dry-run", "--json",
                 *(files.get(a, a) for a in args)])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert Scene.from_json(doc["scene"]) == SPHERES
    assert doc["error_model"] == (files["SHIPPED_3D"] if args
                                  else "wetgran/data/error_model_3d.json")
    for term, source in (("model", "model default measured at phi 0.62, eps 0.05, L 8"),
                         ("finite_size", "L 8 against L 16 measured at phi 0.62, eps 0.05")):
        assert doc["predicted"][term]["status"] == "measured"
        assert doc["predicted"][term]["source"].startswith(source)


def test_the_dry_run_of_spheres_offers_the_calibration_of_their_scene(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Away from the calibrated point the terms are estimated: the offered calibration
    is of spheres, in the error model's box."""
    path = _write(tmp_path, _error_model())
    code = main(["measure", "--dimension", "3", "--phi", "0.55", "--eps", "0.05",
                 "--target-error", "0.2", "--error-model", str(path), "--dry-run"])
    out = capsys.readouterr().out
    assert code == 0
    assert f"wetgran calibrate --dimension 3 --phi 0.55 --eps 0.05 --finite-size " \
           f"--save-error-model {path}" in out
    assert "ref_L16 3 seeds" in out


# ----------------------------------------------------- a target measurement of spheres


def test_a_target_measurement_of_spheres_stores_spheres_and_their_command(
        tmp_path: Path) -> None:
    """A real (tiny) target measurement of spheres, one round (seeds and rates fixed): the
    runs are spheres, the measurement's key ends in ``_3d``, the record names the scene,
    and the exported command reruns spheres with the same error model."""
    from wetgran.storage import ResultsFile
    from wetgran.target import measure_to_target

    point = (0.55, 0.05)
    doc = _error_model(SPHERES, 6.0, point)
    doc["ladder"].update(initial_lowest=0.0125, floor=0.00625, strain_min=0.4,
                         transient=0.1, strain_chunk=0.2, strain_max=0.6, sample_time=0.02,
                         min_rates=3)
    doc["reference"].update(strain_per_rate=0.4, transient_strain=0.1)
    path = _write(tmp_path, doc)
    out = tmp_path / "t.h5"
    r = measure_to_target(point, out, 0.9, error_model=load_error_model(path),
                          fixed={"seeds": 3, "rates": (0.05, 0.025, 0.0125)},
                          dump_frames=0, n_boot=50)
    key = "phi0.55_eps0.05_L6_3d"
    assert r.measurement.key == key and r.plan.n_particles == n_particles(0.55, 6.0,
                                                                          dimension=3)
    rf = ResultsFile(out)
    assert all(rf.read_run(i)["params"]["model"]["dimension"] == 3 for i in r.run_ids)
    record = json.loads(rf.read_group(f"targets/{key}")["record"])
    assert record["scene"] == SPHERES.to_json()
    command, note = target_command(record, *point)
    assert note is None and command is not None
    argv = shlex.split(command)
    assert argv[argv.index("--dimension") + 1] == "3"
    assert argv[argv.index("--out") + 1] == f"{key}.h5"
