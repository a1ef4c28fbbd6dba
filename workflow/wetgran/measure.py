"""Yield-stress measurements and sweeps: the names of the measurement pipeline in one place.

The pipeline lives in :mod:`wetgran.orchestrate`: :mod:`~wetgran.orchestrate.measure`
(:func:`measure`, :func:`sweep`, :func:`run_all`, :func:`extend_runs`,
:func:`run_params`), :mod:`~wetgran.orchestrate.executor` (:func:`execute_run`, the
pool) and :mod:`~wetgran.orchestrate.aggregate` (:func:`aggregate`, :func:`run_balance`);
the state point is :class:`wetgran.results.schema.StatePoint`.  This module names them
all.  ``Measurement``, ``PhaseDiagram`` and ``json_safe`` are in
:mod:`wetgran.results.schema` now: taking them from here works for one release and
warns.
"""

from __future__ import annotations

from .deprecation import forward_names
from .orchestrate.aggregate import aggregate, run_balance
from .orchestrate.executor import DASK_CONNECT_TIMEOUT, RAW_SERIES, execute_run
from .orchestrate.measure import extend_runs, measure, run_all, run_params, sweep
from .results import schema as _schema
from .results.schema import CURVES, StatePoint, measurement_key

__all__ = [
    "CURVES",
    "DASK_CONNECT_TIMEOUT",
    "RAW_SERIES",
    "StatePoint",
    "aggregate",
    "execute_run",
    "extend_runs",
    "measure",
    "measurement_key",
    "run_all",
    "run_balance",
    "run_params",
    "sweep",
]

__getattr__ = forward_names(_schema, "wetgran.measure", ("Measurement", "PhaseDiagram",
                                                         "json_safe"))
