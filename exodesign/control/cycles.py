"""The three motion cycles of the human experiments (Fig. 10), synthesized with the human model.

Each cycle starts and ends standing upright and is static at every instant (the motions are slow,
as in the paper); the hip flexion is solved so that the whole-body CoP follows the cycle's path:

* ``"squat"``: stand - squat - stand, twice: the knee 0 -> 90 -> 0 deg, the shank tilting forward by
  a third of it, the CoP held where it is when standing ("nearly constant", Fig. 10 cycle 1);
* ``"sway"``: the knee (50 deg) and the ankle (-20 deg) held, the hip swinging so that the CoP moves
  fore and aft over half of the foot (cycle 2);
* ``"shift"``: a shallow squat (knee 30 deg, ankle -10 deg) held while the weight shifts between the
  feet, the assisted (right) leg carrying 10 % to 90 % of it (cycle 3).

The force plate gives the total ground reaction, the lateral CoP (eq. 14's ``x_cop``) and the
fore-aft CoP; the IMUs give the ankle dorsiflexion, inversion (0: the model is sagittal) and knee
flexion. ``tau_k_Nm`` is the true right-knee torque of :func:`exodesign.human.knee_torque` with the
right foot's share of the load: what eqs. 9-14 must recover from those signals. The human model does
not carry the device's mass, so neither does the synthesized force plate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import InputError, check_range
from ..human import HFA_RANGE_DEG, Subject, knee_torque, statics

__all__ = ["CYCLES", "Cycle", "synthesize_cycle", "DEFAULT_ANKLE_DISTANCE_M"]

#: The cycles, in the order of Fig. 10.
CYCLES = ("squat", "sway", "shift")
#: Distance between the ankle joints [m] (eq. 14's l_fs): an assumption, feet about hip-width apart.
DEFAULT_ANKLE_DISTANCE_M = 0.22
_RAMP_S = 1.5


@dataclass(frozen=True)
class Cycle:
    """A synthesized motion cycle, every array (n,) on the time grid ``t``.

    Attributes
    ----------
    name : str, one of :data:`CYCLES`
    subject : Subject
    payload_kg : float, payload in the hands [kg]
    l_fs_m : float, distance between the ankle joints [m]
    t : time [s]
    theta_ad, theta_ai, theta_kf, theta_hf : ankle dorsiflexion, inversion, knee and hip flexion [rad]
    load_fraction : share of the ground reaction on the right foot (eq. 14)
    x_cop_m, y_cop_m : lateral CoP from the midpoint between the ankles (+ right) and fore-aft CoP
        ahead of the ankle [m]
    F_gr_N : total vertical ground reaction [N]
    F_right_N, F_left_N : ground reaction per foot [N]
    tau_k_Nm : true right-knee torque, + = extension needed [N m]
    """

    name: str
    subject: Subject
    payload_kg: float
    l_fs_m: float
    t: np.ndarray
    theta_ad: np.ndarray
    theta_ai: np.ndarray
    theta_kf: np.ndarray
    theta_hf: np.ndarray
    load_fraction: np.ndarray
    x_cop_m: np.ndarray
    y_cop_m: np.ndarray
    F_gr_N: np.ndarray
    F_right_N: np.ndarray
    F_left_N: np.ndarray
    tau_k_Nm: np.ndarray


def _envelope(t, duration):
    """0 -> 1 over the first ramp, 1 -> 0 over the last (smoothstep: no jump in velocity)."""
    up = np.clip(t / _RAMP_S, 0.0, 1.0)
    down = np.clip((duration - t) / _RAMP_S, 0.0, 1.0)
    e = np.minimum(up, down)
    return e * e * (3.0 - 2.0 * e)


def _solve_hip(subject, ada, kfa, cop_target, payload_kg):
    """Hip flexion [rad] putting the static CoP at ``cop_target`` (bisection; the CoP moves forward with HFA)."""
    lo = np.full(ada.shape, math.radians(HFA_RANGE_DEG[0]))
    hi = np.full(ada.shape, math.radians(HFA_RANGE_DEG[1]))
    c_lo = statics(subject, ada, kfa, lo, payload_kg).cop_x
    c_hi = statics(subject, ada, kfa, hi, payload_kg).cop_x
    if np.any(cop_target < np.minimum(c_lo, c_hi) - 1e-9) or np.any(cop_target > np.maximum(c_lo, c_hi) + 1e-9):
        raise InputError("the cycle's CoP path cannot be reached by the hip alone for this subject and payload")
    rising = c_hi > c_lo
    for _ in range(30):  # 140 deg / 2**30: 2e-9 rad
        mid = 0.5 * (lo + hi)
        c = statics(subject, ada, kfa, mid, payload_kg).cop_x
        above = (c > cop_target) == rising
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return 0.5 * (lo + hi)


def synthesize_cycle(subject: Subject, cycle: str = "squat", payload_kg: float = 0.0, *, dt: float = 1e-3,
                     duration_s: float = 10.0, l_fs_m: float = DEFAULT_ANKLE_DISTANCE_M) -> Cycle:
    """One of the Fig. 10 motion cycles for ``subject``, sampled every ``dt``.

    Parameters
    ----------
    subject : Subject
    cycle : str, ``"squat"``, ``"sway"`` or ``"shift"``
    payload_kg : float, payload in the hands [kg], 0-60 (the paper: 0 and 10 kg)
    dt : float, sample period [s], 1e-4 to 0.1
    duration_s : float, length [s], 4-120
    l_fs_m : float, distance between the ankle joints [m], 0.05-0.6

    Returns
    -------
    Cycle

    Raises
    ------
    InputError
        For an unknown cycle or an argument outside its range.
    """
    if not isinstance(subject, Subject):
        raise TypeError(f"subject must be a Subject, got {type(subject).__name__}")
    if cycle not in CYCLES:
        raise InputError(f"cycle = {cycle!r} is not one of {CYCLES}")
    payload = check_range("payload_kg", payload_kg, 0.0, 60.0, "kg")
    dt = check_range("dt", dt, 1e-4, 0.1, "s")
    duration = check_range("duration_s", duration_s, 4.0, 120.0, "s")
    l_fs = check_range("l_fs_m", l_fs_m, 0.05, 0.6, "m")
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    e = _envelope(t, duration)
    zero = np.zeros_like(t)
    cop_stand = float(statics(subject, 0.0, 0.0, 0.0, payload).cop_x)
    w = np.full(t.shape, 0.5)
    cop = np.full(t.shape, cop_stand)
    if cycle == "squat":
        period = duration / 2.0
        kfa = math.radians(45.0) * (1.0 - np.cos(2.0 * math.pi * t / period))
        ada = -kfa / 3.0
    elif cycle == "sway":
        kfa, ada = math.radians(50.0) * e, math.radians(-20.0) * e
        support = subject.toe_x_m - subject.heel_x_m
        mid = 0.5 * (subject.toe_x_m + subject.heel_x_m)
        # ramp to the middle of the foot, then sway over half of it
        cop = cop_stand + e * (mid - cop_stand) + e * 0.25 * support * np.sin(2.0 * math.pi * t / 3.5)
    else:
        kfa, ada = math.radians(30.0) * e, math.radians(-10.0) * e
        w = 0.5 + 0.4 * e * np.sin(2.0 * math.pi * t / 3.5)
    # the hip is solved every 10 ms and interpolated: the motion is smooth, the CoP path holds to ~10 um
    idx = np.unique(np.r_[np.arange(0, t.size, max(1, int(round(0.01 / dt)))), t.size - 1])
    hfa = np.interp(t, t[idx], _solve_hip(subject, ada[idx], kfa[idx], cop[idx], payload))
    st = statics(subject, ada, kfa, hfa, payload)
    fgr = np.full(t.shape, float(st.ground_reaction_N))
    tau = knee_torque(subject, ada, kfa, hfa, payload, load_fraction=w)
    return Cycle(cycle, subject, payload, l_fs, t, ada, zero, kfa, hfa, w, (w - 0.5) * l_fs, np.asarray(st.cop_x),
                 fgr, w * fgr, (1.0 - w) * fgr, tau)
