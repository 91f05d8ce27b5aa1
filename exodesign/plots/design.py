"""Figures of a design: profile, tissue, posture, moment arm, force map, capacity, report. Every function imports matplotlib inside itself and returns PNG bytes or draws on given axes."""

from __future__ import annotations

import math

import numpy as np

from .canvas import figure as _figure, png as _png

__all__ = [
    "chain_preview",
    "plot_tissue",
    "plot_posture",
    "plot_moment_arm",
    "plot_force_map",
    "plot_capacity",
    "plot_pareto",
    "report_png",
]


def _section_polygons(mesh, z=0.0):
    """Shapely polygons of a trimesh section at height ``z`` (x, y of the mesh; empty list if it misses).

    Closed section loops are combined even-odd (symmetric difference), so holes come out as holes.
    """
    from functools import reduce

    sec = mesh.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
    if sec is None:
        return []
    planar, _ = sec.to_2D(to_2D=np.eye(4))
    loops = [p for p in planar.polygons_closed if p is not None and p.area > 0]
    if not loops:
        return []
    area = reduce(lambda a, b: a.symmetric_difference(b), loops)
    return list(getattr(area, "geoms", [area]))


def _draw_polygons(ax, polys, shift=(0.0, 0.0), flip=1.0, fill=None, **style):
    for poly in polys:
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)
            x, y = xy[:, 0] + shift[0], flip * xy[:, 1] + shift[1]
            if fill is not None and ring is poly.exterior:
                ax.fill(x, y, color=fill, lw=0)
            ax.plot(x, y, **style)


def chain_preview(meshes: dict, profile=None, *, dpi: int = 110) -> bytes:
    """PNG preview of exported chain meshes: the elements in a row and the locked assembly.

    Parameters
    ----------
    meshes : dict, name -> trimesh.Trimesh [mm]; ``element_*`` in their chord frames and
        ``chain_assembly_locked`` in the profile frame
    profile : ChainProfile or None, eq. 1 drawn over the assembly (converted to mm)
    dpi : int

    Returns
    -------
    bytes, the PNG file
    """

    elems = sorted((k for k in meshes if k.startswith("element_")), key=lambda k: int(k.split("_")[1]))
    asm = meshes.get("chain_assembly_locked")
    fig = _figure(figsize=(11, 4.6))
    ax0, ax1 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.5, 1]})
    x_off = 0.0
    for k in elems:
        m = meshes[k]
        lo, hi = m.bounds
        w2 = 0.5 * (hi[2] - lo[2])
        shift = (x_off - lo[0], 0.0)
        # chord frames have y towards the inner face: draw -y so the groove opens upwards
        _draw_polygons(ax0, _section_polygons(m, 0.0), shift, -1.0, fill="0.85", color="C0", lw=1.0)
        _draw_polygons(ax0, _section_polygons(m, 0.9 * w2), shift, -1.0, color="C1", lw=0.7, ls="--")
        ax0.text(x_off + 0.5 * (hi[0] - lo[0]), -hi[1] - 5.0, k.replace("element_", "#"), ha="center", fontsize=8)
        x_off += hi[0] - lo[0] + 6.0
    ax0.set_aspect("equal")
    ax0.set_title("elements in chord frames, groove up (filled: z = 0, dashed: outer knuckle)", fontsize=9)
    ax0.set_xlabel("x [mm]")
    ax0.set_ylabel("-y [mm]")
    if asm is not None:
        _draw_polygons(ax1, _section_polygons(asm, 0.0), fill="0.8", color="0.3", lw=0.6)
    if profile is not None:
        p = profile.points(300) * 1e3
        ax1.plot(p[:, 0], p[:, 1], "r-", lw=0.8, label="eq. 1")
        ax1.legend(fontsize=8, loc="lower left")
    ax1.set_aspect("equal")
    ax1.set_title("locked assembly, section z = 0 (profile frame)", fontsize=9)
    ax1.set_xlabel("x [mm]")
    return _png(fig, dpi)


def plot_tissue(tissue, theta, ax=None, *, profile=None, attachment=None, quad_segs: int = 32):
    """Draw the knee tissue model (:mod:`exodesign.tissue`) at one or more knee angles, in mm (knee frame).

    Parameters
    ----------
    tissue : exodesign.tissue.KneeTissue
    theta : float or (n,) float, knee flexion [rad]; several angles are overlaid
    ax : matplotlib Axes or None
    profile, attachment : ChainProfile, Attachment or None; if both are given, the formed
        chain A..E and the free tendon D-E are drawn at each angle
    quad_segs : int, outline resolution (segments per quarter circle)

    Returns
    -------
    matplotlib Axes
    """
    import math

    import matplotlib.pyplot as plt

    from ..tissue import formed_chain, primitive_positions, tissue_polygon

    ths = np.atleast_1d(np.asarray(theta, dtype=float))
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    for i, th in enumerate(ths):
        col = f"C{i % 10}"
        poly = tissue_polygon(tissue, float(th), quad_segs=quad_segs)
        for k, g in enumerate(getattr(poly, "geoms", [poly])):
            x, y = (np.asarray(v) * 1e3 for v in g.exterior.xy)
            ax.fill(x, y, color=col, alpha=0.15, lw=0)
            ax.plot(x, y, color=col, lw=1, label=None if k else f"tissue {math.degrees(th):.0f}\N{DEGREE SIGN}")
        P0, P1, _ = (np.asarray(v) * 1e3 for v in primitive_positions(tissue, float(th)))
        ax.plot(np.c_[P0[:, 0], P1[:, 0]].T, np.c_[P0[:, 1], P1[:, 1]].T, "+:", color=col, lw=0.6)
        if profile is not None and attachment is not None:
            from ..routing import route

            r = route(profile, attachment, np.array([th]))
            ch = formed_chain(profile, attachment, r.E)[0] * 1e3
            D, E = r.D[0] * 1e3, r.E[0] * 1e3
            ax.plot(ch[:, 0], ch[:, 1], "-", color=col, lw=3, solid_capstyle="round")
            ax.plot([D[0], E[0]], [D[1], E[1]], "--", color=col, lw=1)
            ax.plot(*D, "o", color=col, ms=4)
    ax.plot(0, 0, "k+", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x anterior [mm]")
    ax.set_ylabel("y along the calf [mm]")
    ax.set_title(f"knee tissue, {tissue.sex} {tissue.height_m:.2f} m", fontsize="medium")
    ax.legend(loc="upper right", fontsize="small")
    return ax


def plot_posture(subject, ada, kfa, hfa, ax=None, *, payload_kg: float | None = None, annotate: bool = True):
    """Draw the sagittal link model of :mod:`exodesign.human` for one posture, with its angle conventions (mm).

    Parameters
    ----------
    subject : exodesign.human.Subject
    ada, kfa, hfa : float, ankle dorsiflexion, knee flexion, hip flexion [rad]
    ax : matplotlib Axes or None (a new figure)
    payload_kg : float or None, payload in the hands [kg] (default the human model's 20 kg)
    annotate : bool, write the angles and mark the CoM, CoP and support

    Returns
    -------
    matplotlib Axes
    """
    from ..human import DEFAULT_PAYLOAD_KG

    payload_kg = DEFAULT_PAYLOAD_KG if payload_kg is None else payload_kg
    import matplotlib.pyplot as plt

    from ..human import segment_points, statics

    p = {k: v.reshape(2) * 1e3 for k, v in segment_points(subject, ada, kfa, hfa, payload_kg).items()}  # [mm]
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
        cop = float(st.cop_x) * 1e3
        ax.plot(cop, 0.0, "^", color="C2", ms=10, label="CoP" + ("" if bool(st.cop_inside) else " (outside)"))
        ax.plot([cop] * 2, [0.0, p["com"][1]], ":", color="C2")
        deg = math.degrees
        txt = {"ankle": f"ADA {deg(float(ada)):.0f}\N{DEGREE SIGN}", "knee": f"KFA {deg(float(kfa)):.0f}\N{DEGREE SIGN}",
               "hip": f"HFA {deg(float(hfa)):.0f}\N{DEGREE SIGN}"}
        for k, t in txt.items():
            ax.annotate(t, p[k], xytext=(8, 0), textcoords="offset points", va="center")
        ax.set_title(f"knee {float(st.knee_torque):.1f} N m/leg (+ ext.)", fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("x anterior [mm]")
    ax.set_ylabel("z up [mm]")
    ax.legend(loc="upper right", fontsize="small")
    return ax


def plot_moment_arm(theta_deg, moment_arm_m, ax=None, *, label="exact", reference=None, poly_deg=None):
    """Moment arm against knee flexion, beside the paper's eq. 6 and other curves.

    Parameters
    ----------
    theta_deg : (n,) float [deg]
    moment_arm_m : (n,) float [m]
    reference : dict of label -> (n,) float [m] or None, extra curves on the same grid
    poly_deg : (k,) float or None, an eq. 6 form fit (argument in deg) to draw dashed
    """
    import matplotlib.pyplot as plt

    from ..calibration import paper_eq6

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    th = np.asarray(theta_deg, dtype=float)
    ax.plot(th, np.asarray(moment_arm_m) * 1e3, lw=2, label=label)
    if poly_deg is not None:
        ax.plot(th, np.polyval(poly_deg, th) * 1e3, "--", lw=1, label="fit (eq. 6 form)")
    for name, v in (reference or {}).items():
        ax.plot(th, np.asarray(v) * 1e3, lw=1, label=name)
    ax.plot(th, paper_eq6(th) * 1e3, ":", color="k", label="paper eq. 6")
    ax.set_xlabel("knee flexion [deg]")
    ax.set_ylabel("moment arm [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_force_map(ada, kfa, force_N, ax=None, *, worst=None, limit_N=None, balanced=None,
                   label="required tendon force [N]", cmap="magma"):
    """Required tendon force over ankle dorsiflexion x knee flexion (max over hip flexion).

    Postures where no hip angle balances the body (the CoP leaves the feet) need no force at
    all: they are drawn hatched grey and labelled, not painted as 0 N, and the ``limit_N``
    contour is drawn over the balanced postures only (no iso-line along the edge of that region).

    Parameters
    ----------
    ada : (na,) float [rad], kfa : (nk,) float [rad], force_N : (na, nk) float [N]
    worst : (ada, kfa) [deg] or None, marks the maximum (kept inside the axes)
    limit_N : float or None, draws the contour of this force (e.g. the actuator's 400 N)
    balanced : (na, nk) bool or None, some hip angle balances the posture
        (:func:`exodesign.human.torque_map`); None: every posture counts as balanced
    label, cmap : str, the colour bar's label (with its unit) and colour map (e.g. for a knee-torque map)
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    A, K = np.degrees(ada), np.degrees(kfa)
    F = np.asarray(force_N, dtype=float)
    bal = np.ones(F.shape, bool) if balanced is None else np.asarray(balanced, dtype=bool)
    Fm = np.ma.masked_where(~bal, F)
    dk = 0.5 * (K[1] - K[0]) if K.size > 1 else 0.5
    da = 0.5 * (A[1] - A[0]) if A.size > 1 else 0.5
    k0, k1, a0, a1 = K.min() - dk, K.max() + dk, A.min() - da, A.max() + da
    handles = []
    if not bal.all():
        ax.add_patch(Rectangle((k0, a0), k1 - k0, a1 - a0, facecolor="0.82", edgecolor="0.55", hatch="///", lw=0,
                               zorder=0))
        handles.append(Patch(facecolor="0.82", edgecolor="0.55", hatch="///", label="no balanced posture"))
    im = ax.pcolormesh(K, A, Fm, shading="auto", cmap=cmap, zorder=1)
    ax.figure.colorbar(im, ax=ax, label=label)
    if limit_N is not None and Fm.count() and float(Fm.max()) > limit_N:
        cs = ax.contour(K, A, Fm, levels=[limit_N], colors="c", linewidths=1.2, zorder=2)
        ax.clabel(cs, fmt=f"{limit_N:.0f} N", fontsize="small")
        handles.append(plt.Line2D([], [], color="c", lw=1.2, label=f"{limit_N:.0f} N (actuator)"))
    if worst is not None:
        handles += ax.plot(worst[1], worst[0], "c*", ms=13, mec="k", mew=0.6, zorder=3, label="worst pose")
    # a margin of a few cells so the star and the edge cells are never cut by the frame
    mk, ma = 0.03 * (k1 - k0), 0.06 * (a1 - a0)
    ax.set_xlim(k0 - mk, k1 + mk)
    ax.set_ylim(a0 - ma, a1 + ma)
    ax.set_xlabel("knee flexion KFA [deg]")
    ax.set_ylabel("ankle dorsiflexion ADA [deg]")
    if handles:
        # below the axes: inside, it would hide the corner where the 400 N line starts
        ax.legend(handles=handles, fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.14),
                  ncol=len(handles), frameon=False)
    return ax


def plot_capacity(theta_deg, capacity_Nm, demand_Nm, ax=None, *, assist=1.0):
    """The drive's torque capacity against the knee-torque demand over knee flexion.

    Parameters
    ----------
    theta_deg : (n,) float [deg]; capacity_Nm, demand_Nm : (n,) float [N m] (demand at 100 %)
    assist : float, also draw the demand at this assistance level
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    # a tendon cannot push: where the knee needs a flexion torque the device supplies nothing (0)
    demand = np.maximum(np.asarray(demand_Nm, dtype=float), 0.0)
    ax.plot(theta_deg, capacity_Nm, lw=2, label="capacity F_max L_a")
    ax.plot(theta_deg, demand, "k-", lw=1, label="demand (100 %, >= 0)")
    if assist != 1.0:
        ax.plot(theta_deg, demand * assist, "k--", lw=1, label=f"demand ({assist * 100:.0f} %)")
    ax.set_xlabel("knee flexion [deg]")
    ax.set_ylabel("knee torque [N m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_pareto(protrusion_max_m, peak_force_N, ax=None, *, success=None):
    """Protrusion limit against the optimal peak force (the designer's trade-off)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    p = np.asarray(protrusion_max_m) * 1e3
    f = np.asarray(peak_force_N)
    ok = np.isfinite(f) if success is None else np.asarray(success) & np.isfinite(f)
    ax.plot(p[ok], f[ok], "o-")
    if np.any(~ok):
        ax.plot(p[~ok], np.full((~ok).sum(), np.nanmax(f[ok]) if ok.any() else 0.0), "rx", label="infeasible")
        ax.legend(fontsize="small")
    ax.set_xlabel("protrusion limit [mm]")
    ax.set_ylabel("peak required tendon force [N]")
    ax.grid(alpha=0.3)
    return ax


def report_png(design, tissue, *, force_map, capacity, baseline=None, angles_deg=(0, 60, 100, 145),
               dpi: int = 110) -> bytes:
    """The report figure of ``exodesign fit`` as PNG bytes.

    Parameters
    ----------
    design : exodesign.design.Design
    tissue : exodesign.tissue.KneeTissue
    force_map : (ada [rad], kfa [rad], force (na, nk) [N]) from :func:`exodesign.optimize.required_force_map`,
        optionally with a 4th item, the (na, nk) bool mask of balanced postures (else found from the subject)
    capacity : (theta_deg, capacity_Nm, demand_Nm) over knee flexion
    baseline : (theta_deg, moment_arm_m) of the scaled Table I, or None
    """
    from ..paper import ACTUATOR_FORCE_N
    from .device import plot_device_poses

    dpi = max(dpi, 100)  # a report below 100 dpi is not legible
    fig = _figure(figsize=(16, 10.5))
    # a fixed layout (margins in figure fractions, for this 16 x 10.5 in figure and its fonts) instead of
    # tight_layout's measuring pass: the same panels in about half the time (`exodesign fit`'s budget)
    gs = fig.add_gridspec(3, 4, height_ratios=(0.07, 1.25, 1), left=0.05, right=0.99, bottom=0.095, top=0.935,
                          wspace=0.3, hspace=0.2)
    axs = [fig.add_subplot(gs[1, i]) for i in range(len(angles_deg))]
    handles, labels = plot_device_poses(tissue, design.profile, design.attachment, np.radians(angles_deg), axs,
                                        n_elements=design.n_elements, quad_segs=16)
    strip = fig.add_subplot(gs[0, :])  # one legend for the poses, in a strip of its own above them
    strip.axis("off")
    strip.legend(handles, labels, loc="center", ncol=5, fontsize="small", frameon=False)
    ref = {"scaled Table I": baseline[1]} if baseline is not None else None
    plot_moment_arm(design.theta_deg, design.moment_arm_m, fig.add_subplot(gs[2, 0]), label=design.name,
                    reference=ref, poly_deg=design.moment_arm_poly_deg)
    wp = design.metrics.get("worst_pose_deg")
    ada, kfa, force = force_map[:3]
    balanced = force_map[3] if len(force_map) > 3 else None
    if balanced is None and design.subject is not None:
        # the required-force map gives 0 N where no posture balances: find those postures to mask them
        from ..human import Subject, torque_map

        payload = design.notes.get("payload_kg") if isinstance(design.notes, dict) else None
        kw = {} if payload is None else {"payload_kg": float(payload)}
        _, balanced = torque_map(Subject(**design.subject), ada, kfa, **kw)
    plot_force_map(ada, kfa, force, fig.add_subplot(gs[2, 1:3]), worst=None if wp is None else (wp["ada"], wp["kfa"]),
                   limit_N=ACTUATOR_FORCE_N, balanced=balanced)
    plot_capacity(*capacity, fig.add_subplot(gs[2, 3]))
    m = design.metrics
    fig.suptitle(
        f"{design.name}: peak force {m.get('max_required_force_N', float('nan')):.0f} N at 100 % assistance, "
        f"deliverable assistance {m.get('max_assist_fraction', float('nan')) * 100:.0f} %, "
        f"min clearance {m.get('min_clearance_m', float('nan')) * 1e3:.1f} mm", fontsize="large", y=0.985)
    return _png(fig, dpi, tight=False)
