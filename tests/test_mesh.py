"""Tests of exodesign.mesh: printable chain elements and the locked assembly (Sec. II-A)."""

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
from exodesign.cli import main
from exodesign.mesh import (
    ASSEMBLY_NAME,
    ChainGeometry,
    build_chain,
    export_chain,
    locking_angles,
    wall_thickness,
)
from exodesign.plots import chain_preview
from exodesign.profile import ChainProfile

PAPER = ChainProfile.paper()
SCALED = PAPER.scaled(1.1)
GEO = ChainGeometry()


# ---------------------------------------------------------------------------- helpers (independent of mesh.py)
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
def paper_export(tmp_path_factory):
    out = tmp_path_factory.mktemp("cad") / "paper"
    return export_chain(PAPER, out, GEO, preview=chain_preview)


@pytest.fixture(scope="module")
def paper_chain():
    return build_chain(PAPER, GEO)


# ---------------------------------------------------------------------------- files, watertightness, volume
def test_files_and_watertight(paper_export):
    rep = paper_export
    names = [f"element_{i}" for i in range(1, 6)] + [ASSEMBLY_NAME]
    for nm in names:
        assert rep.files[nm].name == f"{nm}.stl" and rep.files[nm].exists()
        m = load_stl(rep.files[nm])
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0
        assert rep.watertight[nm]
        assert m.volume == pytest.approx(rep.volumes_mm3[nm], rel=1e-4)
    assert rep.files["preview"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the assembly is the union of the elements, which touch but do not overlap (its copies overlap by
    # 10 um at the 4 contact faces so the union is one clean solid: < 4 * 0.02 mm * 14 mm * 14 mm extra)
    total = sum(rep.volumes_mm3[f"element_{i}"] for i in range(1, 6))
    assert 0.0 <= rep.volumes_mm3[ASSEMBLY_NAME] - total < 4 * 0.02 * 14.0 * 14.0


def test_volume_by_slicing(paper_export):
    """Independent volume: integrate section areas over z (midpoint rule) on the re-read STL."""
    from manifold3d import Manifold, Mesh

    for nm in ("element_1", "element_3", ASSEMBLY_NAME):
        m = load_stl(paper_export.files[nm])
        solid = Manifold(Mesh(vert_properties=np.asarray(m.vertices, dtype=np.float32),
                              tri_verts=np.asarray(m.faces, dtype=np.uint32)))
        lo, hi = m.bounds[0][2], m.bounds[1][2]
        k = 700
        dz = (hi - lo) / k
        vol = sum(solid.slice(lo + (i + 0.5) * dz).area() for i in range(k)) * dz
        assert vol == pytest.approx(m.volume, rel=5e-3)


def test_volume_bounds_from_dimensions(paper_export):
    """Each element lies between its z = 0 section times the groove-free width and the flange envelope."""
    W = GEO.block_width_m * 1e3
    for i in range(1, 6):
        m = load_stl(paper_export.files[f"element_{i}"])
        a0 = section_z(m, 0.0).area
        a_out = section_z(m, 0.5 * W - 0.05).area
        assert a0 * 0.5 * W < m.volume < max(a0, a_out) * W * 1.5
        assert m.bounds[1][2] - m.bounds[0][2] == pytest.approx(W, abs=1e-4)


# ---------------------------------------------------------------------------- units and the section check
def test_units_are_millimetres(paper_export):
    m = load_stl(paper_export.files[ASSEMBLY_NAME])
    sec = section_z(m, 0.0)
    x0, y0, x1, y1 = sec.bounds
    # A..C spans x in [-171, 0] mm for Table I; the fitting at A goes down to y = 15 - 14 mm
    assert x1 == pytest.approx(0.0, abs=0.05)
    assert x0 == pytest.approx(-171.0, abs=0.6)
    assert (x1 - x0) == pytest.approx(171.0, abs=0.6)
    assert y1 == pytest.approx(PAPER.points(20001)[:, 1].max() * 1e3, abs=0.05)  # circle top, 166 mm
    assert y0 == pytest.approx((PAPER.A[1] - GEO.fitting_length_m) * 1e3, abs=0.05)  # end fitting at A
    assert m.bounds[1][2] - m.bounds[0][2] == pytest.approx(14.0, abs=1e-4)


@pytest.mark.parametrize("which", ["paper", "scaled"])
def test_section_matches_profile(which, paper_export, tmp_path):
    if which == "paper":
        profile, path = PAPER, paper_export.files[ASSEMBLY_NAME]
    else:
        profile = SCALED
        rep = export_chain(SCALED, tmp_path / "s", GEO, preview=None, check_walls=False)
        assert all(rep.watertight.values())
        path = rep.files[ASSEMBLY_NAME]
    sec = section_z(load_stl(path), 0.0)
    # 1) every point of eq. 1 is within 0.2 mm of the groove bottom (except the riser window at x_b)
    x = np.linspace(profile.x_c, 0.0, 3000)
    pts = np.column_stack([x, profile.y(x)]) * 1e3
    d = shapely.distance(sec, shapely.points(pts))
    assert d.max() <= 0.2, f"max deviation {d.max():.3f} mm at x = {x[np.argmax(d)]:.4f} m"
    # 2) and there is material right under it: 0.5 mm inside along the normal is solid
    nrm_in = []
    for xi in x[5:-5:10]:
        t = tangent_dir(profile, xi)
        nrm_in.append([-t[1], t[0]])
    inner = pts[5:-5:10] + 0.5 * np.array(nrm_in)
    assert np.all(shapely.contains_xy(sec, inner[:, 0], inner[:, 1]))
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
def test_min_wall(paper_export):
    rep = paper_export
    assert rep.min_wall_ok and rep.min_wall_limit_mm == pytest.approx(1.2)
    # the thinnest designed wall is the pin boss (boss_wall_m = 1.5 mm), seen through the faceted hole
    boss = GEO.boss_wall_m * 1e3
    for i in range(1, 6):
        assert rep.min_wall_mm[f"element_{i}"] == pytest.approx(boss, abs=0.02)
    # independent: in an outer knuckle the boss ring around a hole is >= 1.5 mm everywhere (shapely)
    m = load_stl(rep.files["element_2"])
    sec = section_z(m, 0.5 * GEO.block_width_m * 1e3 - 1.0)
    holes = [Polygon(h) for p in getattr(sec, "geoms", [sec]) for h in p.interiors]
    assert len(holes) >= 1
    ext = [Polygon(p.exterior) for p in getattr(sec, "geoms", [sec])]
    for h in holes:
        gap = min(e.exterior.distance(h) for e in ext if e.contains(h))
        assert gap == pytest.approx(boss, abs=0.03)


def test_wall_thickness_detects_thin_plate():
    from manifold3d import Manifold

    from exodesign.manifold_compat import cylinder

    plate = Manifold.cube((20.0, 10.0, 0.8))
    assert wall_thickness(plate) == pytest.approx(0.8, abs=1e-3)
    tube = cylinder(10.0, 3.0, 64) - cylinder(10.0, 2.5, 64)
    assert wall_thickness(tube) == pytest.approx(0.5, abs=0.01)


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


def test_report_locking_angles(paper_export, paper_chain):
    assert paper_export.locking_angles_deg == pytest.approx(np.degrees(locking_angles(PAPER, 5)), abs=1e-9)
    assert np.degrees(paper_chain.locking_angles_rad) == pytest.approx(paper_export.locking_angles_deg)
    # Table I, N = 5: the last two joints turn ~35 deg, the first ~16 deg
    assert paper_export.locking_angles_deg[0] == pytest.approx(15.84, abs=0.01)


@pytest.mark.parametrize("j", [0, 3])
def test_contact_surfaces_lock_exactly_at_profile(paper_chain, j):
    """Rotating element j+2 about its pin: touching at 0, blocked beyond, free back to the fold limit."""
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


def test_element_files_in_chord_frames(paper_export, paper_chain):
    """Element k placed back by its frame lands on the assembly (same solid, moved)."""
    for i in (0, 2):
        m = load_stl(paper_export.files[f"element_{i + 1}"])
        x0, y0, ang = paper_chain.frames[i]
        c, s = math.cos(ang), math.sin(ang)
        v = m.vertices @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + [x0, y0, 0]
        ref_v = np.asarray(paper_chain.elements[i].to_mesh().vert_properties)[:, :3]
        assert trimesh.Trimesh(v, m.faces).volume == pytest.approx(paper_chain.elements[i].volume(), rel=1e-5)
        lo = v.min(axis=0)
        hi = v.max(axis=0)
        rlo, rhi = ref_v.min(axis=0), ref_v.max(axis=0)
        assert lo == pytest.approx(rlo, abs=1e-3) and hi == pytest.approx(rhi, abs=1e-3)


# ---------------------------------------------------------------------------- 3MF and the CLI
def test_3mf_export(tmp_path, paper_export):
    rep = export_chain(PAPER, tmp_path / "m", GEO, fmt="3mf", preview=None, check_walls=False)
    p = rep.files["element_2"]
    assert p.suffix == ".3mf"
    model = zipfile.ZipFile(io.BytesIO(p.read_bytes())).read("3D/3dmodel.model")
    assert b'unit="millimeter"' in model
    m = trimesh.load(str(p), force="mesh")
    assert m.volume == pytest.approx(paper_export.volumes_mm3["element_2"], rel=1e-4)


def test_cli_export(tmp_path, capsys):
    from exodesign.design import Design, save_design
    from exodesign.routing import Attachment

    design = Design(name="t", profile=SCALED, attachment=Attachment(c1=0.03, c2=0.05, c3=0.3, c4=0.05),
                    theta_deg=np.arange(0.0, 146.0), moment_arm_m=np.full(146, 0.07), n_elements=5)
    path = save_design(design, tmp_path / "t.json")
    out = tmp_path / "cad"
    assert main(["export", str(path), "--out", str(out), "--elements", "4", "--format", "stl"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"element_{i}.stl" for i in range(1, 5)] + ["chain_assembly_locked.stl", "preview.png"])
    text = capsys.readouterr().out
    assert "locking angles" in text and "element_4" in text
    assert main(["export", str(path), "--out", str(out), "--elements", "4"]) == 2
    assert "holds files of an earlier run" in capsys.readouterr().err
    assert main(["export", str(path), "--out", str(out), "--elements", "2", "--force"]) == 2
    assert "cannot straighten" in capsys.readouterr().err


# ---------------------------------------------------------------------------- errors
def test_refuses_overwrite_and_writes_nothing(tmp_path):
    out = tmp_path / "x"
    out.mkdir()
    (out / "element_3.stl").write_bytes(b"keep")
    with pytest.raises(FileExistsError, match="element_3.stl exists"):
        export_chain(PAPER, out, GEO)
    assert sorted(p.name for p in out.iterdir()) == ["element_3.stl"]
    assert (out / "element_3.stl").read_bytes() == b"keep"


@pytest.mark.parametrize("kwargs, match", [
    (dict(groove_depth_m=15e-3), r"groove_depth_m = 15\.000 mm is deeper than the block"),
    (dict(boss_wall_m=1.0e-3), r"boss_wall_m = 1\.000 mm is thinner than min_wall_m"),
    (dict(block_height_m=8e-3), r"block_height_m = 8\.000 mm leaves a contact face"),
    (dict(groove_depth_m=3e-3), r"groove_depth_m = 3\.000 mm is too shallow for the pin boss"),
    (dict(block_width_m=6e-3), r"block_width_m = 6\.000 mm leaves a flange wall"),
    (dict(knuckle_width_m=12e-3), r"knuckle_width_m = 12\.000 mm leaves outer knuckles"),
    (dict(n_elements=0), r"n_elements = 0 is outside the valid range \[1, 40\]"),
    (dict(n_elements=2.5), r"n_elements must be an integer"),
    (dict(pin_diameter_m=-1e-3), r"pin_diameter_m = -0\.001 m must be > 0"),
    (dict(fold_relief_rad=2.0), r"fold_relief_rad = 2 rad is outside the valid range"),
    (dict(mount_hole_diameter_m=8e-3), r"mount_hole_diameter_m = 8\.000 mm leaves walls"),
])
def test_bad_geometry(kwargs, match):
    with pytest.raises(InputError, match=match):
        ChainGeometry(**kwargs)


def test_element_shorter_than_pin_boss():
    small = PAPER.scaled(0.2)  # 55 mm of chain
    with pytest.raises(InputError, match=r"n_elements = 10: element 2 is shorter than its pin bosses"):
        build_chain(small, ChainGeometry(n_elements=10))
    build_chain(small, ChainGeometry(n_elements=5))  # 11 mm elements fit


def test_fold_and_other_errors(tmp_path):
    with pytest.raises(InputError, match=r"n_elements = 2: joint 1 locks at 71\.\d+ deg but folds freely by only 60"):
        build_chain(PAPER, ChainGeometry(n_elements=2))
    with pytest.raises(InputError, match=r"fmt = 'obj' must be 'stl' or '3mf'"):
        export_chain(PAPER, tmp_path, GEO, fmt="obj")
    with pytest.raises(InputError, match="profile must be a ChainProfile"):
        build_chain(PAPER.to_dict(), GEO)
    with pytest.raises(InputError, match="exceeds the profile's smallest radius of curvature"):
        build_chain(PAPER.scaled(0.1), ChainGeometry(n_elements=1))


def test_report_without_wall_check(tmp_path):
    rep = export_chain(PAPER, tmp_path / "nw", GEO, check_walls=False)
    assert rep.min_wall_ok is None and rep.min_wall_mm == {}
    assert "not measured" in rep.summary()


def test_forced_reexport_with_fewer_elements_removes_stale_files(tmp_path):
    out = tmp_path / "re"
    export_chain(PAPER, out, ChainGeometry(n_elements=5), check_walls=False)
    export_chain(PAPER, out, ChainGeometry(n_elements=4), check_walls=False, force=True)
    assert sorted(p.name for p in out.glob("element_*.stl")) == [f"element_{i}.stl" for i in range(1, 5)]
