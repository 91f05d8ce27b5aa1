"""The FDM rules a kit is checked against: a documented, overridable print profile (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from ..checks import InputError
from ._fields import check_ranged_fields

__all__ = ["PrintProfile"]


@dataclass(frozen=True)
class PrintProfile:
    """FDM printing rules (SI units; the defaults are a 0.4 mm nozzle in PLA/PETG).

    Parameters
    ----------
    nozzle_m : float, nozzle diameter [m] (0.4 mm)
    layer_height_m : float, layer height [m] (0.2 mm); a layer may overhang the one below by
        ``layer_height * tan(max_overhang)`` without support (how the overhang rule is measured)
    clearance_m : float, smallest gap between surfaces that move against each other [m] (0.3 mm):
        knuckle to knuckle (axial), boss to socket and core (radial); for a pin in its running hole
        it is the diametral clearance (hole minus pin diameter)
    min_wall_m : float, thinnest printable wall [m] (1.2 mm = three perimeters)
    max_overhang_rad : float, steepest printable overhang, measured from the vertical [rad] (45 deg)
    max_bridge_m : float, longest printable bridge between two supports [m] (10 mm)
    flow_mm3_s : float, volumetric flow for the print time estimate [mm^3/s] (8 mm^3/s)
    print_error_m : float, the print error assumed on every face for the lock accuracy [m] (0.1 mm)
    """

    nozzle_m: float = 0.4e-3
    layer_height_m: float = 0.2e-3
    clearance_m: float = 0.3e-3
    min_wall_m: float = 1.2e-3
    max_overhang_rad: float = math.radians(45.0)
    max_bridge_m: float = 10e-3
    flow_mm3_s: float = 8.0
    print_error_m: float = 0.1e-3

    _RANGES = {
        "nozzle_m": (0.1e-3, 1.2e-3, "m"),
        "layer_height_m": (0.04e-3, 0.8e-3, "m"),
        "clearance_m": (0.05e-3, 1.0e-3, "m"),
        "min_wall_m": (0.4e-3, 5e-3, "m"),
        "max_overhang_rad": (math.radians(20.0), math.radians(70.0), "rad"),
        "max_bridge_m": (0.0, 50e-3, "m"),
        "flow_mm3_s": (0.5, 100.0, "mm^3/s"),
        "print_error_m": (0.0, 0.5e-3, "m"),
    }

    def __post_init__(self):
        check_ranged_fields(self, "print_profile", self._RANGES)
        if self.layer_height_m > 0.8 * self.nozzle_m:
            raise InputError(f"print_profile.layer_height_m = {self.layer_height_m:g} m exceeds 0.8 x nozzle_m "
                             f"= {0.8 * self.nozzle_m:g} m")

    @property
    def overhang_step_mm(self) -> float:
        """How far a layer may reach past the one below without support [mm]."""
        return self.layer_height_m * 1e3 * math.tan(self.max_overhang_rad)

    def print_time_s(self, volume_mm3: float) -> float:
        """Print time estimate, volume over flow [s] (travel, infill and cooling ignored)."""
        return float(volume_mm3) / self.flow_mm3_s

    def replace(self, **changes) -> "PrintProfile":
        """A validated copy with some fields changed."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """The rules with their units in the keys."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
