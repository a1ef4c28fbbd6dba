"""The calibration of the target mode's error model: studies, reduction, error model.

The shipped error model of the paper's disks (``wetgran/data/error_model.json``, read by
:func:`wetgran.target.load_error_model`; schema in ``docs/reference/error_model.md``) is
what ``wetgran calibrate`` (:func:`calibrate`) writes from the calibration studies; the
shipped models of other scenes (``wetgran/data/error_model_<scene>.json``,
:mod:`wetgran.target.shipped`) are files that :func:`calibrate_point` made point by
point, copied into the package data:

:mod:`~wetgran.calibration.studies`
    The studies: state points, contact models, ladders and seeds (:func:`studies`).
:mod:`~wetgran.calibration.reduction`
    Stored runs to study rows, rows to the error model (:func:`reduce_rows`).
:mod:`~wetgran.calibration.pipeline`
    Run what is not stored, reduce, write the model atomically (:func:`calibrate`); the
    shipped model of the disks is written only when named explicitly, no other ever.
:mod:`~wetgran.calibration.point`
    The model and finite-size terms at one state point, added to a local error model
    (:func:`calibrate_point`, ``wetgran calibrate --phi P --eps E --save-error-model FILE``).
"""

from __future__ import annotations

from ..target.shipped import is_shipped, shipped_error_model
from .pipeline import calibrate, check_model_out, run_studies, write_error_model
from .point import add_point, calibrate_point, point_studies
from .reduction import Calibration, Runs, error_model, reduce_rows, reduce_study, table_rows
from .studies import RecordStudy, Study, studies

__all__ = [
    "Calibration",
    "RecordStudy",
    "Runs",
    "Study",
    "add_point",
    "calibrate",
    "calibrate_point",
    "check_model_out",
    "error_model",
    "is_shipped",
    "point_studies",
    "reduce_rows",
    "reduce_study",
    "run_studies",
    "shipped_error_model",
    "studies",
    "table_rows",
    "write_error_model",
]
