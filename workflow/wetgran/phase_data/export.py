"""Results files and exported documents -> one phase-diagram JSON document.

:func:`build_document` builds the document (the layout is described in
:mod:`wetgran.phase_data`), :func:`export_phase_diagram` writes it with
:func:`write_json_atomic`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..analyse.banding_calibration import detector_record
from ..flags import SHEAR_BANDING as FLAG_SHEAR_BANDING
from ..reduce.stress import COMPONENTS_3D, yield_stress_3d
from ..results.schema import CURVES, STRESS_3D, Measurement
from ..scene import Scene, one_scene
from ..storage import MEASUREMENTS, ResultsFile, ResultsFileError
from ..versions import versions as current_versions
from .commands import measure_command, target_command, target_fields
from .common import FORMAT, FORMAT_VERSION, clean, document_path, json_field, number
from .fits import scaling_fits
from .load import read_document
from .resplit import resplit_points

if TYPE_CHECKING:
    from ..target import ErrorModel


__all__ = [
    "BANDING_FIELDS",
    "CURVE_NAMES",
    "TARGETS",
    "UNITS",
    "units_of",
    "build_document",
    "export_phase_diagram",
    "write_json_atomic",
]

TARGETS = "targets"
"""Group of the target records (:mod:`wetgran.target`)."""
CURVE_NAMES = (*CURVES, *STRESS_3D)
"""Seed-averaged curves exported per point (with ``<name>_err``; the components of spheres
besides those of disks where a point has them)."""
UNITS = {"stress": "F_c/D", "rate": "1/tau", "eps": "F_c D", "T_G": "F_c D",
         "length": "D", "cpu_seconds": "s"}
"""The units of a document of disks (a stress is a force per length)."""


def units_of(dimension: int) -> dict[str, str]:
    """The units of a document of grains of ``dimension``: :data:`UNITS`, with the stress a
    force per area (``F_c/D^2``) for spheres."""
    return UNITS if dimension == 2 else {**UNITS, "stress": f"F_c/D^{dimension - 1}"}



def write_json_atomic(document: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write ``document`` as strict JSON to ``path`` atomically.

    The text goes to a temporary file in the same directory, which is fsynced and
    renamed over ``path``; a crash leaves the old file or the new one, never a
    partial one.

    Raises
    ------
    ValueError
        If ``document`` holds NaN or infinities (strict JSON has none).
    OSError
        If the directory does not exist or is not writable.
    """
    out = Path(path)
    text = json.dumps(document, indent=1, allow_nan=False) + "\n"
    fd, name = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(name, 0o644)
        os.replace(name, out)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    dir_fd = os.open(out.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
    return out


# --------------------------------------------------------------------------------------
# export
# --------------------------------------------------------------------------------------


def _energy_balance(tree: Any) -> Any:
    """The measurement's stored energy balance as JSON, or None if it has none."""
    return clean(tree) if isinstance(tree, Mapping) else None


BANDING_FIELDS = ("rule", "statistic", "onset_rate", "rates", "seeds", "seeds_banded",
                  "seeds_tested", "critical_count", "banded_at", "width_share", "width",
                  "width_err")
"""Entries of every exported point's ``banding`` object (null where not measured)."""


def unmeasured_banding(seeds: Iterable[int], rates: Iterable[float] | None = None
                       ) -> dict[str, Any]:
    """The ``banding`` object of a point stored without a banding verdict: every entry of
    :data:`BANDING_FIELDS` null but its ``seeds`` (and ``rates`` when known)."""
    return {**dict.fromkeys(BANDING_FIELDS), "seeds": [int(s) for s in seeds],
            "rates": None if rates is None else [float(r) for r in rates]}


def _banding(m: Measurement, seeds: list[int]) -> dict[str, Any]:
    """The point's ``banding`` object (:meth:`Banding.to_json`: the rule, the onset, per
    rate the seeds that band and the sheared width, per seed and rate the verdict)."""
    b = m.banding
    if b is None:
        return unmeasured_banding(seeds, m.rates)
    return {**dict.fromkeys(BANDING_FIELDS), **b.to_json()}


def _principal(ys: Mapping[str, float], offsets: Mapping[str, Mapping[str, float]],
               banded: bool) -> dict[str, float]:
    """The point's principal stresses: ``sigma1``, ``sigma2`` as stored, and for spheres
    (all six offsets) the smallest, ``sigma3``, from the offsets
    (:func:`~wetgran.reduce.stress.yield_stress_3d`)."""
    out = {n: ys[n] for n in ("sigma1", "sigma1_err", "sigma2", "sigma2_err")}
    if all(c in offsets for c in COMPONENTS_3D):
        out |= {"sigma3": math.nan, "sigma3_err": math.nan}
        if not banded:
            try:
                ys3 = yield_stress_3d({c: (offsets[c]["value"], offsets[c]["error"])
                                       for c in COMPONENTS_3D})
            except ValueError:  # an offset is not finite
                pass
            else:
                out |= {"sigma3": ys3.sigma3, "sigma3_err": ys3.sigma3_err}
    return out


def _point(key: str, tree: Mapping[str, Any], meta: Mapping[str, Mapping[str, Any]],
           version_index: dict[str, int], source: Path,
           target: Mapping[str, Any] | None = None) -> dict[str, Any]:
    where = f"/{MEASUREMENTS}/{key}"
    m = Measurement.from_tree(key, tree, source)  # raises for a missing entry
    run_ids = list(m.run_ids)
    missing = [r for r in run_ids if r not in meta]
    if missing:
        raise ResultsFileError(f"'{where}' in results file '{source}' names runs that are "
                               f"not stored ({', '.join(missing[:3])}): rerun the sweep")
    runs = [meta[r] for r in run_ids]
    flags = list(m.flags)
    banded = FLAG_SHEAR_BANDING in flags
    stress = m.yield_stress
    ys = {n: (math.nan if banded else float(getattr(stress, n)))
          for n in ("sigma_y", "sigma_y_err", "sigma1", "sigma1_err", "sigma2", "sigma2_err")}
    fits = {c: {"model": f.model, "offset": f.offset, "offset_err": f.offset_err,
                "fit_offset_err": f.fit_offset_err, "params": dict(f.params),
                "flags": list(f.flags), "reduced_chi2": f.reduced_chi2}
            for c, f in m.fits.items()}
    offsets = {c: {"value": f["offset"], "error": f["offset_err"]} for c, f in fits.items()}
    curves: dict[str, Any] = {"rate": m.rates}
    for name in CURVE_NAMES:
        if name in m.curves:
            curves[name], curves[f"{name}_err"] = m.curves[name]
    record = json_field(target["record"]) if target is not None else None
    if isinstance(record, Mapping):
        command, note = target_command(record, float(tree["phi"]), float(tree["eps"]))
    else:
        command, note = measure_command([r["params"] for r in runs])
    seeds = list(m.seeds) or [int(r["params"]["system"]["seed"]) for r in runs]
    attrs0 = runs[0]["attrs"] if runs else {}
    entry = {
        "key": key, "phi": float(tree["phi"]), "eps": float(tree["eps"]),
        "length": float(tree["length"]), "seeds": [int(s) for s in seeds],
        "n_seeds": m.n_seeds, "run_ids": run_ids,
        "sigma_y": ys["sigma_y"], "sigma_y_err": ys["sigma_y_err"],
        "sigma_y_above_onset": m.sigma_y_above_onset,
        "sigma_y_above_onset_err": m.sigma_y_above_onset_err,
        "above_onset": m.above_onset.to_json() if m.above_onset is not None else None,
        "banding": _banding(m, seeds),
        "offsets": offsets,
        "principal": _principal(ys, offsets, banded),
        "energy_balance": _energy_balance(tree.get("energy_balance")),
        "flags": flags,
        # a run on R MPI ranks held R cores for its wall time
        "cpu_seconds": float(sum(number(r["attrs"].get("wall_time"))
                                 * int(r["attrs"].get("ranks", 1)) for r in runs)),
        "command": command,
        "curves": curves, "fits": fits,
        "failed_runs": m.failed_runs,
        "runs": [{"run_id": rid, "seed": int(r["params"]["system"]["seed"]),
                  "status": str(r["attrs"].get("status", "finished")),
                  "finished_utc": str(r["finished_utc"]),
                  "wall_time": number(r["attrs"].get("wall_time")),
                  **({"ranks": int(r["attrs"]["ranks"])}
                     if int(r["attrs"].get("ranks", 1)) > 1 else {}),
                  "versions": version_index[json.dumps(r["versions"], sort_keys=True)]}
                 for rid, r in zip(run_ids, runs, strict=True)],
        "phi_realised": number(attrs0.get("phi_realised")),
        "n_atoms": int(attrs0["n_atoms"]) if "n_atoms" in attrs0 else None,
        "source": document_path(source),
    }
    if note is not None:
        entry["command_note"] = note
    if isinstance(record, Mapping):
        entry["target"] = target_fields(record)
        for name in ("sigma_y_stat_err", "sigma_y_sys_err", "sigma_y_total_err"):
            entry[name] = math.nan if banded else number(record.get(name))
    if banded:
        entry["withheld"] = "sigma_y and the principal stresses: shear banding"
    return entry


def _versions_of(points: Iterable[dict[str, Any]], version_sets: list[dict[str, str]]
                 ) -> tuple[list[dict[str, str]], list[int]]:
    """The version sets the runs of ``points`` use, with their number of runs (each run
    once), and the runs' ``versions`` indices renumbered into them: the sets of runs
    that are not exported (another scene of the same file) are left out."""
    counts = [0] * len(version_sets)
    seen: set[str] = set()
    points = list(points)
    for point in points:
        for run in point["runs"]:
            if run["run_id"] not in seen and isinstance(run.get("versions"), int):
                seen.add(run["run_id"])
                counts[run["versions"]] += 1
    used = [i for i, n in enumerate(counts) if n > 0]
    index = {old: new for new, old in enumerate(used)}
    for point in points:
        point["runs"] = [{**run, "versions": index[run["versions"]]}
                         if isinstance(run.get("versions"), int) else run
                         for run in point["runs"]]
    return [version_sets[i] for i in used], [counts[i] for i in used]


def _is_phase_json(path: Path) -> bool:
    """Whether ``path`` is a phase-diagram JSON document (suffix ``.json``, or a file that
    starts like JSON and whose ``format`` is :data:`FORMAT`) rather than a results file."""
    if path.suffix.lower() == ".json":
        return True
    try:
        with path.open("rb") as f:
            head = f.read(64).lstrip()
    except OSError:
        return False  # ResultsFile names the problem
    if not head.startswith(b"{"):
        return False
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(doc, dict) and doc.get("format") == FORMAT


def build_document(sources: Iterable[str | os.PathLike[str]], *,
                   error_model: ErrorModel | str | os.PathLike[str] | None = None,
                   scene: Scene | None = None) -> dict[str, Any]:
    """The phase-diagram document of results files and exported documents (module docstring).

    Parameters
    ----------
    sources
        Results files (HDF5) and phase-diagram JSON documents written by
        :func:`export_phase_diagram` (suffix ``.json``, or a file whose ``format`` is
        :data:`FORMAT`).  The points of a JSON source are carried over as they are
        (``source``, ``runs``, ``command``, ...; the version indices of their runs
        remapped into this document's ``versions``); a point that is also in a results
        file is replaced by the results file's one (listed in ``replaced``).
    error_model
        ``None`` (default): nothing is re-evaluated.  Otherwise the error model whose
        model, finite-size and protocol terms replace those of every target point
        (:func:`resplit`): a :class:`wetgran.target.ErrorModel`, a path, or
        :data:`PACKAGE_ERROR_MODEL` (``"package"``) for the one shipped in the package for
        the document's scene.
    scene
        ``None`` (default): every measurement of the sources, which must be of one
        scene.  Otherwise the measurements of this scene alone (the others are left
        out): how a results file that holds several scenes is exported, one document
        per scene.

    Raises
    ------
    ResultsFileError
        If a file is missing, foreign, or a measurement lacks a required entry.
    ValueError
        If no file holds a measurement (of ``scene``), two results files (or two JSON
        documents) hold the same state point, the measurements are of more than one
        scene and ``scene`` is None (one document holds the map of one scene, with its
        ``phi_rcp``; fitting each scene apart would make ``phi_rcp`` and ``fits``
        mappings by scene, another layout for every reader: :func:`wetgran.scene.one_scene`),
        or a target point cannot be re-planned with ``error_model``.
    """
    paths = [Path(s) for s in sources]
    if not paths:
        raise ValueError("no results file given: name at least one RESULTS.h5")
    version_sets: list[dict[str, str]] = []
    version_index: dict[str, int] = {}
    points: dict[str, dict[str, Any]] = {}
    described: list[dict[str, Any]] = []
    documents: list[tuple[Path, dict[str, Any], dict[str, Any]]] = []

    def version_of(text: str, versions: Mapping[str, Any]) -> int:
        if text not in version_index:
            version_index[text] = len(version_sets)
            version_sets.append(dict(versions))
        return version_index[text]

    for path in paths:
        if _is_phase_json(path):
            doc = read_document(path)
            entry = {"path": document_path(path), "format": FORMAT, "n_points": len(doc["points"]),
                     "created_utc": doc.get("created_utc")}
            if "error_model" in doc:
                entry["error_model"] = doc["error_model"]
            described.append(entry)
            documents.append((path, doc, entry))
            continue
        rf = ResultsFile(path)
        meta = rf.run_metadata()  # also raises for a missing file
        try:
            groups = rf.read_group(MEASUREMENTS)
        except ResultsFileError:
            groups = {}
        groups = {k: v for k, v in groups.items() if isinstance(v, Mapping)}
        try:
            targets = rf.read_group(TARGETS)
        except ResultsFileError:
            targets = {}
        used = {r for g in groups.values() for r in json_field(g.get("run_ids", "[]"))}
        for rid in sorted(used & set(meta)):  # the sets in the order of the runs' ids
            version_of(json.dumps(meta[rid]["versions"], sort_keys=True), meta[rid]["versions"])
        for key, tree in groups.items():
            tgt = targets.get(key)
            entry = _point(key, tree, meta, version_index, path,
                           tgt if isinstance(tgt, Mapping) else None)
            if key in points:
                raise ValueError(f"state point {key} is in both '{points[key]['source']}' and "
                                 f"'{path}': export them separately or remove one")
            points[key] = entry
        described.append({"path": document_path(path), "n_runs": len(meta),
                          "n_measurements": len(groups)})
    from_results = set(points)
    carried: dict[str, Path] = {}
    replaced: list[dict[str, str]] = []
    for path, doc, entry in documents:
        sets = [s.get("versions", {}) if isinstance(s, Mapping) else {}
                for s in doc.get("versions", [])]
        kept = 0
        for i, point in enumerate(doc["points"]):
            for name in ("key", "phi", "eps", "length"):
                if not isinstance(point, Mapping) or name not in point:
                    raise ResultsFileError(f"point {i} of phase-diagram file '{path}' lacks "
                                           f"{name!r}: rerun 'wetgran export'")
            key = str(point["key"])
            if key in from_results:
                replaced.append({"key": key, "source": document_path(path),
                                 "by": str(points[key]["source"])})
                continue
            if key in carried:
                raise ValueError(f"state point {key} is in both '{carried[key]}' and '{path}': "
                                 "export them separately or remove one")
            carried[key] = path
            new = dict(point)
            runs = []
            for run in point.get("runs", []):
                run = dict(run)
                index = run.get("versions")
                if isinstance(index, int) and 0 <= index < len(sets):
                    run["versions"] = version_of(json.dumps(sets[index], sort_keys=True),
                                                 sets[index])
                runs.append(run)
            new["runs"] = runs
            if not isinstance(new.get("banding"), Mapping):  # exported before it existed
                new["banding"] = unmeasured_banding(new.get("seeds", []),
                                                    (new.get("curves") or {}).get("rate"))
            for name in ("sigma_y_above_onset", "sigma_y_above_onset_err", "above_onset"):
                new.setdefault(name, None)
            points[key] = new
            kept += 1
        entry["n_replaced"] = entry["n_points"] - kept
    if not points:
        raise ValueError(f"no measurements in {', '.join(str(p) for p in paths)}: a sweep "
                         "writes them when all of its runs are finished")
    if scene is not None:
        found = sorted({Scene.of_key(k).name for k in points})
        points = {k: p for k, p in points.items() if Scene.of_key(k) == scene}
        replaced = [r for r in replaced if Scene.of_key(r["key"]) == scene]
        if not points:
            raise ValueError(f"no measurements of scene {scene.name} in "
                             f"{', '.join(str(p) for p in paths)}: its scenes are "
                             f"{', '.join(found)}; give one of them with --scene")
    ordered = sorted(points.values(), key=lambda p: (p["phi"], p["eps"], p["length"], p["key"]))
    version_sets, version_counts = _versions_of(ordered, version_sets)
    scene = one_scene((str(p["key"]) for p in ordered), "the export",
                      "export one scene per document with --scene NAME")
    doc = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "exported_with": current_versions(),
        "sources": described,
        "versions": [{"versions": v, "n_runs": n}
                     for v, n in zip(version_sets, version_counts, strict=True)],
        "phi_rcp": scene.phi_rcp, "scene": scene.to_json(), "units": units_of(scene.dimension),
        "banding_detector": detector_record(),
    }
    if documents:
        doc["replaced"] = replaced
    if error_model is not None:
        ordered, doc["error_model"] = resplit_points(ordered, error_model)
    doc.update(points=ordered, fits=scaling_fits(ordered, scene.phi_rcp))
    return clean(doc)


def export_phase_diagram(sources: Iterable[str | os.PathLike[str]],
                         out: str | os.PathLike[str], *,
                         error_model: ErrorModel | str | os.PathLike[str] | None = None,
                         scene: Scene | None = None) -> dict[str, Any]:
    """Export the measurements of ``sources`` to the JSON file ``out`` (atomically).

    ``sources``, ``error_model`` and ``scene`` as for :func:`build_document`.

    Returns
    -------
    dict
        The document written.
    """
    doc = build_document(sources, error_model=error_model, scene=scene)
    target = Path(out)
    if not target.parent.is_dir():
        raise ResultsFileError(f"cannot write '{target}': directory '{target.parent}' does not "
                               "exist; create it or choose another --out")
    write_json_atomic(doc, target)
    return doc
