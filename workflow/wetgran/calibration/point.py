"""The calibration at one state point: the model, finite-size and converged-model terms
added to a local error model.

``wetgran calibrate --phi P --eps E --save-error-model FILE`` (:func:`calibrate_point`)
runs, at one point, the reference and the chosen contact models on the quick ladder
(:func:`point_studies`; the same studies, seeds and run ids as the calibration's grid
points), with ``finite_size`` the reference at L = 40 and with ``converged`` the
converged model's stand-in (Verlet C 1000, dt 0.0005); it reduces them with the
rules of the full calibration (:func:`wetgran.calibration.reduction.model_bias_at`,
:func:`~wetgran.calibration.reduction.finite_size_at`) and adds the entries to the
error model ``FILE`` (:func:`add_point`; a new file starts from the model shipped for
its scene), which ``wetgran measure --target-error ... --error-model FILE`` reads.  A
shipped model itself is never changed.  In a scene other than the paper's
(``--dimension 3``, ``--friction``, ``--restitution``) the studies are of that scene,
against its reference (:func:`wetgran.calibration.studies.scene_reference`), in its box
(:func:`~wetgran.calibration.studies.scene_length`, or ``--length``), and a new file of
a scene wetgran ships no model of starts empty, of that scene (:func:`new_scene_model`).

Where a target plan's model or finite-size term is not measured, :func:`calibration_offer`
prices this calibration (the planner's cost of a seed, :func:`wetgran.target.seed_cost`,
summed over the runs of :func:`point_studies`) and names its command, which the dry run
of ``wetgran measure`` and ``wetgran sweep`` prints beside the plan's own cost.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from ..results.schema import json_safe
from ..scene import PAPER_SCENE, Scene
from ..storage import ResultsFile
from ..target import (
    ERROR_MODEL_FORMAT,
    ERROR_MODEL_VERSION,
    ContactModel,
    ErrorModel,
    ErrorTerm,
    load_error_model,
    seed_cost,
)
from ..target.error_model import close
from ..target.shipped import is_shipped, shipped_error_model
from .pipeline import run_study, write_error_model
from .reduction import (
    BY_MODEL,
    Runs,
    converged_at,
    finite_size_at,
    model_bias_at,
    reduce_study,
    usable,
)
from .studies import (
    CONVERGED_SEEDS,
    FINITE_PAIRS,
    GRID_SEEDS,
    LADDER_RULE,
    LENGTH,
    MODELS,
    QUICK,
    REFERENCE,
    STIFF,
    Study,
    model_settings,
    scene_length,
    scene_models,
    scene_reference,
)

POINT_MODELS = ("default",)
"""The contact models calibrated at a point by default, besides the reference."""
CHOICES = tuple(m.name for m in MODELS if m is not REFERENCE)
"""The contact models that can be calibrated at a point."""


def point_studies(phi: float, eps: float, models: Sequence[str] = POINT_MODELS,
                  finite_size: bool = False, converged: bool = False,
                  scene: Scene = PAPER_SCENE, length: float | None = None) -> list[Study]:
    """The studies at ``(phi, eps)`` in ``scene`` and the box ``length`` (default
    :func:`~wetgran.calibration.studies.scene_length`: 20 for disks, 8 for spheres): the
    reference (``ref_quick``, 12 seeds; :func:`~wetgran.calibration.studies.scene_reference`),
    each of ``models`` (8 seeds), with ``finite_size`` the reference in the box of twice
    the length (``ref_L40`` for L = 20, 3 seeds) and with ``converged`` the converged
    model's stand-in (``stiff_quick``, Verlet C 1000 dt 0.0005, 8 seeds), all on the
    quick ladder.

    Raises
    ------
    ValueError
        For a model name not in :data:`CHOICES`, or a point the runs refuse (``phi``
        outside (0, 0.84), ``eps`` below 0, a scene or length the run parameters refuse).
    """
    unknown = [m for m in models if m not in CHOICES]
    if unknown:
        raise ValueError(f"--models {' '.join(unknown)}: not a calibrated contact model; "
                         f"choose from {', '.join(CHOICES)}")
    by_name = {m.name: m for m in MODELS}
    box = scene_length(scene) if length is None else float(length)
    at = {"length": box, "scene": scene}
    ref = scene_reference(scene)
    out = [Study("ref_quick", phi, eps, ref, QUICK, GRID_SEEDS["ref"], **at)]
    out += [Study(BY_MODEL[m], phi, eps, by_name[m], QUICK, GRID_SEEDS["model"], **at)
            for m in dict.fromkeys(models)]
    if finite_size:
        out.append(Study(f"ref_L{2 * box:g}", phi, eps, ref, QUICK, GRID_SEEDS["large"],
                         length=2 * box, scene=scene))
    if converged:
        out.append(Study("stiff_quick", phi, eps, STIFF, QUICK, CONVERGED_SEEDS, **at))
    for s in out:
        s.runs()  # the run parameters check the point: one clear line before any run
    return out


def _same(a: Mapping[str, Any], b: Mapping[str, Any], keys: Sequence[str]) -> bool:
    """Whether two entries are of the same point (and box): the ``keys`` agree."""
    return all(close(float(a[k]), float(b[k])) for k in keys if k in a and k in b)


def new_scene_model(scene: Scene, length: float) -> dict[str, Any]:
    """The start of an error model of a scene wetgran ships no model of (a scene other
    than the paper's): its ``scene``, its reference
    (:func:`~wetgran.calibration.studies.scene_reference` in the box ``length``, quick
    ladder) and the planner's ladder rule, with no entry yet (:func:`add_point` adds
    them; the target mode reads the file once a point is in).

    Nothing is taken from the shipped model of the disks, whose entries are not the
    scene's: the seed scatter is the reference's at each calibrated point, and the
    planner's first rungs are those of the reference ladder (strain 2 per rate,
    transient 0.5), whose protocol term is zero by definition (no other ladder is
    calibrated in the scene); ``block_factor`` keeps the rule's default 1, below the
    disks' measured 1.7 (a rung extends sooner).
    """
    ref = scene_reference(scene)
    strain, transient = QUICK.strain_per_rate[0], QUICK.transient_strain
    return {"format": ERROR_MODEL_FORMAT, "format_version": ERROR_MODEL_VERSION,
            "measured": True,
            "source": f"wetgran calibrate {scene.flags}: the error model of scene "
                      f"{scene.name} ({scene.label}), calibrated at its own points against "
                      f"{ref.describe()}",
            "scene": scene.to_json(),
            "reference": {**model_settings(ref), "name": ref.name,
                          "ladder": "quick preset (rates 0.05 ... 0.004, strain 2 per rate, "
                                    "transient 0.5)", "length": float(length),
                          "strain_per_rate": strain, "transient_strain": transient},
            "models": [], "finite_size": [], "seed_scatter": [], "ladder_bias": [],
            "ladder": {**LADDER_RULE, "strain_min": strain, "transient": transient}}


def _check_scene(doc: Mapping[str, Any], scene: Scene, name: str) -> None:
    """Refuse to add a point of ``scene`` to the error model ``doc`` of another scene."""
    have = Scene.from_json(doc["scene"]) if doc.get("scene") else PAPER_SCENE
    if have != scene:
        raise ValueError(f"the error model {name} is of scene {have.name} ({have.label}): a "
                         f"point of scene {scene.name} ({scene.label}) cannot be added to it; "
                         "give another --save-error-model FILE (a new one starts from the "
                         f"model shipped for scene {scene.name}, or empty where there is none)")


def _model_entry(doc: dict[str, Any], mod: ContactModel,
                 rows: Mapping[str, Mapping[str, Any] | None], phi: float, eps: float,
                 scene: Scene) -> dict[str, Any]:
    """The entry of ``mod`` in ``doc["models"]``; in a file of a scene other than the
    paper's one that lacks it, a new entry priced by its runs at this point."""
    target = next((m for m in doc["models"] if m["name"] == mod.name), None)
    if target is not None:
        return target
    row = rows.get(f"{BY_MODEL[mod.name]}_{phi:g}_{eps:g}") or {}
    cpu = row.get("cpu_per_atom_step")
    if scene == PAPER_SCENE or cpu is None:
        why = ("start from a file with it (the shipped model has it)" if scene == PAPER_SCENE
               else "its runs stored no CPU time to price it")
        raise ValueError(f"the error model has no contact model {mod.name!r} to add the "
                         f"bias to: {why}")
    target = {"name": mod.name, **model_settings(mod), "cpu_per_atom_step": float(cpu),
              "measured": True, "bias": []}
    doc["models"].append(target)
    return target


def add_point(base: Mapping[str, Any], rows: Mapping[str, Mapping[str, Any] | None],
              phi: float, eps: float, how: str, scene: Scene = PAPER_SCENE,
              length: float | None = None) -> tuple[dict[str, Any], list[str]]:
    """The error model ``base`` with the model biases and finite-size entries that the
    study ``rows`` (of :func:`point_studies` in ``scene`` and box ``length``) give at
    ``(phi, eps)`` (an entry of the same point, box and model replaced), and the names
    of what was added; ``how`` is appended to its ``source``.

    The reference's distance from a converged model (``stiff_quick`` against
    ``ref_quick``), where the rows have it, replaces the entry of the same point in
    ``reference.converged.points``.  In a file of a scene other than the paper's
    (:func:`new_scene_model`) a model not in it yet is added, priced by its runs here,
    and the reference's seed scatter at the point (``rel_sd`` of ``ref_quick``) replaces
    the entry of the same point, box and ladder in ``seed_scatter``.

    Raises
    ------
    ValueError
        If ``base`` is of another scene, the rows give nothing at the point (the
        reference has no sigma_y there), a model of the rows is not in a ``base`` of the
        paper's scene, or ``base`` keeps the reference's distance from a converged model
        as one number (no points to add to).
    """
    _check_scene(base, scene, "given")
    box = scene_length(scene) if length is None else float(length)
    ref = scene_reference(scene)
    model = copy.deepcopy(dict(base))
    added: list[str] = []
    conv_entry = converged_at(rows, phi, eps, length=box)
    if conv_entry is not None:
        conv = model.setdefault("reference", {}).setdefault(
            "converged", {"model": {**model_settings(STIFF), "name": STIFF.name},
                          "measured": True, "points": [],
                          "source": f"measured: sigma_y of {STIFF.describe()} over sigma_y "
                                    "of the reference - 1 at each calibrated point"})
        if not isinstance(conv, dict) or not isinstance(conv.get("points"), list):
            raise ValueError("the error model keeps the reference's distance from a "
                             "converged model as one number, not per point: start from a "
                             "file with points (the shipped model has them)")
        keep = [e for e in conv["points"] if not _same(e, conv_entry, ("phi", "eps", "length"))]
        conv["points"] = [*keep, conv_entry]
        added.append("the reference against a converged model")
    for mod in (MODELS if scene == PAPER_SCENE else scene_models(scene)):
        entry = model_bias_at(rows, mod, phi, eps, ref, box)
        if entry is None:
            continue
        target = _model_entry(model, mod, rows, phi, eps, scene)
        keep = [e for e in target.get("bias", ()) if not _same(e, entry, ("phi", "eps",
                                                                          "length"))]
        target["bias"] = [*keep, entry]
        added.append(f"model {mod.name}")
    pairs = (FINITE_PAIRS if scene == PAPER_SCENE and close(box, LENGTH)
             else ((ref.name, "ref_quick", f"ref_L{2 * box:g}"),))
    for entry in finite_size_at(rows, phi, eps, pairs):
        keep = [e for e in model.get("finite_size", ())
                if not (_same(e, entry, ("phi", "eps", "length", "against"))
                        and e.get("model") == entry["model"])]
        model["finite_size"] = [*keep, entry]
        added.append(f"finite size ({entry['model']}, L {entry['length']:g} against "
                     f"L {entry['against']:g})")
    ref_row = rows.get(f"ref_quick_{phi:g}_{eps:g}")
    if not added:
        why = ("its runs are not stored" if ref_row is None else
               f"flags {', '.join(ref_row['flags']) or 'none'}" if not usable(ref_row) else
               "no model has a sigma_y there")
        raise ValueError(f"nothing to calibrate at phi {phi:g}, eps {eps:g}: the reference "
                         f"has no sigma_y there ({why})")
    if scene != PAPER_SCENE and usable(ref_row):
        assert ref_row is not None
        scatter = {"phi": phi, "eps": eps, "length": box,
                   "strain_per_rate": ref_row["strain_per_rate"],
                   "transient_strain": ref_row["transient_strain"],
                   "rel_sd": ref_row["rel_sd_per_seed"], "seeds": ref_row["seeds"],
                   "model": ref.name, "study": ref_row["name"], "measured": True}
        keep = [e for e in model.get("seed_scatter", ())
                if not _same(e, scatter, ("phi", "eps", "length", "strain_per_rate"))]
        model["seed_scatter"] = [*keep, scatter]
        added.append("the reference's seed scatter")
    model["source"] = f"{model['source']}; {how}: {', '.join(added)}"
    return model, added


def calibrate_point(phi: float, eps: float, out: Path, save: Path, *, jobs: int = 1,
                    models: Sequence[str] = POINT_MODELS, finite_size: bool = False,
                    converged: bool = False, reduce_only: bool = False,
                    scene: Scene = PAPER_SCENE, length: float | None = None
                    ) -> tuple[ErrorModel, list[str]]:
    """Run the :func:`point_studies` not stored in ``out`` (unless ``reduce_only``),
    reduce them and add their entries to the error model ``save`` (:func:`add_point`),
    written atomically.  A ``save`` that does not exist starts from the model shipped for
    ``scene`` (:func:`wetgran.target.shipped.shipped_error_model`), and from
    :func:`new_scene_model` in a scene wetgran ships none of.

    Returns
    -------
    ErrorModel, list of str
        The model written, as the target mode reads it, and what was added.

    Raises
    ------
    ValueError
        For bad input (:func:`point_studies`), a ``save`` that is a shipped model, a
        ``save`` that is not an error model or is of another scene, or nothing to add
        (:func:`add_point`).
    """
    if is_shipped(save):
        raise ValueError(f"--save-error-model '{save}' is an error model shipped with "
                         "wetgran, which a calibration at one point never changes: name "
                         "another FILE (a new one starts from the shipped model of its scene)")
    studies = point_studies(phi, eps, models, finite_size, converged, scene, length)
    box = studies[0].length
    shipped = shipped_error_model(scene)
    if save.exists() or shipped.is_file():
        base_path = save if save.exists() else shipped
        load_error_model(base_path)  # a bad file is refused before any run
        base = json.loads(base_path.read_text())
        _check_scene(base, scene, f"'{save}'")  # before any run
    else:
        base = new_scene_model(scene, box)
    if not reduce_only:
        for s in studies:
            run_study(s, out, jobs)
    runs = Runs([ResultsFile(out)])
    rows = {s.name: reduce_study(s, runs) for s in studies}
    how = " ".join(filter(None, (
        "wetgran calibrate", scene.flags, f"--phi {phi:g} --eps {eps:g}",
        f"--length {box:g}" if box != scene_length(scene) else "",
        f"--models {' '.join(models)}", "--finite-size" if finite_size else "",
        "--converged" if converged else "")))
    doc, added = add_point(base, rows, phi, eps, how, scene, box)
    em = ErrorModel.from_dict(doc, path=str(save))
    write_error_model(doc, save)
    return em, added


CALIBRATED_TERMS = ("model", "finite_size", "converged")
"""The systematic terms a calibration at one point measures: the model's bias against
the reference, with ``--finite-size`` the reference's L = 20 against L = 40, with
``--converged`` the reference's own distance from a converged model (a part of the
plan's model term)."""


class Planned(Protocol):
    """A point as the planner saw it: a :class:`wetgran.target.Plan`, or the
    :class:`wetgran.target.Unreachable` of a refused target."""

    @property
    def phi(self) -> float: ...
    @property
    def eps(self) -> float: ...
    @property
    def length(self) -> float: ...
    @property
    def contact(self) -> ContactModel: ...
    @property
    def terms(self) -> Mapping[str, ErrorTerm]: ...


@dataclass(frozen=True)
class PointCalibration:
    """What calibrating one state point would measure and cost (:func:`calibration_offer`).

    Attributes
    ----------
    phi, eps
        The point.
    unmeasured : dict of str to str
        The terms of :data:`CALIBRATED_TERMS` the plan uses that are not measured, by
        their status (``interpolated`` or ``estimated``).
    models : tuple of str
        The contact models calibrated against the reference (``--models``).
    finite_size : bool
        Whether the finite-size term is calibrated too (``--finite-size``).
    converged : bool
        Whether the reference's distance from a converged model is calibrated too
        (``--converged``).
    save : str
        The error model the command adds the point to (``--save-error-model``).
    studies : tuple of dict
        Each study of :func:`point_studies`: ``name``, ``model``, ``seeds``,
        ``length``, ``n_particles`` and its predicted ``cpu_seconds``.
    scene : Scene
        The scene of the error model (``--dimension``, ``--friction``, ``--restitution``).
    length : float
        The box of the calibration (``--length`` where it is not the scene's default).
    """

    phi: float
    eps: float
    unmeasured: Mapping[str, str]
    models: tuple[str, ...]
    finite_size: bool
    save: str
    studies: tuple[Mapping[str, Any], ...]
    converged: bool = False
    scene: Scene = PAPER_SCENE
    length: float = LENGTH

    @property
    def cpu_seconds(self) -> float:
        """Predicted CPU seconds of the whole calibration: the sum over its studies (NaN
        where the error model prices a study's contact model at none of its models)."""
        return sum(float(s["cpu_seconds"]) for s in self.studies)

    @property
    def command(self) -> str:
        """The ``wetgran calibrate`` line that runs it."""
        models = "" if self.models == POINT_MODELS else f" --models {' '.join(self.models)}"
        scene = f" {self.scene.flags}" if self.scene.flags else ""
        length = ("" if close(self.length, scene_length(self.scene))
                  else f" --length {self.length:g}")
        return (f"wetgran calibrate{scene} --phi {self.phi:g} --eps {self.eps:g}{length}"
                f"{models}"
                + (" --finite-size" if self.finite_size else "")
                + (" --converged" if self.converged else "")
                + f" --save-error-model {self.save}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible record (the ``calibration`` field of a dry run)."""
        return json_safe({"unmeasured": dict(self.unmeasured), "cpu_seconds": self.cpu_seconds,
                          "cpu_hours": self.cpu_seconds / 3600, "command": self.command,
                          "error_model": self.save,
                          "studies": [dict(s) for s in self.studies]})

    def describe(self, plan_cpu_seconds: float | None = None) -> str:
        """The lines a dry run prints, beside the plan's first round of
        ``plan_cpu_seconds`` (``None``: the target was refused, there is no plan)."""
        what = {"model": ("the model bias against the reference", "" if self.converged
                          else "; not the reference's distance from a converged model"),
                "finite_size": ("the finite-size term", ""),
                "converged": ("the reference's distance from a converged model", "")}
        parts = [f"{what[t][0]} (now {how}{what[t][1]})" for t, how in self.unmeasured.items()]
        terms = " and ".join([", ".join(parts[:-1]), parts[-1]] if len(parts) > 2 else parts)
        against = ("no plan to set it against: the target is refused"
                   if plan_cpu_seconds is None else
                   f"the plan's first round: {plan_cpu_seconds / 3600:.3g} CPU-h")
        studies = ", ".join(f"{s['name']} {s['seeds']} seeds {s['cpu_seconds'] / 3600:.3g} "
                            "CPU-h" for s in self.studies)
        unpriced = sorted({s["model"] for s in self.studies if not math.isfinite(s["cpu_seconds"])})
        cost = (f"{self.cpu_seconds / 3600:.3g} CPU-h ({studies})" if not unpriced else
                f"CPU time unknown (the error model has no contact model of the integrator of "
                f"{', '.join(unpriced)} to price it)")
        return "\n".join([
            f"calibrating phi {self.phi:g}, eps {self.eps:g} measures {terms}: "
            f"{cost}; {against}",
            f"  {self.command}",
            f"  then add --error-model {self.save} to the target command"])


def cost_per_atom_step(error_model: ErrorModel, study: Study) -> float:
    """The CPU seconds per atom-step of ``study``'s contact model: the error model's model
    of the same settings (its own name first), else the largest of the error model's
    models of the same integrator (the cost of a step depends on the integrator and the
    neighbours, hardly on C or dt, which set the number of steps); NaN where it has
    neither."""
    settings = {k: getattr(study.model, k) for k in ContactModel.SETTINGS}
    priced = sorted((m for m in error_model.models if m.matches(settings)),
                    key=lambda m: m.name != study.model.name)
    if priced:
        return float(priced[0].cpu_per_atom_step)
    same = [float(m.cpu_per_atom_step) for m in error_model.models
            if m.integrator == study.model.integrator and math.isfinite(m.cpu_per_atom_step)]
    return max(same) if same else math.nan


def calibration_offer(at: Planned, error_model: ErrorModel, file: str | Path | None,
                      new_file: str) -> PointCalibration | None:
    """The calibration at ``at``'s point, where the plan (or the refused target) uses a
    term of :data:`CALIBRATED_TERMS` that is not measured; ``None`` where both are.

    The model term counts as not measured when the chosen contact model's own term
    (:meth:`~wetgran.target.ErrorModel.model_term`, without the reference's distance from
    a converged model) is not, and that model is one a point calibration measures (the
    reference or :data:`CHOICES`); the reference's distance from a converged model
    (``converged``) counts as not measured when the plan's model term is not and that
    part is not measured at the point (:meth:`~wetgran.target.ErrorModel.reference_status`).
    Each study's
    cost is the planner's (:func:`wetgran.target.seed_cost`) with the cost per atom-step
    of :func:`cost_per_atom_step`, summed over its seeds.  The command adds the
    point to the ``file`` ``error_model`` was read from (``None``: the shipped model of
    its scene) unless it is a shipped one, else to ``new_file``; its studies are of the error
    model's scene, in its reference box
    (:attr:`~wetgran.target.ErrorModel.default_length`).
    """
    phi, eps, contact = at.phi, at.eps, at.contact
    scene, box = error_model.scene, error_model.default_length
    unmeasured: dict[str, str] = {}
    if at.terms["model"].status != "measured" and (
            contact.name == scene_reference(scene).name or contact.name in CHOICES):
        own = error_model.model_term(contact, phi, eps, at.length)
        if own is not None and own.status != "measured":
            unmeasured["model"] = at.terms["model"].status
    if at.terms["finite_size"].status != "measured":
        unmeasured["finite_size"] = at.terms["finite_size"].status
    ref_status = error_model.reference_status(phi, eps, at.length)
    if at.terms["model"].status != "measured" and ref_status not in (None, "measured"):
        unmeasured["converged"] = ref_status
    if not unmeasured:
        return None
    models = tuple(dict.fromkeys([*POINT_MODELS, *([contact.name] if contact.name in CHOICES
                                                   else [])]))
    finite_size = "finite_size" in unmeasured
    converged = "converged" in unmeasured
    studies = []
    for study in point_studies(phi, eps, models, finite_size, converged, scene, box):
        runs = study.runs()
        cpu = cost_per_atom_step(error_model, study)
        studies.append({"name": study.prefix, "model": study.model.name, "seeds": len(runs),
                        "length": study.length, "n_particles": runs[0].n_particles,
                        "cpu_seconds": sum(seed_cost(cpu, r.n_particles, r.integration,
                                                     r.ladder) for r in runs)})
    save = new_file if file is None or is_shipped(file) else str(file)
    return PointCalibration(phi, eps, unmeasured, models, finite_size, save, tuple(studies),
                            converged, scene, box)
