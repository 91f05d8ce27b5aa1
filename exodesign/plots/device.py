"""Figures of the device at work: the chain on the leg (the paper's Fig. 2) and the test-bed torque (Fig. 9b).

Geometry is drawn in millimetres in the knee frame of :mod:`exodesign.routing` (origin at the knee
centre, y along the calf towards the thigh, x anterior); angles are in degrees on the axes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["device_pose", "plot_device", "plot_device_poses", "plot_testbed"]

_MM = 1e3


def device_pose(profile, attachment, theta, *, n_elements: int = 5) -> dict:
    """Where the chain is at one knee angle: locked from A to E, loose on the tendon beyond E.

    The elements between A and E lie against their contact faces and form the taut hull; the
    elements beyond E hang on the straight tendon from E towards D (section II-A, Fig. 2). The
    loose part is drawn as that straight run, of the chain's remaining hull length (at most |DE|).

    Parameters
    ----------
    profile : ChainProfile
    attachment : Attachment
    theta : float, knee flexion [rad]
    n_elements : int, number of chain elements (their joints at equal hull length)

    Returns
    -------
    dict of (k, 2) float arrays in the knee frame [m]: ``locked`` (A..E polyline), ``loose``
    (E..end of chain, 2 points), ``joints_locked``, ``joints_loose`` (element joints), and
    ``D``, ``E``, ``A`` (2,) [m], ``s_E`` the hull length A..E [m], ``state`` the contact state name
    """
    from ..routing import route, taut_hull
    from ..tissue import formed_chain

    r = route(profile, attachment, np.array([float(theta)]), with_length=True)
    D, E = r.D[0], r.E[0]
    dE = float(np.hypot(*(D - E)))
    s_E = float(r.path_length[0]) - dE
    total = taut_hull(profile).length
    locked = formed_chain(profile, attachment, r.E)[0]
    locked = locked[np.r_[True, np.any(np.diff(locked, axis=0) != 0, axis=1)]]
    u = (D - E) / dE
    rest = min(max(total - s_E, 0.0), dE)
    loose = np.array([E, E + rest * u])
    seg = np.hypot(*np.diff(locked, axis=0).T)
    S = np.r_[0.0, np.cumsum(seg)]
    s_joint = total * np.arange(1, n_elements) / n_elements
    on = s_joint <= S[-1]
    joints_locked = np.column_stack([np.interp(s_joint[on], S, locked[:, i]) for i in (0, 1)])
    off = s_joint[~on] - S[-1]
    joints_loose = E + np.minimum(off, rest)[:, None] * u[None, :]
    return {"locked": locked, "loose": loose, "joints_locked": joints_locked, "joints_loose": joints_loose,
            "D": D, "E": E, "A": locked[0], "s_E": s_E, "state": str(r.state_names[0])}


def plot_device(tissue, profile, attachment, theta, ax=None, *, n_elements: int = 5, legend: bool = True,
                quad_segs: int = 32):
    """The device on the leg at one knee angle (the paper's Fig. 2), in mm.

    Tissue outline, the chain locked from A to E (thick), its loose elements beyond E on the
    tendon (dashed), the free tendon D-E, the Bowden termination D, E and the knee centre O.
    The axis limits hold every drawn point, D included.

    Parameters
    ----------
    tissue : exodesign.tissue.KneeTissue
    profile, attachment : ChainProfile, Attachment
    theta : float, knee flexion [rad]
    ax : matplotlib Axes or None
    n_elements : int, chain elements (joints marked)
    legend : bool

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    from ..tissue import tissue_polygon

    if ax is None:
        _, ax = plt.subplots(figsize=(4, 6))
    pose = device_pose(profile, attachment, theta, n_elements=n_elements)
    poly = tissue_polygon(tissue, float(theta), quad_segs=quad_segs)
    pts = []
    for k, g in enumerate(getattr(poly, "geoms", [poly])):
        xy = np.asarray(g.exterior.coords) * _MM
        pts.append(xy)
        ax.fill(xy[:, 0], xy[:, 1], color="peachpuff", lw=0, zorder=1)
        ax.plot(xy[:, 0], xy[:, 1], color="sienna", lw=0.8, zorder=2, label=None if k else "tissue (knee frame)")
    D, E = pose["D"] * _MM, pose["E"] * _MM
    lk, lo = pose["locked"] * _MM, pose["loose"] * _MM
    ax.plot([D[0], E[0]], [D[1], E[1]], "-", color="C3", lw=1.2, zorder=3, label="tendon D-E")
    ax.plot(lk[:, 0], lk[:, 1], "-", color="k", lw=4, solid_capstyle="round", zorder=4, label="chain locked A..E")
    if np.hypot(*(lo[1] - lo[0])) > 1e-3:
        ax.plot(lo[:, 0], lo[:, 1], "--", color="0.35", lw=3, zorder=4, label="chain loose beyond E")
    j = np.vstack([pose["joints_locked"], pose["joints_loose"]]) * _MM
    if len(j):
        ax.plot(j[:, 0], j[:, 1], "o", ms=3.5, mfc="w", mec="k", zorder=5, label="element joints")
    ax.plot(*(pose["A"] * _MM), "o", color="gold", mec="k", ms=7, zorder=6, label="A (chain start)")
    ax.plot(*E, "o", color="purple", ms=7, zorder=6, label="E (tangent point)")
    ax.plot(*D, "s", color="green", ms=7, zorder=6, label="D (Bowden termination)")
    ax.plot(0, 0, "k+", ms=12, mew=2, zorder=6, label="O (knee centre)")
    allp = np.vstack([*pts, lk, lo, D[None], [[0.0, 0.0]]])
    lo_xy, hi_xy = allp.min(axis=0), allp.max(axis=0)
    pad = 0.06 * float(np.max(hi_xy - lo_xy))
    ax.set_xlim(lo_xy[0] - pad, hi_xy[0] + pad)
    ax.set_ylim(lo_xy[1] - pad, hi_xy[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x anterior [mm]")
    ax.set_ylabel("y along the calf [mm]")
    # the contact state belongs to this pose: in the title, not in a legend shared by several poses
    ax.set_title(f"KFA {math.degrees(float(theta)):.0f}\N{DEGREE SIGN}: E on {pose['state']}", fontsize="medium")
    if legend:
        ax.legend(loc="best", fontsize="x-small")
    return ax


def plot_device_poses(tissue, profile, attachment, theta, axes, *, n_elements: int = 5, quad_segs: int = 32):
    """The device at several knee angles (Fig. 2), one pose per axes, on shared axis limits [mm].

    Each panel's title names its contact state; the legend entries of all panels are returned once
    each, for one legend shared by the figure.

    Parameters
    ----------
    tissue, profile, attachment : as :func:`plot_device`
    theta : (k,) float, knee flexion of each panel [rad]
    axes : k matplotlib Axes

    Returns
    -------
    (handles, labels) : lists, the union of the panels' legend entries in first-seen order
    """
    axes = list(axes)
    for ax, th in zip(axes, theta, strict=True):
        plot_device(tissue, profile, attachment, th, ax, n_elements=n_elements, legend=False, quad_segs=quad_segs)
    # one scale for all poses: the union of each panel's limits (each holds all its points, D included)
    xs = np.array([ax.get_xlim() for ax in axes])
    ys = np.array([ax.get_ylim() for ax in axes])
    for i, ax in enumerate(axes):
        ax.set_xlim(xs[:, 0].min(), xs[:, 1].max())
        ax.set_ylim(ys[:, 0].min(), ys[:, 1].max())
        if i:  # one scale: the first panel's y label says it for all
            ax.set_ylabel("")
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    return handles, labels


def plot_testbed(theta_deg, torque_Nm: dict, ax=None, *, point=(145.0, 38.0), point_label="paper: 38 N m at 145\N{DEGREE SIGN}"):
    """Assistive torque on the knee test bed against knee flexion at several belt stretches (Fig. 9b).

    Parameters
    ----------
    theta_deg : (n,) float, knee flexion [deg]
    torque_Nm : dict, label (e.g. ``"100 %"``) -> (n,) float torque = moment arm x belt force [N m]
    point : (theta [deg], torque [N m]) or None, a published point to mark
    point_label : str

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.8))
    th = np.asarray(theta_deg, dtype=float)
    for i, (name, tq) in enumerate(torque_Nm.items()):
        ax.plot(th, np.asarray(tq, dtype=float), color=f"C{i}", lw=1.8, label=f"belt stretch {name}")
    if point is not None:
        ax.plot(*point, "k*", ms=13, label=point_label, clip_on=False, zorder=5)
    ax.set_xlabel("knee flexion [deg]")
    ax.set_ylabel("assistive torque [N m]")
    ax.set_xlim(th.min(), th.max() + 3)
    ax.set_ylim(0, None)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="upper left")
    return ax
