"""Fixtures for workflow tests: a tiny but real measurement set-up."""

from __future__ import annotations

import pytest

from tiny_setup import TINY_INTEGRATION, TINY_LADDER, TINY_MODEL


@pytest.fixture
def tiny() -> dict[str, object]:
    """Keyword arguments of :func:`wetgran.measure.sweep` for a run of a few seconds."""
    return {"ladder": TINY_LADDER, "model": TINY_MODEL, "integration": TINY_INTEGRATION,
            "dump_frames": 5, "n_boot": 50}
