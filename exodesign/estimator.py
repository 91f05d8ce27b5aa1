"""Online knee-torque estimator, eqs. 9-14 (section III-B).

The controller estimates the right knee torque from the IMU angles (ankle
dorsiflexion ``theta_ad``, inversion ``theta_ai``, knee flexion ``theta_kf``)
and the force plate (total vertical ground reaction ``F_gr`` and the CoP
``x_cop, y_cop``), with the calf and foot from :class:`~exodesign.human.Subject`
and the device mass on the calf:

.. math::

    F_{rgr} = F_{gr} (2 x_{cop} + l_{fs}) / (2 l_{fs})                       (14)
    \\tau_d  = -G_d \\cos\\theta_{ai}\\, l_{dcom} \\sin\\theta_{ad}          (10)
    \\tau_c  = -G_c \\cos\\theta_{ai}\\, l_{ccom} \\sin\\theta_{ad}          (11)
    \\tau_f  = -G_f \\cos\\theta_{ai}\\, (l_c \\sin\\theta_{ad} + y_{fcom})   (12, y anterior)
    \\tau_{gr} = F_{rgr} \\cos\\theta_{ai}\\, (l_c \\sin\\theta_{ad} + y_{cop})  (13, y anterior)
    \\tau_k  = -(\\tau_{gr} + \\tau_d + \\tau_c + \\tau_f)                       (9, equilibrium form)

Frame. ``y`` is fore-aft, measured from the ground point below the right
ankle joint centre, **positive anterior** (towards the toes), the same as
``cop_x`` of :func:`exodesign.human.statics`; ``x`` is lateral from the
midpoint between the ankles, positive towards the right foot. Each of
eqs. 10-13 is the moment of a vertical force about the knee, counter-clockwise
seen from the right (x anterior, z up): ``(x_force - x_knee) F_z``, the knee
being ``l_c sin(-theta_ad)`` ahead of the ankle. The returned ``tau_k`` is
positive when the knee extensors must act, like :func:`exodesign.human.knee_torque`.

Where the paper's equations as printed differ (tested in ``tests/test_estimator.py``):

* eqs. 12-13 write ``l_c sin(theta_ad) - y``: that is the moment only if y
  points *posterior* (heel-wards). With a force plate whose y points to the
  toes the printed sign puts the CoP and the foot CoM on the wrong side of the
  ankle (error ``2 F_rgr y_cop`` and ``2 G_f y_fcom``). Here y is anterior and the sign
  is ``+``; :func:`estimate_knee_torque_paper` keeps the printed form.
* eq. 9 writes ``tau_gr - (tau_d + tau_c + tau_f)``. With eqs. 10-12's signs
  the segment terms are moments of the same kind as ``tau_gr`` (all gravity and
  reaction moments about the knee), so static equilibrium of the shank and foot
  adds them: the printed form double counts the segments' weight (error
  ``2 (tau_d + tau_c + tau_f)``) and has the opposite overall sign.
* eq. 12 needs the foot CoM in the *ankle* frame (the paper: "in the world
  frame"); here ``y_fcom`` is the subject's foot CoM ahead of the ankle.
* ``theta_kf`` does not enter eqs. 9-14 (only eq. 15, ``F_ref = tau_k P / L_a(theta_kf)``);
  it is validated and passed through for that step.
* The device CoM position ``l_dcom`` is not given in the paper; the default
  puts it at the calf CoM.

Fed with the static model's own ground reaction and CoP (device mass 0), the
estimate equals :func:`exodesign.human.knee_torque` exactly, for any posture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import check_array_range, check_range
from .human import ADA_RANGE_DEG, GRAVITY, KFA_RANGE_DEG, Subject, check_angle, foot_load_fraction

__all__ = [
    "KneeTorqueEstimate",
    "KneeTorqueEstimator",
    "AIA_RANGE_DEG",
    "PAPER_CALF_MODULE_KG",
    "estimate_knee_torque",
    "estimate_knee_torque_paper",
]

#: Ankle inversion range accepted by the estimator [deg] (a sanity range; the paper gives none).
AIA_RANGE_DEG = (-45.0, 45.0)
#: Mass of the calf module of the prototype (section IV) [kg].
PAPER_CALF_MODULE_KG = 0.85


@dataclass(frozen=True)
class KneeTorqueEstimate:
    """The terms of eqs. 9-14 for the right leg, each (...) float.

    Attributes
    ----------
    tau_k : right knee torque, + = extension needed [N m]
    tau_gr, tau_c, tau_f, tau_d : moments about the knee of the right ground reaction, calf,
        foot and device weight, counter-clockwise seen from the right [N m]
    F_rgr : ground reaction on the right foot (eq. 14) [N]
    theta_kf : knee flexion, passed through for eq. 15 [rad]
    """

    tau_k: np.ndarray
    tau_gr: np.ndarray
    tau_c: np.ndarray
    tau_f: np.ndarray
    tau_d: np.ndarray
    F_rgr: np.ndarray
    theta_kf: np.ndarray


def _terms(subject, theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop, l_fs, device_mass_kg, l_dcom_m, y_sign):
    if not isinstance(subject, Subject):
        raise TypeError(f"subject must be a Subject, got {type(subject).__name__}")
    ad = check_angle("theta_ad", theta_ad, *ADA_RANGE_DEG)
    ai = check_angle("theta_ai", theta_ai, *AIA_RANGE_DEG)
    kf = check_angle("theta_kf", theta_kf, *KFA_RANGE_DEG)
    fgr = check_array_range("F_gr", F_gr, 0.0, np.inf, "N")
    ycop = check_array_range("y_cop", y_cop, -1.0, 1.0, "m")
    w = foot_load_fraction(x_cop, l_fs)
    m_d = check_range("device_mass_kg", device_mass_kg, 0.0, 20.0, "kg")
    shank, foot = subject.segment("shank"), subject.segment("foot")
    l_c = shank.length_m
    l_ccom = shank.com_m  # shank_alt CoM is measured from KJC
    l_dcom = l_ccom if l_dcom_m is None else check_range("l_dcom_m", l_dcom_m, 0.0, l_c, "m")
    y_fcom = subject.foot_com_x_m  # anterior of the ankle
    c = np.cos(ai)
    s = np.sin(ad)
    F_rgr = fgr * w
    tau_d = -m_d * GRAVITY * c * l_dcom * s
    tau_c = -shank.mass_kg * GRAVITY * c * l_ccom * s
    tau_f = -foot.mass_kg * GRAVITY * c * (l_c * s + y_sign * y_fcom)
    tau_gr = F_rgr * c * (l_c * s + y_sign * ycop)
    return tau_gr, tau_c, tau_f, tau_d, F_rgr, kf


def estimate_knee_torque(subject: Subject, theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop, l_fs, *,
                         device_mass_kg: float = PAPER_CALF_MODULE_KG, l_dcom_m: float | None = None
                         ) -> KneeTorqueEstimate:
    """Right knee torque from IMU angles and the force plate, eqs. 9-14 in equilibrium form.

    Parameters
    ----------
    subject : Subject, supplies the calf (``l_c``, ``l_ccom``, ``G_c``) and the foot (``G_f``, ``y_fcom``)
    theta_ad : (...) float, ankle dorsiflexion [rad], -40 to 0 deg (negative: knee ahead of the ankle)
    theta_ai : (...) float, ankle inversion [rad], -45 to 45 deg
    theta_kf : (...) float, knee flexion [rad], 0 to 145 deg (only passed through, for eq. 15)
    F_gr : (...) float, total vertical ground reaction on both feet [N], >= 0
    x_cop : (...) float, lateral CoP from the midpoint between the ankles, + right [m], |x_cop| <= l_fs/2
    y_cop : (...) float, fore-aft CoP ahead of the right ankle joint centre [m], -1 to 1
    l_fs : float, distance between the ankle joints [m]
    device_mass_kg : float, device mass on the calf [kg], 0-20 (calf module 0.85 kg)
    l_dcom_m : float or None, device CoM below the knee along the calf [m]; default the calf CoM

    Returns
    -------
    KneeTorqueEstimate, ``tau_k`` [N m] with + = extension needed

    Raises
    ------
    InputError
        For an argument outside its range (named with the value and the range).
    """
    tau_gr, tau_c, tau_f, tau_d, F_rgr, kf = _terms(subject, theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop,
                                                    l_fs, device_mass_kg, l_dcom_m, +1.0)
    tau_k = -(tau_gr + tau_c + tau_f + tau_d)
    return KneeTorqueEstimate(tau_k, tau_gr, tau_c, tau_f, tau_d, F_rgr, kf)


def estimate_knee_torque_paper(subject: Subject, theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop, l_fs, *,
                               device_mass_kg: float = PAPER_CALF_MODULE_KG, l_dcom_m: float | None = None
                               ) -> KneeTorqueEstimate:
    """Eqs. 9-14 exactly as printed, for comparison (not for control).

    ``y_cop`` and ``y_fcom`` enter with the printed minus sign and
    ``tau_k = tau_gr - (tau_d + tau_c + tau_f)``, in the paper's own sign.
    Arguments as :func:`estimate_knee_torque` (``y_cop`` anterior, as measured).
    """
    tau_gr, tau_c, tau_f, tau_d, F_rgr, kf = _terms(subject, theta_ad, theta_ai, theta_kf, F_gr, x_cop, y_cop,
                                                    l_fs, device_mass_kg, l_dcom_m, -1.0)
    return KneeTorqueEstimate(tau_gr - (tau_d + tau_c + tau_f), tau_gr, tau_c, tau_f, tau_d, F_rgr, kf)


class KneeTorqueEstimator:
    """Eqs. 9-14 (equilibrium form) for one subject, one sample at a time, for the 1 kHz loop.

    The same equations as :func:`estimate_knee_torque` on plain floats (a few microseconds). It
    does not check its inputs: the controller checks every sensor before calling it.

    Parameters
    ----------
    subject : Subject
    l_fs : float, distance between the ankle joints [m]
    device_mass_kg : float, device mass on the calf [kg], 0-20
    l_dcom_m : float or None, device CoM below the knee [m]; default the calf CoM
    """

    __slots__ = ("subject", "l_fs", "_gd", "_gc", "_gf", "_lc", "_yf")

    def __init__(self, subject: Subject, l_fs: float, *, device_mass_kg: float = PAPER_CALF_MODULE_KG,
                 l_dcom_m: float | None = None):
        if not isinstance(subject, Subject):
            raise TypeError(f"subject must be a Subject, got {type(subject).__name__}")
        self.subject = subject
        self.l_fs = check_range("l_fs", l_fs, 1e-3, 2.0, "m")
        m_d = check_range("device_mass_kg", device_mass_kg, 0.0, 20.0, "kg")
        shank, foot = subject.segment("shank"), subject.segment("foot")
        self._lc = shank.length_m
        l_dcom = shank.com_m if l_dcom_m is None else check_range("l_dcom_m", l_dcom_m, 0.0, self._lc, "m")
        self._gd = m_d * GRAVITY * l_dcom  # moments per unit sin(theta_ad) cos(theta_ai)
        self._gc = shank.mass_kg * GRAVITY * shank.com_m
        self._gf = foot.mass_kg * GRAVITY
        self._yf = subject.foot_com_x_m

    def __call__(self, theta_ad: float, theta_ai: float, F_gr: float, x_cop: float, y_cop: float) -> float:
        """Right knee torque [N m], + = extension needed (arguments as :func:`estimate_knee_torque`)."""
        c, s = math.cos(theta_ai), math.sin(theta_ad)
        f_rgr = F_gr * (2.0 * x_cop + self.l_fs) / (2.0 * self.l_fs)
        lever = self._lc * s
        return -c * (f_rgr * (lever + y_cop) - self._gf * (lever + self._yf) - (self._gc + self._gd) * s)
