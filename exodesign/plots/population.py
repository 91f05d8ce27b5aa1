"""Population figures: robustness bands, sweep scatter plots, the size chart (compute first, then plot)."""

from __future__ import annotations

import numpy as np

from . import canvas

__all__ = [
    "plot_robustness", "robustness_png", "sweep_png", "size_chart_png", "unserved_png"]


def robustness_png(results, *, dpi: int = 110) -> bytes:
    """:func:`plot_robustness` as PNG bytes."""
    fig = canvas.figure((10.0, 4.2))
    plot_robustness(results, (fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)))
    return canvas.png(fig, dpi)


def plot_robustness(results, axes):
    """Moment-arm and assistive-torque error against KFA, median and 5-95 % band, one colour per design.

    Parameters
    ----------
    results : sequence of :class:`exodesign.population.robustness.RobustnessResult`
    axes : two matplotlib Axes (moment-arm error [mm], torque error [%])
    """
    ax1, ax2 = axes
    for k, r in enumerate(results):
        col = f"C{k}"
        b = r.bands()
        la, te = 1e3 * b["moment_arm_error_m"], 100 * b["torque_error"]
        ax1.fill_between(r.theta_deg, la[0], la[2], color=col, alpha=0.25, lw=0)
        ax1.plot(r.theta_deg, la[1], color=col, label=f"{r.name} (median, 5-95 %)")
        ax2.fill_between(r.theta_deg, te[0], te[2], color=col, alpha=0.25, lw=0)
        ax2.plot(r.theta_deg, te[1], color=col, label=r.name)
    for ax in (ax1, ax2):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("knee flexion KFA [deg]")
        ax.grid(alpha=0.3)
    ax1.set_ylabel("moment arm error, true - nominal [mm]")
    ax2.set_ylabel("assistive torque error [%]")
    ax2.set_ylim(-60, 100)
    s = results[0].knee_scale if results else 0.0
    ax1.set_title(f"donning + {'moving knee (gait2392 x %.2f)' % s if s else 'fixed knee'}", fontsize=9)
    ax2.set_title("+ IMU misplacement, controller uses the nominal arm", fontsize=9)
    ax1.legend(fontsize=7)
    return ax1.figure


def sweep_png(stature_m, girth_m, columns: dict, *, ok=None, dpi: int = 100) -> bytes:
    """Each column of ``columns`` against stature and against lower-thigh girth (one row per column).

    Parameters
    ----------
    stature_m, girth_m : (n,) float, stature and lower-thigh circumference [m]
    columns : dict of label -> (n,) float (already in the unit of the label)
    ok : (n,) bool or None, mark the subjects whose sizing failed (drawn as crosses)
    """
    n = len(columns)
    fig = canvas.figure((9.0, 2.3 * n))
    ok = np.ones(len(stature_m), bool) if ok is None else np.asarray(ok, bool)
    for i, (label, v) in enumerate(columns.items()):
        v = np.asarray(v, dtype=float)
        for j, (x, xl) in enumerate(((1e3 * np.asarray(stature_m), "stature [mm]"),
                                     (1e3 * np.asarray(girth_m), "lower-thigh circumference [mm]"))):
            ax = fig.add_subplot(n, 2, 2 * i + j + 1)
            ax.scatter(x[ok], v[ok], s=6, alpha=0.6)
            if np.any(~ok):
                ax.scatter(x[~ok], np.zeros(int((~ok).sum())), marker="x", s=10, color="C3", label="failed")
            ax.set_ylabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            if i == n - 1:
                ax.set_xlabel(xl, fontsize=8)
    return canvas.png(fig, dpi)


def size_chart_png(stature_edges_m, girth_edges_m, table, coverage, *, points=None, dpi: int = 110) -> bytes:
    """The tape-measure rule as coloured cells, and coverage against the number of sizes.

    Parameters
    ----------
    stature_edges_m : (a+1,) float, stature band edges [m]
    girth_edges_m : (b+1,) float, lower-thigh circumference band edges [m]
    table : (a, b) array of str, size name per cell
    coverage : dict, ``{"k": [...], "in_sample": [...], "cross_validated": [...]}`` fractions
    points : (n, 2) float or None, (stature, girth) of the subjects [m], drawn as dots
    """
    fig = canvas.figure((10.0, 4.2))
    ax = fig.add_subplot(1, 2, 1)
    table = np.asarray(table)
    names = sorted(set(table.ravel()))
    code = np.vectorize(names.index)(table)
    se, ge = 1e3 * np.asarray(stature_edges_m), 1e3 * np.asarray(girth_edges_m)
    ax.pcolormesh(ge, se, code, cmap="tab10", vmin=0, vmax=9, alpha=0.55)
    for i in range(table.shape[0]):
        for j in range(table.shape[1]):
            ax.text(0.5 * (ge[j] + ge[j + 1]), 0.5 * (se[i] + se[i + 1]), table[i, j], ha="center", va="center",
                    fontsize=7)
    if points is not None:
        p = 1e3 * np.asarray(points)
        ax.scatter(p[:, 1], p[:, 0], s=2, color="k", alpha=0.3)
    ax.set_xlabel("lower-thigh circumference [mm]")
    ax.set_ylabel("stature [mm]")
    ax.set_title("size by tape measure", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    k = coverage["k"]
    ax2.plot(k, 100 * np.asarray(coverage["in_sample"]), "o-", label="best size, in sample")
    ax2.plot(k, 100 * np.asarray(coverage["cross_validated"]), "s--", label="best size, cross-validated")
    if "rule_in_sample" in coverage:
        ax2.plot(k, 100 * np.asarray(coverage["rule_in_sample"]), "^-", label="tape-measure rule, in sample")
    if "rule_cross_validated" in coverage:
        ax2.plot(k, 100 * np.asarray(coverage["rule_cross_validated"]), "v--", label="tape-measure rule, cross-validated")
    ax2.axhline(95.0, color="k", lw=0.6)
    ax2.set_xlabel("number of sizes K")
    ax2.set_ylabel("subjects served [%]")
    ax2.set_ylim(0, 101)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    return canvas.png(fig, dpi)


def unserved_png(girth_mm, bmi, reasons, windows_mm, labels, *, dpi: int = 110) -> bytes:
    """People over lower-thigh girth and BMI, served or not (by the failing check), and each candidate's
    girth window.

    Parameters
    ----------
    girth_mm, bmi : (n,) float, lower-thigh circumference [mm] and body-mass index [kg/m^2]
    reasons : (n,) str, ``""`` (served) or the failing check (:func:`exodesign.population.sizes.unserved_reasons`)
    windows_mm : (m, 2) float, lowest and highest girth each candidate serves [mm] (NaN: nobody)
    labels : (m,) str, the candidates' names
    """
    fig = canvas.figure((9.0, 5.0))
    ax = fig.add_subplot(1, 1, 1)
    g, b, why = np.asarray(girth_mm, float), np.asarray(bmi, float), np.asarray(reasons, dtype=object)
    ax.scatter(g[why == ""], b[why == ""], s=4, color="0.6", label=f"served ({int(np.sum(why == ''))})")
    for r, c, mk in (("clearance", "tab:red", "x"), ("protrusion", "tab:blue", "+"), ("assist", "tab:orange", "^")):
        sel = why == r
        if sel.any():
            ax.scatter(g[sel], b[sel], s=22, color=c, marker=mk, label=f"no candidate: {r} ({int(sel.sum())})")
    w = np.asarray(windows_mm, float).reshape(-1, 2)
    top = np.nanmax(b) if b.size else 40.0
    for j, ((lo, hi), name) in enumerate(zip(w, labels)):
        y = top + 1.0 + 0.8 * j
        if np.isfinite(lo):
            ax.plot([lo, hi], [y, y], lw=3, color=f"C{j % 10}")
            ax.text(hi + 2, y, name, fontsize=6, va="center")
    ax.set_xlabel("lower-thigh circumference [mm]")
    ax.set_ylabel("BMI [kg/m$^2$]")
    ax.set_title("who the candidates serve; bars: each candidate's girth window", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return canvas.png(fig, dpi)
