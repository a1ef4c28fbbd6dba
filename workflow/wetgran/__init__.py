"""wetgran: direct measurement of the yield stress of wet granular matter.

The package drives LAMMPS with the ``hertz/capillary`` pair style of the
wetgran plugin: it builds packings, shears them with Lees-Edwards boundary
conditions at decreasing rates, extrapolates the stress offsets to zero
shear rate and turns them into the von Mises yield stress.

>>> import wetgran
>>> lmp = wetgran.launch()          # lammps.lammps with the plugin loaded
>>> wetgran.plugin_path()           # absolute path of wetgranplugin.so
"""

from __future__ import annotations

import importlib.metadata

from .engine import PluginNotFoundError, StalePluginWarning, launch, plugin_path

try:
    __version__ = importlib.metadata.version("wetgran")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"

__all__ = ["PluginNotFoundError", "StalePluginWarning", "__version__", "launch", "plugin_path"]
