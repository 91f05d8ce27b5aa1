"""The per-part figures of a kit's report, and the same measured in another process from mesh arrays.

:func:`check_part` measures one part of a :class:`~exodesign.fabrication.kit.Kit` in its print pose
(volume, print time, thinnest wall, overhang, flat faces, bounding box; millimetres). A built kit's
solids (manifold3d) do not pickle, and a process that has run a manifold3d boolean must not fork
(TBB's worker threads), so a helper process that measures some parts for
:func:`~exodesign.fabrication.kit.check_kit` gets them as arrays: :func:`posed_arrays` gives each part's
print-pose mesh (the exact float64 vertices and the triangles), :func:`check_posed_arrays` rebuilds
the solids there and measures them. :func:`check_part` measures the same rebuilt mesh, so that a
figure is the same float wherever it was computed (``exodesign fit``'s test compares a parallel and
a serial kit byte for byte).
"""

from __future__ import annotations

import numpy as np

from .printability import flat_faces, mesh_ok, overhang, print_pose, to_trimesh, wall_thickness

__all__ = ["pose_part", "check_part", "part_figures", "posed_arrays", "check_posed_arrays"]

_WEDGE_MM2 = 1.0  # surface below which a thin spot is a wedge's edge, not a wall [mm^2]


def pose_part(kit, name: str):
    """Part ``name`` in its print pose: its ``kit.down`` face on z = 0, centred; an element half also turned about z
    so that its footprint's smallest rectangle lies along x (:func:`~.printability.print_pose`) [mm].

    Returns
    -------
    (manifold3d.Manifold, (3, 4) float affine matrix applied)
    """
    solid, role = kit.parts[name]
    return print_pose(solid, kit.down[name], align=isinstance(role, tuple) and role[0] == "element")


def part_figures(print_profile, posed) -> dict:
    """The report's figures of one part in its print pose [mm].

    Parameters
    ----------
    print_profile : PrintProfile
    posed : manifold3d.Manifold, the part in its print pose (on z = 0) [mm]

    Returns
    -------
    dict(volume_mm3, print_time_min, min_wall_mm, overhang_mm2, overhang_fraction, bridge_mm2, watertight, on_bed,
    down_face_mm2, largest_face_mm2, bbox_mm) as in :attr:`~exodesign.fabrication.kit.KitReport.parts`
    """
    pp = print_profile
    tm = to_trimesh(posed)
    ov = overhang(posed, pp)
    faces = flat_faces(tm)
    bottom = [a for n, a in faces if n[2] < -1 + 1e-6]
    lo, hi = tm.bounds
    return dict(volume_mm3=float(tm.volume), print_time_min=pp.print_time_s(tm.volume) / 60.0,
                min_wall_mm=float(wall_thickness(posed, min_area=_WEDGE_MM2)), overhang_mm2=ov.area_mm2,
                overhang_fraction=ov.fraction, bridge_mm2=ov.bridge_mm2, watertight=mesh_ok(tm),
                on_bed=bool(abs(lo[2]) < 1e-6), down_face_mm2=float(bottom[0]) if bottom else 0.0,
                largest_face_mm2=float(faces[0][1]) if faces else 0.0,
                bbox_mm=[lo.tolist(), hi.tolist()])


def check_part(kit, name: str, posed=None) -> dict:
    """The per-part figures of the report for part ``name`` of a kit, measured in its print pose [mm].

    The part is measured on its print-pose mesh rebuilt from :func:`posed_arrays` (what another process gets), so
    the figures are the same floats wherever they are computed (manifold3d orders a rebuilt mesh's triangles its own
    way, which moves sums such as the volume in their last digit).

    Parameters
    ----------
    kit : Kit
    name : str, a key of ``kit.parts``
    posed : manifold3d.Manifold or None, the part in its print pose, if already made

    Returns
    -------
    dict, see :func:`part_figures`
    """
    if posed is None:
        posed, _ = pose_part(kit, name)
    return check_posed_arrays(kit.print_profile, {name: _arrays(posed)})[name]


def _arrays(posed):
    """A solid's mesh as (vertices (V, 3) float64 [mm], triangles (T, 3) uint64): manifold3d's exact ``to_mesh64``."""
    m = posed.to_mesh64()
    return np.asarray(m.vert_properties)[:, :3].copy(), np.asarray(m.tri_verts).copy()


def posed_arrays(kit, names) -> dict:
    """The print-pose meshes of parts ``names`` of a built kit, as arrays that pickle [mm].

    Parameters
    ----------
    kit : Kit, built (:func:`~exodesign.fabrication.kit.build_kit`)
    names : iterable of str, keys of ``kit.parts``

    Returns
    -------
    dict name -> (vertices (V, 3) float64 [mm], triangles (T, 3) uint64), manifold3d's exact ``to_mesh64``
    """
    return {name: _arrays(pose_part(kit, name)[0]) for name in names}


def check_posed_arrays(print_profile, arrays) -> dict:
    """:func:`part_figures` of parts given by :func:`posed_arrays` (e.g. in another process): name -> dict.

    Parameters
    ----------
    print_profile : PrintProfile
    arrays : dict name -> (vertices (V, 3) float [mm], triangles (T, 3) int), as :func:`posed_arrays` gives

    Raises
    ------
    ValueError
        If a mesh does not make a valid manifold (its status named).
    """
    import manifold3d as m3

    out = {}
    for name, (v, f) in arrays.items():
        try:
            solid = m3.Manifold(m3.Mesh64(vert_properties=np.ascontiguousarray(v, dtype=np.float64),
                                          tri_verts=np.ascontiguousarray(f, dtype=np.uint64)))
            status = solid.status()
        except Exception as exc:  # noqa: BLE001 - manifold3d raises its own error class (or did not, in older releases)
            status = f"{type(exc).__name__}: {exc}"
        if status != m3.Error.NoError:
            raise ValueError(f"part {name}: its mesh arrays do not make a manifold ({status})")
        out[name] = part_figures(print_profile, solid)
    return out
