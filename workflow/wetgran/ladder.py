"""Deprecated location of :mod:`wetgran.analyse.ladder`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.analyse.ladder`.
"""

from __future__ import annotations

from .analyse import ladder as _moved
from .deprecation import forward

__all__ = [*_moved.__all__]
__getattr__ = forward(_moved, "wetgran.ladder")
