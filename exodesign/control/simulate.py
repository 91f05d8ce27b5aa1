"""The closed loop: sensors -> estimator (eqs. 9-14) -> eq. 15 -> eqs. 16-19 -> plant, and its metrics.

:func:`simulate` runs one of the Fig. 10 cycles (:mod:`exodesign.control.cycles`) on a design;
:func:`simulate_signals` runs any :class:`~exodesign.control.cycles.Cycle`. The plant is a
:class:`~exodesign.control.plant.Plant` (realistic by default), the sensors are the plant's (noise,
bias, offset, delay), and faults are injected as :class:`~exodesign.control.faults.Fault`.

Metrics (``result.metrics``), over the time the controller ran (up to a fault):

* ``force_rms_pct``: RMS of the belt tension (what the load cell is loaded with) against the force
  reference, as % of the peak reference;
* ``torque_rms_pct``: RMS of the assistive torque that reaches the knee (after the chain friction)
  against ``P max(tau_k, 0)`` with the *true* knee torque (a tendon cannot push), % of its peak;
* ``delay_s``: the lag of the torque at the knee behind ``P max(tau_k, 0)`` with the true knee
  torque: the shift (0-200 ms) that minimises their RMS difference. Sensor delay, the estimator's
  filter and the actuator's lag all show in it (largest correlation over 0-200 ms, :func:`lag_s`);
* ``estimate_delay_s``: the lag of eqs. 9-14 on the (delayed, noisy) sensors behind the true knee
  torque: the sensor delay itself;
* ``saturated_s``: time with the force reference clamped at its limit or the actuator at its
  torque or speed limit;
* ``max_belt_elongation``: the largest belt elongation (fraction of l0) over the whole run, faults
  included (never clipped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..checks import InputError, check_range
from ..design import Design
from ..estimator import KneeTorqueEstimator, estimate_knee_torque
from ..human import HEIGHT_RANGE_M, Subject
from .controller import TendonForceController
from .cycles import Cycle, synthesize_cycle
from .faults import Fault
from .plant import Plant, PlantRun

__all__ = ["SimulationResult", "simulate", "simulate_signals", "PAPER_SUBJECT", "lag_s"]

#: The subject of the paper's human experiments (section IV-B): 1.89 m, 100 kg (sex: assumed male).
PAPER_SUBJECT = (1.89, 100.0, "M")
_PULL_RAMP_S = 0.02


@dataclass(frozen=True)
class SimulationResult:
    """Closed-loop time series, each (n,), and the metrics.

    Attributes
    ----------
    t : [s]
    force_ref_N : force reference the loop tracks [N]; force_N : belt tension [N]; force_lc_N : load-cell reading [N]
    torque_ref_Nm : ``P max(tau_k, 0)``, true knee torque [N m]; torque_Nm : assistive torque at the knee [N m]
    tau_k_Nm : true right-knee torque [N m]; tau_est_Nm : eqs. 9-14 from the sensors (NaN where a sensor failed) [N m]
    theta_kf_rad, theta_ad_rad, theta_ai_rad, theta_hf_rad : true joint angles [rad]
    x_cop_m, y_cop_m : CoP [m]; F_right_N, F_left_N : ground reaction per foot [N]
    theta_ref_rad : actuator reference [rad]; motor_rad : pulley position [rad]
    belt_elongation : belt elongation, fraction of l0 (not clipped; negative = slack)
    state : (n,) str, ``"run"`` or ``"fault"``
    fault_kind, fault_detail : str or None, the latched fault and what tripped it
    fault_time_s : float or None, first tick in the fault state [s]
    metrics : dict (see the module)
    cycle, assist, payload_kg : what was run
    """

    t: np.ndarray
    force_ref_N: np.ndarray
    force_N: np.ndarray
    force_lc_N: np.ndarray
    torque_ref_Nm: np.ndarray
    torque_Nm: np.ndarray
    tau_k_Nm: np.ndarray
    tau_est_Nm: np.ndarray
    theta_kf_rad: np.ndarray
    theta_ad_rad: np.ndarray
    theta_ai_rad: np.ndarray
    theta_hf_rad: np.ndarray
    x_cop_m: np.ndarray
    y_cop_m: np.ndarray
    F_right_N: np.ndarray
    F_left_N: np.ndarray
    theta_ref_rad: np.ndarray
    motor_rad: np.ndarray
    belt_elongation: np.ndarray
    state: np.ndarray
    fault_kind: str | None
    fault_detail: str | None
    fault_time_s: float | None
    metrics: dict = field(default_factory=dict)
    cycle: str = ""
    assist: float = 0.0
    payload_kg: float = 0.0

    #: the columns of :meth:`to_csv`, in order, with their units
    CSV_COLUMNS = ("t", "force_ref_N", "force_N", "force_lc_N", "torque_ref_Nm", "torque_Nm", "tau_k_Nm",
                   "tau_est_Nm", "theta_kf_rad", "theta_ad_rad", "theta_hf_rad", "x_cop_m", "y_cop_m",
                   "F_right_N", "F_left_N", "theta_ref_rad", "motor_rad", "belt_elongation")

    def to_csv(self) -> str:
        """The time series as CSV text (SI units in the column names, ``state`` last)."""
        cols = [getattr(self, c) for c in self.CSV_COLUMNS]
        lines = [",".join(self.CSV_COLUMNS + ("state",))]
        for i in range(self.t.size):
            lines.append(",".join(repr(float(c[i])) for c in cols) + "," + str(self.state[i]))
        return "\n".join(lines) + "\n"


def _subject_of(design: Design) -> Subject:
    s = design.subject
    if s:
        return Subject(s["height_m"], s["mass_kg"], s["sex"])
    return Subject(*PAPER_SUBJECT)


def _estimated_subject(true: Subject, plant: Plant) -> Subject:
    """The subject the estimator is scaled from: the true one's stature off by the plant's error
    (mirrored where it would leave ``HEIGHT_RANGE_M``)."""
    e = plant.estimator_stature_error_m
    h = true.height_m + e
    if not HEIGHT_RANGE_M[0] <= h <= HEIGHT_RANGE_M[1]:
        h = true.height_m - e
    return Subject(h, true.mass_kg, true.sex, true.heel_to_ankle_fraction)


def _delayed(x, d):
    if d <= 0:
        return x.copy()
    return np.concatenate([np.full(d, x[0]), x[:-d]])


def _metrics(r_ref, r_f, tq_ref, tq, sat, elong, running, dt, tau_est, tau_k):
    run = np.asarray(running)
    n = int(run.sum())
    out = {"max_belt_elongation": float(np.max(elong)), "saturated_s": float(np.sum(sat & run) * dt),
           "run_s": n * dt}
    if n < 2:
        return out | {"force_rms_pct": math.nan, "torque_rms_pct": math.nan, "delay_s": math.nan, "estimate_delay_s": math.nan,
                      "force_rms_N": math.nan, "torque_rms_Nm": math.nan}
    fr, f = r_ref[run], r_f[run]
    tr, t = tq_ref[run], tq[run]
    out["force_rms_N"] = float(np.sqrt(np.mean((f - fr) ** 2)))
    out["torque_rms_Nm"] = float(np.sqrt(np.mean((t - tr) ** 2)))
    out["force_rms_pct"] = 100.0 * out["force_rms_N"] / max(float(fr.max()), 1e-9)
    out["torque_rms_pct"] = 100.0 * out["torque_rms_Nm"] / max(float(tr.max()), 1e-9)
    out["delay_s"] = lag_s(t, tr, dt)
    ok = run & np.isfinite(tau_est)
    out["estimate_delay_s"] = lag_s(tau_est[ok], tau_k[ok], dt) if ok.sum() > 2 else math.nan
    return out


def lag_s(x, ref, dt: float, max_s: float = 0.2) -> float:
    """How late ``x`` follows ``ref`` [s]: the shift in [0, ``max_s``] that maximises their correlation
    coefficient (insensitive to a gain or an offset between them).

    Parameters
    ----------
    x, ref : (n,) float, on the same time grid
    dt : float, sample period [s]
    """
    x, ref = np.asarray(x, dtype=float), np.asarray(ref, dtype=float)
    n = x.size
    m = min(int(round(max_s / dt)) + 1, n // 2)
    best, k_best = -math.inf, 0
    for k in range(m):
        a, b = x[k:] - x[k:].mean(), ref[: n - k] - ref[: n - k].mean()
        den = math.sqrt(float(a @ a) * float(b @ b))
        c = float(a @ b) / den if den > 0 else -math.inf
        if c > best:
            best, k_best = c, k
    return k_best * dt if m > 0 else math.nan


def simulate_signals(design: Design, cyc: Cycle, *, assist: float = 0.15, plant: Plant | None = None, faults=(),
                     seed: int = 0, controller: dict | None = None) -> SimulationResult:
    """Run the closed loop on a synthesized cycle (see :func:`simulate` for the arguments)."""
    if not isinstance(cyc, Cycle):
        raise TypeError(f"cyc must be a Cycle, got {type(cyc).__name__}")
    plant = Plant() if plant is None else plant
    if not isinstance(plant, Plant):
        raise TypeError(f"plant must be a Plant, got {type(plant).__name__}")
    faults = tuple(faults)
    for f in faults:
        if not isinstance(f, Fault):
            raise TypeError(f"faults must be Fault objects, got {type(f).__name__}")
    t = cyc.t
    n = t.size
    dt = float(t[1] - t[0])
    opts = dict(path_feedforward=True, friction_compensation=True)
    opts.update(controller or {})
    ctrl = TendonForceController(design, assist=assist, dt=dt,
                                 estimator=KneeTorqueEstimator(_estimated_subject(cyc.subject, plant), cyc.l_fs_m,
                                                               device_mass_kg=0.0), **opts)
    rng = np.random.default_rng(seed)
    d = int(round(plant.sensor_delay_s / dt))
    b, s_imu = plant.imu_bias_rad, plant.imu_noise_rad

    def imu(x):
        return _delayed(x + b + s_imu * rng.standard_normal(n), d)

    sens = {"ada": imu(cyc.theta_ad), "aia": imu(cyc.theta_ai), "kfa": imu(cyc.theta_kf),
            "plate": _delayed(cyc.F_gr_N + plant.plate_noise_N * rng.standard_normal(n), d),
            "x_cop": _delayed(cyc.x_cop_m + plant.cop_noise_m * rng.standard_normal(n), d),
            "y_cop": _delayed(cyc.y_cop_m + plant.cop_noise_m * rng.standard_normal(n), d)}
    half = 0.5 * cyc.l_fs_m
    sens["x_cop"] = np.clip(sens["x_cop"], -half, half)  # the plate reports the CoP within the stance
    lc_noise = plant.load_cell_noise_N * rng.standard_normal(n) + plant.load_cell_offset_N
    events = {}
    lc_override = np.full(n, np.nan)
    lc_hold = np.zeros(n, dtype=bool)
    lc_nan = np.zeros(n, dtype=bool)
    for f in faults:
        k = int(math.ceil(f.at_s / dt - 1e-9))
        if k >= n:
            raise InputError(f"fault {f.kind}@{f.at_s:g}: at_s = {f.at_s:g} s is outside the run [0, {t[-1]:g}] s")
        if f.kind == "imu_nan":
            sens[f.sensor][k:] = np.nan
        elif f.kind == "out_of_range":
            if f.sensor == "load_cell":
                lc_override[k:] = f.value
            else:
                sens[f.sensor][k:] = f.value
        elif f.kind == "stale":
            if f.sensor != "load_cell":
                sens[f.sensor][k:] = sens[f.sensor][k]
            else:
                lc_hold[k:] = True
        elif f.kind == "load_cell_nan":
            lc_nan[k:] = True
        else:
            events.setdefault(k, []).append(f)
    run = PlantRun(plant, design.profile, design.attachment, cyc.theta_kf, dt, ctrl.theta0_rad)
    hist = np.zeros(n)
    rec = np.empty((n, 7))
    states = np.empty(n, dtype=object)
    sat = np.zeros(n, dtype=bool)
    pull_rate = 0.0
    pull_target = 0.0
    lc_last = 0.0
    for k in range(n):
        for f in events.get(k, ()):
            if f.kind == "actuator_stall":
                run.stalled = True
            elif f.kind == "over_force":
                pull_target = run.external_pull_m + f.value
                pull_rate = f.value / _PULL_RAMP_S
            elif f.kind == "over_elongation":
                run.stiffness_scale *= f.value
            elif f.kind == "table_corrupt":
                ctrl.corrupt_table(f.value, table=f.sensor)
        if run.external_pull_m < pull_target:
            run.external_pull_m = min(run.external_pull_m + pull_rate * dt, pull_target)
        if lc_nan[k]:
            lc = math.nan
        elif lc_hold[k]:
            lc = lc_last
        elif not math.isnan(lc_override[k]):
            lc = float(lc_override[k])
        else:
            lc = float((hist[k - 1 - d] if k > d else 0.0) + lc_noise[k])  # the tension after the previous tick
        lc_last = lc
        out = ctrl.tick(float(sens["ada"][k]), float(sens["aia"][k]), float(sens["kfa"][k]), float(sens["plate"][k]),
                        float(sens["x_cop"][k]), float(sens["y_cop"][k]), lc, run.theta_m)
        run.step(k, out.theta_ref)
        hist[k] = run.force_N
        rec[k] = (out.force_ref_N, run.force_N, lc, run.knee_torque(k), out.theta_ref, run.theta_m, run.elongation)
        states[k] = out.state
        sat[k] = out.saturated or run.saturated
    states = states.astype(str)
    torque_ref = assist * np.maximum(cyc.tau_k_Nm, 0.0)
    tau_est = np.full(n, np.nan)
    ok = np.all(np.isfinite([sens[s] for s in ("ada", "aia", "kfa", "plate", "x_cop", "y_cop")]), axis=0)
    ok &= (np.degrees(sens["kfa"]) >= 0) & (np.degrees(sens["kfa"]) <= 145) & (np.degrees(sens["ada"]) >= -40)
    ok &= (np.degrees(sens["ada"]) <= 0) & (np.abs(np.degrees(sens["aia"])) <= 45) & (sens["plate"] >= 0)
    ok &= np.abs(sens["y_cop"]) <= 1.0
    if np.any(ok):
        tau_est[ok] = estimate_knee_torque(ctrl.estimator.subject, sens["ada"][ok], sens["aia"][ok], sens["kfa"][ok],
                                           sens["plate"][ok], sens["x_cop"][ok], sens["y_cop"][ok], cyc.l_fs_m,
                                           device_mass_kg=0.0).tau_k
    running = states == "run"
    fault_t = None if running.all() else float(t[int(np.argmax(~running))])
    metrics = _metrics(rec[:, 0], rec[:, 1], torque_ref, rec[:, 3], sat, rec[:, 6], running, dt, tau_est, cyc.tau_k_Nm)
    return SimulationResult(
        t=t, force_ref_N=rec[:, 0], force_N=rec[:, 1], force_lc_N=rec[:, 2], torque_ref_Nm=torque_ref,
        torque_Nm=rec[:, 3], tau_k_Nm=cyc.tau_k_Nm, tau_est_Nm=tau_est, theta_kf_rad=cyc.theta_kf,
        theta_ad_rad=cyc.theta_ad, theta_ai_rad=cyc.theta_ai, theta_hf_rad=cyc.theta_hf, x_cop_m=cyc.x_cop_m,
        y_cop_m=cyc.y_cop_m, F_right_N=cyc.F_right_N, F_left_N=cyc.F_left_N, theta_ref_rad=rec[:, 4],
        motor_rad=rec[:, 5], belt_elongation=rec[:, 6], state=states, fault_kind=ctrl.fault_kind,
        fault_detail=ctrl.fault_detail or None, fault_time_s=fault_t, metrics=metrics, cycle=cyc.name,
        assist=assist, payload_kg=cyc.payload_kg)


def simulate(design: Design, cycle: str = "squat", assist: float = 0.15, payload_kg: float = 0.0,
             plant: Plant | None = None, faults=(), seed: int = 0, dt: float = 0.001, *,
             subject: Subject | None = None, duration_s: float = 10.0, controller: dict | None = None
             ) -> SimulationResult:
    """Simulate one Fig. 10 cycle on ``design`` in closed loop.

    Parameters
    ----------
    design : Design
    cycle : str, ``"squat"``, ``"sway"`` or ``"shift"``
    assist : float, compensation level P as a fraction, 0-1 (the paper's experiments: 0.15)
    payload_kg : float, payload in the hands [kg] (the paper: 0 and 10)
    plant : Plant or None, the simulated device (default :class:`Plant`: realistic)
    faults : iterable of Fault, injected faults
    seed : int, seed of the sensor noise
    dt : float, control period [s] (1 kHz: 0.001)
    subject : Subject or None, default the design's subject, else the paper's (1.89 m, 100 kg)
    duration_s : float, cycle length [s]
    controller : dict or None, keyword arguments for :class:`TendonForceController` (defaults:
        ``path_feedforward=True, friction_compensation=True``, gains kp 1, ki 100/s)

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        For an argument outside its range.
    """
    if not isinstance(design, Design):
        raise TypeError(f"design must be a Design, got {type(design).__name__}")
    assist = check_range("assist", assist, 0.0, 1.0)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed = {seed!r} must be an integer")
    subject = _subject_of(design) if subject is None else subject
    cyc = synthesize_cycle(subject, cycle, payload_kg, dt=dt, duration_s=duration_s)
    return simulate_signals(design, cyc, assist=assist, plant=plant, faults=faults, seed=int(seed),
                            controller=controller)
