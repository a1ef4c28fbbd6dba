"""Deprecated location of :mod:`wetgran.results.schema` (and :mod:`wetgran.results.read`);
kept for one release."""

from __future__ import annotations

from .deprecation import forward
from .results import read as _read
from .results import schema as _moved

__all__ = [*_moved.__all__, *_read.__all__]
__getattr__ = forward(_moved, "wetgran.records",
                      " (read_results, load_measurements from wetgran.results.read)",
                      also=(_read,))
