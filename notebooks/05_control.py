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
# # 05 · The tendon-force controller in closed loop (eqs. 9-19, Fig. 10)
#
# The controller of section III-C turns the estimated knee torque into a tendon force reference
# (eq. 15, $F_{ref} = \tau_k P / L_a(\theta_{kf})$), converts it into a pulley angle through the belt
# model (eq. 17) and closes a PI loop on the belt elongation (eqs. 18-19). Here it runs against a
# simulated device that is **not** its own model (`exodesign.control.Plant`): a belt 10 % stiffer than
# eq. 8 with hysteresis, Bowden play and friction, the chain's capstan friction 1.2 times the paper's
# (85 % at 100°, which the controller assumes), the chain strapped on 1 mm off its designed place,
# sensor noise, bias and delay, and a speed- and torque-limited actuator that feels its load. The knee
# torque comes from the estimator (eqs. 9-14), scaled from a stature 1 cm off the person's, fed with the
# IMU and force-plate signals of the paper's three motion cycles, synthesized with the human model for
# the paper's subject (1.89 m, 100 kg).
#
# Runs as a notebook or as `python notebooks/05_control.py`.

# %%
import math

import matplotlib.pyplot as plt
import numpy as np

import exodesign as ex
from exodesign.control import (CHAIN_MU, CYCLES, FAULT_KINDS, Fault, Plant, PlantRun, firmware_tables, simulate)
from exodesign.design import load_design

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

design = load_design(REFERENCE_DESIGN)
DEG = math.pi / 180

# %% [markdown]
# ## Which way the path goes
#
# The moment arm is $L_a = dL/d\theta$ (virtual work), positive: flexing the knee **lengthens** the
# tendon path over the chain. With the pulley held, the belt (slack at 0°) is stretched by that much.

# %%
th = np.linspace(0.0, 90.0, 901) * DEG
run = PlantRun(Plant.ideal(), design.profile, design.attachment, th, 1e-3)
run.stalled = True  # the pulley held
for k in range(th.size):
    run.step(k, 0.0)
L = ex.path_length(design.profile, design.attachment, np.array([0.0, 90 * DEG]))
print(f"path change 0 -> 90 deg: {(L[1] - L[0]) * 1e3:.2f} mm; belt elongation with the pulley held: "
      f"{run.elongation * 100:.1f} % (l0 = {Plant().belt_l0_m * 1e3:.0f} mm)")
print(f"chain friction: mu = {CHAIN_MU:.4f} from the paper's 85 % at 100 deg of wrap "
      f"(the controller's; the simulated device has {Plant().chain_mu:.4f})")

# %% [markdown]
# ## The squat at 15 %, three controllers
#
# The paper's eqs. 16-19 leave the path change to the PI loop. Paying it out in feedforward
# (`path_feedforward`) removes most of the force error; the load cell sits before the chain, so the
# chain's friction shows only in the torque at the knee, which the capstan feedforward
# (`friction_compensation`) brings in. Targets of issue 10: force RMS <= 3 %, torque RMS <= 5 %.

# %%
variants = {
    "paper (eqs. 16-19)": dict(path_feedforward=False, friction_compensation=False),
    "+ path feedforward": dict(friction_compensation=False),
    "+ path and friction feedforward": dict(),
}
print(f"{'controller':34s} {'force rms [%]':>14s} {'torque rms [%]':>15s}")
squat = {}
for label, opts in variants.items():
    squat[label] = r = simulate(design, "squat", 0.15, 0.0, controller=opts)
    print(f"{label:34s} {r.metrics['force_rms_pct']:14.2f} {r.metrics['torque_rms_pct']:15.2f}")

# %%
from exodesign.plots import plot_run  # noqa: E402

fig, axes = plt.subplots(6, 1, figsize=(9, 13), sharex=True)
plot_run(squat["+ path and friction feedforward"], axes)

# %% [markdown]
# ## The three cycles of Fig. 10, with and without the 10 kg payload

# %%
runs = {}
print(f"{'cycle':6s} {'payload':>8s} {'tau_k min':>10s} {'tau_k max':>10s} {'force rms [%]':>14s} "
      f"{'torque rms [%]':>15s} {'max belt [%]':>13s}")
for cyc in CYCLES:
    for payload in (0.0, 10.0):
        runs[cyc, payload] = r = simulate(design, cyc, 0.15, payload)
        print(f"{cyc:6s} {payload:6.0f} kg {r.tau_k_Nm.min():10.1f} {r.tau_k_Nm.max():10.1f} "
              f"{r.metrics['force_rms_pct']:14.2f} {r.metrics['torque_rms_pct']:15.2f} "
              f"{r.metrics['max_belt_elongation'] * 100:13.0f}")

# %%
from exodesign.plots import plot_cycles  # noqa: E402

fig = plot_cycles([(runs[cyc, 0.0], runs[cyc, 10.0]) for cyc in CYCLES])
fig

# %% [markdown]
# ## Faults
#
# Each fault is injected at 2.2 s of a squat (knee at 50°, flexing). The controller drops to its safe
# state within one tick of the condition (a stale sensor and a stall need it to last 0.1 s and 50 ms):
# zero force reference, the pulley paying out to the slack position faster than the knee lengthens the
# path (at a bounded speed), latched. A
# stalled motor cannot pay out: the belt then follows the path change, which is what the mechanical
# fuse has to take.

# %%
print(f"{'fault':16s} {'detected as':16s} {'after [ms]':>10s} {'max belt [%]':>13s}")
for kind in FAULT_KINDS:
    r = simulate(design, "squat", 0.15, 0.0, faults=[Fault(kind, 2.2)], duration_s=6.0)
    after = (r.fault_time_s - 2.2) * 1e3 if r.fault_time_s is not None else float("nan")
    print(f"{kind:16s} {str(r.fault_kind):16s} {after:10.0f} {r.metrics['max_belt_elongation'] * 100:13.0f}")

# %% [markdown]
# ## Firmware tables
#
# `exodesign tables DESIGN.json --format c --out DIR` writes what a 1 kHz C loop needs. The moment arm
# is tabulated every 0.5° from the exact geometry:

# %%
tab = firmware_tables(design)
for deg in (0.0, 37.25, 90.0, 144.9):
    print(f"L_a({deg:6.2f} deg): table {tab.moment_arm(deg) * 1e3:.4f} mm")
print(f"design sha256 {tab.design_hash[:16]}..., {len(tab.moment_arm_m)} knee nodes")
