"""Glue between the NumPy reference (:mod:`reference`) and LAMMPS instances.

Configurations are handed to LAMMPS as data files written with 17 significant
digits, so that every coordinate and radius round-trips exactly.  Per-atom
results are returned in atom-ID order, i.e. in the order of the reference
arrays (atom ID = index + 1), whatever sorting LAMMPS did.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from lammps import (
    LMP_STYLE_ATOM,
    LMP_STYLE_GLOBAL,
    LMP_TYPE_ARRAY,
    LMP_TYPE_SCALAR,
    LMP_TYPE_VECTOR,
)
from numpy.typing import ArrayLike, NDArray

from reference import Box

Coeffs = Mapping[tuple[int, int], tuple[float, float, float]]


def write_data(
    path: Path,
    box: Box,
    x: ArrayLike,
    radius: ArrayLike,
    types: ArrayLike,
    ntypes: int,
    v: ArrayLike | None = None,
) -> Path:
    """Write an ``atom_style sphere`` data file.

    Parameters
    ----------
    path
        File to write.
    box
        Simulation box; a triclinic box gets an ``xy xz yz`` line.
    x, radius, types
        Positions (N, 3), radii (N,) and 1-based types (N,); atom ID = index + 1.
    ntypes
        Number of atom types.
    v
        Optional velocities (N, 3).

    Returns
    -------
    Path
        ``path``.
    """
    x = np.asarray(x, dtype=float)
    radius = np.asarray(radius, dtype=float)
    types = np.asarray(types, dtype=int)
    g = ".17g"
    lines = ["wetgran reference configuration", "", f"{len(x)} atoms", f"{ntypes} atom types", ""]
    for k, name in enumerate("xyz"):
        lines.append(f"{box.lo[k]:{g}} {box.hi[k]:{g}} {name}lo {name}hi")
    if box.triclinic:
        lines.append(" ".join(f"{t:{g}}" for t in box.tilt) + " xy xz yz")
    lines += ["", "Atoms # sphere", ""]
    for k in range(len(x)):
        lines.append(
            f"{k + 1} {types[k]} {2.0 * radius[k]:{g}} 1.0 "
            f"{x[k, 0]:{g}} {x[k, 1]:{g}} {x[k, 2]:{g}}"
        )
    if v is not None:
        v = np.asarray(v, dtype=float)
        lines += ["", "Velocities", ""]
        for k in range(len(v)):
            lines.append(f"{k + 1} {v[k, 0]:{g}} {v[k, 1]:{g}} {v[k, 2]:{g}} 0 0 0")
    path.write_text("\n".join(lines) + "\n")
    return path


def setup_commands(
    data: Path,
    dimension: int,
    coeffs: Coeffs,
    exponent: float | None = None,
    periodic: Sequence[bool] = (True, True, True),
) -> str:
    """LAMMPS input that reads ``data`` and defines the pair style and computes.

    Defines ``compute p all pair hertz/capillary``, per-atom ``pe/atom``
    (``pea``) and ``stress/atom NULL`` (``sa``), and ``compute pressure NULL
    virial`` (``pv``); all of them are referenced by the thermo output, so
    that they are tallied on every thermo step.

    Parameters
    ----------
    data
        Data file from :func:`write_data`.
    dimension
        2 or 3.
    coeffs
        ``{(I, J): (C, Fc, eps)}``, written as ``pair_coeff`` lines in order.
    exponent
        Exponent n; ``None`` omits the keyword (default exponent).
    periodic
        Periodicity per direction.

    Returns
    -------
    str
        Commands for ``lmp.commands_string``.
    """
    bnd = " ".join("p" if p else "f" for p in periodic)
    style = "hertz/capillary" if exponent is None else f"hertz/capillary exponent {exponent!r}"
    pc = "\n".join(
        f"pair_coeff {i} {j} {c!r} {fc!r} {e!r}" for (i, j), (c, fc, e) in coeffs.items()
    )
    return f"""
units lj
dimension {dimension}
atom_style sphere
atom_modify map array
boundary {bnd}
read_data {data}
pair_style {style}
{pc}
compute p all pair hertz/capillary
compute pea all pe/atom
compute sa all stress/atom NULL
compute pv all pressure NULL virial
compute sumpe all reduce sum c_pea
compute sumsa all reduce sum c_sa[1] c_sa[2] c_sa[3] c_sa[4] c_sa[5] c_sa[6]
thermo_style custom step pe c_p c_p[1] c_p[2] c_p[3] c_p[4] c_sumpe c_pv c_sumsa[1]
thermo_modify norm no
"""


def by_id(lmp: Any, values: NDArray[Any]) -> NDArray[Any]:
    """Reorder per-atom ``values`` (local order) into atom-ID order."""
    ids = np.asarray(lmp.numpy.extract_atom("id"))
    nlocal = lmp.extract_global("nlocal")
    order = np.argsort(ids[:nlocal])
    return np.array(values[:nlocal])[order]


def atom_array(lmp: Any, name: str) -> NDArray[np.float64]:
    """Per-atom property ``name`` (e.g. ``"x"``, ``"f"``) in atom-ID order."""
    return by_id(lmp, np.asarray(lmp.numpy.extract_atom(name)))


def peratom_compute(lmp: Any, cid: str, cols: int = 0) -> NDArray[np.float64]:
    """Per-atom compute ``cid`` (vector if ``cols == 0``, else array) in ID order."""
    kind = LMP_TYPE_VECTOR if cols == 0 else LMP_TYPE_ARRAY
    return by_id(lmp, np.asarray(lmp.numpy.extract_compute(cid, LMP_STYLE_ATOM, kind)))


def global_vector(lmp: Any, cid: str) -> NDArray[np.float64]:
    """Global vector of compute ``cid``."""
    return np.array(lmp.numpy.extract_compute(cid, LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR))


def global_scalar(lmp: Any, cid: str) -> float:
    """Global scalar of compute ``cid``."""
    return float(lmp.extract_compute(cid, LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR))


def rel_err(actual: ArrayLike, expected: ArrayLike) -> float:
    """Norm-relative error ``max|actual - expected| / max|expected|``.

    The maximum is taken over all components of the whole array, so that
    components that happen to be (nearly) zero are judged against the scale
    of the quantity, not against themselves.  ``expected`` must not vanish.
    """
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    scale = float(np.max(np.abs(expected)))
    if not scale > 0.0:
        raise ValueError("reference quantity is identically zero; relative error undefined")
    return float(np.max(np.abs(actual - expected)) / scale)
