"""Fixtures for workflow tests: a tiny but real measurement set-up."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from tiny_setup import TINY_INTEGRATION, TINY_LADDER, TINY_MODEL
from wetgran.orchestrate.measure import measure, sweep
from wetgran.results.schema import PhaseDiagram, StatePoint

SPHERE_POINTS = [StatePoint(phi, eps, 5.0) for phi in (0.55, 0.6) for eps in (0.02, 0.05)]
"""The state points of :func:`spheres`."""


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


@pytest.fixture(scope="session")
def spheres(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, PhaseDiagram]:
    """A tiny but real sweep of spheres (``dimension 3``; 2 phi x 2 eps, one seed, L = 5,
    a few seconds): its results file and its phase diagram."""
    out = tmp_path_factory.mktemp("spheres") / "spheres.h5"
    diagram = sweep(SPHERE_POINTS, out, seeds=(1,), ladder=TINY_LADDER,
                    model=replace(TINY_MODEL, dimension=3), integration=TINY_INTEGRATION,
                    dump_frames=5, n_boot=50)
    return out, diagram


@pytest.fixture(scope="session")
def mixed_scenes(spheres: tuple[Path, PhaseDiagram],
                 tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The results file of :func:`spheres` with one measurement of the paper's disks."""
    out = tmp_path_factory.mktemp("mixed") / "mixed.h5"
    shutil.copyfile(spheres[0], out)
    measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1,), ladder=TINY_LADDER, model=TINY_MODEL,
            integration=TINY_INTEGRATION, dump_frames=5, n_boot=50)
    return out
