"""Deprecated location of :mod:`wetgran.analyse.trajectory`; kept for one release.

Every name of the module resolves to the one of :mod:`wetgran.analyse.trajectory`.
"""

from __future__ import annotations

import warnings
from typing import Any

from .analyse import trajectory as _moved

__all__ = [*_moved.__all__]

warnings.warn("wetgran.trajectory is deprecated: import from wetgran.analyse.trajectory",
              DeprecationWarning, stacklevel=2)


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)
