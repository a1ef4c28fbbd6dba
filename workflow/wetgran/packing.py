"""Deprecated location of :mod:`wetgran.simulate.packing`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.simulate.packing`.
"""

from __future__ import annotations

import warnings
from typing import Any

from .simulate import packing as _moved

__all__ = [*_moved.__all__]

warnings.warn("wetgran.packing is deprecated: import from wetgran.simulate.packing",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)
