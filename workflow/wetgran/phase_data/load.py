"""Reading a phase-diagram document back into the objects of :mod:`wetgran.results.schema`.

:func:`load_phase_json` gives what :mod:`wetgran.report` draws
(``wetgran report FILE.json``); :func:`read_document` reads and checks the JSON.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..analyse.banding import Banding
from ..constants import PHI_RCP
from ..results.schema import AboveOnset, Measurement, PhaseDiagram, RunInfo
from ..scene import PAPER_SCENE, Scene, one_scene
from ..storage import ResultsFileError
from .common import FORMAT, FORMAT_VERSION, number

__all__ = [
    "banding_of",
    "load_phase_json",
    "read_document",
    "tree_of",
    "PhaseJSON",
]


# --------------------------------------------------------------------------------------
# reading it back for the report
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PhaseJSON:
    """A phase-diagram document read back into the objects of :mod:`wetgran.results.schema`.

    Attributes
    ----------
    path : Path
    document : dict
        The parsed JSON.
    measurements : list[wetgran.results.schema.Measurement]
    phase_diagram : wetgran.results.schema.PhaseDiagram or None
        Eq. 7 ``B`` and Eq. 6 ``K`` of ``fits`` (None if Eq. 7 was not fitted).
    runs : list[wetgran.results.schema.RunInfo]
    scene : wetgran.scene.Scene or None
        The scene of its points (that of their names; the document's ``scene`` must
        agree where it has one); None if they are of several (a document exported
        before the export refused that: it loads, but the report refuses it).
    """

    path: Path
    document: dict[str, Any]
    measurements: list[Measurement]
    phase_diagram: PhaseDiagram | None
    runs: list[RunInfo]
    scene: Scene | None = PAPER_SCENE


def tree_of(entry: Mapping[str, Any]) -> dict[str, Any]:
    """A measurement entry in the layout of ``/measurements/<key>`` (nulls as NaN)."""
    def nan_for_null(values: Any) -> Any:
        if isinstance(values, list):
            return [nan_for_null(v) for v in values]
        return number(values)

    def arr(values: Any) -> np.ndarray:
        return np.atleast_1d(np.asarray(nan_for_null(values), dtype=float))

    tree: dict[str, Any] = {
        "phi": entry["phi"], "eps": entry["eps"], "length": entry["length"],
        "n_seeds": entry.get("n_seeds", len(entry.get("run_ids", []))),
        "run_ids": list(entry.get("run_ids", [])), "seeds": list(entry.get("seeds", [])),
        "flags": list(entry.get("flags", [])),
        "sigma_y": number(entry.get("sigma_y")), "sigma_y_err": number(entry.get("sigma_y_err")),
        **{n: number(entry.get("principal", {}).get(n))
           for n in ("sigma1", "sigma1_err", "sigma2", "sigma2_err")},
    }
    for name, values in entry["curves"].items():
        tree[name] = arr(values)
    tree["fits"] = {c: {"model": f["model"], "offset": number(f.get("offset")),
                        "offset_err": number(f.get("offset_err")),
                        "fit_offset_err": number(f.get("fit_offset_err")),
                        "reduced_chi2": number(f.get("reduced_chi2")),
                        "params": {k: number(v) for k, v in f.get("params", {}).items()},
                        "flags": list(f.get("flags", []))}
                    for c, f in entry.get("fits", {}).items()}
    eb = entry.get("energy_balance")
    if isinstance(eb, Mapping):
        tree["energy_balance"] = {k: arr(v) if isinstance(v, list) else v for k, v in eb.items()}
    return tree


def banding_of(entry: Mapping[str, Any]) -> tuple[Banding | None, AboveOnset | None]:
    """The banding verdict and the stress above the onset of an exported point.

    A point exported before the per-frame profiles were stored has no ``banding``
    object, or one whose entries are null: both read as None.
    """
    obj = entry.get("banding")
    banding = (Banding.from_json(obj) if isinstance(obj, Mapping)
               and obj.get("seed_banded") is not None and obj.get("rates") is not None
               else None)
    above = entry.get("above_onset")
    above_onset = (AboveOnset.from_json(above, entry.get("sigma_y_above_onset"),
                                        entry.get("sigma_y_above_onset_err"))
                   if isinstance(above, Mapping) else None)
    return banding, above_onset


def read_document(source: Path) -> dict[str, Any]:
    """The parsed phase-diagram document at ``source``, checked for its format and points.

    Raises
    ------
    ResultsFileError
        If the file is missing, not JSON, not a wetgran phase-diagram document, or of a
        newer format version.
    ValueError
        If it has no points.
    """
    try:
        text = source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ResultsFileError(f"phase-diagram file '{source}' does not exist: check the path "
                               "or run 'wetgran export' first") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultsFileError(f"cannot read phase-diagram file '{source}': {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsFileError(f"phase-diagram file '{source}' is not JSON ({exc}): rerun "
                               "'wetgran export'") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ResultsFileError(f"'{source}' is not a wetgran phase-diagram file (format "
                               f"{doc.get('format') if isinstance(doc, dict) else None!r}, "
                               f"expected {FORMAT!r}): give the output of 'wetgran export'")
    version = doc.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise ResultsFileError(f"phase-diagram file '{source}' has format_version {version!r}, "
                               f"but this wetgran reads up to {FORMAT_VERSION}: upgrade wetgran")
    points = doc.get("points")
    if not isinstance(points, list) or not points:
        raise ValueError(f"phase-diagram file '{source}' has no points: export a results file "
                         "with measurements")
    return doc


def load_phase_json(path: str | os.PathLike[str]) -> PhaseJSON:
    """Read a document written by :func:`export_phase_diagram`.

    Its scene is that of its points' names (:meth:`wetgran.scene.Scene.of_key`); a
    document exported before the ``scene`` entry existed is read the same way, so one
    of the paper's points is of the paper's scene (2D, frictionless, elastic), and a
    document without ``phi_rcp`` was fitted with 0.84.

    Raises
    ------
    ResultsFileError
        If the file is missing, not JSON, not a wetgran phase-diagram document, of a
        newer format version, a point lacks a required entry, or the document's
        ``scene`` is not that of its points.
    """
    source = Path(path)
    doc = read_document(source)
    points = doc["points"]
    measurements = []
    for i, entry in enumerate(points):
        for name in ("key", "phi", "eps", "length", "curves"):
            if not isinstance(entry, Mapping) or name not in entry:
                raise ResultsFileError(f"point {i} of phase-diagram file '{source}' lacks "
                                       f"{name!r}: rerun 'wetgran export'")
        banding, above_onset = banding_of(entry)
        measurements.append(replace(Measurement.from_tree(str(entry["key"]), tree_of(entry),
                                                          source),
                                    banding=banding, above_onset=above_onset))
    sets = [s.get("versions", {}) for s in doc.get("versions", [])]
    runs = [RunInfo(str(r["run_id"]), {str(k): str(v) for k, v in sets[r["versions"]].items()}
                    if isinstance(r.get("versions"), int) and r["versions"] < len(sets) else {},
                    str(r.get("finished_utc", "")), int(r.get("ranks", 1)))
            for p in points for r in p.get("runs", [])]
    try:
        scene: Scene | None = one_scene((m.key for m in measurements), "", "")
    except ValueError:  # exported before a document was kept to one scene
        scene = None
    stored = doc.get("scene")
    if isinstance(stored, Mapping) and scene is not None and Scene.from_json(stored) != scene:
        raise ResultsFileError(f"phase-diagram file '{source}' records the scene "
                               f"{Scene.from_json(stored).label}, but its points are of "
                               f"{scene.label}: rerun 'wetgran export'")
    fits = doc.get("fits") or {}
    pd = None
    eq7 = fits.get("eq7")
    if isinstance(eq7, Mapping):
        k = {float(e): (number(f["params"]["prefactor"]), number(f["errors"]["prefactor"]))
             for e, f in (fits.get("eq6") or {}).items()}
        pd = PhaseDiagram(B=number(eq7["params"]["prefactor"]),
                          B_err=number(eq7["errors"]["prefactor"]), chi2=number(eq7.get("chi2")),
                          K=k, phi_rcp=float(doc.get("phi_rcp", PHI_RCP)))
    ms = sorted(measurements, key=lambda m: (m.phi, m.eps, m.length, m.key))
    return PhaseJSON(source, doc, ms, pd, runs, scene)
