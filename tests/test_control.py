"""Tendon-force controller (eqs. 15-19) on the reference design's tables."""

import math

import numpy as np
import pytest

import exodesign as ex
from exodesign.control import TendonForceController, simulate

DEG = math.pi / 180


@pytest.fixture
def ctrl(reference_design):
    return TendonForceController(reference_design, assist=0.15, kp=0.5, ki=20.0, dt=1e-3)


def test_motor_held_knee_flexing_stretches_the_belt_by_the_path_change(reference_design):
    """First principles: pulley held at 0, belt slack at full extension; flexing the knee lengthens the
    tendon path over the chain (L_a = dL/dtheta > 0) by dL, so the belt stretches by dL / l0."""
    c = TendonForceController(reference_design, assist=0.0, kp=0.0, ki=0.0)
    t = np.arange(0.0, 0.4, 1e-3)
    th = np.linspace(0.0, 40.0, t.size) * DEG  # stays below 200 % (about 83 % at 40 deg)
    r = simulate(c, t, 0.0, th)
    assert np.all(r.theta_m == 0.0)
    # the path-length change from the geometry (routing.path_length), not from the controller's table
    L = ex.path_length(reference_design.profile, reference_design.attachment, np.array([0.0, 40 * DEG]))
    dL = float(L[1] - L[0])
    assert dL > 0.04  # about 46 mm: flexing lengthens the path
    y = dL / c.elastic.l0_m
    assert r.force_N[-1] == pytest.approx(float(c.elastic.force(y)), rel=1e-9)
    assert np.all(np.diff(r.force_N) >= 0.0)  # monotone in the flexion: never slackens


def test_force_reference_eq15(ctrl, reference_design):
    for deg in (10.0, 37.0, 90.0, 140.0):  # table nodes: the table is the exact moment arm
        out = ctrl.step(100.0, deg * DEG, 0.0)
        la = ex.moment_arm(reference_design.profile, reference_design.attachment, deg * DEG)
        assert out.moment_arm_m == pytest.approx(la, abs=1e-15)
        assert out.force_ref_N == pytest.approx(100.0 * 0.15 / la, rel=1e-12)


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
    assert out.theta_ref == pytest.approx(out.theta_ff, abs=1e-15)


def test_clamps_force_reference(reference_design):
    c = TendonForceController(reference_design, assist=1.0)
    out = c.step(1e4, 60 * DEG, 0.0)
    assert out.saturated and out.force_ref_N == pytest.approx(c.force_limit_N)
    assert c.force_limit_N == pytest.approx(min(400.0, c.elastic.force_max_N))
    out = c.step(-50.0, 60 * DEG, 0.0)  # the knee needs flexion: a tendon cannot push
    assert out.saturated and out.force_ref_N == 0.0 and out.theta_ff == 0.0


def test_closed_loop_tracks_and_pi_beats_feedforward(reference_design):
    t = np.arange(0.0, 2.0, 1e-3)
    th = (60 + 30 * np.sin(np.pi * t)) * DEG
    tau = 120 + 40 * np.sin(np.pi * t)
    pi = simulate(TendonForceController(reference_design, assist=0.15), t, tau, th)
    ff = simulate(TendonForceController(reference_design, assist=0.15, kp=0.0, ki=0.0), t, tau, th)
    pf = simulate(TendonForceController(reference_design, assist=0.15, path_feedforward=True), t, tau, th)
    assert pi.rms_error_N < 3.0
    assert ff.rms_error_N > 10 * pi.rms_error_N  # without feedback the path change goes uncorrected
    assert pf.rms_error_N < pi.rms_error_N / 3  # feeding the path change forward leaves the PI little to do
    np.testing.assert_allclose(pi.force_ref_N, 0.15 * tau / np.interp(np.degrees(th), reference_design.theta_deg,
                                                                      reference_design.moment_arm_m), rtol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(assist=1.5), r"assist = 1\.5 is outside the valid range \[0, 1\]"),
    (dict(dt=0.0), r"dt = 0 s is outside"),
    (dict(moment_arm="spline"), r"moment_arm = 'spline' must be one of"),
    (dict(force_limit_N=900.0), r"force_limit_N = 900 N is outside"),
])
def test_bad_settings(reference_design, kwargs, match):
    with pytest.raises(ex.InputError, match=match):
        TendonForceController(reference_design, **kwargs)


def test_bad_step_inputs(ctrl):
    with pytest.raises(ex.InputError, match=r"theta_kf = 150 deg is outside the design's table range \[0, 145\] deg"):
        ctrl.step(10.0, 150 * DEG, 0.0)
    with pytest.raises(ex.InputError, match=r"tau_k = nan N m .* must be finite"):
        ctrl.step(float("nan"), 1.0, 0.0)
