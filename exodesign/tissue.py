"""Knee tissue model in the sagittal plane, scaled from ANSUR II, and the clearance of a chain design.

Frame and motion. The knee frame of :mod:`exodesign.routing`: origin O at the
knee centre, y along the calf towards the thigh, x anterior, fixed to the calf.
Thigh-fixed parts rotate with the knee flexion ``theta`` about O
counter-clockwise: a thigh point ``p0`` (given at ``theta = 0``) is at
``Rot(theta) p0``, as ``Attachment.D``. Calf-fixed parts do not move.

The tissue is a union of **capsules** (a segment ``p0 p1`` swept by a disc of
radius ``r``; a circle is a capsule with ``p0 = p1``), whose distances are
analytic (a clamped projection on a segment), so the same numbers come from
NumPy (:mod:`exodesign.body.tissue_distance`, re-exported here) and from the
CasADi twins (``*_ca``)::

                 y (calf axis, towards the thigh at theta = 0)
                 ^
        upper    |   (   )   upper thigh   r = thigh circ / 2 pi,   thigh-fixed
        thigh    |  (     )  half of its extra girth shows anteriorly
                 |   |   |
        lower    |   |   |   lower thigh   r = lower-thigh circ / 2 pi, thigh-fixed,
        thigh    |   |   |   anterior surface flush with the kneecap
                 |   ( P )   patella       r = 0.17 d_k, front at x_k = 0.42 d_k
           ------O--(-F-)--------> x (anterior)
                 |   ( T )   femur         circle about O, r = 0.36 d_k  (distal femur,
                 |   |  o    condyles + soft tissue, the knee front in flexion)
                 |   |  |    patellar tendon    the tuberosity's capsule up to the joint line, calf-fixed
                 |   |   |   tibial tuberosity  r = 0.08 d_k at y = -0.35 d_k, 0.05 d_k proud
        shank    |   |   |   shank         r = calf circ / 2 pi, calf-fixed,
                 |   |   |   anterior (shin) surface at x_s = 0.32 d_c

with ``d_k`` = lower-thigh circumference / pi (knee depth, ~130 mm for the mean
man) and ``d_c`` = calf circumference / pi. For the ANSUR II mean man (1.756 m)
the kneecap front is 55 mm anterior of O (anatomy: 45-60 mm), the femur circle
47 mm, the shin 40 mm, the tuberosity 46 mm. Segment lengths: the shank capsule
runs down to ``0.6 h_k`` (``h_k`` = knee height, mid-patella), the thigh up to
``L_t = h_k 0.245 / 0.285`` (thigh length over knee height, Drillis & Contini),
the upper-thigh capsule over its top 45 %.

Scaling. Each measure is ANSUR II's least-squares line against stature for the
given sex (``fit_intercept_mm + fit_slope * stature``, file
``data/ansur2_leg.csv``), i.e. the expected measure of a person of that height.
The ``ratio_*`` columns would scale girths in proportion to stature, which
overstates their change (girths correlate weakly with stature, r ~ 0.3).
Measured girths can be passed instead.

The patellar tendon fills the front of the joint between the tuberosity and
the patella's lower pole (Insall-Salvati: tendon length ~ patella length, so the
pole sits at about the joint line in extension); without it the skin under a chain
would show a notch there that no knee has. It is calf-fixed: in deep flexion its
upper end really follows the patella backwards, so the model keeps a little more
tissue in front of the tibial plateau than there is.

Limits. The patella is rigidly thigh-fixed (it really slides distally into the
trochlea in flexion, so it protrudes slightly less than modelled at 90-145
deg); the cross-sections are round; soft tissue does not deform; the fractions
above are anatomical estimates, not fitted to any design (in particular not to
Table I). Table I's point A sits ~30 mm in front of this shin (the chain's
thickness lies between them). Inside the tissue the signed distance is the
union's ``min`` of the primitives' distances (negative, a depth estimate).

Verification. :func:`tissue_polygon` builds the outline with shapely (buffered
segments, ``quad_segs`` vertices per quarter circle) and
:func:`clearance_check` reports the shapely clearance beside the analytic one.
"""

from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from .checks import InputError, check_range
from .body.tissue_distance import (  # re-exported; the private ones are the CasADi twins' formulas
    _check_points, _check_theta, _Ops, polyline_distance, polyline_min_distance, polyline_segments,
    primitive_positions, _pt_seg, _seg_seg, segment_distance, segment_distances, signed_distance,
    skin_bridge_segments, SKIN_BRIDGES, skin_distance_along, skin_distance_max,
)
from .human import HEIGHT_RANGE_M
from .profile import ChainProfile
from .routing import Attachment, route, taut_hull

__all__ = [
    "Primitive",
    "KneeTissue",
    "ClearanceReport",
    "knee_tissue",
    "primitive_positions",
    "signed_distance",
    "segment_distance",
    "polyline_distance",
    "segment_distances",
    "polyline_segments",
    "polyline_min_distance",
    "skin_distance_along",
    "skin_distance_max",
    "signed_distance_ca",
    "primitive_distances_ca",
    "skin_distance_along_ca",
    "SKIN_BRIDGES",
    "skin_bridge_segments",
    "segment_distance_ca",
    "polyline_distance_ca",
    "tissue_polygon",
    "tissue_polygons",
    "formed_chain",
    "clearance_check",
    "check_design_clearance",
    "HEIGHT_RANGE_M",
    "DEFAULT_MARGIN_M",
]

#: Default clearance margin of the optimizer [m].
DEFAULT_MARGIN_M = 0.010
_BODIES = ("thigh", "shank")

# Model fractions (see the module docstring); d_k = lower-thigh circ / pi, d_c = calf circ / pi.
_KNEE_FRONT = 0.42  # kneecap front x / d_k
_PATELLA_R = 0.17  # / d_k
_PATELLA_Y = 0.05  # centre y / d_k
_FEMUR_R = 0.36  # / d_k
_SHIN_FRONT = 0.32  # shin x / d_c
_TUB_R = 0.08  # / d_k
_TUB_Y = -0.35  # / d_k
_TUB_PROUD = 0.05  # / d_k beyond the shin
_UPPER_ANT = 0.5  # share of the upper thigh's extra radius that shows anteriorly
_THIGH_PER_KNEE_HEIGHT = 0.245 / 0.285


@dataclass(frozen=True)
class Primitive:
    """A capsule: segment ``p0 p1`` swept by radius ``radius``, given at ``theta = 0`` [m].

    Attributes
    ----------
    name : str
    body : str, ``"thigh"`` (rotates with theta) or ``"shank"`` (fixed)
    p0, p1 : (2,) tuple of float, segment ends in the knee frame at theta = 0 [m]; equal for a circle
    radius : float [m], > 0
    """

    name: str
    body: str
    p0: tuple
    p1: tuple
    radius: float

    def __post_init__(self):
        if self.body not in _BODIES:
            raise InputError(f"primitive {self.name!r}: body = {self.body!r} must be one of {_BODIES}")
        for k in ("p0", "p1"):
            v = tuple(float(c) for c in getattr(self, k))
            if len(v) != 2 or not all(math.isfinite(c) for c in v):
                raise InputError(f"primitive {self.name!r}: {k} = {v} must be 2 finite numbers [m]")
            object.__setattr__(self, k, v)
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise InputError(f"primitive {self.name!r}: radius = {self.radius!r} m must be > 0")
        object.__setattr__(self, "radius", float(self.radius))

    @property
    def kind(self) -> str:
        return "circle" if self.p0 == self.p1 else "capsule"


@dataclass(frozen=True)
class KneeTissue:
    """The knee tissue of one subject: a union of capsules in the knee frame.

    Attributes
    ----------
    primitives : tuple of Primitive
    height_m : float, stature [m]
    sex : str, ``"M"`` or ``"F"``
    measures_m : dict, the anthropometric inputs used [m] (lower_thigh_circumference, calf_circumference,
        thigh_circumference, knee_height)
    """

    primitives: tuple
    height_m: float = float("nan")
    sex: str = ""
    measures_m: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not self.primitives or not all(isinstance(p, Primitive) for p in self.primitives):
            raise InputError("KneeTissue.primitives must be a non-empty tuple of Primitive")
        object.__setattr__(self, "primitives", tuple(self.primitives))

    @property
    def arrays(self):
        """``(P0 (k, 2), P1 (k, 2), R (k,), moving (k,) bool)`` at theta = 0 [m]."""
        a = self.__dict__.get("_arrays")
        if a is None:
            a = (
                np.array([p.p0 for p in self.primitives]),
                np.array([p.p1 for p in self.primitives]),
                np.array([p.radius for p in self.primitives]),
                np.array([p.body == "thigh" for p in self.primitives]),
            )
            self.__dict__["_arrays"] = a
        return a

    @property
    def names(self) -> tuple:
        return tuple(p.name for p in self.primitives)

    def primitive(self, name: str) -> Primitive:
        for p in self.primitives:
            if p.name == name:
                return p
        raise InputError(f"no tissue primitive {name!r}; have {self.names}")

    @property
    def knee_front_m(self) -> float:
        """Kneecap front at theta = 0: x of the patella's most anterior point [m]."""
        p = self.primitive("patella")
        return p.p0[0] + p.radius


# ---------------------------------------------------------------------------- ANSUR II scaling
@lru_cache(maxsize=1)
def _ansur_rows():
    rows = {}
    text = (resources.files("exodesign") / "data" / "ansur2_leg.csv").read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    header = lines[0].split(",")
    for ln in lines[1:]:
        d = dict(zip(header, ln.split(",")))
        rows[(d["sex"], d["measure"])] = d
    return rows


def _ansur_fit(sex: str, measure: str, stature_mm: float) -> float:
    d = _ansur_rows()[(sex, measure)]
    return (float(d["fit_intercept_mm"]) + float(d["fit_slope"]) * stature_mm) / 1000.0


def knee_tissue(height_m, sex: str = "M", *, lower_thigh_circumference_m=None, calf_circumference_m=None,
                thigh_circumference_m=None, knee_height_m=None) -> KneeTissue:
    """Build the knee tissue model of a subject (see the module docstring for the geometry).

    Parameters
    ----------
    height_m : float, stature [m], in ``human.HEIGHT_RANGE_M`` (1.40-2.00, the ANSUR II range)
    sex : str, ``"M"`` or ``"F"`` (selects the ANSUR II regression lines)
    lower_thigh_circumference_m, calf_circumference_m, thigh_circumference_m, knee_height_m : float or None
        measured values [m] overriding the ANSUR II line for that height

    Returns
    -------
    KneeTissue

    Raises
    ------
    InputError
        If the height or a measure is out of range or ``sex`` is not M or F.
    """
    h = check_range("height_m", height_m, *HEIGHT_RANGE_M, "m")
    if sex not in ("M", "F"):
        raise InputError(f"sex = {sex!r} must be 'M' or 'F'")
    hm = h * 1000.0

    def measure(name, value, lo, hi):
        if value is None:
            return _ansur_fit(sex, name, hm)
        return check_range(f"{name}_m", value, lo, hi, "m")

    c_lt = measure("lower_thigh_circumference", lower_thigh_circumference_m, 0.25, 0.70)
    c_c = measure("calf_circumference", calf_circumference_m, 0.22, 0.60)
    c_t = measure("thigh_circumference", thigh_circumference_m, 0.35, 1.00)
    h_k = measure("knee_height_mid_patella", knee_height_m, 0.30, 0.70)
    dk, dc = c_lt / math.pi, c_c / math.pi
    r_lt, r_c, r_t = c_lt / (2 * math.pi), c_c / (2 * math.pi), max(c_t, c_lt) / (2 * math.pi)
    x_k = _KNEE_FRONT * dk
    r_p = _PATELLA_R * dk
    x_th = x_k - r_lt  # lower-thigh axis: its front flush with the kneecap
    L_t = _THIGH_PER_KNEE_HEIGHT * h_k
    x_ut = x_th + _UPPER_ANT * (r_t - r_lt) - (r_t - r_lt)  # upper-thigh axis
    x_s = _SHIN_FRONT * dc
    r_tt = _TUB_R * dk
    y_tt = _TUB_Y * dk
    prims = (
        Primitive("patella", "thigh", (x_k - r_p, _PATELLA_Y * dk), (x_k - r_p, _PATELLA_Y * dk), r_p),
        Primitive("femur", "thigh", (0.0, 0.0), (0.0, 0.0), _FEMUR_R * dk),
        Primitive("lower_thigh", "thigh", (x_th, r_lt), (x_th, 0.55 * L_t), r_lt),
        Primitive("upper_thigh", "thigh", (x_ut, 0.55 * L_t), (x_ut, L_t), r_t),
        Primitive("tibial_tuberosity", "shank", (x_s + _TUB_PROUD * dk - r_tt, y_tt),
                  (x_s + _TUB_PROUD * dk - r_tt, y_tt), r_tt),
        # the patellar tendon, from the tuberosity up to the patella's lower pole at the joint line
        Primitive("patellar_tendon", "shank", (x_s + _TUB_PROUD * dk - r_tt, y_tt),
                  (x_s + _TUB_PROUD * dk - r_tt, 0.0), r_tt),
        Primitive("shank", "shank", (x_s - r_c, y_tt), (x_s - r_c, -0.6 * h_k), r_c),
    )
    return KneeTissue(prims, h, sex, {"lower_thigh_circumference": c_lt, "calf_circumference": c_c,
                                      "thigh_circumference": c_t, "knee_height": h_k})


# ---------------------------------------------------------------------------- CasADi twins
def _ca_ops() -> _Ops:
    import casadi as ca

    return _Ops(ca.fmin, ca.fmax, ca.sqrt, lambda c, a, b: ca.if_else(c, a, b), ca.logic_and)


def _ca_prims(tissue, theta):
    import casadi as ca

    c, s = ca.cos(theta), ca.sin(theta)
    out = []
    for pr in tissue.primitives:
        if pr.body == "thigh":
            ends = [(c * x - s * y, s * x + c * y) for (x, y) in (pr.p0, pr.p1)]
        else:
            ends = [pr.p0, pr.p1]
        out.append((ends[0], ends[1], pr.radius))
    return out


def _xy(p):
    return p[0], p[1]


def signed_distance_ca(tissue: KneeTissue, p, theta):
    """CasADi twin of :func:`signed_distance` for one point.

    Parameters
    ----------
    p : (2,) casadi SX/MX/DM or sequence, point in the knee frame [m]
    theta : casadi scalar or float, knee flexion [rad]

    Returns
    -------
    casadi scalar, signed distance [m] (``fmin`` over primitives; smooth away from ties and
    segment ends)
    """
    import casadi as ca

    d = None
    for di in primitive_distances_ca(tissue, p, theta):
        d = di if d is None else ca.fmin(d, di)
    return d


def primitive_distances_ca(tissue: KneeTissue, p, theta) -> list:
    """Signed distance from one point to each primitive, in the order of ``tissue.primitives`` [m].

    The per-primitive terms of :func:`signed_distance_ca` (same formula as the NumPy
    code), for an optimizer that constrains each primitive separately rather than
    their non-smooth minimum.

    Parameters
    ----------
    p : (2,) casadi SX/MX/DM or sequence, point in the knee frame [m]
    theta : casadi scalar or float, knee flexion [rad]

    Returns
    -------
    list of casadi scalars [m]
    """
    px, py = _xy(p)
    op = _ca_ops()
    return [_pt_seg(px, py, a[0], a[1], b[0], b[1], op) - r for (a, b, r) in _ca_prims(tissue, theta)]


def skin_distance_along_ca(tissue: KneeTissue, p, d, theta, *, miss_m: float = 0.3, bridges=None) -> list:
    """CasADi twin of :func:`skin_distance_along` for one point, per primitive [m].

    Parameters
    ----------
    p, d : (2,) symbolic or numeric, the point and a *unit* ray direction, knee frame
    theta : casadi scalar or float, knee flexion [rad]
    miss_m : float, the value of a primitive the ray misses [m]
    bridges : list of ((2,), (2,)) or None, the skin bridges' segments at theta = 0 (default: those
        of ``tissue``); with it, ``tissue`` may be symbolic (primitives with casadi ``p0``, ``p1``,
        ``radius``, as the parametric sizing NLP builds it)

    Returns
    -------
    list of casadi scalars, the ray distance to each primitive, then to each skin bridge segment
    (``miss_m`` if missed); their minimum is the ray distance to the skin (outside the tissue)
    """
    import casadi as ca

    px, py = _xy(p)
    dx, dy = _xy(d)
    out = []
    for pr, (a, b, r) in zip(tissue.primitives, _ca_prims(tissue, theta)):
        cands = []
        for c in (a, b):  # the end discs
            wx, wy = px - c[0], py - c[1]
            bb = wx * dx + wy * dy
            disc = bb * bb - (wx * wx + wy * wy - r * r)
            t = -bb - ca.sqrt(ca.fmax(disc, 0.0))
            cands.append(ca.if_else(ca.logic_and(disc >= 0, t >= 0), t, miss_m))
        if pr.kind == "capsule":
            ax, ay = b[0] - a[0], b[1] - a[1]
            ex_, ey_ = pr.p1[0] - pr.p0[0], pr.p1[1] - pr.p0[1]  # rotation keeps the length
            L = math.hypot(ex_, ey_) if isinstance(ex_, float) else ca.sqrt(ex_ * ex_ + ey_ * ey_)
            ux, uy = ax / L, ay / L
            mx, my = -uy, ux
            dm = dx * mx + dy * my
            for sgn in (1.0, -1.0):
                t = (sgn * r - ((px - a[0]) * mx + (py - a[1]) * my)) / dm
                s = (px + t * dx - a[0]) * ux + (py + t * dy - a[1]) * uy
                ok = ca.logic_and(ca.logic_and(t >= 0, s >= 0), s <= L)
                cands.append(ca.if_else(ok, t, miss_m))
        d_min = cands[0]
        for c in cands[1:]:
            d_min = ca.fmin(d_min, c)
        out.append(d_min)
    c, s = ca.cos(theta), ca.sin(theta)
    segs = skin_bridge_segments(tissue) if bridges is None else bridges
    for q0, q1 in segs:  # thigh-fixed: the segments at 0, rotated by theta
        q0 = (c * q0[0] - s * q0[1], s * q0[0] + c * q0[1])
        q1 = (c * q1[0] - s * q1[1], s * q1[0] + c * q1[1])
        ex, ey = q1[0] - q0[0], q1[1] - q0[1]
        wx, wy = q0[0] - px, q0[1] - py
        den = dx * ey - dy * ex
        den_safe = ca.if_else(ca.fabs(den) > 1e-12, den, 1e-12)
        t = (wx * ey - wy * ex) / den_safe
        v = (wx * dy - wy * dx) / den_safe
        ok = ca.logic_and(ca.logic_and(ca.fabs(den) > 1e-12, t >= 0), ca.logic_and(v >= 0, v <= 1))
        out.append(ca.if_else(ok, t, miss_m))
    return out


def segment_distance_ca(tissue: KneeTissue, p, q, theta):
    """CasADi twin of :func:`segment_distance` (``p``, ``q`` : (2,) symbolic or numeric) [m]."""
    import casadi as ca

    op = _ca_ops()
    d = None
    for (a, b, r) in _ca_prims(tissue, theta):
        di = _seg_seg(*_xy(p), *_xy(q), *a, *b, op) - r
        d = di if d is None else ca.fmin(d, di)
    return d


def polyline_distance_ca(tissue: KneeTissue, points, theta):
    """CasADi twin of :func:`polyline_distance`.

    Parameters
    ----------
    points : casadi (2, m) matrix, or a sequence of m (2,) points, polyline vertices [m]
    theta : casadi scalar or float, knee flexion [rad]
    """
    import casadi as ca

    if hasattr(points, "shape") and not isinstance(points, np.ndarray) and points.shape[0] == 2:
        pts = [points[:, j] for j in range(points.shape[1])]
    else:
        pts = list(points)
    if len(pts) == 1:
        pts = pts * 2
    prims = _ca_prims(tissue, theta)
    op = _ca_ops()
    d = None
    for j in range(len(pts) - 1):
        for (a, b, r) in prims:
            di = _seg_seg(*_xy(pts[j]), *_xy(pts[j + 1]), *a, *b, op) - r
            d = di if d is None else ca.fmin(d, di)
    return d


# ---------------------------------------------------------------------------- shapely and design check
def tissue_polygon(tissue: KneeTissue, theta: float, *, quad_segs: int = 64):
    """The tissue outline at ``theta`` [rad] as a shapely (Multi)Polygon [m].

    Each primitive is a buffered point or segment with ``quad_segs`` segments per
    quarter circle; the vertices lie on the true outline, so the polygon is inside
    it by at most ``r (1 - cos(pi / (4 quad_segs)))`` (5 um for r = 65 mm at 64).
    """
    return tissue_polygons(tissue, np.array([float(theta)]), quad_segs=quad_segs)[0]


def tissue_polygons(tissue: KneeTissue, theta, *, quad_segs: int = 64) -> np.ndarray:
    """:func:`tissue_polygon` at every angle of ``theta`` [rad], in shapely's array functions (one GEOS call per
    step for all angles instead of one per primitive and angle: the same outlines).

    Returns
    -------
    (n,) object array of shapely (Multi)Polygons [m]
    """
    import shapely

    th = np.atleast_1d(np.asarray(theta, dtype=float))
    P0, P1, R = primitive_positions(tissue, th)  # (n, k, 2), (n, k, 2), (k,)
    point = np.all(P0 == P1, axis=-1)
    geoms = np.empty(point.shape, dtype=object)
    geoms[point] = shapely.points(P0[point])
    geoms[~point] = shapely.linestrings(np.stack([P0, P1], axis=-2)[~point])
    parts = shapely.buffer(geoms, np.broadcast_to(np.asarray(R, dtype=float), point.shape), quad_segs=quad_segs)
    return shapely.union_all(parts, axis=1)


def _shapely_line(pts):
    from shapely.geometry import LineString, Point

    pts = np.asarray(pts, dtype=float)
    keep = np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]
    pts = pts[keep]
    return Point(pts[0]) if len(pts) == 1 else LineString(pts)


def formed_chain(profile: ChainProfile, attachment: Attachment, E, *, n_hull: int = 400):
    """The formed part of the chain, the taut hull from A to E, in the knee frame.

    Parameters
    ----------
    profile : ChainProfile
    attachment : Attachment
    E : (n, 2) float, tangent points from :func:`exodesign.routing.route` [m]
    n_hull : int, hull sample points (the polyline's chords are inside the convex hull by
        at most ``R (1 - cos(dphi / 2))``, ~ 0.2 um at 400)

    Returns
    -------
    (n, m, 2) float, polyline A..E per angle, padded with E (repeated points) [m]
    """
    E = _check_points("E", E)
    hull = taut_hull(profile)
    e, c = hull.arcs
    ne = max(int(n_hull * e.length / max(hull.length, 1e-12)), 8)
    pts = [e.point(np.linspace(e.t0, e.t1, ne))]
    if hull.bridge is not None:
        pts.append(hull.bridge)
    pts.append(c.point(np.linspace(c.t0, c.t1, max(n_hull - ne, 8))))
    H = np.concatenate(pts) + attachment.offset
    H = H[np.r_[True, np.any(np.diff(H, axis=0) != 0, axis=1)]]
    seg = np.diff(H, axis=0)
    S = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
    # arclength of the projection of each E on the hull polyline
    a = H[:-1][None]
    L2 = np.sum(seg**2, axis=1)[None]
    t = np.clip(np.sum((E[:, None, :] - a) * seg[None], axis=-1) / L2, 0.0, 1.0)
    dist = np.linalg.norm(E[:, None, :] - a - t[..., None] * seg[None], axis=-1)
    j = np.argmin(dist, axis=1)
    sE = S[j] + t[np.arange(len(E)), j] * np.sqrt(L2[0, j])
    out = np.empty((len(E), len(H) + 1, 2))
    for i in range(len(E)):
        k = int(np.searchsorted(S, sE[i], side="right"))  # hull points strictly before E
        out[i, :k] = H[:k]
        out[i, k:] = E[i]
    return out


@dataclass(frozen=True)
class ClearanceReport:
    """Clearance of a chain design to the tissue over knee flexion.

    Attributes
    ----------
    theta : (n,) float, knee flexion [rad]
    tendon_m, chain_m : (n,) float, analytic signed clearance of the free tendon D-E and of the
        formed chain A..E [m]
    clearance_m : (n,) float, their minimum [m]
    shapely_m : (n,) float, shapely clearance of the same (0 where they touch or cross) [m]
    nearest : (n,) str, ``"tendon:<primitive>"`` or ``"chain:<primitive>"`` of the minimum
    min_clearance_m : float
    theta_at_min_deg : float [deg]
    part_at_min : str
    max_shapely_diff_m : float, max |analytic - shapely| where the analytic clearance is > 0 [m]
    """

    theta: np.ndarray
    tendon_m: np.ndarray
    chain_m: np.ndarray
    clearance_m: np.ndarray
    shapely_m: np.ndarray
    nearest: np.ndarray
    min_clearance_m: float
    theta_at_min_deg: float
    part_at_min: str
    max_shapely_diff_m: float

    def feasible(self, margin_m: float = DEFAULT_MARGIN_M) -> bool:
        """True if the clearance is at least ``margin_m`` at every angle."""
        return bool(self.min_clearance_m >= margin_m)


def clearance_check(tissue: KneeTissue, theta, D, E, chain, *, use_shapely: bool = True,
                    quad_segs: int = 64, chain_offset_m: float = 0.0) -> ClearanceReport:
    """Clearance of the tendon D-E and the formed chain A..E to the tissue at every angle.

    Parameters
    ----------
    tissue : KneeTissue
    theta : (n,) float, knee flexion [rad]
    D, E : (n, 2) float, Bowden termination and tangent point (``route(...).D``, ``.E``) [m]
    chain : (n, m, 2) float, formed chain polylines A..E (:func:`formed_chain`) [m]
    use_shapely : bool, also compute the shapely clearance (else ``shapely_m`` is NaN-free zeros
        and ``max_shapely_diff_m`` is 0)
    quad_segs : int, shapely buffer resolution
    chain_offset_m : float, subtracted from the chain's distances: the depth of a chain body
        inside the polyline (its inner face), 0-0.05 [m]

    Returns
    -------
    ClearanceReport
    """
    off = check_range("chain_offset_m", chain_offset_m, 0.0, 0.05, "m")
    th = _check_theta(theta)
    D, E, chain = _check_points("D", D), _check_points("E", E), _check_points("chain", chain)
    n = th.size
    if th.ndim != 1 or D.shape != (n, 2) or E.shape != (n, 2) or chain.ndim != 3 or chain.shape[0] != n:
        raise InputError(f"theta (n,), D, E (n, 2) and chain (n, m, 2) must agree: got {th.shape}, {D.shape}, "
                         f"{E.shape}, {chain.shape}")
    dt, it = segment_distance(tissue, D, E, th, return_index=True)
    dc, ic = polyline_distance(tissue, chain, th, return_index=True)
    dc = dc - off
    clear = np.minimum(dt, dc)
    names = np.asarray(tissue.names)
    nearest = np.where(dt <= dc, np.char.add("tendon:", names[it]), np.char.add("chain:", names[ic]))
    shp = np.zeros(n)
    diff = 0.0
    if use_shapely:
        import shapely

        polys = tissue_polygons(tissue, th, quad_segs=quad_segs)
        tendon = shapely.linestrings(np.stack([D, E], axis=1))
        formed = np.array([_shapely_line(c) for c in chain], dtype=object)
        shp = np.minimum(shapely.distance(tendon, polys), shapely.distance(formed, polys) - off)
        pos = clear > 0
        diff = float(np.max(np.abs(clear[pos] - shp[pos]), initial=0.0))
    k = int(np.argmin(clear))
    return ClearanceReport(
        theta=th, tendon_m=dt, chain_m=dc, clearance_m=clear, shapely_m=shp, nearest=nearest,
        min_clearance_m=float(clear[k]), theta_at_min_deg=math.degrees(float(th[k])),
        part_at_min=str(nearest[k]), max_shapely_diff_m=diff,
    )


def check_design_clearance(tissue: KneeTissue, profile: ChainProfile, attachment: Attachment, theta=None, *,
                           use_shapely: bool = True, chain_offset_m: float = 0.0) -> ClearanceReport:
    """Route a design densely in knee flexion and check its clearance (NumPy + shapely).

    Parameters
    ----------
    theta : (n,) float or None, knee flexion [rad]; default 0-145 deg in 1 deg steps
    chain_offset_m : float, depth of the chain body below the groove bottom [m] (see :func:`clearance_check`)

    Returns
    -------
    ClearanceReport
    """
    if theta is None:
        theta = np.radians(np.arange(0.0, 146.0, 1.0))
    r = route(profile, attachment, np.asarray(theta, dtype=float))
    chain = formed_chain(profile, attachment, r.E)
    return clearance_check(tissue, r.theta, r.D, r.E, chain, use_shapely=use_shapely, chain_offset_m=chain_offset_m)
