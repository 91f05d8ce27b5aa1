"""Figures of a closed-loop run, like the rows of the paper's Fig. 10: compute with
:func:`exodesign.control.simulate`, then plot here."""

from __future__ import annotations

import numpy as np

from .canvas import figure as _figure, png as _png

__all__ = ["plot_run", "run_png", "plot_cycles", "cycles_png"]

_ROWS = ("angles", "cop", "foot", "torque", "force", "motor")


def _fault_line(ax, r):
    if r.fault_time_s is not None:
        ax.axvline(r.fault_time_s, color="r", lw=0.8, ls="--")


def _draw(axes, r, style="-", label=""):
    deg = np.degrees
    a = dict(zip(_ROWS, axes))
    suffix = f" {label}" if label else ""
    ax = a["angles"]
    for y, name in ((r.theta_ad_rad, "ADA"), (r.theta_ai_rad, "AIA"), (r.theta_kf_rad, "KFA"), (r.theta_hf_rad, "HFA")):
        ax.plot(r.t, deg(y), style, lw=1, label=name + suffix)
    ax.set_ylabel("angle [deg]")
    ax = a["cop"]
    ax.plot(r.t, r.x_cop_m * 1e3, style, lw=1, label="x (lateral)" + suffix)
    ax.plot(r.t, r.y_cop_m * 1e3, style, lw=1, label="y (fore-aft)" + suffix)
    ax.set_ylabel("CoP [mm]")
    ax = a["foot"]
    ax.plot(r.t, r.F_right_N, style, lw=1, label="right foot" + suffix)
    ax.plot(r.t, r.F_left_N, style, lw=1, label="left foot" + suffix)
    ax.set_ylabel("ground force [N]")
    ax = a["torque"]
    ax.plot(r.t, r.tau_k_Nm, style, color="0.4", lw=1, label="knee torque (model)" + suffix)
    ax.plot(r.t, r.tau_est_Nm, style, color="0.7", lw=0.6, label="estimate, eqs. 9-14" + suffix)
    ax.plot(r.t, r.torque_ref_Nm, style, color="tab:blue", lw=1.2, label=f"{r.assist * 100:.0f} % reference" + suffix)
    ax.plot(r.t, r.torque_Nm, style, color="tab:green", lw=0.8, label="at the knee (after friction)" + suffix)
    ax.set_ylabel("torque [N m]")
    ax = a["force"]
    ax.plot(r.t, r.force_ref_N, style, color="tab:blue", lw=1.2, label="F_ref" + suffix)
    ax.plot(r.t, r.force_N, style, color="tab:green", lw=0.8, label="F (belt)" + suffix)
    ax.plot(r.t, r.force_N - r.force_ref_N, style, color="tab:red", lw=0.6, label="error" + suffix)
    ax.set_ylabel("tendon force [N]")
    ax = a["motor"]
    ax.plot(r.t, r.theta_ref_rad, style, color="tab:blue", lw=1.2, label="theta_ref" + suffix)
    ax.plot(r.t, r.motor_rad, style, color="tab:green", lw=0.8, label="theta_m" + suffix)
    ax.set_ylabel("pulley [rad]")
    for ax in axes:
        _fault_line(ax, r)


def plot_run(result, axes=None, *, other=None):
    """Draw a run as six stacked rows: joint angles, CoP, per-foot ground force, knee torque with the
    assistance reference, F_ref against F with the error, theta_ref against theta_m.

    Parameters
    ----------
    result : SimulationResult
    axes : sequence of 6 matplotlib Axes or None (a new figure)
    other : SimulationResult or None, a second run drawn dashed (e.g. with the payload)

    Returns
    -------
    the Figure
    """
    if axes is None:
        fig = _figure((9, 13))
        axes = fig.subplots(len(_ROWS), 1, sharex=True)
    fig = axes[0].figure
    _draw(axes, result, "-", "w" if other is not None else "")
    if other is not None:
        _draw(axes, other, "--", "o")
    m = result.metrics
    title = (f"{result.cycle}, P = {result.assist * 100:.0f} %, payload {result.payload_kg:g} kg:\nforce RMS "
             f"{m.get('force_rms_pct', float('nan')):.1f} %, torque RMS {m.get('torque_rms_pct', float('nan')):.1f} %, "
             f"max belt {m['max_belt_elongation'] * 100:.0f} %")
    if result.fault_kind:
        title += f"; fault {result.fault_kind} at {result.fault_time_s:.3f} s"
    axes[0].set_title(title, fontsize=9)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper right", ncol=2)
    axes[-1].set_xlabel("time [s]")
    return fig


def run_png(result, *, other=None, dpi: int = 110) -> bytes:
    """:func:`plot_run` as PNG bytes."""
    return _png(plot_run(result, other=other), dpi)


def plot_cycles(pairs):
    """Fig. 10 side by side: one column per cycle, without ("w", solid) and with ("o", dashed) the payload.

    Parameters
    ----------
    pairs : sequence of (SimulationResult, SimulationResult), one (without, with) per cycle

    Returns
    -------
    the Figure
    """
    fig = _figure((5 * len(pairs), 13))
    axes = fig.subplots(len(_ROWS), len(pairs), sharex="col", squeeze=False)
    for j, (w, o) in enumerate(pairs):
        plot_run(w, axes[:, j], other=o)
    return fig


def cycles_png(pairs, *, dpi: int = 90) -> bytes:
    """:func:`plot_cycles` as PNG bytes."""
    return _png(plot_cycles(pairs), dpi)
