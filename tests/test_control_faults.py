"""Every fault of issue 10 drops the controller to its safe state within one tick, latched until reset()."""

import math

import numpy as np
import pytest

import exodesign as ex
from exodesign.control import CHAIN_MU, FAULT_KINDS, Fault, Plant, wrap_angle, TendonForceController, parse_fault, plant_belt_force, simulate

DEG = math.pi / 180
AT = 2.2  # s: the second squat of a 6 s run, knee at 50 deg and flexing


@pytest.fixture(scope="module")
def runs(reference_design):
    """One 6 s squat per fault kind (plus the healthy run), realistic plant, seeded."""
    out = {None: simulate(reference_design, "squat", duration_s=6.0, seed=3)}
    for kind in FAULT_KINDS:
        out[kind] = simulate(reference_design, "squat", duration_s=6.0, seed=3, faults=[Fault(kind, AT)])
    return out


def _first_fault(r):
    return int(np.argmax(r.state == "fault"))


def _check_safe_and_latched(r, design):
    j = _first_fault(r)
    assert r.state[j - 1] == "run" and np.all(r.state[j:] == "fault")  # latched to the end
    assert np.all(r.force_ref_N[j:] == 0.0)
    assert np.all(np.isfinite(r.theta_ref_rad))  # nothing non-finite ever reached the actuator
    c = TendonForceController(design)
    step = np.diff(r.theta_ref_rad[j - 1:])
    assert np.all(step <= 1e-12)  # towards the slack position: never reels in
    assert np.all(step >= -c.safe_speed_rad_s * 1e-3 - 1e-12)  # at a bounded speed
    return j


def test_healthy_run_has_no_fault(runs):
    r = runs[None]
    assert np.all(r.state == "run") and r.fault_kind is None and r.fault_time_s is None


@pytest.mark.parametrize("kind", ["load_cell_nan", "imu_nan", "out_of_range", "table_corrupt"])
def test_a_bad_value_trips_in_the_tick_it_arrives(runs, reference_design, kind):
    r = runs[kind]
    j = _check_safe_and_latched(r, reference_design)
    k = int(round(AT / 1e-3))
    assert j == k, f"{kind}: fault at tick {j}, injected at {k}"
    assert r.fault_kind == kind and r.fault_time_s == pytest.approx(AT)


def test_stale_trips_after_stale_s(runs, reference_design):
    r = runs["stale"]
    j = _check_safe_and_latched(r, reference_design)
    k = int(round(AT / 1e-3))
    assert r.fault_kind == "stale"
    assert np.all(r.force_lc_N[k:j] == r.force_lc_N[k - 1])  # the load cell did repeat itself
    assert j - k == pytest.approx(100, abs=1)  # stale_s = 0.1 s


def test_over_force_trips_the_tick_the_knee_side_may_pass_the_limit(runs, reference_design):
    """The knee side carries up to exp(mu phi) times the load cell (capstan, the paper's mu, the wrap from the
    geometry): the trip comes the tick the load cell times that factor passes 400 N, before the load cell does."""
    r = runs["over_force"]
    j = _check_safe_and_latched(r, reference_design)
    phi = wrap_angle(reference_design.profile, reference_design.attachment, r.theta_kf_rad)
    over = np.flatnonzero(r.force_lc_N * np.exp(CHAIN_MU * phi) > 400.0)
    assert r.fault_kind == "over_force" and over.size and abs(j - over[0]) <= 1  # the IMU's 0.5 deg bias
    assert r.force_lc_N[j] < 400.0 and "knee side" in r.fault_detail


def test_over_elongation_trips_as_the_belt_passes_200_percent(runs, reference_design):
    r = runs["over_elongation"]
    j = _check_safe_and_latched(r, reference_design)
    assert r.fault_kind == "over_elongation"
    assert r.belt_elongation[j - 2] < 2.0 + 0.05 and r.belt_elongation[j - 1] > 2.0 - 0.1
    assert np.all(r.belt_elongation[: j - 2] < 2.05)


def test_actuator_stall_is_seen_and_the_belt_follows_the_path(runs, reference_design):
    r = runs["actuator_stall"]
    j = _check_safe_and_latched(r, reference_design)
    k = int(round(AT / 1e-3))
    assert r.fault_kind == "actuator_stall"
    assert np.all(r.motor_rad[k:] == r.motor_rad[k])  # stalled: the motor stays where it was
    # tick i sees the previous tick's command and pulley: far from each other, and the pulley not moving
    # (flag[m] is what tick k + m sees); it trips on the 51st such tick in a row: stall_s = 50 ms, then one
    flag = np.abs(r.theta_ref_rad[k - 1:-1] - r.motor_rad[k - 1:-1]) > 0.5
    m = j - k
    assert np.all(flag[m - 50:m + 1]) and not flag[m - 51]
    # physically on: the belt elongation keeps following the path change from the geometry
    # (less the Bowden cable's compliance, 50 N/mm, which acts on the previous tick's tension)
    # (the plant's geometry: the design's with the plant's donning offset of D)
    L = ex.path_length(reference_design.profile, Plant().attachment(reference_design.attachment), r.theta_kf_rad[j:])
    y, F = r.belt_elongation[j:], r.force_N[j - 1:-1]
    assert y - y[0] == pytest.approx((L - L[0] - (F - F[0]) / 50e3) / 0.055, abs=1e-6)
    assert np.max(y) > 1.5  # what the mechanical fuse must take
    assert r.metrics["max_belt_elongation"] == pytest.approx(float(np.max(r.belt_elongation)))


def test_reset_clears_the_latch(reference_design):
    c = TendonForceController(reference_design, assist=0.15)
    assert c.step(50.0, 30 * DEG, math.nan).state == "fault"
    assert c.step(50.0, 30 * DEG, 10.0).state == "fault"  # latched: good readings do not clear it
    assert c.fault_kind == "load_cell_nan" and "load cell = nan" in c.fault_detail
    c.reset()
    out = c.step(50.0, 30 * DEG, 10.0)
    assert out.state == "run" and out.force_ref_N > 0


@pytest.mark.parametrize("args, kind", [
    ((50.0, 30 * DEG, math.nan), "load_cell_nan"),
    ((50.0, math.nan, 10.0), "imu_nan"),
    ((math.nan, 30 * DEG, 10.0), "out_of_range"),
    ((50.0, 30 * DEG, -300.0), "out_of_range"),
    ((50.0, 160 * DEG, 10.0), "out_of_range"),
    ((50.0, 30 * DEG, 450.0), "over_force"),
    ((50.0, 30 * DEG, 10.0, math.inf), "out_of_range"),
    ((50.0, 30 * DEG, 10.0, 5.5), "over_elongation"),
    ((50.0, 30 * DEG, 10.0, 20.0), "out_of_range"),  # past where the pulley can be: a broken encoder
    ((50.0, 30 * DEG, 10.0, -1e308), "out_of_range"),
])
def test_next_tick_after_a_bad_reading(reference_design, args, kind):
    c = TendonForceController(reference_design, assist=0.15)
    c.step(50.0, 30 * DEG, 5.0)
    out = c.step(*args)
    assert (out.state, out.fault_kind, out.force_ref_N) == ("fault", kind, 0.0)
    assert math.isfinite(out.theta_ref)


def test_table_corrupt_in_memory(reference_design):
    c = TendonForceController(reference_design, assist=0.15)
    assert c.step(50.0, 30 * DEG, 5.0).state == "run"
    c.corrupt_table()
    out = c.step(50.0, 30 * DEG, 5.0)
    assert (out.state, out.fault_kind, out.force_ref_N) == ("fault", "table_corrupt", 0.0)


def test_stale_by_the_controller(reference_design):
    c = TendonForceController(reference_design, assist=0.15, stale_s=0.01)
    outs = [c.step(50.0, (30 + 0.01 * i) * DEG, 5.0) for i in range(12)]
    assert [o.state for o in outs].index("fault") == 10 and c.fault_kind == "stale"


def test_imu_nan_through_the_estimator(reference_design):
    est = ex.estimator.KneeTorqueEstimator(ex.Subject(1.89, 100.0, "M"), 0.22)
    c = TendonForceController(reference_design, assist=0.15, estimator=est)
    assert c.tick(-0.2, 0.0, 0.6, 1000.0, 0.0, 0.05, 5.0).state == "run"
    out = c.tick(math.nan, 0.0, 0.6, 1000.0, 0.0, 0.05, 5.0)
    assert (out.state, out.fault_kind) == ("fault", "imu_nan")
    c.reset()
    out = c.tick(-0.2, 0.0, 0.6, math.nan, 0.0, 0.05, 5.0)
    assert (out.state, out.fault_kind) == ("fault", "out_of_range") and "force plate" in c.fault_detail


@pytest.mark.parametrize("kwargs, match", [
    (dict(kind="melt", at_s=1.0), r"fault kind = 'melt' is not one of"),
    (dict(kind="stale", at_s=-1.0), r"fault at_s = -1 s is outside the valid range"),
    (dict(kind="stale", at_s=1.0, sensor="motor"), r"fault sensor = 'motor' is not valid for 'stale'"),
    (dict(kind="over_force", at_s=1.0, value=2.0), r"over_force value = 2 m is outside"),
    (dict(kind="imu_nan", at_s=1.0, value=2.0), r"fault value = 2.0 is not used by 'imu_nan'"),
])
def test_bad_fault(kwargs, match):
    with pytest.raises(ex.InputError, match=match):
        Fault(**kwargs)


def test_parse_fault():
    assert parse_fault("stale@2.5") == Fault("stale", 2.5)
    with pytest.raises(ex.InputError, match=r"--fault = 'stale' must be KIND@SECONDS"):
        parse_fault("stale")
    with pytest.raises(ex.InputError, match=r"'soon' is not a time in seconds"):
        parse_fault("stale@soon")


# ---------------------------------------------------------------- corrupted tables (review finding 1)
TABLES = ("moment_arm", "path", "wrap", "theta", "belt")
BAD = (math.nan, math.inf, -math.inf, -1e3, -1.0, 0.0, 1e3, 0.999, 1.001, 10.0)


def _flexing(design, **kw):
    """A controller on the path and friction feedforward with the knee flexing through 30-40 deg."""
    c = TendonForceController(design, assist=0.15, path_feedforward=True, friction_compensation=True, **kw)
    for i in range(50):
        c.step(30.0, (30 + 0.2 * i) * DEG, 60.0 + 0.01 * i, None)
    return c


def _bounds(c, deg):
    """The command's independent limits at ``deg``: the slack position and the belt's 200 % (exact geometry)."""
    p, a = c.design.profile, c.design.attachment
    dL = float(ex.path_length(p, a, deg * DEG) - ex.path_length(p, a, 0.0))
    L_all = ex.path_length(p, a, np.radians(c.design.theta_deg))
    lo = -(float(L_all.max()) - float(ex.path_length(p, a, 0.0)) + 2e-3) / c.pulley_radius_m
    return lo, (2.0 * c.elastic.l0_m - dL) / c.pulley_radius_m


@pytest.mark.parametrize("table", TABLES)
@pytest.mark.parametrize("value", BAD)
def test_every_corrupted_table_trips_in_the_next_tick(reference_design, table, value):
    """Every table, every kind of bad value, all entries: the next tick is in the safe state and its command
    pays out (no reel-in, nothing non-finite), as the reviewer's wrap -1e3, path -1 and belt x10 cases."""
    c = _flexing(reference_design)
    cmd0 = c._cmd
    c.corrupt_table(value, table=table)
    out = c.step(30.0, 40.2 * DEG, 60.6, cmd0)
    assert (out.state, out.fault_kind, out.force_ref_N) == ("fault", "table_corrupt", 0.0)
    assert math.isfinite(out.theta_ref) and out.theta_ref <= cmd0


@pytest.mark.parametrize("table", ["moment_arm", "path", "wrap", "theta"])
def test_one_corrupted_entry_far_from_the_knee_is_found_by_the_scan(reference_design, table):
    """One entry at 120 deg while the knee is near 40 deg: not read, so harmless, and the checksum scan finds
    it within one pass over the table (n - 1 ticks); the command meanwhile stays within its limits."""
    c = _flexing(reference_design)
    c.corrupt_table(-1e3, table=table, index=120)
    n = len(reference_design.theta_deg)
    states = []
    for k in range(n):
        out = c.step(30.0, 40.0 * DEG, 60.0 + 0.01 * k, c._cmd)
        lo, hi = _bounds(c, 40.0)
        assert lo - 1e-9 <= out.theta_ref <= hi + 1e-9
        states.append(out.state)
    assert "fault" in states and c.fault_kind == "table_corrupt"


def test_the_command_never_asks_more_than_200_percent(reference_design):
    """The integrator wound up against a load cell reading 0 (a cut belt): the command stops where the
    belt would be at 200 % at this knee angle by the exact geometry, and says it is saturated."""
    c = TendonForceController(reference_design, assist=1.0, ki=1e4, path_feedforward=True, stale_s=None)
    for k in range(2000):
        out = c.step(200.0, 60.0 * DEG, 0.0, None)
    lo, hi = _bounds(c, 60.0)
    assert out.state == "run" and out.saturated
    assert out.theta_ref == pytest.approx(hi, abs=2e-4)  # the 1-deg path table against the exact path


@pytest.mark.parametrize("table", TABLES)
def test_table_corrupt_fault_of_every_table_in_the_loop(reference_design, table):
    r = simulate(reference_design, "squat", duration_s=4.0, seed=1, faults=[Fault("table_corrupt", 1.2, table)])
    j = _check_safe_and_latched(r, reference_design)
    assert r.fault_kind == "table_corrupt" and j == 1200


# ---------------------------------------------------------------- every input fuzzed (review findings 2 and 9)
JUNK = (math.nan, math.inf, -math.inf, 1e308, -1e308, None, "1", np.array([1.0, 2.0]), True, [0.5])
STEP_GOOD = (50.0, 30 * DEG, 60.0, 0.5)
TICK_GOOD = (-0.2, 0.0, 0.6, 1000.0, 0.0, 0.05, 60.0, 0.5)


def _fresh(design, est=None):
    c = TendonForceController(design, assist=0.15, estimator=est, path_feedforward=True, friction_compensation=True)
    return c


@pytest.mark.parametrize("i", range(4))
@pytest.mark.parametrize("junk", JUNK, ids=repr)
def test_step_never_raises_and_trips_on_any_junk_input(reference_design, i, junk):
    """The reviewer's fuzz: each argument of step() given NaN, +-inf, +-1e308, None, a string, an array, a
    bool or a list. The tick trips (a TypeError inside is ``internal``), and the command is finite and no
    further in than the last one: the last command never stands, nothing reels in."""
    c = _fresh(reference_design)
    prev = c.step(*STEP_GOOD)
    assert prev.state == "run"
    args = list(STEP_GOOD)
    args[i] = junk
    if i == 3 and junk is None:
        return  # no encoder: a legal call
    out = c.step(*args)
    assert out.state == "fault" and c.state == "fault" and out.force_ref_N == 0.0
    assert math.isfinite(out.theta_ref) and out.theta_ref < prev.theta_ref
    if junk is None or isinstance(junk, (str, list, np.ndarray, bool)):
        assert c.fault_kind == "internal" and "real number" in c.fault_detail


@pytest.mark.parametrize("i", range(8))
@pytest.mark.parametrize("junk", JUNK, ids=repr)
def test_tick_never_raises_and_trips_on_any_junk_input(reference_design, i, junk):
    est = ex.estimator.KneeTorqueEstimator(ex.Subject(1.89, 100.0, "M"), 0.22)
    c = _fresh(reference_design, est)
    prev = c.tick(*TICK_GOOD)
    assert prev.state == "run"
    args = list(TICK_GOOD)
    args[i] = junk
    if i == 7 and junk is None:
        return  # no encoder: a legal call
    out = c.tick(*args)
    assert out.state == "fault" and out.force_ref_N == 0.0
    assert math.isfinite(out.theta_ref) and out.theta_ref < prev.theta_ref


def test_an_exception_inside_trips_internal(reference_design):
    """An estimator that raises (here: a subject swapped for a wrong type in memory) trips, it does not escape."""
    est = ex.estimator.KneeTorqueEstimator(ex.Subject(1.89, 100.0, "M"), 0.22)
    c = _fresh(reference_design, est)
    c.tick(*TICK_GOOD)
    est._lc = None  # the estimator's arithmetic now raises inside the tick (memory corrupted)
    out = c.tick(*TICK_GOOD)
    assert (out.state, c.fault_kind) == ("fault", "internal") and "Error" in c.fault_detail


# ---------------------------------------------------------------- the safe state outruns the knee (review finding 5)
def test_safe_speed_outruns_the_path(runs, reference_design):
    """The safe state pays out at least as fast as the knee lengthens the path in the run (exact geometry)."""
    c = TendonForceController(reference_design)
    r = runs[None]
    rate = np.gradient(ex.path_length(reference_design.profile, reference_design.attachment, r.theta_kf_rad), 1e-3)
    assert c.safe_speed_rad_s * c.pulley_radius_m > np.max(rate)
    assert c.safe_speed_rad_s * c.pulley_radius_m >= 1.2 * max(reference_design.moment_arm_m) * 3.0 - 1e-12


@pytest.mark.parametrize("kind", [k for k in FAULT_KINDS if k != "actuator_stall"])
def test_the_belt_goes_slack_after_a_trip_as_fast_as_the_actuator_pays_out(runs, reference_design, kind):
    """After the trip the belt force falls below 5 N within the time the actuator, at its speed limit, needs
    to pay out the stretch above 5 N against the path lengthening, plus the 8 Hz position loop's ramp lag
    (2 zeta / omega = 28 ms) and 20 ms: the safe state is limited by the actuator, not by its command."""
    r = runs[kind]
    j = _first_fault(r)
    plant = Plant()
    y_grid = np.linspace(0.0, 4.0, 40001)
    f_grid = plant_belt_force(y_grid, plant.belt_stiffness_scale * (0.3 if kind == "over_elongation" else 1.0))
    y5 = float(y_grid[np.argmax(f_grid >= 5.0 / (1 + plant.belt_hysteresis))])
    L = ex.path_length(reference_design.profile, reference_design.attachment, r.theta_kf_rad)
    rate = float(np.max(np.gradient(L, 1e-3)[j:j + 1000]))
    v = plant.actuator_speed_rad_s * plant.pulley_radius_m
    pull_left = 0.15 * (1.0 - min(1.0, (r.t[j] - AT) / 0.02)) if kind == "over_force" else 0.0
    budget = ((r.belt_elongation[j] - y5) * plant.belt_l0_m + pull_left) / (v - rate) + 0.028 + 0.02
    below = np.flatnonzero(r.force_N[j:] < 5.0)
    assert below.size and below[0] * 1e-3 <= budget, f"{kind}: {below[:1] * 1e-3} s > {budget:.3f} s"
    if kind != "over_force":  # stays slack; the stumble's 0.15 m pull stays applied and, past the safe
        # position's 2 mm margin, loads the belt again as the knee flexes: only a fuse or the pull's end help
        assert np.all(r.force_N[j + below[0]:] < 5.0 + 1e-9)


# ---------------------------------------------------------------- every sensor watched (review finding 9)
@pytest.mark.parametrize("sensor", ["ada", "aia", "plate", "x_cop", "y_cop", "kfa", "load_cell"])
def test_any_frozen_sensor_trips_stale(reference_design, sensor):
    """A frozen force plate or ankle IMU froze the torque estimate unseen: now each sensor of the tick must
    change within stale_s (0.1 s), and the trip comes 100 ticks after it froze."""
    r = simulate(reference_design, "squat", duration_s=4.0, seed=2, faults=[Fault("stale", 1.5, sensor)])
    j = _check_safe_and_latched(r, reference_design)
    assert r.fault_kind == "stale" and abs(j - 1600) <= 1, (sensor, j, r.fault_detail)


@pytest.mark.parametrize("i, name", [(0, "IMU theta_ad"), (1, "IMU theta_ai"), (3, "force plate F_gr"),
                                     (4, "force plate x_cop"), (5, "force plate y_cop")])
def test_stale_tick_sensor_by_the_controller(reference_design, i, name):
    est = ex.estimator.KneeTorqueEstimator(ex.Subject(1.89, 100.0, "M"), 0.22)
    c = TendonForceController(reference_design, assist=0.15, estimator=est, stale_s=0.01)
    states = []
    for k in range(12):
        args = [-0.2 + 1e-4 * k, 1e-4 * k, 0.6 + 1e-4 * k, 1000.0 + k, 1e-4 * k, 0.05 + 1e-4 * k, 60.0 + 0.01 * k, None]
        args[i] = TICK_GOOD[i]  # this one frozen
        states.append(c.tick(*args).state)
    assert states.index("fault") == 10 and c.fault_kind == "stale" and name in c.fault_detail
