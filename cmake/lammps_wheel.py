"""Print where the ``lammps`` wheel of this Python keeps what the plugin needs.

Run by ``CMakeLists.txt`` with the Python of the build (the isolated build
environment of ``pip install .``, or the target environment with
``--no-build-isolation``).  Nothing is imported: ``lammps`` needs
``libmpi.so.12`` to import, and its own ``LAMMPSConfig.cmake`` computes a
wrong prefix, so the package metadata are read instead.

Output, one CMake list on one line::

    <wheel version>;<LAMMPS version as LAMMPS prints it>;<lammps package dir>;<dir of mpi.h or "">

Exit status 1 (and no output) if no ``lammps`` distribution is installed.
"""

import datetime
import importlib.metadata
import importlib.util
import os
import sys


def _mpi_include_dir() -> str:
    """Directory of ``mpi.h`` from the ``mpich`` wheel, or ``""``."""
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        return ""
    for entry in files:
        if entry.name == "mpi.h":
            return os.path.dirname(os.path.realpath(str(entry.locate())))
    return ""


def main() -> int:
    try:
        version = importlib.metadata.version("lammps")
    except importlib.metadata.PackageNotFoundError:
        return 1
    spec = importlib.util.find_spec("lammps")
    if spec is None or spec.origin is None:
        return 1
    year, month, day = (int(part) for part in version.split(".")[:3])
    printed = datetime.date(year, month, day).strftime("%-d %b %Y")  # "22 Jul 2025"
    pydir = os.path.dirname(os.path.realpath(spec.origin))
    print(";".join([version, printed, pydir, _mpi_include_dir()]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
