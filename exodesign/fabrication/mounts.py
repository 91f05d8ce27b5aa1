"""The parts that hold the chain on a person: calf mount at A, thigh mount at D, end cap at C (mm).

Each part is built in a local frame and placed in the profile frame of eq. 1 (mm, groove
mid-plane at z = 0), so that it can be checked against the chain in any pose:

* **Calf mount** (frame at A: X along the outward normal at A, Y along the tangent towards C).
  A saddle shaped to the shin: a shell of the calf's cross-section circle (tissue model, radius
  calf circumference / 2 pi, padded by ``pad_m``) along the calf; a standoff from the saddle to
  element 1, whose end fitting sits in a pocket between two cheeks and is held by two M3 bolts
  through element 1's mounting holes; below the fitting the tendon exit (a guide hole on the
  groove line) and, one stretched belt length further down along a rib, the belt anchor (a slot the
  elastic belt loops through); strap slots for a ``strap_width_m`` strap in both saddle wings, top
  and bottom.
* **Thigh mount** (frame at D at theta = 0, thigh-fixed: X anterior, Y up the thigh). A saddle on
  the thigh at the height of D, a block with the seat of the Bowden ferrule whose bottom is D (the
  housing end), its axis along the mean direction from the tendon's exit, the cable hole from D
  towards the chain and the housing hole out of the top; strap slots in both wings.
* **End cap** (frame at C: X along the outward normal at C, Y along the tangent beyond C). Two
  cheeks clamp element N's end with two M3 bolts through its end-cap holes; a front wall closes
  the groove with a rounded nose (radius ``nose_radius_m``) tangent to the groove bottom, over
  which the tendon bends when the chain is fully developed.

Every hole across a print's build direction is a teardrop, every ledge a 45 deg chamfer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..checks import InputError, check_range
from . import _solids as S
from ._fields import check_ranged_fields

__all__ = ["MountGeometry", "calf_mount", "thigh_mount", "end_cap", "MountFit", "thigh_mount_standoff_m"]

MM = 1e3
_SEAT_WALL_MM = 1.6  # wall around the ferrule seat [mm]


@dataclass(frozen=True)
class MountGeometry:
    """Sizes of the mounts (SI units).

    Parameters
    ----------
    pad_m : float, foam padding between a saddle and the skin [m]
    base_thickness_m : float, saddle shell thickness [m]
    cheek_thickness_m : float, cheek beside the clamped element [m]
    strap_width_m : float, strap width, 25-50 mm [m]
    strap_slot_m : float, strap slot thickness [m]
    belt_width_m, belt_thickness_m : float, elastic belt section (paper Type-1: 27.5 x 4.15 mm) [m]
    belt_length_m : float, relaxed belt length l0 [m]; the anchor sits ``l0 (1 + max elongation)`` plus the
        connector below the tendon exit so that the stretched belt never pulls its connector into the chain
    belt_max_elongation : float, largest belt elongation [-] (paper: 2.0 = 200 %)
    connector_length_m : float, tendon-to-belt connector with the load cell [m]
    housing_diameter_m : float, Bowden housing outer diameter [m]
    ferrule_diameter_m, ferrule_length_m : float, Bowden end ferrule [m]
    nose_radius_m : float, radius of the end cap's tendon nose [m]
    bolt_diameter_m : float, clearance hole of the M3 bolts [m]
    """

    pad_m: float = 3e-3
    base_thickness_m: float = 4e-3
    cheek_thickness_m: float = 4e-3
    strap_width_m: float = 38e-3
    strap_slot_m: float = 3.5e-3
    belt_width_m: float = 27.5e-3
    belt_thickness_m: float = 4.15e-3
    belt_length_m: float = 55e-3
    belt_max_elongation: float = 2.0
    connector_length_m: float = 25e-3
    housing_diameter_m: float = 5e-3
    ferrule_diameter_m: float = 6e-3
    ferrule_length_m: float = 10e-3
    nose_radius_m: float = 3e-3
    bolt_diameter_m: float = 3.4e-3

    _RANGES = {
        "pad_m": (0.0, 20e-3), "base_thickness_m": (2e-3, 15e-3), "cheek_thickness_m": (2e-3, 15e-3),
        "strap_width_m": (25e-3, 50e-3), "strap_slot_m": (2e-3, 8e-3), "belt_width_m": (5e-3, 60e-3),
        "belt_thickness_m": (0.5e-3, 10e-3), "belt_length_m": (10e-3, 300e-3), "belt_max_elongation": (0.0, 5.0, ""),
        "connector_length_m": (0.0, 100e-3), "housing_diameter_m": (2e-3, 10e-3),
        "ferrule_diameter_m": (2.5e-3, 14e-3), "ferrule_length_m": (3e-3, 30e-3), "nose_radius_m": (0.5e-3, 10e-3),
        "bolt_diameter_m": (1.5e-3, 8e-3),
    }

    def __post_init__(self):
        check_ranged_fields(self, "mounts", self._RANGES)
        if self.ferrule_diameter_m <= self.housing_diameter_m:
            raise InputError(f"mounts.ferrule_diameter_m = {self.ferrule_diameter_m:g} m must exceed "
                             f"housing_diameter_m = {self.housing_diameter_m:g} m")

    def replace(self, **changes) -> "MountGeometry":
        """A validated copy with some fields changed."""
        return replace(self, **changes)


@dataclass(frozen=True)
class MountFit:
    """How a mount sits on the body.

    Attributes
    ----------
    name : str
    skin_gap_mm : float, designed distance from the skin to the part's nearest material (the pad) [mm]
    needed_mm : float, room the part needs between the skin and the chain or D [mm]
    available_mm : float, room the design leaves [mm]
    note : str
    """

    name: str
    skin_gap_mm: float
    needed_mm: float
    available_mm: float
    note: str = ""

    @property
    def ok(self) -> bool:
        return self.available_mm >= self.needed_mm


def _saddle(x_axis, r_in, r_out, half_w, y0, y1):
    """A shell of the limb's cross-section circle (axis at X = x_axis, Z = 0) on its anterior side."""
    ring = S.poly(S.circle_pts((x_axis, 0.0), r_out, 180)) - S.poly(S.circle_pts((x_axis, 0.0), r_in, 180))
    phi = math.asin(min(half_w / r_in, 0.99))  # wings end on radial faces: the shell keeps its thickness
    R = r_out + 5.0
    keep = S.poly([(x_axis, 0.0)] + [(x_axis + R * math.cos(a), R * math.sin(a)) for a in np.linspace(-phi, phi, 9)])
    return S.extrude_y(ring ^ keep, y0, y1)


def _strap_slots(x_axis, r_in, r_out, half_w, slot, strap, ys):
    """Radial slots through both saddle wings near their tips, ``strap`` long along Y, centred at ``ys``."""
    r_mid = 0.5 * (r_in + r_out)
    phi = math.asin(min(half_w / r_in, 0.99))
    a1 = phi - 2.0 / r_mid  # 2 mm of shell beyond the slot
    a0 = a1 - slot / r_mid
    R = r_out + 5.0
    out = []
    for yc in ys:
        for sgn in (-1.0, 1.0):
            sector = S.poly([(x_axis, 0.0)] + [(x_axis + R * math.cos(a), sgn * R * math.sin(a))
                                               for a in np.linspace(a0, a1, 4)])
            out.append(S.extrude_y(sector, yc - 0.5 * strap, yc + 0.5 * strap))
    return out


def _bolts(holes_local, r, up, z):
    """Teardrop holes along Z at the (k, 2) local X-Y points, roof towards ``up``."""
    return [S.extrude_z(S.teardrop(h, r, up), -z, z) for h in holes_local]


def _to_local(p, origin, e_s):
    """Profile-frame points (k, 2) in a local frame (X along the normal (e_s_y, -e_s_x), Y along e_s)."""
    t = np.asarray(e_s, float)
    u = np.array([t[1], -t[0]])
    d = np.atleast_2d(p) - origin
    return np.column_stack([d @ u, d @ t])


def calf_mount(chain, shin, mounts: MountGeometry, clearance_mm: float, tendon_d_mm: float):
    """The calf mount, placed in the profile frame [mm].

    Parameters
    ----------
    chain : ChainSolids (its geometry, joints, tangents and mounting holes)
    shin : (x_front_mm, radius_mm), the shin surface in the frame at A: X of the shin front (the
        anterior surface of the calf, a negative number) and the calf cross-section radius [mm]
    mounts : MountGeometry
    clearance_mm : float, gap around element 1 [mm]
    tendon_d_mm : float, tendon diameter [mm]

    Returns
    -------
    (manifold3d.Manifold, MountFit, dict of local features for the checks: ``holes`` (2, 2) bolt axes,
    ``frame`` (origin, e_s))
    """
    geo = chain.geometry
    g = mounts
    A, t = chain.joints[0], chain.tangents[0]
    core, d, W2 = geo.core_height_m * MM, geo.groove_depth_m * MM, 0.5 * geo.block_width_m * MM
    f, c = geo.fitting_length_m * MM, clearance_mm
    x_front, r_c = shin
    pad, base = g.pad_m * MM, g.base_thickness_m * MM
    x_axis = x_front - r_c
    r_in, r_out = r_c + pad, r_c + pad + base
    zc = W2 + c + g.cheek_thickness_m * MM
    half_w = min(0.7 * r_in, 45.0)
    y_top, y_pf = -1.0, -f - c
    x_cf, x_fl = d - 0.5, -1.5
    y_g = y_pf - 8.0
    y_ch = y_g - (x_cf - x_fl)  # foot of the 45 deg chamfer under the exit block
    run = (g.belt_length_m * (1.0 + g.belt_max_elongation) + g.connector_length_m) * MM
    t_plate = 5.0
    y_bot = y_ch - run - t_plate
    x_b = x_axis + r_in + 0.5 * base
    # the cheeks and the tendon exit over the full width; below them, along the belt run, a rib, widening
    # into the cheeks at 45 deg (no ledge to print)
    rib = min(zc, 4.0)
    y_rib = y_ch - 2.0
    full = S.extrude_z(S.poly([(x_b, y_bot), (x_fl, y_bot), (x_fl, y_ch), (x_cf, y_g), (x_cf, y_top), (x_b, y_top)]),
                       -zc, zc)
    y_w = y_rib + (zc - rib)
    taper = S.poly([(y_bot - 1.0, -rib), (y_rib, -rib), (y_w, -zc), (y_top + 1.0, -zc), (y_top + 1.0, zc), (y_w, zc),
                    (y_rib, rib), (y_bot - 1.0, rib)])
    cyc = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])  # (a, b, c) -> (c, a, b)
    standoff = full ^ taper.extrude(float(x_cf - x_b + 10.0)).transform(cyc).translate((float(x_b - 5.0), 0.0, 0.0))
    bw2 = 0.5 * g.belt_width_m * MM + 0.75
    slot_x1 = x_fl + g.belt_thickness_m * MM + 1.5
    plate = S.box((x_b, y_bot, -(bw2 + 4.0)), (slot_x1 + 5.0, y_bot + t_plate, bw2 + 4.0))
    strap = g.strap_width_m * MM + 1.0
    body = standoff + plate + _saddle(x_axis, r_in, r_out, half_w, y_bot, y_top)
    ys = [y_top - 6.0 - 0.5 * strap, y_bot + 6.0 + 0.5 * strap]
    holes = _to_local(chain.mount_holes, A, t)
    r_t = 0.5 * (tendon_d_mm + 1.0)
    cuts = [S.box((-core - c, y_pf, -(W2 + c)), (x_cf + 1.0, y_top + 1.0, W2 + c)),  # pocket of the fitting
            S.rod((0.5 * tendon_d_mm, 0.0), r_t, y_ch - 1.0, y_pf + 0.5),           # tendon exit
            S.box((x_fl - 0.01, y_bot - 1.0, -bw2), (slot_x1, y_bot + t_plate + 1.0, bw2))]  # belt slot
    cuts += _bolts(holes, 0.5 * g.bolt_diameter_m * MM, (0.0, 1.0), zc + 1.0)
    cuts += _strap_slots(x_axis, r_in, r_out, half_w, g.strap_slot_m * MM, strap, ys)
    from manifold3d import Manifold, OpType

    solid = Manifold.batch_boolean([body] + cuts, OpType.Subtract)
    avail = (-core - c) - x_front
    need = pad + base + geo.min_wall_m * MM
    fit = MountFit("calf_mount", pad, need, avail,
                   "" if avail >= need else f"element 1 is {avail:.1f} mm from the shin; the mount needs {need:.1f} mm")
    return S.place(solid, A, t), fit, {"holes": holes, "frame": (A, t), "zc": zc, "y_range": (y_bot, y_top)}


def thigh_mount(D_mm, seat_dir, thigh, mounts: MountGeometry, clearance_mm: float, cable_d_mm: float):
    """The thigh mount at theta = 0, placed in the profile frame [mm].

    Parameters
    ----------
    D_mm : (2,) float, D in the profile frame at theta = 0 [mm]
    seat_dir : (2,) float, unit axis of the ferrule seat, from D away from the chain (thigh frame)
    thigh : (x_axis_mm, radius_mm), the thigh capsule at the height of D, X relative to D [mm]
    mounts : MountGeometry
    clearance_mm, cable_d_mm : float [mm]

    Returns
    -------
    (manifold3d.Manifold, MountFit, dict with ``seat`` (D, axis) for the checks)
    """
    from manifold3d import Manifold, OpType

    g = mounts
    a = np.asarray(seat_dir, float) / np.linalg.norm(seat_dir)
    perp = np.array([-a[1], a[0]])
    wall = _SEAT_WALL_MM
    rf = 0.5 * g.ferrule_diameter_m * MM + 0.5 * clearance_mm
    fl = g.ferrule_length_m * MM
    x_axis, r_t = thigh
    pad, base = g.pad_m * MM, g.base_thickness_m * MM
    r_in, r_out = r_t + pad, r_t + pad + base
    ends = np.array([(0.0, 0.0), fl * a])
    outline = np.vstack([e + s * (rf + wall) * perp for e in ends for s in (-1.0, 1.0)])
    x_front = float(outline[:, 0].max())
    strap = g.strap_width_m * MM + 1.0
    y0 = float(min(outline[:, 1].min(), 0.0)) - 3.0
    y1 = max(float(outline[:, 1].max()) + 3.0, y0 + strap + 12.0)
    x_b = x_axis + r_in + 0.5 * base
    zw = rf + wall + 2.0
    half_w = min(0.7 * r_in, 45.0)
    y_t = float(outline[:, 1].max()) + 3.0  # the seat block is only as tall as the seat: the bottom is its largest face
    body = S.extrude_z(S.poly([(x_b, y0), (x_front, y0), (x_front, y_t), (x_b, y_t)]), -zw, zw)
    body = body + _saddle(x_axis, r_in, r_out, half_w, y0, y1)

    def along(r, s0, s1):  # a round hole along the seat axis from s0 to s1 (mm from D)
        from ..manifold_compat import cylinder

        cyl = cylinder(s1 - s0, r, S.SEGS).translate((0.0, 0.0, s0))
        k = np.cross([0.0, 0.0, 1.0], [a[0], a[1], 0.0])  # unit: z is perpendicular to the seat axis
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        Rm = np.eye(3) + kx + kx @ kx  # Rodrigues for a quarter turn: +z onto the axis
        return cyl.transform(np.hstack([Rm, np.zeros((3, 1))]))

    span = float(np.hypot(x_front - x_b, y1 - y0)) + 5.0
    cuts = [along(rf, 0.0, fl + 0.01),                                          # ferrule seat, bottom at D
            along(0.5 * g.housing_diameter_m * MM + 0.5 * clearance_mm, fl, span),  # housing out of the top
            along(0.5 * (cable_d_mm + 1.0), -span, 0.01)]                       # cable towards the chain
    cuts += _strap_slots(x_axis, r_in, r_out, half_w, g.strap_slot_m * MM, strap, [0.5 * (y0 + y1)])
    solid = Manifold.batch_boolean([body] + cuts, OpType.Subtract)
    avail = -(x_axis + r_t)  # D above the thigh surface
    need = thigh_mount_standoff_m(g, clearance_mm / MM) * MM
    fit = MountFit("thigh_mount", pad, need, avail,
                   "" if avail >= need else (f"D is {avail:.1f} mm from the thigh surface; the ferrule seat needs "
                                             f"{need:.1f} mm (pad, base, seat): move D out by {need - avail:.1f} mm "
                                             f"(c4) or pad the strap side"))
    return S.place(solid, np.asarray(D_mm, float), (0.0, 1.0)), fit, {"seat": (np.asarray(D_mm, float), a)}


def thigh_mount_standoff_m(mounts: MountGeometry | None = None, clearance_m: float = 0.3e-3) -> float:
    """Smallest distance of D from the thigh surface that the thigh mount needs [m].

    Pad, saddle shell, the ferrule seat's radius (ferrule diameter plus the print clearance, halved) and the
    seat's wall: the Bowden housing ends in a ferrule seated with its axis through D, so the mount is as thick
    under D as half the seat. The housing and cable sizes enter through ``mounts``
    (``housing_diameter_m``, ``ferrule_diameter_m``, which must exceed the housing) [m].

    Parameters
    ----------
    mounts : MountGeometry or None (defaults: 5 mm housing, 6 mm ferrule, 3 mm pad, 4 mm shell)
    clearance_m : float, print clearance around the ferrule [m], 0-1 mm

    Returns
    -------
    float [m] (11.75 mm with the defaults)
    """
    g = MountGeometry() if mounts is None else mounts
    if not isinstance(g, MountGeometry):
        raise InputError(f"mounts must be a MountGeometry, got {type(g).__name__}")
    c = check_range("clearance_m", clearance_m, 0.0, 1e-3, "m")
    return g.pad_m + g.base_thickness_m + 0.5 * (g.ferrule_diameter_m + c) + _SEAT_WALL_MM / MM


def end_cap(chain, mounts: MountGeometry, clearance_mm: float):
    """The end cap at C, placed in the profile frame [mm].

    Returns
    -------
    (manifold3d.Manifold, dict with ``holes`` (2, 2) local bolt axes and ``frame`` (origin, e_s))
    """
    from manifold3d import Manifold, OpType

    geo = chain.geometry
    g = mounts
    C, t = chain.joints[-1], chain.tangents[-1]
    core, d, W2 = geo.core_height_m * MM, geo.groove_depth_m * MM, 0.5 * geo.block_width_m * MM
    f, c = geo.fitting_length_m * MM, clearance_mm
    zc = W2 + c + g.cheek_thickness_m * MM
    rn = g.nose_radius_m * MM
    xb = -core - c - g.base_thickness_m * MM
    x_cf = d - 0.5
    y0, yw = -f - 2.0, c + rn + 2.0
    arc = [(-rn + rn * math.cos(u), c + rn * math.sin(u)) for u in np.linspace(0.0, 0.5 * math.pi, 13)]
    front = S.poly([(xb, c)] + arc + [(-rn, yw), (xb, yw)])
    body = S.extrude_z(S.poly([(xb, y0), (x_cf, y0), (x_cf, c), (xb, c)]) + front, -zc, zc)
    holes = _to_local(chain.cap_holes, C, t)
    cuts = _bolts(holes, 0.5 * g.bolt_diameter_m * MM, (1.0, 0.0), zc + 1.0)
    cuts.append(S.box((-core - c, -2.0, -(W2 + c)), (x_cf + 1.0, c, W2 + c)))  # the straight last 2 mm before C
    placed = S.place(Manifold.batch_boolean([body] + cuts, OpType.Subtract), C, t)
    # the pocket follows element N's curved end (offset by the clearance) and opens outwards, the way
    # the cap is pushed on
    from manifold3d import JoinType

    end = chain.elements[-1].project() ^ placed.project().offset(1.0, JoinType.Miter)
    end = end.offset(c, JoinType.Round, 2.0, S.SEGS)
    n_c = np.array([t[1], -t[0]]) * 3.0 * d
    pocket = (end + end.translate((float(n_c[0]), float(n_c[1])))).hull()
    solid = placed - S.extrude_z(pocket, -(W2 + c), W2 + c)
    return solid, {"holes": holes, "frame": (C, t), "zc": zc}
