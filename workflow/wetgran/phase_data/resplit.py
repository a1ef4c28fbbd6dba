"""Re-evaluating the systematic terms of a phase-diagram document with an error model.

Nothing is rerun: the plan of every target point is rebuilt from its planner inputs
(``target.plan_inputs``, else its ``command``: :func:`replan`) and its model,
finite-size and protocol terms are replaced (:func:`resplit`,
``wetgran export --error-model``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..flags import is_no_plateau, is_target_not_met, target_not_met
from ..options import PLAN_INPUTS, plan_from, plan_inputs, target_options
from ..scene import PAPER_SCENE, Scene, one_scene
from .common import clean, document_path, number
from .fits import scaling_fits

if TYPE_CHECKING:
    from ..target import ErrorModel, Plan


__all__ = [
    "PACKAGE_ERROR_MODEL",
    "SPLIT_KEYS",
    "error_model_record",
    "replan",
    "resplit",
    "stored_plan_inputs",
    "resplit_points",
]

# --------------------------------------------------------------------------------------
# re-evaluating the systematic terms with another error model
# --------------------------------------------------------------------------------------

PACKAGE_ERROR_MODEL = "package"
"""The name that selects the error model shipped in the package for the document's scene
(``--error-model package``; a file of that name is given as ``./package``)."""
SPLIT_KEYS = ("value", "status", "measured", "source")
"""The fields of each term of an exported ``target.split``."""
_TERM_SETTINGS = ("integrator", "dt", "C", "exponent", "dt_rate", "dt_exponent", "length")
"""Fixable settings the model and finite-size terms depend on (with the ladder's strain,
transient and adaptivity, which the protocol term depends on)."""


def error_model_record(error_model: ErrorModel | str | os.PathLike[str],
                       scene: Scene = PAPER_SCENE) -> tuple[ErrorModel, dict[str, Any]]:
    """The error model and how a document names it: ``{"path", "sha256", "source"}``.

    Parameters
    ----------
    error_model
        A path, :data:`PACKAGE_ERROR_MODEL` (the one shipped in the package for
        ``scene``, named as in the target records:
        :func:`wetgran.target.shipped.shipped_name`), or a
        :class:`wetgran.target.ErrorModel` (its ``sha256`` is then null: the object has
        no file).
    scene
        The scene of the document: which shipped model :data:`PACKAGE_ERROR_MODEL`
        selects.

    Raises
    ------
    ValueError
        If the file cannot be read or is not a valid error model, or wetgran ships no
        error model of ``scene`` (one line).
    """
    import hashlib

    from ..target import ErrorModel, load_error_model
    from ..target.shipped import shipped_error_model, shipped_name

    if isinstance(error_model, ErrorModel):
        return error_model, {"path": error_model.path or None, "sha256": None,
                             "source": error_model.source}
    if str(error_model) == PACKAGE_ERROR_MODEL:
        em = load_error_model(None, scene)
        data = shipped_error_model(scene).read_bytes()
        name = shipped_name(scene)
    else:
        em = load_error_model(error_model)  # the readable one-line errors
        data, name = Path(error_model).read_bytes(), document_path(error_model)
    return em, {"path": name, "sha256": hashlib.sha256(data).hexdigest(), "source": em.source}


def _term_settings(p: Plan) -> tuple[Any, ...]:
    """What a plan's model, finite-size and protocol terms depend on."""
    lad = p.ladder
    return (p.integration.integrator, p.integration.dt, p.integration.dt_rate,
            p.integration.dt_exponent, p.model.C, p.model.exponent, p.length,
            tuple(lad.strain_per_rate), lad.transient_strain, lad.block_error > 0)


def stored_plan_inputs(entry: Mapping[str, Any]
                       ) -> tuple[tuple[float, float], dict[str, Any], str]:
    """The state point and the planner's inputs (:data:`wetgran.options.PLAN_INPUTS`) of
    an exported target point, and where they come from.

    Those stored with the point (``target.plan_inputs``, :func:`plan_inputs_of`, at the
    point's ``phi`` and ``eps``: ``"plan_inputs"``); for a document exported before they
    were stored, those of its ``command``, read back by
    :func:`wetgran.options.target_options` (the same inputs: the command is written from
    the same record, :func:`target_command`; ``"command"``).

    Raises
    ------
    ValueError
        If the point has no ``plan_inputs`` and its command is not a target-mode
        ``wetgran measure`` line.
    """
    tgt = entry.get("target")
    stored = tgt.get("plan_inputs") if isinstance(tgt, Mapping) else None
    if isinstance(stored, Mapping):
        missing = [k for k in PLAN_INPUTS if k not in stored]
        if missing:
            raise ValueError(f"its target.plan_inputs lacks {', '.join(missing)}: export it "
                             "again from its results file")
        point = (float(entry["phi"]), float(entry["eps"]))
        return point, {k: stored[k] for k in PLAN_INPUTS}, "plan_inputs"
    opts = target_options(str(entry.get("command") or ""))
    return (float(opts["phi"]), float(opts["eps"])), plan_inputs(opts), "command"


def replan(entry: Mapping[str, Any], error_model: ErrorModel) -> Plan:
    """The plan of an exported target point, rebuilt from its planner inputs with
    ``error_model``.

    The inputs are those stored with the point (:func:`stored_plan_inputs`: its
    ``target.plan_inputs``, else those of its ``command``), planned by
    :func:`wetgran.options.plan_from` (the path of ``--dry-run``), with two changes: the
    error model is ``error_model`` instead of the one the inputs name, and the budget
    (``max_cpu_hours``) is left out: it caps the seeds only, not the error terms, and
    the costs of another error model could refuse a budget the measurement ran within.
    A setting the inputs leave to the planner (the contact model, the box, the ladder)
    must come out as the planner chose it with the point's own error model (the one its
    inputs name), or the terms would be those of another measurement.  The point's scene
    (:meth:`wetgran.scene.Scene.of_key` of its ``key``) must be that of
    ``error_model``.

    Parameters
    ----------
    entry
        A point of a phase-diagram document with ``target.plan_inputs`` or a target-mode
        ``command``.
    error_model : wetgran.target.ErrorModel

    Returns
    -------
    wetgran.target.Plan

    Raises
    ------
    ValueError
        If the point has neither planner inputs nor a target-mode ``wetgran measure``
        line, the planner refuses them with ``error_model`` (one line naming the point),
        they plan another point, or a setting the planner chose differs from the
        measured one.
    """
    from ..target import load_error_model

    key = entry.get("key")
    try:
        point, inputs, where = stored_plan_inputs(entry)
    except ValueError as exc:
        raise ValueError(f"point {key}: {exc}") from None
    inputs["max_cpu_hours"] = None
    own = inputs["error_model"]
    its, verb_s = ("its command", "s") if where == "command" else ("its planner inputs", "")

    scene = Scene.of_key(str(key)) if key else None  # the point's: the error model's

    def planned(em: ErrorModel) -> Plan:
        try:
            return plan_from(point, inputs, em, scene)
        except ValueError as exc:
            raise ValueError(f"point {key}: cannot re-plan with the error model "
                             f"'{em.path or '(object)'}': {str(exc).splitlines()[0]}") from None

    p = planned(error_model)
    if not all(math.isclose(a, float(entry[b]), rel_tol=1e-9)
               for a, b in ((p.phi, "phi"), (p.eps, "eps"), (p.length, "length"))):
        raise ValueError(f"point {key}: {its} plan{verb_s} phi {p.phi:g}, eps {p.eps:g}, "
                         f"L {p.length:g}, not the point's")
    ladder_fixed = "preset" in p.fixed or {"strain_per_rate", "transient_strain"} <= set(p.fixed)
    if ladder_fixed and set(_TERM_SETTINGS) <= set(p.fixed):
        return p
    # a setting chosen by the planner: it must be the one chosen for the measurement
    try:
        original = load_error_model(own, scene)
    except ValueError as exc:
        raise ValueError(f"point {key}: {its} leave{verb_s} settings to the planner, and its "
                         f"own error model is needed to check them: {exc}") from None
    was = _term_settings(planned(original))
    if _term_settings(p) != was:
        raise ValueError(f"point {key}: with the error model '{error_model.path or '(object)'}' "
                         "the planner chooses other settings (contact model, box or ladder) "
                         "than those measured: its terms cannot be re-evaluated without "
                         f"rerunning it; fix them in {its} or remeasure")
    return p


def _resplit_point(entry: Mapping[str, Any], em: ErrorModel, info: Mapping[str, Any]
                   ) -> tuple[dict[str, Any], str | None]:
    """``entry`` with its systematic terms from ``em``, and None; or ``entry`` unchanged and
    the reason it is not re-evaluated."""
    from ..target import PRECISION_TERMS, SYSTEMATIC_TERMS, TERMS, quadrature

    tgt = entry.get("target")
    if not isinstance(tgt, Mapping):
        return dict(entry), "not a target measurement (no target record)"
    if entry.get("sigma_y") is None:
        why = entry.get("withheld") or "no plateau or a run stopped by a run guard"
        return dict(entry), f"no sigma_y ({why})"
    if not isinstance(tgt.get("plan_inputs"), Mapping) and not entry.get("command"):
        return dict(entry), ("no planner inputs or command to rebuild its plan from ("
                             f"{entry.get('command_note', 'none exported')})")
    p = replan(entry, em)
    before = tgt["split"]
    split = {t: dict(before[t]) for t in TERMS if t in before}
    for t in SYSTEMATIC_TERMS:
        term = p.terms[t].to_dict()
        split[t] = {k: term.get(k) for k in SPLIT_KEYS}
    split = {t: split[t] for t in TERMS if t in split}
    values = {t: number(split[t]["value"]) for t in split}
    if not all(math.isfinite(values.get(t, math.nan)) for t in PRECISION_TERMS):
        return dict(entry), "its statistics or extrapolation term is null"
    last = tgt.get("resplit")
    if isinstance(last, Mapping) and split == before \
            and (last.get("error_model") or {}).get("sha256") == info.get("sha256"):
        # re-evaluated by this error model before, to the same terms: the entry as it is
        # (exporting twice gives the same document)
        return dict(entry), None
    counted = quadrature(*(values[t] for t in p.counted))
    systematic = quadrature(*(values[t] for t in SYSTEMATIC_TERMS))
    total = quadrature(*(values[t] for t in TERMS))
    sigma = float(entry["sigma_y"])
    no_plateau = any(is_no_plateau(f) for f in entry.get("flags", ()))
    met = counted <= float(tgt["target"]) and not no_plateau
    old = {k: tgt.get(k) for k in ("counted", "systematic", "total", "met", "flags")}
    old.update({k: entry.get(k) for k in ("sigma_y_err", "sigma_y_sys_err",
                                          "sigma_y_total_err")})
    for k in ("split_before", "resplit"):  # an earlier re-evaluation: nothing is lost
        if k in tgt:
            old[k] = tgt[k]
    flags = list(tgt.get("flags", []))
    if met and not tgt.get("met"):
        flags = [f for f in flags if not is_target_not_met(f)]
    elif tgt.get("met") and not met:
        flags.append(target_not_met(f"{100 * counted:.3g} % above the target "
                                    f"{100 * float(tgt['target']):.3g} % with the error "
                                    f"model {info['path']}"))
    out = dict(entry)
    if p.systematics == "count":
        out["sigma_y_err"] = counted * sigma
        note = (f"changed from {old['sigma_y_err']!r} to {out['sigma_y_err']!r}: with "
                "--systematics count it is the total, which holds the re-evaluated terms")
    else:
        note = ("unchanged: with --systematics report it is statistics (+) extrapolation, "
                "which are kept as measured")
    out["sigma_y_sys_err"] = systematic * sigma
    out["sigma_y_total_err"] = total * sigma
    out["target"] = {**tgt, "split": split, "counted": counted, "systematic": systematic,
                     "total": total, "met": met, "flags": flags, "split_before": before,
                     "resplit": {"error_model": dict(info), "sigma_y_err": note,
                                 "before": old}}
    return out, None


def resplit_points(points: Sequence[Mapping[str, Any]],
                    error_model: ErrorModel | str | os.PathLike[str]
                    ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The points (of one scene) with re-evaluated systematic terms and the document's
    ``error_model``."""
    scene = one_scene((str(p["key"]) for p in points), "the document",
                      "re-evaluate one scene per document")
    em, info = error_model_record(error_model, scene)
    out, skipped, changed = [], {}, []
    for entry in points:
        new, why = _resplit_point(entry, em, info)
        if why is not None:
            skipped[str(entry["key"])] = why
        elif new.get("sigma_y_err") != entry.get("sigma_y_err"):
            changed.append(str(entry["key"]))
        out.append(new)
    record = {**info, "re_evaluated": [str(p["key"]) for p in out
                                       if str(p["key"]) not in skipped],
              "not_re_evaluated": skipped, "sigma_y_err_changed": changed}
    return out, record


def resplit(document: Mapping[str, Any],
            error_model: ErrorModel | str | os.PathLike[str]) -> dict[str, Any]:
    """A phase-diagram document with the systematic terms re-evaluated by ``error_model``.

    Nothing is rerun: the plan of every target point with a ``sigma_y`` is rebuilt from
    its planner inputs (:func:`replan`); its model, finite-size and protocol terms replace
    those of ``target.split`` (the previous split is kept as ``target.split_before``);
    statistics and extrapolation stay as measured.  ``target.counted``, ``systematic``,
    ``total``, ``met`` (counted error at or below the target, no ``no_plateau`` flag),
    ``sigma_y_sys_err`` and ``sigma_y_total_err`` are recomputed; ``sigma_y_err`` changes
    only with ``--systematics count`` (it is then the total).  ``target.resplit`` names
    the error model and holds the numbers before.  Points without a target record or
    without a ``sigma_y`` are left as they are (listed in ``error_model.not_re_evaluated``
    with the reason).  The scaling fits are recomputed.

    Parameters
    ----------
    document
        A phase-diagram document (:func:`build_document`, :func:`load_phase_json`); not
        modified.
    error_model
        As for :func:`error_model_record`.

    Returns
    -------
    dict
        The new document, with the top-level ``error_model``: ``path``, ``sha256``,
        ``source``, ``re_evaluated``, ``not_re_evaluated``, ``sigma_y_err_changed``.

    Raises
    ------
    ValueError
        If the error model cannot be read, or a target point cannot be re-planned with it
        (:func:`replan`).
    """
    import copy

    doc = copy.deepcopy(dict(document))
    points, doc["error_model"] = resplit_points(doc["points"], error_model)
    doc["points"] = points
    doc["fits"] = scaling_fits(points)
    return clean(doc)


