"""The ``mpiexec`` runner of the correctness tests loses no rank's work.

Without ``MPI_Finalize``, MPICH's ``mpiexec`` ends a job when its first rank
exits and SIGKILLs the ranks still running: on a loaded machine a rank that
was still closing its output was killed, silently (exit code 0, truncated
files) or reported as "KILLED BY SIGNAL: 9" (the ``sheared-2ranks`` restart
failure).  :func:`correctness_decks.run` therefore finalises MPI on every
rank and checks a completion marker per rank.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import correctness_decks as decks

pytestmark = pytest.mark.mpi

MINIMAL = ["units lj", "region box block 0 1 0 1 0 1", "create_box 1 box"]
"""A system that needs no plugin and no atoms."""


@pytest.mark.parametrize("lag", [0.3, 1.0])
def test_lagging_rank_finishes(tmp_path: Path, lag: float) -> None:
    """Rank 0 still works (``shell sleep``, rank 0 only) after rank 1 has finished.

    The file printed after the sleep must exist, and the run must succeed.
    With the runner that exited without ``MPI_Finalize`` this file was
    never written (rank 0 was killed in the sleep) and ``mpiexec`` returned 0.
    """
    late = tmp_path / "late.txt"
    decks.run([[*MINIMAL, f"shell sleep {lag}", f'print "rank 0 done" file {late}']],
              tmp_path, nprocs=2)
    assert late.read_text() == "rank 0 done\n"
    assert sorted(p.name for p in tmp_path.glob("done.*")) == ["done.0", "done.1"]


def test_rank_error_is_reported(tmp_path: Path) -> None:
    """A LAMMPS error under ``mpiexec`` ends the run with a RuntimeError naming it."""
    with pytest.raises(RuntimeError, match=r"(?s)failed with code [1-9].*no_such_command"):
        decks.run([[*MINIMAL, "no_such_command 1"]], tmp_path, nprocs=2)


def test_timeout_is_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that outlasts :data:`correctness_decks.MPI_TIMEOUT` ends with a TimeoutError.

    (The runner kills the process group of ``mpiexec``; with MPICH the ranks
    also die when only ``mpiexec`` is killed, so that part cannot be told
    apart here.)
    """
    monkeypatch.setattr(decks, "MPI_TIMEOUT", 1.0)
    with pytest.raises(TimeoutError, match=r"took more than MPI_TIMEOUT = 1\.0 s and was killed"):
        decks.run([[*MINIMAL, "shell sleep 30"]], tmp_path, nprocs=2)
