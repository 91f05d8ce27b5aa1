"""The simulated plant: its own belt, the path from the exact geometry, capstan friction, limits."""

import math

import numpy as np
import pytest

import exodesign as ex
from exodesign.control import CHAIN_MU, Plant, PlantRun, plant_belt_force, wrap_angle

DEG = math.pi / 180


def _held(design, plant, th, dt=1e-3):
    run = PlantRun(plant, design.profile, design.attachment, th, dt)
    run.stalled = True  # held: the motor does not move whatever the load
    y = np.empty(th.size)
    f = np.empty(th.size)
    for k in range(th.size):
        run.step(k, 0.0)  # the motor held at the pose where the belt is slack at 0 deg
        y[k], f[k] = run.elongation, run.force_N
    return run, y, f


def test_motor_held_knee_flexing_stretches_the_belt_by_the_path_change(reference_design):
    """First principles: flexing lengthens the tendon path (L_a = dL/dtheta > 0); with the motor held the
    belt elongation grows by dL / l0. dL by virtual work, the integral of the exact moment arm (trapezoids on
    0.1 deg), not the path_length the plant calls."""
    plant = Plant.ideal()
    th = np.linspace(0.0, 145.0, 1451) * DEG
    run, y, f = _held(reference_design, plant, th)
    la = ex.moment_arm(reference_design.profile, reference_design.attachment, th)
    L = np.concatenate([[0.0], np.cumsum(0.5 * (la[1:] + la[:-1]) * np.diff(th))])
    # the ideal plant keeps a 1e9 N/m Bowden cable (0.4 um at 400 N) and the trapezoids err by ~1e-7 m
    np.testing.assert_allclose(y, (L - L[0]) / plant.belt_l0_m, rtol=0, atol=2e-5)
    assert np.all(np.diff(y) > 0)
    # never clipped: the 209 % at 90 deg and 399 % at 145 deg
    assert y[900] == pytest.approx(2.09, abs=0.01) and y[-1] == pytest.approx(3.99, abs=0.01)
    assert f[-1] > f[900] > 0


def test_plant_belt_is_eq8_inverted_times_its_mismatch():
    """Eq. 8 evaluated forward at the plant's force gives back the elongation (second engine: np.polyval)."""
    F = np.linspace(1.0, 390.0, 50)
    Y = np.polyval(ex.elastic.PAPER_EQ8_N, F)
    assert plant_belt_force(Y) == pytest.approx(F, rel=1e-5)
    assert plant_belt_force(Y, 1.1) == pytest.approx(1.1 * F, rel=1e-5)
    assert plant_belt_force(-0.1) == 0.0
    assert plant_belt_force(3.5) > plant_belt_force(3.0) > 0  # continued past the tabulated range


def test_default_belt_differs_from_the_controllers_model():
    p = Plant()
    y = 1.5
    model = float(ex.type1_belt().force(y))
    assert float(plant_belt_force(y, p.belt_stiffness_scale)) == pytest.approx(1.1 * model, rel=1e-5)


def test_capstan_mu_from_the_papers_85_percent_at_100_deg():
    assert math.exp(-CHAIN_MU * math.radians(100.0)) == pytest.approx(0.85, rel=1e-12)
    assert CHAIN_MU == pytest.approx(0.093, abs=5e-4)


def test_wrap_angle_by_hand(reference_design):
    """The wrap is the angle between the free segment D->E and the chain's tangent at A, computed here from
    route()'s points and the ellipse's own derivative; 0 where the tendon leaves from A."""
    p, a = reference_design.profile, reference_design.attachment
    th = np.array([0.0, 30.0, 90.0, 140.0]) * DEG
    r = ex.route(p, a, th)
    # tangent of the ellipse (x+xe)^2/a^2 + (y+ye)^2/b^2 = 1 at A by implicit differentiation
    ax, ay = p.A
    gx, gy = (ax + p.xe) / p.a ** 2, (ay + p.ye) / p.b ** 2
    tang = np.array([gy, -gx]) / math.hypot(gx, gy)  # a direction along the ellipse at A
    v = (r.E - r.D) / np.linalg.norm(r.E - r.D, axis=1)[:, None]
    ang = np.degrees(np.arccos(np.abs(v @ tang)))
    w = np.degrees(wrap_angle(p, a, th))
    assert w[0] == 0.0 and r.state_names[0] == "A"
    np.testing.assert_allclose(np.minimum(w[1:], 180 - w[1:]), np.minimum(ang[1:], 180 - ang[1:]), atol=1e-9)
    assert np.all(np.diff(w) > 0)


def test_chain_friction_direction(reference_design):
    """Flexing (path lengthening) the knee side carries more than the load cell; extending, less."""
    plant = Plant.ideal().replace(chain_mu=CHAIN_MU)
    t = np.arange(0.0, 2.0, 1e-3)
    th = (60 + 20 * np.sin(np.pi * t)) * DEG
    run = PlantRun(plant, reference_design.profile, reference_design.attachment, th, 1e-3)
    run.force_N = 100.0
    k_up, k_down = 100, 1100  # flexing, extending
    la = ex.moment_arm(reference_design.profile, reference_design.attachment, th[[k_up, k_down]])
    phi = wrap_angle(reference_design.profile, reference_design.attachment, th[[k_up, k_down]])
    assert run.knee_torque(k_up) == pytest.approx(100.0 * la[0] * math.exp(CHAIN_MU * phi[0]), rel=1e-3)
    assert run.knee_torque(k_down) == pytest.approx(100.0 * la[1] * math.exp(-CHAIN_MU * phi[1]), rel=1e-3)


def test_actuator_is_second_order_and_limited(reference_design):
    """Small step: the position loop's overshoot is the second-order one for zeta 0.7 (4.6 %); a big step
    is speed limited."""
    plant = Plant.ideal().replace(actuator_speed_rad_s=1e3, actuator_torque_Nm=1e3, actuator_integral_hz=0.0)
    th = np.zeros(3000)  # straight knee, belt slack
    run = PlantRun(plant, reference_design.profile, reference_design.attachment, th, 1e-4)
    pos = []
    for k in range(th.size):
        run.step(k, -0.01)  # pay out 0.01 rad: the belt stays taut-free, no load
        pos.append(run.theta_m)
    over = -min(pos) / 0.01 - 1.0
    assert over == pytest.approx(math.exp(-math.pi * 0.7 / math.sqrt(1 - 0.49)), abs=0.01)
    plant = Plant.ideal().replace(actuator_speed_rad_s=2.0)
    run = PlantRun(plant, reference_design.profile, reference_design.attachment, th, 1e-3)
    for k in range(th.size):
        run.step(k, -10.0)
    assert run.theta_m == pytest.approx(-2.0 * 3.0, rel=0.02) and run.saturated


@pytest.mark.parametrize("kwargs, match", [
    (dict(belt_stiffness_scale=0.0), r"plant\.belt_stiffness_scale = 0 is outside the valid range"),
    (dict(sensor_delay_s=-1.0), r"plant\.sensor_delay_s = -1 is outside"),
    (dict(imu_noise_rad=float("nan")), r"plant\.imu_noise_rad must be finite"),
])
def test_bad_plant(kwargs, match):
    with pytest.raises(ex.InputError, match=match):
        Plant(**kwargs)


def _loaded(design, plant, pull_m, n=4000, dt=1e-3):
    """Motor referenced at 0, knee straight, the tendon pulled by ``pull_m`` on the knee side: the belt loads the motor."""
    run = PlantRun(plant, design.profile, design.attachment, np.zeros(n), dt)
    run.external_pull_m = pull_m
    pos = []
    for k in range(n):
        run.step(k, 0.0)
        pos.append(run.theta_m)
    return run, np.array(pos)


def test_the_actuator_feels_its_load(reference_design):
    """Review finding 4: the load acts on the motor. A PD servo (no integral) settles where its stiffness
    J w^2 balances the tendon torque at rest (no sliding, so no Bowden friction): theta_m J w^2 = -F R_p,
    F the belt's own settled tension (statics, independent of the integrator). With the integral the error
    goes back to 0; and without load (slack belt) there is none."""
    plant = Plant.ideal().replace(actuator_integral_hz=0.0)
    run, pos = _loaded(reference_design, plant, 0.08)
    k_servo = plant.actuator_inertia_kgm2 * (2 * math.pi * plant.actuator_bandwidth_hz) ** 2
    assert run.force_N > 50.0
    assert run.theta_m == pytest.approx(-run.force_N * plant.pulley_radius_m / k_servo, rel=1e-6)
    run, pos = _loaded(reference_design, Plant.ideal(), 0.08, n=8000)
    assert abs(run.theta_m) < 1e-3 and np.min(pos) < -0.1  # loaded: first pulled back, then restored
    run, pos = _loaded(reference_design, Plant.ideal(), -0.05)
    assert run.force_N == 0.0 and np.all(np.abs(pos) < 1e-12)


def test_bowden_friction_now_shows_in_the_loop(reference_design):
    """The reviewer's bow.py: Bowden mu 0 and 0.1 gave identical metrics with an ideal position source. Now
    the sheath friction loads the motor and its position error is the force loop's to correct."""
    from exodesign.control import simulate

    m = {mu: simulate(reference_design, "squat", duration_s=5.0, plant=Plant(bowden_mu=mu)).metrics for mu in (0.0, 0.3)}
    assert m[0.3]["force_rms_pct"] > 1.05 * m[0.0]["force_rms_pct"]


def test_the_plants_offset_geometry_by_virtual_work(reference_design):
    """The default plant's path (its donning offset of the chain) against the integral of its own exact moment arm,
    and not against the design's: the geometry error is real and the plant's path is consistent with it."""
    plant = Plant.ideal().replace(attachment_offset_m=Plant().attachment_offset_m)
    th = np.linspace(0.0, 145.0, 1451) * DEG
    run, y, f = _held(reference_design, plant, th)
    att = plant.attachment(reference_design.attachment)
    la = ex.moment_arm(reference_design.profile, att, th)
    L = np.concatenate([[0.0], np.cumsum(0.5 * (la[1:] + la[:-1]) * np.diff(th))])
    np.testing.assert_allclose(y, L / plant.belt_l0_m, rtol=0, atol=2e-5)
    la0 = ex.moment_arm(reference_design.profile, reference_design.attachment, th)
    L0 = np.concatenate([[0.0], np.cumsum(0.5 * (la0[1:] + la0[:-1]) * np.diff(th))])
    assert np.max(np.abs(L - L0)) > 1e-3  # millimetres of path the controller's tables do not know
