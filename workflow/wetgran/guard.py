"""Deprecated location of :mod:`wetgran.simulate.guard`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.simulate.guard`
(``Violation``: of :mod:`wetgran.simulate.series`).
"""

from __future__ import annotations

import warnings
from typing import Any

from .simulate import guard as _moved
from .simulate.series import Violation

__all__ = [*_moved.__all__, "Violation"]

warnings.warn("wetgran.guard is deprecated: import from wetgran.simulate.guard",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)
