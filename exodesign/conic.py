"""Closed-form geometry of axis-aligned ellipse arcs (a circle is an ellipse with equal axes).

An arc is the set ``(cx + ax cos t, cy + ay sin t)`` for ``t`` in ``[t0, t1]``,
traversed counter-clockwise (``t`` increasing). All lengths in metres, angles
in radians. Pure NumPy; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipeinc

__all__ = [
    "ConicArc",
    "ellipse_point",
    "ellipse_tangent",
    "ellipse_arc_length",
    "tangent_from_point",
]


def ellipse_point(cx, cy, ax, ay, t):
    """Point on the ellipse at parameter ``t``.

    Returns
    -------
    (..., 2) float, position [m]
    """
    t = np.asarray(t, dtype=float)
    return np.stack([cx + ax * np.cos(t), cy + ay * np.sin(t)], axis=-1)


def ellipse_tangent(ax, ay, t):
    """Unit tangent at ``t`` in the direction of increasing ``t`` (counter-clockwise).

    Returns
    -------
    (..., 2) float, unit vector
    """
    t = np.asarray(t, dtype=float)
    v = np.stack([-ax * np.sin(t), ay * np.cos(t)], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def ellipse_arc_length(ax, ay, t0, t1):
    """Exact arc length of the ellipse between parameters ``t0`` and ``t1`` [m].

    Uses the incomplete elliptic integral of the second kind:
    ``ds = sqrt(ax^2 sin^2 t + ay^2 cos^2 t) dt = ay sqrt(1 - m sin^2 t) dt`` with
    ``m = 1 - ax^2/ay^2`` (``m < 0`` is allowed and handled by SciPy). Signed:
    negative when ``t1 < t0``.
    """
    m = 1.0 - (ax / ay) ** 2
    return ay * (ellipeinc(np.asarray(t1, dtype=float), m) - ellipeinc(np.asarray(t0, dtype=float), m))


def tangent_from_point(cx, cy, ax, ay, px, py, side: int = 1):
    """Tangent point on the ellipse seen from the external point ``(px, py)``.

    With ``side=1``, of the two tangents returns the one for which the ellipse
    lies on the *right* of the ray from P to the tangent point E: a string
    pulled from P that wraps the ellipse counter-clockwise leaves it there.
    ``side=-1`` gives the other one (ellipse on the left). Closed form: the
    affine map ``(x - cx)/ax, (y - cy)/ay`` sends the ellipse to the unit
    circle, where the tangent points from ``p`` are ``(p -+ s J p)/|p|^2`` with
    ``s = sqrt(|p|^2 - 1)`` and ``J`` the +90 degree rotation.

    Parameters
    ----------
    px, py : (...) float, external point [m]

    Returns
    -------
    t : (...) float, ellipse parameter of E in (-pi, pi] [rad]
    outside : (...) bool, False where P is inside the ellipse (no tangent; ``t`` is then 0)
    """
    ux = (np.asarray(px, dtype=float) - cx) / ax
    uy = (np.asarray(py, dtype=float) - cy) / ay
    n2 = ux * ux + uy * uy
    outside = n2 > 1.0
    s = np.sqrt(np.where(outside, n2 - 1.0, 0.0))
    # q = (u -+ s J u) / |u|^2 with J u = (-uy, ux); atan2 is scale-free so skip the division
    s = s * side
    t = np.arctan2(uy - s * ux, ux + s * uy)
    return np.where(outside, t, 0.0), outside


@dataclass(frozen=True)
class ConicArc:
    """An axis-aligned ellipse arc ``(cx + ax cos t, cy + ay sin t)``, ``t0 <= t <= t1``.

    Attributes
    ----------
    cx, cy : float, centre [m]
    ax, ay : float, semi-axes along x and y [m] (equal for a circle)
    t0, t1 : float, parameter range [rad], ``t0 <= t1``, traversed counter-clockwise
    """

    cx: float
    cy: float
    ax: float
    ay: float
    t0: float
    t1: float

    def point(self, t):
        """(..., 2) position [m] at parameter ``t`` [rad]."""
        return ellipse_point(self.cx, self.cy, self.ax, self.ay, t)

    def tangent(self, t):
        """(..., 2) unit tangent at ``t`` towards increasing ``t``."""
        return ellipse_tangent(self.ax, self.ay, t)

    @property
    def start(self) -> np.ndarray:
        """(2,) point at ``t0`` [m]."""
        return self.point(self.t0)

    @property
    def end(self) -> np.ndarray:
        """(2,) point at ``t1`` [m]."""
        return self.point(self.t1)

    @property
    def length(self) -> float:
        """Arc length from ``t0`` to ``t1`` [m]."""
        return float(ellipse_arc_length(self.ax, self.ay, self.t0, self.t1))

    def length_from_start(self, t):
        """Arc length from ``t0`` to ``t`` [m]."""
        return ellipse_arc_length(self.ax, self.ay, self.t0, t)

    def with_range(self, t0: float, t1: float) -> "ConicArc":
        """The same conic over another parameter range."""
        return ConicArc(self.cx, self.cy, self.ax, self.ay, float(t0), float(t1))

    def shifted(self, dx: float, dy: float) -> "ConicArc":
        """The arc translated by ``(dx, dy)`` [m]."""
        return ConicArc(self.cx + dx, self.cy + dy, self.ax, self.ay, self.t0, self.t1)
