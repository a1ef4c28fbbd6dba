"""Calibration of the target mode's error model: runs, reduction, error model.

One command declares the L = 20 calibration study, runs what is not stored yet
(through :func:`wetgran.measure.measure`, one measurement per study, resumable:
stored runs are never recomputed) and reduces the stored runs to the error model
of :mod:`wetgran.target` (schema in ``docs/reference/error_model.md``)::

    nice .venv/bin/python benchmarks/bench_calibration.py --jobs 2          # run + reduce
    .venv/bin/python benchmarks/bench_calibration.py --reduce-only --out /tmp/cal.h5

The studies (``STUDIES``; the names are those of ``cal.sh``, and the
runs have the same ids as ``wetgran measure`` with the same options) at the
points phi = 0.8, eps = 0.01 and phi = 0.7, eps = 0.05, L = 20:

* ``ref_quick``: the reference model, Gear dt 0.001, C 300, quick ladder, 16 seeds
  (32 at phi 0.7, see SEEDS);
* candidate models on the quick ladder: ``cheap_quick`` ("soft", Verlet C 100
  dt 0.002, 16 seeds; 48 at phi 0.7), ``default_quick`` (Verlet C 300 dt 0.001, 8 seeds),
  ``soft30`` (C 30 dt 0.004, 8 seeds), ``soft10`` (C 10 dt 0.008, 8 seeds); a
  model with a run stopped by a run guard at any point is not a candidate;
* ``soft_s1``: the soft model on the target mode's first ladder (strain 1 per
  rate, transient 0.25, a sample every 0.1 tau; 16 seeds), for the seed scatter
  (``cal.sh``'s ``cheap_s1`` sampled every 0.2 tau and stopped: too few samples);
* ``cheap_L40``: the soft model at L = 40 (4 seeds; 16 at phi 0.7), for the finite-size term;
* ``reflong``: the independent long reference (Gear C 300, rates 0.05 ... 0.0024,
  strain 4 per rate, transient 1, 8 seeds), used by ``bench_target.py``;
* at the phase diagram's 14 other points with a yield stress (``GRID_SOFT``,
  ``GRID_DEFAULT``): ``ref_quick`` (12 seeds: the first 12 runs of the point's
  measurement with the reference model, same ids), the model of the earlier soft
  grid on the quick ladder (``cheap_quick`` or ``default_quick``, 8 seeds, the ids of
  that grid's runs) and the same at L = 40 (``cheap_L40`` or ``default_L40``, 3 seeds);
* ``stiff_quick``: C 1000 at dt 0.0005 (Verlet, 8 seeds) at ``CONVERGED_POINTS``,
  for the reference's own distance from a converged model;
* on the extendable ladder (``EXT``: the target mode's rates, extended while the slowest
  rate moves sigma_y; record studies, whose runs are those of the stored measurement
  ``/measurements/<key>`` of a ``wetgran measure`` call, :class:`RecordStudy`):
  ``ref_ext`` (the published points' runs), ``stiff_ext`` (C 1000) and ``ref_ext_L40``;
  and ``ref_L40``, the reference at L = 40 on the quick ladder: the model and finite-size
  terms where the quick-ladder studies left them unmeasured.

The runs files of the first calibration (the first two points) are gone; their rows
are in ``benchmarks/results/bench_calibration.json``, and ``--rows-from`` carries them into
a new reduction (a study is taken from the table only when its runs are not all in the
given runs files and the table's row has its seeds and settings)::

    .venv/bin/python benchmarks/bench_calibration.py --reduce-only --out grid_0.62_0.01.h5 \
        --runs-from grid_*.h5 stiff.h5 --rows-from benchmarks/results/bench_calibration.json

Reduction (every number with its seeds; relative numbers are fractions of sigma_y):

* model bias: ``sigma_y(model) / sigma_y(ref_quick) - 1`` at each point, noise
  ``sqrt((err/sigma_y)^2 + (err_ref/sigma_y_ref)^2)``, ``measured: true``;
* ``cpu_per_atom_step``: sum of ``cpu_time`` over the model's finished L = 20
  runs divided by the sum of atoms x time steps (``LadderParams.steps_at``);
* finite size: ``sigma_y(L 20) / sigma_y(L 40) - 1`` with the soft model, the
  same noise rule;
* ladder (protocol) bias, ``ladder_bias``: per point and per calibrated ladder other
  than the reference ladder (``reference.strain_per_rate``, ``transient_strain``: the
  quick preset's 2 and 0.5), ``sigma_y(ladder) / sigma_y(quick ladder) - 1`` with the
  same model (``soft_s1`` against ``cheap_quick``), the same noise rule; a ladder of
  other rates (``reflong``: down to 0.0024) is no entry: its difference mixes the
  extrapolation with the protocol, and it is ``bench_target.py``'s independent check;
* seed scatter: ``err x sqrt(n) / sigma_y`` of the soft model's ladders (the
  target mode's ladder first: the planner uses the first entry at a point);
* a model with a run stopped by a run guard is written with ``"stable": false``
  and no bias (the planner never chooses it and refuses it when fixed);
* ``ladder.block_factor``: the median blocking error of a rung at ``strain_min``
  (the larger of the ``Sxy`` and pressure means, what the adaptive rungs test)
  over one seed's relative error of sigma_y on the same ladder (``soft_s1``), the
  smaller of the two points;
* ``reference.converged``: the reference's own distance from the converged
  contact model, ``stiff_quick / ref_quick - 1`` per point (the model-bias noise
  rule); **estimated** from the exploratory runs while no ``stiff_quick`` is stored.

Writes ``workflow/wetgran/data/error_model.json`` (``--model-out``), the table
``benchmarks/results/bench_calibration.json`` (every study: sigma_y, error, seeds,
flags, CPU seconds; the machine, versions and commit), both atomically, and the
generated per-point tables ``benchmarks/results/bench_calibration.md``
(``--markdown-out``); the curated page that cites them is
``docs/validation/calibration.md``, which a rerun does not touch.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from bench_pair import RESULTS as RESULTS_DIR
from bench_pair import machine, portable_path

from wetgran.measure import Measurement, StatePoint, aggregate, measure, run_params
from wetgran.params import LadderParams, RunParams, preset
from wetgran.phase_data import write_json_atomic
from wetgran.reduce.scaling import ScalingFit, fit_eq7, fit_eq7_free
from wetgran.storage import MEASUREMENTS, ResultsFile, ResultsFileError
from wetgran.target import ERROR_MODEL_FORMAT, ERROR_MODEL_VERSION, ContactModel, ErrorModel
from wetgran.versions import versions

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RUNS = HERE / "calibration_runs.h5"
RESULTS = RESULTS_DIR / "bench_calibration.json"
MARKDOWN = RESULTS_DIR / "bench_calibration.md"
"""The generated tables (not a docs page: ``docs/validation/calibration.md`` cites them)."""
MODEL_OUT = ROOT / "workflow" / "wetgran" / "data" / "error_model.json"

POINTS = ((0.8, 0.01), (0.7, 0.05))
"""The points of the first calibration (every study of it, see :func:`studies`)."""
LENGTH = 20.0
GRID_SOFT = ((0.62, 0.01), (0.66, 0.01), (0.7, 0.01), (0.74, 0.01), (0.74, 0.05),
             (0.74, 0.1), (0.78, 0.01), (0.78, 0.05), (0.78, 0.1), (0.8, 0.05), (0.82, 0.01))
GRID_DEFAULT = ((0.8, 0.1), (0.82, 0.05), (0.82, 0.1))
"""The other points of the phase diagram (``docs/data/phase_diagram.json``) that
have a yield stress, by the contact model they were measured with: the soft model, and
the default model (C 300 dt 0.001: C 100 breaks the overlap guard at the three densest
wet points).  Each gets the grid studies of :func:`studies`."""
GRID_GEAR = ((0.7, 0.1),)
"""Points of the phase diagram with a yield stress that only the reference model has: the
soft grid flagged shear bands there, the reference (10 seeds, the published point's runs,
``ref_quick``) does not.  Only the model term (``stiff_quick``) is calibrated there."""
GRID_GEAR_SEEDS = 10
GRID_SEEDS = {"ref": 12, "model": 8, "large": 3}
"""Seeds of the grid studies: the reference (Gear; its first 12 seeds are the runs of the
phase diagram's points, which are measured with the reference model), the soft or default
model that the earlier grid used (8) and that model at L = 40 (3)."""
GRID_MODEL_SEEDS: dict[tuple[float, float], int] = {}
"""Exceptions to ``GRID_SEEDS["model"]`` by point (none)."""
QUICK = preset("quick")
S1 = LadderParams(**{**QUICK.to_dict(), "strain_per_rate": 1.0, "transient_strain": 0.25,
                     "sample_every": 50})
"""The target mode's first ladder for the soft model: strain 1, transient 0.25, a sample
every 0.1 tau (50 steps at dt 0.002).  ``cal.sh``'s ``cheap_s1`` kept the quick preset's
100 steps: 25 samples after the transient at the fast rate, below the 32 the analysis
needs, so it stopped with exit 2 and stored nothing."""
LONG = LadderParams(**{**QUICK.to_dict(),
                       "rates": (0.05, 0.0302, 0.0182, 0.011, 0.00663, 0.004, 0.0024),
                       "strain_per_rate": 4.0, "transient_strain": 1.0, "sample_every": 200})


def _model(name: str, integrator: str, dt: float, C: float) -> ContactModel:
    """A contact model of the study (``name`` as in the error model), n = 1/2; its cost
    per atom-step is what the study measures, so it is NaN here."""
    return ContactModel(name, integrator, dt, C, 0.5, cpu_per_atom_step=math.nan)


def _settings(m: ContactModel) -> dict[str, Any]:
    """The settings of a model, for the JSON files."""
    return {"integrator": m.integrator, "dt": m.dt, "C": m.C, "exponent": m.exponent}


GEAR = _model("gear", "gear", 0.001, 300.0)
SOFT = _model("soft", "verlet", 0.002, 100.0)
DEFAULT = _model("default", "verlet", 0.001, 300.0)
SOFT30 = _model("soft30", "verlet", 0.004, 30.0)
SOFT10 = _model("soft10", "verlet", 0.008, 10.0)
STIFF = _model("stiff", "verlet", 0.0005, 1000.0)
HERTZ = ContactModel("hertz", "verlet", 0.001, 1e5, 1.5, cpu_per_atom_step=math.nan)
"""The Hertz law, n = 3/2 (C 1e5, dt 0.001: an exploratory run), against the paper's
n = 1/2 reference: how much B depends on the force law."""
"""The converged model's stand-in: C 1000 at dt 0.0005 (the exploratory runs: C 3000 at dt
0.0002 gives the same sigma_y at phi 0.8, eps 0.01), for ``reference.converged``."""
REFERENCE = GEAR
CANDIDATES = (SOFT, DEFAULT, SOFT30, SOFT10)
MODEL_PREFIX = {"soft": ("cheap_quick", "cheap_L40"), "default": ("default_quick", "default_L40")}
"""Study prefixes of a model on the quick ladder at L = 20 and at L = 40."""


@dataclass(frozen=True)
class Study:
    """One measurement of the calibration: a model, a ladder, seeds at one point."""

    prefix: str
    phi: float
    eps: float
    model: ContactModel
    ladder: LadderParams
    seeds: int
    length: float = LENGTH

    @property
    def name(self) -> str:
        """E.g. ``ref_quick_0.8_0.01`` (the names of ``cal.sh``)."""
        return f"{self.prefix}_{self.phi:g}_{self.eps:g}"

    @property
    def point(self) -> StatePoint:
        """The state point."""
        return StatePoint(self.phi, self.eps, self.length)

    def runs(self) -> list[RunParams]:
        """The run parameters, seeds 1..n (the ids ``wetgran measure`` gives them)."""
        return [run_params(self.point, seed, self.ladder, self.model.model_params(),
                            self.model.integration()) for seed in range(1, self.seeds + 1)]

    def runs_in(self, results: Runs) -> list[RunParams] | None:
        """The study's runs (:meth:`runs`; the stored files are not needed)."""
        return self.runs()


@dataclass(frozen=True)
class RecordStudy(Study):
    """A study whose runs are those of one stored measurement: a ``wetgran measure
    --target-error`` call on the extendable ladder (:meth:`command`), whose controller
    chooses the rates (and may add seeds), so that no fixed ladder gives its run ids.

    Its runs are the ``run_ids`` of ``/measurements/<key>`` in the first runs file that
    holds the point measured with this model at this length; ``seeds`` is the minimum it
    asks for.  :func:`run` writes each such study into its own file, ``<out>_<name>.h5``
    (the measurement's key is the point's, the same for every model).
    """

    max_cpu_hours: float = 0.5
    """The budget of its ``wetgran measure`` line (:meth:`command`)."""

    def runs_in(self, results: Runs) -> list[RunParams] | None:
        """The runs of the stored measurement, or ``None`` while there is none."""
        return results.measured_runs(self.point.key, self.model, self.ladder)

    def runs(self) -> list[RunParams]:
        raise TypeError(f"{self.name}: the runs of a record study are those of its stored "
                        "measurement: use runs_in(results)")

    def command(self, out: Path, jobs: int) -> list[str]:
        """The ``wetgran measure`` line of the study: the published points' options, with
        the study's model, box, minimum seeds and budget (the lines its runs were made with)."""
        lad, m = self.ladder, self.model
        return ["wetgran", "measure", "--phi", f"{self.phi:g}", "--eps", f"{self.eps:g}",
                "--target-error", "0.05", "--integrator", m.integrator, "--dt", f"{m.dt:g}",
                "--C", f"{m.C:g}", "--length", f"{self.length:g}",
                "--strain-per-rate", f"{lad.strain_per_rate[0]:g}",
                "--transient-strain", f"{lad.transient_strain:g}",
                "--sample-every", f"{lad.sample_every:d}", "--first-seed", "1",
                "--min-seeds", f"{self.seeds:d}", "--systematics", "report",
                "--max-cpu-hours", f"{self.max_cpu_hours:g}", "--dump-frames", "20",
                "--out", str(out), "--jobs", str(jobs)]


SEEDS = {(0.8, 0.01): (16, 16, 4), (0.7, 0.05): (32, 48, 16)}
"""Seeds of ref_quick, cheap_quick and cheap_L40 per point: phi 0.7, eps 0.05 has a
seed scatter of about 19 % per seed (quick ladder), so 16 seeds left the soft model's
bias (-5.1 +- 4.8 %) and the finite-size term (+10 +- 16 %) unresolved;
``cal2.sh`` added seeds there (ids as ``wetgran measure --seeds N`` gives them)."""


def studies() -> list[Study]:
    """The calibration, in the order of ``cal.sh`` (the long references last)."""
    out: list[Study] = []
    for phi, eps in POINTS:
        n_ref, n_soft, _ = SEEDS[(phi, eps)]
        out += [Study("ref_quick", phi, eps, REFERENCE, QUICK, n_ref),
                Study("cheap_quick", phi, eps, SOFT, QUICK, n_soft)]
    for phi, eps in POINTS:
        out += [Study("soft_s1", phi, eps, SOFT, S1, 16),
                Study("default_quick", phi, eps, DEFAULT, QUICK, 8),
                Study("cheap_L40", phi, eps, SOFT, QUICK, SEEDS[(phi, eps)][2], length=40.0),
                Study("soft30", phi, eps, SOFT30, QUICK, 8),
                Study("soft10", phi, eps, SOFT10, QUICK, 8)]
    for phi, eps in POINTS:
        out.append(Study("reflong", phi, eps, REFERENCE, LONG, 8))
    for model, grid in ((SOFT, GRID_SOFT), (DEFAULT, GRID_DEFAULT)):
        own, large = MODEL_PREFIX[model.name]
        for phi, eps in grid:
            n_model = GRID_MODEL_SEEDS.get((phi, eps), GRID_SEEDS["model"])
            out += [Study("ref_quick", phi, eps, REFERENCE, QUICK, GRID_SEEDS["ref"]),
                    Study(own, phi, eps, model, QUICK, n_model),
                    Study(large, phi, eps, model, QUICK, GRID_SEEDS["large"], length=40.0)]
    for phi, eps in GRID_GEAR:
        out.append(Study("ref_quick", phi, eps, REFERENCE, QUICK, GRID_GEAR_SEEDS))
    for phi, eps in CONVERGED_POINTS:
        out.append(Study("stiff_quick", phi, eps, STIFF, QUICK,
                         CONVERGED_SEEDS_AT.get((phi, eps), CONVERGED_SEEDS)))
    for phi, eps in HERTZ_POINTS:
        out.append(Study("hertz_quick", phi, eps, HERTZ, QUICK, CONVERGED_SEEDS))
    for phi, eps in EXT_POINTS:
        out.append(RecordStudy("ref_ext", phi, eps, REFERENCE, EXT, GRID_SEEDS["ref"]))
    for phi, eps in EXT_CONVERGED_POINTS:
        out.append(RecordStudy("stiff_ext", phi, eps, STIFF, EXT, CONVERGED_SEEDS))
    for phi, eps in EXT_LARGE_POINTS:
        out.append(RecordStudy("ref_ext_L40", phi, eps, REFERENCE, EXT, GRID_SEEDS["large"],
                               length=40.0, max_cpu_hours=0.3))
    for phi, eps in REF_LARGE_POINTS:
        out.append(Study("ref_L40", phi, eps, REFERENCE, QUICK, GRID_SEEDS["large"],
                         length=40.0))
    return out


EXT = LadderParams(**{**QUICK.to_dict(), "sample_every": 200})
"""The extendable ladder of the phase diagram's points that missed on the quick ladder
(``--strain-per-rate 2 --transient-strain 0.5 --sample-every 200``, no preset): the
target mode's rates (x0.6 from 0.05), extended while the slowest rate moves sigma_y.
Only its strain, transient and sampling identify a :class:`RecordStudy`'s runs."""
EXT_POINTS = ((0.74, 0.01), (0.74, 0.1), (0.82, 0.05))
"""The published points measured on :data:`EXT` (``ref_ext``: the reference, 12 seeds,
the runs of the point's exported command)."""
EXT_CONVERGED_POINTS = ((0.74, 0.01), (0.74, 0.1))
"""Where ``stiff_ext`` (C 1000, dt 0.0005, 8 seeds, on :data:`EXT`) measures the
reference's distance from converged: the two points whose reference has no sigma_y on
the quick ladder (no plateau at phi 0.74, eps 0.01; not run at eps 0.1).  (phi 0.82,
eps 0.05 has it on the quick ladder, ``stiff_quick``.)"""
EXT_LARGE_POINTS = ((0.74, 0.1),)
"""Where ``ref_ext_L40`` (the reference at L = 40 on :data:`EXT`, 3 seeds) measures the
finite-size term: the soft model's L = 40 seed broke the overlap guard there."""
REF_LARGE_POINTS = ((0.78, 0.1), (0.7, 0.1))
"""Where ``ref_L40`` (the reference at L = 40, quick ladder, 3 seeds) measures the
finite-size term: a soft L = 20 seed broke the overlap guard at phi 0.78, and phi 0.7,
eps 0.1 has no other model (``GRID_GEAR``)."""
FINITE_PAIRS = (("gear", "ref_ext", "ref_ext_L40"), ("gear", "ref_quick", "ref_L40"),
                *((name, own, large) for name, (own, large) in MODEL_PREFIX.items()))
"""The finite-size pairs (model, L 20 study, L 40 study), the reference's first: the
planner uses the first entry at a point, and the published points are the reference's."""
CONVERGED_PAIRS = (("stiff_quick", "ref_quick", "quick"), ("stiff_ext", "ref_ext", "extendable"))
"""The converged-model pairs (C 1000 study, reference study, ladder)."""


CONVERGED_POINTS = ((0.74, 0.01), (0.74, 0.05), (0.8, 0.01), (0.82, 0.1), (0.82, 0.05),
                    (0.8, 0.1), (0.82, 0.01), (0.78, 0.1), (0.8, 0.05), (0.78, 0.05),
                    (0.78, 0.01), (0.7, 0.01), (0.7, 0.05), (0.7, 0.1))
"""Where the reference's distance from the converged model is measured (``stiff_quick``
against ``ref_quick``, 8 seeds), and the Hertz law's (``hertz_quick``): the point of the
largest soft-model bias at eps 0.01 (+7 % at phi 0.74), a middle one, the first
calibration's point and the highest pressure, then (C 300 is 22 % below C 1000 at the
highest pressure) every other point with a yield stress on the quick ladder, densest
first, so that the model term is measured, not estimated, wherever the phase diagram has a
number (not at phi 0.74, eps 0.1 and 0.01, whose reference runs are on the extendable
ladder: ``stiff_ext``), last phi 0.7, eps 0.05 with 30 seeds (19 % scatter per seed: 8
resolve nothing).  (The reference bands at phi 0.62 and 0.66, eps 0.01, where the soft
model does not: no bias can be measured there.)"""
HERTZ_POINTS = CONVERGED_POINTS[:4]
"""Where the Hertz law (``hertz_quick``) is measured."""
CONVERGED_SEEDS = 8
CONVERGED_SEEDS_AT = {(0.7, 0.05): 30}
"""Exceptions to ``CONVERGED_SEEDS`` by point: the published point's 30 seeds."""


def calibrated_points() -> list[tuple[float, float]]:
    """Every point of the calibration, the first two and the grid's (the reference-only
    points, ``GRID_GEAR``, last)."""
    return [*POINTS, *GRID_SOFT, *GRID_DEFAULT, *GRID_GEAR]


CONVERGED = {
    "value": 0.1115 / 0.1131 - 1,
    "noise": max(math.hypot(0.0017 / 0.1115, 0.0016 / 0.1131),
                 math.hypot(0.0018 / 0.1115, 0.0016 / 0.1131)),
    "measured": False,
    "source": "estimated, not run by this calibration: exploratory runs at phi 0.8, eps 0.01, "
              "L 20, quick ladder, seeds 1-4, Verlet: C = 1000 (dt 0.0005) and C = 3000 "
              "(dt 0.0002) give 0.1115 +- 0.0017 and 0.1115 +- 0.0018 against 0.1131 +- "
              "0.0016 at C = 300; value 0.1115/0.1131 - 1, noise the larger "
              "sqrt(sum of squared relative errors) (the same seeds: an upper bound); "
              "nothing known at phi 0.7, eps 0.05",
}
"""The reference's own distance from the converged contact model (C -> infinity)."""

LADDER_RULE = {"fast": 0.05, "ratio": 0.6, "initial_lowest": 0.00663, "floor": 0.001,
               "strain_min": S1.strain_per_rate[0], "transient": S1.transient_strain,
               "strain_chunk": 0.5, "strain_max": 4.0, "sample_time": 0.1}
"""The target mode's ladder rule; its first rungs are the ``soft_s1`` ladder."""


# ------------------------------------------------------------------ reduction


def _steps(p: RunParams) -> int:
    """Time steps of a fixed-strain run (every rung at its strain)."""
    lad = p.ladder
    return sum(lad.steps_at(r, p.integration.dt_at(r)) for r in lad.rates)


class Runs:
    """Stored runs read from several results files (the first that holds a run wins).

    Quacks like the read side of :class:`~wetgran.storage.ResultsFile` for
    :func:`wetgran.measure.aggregate` (``has_run``, ``read_run``).
    """

    def __init__(self, files: Sequence[ResultsFile]) -> None:
        self.files = tuple(files)
        self._ids = [f.finished_runs() | f.failed_runs() if f.exists() else set()
                     for f in self.files]

    @property
    def names(self) -> list[str]:
        """The file names, for the records."""
        return [f.path.name for f in self.files]

    def _file(self, run_id: str) -> ResultsFile | None:
        return next((f for f, ids in zip(self.files, self._ids, strict=True) if run_id in ids),
                    None)

    def has_run(self, run_id: str) -> bool:
        """Whether any file holds the run."""
        return self._file(run_id) is not None

    def read_run(self, run_id: str) -> dict[str, Any]:
        """The run from the first file that holds it."""
        f = self._file(run_id)
        if f is None:
            raise KeyError(f"run {run_id} is in none of {self.names}")
        return f.read_run(run_id)

    def measured_runs(self, key: str, model: ContactModel, ladder: LadderParams
                      ) -> list[RunParams] | None:
        """The runs of the measurement ``key`` in the first file whose runs of it are of
        ``model`` (:meth:`ContactModel.matches`: integrator, dt and its scaling, C, n) with
        the strain, transient and sampling of ``ladder``; ``None`` if no file holds one."""
        for f in self.files:
            if not f.exists():
                continue
            try:
                ids = json.loads(f.read_group(f"{MEASUREMENTS}/{key}")["run_ids"])
            except (ResultsFileError, KeyError):
                continue
            if not ids or not all(self.has_run(i) for i in ids):
                continue
            runs = [RunParams.from_dict(self.read_run(i)["params"]) for i in ids]
            first = runs[0]
            integ = first.integration
            same_model = model.matches({
                "integrator": integ.integrator, "dt": integ.dt, "dt_rate": integ.dt_rate,
                "dt_exponent": integ.dt_exponent, "C": first.model.C,
                "exponent": first.model.exponent})
            same_ladder = (first.ladder.strain_per_rate[0] == ladder.strain_per_rate[0]
                           and first.ladder.transient_strain == ladder.transient_strain
                           and first.ladder.sample_every == ladder.sample_every)
            if same_model and same_ladder:
                return runs
        return None


def reduce_study(s: Study, results: Runs) -> dict[str, Any] | None:
    """The row of one study, or ``None`` while any of its runs is not stored.

    CPU time counts the runs that stored ``cpu_time`` (runs copied from before it
    was recorded have none); ``cpu_per_atom_step`` uses the finished ones among them.
    """
    runs = s.runs_in(results)
    if runs is None or not all(results.has_run(p.run_id) for p in runs):
        return None
    m: Measurement = aggregate(s.point, runs, results)  # type: ignore[arg-type]
    cpu = cpu_ok = atom_steps = 0.0
    failed = timed = 0
    block: list[float] = []
    for p in runs:
        data = results.read_run(p.run_id)["data"]
        block += _block_errors(data["summary"]) if data.get("status") != "failed" else []
        bad = data.get("status") == "failed"
        failed += bad
        if data.get("cpu_time") is None:
            continue
        timed += 1
        cpu += float(data["cpu_time"])
        if not bad:
            cpu_ok += float(data["cpu_time"])
            atom_steps += int(data["n_atoms"]) * _steps(p)
    sy, err = m.yield_stress.sigma_y, m.yield_stress.sigma_y_err
    n = len(runs)
    row: dict[str, Any] = {
        "name": s.name, "phi": s.phi, "eps": s.eps, "length": s.length,
        "model": s.model.name, **_settings(s.model),
        "rates": [float(r) for r in runs[0].ladder.rates],
        "strain_per_rate": runs[0].ladder.strain_per_rate[0],
        "transient_strain": runs[0].ladder.transient_strain, "seeds": n,
        "sigma_y": sy if math.isfinite(sy) else None,
        "sigma_y_err": err if math.isfinite(err) else None,
        "rel_err": err / sy if math.isfinite(sy) and sy > 0 else None,
        "rel_sd_per_seed": err * math.sqrt(n) / sy if math.isfinite(sy) and sy > 0 else None,
        "flags": list(m.flags), "failed_runs": failed, "timed_runs": timed, "cpu_s": cpu,
        "cpu_s_finished": cpu_ok, "atom_steps_finished": atom_steps,
        "cpu_per_atom_step": cpu_ok / atom_steps if atom_steps else None,
        "rung_block_error": float(np.median(block)) if block else None,
        "run_ids": [p.run_id for p in runs],
    }
    return row


def _block_errors(summary: Mapping[str, Any]) -> list[float]:
    """Per rung: the larger relative blocking error of the ``Sxy`` and pressure means
    (the quantity the adaptive rungs test; the pressure's as the mean of the
    ``Sxx`` and ``Syy`` errors, which are strongly correlated)."""
    sxy = np.abs(np.asarray(summary["Sxy"], dtype=float))
    p = (np.asarray(summary["Sxx"], dtype=float) + np.asarray(summary["Syy"], dtype=float)) / 2
    e_p = (np.asarray(summary["Sxx_err"], dtype=float)
           + np.asarray(summary["Syy_err"], dtype=float)) / 2
    out = np.maximum(np.asarray(summary["Sxy_err"], dtype=float) / sxy, e_p / np.abs(p))
    return [float(x) for x in out if np.isfinite(x)]


def _usable(row: Mapping[str, Any] | None) -> bool:
    return bool(row) and row["sigma_y"] is not None and row["failed_runs"] == 0


def _bias(row: Mapping[str, Any], ref: Mapping[str, Any]) -> tuple[float, float]:
    """``row / ref - 1`` and ``sqrt(rel_err^2 + rel_err_ref^2)``."""
    return row["sigma_y"] / ref["sigma_y"] - 1, math.hypot(row["rel_err"], ref["rel_err"])


def converged(rows: Mapping[str, Mapping[str, Any] | None]) -> dict[str, Any]:
    """``reference.converged``: ``stiff_quick / ref_quick - 1`` at each point where both are
    stored (the same noise rule as a model bias), or the estimate :data:`CONVERGED` while
    none is."""
    points: list[dict[str, Any]] = []
    for conv, against, ladder in CONVERGED_PAIRS:
        for phi, eps in (*CONVERGED_POINTS, *EXT_CONVERGED_POINTS):
            ref = rows.get(f"{against}_{phi:g}_{eps:g}")
            stiff = rows.get(f"{conv}_{phi:g}_{eps:g}")
            done = any((e["phi"], e["eps"]) == (phi, eps) for e in points)
            if _usable(ref) and _usable(stiff) and not done:
                value, noise = _bias(stiff, ref)
                points.append({"phi": phi, "eps": eps, "length": LENGTH, "value": value,
                               "noise": noise, "seeds": stiff["seeds"],
                               "against_seeds": ref["seeds"], "ladder": ladder,
                               "measured": True})
    if not points:
        return CONVERGED
    return {"model": {**_settings(STIFF), "name": STIFF.name}, "measured": True,
            "points": points,
            "source": f"measured: sigma_y of {STIFF.describe()} over sigma_y of the reference "
                      f"- 1, {CONVERGED_SEEDS} seeds, at {len(points)} point(s) (quick ladder; "
                      "the extendable ladder where the reference has no sigma_y on the quick "
                      "one: each point's 'ladder'); "
                      "elsewhere the largest |bias| + noise over them (estimated); the exploratory "
                      "runs give C 3000 (dt 0.0002) = C 1000 (dt 0.0005) within 1.6 % at phi "
                      "0.8, eps 0.01"}


def error_model(rows: Mapping[str, Mapping[str, Any] | None], source: str) -> dict[str, Any]:
    """The error model (``docs/reference/error_model.md``) from the rows of :func:`reduce_study`."""
    def row(prefix: str, phi: float, eps: float) -> Mapping[str, Any] | None:
        return rows.get(f"{prefix}_{phi:g}_{eps:g}")

    by_model = {"gear": "ref_quick", "soft": "cheap_quick", "default": "default_quick",
                "soft30": "soft30", "soft10": "soft10", "hertz": "hertz_quick"}
    models: list[dict[str, Any]] = []
    unstable: list[tuple[ContactModel, list[Mapping[str, Any]]]] = []
    for mod in (SOFT, DEFAULT, SOFT30, SOFT10, HERTZ, GEAR):
        mine = [r for r in rows.values() if r and r["model"] == mod.name and r["length"] == LENGTH]
        atom_steps = sum(r["atom_steps_finished"] for r in mine)
        if mine and any(r["failed_runs"] for r in mine):
            unstable.append((mod, mine))
            continue
        if not mine or not atom_steps:
            continue  # not calibrated yet
        bias = []
        for phi, eps in calibrated_points():
            ref, r = row("ref_quick", phi, eps), row(by_model[mod.name], phi, eps)
            if mod is REFERENCE and not _usable(ref):  # the reference on the extendable ladder
                ref = r = row("ref_ext", phi, eps)
            if not (_usable(ref) and _usable(r)):
                continue
            value, noise = (0.0, 0.0) if mod is REFERENCE else _bias(r, ref)
            bias.append({"phi": phi, "eps": eps, "length": LENGTH, "value": value,
                         "noise": noise, "seeds": r["seeds"], "measured": True})
        if not bias:
            continue
        models.append({"name": mod.name, **_settings(mod),
                       "cpu_per_atom_step": sum(r["cpu_s_finished"] for r in mine) / atom_steps,
                       "measured": True, "bias": bias,
                       **({"note": "the reference itself (bias 0 by definition); its distance "
                                   "from converged is reference.converged"}
                          if mod is REFERENCE else {})})
    same = {m["integrator"]: m["cpu_per_atom_step"] for m in models if m["dt"] == DEFAULT.dt}
    for mod, mine in unstable:  # recorded so that the planner refuses them (stable: false)
        failed = "; ".join(f"{r['failed_runs']} of {r['seeds']} seeds at phi {r['phi']:g}, "
                           f"eps {r['eps']:g} ({r['flags'][0]})" for r in mine if r["failed_runs"])
        models.append({"name": mod.name, **_settings(mod), "stable": False, "measured": True,
                       "cpu_per_atom_step": same.get(mod.integrator, math.nan),
                       "note": f"fails the run guards: {failed}; cpu_per_atom_step is that of "
                               f"the {mod.integrator} model at dt {DEFAULT.dt:g} (estimated)",
                       "bias": []})
    finite, scatter = [], []
    for phi, eps in calibrated_points():
        for name, own, large in FINITE_PAIRS:
            small, big = row(own, phi, eps), row(large, phi, eps)
            if _usable(small) and _usable(big):
                value, noise = _bias(small, big)
                finite.append({"phi": phi, "eps": eps, "length": LENGTH,
                               "against": big["length"], "value": value, "noise": noise,
                               "seeds": big["seeds"], "model": name, "measured": True})
    for phi, eps in POINTS:  # the seed scatter of the first calibration only
        for prefix in ("soft_s1", "cheap_quick"):  # the target ladder's scatter first
            r = row(prefix, phi, eps)
            if _usable(r):
                scatter.append({"phi": phi, "eps": eps, "length": LENGTH,
                                "strain_per_rate": r["strain_per_rate"],
                                "transient_strain": r["transient_strain"],
                                "rel_sd": r["rel_sd_per_seed"], "seeds": r["seeds"],
                                "model": "soft", "study": r["name"], "measured": True})
    # the ladder (protocol) bias: a ladder of the quick rates with another strain per
    # rate or transient against the quick ladder of the same model, point and box
    ref_ladder = (QUICK.strain_per_rate[0], QUICK.transient_strain)
    ladder_bias = []
    for r in rows.values():
        if not (_usable(r) and r["length"] == LENGTH and r["rates"] == list(QUICK.rates)):
            continue
        if (r["strain_per_rate"], r["transient_strain"]) == ref_ladder:
            continue
        quick = [q for q in rows.values() if _usable(q) and q["model"] == r["model"]
                 and (q["phi"], q["eps"], q["length"]) == (r["phi"], r["eps"], r["length"])
                 and q["rates"] == r["rates"]
                 and (q["strain_per_rate"], q["transient_strain"]) == ref_ladder]
        if not quick:
            continue
        value, noise = _bias(r, quick[0])
        ladder_bias.append({"phi": r["phi"], "eps": r["eps"], "length": LENGTH,
                            "strain_per_rate": r["strain_per_rate"],
                            "transient_strain": r["transient_strain"], "value": value,
                            "noise": noise, "seeds": r["seeds"],
                            "against_seeds": quick[0]["seeds"], "model": r["model"],
                            "study": r["name"], "against_study": quick[0]["name"],
                            "measured": True})
    # block_factor: the rungs' blocking error at strain_min over one seed's relative
    # error of sigma_y at the same strain (target ladder, soft model); the smallest over
    # the points, so that a rung stops at strain_min only where a seed is as precise as
    # the planner predicts
    ratios = [r["rung_block_error"] / r["rel_sd_per_seed"] for phi, eps in POINTS
              if _usable(r := row("soft_s1", phi, eps)) and r["rung_block_error"]]
    ladder = {**LADDER_RULE, **({"block_factor": round(min(ratios), 2)} if ratios else {})}
    return {
        "format": ERROR_MODEL_FORMAT, "format_version": ERROR_MODEL_VERSION, "measured": True,
        "source": source,
        "reference": {**_settings(REFERENCE), "ladder": "quick preset (rates 0.05 ... 0.004, "
                      "strain 2 per rate, transient 0.5), 16 seeds (32 at phi 0.7)",
                      "length": LENGTH,
                      "converged": converged(rows),
                      "strain_per_rate": ref_ladder[0], "transient_strain": ref_ladder[1]},
        "models": models, "finite_size": finite, "seed_scatter": scatter,
        "ladder_bias": ladder_bias,
        "ladder": ladder,
    }


def table_rows(path: Path | None) -> dict[str, dict[str, Any]]:
    """The study rows of an earlier table (``--rows-from``), by study name."""
    if path is None:
        return {}
    doc = json.loads(path.read_text())
    return {n: dict(r) for n, r in doc.get("studies", {}).items() if r}


def reduce(results: Runs, model_out: Path, results_out: Path,
           earlier: Mapping[str, Mapping[str, Any]] | None = None,
           earlier_name: str = "", markdown_out: Path | None = None) -> dict[str, Any]:
    """Reduce the stored runs; write the error model and the table; return the rows.

    A study whose runs are not all stored takes its row from ``earlier`` (the table of an
    earlier reduction, ``--rows-from``) when that row has the study's seeds and settings:
    the runs files of the first calibration are gone, its table is what is left of them.
    """
    all_studies = studies()
    rows = {s.name: reduce_study(s, results) for s in all_studies}
    carried = []
    for s in all_studies:
        old = (earlier or {}).get(s.name)
        seeds_ok = old and (old["seeds"] >= s.seeds if isinstance(s, RecordStudy)
                            else old["seeds"] == s.seeds)
        if rows[s.name] is None and old and seeds_ok and \
                old["length"] == s.length and old["dt"] == s.model.dt and old["C"] == s.model.C:
            rows[s.name] = {**old, "from_table": earlier_name}
            carried.append(s.name)
    done = [n for n, r in rows.items() if r]
    missing = [n for n, r in rows.items() if not r]
    unstable = sorted({r["model"] for r in rows.values() if r and r["failed_runs"]})
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    files = " --runs-from ".join(results.names)
    source = (f"python benchmarks/bench_calibration.py --reduce-only --out {files} "
              + (f" --rows-from {earlier_name}" if earlier_name else "")
              + f" ({date}, wetgran {versions().get('wetgran', '?')}): L = 20 calibration at "
              f"{len(calibrated_points())} points against Gear dt 0.001 C 300 (quick ladder; "
              f"16 and 32 seeds at phi 0.8, eps 0.01 and phi 0.7, eps 0.05, "
              f"{GRID_SEEDS['ref']} at the phase diagram's other points); {len(done)} of "
              f"{len(all_studies)} studies reduced"
              + (f"; {len(carried)} from the table {earlier_name} (their runs files are "
                 f"gone): {', '.join(carried)}" if carried else "")
              + (f"; not yet stored: {', '.join(missing)}" if missing else "")
              + (f"; failed the run guards, not candidates: {', '.join(unstable)}"
                 if unstable else "")
              + ("; reference.converged is estimated from the exploratory runs"
                 if converged(rows) is CONVERGED else "; reference.converged measured"))
    doc = error_model(rows, source)
    ErrorModel.from_dict(doc)  # the target mode must read it
    write_json_atomic(doc, model_out)
    fits = {"b_fits": b_fits(rows), "free_fits": free_fits(rows)}
    table = {"source": source, "versions": versions(), "machine": machine(),
             "runs_files": results.names,
             "studies": {n: ({k: v for k, v in r.items() if k != "run_ids"} if r else None)
                         for n, r in rows.items()},
             **fits}
    results_out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(table, results_out)
    if markdown_out is not None:
        text = markdown(rows, source, fits)
        markdown_out.parent.mkdir(parents=True, exist_ok=True)
        tmp = markdown_out.with_suffix(".md.tmp")
        tmp.write_text(text)
        tmp.replace(markdown_out)
    return rows


def _pct(value: float | None, noise: float | None = None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{100 * value:+.1f} +- {100 * noise:.1f} %" if noise is not None else \
        f"{100 * value:.1f} %"


def markdown(rows: Mapping[str, Mapping[str, Any] | None], source: str,
             fits: Mapping[str, Sequence[Mapping[str, Any]]]) -> str:
    """The per-point table of the calibration (``results/bench_calibration.md``), with the fits of
    :func:`b_fits` and :func:`free_fits` (``fits["b_fits"]``, ``fits["free_fits"]``)."""
    def row(prefix: str, phi: float, eps: float) -> Mapping[str, Any] | None:
        r = rows.get(f"{prefix}_{phi:g}_{eps:g}")
        return r if _usable(r) else None

    def sy(r: Mapping[str, Any] | None) -> str:
        return f"{r['sigma_y']:.4f} +- {r['sigma_y_err']:.4f} ({r['seeds']})" if r else "-"

    def rel(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> str:
        return _pct(*_bias(a, b)) if a and b else "-"

    def sy_or_flags(prefix: str, phi: float, eps: float) -> str:
        """sigma_y, or for a stored study without one its seeds and flags."""
        r = rows.get(f"{prefix}_{phi:g}_{eps:g}")
        if _usable(r) or not r:
            return sy(row(prefix, phi, eps))
        return f"no sigma_y ({r['seeds']}; {', '.join(r['flags'])})"

    lines = [
        "# Calibration of the error model at the phase diagram's points",
        "",
        "Generated by `benchmarks/bench_calibration.py` (do not edit; the curated page is",
        "`docs/validation/calibration.md`); the numbers are in",
        "`benchmarks/results/bench_calibration.json`, the error model they make is",
        "`workflow/wetgran/data/error_model.json`.",
        "",
        f"Source: {source}",
        "",
        "Every study runs the quick ladder (rates 0.05 ... 0.004, strain 2 per rate,",
        "transient 0.5) at L = 20 unless marked; sigma_y in F_c/D with its bootstrap",
        "error and, in brackets, the seeds (1 ... n). Biases are relative:",
        "`sigma_y(a) / sigma_y(b) - 1 +- sqrt(rel_err_a^2 + rel_err_b^2)`.",
        "",
        "* **model**: the point's own model (soft: Verlet C 100 dt 0.002; default:",
        "  Verlet C 300 dt 0.001, at the three densest wet points where C 100 breaks the",
        "  overlap guard) against the reference, Gear C 300 dt 0.001;",
        "* **converged**: C 1000 dt 0.0005 (Verlet) against the reference;",
        "* **n 3/2**: the Hertz law (n = 3/2, C 1e5, Verlet dt 0.001) against the",
        "  reference's n = 1/2 (Eq. 3a as printed);",
        "* **finite size**: the point's model at L = 20 against L = 40.",
        "",
        "| phi | eps | model | sigma_y (model) | sigma_y (reference) | model bias | "
        "sigma_y (C 1000) | converged | sigma_y (n 3/2) | n 3/2 | sigma_y (L 40) | "
        "finite size |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for phi, eps in sorted(calibrated_points()):
        own, large = _prefix("own", phi, eps), _prefix("large", phi, eps)
        name = ("none (reference only)" if (phi, eps) in GRID_GEAR
                else "default" if own == MODEL_PREFIX["default"][0] else "soft")
        m, ref = row(own, phi, eps), row("ref_quick", phi, eps)
        stiff, big = row("stiff_quick", phi, eps), row(large, phi, eps)
        hertz = row("hertz_quick", phi, eps)
        lines.append(f"| {phi:g} | {eps:g} | {name} | {sy(m)} | {sy(ref)} | {rel(m, ref)} | "
                     f"{sy(stiff)} | {rel(stiff, ref)} | {sy(hertz)} | {rel(hertz, ref)} | "
                     f"{sy(big)} | {rel(m, big)} |")
    lines += ["", *b_table(fits["b_fits"])]
    free = free_table(fits["free_fits"])
    if free:
        lines += ["", *free]
    ext = [(phi, eps, row("ref_ext", phi, eps)) for phi, eps in EXT_POINTS]
    if any(r for *_, r in ext):
        lines += ["", "On the extendable ladder (strain 2 per rate, transient 0.5, a sample "
                  "every 0.2 tau; the controller's rates), where the quick ladder missed; "
                  "the reference's runs are those of the published point:", "",
                  "| phi | eps | sigma_y (reference) | sigma_y (C 1000) | converged | "
                  "sigma_y (reference, L 40) | finite size |", "| --- | --- | --- | --- | "
                  "--- | --- | --- |"]
        for phi, eps, ref in ext:
            stiff, big = row("stiff_ext", phi, eps), row("ref_ext_L40", phi, eps)
            lines.append(f"| {phi:g} | {eps:g} | {sy(ref)} | {sy(stiff)} | {rel(stiff, ref)} "
                         f"| {sy_or_flags('ref_ext_L40', phi, eps)} | {rel(ref, big)} |")
    ref40 = [(phi, eps, row("ref_L40", phi, eps)) for phi, eps in REF_LARGE_POINTS]
    if any(r for *_, r in ref40):
        lines += ["", "The reference itself at L = 40 (quick ladder), where the point's "
                  "own model has no finite-size pair:", ""]
        for phi, eps, big in ref40:
            ref = row("ref_quick", phi, eps)
            lines.append(f"* phi {phi:g}, eps {eps:g}: {sy(big)}, finite size "
                         f"{rel(ref, big)} (L 20 against L 40)")
    extra = [r for n, r in rows.items() if r and n.startswith("default_quick")
             and (r["phi"], r["eps"]) in POINTS]
    if extra:
        lines += ["", "At the first calibration's points the default model was also run "
                  "(8 seeds):", ""]
        for r in extra:
            ref = row("ref_quick", r["phi"], r["eps"])
            lines.append(f"* phi {r['phi']:g}, eps {r['eps']:g}: {sy(r)}, bias "
                         f"{rel(r, ref)}")
    return "\n".join(lines) + "\n"


COMPARISONS = (("the earlier grid's model (soft or default)", "own", "ref_quick"),
               ("C 1000, dt 0.0005 (Verlet)", "stiff_quick", "ref_quick"),
               ("n = 3/2 (Hertz, C 1e5)", "hertz_quick", "ref_quick"),
               ("L 40", "large", "own"))
"""B of Eq. 7 of a set against the set it is compared with, on their common points
(``own``/``large``: the prefixes of the point's own model, ``MODEL_PREFIX``)."""


def _prefix(prefix: str, phi: float, eps: float) -> str:
    name = "default" if (phi, eps) in set(GRID_DEFAULT) else "soft"
    own, large = MODEL_PREFIX[name]
    return {"own": own, "large": large}.get(prefix, prefix)


def _b(sel: Sequence[Mapping[str, Any]]) -> ScalingFit:
    return fit_eq7([r["phi"] for r in sel], [r["eps"] for r in sel],
                           [r["sigma_y"] for r in sel], [r["sigma_y_err"] for r in sel])


def _common_points(rows: Mapping[str, Mapping[str, Any] | None], a: str, b: str
                   ) -> list[tuple[Mapping[str, Any], Mapping[str, Any]]]:
    """The usable rows of the prefixes ``a`` and ``b`` at the points where both are."""
    pairs = []
    for phi, eps in calibrated_points():
        ra = rows.get(f"{_prefix(a, phi, eps)}_{phi:g}_{eps:g}")
        rb = rows.get(f"{_prefix(b, phi, eps)}_{phi:g}_{eps:g}")
        if _usable(ra) and _usable(rb):
            pairs.append((ra, rb))
    return pairs


def b_fits(rows: Mapping[str, Mapping[str, Any] | None]) -> list[dict[str, Any]]:
    """Eq. 7's B of each :data:`COMPARISONS` set and of the set it is compared with, on
    their common points (at least 3)."""
    out = []
    for label, a, b in COMPARISONS:
        pairs = _common_points(rows, a, b)
        if len(pairs) < 3:
            out.append({"set": label, "points": len(pairs)})
            continue
        fa, fb = _b([p[0] for p in pairs]), _b([p[1] for p in pairs])
        ratio = fa.prefactor / fb.prefactor
        rel = math.hypot(fa.scaled_error("prefactor") / fa.prefactor,
                         fb.scaled_error("prefactor") / fb.prefactor)
        out.append({"set": label, "against": "L 20" if b == "own" else "the reference",
                    "points": len(pairs),
                    "keys": [f"{r['phi']:g}/{r['eps']:g}" for r, _ in pairs],
                    "B": fa.prefactor, "B_err": fa.scaled_error("prefactor"),
                    "B_against": fb.prefactor, "B_against_err": fb.scaled_error("prefactor"),
                    "ratio": ratio, "ratio_err": ratio * rel})
    return out


FREE_FIT_MIN_POINTS = 6
"""Fewest common points for :func:`free_fits` (4 parameters with a free ``phi_rcp``)."""


def free_fits(rows: Mapping[str, Mapping[str, Any] | None]) -> list[dict[str, Any]]:
    """Eq. 7 with free exponents and a free ``phi_rcp`` of each :data:`COMPARISONS` set
    and of the set it is compared with, on their common points (at least
    :data:`FREE_FIT_MIN_POINTS`, 3 distinct ``phi``): does the softness move the
    divergence (``phi_rcp``) or the exponents, not only ``B``?"""
    out = []
    for label, a, b in COMPARISONS:
        pairs = _common_points(rows, a, b)
        if len(pairs) < FREE_FIT_MIN_POINTS or len({r["phi"] for r, _ in pairs}) < 3:
            continue
        fits = []
        for sel in ([p[0] for p in pairs], [p[1] for p in pairs]):
            f = fit_eq7_free([r["phi"] for r in sel], [r["eps"] for r in sel],
                                     [r["sigma_y"] for r in sel],
                                     [r["sigma_y_err"] for r in sel], free_phi_rcp=True)
            fits.append({k: {"value": f.params[k], "err": f.scaled_error(k)}
                         for k in ("prefactor", "eps_exponent", "phi_exponent", "phi_rcp")}
                        | {"reduced_chi2": f.reduced_chi2})
        out.append({"set": label, "against": "L 20" if b == "own" else "the reference",
                    "points": len(pairs),
                    "keys": [f"{r['phi']:g}/{r['eps']:g}" for r, _ in pairs],
                    "fit": fits[0], "fit_against": fits[1]})
    return out


def free_table(fits: Sequence[Mapping[str, Any]]) -> list[str]:
    """The Markdown of :func:`free_fits` (nothing when no set has enough points)."""
    if not fits:
        return []
    lines = ["**Eq. 7 with free exponents and free phi_rcp, one set against another on "
             "their common points** (errors scaled by sqrt(chi2/dof) where above 1; the "
             "paper: eps exponent 1/2, phi exponent 2/3, phi_rcp 0.84):", "",
             "| set | against | points | fit of | B | eps exponent | phi exponent | "
             "phi_rcp | chi2/dof |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for f in fits:
        for who, fit in (("set", f["fit"]), ("against", f["fit_against"])):
            cells = " | ".join(f"{fit[k]['value']:.4f} +- {fit[k]['err']:.4f}"
                               for k in ("prefactor", "eps_exponent", "phi_exponent",
                                         "phi_rcp"))
            lines.append(f"| {f['set']} | {f['against']} | {f['points']} | {who} | {cells} "
                         f"| {fit['reduced_chi2']:.1f} |")
    return lines


def b_table(fits: Sequence[Mapping[str, Any]]) -> list[str]:
    """The Markdown of :func:`b_fits`."""
    lines = ["**B of Eq. 7 of one set against another on their common points** (errors "
             "scaled by sqrt(chi2/dof) where above 1; the ratio's error treats the sets as "
             "independent, though they share packings and seeds: probably an overestimate):",
             "", "| set | against | points | B | B (against) | ratio |",
             "| --- | --- | --- | --- | --- | --- |"]
    for f in fits:
        if "B" not in f:
            lines.append(f"| {f['set']} | - | {f['points']} (too few) | - | - | - |")
            continue
        lines.append(f"| {f['set']} | {f['against']} | {f['points']} ({', '.join(f['keys'])}) "
                     f"| {f['B']:.4f} +- {f['B_err']:.4f} | {f['B_against']:.4f} +- "
                     f"{f['B_against_err']:.4f} | {f['ratio']:.3f} +- {f['ratio_err']:.3f} |")
    return lines


def _print(rows: Mapping[str, Mapping[str, Any] | None]) -> None:
    print(f"{'study':24s} {'sigma_y':>8s} {'err':>7s} {'rel':>6s} {'seeds':>5s} {'CPU s':>8s}"
          "  flags")
    for name, r in rows.items():
        if not r:
            print(f"{name:24s} (not stored yet)")
            continue
        sy = f"{r['sigma_y']:.4f}" if r["sigma_y"] is not None else "-"
        e = f"{r['sigma_y_err']:.4f}" if r["sigma_y_err"] is not None else "-"
        rel = f"{100 * r['rel_err']:.2f}%" if r["rel_err"] is not None else "-"
        print(f"{name:24s} {sy:>8s} {e:>7s} {rel:>6s} {r['seeds']:5d} {r['cpu_s']:8.0f}  "
              f"{','.join(r['flags'][:3])}")


def record_file(out: Path, s: Study) -> Path:
    """The results file of a :class:`RecordStudy` run by :func:`run`."""
    return out.with_name(f"{out.stem}_{s.name}.h5")


def run(out: Path, jobs: int, only: Sequence[str] = ()) -> None:
    """Run every study not stored yet (stored runs are skipped by ``measure``)."""
    for s in studies():
        if only and s.prefix not in only and s.name not in only:
            continue
        print(f"{s.name}: {s.seeds} seeds", file=sys.stderr, flush=True)
        if isinstance(s, RecordStudy):
            argv = s.command(record_file(out, s), jobs)
            subprocess.run([sys.executable, "-m", "wetgran.cli", *argv[1:]], check=True)
            continue
        measure(s.point, out, seeds=tuple(range(1, s.seeds + 1)), ladder=s.ladder,
                model=s.model.model_params(), integration=s.model.integration(), jobs=jobs)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RUNS,
                    help=f"results file of the runs (default {RUNS.relative_to(ROOT)})")
    ap.add_argument("--jobs", type=int, default=2, help="parallel LAMMPS runs (default 2)")
    ap.add_argument("--reduce-only", action="store_true",
                    help="run nothing: reduce what is stored in --out")
    ap.add_argument("--only", nargs="*", default=(), help="run only these studies (prefix or "
                    "name, e.g. cheap_L40 or soft30_0.8_0.01)")
    ap.add_argument("--runs-from", type=Path, nargs="*", default=(),
                    help="more results files to read runs from (read only; e.g. a copy of "
                    "a cal.h5 next to an --out with runs it lacks)")
    ap.add_argument("--rows-from", type=Path, default=None,
                    help="table of an earlier reduction (e.g. a copy of "
                    "benchmarks/results/bench_calibration.json): the rows of studies whose runs "
                    "are in no runs file are taken from it")
    ap.add_argument("--markdown-out", type=Path, default=MARKDOWN,
                    help=f"per-point table to write (default {MARKDOWN.relative_to(ROOT)})")
    ap.add_argument("--model-out", type=Path, default=MODEL_OUT,
                    help="error model to write (default the package's)")
    ap.add_argument("--results-out", type=Path, default=RESULTS,
                    help=f"table to write (default {RESULTS.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        print(f"bench_calibration: --jobs {args.jobs} is below 1: give --jobs 1 or more",
              file=sys.stderr)
        return 2
    if args.rows_from is not None and not args.rows_from.is_file():
        print(f"bench_calibration: --rows-from {args.rows_from} is not a file: give the table "
              "of an earlier reduction", file=sys.stderr)
        return 2
    if args.reduce_only and not any(p.exists() for p in (args.out, *args.runs_from)):
        print(f"bench_calibration: --out {args.out} does not exist: give the results file of "
              "the calibration runs (or --runs-from)", file=sys.stderr)
        return 2
    if not args.reduce_only:
        run(args.out, args.jobs, args.only)
    records = [f for s in studies() if isinstance(s, RecordStudy)
               and (f := record_file(args.out, s)).exists()]
    runs = Runs([ResultsFile(p) for p in (args.out, *args.runs_from, *records)])
    rows = reduce(runs, args.model_out, args.results_out, table_rows(args.rows_from),
                  portable_path(args.rows_from) if args.rows_from else "", args.markdown_out)
    _print(rows)
    print(f"wrote {args.model_out} and {args.results_out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
