"""Deprecated location of :mod:`wetgran.simulate.run`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.simulate.run` (and
``RateSeries``, ``LadderRun`` to those of :mod:`wetgran.simulate.series`), except
:func:`run_ladder`, which keeps its former default rung-stopping rule
(:func:`wetgran.analyse.ladder.rung_converged`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .analyse.ladder import rung_converged
from .deprecation import forward
from .params import RunParams
from .simulate import run as _moved
from .simulate.series import LadderRun, RateSeries

__all__ = [*_moved.__all__, "LadderRun", "RateSeries"]
__getattr__ = forward(_moved, "wetgran.run",
                      " (RateSeries and LadderRun from wetgran.simulate.series)")


def run_ladder(params: RunParams, workdir: Path | None = None, **kwargs: Any) -> LadderRun:
    """:func:`wetgran.simulate.run.run_ladder`, with ``rung_done`` defaulting to
    :func:`wetgran.analyse.ladder.rung_converged`."""
    kwargs.setdefault("rung_done", rung_converged)
    return _moved.run_ladder(params, workdir, **kwargs)
