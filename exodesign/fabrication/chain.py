"""3D-printable chain elements and the locked assembly (Sec. II-A).

The guiding route of eq. 1 from A to C is split into ``N`` elements of equal
arc length (the curve itself, joint points and locking angles: :mod:`.curve`). Each element is a solid block whose groove bottom is its own
segment of eq. 1; neighbours are joined by a pin hinge and lock against each
other where the groove segments line up into the profile.

Geometry (profile frame, Fig. 2; ``n`` the outward normal of the profile,
on the tendon side, ``N = -n`` the inward one):

* **Block.** Between the groove bottom (the curve, offset 0) and the inner
  face (offset ``-(block_height - groove_depth)``) over the full width; the
  flanges rise ``groove_depth`` above the curve outside the groove slot
  ``|z| <= w/2`` with ``w = tendon_diameter + groove_clearance``. The groove
  lips are rounded by a stepped fillet. Every 2D section is opened by
  ``edge_radius`` (convex edges rounded).
* **Joints.** Element ends lie on the normal lines of the profile at the joint
  points ``Q_j`` (equal arc-length split), and the hinge axis passes through
  ``Q_j`` itself, on the groove bottom. The pin does not cross the groove
  slot: each joint has two coaxial pin holes, one in each flange
  (``w/2 <= |z| <= W/2``), open towards the groove wall. The elements alternate, like the links of a roller chain:
  the odd ones (1, 3, 5, ...) are *outer links*, the even ones *inner links*, so every joint joins one of each.
  Three knuckles per flange side: in the middle knuckle (``|z| <= knuckle_width/2``) the inner link carries a
  boss disc of radius ``rho = hole radius + boss_wall`` around the axis (a full ring, and the pin runs in it) and
  the outer link a socket of radius ``rho + joint_clearance``; in the outer knuckles the roles swap (the outer
  link's bosses hold the pins in press-fit holes); an axial gap of ``joint_clearance`` separates them. In the
  groove slab and the axial gap beside it the inner link's *hub* continues the middle rings through the groove
  below the groove bottom (the half disc of radius ``rho`` under the neighbour's groove bottom, whose top is that
  neighbour's segment of eq. 1), and the outer link is cut by the socket there, so its sockets run through its
  whole core from one outer knuckle to the other. The bosses are full rings: when the lock faces carry the
  tendon's bending moment the pin pulls the two elements together, i.e. it bears on the side of each
  boss that faces the neighbour. The inner link's middle rings are half rings below the groove bottom (above it they
  would hang over the groove when printed), standing in 45 deg cones cleared about the pin, put back after the
  cutters.
* **Printing in halves.** Every element is printed as two halves, split at the groove mid-plane ``z = 0``
  (:func:`split_element`): the ``+z`` half ``element_<k>_zpos`` and the ``-z`` half ``element_<k>_zneg``. An outer
  link's halves print on their outer faces (``|z| = W/2``), so their bosses, which reach past the joint lines
  into the inner links' sockets, lie on the bed; an inner link's halves print on the split face, so their hubs
  carry the middle rings from the bed up (both of its flanges have the 45 deg groove ceiling; an outer link's groove
  walls stay upright, its groove opens upwards on the bed). Printed whole, every
  boss but the lowest would hang past its element's end over air. The pins do not join the halves: a +z half
  sits only on the +z flange's pins, a -z half on the -z flange's, so the +z halves and the -z halves would be two
  separate chains touching at z = 0. Two M3 bolts along z through the core of every interior element
  (``ChainSolids.clamp_holes``, at 30 % and 70 % of its arc, mid-core like the mount holes) join its halves, along
  z and in line; the end elements' halves are joined by the two bolts of the calf mount or of the end cap.
  In the groove slot the element ends
  are plain: the two groove segments meet at ``Q_j`` with only the edge
  rounding between them, so the groove bottom is continuous across the joint.
* **Locking.** Below the axis both end faces lie on the same normal line: in
  the locked pose they touch (over the whole core height in the groove slot),
  so further bending towards the profile's curvature is blocked exactly where
  the segments form eq. 1 (mechanical limit). Unbending opens the faces like
  a hinge; above the axis the flanges are relieved by a V of total angle
  ``fold_relief`` so the joint folds freely by ``fold_relief`` from the
  locked pose, which must exceed the locking angle (the chain has to
  straighten on the free tendon).
* **End fitting at A.** Element 1 continues straight along the tangent at A by
  ``fitting_length`` (the tendon leaves tangentially towards the calf
  attachment) with a mounting hole through the width.
* **Step at B.** Table I has a 0.52 mm C0 step at B (circle above ellipse).
  The groove bottom follows each branch of eq. 1 and closes the step with a
  straight riser at ``x = x_b`` inside whichever element contains B (or at the
  joint if B is one). The riser is the only part of the groove bottom that is
  not on eq. 1; a section check must allow the riser's window at ``x_b``.

The solids are built with manifold3d (``CrossSection`` extrusions and
booleans) directly in millimetres, the unit of the files; all inputs are SI.
The locked assembly is the union of the elements in the profile frame (mm, x
and y as in the paper, groove mid-plane at ``z = 0``); element files are in
the element's chord frame (origin at the element's start point on the curve,
x along the chord to its end point, y towards the profile's inner side, same
z). Locking angle at joint ``j`` = turning angle between the chords of
elements ``j`` and ``j + 1`` (what an element must rotate relative to its
neighbour between the straight chain and the locked profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import InputError
from ..manifold_compat import cylinder
from ..profile import ChainProfile
from .curve import (
    _chord_angles,
    _chord_turning,
    _min_curvature_radius,
    _sample_segment,
    curve_frame,
    joint_arc_lengths,
    locking_angles,
)
from .geometry import MM, N_ELEMENTS_MAX, _SEGS, ChainGeometry, _layers

__all__ = [
    "ChainGeometry",
    "ChainSolids",
    "joint_arc_lengths",
    "curve_frame",
    "locking_angles",
    "min_elements",
    "check_n_elements",
    "build_chain",
    "to_frame",
    "inner_link",
    "split_element",
    "HALF_SUFFIXES",
    "ASSEMBLY_NAME",
    "N_ELEMENTS_MAX",
]

ASSEMBLY_NAME = "chain_assembly_locked"
#: file-name suffixes of an element's two printed halves, ``+z`` then ``-z`` (``element_<k>_zpos``, ...)
HALF_SUFFIXES = ("zpos", "zneg")
_ROUND_SEGS = 16  # segments per full circle of the edge rounding
_SIMPLIFY_MM = 1e-4  # edge collapse tolerance after the booleans [mm]
_LAYER_SHRINK_MM = 1e-3  # per-layer inset of the stacked slabs [mm]


# ---------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class _Layout:
    """Everything the solids are built from, in millimetres (profile frame)."""

    s: np.ndarray          # (N+1,) arc length of the element ends [mm]
    q: np.ndarray          # (N+1, 2) element end points on the curve [mm]
    n_out: np.ndarray      # (N+1, 2) outward normals at the ends
    pins: np.ndarray       # (N-1, 2) hinge axes (= interior joint points) [mm]
    seg_pts: tuple         # N x (k, 2) curve samples [mm]
    seg_nrm: tuple         # N x (k, 2) outward normals
    a_tan: np.ndarray      # (2,) tangent at A (towards C)
    mount_holes: np.ndarray  # (2, 2) axes of the mounting holes in the fitting at A [mm]
    cap_holes: np.ndarray    # (2, 2) axes of the end-cap holes near C [mm]
    clamp_holes: np.ndarray = None  # (N, 2, 2) axes of the bolts joining each interior element's halves [mm]


#: where along an interior element (fraction of its arc) the two clamp bolts joining its halves pass
_CLAMP_AT = (0.3, 0.7)


def _layout(profile: ChainProfile, geo: ChainGeometry) -> _Layout:
    n = geo.n_elements
    s = joint_arc_lengths(profile, n)
    q, tg = curve_frame(profile, s)
    n_out = np.stack([tg[:, 1], -tg[:, 0]], axis=-1)
    pins = q[1:-1]
    segs = [_sample_segment(profile, s[i], s[i + 1]) for i in range(n)]
    f, core = geo.fitting_length_m, geo.core_height_m
    # two holes through the core (mid-height), a quarter and three quarters of the fitting length from the ends
    mount = np.array([q[0] - k * f * tg[0] - 0.5 * core * n_out[0] for k in (0.25, 0.75)])
    qc, tc = curve_frame(profile, [s[-1] - 0.25 * f, s[-1] - 0.75 * f])
    cap = qc - 0.5 * core * np.stack([tc[:, 1], -tc[:, 0]], axis=-1)
    # the halves of an interior element touch only at z = 0 and sit on different pins (the +z half on the +z flange's,
    # the -z half on the -z flange's): nothing but two bolts through the core (mid-height, like the mount holes)
    # keeps them together along z and in line, so the groove bottom has no step between them. The end elements are
    # bolted through by the calf mount and the end cap. Rows 0 and N-1 are NaN (no clamp bolts)
    clamp = np.full((n, 2, 2), np.nan)
    for i in range(1, n - 1):
        qk, tk = curve_frame(profile, [s[i] + f * (s[i + 1] - s[i]) for f in _CLAMP_AT])
        clamp[i] = qk - 0.5 * core * np.stack([tk[:, 1], -tk[:, 0]], axis=-1)
    return _Layout(s * MM, q * MM, n_out, pins * MM, tuple(p * MM for p, _ in segs),
                   tuple(nn for _, nn in segs), tg[0], mount * MM, cap * MM, clamp * MM)


def _check_fit(profile: ChainProfile, geo: ChainGeometry, lay: _Layout) -> None:
    """Profile-dependent feasibility (element length vs. pin bosses, curvature, folding)."""
    mw = geo.min_wall_m * MM
    rho = _min_curvature_radius(profile)
    if rho <= geo.block_height_m:
        raise InputError(
            f"geometry.block_height_m = {geo.block_height_m * 1e3:.3f} mm exceeds the profile's smallest radius of "
            f"curvature {rho * 1e3:.3f} mm (the inner face would fold)")
    n = geo.n_elements
    seg_len = np.diff(lay.s)
    relief = geo.groove_depth_m * MM * math.tan(0.5 * geo.fold_relief_rad)
    if n > 1:
        rho, g = geo.boss_radius_m * MM, geo.joint_clearance_m * MM
        # element i needs room for the bosses/sockets at its ends, the flange relief and a wall between them
        need = np.full(n, 2 * max(rho + g, relief) + mw)
        need[0] = need[-1] = max(rho + g, relief) + mw
        have = np.linalg.norm(np.diff(lay.q, axis=0), axis=1)
        have[0] += geo.fitting_length_m * MM
        need[-1] += geo.fitting_length_m * MM  # the two end-cap holes at C need the same length as the fitting
        bad = np.nonzero(have < need)[0]
        if bad.size:
            i = int(bad[0])
            raise InputError(
                f"geometry.n_elements = {n}: element {i + 1} is shorter than its pin bosses ({have[i]:.3f} mm "
                f"available, {need[i]:.3f} mm needed for bosses, sockets, flange relief and the {mw:.2f} mm wall); "
                f"use fewer elements or a smaller pin")
        # the clamp bolts of the interior elements clear the pin sockets by the minimum wall
        r_b = 0.5 * geo.mount_hole_diameter_m * MM
        for i in range(1, n - 1):
            d = min(float(np.linalg.norm(h - p)) for h in lay.clamp_holes[i] for p in lay.pins[i - 1:i + 1])
            if d < rho + g + r_b + mw:
                raise InputError(
                    f"geometry.n_elements = {n}: the bolts joining the halves of element {i + 1} come within "
                    f"{d:.3f} mm of its pins ({rho + g + r_b + mw:.3f} mm needed for the socket, the bolt hole and the "
                    f"{mw:.2f} mm wall between them); use fewer elements or a smaller pin")
        lock = locking_angles(profile, n)
        if np.any(np.abs(lock) > geo.free_fold_rad):
            j = int(np.argmax(np.abs(lock)))
            raise InputError(
                f"geometry.n_elements = {n}: joint {j + 1} locks at {math.degrees(lock[j]):.2f} deg but folds freely "
                f"by only {math.degrees(geo.free_fold_rad):.2f} deg, so the chain cannot straighten on the free "
                f"tendon; the valid range for this profile is [{min_elements(profile, geo)}, {N_ELEMENTS_MAX}]")


def check_n_elements(profile: ChainProfile, n_elements, geometry: ChainGeometry | None = None) -> int:
    """``n_elements`` if it is a whole number the profile's chain can straighten with, else an InputError.

    No coercion: ``4.9``, ``5.0``, ``"5"`` and ``True`` are refused, not rounded.

    Raises
    ------
    InputError
        Naming ``n_elements``, the value and the valid range ``[min_elements(profile), N_ELEMENTS_MAX]``.
    """
    lo = min_elements(profile, geometry)
    if isinstance(n_elements, bool) or not isinstance(n_elements, (int, np.integer)):
        raise InputError(f"n_elements = {n_elements!r} must be a whole number in the valid range [{lo}, "
                         f"{N_ELEMENTS_MAX}]")
    if not lo <= int(n_elements) <= N_ELEMENTS_MAX:
        raise InputError(f"n_elements = {int(n_elements)} is outside the valid range [{lo}, {N_ELEMENTS_MAX}] "
                         f"(fewer elements cannot straighten on the free tendon: a joint would lock beyond its "
                         f"fold relief)")
    return int(n_elements)


def min_elements(profile: ChainProfile, geometry: ChainGeometry | None = None) -> int:
    """The smallest element count whose chain can straighten on the free tendon.

    Every joint's locking angle must be within the free unbending of a joint
    (``geometry.free_fold_rad``), else the chain cannot unfold to straight.

    Returns
    -------
    int, in ``[2, N_ELEMENTS_MAX]``

    Raises
    ------
    InputError
        If no count up to ``N_ELEMENTS_MAX`` straightens.
    """
    geo = ChainGeometry() if geometry is None else geometry
    for n in range(2, N_ELEMENTS_MAX + 1):
        if np.max(np.abs(locking_angles(profile, n))) <= geo.free_fold_rad:
            return n
    raise InputError(f"no chain of up to {N_ELEMENTS_MAX} elements straightens with fold_relief_rad = "
                     f"{geo.fold_relief_rad:g} rad")


# ---------------------------------------------------------------------------- 2D sections
def _cs_polygon(points):
    from manifold3d import CrossSection

    p = np.asarray(points, dtype=float)
    if _signed_area(p) < 0:
        p = p[::-1]
    return CrossSection([p])


def _signed_area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _disc(centre, r, up):
    """Regular ``_SEGS``-gon of radius ``r`` around ``centre``, vertices half a step off the ``up`` direction.

    The offset keeps polygon vertices off the relief rays of the joint (which start at the centre),
    so sections of neighbouring layers never touch at a single point.
    """
    a0 = math.atan2(up[1], up[0])
    a = a0 + (np.arange(_SEGS) + 0.5) * (2 * math.pi / _SEGS)
    return _cs_polygon(np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)]))


def _band(lay: _Layout, geo: ChainGeometry, i: int, h: float, extend: float = 0.0, core: float | None = None):
    """Element ``i``'s block section between outward offset ``h`` and the inner face [mm].

    ``extend`` [mm] pushes the end faces at joints that far past the joint line (tangentially);
    ``core`` [mm] replaces the core height (0: the band above the groove bottom only).
    """
    return _cs_polygon(np.vstack(_band_rings(lay, geo, i, h, extend, core)))


def _band_rings(lay: _Layout, geo: ChainGeometry, i: int, h: float, extend: float = 0.0, core: float | None = None):
    """``(outer, reversed inner)`` polylines of :func:`_band` [mm]."""
    p, nrm = lay.seg_pts[i], lay.seg_nrm[i]
    core = geo.core_height_m * MM if core is None else core
    outer = p + h * nrm
    inner = p - core * nrm
    if extend > 0.0:
        tg = lambda k: np.array([-nrm[k, 1], nrm[k, 0]])  # noqa: E731  tangent towards C
        if i > 0:
            outer[0] -= extend * tg(0)
            inner[0] -= extend * tg(0)
        if i < geo.n_elements - 1:
            outer[-1] += extend * tg(-1)
            inner[-1] += extend * tg(-1)
    if i == 0:  # straight end fitting along the tangent at A
        a_back = p[0] - geo.fitting_length_m * MM * lay.a_tan
        outer = np.vstack([a_back + h * nrm[0], outer])
        inner = np.vstack([a_back - core * nrm[0], inner])
    return outer, inner[::-1]


def _warped_slab(sec, line, z_of_u):
    """``sec`` extruded and warped: each vertex ``v`` goes to ``z_of_u(u, top)`` with ``u`` its distance from ``line``
    (the groove bottom) and ``top`` whether it is on the slab's upper face [mm]."""
    import shapely

    def lift(v):
        v = np.array(v, dtype=float)
        u = shapely.distance(shapely.points(v[:, :2]), line)
        v[:, 2] = z_of_u(u, v[:, 2] > 0.5)
        return v

    return sec.extrude(1.0).refine_to_length(0.5).warp_batch(lift)


def _ceiling_cutters(lay: _Layout, geo: ChainGeometry, i: int) -> list:
    """Solids removing element ``i``'s +z flange above the plane ``z = w/2 + u`` (a 45 deg groove ceiling) [mm].

    Only the inner links have them (an outer link prints on its outer faces, its groove opening upwards). Printed on
    its split face, the +z flange would hang over the empty groove as a flat ledge; cut at
    45 deg (``u`` = height above the groove bottom) it prints without support. The cut stops at the joint
    lines: a boss past the line keeps its full height (cut, it would be a thin plate).

    (For an inner link the same cutters, mirrored, shape its -z flange too: :func:`_element_solids`.) Roles below:
    the inner link is called "the element ahead", the outer link "the element behind", at either of its joints.

    Where the +z middle knuckle boss (the element ahead of a joint) lies under the socket of the gap layer, the
    45 deg ceiling and the flat top of the knuckle would meet in a wedge thinner than the minimum wall: there the
    top falls at 45 deg too, from the height above the groove where the knuckle is still ``min_wall`` thick, and
    the two slopes meet in a right-angled ridge. Around the pin the element ahead is cleared by a 45 deg cone (its +z
    middle ring is put back afterwards: :func:`_pz_middle_ring`) and the element behind by a 45 deg countersink.
    """
    from shapely.geometry import LineString

    w2 = 0.5 * geo.groove_width_m * MM
    H = geo.groove_depth_m * MM + 1.0
    k2, c = 0.5 * geo.knuckle_width_m * MM, geo.joint_clearance_m * MM
    rho = geo.boss_radius_m * MM
    line = LineString(_band_rings(lay, geo, i, 0.0, 0.0)[0])  # the groove bottom (with the fitting at A)
    sec = _band(lay, geo, i, H, core=0.0)
    out = [_warped_slab(sec, line, lambda u, top: np.where(top, w2 + np.minimum(u, H) + 0.02, w2 - 0.3))]
    n = geo.n_elements
    joints = [(j, sd) for j, sd in ((i, +1), (i + 1, -1)) if 1 <= j <= n - 1]
    for j, sd in joints:
        out.append(_ring_chamfer(lay, geo, j))  # the middle ring above the groove bottom: a half ring
        u_f = k2 - w2 - geo.min_wall_m * MM       # the knuckle top is flat up to here, then falls at 45 deg
        u_lo = u_f - 0.5
        z_top = k2 + c + 1.0                      # into the gap and outer sockets: empty there anyway
        # over the socket's disc about the pin (outside it the knuckle above or below rests on this element)
        foot = (sec - _band(lay, geo, i, u_lo, core=0.0)) ^ _disc(lay.pins[j - 1], (rho + c) / math.cos(
            math.pi / _SEGS), lay.n_out[j])
        if not foot.is_empty():
            out.append(_warped_slab(foot, line, lambda u, top: np.where(top, z_top, k2 + u_f - u)))
        # the ring's upper quarter past the joint line is cleared here with the flange around it (as a C it stood over
        # the groove ceiling's void as a fin); the full ring is put back after every cutter (_pz_middle_ring), so the
        # +z middle knuckle holds the pin all round like the other three. What the clearing still does, measured
        # (review of s3-fab, paper design): it leaves 0.04 mm^3 cut per element, slivers of the quarter the ring
        # does not refill (z above k2 - 0.002, radii past rho up to R); left out, elements 3-4 go from 0.63 to
        # 1.12 % overhang because 19 mm^2 that the overhang measure counts as a bridge (over the gap layer, z ~ +4 mm)
        # become unsupported. So the 1 % of elements 3-4 rests on that bridge classification: check it in a slicer.
        q, up = lay.q[j], lay.n_out[j]
        tg = sd * np.array([-up[1], up[0]])
        R = rho + 0.5 * c
        quad = _cs_polygon(np.array([q + a * tg + v * up for a, v in ((-R - 1.0, 0.0), (0.0, 0.0), (0.0, R + 1.0),
                                                                      (-R - 1.0, R + 1.0))]))
        tip = _disc(lay.pins[j - 1], R, up) ^ quad
        out.append(tip.extrude(k2 - w2).translate((0.0, 0.0, w2 + 0.02)))
        # above the groove bottom, around the pin, the 45 deg ceiling, the knuckle's 45 deg top and the flat faces of the
        # knuckles and gaps all meet the upright running hole and socket walls in acute wedges (0.4-0.9 mm). A 45 deg
        # cone about the pin axis, falling away from it, clears them: it meets the hole and socket walls and the
        # ceiling at blunt angles, and on the socket wall it lies min_wall / sqrt(2) above the gap layer, so the flat
        # faces there are a wall's thickness from it. The element ahead only: it turns on the pin over the core
        # half of the running hole (u < 0) and on the -z side.
        r_s = (rho + c) / math.cos(math.pi / _SEGS)
        a = k2 + c - w2 + r_s + geo.min_wall_m * MM / math.sqrt(2.0)  # apex height above z = w/2 [mm]
        from manifold3d import Manifold

        p = lay.pins[j - 1]
        cone = Manifold.cylinder(a + 0.3, a + 0.3, 0.0, 2 * _SEGS).translate((float(p[0]), float(p[1]), w2 - 0.3))
        out.append(cone ^ _band(lay, geo, i, H, core=0.0).extrude(a + 0.6).translate((0.0, 0.0, w2 - 0.3)))
    return out


def _relief(lay: _Layout, geo: ChainGeometry, j: int, side: int, h: float):
    """V relief of the flanges at joint ``j`` on the element behind (side -1) or ahead (+1) of it."""
    beta = 0.5 * geo.fold_relief_rad
    pin = lay.pins[j - 1]
    up = lay.n_out[j]                      # towards the tendon
    tg = np.array([-up[1], up[0]])         # tangent towards C
    reach = 3.0 * (h + 1.0) / math.cos(beta)
    d1 = math.cos(beta) * up + side * math.sin(beta) * tg
    d2 = math.cos(beta) * up - side * 0.05 * tg  # a hair over the normal so the cut is clean at the face
    tri = np.array([pin, pin + reach * d1, pin + reach * d2])
    return _cs_polygon(tri)


def _lock_notch(lay: _Layout, geo: ChainGeometry, j: int, side: int, h: float):
    """Set-back of an end face at joint ``j`` from the flange top down to the lock band [mm].

    ``side`` +1: the element ahead of the joint (material towards C), -1: the one behind.
    """
    q, up = lay.q[j], lay.n_out[j]
    tg = np.array([-up[1], up[0]])
    lo = -(geo.core_height_m - geo.lock_band_m) * MM
    a0, a1 = (-1.0, geo.lock_relief_m * MM) if side > 0 else (-geo.lock_relief_m * MM, 1.0)
    corners = [q + a * tg + u * up for a, u in ((a0, lo), (a1, lo), (a1, h + 1.0), (a0, h + 1.0))]
    return _cs_polygon(np.array(corners))


def _shim_pocket(lay: _Layout, geo: ChainGeometry, j: int):
    """Set-back of the lock band face of the element ahead of joint ``j`` by ``lock_shim_m`` (the shim's seat) [mm]."""
    q, up = lay.q[j], lay.n_out[j]
    tg = np.array([-up[1], up[0]])
    lo = -(geo.core_height_m - geo.lock_band_m) * MM
    bot = -geo.core_height_m * MM - 1.0
    s = geo.lock_shim_m * MM
    return _cs_polygon(np.array([q + a * tg + u * up for a, u in ((-1.0, bot), (s, bot), (s, lo), (-1.0, lo))]))


def _section(lay: _Layout, geo: ChainGeometry, i: int, h: float, knuckle: str, extend: float = 0.0):
    """2D section of element ``i`` in a layer of outward height ``h`` [mm] and knuckle role.

    ``knuckle``: ``"middle"`` (the inner link has the boss), ``"outer"`` (the outer link has it), ``"gap"``
    (sockets on both) or ``"gap_in"`` (the axial gap between the groove slab and the middle knuckle). In the groove
    slab (``h = 0``) and in ``"gap_in"`` the inner link has its hub (the boss disc below the neighbour's groove
    bottom) and the outer link the socket, so that the hub carries the middle ring from the split face up when the
    inner link's halves are printed.
    """
    from manifold3d import CrossSection, JoinType, OpType

    n = geo.n_elements
    rho, g = geo.boss_radius_m * MM, geo.joint_clearance_m * MM
    sec = _band(lay, geo, i, h, extend)
    cuts, bosses = [], []
    # the lock faces touch only in the band at the inner face: above it both end faces are set back
    cuts += [_lock_notch(lay, geo, j, side, h) for j, side in ((i, +1), (i + 1, -1)) if 1 <= j <= n - 1]
    if geo.lock_shim_m > 0.0 and i >= 1:
        cuts.append(_shim_pocket(lay, geo, i))
    ends = [(j, sd) for j, sd in ((i, +1), (i + 1, -1)) if 1 <= j <= n - 1]
    role = +1 if inner_link(i) else -1
    r_s0 = (rho + g) / math.cos(math.pi / _SEGS)
    for j, side in ends:
        nb = i - 1 if side > 0 else i + 1
        if h <= 1e-9 or knuckle == "gap_in":
            if role > 0:   # the inner link's hub below the groove bottom, past the joint line
                bosses.append(_disc(lay.pins[j - 1], rho, lay.n_out[j]) ^ _band(lay, geo, nb, 0.0))
            else:
                cuts.append(_disc(lay.pins[j - 1], r_s0, lay.n_out[j]))
            if h > 1e-9:
                cuts.append(_relief(lay, geo, j, side, h))
            continue
        boss = (knuckle == "middle" and role > 0) or (knuckle == "outer" and role < 0)
        cuts.append(_relief(lay, geo, j, side, h))
        if boss:
            # a full ring: the pin bears towards the neighbour under the tendon's bending moment, so the
            # boss is closed there (a C open to the neighbour would
            # hold the locked joint by its tips alone)
            bosses.append(_disc(lay.pins[j - 1], rho, lay.n_out[j]))
        else:
            # sockets and running holes are circumscribed polygons: never narrower than nominal
            r_s = (rho + g) / math.cos(math.pi / _SEGS)
            cuts.append(_disc(lay.pins[j - 1], r_s, lay.n_out[j]))
    if cuts:
        sec = CrossSection.batch_boolean([sec] + cuts, OpType.Subtract)
    if bosses:
        sec = CrossSection.batch_boolean([sec] + bosses, OpType.Add)
    r = geo.edge_radius_m * MM
    if r > 0:
        # opening, then inset by the sag of its polygonal arcs so they cannot bulge past the section
        sag = r * (1.0 - math.cos(math.pi / _ROUND_SEGS))
        sec = sec.offset(-r - sag, JoinType.Round, 2.0, _ROUND_SEGS).offset(r, JoinType.Round, 2.0, _ROUND_SEGS)
    return sec


# ---------------------------------------------------------------------------- solids
def _element_solids(lay: _Layout, geo: ChainGeometry, extend: float = 0.0, merged: bool = False) -> list:
    """Every element as a manifold3d solid in the profile frame [mm].

    With ``merged`` the elements' layer sections are united in 2D first and one solid (the locked
    assembly) is returned in a one-item list.
    """
    from manifold3d import CrossSection, JoinType, Manifold, OpType

    n = geo.n_elements
    W = geo.block_width_m * MM
    layers = _layers(geo)
    w2 = 0.5 * geo.groove_width_m * MM
    # running hole (the element ahead turns on the pin) beside the groove, press-fit hole in the outer knuckles
    z_run = 0.5 * geo.knuckle_width_m * MM + geo.joint_clearance_m * MM
    run = cylinder(z_run - w2, geo.hole_radius_m * MM / math.cos(math.pi / _SEGS), _SEGS)
    press = cylinder(0.5 * W - z_run + 1.0, geo.press_hole_radius_m * MM, _SEGS)
    stub = Manifold.batch_boolean([run.translate((0.0, 0.0, w2)), press.translate((0.0, 0.0, z_run))], OpType.Add)
    stub_m = stub.mirror((0.0, 0.0, 1.0))
    holes = [Manifold.batch_boolean([stub.translate((float(p[0]), float(p[1]), 0.0)),
                                     stub_m.translate((float(p[0]), float(p[1]), 0.0))], OpType.Add)
             for p in lay.pins]
    bolt = cylinder(W + 2.0, 0.5 * geo.mount_hole_diameter_m * MM, _SEGS, center=True)
    mount = [bolt.translate((float(p[0]), float(p[1]), 0.0)) for p in lay.mount_holes]
    cap = [bolt.translate((float(p[0]), float(p[1]), 0.0)) for p in lay.cap_holes]
    clamp = [[bolt.translate((float(p[0]), float(p[1]), 0.0)) for p in lay.clamp_holes[i]] if 0 < i < n - 1 else []
             for i in range(n)]
    groups = [[i] for i in range(n)] if not merged else [list(range(n))]
    elements = []
    for grp in groups:
        slabs = []
        for k, (z0, z1, h, knuckle) in enumerate(layers):
            secs = [_section(lay, geo, i, h, knuckle, extend) for i in grp]
            sec = secs[0] if len(secs) == 1 else CrossSection.batch_boolean(secs, OpType.Add)
            if k:  # shrink outer layers by k * 1 um: neighbouring layers never touch at a lone edge or vertex
                sec = sec.offset(-_LAYER_SHRINK_MM * k, JoinType.Miter, 4.0)
            if z0 == 0.0:  # the groove slab spans -z1..z1 in one piece (no seam at the mid-plane)
                slabs.append(sec.extrude(2.0 * z1).translate((0.0, 0.0, -z1)))
            else:
                ex = sec.extrude(z1 - z0)
                slabs.append(ex.translate((0.0, 0.0, z0)))
                slabs.append(ex.translate((0.0, 0.0, -z1)))
        solid = Manifold.batch_boolean(slabs, OpType.Add)
        cut = sorted({j for i in grp for j in (i, i + 1) if 1 <= j <= n - 1})
        cut = [holes[j - 1] for j in cut] + (mount if 0 in grp else []) + (cap if n - 1 in grp else [])
        cut += [b for i in grp for b in clamp[i]]
        for i in grp:
            # an inner link prints on its split face: both of its flanges hang over the groove, both get the 45 deg
            # ceiling. An outer link prints on its outer faces: its groove opens upwards, its walls stay upright
            if inner_link(i):
                ceil = _ceiling_cutters(lay, geo, i)
                cut += ceil + [m.mirror((0.0, 0.0, 1.0)) for m in ceil]
        if cut:
            solid = Manifold.batch_boolean([solid] + cut, OpType.Subtract)
        rings = [_pz_middle_ring(lay, geo, j) for i in grp if inner_link(i) for j in (i, i + 1) if 1 <= j <= n - 1]
        rings += [r.mirror((0.0, 0.0, 1.0)) for r in rings]
        if rings:
            solid = Manifold.batch_boolean([solid] + rings, OpType.Add)
        # collapse sub-micron boolean seams so the float32 STL stays watertight
        elements.append(solid.simplify(_SIMPLIFY_MM))
    return elements


def inner_link(i: int) -> bool:
    """Whether element ``i`` (0-based, 0 at A) is an inner link: its middle knuckles carry the running rings and the
    hubs; the outer links (even ``i``, element 1 at A among them) hold the pins in their outer knuckles."""
    return int(i) % 2 == 1



def split_element(solid, inner: bool):
    """An element's two printed halves, cut at ``z = 0``, and the face each is printed on [mm].

    Parameters
    ----------
    solid : manifold3d.Manifold, the element (any frame with the groove mid-plane at z = 0) [mm]
    inner : bool, an inner link (printed on the split face) or an outer link (on its outer faces)

    Returns
    -------
    ((+z half, down direction), (-z half, down direction)): the halves in the element's frame and the direction
    (3,) that points down when each is printed (:func:`.printability.print_pose`)
    """
    from manifold3d import Manifold

    lo, hi = np.asarray(solid.bounding_box()[:3]), np.asarray(solid.bounding_box()[3:])
    size = hi - lo + 2.0
    box = Manifold.cube((float(size[0]), float(size[1]), float(size[2])))
    up = box.translate((float(lo[0] - 1.0), float(lo[1] - 1.0), 0.0))
    down = box.translate((float(lo[0] - 1.0), float(lo[1] - 1.0), float(-size[2])))
    top, bot = solid ^ up, solid ^ down
    if inner:  # on the split face: the hubs carry the middle rings from the bed up
        return (top, (0.0, 0.0, -1.0)), (bot, (0.0, 0.0, 1.0))
    return (top, (0.0, 0.0, 1.0)), (bot, (0.0, 0.0, -1.0))  # on the outer faces: the bosses on the bed


def _pz_middle_ring(lay: _Layout, geo: ChainGeometry, i: int):
    """The +z middle knuckle's boss of element ``i`` (ahead of joint ``i``) as a full ring about the pin [mm].

    The ceiling cutters clear the +z flange around the pin (the 45 deg cone and the groove ceiling); the ring is put
    back after them, so that the pin bears on all four knuckles, on the side towards the neighbour too. It stands in
    the cleared cone, so it meets no other face in a wedge. Its radii keep 5 um off the running hole (never narrower
    than the hole) and inside the socket of the element behind.
    """
    from manifold3d import Manifold

    w2, c = 0.5 * geo.groove_width_m * MM, geo.joint_clearance_m * MM
    k2 = 0.5 * geo.knuckle_width_m * MM
    r_in = geo.hole_radius_m * MM / math.cos(math.pi / _SEGS) + 0.005
    r_out = geo.boss_radius_m * MM
    z0, z1 = w2 + c + 0.002, k2 - 0.002
    ring = Manifold.cylinder(z1 - z0, r_out, r_out, 2 * _SEGS) - Manifold.cylinder(z1 - z0 + 0.2, r_in, r_in, 2 * _SEGS
                                                                                  ).translate((0.0, 0.0, -0.1))
    p = lay.pins[i - 1]
    return ring.translate((float(p[0]), float(p[1]), z0)) - _ring_chamfer(lay, geo, i)


def _ring_chamfer(lay: _Layout, geo: ChainGeometry, j: int):
    """What joint ``j``'s inner link loses of its middle rings above the groove bottom [mm]: ``{u > 0}`` within
    ``rho + 0.05`` of the pin, for ``w/2 - 0.1 < z < knuckle_width/2 + 0.1`` (``u`` the height above the groove bottom
    along the joint's normal; mirrored for the -z ring).

    The inner link's halves print on the split face: below each middle ring lies the hub, but only under the groove
    bottom (``u <= 0``), since the groove slot above it stays empty. The ring's upper half would hang over the groove as
    a 1.5 mm wide ledge (8.4 mm^2 per ring, no strand spans it), and cut at 45 deg instead it would lie thinner than
    the minimum wall under its flat top and meet the running hole's wall in a knife edge. So the middle rings are half
    rings, cut by the plane through the pin axis (square to the hole's wall). They stay closed towards the neighbour,
    where the pin bears under the lock's moment (``u`` near 0: the bearing arc is the half below the axis, the strength
    check's projected bearing height ``d / 2``); the outer link's full rings, pressed on the pin, hold it.
    """
    from manifold3d import Manifold

    w2 = 0.5 * geo.groove_width_m * MM
    k2 = 0.5 * geo.knuckle_width_m * MM
    q, up = lay.pins[j - 1], lay.n_out[j]
    r = geo.boss_radius_m * MM + 0.05
    h = k2 + 0.1 - (w2 - 0.1)
    cyl = Manifold.cylinder(h, r, r, 2 * _SEGS).translate((float(q[0]), float(q[1]), w2 - 0.1))
    return cyl.trim_by_plane((float(up[0]), float(up[1]), 0.0), float(np.dot(q, up)))  # u >= 0


@dataclass(frozen=True)
class ChainSolids:
    """The chain as manifold3d solids, millimetres, profile frame, locked pose.

    Attributes
    ----------
    elements : tuple of manifold3d.Manifold, element 1 (at A) .. N (at C) [mm]
    assembly : manifold3d.Manifold, union of the elements (N shells touching at the lock bands) [mm]
    frames : (N, 3) float, chord frame of each element: origin x, y [mm] and angle [rad]
    pins : (N-1, 2) float, pin axes [mm]
    joints : (N+1, 2) float, element end points on the curve [mm]
    locking_angles_rad : (N-1,) float
    geometry : ChainGeometry
    tangents : (N+1, 2) float, unit tangents (towards C) of eq. 1 at the joints
    mount_holes, cap_holes : (2, 2) float, axes (along z) of the mounting holes at A and the end-cap holes
        near C [mm]
    clamp_holes : (N, 2, 2) float, axes (along z) of the two bolts through each interior element that join its
        halves (diameter ``mount_hole_diameter_m``); rows 0 and N-1 are NaN (the mount and cap bolts join those) [mm]
    """

    elements: tuple
    assembly: object
    frames: np.ndarray
    pins: np.ndarray
    joints: np.ndarray
    locking_angles_rad: np.ndarray
    geometry: ChainGeometry
    tangents: np.ndarray = None
    mount_holes: np.ndarray = None
    cap_holes: np.ndarray = None
    clamp_holes: np.ndarray = None

    def press_element(self, j: int) -> int:
        """0-based index of the element holding joint ``j``'s pins in its outer knuckles (1-based ``j``): the outer
        link of the two."""
        return j - 1 if not inner_link(j - 1) else j

    def running_element(self, j: int) -> int:
        """0-based index of the element turning on joint ``j``'s pins in its middle knuckles: the inner link."""
        return j if not inner_link(j - 1) else j - 1

    @property
    def normals(self) -> np.ndarray:
        """(N+1, 2) outward (tendon side) unit normals at the joints."""
        return np.stack([self.tangents[:, 1], -self.tangents[:, 0]], axis=-1)


def build_chain(profile: ChainProfile, geometry: ChainGeometry | None = None) -> ChainSolids:
    """Build every element and the locked assembly.

    Parameters
    ----------
    profile : ChainProfile, eq. 1 [m]
    geometry : ChainGeometry or None (defaults)

    Raises
    ------
    InputError
        If the geometry does not fit the profile (element shorter than its pin bosses,
        block thicker than the curvature radius, joints that cannot unfold to straight).
    """
    if not isinstance(profile, ChainProfile):
        raise InputError(f"profile must be a ChainProfile, got {type(profile).__name__}")
    geo = ChainGeometry() if geometry is None else geometry
    if not isinstance(geo, ChainGeometry):
        raise InputError(f"geometry must be a ChainGeometry, got {type(geo).__name__}")
    lay = _layout(profile, geo)
    _check_fit(profile, geo, lay)
    from manifold3d import Manifold, OpType

    elements = _element_solids(lay, geo)
    # the elements touch only at their lock bands: their union keeps them as N watertight shells
    assembly = Manifold.batch_boolean(list(elements), OpType.Add)
    frames = np.column_stack([lay.q[:-1], _chord_angles(lay.q)])
    lock = _chord_turning(frames[:, 2])
    tang = np.stack([-lay.n_out[:, 1], lay.n_out[:, 0]], axis=-1)
    return ChainSolids(tuple(elements), assembly, frames, lay.pins.copy(), lay.q.copy(), lock, geo, tang,
                       lay.mount_holes.copy(), lay.cap_holes.copy(), lay.clamp_holes.copy())


def to_frame(solid, frame):
    """Move a profile-frame solid into a chord frame ``(x0, y0, angle)`` ([mm], [mm], [rad])."""
    x0, y0, ang = frame
    c, s = math.cos(-ang), math.sin(-ang)
    # x' = R(-ang) (x - x0)
    return solid.translate((-x0, -y0, 0.0)).transform(
        np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]))
