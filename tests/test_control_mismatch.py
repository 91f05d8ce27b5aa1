"""The plant is not the controller's model (review finding 3): its defaults differ, and the targets hold over
a range of mismatch around them."""

import inspect
import math

import numpy as np
import pytest

import exodesign as ex
import exodesign.control.controller as controller_module
from exodesign.control import CHAIN_MU, Plant, TendonForceController, simulate


def test_the_plants_defaults_differ_from_the_controllers(reference_design):
    """Friction, geometry (the donning offset of the chain), belt stiffness and the estimator's subject all differ."""
    p = Plant()
    c = TendonForceController(reference_design)
    assert p.chain_mu == pytest.approx(1.2 * c.chain_mu) and c.chain_mu == CHAIN_MU
    th = np.radians(reference_design.theta_deg)
    la_plant = ex.moment_arm(reference_design.profile, p.attachment(reference_design.attachment), th)
    dev = np.abs(la_plant / np.asarray(reference_design.moment_arm_m) - 1.0)
    assert 0.005 < dev.max() < 0.05  # a real, moderate geometry error
    assert p.belt_stiffness_scale != 1.0 and p.estimator_stature_error_m != 0.0
    r = simulate(reference_design, "squat", duration_s=4.0)
    assert np.nanmax(np.abs(r.tau_est_Nm - r.tau_k_Nm)) > 0.05  # the estimator is not the cycles' inverse


def test_the_controller_reads_nothing_of_the_plant():
    src = inspect.getsource(controller_module)
    assert "plant" not in src.lower()
    assert not any(getattr(v, "__module__", "").endswith(".plant") for v in vars(controller_module).values())


MISMATCH = [dict(chain_mu=0.8 * CHAIN_MU), dict(chain_mu=1.4 * CHAIN_MU), dict(attachment_offset_m=(2e-3, 0.0)),
            dict(attachment_offset_m=(-1e-3, -1e-3)), dict(estimator_stature_error_m=0.03),
            dict(estimator_stature_error_m=-0.03), dict(belt_stiffness_scale=0.9), dict(belt_stiffness_scale=1.25),
            dict(sensor_delay_s=0.005), dict(bowden_mu=0.2)]


@pytest.mark.parametrize("change", MISMATCH, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_targets_hold_over_the_mismatch_range(reference_design, change):
    """The issue's squat (10 s, two squats, P = 15 %), each parameter moved on from the (already mismatched)
    defaults: force RMS <= 3 %, torque RMS <= 5 %. (Faster squats do not meet them: see the bench.)"""
    r = simulate(reference_design, "squat", 0.15, 0.0, plant=Plant(**change))
    m = r.metrics
    assert r.fault_kind is None
    assert m["force_rms_pct"] <= 3.0 and m["torque_rms_pct"] <= 5.0, m


def test_friction_mismatch_moves_the_torque_error_not_the_force_error(reference_design):
    """The load cell cannot see the chain: a friction mismatch leaves the force error alone and grows the
    torque error with |mu_plant - mu_controller|."""
    m = {f: simulate(reference_design, "squat", duration_s=5.0, plant=Plant(chain_mu=f * CHAIN_MU)).metrics
         for f in (1.0, 1.5, 2.0)}
    assert m[2.0]["force_rms_pct"] == pytest.approx(m[1.0]["force_rms_pct"], rel=0.05)
    assert m[1.0]["torque_rms_pct"] < m[1.5]["torque_rms_pct"] < m[2.0]["torque_rms_pct"]
    assert math.isfinite(m[2.0]["torque_rms_pct"])
