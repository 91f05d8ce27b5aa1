"""Knee tissue model in the sagittal plane, scaled from ANSUR II, and the clearance of a chain design.

Frame and motion. The knee frame of :mod:`exodesign.routing`: origin O at the
knee centre, y along the calf towards the thigh, x anterior, fixed to the calf.
Thigh-fixed parts rotate with the knee flexion ``theta`` about O
counter-clockwise: a thigh point ``p0`` (given at ``theta = 0``) is at
``Rot(theta) p0``, as ``Attachment.D``. Calf-fixed parts do not move.

The tissue is a union of **capsules** (a segment ``p0 p1`` swept by a disc of
radius ``r``; a circle is a capsule with ``p0 = p1``), whose distances are
analytic (a clamped projection on a segment), so the same numbers come from
NumPy and from the CasADi twins (``*_ca``)::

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
    "formed_chain",
    "clearance_check",
    "check_design_clearance",
    "HEIGHT_RANGE_M",
    "DEFAULT_MARGIN_M",
]

#: Default clearance margin of the optimizer [m].
DEFAULT_MARGIN_M = 0.010
_BODIES = ("thigh", "shank")
_TINY = 1e-300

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


# ---------------------------------------------------------------------------- NumPy distances
def primitive_positions(tissue: KneeTissue, theta):
    """Segment ends of every primitive at knee flexion ``theta``.

    Parameters
    ----------
    theta : (...) float, knee flexion [rad]

    Returns
    -------
    P0, P1 : (..., k, 2) float [m]
    R : (k,) float [m]
    """
    P0, P1, R, mov = tissue.arrays
    th = _check_theta(theta)[..., None]
    c, s = np.where(mov, np.cos(th), 1.0), np.where(mov, np.sin(th), 0.0)

    def rot(P):
        return np.stack([c * P[:, 0] - s * P[:, 1], s * P[:, 0] + c * P[:, 1]], axis=-1)

    return rot(P0), rot(P1), R


def _placed(tissue: KneeTissue, theta):
    """:func:`primitive_positions` at ``theta`` (any shape) with each distinct angle placed once.

    The same numbers (a gather of the same rotations); pays when angles repeat, as the points of
    a formed chain share their knee angle.
    """
    th = np.asarray(theta, dtype=float)
    u, inv = np.unique(th.reshape(-1), return_inverse=True)
    if 4 * u.size > th.size:
        return primitive_positions(tissue, th)
    P0, P1, R = primitive_positions(tissue, u)
    return P0[inv].reshape(th.shape + P0.shape[-2:]), P1[inv].reshape(th.shape + P1.shape[-2:]), R


def _check_theta(theta):
    th = np.asarray(theta, dtype=float)
    bad = ~((th >= math.radians(-30)) & (th <= math.radians(180)))
    if np.any(bad):
        v = float(th[bad].flat[0]) if th.ndim else float(th)
        raise InputError(f"theta = {v!r} rad is outside the valid range [-30, 180] deg")
    return th


def _check_points(name, p):
    p = np.asarray(p, dtype=float)
    if p.ndim < 1 or p.shape[-1] != 2:
        raise InputError(f"{name} must have shape (..., 2) [m], got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{name} has {int(np.sum(~np.isfinite(p)))} non-finite coordinates")
    return p


class _Ops:
    """Elementwise min, max, sqrt, select and logical and of one engine (NumPy or CasADi).

    The NumPy distances and their CasADi twins run the *same* formulas through these.
    """

    def __init__(self, fmin, fmax, sqrt, select, land):
        self.fmin, self.fmax, self.sqrt, self.select, self.land = fmin, fmax, sqrt, select, land


_NP = _Ops(np.minimum, np.maximum, np.sqrt, np.where, np.logical_and)


def _ca_ops() -> _Ops:
    import casadi as ca

    return _Ops(ca.fmin, ca.fmax, ca.sqrt, lambda c, a, b: ca.if_else(c, a, b), ca.logic_and)


def _pt_seg(px, py, ax, ay, bx, by, op: _Ops = _NP):
    """Distance from point p to segment a-b (clamped projection; a == b gives a circle centre)."""
    dx, dy = bx - ax, by - ay
    t = ((px - ax) * dx + (py - ay) * dy) / op.fmax(dx * dx + dy * dy, _TINY)
    t = op.fmin(op.fmax(t, 0.0), 1.0)
    ex, ey = px - ax - t * dx, py - ay - t * dy
    return op.sqrt(ex * ex + ey * ey)


def _seg_seg(p0x, p0y, p1x, p1y, q0x, q0y, q1x, q1y, op: _Ops = _NP):
    """Distance between segments p and q (0 if they cross)."""
    d = op.fmin(
        op.fmin(_pt_seg(p0x, p0y, q0x, q0y, q1x, q1y, op), _pt_seg(p1x, p1y, q0x, q0y, q1x, q1y, op)),
        op.fmin(_pt_seg(q0x, q0y, p0x, p0y, p1x, p1y, op), _pt_seg(q1x, q1y, p0x, p0y, p1x, p1y, op)),
    )
    ux, uy, vx, vy = p1x - p0x, p1y - p0y, q1x - q0x, q1y - q0y
    o1 = ux * (q0y - p0y) - uy * (q0x - p0x)
    o2 = ux * (q1y - p0y) - uy * (q1x - p0x)
    o3 = vx * (p0y - q0y) - vy * (p0x - q0x)
    o4 = vx * (p1y - q0y) - vy * (p1x - q0x)
    return op.select(op.land(o1 * o2 < 0, o3 * o4 < 0), 0.0, d)


def signed_distance(tissue: KneeTissue, points, theta, *, return_index: bool = False):
    """Signed distance from points to the tissue at knee flexion ``theta`` [m] (< 0 inside).

    Parameters
    ----------
    points : (..., 2) float, knee frame [m]
    theta : (...) float, knee flexion [rad], broadcastable with ``points[..., 0]``
    return_index : bool, also return the index of the nearest primitive

    Returns
    -------
    (...) float [m] (and (...) int)
    """
    p = _check_points("points", points)
    th = np.asarray(theta, dtype=float)
    shape = np.broadcast_shapes(p.shape[:-1], th.shape)
    P0, P1, R = primitive_positions(tissue, np.broadcast_to(th, shape))
    p = np.broadcast_to(p, shape + (2,))
    d = _pt_seg(p[..., None, 0], p[..., None, 1], P0[..., 0], P0[..., 1], P1[..., 0], P1[..., 1]) - R
    return (d.min(axis=-1), d.argmin(axis=-1)) if return_index else d.min(axis=-1)


def _segments_distance(P0, P1, R, a, b):
    """(..., k) distance of segments a-b (..., 2) to each rotated primitive (..., k, 2)."""
    return _seg_seg(a[..., None, 0], a[..., None, 1], b[..., None, 0], b[..., None, 1],
                    P0[..., 0], P0[..., 1], P1[..., 0], P1[..., 1]) - R


def segment_distances(tissue: KneeTissue, p, q, theta):
    """Signed distance from each segment ``p q`` to each tissue primitive [m].

    Parameters
    ----------
    p, q : (..., 2) float, segment ends, knee frame [m]
    theta : (...) float, knee flexion [rad], broadcastable with ``p[..., 0]``

    Returns
    -------
    (..., k) float, one column per primitive of ``tissue.primitives`` [m]; the minimum over the
    last axis is :func:`segment_distance`
    """
    p = _check_points("p", p)
    q = _check_points("q", q)
    th = np.broadcast_to(np.asarray(theta, dtype=float), np.broadcast_shapes(p.shape[:-1], q.shape[:-1],
                                                                             np.shape(theta)))
    P0, P1, R = primitive_positions(tissue, th)
    return _segments_distance(P0, P1, R, p, q)


def polyline_segments(points):
    """The segments of polylines without the repeats of an identical segment.

    A polyline padded with its last point (``formed_chain``) has many identical zero-length
    segments at its end; an identical segment has identical distances, so one copy of each run
    gives the same minimum, bit for bit, for about half the work on a formed chain.

    Parameters
    ----------
    points : (b, m, 2) float, b polylines of m >= 2 vertices [m]

    Returns
    -------
    a, b : (s, 2) float, segment ends, the polylines' segments in order [m]
    row : (s,) int, the polyline of each segment
    start : (b,) int, index of each polyline's first segment (for ``np.minimum.reduceat``)
    """
    pts = np.asarray(points, dtype=float)
    a, b = pts[:, :-1], pts[:, 1:]
    same = np.all(a == b, axis=-1)  # (b, m-1) zero-length segments
    keep = np.ones(same.shape, dtype=bool)
    keep[:, 1:] = ~(same[:, 1:] & same[:, :-1] & np.all(a[:, 1:] == a[:, :-1], axis=-1))
    row = np.nonzero(keep)[0]
    start = np.r_[0, np.cumsum(keep.sum(axis=1))[:-1]]
    return a[keep], b[keep], row, start


#: Slack of the pruning bound of :func:`polyline_min_distance` [m]: far above the rounding of the bound
#: (~1e-16 m), far below the spread it prunes (segments of ~1 mm).
_PRUNE_SLACK_M = 1e-9


def polyline_min_distance(tissue: KneeTissue, a, b, theta, start) -> float:
    """The smallest signed distance of connected polylines to the tissue [m], exactly, by pruning.

    The same number, bit for bit, as the minimum of :func:`segment_distances` over every segment and
    primitive, from far fewer exact segment distances. Each vertex's distance to a primitive is one of
    the terms of its segments' exact distance, so their minimum ``U`` bounds the answer from above;
    the distance is 1-Lipschitz along a segment, so ``(d(a) + d(b) - |ab|) / 2`` bounds a segment's
    from below. Only the (segment, primitive) pairs whose lower bound is within
    ``U + 1e-9 m`` get the exact distance, and the minimiser is always among them.

    Parameters
    ----------
    a, b, theta, start : connected polylines' segments as :func:`polyline_segments` gives them (the
        end of each segment is the start of the next one of its polyline): ends (s, 2) [m], knee
        flexion (s,) [rad], first segment of each polyline (p,) int

    Returns
    -------
    float [m]
    """
    a, b = _check_points("a", a), _check_points("b", b)
    th = np.asarray(theta, dtype=float)
    start = np.asarray(start, dtype=int)
    if a.ndim != 2 or a.shape != b.shape or th.shape != a.shape[:1] or len(a) == 0:
        raise InputError(f"a, b (s, 2) and theta (s,) must agree, s >= 1: got {a.shape}, {b.shape}, {th.shape}")
    # the lower bound takes b's distance from the next segment's a: exact only for connected polylines
    if start.ndim != 1 or start.size == 0 or start[0] != 0 or np.any(np.diff(start) <= 0) or start[-1] >= len(a):
        raise InputError(f"start must rise strictly from 0 below s = {len(a)} (polyline_segments' start), got {start}")
    last = np.r_[start[1:] - 1, len(a) - 1]
    inner = np.setdiff1d(np.arange(len(a)), last)
    if np.any(b[inner] != a[inner + 1]):
        j = int(inner[np.any(b[inner] != a[inner + 1], axis=-1)][0])
        raise InputError(f"a, b: segment {j} does not end where segment {j + 1} of its polyline starts "
                         "(connected polylines only, as polyline_segments gives them)")
    nxt = np.r_[1:len(a) + 1]
    nxt[last] = len(a) + np.arange(len(last))  # a polyline's last end: an extra vertex
    V = np.concatenate([a, b[last]])
    P0, P1, R = _placed(tissue, np.concatenate([th, th[last]]))
    dv = _pt_seg(V[:, None, 0], V[:, None, 1], P0[..., 0], P0[..., 1], P1[..., 0], P1[..., 1]) - R  # (s + p, k)
    U = float(dv.min())
    seg_len = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    lower = 0.5 * (dv[:len(a)] + dv[nxt] - seg_len[:, None])
    i, k = np.nonzero(lower <= U + _PRUNE_SLACK_M)
    P0, P1 = P0[i, k], P1[i, k]
    d = _seg_seg(a[i, 0], a[i, 1], b[i, 0], b[i, 1], P0[:, 0], P0[:, 1], P1[:, 0], P1[:, 1]) - R[k]
    return float(d.min())


def segment_distance(tissue: KneeTissue, p, q, theta, *, return_index: bool = False):
    """Signed distance from the segment ``p q`` (e.g. the free tendon D-E) to the tissue [m].

    The minimum over the segment of :func:`signed_distance`: exact outside, and inside
    down to ``-radius`` of the deepest primitive.

    Parameters
    ----------
    p, q : (..., 2) float, segment ends, knee frame [m]
    theta : (...) float, knee flexion [rad], broadcastable with ``p[..., 0]``

    Returns
    -------
    (...) float [m] (and (...) int, index of the nearest primitive)
    """
    d = segment_distances(tissue, p, q, theta)
    return (d.min(axis=-1), d.argmin(axis=-1)) if return_index else d.min(axis=-1)


def polyline_distance(tissue: KneeTissue, points, theta, *, return_index: bool = False):
    """Signed distance from a polyline (e.g. the formed chain A..E) to the tissue [m].

    Parameters
    ----------
    points : (..., m, 2) float, polyline vertices in order, m >= 1 (repeated points are allowed,
        so polylines of different lengths can be padded with their last point) [m]
    theta : (...) float, knee flexion [rad], broadcastable with ``points[..., 0, 0]``

    Returns
    -------
    (...) float [m] (and (...) int, index of the nearest primitive)
    """
    pts = _check_points("points", points)
    if pts.ndim < 2:
        raise InputError(f"points must have shape (..., m, 2), got {pts.shape}")
    if pts.shape[-2] == 1:
        pts = np.concatenate([pts, pts], axis=-2)
    th = np.broadcast_to(np.asarray(theta, dtype=float), np.broadcast_shapes(pts.shape[:-2], np.shape(theta)))
    pts = np.broadcast_to(pts, th.shape + pts.shape[-2:]).reshape(-1, *pts.shape[-2:])
    # one copy of each run of identical segments (the padding of a formed chain): the same minimum
    a, b, row, start = polyline_segments(pts)
    thf = th.reshape(-1)
    if thf.size == 0:
        d = np.empty(th.shape + (len(tissue.primitives),))
        return (d.min(axis=-1), d.argmin(axis=-1)) if return_index else d.min(axis=-1)
    P0, P1, R = _placed(tissue, thf[row])  # (s, k, 2)
    d = np.minimum.reduceat(_segments_distance(P0, P1, R, a, b), start, axis=0)  # (b, k)
    d = d.reshape(th.shape + d.shape[-1:])
    return (d.min(axis=-1), d.argmin(axis=-1)) if return_index else d.min(axis=-1)


#: Pairs of thigh-fixed discs whose gap the skin bridges: (primitive, end, primitive, end). The skin is
#: taut over the knee front, so between the kneecap and the femoral condyles (and the lower thigh above
#: the kneecap, the quadriceps tendon) it runs along the discs' outer common tangents, not into the
#: notch a union of circles leaves there.
SKIN_BRIDGES = (("patella", "p0", "femur", "p0"), ("patella", "p0", "lower_thigh", "p0"))


def _bridge_segments(tissue: KneeTissue, theta):
    """The skin bridges' tangent segments at ``theta`` (...): list of (q0 (..., 2), q1 (..., 2))."""
    th = np.asarray(theta, dtype=float)
    c, s = np.cos(th)[..., None], np.sin(th)[..., None]
    out = []
    for n1, e1, n2, e2 in SKIN_BRIDGES:
        try:
            p1, p2 = tissue.primitive(n1), tissue.primitive(n2)
        except InputError:
            continue
        a, b = np.array(getattr(p1, e1)), np.array(getattr(p2, e2))
        r1, r2 = p1.radius, p2.radius
        d = float(np.hypot(*(b - a)))
        if d <= abs(r1 - r2) + 1e-12:
            continue  # one disc inside the other: nothing to bridge
        u = (b - a) / d
        w = np.array([-u[1], u[0]])
        k = (r1 - r2) / d
        for sgn in (1.0, -1.0):
            nrm = k * u + sgn * math.sqrt(1.0 - k * k) * w
            q0, q1 = a + r1 * nrm, b + r2 * nrm
            rot = [np.stack([c[..., 0] * q[0] - s[..., 0] * q[1], s[..., 0] * q[0] + c[..., 0] * q[1]], axis=-1)
                   for q in (q0, q1)]
            out.append((rot[0], rot[1]))
    return out


def skin_bridge_segments(tissue: KneeTissue) -> list:
    """The skin bridges' tangent segments (:data:`SKIN_BRIDGES`) at theta = 0, thigh-fixed [m].

    Returns
    -------
    list of ((x0, y0), (x1, y1)) float tuples [m]
    """
    return [tuple((float(q[0]), float(q[1])) for q in qq) for qq in _bridge_segments(tissue, 0.0)]


def _ray_segment(px, py, dx, dy, q0, q1, op=None):
    """Ray ``p + t d`` against segment q0-q1: (t, hit) with numpy; t >= 0 and inside the segment."""
    ex, ey = q1[..., 0] - q0[..., 0], q1[..., 1] - q0[..., 1]
    den = dx * ey - dy * ex
    wx, wy = q0[..., 0] - px, q0[..., 1] - py
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (wx * ey - wy * ex) / den
        v = (wx * dy - wy * dx) / den
    return t, (np.abs(den) > 1e-15) & (t >= 0) & (v >= 0) & (v <= 1)


def _ray_hits(px, py, dx, dy, P0, P1, R):
    """First hit ``t`` >= 0 of rays ``p + t d`` (unit d) on each capsule, inf where none [m] (broadcast)."""
    best = np.full(np.broadcast_shapes(np.shape(px), np.shape(R), P0.shape[:-1]), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        for c in (P0, P1):  # the end discs
            wx, wy = px - c[..., 0], py - c[..., 1]
            b = wx * dx + wy * dy
            disc = b * b - (wx * wx + wy * wy - R * R)
            t = -b - np.sqrt(disc)
            best = np.where((disc >= 0) & (t >= 0) & (t < best), t, best)
        ax, ay = P1[..., 0] - P0[..., 0], P1[..., 1] - P0[..., 1]
        L = np.hypot(ax, ay)
        ux, uy = ax / np.where(L > 0, L, 1.0), ay / np.where(L > 0, L, 1.0)
        mx, my = -uy, ux
        for sgn in (1.0, -1.0):  # the two sides of a capsule
            dm = dx * mx + dy * my
            t = (sgn * R - ((px - P0[..., 0]) * mx + (py - P0[..., 1]) * my)) / dm
            s = (px + t * dx - P0[..., 0]) * ux + (py + t * dy - P0[..., 1]) * uy
            hit = (L > 0) & (np.abs(dm) > 1e-12) & (t >= 0) & (s >= 0) & (s <= L) & (t < best)
            best = np.where(hit, t, best)
    return best


def _rays(points, directions, theta):
    """Ray origins, unit directions and angles, checked."""
    p = _check_points("points", points)
    d = _check_points("directions", directions)
    nd = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(nd <= 0):
        raise InputError("directions must be non-zero vectors")
    return p, d / nd, np.asarray(theta, dtype=float)


#: Every this many rays, :func:`skin_distance_max` casts one exactly first (its lower bound).
_COARSE_RAYS = 8


def skin_distance_max(tissue: KneeTissue, points, directions, theta, valid) -> float:
    """The largest finite :func:`skin_distance_along` over the valid rays [m], exactly, by pruning.

    The same number, bit for bit, as ``max(d[valid & isfinite(d)])`` of ``skin_distance_along`` over
    every ray (``-inf`` if there is none), from far fewer full ray casts. Every 8th ray is cast
    fully: the largest, ``L``, bounds the answer from below, and each ray's nearest primitive there
    is remembered. A ray's distance is at most its hit on any one primitive (it is the nearest hit,
    or negative inside the tissue), so every ray is cast on the primitive its coarse neighbour hit
    first, and only the rays whose hit is at least ``L`` (or that miss it) are cast fully.

    Parameters
    ----------
    points, directions : (s, 2) float, ray origins [m] and directions (normalised here)
    theta : (s,) float, knee flexion of each ray [rad]
    valid : (s,) bool, the rays that count

    Returns
    -------
    float [m]
    """
    raw = _check_points("directions", directions)  # skin_distance_along normalises these itself
    p, d, th = _rays(points, raw, theta)
    valid = np.asarray(valid, dtype=bool)
    n = len(p)
    if p.ndim != 2 or d.shape != p.shape or th.shape != (n,) or valid.shape != (n,):
        raise InputError(f"points, directions (s, 2), theta and valid (s,) must agree: got {p.shape}, {d.shape}, "
                         f"{th.shape}, {valid.shape}")
    if n == 0:
        return -np.inf
    coarse = np.arange(0, n, _COARSE_RAYS)
    dc = skin_distance_along(tissue, p[coarse], raw[coarse], th[coarse])
    ok = valid[coarse] & np.isfinite(dc)
    lower = float(dc[ok].max()) if np.any(ok) else -np.inf
    # the coarse rays' nearest primitive (only to choose the bound; any primitive gives a valid one)
    P0, P1, R = _placed(tissue, th[coarse])
    q = _ray_hits(p[coarse, None, 0], p[coarse, None, 1], d[coarse, None, 0], d[coarse, None, 1], P0, P1, R).argmin(-1)
    q = q[np.arange(n) // _COARSE_RAYS]
    P0, P1, R = _placed(tissue, th)
    i = np.arange(n)
    upper = _ray_hits(p[:, 0], p[:, 1], d[:, 0], d[:, 1], P0[i, q], P1[i, q], R[q])
    cand = np.nonzero(valid & (upper >= lower))[0]
    if cand.size == 0:
        return lower
    dd = skin_distance_along(tissue, p[cand], raw[cand], th[cand])
    dd = dd[np.isfinite(dd)]
    return max(lower, float(dd.max())) if dd.size else lower


def skin_distance_along(tissue: KneeTissue, points, directions, theta):
    """Distance from points to the skin along given directions (a ray cast) [m].

    The skin *under* a point: the first tissue boundary the ray ``p + t d`` (t >= 0)
    meets, with the skin bridging the notches of :data:`SKIN_BRIDGES`. A point inside
    the tissue gets its (negative) :func:`signed_distance`; a ray that meets no tissue
    gets ``inf``.

    Parameters
    ----------
    points : (..., 2) float, knee frame [m]
    directions : (..., 2) float, ray directions (normalised here), broadcastable with ``points``
    theta : (...) float, knee flexion [rad], broadcastable with ``points[..., 0]``

    Returns
    -------
    (...) float [m]
    """
    p, d, th = _rays(points, directions, theta)
    shape = np.broadcast_shapes(p.shape[:-1], d.shape[:-1], th.shape)
    p, d = np.broadcast_to(p, shape + (2,)), np.broadcast_to(d, shape + (2,))
    P0, P1, R = _placed(tissue, np.broadcast_to(th, shape))  # (..., k, 2)
    px, py, dx, dy = p[..., None, 0], p[..., None, 1], d[..., None, 0], d[..., None, 1]
    out = _ray_hits(px, py, dx, dy, P0, P1, R).min(axis=-1)
    for q0, q1 in _bridge_segments(tissue, np.broadcast_to(th, shape)):
        t, hit = _ray_segment(p[..., 0], p[..., 1], d[..., 0], d[..., 1], q0, q1)
        out = np.where(hit & (t < out), t, out)
    # signed_distance's formula on the primitives already placed (the same numbers, one placement)
    inside = (_pt_seg(px, py, P0[..., 0], P0[..., 1], P1[..., 0], P1[..., 1]) - R).min(axis=-1)
    return np.where(inside < 0, inside, out)


# ---------------------------------------------------------------------------- CasADi twins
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
    from shapely.geometry import LineString, Point
    from shapely.ops import unary_union

    P0, P1, R = primitive_positions(tissue, float(theta))
    parts = []
    for a, b, r in zip(P0, P1, R):
        g = Point(a) if np.all(a == b) else LineString([a, b])
        parts.append(g.buffer(float(r), quad_segs=quad_segs))
    return unary_union(parts)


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
        from shapely.geometry import LineString

        for i in range(n):
            poly = tissue_polygon(tissue, float(th[i]), quad_segs=quad_segs)
            tendon = LineString([D[i], E[i]])
            shp[i] = min(tendon.distance(poly), _shapely_line(chain[i]).distance(poly) - off)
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
