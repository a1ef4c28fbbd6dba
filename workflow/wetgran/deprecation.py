"""Module paths kept for one release after their module moved.

A module left at its old path names the moved module and calls :func:`forward`: it
warns once, at the first import of the old path, and every name of the old module
resolves to the one of the moved module.  A module that stays but some of whose names
moved calls :func:`forward_names`: each use of such a name warns.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

__all__ = ["forward", "forward_names"]


def forward(module: ModuleType, old: str, note: str = "",
            also: Sequence[ModuleType] = ()) -> Callable[[str], Any]:
    """Warn that ``old`` moved to ``module``; the ``__getattr__`` of the old module.

    Parameters
    ----------
    module
        The module at its new path.
    old
        The old path, e.g. ``"wetgran.balance"``.
    note
        Appended to the warning, e.g. where some of the names went instead.
    also
        Further modules that hold names of the old module (looked up in order after
        ``module``), for a module that was split.

    Returns
    -------
    callable
        A module-level ``__getattr__`` (PEP 562) that resolves every name in ``module``
        or ``also``.
    """
    warnings.warn(f"{old} is deprecated: import from {module.__name__}{note}",
                  DeprecationWarning, stacklevel=3)

    def getattr_moved(name: str) -> Any:
        for held in (module, *also):
            if hasattr(held, name):
                return getattr(held, name)
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    return getattr_moved


def forward_names(module: ModuleType, old: str, names: Sequence[str]) -> Callable[[str], Any]:
    """The ``__getattr__`` of a module ``old`` whose ``names`` moved to ``module``.

    Parameters
    ----------
    module
        The module that holds the names now.
    old
        The module they were in, e.g. ``"wetgran.measure"``.
    names
        The names that moved.

    Returns
    -------
    callable
        A module-level ``__getattr__`` (PEP 562) that warns at each use of one of
        ``names`` and resolves it in ``module``.
    """
    moved = frozenset(names)

    def getattr_moved(name: str) -> Any:
        if name in moved:
            warnings.warn(f"{old}.{name} is deprecated: import it from {module.__name__}",
                          DeprecationWarning, stacklevel=2)
            return getattr(module, name)
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    return getattr_moved
