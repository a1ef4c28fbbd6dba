"""The planner of the target mode: the settings, the predicted error split and the cost.

:func:`plan` chooses everything the user did not fix (contact model: integrator, ``dt``,
``C``, ``n``; box length; the rate ladder; the seeds) from the error model
(:mod:`wetgran.target.error_model`) and predicts the error split and the cost
(:class:`Plan`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from ..option_table import TARGET_FIXABLE, option
from ..params import (
    IntegrationParams,
    LadderParams,
    ModelParams,
    RunParams,
    SystemParams,
    n_particles,
    preset,
)
from ..results.schema import StatePoint, json_safe
from ..scene import PAPER_SCENE, Scene
from .error_model import (
    MIN_RATES,
    PRECISION_TERMS,
    SYSTEMATIC_TERMS,
    TERMS,
    ContactModel,
    ErrorModel,
    ErrorTerm,
    LadderRule,
    close,
    load_error_model,
    quadrature,
)
from .ladder_choice import COST_TIE, LadderOption, cheapest_option  # noqa: F401

MODEL_SHARE = 0.5
"""The model term may take at most this fraction of the target."""
FINITE_SIZE_SHARE = 0.5
"""The finite-size term may take at most this fraction of the target."""
PROTOCOL_SHARE = 0.5
"""The protocol (ladder) term may take at most this fraction of the target."""
MIN_SEEDS = 3
"""Fewest seeds of a target measurement: a bootstrap over seeds needs at least 3."""
SYSTEMATICS = tuple(option("systematics").choices or ())
"""How the systematic terms enter: ``count`` (in the target) or ``report`` (beside it)."""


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
    ranks_per_run : int
        MPI ranks of each run: the CPU seconds stay those predicted (a run on R ranks
        costs its wall time x R), the wall time is divided by R (ideal scaling).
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
    ranks_per_run: int = 1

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
        """Disks (spheres) in the box."""
        return n_particles(self.phi, self.length, self.model.size_ratio,
                           self.model.mean_diameter, self.model.dimension)

    @property
    def scene(self) -> Scene:
        """The scene of its runs (that of its error model)."""
        return Scene(self.model.dimension, self.model.friction, self.model.restitution)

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
        """Predicted wall time of the first round at :attr:`jobs` parallel runs of
        :attr:`ranks_per_run` ranks each."""
        return (math.ceil(len(self.seeds) / self.jobs) * self.cpu_seconds_per_seed
                / self.ranks_per_run)

    def run_params(self, seed: int, ladder: LadderParams | None = None) -> RunParams:
        """The run of ``seed`` on ``ladder`` (default the initial one)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # low phi is flagged per measurement
            return RunParams(model=replace(self.model, eps=self.eps),
                             system=SystemParams(phi=self.phi, length=self.length, seed=seed),
                             integration=self.integration, ladder=ladder or self.ladder)

    def seed_cost(self, ladder: LadderParams, strain: str = "min") -> float:
        """Predicted CPU seconds of one seed running all of ``ladder`` (:func:`seed_cost`)."""
        return seed_cost(self.contact.cpu_per_atom_step, self.n_particles, self.integration,
                         ladder, strain)

    def rung_cost(self, ladder: LadderParams, rate: float, strain: str = "min") -> float:
        """Predicted CPU seconds of one rung (:func:`rung_cost`)."""
        return rung_cost(self.contact.cpu_per_atom_step, self.n_particles, self.integration,
                         ladder, rate, strain)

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
                          **split_totals(self.predicted_counted, self.predicted_systematic,
                                    self.predicted_total)},
            "cost": {"cpu_seconds": self.cpu_seconds, "cpu_hours": self.cpu_seconds / 3600,
                     "cpu_seconds_per_seed": self.cpu_seconds_per_seed,
                     "cpu_seconds_per_seed_max": self.cpu_seconds_per_seed_max,
                     "wall_seconds": self.wall_seconds, "jobs": self.jobs,
                     "max_cpu_hours": self.max_cpu_hours,
                     "budget_shortfall": self.budget_shortfall(),
                     **({"ranks_per_run": self.ranks_per_run} if self.ranks_per_run > 1
                        else {})},
            "ladder_options": [dict(o) for o in self.ladder_options],
            "error_model": self.error_model_path,
            **({"scene": self.scene.to_json()} if self.scene != PAPER_SCENE else {}),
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
            f"eps {self.eps:g}" + (f" (scene {self.scene.name}: {self.scene.label})"
                                   if self.scene != PAPER_SCENE else ""),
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
            + f"), wall time {_duration(self.wall_seconds)}{wall} at --jobs {self.jobs}"
            + (f" x --ranks-per-run {self.ranks_per_run}" if self.ranks_per_run > 1 else "")
            + "; "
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


def rung_cost(cpu_per_atom_step: float, n: int, integration: IntegrationParams,
              ladder: LadderParams, rate: float, strain: str = "min") -> float:
    """Predicted CPU seconds of one rung of one seed: ``cpu_per_atom_step x N x steps``
    (``n`` disks; the steps at the rung's time step ``integration.dt_at(rate)``).

    ``strain="max"`` prices the rung extended to the largest strain it may run.
    """
    dt = integration.dt_at(rate)
    steps = ladder.max_steps_at(rate, dt) if strain == "max" else ladder.steps_at(rate, dt)
    return cpu_per_atom_step * n * steps


def seed_cost(cpu_per_atom_step: float, n: int, integration: IntegrationParams,
              ladder: LadderParams, strain: str = "min") -> float:
    """Predicted CPU seconds of one seed running all of ``ladder``: the sum of
    :func:`rung_cost` over its rates."""
    return sum(rung_cost(cpu_per_atom_step, n, integration, ladder, r, strain)
               for r in ladder.rates)


class Unreachable(ValueError):
    """A target that the systematic terms alone reach (:func:`plan` refuses it).

    Its message is the one line of the refusal; ``phi``, ``eps``, ``length``,
    ``contact`` and ``terms`` (the systematic :class:`ErrorTerm` s known when it was
    refused: ``model``, ``finite_size`` and, once the ladder is chosen, ``protocol``)
    say where and why, as a :class:`Plan`'s attributes of the same names do.
    """

    def __init__(self, message: str, phi: float, eps: float, length: float,
                 contact: ContactModel, terms: Mapping[str, ErrorTerm]) -> None:
        super().__init__(message)
        self.phi, self.eps, self.length = phi, eps, length
        self.contact = contact
        self.terms = dict(terms)


def split_totals(counted: float, systematic: float, total: float) -> dict[str, float]:
    """The sums of a split: ``counted`` (against the target), ``systematic`` (model (+)
    finite size (+) protocol) and ``total`` (all five)."""
    return {"counted": counted, "systematic": systematic, "total": total}


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _cheapest_model(candidates: Sequence[ContactModel], em: ErrorModel, phi: float,
                    eps: float, length: float, limit: float
                    ) -> tuple[ContactModel, ErrorTerm]:
    """The cheapest candidate whose model term, folded with the reference's own term, is
    within ``limit``, else the most accurate; returns the model and its folded term.

    The fold matters where the reference's term is large: a cheap model whose own term fits
    the share can still push the folded term past the target, so the choice is made on
    the folded term, the one the target is checked against.
    """
    scored = []
    for m in candidates:
        term = em.model_term(m, phi, eps, length)
        if term is not None:
            scored.append((m, em.with_reference(term, phi, eps, length)))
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
         systematics: str = "count", scene: Scene | None = None) -> Plan:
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
        Default :func:`load_error_model` of ``scene`` (the one shipped for it:
        :func:`wetgran.target.shipped.shipped_error_model`; the paper's for ``None``).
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
    scene
        The scene asked for (``--dimension``, ``--friction``, ``--restitution``): it
        must be the error model's (:meth:`ErrorModel.require_scene`); ``None``: the
        error model's.  The runs are of the error model's scene, in its reference box
        unless ``length`` is fixed.

    Returns
    -------
    Plan

    Raises
    ------
    ValueError
        For an invalid target or budget, unknown fixed keys, a ``scene`` that is not the
        error model's or, without ``error_model``, one wetgran ships no model of, or
        fixed settings that make the target unreachable (one line naming the value and
        the fix).
    """
    target = _check_target(target)
    budget = _check_budget(max_cpu_hours)
    em = error_model or load_error_model(scene=scene)
    if scene is not None:
        em.require_scene(scene)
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
    if "length" not in fixed and fs is None:
        # below every calibrated box: the smallest calibrated one
        for cand in sorted({e.length for e in em.finite_size if e.length > length}):
            term = em.finite_size_term(phi, eps, cand)
            if term is not None:
                length, fs = cand, term
                break
    if fs is None:
        lengths = sorted({e.length for e in em.finite_size})
        if not lengths:
            raise ValueError(f"length = {length:g}: the error model {em.path or '(dict)'} has "
                             "no finite-size entry, the finite-size error cannot be "
                             "estimated; add one with 'wetgran calibrate "
                             + " ".join(filter(None, (em.scene.flags, "--phi P --eps E")))
                             + " --finite-size --save-error-model FILE'")
        raise ValueError(f"length = {length:g} is below every box length calibrated in the "
                         f"error model ({', '.join(f'{v:g}' for v in lengths)}): "
                         "the finite-size error cannot be estimated; choose --length "
                         f"{lengths[0]:g} or leave it out")

    contact, model_term = _cheapest_model(_contact_candidates(em, fixed), em, phi, eps, length,
                                          MODEL_SHARE * target)
    if systematics == "count" and "length" not in fixed and \
            quadrature(model_term.value, fs.value) >= target:
        # unreachable in this box: the smallest larger box that reaches it with its
        # finite-size term measured or interpolated there, not estimated (a larger box
        # costs more per seed, so a box that reaches the target is kept)
        for cand in sorted({e.length for e in em.finite_size if e.length > length}):
            term = em.finite_size_term(phi, eps, cand)
            if term is None or term.status == "estimated":
                continue
            c2, m2 = _cheapest_model(_contact_candidates(em, fixed), em, phi, eps, cand,
                                     MODEL_SHARE * target)
            if quadrature(m2.value, term.value) < target:
                length, fs, contact, model_term = cand, term, c2, m2
                break
    if systematics == "count":
        _check_reachable(target, model_term, fs, fixed, at=(phi, eps, length, contact))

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
    model = replace(contact.model_params(em.scene), eps=eps)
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
    if systematics == "count":
        # the ladder's protocol term must also fit the room the model and finite-size
        # terms leave: a cheap ladder within its share can still push the three past the
        # target (then the reference ladder, protocol zero, is the option)
        room = target**2 - model_term.value**2 - fs.value**2
        protocol_limit = min(protocol_limit, math.sqrt(room) if room > 0 else 0.0)
    if not strain_fixed and "transient_strain" not in fixed \
            and all(o.protocol.value > protocol_limit for o in options) \
            and not any(not o.adaptive and close(o.strain, em.reference_ladder[0])
                        and close(o.transient, em.reference_ladder[1]) for o in options):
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
    chosen = cheapest_option(options, protocol_limit)
    if systematics == "count":
        _check_reachable(target, model_term, fs, fixed, chosen.protocol,
                         at=(phi, eps, length, contact))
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
                     fixed: Mapping[str, Any], protocol: ErrorTerm | None = None, *,
                     at: tuple[float, float, float, ContactModel]) -> None:
    """Refuse a target below the fixed error terms (one line, naming the fix):
    :class:`Unreachable` at ``at`` (``phi, eps, length, contact``)."""
    prot = protocol.value if protocol is not None else 0.0
    floor = quadrature(model.value, fs.value, prot)
    if floor < target:
        return
    def cause(what: str, term: ErrorTerm) -> str:
        # a measured term says so; another names the rule or the interpolation behind it
        how = term.where if term.where and term.status != "measured" else term.status
        return f"{what} error {100 * term.value:.2g} % ({how})"

    causes = []
    if set(ContactModel.SETTINGS) & set(fixed) or model.value >= max(fs.value, prot):
        causes.append(cause("model", model))
    if "length" in fixed or fs.value > max(model.value, prot):
        causes.append(cause("finite-size", fs))
    if protocol is not None and ({"strain_per_rate", "transient_strain", "preset"} & set(fixed)
                                 or prot > max(model.value, fs.value)):
        causes.append(cause("protocol", protocol))
    fix = [option(k).flag for k in (*ContactModel.SETTINGS, "length",
                                                "strain_per_rate", "transient_strain",
                                                "preset") if k in fixed]
    advice = (f"leave out {' '.join(fix)} or raise --target-error above {floor:.2g}" if fix
              else f"raise --target-error above {floor:.2g}")
    terms = {"model": model, "finite_size": fs}
    if protocol is not None:
        terms["protocol"] = protocol
    raise Unreachable(f"target_error = {target:g} is unreachable: the "
                      f"{' and '.join(causes) or 'fixed error terms'} alone reach "
                      f"{100 * floor:.2g} %; {advice}", *at, terms)


def _make_ladder(rates: Sequence[float], strain: float, transient: float, sample_every: int,
                 block_error: float, rule: LadderRule) -> LadderParams:
    """The planned ladder; adaptive rungs (``block_error > 0``) with the rule's chunk and
    largest strain."""
    return LadderParams(rates=tuple(rates), strain_per_rate=strain, sample_every=sample_every,
                        transient_strain=transient, block_error=block_error,
                        strain_chunk=rule.strain_chunk,
                        max_strain_per_rate=max(rule.strain_max, strain))
