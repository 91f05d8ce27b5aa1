"""Routing: tangent point (eq. 4), moment arm (eq. 5), path length, contact states."""

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

import exodesign as ex
from exodesign.routing import taut_hull

from conftest import junction_profile

DEG = np.pi / 180


def brute_force_support(profile, attachment, theta, n=40001):
    """E as the CCW-most of densely sampled eq. 1 points seen from D (knee frame)."""
    x = -np.expm1(np.linspace(0.0, np.log1p(-profile.x_c), n))  # dense near A, where the slope is vertical
    pts = np.stack([x, profile.y(x)], axis=-1) + attachment.offset
    D = attachment.D(theta)
    ref = pts.mean(axis=0) - D
    w = pts - D
    ang = np.arctan2(ref[0] * w[:, 1] - ref[1] * w[:, 0], ref @ w.T)
    return pts[np.argmax(ang)], D


def test_all_contact_states_occur_on_reference(paper_profile, reference_attachment):
    th = np.arange(0.0, 145.0 + 1e-9, 0.1) * DEG
    names = ex.contact_state(paper_profile, reference_attachment, th)
    assert set(names) == set(ex.CONTACT_STATES)
    # the states follow the chain from A to C as the knee flexes
    order = [ex.CONTACT_STATES.index(s) for s in names]
    assert np.all(np.diff(order) >= 0)
    assert names[0] == "A" and names[-1] == "C"


def test_virtual_work_every_state(paper_profile, reference_attachment):
    th = np.linspace(0.2, 144.8, 241) * DEG
    r = ex.route(paper_profile, reference_attachment, th)
    assert set(r.state_names) == set(ex.CONTACT_STATES)
    h = 1e-6
    dL = (ex.path_length(paper_profile, reference_attachment, th + h)
          - ex.path_length(paper_profile, reference_attachment, th - h)) / (2 * h)
    np.testing.assert_allclose(dL, r.moment_arm, atol=1e-6)


def test_moment_arm_equals_eq5_distance(paper_profile, reference_attachment):
    th = np.linspace(0, 145, 50) * DEG
    r = ex.route(paper_profile, reference_attachment, th)
    DE = r.E - r.D
    DO = -r.D
    eq5 = np.abs(DE[:, 0] * DO[:, 1] - DE[:, 1] * DO[:, 0]) / np.linalg.norm(DE, axis=1)
    np.testing.assert_allclose(np.abs(r.moment_arm), eq5, rtol=1e-13)
    assert np.all(r.moment_arm > 0)


def test_continuity_in_small_steps(paper_profile, reference_attachment):
    th = np.arange(0.0, 145.0 + 1e-9, 0.01) * DEG
    la = ex.moment_arm(paper_profile, reference_attachment, th)
    assert th.size == 14501
    assert np.max(np.abs(np.diff(la))) < 1.5e-5  # the issue asks < 0.1 mm; measured 0.009 mm


def test_brute_force_on_reference(paper_profile, reference_attachment):
    for th in np.linspace(0, 145, 30) * DEG:
        E_bf, D = brute_force_support(paper_profile, reference_attachment, th)
        E = ex.tangent_point(paper_profile, reference_attachment, th)
        assert np.linalg.norm(E - E_bf) < 2e-5
        la_bf = (E_bf[0] * D[1] - E_bf[1] * D[0]) / np.linalg.norm(D - E_bf)
        assert ex.moment_arm(paper_profile, reference_attachment, th) == pytest.approx(la_bf, abs=1e-6)


def test_path_length_closed_states(paper_profile, reference_attachment):
    hull = taut_hull(paper_profile)
    att = reference_attachment
    # not yet wrapping: straight from D to A
    D0 = att.D(0.0)
    assert ex.path_length(paper_profile, att, 0.0) == pytest.approx(np.linalg.norm(D0 - (paper_profile.A + att.offset)), abs=1e-14)
    # fully developed: D to C plus the whole hull
    th = 145 * DEG
    assert ex.contact_state(paper_profile, att, th) == "C"
    DC = np.linalg.norm(att.D(th) - (paper_profile.C + att.offset))
    assert ex.path_length(paper_profile, att, th) == pytest.approx(DC + hull.length, abs=1e-12)


def test_hull_length_matches_convex_hull_of_samples(paper_profile):
    x = -np.expm1(np.linspace(0.0, np.log1p(-paper_profile.x_c), 200001))
    pts = np.stack([x, paper_profile.y(x)], axis=-1)
    hull = ConvexHull(pts)
    perimeter = sum(np.linalg.norm(pts[i] - pts[j]) for i, j in hull.simplices)
    chord = np.linalg.norm(paper_profile.C - paper_profile.A)
    assert taut_hull(paper_profile).length == pytest.approx(perimeter - chord, abs=1e-7)
    # the bridge at B is shorter than the step plus the skipped ellipse arc, and exists
    assert taut_hull(paper_profile).bridge is not None


def test_shapes_and_scalar_fast_path(paper_profile, reference_attachment):
    p, a = paper_profile, reference_attachment
    assert np.shape(ex.moment_arm(p, a, np.array(0.5))) == ()
    assert isinstance(ex.moment_arm(p, a, 0.5), float)
    th = np.linspace(0, 2.5, 12).reshape(3, 4)
    assert ex.moment_arm(p, a, th).shape == (3, 4)
    assert ex.tangent_point(p, a, th).shape == (3, 4, 2)
    assert ex.path_length(p, a, th).shape == (3, 4)
    assert ex.contact_state(p, a, th).shape == (3, 4)
    route = ex.Route(p, a)
    vec = ex.moment_arm(p, a, th.ravel())
    fast = [route.moment_arm(float(t)) for t in th.ravel()]
    np.testing.assert_allclose(fast, vec, rtol=0, atol=1e-15)
    np.testing.assert_allclose(route.moment_arm(th), ex.moment_arm(p, a, th))


KINDS = ("smooth", "step_out", "step_in", "kink")


@st.composite
def geometries(draw, kind=None):
    a = draw(st.floats(0.08, 0.2))
    prof = junction_profile(
        a=a, b=draw(st.floats(0.08, 0.25)), xe=a, ye=draw(st.floats(-0.03, 0.0)),
        t_b=draw(st.floats(0.35, 1.2)), R=draw(st.floats(0.05, 0.12)), x_c_frac=draw(st.floats(0.3, 0.95)),
    )
    kind = draw(st.sampled_from(KINDS)) if kind is None else kind
    d = prof.to_dict()
    if kind == "step_out":
        d["yc"] -= draw(st.floats(1e-4, 1.5e-3))  # circle raised: -yc grows
    elif kind == "step_in":
        d["yc"] += draw(st.floats(1e-4, 1.5e-3))
    elif kind == "kink":
        prof = junction_profile(a=a, b=d["b"], xe=a, ye=d["ye"], t_b=math.acos((d["x_b"] + a) / a),
                                R=d["R"], x_c_frac=0.7, normal_turn=draw(st.floats(0.005, 0.1)))
        d = prof.to_dict()
    prof = ex.ChainProfile(**d)
    att = ex.Attachment(
        c1=draw(st.floats(0.04, 0.12)), c2=draw(st.floats(0.03, 0.12)),
        c3=draw(st.floats(0.15, 0.45)), c4=draw(st.floats(0.02, 0.14)),
    )
    return prof, att, kind


_GRID_DEG = np.arange(0.0, 145.0 + 1e-9, 0.25)


def _valid(prof, att):
    """The geometry's contact states on a 0.25 deg grid, or None where the library refuses it."""
    try:
        taut_hull(prof)
        return ex.contact_state(prof, att, _GRID_DEG * DEG)
    except ex.InputError:  # a concave kink (needs a bitangent) or D inside the profile: refused by design
        return None


@st.composite
def aimed_angles(draw, states):
    """An angle [deg] aimed at one contact state present in ``states``, half the time at its edge."""
    present = sorted(set(states.tolist()))
    target = draw(st.sampled_from(present))
    idx = np.flatnonzero(states == target)
    edges = [i for i in idx if (i > 0 and states[i - 1] != target) or (i + 1 < len(states) and states[i + 1] != target)]
    pool = edges if edges and draw(st.booleans()) else idx.tolist()
    i = draw(st.sampled_from(pool))
    # within an eighth of a step of a grid point: the state there is the grid point's (or its neighbour's)
    return float(np.clip(_GRID_DEG[i] + draw(st.floats(-0.03, 0.03)), 0.0, 145.0))


def test_closed_form_equals_brute_force_in_every_state_and_junction():
    """E and l_a against the brute-force support point, with every state and every junction kind drawn.

    The angles are aimed at the contact states (and at their edges), and the draws are counted:
    the test fails if a state or a junction kind was not exercised often enough.
    """
    seen, kinds, rejected = Counter(), Counter(), Counter()

    def check_kind(kind):
        # 60 per kind: the derandomized stream differs between a lone run and a full suite (the rarest
        # state was drawn 9 times of 120 in one suite run, 14 alone), so the counts below keep a margin
        @settings(max_examples=60, deadline=None, database=None, derandomize=True)
        @given(geometries(kind), st.data())
        def check(geom, data):
            prof, att, _ = geom
            states = _valid(prof, att)
            if states is None:
                rejected[kind] += 1
                assume(False)
            theta_deg = data.draw(aimed_angles(states))
            state = str(ex.contact_state(prof, att, theta_deg * DEG))
            seen[state] += 1
            kinds[kind] += 1
            E = ex.tangent_point(prof, att, theta_deg * DEG)
            E_bf, D = brute_force_support(prof, att, theta_deg * DEG)
            la = ex.moment_arm(prof, att, theta_deg * DEG)
            la_bf = (E_bf[0] * D[1] - E_bf[1] * D[0]) / np.linalg.norm(D - E_bf)
            assert la == pytest.approx(la_bf, abs=2e-6)
            assert np.linalg.norm(E - E_bf) < 5e-4

        check()

    for kind in KINDS:
        check_kind(kind)
    assert all(seen[s] >= 10 for s in ex.CONTACT_STATES), seen
    assert all(kinds[k] >= 40 for k in KINDS), kinds
    assert sum(rejected.values()) <= 0.2 * sum(kinds.values()), rejected


def test_virtual_work_random_geometries():
    """dL/dtheta by central differences equals l_a at 40 angles, every junction kind counted."""
    kinds, seen = Counter(), Counter()

    def check_kind(kind):
        @settings(max_examples=10, deadline=None, database=None, derandomize=True)
        @given(geometries(kind))
        def check(geom):
            prof, att, _ = geom
            if _valid(prof, att) is None:
                assume(False)
            th = np.linspace(1.0, 144.0, 40) * DEG
            la = ex.moment_arm(prof, att, th)
            h = 1e-6
            dL = (ex.path_length(prof, att, th + h) - ex.path_length(prof, att, th - h)) / (2 * h)
            np.testing.assert_allclose(dL, la, atol=1e-6)
            kinds[kind] += 1
            seen.update(str(v) for v in ex.contact_state(prof, att, th))

        check()

    for kind in KINDS:
        check_kind(kind)
    assert all(kinds[k] >= 10 for k in KINDS), kinds
    assert all(seen[s] >= 5 for s in ex.CONTACT_STATES), seen


def test_junction_kinds_build_expected_hulls(paper_profile):
    d = paper_profile.to_dict()
    assert taut_hull(paper_profile).vertex_states.tolist() == [0, 1, 2, 4]
    inward = ex.ChainProfile(**(d | dict(yc=d["yc"] + 1e-3)))
    assert inward.c0_gap < 0
    assert taut_hull(inward).vertex_states.tolist() == [0, 2, 3, 4]
    smooth = junction_profile(0.125, 0.165, 0.125, -0.015, 0.7, 0.09, 0.7)
    assert abs(smooth.c0_gap) < 1e-12 and abs(smooth.slope_jump) < 1e-9
    assert taut_hull(smooth).bridge is None


# ------------------------------------------------------------------ error paths
@pytest.mark.parametrize("theta, match", [
    (float("nan"), r"theta = nan rad"),
    (math.radians(-11.0), r"theta = -0\.19198\d* rad \(-11\.0+\d* deg\) is outside the valid range \[-10, 170\] deg"),
    (np.array([0.1, math.radians(171.0)]), r"\(171\.0+\d* deg\) is outside the valid range"),
])
def test_bad_theta_raises(paper_profile, reference_attachment, theta, match):
    with pytest.raises(ex.InputError, match=match):
        ex.moment_arm(paper_profile, reference_attachment, theta)
    with pytest.raises(ex.InputError, match=match):
        ex.Route(paper_profile, reference_attachment).moment_arm(theta if np.ndim(theta) else float(theta))


def test_D_inside_profile_raises(paper_profile):
    # D at (-0.06, 0.10) in the profile frame at theta = 0: under the chain
    att = ex.Attachment(c1=0.073, c2=0.074, c3=0.027, c4=0.014)
    with pytest.raises(ex.InputError, match=r"D lies inside the chain profile at theta = 0\.000 deg"):
        ex.moment_arm(paper_profile, att, np.array([0.0, 0.1]))
    with pytest.raises(ex.InputError, match=r"inside the chain profile at theta = 0\.000 deg"):
        ex.moment_arm(paper_profile, att, 0.0)


def test_concave_kink_is_refused():
    prof = junction_profile(0.125, 0.165, 0.125, -0.015, 0.7, 0.09, 0.7, normal_turn=-0.05)
    with pytest.raises(ex.InputError, match=r"concave kink at B .* make the profile C1 at B"):
        taut_hull(prof)


def test_bad_attachment_raises():
    with pytest.raises(ex.InputError, match=r"attachment\.c3 must be finite"):
        ex.Attachment(0.07, 0.07, float("inf"), 0.08)
