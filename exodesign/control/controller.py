"""Tendon-force controller of section III-C (eqs. 15-19) on a design's tables, with fault handling.

From the estimated knee torque ``tau_k`` and the knee flexion ``theta_kf``::

    F_ref      = tau_k P / L_a(theta_kf)                        (eq. 15)
    theta_ff   = Y(F_ref) l0 / R_p                              (eq. 17)
    dtheta_e   = (Y(F_ref) - Y(F_lc)) l0 / R_p                  (eq. 19)
    theta_fb   = K_p dtheta_e + K_i int dtheta_e dt             (eq. 18)
    theta_ref  = theta_ff + theta_fb                            (eq. 16)

``theta_ref`` is the actuator (pulley) position reference [rad], + reeling the tendon in, 0 where
the belt is slack at ``theta0_rad``. ``L_a`` comes from the design record: the exact moment-arm
table (linear interpolation, the default), its eq. 6 fit, or the exact geometry through
:class:`exodesign.routing.Route`'s scalar fast path. The reference force is clamped to
[0, force limit] (the actuator's 400 N and the belt's range) and the integrator against wind-up;
a negative torque (the knee needs flexion) asks for no force, since a tendon cannot push.

Two extensions beyond the paper, both off by default:

* ``path_feedforward``: flexing the knee lengthens the tendon path (``L_a = dL/dtheta > 0``),
  which stretches the belt; the pulley pays that out, ``-(L(theta_kf) - L(theta0)) / R_p``.
* ``friction_compensation``: the tendon slides over the chain as the path changes, and the
  tension reaching the knee is ``F_lc exp(mu phi tanh(v / v0))`` (capstan, ``mu`` from the paper's
  85 % at 100 deg, ``phi`` the wrap angle, ``v = L_a dtheta_kf/dt``). The load cell cannot see it,
  so the loop tracks ``F_ref`` divided by that factor. It assumes the capstan law with the paper's
  ``mu``, the nominal geometry's wrap angle, and that the sliding follows the knee's velocity
  (filtered from the IMU).

Faults. Every tick checks what it is given before using it, and trips on:

* a sensor value that is not a real number, non-finite or out of range, or the pulley encoder
  outside where the pulley can be;
* any sensor (load cell, each IMU angle, each force-plate signal) repeating its value for ``stale_s``;
* the force above ``over_force_N`` on the load cell or, by the capstan bound ``exp(mu phi)``, on
  the knee side of the chain;
* the belt elongation (from the pulley encoder and the path table) above ``Y_max``;
* the pulley not following its reference (far from it and not moving) for ``stall_s`` (a frozen
  encoder looks the same);
* a table segment, the belt coefficients, a gain or a limit that differs from its checksum (the
  segment the tick reads, and one more in turn: the whole table every ``n - 1`` ticks);
* any exception inside the tick (``"internal"``).

Then, in the same tick, the controller enters its safe state: zero force reference, the pulley
driven towards the position where the belt is slack at every knee angle at ``safe_speed_rad_s``,
faster than the knee lengthens the path (never reeling in). The state is latched, with the fault's
kind, until :meth:`TendonForceController.reset`. In the run state the command is clamped between
that slack position and the position that would stretch the belt to ``Y_max`` at the knee angle.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..checks import InputError, check_positive, check_range
from ..design import Design
from ..elastic import PULLEY_RADIUS_M, ElasticElement, type1_belt
from ..estimator import KneeTorqueEstimator
from ..paper import ACTUATOR_FORCE_N
from ..routing import Route, path_length
from .chain import CHAIN_MU, wrap_angle

__all__ = ["ControlOutput", "TendonForceController", "ACTUATOR_FORCE_N", "check_design_tables"]

_SOURCES = ("table", "poly", "exact")
_THETA_MARGIN_DEG = 5.0  # a knee reading this far outside the table is a sensor fault; closer, it is clamped
_ADA_RANGE_DEG = (-55.0, 15.0)  # the human's -40..0 deg with room for IMU bias and soft tissue
_AIA_RANGE_DEG = (-45.0, 45.0)
#: The force reference keeps the knee side (load cell times the capstan bound) below this fraction of over_force.
KNEE_SIDE_CAP = 0.9
_TICK_SENSORS = ("IMU theta_ad", "IMU theta_ai", "force plate F_gr", "force plate x_cop", "force plate y_cop")


def _real(v) -> float:
    """``v`` as a float if it is a real number (int, float, numpy scalar; not a bool), else TypeError."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"a sensor value must be a real number, got {type(v).__name__} {v!r:.40}")
    return float(v)


def _horner(coef, x: float) -> float:
    acc = 0.0
    for c in coef:
        acc = acc * x + c
    return acc


def check_design_tables(design: Design) -> None:
    """Refuse a design whose controller tables hold bad values (NaN, inf, unsorted, a moment arm <= 0).

    Raises
    ------
    InputError
        Naming the table, the entry and its value.
    """
    th = np.asarray(design.theta_deg, dtype=float)
    la = np.asarray(design.moment_arm_m, dtype=float)
    if th.ndim != 1 or th.size < 2 or th.shape != la.shape:
        raise InputError(f"moment_arm_table: theta_deg and moment_arm_m must be 1-D of equal length >= 2, "
                         f"got {th.shape} and {la.shape}")
    for name, v in (("theta_deg", th), ("moment_arm_m", la)):
        bad = ~np.isfinite(v)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InputError(f"moment_arm_table.{name}[{i}] = {float(v[i])!r} is not finite")
    if np.any(np.diff(th) <= 0):
        i = int(np.argmax(np.diff(th) <= 0)) + 1
        raise InputError(f"moment_arm_table.theta_deg is not strictly increasing at entry {i} ({th[i - 1]:g} -> {th[i]:g})")
    if th[0] < 0.0 or th[-1] > 145.0:
        raise InputError(f"moment_arm_table.theta_deg spans [{th[0]:g}, {th[-1]:g}] deg, outside the knee's [0, 145] deg")
    if np.any(la <= 0.0) or np.any(la > 0.5):
        i = int(np.argmax((la <= 0.0) | (la > 0.5)))
        raise InputError(f"moment_arm_table.moment_arm_m[{i}] = {la[i]:g} m is outside the valid range (0, 0.5] m "
                         "(a tendon can only extend the knee)")
    if design.moment_arm_poly_deg is not None:
        c = np.asarray(design.moment_arm_poly_deg, dtype=float)
        if not np.all(np.isfinite(c)):
            raise InputError(f"moment_arm_poly_deg = {list(c)} has a non-finite coefficient")


class ControlOutput(NamedTuple):
    """One controller step (a named tuple: a frozen dataclass costs ~1 us more to build at 1 kHz).

    Attributes
    ----------
    theta_ref, theta_ff, theta_fb : float, actuator position reference and its parts [rad]
        (``theta_ff`` includes the path term when ``path_feedforward`` is on)
    force_ref_N : float, the load-cell force the loop tracks after clamping [N] (eq. 15, divided by
        the capstan factor when ``friction_compensation`` is on); 0 in the fault state
    moment_arm_m : float, L_a used [m] (0 in the fault state)
    saturated : bool, the force reference was clamped at its upper limit (the force limit, or 90 % of
        ``over_force_N`` on the knee side by the capstan bound), or the command at its 200 % or slack bound
    state : str, ``"run"`` or ``"fault"``
    fault_kind : str or None, the latched fault's kind
    """

    theta_ref: float
    theta_ff: float
    theta_fb: float
    force_ref_N: float
    moment_arm_m: float
    saturated: bool
    state: str = "run"
    fault_kind: str | None = None


@dataclass
class TendonForceController:
    """Feedforward + PI tendon-force controller (eqs. 15-19) for one design, failing safe.

    Parameters
    ----------
    design : Design, supplies the moment-arm table, its eq. 6 fit and the geometry
    assist : float, compensation level P as a fraction, in [0, 1]
    kp : float, proportional gain [rad/rad]; 0.5 (with ``ki``: about 80 deg of phase margin on the
        device's 8 Hz actuator position loop, crossover near 4 Hz)
    ki : float, integral gain [1/s]; 20
    dt : float, control period [s] (1 kHz in the paper)
    elastic : ElasticElement or None, the belt (default: the design's, else Type 1)
    pulley_radius_m : float, actuator output pulley radius R_p [m]
    force_limit_N : float or None, upper clamp of F_ref [N] (default min(400 N, belt capacity))
    moment_arm : str, ``"table"``, ``"poly"`` (eq. 6 form) or ``"exact"``
    path_feedforward : bool, pay out the tendon path lengthening (see the module)
    theta0_rad : float, knee flexion at which the belt is slack with the pulley at 0 [rad]
    friction_compensation : bool, divide the force reference by the chain's capstan factor
    chain_mu : float, capstan coefficient of the chain (default the paper's, 0.093)
    friction_velocity_m_s : float, sliding speed over which the friction direction reverses [m/s]
    velocity_filter_s : float, time constant of each of the two filters on the knee velocity [s]
    torque_filter_s : float, time constant of a first-order low-pass on ``tau_k`` [s] (0: none);
        0.01 (an extension: the force plate's and IMUs' noise otherwise reaches the pulley command
        through eq. 15, five times as much command noise for the same tracking)
    estimator : KneeTorqueEstimator or None, eqs. 9-14 for :meth:`tick` (sensors in, command out)
    over_force_N : float, force that trips ``over_force`` [N] (default the actuator's 400 N)
    load_cell_range_N : (float, float), valid load-cell readings [N]
    plate_max_N : float, largest valid force-plate reading [N]
    stale_s : float or None, a sensor repeating its value this long trips ``stale`` [s]; None turns
        the check off (for noise-free simulated sensors, which repeat legitimately)
    stall_rad, stall_s : float, the pulley this far from its reference [rad] this long [s], moving
        less than a fifth of ``stall_rad`` meanwhile, trips ``actuator_stall``
    safe_speed_rad_s : float or None, pulley speed towards the slack position in the fault state
        [rad/s]; None (default): fast enough to pay out at least as fast as the knee lengthens the tendon
        path, ``1.2 max(L_a) knee_speed_max_rad_s / R_p`` (19 rad/s for the paper's design). The actuator's
        own speed limit caps it physically; a slower pulley lets the belt tighten while it pays out
    knee_speed_max_rad_s : float, the fastest knee flexion the safe state must outrun [rad/s]; 3.0
        (170 deg/s: an assumption, above the knee speeds of squats and sit-to-stand, the device's tasks)
    """

    design: Design
    assist: float = 1.0
    kp: float = 0.5
    ki: float = 20.0
    dt: float = 1e-3
    elastic: ElasticElement | None = None
    pulley_radius_m: float = PULLEY_RADIUS_M
    force_limit_N: float | None = None
    moment_arm: str = "table"
    path_feedforward: bool = False
    theta0_rad: float = 0.0
    friction_compensation: bool = False
    chain_mu: float = CHAIN_MU
    friction_velocity_m_s: float = 5e-3
    velocity_filter_s: float = 0.02
    torque_filter_s: float = 0.01
    estimator: KneeTorqueEstimator | None = None
    over_force_N: float = ACTUATOR_FORCE_N
    load_cell_range_N: tuple = (-50.0, 1000.0)
    plate_max_N: float = 5000.0
    stale_s: float | None = 0.1
    stall_rad: float = 0.5
    stall_s: float = 0.05
    safe_speed_rad_s: float | None = None
    knee_speed_max_rad_s: float = 3.0
    state: str = field(default="run", init=False)
    fault_kind: str | None = field(default=None, init=False)
    fault_detail: str = field(default="", init=False)

    def __post_init__(self):
        self.assist = check_range("assist", self.assist, 0.0, 1.0)
        self.kp = check_range("kp", self.kp, 0.0, 1e3)
        self.ki = check_range("ki", self.ki, 0.0, 1e5, "1/s")
        self.dt = check_range("dt", self.dt, 1e-6, 1.0, "s")
        self.pulley_radius_m = check_positive("pulley_radius_m", self.pulley_radius_m, "m")
        self.chain_mu = check_range("chain_mu", self.chain_mu, 0.0, 1.0)
        self.friction_velocity_m_s = check_range("friction_velocity_m_s", self.friction_velocity_m_s, 1e-6, 1.0, "m/s")
        self.velocity_filter_s = check_range("velocity_filter_s", self.velocity_filter_s, 0.0, 1.0, "s")
        self.torque_filter_s = check_range("torque_filter_s", self.torque_filter_s, 0.0, 1.0, "s")
        self.over_force_N = check_positive("over_force_N", self.over_force_N, "N")
        self.plate_max_N = check_positive("plate_max_N", self.plate_max_N, "N")
        if self.stale_s is not None:
            self.stale_s = check_range("stale_s", self.stale_s, self.dt, 1e3, "s")
        self.stall_rad = check_positive("stall_rad", self.stall_rad, "rad")
        self.stall_s = check_range("stall_s", self.stall_s, 0.0, 10.0, "s")
        self.knee_speed_max_rad_s = check_range("knee_speed_max_rad_s", self.knee_speed_max_rad_s, 0.1, 50.0, "rad/s")
        lo, hi = (check_range("load_cell_range_N", v, -1e4, 1e5, "N") for v in self.load_cell_range_N)
        self.load_cell_range_N = (lo, hi)
        if self.moment_arm not in _SOURCES:
            raise InputError(f"moment_arm = {self.moment_arm!r} must be one of {_SOURCES}")
        if self.moment_arm == "poly" and self.design.moment_arm_poly_deg is None:
            raise InputError("moment_arm = 'poly' needs a design with moment_arm_poly_deg")
        if self.estimator is not None and not isinstance(self.estimator, KneeTorqueEstimator):
            raise TypeError(f"estimator must be a KneeTorqueEstimator, got {type(self.estimator).__name__}")
        check_design_tables(self.design)
        if self.safe_speed_rad_s is None:
            la_max = float(np.max(self.design.moment_arm_m))  # the path rate is L_a times the knee speed
            self.safe_speed_rad_s = 1.2 * la_max * self.knee_speed_max_rad_s / self.pulley_radius_m
        self.safe_speed_rad_s = check_positive("safe_speed_rad_s", self.safe_speed_rad_s, "rad/s")
        if self.elastic is None:
            self.elastic = ElasticElement.from_dict(self.design.elastic) if self.design.elastic else type1_belt()
        cap = min(ACTUATOR_FORCE_N, self.elastic.force_max_N)
        self.force_limit_N = cap if self.force_limit_N is None else check_range("force_limit_N", self.force_limit_N, 0.0, cap, "N")
        self._route = Route(self.design.profile, self.design.attachment)
        # plain-float copies for the 1 kHz path (numpy's per-call overhead is ~20x the arithmetic)
        self._ycoef = tuple(float(v) for v in self.elastic.elongation_poly_N)
        self._pcoef = None if self.design.moment_arm_poly_deg is None else tuple(map(float, self.design.moment_arm_poly_deg))
        self._tab_t = [float(v) for v in self.design.theta_deg]
        self._tab_l = [float(v) for v in self.design.moment_arm_m]
        # what a sound table value may be: interpolation stays between the table's extremes
        self._la_lo, self._la_hi = min(self._tab_l), max(self._tab_l)
        self._gain = self.elastic.l0_m / self.pulley_radius_m  # [rad per unit elongation]
        th = np.radians(self.design.theta_deg)
        L = path_length(self.design.profile, self.design.attachment, th)
        self._tab_path = [float(v) for v in L]
        self._tab_wrap = [float(v) for v in wrap_angle(self.design.profile, self.design.attachment, th)]
        self._path0 = float(path_length(self.design.profile, self.design.attachment, np.array(self.theta0_rad)))
        travel = float(L.max() - L.min()) / self.pulley_radius_m
        # bound the integral (anti-windup) by what the feedback may have to supply: the belt's
        # full stretch plus the tendon path change over the design's knee range
        self._i_max = (self.elastic.max_elongation * self._gain + travel) / max(self.ki, 1e-12)
        # the safe position: slack at every knee angle of the table, 2 mm to spare
        self._theta_safe = -(float(L.max()) - self._path0 + 2e-3) / self.pulley_radius_m
        # the stretch [m] the command may ask of the belt at most (its 200 %): theta_ref is clamped to it
        self._stretch_max = self.elastic.max_elongation * self.elastic.l0_m
        self._phi_max = max(self._tab_wrap)
        # where the pulley can be: from 1 rad (22 mm of tendon) past the slack position to 1 rad past the
        # belt's 200 % at the shortest path; an encoder outside is broken
        self._enc_lo = self._theta_safe - 1.0
        self._enc_hi = (self._stretch_max - (float(L.min()) - self._path0)) / self.pulley_radius_m + 1.0
        self._t_lo, self._t_hi = self._tab_t[0], self._tab_t[-1]
        self._deg_lo = self._t_lo - _THETA_MARGIN_DEG
        self._deg_hi = self._t_hi + _THETA_MARGIN_DEG
        self._alpha = self.dt / (self.velocity_filter_s + self.dt)
        self._alpha_tau = self.dt / (self.torque_filter_s + self.dt)
        self._n_stale = math.inf if self.stale_s is None else max(1, round(self.stale_s / self.dt))
        self._n_stall = max(1, round(self.stall_s / self.dt))
        self._seal()
        self.reset()

    # ------------------------------------------------------------------ tables
    def la(self, theta_kf: float) -> float:
        """Moment arm L_a [m] at knee flexion ``theta_kf`` [rad] from the chosen source.

        Raises
        ------
        InputError
            For an angle outside the design's table range.
        """
        deg = math.degrees(theta_kf)
        if not self.design.theta_deg[0] <= deg <= self.design.theta_deg[-1]:
            raise InputError(
                f"theta_kf = {deg:g} deg is outside the design's table range "
                f"[{self.design.theta_deg[0]:g}, {self.design.theta_deg[-1]:g}] deg"
            )
        return self._la_deg(deg)

    def _la_deg(self, deg: float, seg=None) -> float:
        if self.moment_arm == "exact":
            return self._route.moment_arm(math.radians(deg))
        if self.moment_arm == "poly":
            return _horner(self._pcoef, deg)
        return self._interp(self._tab_l, deg, seg)

    def _segment(self, deg: float):
        """(i, w): ``deg`` lies a fraction w of the way from table node i - 1 to node i."""
        tt = self._tab_t
        i = min(max(bisect.bisect_right(tt, deg), 1), len(tt) - 1)
        return i, (deg - tt[i - 1]) / (tt[i] - tt[i - 1])

    def _interp(self, values, deg: float, seg=None) -> float:
        i, w = self._segment(deg) if seg is None else seg
        return values[i - 1] + w * (values[i] - values[i - 1])

    def _row_key(self, i: int):
        """Everything one table segment (nodes i - 1 and i) holds: what a tick interpolating in it reads."""
        return (self._tab_t[i - 1], self._tab_t[i], self._tab_l[i - 1], self._tab_l[i], self._tab_path[i - 1],
                self._tab_path[i], self._tab_wrap[i - 1], self._tab_wrap[i])

    def _const_key(self):
        """The belt coefficients, the eq. 6 fit, the gains and the limits: read every tick."""
        return (self._ycoef, self._pcoef, self.assist, self.kp, self.ki, self.force_limit_N, self._gain,
                self._path0, self._theta_safe, self._i_max, self._stretch_max, self._la_lo, self._la_hi,
                self._phi_max, self.chain_mu, self.over_force_N, self.pulley_radius_m, self._t_lo, self._t_hi,
                self._enc_lo, self._enc_hi, self.safe_speed_rad_s)

    def _seal(self) -> None:
        """Record the checksum of every table segment and of the constants (the tables as checked).

        A table is checked against it at start, per tick for the segment the tick reads and for the
        constants, and one further segment per tick in turn (the whole table every ``n - 1`` ticks), as a
        firmware would check a CRC per row. Python's ``hash`` of the floats is the checksum here: any
        change of a value changes it (but for a collision, 2**-61).
        """
        self._row_hash = [0] + [hash(self._row_key(i)) for i in range(1, len(self._tab_t))]
        self._const_hash = hash(self._const_key())
        self._scan = 1

    def _tables_intact(self) -> bool:
        """The whole-table check (start and on demand): every segment and the constants against the seal."""
        try:
            return (len(self._row_hash) == len(self._tab_t) and hash(self._const_key()) == self._const_hash
                    and all(hash(self._row_key(i)) == self._row_hash[i] for i in range(1, len(self._tab_t))))
        except (IndexError, TypeError):
            return False

    def corrupt_table(self, value: float = math.nan, table: str = "moment_arm", index: int | None = None) -> None:
        """Overwrite an in-memory table with ``value`` (fault injection: a memory or flash error).

        Parameters
        ----------
        value : float, the new entries (for ``"belt"``: a factor on the coefficients)
        table : str, ``"moment_arm"`` (the table and the eq. 6 fit), ``"path"``, ``"wrap"``, ``"theta"``
            (the knee grid) or ``"belt"`` (the eq. 8 coefficients)
        index : int or None, one entry only; None for all
        """
        value = float(value)
        if table == "belt":
            self._ycoef = tuple(value * c for c in self._ycoef)
            return
        attr = {"moment_arm": "_tab_l", "path": "_tab_path", "wrap": "_tab_wrap", "theta": "_tab_t"}.get(table)
        if attr is None:
            raise InputError(f"table = {table!r} must be one of ('moment_arm', 'path', 'wrap', 'theta', 'belt')")
        tab = list(getattr(self, attr))
        for i in range(len(tab)) if index is None else (index,):
            tab[i] = value
        setattr(self, attr, tab)
        if table == "moment_arm" and self._pcoef is not None and index is None:
            self._pcoef = (value,) * len(self._pcoef)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Clear the integrator, the filters and a latched fault (the operator's acknowledgement)."""
        self._integral = 0.0
        self.state, self.fault_kind, self.fault_detail = "run", None, ""
        self._cmd = 0.0
        self._last_f = self._last_k = math.nan
        self._same_f = self._same_k = 0
        self._last_s, self._same_s = (math.nan,) * 5, [0] * 5
        self._far, self._far_from = 0, 0.0
        self._th_f = self._th_ff = math.nan
        self._omega = 0.0
        self._tau_f = math.nan

    def _trip(self, kind: str, detail: str) -> ControlOutput:
        self.state, self.fault_kind, self.fault_detail = "fault", kind, detail
        return self._safe()

    def _safe(self) -> ControlOutput:
        # towards the slack position at a bounded speed, never reeling in
        if self._cmd > self._theta_safe:
            self._cmd = max(self._cmd - self.safe_speed_rad_s * self.dt, self._theta_safe)
        return ControlOutput(self._cmd, 0.0, 0.0, 0.0, 0.0, False, "fault", self.fault_kind)

    # ------------------------------------------------------------------ the loop
    def tick(self, theta_ad: float, theta_ai: float, theta_kf: float, F_gr: float, x_cop: float, y_cop: float,
             force_lc_N: float, motor_rad: float | None = None) -> ControlOutput:
        """One period from the raw sensors: eqs. 9-14 (the ``estimator``), then :meth:`step`.

        Never raises once built with an estimator: a value it cannot use (non-finite, out of range,
        not a number) or any exception inside trips a fault; an exception is reported as ``"internal"``.

        Parameters
        ----------
        theta_ad, theta_ai, theta_kf : float, IMU ankle dorsiflexion, inversion, knee flexion [rad]
        F_gr, x_cop, y_cop : float, force plate: total ground reaction [N], lateral and fore-aft CoP [m]
        force_lc_N : float, load cell [N]
        motor_rad : float or None, pulley encoder [rad]

        Returns
        -------
        ControlOutput
        """
        if self.state == "fault":
            return self._safe()
        if self.estimator is None:
            raise InputError("tick() needs the controller built with estimator=KneeTorqueEstimator(...)")
        try:
            return self._tick(theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop, force_lc_N, motor_rad)
        except Exception as e:  # noqa: BLE001 -- whatever went wrong, the actuator must not keep its command
            return self._trip("internal", f"{type(e).__name__}: {e}")

    def _tick(self, theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop, force_lc_N, motor_rad) -> ControlOutput:
        est = self.estimator
        vals = (theta_ad, theta_ai, F_gr, x_cop, y_cop)
        for v in vals:
            if type(v) is not float:
                _real(v)
        # a frozen IMU or force plate freezes the torque estimate: each must change within stale_s
        same, last = self._same_s, self._last_s
        for m in range(5):
            same[m] = same[m] + 1 if vals[m] == last[m] else 0
        self._last_s = vals
        if max(same) >= self._n_stale:
            return self._trip("stale", f"{_TICK_SENSORS[same.index(max(same))]} repeated its value for {self.stale_s:g} s")
        if not (math.isfinite(theta_ad) and math.isfinite(theta_ai)):
            return self._trip("imu_nan", f"IMU theta_ad = {theta_ad!r}, theta_ai = {theta_ai!r} rad")
        if not (_ADA_RANGE_DEG[0] <= math.degrees(theta_ad) <= _ADA_RANGE_DEG[1]
                and _AIA_RANGE_DEG[0] <= math.degrees(theta_ai) <= _AIA_RANGE_DEG[1]):
            return self._trip("out_of_range", f"IMU theta_ad = {math.degrees(theta_ad):g} deg or theta_ai = "
                              f"{math.degrees(theta_ai):g} deg outside {_ADA_RANGE_DEG} / {_AIA_RANGE_DEG} deg")
        half = 0.5 * est.l_fs
        if not (-50.0 <= F_gr <= self.plate_max_N and -half <= x_cop <= half and -1.0 <= y_cop <= 1.0):
            return self._trip("out_of_range", f"force plate F_gr = {F_gr!r} N, CoP = ({x_cop!r}, {y_cop!r}) m outside "
                              f"[-50, {self.plate_max_N:g}] N, |x| <= {half:g} m, |y| <= 1 m")
        tau_k = est(theta_ad, theta_ai, max(F_gr, 0.0), x_cop, y_cop)
        return self._step(tau_k, theta_kf, force_lc_N, motor_rad)

    def step(self, tau_k: float, theta_kf: float, force_lc_N: float, motor_rad: float | None = None) -> ControlOutput:
        """One control period from the torque estimate.

        Never raises: a value it cannot use (non-finite, out of range, not a number) trips a fault (see
        the module), and any exception inside trips ``"internal"``; the safe state follows in the same tick.

        Parameters
        ----------
        tau_k : float, estimated knee torque, + = extension needed [N m]
        theta_kf : float, knee flexion [rad]
        force_lc_N : float, load-cell tendon force [N]
        motor_rad : float or None, pulley encoder [rad] (enables the stall and elongation checks)

        Returns
        -------
        ControlOutput
        """
        if self.state == "fault":
            return self._safe()
        try:
            return self._step(tau_k, theta_kf, force_lc_N, motor_rad)
        except Exception as e:  # noqa: BLE001 -- whatever went wrong, the actuator must not keep its command
            return self._trip("internal", f"{type(e).__name__}: {e}")

    def _step(self, tau_k, theta_kf, force_lc_N, motor_rad) -> ControlOutput:
        # ---- the sensors, before anything uses them: numbers (a bool, a string, an array is a TypeError) ...
        for v in (tau_k, theta_kf, force_lc_N):
            if type(v) is not float:
                _real(v)
        if motor_rad is not None and type(motor_rad) is not float:
            _real(motor_rad)
        if not math.isfinite(force_lc_N):
            return self._trip("load_cell_nan", f"load cell = {force_lc_N!r} N")
        if not math.isfinite(theta_kf):
            return self._trip("imu_nan", f"IMU theta_kf = {theta_kf!r} rad")
        if not math.isfinite(tau_k) or abs(tau_k) > 2e3:
            return self._trip("out_of_range", f"tau_k = {tau_k!r} N m (a non-finite or impossible torque estimate)")
        lo, hi = self.load_cell_range_N
        if not lo <= force_lc_N <= hi:
            return self._trip("out_of_range", f"load cell = {force_lc_N:g} N outside [{lo:g}, {hi:g}] N")
        deg = math.degrees(theta_kf)
        if not self._deg_lo <= deg <= self._deg_hi:
            return self._trip("out_of_range", f"IMU theta_kf = {deg:g} deg outside [{self._deg_lo:g}, {self._deg_hi:g}] deg")
        if motor_rad is not None and not (self._enc_lo <= motor_rad <= self._enc_hi):  # NaN fails too
            return self._trip("out_of_range", f"pulley encoder = {motor_rad!r} rad outside "
                              f"[{self._enc_lo:g}, {self._enc_hi:g}] rad")
        self._same_f = self._same_f + 1 if force_lc_N == self._last_f else 0
        self._same_k = self._same_k + 1 if theta_kf == self._last_k else 0
        self._last_f, self._last_k = force_lc_N, theta_kf
        if self._same_f >= self._n_stale or self._same_k >= self._n_stale:
            which = "load cell" if self._same_f >= self._n_stale else "IMU theta_kf"
            return self._trip("stale", f"{which} repeated its value for {self.stale_s:g} s")
        if force_lc_N > self.over_force_N:
            return self._trip("over_force", f"load cell = {force_lc_N:g} N above {self.over_force_N:g} N")
        deg = min(max(deg, self._t_lo), self._t_hi)  # within the IMU's noise of the table: clamp
        tt = self._tab_t
        i = min(max(bisect.bisect_right(tt, deg), 1), len(tt) - 1)  # one search for the three tables
        # the tables: the segment this tick reads and the constants against their checksums, and one
        # more segment in turn (the whole table every n - 1 ticks), before any value is used
        j = self._scan
        self._scan = j + 1 if j + 1 < len(self._row_hash) else 1
        if (hash(self._row_key(i)) != self._row_hash[i] or hash(self._row_key(j)) != self._row_hash[j]
                or hash(self._const_key()) != self._const_hash or not tt[i - 1] <= deg <= tt[i]):
            return self._trip("table_corrupt", f"a table or constant differs from its checksum "
                              f"(segment {i} at {deg:g} deg, or segment {j})")
        seg = (i, (deg - tt[i - 1]) / (tt[i] - tt[i - 1]))
        path = self._interp(self._tab_path, deg, seg)
        # the knee side of the chain carries up to exp(mu phi) times the load cell's force (capstan, the
        # tendon sliding towards the knee): the limit holds for the larger of the two
        phi = min(max(self._interp(self._tab_wrap, deg, seg), 0.0), self._phi_max)
        knee_side = math.exp(self.chain_mu * phi)
        if force_lc_N * knee_side > self.over_force_N:
            return self._trip("over_force", f"load cell = {force_lc_N:g} N, up to {force_lc_N * knee_side:g} "
                              f"N on the knee side (capstan, wrap {math.degrees(phi):.0f} deg), above {self.over_force_N:g} N")
        if motor_rad is not None:
            y_est = (motor_rad * self.pulley_radius_m + path - self._path0) / self.elastic.l0_m
            if y_est > self.elastic.max_elongation:
                return self._trip("over_elongation", f"belt elongation {y_est * 100:.0f} % (encoder and path) "
                                  f"above {self.elastic.max_elongation * 100:.0f} %")
            # a stall: far from the reference and not moving (a speed-limited pulley still moves)
            if abs(self._cmd - motor_rad) > self.stall_rad:
                if self._far == 0 or abs(motor_rad - self._far_from) > 0.2 * self.stall_rad:
                    self._far, self._far_from = 1, motor_rad
                else:
                    self._far += 1
            else:
                self._far = 0
            if self._far > self._n_stall:
                return self._trip("actuator_stall", f"pulley {motor_rad:g} rad, reference {self._cmd:g} rad for "
                                  f"{self.stall_s:g} s")
        la = self._la_deg(deg, seg)
        if not (math.isfinite(la) and self._la_lo * 0.9 <= la <= self._la_hi * 1.1 and math.isfinite(path)):
            return self._trip("table_corrupt", f"moment arm {la!r} m or path {path!r} m at {deg:g} deg outside the "
                              f"checked table's [{self._la_lo:g}, {self._la_hi:g}] m")
        # ---- eqs. 15-19
        if self._alpha_tau < 1.0:
            self._tau_f = tau_k if self._tau_f != self._tau_f else self._tau_f + self._alpha_tau * (tau_k - self._tau_f)
            tau_k = self._tau_f
        f_ref = tau_k * self.assist / la  # eq. 15
        if self.friction_compensation:
            f_ref /= self._capstan(theta_kf, la, phi)
        # the reference never asks what would trip over_force on the knee side: 90 % of it at most
        cap = min(self.force_limit_N, KNEE_SIDE_CAP * self.over_force_N / knee_side)
        f_clamped = min(max(f_ref, 0.0), cap)
        f_lc = min(max(force_lc_N, 0.0), self.elastic.force_max_N)
        y_ref = _horner(self._ycoef, f_clamped)
        theta_ff = y_ref * self._gain  # eq. 17
        err = (y_ref - _horner(self._ycoef, f_lc)) * self._gain  # eq. 19
        self._integral = min(max(self._integral + err * self.dt, -self._i_max), self._i_max)
        theta_fb = self.kp * err + self.ki * self._integral  # eq. 18
        if self.path_feedforward:
            theta_ff -= (path - self._path0) / self.pulley_radius_m
        cmd = theta_ff + theta_fb  # eq. 16
        if not math.isfinite(cmd):  # belt coefficients: the last line of defence before the actuator
            return self._trip("table_corrupt", f"non-finite actuator command from the belt table (F_ref {f_ref!r} N)")
        # never past the belt's 200 % at this knee angle (by the checked path table), never below the slack
        # position: whatever a table or the integrator says, the command stays between the two
        hi = (self._stretch_max - (path - self._path0)) / self.pulley_radius_m
        sat = f_ref > cap
        if cmd > hi or cmd < self._theta_safe:
            cmd = min(max(cmd, self._theta_safe), hi)
            sat = True
        self._cmd = cmd
        return ControlOutput(cmd, theta_ff, theta_fb, f_clamped, la, sat)

    def _capstan(self, theta_kf: float, la: float, phi: float) -> float:
        """The chain's capstan factor ``exp(mu phi tanh(v / v0))`` from the filtered knee velocity."""
        if self._th_f != self._th_f:  # first sample (NaN): start the filters at rest
            self._th_f = self._th_ff = theta_kf
        a = self._alpha
        self._th_f += a * (theta_kf - self._th_f)
        prev = self._th_ff
        self._th_ff += a * (self._th_f - self._th_ff)
        self._omega = (self._th_ff - prev) / self.dt
        v = la * self._omega  # phi within [0, phi_max]: the factor within exp(+-mu phi_max)
        return math.exp(self.chain_mu * phi * math.tanh(v / self.friction_velocity_m_s))
