"""The printability checks against solids whose answer is known by hand: overhang, bridges, print pose, profile."""

from __future__ import annotations

import math

import numpy as np
import pytest
from manifold3d import CrossSection, Manifold

from exodesign.checks import InputError, InputTypeError
from exodesign.fabrication import PrintProfile, flat_faces, overhang, print_pose, to_trimesh, verify_bridges

PP = PrintProfile()


def test_a_cantilever_overhangs_by_its_area():
    """A 10 x 10 x 2 slab on a 10 x 4 x 5 post: 10 x 6 mm^2 hang in the air (less the 0.2 mm allowance)."""
    t = Manifold.cube((10.0, 4.0, 5.0)) + Manifold.cube((10.0, 10.0, 2.0)).translate((0.0, 0.0, 5.0))
    ov = overhang(t, PP)
    assert ov.area_mm2 == pytest.approx(10.0 * (6.0 - 0.2), rel=0.02)
    assert not ov.ok() and ov.worst_z_mm == pytest.approx(5.1, abs=0.11)


@pytest.mark.parametrize("deg, supported", [(40.0, True), (45.0, True), (55.0, False)])
def test_slopes_against_the_45_deg_limit(deg, supported):
    """A wall leaning ``deg`` from the vertical: within the limit it needs no support."""
    h = 10.0
    run = h * math.tan(math.radians(deg))
    sec = CrossSection([[(0.0, 0.0), (4.0, 0.0), (4.0 + run, h), (run, h)]])  # in x-z after the turn below
    solid = sec.extrude(10.0).transform(np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0]]))
    solid = solid.translate((0.0, 10.0, 0.0))
    ov = overhang(solid, PP)
    if supported:
        assert ov.area_mm2 < 1e-6
    else:  # each 0.2 mm layer reaches 0.2 tan(55) = 0.286 mm past the last: 0.086 mm x 10 mm per layer
        assert ov.area_mm2 == pytest.approx((run - h * 1.0) * 10.0, rel=0.05)


@pytest.mark.parametrize("width, bridged", [(3.0, True), (9.0, True), (12.0, False)])
def test_a_slot_roof_is_a_bridge_up_to_the_limit(width, bridged):
    """A block with a through slot ``width`` wide: its roof is a bridge (both sides rest) if width <= 10 mm."""
    block = Manifold.cube((width + 10.0, 10.0, 8.0)) - Manifold.cube((width, 12.0, 3.0)).translate((5.0, -1.0, 2.0))
    ov = overhang(block, PP)
    roof = (width - 2 * 0.2) * 10.0
    if bridged:
        assert ov.area_mm2 < 1e-6 and ov.bridge_mm2 == pytest.approx(roof, rel=0.03)
    else:
        assert ov.area_mm2 == pytest.approx(roof, rel=0.03) and ov.bridge_mm2 == 0.0


@pytest.mark.parametrize("width", [3.0, 9.0])
def test_verify_bridges_spans_a_slot_roof(width):
    """The slot roof above: every point lies on a strand across the slot, ``width`` long (+ the sampling step)."""
    block = Manifold.cube((width + 10.0, 10.0, 8.0)) - Manifold.cube((width, 12.0, 3.0)).translate((5.0, -1.0, 2.0))
    ov = overhang(block, PP)
    (b,) = verify_bridges(block, ov, PP)
    assert b["spanned"] == 1.0
    assert width - 0.4 <= b["longest_mm"] <= width + 0.15


@pytest.mark.parametrize("kw, exc, match", [
    (dict(n_points=0), InputError, r"n_points = 0 is outside the valid range \[1, 100000\]"),
    (dict(n_points=4.9), InputTypeError, r"n_points must be an integer"),
    (dict(n_dirs=True), InputTypeError, r"n_dirs must be an integer"),
    (dict(n_dirs=0), InputError, r"n_dirs = 0 is outside the valid range"),
])
def test_verify_bridges_refuses_bad_sampling(kw, exc, match):
    """No silent zero division or empty direction set: the sampling counts are integers >= 1."""
    block = Manifold.cube((13.0, 10.0, 8.0)) - Manifold.cube((3.0, 12.0, 3.0)).translate((5.0, -1.0, 2.0))
    with pytest.raises(exc, match=match):
        verify_bridges(block, overhang(block, PP), PP, **kw)


def test_overhang_phase_moves_the_slices_not_the_answer_of_a_clean_part():
    """A part with no face on a slicing plane gives the same figures at any slicing phase; a bad phase is refused."""
    block = Manifold.cube((16.0, 10.0, 8.05)) - Manifold.cube((6.0, 12.0, 3.0)).translate((5.0, -1.0, 2.05))
    ref = overhang(block, PP)
    for ph in (0.2, 0.8):
        ov = overhang(block, PP, phase=ph)
        assert ov.area_mm2 == pytest.approx(ref.area_mm2, abs=1e-6)
        assert ov.bridge_mm2 == pytest.approx(ref.bridge_mm2, rel=1e-6)
    for bad in (0.0, 1.0, True, "0.5"):
        with pytest.raises(InputError, match=r"phase = .* must be a number in \(0, 1\)"):
            overhang(block, PP, phase=bad)


def _ring_on_a_sector():
    """An annulus (r 1.2-2.7 mm, 2 mm high) standing on a post under one quarter of it: a cantilevered C."""
    ring = (Manifold.cylinder(2.0, 2.7, 2.7, 96) - Manifold.cylinder(4.0, 1.2, 1.2, 96).translate((0, 0, -1.0)))
    post = (Manifold.cube((6.0, 6.0, 3.0)).translate((0.0, 0.0, 0.0))
            - Manifold.cylinder(8.0, 1.2, 1.2, 96).translate((0, 0, -1.0)))  # the quadrant x, y >= 0
    return (post + ring.translate((0.0, 0.0, 3.0))).translate((3.0, 3.0, 0.0))


def test_verify_bridges_rejects_a_cantilevered_ring_the_edge_rule_accepts():
    """The quarter post carries the ring along two separate edges (its two straight sides) and every point of the ring is
    within half a bridge of it, so :func:`overhang`'s rule calls the three free quarters a bridge; no straight strand
    inside the ring reaches the post at both ends through them (the pin hole is in the way), so it is a cantilever."""
    solid = _ring_on_a_sector()
    ov = overhang(solid, PP)
    free = 0.75 * math.pi * (2.7 ** 2 - 1.2 ** 2)  # three quarters of the annulus [mm^2]
    assert ov.bridge_mm2 == pytest.approx(free, rel=0.1) and ov.area_mm2 < 0.05 * free
    (b,) = verify_bridges(solid, ov, PP)
    assert b["spanned"] <= 0.2, b


def test_print_pose_lays_the_face_down_and_centres():
    box = Manifold.cube((30.0, 10.0, 5.0)).translate((7.0, -3.0, 11.0))
    for down, height in (((0, 0, -1), 5.0), ((1, 0, 0), 30.0), ((0, -1, 0), 10.0)):
        s, m = print_pose(box, down)
        lo, hi = np.asarray(s.bounding_box()[:3]), np.asarray(s.bounding_box()[3:])
        assert lo[2] == pytest.approx(0.0, abs=1e-9) and hi[2] == pytest.approx(height)
        assert 0.5 * (lo[:2] + hi[:2]) == pytest.approx([0.0, 0.0], abs=1e-9)
        assert s.volume() == pytest.approx(1500.0)
        assert np.linalg.det(m[:, :3]) == pytest.approx(1.0)


def test_flat_faces_of_an_l_bracket():
    """An L bracket: the faces it can rest on, with their areas; the inner corner faces are not support planes."""
    L = Manifold.cube((40.0, 10.0, 3.0)) + Manifold.cube((3.0, 10.0, 20.0))
    faces = flat_faces(to_trimesh(L))
    areas = {tuple(np.round(n).astype(int)): a for n, a in faces}
    assert areas[(0, 0, -1)] == pytest.approx(400.0)
    assert areas[(-1, 0, 0)] == pytest.approx(200.0)
    assert areas[(1, 0, 0)] == pytest.approx(30.0)     # the short leg's end
    assert (0, 0, 1) not in areas or areas[(0, 0, 1)] == pytest.approx(30.0)  # only the tall leg's top


@pytest.mark.parametrize("field, value, match", [
    ("clearance_m", 2e-3, r"print_profile\.clearance_m = 0\.002 m is outside the valid range"),
    ("max_overhang_rad", 1.5, r"print_profile\.max_overhang_rad = 1\.5 rad is outside the valid range"),
    ("layer_height_m", 0.4e-3, r"layer_height_m = 0\.0004 m exceeds 0\.8 x nozzle_m"),
    ("flow_mm3_s", float("nan"), r"flow_mm3_s"),
    ("press_fit_m", 0.5e-3, r"print_profile\.press_fit_m = 0\.0005 m is outside the valid range"),
    ("safety_factor", 0.5, r"print_profile\.safety_factor = 0\.5 - is outside the valid range"),
])
def test_print_profile_refuses(field, value, match):
    with pytest.raises(InputError, match=match):
        PrintProfile(**{field: value})


@pytest.mark.parametrize("field, value", [("tensile_xy_pa", "50e6"), ("safety_factor", True), ("press_fit_m", None)])
def test_print_profile_refuses_non_numbers(field, value):
    from exodesign.checks import InputTypeError

    with pytest.raises(InputTypeError, match=rf"print_profile\.{field} must be a real number"):
        PrintProfile(**{field: value})


def test_print_profile_materials():
    """PETG from the table; a printed pin's shear allowable is the cross-layer tensile strength / sqrt(3)."""
    from exodesign.fabrication.print_profile import MATERIAL_ALLOWABLES

    petg = PrintProfile(**MATERIAL_ALLOWABLES["PETG"])
    assert petg.tensile_xy_pa == 44e6 and petg.pin_shear_allowable_pa == pytest.approx(25e6 / 3 ** 0.5)
    assert PP.replace(pin_shear_pa=300e6).pin_shear_allowable_pa == 300e6


def test_print_profile_derived():
    assert PP.overhang_step_mm == pytest.approx(0.2)
    assert PP.print_time_s(800.0) == pytest.approx(100.0)
    assert PP.replace(clearance_m=0.4e-3).clearance_m == 0.4e-3


@pytest.mark.parametrize("g", [-0.5, 0.0, 0.29, 0.30, 0.31, 0.69, 0.71, 3.0])
def test_the_kits_bounded_gap_search_is_exact_below_it_and_a_pass_above(g):
    """check_kit's clearances search ``min_gap`` only to twice the clearance + 0.1 mm (0.7 mm): two boxes ``g`` apart
    (first principles) read ``g`` below that, 0 when they touch or overlap, and the search distance (>= the requirement,
    flagged not exact) beyond it. A clearance just below the requirement is never read as a pass."""
    from exodesign.fabrication.kit import _gap_search_mm
    from exodesign.fabrication.printability import gap

    req = PP.clearance_m * 1e3
    search = _gap_search_mm(req)
    assert search == pytest.approx(0.7)
    a = Manifold.cube((10.0, 10.0, 10.0))
    b = Manifold.cube((10.0, 10.0, 10.0)).translate((10.0 + g, 3.0, -2.0))
    got = gap(a, b, search)
    if g <= 0.0:
        assert got == 0.0
    elif g < search:
        assert got == pytest.approx(g, abs=1e-9)
    else:
        assert got == pytest.approx(search, abs=1e-9)
    assert (got >= req - 1e-3) == (g >= req - 1e-3)  # check_kit's pass rule gives the true verdict
    inner = Manifold.cube((2.0, 2.0, 2.0)).translate((4.0, 4.0, 4.0))  # wholly inside: no surfaces within the search
    assert gap(a, inner, search) == 0.0


@pytest.mark.parametrize("radial", [0.14, 0.15, 0.16])
def test_the_bounded_gap_search_measures_a_pin_in_its_hole(radial):
    """A 48-gon pin of radius 1 mm in a 48-gon hole of ``1 + radial`` mm, vertices aligned (first principles): each
    vertex lies ``radial cos(pi / 48)`` from the other polygon's two nearest edges, searched to 0.7 mm."""
    from exodesign.fabrication.kit import _gap_search_mm
    from exodesign.fabrication.printability import gap

    n, r_h = 48, 1.0 + radial
    block = Manifold.cube((8.0, 8.0, 6.0)).translate((-4.0, -4.0, 0.0)) - Manifold.cylinder(10.0, r_h, r_h, n).translate(
        (0.0, 0.0, -2.0))
    pin = Manifold.cylinder(6.0, 1.0, 1.0, n)
    want = radial * math.cos(math.pi / n)
    assert gap(pin, block, _gap_search_mm(PP.clearance_m * 1e3)) == pytest.approx(want, abs=1e-6)


# ---------------------------------------------------------------------------- the quick paths give the same figures
def _overhang_figures(ov):
    return (ov.area_mm2, ov.bridge_mm2, ov.surface_mm2, ov.worst_z_mm, [b[0] for b in ov.bridges],
            [b[1].area for b in ov.bridges])


def test_unchanged_layers_from_first_principles():
    """Which layers overhang() may leave out: none where a down-facing face is flatter than twice the limit's slope.
    A box (upright walls) and a pyramid standing on its base (up-facing faces) change nothing between their vertex
    heights; the same pyramid upside down (45 deg down-facing faces) changes by the whole allowance every layer."""
    from exodesign.fabrication.printability import _unchanged_layers

    zs = (np.arange(50) + 0.5) * 0.2
    box = Manifold.cube((10.0, 6.0, 10.0))
    assert _unchanged_layers(box, zs, 0.2)[1:].all() and not _unchanged_layers(box, zs, 0.2)[0]
    up = Manifold.cylinder(10.0, 10.0, 0.0, 4)  # 45 deg sides, apex up
    assert _unchanged_layers(up, zs, 0.2)[1:].all()
    down = up.mirror((0.0, 0.0, 1.0)).translate((0.0, 0.0, 10.0))  # apex down: every layer overhangs by 45 deg
    assert not _unchanged_layers(down, zs, 0.2).any()
    # an overhang at 20 deg from the vertical (0.073 mm per 0.2 mm layer, within half the allowance), 1 mm deep (the
    # face's diagonal runs 0.38 mm sideways per mm of height): left out; 5 mm deep, the diagonal (0.62 mm per mm) is
    # over the bound, which counts every edge of a down-facing triangle: looked at
    for depth, skip in ((1.0, True), (5.0, False)):
        lean = CrossSection([[(0.0, 0.0), (4.0, 0.0), (4.0 + 10 * math.tan(math.radians(20)), 10.0), (0.0, 10.0)]])
        lean = lean.extrude(depth).transform(np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0]]))
        assert _unchanged_layers(lean.translate((0.0, depth, 0.0)), zs, 0.2)[1:].all() == skip, depth
    assert _unchanged_layers(box, zs[:1], 0.2).tolist() == [False]


@pytest.mark.parametrize("phase", [0.5, 0.4])
def test_overhang_skipping_layers_changes_nothing_on_the_kit(paper_chain_kit, phase):
    """overhang() leaves out the 2D booleans of layers that cannot reach past the one below; on every part of the
    paper's kit (print pose) every figure is the same as with every layer looked at, and layers were left out."""
    from exodesign.fabrication.printability import _unchanged_layers

    kit, skipped = paper_chain_kit, 0
    for name, (solid, _) in kit.parts.items():
        if name.startswith("pin_") and name != "pin_1":
            continue
        posed, _ = print_pose(solid, kit.down[name])
        quick = overhang(posed, kit.print_profile, phase=phase)
        full = overhang(posed, kit.print_profile, phase=phase, skip_unchanged=False)
        assert _overhang_figures(quick) == _overhang_figures(full), name
        zmax = posed.bounding_box()[5]
        dz = max(kit.print_profile.layer_height_m * 1e3, zmax / 300)
        skipped += int(_unchanged_layers(posed, (np.arange(math.ceil(zmax / dz)) + phase) * dz,
                                         kit.print_profile.overhang_step_mm * dz / 0.2).sum())
    assert skipped > 300


def _wall_one_pass(solid, min_area, reach=100.0, min_width=5e-3):
    """wall_thickness's figure with every ray cast at full reach in one pass (the scheme before the near pass)."""
    m = solid.to_mesh()
    v = np.asarray(m.vert_properties)[:, :3].astype(float)
    tri = v[np.asarray(m.tri_verts, dtype=np.int64)]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a2 = np.linalg.norm(nrm, axis=1)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    keep = a2 > min_width * np.maximum(longest, 1e-12)
    th, ar = [], []
    for c, nv, a in zip(tri[keep].mean(axis=1), nrm[keep] / a2[keep, None], 0.5 * a2[keep]):
        o = c - 1e-4 * nv
        hits = solid.ray_cast(tuple(o), tuple(o - reach * nv))
        if hits:
            th.append(hits[0].distance * reach + 1e-4)
            ar.append(a)
    th, ar = np.asarray(th), np.asarray(ar)
    if min_area <= 0.0:
        return float(th.min())
    o = np.argsort(th)
    return float(th[o][min(int(np.searchsorted(np.cumsum(ar[o]), min_area)), len(o) - 1)])


@pytest.mark.parametrize("name", ["element_2_zpos", "calf_mount", "thigh_mount"])
def test_wall_thickness_near_pass_gives_the_one_pass_figure(paper_chain_kit, name):
    """wall_thickness casts short rays first and only the near walls again at full reach: the same float as one pass
    of full-length rays from every face, with and without the wedge allowance."""
    from exodesign.fabrication.printability import wall_thickness
    posed, _ = print_pose(paper_chain_kit.parts[name][0], paper_chain_kit.down[name])
    for min_area in (0.0, 1.0):
        assert wall_thickness(posed, min_area=min_area) == _wall_one_pass(posed, min_area)


def test_wall_thickness_of_walls_beyond_the_near_pass():
    """No wall within the first pass's 3 mm (a 10 x 8 x 6 mm block): every ray is cast at full reach, the thinnest
    wall is the 6 mm height; with 60 mm^2 asked for, the 6 mm faces (2 x 80 mm^2) still cover it."""
    from exodesign.fabrication.printability import wall_thickness
    block = Manifold.cube((10.0, 8.0, 6.0))
    assert wall_thickness(block) == pytest.approx(6.0, abs=1e-6)
    assert wall_thickness(block, min_area=60.0) == pytest.approx(6.0, abs=1e-6)
    assert wall_thickness(block, min_area=170.0) == pytest.approx(8.0, abs=1e-6)  # past the 6 mm faces' 160 mm^2
    assert wall_thickness(block, reach=2.0) == math.inf  # nothing within reach


def _adversarial_solids():
    """Solids built to catch a layer left out wrongly (print pose, mm): a near-flat down-facing slab (2 deg from the
    bed: its underside crosses many layers with no vertex between them), ledges at 40-50 deg from the vertical
    (about the skip bound), a 0.05 mm fin that lies between two slices, and a seeded random union of tilted boxes."""
    base = Manifold.cube((20.0, 20.0, 1.0))
    slab = Manifold.cube((16.0, 8.0, 0.6)).rotate((2.0, 0.0, 0.0)).translate((2.0, 4.0, 3.0))
    post = Manifold.cube((2.0, 2.0, 4.0)).translate((2.0, 4.0, 0.0))
    yield "near-flat slab", base + post + slab
    for deg in (40.0, 45.0, 50.0):
        lean = CrossSection([[(0.0, 0.0), (3.0, 0.0), (3.0 + 6.0 * math.tan(math.radians(deg)), 6.0), (0.0, 6.0)]])
        yield f"ledge {deg:g} deg", lean.extrude(5.0).transform(np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 5.0],
                                                                         [0, 1.0, 0, 0]]))
    fin = Manifold.cube((10.0, 6.0, 0.05)).translate((5.0, 2.0, 1.31))  # between the slices at 1.3 and 1.5 mm
    yield "floating fin", base + Manifold.cube((2.0, 2.0, 2.0)).translate((1.0, 1.0, 0.0)) + fin
    rng = np.random.default_rng(7)
    s = base
    for _ in range(4):
        box = Manifold.cube(tuple(rng.uniform(1.0, 8.0, 3))).rotate(tuple(rng.uniform(-60.0, 60.0, 3)))
        s = s + box.translate(tuple(rng.uniform((0.0, 0.0, 0.5), (15.0, 15.0, 6.0))))
    yield "random boxes", s


def test_overhang_skipping_layers_changes_nothing_on_adversarial_solids():
    """The same figures with and without the left-out layers, at two phases, on solids made to break the rule (most
    with a real overhang, and layers left out: a test of nothing would pass anyway); wall_thickness's two passes
    against one pass of full rays."""
    from exodesign.fabrication.printability import _unchanged_layers, wall_thickness

    skipped = 0
    for name, solid in _adversarial_solids():
        for phase in (0.5, 0.37):
            full = overhang(solid, PP, phase=phase, skip_unchanged=False)
            assert _overhang_figures(overhang(solid, PP, phase=phase)) == _overhang_figures(full), (name, phase)
            # the slab, the ledge past 45 deg and the boxes overhang; no slice meets the fin (thinner than a layer)
            overhangs = name in ("near-flat slab", "ledge 50 deg", "random boxes")
            assert (full.area_mm2 + full.bridge_mm2 > 1.0) == overhangs, (name, phase)
            zs = (np.arange(math.ceil(solid.bounding_box()[5] / 0.2)) + phase) * 0.2
            skipped += int(_unchanged_layers(solid, zs, PP.overhang_step_mm).sum())
        for min_area in (0.0, 1.0):
            assert wall_thickness(solid, min_area=min_area) == _wall_one_pass(solid, min_area), name
    assert skipped > 40  # layers were left out: the rule was put to the test
