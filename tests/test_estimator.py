"""Tests of exodesign.estimator (eqs. 9-14) against the static model of exodesign.human."""

import math

import numpy as np
import pytest

from exodesign import human as h
from exodesign.checks import InputError
from exodesign.estimator import estimate_knee_torque, estimate_knee_torque_paper

G = h.GRAVITY
R = math.radians
L_FS = 0.22


@pytest.fixture(scope="module")
def man():
    return h.Subject(1.89, 100.0, "M")


def postures(rng, n):
    return (np.radians(rng.uniform(-40, 0, n)), np.radians(rng.uniform(0, 145, n)), np.radians(rng.uniform(-15, 125, n)))


def test_recovers_static_model(man, rng):
    """Fed the static model's own ground reaction and CoP, the estimate is the model's knee torque."""
    ada, kfa, hfa = postures(rng, 500)
    for payload in (0.0, 20.0):
        st = h.statics(man, ada, kfa, hfa, payload)
        est = estimate_knee_torque(man, ada, 0.0, kfa, st.ground_reaction_N, 0.0, st.cop_x, L_FS, device_mass_kg=0.0)
        assert est.tau_k == pytest.approx(st.knee_torque, abs=1e-9)
        assert est.F_rgr == pytest.approx(0.5 * st.ground_reaction_N)
        assert est.theta_kf is not None and est.theta_kf == pytest.approx(kfa)


def test_standing_by_hand(man):
    """Upright (theta_ad = 0): the knee is above the ankle, tau_k = -F_r y_cop - G_f y_fcom."""
    st = h.statics(man, 0.0, 0.0, 0.0, 20.0)
    est = estimate_knee_torque(man, 0.0, 0.0, 0.0, st.ground_reaction_N, 0.0, st.cop_x, L_FS)
    g_f = man.segment("foot").mass_kg * G
    expected = -(0.5 * st.ground_reaction_N * float(st.cop_x) - g_f * man.foot_com_x_m)
    assert float(est.tau_k) == pytest.approx(expected, rel=1e-12)
    assert float(est.tau_k) == pytest.approx(float(st.knee_torque), abs=1e-9)
    assert float(est.tau_c) == 0.0 and float(est.tau_d) == 0.0


def test_eq14_split_matches_model(man, rng):
    ada, kfa, hfa = postures(rng, 50)
    x_cop = rng.uniform(-L_FS / 2, L_FS / 2, 50)
    w = (2 * x_cop + L_FS) / (2 * L_FS)
    st = h.statics(man, ada, kfa, hfa)
    est = estimate_knee_torque(man, ada, 0.0, kfa, st.ground_reaction_N, x_cop, st.cop_x, L_FS, device_mass_kg=0.0)
    assert est.F_rgr == pytest.approx(w * st.ground_reaction_N)
    assert est.tau_k == pytest.approx(h.knee_torque(man, ada, kfa, hfa, load_fraction=w), abs=1e-9)
    full = estimate_knee_torque(man, R(-20), 0.0, R(40), 1000.0, L_FS / 2, 0.05, L_FS)
    assert float(full.F_rgr) == pytest.approx(1000.0)  # all the weight on the right foot


def test_device_term(man):
    """The device on the calf behind the knee reduces the extension demand by m_d g l_dcom sin(-theta_ad)."""
    args = (man, R(-30), 0.0, R(60), 1200.0, 0.0, 0.03, L_FS)
    bare = estimate_knee_torque(*args, device_mass_kg=0.0)
    dev = estimate_knee_torque(*args, device_mass_kg=0.85, l_dcom_m=0.15)
    assert float(dev.tau_k - bare.tau_k) == pytest.approx(-0.85 * G * 0.15 * math.sin(R(30)), rel=1e-12)
    default = estimate_knee_torque(*args)  # 0.85 kg at the calf CoM
    assert float(default.tau_d) == pytest.approx(float(bare.tau_c) * 0.85 / man.segment("shank").mass_kg)


def test_inversion_scales_every_term(man, rng):
    ada, kfa, hfa = postures(rng, 20)
    ai = np.radians(rng.uniform(-30, 30, 20))
    st = h.statics(man, ada, kfa, hfa)
    a = estimate_knee_torque(man, ada, 0.0, kfa, st.ground_reaction_N, 0.0, st.cop_x, L_FS)
    b = estimate_knee_torque(man, ada, ai, kfa, st.ground_reaction_N, 0.0, st.cop_x, L_FS)
    assert b.tau_k == pytest.approx(np.cos(ai) * a.tau_k, abs=1e-9)


def test_paper_literal_form_differs(man):
    """Eqs. 9, 12, 13 as printed: y with the posterior sign and the segment terms subtracted."""
    ada, kfa, hfa = R(-30), R(50), R(14)  # the paper's worst pose
    st = h.statics(man, ada, kfa, hfa)
    y = float(st.cop_x)
    assert y > 0.05  # CoP well ahead of the ankle, where the sign of y matters
    ours = estimate_knee_torque(man, ada, 0.0, kfa, st.ground_reaction_N, 0.0, y, L_FS)
    lit = estimate_knee_torque_paper(man, ada, 0.0, kfa, st.ground_reaction_N, 0.0, y, L_FS)
    f_r, g_f = float(ours.F_rgr), man.segment("foot").mass_kg * G
    # eq. 13: lever l_c sin(theta_ad) - y_cop instead of + y_cop
    assert float(lit.tau_gr - ours.tau_gr) == pytest.approx(-2 * f_r * y, rel=1e-12)
    # eq. 12: the foot CoM on the other side of the ankle
    assert float(lit.tau_f - ours.tau_f) == pytest.approx(2 * g_f * man.foot_com_x_m, rel=1e-12)
    # eq. 9 subtracts the segment moments that equilibrium adds
    assert float(lit.tau_k) == pytest.approx(float(lit.tau_gr - (lit.tau_d + lit.tau_c + lit.tau_f)), rel=1e-12)
    assert float(ours.tau_k) == pytest.approx(-float(ours.tau_gr + ours.tau_d + ours.tau_c + ours.tau_f), rel=1e-12)
    # so the literal form does not recover the static model (device mass 0 for both)
    lit0 = estimate_knee_torque_paper(man, ada, 0.0, kfa, st.ground_reaction_N, 0.0, y, L_FS, device_mass_kg=0.0)
    assert abs(abs(float(lit0.tau_k)) - float(st.knee_torque)) > 50.0
    # with the CoP and foot CoM below the ankle only the eq. 9 sign of the segment terms remains
    lit_y0 = estimate_knee_torque_paper(man, ada, 0.0, kfa, 1000.0, 0.0, 0.0, L_FS, device_mass_kg=0.0)
    ours_y0 = estimate_knee_torque(man, ada, 0.0, kfa, 1000.0, 0.0, 0.0, L_FS, device_mass_kg=0.0)
    assert float(lit_y0.tau_gr) == pytest.approx(float(ours_y0.tau_gr)) and float(lit_y0.tau_c) == float(ours_y0.tau_c)
    assert float(-lit_y0.tau_k - ours_y0.tau_k) == pytest.approx(
        float(2 * ours_y0.tau_c + lit_y0.tau_f + ours_y0.tau_f), rel=1e-12)
    assert float(ours_y0.tau_c) > 1.0  # the calf weight behind the knee: a real, double-counted term


@pytest.mark.parametrize("kwargs,match", [
    (dict(theta_ad=R(-45)), r"theta_ad = -45 deg is outside the valid range \[-40, 0\] deg"),
    (dict(theta_ai=R(50)), r"theta_ai = 50 deg is outside the valid range \[-45, 45\] deg"),
    (dict(theta_kf=R(150)), r"theta_kf = 150 deg is outside the valid range \[0, 145\] deg"),
    (dict(F_gr=-1.0), r"F_gr = -1 N is outside the valid range \[0, inf\] N"),
    (dict(x_cop=0.2), r"x_cop = 0.2 m is outside the valid range \[-0.11, 0.11\] m"),
    (dict(y_cop=1.5), r"y_cop = 1.5 m is outside the valid range \[-1, 1\] m"),
    (dict(l_fs=0.0), r"l_fs = 0 m is outside the valid range \[0.001, 2\] m"),
    (dict(device_mass_kg=-0.1), r"device_mass_kg = -0.1 kg is outside the valid range \[0, 20\] kg"),
    (dict(l_dcom_m=0.9), r"l_dcom_m = 0.9 m is outside the valid range \[0, 0.47"),
])
def test_errors(man, kwargs, match):
    args = dict(theta_ad=R(-20), theta_ai=0.0, theta_kf=R(40), F_gr=1000.0, x_cop=0.0, y_cop=0.05, l_fs=L_FS)
    extra = {k: kwargs.pop(k) for k in list(kwargs) if k in ("device_mass_kg", "l_dcom_m")}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        estimate_knee_torque(man, **args, **extra)
    with pytest.raises(TypeError, match="subject must be a Subject"):
        estimate_knee_torque("man", **args)


def test_scalar_estimator_equals_the_array_one(man, rng):
    """The 1 kHz scalar path (plain floats) gives the array function's numbers, device mass included."""
    from exodesign.estimator import KneeTorqueEstimator

    for m_d in (0.0, 0.85):
        est = KneeTorqueEstimator(man, L_FS, device_mass_kg=m_d)
        for _ in range(50):
            ad, ai = R(rng.uniform(-40, 0)), R(rng.uniform(-45, 45))
            F, x, y = rng.uniform(0, 2000), rng.uniform(-L_FS / 2, L_FS / 2), rng.uniform(-0.1, 0.25)
            ref = estimate_knee_torque(man, ad, ai, 0.5, F, x, y, L_FS, device_mass_kg=m_d)
            assert est(ad, ai, F, x, y) == pytest.approx(float(ref.tau_k), rel=1e-12, abs=1e-12)
    with pytest.raises(InputError, match=r"l_fs = 0 m is outside the valid range"):
        KneeTorqueEstimator(man, 0.0)
