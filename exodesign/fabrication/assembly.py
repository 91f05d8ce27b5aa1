"""The kit in motion: every part posed by the tendon route at a knee angle, and the interference sweep.

Poses (profile frame of eq. 1, mm; every motion is a rotation about an axis parallel to z):

* the calf mount and the elements between A and the contact point E are calf-fixed, in the
  locked pose (an element is locked when E lies beyond its start);
* the elements after E align on the free tendon E-D: each turns about its proximal pin to the
  direction of E->D, within its joint's range (unbending from the lock by at most the fold relief);
  the pins ride with the outer link of their joint (which holds them in its press-fit holes), the end cap with
  element N;
* the thigh mount rotates with the thigh about the knee centre O (eq. 3).

Interference. All motion is planar, so two parts interfere exactly when, at some height z,
their z-sections overlap. Every part is sliced once at a set of heights (the layer boundaries of
the chain and a 1 mm grid), and each pose compares the moved sections (shapely, vectorised);
pairs whose bounding boxes are apart are skipped, and a pair's verdict is cached per relative pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..routing import route

__all__ = ["pose_kit", "interference_sweep", "SweepResult", "SWEEP_DEG", "plane_section", "exploded_outlines"]

MM = 1e3
#: Knee flexion of the sweep: 0-145 deg in 5 deg steps [deg].
SWEEP_DEG = np.arange(0.0, 146.0, 5.0)
_OVERLAP_MM2 = 1e-3  # a section overlap above this area is an interference [mm^2]


def _rot(angle, centre):
    """(3, 3) homogeneous 2D rotation by ``angle`` [rad] about ``centre`` (2,)."""
    c, s = math.cos(angle), math.sin(angle)
    cx, cy = centre
    return np.array([[c, -s, cx - c * cx + s * cy], [s, c, cy - s * cx - c * cy], [0.0, 0.0, 1.0]])


def _arc_length_of(points, s_samples, p):
    """Arc length of the curve sample nearest to ``p``."""
    return float(s_samples[int(np.argmin(np.linalg.norm(points - p, axis=1)))])


def _curve(profile):
    """``(points (k, 2), arc lengths (k,))`` samples of eq. 1 from A to C [mm]."""
    from .chain import curve_frame

    s = np.linspace(0.0, profile.length, 801)
    return curve_frame(profile, s)[0] * MM, s * MM


def pose_kit(kit_parts, chain, profile, attachment, theta, *, route_ed=None, curve=None):
    """2D rigid transforms of every part at knee flexion ``theta`` [rad] (profile frame, mm).

    Parameters
    ----------
    kit_parts : dict, name -> ``(solid, role)``; role is ``("element", i)`` (0-based), ``("pin", j)``
        (1-based joint), ``"calf"``, ``"thigh"`` or ``"cap"``
    chain : ChainSolids
    profile : ChainProfile
    attachment : Attachment
    theta : float, knee flexion [rad]
    route_ed : ``(E, D)`` of the route at ``theta`` (knee frame, m), or None to route here
    curve : samples of eq. 1 (internal), or None

    Returns
    -------
    (dict name -> (3, 3) homogeneous transform, number of locked elements)
    """
    geo = chain.geometry
    n = geo.n_elements
    off = attachment.offset * MM
    if route_ed is None:
        rr = route(profile, attachment, np.array([float(theta)]))
        route_ed = (rr.E[0], rr.D[0])
    E = np.asarray(route_ed[0]) * MM - off
    D = np.asarray(route_ed[1]) * MM - off
    pts, s_pts = _curve(profile) if curve is None else curve
    s_E = _arc_length_of(pts, s_pts, E)
    s_joint = np.array([_arc_length_of(pts, s_pts, q) for q in chain.joints])
    locked = max(int(np.sum(s_joint[:-1] < s_E - 1e-9)), 1)  # element 1 is bolted to the calf mount
    phi_t = math.atan2(D[1] - E[1], D[0] - E[0])
    T = [np.eye(3)] * n
    beta_prev = 0.0
    for i in range(locked, n):
        beta = (phi_t - chain.frames[i, 2] + math.pi) % (2 * math.pi) - math.pi
        # within the joint's range: unbend from the lock by at most the fold relief, never bend past it
        beta = min(max(beta, beta_prev - geo.free_fold_rad + 1e-3), beta_prev)
        q = chain.pins[i - 1]
        qm = T[i - 1] @ np.r_[q, 1.0]
        R = _rot(beta, (0.0, 0.0))
        R[:2, 2] = qm[:2] - R[:2, :2] @ q
        T[i] = R
        beta_prev = beta
    thigh = _rot(float(theta), -off)  # about the knee centre O, at -offset in the profile frame
    out = {}
    for name, (_, role) in kit_parts.items():
        if isinstance(role, tuple) and role[0] == "element":
            out[name] = T[role[1]]
        elif isinstance(role, tuple) and role[0] == "pin":
            out[name] = T[chain.press_element(role[1])]  # with the outer link of its joint (the press fit)
        elif role == "cap":
            out[name] = T[n - 1]
        elif role == "thigh":
            out[name] = thigh
        else:
            out[name] = np.eye(3)
    return out, locked


@dataclass(frozen=True)
class SweepResult:
    """The interference sweep.

    Attributes
    ----------
    theta_deg : (n,) float, knee flexion [deg]
    locked : (n,) int, locked elements per angle
    interferences : tuple of ``(theta_deg, part_a, part_b, overlap_mm2, z_mm)``, empty when the kit moves freely
    pairs_checked : int, section comparisons made (after the bounding-box filter and the cache)
    """

    theta_deg: np.ndarray
    locked: np.ndarray
    interferences: tuple
    pairs_checked: int

    @property
    def ok(self) -> bool:
        return not self.interferences


def _sections(solid, zs):
    """Shapely sections of a solid at heights ``zs`` (empty polygons where it misses)."""
    from shapely.geometry import Polygon

    from .printability import _shapely

    lo, hi = solid.bounding_box()[2], solid.bounding_box()[5]
    return [_shapely(solid.slice(float(z))) if lo < z < hi else Polygon() for z in zs]


def interference_sweep(kit_parts, chain, profile, attachment, theta_deg=SWEEP_DEG, zs=None, *, curve=None) -> SweepResult:
    """Check that no two parts of the kit overlap at any knee angle of ``theta_deg``.

    Parameters
    ----------
    kit_parts : dict, name -> ``(solid, role)`` in the profile frame [mm] (see :func:`pose_kit`)
    chain : ChainSolids
    profile : ChainProfile
    attachment : Attachment
    theta_deg : (n,) float, knee flexion [deg]
    zs : (m,) float or None, section heights [mm] (default: every 1 mm over the parts' z range and the
        middle of every chain layer)
    curve : samples of eq. 1 (internal, as :func:`~.strength.joint_loads` takes them), or None to sample here

    Returns
    -------
    SweepResult

    A pin and the outer link of its joint overlap by design (the press fit, ``ChainGeometry.press_fit_m``): that
    pair may overlap by the press-fit annulus between the pin polygon and the hole's inscribed circle, no more, and only
    at the sections through the press-fit knuckles (the outer ones, ``knuckle_width / 2 <= |z| <= block_width / 2``).
    """
    import shapely

    from .geometry import _SEGS, _layers

    th = np.radians(np.asarray(theta_deg, dtype=float))
    r = route(profile, attachment, th)
    curve = _curve(profile) if curve is None else curve
    names = list(kit_parts)
    if zs is None:
        zlo = min(kit_parts[nm][0].bounding_box()[2] for nm in names)
        zhi = max(kit_parts[nm][0].bounding_box()[5] for nm in names)
        mids = [0.5 * (a + b) for a, b, _, _ in _layers(chain.geometry)]
        zs = np.unique(np.round(np.r_[np.arange(zlo + 0.5, zhi, 1.0), mids, [-m for m in mids]], 6))
    secs = {nm: np.array(_sections(kit_parts[nm][0], zs), dtype=object) for nm in names}
    boxes = {nm: np.asarray(kit_parts[nm][0].bounding_box()) for nm in names}
    geo = chain.geometry
    r_p = 0.5 * geo.pin_diameter_m * MM
    r_h = geo.press_hole_radius_m * MM * math.cos(math.pi / _SEGS)
    # the pin's polygon less the hole polygon's inscribed circle [mm^2]
    press = 0.5 * _SEGS * r_p * r_p * math.sin(2 * math.pi / _SEGS) - math.pi * r_h * r_h
    roles = {nm: kit_parts[nm][1] for nm in names}
    # only where the press fit is: the outer knuckles of the outer link (|z| from the middle knuckle's edge plus
    # the axial gap to the flange face); elsewhere along the pin a pin/element overlap is a real interference
    k2, W2 = 0.5 * geo.knuckle_width_m * MM, 0.5 * geo.block_width_m * MM
    z_press = np.where((np.abs(zs) >= k2) & (np.abs(zs) <= W2 + 1e-9), max(press, 0.0), 0.0)
    allowed = {(a, b): z_press for a in names for b in names
               if isinstance(roles[a], tuple) and roles[a][0] == "element"
               and isinstance(roles[b], tuple) and roles[b][0] == "pin"
               and chain.press_element(roles[b][1]) == roles[a][1]}
    no_allowance = np.zeros(len(zs))
    cache = {}
    hits, locked_list, checked = [], [], 0
    for k, t in enumerate(th):
        T, locked = pose_kit(kit_parts, chain, profile, attachment, float(t), route_ed=(r.E[k], r.D[k]),
                             curve=curve)
        locked_list.append(locked)
        corners = {}
        for nm in names:
            b = boxes[nm]
            c = np.array([[b[0], b[1], 1], [b[3], b[1], 1], [b[3], b[4], 1], [b[0], b[4], 1]]) @ T[nm].T
            corners[nm] = (c[:, 0].min(), c[:, 1].min(), c[:, 0].max(), c[:, 1].max())
        for ia in range(len(names)):
            for ib in range(ia + 1, len(names)):
                a, b = names[ia], names[ib]
                ca, cb = corners[a], corners[b]
                if ca[0] > cb[2] or cb[0] > ca[2] or ca[1] > cb[3] or cb[1] > ca[3]:
                    continue
                if boxes[a][2] > boxes[b][5] or boxes[b][2] > boxes[a][5]:
                    continue
                rel = np.linalg.inv(T[a]) @ T[b]
                key = (a, b, round(math.atan2(rel[1, 0], rel[0, 0]), 7), round(rel[0, 2], 5), round(rel[1, 2], 5))
                if key not in cache:
                    checked += 1
                    # every section of b at once (one numpy transform of all their coordinates)
                    moved = shapely.transform(secs[b], lambda xy, R=rel[:2, :2].T, t=rel[:2, 2]: xy @ R + t)
                    area = shapely.area(shapely.intersection(secs[a], moved))
                    excess = area - allowed.get((a, b), allowed.get((b, a), no_allowance))
                    j = int(np.argmax(excess))
                    cache[key] = (float(area[j]), float(zs[j]), float(excess[j]))
                area, z, excess = cache[key]
                if excess > _OVERLAP_MM2:
                    hits.append((float(np.degrees(t)), a, b, area, z))
    return SweepResult(np.degrees(th), np.array(locked_list), tuple(hits), checked)


def plane_section(solid, origin, normal):
    """Section of a solid by the plane through ``origin`` (2,) [mm] with in-plane normal ``normal`` (2,).

    The plane contains the z axis. Returns the section as (k, 2) rings in the plane's coordinates
    ``(w, z)``, ``w`` along ``(-normal_y, normal_x)`` [mm].
    """
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    w = np.array([-n[1], n[0]])
    o = np.asarray(origin, dtype=float)
    # rows: w, z, n  (a proper rotation taking the plane to z' = 0)
    m = np.array([[w[0], w[1], 0.0, -w @ o], [0.0, 0.0, 1.0, 0.0], [n[0], n[1], 0.0, -n @ o]])
    if np.linalg.det(m[:, :3]) < 0:
        m[0] *= -1.0
    return [np.asarray(r) for r in solid.transform(m).slice(0.0).to_polygons()]


def exploded_outlines(kit_parts, chain, spread_mm: float = 30.0):
    """Outlines of every part (its section at mid-height, parallel to the profile plane), pulled apart for an
    exploded view [mm].

    Elements move out along their mid-chord normal, the pins further out than their joint, the calf
    mount back along the tangent at A, the end cap on along the tangent at C, the thigh mount stays.

    Returns
    -------
    dict, name -> list of (k, 2) rings in the profile frame [mm]
    """
    out = {}
    chord = np.diff(chain.joints, axis=0)
    nrm = np.stack([chord[:, 1], -chord[:, 0]], axis=-1) / np.linalg.norm(chord, axis=1)[:, None]
    for name, (solid, role) in kit_parts.items():
        if isinstance(role, tuple) and role[0] == "element":
            shift = spread_mm * nrm[role[1]]
        elif isinstance(role, tuple) and role[0] == "pin":
            j = role[1]
            shift = 2.0 * spread_mm * 0.5 * (nrm[j - 1] + nrm[j])
        elif role == "calf":
            shift = -spread_mm * chain.tangents[0]
        elif role == "cap":
            shift = spread_mm * chain.tangents[-1] + spread_mm * nrm[-1]
        else:
            shift = np.zeros(2)
        bb = solid.bounding_box()
        out[name] = [np.asarray(r) + shift for r in solid.slice(0.5 * (bb[2] + bb[5])).to_polygons()]
    return out
