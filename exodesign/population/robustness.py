"""Robustness Monte Carlo: donning offsets, the knee's moving centre of rotation, IMU misplacement.

What is drawn (every distribution uniform, independent, seeded by ``seed``):

* **donning of the thigh cuff**: D moves by ``dD`` in the thigh frame, each axis
  uniform on +-10 mm (``d_half_m``): a cuff strapped anywhere within a 20 mm square
  of its mark is taken as equally likely;
* **donning of the calf module**: the chain (A and the whole profile) moves by ``dA``
  in the calf frame, each axis uniform on +-5 mm (``a_half_m``);
* **IMU misplacement**: the shank and thigh IMUs are mounted with sagittal pitch
  errors ``e_s``, ``e_t``, each uniform on +-5 deg (``imu_half_deg``); the controller
  then reads ankle dorsiflexion ``ADA + e_s`` and knee flexion ``KFA + e_t - e_s``,
  saturated to the estimator's ranges (ADA -40..0, KFA 0..145 deg) as firmware would.

**The moving knee.** The OpenSim gait2392 knee (``data/knee_gait2392_translation.csv``,
Yamaguchi & Zajac 1989) places the tibia origin in the femur frame at
``p(q) = (tx(q), ty(q))``, ``q = -KFA``, natural cubic splines through the
published knots, continued linearly (end slope) beyond the last knot (-120 deg)
up to 145 deg. A thigh point with knee-frame position ``d0`` at extension is at
``D(theta) = Rot(theta) (d0 - s (p(theta) - p(0)))`` in the calf-fixed knee frame
(:mod:`exodesign.routing`: x anterior, y up, thigh turning counter-clockwise), with
``s`` = the subject's thigh length over the model's femur length ``|ty(0)|``
(OpenSim scales tx, ty with the femur). The fixed-centre model is ``s = 0``.

**Moment arm and torque.** By virtual work the true moment arm is
``l_a = dL/dtheta = (D - E) . dD/dtheta / |D - E|`` (the tangent point's own motion
does not change L to first order), where ``dD/dtheta`` includes the translation's
derivative. The controller commands ``F = P tau_hat / L_a,nom(KFA_meas)`` (eq. 15)
with the design's nominal moment arm and the estimate ``tau_hat`` of eqs. 9-14 at
the measured angles; the knee receives ``F l_a``. The relative torque error is

    ``e = tau_hat l_a(KFA) / (tau L_a,nom(KFA_meas)) - 1``

at the posture of largest demand for each KFA (the workspace scan's worst pose; the
force plate is exact, the device mass is left out so that only the misplacement
shows). With every perturbation zero and ``s = 0``, ``e = 0`` exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..checks import InputError, check_range
from ..human import ADA_RANGE_DEG, KFA_RANGE_DEG, Subject, statics
from ..optimize import demand_curve
from ..routing import moment_arm, route_arrays
from .anthropometry import _data_text

__all__ = [
    "Perturbations",
    "draw_perturbations",
    "KneeTranslation",
    "gait2392_knee",
    "perturbed_moment_arm",
    "RobustnessResult",
    "robustness",
    "GAIT2392_FEMUR_LENGTH_M",
]


@dataclass(frozen=True)
class Perturbations:
    """Monte Carlo draws, ``n`` samples.

    Attributes
    ----------
    dD : (n, 2) float, thigh-cuff offset of D in the thigh frame (x anterior, y along the thigh) [m]
    dA : (n, 2) float, calf-module offset of the chain in the calf frame [m]
    imu_shank, imu_thigh : (n,) float, sagittal IMU mounting errors [rad]
    """

    dD: np.ndarray
    dA: np.ndarray
    imu_shank: np.ndarray
    imu_thigh: np.ndarray

    def __len__(self) -> int:
        return len(self.imu_shank)


def draw_perturbations(n: int, seed: int = 0, *, d_half_m: float = 0.010, a_half_m: float = 0.005,
                       imu_half_deg: float = 5.0) -> Perturbations:
    """Draw ``n`` samples of the uniform distributions of the module docstring.

    Parameters
    ----------
    n : int, >= 1
    seed : int, seed of ``numpy.random.default_rng``
    d_half_m, a_half_m : float, half-widths for D and A per axis [m], 0-0.05
    imu_half_deg : float, half-width of each IMU pitch error [deg], 0-30
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"--samples = {n!r} must be an integer >= 1")
    d = check_range("d_half_m", d_half_m, 0.0, 0.05, "m")
    a = check_range("a_half_m", a_half_m, 0.0, 0.05, "m")
    e = math.radians(check_range("imu_half_deg", imu_half_deg, 0.0, 30.0, "deg"))
    rng = np.random.default_rng(seed)
    return Perturbations(rng.uniform(-d, d, (n, 2)), rng.uniform(-a, a, (n, 2)), rng.uniform(-e, e, n),
                         rng.uniform(-e, e, n))


#: |ty(0)| of gait2392, the generic femur length the translations are given for [m].
GAIT2392_FEMUR_LENGTH_M = 0.3963


@dataclass(frozen=True)
class KneeTranslation:
    """The gait2392 knee translation as a function of knee flexion (see the module docstring).

    Attributes
    ----------
    knots : dict, ``{"tx": (q (m,), value (m,)), "ty": ...}`` as published [rad, m]
    """

    knots: dict

    @property
    def _splines(self):
        from scipy.interpolate import CubicSpline

        sp = self.__dict__.get("_sp")
        if sp is None:
            sp = {k: CubicSpline(q, v, bc_type="natural") for k, (q, v) in self.knots.items()}
            self.__dict__["_sp"] = sp
        return sp

    def _eval(self, name, q, nu):
        spl = self._splines[name]
        q0, q1 = spl.x[0], spl.x[-1]
        qc = np.clip(q, q0, q1)
        if nu == 0:
            v = spl(qc) + (q - qc) * np.where(q < q0, spl(q0, 1), spl(q1, 1))
        else:
            v = np.where((q < q0) | (q > q1), np.where(q < q0, spl(q0, 1), spl(q1, 1)), spl(qc, 1))
        return v

    def displacement(self, theta, scale: float = 1.0):
        """``s (p(theta) - p(0))`` and its derivative d/dtheta, in the femur frame.

        Parameters
        ----------
        theta : (...) float, knee flexion [rad]
        scale : float, thigh length / :data:`GAIT2392_FEMUR_LENGTH_M`

        Returns
        -------
        dp, ddp : (..., 2) float [m], [m/rad]
        """
        q = -np.asarray(theta, dtype=float)
        dp = np.stack([self._eval(k, q, 0) - self._eval(k, np.zeros(1), 0)[0] for k in ("tx", "ty")], axis=-1)
        ddp = -np.stack([self._eval(k, q, 1) for k in ("tx", "ty")], axis=-1)  # dq/dtheta = -1
        return scale * dp, scale * ddp


@lru_cache(maxsize=1)
def gait2392_knee() -> KneeTranslation:
    """The packaged gait2392 knee translation."""
    rows = [ln.split(",") for ln in _data_text("knee_gait2392_translation.csv").splitlines()
            if ln.strip() and not ln.startswith("#")][1:]
    knots = {}
    for k in ("tx", "ty"):
        pts = sorted((float(q), float(v)) for f, q, v in rows if f == k)
        knots[k] = (np.array([p[0] for p in pts]), np.array([p[1] for p in pts]))
    return KneeTranslation(knots)


def perturbed_moment_arm(profile, attachment, theta, dD=(0.0, 0.0), dA=(0.0, 0.0), knee_scale: float = 0.0,
                         knee: KneeTranslation | None = None):
    """True moment arm ``dL/dtheta`` with donning offsets and a moving knee centre, vectorised [m].

    Parameters
    ----------
    profile, attachment : the design
    theta : (k,) float, knee flexion [rad]
    dD, dA : (..., 2) float, offsets of D (thigh frame) and of the chain (calf frame) [m]; leading
        shapes broadcast, the result has shape ``(..., k)``
    knee_scale : float, ``s`` of the module docstring (0: fixed centre)
    knee : KneeTranslation or None, default :func:`gait2392_knee`

    Returns
    -------
    (..., k) float, moment arm [m]

    Raises
    ------
    InputError
        If a perturbed D lies inside the chain profile (no tendon line).
    """
    th = np.asarray(theta, dtype=float)
    dD = np.asarray(dD, dtype=float)[..., None, :]
    dA = np.asarray(dA, dtype=float)[..., None, :]
    if knee_scale:
        dp, ddp = (knee or gait2392_knee()).displacement(th, knee_scale)
    else:
        dp = ddp = np.zeros(th.shape + (2,))
    # effective thigh-frame position of D at each angle (eq. 3 with the knee's translation)
    c4 = attachment.c4 + dD[..., 0] - dp[..., 0]
    c3 = attachment.c3 + dD[..., 1] - dp[..., 1]
    # a chain shifted by dA: a profile point (u, v) is at (u + c2, v - c1) (eq. 2)
    Dx, Dy, rx, ry = route_arrays(profile, th, attachment.c1 - dA[..., 1], attachment.c2 + dA[..., 0], c3, c4)
    c, s = np.cos(th), np.sin(th)
    # dD/dtheta = J Rot (c4, c3) - Rot(theta) s dp'(theta), J the 90 deg turn
    vx = -Dy - (c * ddp[..., 0] - s * ddp[..., 1])
    vy = Dx - (s * ddp[..., 0] + c * ddp[..., 1])
    return -(rx * vx + ry * vy) / np.sqrt(rx * rx + ry * ry)


@dataclass(frozen=True)
class RobustnessResult:
    """Monte Carlo of one design on one subject.

    Attributes
    ----------
    name : str, the design's name
    theta_deg : (k,) float, knee flexion [deg]
    nominal_m : (k,) float, the design's nominal moment arm [m]
    moment_arm_m : (n, k) float, the true moment arm per sample [m]
    torque_ratio : (n, k) float, delivered over intended assistive torque
    demand_Nm : (k,) float, the largest knee torque demand at each KFA [N m]
    knee_scale : float, the moving-knee scale ``s`` (0 = fixed centre)
    """

    name: str
    theta_deg: np.ndarray
    nominal_m: np.ndarray
    moment_arm_m: np.ndarray
    torque_ratio: np.ndarray
    demand_Nm: np.ndarray
    knee_scale: float

    @property
    def moment_arm_error_m(self) -> np.ndarray:
        """(n, k) true minus nominal moment arm [m]."""
        return self.moment_arm_m - self.nominal_m

    @property
    def torque_error(self) -> np.ndarray:
        """(n, k) relative assistive-torque error (0.1 = 10 % too much)."""
        return self.torque_ratio - 1.0

    def bands(self, q=(5.0, 50.0, 95.0)) -> dict:
        """``{"moment_arm_error_m": (3, k), "torque_error": (3, k)}`` percentiles over the samples."""
        return {"moment_arm_error_m": np.percentile(self.moment_arm_error_m, q, axis=0),
                "torque_error": np.percentile(self.torque_error, q, axis=0)}

    def table(self) -> list:
        """Rows for the CSV: one per KFA with the nominal arm, the median and the 5-95 % band."""
        b = self.bands()
        la, te = b["moment_arm_error_m"], b["torque_error"]
        return [{"design": self.name, "kfa_deg": float(t), "nominal_moment_arm_mm": 1e3 * float(n),
                 "moment_arm_error_p5_mm": 1e3 * la[0, i], "moment_arm_error_median_mm": 1e3 * la[1, i],
                 "moment_arm_error_p95_mm": 1e3 * la[2, i], "torque_error_p5_pct": 100 * te[0, i],
                 "torque_error_median_pct": 100 * te[1, i], "torque_error_p95_pct": 100 * te[2, i],
                 "demand_Nm": float(self.demand_Nm[i])}
                for i, (t, n) in enumerate(zip(self.theta_deg, self.nominal_m))]


def robustness(design, subject: Subject, perturbations: Perturbations, *, thigh_length_m: float | None = None,
               moving_knee: bool = True, kfa_deg=None, payload_kg: float = 20.0) -> RobustnessResult:
    """Run the Monte Carlo of the module docstring for one design (a :class:`~exodesign.design.Design`).

    Parameters
    ----------
    design : Design (its profile, attachment and name)
    subject : Subject
    perturbations : Perturbations
    thigh_length_m : float or None, the subject's thigh length [m] for the knee scale; default de Leva's
        thigh (hip to knee joint centre) of the subject
    moving_knee : bool, apply the gait2392 translation (False: fixed centre, s = 0)
    kfa_deg : (k,) float or None, knee flexion grid [deg], default 0-145 every 5 deg
    payload_kg : float, payload in the hands [kg]

    Returns
    -------
    RobustnessResult
    """
    kd = np.arange(0.0, 145.0 + 1e-9, 5.0) if kfa_deg is None else np.asarray(kfa_deg, dtype=float)
    th = np.radians(kd)
    lt = subject.segment("thigh").length_m if thigh_length_m is None else check_range(
        "thigh_length_m", thigh_length_m, 0.2, 0.7, "m")
    s = lt / GAIT2392_FEMUR_LENGTH_M if moving_knee else 0.0
    prof, att = design.profile, design.attachment
    nominal = moment_arm(prof, att, th)
    la = perturbed_moment_arm(prof, att, th, perturbations.dD, perturbations.dA, s)
    tau, poses = demand_curve(subject, th, payload_kg)
    ada, _, hfa = poses[:, 0], poses[:, 1], poses[:, 2]
    st = statics(subject, ada, th, hfa, payload_kg)
    from ..estimator import estimate_knee_torque

    lo_a, hi_a = np.radians(ADA_RANGE_DEG)
    lo_k, hi_k = np.radians(KFA_RANGE_DEG)
    es, et = perturbations.imu_shank[:, None], perturbations.imu_thigh[:, None]
    ada_m = np.clip(ada + es, lo_a, hi_a)
    kfa_m = np.clip(th + et - es, lo_k, hi_k)
    est = estimate_knee_torque(subject, ada_m, 0.0, kfa_m, st.ground_reaction_N, 0.0, st.cop_x, 0.2,
                               device_mass_kg=0.0)
    nominal_meas = moment_arm(prof, att, kfa_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(tau > 0, est.tau_k * la / (np.where(tau > 0, st.knee_torque, 1.0) * nominal_meas), 1.0)
    return RobustnessResult(design.name, kd, nominal, la, ratio, tau, s)
