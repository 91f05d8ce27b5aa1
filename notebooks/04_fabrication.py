# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 From a design to a kit one can print, assemble and strap on
#
# `exodesign.fabrication.export_kit` turns a design record into a printable kit: the chain
# elements (each groove bottom a segment of eq. 1), the hinge pins, a calf mount shaped to the
# shin of the tissue model, a thigh mount holding the Bowden ferrule at D, the end cap at C, a
# `plate.3mf` for a 220 x 220 mm bed, `bom.csv` and a report of every check measured on the
# meshes. Here we export the paper's design and check the report's numbers against independent
# computations. Units: millimetres in the files and the report, SI in the library's inputs.

# %%
import math
import tempfile
from pathlib import Path

import numpy as np
import shapely
import trimesh

from exodesign.design import load_design
from exodesign.fabrication import ChainGeometry, build_kit, check_kit, export_kit, kit_file_names
from exodesign.plots import KIT_FIGURES

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

design = load_design(REFERENCE_DESIGN)
prof = design.profile
out = Path(tempfile.mkdtemp()) / design.name
report = export_kit(design, out, figures=KIT_FIGURES)
print(report.summary())

# %% [markdown]
# ## The files
# The file names are fixed (`element_<k>`, `pin_<k>`, `calf_mount`, `thigh_mount`, `end_cap`,
# `chain_assembly_locked`, `plate.3mf`, `bom.csv`, `report.json` / `.txt`, three PNGs), so scripts and
# slicer projects can rely on them. Two pins per joint: 2 (N - 1) = 8 for five elements.

# %%
written = sorted(p.name for p in out.iterdir())
assert written == sorted(kit_file_names(5))
n_pins = sum(name.startswith("pin_") for name in written)
print(f"{len(written)} files, {n_pins} pins (2 (N - 1) = {2 * (5 - 1)})")
assert n_pins == 2 * (5 - 1)

# %% [markdown]
# ## Every part reloads watertight, on the bed; the plate holds them all
# Independent of the library: trimesh re-reads the STLs and the 3MF.

# %%
scene = trimesh.load(str(out / "plate.3mf"))
for name in sorted(scene.geometry):
    m = trimesh.load(str(out / f"{name}.stl"), force="mesh")
    assert m.is_watertight and abs(m.bounds[0][2]) < 1e-4
    assert abs(scene.geometry[name].volume - m.volume) < 1e-4 * m.volume
print(f"plate.3mf: {len(scene.geometry)} parts, every one watertight and on z = 0;",
      "fits the bed" if report.plate["fits"] else "does not fit the bed")

# %% [markdown]
# ## The groove bottom against eq. 1
#
# The locked assembly sits in the profile frame of eq. 1 (mm, groove mid-plane at z = 0). Slicing it
# at z = 0 with trimesh gives its cross-section; the eq. 1 curve must lie on the section's boundary
# (the groove bottom) to within 0.02 mm on average and 0.3 mm (the print clearance, at the joints) at
# most, and no material may lie on the tendon side. Near x_b the
# groove closes Table I's 0.52 mm step with a short riser, the only place the bottom is not on eq. 1.

# %%
asm = trimesh.load(str(out / "chain_assembly_locked.stl"), force="mesh")
lo_, hi_ = asm.bounds
print(f"chain_assembly_locked bbox {hi_[0] - lo_[0]:6.1f} x {hi_[1] - lo_[1]:6.1f} x {hi_[2] - lo_[2]:5.1f} mm")
sec = asm.section(plane_origin=[0, 0, 0], plane_normal=[0, 0, 1])
planar, _ = sec.to_2D(to_2D=np.eye(4))
loops = [p for p in planar.polygons_closed if p is not None and p.area > 0]
area = loops[0]
for p in loops[1:]:
    area = area.symmetric_difference(p)
x = np.linspace(prof.x_c, 0.0, 3000)
pts = np.column_stack([x, prof.y(x)]) * 1e3
d = shapely.distance(area.boundary, shapely.points(pts))
print(f"max deviation of eq. 1 from the section boundary: {d.max():.3f} mm (mean {d.mean():.3f} mm) over {len(x)} points")
inside = shapely.contains_xy(area, pts[:, 0], pts[:, 1] + 0.3)
print(f"eq. 1 points with material 0.3 mm above them (tendon side): {int(inside.sum())}")

# %% [markdown]
# ## The lock accuracy, by brute force
# Printed faces that lock directly (a kit built with `lock_shim_m = 0`): a print error of +0.1 mm on
# both lock faces of a joint (the element behind grown by 0.2 mm in its groove-plane section) forces the
# joint to open until the element ahead is clear of it. Bisection on the shapely sections gives that
# angle; the report's figure comes from the lever of the lock band.

# %%
kit = build_kit(design, geometry=ChainGeometry(n_elements=design.n_elements, lock_shim_m=0.0))
report_direct = check_kit(kit, sweep=False)[0]
j = 1
q = kit.chain.pins[j]


def section(solid):
    poly = shapely.Polygon()
    for p in solid.slice(0.0).to_polygons():
        poly = poly.symmetric_difference(shapely.Polygon(p))
    return poly


fat = section(kit.chain.elements[j]).buffer(0.2, join_style=2)
ahead = section(kit.chain.elements[j + 1])
lo, hi = -10.0, 0.0
for _ in range(40):
    mid = 0.5 * (lo + hi)
    clear = fat.intersection(shapely.affinity.rotate(ahead, mid, origin=tuple(q))).area < 1e-9
    lo, hi = (mid, hi) if clear else (lo, mid)
print(f"joint {j + 1}: brute force {-lo:.3f} deg, report {report_direct.lock['per_joint_deg'][j]:.3f} deg; "
      f"chain total {report_direct.lock['worst_deg']:.2f} deg worst case (target 1 deg)")
assert abs(-lo - report_direct.lock["per_joint_deg"][j]) < 0.05 * report_direct.lock["per_joint_deg"][j]

# %% [markdown]
# The figure is far from the 1 deg target: a lock face inside a 14 mm block cannot sit more than
# ~8 mm from its pin, and +-0.1 mm on two faces over four joints needs a lever of ~46 mm. The way out
# is a shim seat per joint, which the exported kit has by default (`ChainGeometry.lock_shim_m` = 0.25 mm):
# the lock band face of the element ahead is printed 0.25 mm back and a shim of sheet stock, chosen per
# joint, fills the printed gap
# (0.05-0.45 mm). What is left is half a 0.05 mm stock step plus its 0.005 mm tolerance over the lever:
# (0.025 + 0.005) / lever per joint, summed here by hand from the report's levers.

# %%
levers = report.lock["lever_mm"]
by_hand = sum(math.degrees((0.025 + 0.005) / r) for r in levers)
print(f"with shim seats: {by_hand:.2f} deg worst case over {len(levers)} joints by hand, report "
      f"{report.lock['shim']['worst_deg']:.2f} deg (target 1 deg)")
assert abs(by_hand - report.lock["shim"]["worst_deg"]) < 1e-9 and by_hand <= 1.0

# %% [markdown]
# ## The preview and the exploded view

# %%
try:
    from IPython.display import Image, display

    display(Image(data=(out / "preview.png").read_bytes()))
    display(Image(data=(out / "exploded.png").read_bytes()))
except ImportError:
    print(f"figures in {out}")
