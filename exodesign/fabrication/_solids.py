"""Small manifold3d building blocks in millimetres shared by the kit's parts (no round constructor here:
circles are polygons built with NumPy, so nothing depends on manifold3d's 3.x / 4.x keyword)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["poly", "circle_pts", "teardrop", "box", "extrude_z", "extrude_y", "place", "rod"]

SEGS = 48  # segments of every round hole and boss [-]


def poly(points):
    """A CrossSection from one (k, 2) ring, wound counter-clockwise."""
    from manifold3d import CrossSection

    p = np.asarray(points, dtype=float)
    x, y = p[:, 0], p[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0:
        p = p[::-1]
    return CrossSection([p])


def circle_pts(centre, r, n: int = SEGS, phase: float = 0.0):
    """(n, 2) vertices of a regular n-gon of circumradius ``r`` around ``centre``."""
    a = phase + np.arange(n) * (2 * math.pi / n)
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])


def teardrop(centre, r, up):
    """A round hole with a 45 deg roof towards ``up`` (2D unit vector): prints without support."""
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    c = np.asarray(centre, dtype=float)
    side = np.array([-up[1], up[0]])
    s = r / math.sqrt(2.0)
    roof = [c + s * side + s * up, c + r * math.sqrt(2.0) * up, c - s * side + s * up, c]
    return poly(circle_pts(c, r)) + poly(roof)


def box(lo, hi):
    """An axis-aligned box between corners ``lo`` and ``hi`` (3,)."""
    from manifold3d import Manifold

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def extrude_z(section, z0, z1):
    """Extrude an X-Y CrossSection over ``z0 <= Z <= z1``."""
    return section.extrude(float(z1 - z0)).translate((0.0, 0.0, float(z0)))


def extrude_y(section_xz, y0, y1):
    """Extrude a CrossSection drawn in (X, Z) coordinates along Y over ``y0 <= Y <= y1``."""
    m = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0]])  # (a, b, c) -> (a, c, -b)
    return section_xz.extrude(float(y1 - y0)).transform(m).translate((0.0, float(y0), 0.0))


def rod(centre_xz, r, y0, y1, n: int = SEGS):
    """A round rod along Y through ``(X, Z) = centre_xz`` over ``y0..y1``."""
    return extrude_y(poly(circle_pts(centre_xz, r, n)), y0, y1)


def place(solid, origin, e_s):
    """Move a solid from a local frame (X = outward normal, Y = ``e_s``, Z) to the profile frame [mm].

    ``origin`` (2,) and the unit tangent ``e_s`` (2,) are in the profile frame; the outward normal is
    ``(e_s_y, -e_s_x)``, so the map is a proper rotation.
    """
    t = np.asarray(e_s, dtype=float)
    u = np.array([t[1], -t[0]])
    m = np.array([[u[0], t[0], 0.0, origin[0]], [u[1], t[1], 0.0, origin[1]], [0.0, 0.0, 1.0, 0.0]])
    return solid.transform(m)
