"""Tests of exodesign.fabrication.chain: printable chain elements and the locked assembly (Sec. II-A)."""

from __future__ import annotations

import io
import math
import zipfile
from functools import reduce

import numpy as np
import pytest
import shapely
import trimesh
from scipy.integrate import quad
from scipy.optimize import brentq
from shapely.geometry import Point, Polygon

from exodesign.checks import InputError
from exodesign.fabrication import (
    ASSEMBLY_NAME,
    ChainGeometry,
    build_chain,
    check_n_elements,
    locking_angles,
    min_elements,
    to_trimesh,
    wall_thickness,
)
from exodesign.profile import ChainProfile

PAPER = ChainProfile.paper()
SCALED = PAPER.scaled(1.1)
GEO = ChainGeometry()


# ---------------------------------------------------------------------------- helpers (independent of chain.py)
def load_stl(path) -> trimesh.Trimesh:
    """Read an STL as a fresh mesh (vertices merged by trimesh)."""
    return trimesh.load(str(path), file_type="stl", force="mesh")


def section_z(mesh: trimesh.Trimesh, z: float = 0.0):
    """Even-odd union of the closed loops of a trimesh section at height z (shapely geometry, mesh units)."""
    sec = mesh.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
    planar, _ = sec.to_2D(to_2D=np.eye(4))
    loops = [p for p in planar.polygons_closed if p is not None and p.area > 0]
    return reduce(lambda a, b: a.symmetric_difference(b), loops)


def tangent_dir(profile, x):
    """Unit tangent towards C from the slope of eq. 1 (x decreasing from A to C on the upper arcs)."""
    s = float(profile.slope(x))
    if math.isinf(s):
        return np.array([0.0, 1.0])  # vertical at the ellipse vertex, heading up
    v = np.array([-1.0, -s])
    return v / np.linalg.norm(v)


def allowed_region_mm(profile) -> Polygon:
    """Inner side of eq. 1 (with the riser at x_b), closed by the tangent lines at A and C, in mm."""
    xe = profile.x_b * np.linspace(0.0, 1.0, 4000) ** 2  # dense near the vertical tangent at A
    xc = np.linspace(profile.x_b, profile.x_c, 4000)
    ell = np.column_stack([xe, profile.ellipse_y(xe)])
    cir = np.column_stack([xc, profile.circle_y(xc)])
    a, c = np.array([0.0, profile.ellipse_y(0.0)]), cir[-1]
    ta, tc = tangent_dir(profile, 0.0), tangent_dir(profile, profile.x_c)
    ring = np.vstack([a - 0.1 * ta, ell, cir, c + 0.1 * tc]) * 1e3
    return Polygon(ring)


def arc_length_x(profile, x):
    """Arc length from A to x by quadrature of sqrt(1 + f'^2) [m] (ellipse and circle separately)."""
    ds = lambda u: math.sqrt(1.0 + float(profile.slope(u)) ** 2)  # noqa: E731
    if x >= 0.0:  # at A itself (SciPy < 1.12 integrates the empty interval at the vertical tangent to NaN)
        return 0.0
    if x >= profile.x_b:
        return quad(ds, x, 0.0, limit=200, epsabs=1e-12)[0]
    le = quad(ds, profile.x_b, 0.0, limit=200, epsabs=1e-12)[0]
    return le + quad(lambda u: math.sqrt(1.0 + float(profile.slope(u)) ** 2), x, profile.x_b - 1e-15,
                     limit=200, epsabs=1e-12)[0]


def rotate_about(solid, centre, deg):
    """A manifold3d solid rotated about the z-parallel axis through ``centre`` (x, y)."""
    a = math.radians(deg)
    ca, sa = math.cos(a), math.sin(a)
    cx, cy = centre
    m = np.array([[ca, -sa, 0.0, cx - ca * cx + sa * cy], [sa, ca, 0.0, cy - sa * cx - ca * cy], [0.0, 0.0, 1.0, 0.0]])
    return solid.transform(m)


@pytest.fixture(scope="module")
def paper_chain(paper_kit):
    return paper_kit[0].chain


@pytest.fixture(scope="module")
def files(paper_kit):
    return paper_kit[1].files


# ---------------------------------------------------------------------------- files, watertightness, volume
def test_files_and_watertight(files, paper_chain):
    """Every element is written as its two halves (element_<k>_zpos, _zneg): watertight, and together the element."""
    halves = [f"element_{i}_{h}" for i in range(1, 6) for h in ("zpos", "zneg")]
    vols = {}
    for nm in halves + [ASSEMBLY_NAME]:
        m = load_stl(files[f"{nm}.stl"])
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0
        vols[nm] = m.volume
    for i in range(5):
        both = vols[f"element_{i + 1}_zpos"] + vols[f"element_{i + 1}_zneg"]
        assert both == pytest.approx(paper_chain.elements[i].volume(), rel=1e-4)
    # the assembly holds the elements as shells that touch at their lock bands, without overlap
    total = sum(vols[nm] for nm in halves)
    assert vols[ASSEMBLY_NAME] == pytest.approx(total, rel=1e-4)
    assert len(load_stl(files[f"{ASSEMBLY_NAME}.stl"]).split(only_watertight=True)) == 5


def test_volume_by_slicing(files):
    """Independent volume: integrate section areas over z (midpoint rule) on the re-read STL."""
    from manifold3d import Manifold, Mesh

    for nm in ("element_1_zpos", "element_2_zneg", "element_3_zneg", ASSEMBLY_NAME):
        m = load_stl(files[f"{nm}.stl"])
        solid = Manifold(Mesh(vert_properties=np.asarray(m.vertices, dtype=np.float32),
                              tri_verts=np.asarray(m.faces, dtype=np.uint32)))
        lo, hi = m.bounds[0][2], m.bounds[1][2]
        k = 700
        dz = (hi - lo) / k
        vol = sum(solid.slice(lo + (i + 0.5) * dz).area() for i in range(k)) * dz
        assert vol == pytest.approx(m.volume, rel=5e-3)


def test_volume_bounds_from_dimensions(files):
    """Each element half lies between its split-face section times the groove-free half width and the flange
    envelope (halves in their print pose: z from 0 to W / 2; an inner link's on its split face, an outer link's on its
    outer face, so the split face is at z = 0 or at z = W / 2)."""
    W = GEO.block_width_m * 1e3
    for i in range(1, 6):
        for h in ("zpos", "zneg"):
            m = load_stl(files[f"element_{i}_{h}.stl"])
            assert m.bounds[1][2] - m.bounds[0][2] == pytest.approx(0.5 * W, abs=1e-3)
            split = 0.05 if i % 2 == 0 else 0.5 * W - 0.05
            a0 = section_z(m, split).area
            a_out = section_z(m, 0.5 * W - split).area
            assert a0 * 0.25 * W < m.volume < max(a0, a_out) * 0.5 * W * 1.5


# ---------------------------------------------------------------------------- units and the section check
def test_units_are_millimetres(files):
    m = load_stl(files[f"{ASSEMBLY_NAME}.stl"])
    sec = section_z(m, 0.0)
    x0, y0, x1, y1 = sec.bounds
    # A..C spans x in [-171, 0] mm for Table I; the fitting at A goes down to y = 15 - 14 mm
    assert x1 == pytest.approx(0.0, abs=0.05)
    assert x0 == pytest.approx(-171.0, abs=0.6)
    assert (x1 - x0) == pytest.approx(171.0, abs=0.6)
    assert y1 == pytest.approx(PAPER.points(20001)[:, 1].max() * 1e3, abs=0.05)  # circle top, 166 mm
    assert y0 == pytest.approx((PAPER.A[1] - GEO.fitting_length_m) * 1e3, abs=0.05)  # end fitting at A
    assert m.bounds[1][2] - m.bounds[0][2] == pytest.approx(GEO.block_width_m * 1e3, abs=1e-4)


@pytest.mark.parametrize("which", ["paper", "scaled"])
def test_section_matches_profile(which, files):
    if which == "paper":
        profile, mesh = PAPER, load_stl(files[f"{ASSEMBLY_NAME}.stl"])
    else:
        profile = SCALED
        mesh = to_trimesh(build_chain(SCALED, GEO).assembly)
        assert mesh.is_watertight
    sec = section_z(mesh, 0.0)
    # 1) every point of eq. 1 is within 0.2 mm of the groove bottom (except the riser window at x_b)
    x = np.linspace(profile.x_c, 0.0, 3000)
    pts = np.column_stack([x, profile.y(x)]) * 1e3
    d = shapely.distance(sec, shapely.points(pts))
    # at a joint the groove bottom has the lock set-back (2 x 0.15 mm) with rounded edges: within 0.3 mm there; and
    # the outer link's socket runs through its core round the inner link's hub, whose top carries the groove bottom
    # past the joint line: between the hub's rim (rho) and the socket (rho + joint clearance) the groove bottom has a
    # slot, 0.3 mm wide, with rounded edges (every curve point within 0.3 mm of material there too)
    chain = build_chain(profile, GEO)
    joints = chain.joints
    dist = np.min(np.linalg.norm(pts[:, None, :] - joints[None, 1:-1, :], axis=-1), axis=1)
    rho, r_s = GEO.boss_radius_m * 1e3, (GEO.boss_radius_m + GEO.joint_clearance_m) * 1e3
    near = (dist < 0.6) | ((dist > rho - 0.4) & (dist < r_s + 0.4))
    assert d[~near].max() <= 0.2, f"max deviation {d[~near].max():.3f} mm at x = {x[~near][np.argmax(d[~near])]:.4f} m"
    assert d[near].max() <= 0.3
    # 2) and there is material right under it: 0.5 mm inside along the normal is solid (away from the
    #    0.3 mm gaps the lock set-back leaves at the joints and the hub's slots)
    nrm_in, keep = [], []
    for k, xi in enumerate(x[5:-5:10]):
        t = tangent_dir(profile, xi)
        nrm_in.append([-t[1], t[0]])
        dj = np.min(np.linalg.norm(joints - pts[5:-5:10][k], axis=1))
        keep.append(dj > 0.5 and not rho - 0.4 < dj < r_s + 0.4)
    inner = pts[5:-5:10] + 0.5 * np.array(nrm_in)
    keep = np.array(keep)
    assert keep.sum() > 250
    assert np.all(shapely.contains_xy(sec, inner[keep, 0], inner[keep, 1]))
    # 3) no material on the tendon side of the curve (1 um slack for float32 STL)
    allowed = allowed_region_mm(profile).buffer(1e-3)
    outside = sec.difference(allowed)
    assert outside.area < 1e-6, f"{outside.area:.2e} mm^2 on the tendon side"
    # a wrong frame (e.g. metres, or y flipped) fails these: sanity of the checker itself
    flipped = shapely.affinity.scale(sec, 1.0, -1.0, origin=(0, 0))
    assert flipped.difference(allowed).area > 100.0


def test_groove_above_bottom_is_empty_in_slot_and_flanges_rise(paper_chain):
    """Inside the groove slot nothing lies above the curve; beyond it the flanges rise by the groove depth."""
    d = GEO.groove_depth_m * 1e3
    w2 = 0.5 * GEO.groove_width_m * 1e3
    allowed = allowed_region_mm(PAPER)
    for z in (0.0, 0.9 * w2, -0.9 * w2):
        sec = Polygon()
        for poly in paper_chain.assembly.slice(z).to_polygons():
            sec = sec.union(Polygon(poly).buffer(0))
        assert sec.difference(allowed.buffer(1e-3)).area < 1e-6
    flange = paper_chain.assembly.slice(0.5 * GEO.block_width_m * 1e3 - 0.1)
    fl = reduce(lambda a, b: a.union(b), [Polygon(p).buffer(0) for p in flange.to_polygons()])
    mid = np.array([PAPER.x_c / 2, PAPER.circle_y(PAPER.x_c / 2)]) * 1e3  # a point on the circle, mid-element
    nrm = (mid - np.array([-PAPER.xc, -PAPER.yc]) * 1e3) / (PAPER.R * 1e3)
    assert fl.contains(Point(*(mid + (d - 0.3) * nrm)))
    assert not fl.contains(Point(*(mid + (d + 0.3) * nrm)))


# ---------------------------------------------------------------------------- walls
def test_boss_ring_wall(paper_chain):
    """In an outer knuckle the boss around the press-fit pin hole is a full ring of wall boss_wall_m: material from
    the hole to rho all round (it carries the pin where the locked joint loads it, towards the neighbour), nothing
    beyond rho past the joint line (shapely sections)."""
    geo = paper_chain.geometry
    z = -(0.5 * geo.block_width_m * 1e3 - 1.0)  # the -z outer knuckle
    j = 1                                       # joint 2: element 3 (index 2, an outer link) holds its pins
    assert paper_chain.press_element(j + 1) == 2
    sec = Polygon()
    for p in paper_chain.elements[2].slice(z).to_polygons():
        sec = sec.symmetric_difference(Polygon(p))
    q, n = paper_chain.pins[j], paper_chain.normals[j + 1]
    t = -np.array([-n[1], n[0]])                # towards A: the neighbour (element 2) is on +t
    r_pin, rho = 0.5 * geo.pin_diameter_m * 1e3, geo.boss_radius_m * 1e3
    own = math.atan2(-t[1], -t[0])

    def at(r, deg):
        a = own + math.radians(deg)
        return Point(*(q + r * np.array([math.cos(a), math.sin(a)])))

    for deg in np.arange(-180.0, 180.0, 10.0):  # all round, the side towards the neighbour included
        assert sec.contains(at(r_pin + 0.1, deg)) and sec.contains(at(rho - 0.1, deg)), deg
        assert not sec.contains(at(r_pin - 0.05, deg))
    assert not any(sec.contains(at(rho + 0.1, d)) for d in np.arange(100.0, 261.0, 10.0))  # nothing past rho
    assert _c_opening_mm(sec, q, t, n, rho) == 0.0  # measured between the two halves past the joint line: closed


def _c_opening_mm(sec, q, t, n, rho):
    """Width of a C boss's opening towards ``t`` [mm]: the distance between its two tips past the joint line (the
    normal line through the pin ``q``), within ``rho`` + 0.3 of the pin; inf if a tip is missing."""
    near = Point(*q).buffer(rho + 0.3, 64)
    tips = [sec.intersection(near).intersection(Polygon([q, q + 8 * t, q + 8 * (t + s * n), q + 8 * s * n]))
            for s in (1.0, -1.0)]
    return math.inf if any(tp.area < 0.05 for tp in tips) else tips[0].distance(tips[1])


@pytest.mark.parametrize("knuckle", ["middle -z", "middle +z", "outer -z", "outer +z"])
def test_bosses_close_around_the_pin(paper_chain, knuckle):
    """Measured on the sections at every joint: each boss (the inner link's in the middle knuckles, running hole, a
    half ring below the groove bottom; the outer link's in the outer knuckles, press-fit hole) is closed towards its
    neighbour, where the pin bears when the lock faces carry the tendon's bending moment (a C open there would hold
    the joint by its tips)."""
    geo = paper_chain.geometry
    w2, k2, W2 = (0.5 * v * 1e3 for v in (geo.groove_width_m, geo.knuckle_width_m, geo.block_width_m))
    c, rho, d_pin = geo.joint_clearance_m * 1e3, geo.boss_radius_m * 1e3, geo.pin_diameter_m * 1e3
    where, side = knuckle.split()
    z = (0.5 * (w2 + c + k2) if where == "middle" else 0.5 * (k2 + c + W2)) * (1.0 if side == "+z" else -1.0)
    for j in range(geo.n_elements - 1):
        q, n = paper_chain.pins[j], paper_chain.normals[j + 1]
        t = np.array([-n[1], n[0]])  # towards C
        k = paper_chain.running_element(j + 1) if where == "middle" else paper_chain.press_element(j + 1)
        el, towards = paper_chain.elements[k], (-t if k == j + 1 else t)
        sec = Polygon()
        for p in el.slice(z).to_polygons():
            sec = sec.symmetric_difference(Polygon(p))
        if where == "middle":  # a half ring: from the bearing side (towards the neighbour) down, nothing above
            r_h = 0.5 * (d_pin + geo.pin_clearance_m * 1e3)
            for deg in np.arange(-179.0, 0.0, 4.0):
                a = math.radians(deg)
                for r in (r_h + 0.1, rho - 0.1):
                    assert sec.contains(Point(*(q + r * (math.cos(a) * towards + math.sin(a) * n)))), (j, deg, r)
            for deg in np.arange(10.0, 171.0, 10.0):
                a = math.radians(deg)
                assert not sec.contains(Point(*(q + 0.5 * (r_h + rho) * (math.cos(a) * towards + math.sin(a) * n))))
            continue
        opening = _c_opening_mm(sec, q, towards, n, rho)
        assert opening == 0.0, f"joint {j + 1}, {knuckle}: open by {opening:.3f} mm for a {d_pin:.1f} mm pin"


def _thin_surface_mm2(solid, limit, keep, min_width=0.0):
    """Surface [mm^2] of the triangles (centroid ``keep``-selected) whose inward normal ray leaves the solid within
    ``limit`` [mm]: every triangle, no sampling and no quantile (independent of ``wall_thickness``'s scheme); with
    ``min_width`` [mm] the slivers narrower than that (twice the area over the longest edge) are left out."""
    m = solid.to_mesh()
    v = np.asarray(m.vert_properties)[:, :3].astype(float)
    tri = v[np.asarray(m.tri_verts, dtype=np.int64)]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a2 = np.linalg.norm(nrm, axis=1)
    ok = (a2 > 1e-9) & (a2 > min_width * np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1))
    cen, nrm, a2 = tri[ok].mean(axis=1), nrm[ok] / a2[ok, None], a2[ok]
    total = 0.0
    for c, nv, a in zip(cen, nrm, a2):
        if not keep(c):
            continue
        o = c - 1e-4 * nv
        hits = solid.ray_cast(tuple(o), tuple(o - 100.0 * nv))
        if hits and hits[0].distance * 100.0 < limit:
            total += 0.5 * a
    return total


def test_no_knife_edge_at_the_pin_below_the_groove(paper_chain):
    """Below the groove (z < -w/2, no ceiling cut there) an interior element has (almost) no surface thinner than the
    minimum wall: in the outer knuckles of the element ahead, the material kept outside the neighbour's swept C is a
    50 deg wedge pointing at the pin, cut back to where it is min_wall wide (before: ~1 mm^2 of 0.5-1.1 mm knife edge
    per element; what is left are rounding seams, < 0.3 mm^2). The inner links (elements 2, 4), printed on their
    split face, have the groove ceiling and the half rings on -z as on +z (mirrored): their seams there, the
    ceiling's at the outer knuckle and the half rings' cut corners, stay under 0.6 mm^2 (the kit's wall check allows
    1 mm^2 of wedge per part)."""
    from exodesign.fabrication import inner_link

    geo = paper_chain.geometry
    w2, mw = 0.5 * geo.groove_width_m * 1e3, geo.min_wall_m * 1e3
    for i in range(1, geo.n_elements):
        thin = _thin_surface_mm2(paper_chain.elements[i], mw, lambda c: c[2] < -w2 - 0.1)
        assert thin < (0.6 if inner_link(i) else 0.3), (
            f"element {i + 1}: {thin:.2f} mm^2 thinner than {mw:.1f} mm below the groove")



@pytest.mark.parametrize("k", range(1, 6))
def test_thin_surface_counted_on_every_face(paper_chain, k):
    """The kit's wall rule (at most 1 mm^2 of an element's surface thinner than min_wall: wedge edges, not walls),
    counted with a ray from every face of the element instead of the report's sample."""
    mw = paper_chain.geometry.min_wall_m * 1e3
    thin = _thin_surface_mm2(paper_chain.elements[k - 1], mw, lambda c: True)
    assert thin <= 1.0, f"element {k}: {thin:.2f} mm^2 thinner than {mw:.1f} mm"

def test_report_wall_counts_every_face(paper_chain):
    """The report's wall (``wall_thickness`` with the 1 mm^2 wedge allowance) is the quantile of every face: the
    surface strictly thinner than it, counted independently on every triangle, is within the allowance (a strided
    sample let 1.2-1.9 mm^2 through)."""
    from exodesign.fabrication.printability import wall_thickness

    for k, el in enumerate(paper_chain.elements, start=1):
        wt = wall_thickness(el, min_area=1.0)
        # rays here start 0.1 um in and do not add it back: a face exactly wt thick reads wt - 1e-4; slivers < 5 um wide
        # are skipped by wall_thickness, and here too (the outer links' seams along their upright groove walls hold
        # 0.2-0.3 mm^2 of them)
        assert _thin_surface_mm2(el, wt - 2e-4, lambda c: True, min_width=5e-3) <= 1.0 + 0.05, k


def test_wall_thickness_detects_thin_plate():
    from manifold3d import Manifold

    from exodesign.manifold_compat import cylinder

    plate = Manifold.cube((20.0, 10.0, 0.8))
    assert wall_thickness(plate) == pytest.approx(0.8, abs=1e-3)
    assert wall_thickness(plate, min_area=1.0) == pytest.approx(0.8, abs=1e-3)
    tube = cylinder(10.0, 3.0, 64) - cylinder(10.0, 2.5, 64)
    assert wall_thickness(tube) == pytest.approx(0.5, abs=0.01)


def test_wall_thickness_area_criterion():
    """A 0.5 mm fin (12 mm^2 of surface) on a 3 mm plate: the fin is the wall unless more area is asked for."""
    from manifold3d import Manifold

    body = Manifold.cube((20.0, 10.0, 3.0)) + Manifold.cube((0.5, 4.0, 1.0)).translate((8.0, 3.0, 3.0))
    assert wall_thickness(body) == pytest.approx(0.5, abs=1e-3)
    assert wall_thickness(body, min_area=1.0) == pytest.approx(0.5, abs=1e-3)
    assert wall_thickness(body, min_area=30.0) > 2.9


# ---------------------------------------------------------------------------- locking
def _joint_points_independent(profile, n):
    """Joint points of an equal-arc-length split, by quadrature of the slopes and root finding [m]."""
    L = arc_length_x(profile, profile.x_c)
    xs = [0.0]
    for j in range(1, n):
        s = j * L / n
        xs.append(brentq(lambda x: arc_length_x(profile, x) - s, profile.x_c, 0.0, xtol=1e-13))
    xs.append(profile.x_c)
    xs = np.array(xs)
    return np.column_stack([xs, profile.y(xs)]), L


@pytest.mark.parametrize("profile, n", [(PAPER, 5), (SCALED, 5), (PAPER, 4), (PAPER, 7)])
def test_locking_angles_reproduce_turning(profile, n):
    q, L = _joint_points_independent(profile, n)
    assert L == pytest.approx(profile.length, rel=1e-7)
    chords = np.diff(q, axis=0)
    ang = np.unwrap(np.arctan2(chords[:, 1], chords[:, 0]))
    turn = np.diff(ang)
    got = locking_angles(profile, n)
    assert got == pytest.approx(turn, abs=1e-6)
    # chord turning ~ tangent turning over the element pairs: total within the end-element halves
    t_a, t_c = tangent_dir(profile, 0.0), tangent_dir(profile, profile.x_c)
    total_tangent = np.unwrap([math.atan2(t_a[1], t_a[0]), math.atan2(t_c[1], t_c[0])])
    assert 0 < got.sum() < total_tangent[1] - total_tangent[0]
    assert np.all(got > 0)  # the profile is convex: every joint bends the same way


def test_report_locking_angles(paper_kit, paper_chain):
    rep = paper_kit[1]
    assert rep.locking_angles_deg == pytest.approx(np.degrees(locking_angles(PAPER, 5)), abs=1e-9)
    assert np.degrees(paper_chain.locking_angles_rad) == pytest.approx(rep.locking_angles_deg)
    # Table I, N = 5: the last two joints turn ~35 deg, the first ~16 deg
    assert rep.locking_angles_deg[0] == pytest.approx(15.84, abs=0.01)


@pytest.fixture(scope="module")
def paper_chain_without_seats(paper_chain):
    """The paper's chain with the printed lock faces touching directly (lock_shim_m = 0)."""
    return build_chain(PAPER, paper_chain.geometry.replace(lock_shim_m=0.0))


@pytest.mark.parametrize("j", [0, 3])
def test_contact_surfaces_lock_exactly_at_profile(paper_chain_without_seats, paper_chain, j):
    """Rotating element j+2 about its pin: touching at 0, blocked beyond, free back to the fold limit (the printed
    faces without shim seats); with the seats (the default) the faces stay apart by the seat at 0 and 0.5 deg: the
    shim locks the joint."""
    seated = (paper_chain.elements[j] ^ rotate_about(paper_chain.elements[j + 1], paper_chain.pins[j], 0.5)).volume()
    assert abs(seated) < 1e-3
    paper_chain = paper_chain_without_seats
    a, b = paper_chain.elements[j], paper_chain.elements[j + 1]
    q = paper_chain.pins[j]
    ff = math.degrees(GEO.free_fold_rad)
    overlap = {d: (a ^ rotate_about(b, q, d)).volume() for d in (0.0, 0.5, -0.5, -(ff - 2.0), -(ff + 4.0))}
    assert abs(overlap[0.0]) < 1e-3                 # locked pose: contact, no interference
    assert overlap[0.5] > 1.0                       # bending further: the contact faces collide
    assert abs(overlap[-0.5]) < 1e-3                # unbending: free
    assert abs(overlap[-(ff - 2.0)]) < 1e-3         # ... up to the fold relief
    assert overlap[-(ff + 4.0)] > 1.0               # beyond it the flanges meet
    # the element frames turn by the locking angle: element j+1's chord rotated back aligns with element j's
    fr = paper_chain.frames
    turn = (fr[j + 1, 2] - fr[j, 2] + math.pi) % (2 * math.pi) - math.pi
    assert turn == pytest.approx(paper_chain.locking_angles_rad[j], abs=1e-12)


def test_element_files_in_print_pose(files, paper_chain):
    """An element half's file is its profile-frame half turned onto its print face (the split face for an inner link,
    the outer face for an outer link) and about z: on z = 0, centred, the same volume, half the width tall, and its
    footprint no larger than the profile-frame half's (the turn about z lines up its smallest rectangle)."""
    from exodesign.fabrication import split_element
    from exodesign.fabrication.chain import inner_link

    W = GEO.block_width_m * 1e3
    for i in (0, 1, 2):
        for h, (half, down) in zip(("zpos", "zneg"), split_element(paper_chain.elements[i], inner_link(i))):
            m = load_stl(files[f"element_{i + 1}_{h}.stl"])
            ref = to_trimesh(half)
            assert m.volume == pytest.approx(ref.volume, rel=1e-5)
            assert m.bounds[0][2] == pytest.approx(0.0, abs=1e-5)
            assert m.bounds[1][2] == pytest.approx(0.5 * W, abs=1e-3)
            assert 0.5 * (m.bounds[0][:2] + m.bounds[1][:2]) == pytest.approx([0.0, 0.0], abs=1e-3)
            ext, ref_ext = m.bounds[1][:2] - m.bounds[0][:2], ref.bounds[1][:2] - ref.bounds[0][:2]
            assert ext[0] * ext[1] <= ref_ext[0] * ref_ext[1] + 1e-6 and ext[0] >= ext[1]
            # the face on the bed: the split face (z = 0 of the element) for an inner link, the outer face otherwise
            on_bed = ref.vertices[:, 2].min() if down[2] < 0 else ref.vertices[:, 2].max()
            assert abs(on_bed) == pytest.approx(0.0 if inner_link(i) else 0.5 * W, abs=1e-4)


# ---------------------------------------------------------------------------- the element count
def test_min_elements_is_the_straightening_limit():
    """Brute force over the counts: the smallest N whose every joint locks within the fold relief."""
    fold = GEO.free_fold_rad
    brute = next(n for n in range(2, 41) if np.all(np.abs(locking_angles(PAPER, n)) <= fold))
    assert min_elements(PAPER) == brute == 3
    assert check_n_elements(PAPER, 3) == 3 and check_n_elements(PAPER, np.int64(5)) == 5


@pytest.mark.parametrize("value, match", [
    (1, r"n_elements = 1 is outside the valid range \[3, 40\]"),
    (2, r"n_elements = 2 is outside the valid range \[3, 40\].*cannot straighten"),
    (41, r"n_elements = 41 is outside the valid range \[3, 40\]"),
    (4.9, r"n_elements = 4\.9 must be a whole number in the valid range \[3, 40\]"),
    (5.0, r"n_elements = 5\.0 must be a whole number"),
    ("5", r"n_elements = '5' must be a whole number"),
    (True, r"n_elements = True must be a whole number"),
])
def test_bad_element_counts(value, match):
    with pytest.raises(InputError, match=match):
        check_n_elements(PAPER, value)


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("kwargs, match", [
    (dict(groove_depth_m=15e-3), r"groove_depth_m = 15\.000 mm is deeper than the block"),
    (dict(boss_wall_m=1.0e-3), r"boss_wall_m = 1\.000 mm is thinner than min_wall_m"),
    (dict(block_height_m=8e-3), r"block_height_m = 8\.000 mm leaves a contact face"),
    (dict(groove_depth_m=3e-3), r"groove_depth_m = 3\.000 mm is too shallow for the pin boss"),
    (dict(block_width_m=6e-3), r"block_width_m = 6\.000 mm leaves a flange wall"),
    (dict(knuckle_width_m=12e-3), r"knuckle_width_m = 12\.000 mm leaves outer knuckles"),
    (dict(n_elements=1), r"n_elements = 1 is outside the valid range \[2, 40\]"),
    (dict(n_elements=2.5), r"n_elements must be an integer"),
    (dict(pin_diameter_m=-1e-3), r"pin_diameter_m = -0\.001 m must be > 0"),
    (dict(fold_relief_rad=2.0), r"fold_relief_rad = 2 rad is outside the valid range"),
    (dict(mount_hole_diameter_m=8e-3), r"mount_hole_diameter_m = 8\.000 mm leaves walls"),
    (dict(fitting_length_m=10e-3), r"fitting_length_m = 10\.000 mm is too short for two"),
    (dict(lock_band_m=8e-3), r"lock_band_m = 8\.000 mm reaches into the pin boss"),
])
def test_bad_geometry(kwargs, match):
    with pytest.raises(InputError, match=match):
        ChainGeometry(**kwargs)


def test_element_shorter_than_pin_boss():
    small = PAPER.scaled(0.3)  # 83 mm of chain
    with pytest.raises(InputError, match=r"n_elements = 10: element 10 is shorter than its pin bosses"):
        build_chain(small, ChainGeometry(n_elements=10))
    build_chain(small, ChainGeometry(n_elements=3))  # 28 mm elements fit


def test_fold_and_other_errors():
    with pytest.raises(InputError, match=r"n_elements = 2: joint 1 locks at 71\.\d+ deg but folds freely by only 60.*"
                                         r"valid range for this profile is \[3, 40\]"):
        build_chain(PAPER, ChainGeometry(n_elements=2))
    with pytest.raises(InputError, match="profile must be a ChainProfile"):
        build_chain(PAPER.to_dict(), GEO)
    with pytest.raises(InputError, match="exceeds the profile's smallest radius of curvature"):
        build_chain(PAPER.scaled(0.1), ChainGeometry(n_elements=3))
