"""Deprecated location of :mod:`wetgran.reduce.stress`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.reduce.stress`.
"""

from __future__ import annotations

from .deprecation import forward
from .reduce import stress as _moved

__all__ = [*_moved.__all__]
__getattr__ = forward(_moved, "wetgran.stress")
