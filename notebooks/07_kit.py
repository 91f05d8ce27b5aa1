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
# # 07 From a design to a kit one can print, assemble and strap on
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
from exodesign.fabrication import build_kit, export_kit, kit_file_names
from exodesign.plots import KIT_FIGURES

ROOT = Path(__file__).resolve().parent.parent if "__file__" in globals() else Path.cwd().parent
design = load_design(ROOT / "designs" / "exo-muscle-paper.json")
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
# ## The lock accuracy, by brute force
# A print error of +0.1 mm on both lock faces of a joint (the element behind grown by 0.2 mm in its
# groove-plane section) forces the joint to open until the element ahead is clear of it. Bisection on
# the shapely sections gives that angle; the report's figure comes from the lever of the lock band.

# %%
kit = build_kit(design)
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
print(f"joint {j + 1}: brute force {-lo:.3f} deg, report {report.lock['per_joint_deg'][j]:.3f} deg; "
      f"chain total {report.lock['worst_deg']:.2f} deg worst case (target 1 deg)")
assert abs(-lo - report.lock["per_joint_deg"][j]) < 0.05 * report.lock["per_joint_deg"][j]

# %% [markdown]
# The figure is far from the 1 deg target: a lock face inside a 14 mm block cannot sit more than
# ~8 mm from its pin, and +-0.1 mm on two faces over four joints needs a lever of ~46 mm. Shims or an
# adjustable stop per joint are the way out (an open point of issue 11).

# %% [markdown]
# ## The preview and the exploded view

# %%
try:
    from IPython.display import Image, display

    display(Image(data=(out / "preview.png").read_bytes()))
    display(Image(data=(out / "exploded.png").read_bytes()))
except ImportError:
    print(f"figures in {out}")
