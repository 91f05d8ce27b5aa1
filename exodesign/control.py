"""Tendon-force controller of section III-C (eqs. 15-19) on a design's tables.

From the estimated knee torque ``tau_k`` and the knee flexion ``theta_kf``::

    F_ref      = tau_k P / L_a(theta_kf)                        (eq. 15)
    theta_ff   = Y(F_ref) l0 / R_p                              (eq. 17)
    dtheta_e   = (Y(F_ref) - Y(F_lc)) l0 / R_p                  (eq. 19)
    theta_fb   = K_p dtheta_e + K_i int dtheta_e dt             (eq. 18)
    theta_ref  = theta_ff + theta_fb                            (eq. 16)

``theta_ref`` is the actuator (pulley) position reference [rad] relative to
the pose where the belt is slack. ``L_a`` comes from the design record: the
exact moment-arm table (linear interpolation, the default), its eq. 6 fit, or
the exact geometry through :class:`exodesign.routing.Route`'s scalar fast
path. The reference force is clamped to [0, force limit] (the actuator's 400 N
and the belt's range) and the integrator is clamped against wind-up; a
negative torque (the knee needs flexion) asks for no force, since a tendon
cannot push.

:func:`simulate` closes the loop on a simple plant (first-order actuator
position loop, belt stretch = pulley travel plus the tendon path lengthening) to
check the tracking offline.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .checks import InputError, check_positive, check_range
from .design import Design
from .elastic import PULLEY_RADIUS_M, ElasticElement, type1_belt
from .paper import ACTUATOR_FORCE_N
from .routing import Route, path_length

__all__ = ["ControlOutput", "TendonForceController", "SimulationResult", "simulate", "ACTUATOR_FORCE_N"]

_SOURCES = ("table", "poly", "exact")


def _horner(coef, x: float) -> float:
    acc = 0.0
    for c in coef:
        acc = acc * x + c
    return acc


@dataclass(frozen=True)
class ControlOutput:
    """One controller step.

    Attributes
    ----------
    theta_ref, theta_ff, theta_fb : float, actuator position reference and its parts [rad]
        (``theta_ff`` includes the path term when ``path_feedforward`` is on)
    force_ref_N : float, tendon force reference after clamping [N]
    moment_arm_m : float, L_a used [m]
    saturated : bool, the force reference was clamped
    """

    theta_ref: float
    theta_ff: float
    theta_fb: float
    force_ref_N: float
    moment_arm_m: float
    saturated: bool


@dataclass
class TendonForceController:
    """Feedforward + PI tendon-force controller (eqs. 15-19) for one design.

    Parameters
    ----------
    design : Design, supplies the moment-arm table, its eq. 6 fit and the geometry
    assist : float, compensation level P as a fraction, in [0, 1]
    kp : float, proportional gain [rad/rad]
    ki : float, integral gain [1/s]
    dt : float, control period [s] (1 kHz in the paper)
    elastic : ElasticElement or None, the belt (default: the design's, else Type 1)
    pulley_radius_m : float, actuator output pulley radius R_p [m]
    force_limit_N : float or None, upper clamp of F_ref [N] (default min(400 N, belt capacity))
    moment_arm : str, ``"table"``, ``"poly"`` (eq. 6 form) or ``"exact"``
    path_feedforward : bool, also feed forward the tendon path change
        ``-(L(theta_kf) - L(theta0)) / R_p`` from the exact geometry: the knee flexing lengthens
        the path (``L_a = dL/dtheta > 0``), so the pulley must pay that much tendon out (an
        extension: the paper's eqs. 16-19 leave it to the PI loop)
    theta0_rad : float, knee flexion at which the belt is set slack [rad] (for the path term)
    """

    design: Design
    assist: float = 1.0
    kp: float = 1.0
    ki: float = 100.0
    dt: float = 1e-3
    elastic: ElasticElement | None = None
    pulley_radius_m: float = PULLEY_RADIUS_M
    force_limit_N: float | None = None
    moment_arm: str = "table"
    path_feedforward: bool = False
    theta0_rad: float = 0.0
    _integral: float = field(default=0.0, init=False, repr=False)

    def __post_init__(self):
        self.assist = check_range("assist", self.assist, 0.0, 1.0)
        self.kp = check_range("kp", self.kp, 0.0, 1e3)
        self.ki = check_range("ki", self.ki, 0.0, 1e5, "1/s")
        self.dt = check_range("dt", self.dt, 1e-6, 1.0, "s")
        self.pulley_radius_m = check_positive("pulley_radius_m", self.pulley_radius_m, "m")
        if self.moment_arm not in _SOURCES:
            raise InputError(f"moment_arm = {self.moment_arm!r} must be one of {_SOURCES}")
        if self.moment_arm == "poly" and self.design.moment_arm_poly_deg is None:
            raise InputError("moment_arm = 'poly' needs a design with moment_arm_poly_deg")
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
        self._gain = self.elastic.l0_m / self.pulley_radius_m  # [rad per unit elongation]
        # bound the integral (anti-windup) by what the feedback may have to supply: the belt's
        # full stretch plus the tendon path change over the design's knee range
        th = np.radians(self.design.theta_deg)
        L = path_length(self.design.profile, self.design.attachment, th)
        travel = float(L.max() - L.min()) / self.pulley_radius_m
        self._tab_path = [float(v) for v in L]
        self._path0 = self._interp(self._tab_path, math.degrees(self.theta0_rad))
        self._i_max = (self.elastic.max_elongation * self._gain + travel) / max(self.ki, 1e-12)

    def la(self, theta_kf: float) -> float:
        """Moment arm L_a [m] at knee flexion ``theta_kf`` [rad] from the chosen source."""
        if self.moment_arm == "exact":
            return self._route.moment_arm(float(theta_kf))
        deg = math.degrees(theta_kf)
        if not self.design.theta_deg[0] <= deg <= self.design.theta_deg[-1]:
            raise InputError(
                f"theta_kf = {deg:g} deg is outside the design's table range "
                f"[{self.design.theta_deg[0]:g}, {self.design.theta_deg[-1]:g}] deg"
            )
        if self.moment_arm == "poly":
            return _horner(self._pcoef, deg)
        return self._interp(self._tab_l, deg)

    def _interp(self, values, deg: float) -> float:
        tt = self._tab_t
        i = min(max(bisect.bisect_right(tt, deg), 1), len(tt) - 1)
        w = (deg - tt[i - 1]) / (tt[i] - tt[i - 1])
        return values[i - 1] + w * (values[i] - values[i - 1])

    def reset(self) -> None:
        """Clear the integrator."""
        self._integral = 0.0

    def step(self, tau_k: float, theta_kf: float, force_lc_N: float) -> ControlOutput:
        """One control period.

        Parameters
        ----------
        tau_k : float, estimated knee torque, + = extension needed [N m]
        theta_kf : float, knee flexion [rad]
        force_lc_N : float, load-cell tendon force [N]

        Returns
        -------
        ControlOutput
        """
        if not (math.isfinite(tau_k) and math.isfinite(force_lc_N)):
            raise InputError(f"tau_k = {tau_k!r} N m and force_lc_N = {force_lc_N!r} N must be finite")
        la = self.la(theta_kf)
        f_ref = tau_k * self.assist / la  # eq. 15
        f_clamped = min(max(f_ref, 0.0), self.force_limit_N)
        f_lc = min(max(force_lc_N, 0.0), self.elastic.force_max_N)
        y_ref = _horner(self._ycoef, f_clamped)
        theta_ff = y_ref * self._gain  # eq. 17
        err = (y_ref - _horner(self._ycoef, f_lc)) * self._gain  # eq. 19
        self._integral = min(max(self._integral + err * self.dt, -self._i_max), self._i_max)
        theta_fb = self.kp * err + self.ki * self._integral  # eq. 18
        if self.path_feedforward:
            theta_ff -= (self._interp(self._tab_path, math.degrees(theta_kf)) - self._path0) / self.pulley_radius_m
        return ControlOutput(theta_ff + theta_fb, theta_ff, theta_fb, f_clamped, la, f_clamped != f_ref)


@dataclass(frozen=True)
class SimulationResult:
    """Closed-loop time series of :func:`simulate`, each (n,).

    Attributes
    ----------
    t : [s]; force_ref_N, force_N : reference and belt force [N]; theta_ref, theta_m : [rad]
    """

    t: np.ndarray
    force_ref_N: np.ndarray
    force_N: np.ndarray
    theta_ref: np.ndarray
    theta_m: np.ndarray

    @property
    def rms_error_N(self) -> float:
        """RMS tracking error over the second half of the run [N]."""
        h = self.t.size // 2
        return float(np.sqrt(np.mean((self.force_N[h:] - self.force_ref_N[h:]) ** 2)))


def simulate(controller: TendonForceController, t, tau_k, theta_kf, *, actuator_tau_s: float = 0.02) -> SimulationResult:
    """Run the controller against a simple plant sampled at ``controller.dt``.

    The actuator's position loop is first order (time constant ``actuator_tau_s``)
    and knows nothing of the knee; the belt stretches by the pulley travel
    ``theta_m R_p`` plus the tendon path lengthening ``L(theta_kf) - L(theta0)``
    (flexing the knee pulls the tendon over the chain; slack when negative), and its force is eq. 8 inverted. The path change is thus a
    disturbance that only the feedback (the integral) can remove, as on the device.

    Parameters
    ----------
    t : (n,) float, time [s], uniformly spaced by ``controller.dt``
    tau_k : (n,) float, knee torque [N m]
    theta_kf : (n,) float, knee flexion [rad]
    """
    t = np.asarray(t, dtype=float)
    tau_k, theta_kf = np.broadcast_to(tau_k, t.shape), np.broadcast_to(theta_kf, t.shape)
    check_positive("actuator_tau_s", actuator_tau_s, "s")
    c = controller
    el = c.elastic
    # the belt is slack at the controller's theta0 with the pulley at 0
    dL = path_length(c.design.profile, c.design.attachment, theta_kf) - path_length(
        c.design.profile, c.design.attachment, c.theta0_rad)
    alpha = 1.0 - math.exp(-c.dt / actuator_tau_s)
    theta_m, force = 0.0, 0.0
    out = np.empty((t.size, 4))
    for i in range(t.size):
        u = c.step(float(tau_k[i]), float(theta_kf[i]), force)
        theta_m += alpha * (u.theta_ref - theta_m)  # the actuator's position loop follows theta_ref only
        stretch = theta_m * c.pulley_radius_m + dL[i]
        y = min(max(stretch / el.l0_m, 0.0), el.max_elongation)
        force = float(el.force(y))
        out[i] = (u.force_ref_N, force, u.theta_ref, theta_m)
    return SimulationResult(t, out[:, 0], out[:, 1], out[:, 2], out[:, 3])
