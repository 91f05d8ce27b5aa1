"""Signed distances and ray casts from points, segments and polylines to the knee's tissue (NumPy).

The tissue (:class:`exodesign.tissue.KneeTissue`) is a union of capsules (segments with a radius),
the thigh's turning with the knee flexion ``theta`` about the knee axis, the shank's fixed; the skin
bridges (:data:`SKIN_BRIDGES`) span the notches between thigh discs. These are pure functions on
arrays: knee frame, metres and radians; a negative distance is inside the tissue. The CasADi twins
of :mod:`exodesign.tissue` run the same formulas (:class:`_Ops`), and :mod:`exodesign.tissue`
re-exports every public name here, so ``exodesign.tissue.signed_distance`` keeps working.

The exact pruned searches of the size chart (:func:`polyline_min_distance`,
:func:`skin_distance_max`) give the brute-force minimum and maximum bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..checks import InputError

__all__ = [
    "primitive_positions",
    "signed_distance",
    "segment_distance",
    "segment_distances",
    "polyline_distance",
    "polyline_segments",
    "polyline_min_distance",
    "skin_distance_along",
    "skin_distance_max",
    "SKIN_BRIDGES",
    "skin_bridge_segments",
]

#: Floor of a segment's squared length in the point-segment distance [m^2] (a == b is a circle centre).
_TINY = 1e-300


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
