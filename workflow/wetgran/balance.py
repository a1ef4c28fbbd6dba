"""Deprecated location of :mod:`wetgran.analyse.balance`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.analyse.balance`.
"""

from __future__ import annotations

import warnings
from typing import Any

from .analyse import balance as _moved

__all__ = [*_moved.__all__]

warnings.warn("wetgran.balance is deprecated: import from wetgran.analyse.balance",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)
