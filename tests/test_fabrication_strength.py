"""The joints' strength check and the pins' retention, against hand calculations and the meshes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from exodesign.fabrication.print_profile import PrintProfile
from exodesign.fabrication.strength import joint_loads, joint_strength, peak_tendon_force_N
from exodesign.routing import route


def test_pin_shear_by_hand_for_joint_1(paper_kit):
    """Joint 1 at its worst angle: the tendon's moment is T times the pin's distance from the free leg's line E-D
    (shapely), the lock takes M / L at the band's centroid, and the far part beyond the cut is in equilibrium
    about a second point (the lock contact) too; the pin shear is (|F_P| / 2) / (pi d^2 / 4) by hand."""
    kit, rep = paper_kit[0], paper_kit[1]
    chain, geo, design = kit.chain, kit.chain.geometry, kit.design
    st = rep.strength
    jt = st["joints"][0]
    T, _ = peak_tendon_force_N(design)
    assert st["tendon_N"] == T and T == pytest.approx(332.65, abs=0.01)  # the paper belt at 200 %
    th = math.radians(jt["theta_deg"])
    r = route(design.profile, design.attachment, np.array([th]))
    off = design.attachment.offset
    E, D = r.E[0] - off, r.D[0] - off
    p = chain.pins[0] / 1e3
    dist = LineString([E - 10.0 * (D - E), E + 10.0 * (D - E)]).distance(Point(*p))  # the leg's line, both ways
    M = T * dist
    assert jt["moment_Nm"] == pytest.approx(M, rel=1e-9)
    L = geo.core_height_m - 0.5 * geo.lock_band_m
    assert L == pytest.approx(8.15e-3) and jt["lock_force_N"] == pytest.approx(M / L, rel=1e-9)
    # equilibrium of the far part about the lock contact point K = p - L n: the tendon (T along E->D at E, -T t
    # at the tendon axis over the cut, r_t outward) and the pin force (at p) have no moment about K
    t = chain.tangents[1]
    n = np.array([t[1], -t[0]])
    u = (D - E) / np.linalg.norm(D - E)
    rt = 0.5 * geo.tendon_diameter_m
    K = p - L * n
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    loads = joint_loads(chain, design.profile, design.attachment, T, [jt["theta_deg"]])
    FP = loads.pin_N[0]
    m_K = cross(E + rt * n_at(E, design.profile) - K, T * u) + cross(p + rt * n - K, -T * t) + cross(p - K, FP)
    assert abs(m_K) < 2e-3 * M  # the tendon's offset cancels up to the normal's turn between the cut and E
    assert jt["pin_force_N"] == pytest.approx(np.linalg.norm(FP), rel=1e-9)
    tau = 0.5 * jt["pin_force_N"] / (math.pi * (geo.pin_diameter_m / 2) ** 2)
    assert jt["stress_MPa"]["pin_shear"] == pytest.approx(tau / 1e6, rel=1e-9)
    allow = 35e6 / math.sqrt(3.0)  # a printed PLA pin, shear across its layers
    assert jt["margin"]["pin_shear"] == pytest.approx(allow / (2.0 * tau) - 1.0, rel=1e-9)
    # bearing on the 1.95 mm middle knuckle (half the knuckle less half the groove and the axial gap), a half ring
    # below the groove bottom: the pin bears on d / 2 = 1 mm of its height (the outer knuckle: 2 mm x 3.5 mm)
    assert st["knuckle_mm"] == pytest.approx(3.5 - 1.25 - 0.3)
    assert st["bearing_area_mm2"] == pytest.approx(min(1.0 * 1.95, 2.0 * 3.5))
    assert jt["stress_MPa"]["bearing"] == pytest.approx(0.5 * jt["pin_force_N"] / (1.0 * 1.95), rel=1e-9)
    assert jt["stress_MPa"]["lock_contact"] == pytest.approx(jt["lock_force_N"] / (2.5 * 14.6), rel=1e-9)


def n_at(E, profile):
    """Outward unit normal of eq. 1 at the curve point nearest to ``E`` [m] (profile frame)."""
    from exodesign.fabrication.chain import curve_frame

    s = np.linspace(0.0, profile.length, 4001)
    q, tg = curve_frame(profile, s)
    k = int(np.argmin(np.linalg.norm(q - E, axis=1)))
    return np.array([tg[k, 1], -tg[k, 0]])


def test_loads_scale_with_the_tendon_force_and_close_the_joints(paper_kit):
    kit = paper_kit[0]
    d = kit.design
    a = joint_loads(kit.chain, d.profile, d.attachment, 100.0)
    b = joint_loads(kit.chain, d.profile, d.attachment, 300.0)
    assert np.allclose(b.lock_N, 3.0 * a.lock_N) and np.allclose(b.pin_N, 3.0 * a.pin_N)
    assert np.all(a.moment_Nm > 0)  # the tendon closes every joint onto its lock
    # joint 1 carries the most: the locked chain is a cantilever from the calf mount
    assert np.all(np.diff(a.moment_Nm) < 0)
    # the pins pull the element ahead towards the one behind (they bear on the neighbour's side of each boss)
    t = kit.chain.tangents[1:-1]
    assert np.all(np.einsum("ij,ij->i", a.pin_N, t) < 0)


def test_the_paper_kit_warns_and_a_strong_enough_one_passes(paper_kit):
    """The paper design fails the check in printed PLA, and the report says so (a note, the text report); with
    allowables above every stress the check passes without a note."""
    kit, rep = paper_kit[0], paper_kit[1]
    st = rep.strength
    assert not st["ok"] and all(not jt["ok"] for jt in st["joints"])
    warn = [nt for nt in rep.notes if nt.startswith("WARNING: the chain's joints are too weak for the peak tendon "
                                                      "force 333 N")]
    assert len(warn) == 1
    # it says what fails (every joint's failing stresses), what the kit carries, and what to change
    for jt in st["joints"]:
        assert f"joint {jt['joint']} (pin shear {jt['stress_MPa']['pin_shear']:.0f} MPa" in warn[0]
    assert f"carry at most {st['tendon_allowable_N']:.0f} N" in warn[0]
    assert all(k in warn[0] for k in ("block_height_m", "pin_diameter_m", "pin_shear_pa", "lock_band_m"))
    text = (paper_kit[3] / "report.txt").read_text()
    assert "joint 1: pin" in text and "FAILS" in text and "WARNING" in text
    import json

    js = json.loads((paper_kit[3] / "report.json").read_text())
    assert js["strength"]["joints"][0]["margin"]["pin_shear"] == pytest.approx(st["joints"][0]["margin"]["pin_shear"])
    strong = PrintProfile(tensile_xy_pa=2e9, pin_shear_pa=2e9, safety_factor=1.0)
    ok = joint_strength(kit.chain, kit.design, strong)
    assert ok["ok"] and ok["note"] == "" and min(v for jt in ok["joints"] for v in jt["margin"].values()) > 0


def test_press_fit_by_rays_from_the_pin_axis(paper_kit):
    """Retention: in the outer knuckles of the outer link at each joint, rays from the pin axis (manifold3d
    ray_cast, 96 directions) meet the hole wall no farther than the pin's inscribed radius less half the print
    profile's interference, so the pin is gripped by >= press_fit all round; the report's figure agrees."""
    kit, rep = paper_kit[0], paper_kit[1]
    chain, geo, pp = kit.chain, kit.chain.geometry, kit.print_profile
    r_pin_in = 0.5 * geo.pin_diameter_m * 1e3 * math.cos(math.pi / 48)
    z = 0.5 * (0.5 * geo.knuckle_width_m + geo.joint_clearance_m + 0.5 * geo.block_width_m) * 1e3
    for j, p in enumerate(chain.pins, start=1):
        for zs in (z, -z):
            far = []
            for a in np.linspace(0.0, 2 * math.pi, 96, endpoint=False):
                o = (float(p[0]), float(p[1]), zs)
                d = (math.cos(a), math.sin(a), 0.0)
                hits = chain.elements[chain.press_element(j)].ray_cast(o, tuple(np.add(o, np.multiply(d, 3.0))))
                assert hits, (j, zs, a)
                far.append(hits[0].distance * 3.0)
            assert 2.0 * (r_pin_in - max(far)) >= pp.press_fit_m * 1e3 - 1e-6, (j, zs)
        c = next(c for c in rep.clearances if c["what"].startswith(f"joint {j}: pin in the press-fit"))
        assert c["ok"] and c["measured_mm"] == pytest.approx(pp.press_fit_m * 1e3, abs=2e-3)
    # 0.05 mm of interference is within the print error on a diameter (2 x 0.1 mm): the report says how to fit them
    note = [nt for nt in rep.notes if nt.startswith("pin retention:")]
    assert pp.press_fit_m < 2 * pp.print_error_m and len(note) == 1
    assert "ream the outer knuckles' holes to 1.95 mm" in note[0]


def test_pin_play_is_reported_beside_the_lock_budget(paper_kit):
    """The pin's radial play, half the diametral running clearance measured on the meshes, over each lock's lever, is
    reported per joint and summed for the unloaded chain; it is not in issue 11's print-error figure or in ``ok``
    (under the tendon every pin bears towards its neighbour: the pin force's component along the tangent is negative
    at every joint, the same side at every loaded angle, so the play is a systematic offset the shims take out)."""
    kit, rep = paper_kit[0], paper_kit[1]
    lk = rep.lock
    meas = [c["measured_mm"] for c in rep.clearances if "running hole" in c["what"]]
    assert lk["pin_play"]["radial_mm"] == pytest.approx(0.5 * min(meas), abs=5e-3)
    per = [math.degrees(lk["pin_play"]["radial_mm"] / r) for r in lk["lever_mm"]]
    assert lk["pin_play"]["per_joint_deg"] == pytest.approx(per)
    assert 0.9 < per[0] < 1.2  # about 1 deg per joint
    assert lk["pin_play"]["unloaded_worst_deg"] == pytest.approx(sum(per)) and lk["pin_play"]["loaded_deg"] == 0.0
    assert lk["combined_unloaded_deg"] == pytest.approx(lk["profile_error_deg"] + sum(per))
    assert lk["profile_error_deg"] == lk["shim"]["worst_deg"] and lk["ok"] == (lk["profile_error_deg"] <= 1.0)
    d = kit.design
    t = kit.chain.tangents[1:-1]
    for th in np.arange(0.0, 146.0, 5.0):  # the bearing side at every loaded angle, not only the worst
        ld = joint_loads(kit.chain, d.profile, d.attachment, 100.0, [th])
        loaded = ~np.isnan(ld.theta_deg)
        assert np.all(np.einsum("ij,ij->i", ld.pin_N, t)[loaded] < 0), th
    text = (paper_kit[3] / "report.txt").read_text()
    assert f"by up to {sum(per):.2f} deg in all" in text and "not in the figure above" in text


def test_moments_by_integrating_the_tendon_pressure(paper_kit):
    """A second way to the moments, over the whole sweep: the tendon presses on the groove with ``T dt/ds`` per
    unit length from each pin to E (quadrature on a 0.001 mm grid of eq. 1), plus the kink's point force
    ``T (u - t_E)`` at E where the free leg leaves at an angle; the largest over 0-145 deg and its angle match the
    code's end-force formula (within 0.5 %: the quadrature ignores the riser at B)."""
    from exodesign.fabrication.chain import curve_frame

    kit = paper_kit[0]
    d, chain = kit.design, kit.chain
    prof = d.profile
    s = np.linspace(0.0, prof.length, 200001)
    q, tg = curve_frame(prof, s)
    dt = np.gradient(tg, s, axis=0)
    pins = chain.pins / 1e3
    s_pin = np.array([s[np.argmin(np.linalg.norm(q - p, axis=1))] for p in pins])
    T, ths = 100.0, np.arange(0.0, 146.0, 5.0)
    r = route(prof, d.attachment, np.radians(ths))
    M = np.zeros((len(ths), len(pins)))
    for k in range(len(ths)):
        E = r.E[k] - d.attachment.offset
        kE = int(np.argmin(np.linalg.norm(q - E, axis=1)))
        u = (r.D[k] - r.E[k]) / np.linalg.norm(r.D[k] - r.E[k])
        kink = T * (u - tg[kE])
        for j, p in enumerate(pins):
            m = (s >= s_pin[j]) & (s <= s[kE])
            if m.sum() < 3:
                continue
            a, f = q[m] - p, T * dt[m]
            M[k, j] = np.trapezoid(a[:, 0] * f[:, 1] - a[:, 1] * f[:, 0], s[m]) + float(
                (q[kE] - p)[0] * kink[1] - (q[kE] - p)[1] * kink[0])
    ld = joint_loads(chain, prof, d.attachment, T, ths)
    assert ld.moment_Nm == pytest.approx(M.max(axis=0), rel=5e-3)
    assert np.array_equal(ld.theta_deg, ths[M.argmax(axis=0)])


def test_strength_needed_and_allowable_force(paper_kit):
    """``strength_needed`` is what each failure mode lacks: allowables raised by exactly that factor (x 1.001) pass,
    one mode short by 0.1 % fails; the allowable tendon force is the peak force over the largest factor."""
    kit = paper_kit[0]
    base = PrintProfile(safety_factor=1.0)
    st = joint_strength(kit.chain, kit.design, base)
    need = st["strength_needed"]
    assert st["tendon_allowable_N"] == pytest.approx(st["tendon_N"] / max(need.values()), rel=1e-9)
    xy = base.tensile_xy_pa * max(need["bearing"], need["lock_contact"])
    shear = base.pin_shear_allowable_pa * need["pin_shear"]
    assert joint_strength(kit.chain, kit.design, base.replace(tensile_xy_pa=1.001 * xy, pin_shear_pa=1.001 * shear))[
        "ok"]
    assert not joint_strength(kit.chain, kit.design, base.replace(tensile_xy_pa=1.001 * xy,
                                                                 pin_shear_pa=0.999 * shear))["ok"]
    assert not joint_strength(kit.chain, kit.design, base.replace(tensile_xy_pa=0.999 * xy,
                                                                 pin_shear_pa=1.001 * shear))["ok"]


def test_the_load_is_what_the_belt_passes_not_what_full_assistance_would_need(reference_design):
    """The belt is in series with the tendon: a design needing more force than the belt's capacity for full
    assistance (the 1.89 m fit: 1569 N against 333 N) is checked at the capacity; without a belt, at the need."""
    import dataclasses

    from exodesign.elastic import ElasticElement

    cap = ElasticElement.from_dict(reference_design.elastic).force_max_N
    needy = dataclasses.replace(reference_design, metrics=dict(reference_design.metrics or {}, max_required_force_N=1569.0))
    assert peak_tendon_force_N(needy) == (cap, "the belt's capacity at its maximum elongation")
    beltless = dataclasses.replace(needy, elastic=None)
    T, src = peak_tendon_force_N(beltless)
    assert T == 1569.0 and "max_required_force_N" in src


def test_the_two_lock_levers_are_one_band(paper_kit):
    """The report's two levers of a lock: ``lock.lever_mm`` (a face error turns the lock about the contact nearest the
    pin, measured on the sections) and the strength check's ``lever_mm`` (the lock band's centroid, where the contact
    pressure's resultant acts). Both lie on the measured contact, which is the designed band (within the edge
    rounding), and the strength lever is that band's centroid, from the geometry's own numbers."""
    kit, rep = paper_kit[0], paper_kit[1]
    geo, lk, st = kit.chain.geometry, rep.lock, rep.strength
    core = (geo.block_height_m - geo.groove_depth_m) * 1e3
    top = core - geo.lock_band_m * 1e3
    r_e = geo.edge_radius_m * 1e3
    assert lk["band_mm"] == pytest.approx([top, core])
    assert st["lever_mm"] == pytest.approx(lk["strength_lever_mm"]) == pytest.approx(0.5 * (top + core))
    for lever, (near, far) in zip(lk["lever_mm"], lk["contact_mm"]):
        assert top - 1e-6 <= near <= top + r_e and core - r_e <= far <= core + 1e-6
        assert near < lever < far and near < st["lever_mm"] < far
        assert abs(0.5 * (near + far) - st["lever_mm"]) <= r_e  # the measured contact's centroid
    assert "the strength check takes the band's centroid" in rep.summary()
