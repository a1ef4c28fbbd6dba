"""Deprecated location of :mod:`wetgran.analyse.ladder`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.analyse.ladder`.
"""

from __future__ import annotations

import warnings
from typing import Any

from .analyse import ladder as _moved

__all__ = [*_moved.__all__]

warnings.warn("wetgran.ladder is deprecated: import from wetgran.analyse.ladder",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)
