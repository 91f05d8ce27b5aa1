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
# # 08 · The device in OpenSim
#
# Biomechanists simulate assistive devices on their own musculoskeletal models. `exodesign opensim`
# (or `exodesign.interop.export_opensim`) adds the design's tendon to an OpenSim model as a
# `PathActuator` named `exo_tendon` on a `FunctionBasedPath` of the knee coordinate:
#
# * its **length** is the exact path length D..A of the design (eqs. 2-5), a spline through exact
#   values near every 0.5°: OpenSim writes spline knots with 6 significant digits, and the
#   derivative of a spline through rounded lengths misses the moment arm by up to 0.2 mm, so each
#   knot sits at an angle whose exact length has 6 digits (nothing is rounded);
# * its **moment arm** is a spline of the exact moment arm itself, not the derivative of the length
#   spline (`computeMomentArm` returns it); the two agree (the summary prints by how much);
# * its **optimal force** is the actuator limit, the control is in [0, 1] (a tendon only pulls).
#
# The knee coordinate may be positive in flexion (Rajagopal 2016) or negative (gait2392's
# `knee_angle_r`): the export detects the convention from the model's kinematics and says which.
# Without a model it builds a minimal planar leg (thigh, shank, foot; de Leva masses of the design's
# subject). OpenSim runs in its own process (it bundles a casadi that cannot share a process with
# ours). This notebook exports the reference design, reads the file back with OpenSim, compares the
# moment arm and runs a forward simulation. Everything is written to a temporary directory.
#
# With your own model: `exodesign opensim DESIGN.json --out exo.osim --model MODEL.osim
# --coordinate knee_angle_r --thigh femur_r --shank tibia_r`.

# %%
# %matplotlib inline
from pathlib import Path
import math, time, tempfile
import numpy as np
import matplotlib.pyplot as plt

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 100, "axes.grid": True, "grid.alpha": 0.3})
deg, rad = np.degrees, np.radians
from exodesign.design import load_design
from exodesign.interop import export_opensim, inspect_opensim, opensim_available

design = load_design(REFERENCE_DESIGN)
HAVE_OPENSIM = opensim_available()
print(f"opensim installed: {HAVE_OPENSIM}" + ("" if HAVE_OPENSIM else " (pip install -e '.[opensim]'); the cells below skip"))

# %% [markdown]
# ## Export and read back
#
# The export itself reloads the file it wrote and refuses to write it if OpenSim's moment arm is off
# by more than 0.05 mm anywhere in the design's table (0-145°).

# %%
tmp = tempfile.TemporaryDirectory(prefix="exodesign_osim_nb_")
if HAVE_OPENSIM:
    t0 = time.perf_counter()
    exp = export_opensim(design, Path(tmp.name) / "exo_leg.osim")
    print(f"export_opensim: {time.perf_counter() - t0:.2f} s (child process included), OpenSim {exp.opensim_version}")
    print(exp.summary())

# %% [markdown]
# ## OpenSim's moment arm against the design
#
# `computeMomentArm` on the reloaded model, every 0.25° (between the knots too), against the exact
# routing. OpenSim's sign: for a coordinate positive in flexion the tendon's moment arm is negative
# (it pulls the knee towards extension).

# %%
if HAVE_OPENSIM:
    from exodesign.routing import moment_arm, path_length

    th = np.arange(0.0, 145.0 + 1e-9, 0.25)
    s = exp.flexion_sign
    res = inspect_opensim(exp.path, q_rad=s * rad(th))
    ma_os = np.asarray(res["moment_arm_m"])
    ma_ex = moment_arm(design.profile, design.attachment, rad(th))
    L_os, L_ex = np.asarray(res["length_m"]), path_length(design.profile, design.attachment, rad(th))
    err = ma_os - (-s) * ma_ex
    print(f"initSystem: {res['init_system']}; optimal force {res['optimal_force_N']:.0f} N; "
          f"coordinate range {deg(res['range_rad'][0]):.0f}..{deg(res['range_rad'][1]):.0f} deg")
    print(f"max |OpenSim moment arm - (-s) l_a| over {th.size} angles: {np.max(np.abs(err))*1e3:.4f} mm")
    print(f"max |OpenSim path length - exact| : {np.max(np.abs(L_os - L_ex))*1e6:.2f} um")
    for a in (0, 30, 60, 90, 120, 145):
        k = int(np.argmin(np.abs(th - a)))
        print(f"KFA {a:3d} deg: OpenSim moment arm {ma_os[k]*1e3:+8.3f} mm, path length {L_os[k]*1e3:7.2f} mm")
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 3.8))
    a0.plot(th, -s * ma_os * 1e3, lw=2, label="OpenSim computeMomentArm (sign flipped)")
    a0.plot(th, ma_ex * 1e3, "k:", label="exodesign, exact routing")
    a0.set_xlabel("knee flexion [deg]"); a0.set_ylabel("moment arm [mm]"); a0.legend(fontsize="small")
    a0.set_title("the exported actuator's moment arm")
    a1.plot(th, err * 1e3); a1.axhline(0.05, color="r", ls="--", lw=0.8, label="0.05 mm")
    a1.axhline(-0.05, color="r", ls="--", lw=0.8)
    a1.set_xlabel("knee flexion [deg]"); a1.set_ylabel("OpenSim − exact [mm]"); a1.legend(fontsize="small")
    a1.set_title("after a save and a reload")
    plt.tight_layout()

# %% [markdown]
# ## A forward simulation
#
# The minimal leg hangs from a fixed thigh, starting at 60° of flexion; the actuator gets a constant
# excitation for 1 s. Gravity and the tendon both extend the knee; soft stops hold the range.

# %%
if HAVE_OPENSIM:
    print(f"{'excitation':>10s} {'tension [N]':>12s} {'KFA at 1 s [deg]':>17s} {'wall [s]':>9s}")
    for u in (0.0, 0.25, 0.5):
        sim = inspect_opensim(exp.path, simulate_s=1.0, excitation=u, q0_rad=s * rad(60.0))["simulation"]
        print(f"{u:10.2f} {sim['tension_end_N']:12.1f} {s * deg(sim['q_end_rad']):17.2f} {sim['wall_s']:9.3f}")
    print(f"simulated to t = {sim['final_time_s']:.3f} s")

# %%
tmp.cleanup()  # nothing is left behind
