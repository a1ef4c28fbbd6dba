"""The stored measurements of a results file, read back into :mod:`wetgran.results.schema`.

:func:`read_results` reads the measurements, the phase-diagram fits and the metadata of
every run of a results file; :func:`load_measurements` the measurements alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..storage import MEASUREMENTS, ResultsFile, ResultsFileError
from .schema import PHASE_DIAGRAM, Measurement, PhaseDiagram, RunInfo

__all__ = ["load_measurements", "read_results"]


def _read_optional(rf: ResultsFile, path: str) -> dict[str, Any] | None:
    """The group at ``path``, or None if the (already validated) file has no such group."""
    try:
        return rf.read_group(path)
    except ResultsFileError:
        if not rf.exists():
            raise
        return None


def _open(path: str | Path) -> ResultsFile:
    """A validated results file (raises :class:`ResultsFileError` if missing or foreign)."""
    rf = ResultsFile(path)
    rf.finished_runs()  # also raises for a file that does not exist
    return rf


def _measurements(rf: ResultsFile) -> list[Measurement]:
    tree = _read_optional(rf, MEASUREMENTS) or {}
    groups = {k: v for k, v in tree.items() if isinstance(v, Mapping)}
    if not groups:
        raise ValueError(f"results file '{rf.path}' has no measurements: run 'wetgran "
                         "measure' or 'wetgran sweep' first")
    ms = [Measurement.from_tree(key, group, rf.path) for key, group in groups.items()]
    return sorted(ms, key=lambda m: (m.phi, m.eps, m.length, m.key))


def load_measurements(path: str | Path) -> list[Measurement]:
    """Read all measurements of a results file, sorted by ``(phi, eps, L, key)``.

    Raises
    ------
    ResultsFileError
        If the file is missing, not a wetgran results file, or a measurement lacks
        a required entry.
    ValueError
        If the file has no measurements.
    """
    return _measurements(_open(path))


def _runs(rf: ResultsFile) -> list[RunInfo]:
    """Versions of every stored run (reads each run in full: cost grows with the file)."""
    infos = []
    for run_id in sorted(rf.finished_runs()):
        infos.append(RunInfo.from_tree(rf.read_run(run_id), run_id))
    return infos


def read_results(path: str | Path) -> tuple[Path, list[Measurement], PhaseDiagram | None,
                                            list[RunInfo]]:
    """Measurements, phase-diagram fit and runs of a results file.

    Returns
    -------
    path, measurements, phase_diagram, runs
        The file's path; its measurements as by :func:`load_measurements`; its
        ``/phase_diagram`` group (None if it has none); every finished run (reading
        each run in full: the cost grows with the file).

    Raises
    ------
    ResultsFileError
        As for :func:`load_measurements`.
    ValueError
        If the file has no measurements.
    """
    rf = _open(path)
    ms = _measurements(rf)
    pd_tree = _read_optional(rf, PHASE_DIAGRAM)
    pd = PhaseDiagram.from_tree(pd_tree) if pd_tree is not None else None
    return rf.path, ms, pd, _runs(rf)
