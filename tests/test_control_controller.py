"""Tendon-force controller (eqs. 15-19) on the reference design's tables."""

import copy
import math

import numpy as np
import pytest

import exodesign as ex
from exodesign.control import CHAIN_MU, Plant, TendonForceController, simulate, wrap_angle
from exodesign.control.controller import check_design_tables

DEG = math.pi / 180


@pytest.fixture
def ctrl(reference_design):
    """The equations as printed: no low-pass on the torque estimate."""
    return TendonForceController(reference_design, assist=0.15, kp=0.5, ki=20.0, dt=1e-3, torque_filter_s=0.0)


def test_torque_low_pass_is_first_order(reference_design):
    """A step in tau_k reaches F_ref as 1 - (tau / (tau + dt))^n: the backward-Euler first-order filter."""
    c = TendonForceController(reference_design, assist=0.15, torque_filter_s=0.01)
    la = reference_design.moment_arm_m[30]
    assert c.step(10.0, 30 * DEG, 1.0).force_ref_N == pytest.approx(0.15 * 10.0 / la)  # starts at the first value
    for n in range(1, 31):
        f = c.step(110.0, 30 * DEG, 1.0 + n * 1e-3).force_ref_N
    expected = 10.0 + 100.0 * (1.0 - (0.01 / 0.011) ** 30)
    assert f == pytest.approx(0.15 * expected / la, rel=1e-12)


def test_force_reference_eq15(ctrl, reference_design):
    for deg in (10.0, 37.0, 90.0, 140.0):  # table nodes: the table is the exact moment arm
        out = ctrl.step(100.0 + deg, deg * DEG, 0.0)
        la = ex.moment_arm(reference_design.profile, reference_design.attachment, deg * DEG)
        assert out.moment_arm_m == pytest.approx(la, abs=1e-15)
        # eq. 15, below the cap that keeps the knee side under 90 % of over_force (capstan, exact wrap)
        cap = 0.9 * 400.0 / math.exp(CHAIN_MU * float(wrap_angle(reference_design.profile, reference_design.attachment,
                                                                 deg * DEG)))
        assert out.force_ref_N == pytest.approx(min((100.0 + deg) * 0.15 / la, cap), rel=1e-12)
        assert out.state == "run" and out.fault_kind is None


def test_moment_arm_sources_agree(reference_design):
    th = np.linspace(1.0, 144.0, 57) * DEG  # between table nodes
    exact = ex.moment_arm(reference_design.profile, reference_design.attachment, th)
    for src, tol in (("table", 1e-4), ("poly", 1.5e-3), ("exact", 1e-15)):
        c = TendonForceController(reference_design, moment_arm=src)
        assert max(abs(c.la(t) - e) for t, e in zip(th, exact)) <= tol


def test_feedforward_eq17_and_pi_eq18_19(ctrl):
    el = ctrl.elastic
    gain = el.l0_m / ctrl.pulley_radius_m
    out = ctrl.step(100.0, 60 * DEG, 0.0)
    y_ref = float(el.elongation(out.force_ref_N))
    assert out.theta_ff == pytest.approx(y_ref * gain, rel=1e-12)
    err = y_ref * gain  # F_lc = 0
    assert out.theta_fb == pytest.approx(0.5 * err + 20.0 * err * 1e-3, rel=1e-12)
    ctrl.reset()
    out = ctrl.step(100.0, 60 * DEG, out.force_ref_N)  # on target: no feedback
    assert out.theta_fb == pytest.approx(0.0, abs=1e-15)
    # eq. 16 would stretch the belt past 200 % here (without the path feedforward the path change at 60 deg
    # adds to y_ref): the command stops at the 200 % position of the exact geometry instead, flagged
    dL = float(ex.path_length(ctrl.design.profile, ctrl.design.attachment, 60 * DEG)
               - ex.path_length(ctrl.design.profile, ctrl.design.attachment, 0.0))
    assert out.theta_ff * ctrl.pulley_radius_m + dL > 2.0 * el.l0_m
    assert out.saturated and out.theta_ref == pytest.approx((2.0 * el.l0_m - dL) / ctrl.pulley_radius_m, abs=2e-4)
    ctrl.reset()
    out = ctrl.step(30.0, 10 * DEG, 0.0)
    out = ctrl.step(30.0, 10 * DEG, out.force_ref_N)  # a small force at 10 deg: eq. 16 as printed
    assert not out.saturated and out.theta_ref == pytest.approx(out.theta_ff + out.theta_fb, abs=1e-15)


def test_path_feedforward_pays_out_the_integral_of_the_moment_arm(reference_design):
    """Independent of the path-length code: by virtual work dL/dtheta = L_a, so the tendon the pulley must
    pay out between 0 and theta is the integral of the exact moment arm (trapezoids on 0.01 deg)."""
    c = TendonForceController(reference_design, assist=0.0, kp=0.0, ki=0.0, path_feedforward=True)
    rp = c.pulley_radius_m
    for deg in (20.0, 55.5, 90.0, 144.0):
        th = np.linspace(0.0, deg, int(deg * 100) + 1) * DEG
        la = ex.moment_arm(reference_design.profile, reference_design.attachment, th)
        dL = float(np.sum(0.5 * (la[1:] + la[:-1]) * np.diff(th)))
        out = c.step(0.0, deg * DEG, 0.0)
        assert out.theta_ff < 0.0  # flexing: pay out, never reel in
        assert -out.theta_ff * rp == pytest.approx(dL, abs=2e-5)  # the 1-deg table: 20 um


def test_clamps_force_reference(reference_design):
    c = TendonForceController(reference_design, assist=1.0, torque_filter_s=0.0)
    out = c.step(1e3, 60 * DEG, 0.0)
    cap = 0.9 * 400.0 / math.exp(CHAIN_MU * float(wrap_angle(reference_design.profile, reference_design.attachment,
                                                             60 * DEG)))
    assert out.saturated and out.force_ref_N == pytest.approx(min(c.force_limit_N, cap))
    assert c.force_limit_N == pytest.approx(min(400.0, c.elastic.force_max_N))
    out = c.step(1e3, 0.0, 0.0)  # straight knee: no wrap, the force limit itself
    assert out.saturated and out.force_ref_N == pytest.approx(min(c.force_limit_N, 360.0))
    out = c.step(-50.0, 60 * DEG, 0.0)  # the knee needs flexion: a tendon cannot push
    assert not out.saturated and out.force_ref_N == 0.0 and out.theta_ff == 0.0


def test_closed_loop_pi_and_path_feedforward_on_the_ideal_plant(reference_design):
    """On a plant with no disturbance but the path change, feeding the path change forward leaves the PI
    loop little to do; without the PI loop the path change stretches the belt uncorrected."""
    opts = dict(stale_s=None, friction_compensation=False, torque_filter_s=0.0)
    runs = {name: simulate(reference_design, "squat", plant=Plant.ideal(), duration_s=5.0,
                           controller=dict(opts, path_feedforward=pf, kp=kp, ki=ki))
            for name, pf, kp, ki in (("pi", False, 0.5, 20.0), ("ff", False, 0.0, 0.0), ("pf", True, 0.5, 20.0))}
    rms = {k: r.metrics["force_rms_pct"] for k, r in runs.items()}
    assert rms["pf"] < rms["pi"] / 3 and rms["pf"] < 1.0
    assert rms["ff"] > 10 * rms["pi"] or runs["ff"].fault_kind == "over_elongation"
    r = runs["pf"]
    la = np.interp(np.degrees(r.theta_kf_rad), reference_design.theta_deg, reference_design.moment_arm_m)
    np.testing.assert_allclose(r.force_ref_N, np.clip(0.15 * r.tau_k_Nm / la, 0, None), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(assist=1.5), r"assist = 1\.5 is outside the valid range \[0, 1\]"),
    (dict(dt=0.0), r"dt = 0 s is outside"),
    (dict(moment_arm="spline"), r"moment_arm = 'spline' must be one of"),
    (dict(force_limit_N=900.0), r"force_limit_N = 900 N is outside"),
    (dict(stale_s=0.0), r"stale_s = 0 s is outside"),
])
def test_bad_settings(reference_design, kwargs, match):
    with pytest.raises(ex.InputError, match=match):
        TendonForceController(reference_design, **kwargs)


@pytest.mark.parametrize("field, index, value, match", [
    ("moment_arm_m", 37, math.nan, r"moment_arm_table\.moment_arm_m\[37\] = nan is not finite"),
    ("moment_arm_m", 3, math.inf, r"moment_arm_m\[3\] = inf is not finite"),
    ("moment_arm_m", 5, -0.01, r"moment_arm_m\[5\] = -0\.01 m is outside the valid range \(0, 0\.5\] m"),
    ("theta_deg", 10, 9.0, r"theta_deg is not strictly increasing at entry 10"),
    ("theta_deg", 0, math.nan, r"theta_deg\[0\] = nan is not finite"),
])
def test_a_bad_table_is_refused_before_any_force_reference(reference_design, field, index, value, match):
    """Issue 8 sec. 4: a NaN in the moment-arm table must never give force_ref = nan."""
    arr = np.array(getattr(reference_design, field), dtype=float)
    arr[index] = value
    with pytest.raises(ex.InputError, match=rf"design '.*': moment_arm_table\.{field}"):  # the record refuses it ...
        reference_design.replace(**{field: arr})
    bad = copy.copy(reference_design)  # ... and the controller too, for a record corrupted in memory
    object.__setattr__(bad, field, arr)
    with pytest.raises(ex.InputError, match=match):
        check_design_tables(bad)
    with pytest.raises(ex.InputError, match=match):
        TendonForceController(bad)


def test_a_bad_eq6_fit_is_refused(reference_design):
    poly = np.array(reference_design.moment_arm_poly_deg, dtype=float)
    poly[2] = math.nan
    with pytest.raises(ex.InputError, match=r"moment_arm_poly_deg = .* has a non-finite coefficient"):
        TendonForceController(reference_design.replace(moment_arm_poly_deg=poly), moment_arm="poly")


def test_la_outside_the_table_is_an_input_error(ctrl):
    with pytest.raises(ex.InputError, match=r"theta_kf = 150 deg is outside the design's table range \[0, 145\] deg"):
        ctrl.la(150 * DEG)


def test_knee_slightly_past_the_table_is_clamped_not_a_fault(ctrl, reference_design):
    """IMU bias puts a straight knee at -0.5 deg: within 5 deg of the table the angle is clamped."""
    out = ctrl.step(50.0, -0.5 * DEG, 0.0)
    assert out.state == "run" and out.moment_arm_m == pytest.approx(reference_design.moment_arm_m[0])


def test_lag_s_finds_a_known_delay_through_a_gain_and_an_offset():
    from exodesign.control.simulate import lag_s

    t = np.arange(0.0, 6.0, 1e-3)
    ref = np.sin(2 * np.pi * t / 3.0) + 0.3 * np.sin(2 * np.pi * t / 0.7)
    x = 1.3 * np.interp(t - 0.037, t, ref) + 2.0
    assert lag_s(x, ref, 1e-3) == pytest.approx(0.037, abs=1e-12)
    assert lag_s(ref, ref, 1e-3) == 0.0


def test_delay_is_measured_against_the_true_reference(reference_design):
    """Review finding 6: the sensors' delay shows in estimate_delay_s (eqs. 9-14 on the delayed sensors
    against the true knee torque), and delay_s is the knee torque's lag behind P max(tau_k, 0), tau_k true."""
    from exodesign.control.simulate import lag_s

    d = {s: simulate(reference_design, "squat", duration_s=5.0, plant=Plant(sensor_delay_s=s)) for s in (0.0, 0.01)}
    assert d[0.0].metrics["estimate_delay_s"] == pytest.approx(0.0, abs=1e-3)
    assert d[0.01].metrics["estimate_delay_s"] == pytest.approx(0.01, abs=1e-3)
    r = d[0.01]
    ref = 0.15 * np.maximum(r.tau_k_Nm, 0.0)  # computed here from the cycle's true torque
    assert r.metrics["delay_s"] == lag_s(r.torque_Nm, ref, 1e-3)
