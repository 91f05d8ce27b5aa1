"""The hinge pins: two per joint, one in each flange (the pin does not cross the groove) [mm].

A pin spans ``w/2 + gap <= |z| <= W/2``: it is pressed into the joint's outer link (its outer
knuckle holds the pin in a line-to-line hole; FDM holes print undersize, so this is a press fit)
and the inner link turns on it in its middle knuckle (the running hole, pin diameter plus the
clearance; :mod:`.chain`: the links alternate, odd elements outer). The press fit retains the pin; nothing protrudes into the groove or past the side faces.
A steel dowel pin of the same size (ISO 2338, m6) may replace a printed one (see the bill of materials).
"""

from __future__ import annotations

import numpy as np

from ..manifold_compat import cylinder
from ._solids import SEGS

__all__ = ["pin_solids", "pin_length_mm"]

MM = 1e3
_GROOVE_GAP_MM = 0.3  # the pin's inner end stays this far outside the groove wall [mm]


def pin_length_mm(geometry) -> float:
    """Length of one pin [mm]."""
    return 0.5 * (geometry.block_width_m - geometry.groove_width_m) * MM - _GROOVE_GAP_MM


def pin_solids(chain) -> list:
    """Every pin in place in the locked chain, profile frame [mm].

    Returns
    -------
    list of ``(joint index j (1-based), side +1 / -1, manifold3d.Manifold)``, two per joint
    """
    geo = chain.geometry
    L = pin_length_mm(geo)
    z0 = 0.5 * geo.groove_width_m * MM + _GROOVE_GAP_MM
    rod = cylinder(L, 0.5 * geo.pin_diameter_m * MM, SEGS)
    out = []
    for j, p in enumerate(np.asarray(chain.pins), start=1):
        out.append((j, +1, rod.translate((float(p[0]), float(p[1]), z0))))
        out.append((j, -1, rod.translate((float(p[0]), float(p[1]), -z0 - L))))
    return out
