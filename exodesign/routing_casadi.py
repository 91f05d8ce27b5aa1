"""CasADi twin of :mod:`exodesign.routing`: symbolic tangent point, moment arm and path length.

The same taut-hull construction and the same closed-form candidates as the
NumPy code, written with CasADi ``if_else`` so that IPOPT gets exact
derivatives with respect to the profile constants, the attachment and theta.
The ellipse arc length uses Carlson's symmetric elliptic integrals with a
fixed number of duplication steps, exact to rounding.

Two levels:

* :func:`hull_from_profile` builds the symbolic hull from the nine eq. 1
  constants (with the bridge at B chosen by ``if_else`` on the sign of the C0
  gap, as in :func:`exodesign.routing.taut_hull`);
* :func:`route_on_hull` routes the tendon over any symbolic hull. The
  optimizer builds C1-continuous hulls directly and calls this one.

:func:`routing_function` wraps both into a ``casadi.Function``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from .routing import ST_A, ST_B, ST_C, ST_CIRC, ST_ELL

__all__ = [
    "SymArc",
    "SymHull",
    "ellipe_inc",
    "ellipse_arc_length",
    "hull_from_profile",
    "route_on_hull",
    "routing_function",
    "PROFILE_FIELDS",
    "ATTACHMENT_FIELDS",
]

PROFILE_FIELDS = ("xc", "yc", "R", "xe", "ye", "a", "b", "x_b", "x_c")
ATTACHMENT_FIELDS = ("c1", "c2", "c3", "c4")
_GAP_TOL = 1e-9  # [m] same as exodesign.routing
_CARLSON_STEPS = 12  # the duplication error shrinks 4096x per step past the first few


def _rf(x, y, z):
    """Carlson's R_F(x, y, z) by duplication (fixed steps) and the 5th-order series."""
    for _ in range(_CARLSON_STEPS):
        sx, sy, sz = ca.sqrt(x), ca.sqrt(y), ca.sqrt(z)
        lam = sx * sy + sx * sz + sy * sz
        x, y, z = (x + lam) / 4, (y + lam) / 4, (z + lam) / 4
    a = (x + y + z) / 3
    dx, dy = 1 - x / a, 1 - y / a
    dz = -(dx + dy)
    e2 = dx * dy - dz * dz
    e3 = dx * dy * dz
    return (1 - e2 / 10 + e3 / 14 + e2 * e2 / 24 - 3 * e2 * e3 / 44) / ca.sqrt(a)


def _rd(x, y, z):
    """Carlson's R_D(x, y, z) by duplication (fixed steps) and the series of Numerical Recipes."""
    total, fac = 0, 1.0
    for _ in range(_CARLSON_STEPS):
        sx, sy, sz = ca.sqrt(x), ca.sqrt(y), ca.sqrt(z)
        lam = sx * sy + sx * sz + sy * sz
        total = total + fac / (sz * (z + lam))
        fac = fac / 4
        x, y, z = (x + lam) / 4, (y + lam) / 4, (z + lam) / 4
    a = (x + y + 3 * z) / 5
    dx, dy, dz = (a - x) / a, (a - y) / a, (a - z) / a
    ea = dx * dy
    eb = dz * dz
    ec = ea - eb
    ed = ea - 6 * eb
    ee = ed + ec + ec
    c1, c2, c3, c4 = 3 / 14, 1 / 6, 9 / 22, 3 / 26
    c5, c6 = 0.25 * c3, 1.5 * c4
    series = 1 + ed * (-c1 + c5 * ed - c6 * dz * ee) + dz * (c2 * ee + dz * (-c3 * ec + dz * c4 * ea))
    return 3 * total + fac * series / (a * ca.sqrt(a))


def ellipe_inc(phi, m):
    """Incomplete elliptic integral of the second kind E(phi | m) for phi in [0, pi], m < 1.

    Matches ``scipy.special.ellipeinc`` to rounding; differentiable except at phi = pi/2
    exactly (sqrt of zero inside the duplication).
    """
    s = ca.sin(phi)
    c2 = ca.cos(phi) ** 2
    y = 1 - m * s * s
    e1 = s * _rf(c2, y, 1) - m / 3 * s**3 * _rd(c2, y, 1)
    full = 2 * (_rf(0, 1 - m, 1) - m / 3 * _rd(0, 1 - m, 1))
    return ca.if_else(phi <= math.pi / 2, e1, full - e1)


def ellipse_arc_length(ax, ay, t0, t1):
    """Arc length of the ellipse between parameters t0 <= t1 in [0, pi] [m] (symbolic)."""
    m = 1 - (ax / ay) ** 2
    return ay * (ellipe_inc(t1, m) - ellipe_inc(t0, m))


@dataclass(frozen=True)
class SymArc:
    """A symbolic counter-clockwise ellipse arc: centre, semi-axes [m], parameter range [rad]."""

    cx: object
    cy: object
    ax: object
    ay: object
    t0: object
    t1: object

    def point(self, t):
        return self.cx + self.ax * ca.cos(t), self.cy + self.ay * ca.sin(t)

    def tangent(self, t):
        return -self.ax * ca.sin(t), self.ay * ca.cos(t)

    def length_to(self, t):
        return ellipse_arc_length(self.ax, self.ay, self.t0, t)


@dataclass(frozen=True)
class SymHull:
    """Symbolic taut hull: two arcs (ellipse, circle) and four vertices A, V1, V2, C.

    ``vertex_states`` and ``vertex_length`` are per vertex; a C1 hull has V1 = V2 = B.
    """

    arcs: tuple
    arc_states: tuple
    arc_start_length: tuple
    vertices: tuple
    vertex_states: tuple
    vertex_length: tuple


def _tangent_param(arc: SymArc, px, py, side=1):
    ux = (px - arc.cx) / arc.ax
    uy = (py - arc.cy) / arc.ay
    n2 = ux * ux + uy * uy
    s = side * ca.sqrt(ca.fmax(n2 - 1, 0))
    return ca.atan2(uy - s * ux, ux + s * uy), n2 > 1


def hull_from_profile(p: dict) -> SymHull:
    """Symbolic taut hull of the eq. 1 profile with constants ``p`` (keys :data:`PROFILE_FIELDS`).

    Mirrors :func:`exodesign.routing.taut_hull`. The caller must keep the
    profile in the closed-form bridgeable family (the NumPy function raises otherwise).
    """
    xc, yc, R, xe, ye, a, b, x_b, x_c = (p[k] for k in PROFILE_FIELDS)

    def acos_clip(v):
        return ca.acos(ca.fmin(ca.fmax(v, -1), 1))

    ell = SymArc(-xe, -ye, a, b, acos_clip(xe / a), acos_clip((x_b + xe) / a))
    cir = SymArc(-xc, -yc, R, R, acos_clip((x_b + xc) / R), acos_clip((x_c + xc) / R))
    bex, bey = ell.point(ell.t1)
    bcx, bcy = cir.point(cir.t0)
    gap = bcy - bey
    out, inw = gap > _GAP_TOL, gap < -_GAP_TOL
    # outward step: the string rests on the circle's end and bridges to the ellipse
    t_out, _ = _tangent_param(ell, bcx, bcy, side=1)
    # inward step: the string leaves the ellipse's end and bridges to the circle
    t_in, _ = _tangent_param(cir, bex, bey, side=-1)
    te1 = ca.if_else(out, t_out, ell.t1)
    tc0 = ca.if_else(inw, t_in, cir.t0)
    ell = SymArc(ell.cx, ell.cy, ell.ax, ell.ay, ell.t0, te1)
    cir = SymArc(cir.cx, cir.cy, cir.ax, cir.ay, tc0, cir.t1)
    v1 = ell.point(te1)
    v2 = cir.point(tc0)
    le = ell.length_to(ell.t1)
    lb = ca.sqrt((v2[0] - v1[0]) ** 2 + (v2[1] - v1[1]) ** 2 + 1e-300)
    lb = ca.if_else(ca.logic_or(out, inw), lb, 0)
    lc = cir.length_to(cir.t1)
    return SymHull(
        arcs=(ell, cir),
        arc_states=(ST_ELL, ST_CIRC),
        arc_start_length=(0, le + lb),
        vertices=(ell.point(ell.t0), v1, v2, cir.point(cir.t1)),
        vertex_states=(ST_A, ca.if_else(out, ST_ELL, ST_B), ca.if_else(inw, ST_CIRC, ST_B), ST_C),
        vertex_length=(0, le, le + lb, le + lb + lc),
    )


def route_on_hull(hull: SymHull, attachment: dict, theta, *, with_length: bool = True) -> dict:
    """Route the tendon over a symbolic hull at knee flexion ``theta`` [rad].

    Parameters
    ----------
    hull : SymHull, in the profile frame
    attachment : dict with keys c1..c4 (symbolic or numeric) [m]
    theta : scalar symbolic or numeric, knee flexion [rad]

    Returns
    -------
    dict with ``E`` (2-tuple, knee frame [m]), ``D`` (2-tuple [m]), ``moment_arm`` [m],
    ``path_length`` [m] (if ``with_length``) and ``state`` (index into CONTACT_STATES).
    """
    c1, c2, c3, c4 = (attachment[k] for k in ATTACHMENT_FIELDS)
    ox, oy = c2, -c1
    c, s = ca.cos(theta), ca.sin(theta)
    dx = c * c4 - s * c3 - ox
    dy = s * c4 + c * c3 - oy
    ex, ey = hull.vertices[0]
    state = hull.vertex_states[0]
    lh = hull.vertex_length[0]
    for (vx, vy), st, ln in zip(hull.vertices[1:], hull.vertex_states[1:], hull.vertex_length[1:]):
        better = (ex - dx) * (vy - dy) - (ey - dy) * (vx - dx) > 0
        ex, ey = ca.if_else(better, vx, ex), ca.if_else(better, vy, ey)
        state = ca.if_else(better, st, state)
        lh = ca.if_else(better, ln, lh)
    for arc, st, l0 in zip(hull.arcs, hull.arc_states, hull.arc_start_length):
        t, outside = _tangent_param(arc, dx, dy)
        tx, ty = arc.point(t)
        better = outside * (t >= arc.t0) * (t <= arc.t1)
        better = better * ((ex - dx) * (ty - dy) - (ey - dy) * (tx - dx) > 0)
        ex, ey = ca.if_else(better, tx, ex), ca.if_else(better, ty, ey)
        state = ca.if_else(better, st, state)
        if with_length:
            tcl = ca.fmin(ca.fmax(t, arc.t0), arc.t1)
            lh = ca.if_else(better, l0 + arc.length_to(tcl), lh)
    Ex, Ey, Dx, Dy = ex + ox, ey + oy, dx + ox, dy + oy
    dist = ca.sqrt((Dx - Ex) ** 2 + (Dy - Ey) ** 2)
    out = {"E": (Ex, Ey), "D": (Dx, Dy), "moment_arm": (Ex * Dy - Ey * Dx) / dist, "state": state}
    if with_length:
        out["path_length"] = dist + lh
    return out


def routing_function(name: str = "routing") -> ca.Function:
    """A ``casadi.Function`` ``(profile[9], attachment[4], theta) -> (E[2], moment_arm, path_length, state)``.

    Inputs are the nine eq. 1 constants in :data:`PROFILE_FIELDS` order and the
    four attachment constants in :data:`ATTACHMENT_FIELDS` order [m], theta
    [rad]. ``Function.map`` vectorises it over angles.
    """
    P = ca.SX.sym("profile", len(PROFILE_FIELDS))
    A = ca.SX.sym("attachment", len(ATTACHMENT_FIELDS))
    th = ca.SX.sym("theta")
    hull = hull_from_profile({k: P[i] for i, k in enumerate(PROFILE_FIELDS)})
    r = route_on_hull(hull, {k: A[i] for i, k in enumerate(ATTACHMENT_FIELDS)}, th)
    return ca.Function(
        name,
        [P, A, th],
        [ca.vertcat(*r["E"]), r["moment_arm"], r["path_length"], r["state"]],
        ["profile", "attachment", "theta"],
        ["E", "moment_arm", "path_length", "state"],
    )
