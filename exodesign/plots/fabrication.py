"""Figures of a printable kit: the preview, an exploded view and a section figure (PNG bytes).

The geometry comes from :mod:`exodesign.fabrication` (outlines and sections in mm); these
functions only draw it. :data:`KIT_FIGURES` is what :func:`exodesign.fabrication.export_kit`
takes as ``figures``.
"""

from __future__ import annotations

import numpy as np

from .canvas import figure as _figure, png as _png
from .design import chain_preview

__all__ = ["kit_preview", "exploded_view", "section_view", "KIT_FIGURES"]

_COLOURS = {"element": "C0", "pin": "C3", "calf": "C2", "thigh": "C4", "cap": "C1"}


def _role_key(role):
    return role[0] if isinstance(role, tuple) else role


def _rings(ax, rings, colour, fill_alpha=0.25, lw=0.8):
    for r in rings:
        r = np.asarray(r)
        if len(r) < 3:
            continue
        xy = np.vstack([r, r[:1]])
        ax.fill(xy[:, 0], xy[:, 1], color=colour, alpha=fill_alpha, lw=0)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=lw)


def kit_preview(kit, report=None, meshes=None, *, dpi: int = 110) -> bytes:
    """The chain preview (elements in their chord frames and the locked assembly) of a kit."""
    from ..fabrication import chord_frame_meshes

    return chain_preview(chord_frame_meshes(kit), profile=kit.design.profile, dpi=dpi)


def exploded_view(kit, report=None, meshes=None, *, spread_mm: float = 30.0, dpi: int = 110) -> bytes:
    """Exploded view of every part of a kit on the profile plane (mid-height sections, mm) with the verdicts.

    Parameters
    ----------
    kit : exodesign.fabrication.Kit
    report : KitReport or None, its sweep and plate verdicts go into the title
    meshes : unused (the signature of :data:`KIT_FIGURES`)
    spread_mm : float, how far the parts are pulled apart [mm]
    """
    from ..fabrication.assembly import exploded_outlines
    from ..fabrication.kit import motion_parts

    parts = motion_parts(kit)  # each element whole: its halves print apart but move as one
    outlines = exploded_outlines(parts, kit.chain, spread_mm)
    fig = _figure(figsize=(9, 9))
    ax = fig.subplots()
    for name, rings in outlines.items():
        key = _role_key(parts[name][1])
        _rings(ax, rings, _COLOURS.get(key, "0.5"))
        if key != "pin":
            c = np.vstack(rings).mean(axis=0)
            # an element is printed as two files, element_<k>_zpos / _zneg: the label names both
            label = f"{name}_zpos + _zneg" if key == "element" else name
            ax.text(c[0], c[1], label, fontsize=7, ha="center", va="center")
    p = kit.design.profile.points(300) * 1e3
    ax.plot(p[:, 0], p[:, 1], "r-", lw=0.8, label="eq. 1 (groove bottom)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm] (profile frame)")
    ax.set_ylabel("y [mm]")
    title = f"{kit.design.name}: exploded kit, {kit.chain.geometry.n_elements} elements"
    if report is not None:
        ok = report.sweep["ok"]
        title += (f"\nsweep 0-145 deg: {'not run' if ok is None else 'no interference' if ok else 'INTERFERENCE'};"
                  f" plate: {'fits' if report.plate['fits'] else 'does not fit'}")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    # fixed margins (this figure size and its fonts) instead of tight_layout's measuring pass (the kit's 5 s budget)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.07, top=0.93)
    return _png(fig, dpi, tight=False)


def section_view(kit, report=None, meshes=None, *, dpi: int = 110) -> bytes:
    """Three sections of the locked kit: the profile plane z = 0, across element 2, and along joint 1's pin axis.

    The cut across element 2 shows the groove, the flanges, the split at z = 0 between its two printed halves and
    (element 2 is an inner link) the 45 deg groove ceilings; the cut along the pin axis shows the knuckles, the pins
    and the axial gaps. The z = 0 section shows the +z halves (the slice at a half's own face) and the bolt holes.
    """
    from ..fabrication.assembly import plane_section

    chain = kit.chain
    fig = _figure(figsize=(12, 4.8))
    ax0, ax1, ax2 = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.6, 1, 1]})
    for name, (solid, role) in kit.parts.items():
        if _role_key(role) == "thigh":
            continue
        _rings(ax0, [np.asarray(r) for r in solid.slice(0.0).to_polygons()], _COLOURS.get(_role_key(role), "0.5"))
    ax0.set_aspect("equal")
    ax0.set_title("z = 0 (groove mid-plane): elements, calf mount, end cap", fontsize=9)
    ax0.set_xlabel("x [mm]")
    ax0.set_ylabel("y [mm]")
    i = min(1, chain.geometry.n_elements - 1)
    mid = 0.5 * (chain.joints[i] + chain.joints[i + 1])
    chord = chain.joints[i + 1] - chain.joints[i]
    for name, (solid, role) in kit.parts.items():
        if _role_key(role) in ("element", "pin"):
            _rings(ax1, plane_section(solid, mid, chord), _COLOURS[_role_key(role)])
    ax1.set_aspect("equal")
    ax1.set_title(f"across element {i + 1} (mid-chord)", fontsize=9)
    ax1.set_xlabel("w [mm] (across the chain; the groove opens towards -w)")
    ax1.set_ylabel("z [mm]")
    q, t = chain.pins[0], chain.tangents[1]
    for name, (solid, role) in kit.parts.items():
        if _role_key(role) in ("element", "pin"):
            _rings(ax2, plane_section(solid, q, np.array([t[1], -t[0]])), _COLOURS[_role_key(role)])
    ax2.set_aspect("equal")
    ax2.set_title("along joint 1's pin axis", fontsize=9)
    ax2.set_xlabel("w [mm] (along the chain)")
    ax2.set_ylabel("z [mm]")
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.12, top=0.9, wspace=0.3)  # fixed: see exploded_view
    return _png(fig, dpi, tight=False)


#: The figures a kit export writes: file stem -> callable(kit, report, meshes) -> PNG bytes.
KIT_FIGURES = {"preview": kit_preview, "exploded": exploded_view, "section": section_view}
