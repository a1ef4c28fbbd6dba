"""The calibration as one call: run the studies not stored yet, reduce, write the model.

:func:`calibrate` is ``wetgran calibrate``: it runs every study of
:func:`wetgran.calibration.studies.studies` whose runs are not stored (through
:func:`wetgran.measure.measure`; stored runs are never recomputed, so a killed
calibration continues where it stopped), reduces the stored runs
(:func:`wetgran.calibration.reduction.reduce_rows`) and writes the error model and,
if asked, the table of the reduction, both atomically.  The error model shipped with
the package for the paper's scene (:func:`wetgran.target.shipped.shipped_error_model`)
is written only when it is named explicitly, and that of another scene never
(:func:`check_model_out`).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..orchestrate.measure import measure
from ..phase_data import write_json_atomic
from ..scene import PAPER_SCENE
from ..storage import ResultsFile
from ..target.shipped import shipped_scene
from .reduction import COMMAND, Calibration, Runs, reduce_rows, table_rows
from .studies import RecordStudy, Study, studies


def check_model_out(path: str | Path, *, allow_shipped: bool = False) -> None:
    """Refuse to write a shipped error model: that of another scene than the paper's
    always (the calibration studies make a model of the paper's disks), the paper's
    (:func:`wetgran.target.shipped.shipped_error_model`) unless ``allow_shipped``.

    Raises
    ------
    ValueError
        If ``path`` is a shipped error model (:func:`wetgran.target.shipped.is_shipped`)
        of another scene than the paper's, or the paper's and ``allow_shipped`` is false.
    """
    scene = shipped_scene(path)
    if scene is None or (scene == PAPER_SCENE and allow_shipped):
        return
    written = ("which is written only when named with --model-out: name it there to "
               "replace it, or write" if scene == PAPER_SCENE else
               f"of scene {scene.name}, which the calibration of the paper's disks never "
               "writes: write")
    raise ValueError(f"'{path}' is the error model shipped with wetgran, {written} another "
                     "file and pass it to 'wetgran measure --target-error ... --error-model "
                     "FILE'")


def write_error_model(model: Mapping[str, Any], path: str | Path, *,
                      allow_shipped: bool = False) -> Path:
    """Write an error model atomically (strict JSON, indent 1, as the shipped file).

    Raises
    ------
    ValueError
        If ``path`` is a shipped error model :func:`check_model_out` refuses, or the
        model holds NaN.
    OSError
        If the directory does not exist or is not writable.
    """
    check_model_out(path, allow_shipped=allow_shipped)
    return write_json_atomic(model, path)


def select(only: Sequence[str] = ()) -> list[Study]:
    """The studies named by ``only`` (a prefix such as ``cheap_L40`` or a name such as
    ``soft30_0.8_0.01``); every study when ``only`` is empty.

    Raises
    ------
    ValueError
        If a name of ``only`` matches no study.
    """
    every = studies()
    unknown = [o for o in only if not any(o in (s.prefix, s.name) for s in every)]
    if unknown:
        prefixes = ", ".join(dict.fromkeys(s.prefix for s in every))
        raise ValueError(f"--only {' '.join(unknown)} matches no study: give a study prefix "
                         f"({prefixes}) or a study name such as soft30_0.8_0.01")
    return [s for s in every if not only or s.prefix in only or s.name in only]


def record_file(out: Path, s: Study) -> Path:
    """The results file of a :class:`RecordStudy` run by :func:`run_studies`."""
    return out.with_name(f"{out.stem}_{s.name}.h5")


def run_studies(out: Path, jobs: int, only: Sequence[str] = ()) -> None:
    """Run every study not stored yet (stored runs are skipped by ``measure``).

    Raises
    ------
    RuntimeError
        If the ``wetgran measure`` line of a record study ends with a non-zero status.
    """
    for s in select(only):
        run_study(s, out, jobs)


def run_study(s: Study, out: Path, jobs: int) -> None:
    """Run the runs of one study not stored in ``out`` (a :class:`RecordStudy` in its own
    file, :func:`record_file`).

    Raises
    ------
    RuntimeError
        If the ``wetgran measure`` line of a record study ends with a non-zero status.
    """
    print(f"{s.name}: {s.seeds} seeds", file=sys.stderr, flush=True)
    if isinstance(s, RecordStudy):
        argv = s.command(record_file(out, s), jobs)
        done = subprocess.run([sys.executable, "-m", "wetgran.cli", *argv[1:]])
        if done.returncode != 0:
            raise RuntimeError(f"study {s.name}: '{' '.join(argv)}' ended with exit "
                               f"status {done.returncode} (its message is above)")
        return
    # a study on several ranks per run keeps the cores of --jobs: jobs // ranks runs
    measure(s.point, out, seeds=tuple(range(1, s.seeds + 1)), ladder=s.ladder,
            model=s.model_params(), integration=s.model.integration(),
            jobs=max(1, jobs // s.ranks), ranks_per_run=s.ranks)


def stored_runs(out: Path, runs_from: Sequence[Path] = ()) -> Runs:
    """The runs of ``out``, of ``runs_from`` and of the record studies' files next to
    ``out`` (:func:`record_file`), the first file that holds a run winning."""
    records = [f for s in studies() if isinstance(s, RecordStudy)
               and (f := record_file(out, s)).exists()]
    return Runs([ResultsFile(p) for p in (out, *runs_from, *records)])


def table_name(path: Path) -> str:
    """How the ``source`` names a ``--rows-from`` table: as given if relative, else by
    its name (no machine directories)."""
    return path.name if path.is_absolute() else path.as_posix()


def check_inputs(out: Path, *, jobs: int = 1, only: Sequence[str] = (),
                 reduce_only: bool = False, runs_from: Sequence[Path] = (),
                 rows_from: Path | None = None) -> None:
    """Refuse what :func:`calibrate` cannot do, before anything runs.

    Raises
    ------
    ValueError
        For ``jobs`` below 1, a ``rows_from`` that is not a file, a ``reduce_only`` with
        nothing to reduce (no runs file and no table), or an ``only`` that names no study.
    """
    if jobs < 1:
        raise ValueError(f"--jobs {jobs} is below 1: give --jobs 1 or more")
    if rows_from is not None and not rows_from.is_file():
        raise ValueError(f"--rows-from '{rows_from}' is not a file: give the table of an "
                         "earlier reduction (the JSON that --results-out writes)")
    if reduce_only and rows_from is None and not any(p.exists() for p in (out, *runs_from)):
        raise ValueError(f"--out '{out}' does not exist: give the results file of the "
                         "calibration runs (or --runs-from, or --rows-from a table)")
    select(only)


def calibrate(out: Path, model_out: Path | None, *, jobs: int = 1, only: Sequence[str] = (),
              reduce_only: bool = False, runs_from: Sequence[Path] = (),
              rows_from: Path | None = None, results_out: Path | None = None,
              allow_shipped: bool = False, rows_from_name: str | None = None,
              command: str = COMMAND) -> Calibration:
    """Run the calibration studies not stored in ``out`` (unless ``reduce_only``), reduce
    the stored runs and write the error model to ``model_out`` (and the table of the
    reduction to ``results_out``), atomically.

    Parameters
    ----------
    out : Path
        Results file of the runs (the record studies' files are next to it,
        :func:`record_file`).
    model_out : Path or None
        Error model to write (the shipped one only with ``allow_shipped``); ``None``:
        none is written.
    jobs : int
        Parallel LAMMPS runs.
    only : sequence of str
        Run only these studies (prefix or name); the reduction covers every study.
    reduce_only : bool
        Run nothing: reduce what is stored.
    runs_from : sequence of Path
        More results files to read runs from (read only).
    rows_from : Path, optional
        The table of an earlier reduction: the rows of studies whose runs are in no
        runs file are taken from it.
    results_out : Path, optional
        Where to write the table of this reduction (read back by ``rows_from``).
    rows_from_name : str, optional
        How the ``source`` names ``rows_from`` (default :func:`table_name`).
    command : str
        The command named in the ``source``.

    Raises
    ------
    ValueError
        For bad input (:func:`check_inputs`, :func:`check_model_out`, :func:`table_rows`).
    """
    check_inputs(out, jobs=jobs, only=only, reduce_only=reduce_only, runs_from=runs_from,
                 rows_from=rows_from)
    if model_out is not None:
        check_model_out(model_out, allow_shipped=allow_shipped)
    earlier = table_rows(rows_from)
    if not reduce_only:
        run_studies(out, jobs, only)
    name = "" if rows_from is None else (rows_from_name or table_name(rows_from))
    cal = reduce_rows(stored_runs(out, runs_from), earlier, name, command)
    if model_out is not None:
        write_error_model(cal.model, model_out, allow_shipped=allow_shipped)
    if results_out is not None:
        results_out.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(cal.table(), results_out)
    return cal
