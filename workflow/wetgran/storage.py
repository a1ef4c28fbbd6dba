"""One HDF5 results file per measurement or sweep, written atomically.

Layout
------
::

    /                          attrs: format = "wetgran-results", format_version = 1
    /runs/<run_id>/            one group per finished run
        attrs: params          canonical JSON of RunParams.to_dict() (its sha256 gives run_id)
               versions        JSON of wetgran.versions.versions()
               finished_utc    ISO 8601 time stamp, UTC
               status          "finished", or "failed" for a run stopped by a run guard
                               (caller data; then failure/ holds check, reason, step, rate)
        <caller's data>        e.g. rates/<index>/<series> time series and averages
    /measurements/<key>/       aggregated results (any path outside /runs, via add_group)

Caller data is a nested mapping written recursively by :func:`write_tree`:
a mapping becomes a group, an array, list or tuple a gzip-compressed dataset
(unicode strings as UTF-8), a scalar (number, bool, str) an attribute.
:func:`read_tree` is its inverse, except that lists and tuples come back as
numpy arrays and numpy scalars as Python scalars.

Atomicity
---------
Every write (:meth:`ResultsFile.add_run`, :meth:`ResultsFile.add_group`) takes an
exclusive ``fcntl.flock`` on ``<path>.lock`` (removed again when the write is done),
copies the file to a temporary
``<path>.tmpXXXXXXXX`` in the same directory, writes into the copy, closes and
fsyncs it, ``os.replace``-s it over the original and fsyncs the directory.  A
process killed at any moment (``kill -9``) therefore leaves either the old or the
new complete file, plus at most one stale temporary and the lock file, which the
next write removes.
Readers need no lock: they see the old or the new file.  Every write copies the
whole file, so its cost grows with the file size.  ``flock`` may not work across
machines on network file systems.
"""

import contextlib
import fcntl
import json
import numbers
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .params import canonical_json, stable_id
from .versions import versions as current_versions

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MEASUREMENTS",
    "RUNS",
    "ResultsFile",
    "ResultsFileError",
    "read_tree",
    "write_tree",
]

FORMAT = "wetgran-results"
FORMAT_VERSION = 1
RUNS = "runs"
MEASUREMENTS = "measurements"
RUN_ATTRS = ("params", "versions", "finished_utc")
"""Attributes of a run group that are metadata, not caller data."""


class ResultsFileError(ValueError):
    """A results file is missing, unreadable, foreign, or lacks a requested entry."""


# ------------------------------------------------------------------ tree writer


def _member_name(key: Any, where: str) -> str:
    """Return ``key`` as an HDF5 member name (ints become strings)."""
    if isinstance(key, int) and not isinstance(key, bool):
        key = str(key)
    if not isinstance(key, str) or key in ("", ".") or "/" in key:
        raise ValueError(f"key {key!r} under {where!r} is not a valid name: use a non-empty "
                         "string without '/' (or an int)")
    return key


def _join(where: str, name: str) -> str:
    return f"{where.rstrip('/')}/{name}"


def _write_dataset(group: h5py.Group, name: str, value: Any, where: str) -> None:
    try:
        array = np.asarray(value)
    except ValueError as exc:
        raise ValueError(f"cannot store {where!r} as an array ({exc}): give a rectangular "
                         "array of numbers or strings") from exc
    compression = "gzip" if array.ndim > 0 else None
    if array.dtype.kind == "U":
        group.create_dataset(name, data=array.astype(object), dtype=h5py.string_dtype(),
                             compression=compression)
    elif array.dtype.kind in "biufcS":
        group.create_dataset(name, data=array, compression=compression)
    else:
        raise TypeError(f"cannot store {where!r}: arrays of dtype {array.dtype} are not "
                        "supported; use numbers or strings")


def write_tree(group: h5py.Group, data: Mapping[Any, Any]) -> None:
    """Write a nested mapping into ``group``.

    Parameters
    ----------
    group
        Open, writable HDF5 group.
    data
        Mapping from names (str without ``/``, or int) to values: a mapping
        becomes a subgroup, a numpy array, list or tuple a dataset (gzip unless
        0-d), a number, bool or str an attribute of ``group``.

    Raises
    ------
    ValueError
        For invalid or duplicate names, or ragged arrays.
    TypeError
        For values of another type (e.g. None or object arrays).
    """
    for key, value in data.items():
        name = _member_name(key, group.name)
        where = _join(group.name, name)
        if name in group or name in group.attrs:
            raise ValueError(f"duplicate key {where!r}: names must be unique per group")
        if isinstance(value, Mapping):
            write_tree(group.create_group(name, track_order=True), value)
        elif isinstance(value, np.ndarray | list | tuple):
            _write_dataset(group, name, value, where)
        elif isinstance(value, str | np.str_):
            group.attrs[name] = str(value)
        elif isinstance(value, numbers.Number | np.bool_):
            group.attrs[name] = value
        else:
            raise TypeError(f"cannot store {type(value).__name__} at {where!r}: use a mapping, "
                            "an array, a list, a number or a string")


def _from_attr(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return value


def _read_dataset(dataset: h5py.Dataset) -> np.ndarray:
    if h5py.check_string_dtype(dataset.dtype) is not None:
        return np.asarray(dataset.asstr()[()], dtype=str)
    return np.asarray(dataset[()])


def read_tree(group: h5py.Group, skip_attrs: tuple[str, ...] = ()) -> dict[str, Any]:
    """Read ``group`` recursively; the inverse of :func:`write_tree`.

    Parameters
    ----------
    group
        Open HDF5 group.
    skip_attrs
        Attribute names of ``group`` (not of subgroups) to leave out.

    Returns
    -------
    dict
        Subgroups as dicts, datasets as numpy arrays (strings as ``str`` arrays),
        attributes as Python scalars.
    """
    tree: dict[str, Any] = {name: _from_attr(value) for name, value in group.attrs.items()
                            if name not in skip_attrs}
    for name, member in group.items():
        tree[name] = read_tree(member) if isinstance(member, h5py.Group) \
            else _read_dataset(member)
    return tree


# ------------------------------------------------------------------ file access


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _default_mode() -> int:
    """Permissions of a newly created file under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _first_line(exc: BaseException) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def _check_format(f: h5py.File, path: Path) -> None:
    fmt = _from_attr(f.attrs.get("format"))
    if fmt is None:
        raise ResultsFileError(f"results file '{path}' is not a wetgran results file "
                               "(no 'format' attribute): choose another --out")
    if fmt != FORMAT:
        raise ResultsFileError(f"results file '{path}' has format {fmt!r}, not {FORMAT!r}: "
                               "choose another --out")
    version = _from_attr(f.attrs.get("format_version"))
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise ResultsFileError(f"results file '{path}' has format_version {version!r}, but this "
                               f"wetgran reads up to {FORMAT_VERSION}: upgrade wetgran")


class ResultsFile:
    """A wetgran results file; see the module docstring for layout and atomicity.

    The file is opened anew by every method, so a :class:`ResultsFile` holds no
    handle and can be shared between processes.  A missing file is created by
    the first write; reading it raises :class:`ResultsFileError`.

    Parameters
    ----------
    path
        Path of the HDF5 file.

    Raises
    ------
    ResultsFileError
        If ``path`` exists but is not a readable wetgran results file.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if self.path.exists():
            with self._open_read():
                pass

    def __repr__(self) -> str:
        return f"ResultsFile({str(self.path)!r})"

    @property
    def lock_path(self) -> Path:
        """The lock file ``<path>.lock`` (exists only while a write is in progress)."""
        return self.path.with_name(self.path.name + ".lock")

    def exists(self) -> bool:
        """Return whether the file exists (it is created by the first write)."""
        return self.path.exists()

    # ---------------------------------------------------------------- reading

    @contextlib.contextmanager
    def _open_read(self) -> Iterator[h5py.File]:
        if not self.path.exists():
            raise ResultsFileError(f"results file '{self.path}' does not exist: check the path "
                                   "or run a measurement first")
        if self.path.is_dir():
            raise ResultsFileError(f"results file '{self.path}' is a directory: "
                                   "choose another --out")
        try:
            f = h5py.File(self.path, "r")
        except OSError as exc:
            raise ResultsFileError(f"results file '{self.path}' is corrupt or not an HDF5 file "
                                   f"({_first_line(exc)}): restore it or choose another --out"
                                   ) from exc
        with f:
            _check_format(f, self.path)
            yield f

    def finished_runs(self) -> set[str]:
        """Return the ids of all runs stored in the file."""
        with self._open_read() as f:
            return set(f[RUNS]) if RUNS in f else set()

    def failed_runs(self) -> set[str]:
        """Return the ids of the stored runs that a run guard stopped (``status = "failed"``)."""
        with self._open_read() as f:
            if RUNS not in f:
                return set()
            return {name for name, group in f[RUNS].items()
                    if _from_attr(group.attrs.get("status")) == "failed"}

    def has_run(self, run_id: str) -> bool:
        """Return whether run ``run_id`` is stored in the file."""
        return run_id in self.finished_runs()

    def read_run(self, run_id: str) -> dict[str, Any]:
        """Return a stored run.

        Returns
        -------
        dict
            ``{"params": dict, "versions": dict, "finished_utc": str, "data": dict}``
            with ``data`` as read by :func:`read_tree`.

        Raises
        ------
        ResultsFileError
            If the file or the run does not exist.
        """
        name = _member_name(run_id, f"/{RUNS}")
        with self._open_read() as f:
            group = f.get(f"{RUNS}/{name}")
            if not isinstance(group, h5py.Group):
                count = len(f[RUNS]) if RUNS in f else 0
                raise ResultsFileError(f"run {run_id!r} is not in results file '{self.path}' "
                                       f"({count} finished runs): run it first")
            return {"params": json.loads(group.attrs["params"]),
                    "versions": json.loads(group.attrs["versions"]),
                    "finished_utc": _from_attr(group.attrs["finished_utc"]),
                    "data": read_tree(group, skip_attrs=RUN_ATTRS)}

    def run_metadata(self) -> dict[str, dict[str, Any]]:
        """Return the metadata of every stored run without reading its data.

        Returns
        -------
        dict
            ``run_id -> {"params": dict, "versions": dict, "finished_utc": str,
            "attrs": dict}``, with ``attrs`` the scalar caller data stored as
            attributes of the run group (e.g. ``wall_time``, ``n_atoms``).
        """
        out: dict[str, dict[str, Any]] = {}
        with self._open_read() as f:
            for name, group in (f[RUNS].items() if RUNS in f else ()):
                attrs = {k: _from_attr(v) for k, v in group.attrs.items()}
                out[name] = {"params": json.loads(attrs.pop("params")),
                             "versions": json.loads(attrs.pop("versions")),
                             "finished_utc": attrs.pop("finished_utc"), "attrs": attrs}
        return out

    def read_group(self, path: str) -> dict[str, Any]:
        """Return the group at ``path`` (e.g. ``"measurements/phi0.8"``) as by :func:`read_tree`.

        Raises
        ------
        ResultsFileError
            If the file or the group does not exist.
        """
        with self._open_read() as f:
            group = f.get(path)
            if not isinstance(group, h5py.Group):
                raise ResultsFileError(f"group {path!r} is not in results file '{self.path}'")
            return read_tree(group)

    # ---------------------------------------------------------------- writing

    @contextlib.contextmanager
    def _lock(self) -> Iterator[None]:
        """Hold the exclusive lock; the lock file is removed when the write is done.

        A writer that waited on a lock file which its holder then removed holds a
        lock on an unlinked file: it notices that the path no longer names the file
        it locked and tries again, so two writers never hold "the" lock at once.
        """
        while True:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
                try:
                    current = os.stat(self.lock_path).st_ino
                except FileNotFoundError:
                    current = None
            except BaseException:
                os.close(fd)
                raise
            if current == os.fstat(fd).st_ino:
                break
            os.close(fd)  # the lock file was removed meanwhile: lock the new one
        try:
            yield
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.lock_path)  # still holding the lock: no one else does
            os.close(fd)  # releases the lock

    def _remove_stale_temporaries(self) -> None:
        """Remove temporaries left by killed writers (call with the lock held)."""
        pattern = re.compile(re.escape(self.path.name) + r"\.tmp[a-z0-9_]{8}")
        for entry in self.path.parent.iterdir():
            if pattern.fullmatch(entry.name):
                entry.unlink(missing_ok=True)

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[h5py.File]:
        """Yield a writable copy of the file that replaces the original on success."""
        directory = self.path.parent
        if not directory.is_dir():
            raise ResultsFileError(f"cannot write results file '{self.path}': directory "
                                   f"'{directory}' does not exist; create it or choose another "
                                   "--out")
        with self._lock():
            self._remove_stale_temporaries()
            fd, name = tempfile.mkstemp(dir=directory, prefix=f"{self.path.name}.tmp", suffix="")
            os.close(fd)
            tmp = Path(name)
            try:
                if self.path.exists():
                    with self._open_read():
                        pass
                    shutil.copyfile(self.path, tmp)
                    shutil.copymode(self.path, tmp)
                    f = h5py.File(tmp, "r+")
                else:
                    os.chmod(tmp, _default_mode())
                    f = h5py.File(tmp, "w", track_order=True)
                    f.attrs["format"] = FORMAT
                    f.attrs["format_version"] = FORMAT_VERSION
                with f:
                    yield f
                _fsync(tmp)
                os.replace(tmp, self.path)
            except BaseException:
                tmp.unlink(missing_ok=True)
                raise
            _fsync(directory)

    def _require_group(self, f: h5py.File, path: str) -> h5py.Group:
        group: h5py.Group = f
        for part in path.split("/"):
            if part not in group:
                group.create_group(part, track_order=True)
            group = group[part]
            if not isinstance(group, h5py.Group):
                raise ResultsFileError(f"'{group.name}' in results file '{self.path}' is a "
                                       "dataset, not a group")
        return group

    def add_run(self, run_id: str, params: Mapping[str, Any], data: Mapping[Any, Any],
                versions: Mapping[str, str] | None = None, *, overwrite: bool = False) -> None:
        """Store a finished run atomically as ``/runs/<run_id>``.

        Parameters
        ----------
        run_id
            Stable id of ``params`` (:func:`wetgran.params.stable_id`).
        params
            Parameter dict, normally ``RunParams.to_dict()``; stored as canonical JSON.
        data
            Nested results, see :func:`write_tree`; the top-level names ``params``,
            ``versions`` and ``finished_utc`` are reserved.
        versions
            Software versions; default :func:`wetgran.versions.versions`.
        overwrite
            Replace a stored run with the same id instead of raising.

        Raises
        ------
        ValueError
            If ``run_id`` is not the id of ``params`` or ``data`` uses a reserved name.
        ResultsFileError
            If the run is already stored (and not ``overwrite``) or the file is not
            a wetgran results file.
        """
        name = _member_name(run_id, f"/{RUNS}")
        if name != stable_id(params):
            raise ValueError(f"run_id {run_id!r} is not the id of its params "
                             f"({stable_id(params)!r}): pass RunParams.run_id")
        reserved = [key for key in RUN_ATTRS if key in data]
        if reserved:
            raise ValueError(f"data of run {run_id!r} uses the reserved name(s) "
                             f"{', '.join(map(repr, reserved))}: rename them")
        attrs = {"params": canonical_json(params),
                 "versions": canonical_json(dict(versions or current_versions())),
                 "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}
        with self._transaction() as f:
            runs = self._require_group(f, RUNS)
            if name in runs:
                if not overwrite:
                    raise ResultsFileError(f"run {run_id!r} is already in results file "
                                           f"'{self.path}': skip it or pass overwrite=True")
                del runs[name]
            group = runs.create_group(name, track_order=True)
            group.attrs.update(attrs)
            write_tree(group, data)

    def add_group(self, path: str, data: Mapping[Any, Any], *, overwrite: bool = False) -> None:
        """Store ``data`` atomically as the group ``path``, e.g. ``"measurements/phi0.8"``.

        Parameters
        ----------
        path
            Group path outside ``/runs`` (use :meth:`add_run` for runs); missing
            parent groups are created.
        data
            Nested results, see :func:`write_tree`.
        overwrite
            Replace an existing group instead of raising.

        Raises
        ------
        ValueError
            If ``path`` is empty, invalid or inside ``/runs``.
        ResultsFileError
            If the group exists (and not ``overwrite``) or the file is not a wetgran
            results file.
        """
        parts = [_member_name(part, "/") for part in path.strip("/").split("/")]
        if parts[0] == RUNS:
            raise ValueError(f"group path {path!r} is inside '/{RUNS}': use add_run for runs, "
                             f"e.g. '{MEASUREMENTS}/<key>' for aggregated results")
        name = "/".join(parts)
        with self._transaction() as f:
            if name in f:
                if not overwrite:
                    raise ResultsFileError(f"group {name!r} is already in results file "
                                           f"'{self.path}': choose another key or pass "
                                           "overwrite=True")
                del f[name]
            write_tree(self._require_group(f, name), data)
