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
# # 01 · Geometry of the semi-rigid chain
#
# What this notebook shows, in the order of section II-A of the paper:
#
# 1. the guiding profile of **eq. 1** with the constants of **Table I**, the points A, B, C and the
#    0.52 mm step at B that the rounded constants leave;
# 2. the **taut-string routing**: where the tendon from the Bowden termination D touches the chain
#    (the tangent point E, eq. 4) at several knee angles, drawn in the knee frame;
# 3. the **contact state** over 0–145° (not wrapping yet, on the ellipse, on the step at B, on the
#    circle, fully developed at C), colouring the moment-arm curve;
# 4. a **virtual-work check**: the moment arm is the derivative of the tendon length, dL/dθ;
# 5. the **reference design**: the attachment c1..c4 calibrated to the paper's eq. 6, and its error;
# 6. the **scalar fast path** used by a 1 kHz controller.
#
# Units: SI inside (m, rad); plot axes in mm and degrees.

# %%
# %matplotlib inline
from pathlib import Path
import math, time
import numpy as np
import matplotlib.pyplot as plt

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 100, "axes.grid": True, "grid.alpha": 0.3})
deg, rad = np.degrees, np.radians
import exodesign as ex
from exodesign.design import load_design
from exodesign.calibration import paper_eq6

design = load_design(REFERENCE_DESIGN)
prof, att = design.profile, design.attachment
print(prof.summary())

# %% [markdown]
# ## Eq. 1 and Table I
#
# The groove bottom is an ellipse from A (x = 0) to B (x = x_b = −34 mm) and a circle from B to the
# chain end C (x = −171 mm), in the profile frame of Fig. 2. Table I is rounded to three digits,
# so the two pieces do **not** meet at B: the circle starts about half a millimetre above the ellipse
# and with a slightly different slope. The routing has to cope with that (the tendon rests on the
# circle's end and bridges across, see below), and the printed parts close it with a short riser.

# %%
for name, p in (("A", prof.A), ("B", prof.B), ("C", prof.C)):
    print(f"{name} = ({p[0]*1e3:+7.2f}, {p[1]*1e3:+7.2f}) mm")
print("paper: A(0, 15), B(-34, 128), C(-171, 139) mm")
print(f"C0 step at B: {prof.c0_gap*1e3:.3f} mm (circle above ellipse)")
s_ell = float(prof.slope(prof.x_b))   # eq. 1 assigns x_b to the ellipse
print(f"slope at B: ellipse {s_ell:+.4f}, circle {s_ell + prof.slope_jump:+.4f}")
print(f"chain length A..C: {prof.length*1e3:.1f} mm")

fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
xe = np.linspace(prof.x_b, 0, 300); xc = np.linspace(prof.x_c, prof.x_b, 300)
for ax in (a0, a1):
    ax.plot(xe*1e3, prof.ellipse_y(xe)*1e3, label="ellipse (A..B)")
    ax.plot(xc*1e3, prof.circle_y(xc)*1e3, label="circle (B..C)")
    for name, p, c in (("A", prof.A, "gold"), ("B", prof.B, "r"), ("C", prof.C, "b")):
        ax.plot(p[0]*1e3, p[1]*1e3, "o", color=c, ms=7)
        ax.annotate(name, p*1e3, xytext=(6, -12), textcoords="offset points")
a0.set_aspect("equal"); a0.set_xlabel("x [mm]"); a0.set_ylabel("f(x) [mm]"); a0.legend()
a0.set_title("eq. 1 with Table I (profile frame)")
a1.set_xlim(prof.x_b*1e3 - 3, prof.x_b*1e3 + 3); a1.set_ylim(prof.B[1]*1e3 - 3, prof.B[1]*1e3 + 3)
a1.plot(*(prof.B_circle*1e3), "rs", ms=5); a1.set_aspect("equal"); a1.set_xlabel("x [mm]")
a1.set_title(f"zoom at B: step {prof.c0_gap*1e3:.2f} mm")
plt.tight_layout()

# %% [markdown]
# ## The taut-string routing in the knee frame
#
# The knee frame sits on the calf with the origin O at the knee centre, y up the calf, x anterior.
# The chain is placed by eq. 2 (A at (c2, f(0) − c1)), and D, the Bowden termination on the thigh,
# turns with the knee by eq. 3: D(θ) = Rot(θ)·(c4, c3). The tendon runs straight from D to the
# contact E and then along the chain to A. E is found in closed form (tangent from a point to an
# ellipse or a circle), no root search. As the knee flexes, D swings round and E moves from A
# towards C: more of the chain locks into the profile, which is what Fig. 2 of the paper sketches.

# %%
angles = np.array([0, 30, 60, 90, 120, 145], dtype=float)
r = ex.route(prof, att, rad(angles))
chain = prof.points(400) + att.offset            # eq. 2: profile frame -> knee frame
fig, ax = plt.subplots(figsize=(6.5, 8))
ax.plot(chain[:, 0]*1e3, chain[:, 1]*1e3, "k-", lw=3, label="chain profile (eq. 2)")
arc = att.D(rad(np.linspace(0, 145, 100)))
ax.plot(arc[:, 0]*1e3, arc[:, 1]*1e3, ":", color="0.5", label="path of D (eq. 3)")
for i, (a, D, E, st) in enumerate(zip(angles, r.D, r.E, r.state_names)):
    c = f"C{i}"
    ax.plot([D[0]*1e3, E[0]*1e3], [D[1]*1e3, E[1]*1e3], "-", color=c, lw=1.2)
    ax.plot(*(E*1e3), "o", color=c, ms=7, label=f"{a:.0f}\N{DEGREE SIGN}: E on {st}")
    ax.plot(*(D*1e3), "s", color=c, ms=5)
ax.plot(0, 0, "k+", ms=14, mew=2); ax.annotate("O (knee centre)", (0, 0), xytext=(5, -15), textcoords="offset points")
ax.set_aspect("equal"); ax.set_xlabel("x anterior [mm]"); ax.set_ylabel("y along the calf [mm]")
ax.set_xlim(-480, 200); ax.set_ylim(-420, 480); ax.legend(fontsize="small", loc="lower right")
ax.set_title("tendon D-E and tangent point E (knee frame)")
for a, E, la in zip(angles, r.E, r.moment_arm):
    print(f"KFA {a:5.0f} deg: E = ({E[0]*1e3:+7.1f}, {E[1]*1e3:+7.1f}) mm, moment arm {la*1e3:6.2f} mm")

# %% [markdown]
# ## The device on the leg (the paper's Fig. 2)
#
# The same routing drawn with the chain as it really sits, on the knee tissue of the paper's
# subject (1.89 m man, tissue model of notebook 03) at 0, 60 and 100° (the two angles of Fig. 2) and
# at full flexion: the elements from A to E lie against their contact faces and form the profile
# (locked, thick); the elements beyond E hang loose on the tendon between E and D (dashed). As the
# knee flexes, E travels from A towards C and more of the chain locks. D is the Bowden termination on
# the thigh cuff.

# %%
from exodesign.plots import plot_device_poses, device_pose
from exodesign.tissue import knee_tissue

leg = knee_tissue(1.89, "M")
fig2_angles = (0, 60, 100, 145)
fig, axs = plt.subplots(1, 4, figsize=(16, 7.4))
# one scale for the four poses; each title names where E lies, the shared legend what the marks are
handles, labels = plot_device_poses(leg, prof, att, rad(np.array(fig2_angles)), axs, n_elements=design.n_elements)
fig.legend(handles, labels, loc="lower center", ncol=5, fontsize="small")
fig.suptitle("Fig. 2: the chain locked from A to E, loose beyond E (reference design, 1.89 m leg)")
plt.tight_layout(rect=(0, 0.1, 1, 0.95))
from exodesign.routing import taut_hull
hull_len = taut_hull(prof).length
for a in fig2_angles:
    pz = device_pose(prof, att, rad(a), n_elements=design.n_elements)
    print(f"KFA {a:3d} deg: E on {pz['state']:7s}, chain locked A..E {pz['s_E']*1e3:6.1f} mm of {hull_len*1e3:.1f} mm, "
          f"D at ({pz['D'][0]*1e3:+6.1f}, {pz['D'][1]*1e3:+6.1f}) mm")

# %% [markdown]
# ## Contact states over 0–145°
#
# At small flexion the tendon leaves D and meets the chain right at A (no wrapping, state "A"), then
# it rolls onto the ellipse, rests for a band of angles on the circle's end at B (the step of Table
# I: the string bridges straight from the ellipse to the circle there), rolls on along the circle
# and finally, when the chain is fully developed, leaves at C. The moment arm is continuous through
# every change of state; colouring it by state shows where each regime applies.

# %%
th_deg = np.arange(0.0, 145.0 + 1e-9, 0.05)
rr = ex.route(prof, att, rad(th_deg))
fig, ax = plt.subplots(figsize=(8, 4))
for k, name in enumerate(ex.CONTACT_STATES):
    m = rr.state == k
    if m.any():
        ax.plot(th_deg[m], rr.moment_arm[m]*1e3, ".", ms=2, color=f"C{k}", label=f"E at/on {name}")
        ax.axvspan(th_deg[m].min(), th_deg[m].max(), color=f"C{k}", alpha=0.08)
        print(f"state {name:8s}: {th_deg[m].min():6.2f} .. {th_deg[m].max():6.2f} deg")
ax.plot(th_deg, paper_eq6(th_deg)*1e3, "k:", lw=1, label="paper eq. 6")
ax.set_xlabel("knee flexion [deg]"); ax.set_ylabel("moment arm [mm]"); ax.legend(markerscale=6)
ax.set_title("moment arm coloured by contact state")
jump = np.max(np.abs(np.diff(ex.moment_arm(prof, att, rad(np.arange(0, 145.0001, 0.01))))))
print(f"largest moment-arm change between 0.01 deg steps: {jump*1e3:.4f} mm")

# %% [markdown]
# ## Virtual work: dL/dθ equals the moment arm
#
# If the geometry is right, the tendon's length L(θ) from D to A (straight part plus the exact arc
# lengths along the taut hull, including the bridge at B) changes with the knee angle exactly at the
# rate of the moment arm: dL/dθ = l_a (power in = power out, no friction). A central difference of
# `path_length` against `moment_arm` at 300 angles that cover every contact state checks eq. 4 and
# eq. 5 together.

# %%
th = rad(np.linspace(0.5, 144.5, 300))
h = 1e-6
dLdth = (ex.path_length(prof, att, th + h) - ex.path_length(prof, att, th - h)) / (2 * h)
la = ex.moment_arm(prof, att, th)
err = dLdth - la
print(f"max |dL/dtheta - l_a| over 300 angles: {np.max(np.abs(err)):.2e} m")
print("states covered:", ", ".join(sorted(set(map(str, ex.contact_state(prof, att, th))))))
fig, ax = plt.subplots(figsize=(8, 2.8))
ax.plot(deg(th), err*1e6)
ax.set_xlabel("knee flexion [deg]"); ax.set_ylabel("dL/dθ − l_a [µm]"); ax.set_title("virtual-work residual")

# %% [markdown]
# ## The reference design against the paper's eq. 6
#
# The paper publishes Table I and the fitted moment arm (eq. 6) but not c1..c4. The reference design
# `designs/exo-muscle-paper.json` holds c1..c4 calibrated by bounded least squares so that the exact
# moment arm of Table I reproduces eq. 6 over 0–145°. Below: the calibrated constants, the two curves
# and their difference. c3 (the height of D above the knee) ends at its upper bound of 0.45 m: the
# paper's curve asks for a tendon that comes from high up the thigh. Notebook 03 shows what that costs
# in clearance on a real thigh.

# %%
from exodesign.plots import plot_moment_arm

print("calibrated attachment: " + ", ".join(f"{k} = {v*1e3:.1f} mm" for k, v in att.to_dict().items()))
cal = design.notes["calibration"]
diff = design.moment_arm_m - paper_eq6(design.theta_deg)
rms = float(np.sqrt(np.mean(diff**2)))
print(f"RMS error vs eq. 6: {rms*1e3:.3f} mm, max {np.max(np.abs(diff))*1e3:.3f} mm over 0-145 deg"
      f" (stored in the record: {cal['rms_error_m']*1e3:.3f} mm)")
fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 3.8))
plot_moment_arm(design.theta_deg, design.moment_arm_m, a0, label="exact routing, Table I + calibrated c1..c4")
a0.set_title("moment arm (the paper's Fig. 3b)")
a1.plot(design.theta_deg, diff*1e3); a1.axhline(0, color="k", lw=0.5)
a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("exact − eq. 6 [mm]"); a1.set_title("calibration error")
plt.tight_layout()

# %% [markdown]
# ## The scalar fast path
#
# The paper used the eq. 6 fit in its controller because solving eq. 4 online might add latency.
# `Route(profile, attachment).moment_arm(theta)` evaluates the exact geometry for one float angle with
# plain floats and the math module, so the controller can use the real moment arm at 1 kHz
# (`bench/bench_geometry.py` has the full benchmark; the timing below is just indicative, on a shared
# machine).

# %%
import timeit
fast = ex.Route(prof, att)
x = math.radians(63.0)
n = 20000
t1 = min(timeit.repeat(lambda: fast.moment_arm(x), number=n, repeat=5)) / n
th_all = rad(np.arange(0, 145.0001, 0.01))
tv = min(timeit.repeat(lambda: ex.moment_arm(prof, att, th_all), number=20, repeat=3)) / 20
print(f"Route.moment_arm(63 deg) = {fast.moment_arm(x)*1e3:.4f} mm (array path: {float(ex.moment_arm(prof, att, np.array(x)))*1e3:.4f} mm)")
print(f"one angle: {t1*1e6:.2f} us per call; {th_all.size} angles vectorised: {tv*1e3:.2f} ms")
