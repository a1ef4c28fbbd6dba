"""Deprecated location of :mod:`wetgran.simulate.guard`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.simulate.guard`
(``Violation``: of :mod:`wetgran.simulate.series`).
"""

from __future__ import annotations

from .deprecation import forward
from .simulate import guard as _moved
from .simulate.series import Violation

__all__ = [*_moved.__all__, "Violation"]
__getattr__ = forward(_moved, "wetgran.guard", " (Violation from wetgran.simulate.series)")
