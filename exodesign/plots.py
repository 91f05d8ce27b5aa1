"""Figures. matplotlib is imported inside each function only."""

from __future__ import annotations

import math

__all__ = ["plot_posture"]


def plot_posture(subject, ada, kfa, hfa, ax=None, *, payload_kg: float = 20.0, annotate: bool = True):
    """Draw the sagittal link model of :mod:`exodesign.human` for one posture, with its angle conventions.

    Parameters
    ----------
    subject : exodesign.human.Subject
    ada, kfa, hfa : float, ankle dorsiflexion, knee flexion, hip flexion [rad]
    ax : matplotlib Axes or None (a new figure)
    payload_kg : float, payload in the hands [kg]
    annotate : bool, write the angles and mark the CoM, CoP and support

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    from .human import segment_points, statics

    p = {k: v.reshape(2) for k, v in segment_points(subject, ada, kfa, hfa, payload_kg).items()}
    if ax is None:
        _, ax = plt.subplots(figsize=(4, 6))
    chain = ["ankle", "knee", "hip", "shoulder", "vertex"]
    ax.plot([p["heel"][0], p["toe"][0]], [0, 0], "k-", lw=4, solid_capstyle="butt", label="support (heel-toe)")
    ax.plot([p["heel"][0], p["ankle"][0], p["toe"][0]], [0, p["ankle"][1], 0], "k-", lw=1)
    ax.plot([p[k][0] for k in chain], [p[k][1] for k in chain], "o-", color="C0", lw=2, label="links")
    arm = ["shoulder", "elbow", "wrist", "fingers"]
    ax.plot([p[k][0] for k in arm], [p[k][1] for k in arm], "o-", color="C1", lw=1.5, label="arm")
    ax.plot(*p["com_payload"], "s", color="C3", ms=10 if payload_kg > 0 else 0, label=f"payload {payload_kg:g} kg")
    for k, v in p.items():
        if k.startswith("com_") and k != "com_payload":
            ax.plot(*v, "+", color="0.4")
    if annotate:
        st = statics(subject, ada, kfa, hfa, payload_kg)
        ax.plot(*p["com"], "x", color="C2", ms=10, mew=2, label="whole-body CoM")
        ax.plot(float(st.cop_x), 0.0, "^", color="C2", ms=10, label="CoP" + ("" if bool(st.cop_inside) else " (outside)"))
        ax.plot([float(st.cop_x)] * 2, [0.0, p["com"][1]], ":", color="C2")
        deg = math.degrees
        txt = {"ankle": f"ADA {deg(float(ada)):.0f}\N{DEGREE SIGN}", "knee": f"KFA {deg(float(kfa)):.0f}\N{DEGREE SIGN}",
               "hip": f"HFA {deg(float(hfa)):.0f}\N{DEGREE SIGN}"}
        for k, t in txt.items():
            ax.annotate(t, p[k], xytext=(8, 0), textcoords="offset points", va="center")
        ax.set_title(f"knee {float(st.knee_torque):.1f} N m/leg (+ ext.)", fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("x anterior [m]")
    ax.set_ylabel("z up [m]")
    ax.legend(loc="upper right", fontsize="small")
    return ax
