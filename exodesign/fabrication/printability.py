"""Is a part printable? Print pose, overhang, thinnest wall and clearances, measured on the meshes (mm).

* :func:`print_pose` lays a solid on z = 0 with a chosen face down.
* :func:`overhang` measures the down-facing area a slicer would have to support: the part is
  sliced at the layer height, and the part of each layer that reaches further than
  ``layer_height * tan(max_overhang)`` past the layer below is *unsupported*; an unsupported
  piece that rests on the layer below along two separate edges, none of it further than
  ``max_bridge / 2`` from that layer, is a bridge and allowed. This is the definition slicers use; it counts a 45 deg slope built of
  layer-high stairs the same as a smooth one.
* :func:`wall_thickness` casts inward rays from the faces.
* :func:`gap` is manifold3d's ``min_gap`` between two solids.
"""

from __future__ import annotations

import math

import numpy as np

from ..checks import InputError, check_int
from .print_profile import PrintProfile

_NOISE_MM2 = 1e-2  # unsupported slivers below this area are boolean noise, not overhangs [mm^2]
_NEAR_REACH_MM = 3.0  # wall_thickness's first pass: rays this long find every wall up to 2.5 x the 1.2 mm minimum [mm]

__all__ = [
    "to_trimesh",
    "print_pose",
    "flat_faces",
    "overhang",
    "Overhang",
    "verify_bridges",
    "wall_thickness",
    "gap",
    "mesh_ok",
]


def to_trimesh(solid):
    """A manifold3d solid as a ``trimesh.Trimesh`` (same units, no vertex merging)."""
    import trimesh

    m = solid.to_mesh()
    return trimesh.Trimesh(vertices=np.asarray(m.vert_properties)[:, :3].astype(np.float64),
                           faces=np.asarray(m.tri_verts, dtype=np.int64), process=False)


def mesh_ok(tm) -> bool:
    """Watertight, consistently wound and of positive volume."""
    return bool(tm.is_watertight and tm.is_winding_consistent and tm.volume > 0)


def _rotation_to_down(n):
    """(3, 3) rotation taking the unit vector ``n`` to (0, 0, -1)."""
    n = np.asarray(n, dtype=float)
    n = n / np.linalg.norm(n)
    t = np.array([0.0, 0.0, -1.0])
    v = np.cross(n, t)
    c = float(np.dot(n, t))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def print_pose(solid, down=(0.0, 0.0, -1.0), *, align: bool = False):
    """The solid turned so that ``down`` points to -z, lying on z = 0, centred on x = y = 0 [mm].

    With ``align`` it is also turned about z so that the smallest rectangle around its footprint is along x and y
    (long side along x): the plate packs bounding rectangles, and a part lying askew wastes bed.

    Returns
    -------
    (manifold3d.Manifold, (3, 4) float affine matrix applied)
    """
    R = _rotation_to_down(down)
    if align:
        import shapely

        v = np.asarray(solid.to_mesh().vert_properties)[:, :3] @ R.T
        rect = np.asarray(shapely.MultiPoint(v[:, :2]).minimum_rotated_rectangle.exterior.coords)[:4]
        e = np.diff(np.vstack([rect, rect[:1]]), axis=0)
        k = int(np.argmax(np.linalg.norm(e, axis=1)))
        a = -math.atan2(e[k, 1], e[k, 0])
        c, s_ = math.cos(a), math.sin(a)
        R = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]) @ R
    m = np.hstack([R, np.zeros((3, 1))])
    s = solid.transform(m)
    lo = np.asarray(s.bounding_box()[:3])
    hi = np.asarray(s.bounding_box()[3:])
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    m[:, 3] = shift
    return s.translate(tuple(shift)), m


def flat_faces(tm, tol: float = 1e-3):
    """Planar faces of a mesh on which it can rest: ``[(outward normal (3,), area)]``, largest first [mm^2].

    Triangles are grouped by normal and plane offset; a group counts if no vertex of the mesh lies
    beyond its plane (it is a support plane). ``tol`` [mm] is the plane tolerance.
    """
    fn = np.asarray(tm.face_normals)
    off = np.einsum("ij,ij->i", fn, np.asarray(tm.triangles_center))
    key = np.column_stack([np.round(fn, 5), np.round(off / tol)])
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    area = np.bincount(inv, weights=np.asarray(tm.area_faces))
    v = np.asarray(tm.vertices)
    out = []
    first = np.full(len(area), -1)
    first[inv[::-1]] = np.arange(len(inv))[::-1]
    for g in np.argsort(-area)[:64]:
        if area[g] < 1e-9:
            break
        k = int(first[g])
        if np.max(v @ fn[k]) <= off[k] + tol:
            out.append((fn[k], float(area[g])))
        if len(out) >= 8:
            break
    return out


class Overhang:
    """Result of :func:`overhang`.

    Attributes
    ----------
    area_mm2 : float, unsupported down-facing area outside allowed bridges (projected) [mm^2]
    bridge_mm2 : float, area printed as bridges [mm^2]
    surface_mm2 : float, the part's surface area [mm^2]
    fraction : float, ``area_mm2 / surface_mm2``
    worst_z_mm : float, height of the layer with the most unsupported area [mm]
    bridges : tuple of ``(z_mm, piece, layer, below)``, every piece counted as a bridge: its height [mm], the piece,
        its layer and the layer below as shapely polygons [mm] (for :func:`verify_bridges`)
    """

    def __init__(self, area_mm2, bridge_mm2, surface_mm2, worst_z_mm, bridges=()):
        self.area_mm2 = float(area_mm2)
        self.bridge_mm2 = float(bridge_mm2)
        self.surface_mm2 = float(surface_mm2)
        self.fraction = self.area_mm2 / max(self.surface_mm2, 1e-12)
        self.worst_z_mm = float(worst_z_mm)
        self.bridges = tuple(bridges)

    def ok(self, limit: float = 0.01) -> bool:
        """True if the unsupported area is at most ``limit`` of the surface (1 %)."""
        return self.fraction <= limit

    def __repr__(self):
        return (f"Overhang(area_mm2={self.area_mm2:.2f}, bridge_mm2={self.bridge_mm2:.2f}, "
                f"fraction={self.fraction:.4f})")


def _shapely(cs):
    """A manifold3d CrossSection as a shapely (Multi)Polygon (even-odd of its contours)."""
    import shapely
    from shapely.geometry import Polygon

    polys = [Polygon(p) for p in cs.to_polygons() if len(p) >= 3]
    if not polys:
        return Polygon()
    out = polys[0]
    for p in polys[1:]:
        out = out.symmetric_difference(p)
    return shapely.make_valid(out)


def _unchanged_layers(solid, zs, allowance: float) -> np.ndarray:
    """(len(zs),) bool: slice ``k`` cannot reach further than ``allowance`` past slice ``k - 1`` (False for ``k = 0``).

    Let no vertex of the mesh lie in ``[z[k-1], z[k]]``. A point ``p`` of slice ``k`` that is not in slice ``k - 1``:
    the vertical segment from ``(p, z[k])`` down to ``z[k-1]`` leaves the solid through a down-facing triangle ``T`` at
    some height ``z*``; ``T`` has no vertex in the interval, so it crosses both planes, and ``(p, z*)`` is a convex
    combination of the points where two of its edges cross ``z*``. The same combination at ``z[k-1]`` is a point of
    ``T`` (of the surface, so of slice ``k - 1``) within ``max |dxy / dz| * (z[k] - z[k-1])`` of ``p``, the maximum
    over ``T``'s crossing edges. So slice ``k`` lies within ``d`` = that maximum over every down-facing triangle across
    the interval (0 if there is none) of slice ``k - 1``; when ``d`` is at most half the allowance (a margin far above
    the 2D booleans' rounding), nothing of slice ``k`` is unsupported and :func:`overhang` need not look. Triangles with
    ``|n_z| <= 1e-9`` count as upright: what they could add is a sliver ``1e-9`` of a layer wide, far below the
    overhang's noise area. A 45 deg down-facing face moves by the whole allowance per layer: those layers are always
    looked at; upright walls between two vertex heights (the layered blocks) and up-facing slopes are what is skipped.

    Parameters
    ----------
    solid : manifold3d.Manifold [mm]
    zs : (K,) float, increasing slice heights [mm]
    allowance : float, the overhang allowance per layer (``step * tan(max_overhang)``) [mm]
    """
    zs = np.asarray(zs, dtype=float)
    out = np.zeros(len(zs), dtype=bool)
    if len(zs) < 2:
        return out
    m = solid.to_mesh64()
    v = np.asarray(m.vert_properties)[:, :3]
    f = np.asarray(m.tri_verts, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    nz = fn[:, 2] / np.maximum(np.linalg.norm(fn, axis=1), 1e-300)
    f = f[nz < -1e-9]  # the down-facing triangles
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    za, zb = v[e[:, 0], 2], v[e[:, 1], 2]
    lo, hi = np.minimum(za, zb), np.maximum(za, zb)
    dz = hi - lo
    slanted = dz > 0.0  # a level edge lies at a vertex height: it never crosses an interval without vertices
    speed = np.linalg.norm(v[e[slanted, 0], :2] - v[e[slanted, 1], :2], axis=1) / dz[slanted]  # |dxy / dz| [-]
    lo, hi = lo[slanted], hi[slanted]
    vz = np.unique(v[:, 2])
    tol = 1e-9 * max(1.0, float(np.max(np.abs(zs))))
    # vertices in [z[k-1], z[k]] (closed, with a hair of tolerance): the outline may change shape there
    n_vert = np.searchsorted(vz, zs[1:] + tol, side="right") - np.searchsorted(vz, zs[:-1] - tol, side="left")
    for k in np.flatnonzero(n_vert == 0) + 1:
        a, b = zs[k - 1], zs[k]
        crossing = (lo < a) & (hi > b)
        vmax = float(speed[crossing].max()) if crossing.any() else 0.0
        out[k] = vmax * (b - a) <= 0.5 * allowance
    return out


def overhang(solid, profile: PrintProfile | None = None, *, max_layers: int = 300, phase: float = 0.5,
             skip_unchanged: bool = True) -> Overhang:
    """Unsupported down-facing area of a solid in its print pose (on z = 0, mm), by slicing.

    Parameters
    ----------
    solid : manifold3d.Manifold in its print pose [mm]
    profile : PrintProfile or None (defaults)
    max_layers : int, most slices; a taller part is sliced every ``height / max_layers`` with the allowance
        ``step * tan(max_overhang)`` scaled alike
    phase : float in (0, 1), where in each layer the slice is taken: at ``(k + phase) * step`` (a slicer's mid-layer:
        0.5). A face of the part that lies on a slicing plane makes that slice ambiguous (slivers of both sides of
        the face); another phase shows how much the figure depends on it
    skip_unchanged : bool, leave out the 2D booleans of the layers that cannot reach past the layer below by the
        allowance (:func:`_unchanged_layers`: no vertex between the two slices, and no down-facing triangle across
        them with an edge flatter than twice the overhang limit's slope); they add nothing, so the result is the same
        as with False (tested on every part of the kits)

    Returns
    -------
    Overhang
    """
    from shapely.ops import linemerge

    pp = PrintProfile() if profile is None else profile
    if isinstance(phase, bool) or not isinstance(phase, (int, float)) or not 0.0 < phase < 1.0:
        raise InputError(f"phase = {phase!r} must be a number in (0, 1) (where in a layer the slice is taken)")
    lh = pp.layer_height_m * 1e3
    step = pp.overhang_step_mm
    bridge = pp.max_bridge_m * 1e3
    zmax = solid.bounding_box()[5]
    # tall parts are sliced coarser; the allowance grows with the step, so a slope is judged the same
    dz = max(lh, zmax / max_layers)
    step *= dz / lh
    from manifold3d import JoinType

    zs = (np.arange(int(math.ceil(zmax / dz))) + phase) * dz
    same = _unchanged_layers(solid, zs, step) if skip_unchanged else np.zeros(len(zs), dtype=bool)
    below = None
    area = bridged = 0.0
    worst, worst_z = 0.0, 0.0
    bridges = []
    for k, z in enumerate(zs.tolist()):
        if k + 1 < len(zs) and same[k] and same[k + 1]:
            below = None  # neither this layer nor the next is looked at: no slice needed
            continue
        layer = solid.slice(z)
        if below is None and k > 0 and not same[k]:
            below = solid.slice(float(zs[k - 1]))
        if below is not None and not same[k] and not layer.is_empty():
            # 2D booleans in manifold3d (fast); shapely only for the rare unsupported pieces
            free = layer - below.offset(step, JoinType.Miter, 2.0)
            if free.area() > _NOISE_MM2:
                below_s = None
                layer_area = 0.0
                for piece in free.decompose():
                    pa = piece.area()
                    if pa < _NOISE_MM2:
                        continue
                    below_s = _shapely(below) if below_s is None else below_s
                    # a bridge: every point within half a bridge of the layer below, resting on it along two
                    # separate edges
                    narrow = (piece - below.offset(step + 0.5 * bridge, JoinType.Miter, 2.0)).area() < 1e-6
                    ps = _shapely(piece)
                    rest = ps.boundary.intersection(below_s.buffer(step + 0.05))
                    edges = linemerge(rest) if rest.geom_type == "MultiLineString" else rest
                    n_edges = len(getattr(edges, "geoms", [edges])) if not edges.is_empty else 0
                    if narrow and n_edges >= 2:
                        bridged += pa
                        bridges.append((z, ps, None, below_s))
                    else:
                        layer_area += pa
                area += layer_area
                if layer_area > worst:
                    worst, worst_z = layer_area, z
        below = layer
    bridges = [(z, ps, _shapely(solid.slice(z)), bs) for z, ps, _, bs in bridges]
    return Overhang(area, bridged, solid.surface_area(), worst_z, bridges)


def verify_bridges(solid, result: Overhang, profile: PrintProfile | None = None, *, n_points: int = 30,
                   n_dirs: int = 18, seed: int = 0) -> list:
    """Check every piece :func:`overhang` counted as a bridge by straight strands, the way a slicer lays a bridge [mm].

    A point of a bridge piece is *spanned* if a straight strand through it, inside its layer, reaches material of the
    layer below at both ends and is at most ``max_bridge`` long; both ends are confirmed on the mesh itself by a ray
    cast straight down from the strand's end. ``n_points`` seeded random
    points per piece, ``n_dirs`` strand directions over 180 deg. This is independent of :func:`overhang`'s own rule
    (every point within half a bridge of the layer below and two separate resting edges), which a cantilevered ring
    resting on one sector meets although no strand spans it. The ray starts inside the layer's material at the end;
    the end rests on material if the ray meets no surface (the part's underside) within 0.9 of a layer height.

    Returns
    -------
    list of dict(z_mm, area_mm2, spanned (fraction of the points [-]), longest_mm (the longest strand used [mm])),
    one per bridge piece of ``result``
    """
    import shapely

    n_points = check_int("n_points", n_points, 1, 100_000)
    n_dirs = check_int("n_dirs", n_dirs, 1, 3600)
    pp = PrintProfile() if profile is None else profile
    span = pp.max_bridge_m * 1e3
    dz = max(pp.layer_height_m * 1e3, solid.bounding_box()[5] / 300)
    rng = np.random.default_rng(seed)
    ds = 0.05
    t = np.arange(ds, span + ds, ds)  # distances along a strand from the point [mm]
    ang = np.arange(n_dirs) * (math.pi / n_dirs)
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    out = []
    for z, piece, layer, below in result.bridges:
        shapely.prepare(layer)
        shapely.prepare(below)
        x0, y0, x1, y1 = piece.bounds
        pts = []
        while len(pts) < n_points:
            q = rng.uniform((x0, y0), (x1, y1), size=(4 * n_points, 2))
            pts += list(q[shapely.contains_xy(piece, q[:, 0], q[:, 1])])
        spanned, longest = 0, 0.0
        for p in pts[:n_points]:
            best = None
            for d in dirs:
                ends = []
                for sgn in (1.0, -1.0):
                    xy = p + sgn * t[:, None] * d
                    on_below = shapely.contains_xy(below, xy[:, 0], xy[:, 1])
                    in_layer = shapely.contains_xy(layer, xy[:, 0], xy[:, 1]) | on_below
                    k_out = int(np.argmin(in_layer)) if not in_layer.all() else len(t)
                    k_on = int(np.argmax(on_below)) if on_below.any() else len(t)
                    ends.append((t[k_on], xy[k_on]) if k_on < k_out else None)
                if ends[0] is None or ends[1] is None or ends[0][0] + ends[1][0] > span:
                    continue
                # the ends rest on the part: a ray straight down from each (it starts inside the layer's material)
                # leaves the solid no sooner than a layer height below, i.e. the column under the end is material
                if not any(solid.ray_cast((float(e[1][0]), float(e[1][1]), float(z)),
                                          (float(e[1][0]), float(e[1][1]), float(z - 0.9 * dz))) for e in ends):
                    length = ends[0][0] + ends[1][0]
                    best = length if best is None else min(best, length)
            if best is not None:
                spanned += 1
                longest = max(longest, best)
        out.append(dict(z_mm=float(z), area_mm2=float(piece.area), spanned=spanned / n_points, longest_mm=longest))
    return out


def wall_thickness(solid, *, max_rays: int | None = None, reach: float = 100.0, min_width: float = 5e-3,
                   min_area: float = 0.0) -> float:
    """Smallest wall thickness of a solid, by inward rays from its faces [solid units].

    With ``min_area`` > 0 the result is the thickness below which at least ``min_area`` of surface lies
    (the sampled triangles' areas): the tip of a wedge (a knife edge where two faces meet at an acute
    angle) covers almost no area and is not a wall, a thin wall covers its whole face.

    From the centroid of each triangle (all of them by default, so that ``min_area`` counts every face's area;
    with ``max_rays`` the smallest ``max_rays / 2`` and every k-th of the rest, a quick estimate only; slivers
    narrower than ``min_width`` skipped) a ray is cast against the solid along
    the inward face normal; the distance to the first surface it meets is the local thickness. Rays
    are perpendicular to the faces they start from, so convex edges and thin layers of a stack do
    not count as thin; a wall that really is thin gives a short ray.

    Returns
    -------
    float, minimum over the rays (same unit as the solid, mm for the kit)
    """
    m = solid.to_mesh()
    v = np.asarray(m.vert_properties)[:, :3].astype(float)
    f = np.asarray(m.tri_verts, dtype=np.int64)
    tri = v[f]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(nrm, axis=1)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    # skip slivers (width = 2 area / longest edge below min_width): they are seams of
    # boolean ops along a straight face, and a ray from one measures the seam, not a wall
    keep = area2 > min_width * np.maximum(longest, 1e-12)
    tri, nrm, area2 = tri[keep], nrm[keep], area2[keep]
    nrm = nrm / area2[:, None]
    # thinnest walls first: take every k-th triangle of the list sorted by nothing in particular,
    # but always all the small ones (fine features are where walls are thin)
    if max_rays is None or max_rays >= len(tri):
        pick = np.arange(len(tri))
    else:
        step = max(1, int(math.ceil(len(tri) / max_rays)))
        order = np.argsort(area2)
        pick = np.r_[order[: max_rays // 2], order[max_rays // 2:][::step]]
    cen = tri.mean(axis=1)[pick]
    nrm = nrm[pick]
    areas = 0.5 * area2[pick]
    eps = 1e-4
    org = cen - eps * nrm
    # A first pass with rays of a few walls' length finds every thickness up to that length. When the walls it finds
    # cover ``min_area`` (or, with ``min_area`` 0, any wall at all), the answer is among them: the rays that meet
    # nothing that near are thicker and come after it in the sorted list. Those rays are cast again at full ``reach``,
    # so that each thickness is the same float as in a single pass; otherwise every ray is cast at full reach.
    near = min(float(reach), _NEAR_REACH_MM)
    ol, el = org.tolist(), (org - near * nrm).tolist()
    idx = [k for k in range(len(ol)) if solid.ray_cast(ol[k], el[k])] if near < reach else list(range(len(ol)))
    if near < reach and (not idx or float(np.sum(areas[idx])) < min_area):
        idx = list(range(len(ol)))
    el = (org - reach * nrm).tolist()
    th, ar = [], []
    for k in idx:
        hits = solid.ray_cast(ol[k], el[k])
        if hits:
            th.append(hits[0].distance * reach + eps)
            ar.append(areas[k])
    if not th:
        return math.inf
    th, ar = np.asarray(th), np.asarray(ar)
    if min_area <= 0.0:
        return float(th.min())
    o = np.argsort(th)
    k = int(np.searchsorted(np.cumsum(ar[o]), min_area))
    return float(th[o][min(k, len(o) - 1)])


def gap(a, b, search_mm: float = 5.0) -> float:
    """Smallest distance between two solids [mm], up to ``search_mm`` (manifold3d ``min_gap``)."""
    return float(a.min_gap(b, float(search_mm)))
