"""Target-precision mode: measure sigma_y to a requested relative error at least cost.

Three parts, all driven by the measured error model of the speed-against-accuracy
study (:class:`ErrorModel`, package data ``wetgran/data/error_model.json``):

* :func:`plan` chooses everything the user did not fix (contact model: integrator,
  ``dt``, ``C``, ``n``; box length; the rate ladder; the seeds) and predicts the
  error split and the cost;
* :func:`measure_to_target` (one point) and :func:`sweep_to_target` (several points
  in lockstep rounds, sharing one call of the worker pool per round) run the plan
  adaptively, round after round, until the total error is below the target;
* the record of every measurement, ``targets/<point key>`` in the results file and
  :meth:`TargetResult.to_json`, says which error terms were measured and which
  were estimated.

The error budget
----------------
The total relative error of sigma_y is the quadrature sum of five terms
(each relative to sigma_y):

``total = statistics (+) extrapolation (+) model (+) finite size (+) protocol``

* **model**: the bias of the contact model (integrator, dt, C, n) against the
  error model's reference, combined with the noise of that bias,
  ``sqrt(bias^2 + noise^2)``, where it was measured at this point; elsewhere it
  is *estimated* as the largest ``|bias| + noise`` over the model's calibrated
  points (:meth:`ErrorModel.model_term`); the reference's own distance from a
  converged model (``reference.converged``) is added in quadrature
  (:meth:`ErrorModel.with_reference`);
* **finite size**: the bias of box length L against a larger box, the same rule
  (:meth:`ErrorModel.finite_size_term`); at a length without an entry, the
  nearest calibrated length below it (the finite-size bias shrinks with L);
* **protocol**: the bias of the ladder (strain per rate, transient) against the
  reference ladder on which the model biases are measured (the quick preset's),
  the same rule (:meth:`ErrorModel.protocol_term`): zero on the reference ladder; at
  a ladder without any entry, the term of the nearest calibrated strain;
* **statistics**: the bootstrap error over seeds that :func:`wetgran.measure.aggregate`
  reports (never below the fit's own error), predicted before the run from the
  error model's seed scatter as ``rel_sd / sqrt(seeds)``;
* **extrapolation**: ``|sigma_y(all rates) - sigma_y(without the lowest rate)| / sigma_y``,
  the change of the offsets when the slowest rung is dropped (as long as the
  slowest rung still moves the result, the ladder has not reached its plateau),
  with the noise of that change in quadrature (:func:`extrapolation_change`).

The planner chooses the cheapest model whose model term is at most
:data:`MODEL_SHARE` of the target, and a box whose finite-size term is at most
:data:`FINITE_SIZE_SHARE` of it.  What is left, ``R = sqrt(target^2 - model^2 -
finite^2 - protocol^2)``, is split equally between statistics and extrapolation
(``R / sqrt(2)`` each).  A ladder whose protocol term is above :data:`PROTOCOL_SHARE`
of the target is not chosen (the reference ladder is the fallback).

The adaptive rounds
-------------------
Every round is a pure function of what is stored (run ids are stable, LAMMPS is
deterministic, the bootstrap has a fixed seed, and the budget counts the stored
runs' ``cpu_time``), so rerunning the same command after a kill replays the
finished rounds from the file and continues where the measurement stopped.
After each round the measurement is aggregated and

1. a failed (unstable) run stops it: no sigma_y, the run guard's flag;
2. a total error at or below the target stops it: ``target_met``;
3. if a component has no plateau, or the extrapolation term is above its share and
   its change is larger than its noise (:func:`extrapolation_action`; a change within
   its noise asks for seeds, as in 4), every seed is extended by the next lower rate
   (``ratio`` times the lowest; :func:`wetgran.measure.extend_runs`) and seeds added
   later run the longer
   ladder; once the next rate would be below the ``floor``, the measurement stops
   with ``target_not_met: ...`` (more seeds would only buy a better estimate of an
   error that is already too large);
4. if the statistical term is above its share, seeds are added: the number
   predicted from ``error ~ 1/sqrt(seeds)``, at most twice the seeds so far;
5. before a round runs, its cost is predicted (the error model's CPU time per
   atom-step, scaled by the ratio of measured to predicted CPU time of the
   stored runs); a round that would take the CPU time used beyond
   ``max_cpu_hours`` is not started: ``target_not_met: budget ...``.
"""

from __future__ import annotations

import importlib.resources
import json
import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .flags import SHEAR_BANDING, is_no_plateau, is_target_not_met, target_not_met
from .measure import Measurement, StatePoint, aggregate, json_safe, run_all
from .params import (
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    SystemParams,
    n_particles,
    preset,
)
from .reduce.offsets import MIN_POINTS, fit_offset
from .reduce.stress import COMPONENTS, yield_stress
from .storage import ResultsFile
from .versions import versions

__all__ = [
    "ERROR_MODEL_FORMAT",
    "ContactModel",
    "ErrorModel",
    "ErrorTerm",
    "LadderOption",
    "LadderRule",
    "Plan",
    "Round",
    "TargetResult",
    "load_error_model",
    "measure_to_target",
    "plan",
    "quadrature",
    "sweep_to_target",
]

ERROR_MODEL_FORMAT = "wetgran-error-model"
ERROR_MODEL_VERSION = 1
MODEL_SHARE = 0.5
"""The model term may take at most this fraction of the target."""
FINITE_SIZE_SHARE = 0.5
"""The finite-size term may take at most this fraction of the target."""
PROTOCOL_SHARE = 0.5
"""The protocol (ladder) term may take at most this fraction of the target."""
MIN_SEEDS = 3
"""Fewest seeds of a target measurement: a bootstrap over seeds needs at least 3."""
MIN_RATES = 3
"""Fewest rates: the extrapolation term drops the lowest and still needs a fit of 2."""
COST_TIE = 0.01
"""Ladder options whose predicted costs differ by less than this fraction cost the same
(the smaller predicted statistical error then decides, then the fixed strain)."""
MAX_ROUNDS = 16
"""Safety stop of the adaptive loop (each round doubles the seeds or adds a rate)."""
RATE_TOLERANCE = 0.05
"""A ladder rate within this fraction of ``initial_lowest`` or ``floor`` counts as reaching it
(rates are rounded to 3 significant digits)."""
TARGET_FIXABLE = ("integrator", "dt", "C", "exponent", "dt_rate", "dt_exponent", "skin",
                  "length", "seeds", "first_seed", "rates", "strain_per_rate",
                  "transient_strain", "sample_every", "preset")
"""Settings a user may fix in target mode (``fixed`` of :func:`plan`)."""
TERMS = ("statistics", "extrapolation", "model", "finite_size", "protocol")
"""The error terms, in the order they are reported."""
PRECISION_TERMS = ("statistics", "extrapolation")
"""The terms of the measurement's precision (for its box and contact model)."""
SYSTEMATIC_TERMS = ("model", "finite_size", "protocol")
"""The systematic terms (contact model, box and ladder against the reference)."""
SYSTEMATICS = ("count", "report")
"""How the systematic terms enter: ``count`` (in the target) or ``report`` (beside it)."""


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def quadrature(*terms: float) -> float:
    """Independent relative errors added in quadrature: ``sqrt(sum(t**2))``."""
    return math.sqrt(sum(t * t for t in terms))


def _round3(x: float) -> float:
    """Round to 3 significant digits (stable rates, hence stable run ids)."""
    return float(f"{x:.3g}")


# ------------------------------------------------------------------ error model


@dataclass(frozen=True)
class ErrorTerm:
    """One relative error term of sigma_y and where its number comes from.

    Attributes
    ----------
    name : str
        One of :data:`TERMS`.
    value : float
        The relative error (fraction of sigma_y) counted in the total.
    bias, noise : float
        The measured (or estimated) bias and the noise of that number (NaN for
        statistics and extrapolation).
    status : str
        ``"measured"`` (at this point; for statistics and extrapolation: by this
        measurement), ``"estimated"`` (from other points or models; rule in
        ``source``), or ``"predicted"`` (a planner's prediction before any run).
    source : str
        Where the number comes from, or the rule that estimated it.
    """

    name: str
    value: float
    status: str
    source: str
    bias: float = math.nan
    noise: float = math.nan

    @property
    def measured(self) -> bool:
        """Whether the number was measured (not estimated or predicted)."""
        return self.status == "measured"

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible form (NaN as ``None``)."""
        out: dict[str, Any] = {"value": self.value, "status": self.status,
                               "measured": self.measured, "source": self.source}
        if math.isfinite(self.bias):
            out.update(bias=self.bias, noise=self.noise)
        return out


@dataclass(frozen=True)
class BiasEntry:
    """A bias measured at one state point (relative, fraction of sigma_y)."""

    phi: float
    eps: float
    length: float
    value: float
    noise: float
    seeds: int = 0
    against: float = math.nan
    measured: bool = True
    strain_per_rate: float = math.nan
    transient_strain: float = math.nan

    def at(self, phi: float, eps: float, length: float) -> bool:
        """Whether the entry was measured at ``(phi, eps, length)``."""
        return _close(self.phi, phi) and _close(self.eps, eps) and _close(self.length, length)

    def on_ladder(self, strain: float, transient: float) -> bool:
        """Whether the entry (of ``ladder_bias``) was measured on this strain per rate and
        transient."""
        return _close(self.strain_per_rate, strain) and _close(self.transient_strain, transient)

    @property
    def combined(self) -> float:
        """``sqrt(value^2 + noise^2)``: the bias together with the noise of its measurement."""
        return quadrature(self.value, self.noise)

    @property
    def bound(self) -> float:
        """``|value| + noise``: the conservative estimate used away from this point."""
        return abs(self.value) + self.noise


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
                same = mine == theirs if isinstance(mine, str) else _close(mine, float(theirs))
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

    def model_params(self) -> ModelParams:
        """The :class:`ModelParams` of this model (``eps`` is set per point)."""
        return ModelParams(C=self.C, exponent=self.exponent)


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
        return cls(source=str(data.get("source", "")), reference=reference, models=models,
                   finite_size=finite, seed_scatter=scatter, ladder=ladder, measured=top,
                   path=path, ladder_bias=ladder_bias)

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
        """The box length the planner chooses when the user does not (reference, else 20)."""
        return float(self.reference.get("length", 20.0))

    def with_reference(self, term: ErrorTerm, phi: float | None = None,
                       eps: float | None = None, length: float | None = None) -> ErrorTerm:
        """``term`` (a model's error against the reference) folded with the reference's
        own distance from a converged model, ``reference["converged"]`` (if given).

        ``converged`` is either one number (``value``, ``noise``, ``measured``: the older
        schema, the same everywhere) or a list of ``points`` (bias entries, as a model's
        ``bias``): measured at a calibrated ``(phi, eps, length)``
        (``sqrt(term^2 + value^2 + noise^2)``), elsewhere the largest ``|value| + noise``
        over the points, *estimated*.  The folded term is *estimated* unless both parts
        are measured at this point.

        The reference's term is the same for every candidate model, so the planner
        chooses the model on ``term`` alone and reports the folded one.
        """
        conv = self.reference.get("converged")
        if not isinstance(conv, Mapping):
            return term
        points = conv.get("points")
        if points:
            here = None
            if phi is not None and eps is not None and length is not None:
                here = next((e for e in points if e.at(phi, eps, length)), None)
            if here is not None:
                value, noise, ref_measured = here.value, here.noise, here.measured
                how = (f"measured here, {here.seeds} seeds" if here.measured
                       else "placeholder number, not measured")
            else:
                worst = max(points, key=lambda e: e.bound)
                value, noise, ref_measured = worst.bound, 0.0, False
                how = (f"estimated: the largest |bias| + noise over its {len(points)} "
                       f"calibrated point(s), at phi {worst.phi:g}, eps {worst.eps:g}")
            extra = (f"; with the reference against a converged model, {100 * value:+.2g} "
                     f"+- {100 * noise:.2g} % ({how})")
        else:
            value, noise = float(conv.get("value", 0.0)), abs(float(conv.get("noise", 0.0)))
            ref_measured = bool(conv.get("measured", True))
            extra = (f"; with the reference against a converged model, {100 * value:+.2g} +- "
                     f"{100 * noise:.2g} % ("
                     + ("measured" if ref_measured else "estimated, not measured") + ")")
        measured = self.measured and ref_measured and term.measured
        return ErrorTerm(term.name, quadrature(term.value, value, noise),
                         "measured" if measured else "estimated", term.source + extra,
                         term.bias, term.noise)

    def _label(self, measured: bool, what: str) -> tuple[str, str]:
        if measured:
            return "measured", f"{what} (error model)"
        return "estimated", f"{what.replace('measured', 'calibrated')}; placeholder number, " \
            "not measured"

    def model_term(self, model: ContactModel, phi: float, eps: float,
                   length: float) -> ErrorTerm | None:
        """The model error of ``model`` at a point, or ``None`` when it cannot be estimated.

        Measured at a calibrated point (``sqrt(bias^2 + noise^2)``); elsewhere the
        largest ``|bias| + noise`` over the model's points; for a model without
        points (fixed by the user) the same bound of the nearest calibrated model
        with the same exponent (distance ``|log dt| + |log C|``, another integrator
        counting as a factor e); ``None`` if no model has that exponent.
        """
        if model.bias:
            for e in model.bias:
                if e.at(phi, eps, length):
                    status, src = self._label(e.measured, f"model {model.name} measured at "
                                              f"phi {phi:g}, eps {eps:g}, L {length:g}, "
                                              f"{e.seeds} seeds")
                    return ErrorTerm("model", e.combined, status, src, e.value, e.noise)
            return _bound_term("model", model.bias,
                               f"largest |bias| + noise of model {model.name} over its "
                               f"{len(model.bias)} calibrated point(s)")
        near = [m for m in self.models
                if m.bias and m.stable and _close(m.exponent, model.exponent)]
        if not near:
            return None

        def distance(m: ContactModel) -> float:
            return (abs(math.log(m.dt / model.dt)) + abs(math.log(m.C / model.C))
                    + (m.integrator != model.integrator) + abs(m.dt_rate - model.dt_rate))

        nearest = min(near, key=distance)
        return _bound_term("model", nearest.bias,
                           f"{model.describe()} is not calibrated; largest |bias| + noise of "
                           f"the nearest calibrated model {nearest.name} "
                           f"({nearest.describe()})")

    def finite_size_term(self, phi: float, eps: float, length: float) -> ErrorTerm | None:
        """The finite-size error of box ``length`` at a point, or ``None`` if unknown.

        Measured at a calibrated ``(phi, eps, length)``; at a calibrated length, the
        largest ``|bias| + noise`` over its points; else that of the nearest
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
        group = [e for e in below if _close(e.length, nearest)]
        rule = ("at this length" if _close(nearest, length)
                else f"at the nearest calibrated length below, L {nearest:g}")
        return _bound_term("finite_size", group, f"largest |bias| + noise over the "
                           f"{len(group)} calibrated point(s) {rule}")

    def protocol_term(self, strain: float, transient: float, phi: float, eps: float,
                      length: float, adaptive: bool = False) -> ErrorTerm:
        """The protocol (ladder) error of rungs of ``strain`` after ``transient`` at a point.

        Zero on the reference ladder (:attr:`reference_ladder`, by definition: the model
        biases are measured on it); measured where ``ladder_bias`` has an entry of this
        ladder at the point (``sqrt(bias^2 + noise^2)``); elsewhere the largest
        ``|bias| + noise`` over the ladder's calibrated points; a ladder without any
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
        if _close(strain, ref[0]) and _close(transient, ref[1]):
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
            return _bound_term("protocol", mine, f"largest |bias| + noise of the {what} over "
                               f"its {len(mine)} calibrated point(s)")
        ladders = {(e.strain_per_rate, e.transient_strain) for e in self.ladder_bias} | {ref}
        s, t = min(ladders, key=lambda lt: (round(abs(math.log(lt[0] / strain)), 9), lt[0],
                                            abs(lt[1] - transient)))
        near = self.protocol_term(s, t, phi, eps, length) if (s, t) == ref else \
            _bound_term("protocol", [e for e in self.ladder_bias if e.on_ladder(s, t)],
                        f"largest |bias| + noise of the ladder strain {s:g}, transient {t:g}")
        return replace(near, status="estimated",
                       source=f"estimated: the {what} is not calibrated; the term of the "
                              f"nearest calibrated strain, {s:g} (transient {t:g}): "
                              f"{near.source.removeprefix('estimated: ')}")

    def seed_scatter_measured_at(self, phi: float, eps: float, length: float) -> bool:
        """Whether the error model has a measured seed scatter at this point and box."""
        return any(_close(s["phi"], phi) and _close(s["eps"], eps)
                   and _close(s["length"], length) and s["measured"]
                   for s in self.seed_scatter)

    def seed_scatter_at_point(self, phi: float, eps: float,
                              length: float) -> tuple[Mapping[str, float], ...]:
        """The measured seed-scatter entries at this point and box (one per strain)."""
        return tuple(s for s in self.seed_scatter
                     if _close(s["phi"], phi) and _close(s["eps"], eps)
                     and _close(s["length"], length) and s["measured"])

    def seed_scatter_at(self, phi: float, eps: float, length: float,
                        strain: float) -> tuple[float, str]:
        """Predicted relative error of sigma_y from one seed, and how it was obtained.

        The entry at the point (of the strain per rate nearest to ``strain``) if there
        is one, else the largest over all entries;
        scaled by ``L_entry / L`` (an average over ``N ~ L^2`` disks) and by
        ``sqrt(strain_entry / strain)`` (a longer average).
        """
        exact = [s for s in self.seed_scatter
                 if _close(s["phi"], phi) and _close(s["eps"], eps)
                 and _close(s["length"], length)]
        s = (min(exact, key=lambda s: abs(math.log(s["strain_per_rate"] / strain))) if exact
             else max(self.seed_scatter, key=lambda s: s["rel_sd"]))
        value = (s["rel_sd"] * s["length"] / length
                 * math.sqrt(s["strain_per_rate"] / strain))
        how = (("seed scatter measured at this point" if s["measured"] else
                "seed scatter calibrated at this point (placeholder number, not measured)")
               if exact else
               f"largest seed scatter of the error model (phi {s['phi']:g}, eps {s['eps']:g},"
               f" L {s['length']:g})")
        return value, f"{how}, scaled to strain {strain:g} per rate as 1/sqrt(strain)"


def _bound_term(name: str, entries: Sequence[BiasEntry], rule: str) -> ErrorTerm:
    """The *estimated* term ``max(|bias| + noise)`` over ``entries``, with its rule."""
    worst = max(entries, key=lambda e: e.bound)
    against = f", against L {worst.against:g}" if math.isfinite(worst.against) else ""
    placeholder = "" if worst.measured else " (placeholder number, not measured)"
    return ErrorTerm(name, worst.bound, "estimated",
                     f"estimated: {rule} (largest at phi {worst.phi:g}, eps {worst.eps:g}, "
                     f"L {worst.length:g}{against}){placeholder}", worst.value, worst.noise)


def load_error_model(path: str | Path | None = None) -> ErrorModel:
    """Read the error model (default: the one shipped in the package).

    Raises
    ------
    ValueError
        If the file cannot be read or is not a valid error model.
    """
    if path is None:
        resource = importlib.resources.files("wetgran") / "data" / "error_model.json"
        text, name = resource.read_text(), "wetgran/data/error_model.json"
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


# ---------------------------------------------------------------------- planner


def _check_target(target: float) -> float:
    if isinstance(target, bool) or not isinstance(target, int | float) \
            or not math.isfinite(target) or not 0 < target < 1:
        raise ValueError(f"target_error = {target!r} is outside (0, 1): the target is the "
                         "relative error of sigma_y (0.05 for +-5 %); choose e.g. "
                         "--target-error 0.05")
    return float(target)


def _check_systematics(systematics: str, min_seeds: int | None,
                       fixed: Mapping[str, Any]) -> None:
    """Refuse an unknown ``systematics``, ``min_seeds`` below 3 or together with ``seeds``."""
    if systematics not in SYSTEMATICS:
        raise ValueError(f"systematics = {systematics!r} is not one of {', '.join(SYSTEMATICS)}: "
                         "'count' puts the model and finite-size errors into the target, "
                         "'report' only reports them; choose --systematics count or report")
    if min_seeds is None:
        return
    if isinstance(min_seeds, bool) or not isinstance(min_seeds, int) or min_seeds < MIN_SEEDS:
        raise ValueError(f"min_seeds = {min_seeds!r} is below {MIN_SEEDS}: the target mode "
                         f"needs a bootstrap error over at least {MIN_SEEDS} seeds; choose "
                         f"--min-seeds {MIN_SEEDS} or more")
    if "seeds" in fixed:
        raise ValueError(f"min_seeds = {min_seeds} and seeds = {fixed['seeds']} are both given: "
                         "--seeds fixes the number of seeds (never increased), --min-seeds is "
                         "the least of the first round (more may be added); give only one")


def _check_budget(hours: float | None) -> float | None:
    if hours is None:
        return None
    if isinstance(hours, bool) or not isinstance(hours, int | float) \
            or not math.isfinite(hours) or hours <= 0:
        raise ValueError(f"max_cpu_hours = {hours!r} is outside (0, inf): the CPU budget must "
                         "be positive; choose e.g. --max-cpu-hours 2 (or leave it out: no limit)")
    return float(hours)


@dataclass(frozen=True)
class Plan:
    """Settings chosen for a target measurement, the predicted error split and the cost.

    Attributes
    ----------
    phi, eps, target
        The point and the target (relative error of sigma_y).
    contact : ContactModel
        The chosen (or fixed) contact model.
    length : float
    ladder : LadderParams
        The initial ladder of every seed.
    rule : LadderRule
        How the ladder is extended.
    seeds : tuple of int
        The initial seeds.
    seed_cap : int or None
        Most seeds the budget allows (``None``: no budget).
    fixed : tuple of str
        The settings the user fixed (keys of :data:`TARGET_FIXABLE`).
    terms : dict of str to ErrorTerm
        Predicted terms (:data:`TERMS`).
    shares : dict of str to float
        Largest value each term may take.
    extend_rates, add_seeds : bool
        Whether the controller may add rates (ladder not fixed) and seeds (not fixed).
    cpu_seconds : float
        Predicted CPU seconds of the first round.
    cpu_seconds_per_seed, cpu_seconds_per_seed_max : float
        One seed's initial ladder at ``strain_min`` per rung, and at ``strain_max``.
    jobs : int
    max_cpu_hours : float or None
    integration : IntegrationParams
    model : ModelParams
    error_model_path : str
    systematics : str
        ``"count"``: the target bounds all five terms; ``"report"``: it bounds
        statistics (+) extrapolation only, the model and finite-size terms are
        reported beside it (:data:`SYSTEMATICS`).
    min_seeds : int or None
        The least number of seeds of the first round (``None``: the planner's 3).
    fixed_values : dict
        The values of the fixed settings, as given.
    ladder_options : tuple of dict
        The strains per rung the planner compared (:class:`LadderOption`): adaptive
        rungs from ``strain_min`` and each fixed strain whose seed scatter is measured at
        the point, with their seeds, predicted statistics and cost; ``chosen`` marks the
        one taken.
    """

    phi: float
    eps: float
    target: float
    contact: ContactModel
    length: float
    ladder: LadderParams
    rule: LadderRule
    seeds: tuple[int, ...]
    seed_cap: int | None
    fixed: tuple[str, ...]
    terms: Mapping[str, ErrorTerm]
    shares: Mapping[str, float]
    extend_rates: bool
    add_seeds: bool
    cpu_seconds: float
    cpu_seconds_per_seed: float
    cpu_seconds_per_seed_max: float
    jobs: int
    max_cpu_hours: float | None
    integration: IntegrationParams
    model: ModelParams
    error_model_path: str = ""
    systematics: str = "count"
    min_seeds: int | None = None
    fixed_values: Mapping[str, Any] = field(default_factory=dict)
    ladder_options: tuple[Mapping[str, Any], ...] = ()

    @property
    def point(self) -> StatePoint:
        """The state point with the chosen box length."""
        return StatePoint(self.phi, self.eps, self.length)

    @property
    def counted(self) -> tuple[str, ...]:
        """The terms counted toward the target (all five with ``count``, statistics and
        extrapolation with ``report``)."""
        return TERMS if self.systematics == "count" else PRECISION_TERMS

    @property
    def n_particles(self) -> int:
        """Disks in the box."""
        return n_particles(self.phi, self.length, self.model.size_ratio,
                           self.model.mean_diameter)

    @property
    def predicted_total(self) -> float:
        """Quadrature sum of all five predicted terms."""
        return quadrature(*(self.terms[t].value for t in TERMS))

    @property
    def predicted_counted(self) -> float:
        """Quadrature sum of the predicted terms counted toward the target."""
        return quadrature(*(self.terms[t].value for t in self.counted))

    @property
    def predicted_systematic(self) -> float:
        """Quadrature sum of the predicted model, finite-size and protocol terms."""
        return quadrature(*(self.terms[t].value for t in SYSTEMATIC_TERMS))

    @property
    def wall_seconds(self) -> float:
        """Predicted wall time of the first round at :attr:`jobs` parallel runs."""
        return math.ceil(len(self.seeds) / self.jobs) * self.cpu_seconds_per_seed

    def run_params(self, seed: int, ladder: LadderParams | None = None) -> RunParams:
        """The run of ``seed`` on ``ladder`` (default the initial one)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # low phi is flagged per measurement
            return RunParams(model=replace(self.model, eps=self.eps),
                             system=SystemParams(phi=self.phi, length=self.length, seed=seed),
                             integration=self.integration, ladder=ladder or self.ladder)

    def seed_cost(self, ladder: LadderParams, strain: str = "min") -> float:
        """Predicted CPU seconds of one seed running all of ``ladder``."""
        return sum(self.rung_cost(ladder, r, strain) for r in ladder.rates)

    def rung_cost(self, ladder: LadderParams, rate: float, strain: str = "min") -> float:
        """Predicted CPU seconds of one rung: ``cpu_per_atom_step x N x steps``.

        ``strain="max"`` prices the rung extended to the largest strain it may run.
        """
        dt = self.integration.dt_at(rate)
        steps = ladder.max_steps_at(rate, dt) if strain == "max" else ladder.steps_at(rate, dt)
        return self.contact.cpu_per_atom_step * self.n_particles * steps

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible record: settings, what was fixed, predicted split and cost."""
        lad = self.ladder
        return json_safe({
            "target": self.target,
            "settings": {
                "contact_model": self.contact.name, "integrator": self.integration.integrator,
                "dt": self.integration.dt, "dt_rate": self.integration.dt_rate,
                "C": self.model.C, "exponent": self.model.exponent, "length": self.length,
                "n_particles": self.n_particles, "rates": list(lad.rates),
                "strain_per_rate": list(lad.strain_per_rate),
                "transient_strain": lad.transient_strain, "sample_every": lad.sample_every,
                "block_error": lad.block_error,
                "strain_chunk": lad.strain_chunk,
                "max_strain_per_rate": lad.max_strain_per_rate,
                "floor": self.rule.floor, "ratio": self.rule.ratio,
                "seeds": list(self.seeds), "seed_cap": self.seed_cap,
                "min_seeds": self.min_seeds,
                "extend_rates": self.extend_rates, "add_seeds": self.add_seeds,
            },
            "systematics": self.systematics,
            "counted": list(self.counted),
            "fixed": list(self.fixed),
            "fixed_values": dict(self.fixed_values),
            "shares": dict(self.shares),
            "predicted": {**{t: self.terms[t].to_dict() for t in TERMS},
                          **_totals(self.predicted_counted, self.predicted_systematic,
                                    self.predicted_total)},
            "cost": {"cpu_seconds": self.cpu_seconds, "cpu_hours": self.cpu_seconds / 3600,
                     "cpu_seconds_per_seed": self.cpu_seconds_per_seed,
                     "cpu_seconds_per_seed_max": self.cpu_seconds_per_seed_max,
                     "wall_seconds": self.wall_seconds, "jobs": self.jobs,
                     "max_cpu_hours": self.max_cpu_hours,
                     "budget_shortfall": self.budget_shortfall()},
            "ladder_options": [dict(o) for o in self.ladder_options],
            "error_model": self.error_model_path,
        })

    def describe(self) -> str:
        """The text printed by ``--dry-run``."""
        lad = self.ladder
        fixed = set(self.fixed)

        def mark(*keys: str) -> str:
            return " (fixed)" if fixed & set(keys) else ""

        block = lad.block_error
        strain = (f"{lad.strain_per_rate[0]:g} per rate" if block == 0 else
                  f"{lad.strain_per_rate[0]:g} per rate, extended in chunks of "
                  f"{lad.strain_chunk:g} up to {lad.max_strain_per_rate:g} while the block "
                  f"error is above {100 * block:.2g} %")
        lines = [
            f"target: sigma_y to +-{100 * self.target:.3g} % at phi {self.phi:g}, "
            f"eps {self.eps:g}",
            f"  contact model: {self.contact.describe()}"
            f"{mark('integrator', 'dt', 'C', 'exponent', 'dt_rate')}",
            f"  box: L {self.length:g} (N = {self.n_particles}){mark('length')}",
            f"  ladder: {len(lad.rates)} rates {lad.rates[0]:g} -> {lad.rates[-1]:g}"
            f"{mark('rates', 'preset')}; "
            + (f"extended by x{self.rule.ratio:g} down to {self.rule.floor:g} while "
               "the slowest rate moves sigma_y" if self.extend_rates else "not extended"),
            f"  strain: {strain}{mark('strain_per_rate', 'preset')}, transient "
            f"{lad.transient_strain:g}{mark('transient_strain', 'preset')}",
            f"  seeds: {len(self.seeds)} to start{mark('seeds')}"
            + (f", added while the statistics are above their share (at most "
               f"{self.seed_cap} within the budget)" if self.add_seeds and self.seed_cap
               else ", added while the statistics are above their share" if self.add_seeds
               else ""),
        ]
        if len(self.ladder_options) > 1:
            lines.append("  strain per rung, by predicted cost: " + "; ".join(
                f"{'adaptive from ' if o['adaptive'] else 'fixed '}{o['strain_per_rate']:g}: "
                f"{o['seeds']} seeds, statistics {100 * o['statistics']:.3g} %, protocol "
                f"{100 * o['protocol']:.3g} % ({o['protocol_status']}), "
                f"{o['cpu_seconds']:.3g} CPU-s" + (" (chosen)" if o["chosen"] else "")
                for o in self.ladder_options))
        lines.append("predicted error split (relative; share allowed):")
        for t in TERMS:
            term = self.terms[t]
            allowed = (f"(<= {100 * self.shares[t]:.2f} %)" if t in self.counted
                       else "(reported, not counted)")
            lines.append(f"  {t:<14s} {100 * term.value:6.2f} %  {allowed}  "
                         f"{term.status}: {term.source}")
        if self.systematics == "report":
            lines += [f"  {'precision':<14s} {100 * self.predicted_counted:6.2f} %  (target "
                      f"{100 * self.target:.3g} %: statistics (+) extrapolation; "
                      "--systematics report)",
                      f"  {'systematic':<14s} {100 * self.predicted_systematic:6.2f} %  "
                      "(model (+) finite size (+) protocol, reported beside the target)",
                      f"  {'total':<14s} {100 * self.predicted_total:6.2f} %  (all five)"]
        else:
            lines.append(f"  {'total':<14s} {100 * self.predicted_total:6.2f} %  "
                         f"(target {100 * self.target:.3g} %: all five; --systematics count)")
        budget = ("no limit" if self.max_cpu_hours is None
                  else f"limit {self.max_cpu_hours:g} CPU-h")
        most = self.cpu_seconds_per_seed_max / self.cpu_seconds_per_seed
        spread = (f" to {most * self.cpu_seconds / 3600:.3g}" if most > 1 + 1e-9 else "")
        wall = (f" to {_duration(most * self.wall_seconds)}" if spread else "")
        lines.append(
            f"cost of the first round: {self.cpu_seconds / 3600:.3g}{spread} CPU-h "
            f"({self.cpu_seconds_per_seed:.3g} CPU-s per seed at the minimum strain per rung"
            + (f", {self.cpu_seconds_per_seed_max:.3g} if every rung runs its largest strain"
               if spread else "")
            + f"), wall time {_duration(self.wall_seconds)}{wall} at --jobs {self.jobs}; "
            f"budget: {budget}")
        short = self.budget_shortfall()
        if short:
            lines.append(f"warning: {short}")
        return "\n".join(lines)

    def budget_shortfall(self) -> str | None:
        """Why the budget predicts the target to be missed, or ``None``.

        When ``max_cpu_hours`` caps the seeds below what the chosen ladder needs and the
        predicted error (counted against the target) is above it, the run will most
        likely stop at the budget, flagged ``target_not_met``: said before it starts,
        with the budget that would plan the whole run.
        """
        chosen = next((o for o in self.ladder_options if o.get("chosen")), None)
        predicted = self.predicted_counted  # all five with count, precision with report
        if (self.seed_cap is None or chosen is None or chosen["seeds"] <= self.seed_cap
                or predicted <= self.target):
            return None
        return (f"the budget ({self.max_cpu_hours:g} CPU-h) allows {self.seed_cap} of the "
                f"{chosen['seeds']} seeds the target needs (predicted "
                f"{100 * predicted:.3g} % against the target {100 * self.target:.3g} %): the "
                "run will most likely stop at the budget, flagged target_not_met; "
                f"--max-cpu-hours {chosen['cpu_seconds'] / 3600:.2g} would plan the whole run")


def _totals(counted: float, systematic: float, total: float) -> dict[str, float]:
    """The sums of a split: ``counted`` (against the target), ``systematic`` (model (+)
    finite size (+) protocol) and ``total`` (all five)."""
    return {"counted": counted, "systematic": systematic, "total": total}


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


@dataclass(frozen=True)
class LadderOption:
    """One strain per rung the planner prices: its seeds, ladder and predicted statistics.

    ``adaptive``: rungs of at least ``strain`` extended in chunks while their block error
    is above the planned one (the cost is then a lower bound); else every rung runs
    ``strain``.  ``seeds`` from the seed scatter ``rel_sd`` at ``strain`` (``source``);
    ``cpu_seconds`` the predicted cost of those seeds on ``ladder``.
    """

    strain: float
    transient: float
    adaptive: bool
    seeds: int
    ladder: LadderParams
    rel_sd: float
    source: str
    cpu_seconds: float = math.nan
    protocol: ErrorTerm = field(default_factory=lambda: ErrorTerm("protocol", 0.0,
                                                                  "estimated", ""))
    shares: Mapping[str, float] = field(default_factory=dict)

    @property
    def statistics(self) -> float:
        """Predicted statistical term, ``rel_sd / sqrt(seeds)``."""
        return self.rel_sd / math.sqrt(self.seeds)

    def to_dict(self, chosen: bool = False) -> dict[str, Any]:
        """JSON-compatible summary (``Plan.ladder_options``)."""
        return {"strain_per_rate": self.strain, "transient_strain": self.transient,
                "adaptive": self.adaptive, "seeds": self.seeds,
                "statistics": self.statistics, "protocol": self.protocol.value,
                "protocol_status": self.protocol.status, "cpu_seconds": self.cpu_seconds,
                "chosen": chosen}


def _cheapest_option(options: Sequence[LadderOption], protocol_limit: float = math.inf
                     ) -> LadderOption:
    """The option of the least predicted cost among those whose protocol term is within
    ``protocol_limit`` (if none is: the smallest protocol term, then the cost); options
    within :data:`COST_TIE` of the least cost cost the same, and the smaller predicted
    statistical error, then the fixed strain, decide: the seed scatter was measured on
    fixed-strain rungs, so at the same strain the fixed ladder predicts the same error at
    its exact cost, while the adaptive rungs' cost is only a lower bound (at phi 0.7 they
    ran 4x their prediction)."""
    within = [o for o in options if o.protocol.value <= protocol_limit * (1 + 1e-9)]
    if not within:
        return min(options, key=lambda o: (o.protocol.value, o.cpu_seconds))
    options = within
    least = min(o.cpu_seconds for o in options)
    same = [o for o in options if o.cpu_seconds <= least * (1 + COST_TIE)]
    return min(same, key=lambda o: (round(o.statistics, 12), o.adaptive))


def _cheapest_model(candidates: Sequence[ContactModel], em: ErrorModel, phi: float,
                    eps: float, length: float, limit: float
                    ) -> tuple[ContactModel, ErrorTerm]:
    """The cheapest candidate whose model term is within ``limit``, else the most accurate."""
    scored = []
    for m in candidates:
        term = em.model_term(m, phi, eps, length)
        if term is not None:
            scored.append((m, term))
    if not scored:
        m = candidates[0]
        raise ValueError(f"exponent = {m.exponent:g} is not calibrated in the error model "
                         f"(calibrated: {sorted({c.exponent for c in em.models})}): the model "
                         "error cannot be estimated; leave --exponent out with --target-error")
    within = [(m, t) for m, t in scored if t.value <= limit]
    if within:
        return min(within, key=lambda mt: (mt[0].cost_per_atom_time, mt[1].value))
    return min(scored, key=lambda mt: (mt[1].value, mt[0].cost_per_atom_time))


def _contact_candidates(em: ErrorModel, fixed: Mapping[str, Any]) -> list[ContactModel]:
    """Calibrated models that agree with the fixed settings, else one built from them.

    A model the error model marks unstable (``"stable": false``) is never chosen, and
    fixing its settings is refused; a model without bias entries is not a candidate
    (its error is unknown) unless the user fixed its settings.
    """
    unstable = [m for m in em.models if not m.stable and m.matches(fixed)
                and all(k in fixed for k in ("integrator", "dt", "C"))]
    if unstable:
        m = unstable[0]
        why = m.note or "its calibration runs failed"
        raise ValueError(f"{m.describe()} is unstable in the error model ({why}): choose a "
                         "smaller --dt or a larger --C, or leave them out with --target-error")
    matching = [m for m in em.models if m.matches(fixed) and m.stable and m.bias]
    if matching:
        return matching
    # an uncalibrated combination: the fixed values over the cheapest calibrated model
    # of the same integrator (if fixed), for its cost per step
    usable = [m for m in em.models if m.stable] or list(em.models)
    same = [m for m in usable if m.integrator == fixed.get("integrator", m.integrator)]
    base = min(same or usable, key=lambda m: m.cost_per_atom_time)
    changes = {k: (str(fixed[k]) if k == "integrator" else float(fixed[k]))
               for k in ContactModel.SETTINGS if k in fixed}
    return [replace(base, name="custom", bias=(), **changes)]


def plan(point: StatePoint | tuple[float, float], target: float, *,
         fixed: Mapping[str, Any] | None = None, error_model: ErrorModel | None = None,
         jobs: int = 1, max_cpu_hours: float | None = None, min_seeds: int | None = None,
         systematics: str = "count") -> Plan:
    """Choose the settings of a target measurement and predict its error and cost.

    Parameters
    ----------
    point
        ``(phi, eps)``, or a :class:`~wetgran.measure.StatePoint` (its length then
        counts as fixed).
    target
        Relative error of sigma_y to reach, in (0, 1).
    fixed
        Settings the user fixed, keys of :data:`TARGET_FIXABLE` (``seeds`` is a
        number of seeds, ``rates`` a tuple, ``preset`` a preset name that fixes the
        ladder).  They are kept; their error terms are still reported.
    error_model
        Default :func:`load_error_model` (the shipped one).
    jobs
        Parallel runs (for the wall-time estimate).
    max_cpu_hours
        CPU budget; caps the seeds.
    min_seeds
        The first round runs at least this many seeds (>= 3; not with a fixed
        ``seeds``); the controller may add more.
    systematics
        ``"count"`` (default): the target bounds the total of all five terms;
        ``"report"``: it bounds statistics (+) extrapolation only, and the model and
        finite-size terms are computed and reported but neither counted nor chosen
        against: fixed settings are kept whatever their systematic error, unfixed
        ones are chosen by the ``count`` rule (cheapest model within half the target,
        the reference box unless its term is above half the target).

    Returns
    -------
    Plan

    Raises
    ------
    ValueError
        For an invalid target or budget, unknown fixed keys, or fixed settings that
        make the target unreachable (one line naming the value and the fix).
    """
    target = _check_target(target)
    budget = _check_budget(max_cpu_hours)
    em = error_model or load_error_model()
    fixed = dict(fixed or {})
    if isinstance(point, StatePoint):
        phi, eps = point.phi, point.eps
        fixed.setdefault("length", point.length)
    else:
        phi, eps = (float(v) for v in point)
    unknown = sorted(set(fixed) - set(TARGET_FIXABLE))
    if unknown:
        raise ValueError(f"cannot fix {', '.join(unknown)} in target mode; allowed: "
                         f"{', '.join(TARGET_FIXABLE)}")
    _check_systematics(systematics, min_seeds, fixed)

    length = float(fixed.get("length", em.default_length))
    fs_limit = FINITE_SIZE_SHARE * target
    fs = em.finite_size_term(phi, eps, length)
    if "length" not in fixed and (fs is None or fs.value > fs_limit):
        # a larger calibrated box whose finite-size term fits its share
        for cand in sorted({e.length for e in em.finite_size}):
            term = em.finite_size_term(phi, eps, cand)
            if cand > length and term is not None and term.value <= fs_limit:
                length, fs = cand, term
                break
    if fs is None:
        lengths = sorted({e.length for e in em.finite_size})
        raise ValueError(f"length = {length:g} is below every box length calibrated in the "
                         f"error model ({', '.join(f'{v:g}' for v in lengths) or 'none'}): "
                         "the finite-size error cannot be estimated; choose --length "
                         f"{lengths[0] if lengths else 20:g} or leave it out")

    contact, model_term = _cheapest_model(_contact_candidates(em, fixed), em, phi, eps, length,
                                          MODEL_SHARE * target)
    model_term = em.with_reference(model_term, phi, eps, length)
    if systematics == "count":
        _check_reachable(target, model_term, fs, fixed)

    def shares_with(protocol: ErrorTerm) -> dict[str, float]:
        """The shares of every term with a ladder of this protocol term."""
        if systematics == "report":  # reported beside the target: no share of it
            return {"statistics": target / math.sqrt(2), "extrapolation": target / math.sqrt(2),
                    "model": math.nan, "finite_size": math.nan, "protocol": math.nan}
        room = target**2 - model_term.value**2 - fs.value**2 - protocol.value**2
        rest = math.sqrt(room) if room > 0 else 0.0
        return {"statistics": rest / math.sqrt(2), "extrapolation": rest / math.sqrt(2),
                "model": max(model_term.value, MODEL_SHARE * target),
                "finite_size": max(fs.value, fs_limit),
                "protocol": max(protocol.value, PROTOCOL_SHARE * target)}

    integration = contact.integration(fixed.get("skin"))
    model = replace(contact.model_params(), eps=eps)
    ladder_fixed = bool({"rates", "preset"} & set(fixed))
    strain_fixed = bool({"strain_per_rate", "preset"} & set(fixed))
    rule = em.ladder
    base = preset(str(fixed["preset"])) if "preset" in fixed else None
    rates = tuple(float(r) for r in fixed["rates"]) if "rates" in fixed else (
        base.rates if base else rule.rates())
    if len(rates) < MIN_RATES:
        raise ValueError(f"rates = {rates!r} has {len(rates)} value(s): the target mode drops "
                         f"the lowest rate to judge the plateau and needs at least "
                         f"{MIN_RATES}; give more --rates or leave them out")
    strain = float(fixed.get("strain_per_rate", base.strain_per_rate[-1] if base
                             else rule.strain_min))
    transient = float(fixed.get("transient_strain", base.transient_strain if base
                                else rule.transient))
    sample_every = int(fixed.get("sample_every", base.sample_every if base
                                 else rule.sample_every(integration.dt)))

    if "seeds" in fixed:
        n_fixed = int(fixed["seeds"])
        if n_fixed < MIN_SEEDS:
            raise ValueError(f"seeds = {n_fixed} is below {MIN_SEEDS}: the target mode needs a "
                             f"bootstrap error over at least {MIN_SEEDS} seeds; choose "
                             f"--seeds {MIN_SEEDS} or leave it out")
    measured_here = em.seed_scatter_measured_at(phi, eps, length)

    def option(strain: float, transient: float, adaptive: bool) -> LadderOption:
        """Seeds, ladder, protocol term and predicted statistics of one strain per rung."""
        stat1, src = em.seed_scatter_at(phi, eps, length, strain)
        protocol = em.protocol_term(strain, transient, phi, eps, length, adaptive)
        shares = shares_with(protocol)
        if shares["statistics"] <= 0:  # the systematic terms alone reach the target
            n = int(fixed.get("seeds", min_seeds or MIN_SEEDS))
        elif "seeds" in fixed:
            n = int(fixed["seeds"])
        elif measured_here:
            n = max(min_seeds or MIN_SEEDS,
                    math.ceil((stat1 / shares["statistics"]) ** 2 - 1e-9))
        else:
            # not calibrated here: the largest scatter of the model only bounds the cost;
            # the first round starts at the least number of seeds and the controller adds
            # seeds from the measured bootstrap error (a conservative start would cost up
            # to the whole budget at points that need a few seeds)
            n = min_seeds or MIN_SEEDS
        # the relative block error each seed's rung means may keep: the statistical share
        # per seed (the average of n seeds then meets the share), times block_factor
        block = (min(0.5, rule.block_factor * shares["statistics"] * math.sqrt(n))
                 if adaptive else 0.0)
        lad = _make_ladder(rates, strain, transient, sample_every, block, rule)
        return LadderOption(strain, transient, adaptive, n, lad, stat1, src, protocol=protocol,
                            shares=shares)

    options = [option(strain, transient, not strain_fixed)]
    if not strain_fixed and measured_here and "transient_strain" not in fixed:
        # the fixed strains per rung whose seed scatter is measured at this point
        options += [option(float(s["strain_per_rate"]), float(s["transient_strain"]), False)
                    for s in em.seed_scatter_at_point(phi, eps, length)
                    if math.isfinite(s["transient_strain"])]
    protocol_limit = PROTOCOL_SHARE * target
    if not strain_fixed and "transient_strain" not in fixed \
            and all(o.protocol.value > protocol_limit for o in options) \
            and not any(not o.adaptive and _close(o.strain, em.reference_ladder[0])
                        and _close(o.transient, em.reference_ladder[1]) for o in options):
        # every ladder breaks its protocol share: the reference ladder (protocol zero)
        options.append(option(*em.reference_ladder, False))

    draft = Plan(phi=phi, eps=eps, target=target, contact=contact, length=length,
                 ladder=options[0].ladder, rule=rule, seeds=(), seed_cap=None,
                 fixed=tuple(k for k in TARGET_FIXABLE if k in fixed), terms={},
                 shares=options[0].shares, extend_rates=not ladder_fixed,
                 add_seeds="seeds" not in fixed,
                 cpu_seconds=0.0, cpu_seconds_per_seed=0.0, cpu_seconds_per_seed_max=0.0,
                 jobs=max(1, int(jobs)), max_cpu_hours=budget, integration=integration,
                 model=model, error_model_path=em.path, systematics=systematics,
                 min_seeds=min_seeds, fixed_values=dict(fixed))
    options = [replace(o, cpu_seconds=o.seeds * draft.seed_cost(o.ladder)) for o in options]
    chosen = _cheapest_option(options, protocol_limit)
    if systematics == "count":
        _check_reachable(target, model_term, fs, fixed, chosen.protocol)
    ladder, n0, stat1, stat_src = chosen.ladder, chosen.seeds, chosen.rel_sd, chosen.source
    shares = chosen.shares
    draft = replace(draft, ladder=ladder, shares=shares,
                    ladder_options=tuple(o.to_dict(o is chosen) for o in options))
    draft.run_params(int(fixed.get("first_seed", 1)))  # validates the fixed settings
    per_seed = draft.seed_cost(ladder)
    cap = None
    if budget is not None:
        cap = int(budget * 3600 // per_seed)
        need = max(MIN_SEEDS, n0 if "seeds" in fixed else (min_seeds or MIN_SEEDS))
        if cap < need:
            raise ValueError(f"max_cpu_hours = {budget:g} allows {cap} seed(s) of "
                             f"{per_seed / 3600:.3g} CPU-h each, but {need} are needed: raise "
                             f"--max-cpu-hours to at least {need * per_seed / 3600:.2g}")
        n0 = min(n0, cap)
    first = int(fixed.get("first_seed", 1))
    seeds = tuple(range(first, first + n0))
    terms = {
        "statistics": ErrorTerm("statistics", stat1 / math.sqrt(n0), "predicted",
                                f"{stat_src}, over {n0} seeds as 1/sqrt(seeds)"),
        "extrapolation": ErrorTerm("extrapolation", shares["extrapolation"] if not ladder_fixed
                                   else shares["extrapolation"], "predicted",
                                   "not known before the runs: the controller extends the "
                                   "ladder until it is within its share" if not ladder_fixed
                                   else "not known before the runs (ladder fixed: not "
                                   "controlled)"),
        "model": model_term,
        "finite_size": fs,
        "protocol": chosen.protocol,
    }
    return replace(draft, seeds=seeds, seed_cap=cap, terms=terms,
                   cpu_seconds=per_seed * n0, cpu_seconds_per_seed=per_seed,
                   cpu_seconds_per_seed_max=draft.seed_cost(ladder, "max"))


def _check_reachable(target: float, model: ErrorTerm, fs: ErrorTerm,
                     fixed: Mapping[str, Any], protocol: ErrorTerm | None = None) -> None:
    """Refuse a target below the fixed error terms (one line, naming the fix)."""
    prot = protocol.value if protocol is not None else 0.0
    floor = quadrature(model.value, fs.value, prot)
    if floor < target:
        return
    causes = []
    if set(ContactModel.SETTINGS) & set(fixed) or model.value >= max(fs.value, prot):
        causes.append(f"model error {100 * model.value:.2g} % ({model.status})")
    if "length" in fixed or fs.value > max(model.value, prot):
        causes.append(f"finite-size error {100 * fs.value:.2g} % ({fs.status})")
    if protocol is not None and ({"strain_per_rate", "transient_strain", "preset"} & set(fixed)
                                 or prot > max(model.value, fs.value)):
        causes.append(f"protocol error {100 * prot:.2g} % ({protocol.status})")
    fix = [f"--{k.replace('_', '-')}" for k in (*ContactModel.SETTINGS, "length",
                                                "strain_per_rate", "transient_strain",
                                                "preset") if k in fixed]
    advice = (f"leave out {' '.join(fix)} or raise --target-error above {floor:.2g}" if fix
              else f"raise --target-error above {floor:.2g}")
    raise ValueError(f"target_error = {target:g} is unreachable: the "
                     f"{' and '.join(causes) or 'fixed error terms'} alone reach "
                     f"{100 * floor:.2g} %; {advice}")


def _make_ladder(rates: Sequence[float], strain: float, transient: float, sample_every: int,
                 block_error: float, rule: LadderRule) -> LadderParams:
    """The planned ladder; adaptive rungs (``block_error > 0``) with the rule's chunk and
    largest strain."""
    return LadderParams(rates=tuple(rates), strain_per_rate=strain, sample_every=sample_every,
                        transient_strain=transient, block_error=block_error,
                        strain_chunk=rule.strain_chunk,
                        max_strain_per_rate=max(rule.strain_max, strain))


# ------------------------------------------------------------------- controller


@dataclass(frozen=True)
class Round:
    """One round of the adaptive loop: what ran, what came out, what was decided."""

    index: int
    rates: tuple[float, ...]
    seeds: tuple[int, ...]
    sigma_y: float
    errors: Mapping[str, float]
    cpu_seconds: float
    decision: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible form."""
        return json_safe({"index": self.index, "n_rates": len(self.rates),
                           "lowest_rate": self.rates[-1], "n_seeds": len(self.seeds),
                           "sigma_y": self.sigma_y, "errors": dict(self.errors),
                           "cpu_seconds": self.cpu_seconds, "decision": self.decision,
                           "reason": self.reason})


@dataclass(frozen=True)
class TargetResult:
    """Outcome of a target measurement.

    Attributes
    ----------
    plan : Plan
    measurement : Measurement
        The final aggregate over every seed's longest run (its ``sigma_y_err`` is
        the statistical part only; use :attr:`sigma_y_err`).
    sigma_y, sigma_y_err : float
        sigma_y and the error the target bounds (:attr:`counted`): with
        ``systematics="count"`` the **total** (statistics, extrapolation, model,
        finite size and protocol in quadrature), with ``"report"`` statistics (+) extrapolation
        (:attr:`sys_err`, :attr:`total_err` give the rest); NaN when there is no sigma_y.
    stat_err : float
        The statistical part (absolute).
    split : dict of str to ErrorTerm
        The achieved terms (relative).
    rounds : tuple of Round
    met : bool
        Whether the total error is at or below the target.
    flags : tuple of str
        The measurement's flags plus ``target_not_met: <why>`` when not met.
    cpu_seconds : float
        CPU seconds of every stored run the measurement used.
    run_ids : tuple of str
    dump_frames : int
        Trajectory frames per rate (the shear-banding flag, hence the stop, depends
        on them).
    """

    plan: Plan
    measurement: Measurement
    sigma_y: float
    sigma_y_err: float
    stat_err: float
    split: Mapping[str, ErrorTerm]
    rounds: tuple[Round, ...]
    met: bool
    flags: tuple[str, ...]
    cpu_seconds: float
    run_ids: tuple[str, ...] = ()
    dump_frames: int = 20

    @property
    def point(self) -> StatePoint:
        """The measured state point (with the chosen box length)."""
        return self.plan.point

    @property
    def total(self) -> float:
        """The achieved total relative error (all five terms)."""
        return quadrature(*(self.split[t].value for t in TERMS))

    @property
    def counted(self) -> float:
        """The achieved relative error counted toward the target (:attr:`Plan.counted`):
        the total with ``systematics="count"``, statistics (+) extrapolation with
        ``"report"``; ``sigma_y_err = counted x sigma_y``."""
        return quadrature(*(self.split[t].value for t in self.plan.counted))

    @property
    def systematic(self) -> float:
        """The achieved model (+) finite-size (+) protocol relative error."""
        return quadrature(*(self.split[t].value for t in SYSTEMATIC_TERMS))

    @property
    def sys_err(self) -> float:
        """``sigma_y_sys_err``: model (+) finite size (+) protocol, absolute (NaN without
        sigma_y)."""
        return self.systematic * self.sigma_y

    @property
    def total_err(self) -> float:
        """``sigma_y_total_err``: all five terms, absolute (NaN without sigma_y)."""
        return self.total * self.sigma_y

    def errors_json(self) -> dict[str, Any]:
        """``sigma_y_err`` (what the target bounds), ``sigma_y_stat_err``,
        ``sigma_y_sys_err``, ``sigma_y_total_err`` and ``systematics``."""
        return {"sigma_y_err": self.sigma_y_err, "sigma_y_stat_err": self.stat_err,
                "sigma_y_sys_err": self.sys_err, "sigma_y_total_err": self.total_err,
                "systematics": self.plan.systematics}

    def record(self) -> dict[str, Any]:
        """The ``target`` object of ``--json`` and of ``targets/<key>``."""
        planned = self.plan.to_dict()
        return json_safe({
            "target": self.plan.target, "met": self.met,
            "systematics": self.plan.systematics, "counted": planned["counted"],
            "sigma_y_err_is": ("total: statistics (+) extrapolation (+) model (+) finite size "
                               "(+) protocol"
                               if self.plan.systematics == "count" else
                               "statistics (+) extrapolation; model (+) finite size (+) "
                               "protocol in "
                               "sigma_y_sys_err, all five in sigma_y_total_err"),
            "settings": planned["settings"], "fixed": planned["fixed"],
            "fixed_values": planned["fixed_values"],
            "max_cpu_hours": self.plan.max_cpu_hours, "dump_frames": self.dump_frames,
            "shares": planned["shares"],
            "predicted": planned["predicted"],
            "achieved": {**{t: self.split[t].to_dict() for t in TERMS},
                         **_totals(self.counted, self.systematic, self.total)},
            **{k: v for k, v in self.errors_json().items() if k != "systematics"},
            "rounds": [r.to_dict() for r in self.rounds],
            "cpu_seconds": self.cpu_seconds, "cpu_hours": self.cpu_seconds / 3600,
            "predicted_cost": planned["cost"],
            "ladder_options": planned["ladder_options"],
            "flags": [f for f in self.flags if is_target_not_met(f)],
            "error_model": self.plan.error_model_path,
        })

    def to_json(self) -> dict[str, Any]:
        """The JSON of ``wetgran measure --target-error ... --json``.

        The measurement's object with ``sigma_y_err`` the total error,
        ``sigma_y_stat_err`` the statistical part and the ``target`` record.
        """
        out = self.measurement.to_json()
        out.update(sigma_y=self.sigma_y, **self.errors_json(), flags=list(self.flags),
                   run_ids=list(self.run_ids), target=self.record())
        return json_safe(out)

    def to_tree(self) -> dict[str, Any]:
        """Layout of ``/targets/<key>`` in the results file."""
        return {"record": json.dumps(self.record(), allow_nan=False),
                "sigma_y": self.sigma_y, **self.errors_json(), "target": self.plan.target,
                "met": self.met, "cpu_seconds": self.cpu_seconds,
                "run_ids": json.dumps(list(self.run_ids)),
                "flags": json.dumps(list(self.flags)),
                "versions": json.dumps(versions())}


def extrapolation_change(m: Measurement) -> tuple[float, float]:
    """The change of sigma_y when the lowest rate is dropped, and the noise of that change.

    ``change = |sigma_y(all rates) - sigma_y(without the lowest)| / sigma_y``, both from
    offset fits of the seed-averaged curves (:func:`wetgran.reduce.offsets.fit_offset`), the one
    without the lowest rate with the model selected on all rates (the linear fallback
    when fewer than :data:`wetgran.reduce.offsets.MIN_POINTS` rates remain).  ``noise``: per
    component ``sqrt(err_cut^2 - err_all^2)`` of the two fits' offset errors (the fit
    without a point is the fit with it plus an independent part, so the variance of the
    difference is the difference of the variances), propagated to sigma_y like the
    offsets (:func:`wetgran.reduce.stress.yield_stress`), relative.  Both infinite when a fit
    fails or sigma_y is not positive.
    """
    rates = np.asarray(m.rates, dtype=float)
    if rates.size < MIN_RATES or not m.fits:
        return math.inf, math.inf
    try:
        full = {c: (m.fits[c].offset, 0.0) for c in COMPONENTS}
        cut = {}
        for c in COMPONENTS:
            mean, err = m.curves[c]
            fit = fit_offset(rates[:-1], mean[:-1], err[:-1], models=[m.fits[c].model])
            extra = fit.offset_err**2 - m.fits[c].offset_err**2
            cut[c] = (fit.offset, math.sqrt(max(extra, 0.0)) if math.isfinite(extra)
                      else math.inf)
        s_full = yield_stress(full).sigma_y
        s_cut = yield_stress(cut) if all(math.isfinite(v[1]) for v in cut.values()) else None
    except (RuntimeError, ValueError):
        return math.inf, math.inf
    if s_cut is None:
        return math.inf, math.inf
    if not (math.isfinite(s_full) and math.isfinite(s_cut.sigma_y)) or s_full <= 0:
        return math.inf, math.inf
    return abs(s_full - s_cut.sigma_y) / s_full, s_cut.sigma_y_err / s_full


def extrapolation_error(m: Measurement) -> float:
    """The extrapolation term of a measurement: ``sqrt(change^2 + noise^2)`` of
    :func:`extrapolation_change` (the change with the noise of its measurement, the rule
    of the model and finite-size terms: never more precise than measured)."""
    return quadrature(*extrapolation_change(m))


@dataclass
class _Track:
    """The evolving state of one point's target measurement (internal)."""

    plan: Plan
    ladder: LadderParams
    runs: dict[int, RunParams]
    rounds: list[Round] = field(default_factory=list)
    new_seeds: list[int] = field(default_factory=list)
    new_rate: float | None = None
    measurement: Measurement | None = None
    stop: str | None = None
    flag: str | None = None
    split: dict[str, ErrorTerm] = field(default_factory=dict)
    dump_frames: int = 20


def _cpu_used(results: ResultsFile, track: _Track) -> float:
    """CPU seconds of the track's stored runs (a continued run's ``cpu_time`` includes its
    parent's)."""
    meta = results.run_metadata()
    ids = [r.run_id for r in track.runs.values()]
    return float(sum(float(meta[r]["attrs"].get("cpu_time", 0.0) or 0.0)
                     for r in ids if r in meta))


def _split(track: _Track, m: Measurement) -> dict[str, ErrorTerm]:
    sigma = m.yield_stress.sigma_y
    stat = (m.yield_stress.sigma_y_err / sigma if math.isfinite(sigma) and sigma > 0
            else math.inf)
    n = len(m.seeds)
    change, noise = extrapolation_change(m)
    return {
        "statistics": ErrorTerm("statistics", stat, "measured",
                                f"bootstrap over {n} seeds (never below the fit's error)"),
        "extrapolation": ErrorTerm("extrapolation", quadrature(change, noise), "measured",
                                   f"|sigma_y(all {len(m.rates)} rates) - sigma_y(without "
                                   f"{m.rates[-1]:g})| / sigma_y = {100 * change:.2g} % with "
                                   f"its noise {100 * noise:.2g} % in quadrature",
                                   change, noise),
        "model": track.plan.terms["model"],
        "finite_size": track.plan.terms["finite_size"],
        "protocol": track.plan.terms["protocol"],
    }


def _decide(track: _Track, results: ResultsFile) -> None:
    """Set the next round's actions of ``track`` (or its stop) from its measurement."""
    p, m = track.plan, track.measurement
    assert m is not None
    track.new_seeds, track.new_rate = [], None
    split = _split(track, m)
    track.split = split
    total = quadrature(*(split[t].value for t in p.counted))  # against the target
    errors = {t: split[t].value for t in TERMS} | _totals(
        total, quadrature(*(split[t].value for t in SYSTEMATIC_TERMS)),
        quadrature(*(split[t].value for t in TERMS)))
    used = _cpu_used(results, track)
    record = Round(index=len(track.rounds), rates=tuple(track.ladder.rates),
                   seeds=tuple(sorted(track.runs)), sigma_y=m.yield_stress.sigma_y,
                   errors=errors, cpu_seconds=used, decision="", reason="")

    def stop(decision: str, reason: str, flag: str | None = None) -> None:
        track.stop, track.flag = decision, flag
        track.rounds.append(replace(record, decision=decision, reason=reason))

    if m.failed_runs:
        return stop("stop", "a run guard stopped a run: no sigma_y", None)
    if SHEAR_BANDING in m.flags:
        return stop("stop", "shear bands: no single yield stress",
                    target_not_met("shear banding"))
    no_plateau = [f for f in m.flags if is_no_plateau(f)]
    what = "total error" if p.systematics == "count" else \
        "statistics (+) extrapolation"
    if total <= p.target and not no_plateau:
        return stop("stop", f"{what} {100 * total:.3g} % <= target "
                    f"{100 * p.target:.3g} %")
    if len(track.rounds) + 1 >= MAX_ROUNDS:
        return stop("stop", f"{MAX_ROUNDS} rounds", target_not_met(f"{MAX_ROUNDS} rounds"))

    reasons: list[str] = []
    ext, ext_share = split["extrapolation"], p.shares["extrapolation"]
    action = extrapolation_action(ext.bias, ext.noise, ext_share, bool(no_plateau))
    if action == "seeds" and not (p.add_seeds and (p.seed_cap is None
                                                   or len(track.runs) < p.seed_cap)):
        action = "rate"  # no seed can be added: a lower rate (one more point for both fits)
    needs_rate = action == "rate"
    stat, share, what_seeds = split["statistics"].value, p.shares["statistics"], "statistics"
    if action == "seeds" and ext.value / ext_share > stat / share:
        # the term is its own noise: seeds shrink it as 1/sqrt(seeds), a rate would not
        stat, share, what_seeds = ext.value, ext_share, "extrapolation (within its noise)"
    needs_seeds = stat > share
    why_rate = (f"no plateau ({', '.join(no_plateau)})" if no_plateau else
                f"extrapolation {100 * ext.value:.3g} % > {100 * ext_share:.3g} % "
                f"(change {100 * ext.bias:.2g} % above its noise {100 * ext.noise:.2g} %)")
    if needs_rate:
        nxt = p.rule.next_rate(track.ladder.rates[-1]) if p.extend_rates else None
        if nxt is not None:
            track.new_rate = nxt
            reasons.append(f"{why_rate}: add rate {nxt:g}")
        else:
            where = (f"the floor {p.rule.floor:g}" if p.extend_rates
                     else "the end of the fixed ladder")
            return stop("stop", f"{why_rate} at {where}",
                        target_not_met(f"{why_rate} at {where}"))
    n = len(track.runs)
    if needs_seeds and math.isfinite(stat):
        if not p.add_seeds:
            if track.new_rate is None:
                return stop("stop", f"{what_seeds} {100 * stat:.3g} % > {100 * share:.3g} % "
                            f"with the fixed {n} seeds",
                            target_not_met(f"{what_seeds} {100 * stat:.3g} % above "
                                           f"{100 * share:.3g} % with the fixed --seeds {n}"))
        else:
            want = min(2 * n, math.ceil(n * (stat / share) ** 2 - 1e-9))
            if p.seed_cap is not None:
                want = min(want, p.seed_cap)
            if want <= n and track.new_rate is None:
                return stop("stop", f"seed cap {p.seed_cap} reached",
                            target_not_met(f"{what_seeds} {100 * stat:.3g} % above "
                                           f"{100 * share:.3g} % at the {n} seeds the budget "
                                           "allows"))
            first = max(track.runs) + 1
            track.new_seeds = list(range(first, first + max(0, want - n)))
            if track.new_seeds:
                reasons.append(f"{what_seeds} {100 * stat:.3g} % > {100 * share:.3g} %: "
                               f"{n} -> {want} seeds")
    if not reasons:  # total above target with each term within its share: more seeds
        if p.add_seeds and (p.seed_cap is None or n < p.seed_cap):
            want = min(2 * n, math.ceil(n * (total / p.target) ** 2 - 1e-9), p.seed_cap or 2 * n)
            want = max(want, n + 1)
            track.new_seeds = list(range(max(track.runs) + 1, max(track.runs) + 1 + want - n))
            reasons.append(f"total {100 * total:.3g} % > target: {n} -> {want} seeds")
        else:
            return stop("stop", f"total {100 * total:.3g} % above the target, nothing left "
                        "to add", target_not_met(f"total {100 * total:.3g} % above "
                                                 f"{100 * p.target:.3g} %"))
    if p.max_cpu_hours is not None:
        cost = _next_cost(track, results, used)
        if used + cost > p.max_cpu_hours * 3600:
            return stop("stop", f"next round ({cost / 3600:.3g} CPU-h) would exceed the budget",
                        target_not_met(f"budget: the next round ({cost / 3600:.2g} CPU-h) "
                                       f"would take the {used / 3600:.2g} CPU-h used beyond "
                                       f"--max-cpu-hours {p.max_cpu_hours:g}"))
    track.rounds.append(replace(record, decision=" + ".join(
        d for d, on in (("extend", track.new_rate is not None),
                        ("add_seeds", bool(track.new_seeds))) if on), reason="; ".join(reasons)))


def extrapolation_action(change: float, noise: float, share: float,
                         no_plateau: bool = False) -> str | None:
    """What the controller does about the extrapolation term ``sqrt(change^2 + noise^2)``.

    ``"rate"`` (add the next lower rate) when a component has no plateau, or when the
    term is above its ``share`` and the change is larger than its noise (the slowest
    rung moves sigma_y by more than chance); ``"seeds"`` when the term is above its
    share but the change is within its noise: a lower rate would not resolve a change
    that is noise, more seeds shrink both as ``1/sqrt(seeds)`` (the controller still adds
    the rate when no seed can be added: fixed ``--seeds`` or the budget's cap); ``None``
    within the share.
    """
    if no_plateau or not math.isfinite(change):
        return "rate"
    if quadrature(change, noise) <= share:
        return None
    return "rate" if change > noise else "seeds"


def _next_cost(track: _Track, results: ResultsFile, used: float) -> float:
    """Predicted CPU seconds of the next round, scaled by measured / predicted so far."""
    p = track.plan
    predicted_so_far = sum(p.seed_cost(r.ladder) for r in track.runs.values())
    scale = used / predicted_so_far if predicted_so_far > 0 and used > 0 else 1.0
    ladder = track.ladder.extended((track.new_rate,)) if track.new_rate else track.ladder
    cost = len(track.new_seeds) * p.seed_cost(ladder)
    if track.new_rate is not None:
        cost += len(track.runs) * p.rung_cost(ladder, track.new_rate)
    return cost * scale


def sweep_to_target(points: Iterable[StatePoint | tuple[float, float]], out: str | Path,
                    target: float, *, fixed: Mapping[str, Any] | None = None,
                    error_model: ErrorModel | None = None, jobs: int = 1,
                    max_cpu_hours: float | None = None, min_seeds: int | None = None,
                    systematics: str = "count",
                    progress: Callable[[int, int], None] | None = None,
                    guard: Any = None, n_boot: int = 200, dump_frames: int = 20,
                    plans: Sequence[Plan] | None = None) -> list[TargetResult]:
    """Measure every point to ``target``, all points in lockstep rounds.

    Each round runs the new seeds of all points in one :func:`~wetgran.measure.run_all`
    and the extensions in one :func:`~wetgran.measure.extend_runs` per new rate, so
    the points share the pool of ``jobs`` workers.  ``max_cpu_hours`` is per point.
    ``dump_frames`` trajectory frames per rate for the velocity profile (shear bands
    are flagged from it; 0: none), ``guard`` the run guards, ``n_boot`` the bootstrap
    replicas, as for :func:`wetgran.measure.sweep`.  Other arguments as for
    :func:`plan`; ``plans`` (from :func:`plan`) skips planning.
    Rerunning after an interruption resumes (module docstring).

    Returns
    -------
    list of TargetResult
        One per point, in order.
    """
    if plans is None:
        plans = [plan(pt, target, fixed=fixed, error_model=error_model, jobs=jobs,
                      max_cpu_hours=max_cpu_hours, min_seeds=min_seeds,
                      systematics=systematics) for pt in points]
    results = ResultsFile(out)
    tracks = [_Track(plan=p, ladder=p.ladder, runs={}, dump_frames=int(dump_frames))
              for p in plans]
    for t in tracks:
        t.new_seeds = list(t.plan.seeds)
    while any(t.stop is None for t in tracks):
        active = [t for t in tracks if t.stop is None]
        _extend(active, results, jobs=jobs, progress=progress, guard=guard,
                dump_frames=dump_frames)
        fresh = []
        for t in active:
            for s in t.new_seeds:
                t.runs[s] = t.plan.run_params(s, t.ladder)
                fresh.append(t.runs[s])
        run_all(fresh, results, jobs=jobs, progress=progress, guard=guard,
                dump_frames=dump_frames)
        for t in active:
            t.measurement = aggregate(t.plan.point, [t.runs[s] for s in sorted(t.runs)],
                                      results, n_boot=n_boot)
            _decide(t, results)
            _store(t, results)
    return [_result(t, results) for t in tracks]


def _extend(active: Sequence[_Track], results: ResultsFile, **kw: Any) -> None:
    """Extend every seed of the tracks that add a rate, one call per new rate."""
    from .measure import extend_runs

    by_rate: dict[float, list[_Track]] = {}
    for t in active:
        if t.new_rate is not None:
            by_rate.setdefault(t.new_rate, []).append(t)
    for rate, group in by_rate.items():
        parents = [t.runs[s] for t in group for s in sorted(t.runs)]
        children = extend_runs(parents, (rate,), results, **kw)
        it = iter(children)
        for t in group:
            for s in sorted(t.runs):
                t.runs[s] = next(it)
            t.ladder = t.ladder.extended((rate,))


def _result(t: _Track, results: ResultsFile) -> TargetResult:
    m = t.measurement
    assert m is not None
    sigma = m.yield_stress.sigma_y
    total = quadrature(*(t.split[k].value for k in t.plan.counted)) if t.split else math.inf
    valid = math.isfinite(sigma) and math.isfinite(total)
    flags = tuple(m.flags) + ((t.flag,) if t.flag else ())
    return TargetResult(plan=t.plan, measurement=m, sigma_y=sigma if valid else math.nan,
                        sigma_y_err=total * sigma if valid else math.nan,
                        stat_err=m.yield_stress.sigma_y_err if valid else math.nan,
                        split=dict(t.split), rounds=tuple(t.rounds),
                        met=valid and total <= t.plan.target and t.flag is None,
                        flags=flags, cpu_seconds=_cpu_used(results, t),
                        run_ids=tuple(t.runs[s].run_id for s in sorted(t.runs)),
                        dump_frames=t.dump_frames)


def _store(t: _Track, results: ResultsFile) -> None:
    """Write ``measurements/<key>`` (total error) and ``targets/<key>`` after a round."""
    res = _result(t, results)
    tree = res.measurement.to_tree()
    tree.update(res.errors_json())
    results.add_group(f"measurements/{res.point.key}", tree, overwrite=True)
    results.add_group(f"targets/{res.point.key}", res.to_tree(), overwrite=True)


def measure_to_target(point: StatePoint | tuple[float, float], out: str | Path,
                      target: float, **kwargs: Any) -> TargetResult:
    """Measure sigma_y at one point to the relative error ``target``, at least cost.

    Keyword arguments as for :func:`sweep_to_target` (``fixed``, ``error_model``,
    ``jobs``, ``max_cpu_hours``, ``min_seeds``, ``systematics``, ``progress``,
    ``guard``, ``n_boot``).

    Returns
    -------
    TargetResult
    """
    return sweep_to_target([point], out, target, **kwargs)[0]
