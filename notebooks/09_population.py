# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 09 Population: a person from measures, the moving knee, robustness to donning
#
# A person is built from any subset of the ANSUR II columns (the rest predicted from
# stature and sex); the robustness Monte Carlo draws donning offsets, the gait2392 knee
# translation and IMU misplacement. Every number printed is checked against an
# independent value. (Sweeps and size charts run from the CLI: `exodesign sweep`,
# `exodesign sizes`; they take minutes.)

# %%
# %matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np

from exodesign.design import load_design
from exodesign.population.anthropometry import person_from_measures, survey_table
from exodesign.population.robustness import draw_perturbations, gait2392_knee, perturbed_moment_arm, robustness
from exodesign.routing import Attachment, moment_arm, path_length

from exodesign.cli import REFERENCE_DESIGN  # designs/exo-muscle-paper.json of this checkout (pip install -e)

design = load_design(REFERENCE_DESIGN)

# %% [markdown]
# ## A person from a tape measure
# Stature, sex and the lower-thigh circumference; the tissue's kneecap front sits at
# 0.42 d_k with d_k = circumference / pi (the tissue model's fraction).

# %%
person = person_from_measures({"sex": "F", "stature_mm": 1650, "lower_thigh_circumference_mm": 420, "mass_kg": 62.5})
front = person.tissue().knee_front_m
print(f"kneecap front {front * 1e3:.2f} mm; 0.42 x 420 / pi = {0.42 * 420 / math.pi:.2f} mm")
assert abs(front * 1e3 - 0.42 * 420 / math.pi) < 1e-9
print("predicted from stature and sex:", ", ".join(person.predicted[:4]), "...")
# the survey's own women of 1640-1660 mm: their mean calf girth against the prediction
sex, _, cols = survey_table()
near = (sex == "F") & (np.abs(cols["stature_mm"] - 1650) <= 10)
pred = person.measure("calf_circumference_mm")
print(f"calf circumference predicted {pred:.0f} mm; the {near.sum()} surveyed women within 10 mm of 1650 mm: "
      f"{cols['calf_circumference_mm'][near].mean():.0f} mm")
assert abs(pred - cols["calf_circumference_mm"][near].mean()) < 10

# %% [markdown]
# ## The moving knee of gait2392
# The tibia origin moves 26 mm along the femur between extension and 120 deg of flexion
# (ty: -0.3963 -> -0.4226 m at the published knots).

# %%
dp, _ = gait2392_knee().displacement(np.array([2.0944]))
print(f"translation at 120 deg: {dp[0, 0] * 1e3:+.1f} mm anterior, {dp[0, 1] * 1e3:+.1f} mm along the femur")
q, v = gait2392_knee().knots["ty"]
lin = v[0] - np.interp(0.0, q, v)  # knot at -120 deg minus the knots' linear interpolation at 0 deg
print(f"published knots: {lin * 1e3:+.1f} mm")
assert abs(dp[0, 1] - lin) < 5e-4

# %% [markdown]
# ## True moment arm = dL/dtheta (virtual work)
# A donning offset and the moving knee: the vectorised arm against a finite difference
# of the exact path length (elliptic integrals), a different computation.

# %%
P, A = design.profile, design.attachment
dD, dA, s = np.array([0.006, -0.008]), np.array([-0.003, 0.004]), person.thigh_length_m / 0.3963
th = np.radians([20.0, 60.0, 100.0])
la = perturbed_moment_arm(P, A, th, dD, dA, s)
fd = []
for t in th:
    L = []
    for tt in (t - 1e-6, t + 1e-6):
        d, _ = gait2392_knee().displacement(np.array([tt]), s)
        att = Attachment(A.c1 - dA[1], A.c2 + dA[0], A.c3 + dD[1] - d[0, 1], A.c4 + dD[0] - d[0, 0])
        L.append(path_length(P, att, np.array([tt]))[0])
    fd.append((L[1] - L[0]) / 2e-6)
for t, a, b in zip(np.degrees(th), la, fd):
    print(f"KFA {t:5.0f} deg: vectorised {a * 1e3:7.3f} mm, dL/dtheta {b * 1e3:7.3f} mm, "
          f"nominal {moment_arm(P, A, np.array([math.radians(t)]))[0] * 1e3:7.3f} mm")
assert np.allclose(la, fd, atol=1e-8)

# %% [markdown]
# ## Robustness Monte Carlo (10 000 samples)

# %%
res = robustness(design, person.subject(), draw_perturbations(10000, 0), thigh_length_m=person.thigh_length_m)
b = res.bands()
for k in (4, 10, 18):
    print(f"KFA {res.theta_deg[k]:5.0f} deg: moment-arm error median {1e3 * b['moment_arm_error_m'][1, k]:+5.1f} mm "
          f"[{1e3 * b['moment_arm_error_m'][0, k]:+5.1f}, {1e3 * b['moment_arm_error_m'][2, k]:+5.1f}], torque error "
          f"median {100 * b['torque_error'][1, k]:+5.1f} % [{100 * b['torque_error'][0, k]:+5.1f}, "
          f"{100 * b['torque_error'][2, k]:+5.1f}]")
# with the knee fixed and no IMU error the torque error is the arm ratio, l_a / L_a,nom - 1
# (wherever there is a torque to assist)
fixed = robustness(design, person.subject(), draw_perturbations(200, 1, imu_half_deg=0.0), moving_knee=False)
need = fixed.demand_Nm > 0
assert np.allclose(fixed.torque_error[:, need], (fixed.moment_arm_m / fixed.nominal_m - 1.0)[:, need], atol=1e-12)
print("fixed knee, no IMU error: torque error = moment-arm ratio - 1 (checked)")

# %%
from exodesign.plots import plot_robustness  # noqa: E402

fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
plot_robustness([res], axes)
plt.tight_layout()
