"""Deprecated location of :mod:`wetgran.analyse.balance`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.analyse.balance`.
"""

from __future__ import annotations

from .analyse import balance as _moved
from .deprecation import forward

__all__ = [*_moved.__all__]
__getattr__ = forward(_moved, "wetgran.balance")
