"""Figures. Every function imports matplotlib inside itself and returns PNG bytes or draws on given axes."""

from __future__ import annotations

import io

import numpy as np

__all__ = ["chain_preview"]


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    elems = sorted((k for k in meshes if k.startswith("element_")), key=lambda k: int(k.split("_")[1]))
    asm = meshes.get("chain_assembly_locked")
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1.5, 1]})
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
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


__all__ += ["plot_tissue"]


def plot_tissue(tissue, theta, ax=None, *, profile=None, attachment=None, quad_segs: int = 32):
    """Draw the knee tissue model (:mod:`exodesign.tissue`) at one or more knee angles.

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

    from .tissue import formed_chain, primitive_positions, tissue_polygon

    ths = np.atleast_1d(np.asarray(theta, dtype=float))
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    for i, th in enumerate(ths):
        col = f"C{i % 10}"
        poly = tissue_polygon(tissue, float(th), quad_segs=quad_segs)
        for k, g in enumerate(getattr(poly, "geoms", [poly])):
            x, y = g.exterior.xy
            ax.fill(x, y, color=col, alpha=0.15, lw=0)
            ax.plot(x, y, color=col, lw=1, label=None if k else f"tissue {math.degrees(th):.0f}\N{DEGREE SIGN}")
        P0, P1, _ = primitive_positions(tissue, float(th))
        ax.plot(np.c_[P0[:, 0], P1[:, 0]].T, np.c_[P0[:, 1], P1[:, 1]].T, "+:", color=col, lw=0.6)
        if profile is not None and attachment is not None:
            from .routing import route

            r = route(profile, attachment, np.array([th]))
            ch = formed_chain(profile, attachment, r.E)[0]
            ax.plot(ch[:, 0], ch[:, 1], "-", color=col, lw=3, solid_capstyle="round")
            ax.plot([r.D[0, 0], r.E[0, 0]], [r.D[0, 1], r.E[0, 1]], "--", color=col, lw=1)
            ax.plot(*r.D[0], "o", color=col, ms=4)
    ax.plot(0, 0, "k+", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x anterior [m]")
    ax.set_ylabel("y along the calf [m]")
    ax.set_title(f"knee tissue, {tissue.sex} {tissue.height_m:.2f} m", fontsize="medium")
    ax.legend(loc="upper right", fontsize="small")
    return ax
