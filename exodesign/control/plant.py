"""The simulated device: actuator, Bowden cable, belt, chain friction and sensors (not the controller's model).

The plant is built from its own parameters (:class:`Plant`); nothing here uses the
controller's :class:`~exodesign.elastic.ElasticElement` or its tables. Signal chain, per tick:

1. **Actuator** (TREE Lime with the 45 mm pulley): a PID position servo on an inertia that
   feels its load, ``J theta_m'' = tau_servo - T_m R_p``, with
   ``tau_servo = J (w^2 e + w_i w^2 int e - 2 zeta w theta_m')`` (``e = theta_ref - theta_m``)
   limited to ``actuator_torque_Nm`` and the speed to ``actuator_speed_rad_s``; ``T_m`` is the
   tendon tension at the motor, the belt's raised or lowered by the Bowden friction. The load thus
   shows as a position error (``T_m R_p / (J w^2)`` until the integral catches up) that only the
   force loop can correct. A stalled actuator holds its position.
2. **Bowden cable**: play (a dead band of ``bowden_play_m``), compliance (``F / k``) and
   capstan friction over its bends (seen by the motor only: the load cell sits after it).
3. **Belt**: stretched by the cable travel ``theta_m R_p`` **plus** the tendon path lengthening
   ``L(theta_kf) - L(theta0)`` from the exact geometry of the device as strapped on (the design's
   with the chain moved by ``attachment_offset_m`` relative to the knee) (:func:`exodesign.routing.path_length`
   at every sample; flexing the knee lengthens the path, ``L_a = dL/dtheta``). Its force is its
   own curve: eq. 8 scaled by ``belt_stiffness_scale`` (a belt is not its datasheet), with a
   rate-independent hysteresis of +-``belt_hysteresis``; slack at negative stretch. The elongation
   is reported as it is, never clipped (a stalled motor takes the belt far past 200 %).
4. **Chain friction** (capstan): the tendon slides over the chain as the path changes, so the
   tension that reaches the knee is ``F exp(mu phi tanh(dL/dt / v0))``, ``phi`` the wrap angle of
   the tendon on the chain (:func:`wrap_angle`, on the plant's offset geometry) and ``mu`` 1.2 times
   the paper's 85 % at 100 deg (:data:`~exodesign.control.chain.CHAIN_MU`, 0.093, which the
   controller assumes). The load cell, between the Bowden cable and the belt, does not see it.
5. **Sensors**: load cell with noise and offset, IMU angles with noise and bias, the force plate
   with noise, all delayed by ``sensor_delay_s``.

Where it differs from the controller's model (each an assumption, see :class:`Plant`): the belt's
stiffness and hysteresis, the chain's ``mu``, the geometry (donning offset), the Bowden cable, the
actuator's load-dependent position error, the sensors, and the subject the estimator is scaled from.
Every default states its source or says it is an assumption.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..checks import InputError, check_range
from ..elastic import PAPER_EQ8_N, PULLEY_RADIUS_M, TYPE1_L0_M
from ..paper import ACTUATOR_FORCE_N
from ..routing import path_length, route
from .chain import CHAIN_MU, wrap_angle

__all__ = ["Plant", "PlantRun", "plant_belt_force"]

_Y_TOP = 3.0  # elongation up to which the plant's belt curve is tabulated; linear beyond (extrapolated)
_NY = 30001  # 1e-4 elongation steps: linear interpolation within 1e-5 of eq. 8 inverted


def _belt_curve():
    """(Y grid, F grid) of eq. 8 inverted by dense sampling, 0-400 N where eq. 8 rises (the plant's own)."""
    F = np.linspace(0.0, ACTUATOR_FORCE_N, 40001)
    Y = np.polyval(PAPER_EQ8_N, F)
    Yu = np.linspace(0.0, _Y_TOP, _NY)
    return Yu, np.interp(Yu, Y, F), float((F[-1] - F[-2]) / (Y[-1] - Y[-2]))


_CURVE = _belt_curve()


def plant_belt_force(elongation, stiffness_scale: float = 1.0):
    """The plant's belt force [N] at ``elongation`` (fraction of l0), without hysteresis.

    Eq. 8 inverted numerically up to 300 % and continued linearly with its end slope beyond
    (the belt does not stop at 200 %); 0 when slack.

    Parameters
    ----------
    elongation : (...) float, fraction of l0
    stiffness_scale : float, factor on the force (1.0 = eq. 8)
    """
    y = np.asarray(elongation, dtype=float)
    Yu, Fu, slope = _CURVE
    f = np.where(y <= _Y_TOP, np.interp(np.clip(y, 0.0, _Y_TOP), Yu, Fu), Fu[-1] + slope * (y - _Y_TOP))
    return stiffness_scale * np.where(y > 0.0, f, 0.0)


@dataclass(frozen=True)
class Plant:
    """Parameters of the simulated device (SI units). Each default's source is given; "assumption" says none.

    Parameters
    ----------
    belt_l0_m : float, unstretched belt length [m]; 0.055: the paper's 55 mm (section IV-A, Type 3),
        the design's assumption for Type 1 too
    belt_stiffness_scale : float, true belt force over eq. 8's at the same elongation; 1.10:
        assumption (belts of one type differ by ~10 %; the paper fits one tensile test)
    belt_hysteresis : float, half-width of the loading/unloading force band as a fraction; 0.05:
        assumption (rubber; the paper neglects viscoelasticity)
    belt_hysteresis_width : float, elongation over which the branch reverses; 0.05: assumption
    bowden_play_m : float, dead band of the Bowden cable [m]; 0.5e-3: assumption
    bowden_stiffness_N_m : float, series stiffness of cable and sheath [N/m]; 50e3: assumption
    bowden_mu, bowden_wrap_rad : float, capstan friction of the cable in its sheath and the sheath's
        total bend [rad]; 0.10 and pi/2: assumption (lubricated sheath, actuator on the back)
    chain_mu : float, capstan friction of the tendon on the chain; 0.112: 1.2 x :data:`CHAIN_MU`
        (0.093, the paper's 85 % efficiency at 100 deg of wrap, section III-C, which the controller's
        friction feedforward assumes): an assumption, one device's measurement is not another's, and a
        chain gets dirty and worn
    attachment_offset_m : (float, float), donning offset of the chain from the design's place relative
        to the knee axis, added to (c1, c2) [m]: the device as strapped on, not as designed; (1e-3, 1e-3):
        assumption (a shell settles by a millimetre or so on soft tissue, and the knee's axis is not a
        fixed pin): up to 1.3 % of moment arm on the paper's design. The plant's tendon path, moment
        arm and wrap angle come from the offset geometry; the controller's tables from the design's
    estimator_stature_error_m : float, the stature the estimator's subject is scaled from minus the true
        person's [m]; 0.01: assumption (a stature measured 1 cm off, or, the same to eqs. 9-14, a shank
        1/2 % off de Leva's proportion). The cycles are synthesized with the true person
    friction_velocity_m_s : float, sliding speed over which friction reverses, ``tanh(v / v0)``
        [m/s]; 2e-3: assumption (a regularised Coulomb law)
    load_cell_noise_N, load_cell_offset_N : float, white noise (std) and offset [N]; 0.5 and 1.0:
        assumption (burster 8417 class, tared)
    imu_noise_rad, imu_bias_rad : float, white noise (std) and bias of each IMU angle [rad];
        0.05 deg and 0.5 deg: the bias is the VN-100's stated static pitch/roll accuracy (datasheet),
        the noise an assumption
    plate_noise_N, cop_noise_m : float, force-plate noise (std) [N] and [m]; 2 N, 1 mm: assumption
    sensor_delay_s : float, delay of every sensor [s]; 0.002: assumption (two 1 kHz EtherCAT cycles)
    actuator_bandwidth_hz, actuator_damping : float, natural frequency [Hz] and damping ratio of the
        position loop; 8 Hz, 0.7: assumption
    actuator_speed_rad_s : float, output speed limit [rad/s]; 12: assumption
    actuator_torque_Nm : float, output torque limit [N m]; 9.0: the paper's 400 N continuous on the
        45 mm pulley (section IV)
    actuator_inertia_kgm2 : float, output-side (reflected) inertia [kg m^2]; 0.01: assumption (a
        geared BLDC: rotor ~1e-5 kg m^2 through a ~30:1 gear), giving a servo stiffness
        ``J w^2`` = 25 N m/rad at 8 Hz: 0.36 rad of position error at the 9 N m of 400 N
    actuator_integral_hz : float, corner of the servo's integral action ``w_i`` [Hz]; 1.0: assumption
        (0: a PD servo, whose load error stays)
    pulley_radius_m : float, output pulley radius [m]; 0.0225: the paper's 45 mm pulley
    """

    belt_l0_m: float = TYPE1_L0_M
    belt_stiffness_scale: float = 1.10
    belt_hysteresis: float = 0.05
    belt_hysteresis_width: float = 0.05
    bowden_play_m: float = 0.5e-3
    bowden_stiffness_N_m: float = 50e3
    bowden_mu: float = 0.10
    bowden_wrap_rad: float = math.pi / 2
    chain_mu: float = 1.2 * CHAIN_MU
    attachment_offset_m: tuple = (1e-3, 1e-3)
    estimator_stature_error_m: float = 0.01
    friction_velocity_m_s: float = 2e-3
    load_cell_noise_N: float = 0.5
    load_cell_offset_N: float = 1.0
    imu_noise_rad: float = math.radians(0.05)
    imu_bias_rad: float = math.radians(0.5)
    plate_noise_N: float = 2.0
    cop_noise_m: float = 1e-3
    sensor_delay_s: float = 0.002
    actuator_bandwidth_hz: float = 8.0
    actuator_damping: float = 0.7
    actuator_speed_rad_s: float = 12.0
    actuator_torque_Nm: float = ACTUATOR_FORCE_N * PULLEY_RADIUS_M
    actuator_inertia_kgm2: float = 0.01
    actuator_integral_hz: float = 1.0
    pulley_radius_m: float = PULLEY_RADIUS_M

    def __post_init__(self):
        ranges = {
            "belt_l0_m": (1e-3, 1.0), "belt_stiffness_scale": (0.1, 10.0), "belt_hysteresis": (0.0, 0.5),
            "belt_hysteresis_width": (1e-4, 1.0), "bowden_play_m": (0.0, 0.02), "bowden_stiffness_N_m": (1e2, 1e9),
            "bowden_mu": (0.0, 1.0), "bowden_wrap_rad": (0.0, 4 * math.pi), "chain_mu": (0.0, 1.0),
            "friction_velocity_m_s": (1e-6, 1.0), "load_cell_noise_N": (0.0, 100.0), "load_cell_offset_N": (-100.0, 100.0),
            "imu_noise_rad": (0.0, 0.2), "imu_bias_rad": (-0.2, 0.2), "plate_noise_N": (0.0, 1e3),
            "cop_noise_m": (0.0, 0.1), "sensor_delay_s": (0.0, 0.5), "actuator_bandwidth_hz": (0.1, 1e3),
            "actuator_damping": (0.05, 10.0), "estimator_stature_error_m": (-0.1, 0.1), "actuator_speed_rad_s": (0.01, 1e3), "actuator_torque_Nm": (0.01, 1e3),
            "actuator_inertia_kgm2": (1e-7, 10.0), "actuator_integral_hz": (0.0, 100.0), "pulley_radius_m": (1e-3, 0.5),
        }
        off = tuple(self.attachment_offset_m)
        if len(off) != 2:
            raise InputError(f"plant.attachment_offset_m = {self.attachment_offset_m!r} must be (dc1, dc2) [m]")
        object.__setattr__(self, "attachment_offset_m",
                           tuple(check_range("plant.attachment_offset_m", v, -0.02, 0.02, "m") for v in off))
        for f in fields(self):
            if f.name == "attachment_offset_m":
                continue
            lo, hi = ranges[f.name]
            object.__setattr__(self, f.name, check_range(f"plant.{f.name}", getattr(self, f.name), lo, hi))

    @classmethod
    def ideal(cls) -> "Plant":
        """The plant with every disturbance off: eq. 8 belt, the design's geometry and estimator, no play,
        friction, noise, bias or delay."""
        return cls(belt_stiffness_scale=1.0, belt_hysteresis=0.0, bowden_play_m=0.0, bowden_stiffness_N_m=1e9,
                   bowden_mu=0.0, chain_mu=0.0, attachment_offset_m=(0.0, 0.0), estimator_stature_error_m=0.0, load_cell_noise_N=0.0, load_cell_offset_N=0.0, imu_noise_rad=0.0,
                   imu_bias_rad=0.0, plate_noise_N=0.0, cop_noise_m=0.0, sensor_delay_s=0.0)

    def attachment(self, attachment):
        """The device as strapped on: ``attachment`` with the chain moved by :attr:`attachment_offset_m` [m]."""
        from dataclasses import replace

        d1, d2 = self.attachment_offset_m
        return replace(attachment, c1=attachment.c1 + d1, c2=attachment.c2 + d2)

    def replace(self, **changes) -> "Plant":
        """A copy with some parameters changed."""
        from dataclasses import replace

        return replace(self, **changes)


class PlantRun:
    """One run of a :class:`Plant` along a knee trajectory, stepped one tick at a time.

    Parameters
    ----------
    plant : Plant
    profile, attachment : the design's geometry (the plant's path, moment arm and wrap come from it
        exactly, with the plant's ``attachment_offset_m``: see :meth:`geometry`)
    theta_kf : (n,) float, true knee flexion at every tick [rad]
    dt : float, tick [s]
    theta0_rad : float, knee flexion at which the belt is slack with the motor at 0 [rad]
    """

    def __init__(self, plant: Plant, profile, attachment, theta_kf, dt: float, theta0_rad: float = 0.0):
        self.plant = p = plant
        attachment = plant.attachment(attachment)
        self.attachment = attachment
        th = np.asarray(theta_kf, dtype=float)
        self.dt = dt
        L = path_length(profile, attachment, th)
        self.dL = L - float(path_length(profile, attachment, np.array(theta0_rad)))  # [m], + = longer
        self.dLdt = np.gradient(L, dt) if th.size > 1 else np.zeros(1)
        self.moment_arm = route(profile, attachment, th).moment_arm
        self.wrap = wrap_angle(profile, attachment, th)
        w = 2 * math.pi * p.actuator_bandwidth_hz
        self._w2, self._2zw = w * w, 2 * p.actuator_damping * w
        self._wi = 2 * math.pi * p.actuator_integral_hz
        self._int_e = 0.0  # the servo's integral of its position error [rad s]
        self._Yu, self._Fu, self._slope = _CURVE
        self._dy = self._Yu[1]
        self.stalled = False
        self.stiffness_scale = p.belt_stiffness_scale
        self.external_pull_m = 0.0
        self.theta_m = self.omega_m = 0.0
        self._xc = 0.0
        self.force_N = 0.0  # belt (load-cell side) tension
        self.elongation = float(self.dL[0] / p.belt_l0_m)
        self._z = 0.0
        self.saturated = False

    def _f_el(self, y: float) -> float:
        if y <= 0.0:
            return 0.0
        if y >= _Y_TOP:
            return self._Fu[-1] + self._slope * (y - _Y_TOP)
        j = int(y / self._dy)
        w = y / self._dy - j
        return self._Fu[j] + w * (self._Fu[j + 1] - self._Fu[j])

    def step(self, k: int, theta_ref: float) -> None:
        """Advance one tick to sample ``k`` with the actuator reference ``theta_ref`` [rad]."""
        p, dt = self.plant, self.dt
        rp = p.pulley_radius_m
        sat = False
        if self.stalled:
            self.omega_m = 0.0
        else:
            # tendon tension at the motor: the belt's, raised (reeling in) or lowered by the sheath friction
            t_m = self.force_N * math.exp(p.bowden_mu * p.bowden_wrap_rad * math.tanh(self.omega_m * rp / p.friction_velocity_m_s))
            load = t_m * rp
            J = p.actuator_inertia_kgm2
            e = theta_ref - self.theta_m
            tau = J * (self._w2 * (e + self._wi * self._int_e) - self._2zw * self.omega_m)
            if abs(tau) > p.actuator_torque_Nm:
                tau = math.copysign(p.actuator_torque_Nm, tau)
                sat = True
            else:
                self._int_e += e * dt  # conditional integration: no wind-up at the torque limit
            a = (tau - load) / J  # the motor feels its load
            om = self.omega_m + a * dt
            if abs(om) > p.actuator_speed_rad_s:
                om = math.copysign(p.actuator_speed_rad_s, om)
                sat = True
            self.omega_m = om
            self.theta_m += om * dt
        self.saturated = sat
        xm = self.theta_m * rp
        half = 0.5 * p.bowden_play_m
        if xm - self._xc > half:
            self._xc = xm - half
        elif xm - self._xc < -half:
            self._xc = xm + half
        stretch = self._xc - self.force_N / p.bowden_stiffness_N_m + self.dL[k] + self.external_pull_m
        y = stretch / p.belt_l0_m
        self._z = min(max(self._z + (y - self.elongation) / p.belt_hysteresis_width, -1.0), 1.0)
        self.elongation = y
        self.force_N = self.stiffness_scale * self._f_el(y) * (1.0 + p.belt_hysteresis * self._z)

    def knee_torque(self, k: int) -> float:
        """Assistive torque at the knee at sample ``k`` [N m]: the belt tension after the chain friction times L_a."""
        p = self.plant
        eta = math.exp(p.chain_mu * self.wrap[k] * math.tanh(self.dLdt[k] / p.friction_velocity_m_s))
        return self.force_N * eta * self.moment_arm[k]
