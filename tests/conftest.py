"""Shared fixtures: real LAMMPS instances with the real wetgran plugin."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

import wetgran


@pytest.fixture
def make_lmp() -> Iterator[Callable[..., Any]]:
    """Factory for LAMMPS instances with the plugin loaded; closed after the test."""
    made: list[Any] = []

    def factory(*args: str, **kwargs: Any) -> Any:
        lmp = wetgran.launch(list(args), **kwargs)
        made.append(lmp)
        return lmp

    yield factory
    for lmp in made:
        lmp.close()
