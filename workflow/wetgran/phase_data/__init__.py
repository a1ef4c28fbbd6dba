"""The phase diagram as data: results files -> one small JSON file, and back.

:func:`export_phase_diagram` (``wetgran export``) reads the measurements of one or
more results files (:class:`wetgran.storage.ResultsFile`) and of phase-diagram
documents it wrote before, and writes one JSON document, atomically (temporary file
in the same directory, fsync, rename):

``format``, ``format_version``
    ``"wetgran-phase-diagram"``, :data:`FORMAT_VERSION`.
``created_utc``, ``exported_with``, ``sources``
    Time of the export, the versions of the exporting software, and per results
    file its path, number of runs and of measurements (per JSON source: its path,
    ``format``, ``n_points``, ``n_replaced``, ``created_utc`` and its ``error_model``
    if it had one).
``replaced``
    Only with a JSON source: the points of a JSON source replaced by the same point
    of a results file (``key``, ``source``, ``by``).
``error_model``
    Only with ``error_model`` (``--error-model``): the error model the systematic
    terms were re-evaluated with (``path``, ``sha256``, ``source``) and the keys
    ``re_evaluated``, ``not_re_evaluated`` (with the reason) and
    ``sigma_y_err_changed``.
``versions``
    The distinct sets of versions (LAMMPS, plugin, wetgran, ...) of the runs, each
    with its number of runs; ``points[i].runs[j].versions`` indexes this list.
``phi_rcp``, ``scene``, ``units``
    The random close packing of Eqs. 6--7 of the document's scene (the scene's
    :attr:`~wetgran.scene.Scene.phi_rcp`: 0.84 for disks, 0.640 for spheres), the scene
    (``dimension``, ``friction``, ``restitution``; that of the points' names, one per
    document: measurements of several scenes are refused) and the units of the numbers.
``banding_detector``
    The shear-banding detector the points were judged with
    (:func:`wetgran.analyse.banding_calibration.detector_record`): its ``statistic``,
    ``alpha``, ``amplitude_scale``, ``null_rate``, ``point_alpha`` and ``width_share``,
    and its measured ``false_positive_rate`` and ``detection_rate`` (``k`` of ``n``
    seed-rates, ``fraction``, the one-sided 95 % bounds ``lower_95`` and ``upper_95``,
    ``points_banded`` of ``points``, the box ``lengths`` and each case with its
    ``wetgran measure`` command), read from the calibration summary in the package data
    (``calibration``: its name, version, the benchmark and its commands);
    ``calibration_applies`` is false if the settings differ from those calibrated.
``points``
    One entry per measured state point, sorted by ``(phi, eps, length)``:
    ``key, phi, eps, length, seeds, n_seeds, run_ids``; ``sigma_y, sigma_y_err``
    (Eq. 2); ``offsets`` (``{component: {value, error}}``); ``principal`` (Eq. 1);
    ``energy_balance`` (the measurement's stored energy balance per rate, or null if
    it has none); ``banding`` (:meth:`wetgran.analyse.banding.Banding.to_json`: the
    rule, ``onset_rate`` (null when no rate bands), ``rates``, ``seeds``, per rate
    ``seeds_banded``, ``seeds_tested``, ``critical_count``, ``banded_at`` and the
    sheared ``width`` with ``width_err``, per seed and rate the statistic, p-value,
    amplitude, width and verdict; every entry of :data:`BANDING_FIELDS` is there, null
    but ``seeds`` for a point stored without a verdict); ``sigma_y_above_onset``,
    ``sigma_y_above_onset_err`` and ``above_onset`` (the yield stress of a banded point
    fitted on the rates above its onset, null when fewer than three rates lie above it
    and for a point that does not band); ``flags``; ``cpu_seconds`` (sum of the
    stored ``wall_time`` of its runs: each run is one serial LAMMPS process, so this
    is the core time it used, including waits on a shared core); ``command`` (the
    ``wetgran measure`` line that reproduces the point from scratch, built from the
    stored parameters of its runs; for a target measurement the
    ``wetgran measure --target-error ...`` line of :func:`target_command`; null with
    ``command_note`` if the CLI cannot express them); for a target measurement also
    ``target`` (target, met, systematics, the
    achieved split: statistics, extrapolation, model, finite size, protocol, each with its
    measured/estimated status, the sums ``counted``, ``systematic``, ``total``, and
    ``plan_inputs``: what the planner was given, ``target``, ``fixed`` (the fixed
    settings as given), ``jobs``, ``max_cpu_hours``, ``min_seeds``, ``systematics``
    and ``error_model``, the file or null for the one shipped with the wetgran that
    measured it; :func:`plan_inputs_of`) and ``sigma_y_stat_err``, ``sigma_y_sys_err``,
    ``sigma_y_total_err``; ``curves``
    (seed-averaged ``Sxx, Syy, Sxy, T_G, z_bridge`` with errors per rate) and
    ``fits`` (the offset fit per component: model, parameters, flags) -- all that
    :mod:`wetgran.report` needs to redraw the figures; ``runs`` (id, seed, finish
    time, wall time, status, version set); ``failed_runs`` (runs stopped by a run
    guard, never counted into ``sigma_y``); ``phi_realised``, ``n_atoms``; ``source``.
``fits``
    :func:`scaling_fits` of the points with a number.

**JSON sources.**  A source with the suffix ``.json``, or whose ``format`` is
:data:`FORMAT`, is a document written before (its HDF5 files need not exist any
more): its points are carried over as they are (``source``, ``runs``, ``command``,
``target``, ...), the version indices of their runs remapped into this document's
``versions``; a point exported before the ``banding`` object existed gets the null one
(and null ``sigma_y_above_onset``, ``sigma_y_above_onset_err``, ``above_onset``).  A
point that is also in a results file is replaced by that one (the
re-measured point wins, whatever the order of the sources; listed in ``replaced``);
the same point in two results files, or in two JSON sources, is an error.  The fits
are recomputed over the final points.

**Re-evaluating the systematic terms** (:func:`resplit`, ``--error-model``).  The plan
of every target point with a ``sigma_y`` is rebuilt from its ``target.plan_inputs``
by the planner, as the CLI plans them (:func:`wetgran.options.plan_from`, the code
path of ``--dry-run``), with the new error model (:func:`replan`); a point of a
document exported before ``plan_inputs`` were stored is planned from its ``command``,
whose options are read back (:func:`wetgran.options.target_options`) into the same
inputs; its model, finite-size and protocol terms replace
those of ``target.split`` (the previous split is kept as ``target.split_before``),
statistics and extrapolation stay as measured, and ``target.counted``, ``systematic``,
``total``, ``met``, ``sigma_y_sys_err`` and ``sigma_y_total_err`` are recomputed;
``sigma_y_err`` changes only for ``--systematics count`` (it is the total there).
``target.resplit`` names the error model (``path``, ``sha256``, ``source``), says what
happened to ``sigma_y_err`` and holds the numbers before (with an earlier
re-evaluation's record).  The ``command`` is kept: it names the error model the
measurement ran with, on which its rounds depend.  Points without a target record or
without a ``sigma_y`` are left as they are.

Strict JSON: a number that was not measured is ``null``.  **No number without a
plateau or with shear banding**: a point flagged ``shear_banding`` gets
``sigma_y = null`` (and null principal stresses) in the export even where the
results file holds a value, since a yield stress of a banded packing depends on
its history; its offsets stay (they are measured stresses).  No time series is
exported; the file stays at a few tens of kB per point.

:func:`load_phase_json` reads such a document back into the objects of
:mod:`wetgran.results.schema` that :mod:`wetgran.report` draws (``wetgran report FILE.json``).
"""


from ..flags import SHEAR_BANDING as FLAG_SHEAR_BANDING
from .commands import measure_command, plan_inputs_of, target_command
from .common import FORMAT, FORMAT_VERSION
from .export import (
    BANDING_FIELDS,
    build_document,
    export_phase_diagram,
    unmeasured_banding,
    write_json_atomic,
)
from .fits import scaling_fits
from .load import PhaseJSON, banding_of, load_phase_json
from .load import tree_of as _tree_of  # noqa: F401  (read by the tests)
from .resplit import (
    PACKAGE_ERROR_MODEL,
    error_model_record,
    replan,
    resplit,
    stored_plan_inputs,
)

__all__ = [
    "BANDING_FIELDS",
    "FLAG_SHEAR_BANDING",
    "FORMAT",
    "FORMAT_VERSION",
    "PACKAGE_ERROR_MODEL",
    "PhaseJSON",
    "banding_of",
    "build_document",
    "error_model_record",
    "export_phase_diagram",
    "load_phase_json",
    "measure_command",
    "plan_inputs_of",
    "replan",
    "resplit",
    "scaling_fits",
    "stored_plan_inputs",
    "target_command",
    "unmeasured_banding",
    "write_json_atomic",
]

