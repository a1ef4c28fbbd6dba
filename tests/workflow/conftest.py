"""Fixtures for workflow tests: a tiny but real measurement set-up."""

from __future__ import annotations

from typing import Any

import pytest

from tiny_setup import TINY_INTEGRATION, TINY_LADDER, TINY_MODEL


@pytest.fixture
def tiny() -> dict[str, object]:
    """Keyword arguments of :func:`wetgran.measure.sweep` for a run of a few seconds."""
    return {"ladder": TINY_LADDER, "model": TINY_MODEL, "integration": TINY_INTEGRATION,
            "dump_frames": 5, "n_boot": 50}


@pytest.fixture
def count_runs(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Seeds of the runs computed from now on (in-process): wraps ``execute_run``."""
    import wetgran.orchestrate.executor as wm

    calls: list[int] = []
    real = wm.execute_run

    def counting(params_dict: dict[str, Any], *args: Any, **kwargs: Any) -> dict[str, Any]:
        calls.append(params_dict["system"]["seed"])
        return real(params_dict, *args, **kwargs)

    monkeypatch.setattr(wm, "execute_run", counting)
    return calls
