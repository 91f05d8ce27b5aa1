"""Knee tissue model: analytic distances vs brute force, CasADi twins, shapely, scaling, errors."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.spatial import cKDTree

from exodesign.checks import InputError
from exodesign.design import load_design
from exodesign.cli import REFERENCE_DESIGN
from exodesign.routing import route
from exodesign.tissue import (
    check_design_clearance,
    clearance_check,
    formed_chain,
    knee_tissue,
    polyline_distance,
    polyline_distance_ca,
    primitive_positions,
    segment_distance,
    segment_distance_ca,
    signed_distance,
    signed_distance_ca,
    skin_distance_along,
    skin_distance_along_ca,
    tissue_polygon,
)

TISSUE = knee_tissue(1.75, "M")


def outline_samples(tissue, theta, n=20000):
    """Dense points on every primitive's boundary at theta (independent of the distance code)."""
    P0, P1, R = primitive_positions(tissue, theta)
    out = []
    for a, b, r in zip(P0, P1, R):
        phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.stack([np.cos(phi), np.sin(phi)], 1) * r
        pts = [a + ring, b + ring]  # both end circles
        if np.any(a != b):
            u = (b - a) / np.linalg.norm(b - a)
            nrm = np.array([-u[1], u[0]]) * r
            s = np.linspace(0, 1, n)[:, None]
            pts += [a + nrm + s * (b - a), a - nrm + s * (b - a)]
        out.append(np.concatenate(pts))
    return out


def inside_any(tissue, theta, p):
    P0, P1, R = primitive_positions(tissue, theta)
    res = np.zeros(len(p), bool)
    for a, b, r in zip(P0, P1, R):
        d = b - a
        t = np.clip(((p - a) @ d) / max(d @ d, 1e-300), 0, 1)
        res |= np.linalg.norm(p - a - t[:, None] * d, axis=1) < r
    return res


@pytest.mark.parametrize("theta_deg", [0.0, 60.0, 145.0])
def test_point_distance_vs_brute_force(theta_deg):
    th = math.radians(theta_deg)
    rng = np.random.default_rng(int(theta_deg))
    p = rng.uniform([-0.25, -0.3], [0.25, 0.45], (300, 2))
    out = ~inside_any(TISSUE, th, p)
    d = signed_distance(TISSUE, p, th)
    assert np.all((d > 0) == out)
    B = outline_samples(TISSUE, th)
    brute = cKDTree(np.concatenate(B)).query(p[out])[0]
    # outside a union, the distance is the nearest primitive boundary's (sampling error < 1 um)
    np.testing.assert_allclose(d[out], brute, atol=1e-6)


def test_segment_and_polyline_vs_dense_sampling():
    rng = np.random.default_rng(7)
    n = 60
    th = rng.uniform(0, math.radians(145), n)
    p = rng.uniform([-0.2, -0.2], [0.2, 0.4], (n, 2))
    q = rng.uniform([-0.2, -0.2], [0.2, 0.4], (n, 2))
    s = np.linspace(0, 1, 4001)[None, :, None]
    dense = signed_distance(TISSUE, p[:, None] + s * (q - p)[:, None], th[:, None]).min(axis=1)
    d = segment_distance(TISSUE, p, q, th)
    assert np.all(d <= dense + 1e-12)  # the exact min is below any sample
    np.testing.assert_allclose(d, dense, atol=2e-4 * 0.6)  # step 0.15 mm: error <= half a step
    assert np.any(d < 0) and np.any(d > 0)  # both cases covered
    # a polyline is the min over its segments; padding with repeated points changes nothing
    pts = rng.uniform([-0.2, -0.2], [0.2, 0.4], (n, 5, 2))
    pl = polyline_distance(TISSUE, pts, th)
    seg = np.min([segment_distance(TISSUE, pts[:, j], pts[:, j + 1], th) for j in range(4)], axis=0)
    np.testing.assert_allclose(pl, seg, atol=1e-15)
    padded = np.concatenate([pts, np.repeat(pts[:, -1:], 3, axis=1)], axis=1)
    np.testing.assert_array_equal(polyline_distance(TISSUE, padded, th), pl)
    one = polyline_distance(TISSUE, pts[:, :1], th)
    np.testing.assert_allclose(one, signed_distance(TISSUE, pts[:, 0], th), atol=1e-15)


def test_broadcasting_and_rotation():
    th = np.radians([0.0, 45.0, 90.0])[:, None]
    p = np.zeros((3, 4, 2)) + np.array([0.06, 0.02])
    assert signed_distance(TISSUE, p, th).shape == (3, 4)
    pat = TISSUE.primitive("patella")
    for t in np.radians([0.0, 45.0, 90.0, 145.0]):
        c = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]]) @ np.array(pat.p0)
        assert signed_distance(TISSUE, c, t) <= -pat.radius + 1e-15  # thigh parts rotate
    tub = TISSUE.primitive("tibial_tuberosity")
    for t in np.radians([0.0, 90.0]):  # calf parts do not
        front = np.array(tub.p0) + [tub.radius + 0.01, 0.0]
        assert signed_distance(TISSUE, front, t) == pytest.approx(0.01, abs=1e-12)


def test_casadi_twins_match_numpy():
    rng = np.random.default_rng(11)
    P, Q, T = ca.SX.sym("p", 2), ca.SX.sym("q", 2), ca.SX.sym("th")
    M = ca.SX.sym("m", 2, 5)
    f_pt = ca.Function("f", [P, T], [signed_distance_ca(TISSUE, P, T)])
    f_seg = ca.Function("g", [P, Q, T], [segment_distance_ca(TISSUE, P, Q, T)])
    f_pl = ca.Function("h", [M, T], [polyline_distance_ca(TISSUE, M, T)])
    grad = ca.Function("dg", [P, Q, T], [ca.gradient(segment_distance_ca(TISSUE, P, Q, T), ca.vertcat(P, Q, T))])
    for _ in range(40):
        th = rng.uniform(0, math.radians(145))
        p, q = rng.uniform([-0.2, -0.2], [0.2, 0.4], (2, 2))
        pts = rng.uniform([-0.2, -0.2], [0.2, 0.4], (5, 2))
        assert abs(float(f_pt(p, th)) - signed_distance(TISSUE, p, th)) < 1e-12
        assert abs(float(f_seg(p, q, th)) - segment_distance(TISSUE, p, q, th)) < 1e-12
        assert abs(float(f_pl(pts.T, th)) - polyline_distance(TISSUE, pts, th)) < 1e-12
        g = np.asarray(grad(p, q, th)).ravel()
        assert np.all(np.isfinite(g))
    # gradient against finite differences at a clear (smooth) configuration
    p, q, th = np.array([0.09, -0.05]), np.array([0.1, 0.3]), 0.3
    g = np.asarray(grad(p, q, th)).ravel()
    x0 = np.r_[p, q, th]
    h = 1e-7
    fd = [(segment_distance(TISSUE, *np.split(x0 + h * e, [2, 4])[:2], (x0 + h * e)[4])
           - segment_distance(TISSUE, *np.split(x0 - h * e, [2, 4])[:2], (x0 - h * e)[4])) / (2 * h)
          for e in np.eye(5)]
    np.testing.assert_allclose(g, fd, atol=1e-6)


def test_shapely_agrees_on_random_lines():
    from shapely.geometry import LineString

    rng = np.random.default_rng(5)
    diffs = []
    for _ in range(40):
        th = rng.uniform(0, math.radians(145))
        p, q = rng.uniform([-0.25, -0.3], [0.25, 0.45], (2, 2))
        d = float(segment_distance(TISSUE, p, q, th))
        s = LineString([p, q]).distance(tissue_polygon(TISSUE, th))
        if d > 0:
            diffs.append(abs(d - s))
        else:
            assert s == 0.0
    assert len(diffs) > 5 and max(diffs) < 5e-4
    assert max(diffs) < 2e-5  # in fact the buffer's chord error


@pytest.fixture(scope="module")
def reference():
    return load_design(REFERENCE_DESIGN)


def test_formed_chain_runs_from_A_to_E_on_the_hull(reference):
    prof, att = reference.profile, reference.attachment
    th = np.radians(np.arange(0.0, 146.0, 5.0))
    r = route(prof, att, th)
    ch = formed_chain(prof, att, r.E)
    A = prof.A + att.offset
    np.testing.assert_allclose(ch[:, 0], np.broadcast_to(A, (len(th), 2)), atol=1e-15)
    np.testing.assert_array_equal(ch[:, -1], r.E)
    seg = np.linalg.norm(np.diff(ch, axis=1), axis=2)
    length = seg.sum(axis=1)
    assert np.all(np.diff(length) >= -1e-12)  # the formed part grows with flexion
    assert length[0] == pytest.approx(0.0, abs=1e-12) or r.state_names[0] != "A"
    # every vertex lies on the profile of eq. 1 (or on the straight bridge at B)
    # (at x_b either branch: the circle's end B_c is a hull vertex 0.52 mm above the ellipse)
    pts = ch.reshape(-1, 2) - att.offset
    x = np.clip(pts[:, 0], prof.x_c, 0.0)
    on = np.abs(prof.y(x) - pts[:, 1])
    at_b = np.isclose(pts[:, 0], prof.x_b, rtol=0, atol=1e-12)
    on[at_b] = np.minimum(on[at_b], np.abs(prof.circle_y(x[at_b]) - pts[at_b, 1]))
    assert np.quantile(on, 0.99) < 1e-6 and on.max() < 1e-3


def test_design_check_numpy_vs_shapely(reference):
    rep = check_design_clearance(TISSUE, reference.profile, reference.attachment)
    assert rep.clearance_m.shape == (146,)
    assert rep.max_shapely_diff_m < 5e-4
    assert rep.min_clearance_m == pytest.approx(rep.clearance_m.min())
    assert rep.theta_at_min_deg == pytest.approx(float(np.argmin(rep.clearance_m)))
    assert rep.part_at_min.split(":")[0] in ("tendon", "chain")
    np.testing.assert_array_equal(rep.clearance_m, np.minimum(rep.tendon_m, rep.chain_m))
    assert rep.feasible(rep.min_clearance_m) and not rep.feasible(rep.min_clearance_m + 1e-9)
    # the chain's formed part stays off this knee; A is ~30 mm in front of the shin
    A = reference.profile.A + reference.attachment.offset
    assert 0.0 < signed_distance(TISSUE, A, 0.0) < 0.04


def test_anatomy_and_scaling():
    front = TISSUE.knee_front_m
    assert 0.045 <= front <= 0.060
    assert TISSUE.measures_m["lower_thigh_circumference"] / math.pi == pytest.approx(0.130, abs=0.005)
    # kneecap front is the most anterior point on the ray from O at theta = 0
    assert signed_distance(TISSUE, [front - 0.002, TISSUE.primitive("patella").p0[1]], 0.0) < 0
    for sex in ("M", "F"):
        prev = None
        for h in np.linspace(1.50, 2.00, 6):
            t = knee_tissue(h, sex)
            v = np.r_[[p.radius for p in t.primitives], t.knee_front_m, list(t.measures_m.values())]
            if prev is not None:
                assert np.all(v > prev)
            prev = v
    # measured girths override the ANSUR lines
    t = knee_tissue(1.75, "M", lower_thigh_circumference_m=0.45)
    assert t.primitive("lower_thigh").radius == pytest.approx(0.45 / (2 * math.pi))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(height_m=1.2), r"height_m = 1.2 m is outside the valid range \[1.4, 2\]"),
        (dict(height_m=float("nan")), "height_m must be finite"),
        (dict(height_m=1.75, sex="X"), "sex = 'X' must be 'M' or 'F'"),
        (dict(height_m=1.75, calf_circumference_m=2.0), "calf_circumference_m = 2 m is outside"),
    ],
)
def test_knee_tissue_errors(kwargs, match):
    with pytest.raises(InputError, match=match):
        knee_tissue(**kwargs)


def test_distance_errors():
    with pytest.raises(InputError, match="points must have shape"):
        signed_distance(TISSUE, [1.0, 2.0, 3.0], 0.0)
    with pytest.raises(InputError, match="points has 1 non-finite"):
        signed_distance(TISSUE, [np.nan, 0.0], 0.0)
    with pytest.raises(InputError, match="theta = nan"):
        segment_distance(TISSUE, [0, 0], [1, 1], np.nan)
    with pytest.raises(InputError, match="theta = 4"):
        polyline_distance(TISSUE, np.zeros((3, 2)), 4.0)
    with pytest.raises(InputError, match="must agree"):
        clearance_check(TISSUE, np.zeros(3), np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((3, 4, 2)))
    with pytest.raises(InputError, match="no tissue primitive"):
        TISSUE.primitive("fibula")


def test_per_primitive_casadi_distances_match_numpy(rng):
    from exodesign.tissue import primitive_distances_ca, primitive_positions

    for _ in range(20):
        p, th = rng.uniform(-0.2, 0.2, 2), float(rng.uniform(0.0, 2.5))
        P0, P1, R = primitive_positions(TISSUE, th)
        ab = P1 - P0
        t = np.clip(np.einsum("kj,kj->k", p - P0, ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-300), 0, 1)
        ref = np.linalg.norm(p - P0 - t[:, None] * ab, axis=1) - R
        got = np.array([float(d) for d in primitive_distances_ca(TISSUE, (ca.DM(p[0]), ca.DM(p[1])), th)])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
        assert float(signed_distance_ca(TISSUE, p, th)) == pytest.approx(ref.min(), abs=1e-12)


# ---------------------------------------------------------------------------- skin under a point (ray cast)
def skin_polygon(tissue, theta):
    """The tissue outline with the skin bridges, by shapely: the union of the primitives and of the
    convex hull of each bridged pair of discs (independent of the ray-cast code)."""
    from shapely.geometry import Point
    from shapely.ops import unary_union

    from exodesign.tissue import SKIN_BRIDGES

    poly = tissue_polygon(tissue, theta, quad_segs=256)
    c, s = math.cos(theta), math.sin(theta)
    hulls = []
    for n1, e1, n2, e2 in SKIN_BRIDGES:
        discs = []
        for n, e in ((n1, e1), (n2, e2)):
            pr = TISSUE.primitive(n)
            x, y = getattr(pr, e)
            discs.append(Point(c * x - s * y, s * x + c * y).buffer(pr.radius, quad_segs=256))
        hulls.append(unary_union(discs).convex_hull)
    return unary_union([poly] + hulls)


@pytest.mark.parametrize("theta_deg", [0.0, 70.0, 145.0])
def test_skin_distance_along_vs_shapely(theta_deg, rng):
    from shapely.geometry import LineString

    th = math.radians(theta_deg)
    poly = skin_polygon(TISSUE, th)
    p = rng.uniform(-0.15, 0.15, (150, 2))
    ang = rng.uniform(0, 2 * np.pi, 150)
    d = np.stack([np.cos(ang), np.sin(ang)], 1)
    got = skin_distance_along(TISSUE, p, d, th)
    checked = 0
    for i in range(150):
        if got[i] < 0:
            assert signed_distance(TISSUE, p[i], th) < 0
            continue
        ray = LineString([p[i], p[i] + 0.6 * d[i]])
        hit = ray.intersection(poly.boundary)
        if hit.is_empty:
            assert got[i] == np.inf
            continue
        pts = [hit] if hit.geom_type == "Point" else list(getattr(hit, "geoms", [hit]))
        t = min(np.hypot(*(np.asarray(g.coords[0]) - p[i])) for g in pts)
        assert got[i] == pytest.approx(t, abs=2e-5)
        checked += 1
    assert checked > 20


def test_skin_distance_along_ca_matches_numpy(rng):
    p = rng.uniform(-0.15, 0.15, (60, 2))
    ang = rng.uniform(0, 2 * np.pi, 60)
    d = np.stack([np.cos(ang), np.sin(ang)], 1)
    th = rng.uniform(0, 2.5, 60)
    ref = skin_distance_along(TISSUE, p, d, th)
    for i in range(60):
        if ref[i] < 0:
            continue
        got = min(float(v) for v in skin_distance_along_ca(TISSUE, p[i], d[i], float(th[i])))
        assert got == pytest.approx(min(ref[i], 0.3), abs=1e-12)


@pytest.mark.parametrize("height, sex", [(1.50, "F"), (2.00, "M")])
def test_tissue_polygons_are_the_outlines_built_one_primitive_at_a_time(height, sex):
    """The vectorised outlines (shapely's array functions, one call per step for all angles) against each outline
    built primitive by primitive: a buffered point or segment each, their union; the same geometry, byte for byte."""
    from exodesign.tissue import tissue_polygons

    tissue = knee_tissue(height, sex)
    theta = np.radians(np.arange(0.0, 146.0, 5.0))
    polys = tissue_polygons(tissue, theta, quad_segs=16)
    assert polys.shape == theta.shape
    for th, poly in zip(theta, polys):
        ref = _outline_one_primitive_at_a_time(tissue, th, 16)
        assert poly.wkb == ref.wkb, float(np.degrees(th))  # byte for byte
    assert tissue_polygon(tissue, float(theta[3]), quad_segs=16).wkb == polys[3].wkb


def _outline_one_primitive_at_a_time(tissue, th, quad_segs):
    """The tissue outline at ``th`` [rad] built with shapely's scalar API, a buffered point or segment per primitive
    (the thigh's turned here, not by primitive_positions), and their union [m]."""
    from shapely.geometry import LineString, Point
    from shapely.ops import unary_union

    parts = []
    for p in tissue.primitives:
        a, b = (np.asarray(p.p0, dtype=float), np.asarray(p.p1, dtype=float))
        if p.body == "thigh":  # the thigh's primitives turn with the knee about the origin (the knee axis)
            c, s = np.cos(th), np.sin(th)
            a, b = (np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]]) for v in (a, b))
        g = Point(a) if np.all(a == b) else LineString([a, b])
        parts.append(g.buffer(float(p.radius), quad_segs=quad_segs))
    return unary_union(parts)


@pytest.mark.parametrize("offset", [0.0, 0.004])
def test_clearance_checks_shapely_figures_are_the_per_angle_distances(rng, offset):
    """clearance_check's shapely_m (vectorised) against the distances measured one angle at a time to the outlines
    built one primitive at a time: chains of one point, with repeated points and ordinary ones, a tendon of zero
    length, and ``chain_offset_m`` taken off the chain's distance only; equal to the last bit."""
    from shapely.geometry import LineString, Point

    theta = np.radians(np.array([0.0, 20.0, 45.0, 90.0, 120.0, 145.0]))
    n = theta.size
    D = rng.uniform([0.05, 0.15], [0.12, 0.25], (n, 2))
    E = rng.uniform([0.06, -0.15], [0.14, 0.05], (n, 2))
    E[4] = D[4]  # a tendon of zero length
    chain = rng.uniform([0.06, -0.2], [0.16, 0.1], (n, 5, 2))
    chain[0] = chain[0, 0]  # one point, five times
    chain[1, 1] = chain[1, 0]  # repeated points
    chain[1, 3:] = chain[1, 2]
    chain[2, 1:] = chain[2, 0] + [0.01, -0.02]  # two distinct points
    rep = clearance_check(TISSUE, theta, D, E, chain, quad_segs=16, chain_offset_m=offset)
    for i in range(n):
        poly = _outline_one_primitive_at_a_time(TISSUE, theta[i], 16)
        pts = [tuple(chain[i, 0])] + [tuple(q) for q, prev in zip(chain[i, 1:], chain[i, :-1]) if np.any(q != prev)]
        line = Point(pts[0]) if len(pts) == 1 else LineString(pts)
        ref = min(LineString([D[i], E[i]]).distance(poly), line.distance(poly) - offset)
        assert rep.shapely_m[i] == ref, i
    assert np.all(rep.shapely_m[[0, 1, 2]] != rep.shapely_m[[1, 2, 3]])  # the angles differ: not one value copied
