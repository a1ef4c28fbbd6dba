"""Deprecated location of :mod:`wetgran.simulate.run` and :mod:`wetgran.simulate.series`.

Kept for one release: import :func:`~wetgran.simulate.run.run_ladder` and
:func:`~wetgran.simulate.run.setup_variables` from :mod:`wetgran.simulate.run`, and
:class:`~wetgran.simulate.series.RateSeries` and
:class:`~wetgran.simulate.series.LadderRun` from :mod:`wetgran.simulate.series`.
:func:`run_ladder` here keeps its former default rung-stopping rule
(:func:`wetgran.ladder.rung_converged`).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from .ladder import rung_converged
from .params import RunParams
from .simulate import run as _run
from .simulate.run import ProgressCallback, setup_variables
from .simulate.series import LadderRun, RateSeries

__all__ = ["LadderRun", "ProgressCallback", "RateSeries", "run_ladder", "setup_variables"]

warnings.warn("wetgran.run is deprecated: import run_ladder and setup_variables from "
              "wetgran.simulate.run, RateSeries and LadderRun from wetgran.simulate.series",
              DeprecationWarning, stacklevel=2)


def run_ladder(params: RunParams, workdir: Path | None = None, **kwargs: Any) -> LadderRun:
    """:func:`wetgran.simulate.run.run_ladder`, with ``rung_done`` defaulting to
    :func:`wetgran.ladder.rung_converged`."""
    kwargs.setdefault("rung_done", rung_converged)
    return _run.run_ladder(params, workdir, **kwargs)
