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
# # 03 · Sizing the chain for a person: tissue, optimization, fits, elastic element
#
# The paper tuned Table I by hand "to ensure that the semi-rigid chain can keep clearance with the
# human tissue … the device can be worn by persons of different body sizes". exodesign does it by
# optimization. This notebook, for a 1.89 m, 100 kg man (the subject of the paper's experiments):
#
# 1. the **knee tissue model** (capsules scaled from ANSUR II) at several knee angles;
# 2. the **paper's Table I design checked against that tissue**: it is infeasible, and why;
# 3. the **optimized design** (CasADi/IPOPT, multistart) beside the scaled Table I baseline;
# 4. **torque capacity against demand**, and the **required-force map**;
# 5. the **Pareto trade-off** between how far the chain may stand off the leg and the peak force;
# 6. the **eq. 6 form fit** of the optimized moment arm and the **eq. 8 belt**: the 38 N m claim,
#    tendon travel and pulley rotation.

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
from exodesign.human import Subject
from exodesign.tissue import knee_tissue, check_design_clearance, signed_distance
from exodesign import optimize as opt
from exodesign import plots

paper = load_design(REFERENCE_DESIGN)
subject = Subject(1.89, 100.0, "M")
tissue = knee_tissue(subject.height_m, subject.sex)
print("tissue measures (ANSUR II line for 1.89 m, M): " +
      ", ".join(f"{k} {v*1e3:.0f} mm" for k, v in tissue.measures_m.items()))
print(f"kneecap front {tissue.knee_front_m*1e3:.1f} mm anterior of the knee centre")

# %% [markdown]
# ## The knee tissue model
#
# Sagittal plane, knee frame (on the calf, origin at the knee centre). The tissue is a union of
# capsules: the patella, the distal femur (a circle about O, the knee front in deep flexion), the lower
# and upper thigh (which turn with the knee), the tibial tuberosity and the shin (fixed to the calf).
# Sizes come from ANSUR II regression lines on stature (lower-thigh and calf circumference, thigh
# circumference, knee height); capsule distances are analytic, so IPOPT gets exact derivatives and
# shapely checks the final design on the outline. The model was not fitted to Table I.

# %%
fig, ax = plt.subplots(figsize=(7, 7))
plots.plot_tissue(tissue, rad([0, 45, 90, 145]), ax)
ax.autoscale()  # every capsule in view (mm)

# %% [markdown]
# ## Table I on a 1.89 m leg
#
# `check_design_clearance` routes the reference design (Table I with the calibrated attachment) every
# 1° and measures the distance of the formed chain A..E and of the free tendon D–E to the tissue,
# analytically and with shapely.

# %%
rep = check_design_clearance(tissue, paper.profile, paper.attachment)
print(f"Table I min clearance: {rep.min_clearance_m*1e3:.2f} mm at KFA {rep.theta_at_min_deg:.0f} deg ({rep.part_at_min})")
print(f"shapely agrees to {rep.max_shapely_diff_m*1e3:.3f} mm where clear")
D0 = paper.attachment.D(0.0)
d_skin = float(signed_distance(tissue, D0, 0.0))
print(f"D at KFA 0: ({D0[0]*1e3:.1f}, {D0[1]*1e3:.1f}) mm, c3 = {paper.attachment.c3:.3f} m, {d_skin*1e3:.1f} mm off the thigh skin")
bad = rep.clearance_m < 0
print(f"angles with the tendon or chain inside the tissue: {deg(rep.theta[bad]).min():.0f}..{deg(rep.theta[bad]).max():.0f} deg" if bad.any() else "no contact")
fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.2, 1]})
a0.plot(deg(rep.theta), rep.tendon_m*1e3, label="free tendon D-E")
a0.plot(deg(rep.theta), rep.chain_m*1e3, label="formed chain A..E")
a0.axhline(10, color="g", ls="--", lw=1, label="10 mm margin"); a0.axhline(0, color="k", lw=0.8)
a0.set_xlabel("knee flexion [deg]"); a0.set_ylabel("clearance to the tissue [mm]"); a0.legend()
a0.set_title("Table I + calibrated attachment on a 1.89 m man")
plots.plot_device(tissue, paper.profile, paper.attachment, rad(rep.theta_at_min_deg), a1)
a1.set_title(f"Table I on the 1.89 m leg at KFA {rep.theta_at_min_deg:.0f}\N{DEGREE SIGN} (least clearance)", fontsize="medium")
plt.tight_layout()

# %% [markdown]
# **Why Table I fails here.** The calibration that reproduces eq. 6 puts the Bowden termination D at
# c3 above the knee at the upper bound of the plausible range (printed above, with c4 in front of the
# knee axis). On this thigh that point is only a few millimetres (printed above) off the skin of the
# *upper* thigh, which is thicker than the lower thigh near the knee. The free tendon starts at D
# practically on the skin, and in early flexion (the band of angles printed above) the straight line
# from D down to the chain cuts into the upper thigh's front surface: the minimum clearance is
# negative, the tendon pressing into the tissue, against a 10 mm margin. The formed chain itself also
# comes close to the knee (the plot). Nothing is wrong with eq. 1 as a
# curve: Table I was tuned by hand on the paper's own lower-limb model and with a D placement the paper
# does not publish, and eq. 6 (which the calibration matches) asks for a tendon coming from high up a
# slim thigh. The tissue model is not adjusted to make it pass; the optimizer below chooses the
# profile and D for this person instead.

# %% [markdown]
# ## Optimizing the design for the 1.89 m subject
#
# `optimize_design` solves, with CasADi and IPOPT on the exact CasADi routing: minimise the peak
# required tendon force over the knee range (plus a mean-force term, because the peak alone is
# degenerate), subject to ≥ 10 mm clearance at every KFA, the chain within 50 mm of the skin
# (protrusion), C0/C1 at B by construction, A below the knee and the chain fully formed at 145°.
# It starts, as `exodesign fit` does, from the nearest shipped anchor (`exodesign/data/sizing_anchors.csv`:
# multistart optima of survey subjects and of `fit --height` subjects, with their constraint
# multipliers, so that IPOPT restarts near a primal-dual solution), and accepts that one solve alone
# when it converges within 1 % of the anchor's optimum scaled to the body weight; otherwise the
# seeded perturbed starts run too. How repeatable the optimum is (8 cold starts from the scaled Table I
# against this fast path, within 0.5 %) is measured in `tests/test_optimize.py` and
# `bench/bench_optimizer.py --sweep`, not here: 8 cold starts take minutes on a shared machine.
# The optimum is checked densely with the NumPy geometry and shapely.

# %%
t0 = time.perf_counter()
res = opt.optimize_design(subject)  # the fit path: the table's warm start, the other starts only if needed
print(f"optimize_design: {time.perf_counter() - t0:.1f} s, success {res.success}, status {res.status}, "
      f"{res.iterations} iterations (best start)")
row = opt.warm_start_row(subject, res.tissue)
print(f"warm start: the anchor '{row['source']}' ({row['height_m']:.2f} m, {row['mass_kg']:.1f} kg, scaled distance "
      f"{row['distance']:.2f}), {row['peak_force_N']:.1f} N -> {row['peak_force_N'] * subject.mass_kg / row['mass_kg']:.1f} N "
      f"scaled to {subject.mass_kg:.0f} kg")
print(f"{'start':>6s} {'label':22s} {'status':26s} {'peak force [N]':>14s} {'iter':>5s} {'time [s]':>9s}")
for i, s in enumerate(res.starts, 1):
    print(f"{i:6d} {s.label[:22]:22s} {s.status:26s} {s.peak_force_N:14.1f} {s.iterations:5d} {s.seconds:9.2f}")
n0, n_run = res.options["n_starts"], res.options["starts_run"]
print(f"starts run: {n_run} of {n0}" + (" (the warm start was accepted alone)" if n_run == 1 else ""))
if len(res.starts) > n_run:
    print(f"rows {n_run + 1}..{len(res.starts)} are refinements: the dense 1-deg check found the 5-deg NLP grid slightly "
          f"over a limit, so the limits were tightened and the optimum re-solved -> {res.starts[-1].peak_force_N:.1f} N")

# %%
ev, base = res.evaluation, res.baseline
rows = [("peak required force at 100 %", "N", ev.peak_force_N, base.peak_force_N, 1),
        ("mean required force", "N", ev.mean_force_N, base.mean_force_N, 1),
        ("min clearance to tissue", "mm", ev.min_clearance_m*1e3, base.min_clearance_m*1e3, 1),
        ("max protrusion from skin", "mm", ev.max_protrusion_m*1e3, base.max_protrusion_m*1e3, 1),
        ("deliverable assistance", "%", ev.max_assist_fraction*100, base.max_assist_fraction*100, 1),
        ("moment arm at 90 deg", "mm", ev.moment_arm_m[90]*1e3, base.moment_arm_m[90]*1e3, 1)]
print(f"{'':32s} {'optimized':>10s} {'scaled Table I':>15s}")
for name, unit, a, b, _ in rows:
    print(f"{name + ' [' + unit + ']':32s} {a:10.1f} {b:15.1f}")
print(f"optimized min clearance: {ev.min_clearance_m*1e3:.2f} mm (shapely {ev.shapely_clearance_m*1e3:.2f} mm) at {ev.clearance_at_deg:.0f} deg")
print("optimized profile [mm]: " + ", ".join(f"{k} {v*1e3:.1f}" for k, v in res.profile.to_dict().items()))
print("optimized attachment [mm]: " + ", ".join(f"{k} {v*1e3:.1f}" for k, v in res.attachment.to_dict().items()))
from exodesign.human import scan_workspace
w = scan_workspace(subject, ev.moment_arm_m, kfa=rad(ev.theta_deg)).worst_pose_deg
print(f"optimized worst pose: ADA {w[0]:.0f}, KFA {w[1]:.0f}, HFA {w[2]:.0f} deg")
# full precision, for anyone (and the tests) to rebuild the design independently
print("optimized constants [um]: " + ", ".join(f"{k} {v*1e6:.3f}" for k, v in {**res.profile.to_dict(), **res.attachment.to_dict()}.items()))
fig, axs = plt.subplots(1, 4, figsize=(16, 7.4))
handles, labels = plots.plot_device_poses(tissue, res.profile, res.attachment, rad(np.array([0, 60, 100, 145])), axs)
fig.legend(handles, labels, loc="lower center", ncol=5, fontsize="small")
fig.suptitle("optimized design on the 1.89 m leg (as the paper's Fig. 2)")
plt.tight_layout(rect=(0, 0.1, 1, 0.95))

# %% [markdown]
# The optimized design clears the tissue by at least the 10 mm margin everywhere, where the scaled
# Table I comes closer to the thigh and stands further off the leg (the table above). The optimized
# chain keeps within the 50 mm protrusion limit.
# Both need far more than the 400 N the actuator gives at 100 % assistance (notebook 02 explains the
# demand), so the figure that matters for a user is the **deliverable assistance**: the largest
# fraction P of the knee-torque demand that the drive (min of the 400 N actuator and the belt at 200 %
# elongation) can cover at every knee angle. In the force map, the hatched grey regions have no
# balanced posture (deep knee flexion with the shank nearly upright, or a straight knee with the
# shank far forward, cannot keep the CoP over the feet), so no force is asked there; the cyan
# contour is the actuator's 400 N over the balanced postures and the star the worst pose.

# %%
fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 4.2))
plots.plot_capacity(ev.theta_deg, ev.capacity_Nm, ev.demand_Nm, a0, assist=ev.max_assist_fraction)
a0.plot(base.theta_deg, base.capacity_Nm, ":", label="capacity, scaled Table I"); a0.legend(fontsize="small")
a0.set_title(f"capacity vs demand: {ev.max_assist_fraction*100:.0f} % assistance deliverable")
from exodesign.human import torque_map
ada, kfa, F = opt.required_force_map(subject, res.profile, res.attachment)
_, balanced = torque_map(subject, ada, kfa)
i, j = np.unravel_index(np.argmax(F), F.shape)
plots.plot_force_map(ada, kfa, F, a1, worst=(deg(ada[i]), deg(kfa[j])), limit_N=opt.ACTUATOR_FORCE_N, balanced=balanced)
a1.set_title("required tendon force at 100 % (optimized)")
plt.tight_layout()
print(f"drive capacity {opt.force_capacity_N():.1f} N; max required {F.max():.0f} N at ADA {deg(ada[i]):.0f}, KFA {deg(kfa[j]):.0f} deg")
print(f"fraction of the balanced (ADA, KFA) postures within 400 N at 100 %: {np.mean(F[balanced] <= 400)*100:.0f} %"
      f" ({balanced.sum()} of {balanced.size} postures balanced)")

# %% [markdown]
# ## The designer's trade-off: protrusion against peak force
#
# The peak force is roughly the knee torque near 90° divided by (knee radius + protrusion): a chain
# that stands further off the leg gives a longer lever and needs less tendon force, but it is bulkier,
# catches on things and sits less well under clothes. The protrusion limit is therefore the knob a
# designer chooses on. Below, the optimum is recomputed for 40, 60 and 70 mm (one start each, the
# table's 50 mm optimum); the 50 mm point is the optimum above. Every point is feasible (≥ 10 mm
# clearance).

# %%
t0 = time.perf_counter()
par = opt.pareto_protrusion(subject, [0.04, 0.06, 0.07], n_starts=1)  # below 40 mm the felt protrusion and the body clearance leave no design
print(f"pareto_protrusion, 3 limits x 1 start: {time.perf_counter() - t0:.1f} s")
lim = np.r_[par.protrusion_max_m, 0.05]
peak = np.r_[par.peak_force_N, ev.peak_force_N]
clear = np.r_[par.min_clearance_m, ev.min_clearance_m]
okp = np.r_[par.success, res.success]
o = np.argsort(lim)
lim, peak, clear, okp = lim[o], peak[o], clear[o], okp[o]
print(f"{'limit [mm]':>10s} {'peak force [N]':>15s} {'clearance [mm]':>15s} {'feasible':>9s}")
for l, f, c, s in zip(lim, peak, clear, okp):
    print(f"{l*1e3:10.0f} {f:15.0f} {c*1e3:15.1f} {str(bool(s)):>9s}")
print(f"each extra 10 mm of protrusion saves about {-np.mean(np.diff(peak) / np.diff(lim*1e3)) * 10:.0f} N of peak force")
ax = plots.plot_pareto(lim, peak, success=okp)
ax.set_title("protrusion limit vs optimal peak force (1.89 m, 100 kg)")

# %% [markdown]
# ## Eq. 6 form of the optimized moment arm
#
# The controller of the paper uses a degree-5 polynomial in KFA (degrees), eq. 6. The same form is
# fitted (CasADi least squares) to the optimized design's exact moment-arm table; it reports its own
# error. (The exact geometry is fast enough for the control loop anyway, notebook 01.)

# %%
from exodesign.fitting import fit_moment_arm_poly
fit = fit_moment_arm_poly(ev.theta_deg, ev.moment_arm_m, degree=5)
print("L_a(theta_deg) = " + " ".join(f"{c:+.4e}*th^{5 - i}" for i, c in enumerate(fit.coefficients)) + "   [m]")
print(f"eq. 6 fit error: RMS {fit.rms_error_m*1e3:.3f} mm, max {fit.max_error_m*1e3:.3f} mm")
ax = plots.plot_moment_arm(ev.theta_deg, ev.moment_arm_m, label="optimized, exact", poly_deg=fit.coefficients,
                           reference={"scaled Table I": base.moment_arm_m})
ax.set_title("moment arm: optimized design, its eq. 6 fit, the paper's eq. 6")

# %% [markdown]
# ## The elastic element (eq. 8, Type-1 belt)
#
# Eq. 8 gives the belt's elongation Y (a fraction of its unstretched length l0; 2.0 = 200 %, its
# recommended limit) against the tension F. Inverting it at Y = 200 % gives the belt's force
# capacity; times the moment arm that is the largest assistive torque, which the paper quotes as
# "up to 38 N m at KFA 145°". The actuator must also wind in the tendon's length change over the knee
# range plus the belt's stretch, on a 22.5 mm pulley (eq. 17). l0 = 55 mm is an assumption (the paper
# gives it only for the Type-3 belt).

# %%
from exodesign import elastic as el
from exodesign.calibration import paper_eq6
belt = el.type1_belt()
F_max = belt.force(belt.max_elongation)
print(f"{belt.name}: l0 = {belt.l0_m*1e3:.0f} mm, F(Y = {belt.max_elongation*100:.0f} %) = {F_max:.1f} N, "
      f"Y(323.9 N) = {float(belt.elongation(323.9))*100:.0f} %")
t145 = el.max_assist_torque(belt, paper_eq6(145.0))
t_ref = el.max_assist_torque(belt, paper.moment_arm_m)
print(f"max assist torque at 145 deg, eq. 6 moment arm: {float(t145):.1f} N m (paper: 38 N m, {(float(t145)/38 - 1)*100:+.1f} %)")
print(f"reference design (exact table): {t_ref[-1]:.1f} N m at 145 deg; optimized design: "
      f"{float(el.max_assist_torque(belt, ev.moment_arm_m[-1])):.1f} N m at 145 deg")
for name, p, a in (("reference (Table I)", paper.profile, paper.attachment), ("optimized 1.89 m", res.profile, res.attachment)):
    L = ex.path_length(p, a, rad(np.arange(0.0, 145.1, 1.0)))
    tr = el.tendon_travel(L, belt)
    print(f"{name:20s}: path change {tr.path_change_m*1e3:.1f} mm + belt {tr.belt_extension_m*1e3:.1f} mm "
          f"= {tr.total_m*1e3:.1f} mm tendon travel -> pulley {tr.pulley_rotation_deg:.0f} deg (R_p = 22.5 mm)")
stretches = (0.5, 1.0, 1.5, 2.0)
bench = {f"{Y*100:.0f} %": el.max_assist_torque(belt, paper.moment_arm_m, Y) for Y in stretches}
for Y in stretches:
    tq = bench[f"{Y*100:.0f} %"]
    print(f"test bed, belt at {Y*100:3.0f} % ({float(belt.force(Y)):6.1f} N): torque {tq[0]:5.1f} N m at 0 deg, "
          f"{tq.min():5.1f} N m minimum at {paper.theta_deg[np.argmin(tq)]:.0f} deg, {tq[-1]:5.1f} N m at 145 deg")
fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 4.2))
plots.plot_testbed(paper.theta_deg, bench, a0)
a0.set_title("test bed (as Fig. 9b): reference design, Type-1 belt (eq. 8)", fontsize="medium")
a1.plot(paper.theta_deg, t_ref, label="reference design"); a1.plot(ev.theta_deg, el.max_assist_torque(belt, ev.moment_arm_m), label="optimized 1.89 m")
a1.plot(145, 38, "k*", ms=12, label="paper: 38 N m", clip_on=False); a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("max assistive torque at 200 % [N m]")
a1.set_title("torque capacity of the two designs", fontsize="medium")
a1.legend(); plt.tight_layout()
