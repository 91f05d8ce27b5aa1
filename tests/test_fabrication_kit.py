"""The kit of the reference design: files, patterns, plate, print pose, mounting holes, clearances, lock, BOM, CLI."""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
from shapely.geometry import Point, Polygon

from exodesign.checks import InputError
from exodesign.cli import main
from exodesign.fabrication import KIT_FILE_PATTERNS, ChainGeometry, export_kit, gap, kit_file_names
from exodesign.routing import path_length

ELEMENTS = [f"element_{i}_{h}" for i in range(1, 6) for h in ("zpos", "zneg")]  # every element prints as two halves
PARTS = (ELEMENTS + [f"pin_{k}" for k in range(1, 9)]
         + ["calf_mount", "thigh_mount", "end_cap"])


def load(path):
    return trimesh.load(str(path), force="mesh")


def shapely_section(solid, z):
    """Even-odd union of a manifold3d slice as shapely (independent of the library's helper)."""
    out = Polygon()
    for p in solid.slice(float(z)).to_polygons():
        out = out.symmetric_difference(Polygon(p))
    return out


# ---------------------------------------------------------------------------- files and patterns
def test_written_files_are_exactly_the_patterns(paper_kit):
    _, rep, _, out = paper_kit
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted(kit_file_names(5, "stl")) == sorted(rep.files)
    assert all(any(rx.fullmatch(nm) for rx in KIT_FILE_PATTERNS) for nm in written)
    for rx in KIT_FILE_PATTERNS:  # every pattern is used by some kit (stl or 3mf parts), or is a whole element of
        # the kits before the halves (element_3.stl: still this tool's file, --force removes it)
        assert (any(rx.fullmatch(nm) for nm in kit_file_names(5, "stl") + kit_file_names(5, "3mf"))
                or rx.fullmatch("element_3.stl") and not rx.fullmatch("element_3_zpos.stl"))
    for user in ("element_notes.stl", "element_1.stl.bak", "my_plate.3mf", "element_.stl", "pin_a.stl",
                 "report.csv", "Element_1.stl", "calf_mount.step", "notes/element_1.stl", "element_1_zmid.stl",
                 "element_1_zpos.stl.bak", "element_zpos.stl"):
        assert not any(rx.fullmatch(user) for rx in KIT_FILE_PATTERNS), user


def test_export_refuses_an_existing_file_before_any_work(tmp_path, reference_design):
    (tmp_path / "element_notes.stl").write_bytes(b"mine")
    (tmp_path / "element_3_zneg.stl").write_bytes(b"old")
    with pytest.raises(InputError, match=r"element_3_zneg\.stl exists; the kit never overwrites a file"):
        export_kit(reference_design, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["element_3_zneg.stl", "element_notes.stl"]
    assert (tmp_path / "element_3_zneg.stl").read_bytes() == b"old"


@pytest.mark.parametrize("kwargs, match", [
    (dict(fmt="obj"), r"fmt = 'obj' must be 'stl' or '3mf'"),
    (dict(bed_mm=(220.0,)), r"bed_mm = \(220\.0,\) must be two numbers"),
    (dict(bed_mm=(20.0, 220.0)), r"bed_mm\[0\] = 20 mm is outside the valid range \[50, 2000\] mm"),
    (dict(geometry=ChainGeometry(n_elements=2)), r"n_elements = 2 is outside the valid range \[3, 40\]"),
    (dict(figures={"pretty": None}), r"figures has unknown keys \['pretty'\]"),
])
def test_export_bad_input(tmp_path, reference_design, kwargs, match):
    with pytest.raises(InputError, match=match):
        export_kit(reference_design, tmp_path / "x", **kwargs)


def test_plate_3mf_reloads_with_every_part(paper_kit):
    _, rep, _, out = paper_kit
    raw = (out / "plate.3mf").read_bytes()
    assert b'unit="millimeter"' in zipfile.ZipFile(io.BytesIO(raw)).read("3D/3dmodel.model")
    scene = trimesh.load(str(out / "plate.3mf"))
    assert sorted(scene.geometry) == sorted(PARTS)
    bed = rep.plate["bed_mm"]
    assert rep.plate["fits"] and sorted(rep.plate["placed"]) == sorted(PARTS)
    for nm in PARTS:
        m = scene.geometry[nm]
        assert m.volume == pytest.approx(load(out / f"{nm}.stl").volume, rel=1e-4)
    boxes = [scene.geometry[nm].bounds for nm in PARTS]
    for lo, hi in boxes:  # on the bed, on z = 0
        assert lo[0] >= 0 and lo[1] >= 0 and hi[0] <= bed[0] and hi[1] <= bed[1] and abs(lo[2]) < 1e-4
    for a in range(len(boxes)):  # no two footprints overlap
        for b in range(a + 1, len(boxes)):
            (la, ha), (lb, hb) = boxes[a], boxes[b]
            assert ha[0] <= lb[0] or hb[0] <= la[0] or ha[1] <= lb[1] or hb[1] <= la[1]


def test_plate_3mf_by_its_xml(paper_kit):
    """Independent of trimesh's reader: the 3MF core XML (what a slicer reads) has one mesh object per part, each
    placed by a build item, every vertex on the bed (0 <= x, y <= bed, z >= 0), and the right triangle counts."""
    import xml.etree.ElementTree as ET

    _, rep, _, out = paper_kit
    z = zipfile.ZipFile(out / "plate.3mf")
    assert {"3D/3dmodel.model", "_rels/.rels", "[Content_Types].xml"} <= set(z.namelist())
    assert b"/3D/3dmodel.model" in z.read("_rels/.rels")
    ns = {"c": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
    root = ET.fromstring(z.read("3D/3dmodel.model"))
    assert root.get("unit") == "millimeter"
    objs = {o.get("id"): o for o in root.iterfind("c:resources/c:object", ns)}
    items = [i.get("objectid") for i in root.iterfind("c:build/c:item", ns)]
    assert sorted(items) == sorted(objs) and len(objs) == len(PARTS)
    bed = rep.plate["bed_mm"]
    for o in objs.values():
        v = np.array([[float(e.get(k)) for k in "xyz"] for e in o.iterfind("c:mesh/c:vertices/c:vertex", ns)])
        t = o.findall("c:mesh/c:triangles/c:triangle", ns)
        ref = load(out / f"{o.get('name')}.stl")
        assert len(t) == len(ref.faces)
        assert v[:, 0].min() >= 0 and v[:, 1].min() >= 0 and v[:, 0].max() <= bed[0] and v[:, 1].max() <= bed[1]
        assert v[:, 2].min() == pytest.approx(0.0, abs=1e-4)


def test_plate_says_when_it_does_not_fit(reference_design, tmp_path):
    from exodesign.fabrication import build_kit, check_kit

    rep, meshes, layout = check_kit(build_kit(reference_design), bed_mm=(60.0, 60.0), sweep=False)
    too_big = {n for n, m in meshes.items() if n != "chain_assembly_locked"
               and max(m.bounds[1][:2] - m.bounds[0][:2]) > 60.0 - 10.0}  # 5 mm margins
    assert too_big and not rep.plate["fits"] and too_big <= set(rep.plate["unplaced"])
    assert set(rep.plate["placed"]) | set(rep.plate["unplaced"]) == set(meshes) - {"chain_assembly_locked"}
    assert "does NOT fit" in rep.summary()


# ---------------------------------------------------------------------------- print pose
@pytest.mark.parametrize("name", PARTS)
def test_part_watertight_on_bed_largest_face_down(paper_kit, name):
    out = paper_kit[3]
    m = load(out / f"{name}.stl")
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert m.bounds[0][2] == pytest.approx(0.0, abs=1e-4)
    # trimesh's facets (coplanar neighbours) that are support planes: none larger than the face on the bed
    v = m.vertices
    support = [a for nrm, a, f in zip(m.facets_normal, m.facets_area, m.facets)
               if np.max(v @ nrm) <= np.dot(m.triangles_center[f[0]], nrm) + 1e-3]
    bottom = m.area_faces[(m.face_normals[:, 2] < -1 + 1e-6) & (np.abs(m.triangles_center[:, 2]) < 1e-3)].sum()
    if name.startswith(("element_2_", "element_4_")):
        # the inner links' halves lie on their split face (the groove mid-plane, the core's section and the hubs, 70 %
        # of their outer face): on the outer face the middle rings would hang past the element's ends (chain docs)
        assert 0.6 * max(support) <= bottom < 0.99 * max(support)
        return
    assert bottom >= 0.99 * max(support + [0.0])


# ---------------------------------------------------------------------------- overhang
FITS = Path(__file__).resolve().parent / "data" / "fits"
FIT_DESIGNS = ("exo-162cm-M", "exo-200cm-M")  # `exodesign fit --height 1.62` and `--height 2.00` (tests/data/fits)


@pytest.fixture(scope="module")
def fit_kit_reports():
    """The kits of a 1.62 m and a 2.00 m fit, built and checked once (no sweep): name -> KitReport."""
    from exodesign.design import load_design
    from exodesign.fabrication import build_kit, check_kit

    return {nm: check_kit(build_kit(load_design(FITS / f"{nm}.json")), sweep=False)[0] for nm in FIT_DESIGNS}


@pytest.mark.parametrize("name", PARTS)
def test_overhang_rule_per_part(paper_kit, name):
    p = paper_kit[1].parts[name]
    assert p["overhang_fraction"] <= 0.01, f"{name}: {p['overhang_mm2']:.1f} mm^2 ({100 * p['overhang_fraction']:.2f} %)"


@pytest.mark.parametrize("design", FIT_DESIGNS)
def test_overhang_rule_per_part_of_the_fits(fit_kit_reports, design):
    rep = fit_kit_reports[design]
    assert set(rep.parts) == set(PARTS)
    bad = {n: round(100 * p["overhang_fraction"], 2) for n, p in rep.parts.items() if p["overhang_fraction"] > 0.01}
    assert not bad, f"{design}: overhang [%] {bad}"


_SPAN_PARTS = [n for n in PARTS if n == "pin_1" or not n.startswith("pin_")]  # every pin is the same solid


@pytest.fixture(scope="module")
def spanned_checks(paper_chain_kit):
    """name -> (Overhang, verify_bridges list, unsupported fraction with the unspanned bridge area added)."""
    from exodesign.fabrication.printability import overhang, print_pose, verify_bridges

    kit, out = paper_chain_kit, {}
    for name in _SPAN_PARTS:
        posed, _ = print_pose(kit.parts[name][0], kit.down[name])
        ov = overhang(posed, kit.print_profile)
        checked = verify_bridges(posed, ov, kit.print_profile)
        unspanned = sum((1.0 - b["spanned"]) * b["area_mm2"] for b in checked)
        out[name] = (ov, checked, (ov.area_mm2 + unspanned) / ov.surface_mm2)
    return out


@pytest.mark.parametrize("name", _SPAN_PARTS)
def test_overhang_rule_with_the_bridges_spanned_by_strands(spanned_checks, name):
    """The 1 % rule again, with every piece `overhang` calls a bridge checked by straight strands <= max_bridge whose
    two ends rest on the part (rays down the mesh, :func:`verify_bridges`): what no strand spans counts as unsupported."""
    ov, checked, fraction = spanned_checks[name]
    assert fraction <= 0.01, f"{name}: {100 * fraction:.2f} % ({checked})"


@pytest.mark.parametrize("name", _SPAN_PARTS)
def test_every_counted_bridge_is_spanned_by_strands(spanned_checks, paper_chain_kit, name):
    """Each piece of more than 1 mm^2 that `overhang` counts as a bridge (the mounts' strap-slot roofs) is spanned at
    >= 90 % of its sampled points by strands no longer than max_bridge. (Before the elements printed in halves, the +z
    middle knuckle ring of elements 2-5, 13 mm^2, counted as a bridge and was a cantilever, 0 % spanned.)"""
    _, checked, _ = spanned_checks[name]
    assert all(b["spanned"] >= 0.9 for b in checked if b["area_mm2"] > 1.0), checked
    assert all(b["longest_mm"] <= paper_chain_kit.print_profile.max_bridge_m * 1e3 for b in checked)


@pytest.mark.parametrize("name", ELEMENTS)
def test_overhang_rule_per_element_at_another_slicing_phase(paper_chain_kit, name):
    """The 1 % rule with every slice 0.4 of a layer up instead of mid-layer: a printer's layer planes fall anywhere
    on the part's faces, so a pass that holds at one phase only is not a pass."""
    from exodesign.fabrication.printability import overhang, print_pose

    kit = paper_chain_kit
    posed, _ = print_pose(kit.parts[name][0], kit.down[name])
    ov = overhang(posed, kit.print_profile, phase=0.4)
    assert ov.fraction <= 0.01, f"{name}: {ov.area_mm2:.1f} mm^2 ({100 * ov.fraction:.2f} %) at phase 0.4"


@pytest.mark.parametrize("name", PARTS)
def test_min_wall_per_part(paper_kit, name):
    p = paper_kit[1].parts[name]
    assert p["min_wall_mm"] >= 1.2 - 1e-3, f"{name}: {p['min_wall_mm']:.2f} mm"


def test_inner_link_hub_and_the_outer_links_through_socket(paper_chain_kit):
    """The links alternate (odd elements outer, even inner). At every joint, in the groove slab (|z| < w/2) and the
    axial gap beside it, the inner link's hub reaches past the joint line below the groove bottom, up to the groove
    bottom of the outer link (eq. 1 there: in just below it, out just above it), and the outer link keeps the socket
    clear around the pin, so that its socket runs through its core from one outer knuckle to the other."""
    chain = paper_chain_kit.chain
    geo = chain.geometry
    w2, c = 0.5 * geo.groove_width_m * 1e3, geo.joint_clearance_m * 1e3
    rho, r_socket = geo.boss_radius_m * 1e3, (geo.boss_radius_m + geo.joint_clearance_m) * 1e3
    assert [chain.press_element(j) for j in range(1, 5)] == [0, 2, 2, 4]
    assert [chain.running_element(j) for j in range(1, 5)] == [1, 1, 3, 3]
    for j in range(1, geo.n_elements):
        q, t, n = chain.pins[j - 1], chain.tangents[j], chain.normals[j]
        press, run = chain.press_element(j), chain.running_element(j)
        into_press = t if press == j else -t  # the outer link's side of the joint line
        for zz in (0.6, -0.6, w2 + 0.5 * c, -(w2 + 0.5 * c)):
            hub = shapely_section(chain.elements[run], zz)
            outer = shapely_section(chain.elements[press], zz)
            assert hub.contains(Point(*(q + 1.5 * into_press - 1.0 * n)))       # the hub, past the joint line
            assert outer.distance(Point(*q)) >= r_socket - 1e-2                   # the socket, through the core
            if abs(zz) < w2:  # the hub's top is the groove bottom
                on = q + 0.5 * rho * into_press
                assert hub.contains(Point(*(on - 0.05 * n))) and not hub.contains(Point(*(on + 0.05 * n)))


def test_groove_ceiling_is_45_deg(paper_chain_kit):
    """Above the groove (z > w/2) an inner link's flanges start at u = |z| - w/2: a 45 deg ceiling, not a ledge (it
    prints on its split face); an outer link's groove walls are upright (it prints on its outer faces: the groove
    opens upwards)."""
    chain = paper_chain_kit.chain
    geo = chain.geometry
    w2 = 0.5 * geo.groove_width_m * 1e3
    _check_ceiling(chain, w2, 1, (1.0, 2.0, 3.0, -1.0, -2.0, -3.0))  # element 2, an inner link: both sides
    i = 2  # element 3, an outer link
    mid = 0.5 * (chain.joints[i] + chain.joints[i + 1])
    chord = chain.joints[i + 1] - chain.joints[i]
    n_out = np.array([chord[1], -chord[0]]) / np.linalg.norm(chord)
    base = shapely_section(chain.elements[i], 0.0)
    groove = max(u for u in np.arange(-2.0, 14.0, 0.01) if base.contains(Point(*(mid + u * n_out))))
    for z in (w2 + 1.0, w2 + 2.0, -(w2 + 2.0)):
        sec = shapely_section(chain.elements[i], z)
        top = max(u for u in np.arange(-2.0, 14.0, 0.01) if sec.contains(Point(*(mid + u * n_out))))
        assert top - groove == pytest.approx(geo.groove_depth_m * 1e3, abs=0.05)  # the full flange


def _check_ceiling(chain, w2, i, dzs):
    mid = 0.5 * (chain.joints[i] + chain.joints[i + 1])
    chord = chain.joints[i + 1] - chain.joints[i]
    n_out = np.array([chord[1], -chord[0]]) / np.linalg.norm(chord)
    # the groove bottom under mid-chord: sag of the arc below the chord is small; find it by a ray
    for dz in dzs:
        z = (w2 + abs(dz)) * np.sign(dz)
        sec = shapely_section(chain.elements[i], z)
        heights = [u for u in np.arange(-2.0, 14.0, 0.01) if sec.contains(Point(*(mid + u * n_out)))]
        top = max(heights)
        base = shapely_section(chain.elements[i], 0.0)
        groove = max(u for u in np.arange(-2.0, 14.0, 0.01) if base.contains(Point(*(mid + u * n_out))))
        assert top - groove == pytest.approx(abs(dz), abs=0.05)


# ---------------------------------------------------------------------------- mounting holes (ray test)
def _hits_z(solid, x, y, z0=-40.0, z1=40.0):
    return [h.position[2] for h in solid.ray_cast((x, y, z0), (x, y, z1))]


@pytest.mark.parametrize("which", ["calf", "cap"])
def test_bolt_holes_pass_through_material(paper_chain_kit, which):
    """Along each bolt axis: open; 0.6 mm outside the hole, solid through the element and both cheeks."""
    kit = paper_chain_kit
    chain, geo = kit.chain, kit.chain.geometry
    W2 = 0.5 * geo.block_width_m * 1e3
    c = kit.print_profile.clearance_m * 1e3
    zc = W2 + c + kit.mounts.cheek_thickness_m * 1e3
    el, holes, mount = ((chain.elements[0], chain.mount_holes, kit.parts["calf_mount"][0]) if which == "calf" else
                        (chain.elements[-1], chain.cap_holes, kit.parts["end_cap"][0]))
    r = 0.5 * geo.mount_hole_diameter_m * 1e3
    assert len(holes) == 2 and np.linalg.norm(holes[0] - holes[1]) > 2 * r + geo.min_wall_m * 1e3
    for h in holes:
        assert _hits_z(el, *h) == [] and _hits_z(mount, *h) == []  # the axis is clear
        for a in np.radians(np.arange(0.0, 360.0, 45.0)):
            p = h + (r * math.sqrt(2.0) + 0.6) * np.array([math.cos(a), math.sin(a)])  # outside the teardrop
            assert _hits_z(el, *p) == pytest.approx([-W2, W2], abs=1e-3)   # through the whole element
            assert _hits_z(mount, *p) == pytest.approx([-zc, -W2 - c, W2 + c, zc], abs=1e-3)  # both cheeks


def test_element_1_holes_are_inside_the_core(paper_chain_kit):
    """The issue's finding: the old hole sat on the tendon side; now both axes are at mid-core."""
    chain = paper_chain_kit.chain
    core = chain.geometry.core_height_m * 1e3
    n = chain.normals[0]
    u = (chain.mount_holes - chain.joints[0]) @ n
    assert u == pytest.approx([-0.5 * core] * 2, abs=1e-9)


# ---------------------------------------------------------------------------- clearances on the meshes
def test_clearances_in_the_report(paper_kit):
    rep = paper_kit[1]
    assert rep.clearances_ok
    kinds = {c["what"].split(": ")[-1].split(" (")[0] for c in rep.clearances}
    assert {"pin in the running hole", "knuckles, boss and core"} <= kinds
    for c in rep.clearances:
        if "interference" in c["what"]:  # the press fit retaining the pins: an overlap of at least press_fit
            assert c["measured_mm"] >= 0.05 - 1e-3
        else:
            assert c["measured_mm"] >= 0.3 - 1e-3
    # every figure is a measurement, not check_kit's search distance (0.7 mm, see the printability tests)
    assert all(c["exact"] for c in rep.clearances)
    assert ">0." not in rep.summary()


@pytest.mark.parametrize("deg", [-5.0, -20.0, -40.0, -52.0])
def test_clearance_over_the_fold_range(paper_chain_kit, deg):
    """The running clearance holds over the whole free fold (not only at the report's -10 deg): every joint,
    unbent by ``deg``; near the lock (> -4 deg) and the fold stop (< -55 deg) the stop faces close in."""
    from exodesign.fabrication.kit import _rotate_about

    chain = paper_chain_kit.chain
    for j in range(1, chain.geometry.n_elements):
        ahead = _rotate_about(chain.elements[j], chain.pins[j - 1], deg)
        assert chain.elements[j - 1].min_gap(ahead, 1.0) >= 0.3 - 1e-3, j


def test_pin_and_knuckle_clearance_by_sections(paper_chain_kit):
    """Independent of min_gap: the running hole's section around the pin, and the axial knuckle gap by rays."""
    kit = paper_chain_kit
    chain, geo = kit.chain, kit.chain.geometry
    q = chain.pins[1]  # joint 2: element 2 (an inner link) turns on the pins, element 3 (outer) holds them
    k2 = 0.5 * geo.knuckle_width_m * 1e3
    run, press = chain.elements[chain.running_element(2)], chain.elements[chain.press_element(2)]
    assert (chain.running_element(2), chain.press_element(2)) == (1, 2)
    sec = shapely_section(run, 0.5 * (k2 + 0.5 * geo.groove_width_m * 1e3 + 0.3))  # in its middle knuckle boss
    radial = shapely.distance(Point(*q), sec) - 0.5 * geo.pin_diameter_m * 1e3  # the pin's vertices are nominal
    assert 2 * radial == pytest.approx(0.3, abs=2e-3)  # diametral: the hole's flats are at the nominal radius
    # between hole and boss rim, past the joint line on the outer link's side, below the axis: the inner link's middle
    # ring under the outer link's outer boss
    a = math.radians(20.0)
    p = q + 2.0 * (math.sin(a) * chain.tangents[2] - math.cos(a) * chain.normals[2])
    top_ring = max(z for z in _hits_z(run, *p) if z > 0)
    above = min(z for z in _hits_z(press, *p) if z > top_ring)
    assert above - top_ring == pytest.approx(0.3, abs=1e-3)


# ---------------------------------------------------------------------------- lock accuracy
def test_lock_error_by_brute_force(paper_kit):
    """Without shims (a chain built with lock_shim_m = 0): both lock faces e too fat (the element behind grown by 2 e
    in its z = 0 section) and the joint must unbend by the report's pre-shim angle before the element ahead is free of
    it (bisection on shapely sections)."""
    from exodesign.fabrication import build_chain

    rep = paper_kit[1]
    chain = build_chain(paper_kit[0].design.profile, paper_kit[0].chain.geometry.replace(lock_shim_m=0.0))
    e = rep.lock["print_error_mm"]
    j = 1
    q = chain.pins[j]
    fat = shapely_section(chain.elements[j], 0.0).buffer(2 * e, join_style=2)
    ahead = shapely_section(chain.elements[j + 1], 0.0)

    def overlap(deg):
        return fat.intersection(shapely.affinity.rotate(ahead, deg, origin=tuple(q))).area

    lo, hi = -10.0, 0.0  # open by 10 deg: free; locked: overlapping
    assert overlap(lo) < 1e-9 < overlap(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if overlap(mid) < 1e-9 else (lo, mid)
    from exodesign.fabrication.kit import _lock_levers

    assert -lo == pytest.approx(math.degrees(2 * e / _lock_levers(chain, e)[j]), rel=0.05)
    assert -lo * (chain.geometry.n_elements - 1) > 1.0  # why the kit has shim seats
    assert rep.lock["worst_deg"] == pytest.approx(sum(rep.lock["per_joint_deg"]), rel=1e-9)


def _band_gap(behind, ahead, q, n, core, band):
    """Printed gap between the two lock band faces along the tangent at mid-band [mm], and the face behind's
    position on that line (measured on the shapely sections, from the pin along the tangent towards C)."""
    tg = np.array([-n[1], n[0]])
    p0 = q - (core - 0.5 * band) * n
    line = shapely.LineString([p0 - 2.0 * tg, p0 + 2.0 * tg])

    def ext(poly, f):
        cut = line.intersection(poly)
        return f((np.asarray(c) - q) @ tg for g in getattr(cut, "geoms", [cut]) for c in g.coords)

    a_behind, a_ahead = ext(behind, max), ext(ahead, min)
    return a_ahead - a_behind, a_behind


def _contact_angle(behind, ahead, q):
    """Signed turn of the element ahead about the pin at which the two sections first touch [deg]: > 0 the joint
    bends on past the nominal lock, < 0 it is held open (bisection to 1e-6 deg)."""
    def overlap(deg):
        return behind.intersection(shapely.affinity.rotate(ahead, deg, origin=tuple(q))).area > 1e-9

    if overlap(0.0):
        lo, hi = -3.0, 0.0   # overlapping as placed: it must unbend
        assert not overlap(lo)
    else:
        lo, hi = 0.0, 3.0
        assert overlap(hi)
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if not overlap(mid) else (lo, mid)
    return lo


def _shimmed(behind, q, n, a_behind, t, core, band):
    tg = np.array([-n[1], n[0]])
    shim = Polygon([q + a * tg + u * n for a, u in ((a_behind - 0.01, -core), (a_behind + t, -core),
                                                     (a_behind + t, -(core - band) - 0.3),
                                                     (a_behind - 0.01, -(core - band) - 0.3))])
    return behind.union(shim)


def test_lock_accuracy_of_the_default_kit_by_perturbed_faces(paper_kit):
    """The issue's figure for the kit as exported (shim seats by default): every face of both elements at a joint
    moved by +-0.1 mm (the z = 0 sections grown or shrunk by e); the printed band gap measured on the sections, the
    nearest stock shim (0.05 mm steps) at -+ its 0.005 mm tolerance put in; the angle at which the joint then locks
    found by bisection. The worst case over +-e, summed over the joints, is <= 1 deg and within the report's figure;
    the same faces without a shim move the lock by the report's pre-shim figure."""
    from exodesign.fabrication.kit import SHIM_STEP_MM, SHIM_TOL_MM

    kit, rep = paper_kit[0], paper_kit[1]
    chain, geo = kit.chain, kit.chain.geometry
    assert geo.lock_shim_m > 0 and rep.lock["shim"]["built"]
    core, band, e = geo.core_height_m * 1e3, geo.lock_band_m * 1e3, rep.lock["print_error_mm"]
    assert e == pytest.approx(0.1)
    s = geo.lock_shim_m * 1e3
    worst = []
    for j in range(geo.n_elements - 1):
        q, n = chain.pins[j], chain.normals[j + 1]
        nominal = (shapely_section(chain.elements[j], 0.0), shapely_section(chain.elements[j + 1], 0.0))
        gap0, a0 = _band_gap(*nominal, q, n, core, band)
        assert gap0 == pytest.approx(s, abs=0.015)  # the seat as designed (both faces inset by the rounding's sag)
        assert abs(_contact_angle(_shimmed(nominal[0], q, n, a0, gap0, core, band), nominal[1], q)) < 1e-3
        per = []
        for err in (e, -e):
            behind, ahead = (p.buffer(err, join_style=2) for p in nominal)
            gap, a_b = _band_gap(behind, ahead, q, n, core, band)
            assert gap == pytest.approx(gap0 - 2 * err, abs=0.005)
            t = round(gap / SHIM_STEP_MM) * SHIM_STEP_MM
            for tt in (t - SHIM_TOL_MM, t + SHIM_TOL_MM):
                per.append(abs(_contact_angle(_shimmed(behind, q, n, a_b, tt, core, band), ahead, q)))
        worst.append(max(per))
    assert sum(worst) <= 1.0
    assert sum(worst) <= rep.lock["shim"]["worst_deg"] + 1e-6
    # issue 11's figure is the print error's (the shims' residual as built), and it meets the 1 deg target; the pins'
    # play is reported beside it (tests/test_fabrication_strength.py), not in it
    assert rep.lock["profile_error_deg"] == rep.lock["shim"]["worst_deg"] <= rep.lock["target_deg"] == 1.0
    assert rep.lock["ok"]
    text = (paper_kit[3] / "report.txt").read_text()
    assert f"leaves {rep.lock['shim']['worst_deg']:.2f} deg worst" in text and "shim seats built" in text


# ---------------------------------------------------------------------------- bill of materials and report
def test_bom_sizes_from_the_design(paper_kit, reference_design):
    kit, rep, _, out = paper_kit
    rows = {r["item"]: r for r in csv.DictReader(io.StringIO((out / "bom.csv").read_text()))}
    geo = kit.chain.geometry
    pins = rows["hinge pin (printed, or the steel dowel below)"]
    assert int(pins["quantity"]) == 8 and pins["size_mm"].startswith("d 2.0 x 5.")
    bolt = rows["socket-head bolt (calf mount 2, end cap 2)"]
    zc = 0.5 * geo.block_width_m * 1e3 + 0.3 + 4.0
    assert int(bolt["quantity"]) == 4 and int(bolt["size_mm"].split("x")[1]) >= 2 * zc + 2.4
    cable = rows["Bowden inner cable (tendon)"]
    longest = path_length(reference_design.profile, reference_design.attachment, np.radians(np.arange(146))).max()
    assert float(cable["size_mm"].split("x")[1]) >= longest * 1e3
    calf = rows["webbing strap with hook-and-loop (calf, 2)"]
    circ = kit.tissue.measures_m["calf_circumference"] * 1e3
    assert float(calf["size_mm"].split("x")[1]) == pytest.approx(circ + 100.0, abs=0.6)
    assert "27.5 x 4.15 x 55" in rows["elastic belt (Type-1 rubber belt (paper eq. 8))"]["size_mm"]


def test_report_files(paper_kit):
    _, rep, _, out = paper_kit
    d = json.loads((out / "report.json").read_text())
    assert d["schema"] == "exodesign.kit/1" and sorted(d["files"]) == sorted(rep.files)
    assert set(d["parts"]) == set(PARTS)
    for p in d["parts"].values():
        assert {"volume_mm3", "print_time_min", "min_wall_mm", "overhang_mm2", "overhang_fraction"} <= set(p)
        assert p["print_time_min"] == pytest.approx(p["volume_mm3"] / 8.0 / 60.0)
    text = (out / "report.txt").read_text()
    assert "lock accuracy" in text and "assembly sweep 0-145 deg" in text and "thigh_mount" in text
    for png in ("preview.png", "exploded.png", "section.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------- the CLI
@pytest.mark.parametrize("value, match", [
    ("1", r"n_elements = 1 is outside the valid range \[3, 40\]"),
    ("2", r"n_elements = 2 is outside the valid range \[3, 40\]"),
    ("41", r"n_elements = 41 is outside the valid range \[3, 40\]"),
    ("0", r"n_elements = 0 is outside the valid range \[3, 40\]"),
    ("-3", r"n_elements = -3 is outside the valid range \[3, 40\]"),
    ("4.9", r"argument --elements: n_elements = '4\.9' must be a whole number"),
    ("5.0", r"argument --elements: n_elements = '5\.0' must be a whole number"),
    ("five", r"argument --elements: n_elements = 'five' must be a whole number"),
])
def test_cli_bad_elements(tmp_path, capsys, value, match):
    import re

    from exodesign.cli import REFERENCE_DESIGN

    argv = ["export", str(REFERENCE_DESIGN), "--out", str(tmp_path / "o"), f"--elements={value}"]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse refuses the type itself
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and re.search(match, err), err
    assert not (tmp_path / "o").exists()


def test_cli_export_and_force_keeps_user_files(tmp_path, capsys, reference_design):
    from exodesign.cli import REFERENCE_DESIGN

    out = tmp_path / "cad"
    out.mkdir()
    (out / "element_notes.stl").write_bytes(b"mine")
    assert main(["export", str(REFERENCE_DESIGN), "--out", str(out), "--elements", "6"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(kit_file_names(6) + ["element_notes.stl"])
    assert "lock accuracy" in capsys.readouterr().out
    assert main(["export", str(REFERENCE_DESIGN), "--out", str(out), "--elements", "6"]) == 2
    assert "holds files of an earlier run" in capsys.readouterr().err
    assert main(["export", str(REFERENCE_DESIGN), "--out", str(out), "--elements", "5", "--force"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(kit_file_names(5) + ["element_notes.stl"])  # element_6 and pins 9, 10 are gone
    assert (out / "element_notes.stl").read_bytes() == b"mine"


def test_quick_kit_for_fit(tmp_path, reference_design):
    """The kit ``fit`` writes: every part, plate, BOM and report with the per-part checks, no sweep, no figures;
    the report says the sweep was not run (never 'no interference')."""
    from exodesign.cli.export import write_kit

    rep = write_kit(reference_design, tmp_path / "k", quick=True)
    assert sorted(p.name for p in (tmp_path / "k").iterdir()) == sorted(kit_file_names(5, figures=()))
    assert rep.sweep["skipped"] and rep.sweep["ok"] is None and rep.sweep["theta_deg"] == []
    text = (tmp_path / "k" / "report.txt").read_text()
    assert "assembly sweep: NOT run" in text and "no interference" not in text
    assert set(rep.parts) == set(PARTS) and rep.clearances_ok


def test_shim_seat_by_brute_force(paper_kit):
    """The lock with a shim seat (lock_shim_m = 0.25 mm): both faces 0.07 mm too fat leave a 0.11 mm band gap; the
    nearest 0.05 mm stock shim (0.10 mm) on the face behind lets the joint bend on by 0.01 mm / lever. Bisection
    on shapely sections (bending the element ahead into the shim) gives an angle within the report's per-joint
    residual (half a step plus the tolerance over the lever), and the report's worst case meets 1 deg."""
    from exodesign.fabrication.kit import SHIM_STEP_MM, SHIM_TOL_MM

    s, e = 0.25, 0.07
    kit, rep = paper_kit[0], paper_kit[1]  # the default kit has the seats
    chain, geo = kit.chain, kit.chain.geometry
    assert geo.lock_shim_m == pytest.approx(s * 1e-3)
    sh = rep.lock["shim"]
    assert sh["built"] and sh["range_mm"] == pytest.approx([s - 0.2, s + 0.2]) and sh["ok"]
    assert sh["worst_deg"] <= 1.0 < rep.lock["worst_deg"]
    core, band = geo.core_height_m * 1e3, geo.lock_band_m * 1e3
    for j in (1, 3):
        q, n = chain.pins[j], chain.normals[j + 1]
        tg = np.array([-n[1], n[0]])
        fat = shapely_section(chain.elements[j], 0.0).buffer(e, join_style=2)
        ahead = shapely_section(chain.elements[j + 1], 0.0).buffer(e, join_style=2)
        # the printed band faces, measured along the tangent at mid-band: the gap the shim must fill
        p0 = q - (core - 0.5 * band) * n
        line = shapely.LineString([p0 - 2.0 * tg, p0 + 2.0 * tg])
        a_behind = max((np.asarray(c) - q) @ tg for g in getattr(line.intersection(fat), "geoms", [line.intersection(fat)])
                       for c in g.coords)
        a_ahead = min((np.asarray(c) - q) @ tg for g in getattr(line.intersection(ahead), "geoms",
                                                                [line.intersection(ahead)]) for c in g.coords)
        gap = a_ahead - a_behind
        assert s - 2 * e - 0.02 < gap < s - 2 * e + 0.02
        t = round(gap / SHIM_STEP_MM) * SHIM_STEP_MM  # the nearest stock shim
        assert abs(gap - t) <= SHIM_STEP_MM / 2
        shim = Polygon([q + a * tg + u * n for a, u in ((a_behind, -core), (a_behind + t, -core),
                                                         (a_behind + t, -(core - band) - 0.3),
                                                         (a_behind, -(core - band) - 0.3))])
        behind = fat.union(shim)

        def overlap(deg):
            return behind.intersection(shapely.affinity.rotate(ahead, deg, origin=tuple(q))).area

        lo, hi = 0.0, 2.0  # as printed and shimmed: free; bent on by 2 deg: into the shim
        assert overlap(lo) < 1e-9 < overlap(hi)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if overlap(mid) < 1e-9 else (lo, mid)
        bound = math.degrees((SHIM_STEP_MM / 2 + SHIM_TOL_MM) / rep.lock["lever_mm"][j])
        assert lo <= sh["per_joint_deg"][j] == pytest.approx(bound)
        # the residual gap closes at the band, between its bottom (lever core) and its top (core - band)
        assert math.degrees((gap - t) / core) * 0.98 <= lo <= math.degrees((gap - t) / (core - band)) * 1.02


def test_bom_lists_the_shims_only_with_seats(reference_design):
    from exodesign.fabrication import build_kit, kit_bom

    plain = kit_bom(build_kit(reference_design, geometry=ChainGeometry(lock_shim_m=0.0)))
    assert not any("shim" in it.item for it in plain)
    seated = kit_bom(build_kit(reference_design))  # the default: seats
    shim = [it for it in seated if "shim" in it.item]
    assert len(shim) == 1 and shim[0].quantity == 4 and "0.05-0.45 thick" in shim[0].size
    assert shim[0].size.startswith("2.5 x 14.6")


# ---------------------------------------------------------------------------- the halves of an element
def test_element_halves_join_on_the_pins(paper_chain_kit):
    """Each element prints as two halves that make it up exactly (volumes add up, the split faces at z = 0 are the same
    outline: flush), and each half lies on its side's pins of both its joints (coaxial, on chain.pins): the inner link's
    halves run on them with the running clearance, the outer link's grip them (press fit). The pins do not join the two
    halves (a pin lies in one flange): the bolts do (test_every_element_s_halves_are_bolted_together)."""
    from exodesign.fabrication import pin_solids
    from exodesign.fabrication.chain import inner_link

    kit = paper_chain_kit
    chain, geo = kit.chain, kit.chain.geometry
    n = geo.n_elements
    pins = {(j, side): pin for j, side, pin in pin_solids(chain)}
    r_bolt = 0.5 * geo.mount_hole_diameter_m * 1e3
    for i in range(n):
        top, bot = kit.parts[f"element_{i + 1}_zpos"][0], kit.parts[f"element_{i + 1}_zneg"][0]
        assert kit.parts[f"element_{i + 1}_zpos"][1] == kit.parts[f"element_{i + 1}_zneg"][1] == ("element", i)
        assert top.volume() + bot.volume() == pytest.approx(chain.elements[i].volume(), rel=1e-6)
        assert top.bounding_box()[2] == pytest.approx(0.0, abs=1e-9) and bot.bounding_box()[5] == pytest.approx(0.0, abs=1e-9)
        a, b = shapely_section(top, 1e-3), shapely_section(bot, -1e-3)
        assert a.symmetric_difference(b).area < 1e-3 * a.area  # flush: the same split face on both
        for j in (i, i + 1):
            if not 1 <= j <= n - 1:
                continue
            q = chain.pins[j - 1]
            for half, side in ((top, +1), (bot, -1)):
                assert _hits_z(half, *q) == []  # the hole is open along the pin axis
                pin = pins[(j, side)]
                if inner_link(i):  # runs on the pin: 0.15 mm radial clearance all along
                    assert 0.15 - 1e-3 <= gap(pin, half) < 0.16
                else:  # grips it: the press fit overlaps
                    assert (pin ^ half).volume() > 0.0
        holes = chain.mount_holes if i == 0 else chain.cap_holes if i == n - 1 else []
        for h in holes:
            for half in (top, bot):
                assert _hits_z(half, *h) == []
                ring = [h + (r_bolt * math.sqrt(2.0) + 0.6) * np.array([math.cos(t), math.sin(t)])
                        for t in np.radians(np.arange(0.0, 360.0, 45.0))]
                assert all(len(_hits_z(half, *p)) == 2 for p in ring)  # material round the bolt in each half


def _through_holes(half, zs):
    """(k, 2) centres [mm] of the holes (interior rings) found at every one of the z-sections ``zs`` of ``half``, with
    the radius [mm] of the largest circle each admits at its narrowest section."""
    found = None
    for z in zs:
        sec = shapely_section(half, z)
        rings = [Polygon(r) for g in getattr(sec, "geoms", [sec]) for r in g.interiors]
        here = [(np.array(p.centroid.coords[0]), shapely.ops.polylabel(p, 1e-3).distance(p.exterior)) for p in rings]
        if found is None:
            found = here
        else:
            found = [(c, min(r, r2)) for c, r in found for c2, r2 in here if np.linalg.norm(c - c2) < 0.2]
    return found


def test_every_element_s_halves_are_bolted_together(paper_chain_kit):
    """The pins do not join an element's halves (a +z half sits on the +z pins only, a -z half on the -z pins), so each
    element needs fasteners crossing z = 0: found on the meshes, at least two holes (not on a pin axis) that run along
    z through the whole of both halves, at the same place in each, each wide enough for an M3 bolt (its largest
    inscribed circle >= 1.55 mm radius) and enclosed by material at every section. Without them the +z halves slide
    off the -z halves along z and turn against them, stepping the groove bottom under the tendon."""
    import shapely.ops  # noqa: F401  (polylabel)

    kit = paper_chain_kit
    chain, geo = kit.chain, kit.chain.geometry
    W2 = 0.5 * geo.block_width_m * 1e3
    zs = np.linspace(0.2, W2 - 0.2, 9)
    for i in range(geo.n_elements):
        top = _through_holes(kit.parts[f"element_{i + 1}_zpos"][0], zs)
        bot = _through_holes(kit.parts[f"element_{i + 1}_zneg"][0], -zs)
        common = [c for c, r in top if r >= 1.55 and np.min(np.linalg.norm(chain.pins - c, axis=1)) > 1.0
                  and any(np.linalg.norm(c - c2) < 0.2 and r2 >= 1.55 for c2, r2 in bot)]
        assert len(common) >= 2, f"element {i + 1}: {len(common)} bolt holes through both halves"
        assert np.linalg.norm(common[0] - common[1]) > 2 * 1.7 + geo.min_wall_m * 1e3


def test_element_bolts_in_the_bom(paper_kit):
    kit, rep, _, out = paper_kit
    rows = {r["item"]: r for r in csv.DictReader(io.StringIO((out / "bom.csv").read_text()))}
    n = kit.chain.geometry.n_elements
    bolt = rows["socket-head bolt joining the halves of an element (2 per element, elements 2 .. N-1)"]
    # through the element's width and a nylock nut (2.4 mm)
    assert int(bolt["quantity"]) == 2 * (n - 2) and bolt["size_mm"].startswith("M3 x ")
    assert int(bolt["size_mm"].split("x")[1]) >= kit.chain.geometry.block_width_m * 1e3 + 2.4
    assert int(rows["nylock nut (element bolts)"]["quantity"]) == 2 * (n - 2)


def test_element_bolts_must_clear_the_pins(paper_profile, monkeypatch):
    """No valid geometry of the paper profile brings the bolts near the pins (the element-length check binds first),
    so the check is exercised by moving the bolts to 2 % / 98 % of the element: 1.1 mm from the pin along the arc."""
    import exodesign.fabrication.chain as chain_mod

    monkeypatch.setattr(chain_mod, "_CLAMP_AT", (0.02, 0.98))
    with pytest.raises(InputError, match=r"geometry.n_elements = 5: the bolts joining the halves of element 2 come "
                                         r"within [0-9.]+ mm of its pins \(5.850 mm needed"):
        chain_mod.build_chain(paper_profile, ChainGeometry())


def test_report_says_how_the_halves_join(paper_kit):
    """report.txt tells the assembler that the pins do not join the halves, and which bolts do (count from the BOM)."""
    kit, rep, _, out = paper_kit
    text = (out / "report.txt").read_text()
    rows = {r["item"]: r for r in csv.DictReader(io.StringIO((out / "bom.csv").read_text()))}
    n_bolts = int(rows["socket-head bolt joining the halves of an element (2 per element, elements 2 .. N-1)"]["quantity"])
    assert "the pins do not join them" in text
    assert f"of elements 2..4 together with their two M3 bolts each ({n_bolts} bolts, bom.csv)" in text
    assert "print on the split face, not on their largest flat face" in text
