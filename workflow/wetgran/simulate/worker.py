"""One ladder run on many MPI ranks: a worker process under ``mpiexec``.

:func:`run_on_ranks` runs :func:`~wetgran.simulate.run.run_ladder` on ``R`` MPI ranks:
it writes the run's arguments to a spec file in the run's work directory and starts

    mpiexec -n R python -m wetgran.simulate.worker SPEC

with the ``mpiexec`` of the MPI the ``lammps`` wheel is linked with (the ``mpich``
wheel's, next to the running Python).  Every rank calls the same
:func:`~wetgran.simulate.run.run_ladder` with the same work directory; LAMMPS runs on
``MPI_COMM_WORLD`` of the worker (the ``lammps`` module initialises MPI itself: no
``mpi4py`` is needed).  Rank 0 writes the input files and LAMMPS's output files; every
rank reads the output files after a collective operation of LAMMPS
(:func:`~wetgran.simulate.run.sync_ranks`), so all ranks take the same decisions (run
guards, adaptive rungs).  Rank 0 then writes the :class:`~wetgran.simulate.series.LadderRun`
to the result file atomically (a temporary file and ``os.replace``), every rank
finalises MPI, and the calling process reads the result.

Why a worker process and not a sub-communicator
    A sub-communicator needs ``mpi4py`` in the calling process and that process to be
    started by ``mpiexec`` itself; the worker needs neither, composes with ``--jobs``
    and Dask (each run starts its own ``mpiexec``), and keeps every failure of a run
    inside the run: a crashed rank ends the worker, not the measurement.

Failures and interruptions
    A worker that fails (a LAMMPS error that is not an unstable run, a crashed rank, a
    missing ``mpiexec``) raises :class:`RuntimeError` with one line: the run, the
    ranks, the exit status and the worker's error line.  An exception in the calling
    process (``KeyboardInterrupt``) ends the worker's whole process group.  If the
    calling process dies (``kill -9``), every rank notices within
    :data:`WATCH_INTERVAL` seconds and exits: no rank is left running.  Nothing of an
    unfinished run reaches the results file, so a rerun starts it again from its
    packing; finished runs are stored and never rerun.
"""

from __future__ import annotations

import os
import pickle
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..engine import launch
from ..params import RunParams
from .run import ProgressCallback, packing_of, run_ladder
from .series import LadderRun

__all__ = [
    "ERROR_PREFIX",
    "EXIT_ORPHANED",
    "PROGRESS_PREFIX",
    "RESULT_NAME",
    "SPEC_NAME",
    "WATCH_INTERVAL",
    "check_ranks",
    "main",
    "mpiexec",
    "run_on_ranks",
]

SPEC_NAME = "worker-spec.pkl"
"""File of the run's arguments in the work directory."""
RESULT_NAME = "worker-result.pkl"
"""File of the :class:`LadderRun` that rank 0 writes in the work directory."""
PROGRESS_PREFIX = "wetgran-rate"
"""Start of the line rank 0 prints after each rate: ``wetgran-rate <done> <n> <rate>``."""
ERROR_PREFIX = "wetgran worker: error: "
"""Start of the one line a failing rank prints on stderr."""
WATCH_INTERVAL = 1.0
"""Seconds between a rank's checks that the calling process is still alive."""
EXIT_ORPHANED = 5
"""Exit status of a rank whose calling process died."""


def check_ranks(ranks: Any, name: str = "ranks_per_run") -> int:
    """``ranks`` as an int, checked: a whole number >= 1.

    Raises
    ------
    ValueError
        Naming ``name``, the value, the allowed range and the fix.
    """
    if isinstance(ranks, bool) or not isinstance(ranks, int) or ranks < 1:
        raise ValueError(f"{name} = {ranks!r} is not a whole number >= 1: give the number of "
                         "MPI ranks of each run, e.g. 2 (1: one serial LAMMPS in this process)")
    return ranks


def mpiexec() -> str:
    """The ``mpiexec`` of the MPI the ``lammps`` wheel uses: the one next to the running
    Python (the ``mpich`` wheel's), else the first on ``PATH``.

    Raises
    ------
    RuntimeError
        If there is none (with the fix).
    """
    beside = Path(sys.executable).parent / "mpiexec"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    found = shutil.which("mpiexec")
    if found is None:
        raise RuntimeError(f"no mpiexec next to {sys.executable} nor on PATH: install the "
                           "'mpich' wheel into this Python (pip install mpich), or run with "
                           "--ranks-per-run 1")
    return found


def _error_line(stderr: str) -> str:
    """The worker's error line in its stderr, else the last line, else a placeholder."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    for line in lines:
        if line.startswith(ERROR_PREFIX):
            return line[len(ERROR_PREFIX):]
    return lines[-1] if lines else "no error output"


def _end_group(proc: subprocess.Popen[str]) -> None:
    """End the worker's process group (``mpiexec`` and its ranks): TERM, then KILL."""
    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _child_env() -> dict[str, str]:
    """The environment of the worker: this one, with this wetgran first on the path."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    path = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = root + (os.pathsep + path if path else "")
    return env


def run_on_ranks(ranks: int, params: RunParams, workdir: Path, *,
                 progress: ProgressCallback | None = None, **ladder: Any) -> LadderRun:
    """:func:`~wetgran.simulate.run.run_ladder` of ``params`` on ``ranks`` MPI ranks.

    With ``ranks == 1`` the ladder runs in this process.  Otherwise a worker runs it
    under ``mpiexec -n ranks`` (module docstring); ``progress`` is called here as each
    rate finishes.

    Parameters
    ----------
    ranks
        MPI ranks (>= 1).
    params
        The run.
    workdir
        The run's work directory, shared by the ranks (it holds the spec, the LAMMPS
        files and the result).
    progress
        Called as ``progress(done_rates, n_rates, rate)`` after each rate.
    **ladder
        The other keyword arguments of :func:`~wetgran.simulate.run.run_ladder`
        (``dump_every``, ``guard``, ``rate_checks``, ``restart``, ``first_rung``,
        ``rung_done``, ``packing``: default built here, serially); functions among them
        must be importable (they are pickled by name).

    Returns
    -------
    LadderRun
        With ``ranks`` set; ``wall_time`` and ``cpu_time`` count the packing (built
        here, serially) and the ladder on the ranks at ``wall time x ranks`` (the cores
        held).

    Raises
    ------
    ValueError
        For ``ranks`` below 1 (and as :func:`~wetgran.simulate.run.run_ladder`).
    RuntimeError
        If the worker fails: one line with the run, its seed, the ranks, the exit status
        and the worker's error.
    """
    ranks = check_ranks(ranks)
    if ranks == 1:
        return run_ladder(params, workdir, progress=progress, **ladder)
    if params.model.granular:
        # the dissipation of the granular contacts is summed per rank in a Python
        # callback (wetgran.simulate.contact), which sees only that rank's contacts
        raise ValueError(f"ranks_per_run = {ranks} with friction = {params.model.friction:g}"
                         f", restitution = {params.model.restitution:g}: the friction and "
                         "damping dissipation is measured on one rank only; use "
                         "--ranks-per-run 1 with --friction or --restitution")
    kwargs = dict(ladder)
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    # the packing is built here, serially: the same packing as on one rank
    wall, cpu = time.perf_counter(), time.process_time()
    if ladder.get("restart") is None and ladder.get("packing") is None:
        kwargs["packing"] = packing_of(params)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    spec, result = workdir / SPEC_NAME, workdir / RESULT_NAME
    result.unlink(missing_ok=True)
    spec.write_bytes(pickle.dumps({"params": params, "workdir": str(workdir),
                                   "parent": os.getpid(), "kwargs": kwargs}))
    cmd = [mpiexec(), "-n", str(ranks), sys.executable, "-m", __name__, str(spec)]
    errors = workdir / "worker-stderr.txt"
    with errors.open("w") as err, subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL, text=True,
            env=_child_env(), cwd=workdir, start_new_session=True) as proc:
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                words = line.split()
                if progress is not None and len(words) == 4 and words[0] == PROGRESS_PREFIX:
                    progress(int(words[1]), int(words[2]), float(words[3]))
            code = proc.wait()
        except BaseException:
            _end_group(proc)
            raise
    if code != 0 or not result.is_file():
        why = _error_line(errors.read_text(errors="replace"))
        raise RuntimeError(f"run {params.run_id} (seed {params.system.seed}) on {ranks} MPI "
                           f"ranks failed (mpiexec exit status {code}): {why}")
    run: LadderRun = pickle.loads(result.read_bytes())
    return replace(run, ranks=ranks, wall_time=wall + run.wall_time,
                   cpu_time=cpu + run.wall_time * ranks)


# ------------------------------------------------------------------ the worker


def _watch(parent: int) -> None:
    """End this process when the process ``parent`` (the caller of :func:`run_on_ranks`)
    or this rank's own parent (the launcher's proxy) is gone, checked every
    :data:`WATCH_INTERVAL` seconds in a daemon thread."""
    launcher = os.getppid()

    def gone(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False  # alive
        return False

    def watch() -> None:
        while True:
            if gone(parent) or os.getppid() != launcher:
                os._exit(EXIT_ORPHANED)
            time.sleep(WATCH_INTERVAL)

    threading.Thread(target=watch, name="wetgran-parent-watch", daemon=True).start()


def _write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with tmp.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of a rank: run the spec's ladder; rank 0 writes the result.

    Returns the exit status (0; 1 after printing one :data:`ERROR_PREFIX` line).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        spec = pickle.loads(Path(args[0]).read_bytes())
        _watch(int(spec["parent"]))
        probe = launch()
        rank = int(probe.extract_setting("world_rank"))
        probe.close()

        def progress(done: int, n: int, rate: float) -> None:
            print(f"{PROGRESS_PREFIX} {done} {n} {rate!r}", flush=True)

        run = run_ladder(spec["params"], Path(spec["workdir"]),
                         progress=progress if rank == 0 else None, **spec["kwargs"])
        if rank == 0:
            _write_atomic(Path(spec["workdir"]) / RESULT_NAME, pickle.dumps(run))
    except Exception as exc:  # one line for the calling process
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"{ERROR_PREFIX}{message}", file=sys.stderr, flush=True)
        return 1
    # every rank finalises MPI: mpiexec then lets each rank end by itself
    probe.finalize()
    return 0


if __name__ == "__main__":
    sys.exit(main())
