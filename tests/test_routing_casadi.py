"""The CasADi twin equals the NumPy routing and has exact derivatives."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.special import ellipeinc

import exodesign as ex
from exodesign.routing_casadi import ATTACHMENT_FIELDS, PROFILE_FIELDS, ellipe_inc, routing_function

from conftest import junction_profile

DEG = np.pi / 180


@pytest.fixture(scope="module")
def fn():
    return routing_function()


def _eval(fn, profile, att, th):
    F = fn.map(th.size)
    out = F([profile.to_dict()[k] for k in PROFILE_FIELDS], [att.to_dict()[k] for k in ATTACHMENT_FIELDS], th.reshape(1, -1))
    return [np.array(o) for o in out]


def test_ellipe_inc_equals_scipy():
    phi, m = ca.SX.sym("phi"), ca.SX.sym("m")
    f = ca.Function("f", [phi, m], [ellipe_inc(phi, m)])
    for ph in np.linspace(0.01, np.pi, 17):
        for mm in (-3.0, -0.5, 0.0, 0.43, 0.9, 0.99):
            assert float(f(ph, mm)) == pytest.approx(ellipeinc(ph, mm), abs=1e-14)


def test_casadi_equals_numpy_on_reference(fn, paper_profile, reference_attachment):
    th = np.linspace(0, 145, 1451) * DEG
    E, la, L, state = _eval(fn, paper_profile, reference_attachment, th)
    r = ex.route(paper_profile, reference_attachment, th, with_length=True)
    assert set(r.state_names) == set(ex.CONTACT_STATES)
    np.testing.assert_allclose(E.T, r.E, rtol=0, atol=1e-12)
    np.testing.assert_allclose(la.ravel(), r.moment_arm, rtol=0, atol=1e-12)
    np.testing.assert_allclose(L.ravel(), r.path_length, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(state.ravel(), r.state)


@settings(max_examples=25, deadline=None)
@given(
    a=st.floats(0.08, 0.2), b=st.floats(0.08, 0.25), t_b=st.floats(0.35, 1.2), R=st.floats(0.05, 0.12),
    step=st.sampled_from([0.0, 8e-4, -8e-4]),
)
def test_casadi_equals_numpy_random(fn, a, b, t_b, R, step):
    prof = junction_profile(a, b, a, -0.01, t_b, R, 0.8)
    prof = ex.ChainProfile(**(prof.to_dict() | dict(yc=prof.yc - step)))
    att = ex.Attachment(0.08, 0.07, 0.3, 0.08)
    th = np.linspace(0, 145, 146) * DEG
    try:
        r = ex.route(prof, att, th, with_length=True)
    except ex.InputError:
        assume(False)  # a geometry where D enters the chain: nothing to compare
    E, la, L, state = _eval(fn, prof, att, th)
    np.testing.assert_allclose(la.ravel(), r.moment_arm, rtol=0, atol=1e-12)
    np.testing.assert_allclose(L.ravel(), r.path_length, rtol=0, atol=1e-12)
    np.testing.assert_allclose(E.T, r.E, rtol=0, atol=1e-12)


def test_casadi_gradient_matches_finite_differences(paper_profile, reference_attachment):
    P = ca.SX.sym("P", 9)
    A = ca.SX.sym("A", 4)
    th = ca.SX.sym("th")
    f = routing_function()
    la = f(P, A, th)[1]
    g = ca.Function("g", [P, A, th], [la, ca.gradient(la, ca.vertcat(P, A, th))])
    # Table I puts A at the ellipse vertex (xe = a), where A's height, and so the
    # expression graph, has an infinite derivative in xe and a (a square root at 0).
    # Check the other 12 there, and all 14 on a profile with A just off the vertex.
    p_tab = np.array([paper_profile.to_dict()[k] for k in PROFILE_FIELDS])
    a0 = np.array([reference_attachment.to_dict()[k] for k in ATTACHMENT_FIELDS])
    grad_tab = np.array(g(p_tab, a0, 60 * DEG)[1]).ravel()
    assert np.isnan(grad_tab[[3, 5]]).all() and np.isfinite(np.delete(grad_tab, [3, 5])).all()
    p0 = p_tab.copy()
    p0[3] = 0.1249
    for t in (20 * DEG, 60 * DEG, 100 * DEG):  # ellipse, circle, circle
        val, grad = (np.array(v).ravel() for v in g(p0, a0, t))
        x0 = np.concatenate([p0, a0, [t]])
        h = 1e-7
        for i in range(x0.size):
            xp, xm = x0.copy(), x0.copy()
            xp[i] += h
            xm[i] -= h
            fp = float(g(xp[:9], xp[9:13], xp[13])[0])
            fm = float(g(xm[:9], xm[9:13], xm[13])[0])
            assert grad[i] == pytest.approx((fp - fm) / (2 * h), abs=1e-6)
        # dL/dtheta of the symbolic path length is the moment arm too
        Lfun = ca.Function("L", [th], [ca.jacobian(f(p0, a0, th)[2], th)])
        assert float(Lfun(t)) == pytest.approx(val[0], abs=1e-12)
