"""Start LAMMPS from Python with MPI resolved and the wetgran plugin loaded.

The ``lammps`` wheel links ``liblammps.so`` against ``libmpi.so.12`` from the
``mpich`` wheel, which lives outside the loader path.  :func:`preload_mpi`
loads it with ``RTLD_GLOBAL`` before :mod:`lammps` is imported, so no
``LD_LIBRARY_PATH`` is needed.  :func:`launch` is the one documented way to
get a :class:`lammps.lammps` instance that knows ``pair_style
hertz/capillary``.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

PLUGIN_NAME = "wetgranplugin.so"
_PACKAGE_DIR = Path(__file__).resolve().parent
_mpi_handle: ctypes.CDLL | None = None


class PluginNotFoundError(FileNotFoundError):
    """The compiled plugin ``wetgranplugin.so`` could not be located."""


class StalePluginWarning(UserWarning):
    """The plugin is older than the C++ sources of the checkout wetgran runs from."""


def mpi_library() -> Path | None:
    """Path of ``libmpi.so*`` shipped by the ``mpich`` wheel, if installed."""
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for entry in files:
        if entry.name == "libmpi.so.12":
            return Path(str(entry.locate())).resolve()
    candidate = Path(sys.prefix) / "lib" / "libmpi.so.12"
    return candidate if candidate.exists() else None


def preload_mpi() -> None:
    """Load the MPICH runtime globally so that ``liblammps.so`` can resolve it."""
    global _mpi_handle
    if _mpi_handle is not None:
        return
    lib = mpi_library()
    if lib is not None:
        _mpi_handle = ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)


def plugin_dir() -> str:
    """Directory holding ``wetgranplugin.so``.

    This is also the ``lammps.plugins`` entry point: the ``lmp`` command of
    the wheel appends it to ``LAMMPS_PLUGIN_PATH`` and auto-loads the plugin.
    """
    return str(plugin_path().parent)


def _installed_plugin() -> Path | None:
    """The plugin as recorded in the installed ``wetgran`` distribution, if any.

    An editable install keeps the Python sources in the checkout but the
    compiled plugin in site-packages; the distribution's file list knows where.
    """
    try:
        files = importlib.metadata.files("wetgran") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for entry in files:
        if entry.name == PLUGIN_NAME:
            return Path(str(entry.locate()))
    return None


def stale_sources(plugin: Path) -> list[Path]:
    """Plugin sources of the checkout that changed after ``plugin`` was built.

    Empty when wetgran does not run from a source checkout (an installed wheel).

    Parameters
    ----------
    plugin
        A built ``wetgranplugin.so``.
    """
    root = _PACKAGE_DIR.parents[1]
    sources = root / "lammps_plugin"
    if not (root / "CMakeLists.txt").is_file() or not sources.is_dir():
        return []
    built = plugin.stat().st_mtime
    return [p for p in (root / "CMakeLists.txt", *sorted(sources.iterdir()))
            if p.stat().st_mtime > built]


def plugin_path() -> Path:
    """Absolute path of the built plugin.

    Looked up in this order: the ``WETGRAN_PLUGIN`` environment variable, the
    package's ``_plugin`` directory (where ``pip install .`` puts it, and
    where ``cmake --install BUILD --prefix workflow`` puts it in a source
    tree), and the files of the installed ``wetgran`` distribution (an
    editable install, ``pip install -e .``).  A plugin found in the package or
    the distribution that is older than the checkout's C++ sources is used,
    with a :class:`StalePluginWarning` that says how to rebuild it.

    Raises
    ------
    PluginNotFoundError
        If no built plugin exists; the message says how to build it.
    """
    env = os.environ.get("WETGRAN_PLUGIN")
    candidates = [Path(env)] if env else []
    candidates.append(_PACKAGE_DIR / "_plugin" / PLUGIN_NAME)
    installed = _installed_plugin()
    if installed is not None:
        candidates.append(installed)
    for cand in candidates:
        if cand.is_file():
            stale = [] if env else stale_sources(cand)
            if stale:
                warnings.warn(
                    f"{cand} is older than {', '.join(p.name for p in stale)}: rebuild the "
                    "plugin with 'make install' (or rerun 'pip install -e .')",
                    StalePluginWarning, stacklevel=2)
            return cand.resolve()
    raise PluginNotFoundError(
        f"{PLUGIN_NAME} not found (looked in {', '.join(str(c) for c in candidates)}): "
        "install wetgran with its plugin ('pip install .' or 'make install' in the "
        "source tree) or set WETGRAN_PLUGIN to the plugin's path"
    )


def launch(
    args: Sequence[str] | None = None,
    *,
    screen: bool = False,
    log: str | None = "none",
    comm: Any = None,
) -> Any:
    """Create a LAMMPS instance with the ``hertz/capillary`` plugin loaded.

    Parameters
    ----------
    args
        Extra LAMMPS command-line arguments.
    screen
        Print LAMMPS screen output (default off).
    log
        Log file name passed to ``-log``; ``"none"`` (default) writes none.
    comm
        An ``mpi4py`` communicator, if LAMMPS should run on a sub-communicator.

    Returns
    -------
    lammps.lammps
        The instance; call ``close()`` when done.
    """
    preload_mpi()
    import lammps  # noqa: PLC0415  (must follow preload_mpi)

    cmdargs = list(args or [])
    if not screen:
        cmdargs += ["-screen", "none"]
    if log is not None:
        cmdargs += ["-log", log]
    lmp = lammps.lammps(cmdargs=cmdargs, comm=comm) if comm is not None else lammps.lammps(
        cmdargs=cmdargs
    )
    if not lmp.has_style("pair", "hertz/capillary"):
        lmp.command(f"plugin load {plugin_path()}")
    return lmp


def lammps_version() -> str:
    """Version of the installed LAMMPS wheel, without starting LAMMPS."""
    return importlib.metadata.version("lammps")
