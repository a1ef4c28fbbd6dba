"""Deprecated location of :mod:`wetgran.simulate.packing`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.simulate.packing`.
"""

from __future__ import annotations

from .deprecation import forward
from .simulate import packing as _moved

__all__ = [*_moved.__all__]
__getattr__ = forward(_moved, "wetgran.packing")
