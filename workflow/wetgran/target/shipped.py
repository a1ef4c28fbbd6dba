"""The error models shipped with wetgran: one file per calibrated scene.

The package data holds ``wetgran/data/error_model.json``, the error model of the
paper's scene (disks, frictionless, elastic), and one file
``wetgran/data/error_model_<name>.json`` for every other scene calibrated, named by
:attr:`wetgran.scene.Scene.name` (``error_model_3d.json``: frictionless spheres).
:func:`shipped_error_model` is the one rule of which file a scene reads: the target
mode reads it where no ``--error-model FILE`` is given
(:func:`wetgran.target.load_error_model`), and a new file of
``wetgran calibrate --phi P --eps E --save-error-model FILE`` starts from it.  A scene
without a file has no shipped model (:func:`not_shipped`): its error model is the
user's, made by ``wetgran calibrate`` at their points (:func:`calibrate_command`).
Every shipped file is read-only to the calibration at a point (:func:`is_shipped`).
"""

from __future__ import annotations

import importlib.resources
import re
from pathlib import Path

from ..scene import PAPER_SCENE, Scene

__all__ = [
    "calibrate_command",
    "data_dir",
    "is_shipped",
    "names_shipped",
    "not_shipped",
    "shipped_error_model",
    "shipped_name",
    "shipped_scene",
    "shipped_scenes",
]

_FILE = re.compile(r"error_model(?:_(?P<scene>.+))?\.json")
"""The name of a shipped error model: ``error_model.json`` (the paper's scene) or
``error_model_<scene name>.json``."""
RECORD_DIR = "wetgran/data"
"""How a target record and a plan name the directory of the shipped error models."""


def data_dir() -> Path:
    """The package data directory that holds the shipped error models."""
    return Path(str(importlib.resources.files("wetgran") / "data"))


def _file_name(scene: Scene) -> str:
    """``error_model.json`` for the paper's scene, else ``error_model_<scene.name>.json``."""
    return "error_model.json" if scene == PAPER_SCENE else f"error_model_{scene.name}.json"


def _scene_of(name: str) -> Scene | None:
    """The scene whose shipped file is named ``name`` (a bare file name), None for a name
    that is no scene's."""
    match = _FILE.fullmatch(name)
    if match is None:
        return None
    if match["scene"] is None:
        return PAPER_SCENE
    try:
        scene = Scene.of_name(match["scene"])
    except ValueError:
        return None
    return scene if _file_name(scene) == name else None


def shipped_error_model(scene: Scene = PAPER_SCENE) -> Path:
    """The file of the error model shipped for ``scene``: ``wetgran/data/error_model.json``
    for the paper's scene, ``wetgran/data/error_model_<scene.name>.json`` for another.

    The file exists for the scenes of :func:`shipped_scenes` alone.
    """
    return data_dir() / _file_name(scene)


def shipped_name(scene: Scene = PAPER_SCENE) -> str:
    """How a plan and a target record name the error model shipped for ``scene``
    (``"wetgran/data/error_model_3d.json"``): no machine directory."""
    return f"{RECORD_DIR}/{_file_name(scene)}"


def shipped_scenes() -> tuple[Scene, ...]:
    """The scenes wetgran ships an error model of, the paper's first, the others by
    name."""
    found = [s for p in data_dir().glob("error_model*.json")
             if p.is_file() and (s := _scene_of(p.name)) is not None]
    return tuple(sorted(found, key=lambda s: (s != PAPER_SCENE, s.name)))


def shipped_scene(path: str | Path) -> Scene | None:
    """The scene whose shipped error model ``path`` is (or would be, in the package data
    directory), None for a file outside it."""
    file = Path(path).resolve()
    return _scene_of(file.name) if file.parent == data_dir().resolve() else None


def is_shipped(path: str | Path) -> bool:
    """Whether ``path`` is an error model shipped with the package, of any scene (or the
    file of a scene's shipped model in the package data directory: it would be one)."""
    return shipped_scene(path) is not None


def names_shipped(name: str) -> bool:
    """Whether ``name``, as a plan or a target record names its error model, is a shipped
    one (:func:`shipped_name` of a scene)."""
    head, _, file = name.rpartition("/")
    return head == RECORD_DIR and _scene_of(file) is not None


def calibrate_command(scene: Scene) -> str:
    """The ``wetgran calibrate`` line that makes an error model of ``scene`` at a point
    (``P``, ``E``) in a file of the user's (``FILE``)."""
    return " ".join(filter(None, ("wetgran calibrate", scene.flags,
                                  "--phi P --eps E --save-error-model FILE")))


def not_shipped(scene: Scene) -> str:
    """The message where the target mode needs the shipped error model of ``scene`` and
    wetgran ships none: the scenes it ships and the calibration that makes one."""
    ships = ", ".join(s.name for s in shipped_scenes()) or "none"
    return (f"no error model of scene {scene.name} ({scene.label}) is shipped with wetgran "
            f"(it ships those of scenes {ships}): the target mode needs an error model of "
            f"scene {scene.name}; run '{calibrate_command(scene)}' at your points, then give "
            "--error-model FILE")
