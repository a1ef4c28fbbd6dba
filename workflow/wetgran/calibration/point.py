"""The calibration at one state point: the model and finite-size terms added to a local
error model.

``wetgran calibrate --phi P --eps E --save-error-model FILE`` (:func:`calibrate_point`)
runs, at one point, the reference and the chosen contact models on the quick ladder
(:func:`point_studies`; the same studies, seeds and run ids as the calibration's grid
points) and, with ``finite_size``, the reference at L = 40; it reduces them with the
rules of the full calibration (:func:`wetgran.calibration.reduction.model_bias_at`,
:func:`~wetgran.calibration.reduction.finite_size_at`) and adds the entries to the
error model ``FILE`` (:func:`add_point`; a new file starts from the shipped model),
which ``wetgran measure --target-error ... --error-model FILE`` reads.  The shipped
model itself is never changed.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..storage import ResultsFile
from ..target import ErrorModel, load_error_model
from ..target.error_model import close
from .pipeline import is_shipped, run_study, shipped_error_model, write_error_model
from .reduction import BY_MODEL, Runs, finite_size_at, model_bias_at, reduce_study, usable
from .studies import GRID_SEEDS, MODELS, QUICK, REFERENCE, Study

POINT_MODELS = ("default",)
"""The contact models calibrated at a point by default, besides the reference."""
CHOICES = tuple(m.name for m in MODELS if m is not REFERENCE)
"""The contact models that can be calibrated at a point."""


def point_studies(phi: float, eps: float, models: Sequence[str] = POINT_MODELS,
                  finite_size: bool = False) -> list[Study]:
    """The studies at ``(phi, eps)``: the reference (``ref_quick``, 12 seeds), each of
    ``models`` (8 seeds) and, with ``finite_size``, the reference at L = 40 (``ref_L40``,
    3 seeds), all on the quick ladder.

    Raises
    ------
    ValueError
        For a model name not in :data:`CHOICES`, or a point the runs refuse (``phi``
        outside (0, 0.84), ``eps`` below 0).
    """
    unknown = [m for m in models if m not in CHOICES]
    if unknown:
        raise ValueError(f"--models {' '.join(unknown)}: not a calibrated contact model; "
                         f"choose from {', '.join(CHOICES)}")
    by_name = {m.name: m for m in MODELS}
    out = [Study("ref_quick", phi, eps, REFERENCE, QUICK, GRID_SEEDS["ref"])]
    out += [Study(BY_MODEL[m], phi, eps, by_name[m], QUICK, GRID_SEEDS["model"])
            for m in dict.fromkeys(models)]
    if finite_size:
        out.append(Study("ref_L40", phi, eps, REFERENCE, QUICK, GRID_SEEDS["large"],
                         length=40.0))
    for s in out:
        s.runs()  # the run parameters check the point: one clear line before any run
    return out


def _same(a: Mapping[str, Any], b: Mapping[str, Any], keys: Sequence[str]) -> bool:
    """Whether two entries are of the same point (and box): the ``keys`` agree."""
    return all(close(float(a[k]), float(b[k])) for k in keys if k in a and k in b)


def add_point(base: Mapping[str, Any], rows: Mapping[str, Mapping[str, Any] | None],
              phi: float, eps: float, how: str) -> tuple[dict[str, Any], list[str]]:
    """The error model ``base`` with the model biases and finite-size entries that the
    study ``rows`` give at ``(phi, eps)`` (an entry of the same point, box and model
    replaced), and the names of what was added; ``how`` is appended to its ``source``.

    Raises
    ------
    ValueError
        If the rows give nothing at the point (the reference has no sigma_y there), or a
        model of the rows is not in ``base``.
    """
    model = copy.deepcopy(dict(base))
    added: list[str] = []
    for mod in MODELS:
        entry = model_bias_at(rows, mod, phi, eps)
        if entry is None:
            continue
        target = next((m for m in model["models"] if m["name"] == mod.name), None)
        if target is None:
            raise ValueError(f"the error model has no contact model {mod.name!r} to add the "
                             "bias to: start from a file with it (the shipped model has it)")
        keep = [e for e in target.get("bias", ()) if not _same(e, entry, ("phi", "eps",
                                                                          "length"))]
        target["bias"] = [*keep, entry]
        added.append(f"model {mod.name}")
    for entry in finite_size_at(rows, phi, eps):
        keep = [e for e in model.get("finite_size", ())
                if not (_same(e, entry, ("phi", "eps", "length", "against"))
                        and e.get("model") == entry["model"])]
        model["finite_size"] = [*keep, entry]
        added.append(f"finite size ({entry['model']}, L {entry['length']:g} against "
                     f"L {entry['against']:g})")
    if not added:
        ref = rows.get(f"ref_quick_{phi:g}_{eps:g}")
        why = ("its runs are not stored" if ref is None else
               f"flags {', '.join(ref['flags']) or 'none'}" if not usable(ref) else
               "no model has a sigma_y there")
        raise ValueError(f"nothing to calibrate at phi {phi:g}, eps {eps:g}: the reference "
                         f"has no sigma_y there ({why})")
    model["source"] = f"{model['source']}; {how}: {', '.join(added)}"
    return model, added


def calibrate_point(phi: float, eps: float, out: Path, save: Path, *, jobs: int = 1,
                    models: Sequence[str] = POINT_MODELS, finite_size: bool = False,
                    reduce_only: bool = False) -> tuple[ErrorModel, list[str]]:
    """Run the :func:`point_studies` not stored in ``out`` (unless ``reduce_only``),
    reduce them and add their entries to the error model ``save`` (:func:`add_point`),
    written atomically; a ``save`` that does not exist starts from the shipped model.

    Returns
    -------
    ErrorModel, list of str
        The model written, as the target mode reads it, and what was added.

    Raises
    ------
    ValueError
        For bad input (:func:`point_studies`), a ``save`` that is the shipped model, a
        ``save`` that is not an error model, or nothing to add (:func:`add_point`).
    """
    if is_shipped(save):
        raise ValueError(f"--save-error-model '{save}' is the error model shipped with "
                         "wetgran, which a calibration at one point never changes: name "
                         "another FILE (a new one starts from the shipped model)")
    studies = point_studies(phi, eps, models, finite_size)
    base_path = save if save.exists() else shipped_error_model()
    load_error_model(base_path)  # a bad file is refused before any run
    base = json.loads(base_path.read_text())
    if not reduce_only:
        for s in studies:
            run_study(s, out, jobs)
    runs = Runs([ResultsFile(out)])
    rows = {s.name: reduce_study(s, runs) for s in studies}
    how = (f"wetgran calibrate --phi {phi:g} --eps {eps:g} --models {' '.join(models)}"
           + (" --finite-size" if finite_size else ""))
    doc, added = add_point(base, rows, phi, eps, how)
    em = ErrorModel.from_dict(doc, path=str(save))
    write_error_model(doc, save)
    return em, added
