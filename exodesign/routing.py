"""Tendon routing over the chain: tangent point E (eq. 4), moment arm (eq. 5), path length.

Frames (Fig. 2). The *knee frame* is fixed to the calf with its origin O at the
knee centre, y along the calf's long axis towards the thigh and x anterior.
The profile of eq. 1 sits in it translated (eq. 2): a profile point ``(u, v)``
is at ``(u + c2, v - c1)``. The Bowden termination D is fixed to the thigh and
rotates with the knee flexion angle theta (eq. 3): ``D = Rot(theta) (c4, c3)``.

The tendon is a taut string. From D it runs straight to the contact point E,
then along the profile's *taut hull* to A (and on down the calf to the
elastic belt, a constant length that is not counted). The taut hull is the
profile where it is convex; where it is not (Table I as published has a
0.52 mm outward step at B), the string bridges straight across, here from a
tangent point on the ellipse to the circle's end at B. E is the support point
of the line from D over the hull: the hull lies on the right of the ray D->E.

The contact state at each angle is one of :data:`CONTACT_STATES`:

``"A"``        E = A, the tendon does not wrap yet;
``"ellipse"``  smooth tangency on the ellipse;
``"B"``        resting on the corner or step at B;
``"circle"``   smooth tangency on the circle;
``"C"``        the chain is fully developed and the tendon leaves at C.

Every candidate for E is found in closed form (tangents from a point to an
ellipse or circle via an affine map to the unit circle); there is no root
search. The moment arm is signed: ``l_a = dL/dtheta``, positive when the
tendon extends the knee (it passes anterior of O), equal to eq. 5's distance.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from .checks import InputError, check_real_fields, require_keys
from .conic import ConicArc, ellipse_arc_length, tangent_from_point
from .profile import ChainProfile

__all__ = [
    "Attachment",
    "TautHull",
    "Route",
    "CONTACT_STATES",
    "THETA_MIN_DEG",
    "THETA_MAX_DEG",
    "taut_hull",
    "tangent_point",
    "moment_arm",
    "path_length",
    "contact_state",
    "route",
    "route_arrays",
    "RouteResult",
]

CONTACT_STATES = ("A", "ellipse", "B", "circle", "C")
ST_A, ST_ELL, ST_B, ST_CIRC, ST_C = range(5)

#: Valid knee flexion range of the geometry functions [deg]; 0-145 deg is the working range.
THETA_MIN_DEG = -10.0
THETA_MAX_DEG = 170.0
_TH_LO = math.radians(THETA_MIN_DEG)
_TH_HI = math.radians(THETA_MAX_DEG)
_GAP_TOL = 1e-9  # [m] below this the profile counts as C0-continuous at B


@dataclass(frozen=True)
class Attachment:
    """Placement of the chain and of the Bowden termination D (eqs. 2-3) [m].

    Parameters
    ----------
    c1 : float, profile-to-knee offset in -y: a profile point (u, v) is at (u + c2, v - c1) [m]
    c2 : float, x of A in the knee frame [m]
    c3 : float, y of D at theta = 0 (height of D above the knee centre) [m]
    c4 : float, x of D at theta = 0 (D in front of the knee axis) [m]
    """

    c1: float
    c2: float
    c3: float
    c4: float

    def __post_init__(self):
        check_real_fields(self, "attachment")

    def D(self, theta):
        """Bowden termination D in the knee frame (eq. 3).

        Parameters
        ----------
        theta : (...) float, knee flexion [rad]

        Returns
        -------
        (..., 2) float, position [m]
        """
        th = np.asarray(theta, dtype=float)
        c, s = np.cos(th), np.sin(th)
        return np.stack([c * self.c4 - s * self.c3, s * self.c4 + c * self.c3], axis=-1)

    @property
    def offset(self) -> np.ndarray:
        """(2,) translation from the profile frame to the knee frame, (c2, -c1) [m]."""
        return np.array([self.c2, -self.c1])

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Attachment":
        return cls(**require_keys(d, [f.name for f in fields(cls)], "attachment"))


# ---------------------------------------------------------------------------- taut hull
@dataclass(frozen=True)
class TautHull:
    """The convex path a taut string follows over a profile, in the profile frame.

    Attributes
    ----------
    arcs : tuple of ConicArc, the wrapped arcs in order from A (ellipse, circle)
    arc_states : tuple of int, contact state code of a tangency on each arc
    arc_start_length : (k,) float, hull length from A to each arc's start [m]
    vertices : (m, 2) float, points where E can rest other than a smooth tangency,
        A first and C last, in order [m]
    vertex_states : (m,) int, contact state code of each vertex
    vertex_length : (m,) float, hull length from A to each vertex [m]
    bridge : (2, 2) float or None, the straight bridge at B (start, end) [m]
    centre, radius : (2,) float and float, a circle enclosing the hull [m] (a fast
        pre-test for :meth:`contains`)
    """

    arcs: tuple
    arc_states: tuple
    arc_start_length: np.ndarray
    vertices: np.ndarray
    vertex_states: np.ndarray
    vertex_length: np.ndarray
    bridge: np.ndarray | None
    centre: np.ndarray
    radius: float

    @property
    def length(self) -> float:
        """Hull length A..C [m]."""
        return float(self.vertex_length[-1])

    def contains(self, p) -> np.ndarray:
        """True where ``p`` lies in the closed convex region bounded by the hull and the chord C-A.

        Parameters
        ----------
        p : (..., 2) float, points in the profile frame [m]
        """
        p = np.asarray(p, dtype=float)
        px, py = p[..., 0], p[..., 1]
        v = self.vertices
        inside_poly = np.ones(px.shape, dtype=bool)
        for i in range(len(v)):
            a, b = v[i], v[(i + 1) % len(v)]
            inside_poly &= (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]) >= -1e-12
        inside = inside_poly
        for arc in self.arcs:
            s, e = arc.start, arc.end
            right_of_chord = (e[0] - s[0]) * (py - s[1]) - (e[1] - s[1]) * (px - s[0]) <= 0.0
            in_conic = ((px - arc.cx) / arc.ax) ** 2 + ((py - arc.cy) / arc.ay) ** 2 <= 1.0 + 1e-12
            inside = inside | (right_of_chord & in_conic)
        return inside


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def taut_hull(profile: ChainProfile) -> TautHull:
    """Build the taut-string hull of ``profile`` (cached on the profile instance).

    At B the two pieces meet in one of four ways, each in closed form:

    * C0 and convex (smooth, or a convex kink): the string follows both arcs;
    * the circle starts above the ellipse (outward step, Table I): the string
      rests on the circle's end and bridges to its tangent point on the ellipse;
    * the circle starts below the ellipse (inward step): the string leaves the
      ellipse's end and bridges to its tangent point on the circle.

    Raises
    ------
    InputError
        If the junction is concave in a way that needs a bitangent between the
        two conics (not a closed form); make the profile C1 at B instead.
    """
    cached = profile.__dict__.get("_taut_hull")
    if cached is not None:
        return cached
    e, c = profile.ellipse_arc, profile.circle_arc
    gap = profile.c0_gap
    bridge = None
    if gap > _GAP_TOL:
        bc = c.start
        t, outside = tangent_from_point(e.cx, e.cy, e.ax, e.ay, bc[0], bc[1])
        t = float(t)
        tb = e.point(t)
        corner = _cross(*(bc - tb), *c.tangent(c.t0))
        if not (outside and e.t0 <= t <= e.t1 and corner >= 0.0):
            raise InputError(
                f"profile step at B (c0_gap = {gap * 1e3:.3f} mm) is not bridgeable in closed form; "
                "make the profile continuous at B"
            )
        e = e.with_range(e.t0, t)
        bridge = np.array([tb, bc])
        vstates = [ST_A, ST_ELL, ST_B, ST_C]
    elif gap < -_GAP_TOL:
        be = e.end
        t, outside = tangent_from_point(c.cx, c.cy, c.ax, c.ay, be[0], be[1], side=-1)
        t = float(t)
        tc = c.point(t)
        corner = _cross(*e.tangent(e.t1), *(tc - be))
        if not (outside and c.t0 <= t <= c.t1 and corner >= 0.0):
            raise InputError(
                f"profile step at B (c0_gap = {gap * 1e3:.3f} mm) is not bridgeable in closed form; "
                "make the profile continuous at B"
            )
        c = c.with_range(t, c.t1)
        bridge = np.array([be, tc])
        vstates = [ST_A, ST_B, ST_CIRC, ST_C]
    else:
        kink = _cross(*e.tangent(e.t1), *c.tangent(c.t0))
        if kink < -1e-9:
            raise InputError(
                f"profile has a concave kink at B (slope jump {profile.slope_jump:+.4f}); "
                "the tendon would bridge it on a bitangent: make the profile C1 at B"
            )
        vstates = [ST_A, ST_B, ST_C]
    le, lc = e.length, c.length
    lbridge = 0.0 if bridge is None else float(np.hypot(*(bridge[1] - bridge[0])))
    if bridge is None:
        vertices = np.array([e.start, e.end, c.end])
        vlen = np.array([0.0, le, le + lc])
    else:
        vertices = np.array([e.start, bridge[0], bridge[1], c.end])
        vlen = np.array([0.0, le, le + lbridge, le + lbridge + lc])
    for arc in (e, c):
        if not 0.0 <= arc.t0 <= arc.t1 <= math.pi:
            raise InputError(f"profile arc parameter range [{arc.t0:g}, {arc.t1:g}] rad is not within an upper half")
    dense = np.concatenate([e.point(np.linspace(e.t0, e.t1, 64)), c.point(np.linspace(c.t0, c.t1, 64))])
    centre = 0.5 * (dense.min(axis=0) + dense.max(axis=0))
    # chord sagitta of a 64-point sampling is far below 1 mm; pad by 5 mm to be safe
    radius = float(np.max(np.hypot(*(dense - centre).T))) + 5e-3
    hull = TautHull(
        arcs=(e, c),
        arc_states=(ST_ELL, ST_CIRC),
        arc_start_length=np.array([0.0, le + lbridge]),
        vertices=vertices,
        vertex_states=np.array(vstates),
        vertex_length=vlen,
        bridge=bridge,
        centre=centre,
        radius=radius,
    )
    profile.__dict__["_taut_hull"] = hull  # frozen dataclass: cache outside the fields
    return hull


# ---------------------------------------------------------------------------- vectorised solver
@dataclass(frozen=True)
class RouteResult:
    """Routing at an array of knee angles, all in the knee frame.

    Attributes
    ----------
    theta : (...) float, knee flexion [rad]
    D : (..., 2) float, Bowden termination [m]
    E : (..., 2) float, tangent point [m]
    moment_arm : (...) float, signed moment arm dL/dtheta [m]
    path_length : (...) float or None, |DE| + hull length E..A [m]
    state : (...) int, index into :data:`CONTACT_STATES`
    """

    theta: np.ndarray
    D: np.ndarray
    E: np.ndarray
    moment_arm: np.ndarray
    path_length: np.ndarray | None
    state: np.ndarray

    @property
    def state_names(self) -> np.ndarray:
        """(...) str, the contact state names."""
        return np.asarray(CONTACT_STATES)[self.state]


def _check_theta(theta) -> np.ndarray:
    th = np.asarray(theta, dtype=float)
    bad = ~((th >= _TH_LO) & (th <= _TH_HI))
    if np.any(bad):
        v = float(th[bad].flat[0]) if th.ndim else float(th)
        raise InputError(
            f"theta = {v!r} rad ({math.degrees(v) if math.isfinite(v) else v} deg) is outside the valid "
            f"range [{THETA_MIN_DEG:g}, {THETA_MAX_DEG:g}] deg"
        )
    return th


def _solve(hull: TautHull, attachment: Attachment, th: np.ndarray, full: bool, with_length: bool):
    """Core of :func:`route`: returns (Dk_x, Dk_y, rx, ry, state, hull_length), r = E - D.

    The tournament keeps the candidate most counter-clockwise as seen from D. D is
    outside the convex hull, so all candidates lie in an open half-plane seen from D
    and "counter-clockwise of" is a total order. Works on E - D to save operations:
    this is the 1 kHz / 14,501-angle hot path.
    """
    c, s = np.cos(th), np.sin(th)
    Dkx = c * attachment.c4 - s * attachment.c3  # D in the knee frame
    Dky = s * attachment.c4 + c * attachment.c3
    dx = Dkx - attachment.c2  # D in the profile frame
    dy = Dky + attachment.c1
    # cheap bounding-circle test first; the exact test only for angles near the hull
    near = (dx - hull.centre[0]) ** 2 + (dy - hull.centre[1]) ** 2 <= hull.radius**2
    if np.any(near):
        inside = np.zeros(th.shape, dtype=bool)
        inside[near] = hull.contains(np.stack([dx[near], dy[near]], axis=-1))
        if np.any(inside):
            bad = np.degrees(th[inside]) if th.ndim else np.degrees(th)[None]
            raise InputError(
                f"Bowden termination D lies inside the chain profile at theta = {float(bad.flat[0]):.3f} deg "
                f"({int(np.sum(inside))} angle(s)); no supporting tendon line exists"
            )
    v = hull.vertices
    rx = v[0, 0] - dx
    ry = v[0, 1] - dy
    state = np.full(th.shape, hull.vertex_states[0]) if full else None
    lh = np.zeros(th.shape) if with_length else None
    for j in range(1, len(v)):
        wx = v[j, 0] - dx
        wy = v[j, 1] - dy
        better = rx * wy - ry * wx > 0.0
        rx = np.where(better, wx, rx)
        ry = np.where(better, wy, ry)
        if full:
            state[better] = hull.vertex_states[j]
        if with_length:
            lh[better] = hull.vertex_length[j]
    for k, arc in enumerate(hull.arcs):
        # tangent point on the unit circle after the affine map, q = (u - s J u)/|u|^2
        ux = (dx - arc.cx) * (1.0 / arc.ax)
        uy = (dy - arc.cy) * (1.0 / arc.ay)
        n2 = ux * ux + uy * uy
        root = np.sqrt(np.maximum(n2 - 1.0, 0.0))
        inv = 1.0 / n2
        qx = (ux + root * uy) * inv
        qy = (uy - root * ux) * inv
        # arcs are upper halves (0 <= t0 <= t1 <= pi), where cos t decreases: no atan2 needed
        better = (n2 > 1.0) & (qy >= 0.0) & (qx <= math.cos(arc.t0)) & (qx >= math.cos(arc.t1))
        wx = (arc.cx + arc.ax * qx) - dx
        wy = (arc.cy + arc.ay * qy) - dy
        better &= rx * wy - ry * wx > 0.0
        rx = np.where(better, wx, rx)
        ry = np.where(better, wy, ry)
        if full:
            state[better] = hull.arc_states[k]
        if with_length and np.any(better):
            t = np.arctan2(qy[better], qx[better])
            lh[better] = hull.arc_start_length[k] + ellipse_arc_length(arc.ax, arc.ay, arc.t0, t)
    return Dkx, Dky, rx, ry, state, lh


def route(profile: ChainProfile, attachment: Attachment, theta, *, with_length: bool = False) -> RouteResult:
    """Solve the taut-string routing at every angle in ``theta``.

    Parameters
    ----------
    profile : ChainProfile
    attachment : Attachment
    theta : (...) float, knee flexion [rad], in [-10, 170] deg
    with_length : bool, also compute the path length (slower: elliptic integrals)

    Returns
    -------
    RouteResult

    Raises
    ------
    InputError
        If theta is NaN or out of range, or D lies inside the profile at some angle.
    """
    th = _check_theta(theta)
    Dx, Dy, rx, ry, state, lh = _solve(taut_hull(profile), attachment, th, True, with_length)
    dist = np.hypot(rx, ry)
    return RouteResult(
        theta=th,
        D=np.stack([Dx, Dy], axis=-1),
        E=np.stack([Dx + rx, Dy + ry], axis=-1),
        moment_arm=(rx * Dy - ry * Dx) / dist,
        path_length=dist + lh if with_length else None,
        state=state,
    )


def route_arrays(profile: ChainProfile, theta, c1, c2, c3, c4):
    """The vectorised routing core on arrays: D and the tendon's straight run E - D, in the knee frame.

    What :func:`moment_arm` and :func:`route` are built on, for callers whose attachment varies per
    sample (a donning offset, a moving knee centre: :mod:`exodesign.population.robustness`). The
    attachment constants of eqs. 2-3 may be arrays; all arguments broadcast together.

    Parameters
    ----------
    profile : ChainProfile
    theta : (...) float, knee flexion [rad], in [-10, 170] deg
    c1, c2 : (...) float, the profile's offset in the knee frame (eq. 2) [m]
    c3, c4 : (...) float, D in the thigh frame (eq. 3) [m]

    Returns
    -------
    Dx, Dy, rx, ry : (...) float, D and ``r = E - D`` in the knee frame [m], of the broadcast shape. The
        signed moment arm (eq. 5, = dL/dtheta for a fixed D) is ``(rx Dy - ry Dx) / |r|``; the tendon's
        unit direction from D is ``r / |r|``.

    Raises
    ------
    InputError
        If theta is NaN or out of range, a constant is not finite, the shapes do not broadcast, or D lies
        inside the profile at some sample.
    """
    th = _check_theta(theta)
    names = ("c1", "c2", "c3", "c4")
    if all(type(c) is float for c in (c1, c2, c3, c4)):  # an Attachment's constants: the hot path, no arrays
        for name, c in zip(names, (c1, c2, c3, c4)):
            if not math.isfinite(c):
                raise InputError(f"{name} must be finite, got {c!r}")
        return _solve(taut_hull(profile), _Constants(c1, c2, c3, c4), th, False, False)[:4]
    cs = []
    for name, c in zip(names, (c1, c2, c3, c4)):
        c = np.asarray(c, dtype=float)
        if not np.all(np.isfinite(c)):
            raise InputError(f"{name} must be finite, got {float(c[~np.isfinite(c)].flat[0]) if c.ndim else float(c)!r}")
        cs.append(c)
    try:
        shape = np.broadcast_shapes(th.shape, *(c.shape for c in cs))
    except ValueError:
        raise InputError(f"theta, c1..c4 shapes {[th.shape] + [c.shape for c in cs]} do not broadcast") from None
    return _solve(taut_hull(profile), _Constants(*cs), np.broadcast_to(th, shape), False, False)[:4]


class _Constants:
    """c1..c4 as plain attributes (arrays allowed), the duck type :func:`_solve` reads."""

    __slots__ = ("c1", "c2", "c3", "c4")

    def __init__(self, c1, c2, c3, c4):
        self.c1, self.c2, self.c3, self.c4 = c1, c2, c3, c4


def tangent_point(profile: ChainProfile, attachment: Attachment, theta) -> np.ndarray:
    """Tangent point E of the tendon on the chain (eq. 4), in the knee frame.

    Parameters
    ----------
    theta : (...) float, knee flexion [rad]

    Returns
    -------
    (..., 2) float, E [m]
    """
    return route(profile, attachment, theta).E


def moment_arm(profile: ChainProfile, attachment: Attachment, theta):
    """Moment arm of the tendon about the knee centre (eq. 5) [m].

    Signed so that it equals dL/dtheta (virtual work); positive when the
    tendon extends the knee. A Python float ``theta`` takes the scalar fast
    path (plain floats, the math module) and returns a float.

    Parameters
    ----------
    theta : float or (...) float, knee flexion [rad]

    Returns
    -------
    float or (...) float, moment arm [m]
    """
    if type(theta) is float:
        return _scalar_route(profile, attachment).moment_arm(theta)
    a = attachment
    Dx, Dy, rx, ry = route_arrays(profile, theta, a.c1, a.c2, a.c3, a.c4)
    return (rx * Dy - ry * Dx) / np.sqrt(rx * rx + ry * ry)


def path_length(profile: ChainProfile, attachment: Attachment, theta) -> np.ndarray:
    """Tendon length from D to A: ``|DE|`` plus the taut-string length from E to A [m].

    The ellipse arc is exact (incomplete elliptic integral of the second
    kind), the circle arc and the bridge at B exact.

    Parameters
    ----------
    theta : (...) float, knee flexion [rad]
    """
    return route(profile, attachment, theta, with_length=True).path_length


def contact_state(profile: ChainProfile, attachment: Attachment, theta) -> np.ndarray:
    """Contact state name at each angle, one of :data:`CONTACT_STATES`.

    Parameters
    ----------
    theta : (...) float, knee flexion [rad]

    Returns
    -------
    (...) str
    """
    return route(profile, attachment, theta).state_names


# ---------------------------------------------------------------------------- scalar fast path
class Route:
    """Precomputed routing for one profile and attachment, with a scalar fast path.

    ``Route(profile, attachment).moment_arm(theta)`` evaluates one angle with
    plain floats and the math module (a few microseconds), fast enough for a
    1 kHz control loop. Array input falls back to :func:`route`.
    """

    __slots__ = ("profile", "attachment", "_c1", "_c2", "_c3", "_c4", "_verts", "_arcs", "_bound")

    def __init__(self, profile: ChainProfile, attachment: Attachment):
        self.profile = profile
        self.attachment = attachment
        hull = taut_hull(profile)
        self._c1, self._c2, self._c3, self._c4 = attachment.c1, attachment.c2, attachment.c3, attachment.c4
        self._verts = tuple((float(p[0]), float(p[1])) for p in hull.vertices)
        self._arcs = tuple((a.cx, a.cy, a.ax, a.ay, math.cos(a.t0), math.cos(a.t1)) for a in hull.arcs)
        self._bound = (float(hull.centre[0]), float(hull.centre[1]), hull.radius**2)

    def moment_arm(self, theta):
        """Signed moment arm [m] at ``theta`` [rad]; float in, float out."""
        if type(theta) is not float:
            return route(self.profile, self.attachment, theta).moment_arm
        if not _TH_LO <= theta <= _TH_HI:
            _check_theta(theta)
        c, s = math.cos(theta), math.sin(theta)
        ox, oy = self._c2, -self._c1
        dx = c * self._c4 - s * self._c3 - ox
        dy = s * self._c4 + c * self._c3 - oy
        hx, hy, hr2 = self._bound
        if (dx - hx) ** 2 + (dy - hy) ** 2 <= hr2:
            # near the chain: the exact inside test (raises if D is inside the profile)
            return float(route(self.profile, self.attachment, np.asarray(theta)).moment_arm)
        verts = self._verts
        ex, ey = verts[0]
        for vx, vy in verts[1:]:
            if (ex - dx) * (vy - dy) - (ey - dy) * (vx - dx) > 0.0:
                ex, ey = vx, vy
        for cx, cy, ax, ay, cos_t0, cos_t1 in self._arcs:
            ux, uy = (dx - cx) / ax, (dy - cy) / ay
            n2 = ux * ux + uy * uy
            if n2 <= 1.0:
                continue
            r = math.sqrt(n2 - 1.0)
            qx, qy = (ux + r * uy) / n2, (uy - r * ux) / n2
            if qy >= 0.0 and cos_t1 <= qx <= cos_t0:
                tx, ty = cx + ax * qx, cy + ay * qy
                if (ex - dx) * (ty - dy) - (ey - dy) * (tx - dx) > 0.0:
                    ex, ey = tx, ty
        ddx, ddy = dx - ex, dy - ey
        ex, ey, dx, dy = ex + ox, ey + oy, dx + ox, dy + oy
        return (ex * dy - ey * dx) / math.sqrt(ddx * ddx + ddy * ddy)


def _scalar_route(profile: ChainProfile, attachment: Attachment) -> Route:
    cache = profile.__dict__.setdefault("_routes", {})
    r = cache.get(attachment)
    if r is None:
        r = Route(profile, attachment)
        if len(cache) < 64:  # bound the per-profile cache
            cache[attachment] = r
    return r
