"""The Fig. 10 cycles from the human model, and the closed loop on them (estimator -> eq. 15 -> eqs. 16-19 -> plant)."""

import math

import numpy as np
import pytest

import exodesign as ex
from exodesign import human as h
from exodesign.control import CYCLES, Plant, simulate, synthesize_cycle

MAN = h.Subject(1.89, 100.0, "M")  # the paper's subject


@pytest.mark.parametrize("name", CYCLES)
@pytest.mark.parametrize("payload", [0.0, 10.0])
def test_cycle_signals_give_back_the_true_knee_torque(name, payload):
    """Eqs. 9-14 fed the cycle's own IMU and force-plate signals recover the model's knee torque; the
    per-foot forces add up to the weight, the CoP is the ground projection of the whole-body CoM."""
    c = synthesize_cycle(MAN, name, payload, dt=0.002)
    est = ex.estimate_knee_torque(MAN, c.theta_ad, c.theta_ai, c.theta_kf, c.F_gr_N, c.x_cop_m, c.y_cop_m, c.l_fs_m,
                                  device_mass_kg=0.0)
    np.testing.assert_allclose(est.tau_k, c.tau_k_Nm, atol=1e-9)
    np.testing.assert_allclose(c.F_right_N + c.F_left_N, (MAN.model_mass_kg + payload) * h.GRAVITY, rtol=1e-12)
    com = h.segment_points(MAN, c.theta_ad, c.theta_kf, c.theta_hf, payload)["com"]
    np.testing.assert_allclose(c.y_cop_m, com[..., 0], atol=1e-12)  # the CoP reported is the statics' own
    for a, (lo, hi) in ((c.theta_ad, h.ADA_RANGE_DEG), (c.theta_kf, h.KFA_RANGE_DEG), (c.theta_hf, h.HFA_RANGE_DEG)):
        assert np.all((np.degrees(a) >= lo - 1e-9) & (np.degrees(a) <= hi + 1e-9))
    assert c.t[0] == 0.0 and np.degrees(c.theta_kf[[0, -1]]) == pytest.approx([0.0, 0.0], abs=1e-9)


def test_the_cycles_look_like_fig10():
    sq, sw, sh = (synthesize_cycle(MAN, n, 0.0, dt=0.01) for n in CYCLES)
    # 1: the CoP "nearly constant", the knee to 90 deg twice
    assert np.ptp(sq.y_cop_m) < 1e-4 and np.degrees(sq.theta_kf.max()) == pytest.approx(90.0, abs=0.1)
    # 2: KFA and ADA held while the CoP moves fore and aft
    mid = (sw.t > 2) & (sw.t < 8)
    assert np.ptp(sw.theta_kf[mid]) < 1e-12 and np.ptp(sw.theta_ad[mid]) < 1e-12 and np.ptp(sw.y_cop_m[mid]) > 0.05
    # 3: the weight shifts between the feet, 10 % to 90 % on the right
    assert sh.load_fraction.min() == pytest.approx(0.1, abs=0.01) and sh.load_fraction.max() == pytest.approx(0.9, abs=0.01)
    assert np.ptp(sh.y_cop_m) < 1e-4


def test_the_payload_as_the_paper_saw_it():
    """Sec. IV-B: with the 10 kg payload the cycle-1 torque is nearly equal; in cycle 2 its maximum is higher
    and its minimum lower; in cycle 3 it is generally lower (the payload stays in front of the knee)."""
    t0, t10 = ({n: synthesize_cycle(MAN, n, p, dt=0.01).tau_k_Nm for n in CYCLES} for p in (0.0, 10.0))
    assert abs(t10["squat"].max() - t0["squat"].max()) / t0["squat"].max() < 0.1
    assert t10["sway"].max() > t0["sway"].max() and t10["sway"].min() < t0["sway"].min()
    assert t10["shift"].mean() < t0["shift"].mean() and t10["shift"].max() < t0["shift"].max()


def test_bad_cycle():
    with pytest.raises(ex.InputError, match=r"cycle = 'jog' is not one of \('squat', 'sway', 'shift'\)"):
        synthesize_cycle(MAN, "jog")
    with pytest.raises(ex.InputError, match=r"payload_kg = -1 kg is outside the valid range"):
        synthesize_cycle(MAN, "squat", -1.0)


@pytest.fixture(scope="module")
def squat(reference_design):
    return simulate(reference_design, "squat", 0.15, 0.0, seed=1)


def test_simulate_result_arrays_and_metrics(squat):
    r = squat
    n = r.t.size
    for name in ("force_ref_N", "force_N", "torque_ref_Nm", "torque_Nm", "theta_kf_rad", "motor_rad",
                 "belt_elongation", "state"):
        assert getattr(r, name).shape == (n,)
    assert set(r.metrics) >= {"force_rms_pct", "torque_rms_pct", "delay_s", "saturated_s", "max_belt_elongation"}
    # the metrics recomputed from the arrays by hand
    rms = np.sqrt(np.mean((r.force_N - r.force_ref_N) ** 2)) / r.force_ref_N.max() * 100
    assert r.metrics["force_rms_pct"] == pytest.approx(rms, rel=1e-12)
    tref = 0.15 * np.maximum(r.tau_k_Nm, 0)
    np.testing.assert_array_equal(r.torque_ref_Nm, tref)
    assert r.metrics["torque_rms_pct"] == pytest.approx(np.sqrt(np.mean((r.torque_Nm - tref) ** 2)) / tref.max() * 100)
    assert r.metrics["max_belt_elongation"] == r.belt_elongation.max()
    assert 0.0 <= r.metrics["delay_s"] <= 0.05
    csv = r.to_csv().splitlines()
    assert len(csv) == n + 1 and csv[0].endswith(",state") and csv[1].endswith(",run")


def test_squat_meets_the_targets_on_the_realistic_plant(squat):
    """Issue 10's targets (reference design, 15 %): force within 3 %, torque at the knee within 5 %."""
    assert squat.fault_kind is None
    assert squat.metrics["force_rms_pct"] <= 3.0
    assert squat.metrics["torque_rms_pct"] <= 5.0


def test_friction_compensation_is_what_brings_the_torque_in(reference_design):
    """Without it the chain's capstan loss (invisible to the load cell) shows in the knee torque only."""
    off = simulate(reference_design, "squat", 0.15, 0.0, seed=1, controller=dict(friction_compensation=False))
    assert off.metrics["force_rms_pct"] <= 3.0
    assert off.metrics["torque_rms_pct"] > 6.0


def test_estimator_torque_in_the_loop(squat):
    """The loop's torque estimate, from biased and noisy sensors, stays near the true torque."""
    ok = np.isfinite(squat.tau_est_Nm)
    err = squat.tau_est_Nm[ok] - squat.tau_k_Nm[ok]
    assert np.sqrt(np.mean(err ** 2)) < 0.05 * np.max(squat.tau_k_Nm)
