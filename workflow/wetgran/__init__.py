"""wetgran: direct measurement of the yield stress of wet granular matter.

The package drives LAMMPS with the ``hertz/capillary`` pair style of the
wetgran plugin: it builds packings, shears them with Lees-Edwards boundary
conditions at decreasing rates, extrapolates the stress offsets to zero
shear rate and turns them into the von Mises yield stress.

>>> import wetgran
>>> lmp = wetgran.launch()          # lammps.lammps with the plugin loaded
>>> wetgran.plugin_path()           # absolute path of wetgranplugin.so
>>> wetgran.measure_to_target((0.8, 0.01), "out.h5", 0.05)  # sigma_y to +-5 %
"""

from __future__ import annotations

import importlib.metadata
from typing import Any

from .engine import PluginNotFoundError, StalePluginWarning, launch, plugin_path

try:
    __version__ = importlib.metadata.version("wetgran")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"

__all__ = ["PluginNotFoundError", "StalePluginWarning", "__version__", "launch",
           "measure_to_target", "plugin_path"]


def __getattr__(name: str) -> Any:
    """Import the measurement API on first use (``import wetgran`` stays light)."""
    if name == "measure_to_target":
        from .target import measure_to_target

        return measure_to_target
    raise AttributeError(f"module 'wetgran' has no attribute {name!r}")
