"""Versions of the software that produced a result, recorded with every run."""

import functools
import importlib.metadata
import platform

import h5py
import numpy as np

__all__ = ["PLUGIN_VERSION", "distribution_version", "versions"]

PLUGIN_VERSION = "0.1.0"
"""Version of the wetgran LAMMPS plugin (pair style and fixes) in ``lammps_plugin/``."""


def distribution_version(name: str, fallback: str) -> str:
    """Return the installed version of distribution ``name``, or ``fallback``.

    Reads the package metadata only; nothing is imported (in particular LAMMPS is
    not started).

    Parameters
    ----------
    name
        Distribution name, e.g. ``"lammps"``.
    fallback
        Returned when the distribution is not installed.
    """
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return fallback


def versions() -> dict[str, str]:
    """Return the versions of LAMMPS, the plugin, wetgran, Python, numpy, h5py and HDF5.

    The metadata are looked up once per process (installing packages meanwhile is not noticed);
    every call returns a fresh dict.

    Returns
    -------
    dict of str to str
        Keys ``lammps`` (``"not installed"`` if missing), ``plugin``, ``wetgran``
        (``"0+unknown"`` if wetgran is not installed, e.g. run from a checkout),
        ``python``, ``numpy``, ``h5py`` and ``hdf5`` (the HDF5 library h5py uses).
    """
    return dict(_versions())


@functools.cache
def _versions() -> dict[str, str]:
    """Look the versions up (cached; callers get copies)."""
    return {
        "lammps": distribution_version("lammps", "not installed"),
        "plugin": PLUGIN_VERSION,
        "wetgran": distribution_version("wetgran", "0+unknown"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "h5py": h5py.__version__,
        "hdf5": h5py.version.hdf5_version,
    }
