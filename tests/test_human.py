"""Tests of exodesign.human: de Leva scaling, statics, URDF (Pinocchio), workspace scan."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from exodesign import human as h
from exodesign.checks import InputError
from exodesign.routing import moment_arm

G = h.GRAVITY
R = math.radians


@pytest.fixture(scope="module")
def man():
    return h.Subject(1.89, 100.0, "M")


def random_postures(rng, n):
    return (np.radians(rng.uniform(-40, 0, n)), np.radians(rng.uniform(0, 145, n)), np.radians(rng.uniform(-15, 125, n)))


# ---------------------------------------------------------------------------- de Leva
def test_table_lengths_match_reference_statures():
    tab = h.de_leva_table()
    assert len(tab) == 38
    for (sex, seg), row in tab.items():
        assert row["length_mm"] / h.REFERENCE_STATURE_MM[sex] == pytest.approx(row["length_over_stature"], abs=6e-5), seg


@pytest.mark.parametrize("sex", ["M", "F"])
def test_masses_add_to_body_mass(sex):
    s = h.Subject(1.7, 80.0, sex)
    assert s.model_mass_kg == pytest.approx(80.0, abs=80.0 * 2e-4)


def test_segment_scaling_is_linear():
    a, b = h.Subject(1.5, 50.0, "F"), h.Subject(1.8, 75.0, "F")
    for name in h.SEGMENT_ROWS:
        sa, sb = a.segment(name), b.segment(name)
        assert sb.length_m / sa.length_m == pytest.approx(1.2)
        assert sb.mass_kg / sa.mass_kg == pytest.approx(1.5)
        assert sb.com_m / sb.length_m == pytest.approx(sa.com_m / sa.length_m)
    shank = h.Subject(1.741, 73.0, "M").segment("shank")  # de Leva's reference man: KJC..AJC
    assert (shank.origin, shank.other, shank.length_m, shank.mass_kg) == ("KJC", "AJC", pytest.approx(0.4403),
                                                                        pytest.approx(0.0433 * 73.0))
    assert shank.com_m == pytest.approx(0.4395 * 0.4403)


def test_standing_stature_and_shape(man):
    p = h.segment_points(man, 0.0, 0.0, 0.0)
    assert p["vertex"] == pytest.approx([0.0, 1.89])
    assert p["ankle"] == pytest.approx([0.0, 0.039 * 1.89])
    assert p["toe"][0] - p["heel"][0] == pytest.approx(man.segment("foot").length_m)
    assert p["heel"][0] == pytest.approx(-0.25 * man.segment("foot").length_m)
    pts = h.segment_points(man, np.zeros((4, 3)), 0.1, 0.2)
    assert pts["knee"].shape == (4, 3, 2) and pts["com"].shape == (4, 3, 2)


# ---------------------------------------------------------------------------- statics
def test_upright_knee_torque_by_hand(man):
    """Standing: only the forearms, hands and payload are off the vertical line through the knee."""
    s = {n: man.segment(n) for n in ("forearm", "hand")}
    x_fa = s["forearm"].com_m
    x_hand = s["forearm"].length_m + s["hand"].com_m
    for payload in (0.0, 20.0, 35.0):
        moment = 2 * s["forearm"].mass_kg * x_fa + 2 * s["hand"].mass_kg * x_hand + payload * x_hand
        expected = -0.5 * G * moment  # weight in front of the knee: flexion, negative
        assert h.knee_torque(man, 0.0, 0.0, 0.0, payload) == pytest.approx(expected, rel=1e-12)
    st = h.statics(man, 0.0, 0.0, 0.0, 20.0)
    mtot = man.model_mass_kg + 20.0
    assert st.cop_x == pytest.approx((2 * s["forearm"].mass_kg * x_fa + 2 * s["hand"].mass_kg * x_hand
                                      + 20.0 * x_hand + 2 * man.segment("foot").mass_kg * man.foot_com_x_m) / mtot)
    assert st.ground_reaction_N == pytest.approx(G * mtot)
    assert bool(st.cop_inside)


def test_deep_squat_trunk_horizontal_by_hand():
    """ADA -40, KFA 130, HFA 80: thigh 90 deg back (horizontal), trunk 10 deg back of vertical.

    Hand computation without payload: knee torque = g/2 * sum over segments above the knee of m (x_K - x).
    """
    s = h.Subject(1.70, 70.0, "M")
    seg = {n: s.segment(n) for n in h.SEGMENT_ROWS}
    lt = seg["thigh"].length_m
    # x relative to the knee: thigh horizontal backwards, the hip is at -lt
    x_thigh = -(lt - seg["thigh"].com_m)
    tr = R(-10.0)  # trunk direction from vertical, 10 deg backwards
    ltr, lua = seg["trunk"].length_m, seg["upper_arm"].length_m
    a_vertex = s.height_m - s.ankle_height_m - seg["shank"].length_m - lt

    def x_up(a, b=0.0):  # point on the upper body: a along the trunk, b anterior
        return -lt + a * math.sin(tr) + b * math.cos(tr)

    parts = [
        (2 * seg["thigh"].mass_kg, x_thigh),
        (seg["trunk"].mass_kg, x_up(ltr - seg["trunk"].com_m)),
        (seg["head"].mass_kg, x_up(a_vertex - seg["head"].com_m)),
        (2 * seg["upper_arm"].mass_kg, x_up(ltr - seg["upper_arm"].com_m)),
        (2 * seg["forearm"].mass_kg, x_up(ltr - lua, seg["forearm"].com_m)),
        (2 * seg["hand"].mass_kg, x_up(ltr - lua, seg["forearm"].length_m + seg["hand"].com_m)),
    ]
    expected = 0.5 * G * sum(m * (0.0 - x) for m, x in parts)
    assert expected > 50.0  # the body is behind the knee: extension
    assert h.knee_torque(s, R(-40), R(130), R(80), 0.0) == pytest.approx(expected, rel=1e-12)


def test_knee_torque_equals_weight_above_knee(man, rng):
    """Shank-and-foot free body (the implementation) == weight moment of everything above the knee."""
    ada, kfa, hfa = random_postures(rng, 300)
    p = h.segment_points(man, ada, kfa, hfa, 20.0)
    masses = {n: man.segment(n).mass_kg * (2 if n not in ("trunk", "head") else 1)
              for n in ("thigh", "trunk", "head", "upper_arm", "forearm", "hand")}
    masses["payload"] = 20.0
    above = sum(m * (p["knee"][:, 0] - p[f"com_{n}"][:, 0]) for n, m in masses.items())
    assert h.knee_torque(man, ada, kfa, hfa) == pytest.approx(0.5 * G * above, abs=1e-9)
    st = h.statics(man, ada, kfa, hfa)
    assert st.cop_x == pytest.approx(st.com[:, 0], abs=1e-12)
    assert np.array_equal(st.cop_inside, (st.cop_x >= man.heel_x_m) & (st.cop_x <= man.toe_x_m))
    assert 0 < st.cop_inside.sum() < 300


def test_scaling_with_mass_and_height(rng):
    """Without payload the torque is proportional to mass x height (de Leva scales linearly)."""
    ada, kfa, hfa = random_postures(rng, 50)
    base = h.knee_torque(h.Subject(1.6, 60.0, "F"), ada, kfa, hfa, 0.0)
    assert h.knee_torque(h.Subject(2.0, 90.0, "F"), ada, kfa, hfa, 0.0) == pytest.approx(base * 1.25 * 1.5, rel=1e-12)


def test_load_split_eq14(man, rng):
    ada, kfa, hfa = random_postures(rng, 40)
    w = rng.uniform(0, 1, 40)
    even = h.knee_torque(man, ada, kfa, hfa)
    right = h.knee_torque(man, ada, kfa, hfa, load_fraction=w)
    left = h.knee_torque(man, ada, kfa, hfa, load_fraction=1 - w)
    assert right + left == pytest.approx(2 * even, abs=1e-9)
    assert h.knee_torque(man, ada, kfa, hfa, load_fraction=0.5) == pytest.approx(even, abs=0)
    assert h.foot_load_fraction([0.1, 0.0, -0.1, 0.05], 0.2) == pytest.approx([1.0, 0.5, 0.0, 0.75])


def test_posture_to_q(man):
    q = h.posture_to_q(R(-30), R(50), [R(14), R(0)])
    assert q.shape == (2, 3)
    assert q[0] == pytest.approx([R(30), R(-50), R(14)])


# ---------------------------------------------------------------------------- URDF
def test_urdf_structure(man):
    root = ET.fromstring(h.to_urdf(man, 20.0))
    links = {l.get("name") for l in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    children = {j.find("child").get("link") for j in joints.values()}
    assert links - children == {"foot"}
    for name in ("ankle", "knee", "hip"):
        assert joints[name].get("type") == "revolute"
        assert joints[name].find("axis").get("xyz") == "0 1 0"
    masses = sum(float(l.find("inertial/mass").get("value")) for l in root.findall("link"))
    assert masses == pytest.approx(man.model_mass_kg + 20.0)
    assert "payload" not in {l.get("name") for l in ET.fromstring(h.to_urdf(man, 0.0)).findall("link")}


@pytest.mark.parametrize("subject,payload", [(h.Subject(1.89, 100.0, "M"), 20.0), (h.Subject(1.55, 48.0, "F"), 0.0),
                                             (h.Subject(2.0, 140.0, "M"), 10.0)])
def test_pinocchio_gravity_matches(subject, payload, rng):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(h.to_urdf(subject, payload))
    assert [model.names[i] for i in range(1, model.njoints)] == ["ankle", "knee", "hip"]
    data = model.createData()
    model.gravity.linear = np.array([0.0, 0.0, -G])
    ada, kfa, hfa = random_postures(rng, 200)
    tau = h.knee_torque(subject, ada, kfa, hfa, payload)
    q = h.posture_to_q(ada, kfa, hfa)
    pts = h.segment_points(subject, ada, kfa, hfa, payload)
    m_feet = 2 * subject.segment("foot").mass_kg
    m_tot = subject.model_mass_kg + payload
    for i in range(len(ada)):
        g = pin.computeGeneralizedGravity(model, data, q[i])
        assert g[1] == pytest.approx(2 * tau[i], abs=1e-9)
        # the ankle carries everything above the ankle; Pinocchio's CoM omits the root link (feet)
        com = pin.centerOfMass(model, data, q[i])
        whole = (com[[0, 2]] * (m_tot - m_feet) + m_feet * pts["com_foot"][i]) / m_tot
        assert whole == pytest.approx(pts["com"][i], abs=1e-12)
        assert g[0] == pytest.approx(-G * (m_tot - m_feet) * com[0], abs=1e-9)  # ankle at x = 0


# ---------------------------------------------------------------------------- workspace scan
def brute_force_scan(subject, la_of, ada_g, kfa_g, hfa_g):
    best = (-math.inf, None)
    per_kfa = []
    for k in kfa_g:
        top = -math.inf
        for a in ada_g:
            for hf in hfa_g:
                st = h.statics(subject, float(a), float(k), float(hf))
                if bool(st.cop_inside):
                    top = max(top, float(st.knee_torque))
                    f = float(st.knee_torque) / la_of(k)
                    if f > best[0]:
                        best = (f, (a, k, hf))
        per_kfa.append(top)
    return np.array(per_kfa), best


def test_scan_matches_brute_force(man, reference_design):
    ada_g = np.radians(np.linspace(-40, 0, 5))
    kfa_g = np.radians(np.linspace(0, 145, 8))
    hfa_g = np.radians(np.linspace(125, -15, 15))
    la = moment_arm(reference_design.profile, reference_design.attachment, kfa_g)
    scan = h.scan_workspace(man, la, postures="extreme", ada=ada_g, kfa=kfa_g, hfa=hfa_g)
    tau, (fmax, pose) = brute_force_scan(man, lambda k: la[list(kfa_g).index(k)], ada_g, kfa_g, hfa_g)
    assert scan.tau_max_Nm == pytest.approx(tau, abs=1e-9)
    assert scan.force_N == pytest.approx(tau / la, abs=1e-9)
    assert scan.max_force_N == pytest.approx(fmax, abs=1e-9)
    assert scan.worst_pose_rad == pytest.approx(pose)
    assert scan.feasible.all()
    # callable moment arm gives the same result
    call = h.scan_workspace(man, lambda k: moment_arm(reference_design.profile, reference_design.attachment, k),
                            postures="extreme", ada=ada_g, kfa=kfa_g, hfa=hfa_g)
    assert call.max_force_N == scan.max_force_N


def test_scan_default_grid(man):
    la = np.full(146, 0.05)
    scan = h.scan_workspace(man, la, postures="extreme")
    assert (scan.ada.size, scan.kfa.size, scan.hfa.size) == (41, 146, 141)
    assert scan.worst_pose_deg[0] == pytest.approx(-40.0)  # the knee as far forward as the ankle allows
    assert scan.max_force_N == pytest.approx(np.nanmax(scan.tau_max_Nm) / 0.05)
    # the worst balanced posture has its CoP within one HFA step of the heel
    st = h.statics(man, *scan.worst_pose_rad)
    assert bool(st.cop_inside) and float(st.cop_x) - man.heel_x_m < 0.02
    assert float(st.knee_torque) == pytest.approx(np.nanmax(scan.tau_max_Nm))


def test_scan_errors(man):
    with pytest.raises(InputError, match="moment_arm has shape"):
        h.scan_workspace(man, np.ones(10))
    la = np.full(146, 0.05)
    la[3] = 0.0
    with pytest.raises(InputError, match=r"moment_arm = 0 m at KFA 3 deg .*\(0, inf\)"):
        h.scan_workspace(man, la)
    with pytest.raises(InputError, match=r"kfa = 150 deg is outside the valid range \[0, 145\]"):
        h.scan_workspace(man, lambda k: 0.05 + 0 * k, kfa=np.radians([10.0, 150.0]))
    with pytest.raises(InputError, match="grid must be a non-empty 1-D"):
        h.scan_workspace(man, np.ones(0), kfa=np.array([]))


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs,match", [
    (dict(height_m=1.3, mass_kg=70, sex="M"), r"height_m = 1.3 m is outside the valid range \[1.4, 2\] m"),
    (dict(height_m=2.01, mass_kg=70, sex="M"), r"height_m = 2.01 m is outside the valid range \[1.4, 2\]"),
    (dict(height_m=1.7, mass_kg=29, sex="F"), r"mass_kg = 29 kg is outside the valid range \[30, 250\] kg"),
    (dict(height_m=1.7, mass_kg=251, sex="F"), r"mass_kg = 251 kg is outside the valid range \[30, 250\]"),
    (dict(height_m=1.7, mass_kg=70, sex="m"), r"sex = 'm' is not valid; expected 'M' or 'F'"),
    (dict(height_m=1.7, mass_kg=70, sex="X"), r"sex = 'X' is not valid"),
    (dict(height_m=float("nan"), mass_kg=70, sex="M"), r"height_m must be finite"),
])
def test_subject_errors(kwargs, match):
    with pytest.raises(InputError, match=match):
        h.Subject(**kwargs)


@pytest.mark.parametrize("angles,match", [
    ((R(-41), 0.0, 0.0), r"ada = -41 deg is outside the valid range \[-40, 0\] deg"),
    ((R(1), 0.0, 0.0), r"ada = 1 deg is outside the valid range"),
    ((0.0, R(146), 0.0), r"kfa = 146 deg is outside the valid range \[0, 145\] deg"),
    ((0.0, R(-1), 0.0), r"kfa = -1 deg"),
    ((0.0, 0.0, R(-16)), r"hfa = -16 deg is outside the valid range \[-15, 125\] deg"),
    ((0.0, 0.0, [R(0), R(126), R(130)]), r"hfa = 126 deg .* \(2 bad entries\)"),
    ((0.0, 0.0, float("nan")), r"hfa = nan deg"),
])
def test_angle_errors(man, angles, match):
    for fn in (lambda: h.knee_torque(man, *angles), lambda: h.posture_to_q(*angles),
               lambda: h.segment_points(man, *angles), lambda: h.statics(man, *angles)):
        with pytest.raises(InputError, match=match):
            fn()


def test_range_edges_accepted(man):
    ada, kfa, hfa = np.radians([-40.0, 0.0]), np.radians([0.0, 145.0]), np.radians([-15.0, 125.0])
    assert h.knee_torque(man, ada, kfa, hfa).shape == (2,)


def test_payload_and_other_errors(man):
    with pytest.raises(InputError, match=r"payload_kg = -1 kg is outside the valid range \[0, inf\)"):
        h.knee_torque(man, 0.0, 0.0, 0.0, -1.0)
    with pytest.raises(InputError, match=r"payload_kg = -0.5 kg"):
        h.to_urdf(man, -0.5)
    with pytest.raises(InputError, match=r"load_fraction = 1.5 is outside the valid range \[0, 1\]"):
        h.knee_torque(man, 0.0, 0.0, 0.0, load_fraction=1.5)
    with pytest.raises(InputError, match=r"x_cop = 0.2 m is outside the valid range \[-0.1, 0.1\] m"):
        h.foot_load_fraction(0.2, 0.2)
    with pytest.raises(InputError, match=r"segment = 'arm' is not one of"):
        man.segment("arm")
    with pytest.raises(InputError, match=r"do not broadcast"):
        h.knee_torque(man, np.zeros(2), np.zeros(3), 0.0)


def test_torque_map_grids_are_checked():
    from exodesign.human import torque_map

    s = h.Subject(1.75, 75.0, "M")
    with pytest.raises(InputError, match=r"ada grid must be a non-empty 1-D array, got shape \(\)"):
        torque_map(s, 0.0, np.radians([10.0, 20.0]))
    tau, ok = torque_map(s, np.radians([-30.0, -10.0]), np.radians([40.0, 90.0]))
    assert tau.shape == ok.shape == (2, 2)
    # the map's maximum over ADA is the scan's maximum torque per KFA
    scan = h.scan_workspace(s, np.ones(2), ada=np.radians([-30.0, -10.0]), kfa=np.radians([40.0, 90.0]))
    np.testing.assert_allclose(tau.max(axis=0), scan.tau_max_Nm, rtol=1e-12)


# ---------------------------------------------------------------------------- posture envelopes
def hand_demand(subject, lim, ada, kfa):
    """Largest per-leg knee torque at one (ADA, KFA) under ``lim``, from segment_points (no scan code).

    The torque is the weight moment of everything above the knee (half for one leg, w of the total
    reaction in general) plus the device on the shank; the CoP is the whole-body CoM's x.
    """
    ls = subject.segment("shank")
    best = -math.inf
    for hf in np.arange(lim.hfa_range_deg[1], lim.hfa_range_deg[0] - 0.5, -1.0):
        phi_t = -ada - kfa
        hip = hf if lim.hfa_reading == "hip" else hf - phi_t  # the URDF's hip joint angle [deg]
        if not -15.0 <= hip <= 125.0:
            continue  # outside the hip range of segment_points; such postures are scored separately below
        p = h.segment_points(subject, R(ada), R(kfa), R(hip), lim.payload_kg)
        trunk = math.degrees(math.atan2(p["shoulder"][0] - p["hip"][0], p["shoulder"][1] - p["hip"][1]))
        m_body = subject.model_mass_kg + lim.payload_kg
        x_dev = p["ankle"][0] + (ls.length_m - ls.com_m) * math.sin(R(-ada))  # shank CoM, from the ankle
        cop = (m_body * p["com"][0] + lim.device_mass_kg * x_dev) / (m_body + lim.device_mass_kg)
        foot = subject.segment("foot").length_m
        if not (subject.heel_x_m + lim.cop_heel_margin * foot <= cop <= subject.toe_x_m - lim.cop_toe_margin * foot):
            continue
        if not lim.trunk_inclination_deg[0] - 1e-9 <= trunk <= lim.trunk_inclination_deg[1] + 1e-9:
            continue
        # the assisted leg's shank-and-foot free body: its share of the reaction at the CoP, its own weights
        m_s, m_f = ls.mass_kg, subject.segment("foot").mass_kg
        xk = p["knee"][0]
        tau = G * (lim.load_fraction * (m_body + lim.device_mass_kg) * (xk - cop)
                   + (m_s + lim.device_mass_kg) * (p["com_shank"][0] - xk) + m_f * (p["com_foot"][0] - xk))
        best = max(best, tau)
    return best


@pytest.mark.parametrize("ada, kfa", [(-35.0, 100.0), (-40.0, 80.0), (-30.0, 120.0)])
def test_presets_change_the_demand_as_documented(man, ada, kfa):
    """Each preset against the hand calculation; lifting <= extreme at every posture (a subset plus a
    small device term), and the preset values are what the hand calculation gives."""
    got = {}
    trunk_reading = h.PostureLimits(name="trunk reading", hfa_reading="trunk", trunk_inclination_deg=(-15.0, 125.0),
                                    cop_heel_margin=0.0, cop_toe_margin=0.0, device_mass_kg=0.0)
    for name in ("paper", "lifting", "extreme", "trunk"):
        lim = trunk_reading if name == "trunk" else h.posture_limits(name)
        if lim.hfa_reading == "trunk":
            # the trunk reading may need hip angles beyond segment_points' -15..125 deg range
            hfa = np.radians(np.arange(125.0, -15.5, -1.0))
            scan = h.scan_workspace(man, np.ones(1), postures=lim, ada=np.radians([ada]), kfa=np.radians([kfa]),
                                    hfa=hfa)
            phi_t = -ada - kfa
            usable = all(-15.0 <= v - phi_t <= 125.0 for v in np.degrees(scan.argmax_pose_rad[:, 2]))
            if usable:
                assert scan.tau_max_Nm[0] == pytest.approx(hand_demand(man, lim, ada, kfa), rel=1e-9)
            got[name] = float(scan.tau_max_Nm[0])
            continue
        scan = h.scan_workspace(man, np.ones(1), postures=lim, ada=np.radians([ada]), kfa=np.radians([kfa]))
        assert scan.tau_max_Nm[0] == pytest.approx(hand_demand(man, lim, ada, kfa), rel=1e-9)
        got[name] = float(scan.tau_max_Nm[0])
    assert got["lifting"] < got["extreme"]
    # the paper envelope is the extreme one with the trunk within -15 deg of vertical: a subset
    assert got["paper"] <= got["extreme"] + 1e-9


def test_preset_maxima_order(reference_design):
    """Over the whole workspace: extreme > paper > lifting for the reference man (1738 -> 1342 N: the
    trunk reading lowers the maximum by about 22 %, contrary to the old docstring)."""
    la = lambda k: moment_arm(reference_design.profile, reference_design.attachment, k)  # noqa: E731
    man = h.Subject(1.741, 73.0, "M")
    f = {n: h.scan_workspace(man, la, postures=n).max_force_N for n in ("paper", "lifting", "extreme")}
    assert f["extreme"] > f["paper"] > f["lifting"]
    assert 1 - f["paper"] / f["extreme"] == pytest.approx(0.22, abs=0.02)
    # the pure trunk reading of HFA lowers the maximum just as much (the old docstring said it did not)
    trunk = h.PostureLimits(name="trunk", hfa_reading="trunk", trunk_inclination_deg=(-180.0, 180.0),
                            cop_heel_margin=0.0, cop_toe_margin=0.0, device_mass_kg=0.0)
    assert h.scan_workspace(man, la, postures=trunk).max_force_N == pytest.approx(f["paper"], rel=0.01)
    ext = h.scan_workspace(man, la, postures="extreme")
    assert ext.worst_trunk_inclination_deg < -30  # the extreme maximum reclines the trunk
    lift = h.scan_workspace(man, la, postures="lifting")
    assert lift.worst_trunk_inclination_deg >= -1e-6


def test_paper_pose_reproduces_the_paper():
    """1.741 m / 65 kg at ADA -30, KFA 50, HFA 14 deg: within 5 % of the paper's 323.9 N x L_a(50) of eq. 6."""
    from exodesign.calibration import paper_eq6

    s = h.Subject(1.741, 65.0, "M")
    paper = 323.9 * float(paper_eq6(50.0))
    assert paper == pytest.approx(22.8, abs=0.05)
    tau = float(h.knee_torque(s, R(-30), R(50), R(14), 20.0))
    assert tau == pytest.approx(paper, rel=0.05)
    assert bool(h.statics(s, R(-30), R(50), R(14), 20.0).cop_inside)
    # the pose is inside the paper envelope; read as a trunk inclination its HFA gives a flexion torque
    lim = h.posture_limits("paper")
    scan = h.scan_workspace(s, np.ones(1), postures=lim, ada=np.radians([-30.0]), kfa=np.radians([50.0]),
                            hfa=np.radians([14.0]))
    assert scan.tau_max_Nm[0] == pytest.approx(tau, rel=1e-12)
    assert float(h.knee_torque(s, R(-30), R(50), R(14 + 20), 20.0)) < 0  # trunk at 14 deg: hip 34 deg


def test_posture_limits_errors_and_round_trip():
    lim = h.posture_limits("paper")
    assert h.PostureLimits.from_dict(lim.to_dict()) == lim
    with pytest.raises(InputError, match=r"postures = 'squat' is not one of \['extreme', 'lifting', 'paper'\]"):
        h.posture_limits("squat")
    with pytest.raises(InputError, match=r"PostureLimits.cop_heel_margin = 0.5 is outside the valid range \[0, 0.45\]"):
        h.PostureLimits(cop_heel_margin=0.5)
    with pytest.raises(InputError, match=r"hfa_reading = 'knee' must be 'hip' or 'trunk'"):
        h.PostureLimits(hfa_reading="knee")
    with pytest.raises(InputError, match=r"has lo > hi"):
        h.PostureLimits(trunk_inclination_deg=(10.0, 0.0))
    with pytest.raises(InputError, match=r"postures has unknown fields \['foo'\]"):
        h.PostureLimits.from_dict({"foo": 1})
    assert h.posture_limits(None, payload_kg=5.0).payload_kg == 5.0


def test_every_name_of_the_human_model_is_still_importable_from_exodesign_human():
    """The model moved into exodesign.body (segments, statics, workspace); exodesign.human keeps every
    public name it had (the same objects), and exodesign.body.statics is still the module."""
    import types

    import exodesign.body.statics
    import exodesign.human as h
    from exodesign.body import segments, workspace

    before = ["torque_map", "Subject", "Segment", "Statics", "WorkspaceScan", "GRAVITY", "ADA_RANGE_DEG",
              "KFA_RANGE_DEG", "HFA_RANGE_DEG", "REFERENCE_STATURE_MM", "DEFAULT_PAYLOAD_KG", "de_leva_table",
              "check_angle", "check_posture", "posture_to_q", "segment_points", "statics", "knee_torque",
              "foot_load_fraction", "to_urdf", "scan_workspace", "default_grids", "SEGMENT_ROWS", "PostureLimits",
              "posture_limits", "HEIGHT_RANGE_M", "MASS_RANGE_KG"]
    assert set(before) <= set(h.__all__) and len(h.__all__) == len(set(h.__all__))
    assert isinstance(exodesign.body.statics, types.ModuleType)
    for mod in (segments, exodesign.body.statics, workspace):
        for name in mod.__all__:
            assert getattr(h, name) is getattr(mod, name), name


@pytest.mark.parametrize("preset", ["lifting", "paper", "extreme"])
def test_rescaled_scan_equals_a_fresh_scan(preset):
    """rescale_scan of a unit-moment-arm scan is the scan of another moment arm, field for field (bit for bit)."""
    from dataclasses import fields

    from exodesign.body.workspace import rescale_scan
    from exodesign.sizing.evaluate import demand_scan

    s = h.Subject(1.62, 55.0, "F")
    kfa = np.radians(np.arange(0.0, 146.0, 1.0))
    rng = np.random.default_rng(3)
    la = 0.05 + 0.05 * rng.random(kfa.size)  # any positive moment arm: the torque's argmax does not move
    got = rescale_scan(demand_scan(s, kfa, postures=preset), la)
    ref = h.scan_workspace(s, la, postures=preset, kfa=kfa)
    for f in fields(ref):
        a, b = getattr(got, f.name), getattr(ref, f.name)
        if isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b or (a != a and b != b), f.name
    with pytest.raises(InputError, match="moment_arm must be 146 values > 0"):
        rescale_scan(ref, la[:-1])
    with pytest.raises(InputError, match="moment_arm must be 146 values > 0"):
        rescale_scan(ref, -la)
