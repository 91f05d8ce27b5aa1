# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 · Fabrication: printable chain elements and the locked assembly
#
# Section II-A: "the designed continuous guiding route is represented by a modular designed
# semi-rigid chain … five basic elements … The routing groove of each element represents a segment
# of the guiding route". `exodesign.mesh.export_chain` splits the eq. 1 route from A to C into five
# elements of equal arc length, builds them with manifold3d (extrusions and booleans, pin hinges,
# contact faces that lock exactly where the groove segments line up into the profile) and writes STL
# files in millimetres plus the locked assembly. Everything here goes to a temporary directory, never
# into the repository.

# %%
# %matplotlib inline
from pathlib import Path
import math, time
import numpy as np
import matplotlib.pyplot as plt

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 100, "axes.grid": True, "grid.alpha": 0.3})
deg, rad = np.degrees, np.radians
import tempfile
import trimesh, shapely
from IPython.display import Image, display
from exodesign.design import load_design
from exodesign.mesh import export_chain, ASSEMBLY_NAME
from exodesign.plots import chain_preview

design = load_design(REFERENCE_DESIGN)
prof = design.profile
tmp = tempfile.TemporaryDirectory(prefix="exodesign_cad_")
t0 = time.perf_counter()
report = export_chain(prof, tmp.name, preview=chain_preview)   # the preview renderer comes from exodesign.plots
print(f"export_chain: {time.perf_counter() - t0:.1f} s (build and mesh {report.seconds:.1f} s) into a temporary directory")
print("files:", ", ".join(p.name for p in report.files.values()))

# %% [markdown]
# ## Preview
#
# Left: the five elements, each in its own chord frame with the groove opening upwards (filled: the
# section at the groove mid-plane, dashed: an outer knuckle). Right: the locked assembly sectioned at
# z = 0 in the profile frame, with eq. 1 drawn over it.

# %%
display(Image(filename=str(report.files["preview"])))

# %% [markdown]
# ## Export report
#
# Volumes, watertightness (closed, consistently wound, positive volume), the thinnest wall measured
# on each element against the printable minimum, and the locking angles: the turning angle between
# neighbouring segments' chords, i.e. how far each joint rotates between a straight chain and the
# locked profile.

# %%
print(report.summary())
print(f"all meshes watertight: {all(report.watertight.values())}")
print(f"sum of locking angles: {sum(report.locking_angles_deg):.2f} deg; "
      f"free fold from the locked pose: {report.free_fold_deg:.0f} deg")
for name, (lo, hi) in report.bbox_mm.items():
    print(f"{name:24s} bbox {hi[0]-lo[0]:6.1f} x {hi[1]-lo[1]:6.1f} x {hi[2]-lo[2]:5.1f} mm")

# %% [markdown]
# ## The groove bottom against eq. 1
#
# The locked assembly sits in the profile frame of eq. 1 (mm, groove mid-plane at z = 0). Slicing it
# at z = 0 with trimesh gives its cross-section; the eq. 1 curve must lie on the section's boundary
# (the groove bottom) to within 0.2 mm, and no material may lie on the tendon side. Near x_b the
# groove closes Table I's 0.52 mm step with a short riser, the only place the bottom is not on eq. 1.

# %%
# export_chain's preview switches matplotlib to the Agg backend; switch the notebook back to inline
# %matplotlib inline
asm = trimesh.load(report.files[ASSEMBLY_NAME], force="mesh")
sec = asm.section(plane_origin=[0, 0, 0], plane_normal=[0, 0, 1])
planar, _ = sec.to_2D(to_2D=np.eye(4))
loops = [p for p in planar.polygons_closed if p is not None and p.area > 0]
area = loops[0]
for p in loops[1:]:
    area = area.symmetric_difference(p)
x = np.linspace(prof.x_c, 0.0, 3000)
pts = np.column_stack([x, prof.y(x)]) * 1e3
d = shapely.distance(area.boundary, shapely.points(pts))
print(f"section area at z = 0: {area.area:.0f} mm^2, {len(loops)} loop(s)")
print(f"max deviation of eq. 1 from the section boundary: {d.max():.3f} mm (mean {d.mean():.3f} mm) over {len(x)} points")
inside = shapely.contains_xy(area, pts[:, 0], pts[:, 1] + 0.3)
print(f"eq. 1 points with material 0.3 mm above them (tendon side): {int(inside.sum())}")
fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [2, 1]})
for ax in (a0, a1):
    for g in getattr(area, "geoms", [area]):
        for ring in [g.exterior, *g.interiors]:
            xy = np.asarray(ring.coords); ax.fill(xy[:, 0], xy[:, 1], color="0.85"); ax.plot(xy[:, 0], xy[:, 1], color="0.3", lw=0.6)
    ax.plot(pts[:, 0], pts[:, 1], "r-", lw=1, label="eq. 1 (Table I)")
    ax.set_aspect("equal"); ax.set_xlabel("x [mm]")
a0.set_ylabel("y [mm]"); a0.legend(); a0.set_title("locked assembly, section z = 0 (profile frame)")
a1.set_xlim(prof.x_b*1e3 - 8, prof.x_b*1e3 + 8); a1.set_ylim(prof.B[1]*1e3 - 8, prof.B[1]*1e3 + 6)
a1.set_title("zoom at B: the riser closing the step")
plt.tight_layout()

# %%
tmp.cleanup()  # nothing is left behind
