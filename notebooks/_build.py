"""Generate the exodesign notebooks (no outputs stored) from the cell sources below.

Run ``python notebooks/_build.py`` after editing; the .ipynb files are generated and
committed without outputs so diffs stay small. ``tests/test_notebooks.py`` executes them.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

# Shared first code cell: locate the repository (notebooks/ is the usual cwd) and set up plotting.
SETUP = '''\
%matplotlib inline
from pathlib import Path
import math, time
import numpy as np
import matplotlib.pyplot as plt

ROOT = next(p for p in [Path.cwd(), *Path.cwd().parents] if (p / "designs" / "exo-muscle-paper.json").exists())
plt.rcParams.update({"figure.dpi": 80, "axes.grid": True, "grid.alpha": 0.3})
deg, rad = np.degrees, np.radians'''


def md(text: str):
    return new_markdown_cell(text.strip("\n"))


def code(text: str):
    return new_code_cell(text.strip("\n"))


# ---------------------------------------------------------------------------- 01 geometry
NB1 = [
    md(r"""
# 01 · Geometry of the semi-rigid chain

What this notebook shows, in the order of section II-A of the paper:

1. the guiding profile of **eq. 1** with the constants of **Table I**, the points A, B, C and the
   0.52 mm step at B that the rounded constants leave;
2. the **taut-string routing**: where the tendon from the Bowden termination D touches the chain
   (the tangent point E, eq. 4) at several knee angles, drawn in the knee frame;
3. the **contact state** over 0–145° (not wrapping yet, on the ellipse, on the step at B, on the
   circle, fully developed at C), colouring the moment-arm curve;
4. a **virtual-work check**: the moment arm is the derivative of the tendon length, dL/dθ;
5. the **reference design**: the attachment c1..c4 calibrated to the paper's eq. 6, and its error;
6. the **scalar fast path** used by a 1 kHz controller.

Units: SI inside (m, rad); plot axes in mm and degrees.
"""),
    code(SETUP + '''
import exodesign as ex
from exodesign.design import load_design
from exodesign.calibration import paper_eq6

design = load_design(ROOT / "designs" / "exo-muscle-paper.json")
prof, att = design.profile, design.attachment
print(prof.summary())'''),
    md(r"""
## Eq. 1 and Table I

The groove bottom is an ellipse from A (x = 0) to B (x = x_b = −34 mm) and a circle from B to the
chain end C (x = −171 mm), in the profile frame of Fig. 2. Table I is rounded to three digits,
so the two pieces do **not** meet at B: the circle starts about half a millimetre above the ellipse
and with a slightly different slope. The routing has to cope with that (the tendon rests on the
circle's end and bridges across, see below), and the printed parts close it with a short riser.
"""),
    code('''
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
plt.tight_layout()'''),
    md(r"""
## The taut-string routing in the knee frame

The knee frame sits on the calf with the origin O at the knee centre, y up the calf, x anterior.
The chain is placed by eq. 2 (A at (c2, f(0) − c1)), and D, the Bowden termination on the thigh,
turns with the knee by eq. 3: D(θ) = Rot(θ)·(c4, c3). The tendon runs straight from D to the
contact E and then along the chain to A. E is found in closed form (tangent from a point to an
ellipse or a circle), no root search. As the knee flexes, D swings round and E moves from A
towards C: more of the chain locks into the profile, which is what Fig. 2 of the paper sketches.
"""),
    code('''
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
    ax.plot(*(E*1e3), "o", color=c, ms=7, label=f"{a:.0f}\\N{DEGREE SIGN}: E on {st}")
    ax.plot(*(D*1e3), "s", color=c, ms=5)
ax.plot(0, 0, "k+", ms=14, mew=2); ax.annotate("O (knee centre)", (0, 0), xytext=(5, -15), textcoords="offset points")
ax.set_aspect("equal"); ax.set_xlabel("x anterior [mm]"); ax.set_ylabel("y along the calf [mm]")
ax.set_xlim(-480, 200); ax.set_ylim(-420, 480); ax.legend(fontsize="small", loc="lower right")
ax.set_title("tendon D-E and tangent point E (knee frame)")
for a, E, la in zip(angles, r.E, r.moment_arm):
    print(f"KFA {a:5.0f} deg: E = ({E[0]*1e3:+7.1f}, {E[1]*1e3:+7.1f}) mm, moment arm {la*1e3:6.2f} mm")'''),
    md(r"""
## Contact states over 0–145°

At small flexion the tendon leaves D and meets the chain right at A (no wrapping, state "A"), then
it rolls onto the ellipse, rests for a band of angles on the circle's end at B (the step of Table
I: the string bridges straight from the ellipse to the circle there), rolls on along the circle
and finally, when the chain is fully developed, leaves at C. The moment arm is continuous through
every change of state; colouring it by state shows where each regime applies.
"""),
    code('''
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
print(f"largest moment-arm change between 0.01 deg steps: {jump*1e3:.4f} mm")'''),
    md(r"""
## Virtual work: dL/dθ equals the moment arm

If the geometry is right, the tendon's length L(θ) from D to A (straight part plus the exact arc
lengths along the taut hull, including the bridge at B) changes with the knee angle exactly at the
rate of the moment arm: dL/dθ = l_a (power in = power out, no friction). A central difference of
`path_length` against `moment_arm` at 300 angles that cover every contact state checks eq. 4 and
eq. 5 together.
"""),
    code('''
th = rad(np.linspace(0.5, 144.5, 300))
h = 1e-6
dLdth = (ex.path_length(prof, att, th + h) - ex.path_length(prof, att, th - h)) / (2 * h)
la = ex.moment_arm(prof, att, th)
err = dLdth - la
print(f"max |dL/dtheta - l_a| over 300 angles: {np.max(np.abs(err)):.2e} m")
print("states covered:", ", ".join(sorted(set(map(str, ex.contact_state(prof, att, th))))))
fig, ax = plt.subplots(figsize=(8, 2.8))
ax.plot(deg(th), err*1e6)
ax.set_xlabel("knee flexion [deg]"); ax.set_ylabel("dL/dθ − l_a [µm]"); ax.set_title("virtual-work residual")'''),
    md(r"""
## The reference design against the paper's eq. 6

The paper publishes Table I and the fitted moment arm (eq. 6) but not c1..c4. The reference design
`designs/exo-muscle-paper.json` holds c1..c4 calibrated by bounded least squares so that the exact
moment arm of Table I reproduces eq. 6 over 0–145°. Below: the calibrated constants, the two curves
and their difference. c3 (the height of D above the knee) ends at its upper bound of 0.45 m: the
paper's curve asks for a tendon that comes from high up the thigh. Notebook 03 shows what that costs
in clearance on a real thigh.
"""),
    code('''
from exodesign.plots import plot_moment_arm

print("calibrated attachment: " + ", ".join(f"{k} = {v*1e3:.1f} mm" for k, v in att.to_dict().items()))
cal = design.notes["calibration"]
diff = design.moment_arm_m - paper_eq6(design.theta_deg)
rms = float(np.sqrt(np.mean(diff**2)))
print(f"RMS error vs eq. 6: {rms*1e3:.3f} mm, max {np.max(np.abs(diff))*1e3:.3f} mm over 0-145 deg"
      f" (stored in the record: {cal['rms_error_m']*1e3:.3f} mm)")
fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 3.6))
plot_moment_arm(design.theta_deg, design.moment_arm_m, a0, label="exact routing, Table I + calibrated c1..c4")
a1.plot(design.theta_deg, diff*1e3); a1.axhline(0, color="k", lw=0.5)
a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("exact − eq. 6 [mm]"); a1.set_title("calibration error")
plt.tight_layout()'''),
    md(r"""
## The scalar fast path

The paper used the eq. 6 fit in its controller because solving eq. 4 online might add latency.
`Route(profile, attachment).moment_arm(theta)` evaluates the exact geometry for one float angle with
plain floats and the math module, so the controller can use the real moment arm at 1 kHz
(`bench/bench_geometry.py` has the full benchmark; the timing below is just indicative, on a shared
machine).
"""),
    code('''
import timeit
fast = ex.Route(prof, att)
x = math.radians(63.0)
n = 20000
t1 = min(timeit.repeat(lambda: fast.moment_arm(x), number=n, repeat=5)) / n
th_all = rad(np.arange(0, 145.0001, 0.01))
tv = min(timeit.repeat(lambda: ex.moment_arm(prof, att, th_all), number=20, repeat=3)) / 20
print(f"Route.moment_arm(63 deg) = {fast.moment_arm(x)*1e3:.4f} mm (array path: {float(ex.moment_arm(prof, att, np.array(x)))*1e3:.4f} mm)")
print(f"one angle: {t1*1e6:.2f} us per call; {th_all.size} angles vectorised: {tv*1e3:.2f} ms")'''),
]

# ---------------------------------------------------------------------------- 02 human model
NB2 = [
    md(r"""
# 02 · Human model: knee-torque demand and the required tendon force

Section II-B of the paper sizes the device from the knee torque a person needs in a loaded squat
(20 kg in the hands), found by sweeping a sagittal link model through the ankle, knee and hip
ranges; section III-B estimates the same torque online from IMU angles and a force plate
(eqs. 9–14). This notebook shows

1. the **angle conventions** (ADA, KFA, HFA) on the link model;
2. the **knee torque over the workspace** and why its maximum sits at the heel limit;
3. the **workspace scan** and the required tendon force F = τ/L_a for the reference design, for
   de Leva's reference man and for the 1.89 m, 100 kg subject of the experiments, beside the
   paper's 323.9 N, and why they differ;
4. the **online estimator** recovering the static model's torque;
5. the **URDF / Pinocchio** gravity cross-check (if pinocchio is installed).
"""),
    code(SETUP + '''
from exodesign import human as h
from exodesign.design import load_design
from exodesign.plots import plot_posture

design = load_design(ROOT / "designs" / "exo-muscle-paper.json")
ref_man = h.Subject(1.741, 73.0, "M")        # de Leva's reference stature
big = h.Subject(1.89, 100.0, "M")            # the subject of the paper's experiments
for s in (ref_man, big):
    print(f"{s.sex} {s.height_m:.3f} m {s.mass_kg:.0f} kg: shank {s.segment('shank').length_m*1e3:.0f} mm, "
          f"thigh {s.segment('thigh').length_m*1e3:.0f} mm, foot {s.segment('foot').length_m*1e3:.0f} mm, "
          f"support heel..toe {s.heel_x_m*1e3:+.0f}..{s.toe_x_m*1e3:+.0f} mm from the ankle")'''),
    md(r"""
## Angle conventions

Sagittal plane, x anterior, z up, foot flat. Link directions are measured from the vertical:
the shank leans by −ADA (ADA 0 to −40°, negative = knee ahead of the ankle), the thigh by −ADA − KFA
(KFA 0–145°), the trunk by −ADA − KFA + HFA (HFA −15 to 125°, flexion leans the trunk forward).
All zero is upright standing. The upper body is one rigid posture (arms down, elbows at 90°, the
payload held in front). The centre of pressure (CoP) is the ground projection of the whole-body
centre of mass; a posture counts only if the CoP lies between heel and toe.
"""),
    code('''
poses = [("upright", 0, 0, 0), ("paper's worst pose", -30, 50, 14), ("Fig. 7b: ADA -30, KFA 90", -30, 90, 60)]
fig, axs = plt.subplots(1, 3, figsize=(13, 5.5))
for ax, (name, a, k, hh) in zip(axs, poses):
    plot_posture(big, rad(a), rad(k), rad(hh), ax)
    ax.set_title(f"{name}\\n" + ax.get_title(), fontsize="medium")
    ax.get_legend().remove()
    ax.set_xlim(-0.45, 0.65)
handles, labels = axs[0].get_legend_handles_labels()
fig.legend(handles, labels, loc="lower center", ncol=6, fontsize="small")
plt.tight_layout(rect=(0, 0.07, 1, 1))'''),
    md(r"""
## Knee torque over the workspace

For each (ADA, KFA), HFA is swept from 125° to −15°, which moves the CoP from the toes to the heel
(the paper: "HFA was varying from 125° to −15° to move the COP from the heel to the toe limit").
The left plot is one such sweep: the knee torque rises as the CoP moves back, and the largest
balanced value is at the heel limit. The map on the right is that largest value for every (ADA,
KFA), per leg, for the 1.89 m subject.
"""),
    code('''
hfa = rad(np.linspace(125, -15, 281))
st = h.statics(big, rad(-30), rad(90), hfa)
fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 4))
ok = st.cop_inside
a0.plot(deg(hfa), st.knee_torque, color="0.7", label="all HFA")
a0.plot(deg(hfa[ok]), st.knee_torque[ok], "C0", lw=2, label="CoP inside the support")
a0b = a0.twinx(); a0b.plot(deg(hfa), st.cop_x*1e3, "C1--", lw=1); a0b.set_ylabel("CoP x [mm]", color="C1")
a0b.axhline(st.x_heel*1e3, color="C1", lw=0.5); a0b.axhline(st.x_toe*1e3, color="C1", lw=0.5)
a0.set_xlabel("hip flexion HFA [deg]"); a0.set_ylabel("knee torque per leg [N m]"); a0.legend(fontsize="small")
a0.set_title("ADA -30, KFA 90 deg: HFA sweep")
ada_g, kfa_g = rad(np.arange(-40, 0.1, 1.0)), rad(np.arange(0, 145.1, 1.0))
tau_map, bal = h.torque_map(big, ada_g, kfa_g)
im = a1.pcolormesh(deg(kfa_g), deg(ada_g), np.where(bal, tau_map, np.nan), shading="auto", cmap="viridis")
plt.colorbar(im, ax=a1, label="max balanced knee torque per leg [N m]")
a1.set_xlabel("knee flexion KFA [deg]"); a1.set_ylabel("ankle dorsiflexion ADA [deg]")
a1.set_title("1.89 m, 100 kg, 20 kg payload")
plt.tight_layout()
i, j = np.unravel_index(np.argmax(np.where(bal, tau_map, -np.inf)), tau_map.shape)
print(f"largest knee torque per leg: {tau_map[i, j]:.1f} N m at ADA {deg(ada_g[i]):.0f}, KFA {deg(kfa_g[j]):.0f} deg")'''),
    md(r"""
## Workspace scan and the required tendon force

`scan_workspace` runs the whole grid (41 ADA × 146 KFA × 141 HFA, 1° steps) and divides the largest
balanced torque at each KFA by the device's moment arm L_a(KFA), here the exact table of the
reference design. The paper reports a maximum of **323.9 N at ADA −30°, KFA 50°, HFA 14°** for a
subject it does not describe.
"""),
    code('''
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
    a1.plot(design.theta_deg, sc.force_N, label=label)
    # the same model at the paper's own worst pose
    tp = float(h.knee_torque(s, *rad(PAPER_POSE)))
    lp = float(np.interp(PAPER_POSE[1], design.theta_deg, la))
    print(f"{'':22s} at the paper's pose: {tp:.1f} N m per leg -> {tp / lp:.1f} N (L_a = {lp*1e3:.1f} mm)")
a1.plot(PAPER_POSE[1], PAPER_F, "k*", ms=14, label="paper: 323.9 N")
a0.set_xlabel("knee flexion [deg]"); a0.set_ylabel("max balanced knee torque per leg [N m]"); a0.legend()
a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("required tendon force [N]"); a1.legend()
a1.axhline(400, color="r", lw=0.8, ls="--"); a1.text(2, 420, "actuator 400 N", color="r", fontsize="small")
plt.tight_layout()
big_scan = scans["1.89 m, 100 kg"]
print(f"1.89 m subject: max required force {big_scan.max_force_N:.0f} N = {big_scan.max_force_N / PAPER_F:.1f} x the paper's 323.9 N")'''),
    md(r"""
### Why this is 5–8 times the paper's number (and why nothing is tuned)

* **Where the two models agree.** At the paper's own worst pose (ADA −30°, KFA 50°, HFA 14°) this
  model needs a few tens of N m per leg and a few hundred newtons, close to the 323.9 N × 70.8 mm
  ≈ 23 N m the paper implies (printed above). The segment data and the statics are not the issue.
* **Where the maximum is.** Here the maximum is always at the *heel* limit of the CoP, with the
  knee as far forward as the ankle allows (ADA −40°) and the trunk leaning back (HFA near −15°):
  the knee torque is then about half the body weight times the horizontal distance from the heel
  to the knee, 150–210 N m per leg, in line with measured knee moments in loaded squats. At HFA 14°
  the paper's pose puts the CoP near the *toes* in this model, so the paper's search did not reach
  the heel-limit postures at KFA 60–90°: its hip-angle convention or its set of postures differs
  (its Fig. 10 quotes HFA −40° and −70°, outside its own −15..125° range, which suggests a trunk
  inclination rather than a thigh–trunk angle; reading HFA that way does not lower the maximum).
* **Smaller effects.** The heel position under the ankle (an assumption, 25 % of the foot length:
  15–30 % moves the maximum by −5 % to +2 %); one leg versus two (a lumped Pinocchio chain gives
  both legs' torque, double ours); the fixed upper-body posture and where the payload is held
  (without the payload the 1.89 m subject still needs about 2070 N).

The model is **not** tuned to 323.9 N: the consequence for the design (the 400 N actuator and the
belt cannot deliver 100 % assistance in deep loaded squats) is taken up in notebook 03.
"""),
    md(r"""
## Online knee-torque estimator (eqs. 9–14)

The controller cannot run the link model: it sees the IMU angles (ADA θ_ad, inversion θ_ai, KFA
θ_kf) and a force plate (total vertical ground reaction F_gr and the CoP). Eqs. 9–14 take the
moment of the ground reaction about the knee and remove the weight moments of the calf, the foot
and the device. Fed with the static model's own ground reaction and CoP, the estimate must return
the static model's knee torque. The printed form of eqs. 9, 12 and 13 has sign slips (documented in
`exodesign.estimator`); the equilibrium form is what the controller uses, the printed one is shown
for comparison. The "+0.85 kg device" column feeds the same ground reaction with the calf module's
mass switched on, so it shows the size of the device term (eq. 10) alone.
"""),
    code('''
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
      f"of the weight on it, right knee {float(side.tau_k):.1f} N m")'''),
    md(r"""
## URDF and Pinocchio cross-check

`exodesign.human.to_urdf` writes the same link model as a URDF (root link `foot`, joints `ankle`,
`knee`, `hip`; both legs lumped into one chain), as the paper did. Pinocchio's generalised gravity
at the knee joint must be twice the per-leg knee torque of the numpy model.
"""),
    code('''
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
    print(f"Pinocchio vs numpy over 100 random postures: max |g_knee/2 - tau| = {np.max(np.abs(g_knee / 2 - tau)):.2e} N m")'''),
]

# ---------------------------------------------------------------------------- 03 sizing
NB3 = [
    md(r"""
# 03 · Sizing the chain for a person: tissue, optimization, fits, elastic element

The paper tuned Table I by hand "to ensure that the semi-rigid chain can keep clearance with the
human tissue … the device can be worn by persons of different body sizes". exodesign does it by
optimization. This notebook, for a 1.89 m, 100 kg man (the subject of the paper's experiments):

1. the **knee tissue model** (capsules scaled from ANSUR II) at several knee angles;
2. the **paper's Table I design checked against that tissue**: it is infeasible, and why;
3. the **optimized design** (CasADi/IPOPT, multistart) beside the scaled Table I baseline;
4. **torque capacity against demand**, and the **required-force map**;
5. the **Pareto trade-off** between how far the chain may stand off the leg and the peak force;
6. the **eq. 6 form fit** of the optimized moment arm and the **eq. 8 belt**: the 38 N m claim,
   tendon travel and pulley rotation.
"""),
    code(SETUP + '''
import exodesign as ex
from exodesign.design import load_design
from exodesign.human import Subject
from exodesign.tissue import knee_tissue, check_design_clearance, signed_distance
from exodesign import optimize as opt
from exodesign import plots

paper = load_design(ROOT / "designs" / "exo-muscle-paper.json")
subject = Subject(1.89, 100.0, "M")
tissue = knee_tissue(subject.height_m, subject.sex)
print("tissue measures (ANSUR II line for 1.89 m, M): " +
      ", ".join(f"{k} {v*1e3:.0f} mm" for k, v in tissue.measures_m.items()))
print(f"kneecap front {tissue.knee_front_m*1e3:.1f} mm anterior of the knee centre")'''),
    md(r"""
## The knee tissue model

Sagittal plane, knee frame (on the calf, origin at the knee centre). The tissue is a union of
capsules: the patella, the distal femur (a circle about O, the knee front in deep flexion), the lower
and upper thigh (which turn with the knee), the tibial tuberosity and the shin (fixed to the calf).
Sizes come from ANSUR II regression lines on stature (lower-thigh and calf circumference, thigh
circumference, knee height); capsule distances are analytic, so IPOPT gets exact derivatives and
shapely checks the final design on the outline. The model was not fitted to Table I.
"""),
    code('''
fig, ax = plt.subplots(figsize=(7, 7))
plots.plot_tissue(tissue, rad([0, 45, 90, 145]), ax)
ax.set_xlim(-0.5, 0.25); ax.set_ylim(-0.3, 0.5)'''),
    md(r"""
## Table I on a 1.89 m leg

`check_design_clearance` routes the reference design (Table I with the calibrated attachment) every
1° and measures the distance of the formed chain A..E and of the free tendon D–E to the tissue,
analytically and with shapely.
"""),
    code('''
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
plots.plot_tissue(tissue, rad([0, rep.theta_at_min_deg, 90]), a1, profile=paper.profile, attachment=paper.attachment)
a1.set_xlim(-0.45, 0.25); a1.set_ylim(-0.2, 0.5)
plt.tight_layout()'''),
    md(r"""
**Why Table I fails here.** The calibration that reproduces eq. 6 puts the Bowden termination D at
c3 = 0.45 m above the knee (the upper bound of the plausible range), c4 ≈ 78 mm in front of the knee
axis. On this thigh that point is only a few millimetres (printed above) off the skin of the
*upper* thigh, which is thicker than the lower thigh near the knee. The free tendon starts at D
practically on the skin, and in early flexion (from a few degrees to about 50°, worst near 26°) the
straight line from D down to the chain cuts into the upper thigh's front surface: the minimum
clearance is about −4 mm, the tendon pressing into the tissue, against a 10 mm margin. The formed
chain itself also comes within about 6 mm of the knee near 28°. Nothing is wrong with eq. 1 as a
curve: Table I was tuned by hand on the paper's own lower-limb model and with a D placement the paper
does not publish, and eq. 6 (which the calibration matches) asks for a tendon coming from high up a
slim thigh. The tissue model is not adjusted to make it pass; the optimizer below chooses the
profile and D for this person instead.
"""),
    md(r"""
## Optimizing the design for the 1.89 m subject

`optimize_design` solves, with CasADi Opti and IPOPT on the exact CasADi routing: minimise the peak
required tendon force over the knee range (plus a mean-force term, because the peak alone is
degenerate), subject to ≥ 10 mm clearance at every KFA, the chain within 50 mm of the skin
(protrusion), C0/C1 at B by construction, A below the knee and the chain fully formed at 145°.
Eight starts (Table I scaled to the subject, plus seeded perturbations) show how repeatable the
optimum is; the best is checked densely with the NumPy geometry and shapely.
"""),
    code('''
t0 = time.perf_counter()
res = opt.optimize_design(subject)
print(f"optimize_design: {time.perf_counter() - t0:.1f} s, success {res.success}, status {res.status}, "
      f"{res.iterations} iterations (best start)")
print(f"{'start':>6s} {'status':26s} {'peak force [N]':>14s} {'iter':>5s} {'time [s]':>9s}")
for i, s in enumerate(res.starts, 1):
    print(f"{i:6d} {s.status:26s} {s.peak_force_N:14.1f} {s.iterations:5d} {s.seconds:9.2f}")
n0 = res.options["n_starts"]
pk = np.array([s.peak_force_N for s in res.starts[:n0] if s.success])
print(f"multistart spread of the peak force over {pk.size}/{n0} converged starts: {pk.min():.1f} .. {pk.max():.1f} N "
      f"({(pk.max() - pk.min()) / pk.min() * 100:.2f} %)")
if len(res.starts) > n0:
    print(f"rows {n0 + 1}..{len(res.starts)} are refinements: the dense 1-deg check found the 5-deg NLP grid slightly "
          f"over a limit, so the limits were tightened and the optimum re-solved -> {res.starts[-1].peak_force_N:.1f} N")'''),
    code('''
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
fig, axs = plt.subplots(1, 3, figsize=(15, 5))
for ax, a in zip(axs, (0, 60, 145)):
    plots.plot_tissue(tissue, rad(a), ax, profile=res.profile, attachment=res.attachment)
    ax.set_title(f"optimized design, KFA {a} deg"); ax.set_xlim(-0.45, 0.25); ax.set_ylim(-0.2, 0.5)
plt.tight_layout()'''),
    md(r"""
The optimized design clears the tissue by at least the 10 mm margin everywhere, where the scaled
Table I comes within 1–2 mm of the thigh and stands about 70 mm off the leg. The optimized chain
keeps within the 50 mm protrusion limit and still needs a little less peak force.
Both need far more than the 400 N the actuator gives at 100 % assistance (notebook 02 explains the
demand), so the figure that matters for a user is the **deliverable assistance**: the largest
fraction P of the knee-torque demand that the drive (min of the 400 N actuator and the belt at 200 %
elongation) can cover at every knee angle. In the force map, the dark upper-right corner has no
balanced posture (deep knee flexion with the shank nearly upright cannot keep the CoP over the
feet), so no force is needed there; the cyan contour is the actuator's 400 N and the star the
worst pose.
"""),
    code('''
fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 4.2))
plots.plot_capacity(ev.theta_deg, ev.capacity_Nm, ev.demand_Nm, a0, assist=ev.max_assist_fraction)
a0.plot(base.theta_deg, base.capacity_Nm, ":", label="capacity, scaled Table I"); a0.legend(fontsize="small")
a0.set_title(f"capacity vs demand: {ev.max_assist_fraction*100:.0f} % assistance deliverable")
ada, kfa, F = opt.required_force_map(subject, res.profile, res.attachment)
i, j = np.unravel_index(np.argmax(F), F.shape)
plots.plot_force_map(ada, kfa, F, a1, worst=(deg(ada[i]), deg(kfa[j])), limit_N=opt.ACTUATOR_FORCE_N)
a1.set_title("required tendon force at 100 % (optimized)")
plt.tight_layout()
print(f"drive capacity {opt.force_capacity_N():.1f} N; max required {F.max():.0f} N at ADA {deg(ada[i]):.0f}, KFA {deg(kfa[j]):.0f} deg")
print(f"fraction of the (ADA, KFA) map within 400 N at 100 %: {np.mean(F <= 400)*100:.0f} %")'''),
    md(r"""
## The designer's trade-off: protrusion against peak force

The peak force is roughly the knee torque near 90° divided by (knee radius + protrusion): a chain
that stands further off the leg gives a longer lever and needs less tendon force, but it is bulkier,
catches on things and sits less well under clothes. The protrusion limit is therefore the knob a
designer chooses on. Below, the optimum is recomputed for 30, 40 and 60 mm (2 starts each); the
50 mm point is the 8-start optimum above. Every point is feasible (≥ 10 mm clearance).
"""),
    code('''
t0 = time.perf_counter()
par = opt.pareto_protrusion(subject, [0.03, 0.04, 0.06], n_starts=2)
print(f"pareto_protrusion, 3 limits x 2 starts: {time.perf_counter() - t0:.1f} s")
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
ax.set_title("protrusion limit vs optimal peak force (1.89 m, 100 kg)")'''),
    md(r"""
## Eq. 6 form of the optimized moment arm

The controller of the paper uses a degree-5 polynomial in KFA (degrees), eq. 6. The same form is
fitted (CasADi least squares) to the optimized design's exact moment-arm table; it reports its own
error. (The exact geometry is fast enough for the control loop anyway, notebook 01.)
"""),
    code('''
from exodesign.fitting import fit_moment_arm_poly
fit = fit_moment_arm_poly(ev.theta_deg, ev.moment_arm_m, degree=5)
print("L_a(theta_deg) = " + " ".join(f"{c:+.4e}*th^{5 - i}" for i, c in enumerate(fit.coefficients)) + "   [m]")
print(f"eq. 6 fit error: RMS {fit.rms_error_m*1e3:.3f} mm, max {fit.max_error_m*1e3:.3f} mm")
ax = plots.plot_moment_arm(ev.theta_deg, ev.moment_arm_m, label="optimized, exact", poly_deg=fit.coefficients,
                           reference={"scaled Table I": base.moment_arm_m})
ax.set_title("moment arm: optimized design, its eq. 6 fit, the paper's eq. 6")'''),
    md(r"""
## The elastic element (eq. 8, Type-1 belt)

Eq. 8 gives the belt's elongation Y (a fraction of its unstretched length l0; 2.0 = 200 %, its
recommended limit) against the tension F. Inverting it at Y = 200 % gives the belt's force
capacity; times the moment arm that is the largest assistive torque, which the paper quotes as
"up to 38 N m at KFA 145°". The actuator must also wind in the tendon's length change over the knee
range plus the belt's stretch, on a 22.5 mm pulley (eq. 17). l0 = 55 mm is an assumption (the paper
gives it only for the Type-3 belt).
"""),
    code('''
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
Fs, Ys = el.type1_samples()
Fg = np.linspace(0, F_max, 200)
fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 3.8))
a0.plot(Ys*100, Fs, ".", ms=3, label="shipped samples of eq. 8"); a0.plot(belt.elongation(Fg)*100, Fg, label="eq. 8")
a0.axvline(200, color="r", ls="--", lw=0.8); a0.set_xlabel("elongation [%]"); a0.set_ylabel("tension [N]"); a0.legend()
a1.plot(paper.theta_deg, t_ref, label="reference design"); a1.plot(ev.theta_deg, el.max_assist_torque(belt, ev.moment_arm_m), label="optimized 1.89 m")
a1.plot(145, 38, "k*", ms=12, label="paper: 38 N m"); a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("max assistive torque [N m]")
a1.legend(); plt.tight_layout()'''),
]

# ---------------------------------------------------------------------------- 04 fabrication
NB4 = [
    md(r"""
# 04 · Fabrication: printable chain elements and the locked assembly

Section II-A: "the designed continuous guiding route is represented by a modular designed
semi-rigid chain … five basic elements … The routing groove of each element represents a segment
of the guiding route". `exodesign.mesh.export_chain` splits the eq. 1 route from A to C into five
elements of equal arc length, builds them with manifold3d (extrusions and booleans, pin hinges,
contact faces that lock exactly where the groove segments line up into the profile) and writes STL
files in millimetres plus the locked assembly. Everything here goes to a temporary directory, never
into the repository.
"""),
    code(SETUP + '''
import tempfile
import trimesh, shapely
from IPython.display import Image, display
from exodesign.design import load_design
from exodesign.fabrication import export_kit, ASSEMBLY_NAME
from exodesign.plots import chain_preview

design = load_design(ROOT / "designs" / "exo-muscle-paper.json")
prof = design.profile
tmp = tempfile.TemporaryDirectory(prefix="exodesign_cad_")
t0 = time.perf_counter()
report = export_chain(prof, tmp.name, preview=chain_preview)   # the preview renderer comes from exodesign.plots
print(f"export_chain: {time.perf_counter() - t0:.1f} s (build and mesh {report.seconds:.1f} s) into a temporary directory")
print("files:", ", ".join(p.name for p in report.files.values()))'''),
    md(r"""
## Preview

Left: the five elements, each in its own chord frame with the groove opening upwards (filled: the
section at the groove mid-plane, dashed: an outer knuckle). Right: the locked assembly sectioned at
z = 0 in the profile frame, with eq. 1 drawn over it.
"""),
    code('''display(Image(filename=str(report.files["preview"])))'''),
    md(r"""
## Export report

Volumes, watertightness (closed, consistently wound, positive volume), the thinnest wall measured
on each element against the printable minimum, and the locking angles: the turning angle between
neighbouring segments' chords, i.e. how far each joint rotates between a straight chain and the
locked profile.
"""),
    code('''
print(report.summary())
print(f"all meshes watertight: {all(report.watertight.values())}")
print(f"sum of locking angles: {sum(report.locking_angles_deg):.2f} deg; "
      f"free fold from the locked pose: {report.free_fold_deg:.0f} deg")
for name, (lo, hi) in report.bbox_mm.items():
    print(f"{name:24s} bbox {hi[0]-lo[0]:6.1f} x {hi[1]-lo[1]:6.1f} x {hi[2]-lo[2]:5.1f} mm")'''),
    md(r"""
## The groove bottom against eq. 1

The locked assembly sits in the profile frame of eq. 1 (mm, groove mid-plane at z = 0). Slicing it
at z = 0 with trimesh gives its cross-section; the eq. 1 curve must lie on the section's boundary
(the groove bottom) to within 0.2 mm, and no material may lie on the tendon side. Near x_b the
groove closes Table I's 0.52 mm step with a short riser, the only place the bottom is not on eq. 1.
"""),
    code('''
# export_chain's preview switches matplotlib to the Agg backend; switch the notebook back to inline
%matplotlib inline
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
plt.tight_layout()'''),
    code('''tmp.cleanup()  # nothing is left behind'''),
]

# ---------------------------------------------------------------------------- 05 control
NB5 = [
    md(r"""
# 05 · Tuning the tendon-force controller (eqs. 15-19)

The controller of section III-C turns the estimated knee torque into a tendon force reference
(eq. 15, $F_{ref} = \tau_k P / L_a(\theta_{kf})$), converts it into a pulley angle through the
belt model (eq. 17, feedforward $\theta_{ff} = Y(F_{ref})\, l_0 / R_p$) and closes a PI loop on
the belt elongation (eqs. 18-19). `exodesign.control.TendonForceController` implements it on a
design's tables; `exodesign.control.simulate` closes the loop on a simple plant (a first-order
actuator position loop; the belt stretches by the pulley travel minus the tendon path change).
Here: a squat with a 10 kg payload, the reference design, and the paper's 15 % assistance.
"""),
    code(SETUP + """
from exodesign.control import TendonForceController, simulate
from exodesign.design import load_design
from exodesign.human import Subject, knee_torque

design = load_design(ROOT / "designs" / "exo-muscle-paper.json")
subject = Subject(1.89, 100.0, "M")
dt = 1e-3
t = np.arange(0.0, 4.0, dt)
kfa = rad(45.0) * (1 - np.cos(np.pi * t / 2.0))            # 0 -> 90 -> 0 deg in 4 s
ada, hfa = -kfa / 3.0, 0.8 * kfa                          # a plausible squat posture
tau = knee_torque(subject, ada, kfa, hfa, payload_kg=10.0)  # per leg [N m]
print(f"squat: KFA up to {deg(kfa.max()):.0f} deg, knee torque up to {tau.max():.1f} N m per leg")"""),
    md(r"""
## Feedforward alone, and with the PI loop

The feedforward assumes the tendon path does not change. It does: as the knee flexes the path
over the chain lengthens (by ~0.2 m over 0-145 deg for this design), which stretches the belt by
that much more, and on the way back slackens it. In the simulation the belt is set slack at full
extension and the actuator knows nothing of the knee, so only the feedback can correct that;
feeding the exact path change forward (`path_feedforward=True`, an extension beyond the paper)
leaves the PI loop little to do.
"""),
    code("""
pi = simulate(TendonForceController(design, assist=0.15, kp=1.0, ki=100.0, dt=dt), t, tau, kfa)
ff = simulate(TendonForceController(design, assist=0.15, kp=0.0, ki=0.0, dt=dt), t, tau, kfa)
pf = simulate(TendonForceController(design, assist=0.15, dt=dt, path_feedforward=True), t, tau, kfa)
print(f"RMS force error, feedforward + PI: {pi.rms_error_N:.2f} N; feedforward only: {ff.rms_error_N:.2f} N; "
      f"with the path feedforward: {pf.rms_error_N:.2f} N")
fig, ax = plt.subplots(figsize=(9, 3.5))
ax.plot(t, pi.force_ref_N, "k-", lw=1, label="F_ref (eq. 15)")
ax.plot(t, pi.force_N, label="belt force, feedforward + PI")
ax.plot(t, pf.force_N, ":", label="belt force, + path feedforward")
ax.plot(t, ff.force_N, "--", label="belt force, feedforward only")
ax.set_xlabel("time [s]"); ax.set_ylabel("tendon force [N]"); ax.legend()"""),
    md(r"""
## Gains

A small sweep of the PI gains on the same squat (20 ms actuator lag): the integral term removes
the path-change offset and too little of it leaves a lag; the proportional term mostly speeds up
the transient.
"""),
    code("""
print(f"{'kp':>5} {'ki [1/s]':>9} {'RMS error [N]':>14}")
grid = [(0.0, 0.0), (0.5, 0.0), (0.5, 20.0), (1.0, 50.0), (1.0, 100.0), (2.0, 200.0)]
errs = []
for kp, ki in grid:
    r = simulate(TendonForceController(design, assist=0.15, kp=kp, ki=ki, dt=dt), t, tau, kfa)
    errs.append(r.rms_error_N)
    print(f"{kp:5.1f} {ki:9.1f} {r.rms_error_N:14.2f}")
kp, ki = grid[int(np.argmin(errs))]
print(f"best gains of the sweep: kp = {kp}, ki = {ki} 1/s")"""),
    md(r"""
## Which moment arm in the loop?

The paper used the eq. 6 polynomial in the controller because solving eq. 4 online could add
latency. The exact geometry costs about 11 µs per step here (`Route`'s scalar fast path), so the
choice is free; the lines below show what the eq. 6-form fit costs in force accuracy.
"""),
    code("""
import timeit
ref = {}
for src in ("exact", "table", "poly"):
    c = TendonForceController(design, assist=0.15, moment_arm=src, dt=dt)
    ref[src] = np.array([c.step(float(a), float(b), 0.0).force_ref_N for a, b in zip(tau, kfa)])
    us = min(timeit.repeat(lambda: c.step(100.0, 1.0, 150.0), number=2000, repeat=3)) / 2000 * 1e6
    print(f"L_a from {src:5s}: {us:5.1f} us per step")
print(f"max |F_ref(table) - F_ref(exact)| = {np.max(np.abs(ref['table'] - ref['exact'])):.3f} N")
print(f"max |F_ref(eq. 6 fit) - F_ref(exact)| = {np.max(np.abs(ref['poly'] - ref['exact'])):.3f} N")"""),
]


NOTEBOOKS = {
    "01_geometry.ipynb": NB1,
    "02_human_model.ipynb": NB2,
    "03_sizing.ipynb": NB3,
    "04_fabrication.ipynb": NB4,
    "05_control.ipynb": NB5,
}


def build(name: str, cells) -> nbformat.NotebookNode:
    nb = new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    # deterministic cell ids keep the diffs small
    for i, c in enumerate(nb.cells):
        c["id"] = f"{name.split('_')[0]}-{i:02d}"
    nbformat.validate(nb)
    return nb


def main():
    for name, cells in NOTEBOOKS.items():
        nbformat.write(build(name, cells), HERE / name)
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
