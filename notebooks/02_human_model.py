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
# # 02 · Human model: knee-torque demand and the required tendon force
#
# Section II-B of the paper sizes the device from the knee torque a person needs in a loaded squat
# (20 kg in the hands), found by sweeping a sagittal link model through the ankle, knee and hip
# ranges; section III-B estimates the same torque online from IMU angles and a force plate
# (eqs. 9–14). This notebook shows
#
# 1. the **angle conventions** (ADA, KFA, HFA) on the link model;
# 2. the **knee torque over the workspace** and why its maximum sits at the heel limit;
# 3. the **workspace scan** and the required tendon force F = τ/L_a for the reference design, for
#    de Leva's reference man and for the 1.89 m, 100 kg subject of the experiments, beside the
#    paper's 323.9 N, and why they differ;
# 4. the **online estimator** recovering the static model's torque;
# 5. the **URDF / Pinocchio** gravity cross-check (if pinocchio is installed).

# %%
# %matplotlib inline
from pathlib import Path
import math, time
import numpy as np
import matplotlib.pyplot as plt

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 100, "axes.grid": True, "grid.alpha": 0.3})
deg, rad = np.degrees, np.radians
from exodesign import human as h
from exodesign.design import load_design
from exodesign.plots import plot_force_map, plot_posture

design = load_design(REFERENCE_DESIGN)
ref_man = h.Subject(1.741, 73.0, "M")        # de Leva's reference stature
big = h.Subject(1.89, 100.0, "M")            # the subject of the paper's experiments
for s in (ref_man, big):
    print(f"{s.sex} {s.height_m:.3f} m {s.mass_kg:.0f} kg: shank {s.segment('shank').length_m*1e3:.0f} mm, "
          f"thigh {s.segment('thigh').length_m*1e3:.0f} mm, foot {s.segment('foot').length_m*1e3:.0f} mm, "
          f"support heel..toe {s.heel_x_m*1e3:+.0f}..{s.toe_x_m*1e3:+.0f} mm from the ankle")

# %% [markdown]
# ## Angle conventions
#
# Sagittal plane, x anterior, z up, foot flat. Link directions are measured from the vertical:
# the shank leans by −ADA (ADA 0 to −40°, negative = knee ahead of the ankle), the thigh by −ADA − KFA
# (KFA 0–145°), the trunk by −ADA − KFA + HFA (HFA −15 to 125°, flexion leans the trunk forward).
# All zero is upright standing. The upper body is one rigid posture (arms down, elbows at 90°, the
# payload held in front). The centre of pressure (CoP) is the ground projection of the whole-body
# centre of mass; a posture counts only if the CoP lies between heel and toe.

# %%
poses = [("upright", 0, 0, 0), ("paper's worst pose", -30, 50, 14), ("Fig. 4b: ADA -30, KFA 90", -30, 90, 60)]
fig, axs = plt.subplots(1, 3, figsize=(13, 6.2))
for ax, (name, a, k, hh) in zip(axs, poses):
    plot_posture(big, rad(a), rad(k), rad(hh), ax)
    ax.set_title(f"{name}\n" + ax.get_title(), fontsize="medium")
    ax.get_legend().remove()
    ax.set_xlim(-450, 650)  # mm
handles, labels = axs[0].get_legend_handles_labels()
fig.legend(handles, labels, loc="lower center", ncol=6, fontsize="small")
plt.tight_layout(rect=(0, 0.08, 1, 1))

# %% [markdown]
# ## Knee torque over the workspace
#
# For each (ADA, KFA), HFA is swept from 125° to −15°, which moves the CoP from the toes to the heel
# (the paper: "HFA was varying from 125° to −15° to move the COP from the heel to the toe limit").
# The left plot is one such sweep: the knee torque rises as the CoP moves back, and the largest
# balanced value is at the heel limit. The map on the right is that largest value for every (ADA,
# KFA), per leg, for the 1.89 m subject.

# %%
hfa = rad(np.linspace(125, -15, 281))
st = h.statics(big, rad(-30), rad(90), hfa)
fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 4))
ok = st.cop_inside
a0.plot(deg(hfa), st.knee_torque, color="0.7", label="all HFA")
a0.plot(deg(hfa[ok]), st.knee_torque[ok], "C0", lw=2, label="CoP inside the support")
a0b = a0.twinx(); a0b.grid(False)
a0b.plot(deg(hfa), st.cop_x*1e3, "C1--", lw=1, label="CoP x (right axis)")
a0b.set_ylabel("CoP x ahead of the ankle [mm]", color="C1")
a0b.axhline(st.x_heel*1e3, color="C1", lw=0.5); a0b.axhline(st.x_toe*1e3, color="C1", lw=0.5)
a0b.annotate("heel", (deg(hfa[-1]), st.x_heel*1e3), xytext=(2, 2), textcoords="offset points", color="C1", fontsize="small")
a0b.annotate("toe", (deg(hfa[-1]), st.x_toe*1e3), xytext=(2, -10), textcoords="offset points", color="C1", fontsize="small")
a0.set_xlabel("hip flexion HFA [deg]"); a0.set_ylabel("knee torque per leg [N m]")
h0, l0 = a0.get_legend_handles_labels(); h1, l1 = a0b.get_legend_handles_labels()
a0.legend(h0 + h1, l0 + l1, fontsize="small", loc="upper right")
a0.set_title("ADA -30, KFA 90 deg: HFA sweep")
ada_g, kfa_g = rad(np.arange(-40, 0.1, 1.0)), rad(np.arange(0, 145.1, 1.0))
tau_map, bal = h.torque_map(big, ada_g, kfa_g)
plot_force_map(ada_g, kfa_g, tau_map, a1, balanced=bal, label="max balanced knee torque per leg [N m]", cmap="viridis")
a1.set_title("1.89 m, 100 kg, 20 kg payload")
plt.tight_layout()
i, j = np.unravel_index(np.argmax(np.where(bal, tau_map, -np.inf)), tau_map.shape)
print(f"largest knee torque per leg: {tau_map[i, j]:.1f} N m at ADA {deg(ada_g[i]):.0f}, KFA {deg(kfa_g[j]):.0f} deg")

# %% [markdown]
# ## Workspace scan and the required tendon force
#
# `scan_workspace` runs the whole grid (41 ADA × 146 KFA × 141 HFA, 1° steps) and divides the largest
# balanced torque at each KFA by the device's moment arm L_a(KFA), here the exact table of the
# reference design. The paper reports a maximum of **323.9 N at ADA −30°, KFA 50°, HFA 14°** for a
# subject it does not describe.

# %%
PAPER_F, PAPER_POSE = 323.9, (-30.0, 50.0, 14.0)
la = design.moment_arm_m
kfa_tab = rad(design.theta_deg)
fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 4))
print(f"{'subject':22s} {'max force [N]':>13s}   worst pose ADA, KFA, HFA [deg]   scan time")
print(f"{'paper (not described)':22s} {PAPER_F:13.1f}   {PAPER_POSE}")
scans = {}
for label, s in (("de Leva ref. 1.741 m", ref_man), ("1.89 m, 100 kg", big)):
    t0 = time.perf_counter()
    sc = h.scan_workspace(s, la, kfa=kfa_tab)
    dt = time.perf_counter() - t0
    scans[label] = sc
    w = sc.worst_pose_deg
    print(f"{label:22s} {sc.max_force_N:13.1f}   ({w[0]:.0f}, {w[1]:.0f}, {w[2]:.0f})"
          f"{'':14s}{dt:.2f} s")
    a0.plot(design.theta_deg, sc.tau_max_Nm, label=label)
    a1.plot(design.theta_deg, np.maximum(sc.force_N, 0.0), label=label)  # a tendon cannot push: >= 0
    # the same model at the paper's own worst pose
    tp = float(h.knee_torque(s, *rad(PAPER_POSE)))
    lp = float(np.interp(PAPER_POSE[1], design.theta_deg, la))
    print(f"{'':22s} at the paper's pose: {tp:.1f} N m per leg -> {tp / lp:.1f} N (L_a = {lp*1e3:.1f} mm)")
a1.plot(PAPER_POSE[1], PAPER_F, "k*", ms=14, label="paper: 323.9 N")
a0.set_xlabel("knee flexion [deg]"); a0.set_ylabel("max balanced knee torque per leg [N m]"); a0.legend()
a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("required tendon force [N] (>= 0)"); a1.legend()
a1.axhline(400, color="r", lw=0.8, ls="--"); a1.text(2, 420, "actuator 400 N", color="r", fontsize="small")
plt.tight_layout()
big_scan = scans["1.89 m, 100 kg"]
print(f"1.89 m subject: max required force {big_scan.max_force_N:.0f} N = {big_scan.max_force_N / PAPER_F:.1f} x the paper's 323.9 N")
ref_scan = scans["de Leva ref. 1.741 m"]
print(f"de Leva reference man: {ref_scan.max_force_N / PAPER_F:.1f} x the paper's 323.9 N")
from exodesign.calibration import paper_eq6
print(f"the paper's 323.9 N x eq. 6 at KFA 50 ({paper_eq6(50.0)*1e3:.1f} mm) implies {PAPER_F * paper_eq6(50.0):.1f} N m per leg")
print(f"largest balanced knee torque per leg over the scan: de Leva man {np.nanmax(ref_scan.tau_max_Nm):.0f} N m, "
      f"1.89 m {np.nanmax(big_scan.tau_max_Nm):.0f} N m")
print(f"1.89 m worst pose: ADA {big_scan.worst_pose_deg[0]:.0f}, HFA {big_scan.worst_pose_deg[2]:.0f} deg")

# %% [markdown]
# ### Why this is several times the paper's number (and why nothing is tuned)
#
# * **Where the two models agree.** At the paper's own worst pose (ADA −30°, KFA 50°, HFA 14°) this
#   model needs a few tens of N m per leg and a few hundred newtons, close to the torque that 323.9 N
#   times eq. 6 implies (both printed above). The segment data and the statics are not the issue.
# * **Where the maximum is.** Here the maximum is always at the *heel* limit of the CoP, with the
#   knee as far forward as the ankle allows and the trunk leaning back (the worst pose printed above):
#   the knee torque is then about half the body weight times the horizontal distance from the heel
#   to the knee (the largest torques printed above), in line with measured knee moments in loaded
#   squats. At HFA 14°
#   the paper's pose puts the CoP near the *toes* in this model, so the paper's search did not reach
#   the heel-limit postures at KFA 60–90°: its hip-angle convention or its set of postures differs
#   (its Fig. 6b quotes HFA −40° and −70°, outside its own −15..125° range, which suggests a trunk
#   inclination rather than a thigh–trunk angle; reading HFA that way does not lower the maximum).
# * **Smaller effects.** The heel position under the ankle (an assumption, 25 % of the foot length;
#   the cell below moves it to 15 and 30 %); one leg versus two (a lumped Pinocchio chain gives
#   both legs' torque, double ours); the fixed upper-body posture and where the payload is held
#   (the cell below also drops the payload).
#
# The model is **not** tuned to 323.9 N: the consequence for the design (the 400 N actuator and the
# belt cannot deliver 100 % assistance in deep loaded squats) is taken up in notebook 03.

# %%
base_F = big_scan.max_force_N
for frac in (0.15, 0.30):
    sv = h.Subject(1.89, 100.0, "M", heel_to_ankle_fraction=frac)
    Fv = h.scan_workspace(sv, la, kfa=kfa_tab).max_force_N
    print(f"heel {frac*100:.0f} % of the foot behind the ankle: max force {Fv:.0f} N ({(Fv / base_F - 1)*100:+.1f} %)")
F0 = h.scan_workspace(big, la, 0.0, kfa=kfa_tab).max_force_N
print(f"without the payload: max force {F0:.0f} N ({(F0 / base_F - 1)*100:+.1f} %)")

# %% [markdown]
# ## Online knee-torque estimator (eqs. 9–14)
#
# The controller cannot run the link model: it sees the IMU angles (ADA θ_ad, inversion θ_ai, KFA
# θ_kf) and a force plate (total vertical ground reaction F_gr and the CoP). Eqs. 9–14 take the
# moment of the ground reaction about the knee and remove the weight moments of the calf, the foot
# and the device. Fed with the static model's own ground reaction and CoP, the estimate must return
# the static model's knee torque. The printed form of eqs. 9, 12 and 13 has sign slips (documented in
# `exodesign.estimator`); the equilibrium form is what the controller uses, the printed one is shown
# for comparison. The "+0.85 kg device" column feeds the same ground reaction with the calf module's
# mass switched on, so it shows the size of the device term (eq. 10) alone.

# %%
from exodesign.estimator import estimate_knee_torque, estimate_knee_torque_paper

L_FS = 0.22   # distance between the ankle joints [m]
print(f"{'posture ADA, KFA, HFA [deg]':30s} {'static model':>13s} {'eqs. 9-14':>10s} {'+0.85 kg device':>16s} {'as printed':>11s}   [N m]")
for a, k, hh in ((0, 0, 0), (-10, 20, 10), (-20, 45, 40), (-30, 70, 60)):
    st = h.statics(big, rad(a), rad(k), rad(hh))
    tau_model = float(st.knee_torque)
    args = (big, rad(a), 0.0, rad(k), st.ground_reaction_N, 0.0, float(st.cop_x), L_FS)
    est0 = float(estimate_knee_torque(*args, device_mass_kg=0.0).tau_k)
    est_dev = float(estimate_knee_torque(*args).tau_k)
    printed = float(estimate_knee_torque_paper(*args, device_mass_kg=0.0).tau_k)
    print(f"({a:4d}, {k:4d}, {hh:4d}) CoP {float(st.cop_x)*1e3:+6.1f} mm  {tau_model:13.3f} {est0:10.3f} {est_dev:16.3f} {printed:11.3f}")
st = h.statics(big, rad(-20), rad(45), rad(40))
est = estimate_knee_torque(big, rad(-20), 0.0, rad(45), st.ground_reaction_N, 0.0, float(st.cop_x), L_FS, device_mass_kg=0.0)
print(f"standing squat (-20, 45, 40): |estimate - static model| = {abs(float(est.tau_k) - float(st.knee_torque)):.2e} N m")
side = estimate_knee_torque(big, rad(-20), 0.0, rad(45), st.ground_reaction_N, L_FS / 4, float(st.cop_x), L_FS, device_mass_kg=0.0)
print(f"CoP shifted {L_FS/4*1e3:.0f} mm towards the right foot: eq. 14 puts {float(side.F_rgr)/st.ground_reaction_N*100:.0f} % "
      f"of the weight on it, right knee {float(side.tau_k):.1f} N m")

# %% [markdown]
# ## URDF and Pinocchio cross-check
#
# `exodesign.human.to_urdf` writes the same link model as a URDF (root link `foot`, joints `ankle`,
# `knee`, `hip`; both legs lumped into one chain), as the paper did. Pinocchio's generalised gravity
# at the knee joint must be twice the per-leg knee torque of the numpy model.

# %%
try:
    import pinocchio as pin
except ImportError:
    pin = None
    print("pinocchio is not installed (pip install 'exodesign[dynamics]'); cross-check skipped")
if pin is not None:
    model = pin.buildModelFromXML(h.to_urdf(big))
    data = model.createData()
    model.gravity.linear = np.array([0.0, 0.0, -h.GRAVITY])
    rng = np.random.default_rng(7)
    ada, kfa, hfa = rad(rng.uniform(-40, 0, 100)), rad(rng.uniform(0, 145, 100)), rad(rng.uniform(-15, 125, 100))
    q = h.posture_to_q(ada, kfa, hfa)
    g_knee = np.array([pin.computeGeneralizedGravity(model, data, qi)[1] for qi in q])
    tau = h.knee_torque(big, ada, kfa, hfa)
    g0 = pin.computeGeneralizedGravity(model, data, h.posture_to_q(*rad(PAPER_POSE)))[1]
    print(f"at the paper's pose: Pinocchio knee gravity {g0:.4f} N m = 2 x {g0/2:.4f}; numpy model {float(h.knee_torque(big, *rad(PAPER_POSE))):.4f} N m per leg")
    print(f"Pinocchio vs numpy over 100 random postures: max |g_knee/2 - tau| = {np.max(np.abs(g_knee / 2 - tau)):.2e} N m")
