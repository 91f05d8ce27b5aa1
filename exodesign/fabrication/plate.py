"""One kit's parts laid out on a print bed and written as a 3MF project (millimetres)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PlateLayout", "layout_plate", "plate_3mf"]

_GAP_MM = 5.0  # space between parts and from the bed edge [mm]


@dataclass(frozen=True)
class PlateLayout:
    """Where each part lies on the bed.

    Attributes
    ----------
    bed_mm : (2,) float, bed size x, y [mm]
    offsets : dict, name -> (2,) translation applied to the part (already centred on x = y = 0) [mm]
    placed : tuple of str, parts on the bed
    unplaced : tuple of str, parts that did not fit (set beside the bed, +x)
    """

    bed_mm: tuple
    offsets: dict
    placed: tuple
    unplaced: tuple

    @property
    def fits(self) -> bool:
        return not self.unplaced


def layout_plate(footprints: dict, bed_mm=(220.0, 220.0)) -> PlateLayout:
    """Shelf packing of rectangular footprints on the bed, tallest rows first.

    Parameters
    ----------
    footprints : dict, name -> (width_x, depth_y) of the part in its print pose [mm]
    bed_mm : (2,) float, bed size [mm]

    Returns
    -------
    PlateLayout
    """
    bx, by = float(bed_mm[0]), float(bed_mm[1])
    order = sorted(footprints, key=lambda n: (-footprints[n][1], -footprints[n][0], n))
    offsets, placed, unplaced = {}, [], []
    x, y, row = _GAP_MM, _GAP_MM, 0.0
    for name in order:
        w, d = footprints[name]
        if x + w + _GAP_MM > bx and x > _GAP_MM:  # next row
            x, y, row = _GAP_MM, y + row + _GAP_MM, 0.0
        if x + w + _GAP_MM > bx or y + d + _GAP_MM > by:
            unplaced.append(name)
            continue
        offsets[name] = np.array([x + 0.5 * w, y + 0.5 * d])
        placed.append(name)
        x += w + _GAP_MM
        row = max(row, d)
    xo = bx + 2 * _GAP_MM
    for name in unplaced:  # beside the bed, so the project still holds every part
        w, d = footprints[name]
        offsets[name] = np.array([xo + 0.5 * w, 0.5 * d])
        xo += w + _GAP_MM
    return PlateLayout((bx, by), offsets, tuple(placed), tuple(unplaced))


def plate_3mf(meshes: dict, layout: PlateLayout) -> bytes:
    """A 3MF project (unit millimetre) with every mesh moved to its place on the bed.

    Parameters
    ----------
    meshes : dict, name -> trimesh.Trimesh in its print pose, centred on x = y = 0 [mm]
    layout : PlateLayout

    Returns
    -------
    bytes, the 3MF file
    """
    import trimesh

    scene = trimesh.Scene()
    for name, tm in meshes.items():
        m = tm.copy()
        off = layout.offsets[name]
        m.apply_translation([float(off[0]), float(off[1]), 0.0])
        scene.add_geometry(m, node_name=name, geom_name=name)
    return scene.export(file_type="3mf")
