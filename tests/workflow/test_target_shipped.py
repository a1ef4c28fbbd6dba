"""The error models shipped with wetgran, one file per calibrated scene
(:mod:`wetgran.target.shipped`): which file a scene reads, how records name them, and
that every one of them reads as an error model of its own scene."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from wetgran.phase_data import PACKAGE_ERROR_MODEL, error_model_record
from wetgran.scene import PAPER_SCENE, Scene
from wetgran.target import load_error_model, plan
from wetgran.target.shipped import (
    is_shipped,
    names_shipped,
    shipped_error_model,
    shipped_name,
    shipped_scene,
    shipped_scenes,
)

SPHERES = Scene(3)


def test_the_disks_and_the_spheres_are_shipped() -> None:
    """The paper's scene first, then the others by name; spheres among them."""
    scenes = shipped_scenes()
    assert scenes[0] == PAPER_SCENE and SPHERES in scenes
    assert [s.name for s in scenes[1:]] == sorted(s.name for s in scenes[1:])


@pytest.mark.parametrize("scene", shipped_scenes(), ids=lambda s: s.name)
def test_every_shipped_file_is_a_model_of_its_own_scene(scene: Scene) -> None:
    """Every file of the package data reads (without a path) as the error model of the
    scene its name says, named as the records name it, and is read-only."""
    file = shipped_error_model(scene)
    assert file.name == ("error_model.json" if scene == PAPER_SCENE
                         else f"error_model_{scene.name}.json")
    em = load_error_model(scene=scene)
    assert em.scene == scene and em.path == shipped_name(scene) == f"wetgran/data/{file.name}"
    assert em.measured and (em.models and em.seed_scatter)
    assert is_shipped(file) and shipped_scene(file) == scene and names_shipped(em.path)


def test_the_shipped_spheres_are_the_calibrated_file() -> None:
    """``wetgran/data/error_model_3d.json`` is the calibration of frictionless spheres
    stored with the benchmarks, byte for byte."""
    stored = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "error_model_3d.json"
    assert shipped_error_model(SPHERES).read_bytes() == stored.read_bytes()


@pytest.mark.parametrize("name", ["mine.json", "wetgran/data/mine.json",
                                  "data/error_model.json", "wetgran/data/error_model_4d.json",
                                  "wetgran/data/error_model_2d.json"])
def test_a_user_file_is_not_named_shipped(name: str) -> None:
    assert not names_shipped(name)


def test_a_copy_of_a_shipped_file_is_not_shipped(tmp_path: Path) -> None:
    """Shipped is where the file is: a copy elsewhere is the user's."""
    copy = tmp_path / "error_model_3d.json"
    copy.write_bytes(shipped_error_model(SPHERES).read_bytes())
    assert not is_shipped(copy) and shipped_scene(copy) is None


@pytest.mark.parametrize("scene", [PAPER_SCENE, SPHERES], ids=lambda s: s.name)
def test_the_package_model_of_a_document_is_that_of_its_scene(scene: Scene) -> None:
    """``wetgran export --error-model package`` re-evaluates with the shipped model of the
    document's scene, named and hashed as that file."""
    em, info = error_model_record(PACKAGE_ERROR_MODEL, scene)
    data = shipped_error_model(scene).read_bytes()
    assert em.scene == scene and info["path"] == shipped_name(scene)
    assert info["sha256"] == hashlib.sha256(data).hexdigest()
    assert info["source"] == json.loads(data)["source"]


def test_the_planner_of_a_scene_reads_its_shipped_model() -> None:
    """:func:`wetgran.target.plan` without an error model plans spheres from theirs."""
    p = plan((0.62, 0.05), 0.1, scene=SPHERES)
    assert p.error_model_path == shipped_name(SPHERES)
    assert p.terms["model"].status == "measured"


def test_a_scene_without_a_shipped_model_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match=r"^no error model of scene 3d_mu0\.5 \(dimension 3, "
                                         r"friction 0\.5, restitution 1\) is shipped with "
                                         r"wetgran \(it ships those of scenes 2d, 3d[^)]*\): "
                                         r"the target mode needs an error model of scene "
                                         r"3d_mu0\.5; run 'wetgran calibrate --dimension 3 "
                                         r"--friction 0\.5 --phi P --eps E --save-error-model "
                                         r"FILE' at your points, then give --error-model "
                                         r"FILE$"):
        load_error_model(scene=Scene(3, 0.5))
