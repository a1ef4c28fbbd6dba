"""What is stored, one schema for both directions, and reading it back.

:mod:`~wetgran.results.schema`
    :class:`~wetgran.results.schema.Measurement`,
    :class:`~wetgran.results.schema.PhaseDiagram`,
    :class:`~wetgran.results.schema.ComponentFit` and
    :class:`~wetgran.results.schema.RunInfo`: the objects a measurement produces and
    a report reads, with the layout of the results file (``to_tree``, ``from_tree``)
    and of ``wetgran measure --json`` (``to_json``, ``from_json``).
:mod:`~wetgran.results.read`
    :func:`~wetgran.results.read.read_results` and
    :func:`~wetgran.results.read.load_measurements`: the objects of a results file.
"""

from .read import load_measurements, read_results
from .schema import (
    CURVES,
    MODEL_ALIASES,
    PHASE_DIAGRAM,
    ComponentFit,
    FloatArray,
    Measurement,
    PhaseDiagram,
    RunInfo,
    StatePoint,
    eq6_or_nan,
    eq7_basis,
    json_safe,
    measurement_key,
)

__all__ = [
    "CURVES",
    "MODEL_ALIASES",
    "PHASE_DIAGRAM",
    "ComponentFit",
    "FloatArray",
    "Measurement",
    "PhaseDiagram",
    "RunInfo",
    "StatePoint",
    "eq6_or_nan",
    "eq7_basis",
    "json_safe",
    "load_measurements",
    "measurement_key",
    "read_results",
]
