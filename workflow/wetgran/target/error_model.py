"""The error model of the target mode: its file, the systematic terms and their estimate.

:class:`ErrorModel` is the measured error model of the speed-against-accuracy study
(package data ``wetgran/data/error_model.json`` for the paper's disks, one file per
other calibrated scene: :mod:`wetgran.target.shipped`; schema in
``docs/reference/error_model.md``), read and validated by :func:`load_error_model`; it
estimates the model, finite-size and protocol terms (:class:`ErrorTerm`) at a point,
and predicts the seed scatter the planner (:mod:`wetgran.target.planner`) needs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..params import IntegrationParams, ModelParams, preset
from ..reduce.offsets import MIN_POINTS
from ..scene import PAPER_SCENE, Scene
from .interpolation import TermSurface
from .shipped import calibrate_command, not_shipped, shipped_error_model, shipped_name
from .terms import (
    BiasEntry,
    ErrorTerm,
    NotInterpolated,
    bound_term,
    close,
    local_bound,
    quadrature,
)

ERROR_MODEL_FORMAT = "wetgran-error-model"
ERROR_MODEL_VERSION = 1
MIN_RATES = 3
"""Fewest rates: the extrapolation term drops the lowest and still needs a fit of 2."""
RATE_TOLERANCE = 0.05
"""A ladder rate within this fraction of ``initial_lowest`` or ``floor`` counts as reaching it
(rates are rounded to 3 significant digits)."""
TERMS = ("statistics", "extrapolation", "model", "finite_size", "protocol")
"""The error terms, in the order they are reported."""
PRECISION_TERMS = ("statistics", "extrapolation")
"""The terms of the measurement's precision (for its box and contact model)."""
SYSTEMATIC_TERMS = ("model", "finite_size", "protocol")
"""The systematic terms (contact model, box and ladder against the reference)."""


def _round3(x: float) -> float:
    """Round to 3 significant digits (stable rates, hence stable run ids)."""
    return float(f"{x:.3g}")


@dataclass(frozen=True)
class ContactModel:
    """A contact model with its cost and its calibrated bias.

    Attributes
    ----------
    name : str
    integrator, dt, C, exponent, dt_rate, dt_exponent
        The settings (:class:`~wetgran.params.IntegrationParams`,
        :class:`~wetgran.params.ModelParams`).
    cpu_per_atom_step : float
        CPU seconds per atom and time step.
    bias : tuple of BiasEntry
        Calibrated points (empty for a model the user fixed that is not calibrated).
    """

    name: str
    integrator: str
    dt: float
    C: float
    exponent: float
    cpu_per_atom_step: float
    bias: tuple[BiasEntry, ...] = ()
    dt_rate: float = 0.0
    dt_exponent: float = 0.5
    measured: bool = True
    stable: bool = True
    note: str = ""

    SETTINGS = ("integrator", "dt", "C", "exponent", "dt_rate", "dt_exponent")

    def matches(self, fixed: Mapping[str, Any]) -> bool:
        """Whether every contact setting in ``fixed`` has this model's value."""
        for key in self.SETTINGS:
            if key in fixed:
                mine, theirs = getattr(self, key), fixed[key]
                same = mine == theirs if isinstance(mine, str) else close(mine, float(theirs))
                if not same:
                    return False
        return True

    @property
    def cost_per_atom_time(self) -> float:
        """CPU seconds per atom and unit of simulated time (``cpu_per_atom_step / dt``)."""
        return self.cpu_per_atom_step / self.dt

    def describe(self) -> str:
        """E.g. ``verlet dt 0.002, C 100, n 0.5``."""
        scaled = (f" x (rate/{self.dt_rate:g})^{self.dt_exponent:g} below {self.dt_rate:g}"
                  if self.dt_rate > 0 else "")
        return (f"{self.integrator} dt {self.dt:g}{scaled}, C {self.C:g}, "
                f"n {self.exponent:g}")

    def integration(self, skin: float | None = None) -> IntegrationParams:
        """The :class:`IntegrationParams` of this model."""
        extra = {} if skin is None else {"skin": skin}
        return IntegrationParams(integrator=self.integrator, dt=self.dt, dt_rate=self.dt_rate,
                                 dt_exponent=self.dt_exponent, **extra)

    def model_params(self, scene: Scene = PAPER_SCENE) -> ModelParams:
        """The :class:`ModelParams` of this model in ``scene`` (``eps`` is set per point)."""
        return ModelParams(C=self.C, exponent=self.exponent, **scene.model_fields())


@dataclass(frozen=True)
class LadderRule:
    """How the planner builds and extends the rate ladder.

    Rates are ``fast * ratio^k`` (3 significant digits) from ``fast`` down to
    ``initial_lowest``; an extension appends ``ratio`` times the lowest rate while
    it is not below ``floor``.  The initial ladder has at least ``min_rates`` rates
    (continued below ``initial_lowest``, not below ``floor``): the plateau test refits
    without the lowest rate, and below :data:`wetgran.reduce.offsets.MIN_POINTS` rates only
    the linear fallback is fitted, so with fewer the two fits would not be alike.
    Each rung runs at least ``strain_min``, extends in chunks of ``strain_chunk`` up
    to ``strain_max`` while its block error is above the planned ``block_error``
    (``block_factor x`` the statistical share per seed), and discards ``transient``
    (strain) first.  Samples are taken every ``sample_time`` (tau), rounded to whole
    steps.
    """

    fast: float
    ratio: float
    initial_lowest: float
    floor: float
    strain_min: float
    transient: float
    strain_chunk: float
    strain_max: float
    sample_time: float = 0.1
    min_rates: float = MIN_POINTS + 1
    block_factor: float = 1.0

    def __post_init__(self) -> None:
        checks = [
            ("fast", self.fast > 0, "(0, inf)"),
            ("ratio", 0 < self.ratio < 1, "(0, 1)"),
            ("initial_lowest", 0 < self.initial_lowest <= self.fast, "(0, fast]"),
            ("floor", 0 < self.floor <= self.initial_lowest, "(0, initial_lowest]"),
            ("strain_min", self.strain_min > self.transient, "(transient, inf)"),
            ("transient", self.transient >= 0, "[0, inf)"),
            ("strain_chunk", self.strain_chunk > 0, "(0, inf)"),
            ("strain_max", self.strain_max >= self.strain_min, "[strain_min, inf)"),
            ("sample_time", self.sample_time > 0, "(0, inf)"),
            ("min_rates", self.min_rates >= MIN_RATES, f"[{MIN_RATES}, inf)"),
            ("block_factor", self.block_factor > 0, "(0, inf)"),
        ]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"error model ladder.{name} = {getattr(self, name)!r} is "
                                 f"outside {allowed}: fix the error model file")

    def rates(self) -> tuple[float, ...]:
        """The initial ladder, fast to slow."""
        out: list[float] = []
        k = 0
        while True:
            r = _round3(self.fast * self.ratio**k)
            short = len(out) < self.min_rates
            if r < (self.floor if short else self.initial_lowest) * (1 - RATE_TOLERANCE):
                break
            out.append(r)
            k += 1
        return tuple(out)

    def next_rate(self, lowest: float) -> float | None:
        """The rate below ``lowest``, or ``None`` when it would be below the floor."""
        r = _round3(lowest * self.ratio)
        return r if r >= self.floor * (1 - RATE_TOLERANCE) else None

    def sample_every(self, dt: float) -> int:
        """Time steps between samples at time step ``dt``."""
        return max(1, round(self.sample_time / dt))


@dataclass(frozen=True)
class ErrorModel:
    """The measured error model (schema in ``docs/reference/error_model.md``).

    Attributes
    ----------
    source : str
        How it was measured.
    reference : dict
        The reference the biases are measured against; ``reference["length"]`` is
        the default box length of the planner.
    models : tuple of ContactModel
    finite_size : tuple of BiasEntry
        Bias of ``length`` against ``against``.
    seed_scatter : tuple of dict
        ``{"phi", "eps", "length", "strain_per_rate", "rel_sd"}``: relative
        statistical error of sigma_y from one seed (``sqrt(n)`` times the
        relative bootstrap error of an ``n``-seed measurement).
    ladder : LadderRule
    ladder_bias : tuple of BiasEntry
        Bias of a ladder (``strain_per_rate``, ``transient_strain``) against the
        reference ladder (:attr:`reference_ladder`), same model, point and box.
    measured : bool
        ``False`` for placeholder numbers: every term from them is *estimated*.
    path : str
        Where the model was read from.
    scene : Scene
        The scene every entry was measured in (the file's ``scene``; a file without one
        is of the paper's scene, :data:`wetgran.scene.PAPER_SCENE`).
    """

    source: str
    reference: Mapping[str, Any]
    models: tuple[ContactModel, ...]
    finite_size: tuple[BiasEntry, ...]
    seed_scatter: tuple[Mapping[str, float], ...]
    ladder: LadderRule
    measured: bool = True
    path: str = ""
    ladder_bias: tuple[BiasEntry, ...] = ()
    scene: Scene = PAPER_SCENE

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: str = "") -> ErrorModel:
        """Build the model from its JSON form.

        Raises
        ------
        ValueError
            For a wrong format, missing keys or invalid values (one line naming them).
        """
        where = f"error model {path or '(dict)'}"
        if not isinstance(data, Mapping) or data.get("format") != ERROR_MODEL_FORMAT:
            raise ValueError(f"{where} is not a {ERROR_MODEL_FORMAT!r} file (key 'format'): "
                             "pass the file written by the calibration study")
        if data.get("format_version") != ERROR_MODEL_VERSION:
            raise ValueError(f"{where} has format_version {data.get('format_version')!r}; "
                             f"this wetgran reads {ERROR_MODEL_VERSION}")
        try:
            top = bool(data.get("measured", True))

            def entry(d: Mapping[str, Any]) -> BiasEntry:
                return BiasEntry(phi=float(d["phi"]), eps=float(d["eps"]),
                                 length=float(d["length"]), value=float(d["value"]),
                                 noise=abs(float(d["noise"])), seeds=int(d.get("seeds", 0)),
                                 against=float(d.get("against", math.nan)),
                                 measured=top and bool(d.get("measured", True)),
                                 strain_per_rate=float(d.get("strain_per_rate", math.nan)),
                                 transient_strain=float(d.get("transient_strain", math.nan)))

            models = tuple(
                ContactModel(name=str(m["name"]), integrator=str(m["integrator"]),
                             dt=float(m["dt"]), C=float(m["C"]),
                             exponent=float(m["exponent"]),
                             cpu_per_atom_step=float(m["cpu_per_atom_step"]),
                             dt_rate=float(m.get("dt_rate", 0.0)),
                             dt_exponent=float(m.get("dt_exponent", 0.5)),
                             measured=top and bool(m.get("measured", True)),
                             stable=bool(m.get("stable", True)), note=str(m.get("note", "")),
                             bias=tuple(entry(b) for b in m.get("bias", ())))
                for m in data["models"])
            finite = tuple(entry(e) for e in data.get("finite_size", ()))
            ladder_bias = tuple(entry(e) for e in data.get("ladder_bias", ()))
            for e in ladder_bias:
                if not (math.isfinite(e.strain_per_rate) and math.isfinite(e.transient_strain)):
                    raise ValueError("a ladder_bias entry lacks strain_per_rate or "
                                     "transient_strain: each names the ladder it was "
                                     "measured on")
            scatter = tuple({"phi": float(s["phi"]), "eps": float(s["eps"]),
                             "length": float(s["length"]),
                             "strain_per_rate": float(s["strain_per_rate"]),
                             "rel_sd": float(s["rel_sd"]),
                             "transient_strain": float(s.get("transient_strain", math.nan)),
                             "measured": float(top and bool(s.get("measured", True)))}
                            for s in data.get("seed_scatter", ()))
            ladder = LadderRule(**{k: float(v) for k, v in data["ladder"].items()})
            reference = dict(data.get("reference", {}))
            conv = reference.get("converged")
            if isinstance(conv, Mapping) and "points" in conv:
                conv_top = top and bool(conv.get("measured", True))
                points = tuple(entry({**e, "measured": conv_top and e.get("measured", True)})
                               for e in conv["points"])
                if not points:
                    raise ValueError("reference.converged.points is empty: give at least one "
                                     "point or the single value of the older schema")
                reference["converged"] = {**conv, "points": points}
            scene = PAPER_SCENE if data.get("scene") is None else _scene(data["scene"])
        except KeyError as exc:
            raise ValueError(f"{where} lacks the key {exc.args[0]!r}: see "
                             "docs/reference/error_model.md for the schema") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {str(exc).splitlines()[0]}") from None
        if not models:
            raise ValueError(f"{where} has no models: calibrate at least one")
        if not scatter:
            raise ValueError(f"{where} has no seed_scatter entries: the planner needs one to "
                             "predict the statistical error")
        gear = [m.name for m in models if m.integrator == "gear"]
        if scene.granular and gear:
            raise ValueError(f"{where} is of scene {scene.name} ({scene.label}) but has the "
                             f"Gear model(s) {', '.join(gear)}: fix nve/gear has no rotations, "
                             "granular contacts run with Verlet only; remove them")
        return cls(source=str(data.get("source", "")), reference=reference, models=models,
                   finite_size=finite, seed_scatter=scatter, ladder=ladder, measured=top,
                   path=path, ladder_bias=ladder_bias, scene=scene)

    def require_scene(self, scene: Scene) -> None:
        """Refuse to plan ``scene`` with this error model unless it is the model's own.

        Raises
        ------
        ValueError
            One line naming both scenes and the fix: an error model of ``scene`` made by
            ``wetgran calibrate`` at the user's points, given with ``--error-model``.
        """
        if scene == self.scene:
            return
        calibrate = calibrate_command(scene)
        fix = (f"leave out --error-model (wetgran ships an error model of scene {scene.name}) "
               f"or give a file that '{calibrate}' wrote" if shipped_error_model(scene).is_file()
               else f"run '{calibrate}' at your points, then give --error-model FILE")
        raise ValueError(f"scene {scene.name} ({scene.label}) is not the scene of the error "
                         f"model {self.path or '(dict)'}, {self.scene.name} ({self.scene.label}): "
                         f"the target mode needs an error model of scene {scene.name}; {fix}")

    @property
    def reference_ladder(self) -> tuple[float, float]:
        """Strain per rate and transient of the ladder the model biases are measured on
        (``reference.strain_per_rate``, ``transient_strain``; default the quick preset's,
        2 and 0.5): its protocol term is zero by definition."""
        quick = preset("quick")
        return (float(self.reference.get("strain_per_rate", quick.strain_per_rate[0])),
                float(self.reference.get("transient_strain", quick.transient_strain)))

    @property
    def default_length(self) -> float:
        """The box length the planner chooses when the user does not: the reference's,
        else the scene's calibration box (:attr:`wetgran.scene.Scene.calibration_length`:
        20 for disks, 8 for spheres)."""
        return float(self.reference.get("length", self.scene.calibration_length))

    def with_reference(self, term: ErrorTerm, phi: float | None = None,
                       eps: float | None = None, length: float | None = None) -> ErrorTerm:
        """``term`` (a model's error against the reference) folded with the reference's
        own distance from a converged model, ``reference["converged"]`` (if given).

        ``converged`` is either one number (``value``, ``noise``, ``measured``: the older
        schema, the same everywhere) or a list of ``points`` (bias entries, as a model's
        ``bias``): measured at a calibrated ``(phi, eps, length)``
        (``sqrt(term^2 + value^2 + noise^2)``), interpolated inside their calibrated
        region, elsewhere the largest ``|value| + noise`` over the points (over those
        around the point, :func:`~wetgran.target.terms.local_bound`, inside their convex
        hull next to the banding boundary), *estimated*.  The folded term is
        *estimated* unless both parts are measured at this point.

        The planner compares the candidate models on the folded term, the one the
        target is checked against.
        """
        conv = self.reference.get("converged")
        if not isinstance(conv, Mapping):
            return term
        points = conv.get("points")
        if points:
            here = None
            box = None if length is None else box_of(points, length)
            box = length if box is None else box
            if phi is not None and eps is not None and box is not None:
                here = next((e for e in points if e.at(phi, eps, box)), None)
            inter, why = None, NotInterpolated()
            if here is None and phi is not None and eps is not None:
                inter, why = self.interpolated(
                    "model", [e for e in points if box is None or close(e.length, box)],
                    phi, eps, "the reference against a converged model")
            ref_status = "estimated"
            if here is not None:
                value, noise, ref_measured = here.value, here.noise, here.measured
                how = (f"measured here, {here.seeds} seeds" if here.measured
                       else "placeholder number, not measured")
                ref_status = "measured" if here.measured else "estimated"
            elif inter is not None:
                value, noise, ref_measured = inter.value, 0.0, False
                how = inter.source
                ref_status = "interpolated"
            elif why.local is not None:
                value, noise, ref_measured = why.local.value, 0.0, False
                how = why.local.where
            else:
                worst = max(points, key=lambda e: e.bound)
                value, noise, ref_measured = worst.bound, 0.0, False
                how = (f"estimated: the largest |bias| + noise over its {len(points)} "
                       f"calibrated point(s), at phi {worst.phi:g}, eps {worst.eps:g}"
                       + (f"; {why.text}" if why.text else ""))
            extra = (f"; with the reference against a converged model, {100 * value:+.2g} "
                     f"+- {100 * noise:.2g} % ({how})")
            if inter is not None:
                extra = f"; with {how} (interpolated)"
            ref_where = (inter.where if inter is not None else
                         f"the reference against a converged model, {how}")
        else:
            value, noise = float(conv.get("value", 0.0)), abs(float(conv.get("noise", 0.0)))
            ref_measured = bool(conv.get("measured", True))
            ref_status = "measured" if ref_measured else "estimated"
            extra = (f"; with the reference against a converged model, {100 * value:+.2g} +- "
                     f"{100 * noise:.2g} % ("
                     + ("measured" if ref_measured else "estimated, not measured") + ")")
            ref_where = extra.removeprefix("; with ")
        measured = self.measured and ref_measured and term.measured
        statuses = {term.status, ref_status if self.measured else "estimated"}
        status = ("measured" if measured else "estimated" if "estimated" in statuses
                  else "interpolated")
        ref = quadrature(value, noise)
        where = term.where if term.value >= ref else ref_where
        return ErrorTerm(term.name, quadrature(term.value, value, noise), status,
                         term.source + extra, term.bias, term.noise, where=where)

    def reference_status(self, phi: float, eps: float, length: float) -> str | None:
        """The status (``measured``, ``interpolated``, ``estimated``) of the reference's
        own distance from a converged model at the point, as :meth:`with_reference`
        folds it; ``None`` where the error model has none."""
        if not isinstance(self.reference.get("converged"), Mapping):
            return None
        probe = ErrorTerm("model", 0.0, "measured", "")
        return self.with_reference(probe, phi, eps, length).status

    def _label(self, measured: bool, what: str) -> tuple[str, str]:
        if measured:
            return "measured", f"{what} (error model)"
        return "estimated", f"{what.replace('measured', 'calibrated')}; placeholder number, " \
            "not measured"

    def interpolated(self, name: str, entries: Sequence[BiasEntry], phi: float, eps: float,
                     what: str) -> tuple[ErrorTerm | None, NotInterpolated]:
        """``name`` interpolated at ``(phi, eps)`` from ``entries`` (one box, one ladder),
        or ``None`` and why not (:class:`NotInterpolated`; its text is empty when
        ``entries`` cannot be interpolated anywhere).

        Inside the calibrated region of the entries (:meth:`TermSurface.outside`) the
        term is ``exp(mean + latent)`` of :class:`~wetgran.target.interpolation.TermSurface`
        fitted to their ``sqrt(bias^2 + noise^2)``, *interpolated*; entries with a
        placeholder number, or fewer than
        :data:`~wetgran.target.interpolation.MIN_POINTS` of them, are not interpolated.
        Inside their convex hull but next to the banding boundary, where the term is
        not interpolated, the conservative bound is that of the calibrated points around
        the point (:attr:`NotInterpolated.local`).
        """
        if not self.measured or any(not e.measured for e in entries):
            return None, NotInterpolated()
        surface = TermSurface.fit([(e.phi, e.eps) for e in entries],
                                  [e.combined for e in entries])
        if surface is None:
            return None, NotInterpolated()
        region = surface.region(phi, eps)
        if region is not None:
            why = f"not interpolated: {region.why}"
            local = local_bound(name, entries, phi, eps, what, why) \
                if region.near_banding else None
            return None, NotInterpolated(why, local)
        n = len(surface.points)
        at = f"at phi {phi:g}, eps {eps:g}"
        if surface.zero:
            return ErrorTerm(name, 0.0, "interpolated",
                             f"{what} is zero at all its {n} calibrated points; zero {at}",
                             where=f"interpolated {at}: zero"), ""
        pred = surface.predict(phi, eps)
        factor = math.exp(pred.latent)
        return ErrorTerm(
            name, pred.value, "interpolated",
            f"{what} {at} from its {n} calibrated points (Gaussian process "
            f"of ln sqrt(bias^2 + noise^2) in ln(phi/(phi_rcp - phi)) and eps^(1/2)), "
            f"{100 * pred.term:.3g} % x/ {factor:.2f}, counted one standard deviation "
            f"above", where=f"interpolated {at} from the {n} calibrated points of {what}: "
                            f"{100 * pred.term:.2g} % x/ {factor:.2f}"), NotInterpolated()

    def model_term(self, model: ContactModel, phi: float, eps: float,
                   length: float) -> ErrorTerm | None:
        """The model error of ``model`` at a point, or ``None`` when it cannot be estimated.

        Measured at a calibrated point (``sqrt(bias^2 + noise^2)``); interpolated inside
        their calibrated region (:meth:`interpolated`); elsewhere the largest ``|bias| +
        noise`` over the model's points (inside their convex hull next to the banding
        boundary: over those around the point); for a model without
        points (fixed by the user) the same bound of the nearest calibrated model
        with the same exponent (distance ``|log dt| + |log C|``, another integrator
        counting as a factor e); ``None`` if no model has that exponent.
        """
        if model.bias:
            box = box_of(model.bias, length)
            box = length if box is None else box
            note = ("" if close(box, length) else
                    f" (the model term taken as independent of the box: at L {length:g} "
                    f"the entries of L {box:g})")
            for e in model.bias:
                if e.at(phi, eps, box):
                    status, src = self._label(e.measured, f"model {model.name} measured at "
                                              f"phi {phi:g}, eps {eps:g}, L {box:g}, "
                                              f"{e.seeds} seeds{note}")
                    return ErrorTerm("model", e.combined, status, src, e.value, e.noise)
            here = [e for e in model.bias if close(e.length, box)]
            term, why = self.interpolated("model", here, phi, eps, f"model {model.name}")
            if term is not None:
                return term
            return why.local or bound_term("model", model.bias,
                                           f"largest |bias| + noise of model {model.name} "
                                           f"over its {len(model.bias)} calibrated point(s)",
                                           why.text)
        near = [m for m in self.models
                if m.bias and m.stable and close(m.exponent, model.exponent)]
        if not near:
            return None

        def distance(m: ContactModel) -> float:
            return (abs(math.log(m.dt / model.dt)) + abs(math.log(m.C / model.C))
                    + (m.integrator != model.integrator) + abs(m.dt_rate - model.dt_rate))

        nearest = min(near, key=distance)
        return bound_term("model", nearest.bias,
                          f"{model.describe()} is not calibrated; largest |bias| + noise of "
                          f"the nearest calibrated model {nearest.name} "
                          f"({nearest.describe()})")

    def finite_size_entries(self, length: float) -> list[BiasEntry]:
        """The finite-size entries of box ``length``, one per point: the first at each
        ``(phi, eps)`` (the reference's, where several models were measured there), as
        the planner uses them."""
        out: list[BiasEntry] = []
        for e in self.finite_size:
            if close(e.length, length) and not any(close(e.phi, o.phi) and close(e.eps, o.eps)
                                                   for o in out):
                out.append(e)
        return out

    def finite_size_term(self, phi: float, eps: float, length: float) -> ErrorTerm | None:
        """The finite-size error of box ``length`` at a point, or ``None`` if unknown.

        Measured at a calibrated ``(phi, eps, length)``; at a calibrated length,
        interpolated inside the calibrated region of its points (:meth:`interpolated`),
        else the largest ``|bias| + noise`` over its points (inside their convex hull next
        to the banding boundary: over those around the point); else that of the nearest
        calibrated length below ``length``; ``None`` below every calibrated length.
        """
        below = [e for e in self.finite_size if e.length <= length * (1 + 1e-9)]
        if not below:
            return None
        for e in below:
            if e.at(phi, eps, length):
                status, src = self._label(e.measured, f"L {length:g} against L {e.against:g} "
                                          f"measured at phi {phi:g}, eps {eps:g}")
                return ErrorTerm("finite_size", e.combined, status, src, e.value, e.noise)
        nearest = max(e.length for e in below)
        group = self.finite_size_entries(nearest)
        why = NotInterpolated()
        if close(nearest, length):
            term, why = self.interpolated("finite_size", group, phi, eps,
                                          f"the finite-size bias of L {length:g}")
            if term is not None:
                return term
        rule = ("at this length" if close(nearest, length)
                else f"at the nearest calibrated length below, L {nearest:g}")
        return why.local or bound_term("finite_size", group, f"largest |bias| + noise over "
                                       f"the {len(group)} calibrated point(s) {rule}",
                                       why.text)

    def protocol_term(self, strain: float, transient: float, phi: float, eps: float,
                      length: float, adaptive: bool = False) -> ErrorTerm:
        """The protocol (ladder) error of rungs of ``strain`` after ``transient`` at a point.

        Zero on the reference ladder (:attr:`reference_ladder`, by definition: the model
        biases are measured on it); measured where ``ladder_bias`` has an entry of this
        ladder at the point (``sqrt(bias^2 + noise^2)``); interpolated inside the
        calibrated region of the ladder's points (:meth:`interpolated`); elsewhere the
        largest ``|bias| + noise`` over them (inside their convex hull next to the banding
        boundary: over those around the point); a ladder without any
        entry takes the term of the calibrated ladder (the reference included) of the
        nearest strain (``|ln strain ratio|``; on a tie the shorter strain, then the
        nearer transient).  ``adaptive`` rungs (at least ``strain``, extended while
        their block error is high) take the term of the fixed ladder at ``strain``,
        *estimated* (they are not calibrated as such).
        """
        ref = self.reference_ladder
        if adaptive:
            fixed = self.protocol_term(strain, transient, phi, eps, length)
            return replace(fixed, status="estimated",
                           source=f"estimated: adaptive rungs of at least strain {strain:g}: "
                                  "the term of the fixed ladder ("
                                  f"{fixed.source.removeprefix('estimated: ')})")
        if close(strain, ref[0]) and close(transient, ref[1]):
            return ErrorTerm("protocol", 0.0, "measured",
                             f"the reference ladder (strain {strain:g} per rate, transient "
                             f"{transient:g}): zero by definition, the error model's biases "
                             "are measured on it", 0.0, 0.0)
        mine = [e for e in self.ladder_bias if e.on_ladder(strain, transient)]
        for e in mine:
            if e.at(phi, eps, length):
                status, src = self._label(e.measured, f"ladder strain {strain:g}, transient "
                                          f"{transient:g} against strain {ref[0]:g}, "
                                          f"transient {ref[1]:g} measured at phi {phi:g}, "
                                          f"eps {eps:g}, L {length:g}, {e.seeds} seeds")
                return ErrorTerm("protocol", e.combined, status, src, e.value, e.noise)
        what = f"ladder strain {strain:g}, transient {transient:g}"
        if mine:
            here = [e for e in mine if close(e.length, length)]
            term, why = self.interpolated("protocol", here, phi, eps, f"the {what}")
            if term is not None:
                return term
            return why.local or bound_term("protocol", mine, f"largest |bias| + noise of the "
                                           f"{what} over its {len(mine)} calibrated point(s)",
                                           why.text)
        ladders = {(e.strain_per_rate, e.transient_strain) for e in self.ladder_bias} | {ref}
        s, t = min(ladders, key=lambda lt: (round(abs(math.log(lt[0] / strain)), 9), lt[0],
                                            abs(lt[1] - transient)))
        near = self.protocol_term(s, t, phi, eps, length) if (s, t) == ref else \
            bound_term("protocol", [e for e in self.ladder_bias if e.on_ladder(s, t)],
                       f"largest |bias| + noise of the ladder strain {s:g}, transient {t:g}")
        return replace(near, status="estimated",
                       source=f"estimated: the {what} is not calibrated; the term of the "
                              f"nearest calibrated strain, {s:g} (transient {t:g}): "
                              f"{near.source.removeprefix('estimated: ')}")

    def seed_scatter_measured_at(self, phi: float, eps: float, length: float) -> bool:
        """Whether the error model has a measured seed scatter at this point and box."""
        return any(close(s["phi"], phi) and close(s["eps"], eps)
                   and close(s["length"], length) and s["measured"]
                   for s in self.seed_scatter)

    def seed_scatter_at_point(self, phi: float, eps: float,
                              length: float) -> tuple[Mapping[str, float], ...]:
        """The measured seed-scatter entries at this point and box (one per strain)."""
        return tuple(s for s in self.seed_scatter
                     if close(s["phi"], phi) and close(s["eps"], eps)
                     and close(s["length"], length) and s["measured"])

    def seed_scatter_at(self, phi: float, eps: float, length: float,
                        strain: float) -> tuple[float, str]:
        """Predicted relative error of sigma_y from one seed, and how it was obtained.

        The entry at the point (of the strain per rate nearest to ``strain``) if there
        is one, else the largest over all entries;
        scaled by ``(L_entry / L)^(d/2)`` (an average over ``N ~ L^d`` grains, ``d`` the
        dimension of the :attr:`scene`: ``L_entry / L`` for disks) and by
        ``sqrt(strain_entry / strain)`` (a longer average).
        """
        exact = [s for s in self.seed_scatter
                 if close(s["phi"], phi) and close(s["eps"], eps)
                 and close(s["length"], length)]
        s = (min(exact, key=lambda s: abs(math.log(s["strain_per_rate"] / strain))) if exact
             else max(self.seed_scatter, key=lambda s: s["rel_sd"]))
        volume = (s["length"] / length) ** (self.scene.dimension / 2 - 1)  # 1 for disks
        value = (s["rel_sd"] * s["length"] / length * volume
                 * math.sqrt(s["strain_per_rate"] / strain))
        how = (("seed scatter measured at this point" if s["measured"] else
                "seed scatter calibrated at this point (placeholder number, not measured)")
               if exact else
               f"largest seed scatter of the error model (phi {s['phi']:g}, eps {s['eps']:g},"
               f" L {s['length']:g})")
        return value, f"{how}, scaled to strain {strain:g} per rate as 1/sqrt(strain)"


def box_of(entries: Sequence[BiasEntry], length: float) -> float | None:
    """The box length whose entries stand for ``length``: ``length`` itself if an entry
    is there, else the nearest calibrated length below it, else ``None``.

    The model term (a contact model against the reference, the reference against a
    converged model) is a property of the contacts, taken as independent of the box:
    a plan at L = 40 uses the model entries measured at L = 20.
    """
    below = sorted({e.length for e in entries if e.length <= length * (1 + 1e-9)})
    if not below:
        return None
    return length if close(below[-1], length) else below[-1]


def _scene(obj: Any) -> Scene:
    """The ``scene`` object of an error-model file."""
    if not isinstance(obj, Mapping):
        raise ValueError(f"scene = {obj!r} is not an object: give {{\"dimension\": 3, "
                         "\"friction\": 0.0, \"restitution\": 1.0}, or leave it out for the "
                         "paper's disks")
    return Scene.from_json(obj)


def load_error_model(path: str | Path | None = None, scene: Scene | None = None
                     ) -> ErrorModel:
    """Read the error model ``path``; without one, the error model shipped for ``scene``
    (default the paper's): :func:`wetgran.target.shipped.shipped_error_model`.

    A given ``path`` is read whatever its scene (the planner checks it against the scene
    of the runs: :meth:`ErrorModel.require_scene`).

    Raises
    ------
    ValueError
        If the file cannot be read or is not a valid error model, or no ``path`` is given
        and wetgran ships no error model of ``scene`` (:func:`~wetgran.target.shipped.not_shipped`).
    """
    if path is None:
        scene = PAPER_SCENE if scene is None else scene
        file = shipped_error_model(scene)
        if not file.is_file():
            raise ValueError(not_shipped(scene))
        text, name = file.read_text(), shipped_name(scene)
    else:
        try:
            text, name = Path(path).read_text(), str(path)
        except OSError as exc:
            raise ValueError(f"cannot read the error model '{path}': {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"error model '{name}' is not valid JSON: {exc}") from None
    return ErrorModel.from_dict(data, path=name)
