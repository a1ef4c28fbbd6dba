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
  ``sqrt(bias^2 + noise^2)``, where it was measured at this point; between its
  calibrated points *interpolated* (:mod:`wetgran.target.interpolation`); elsewhere
  it is *estimated* as the largest ``|bias| + noise`` over the model's calibrated
  points, next to the banding boundary over those around the point
  (:meth:`ErrorModel.model_term`, :func:`wetgran.target.terms.local_bound`); the
  reference's own distance from a converged model (``reference.converged``) is
  added in quadrature (:meth:`ErrorModel.with_reference`);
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

# every public name of the target mode; ``__all__`` lists the principal ones
from .controller import (  # noqa: F401
    MAX_ROUNDS,
    Round,
    TargetResult,
    extrapolation_action,
    extrapolation_change,
    extrapolation_error,
    measure_to_target,
    sweep_to_target,
)
from .error_model import (  # noqa: F401
    ERROR_MODEL_FORMAT,
    ERROR_MODEL_VERSION,
    MIN_RATES,
    PRECISION_TERMS,
    RATE_TOLERANCE,
    SYSTEMATIC_TERMS,
    TERMS,
    BiasEntry,
    ContactModel,
    ErrorModel,
    ErrorTerm,
    LadderRule,
    load_error_model,
    quadrature,
)
from .planner import (  # noqa: F401
    COST_TIE,
    FINITE_SIZE_SHARE,
    MIN_SEEDS,
    MODEL_SHARE,
    PROTOCOL_SHARE,
    SYSTEMATICS,
    TARGET_FIXABLE,
    LadderOption,
    Plan,
    Unreachable,
    plan,
    rung_cost,
    seed_cost,
)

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
    "Unreachable",
    "load_error_model",
    "measure_to_target",
    "plan",
    "quadrature",
    "sweep_to_target",
]
