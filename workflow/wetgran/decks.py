"""The LAMMPS input decks in ``inputs/`` and how the driver feeds them.

The physics lives in plain LAMMPS scripts parameterised by index variables
with defaults (``variable NAME index DEFAULT``).  The driver only *sets*
variables and *includes* decks; it never pastes physics into command strings.

``shear_setup.lmp``
    reads a packing, defines ``hertz/capillary``, the stress and temperature
    computes and the integrator.
``shear_rate.lmp``
    one rung of the shear-rate ladder: switch the Lees-Edwards rate, adapt the
    streaming profile, sample, run.
``ladder.lmp``
    the whole ladder as one standalone script (``lmp -in inputs/ladder.lmp``).
``compress.lmp``
    compression of a random placement to the target packing fraction.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "SERIES_COLUMNS",
    "SERIES_COLUMNS_3D",
    "STRESS_3D_COLUMNS",
    "deck_dir",
    "deck_path",
    "read_columns",
    "render_standalone",
    "series_columns",
    "set_variables",
]

SERIES_COLUMNS = (
    "step", "strain", "Sxx", "Syy", "Sxy", "T_G", "bridges", "ruptured", "formed", "dissipated",
    "pe", "ke",
)
"""Columns of the sample files written by ``shear_rate.lmp`` (fix ave/time).

``dissipated`` is the cumulative rupture energy of the whole box (``c_bridges[4]``),
``pe`` the potential energy (repulsion and bridges) and ``ke`` the kinetic energy
relative to the shear profile, both of the whole box, not per particle.
"""


STRESS_3D_COLUMNS = ("Szz", "Sxz", "Syz")
"""The components of the stress that only spheres (``dimension 3``) have."""

SERIES_COLUMNS_3D = (*SERIES_COLUMNS, *STRESS_3D_COLUMNS)
"""Columns of the sample files of spheres (``dimension 3``): those of
:data:`SERIES_COLUMNS` and the other three components of the symmetric stress tensor."""


def series_columns(dimension: int) -> tuple[str, ...]:
    """Columns of the sample files in ``dimension`` 2 or 3."""
    return SERIES_COLUMNS_3D if dimension == 3 else SERIES_COLUMNS


def read_columns(path: Path, columns: Sequence[str]) -> dict[str, np.ndarray]:
    """Read a file written by ``fix ave/time`` (or ``print``) into named columns.

    A file without rows (a run stopped at once) gives empty arrays.

    Raises
    ------
    RuntimeError
        If the rows do not have ``len(columns)`` values.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # numpy warns about a file without rows
        table = np.loadtxt(path, comments="#", ndmin=2)
    if table.size == 0:
        return {name: np.zeros(0) for name in columns}
    if table.shape[1] != len(columns):
        raise RuntimeError(f"{path}: expected {len(columns)} columns, got {table.shape[1]}")
    return {name: table[:, k].copy() for k, name in enumerate(columns)}


def deck_dir() -> Path:
    """Directory of the input decks.

    ``WETGRAN_INPUTS`` overrides it; otherwise ``inputs/`` of the source tree,
    falling back to the copy installed inside the package.
    """
    env = os.environ.get("WETGRAN_INPUTS")
    if env:
        return Path(env).resolve()
    here = Path(__file__).resolve().parent
    for cand in (here.parents[1] / "inputs", here / "inputs"):
        if (cand / "shear_setup.lmp").is_file():
            return cand
    raise FileNotFoundError(
        f"LAMMPS decks not found in {here.parents[1] / 'inputs'}: set WETGRAN_INPUTS to the "
        "directory holding shear_setup.lmp"
    )


def deck_path(name: str) -> Path:
    """Absolute path of deck ``name`` (e.g. ``"shear_rate.lmp"``)."""
    path = deck_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"no deck {name!r} in {deck_dir()}")
    return path


def _format(value: Any) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return " ".join(_format(v) for v in value)
    text = str(value)
    if any(c.isspace() for c in text) or not text:
        raise ValueError(f"LAMMPS variable value {text!r} must be one word without spaces")
    return text


def set_variables(lmp: Any, values: Mapping[str, Any]) -> None:
    """(Re)define LAMMPS index variables on a running instance.

    Existing variables of the same name are deleted first, so the decks'
    ``variable NAME index DEFAULT`` lines keep these values.
    """
    for name, value in values.items():
        lmp.command(f"variable {name} delete")
        lmp.command(f"variable {name} index {_format(value)}")


def render_standalone(values: Mapping[str, Any], deck: str = "ladder.lmp") -> str:
    """A complete input script: the variable settings followed by ``deck``.

    The result runs as it is with ``lmp -in FILE`` once the plugin is loaded
    (the wheel's ``lmp`` loads it by itself).
    """
    lines = ["# wetgran run deck: parameters, then the ladder deck", ""]
    settings = {"deckdir": str(deck_dir()), **values}
    for name, value in settings.items():
        lines.append(f"variable {name} index {_format(value)}")
    lines += ["", f"include {deck_dir() / deck}", ""]
    return "\n".join(lines)
