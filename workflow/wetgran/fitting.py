"""Deprecated location of :mod:`wetgran.reduce.offsets` and :mod:`wetgran.reduce.scaling`;
kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.reduce.offsets` (the
offset fits) or of :mod:`wetgran.reduce.scaling` (the phase-diagram scaling fits).
"""

from __future__ import annotations

from .deprecation import forward
from .reduce import offsets as _moved
from .reduce import scaling as _scaling

__all__ = [*_moved.__all__, *_scaling.__all__]
__getattr__ = forward(_moved, "wetgran.fitting",
                      " (the scaling fits from wetgran.reduce.scaling)", also=(_scaling,))
