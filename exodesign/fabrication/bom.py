"""Bill of materials of a kit, sizes derived from the design (mm in the table)."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

__all__ = ["BomItem", "bill_of_materials", "bom_csv", "BOLT_LENGTHS_MM", "DOWEL_LENGTHS_MM"]

#: Stock lengths of ISO 4762 M3 socket-head bolts [mm].
BOLT_LENGTHS_MM = (10, 12, 16, 20, 25, 30, 35, 40)
#: Stock lengths of ISO 2338 2 mm dowel pins [mm].
DOWEL_LENGTHS_MM = (4, 5, 6, 8, 10, 12)
_NUT_MM = 2.4  # M3 nylock nut height (ISO 10511) [mm]
_STRAP_OVERLAP_MM = 100.0  # hook-and-loop overlap of a strap around a limb [mm]


@dataclass(frozen=True)
class BomItem:
    """One line of the bill of materials (sizes in mm)."""

    item: str
    quantity: int
    size: str
    standard: str
    derived_from: str


def _stock(length, stock):
    """Shortest stock length >= ``length`` (the longest if none is)."""
    return next((s for s in stock if s >= length - 1e-9), stock[-1])


def bill_of_materials(*, n_elements, pin_diameter_mm, pin_length_mm, clamp_width_mm, tendon_diameter_mm,
                      tendon_length_mm, housing_diameter_mm, ferrule_diameter_mm, ferrule_length_mm,
                      belt, strap_width_mm, calf_circumference_mm, thigh_circumference_mm, pad_mm,
                      shim_range_mm=None, lock_band_mm=None, block_width_mm=None, element_width_mm) -> list:
    """The kit's purchased parts and printed parts.

    Parameters
    ----------
    n_elements : int
    pin_diameter_mm, pin_length_mm : float, one hinge pin [mm]
    clamp_width_mm : float, outer width over the cheeks of the calf mount and the end cap [mm]
    tendon_diameter_mm, tendon_length_mm : float, Bowden inner cable; length from D over the chain to A at
        full extension (the longest path), plus the run to the belt [mm]
    housing_diameter_mm, ferrule_diameter_mm, ferrule_length_mm : float [mm]
    belt : dict, ``{name, width_mm, thickness_mm, l0_mm, max_elongation}``
    strap_width_mm : float
    calf_circumference_mm, thigh_circumference_mm : float, of the subject (tissue model) [mm]
    pad_mm : float, foam thickness [mm]
    shim_range_mm : (2,) float or None, thickness range of the lock shims when the chain has shim seats [mm]
    lock_band_mm, block_width_mm : float, the shim's size (lock band height x element width) [mm]
    element_width_mm : float, the chain's width over its side faces: the bolts joining the halves of each interior
        element pass through it [mm]

    Returns
    -------
    list of BomItem
    """
    bolt = _stock(clamp_width_mm + _NUT_MM + 1.0, BOLT_LENGTHS_MM)
    dowel = max((s for s in DOWEL_LENGTHS_MM if s <= pin_length_mm + 1e-9), default=DOWEL_LENGTHS_MM[0])
    n_pins = 2 * (n_elements - 1)
    n_clamp = 2 * max(n_elements - 2, 0)  # two per interior element (chain.ChainSolids.clamp_holes)
    clamp_bolt = _stock(element_width_mm + _NUT_MM + 1.0, BOLT_LENGTHS_MM)
    shims = [] if shim_range_mm is None else [
        BomItem("shim stock for the lock seats (one shim per joint, cut to size, glued into the seat of the element ahead)",
                n_elements - 1, f"{lock_band_mm:.1f} x {block_width_mm:.1f}, {shim_range_mm[0]:.2f}-"
                f"{shim_range_mm[1]:.2f} thick in 0.05 steps", "brass or steel shim sheet, +-0.005",
                "lock_shim_m +- 2 x print error; pick per joint to fill the printed gap")]
    return shims + [
        BomItem("chain element half (printed; the two halves of an element are bolted together)", 2 * n_elements,
                "element_1_zpos, element_1_zneg .. element_%d_zneg" % n_elements, "FDM, PETG/ABS",
                "design profile, n_elements"),
        BomItem("hinge pin (printed, or the steel dowel below)", n_pins,
                f"d {pin_diameter_mm:.1f} x {pin_length_mm:.1f}", "FDM", "chain geometry"),
        BomItem("steel dowel pin (alternative to the printed pins)", n_pins, f"d {pin_diameter_mm:.0f} x {dowel}",
                "ISO 2338 m6", "pin length rounded down to stock"),
        BomItem("socket-head bolt (calf mount 2, end cap 2)", 4, f"M3 x {bolt}", "ISO 4762",
                f"clamp width {clamp_width_mm:.1f} mm + nut"),
        BomItem("nylock nut", 4, "M3", "ISO 10511", "one per bolt"),
        BomItem("socket-head bolt joining the halves of an element (2 per element, elements 2 .. N-1)", n_clamp,
                f"M3 x {clamp_bolt}", "ISO 4762", f"element width {element_width_mm:.1f} mm + nut"),
        BomItem("nylock nut (element bolts)", n_clamp, "M3", "ISO 10511", "one per element bolt"),
        BomItem("Bowden inner cable (tendon)", 1,
                f"d {tendon_diameter_mm:.1f} x {math.ceil(tendon_length_mm / 10.0) * 10:.0f}",
                "stainless 7x7",
                "exposed run: longest path D-chain-A + belt connector + 100 mm to crimp; add the housing length"),
        BomItem("Bowden housing", 1, f"OD {housing_diameter_mm:.1f}, to the actuator", "lined, compressionless",
                "length: from the thigh mount to the actuator (measure on the person)"),
        BomItem("housing end ferrule", 2, f"ID {housing_diameter_mm:.1f}, OD {ferrule_diameter_mm:.1f} x "
                f"{ferrule_length_mm:.0f}", "", "thigh mount seat and actuator end"),
        BomItem(f"elastic belt ({belt['name']})", 1,
                f"{belt['width_mm']:.1f} x {belt['thickness_mm']:.2f} x {belt['l0_mm']:.0f} free length "
                f"(+ 2 x 30 loops)", "", f"design elastic element, max elongation {belt['max_elongation']:.0%}"),
        BomItem("webbing strap with hook-and-loop (calf, 2)", 2,
                f"{strap_width_mm:.0f} wide x {calf_circumference_mm + _STRAP_OVERLAP_MM:.0f}", "",
                "calf circumference of the subject + overlap"),
        BomItem("webbing strap with hook-and-loop (thigh)", 1,
                f"{strap_width_mm:.0f} wide x {thigh_circumference_mm + _STRAP_OVERLAP_MM:.0f}", "",
                "thigh circumference at D + overlap; strap routing to the waist belt as in the paper"),
        BomItem("closed-cell foam pad (calf and thigh saddles)", 2, f"{pad_mm:.0f} thick", "EVA, adhesive back",
                "mount pad"),
    ]


def bom_csv(items) -> str:
    """The bill of materials as CSV text (header: item, quantity, size_mm, standard, derived_from)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["item", "quantity", "size_mm", "standard", "derived_from"])
    for it in items:
        w.writerow([it.item, it.quantity, it.size, it.standard, it.derived_from])
    return buf.getvalue()
