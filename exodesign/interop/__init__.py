"""Files other tools open: an OpenSim model of the device (:mod:`exodesign.interop.opensim`).

OpenSim itself is imported only in a child process (see :mod:`exodesign.interop.opensim`).
"""

from .opensim import OpenSimExport, export_opensim, inspect_opensim, opensim_available

__all__ = ["OpenSimExport", "export_opensim", "inspect_opensim", "opensim_available"]
