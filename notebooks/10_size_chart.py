# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 10 Size chart: how many chain sizes, which size from a tape measure, and how well it holds on new people
#
# A lab or a manufacturer does not fit one person: it makes K sizes. `exodesign sizes` chooses them
# (`exodesign.population.sizes`, method in its docstring):
#
# 1. **candidates**: prototype people per sex at lower-thigh girths spread over the survey's 1-99 % range
#    (a chain serves a girth window of about 80 mm), with the mass and the other girths that go with
#    that girth, each sized by the optimizer 5 mm inside the margin and the protrusion limit;
# 2. **who is served**: a design serves a person when it clears their tissue by the 10 mm margin,
#    stands at most 50 mm off the skin and delivers the target assistance (the checks of
#    `exodesign check`, which pass within 0.5 mm of the margin and the limit: `serves_mask`);
# 3. **choice**: for each K the K candidates that serve the most people;
# 4. **the tape-measure rule**: lower-thigh-circumference bands -> a size (the band edges placed where
#    one size's window hands over to the next);
# 5. **cross-validation**: the choice and the rule made without a fold of people, counted on it.
#
# Sizing a candidate takes IPOPT 5-15 s, more than this notebook's minute, so the six candidates
# (1 stature x 3 girths per sex) were sized beforehand by `bench/make_size_candidates.py`, the same
# `size_prototypes` the command runs; everything after that (the checks on a seeded sample of the
# ANSUR II survey, the choice, the rule, the cross-validation, the chart file and its API) runs here.
# The sample is small (10 people) so that the checks fit the minute: the shares below are counts of
# 10, not survey figures.

# %%
# %matplotlib inline
import io
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import exodesign
from exodesign.design import Design
from exodesign.plots import size_chart_png
from exodesign.population.anthropometry import person_from_measures
from exodesign.population.executor import LocalExecutor
from exodesign.population.sizes import check_candidates, choose_chart, load_chart, write_chart
from exodesign.population.sizing_task import serves_mask
from exodesign.sizing.evaluate import DENSE_TOL_M
from exodesign.population.survey import load_population, sample_population

# notebooks/data of this checkout (pip install -e)
CANDIDATES = Path(exodesign.__file__).resolve().parent.parent / "notebooks" / "data" / "size_candidates.json"
N, SEED, FOLDS, TARGET = 10, 10, 3, 0.15

# %% [markdown]
# ## The candidates and the sample

# %%
pool = json.loads(CANDIDATES.read_text())
rows = [r for r in pool["rows"] if r["status"] == "ok"]
designs = [Design.from_json_dict(r["design"]) for r in rows]
options = pool["sizing"]
for j, r in enumerate(rows):
    print(f"candidate {j}: {r['subject_id']} ({r['sex']}, stature {r['stature_mm']:.0f} mm, lower thigh "
          f"{r['lower_thigh_circumference_mm']:.0f} mm): peak force {r['peak_force_N']:.0f} N, deliverable assistance "
          f"{100 * r['max_assist_fraction']:.1f} %")
pop = load_population("ansur2")
idx = sample_population(pop, sample=N, seed=SEED)
print(f"sample: {N} of the {len(pop)} ANSUR II subjects, seed {SEED}; criteria: margin {options['margin_m'] * 1e3:.0f} mm, "
      f"protrusion {options['protrusion_max_m'] * 1e3:.0f} mm, assistance >= {100 * TARGET:.0f} %, payload "
      f"{options['payload_kg']:g} kg")

# %% [markdown]
# ## Who is served by which candidate
# Every candidate on every person of the sample: clearance, protrusion and the deliverable assistance,
# every 1 deg of knee flexion (60 dense checks).

# %%
q = check_candidates(pop, idx, designs, LocalExecutor(1), payload_kg=options["payload_kg"])
served = serves_mask(q[..., 0], q[..., 1], q[..., 2], margin_m=options["margin_m"],
                     protrusion_max_m=options["protrusion_max_m"], target_assist=TARGET)
for i, s in zip(idx, served):
    p = pop.people[i]
    print(f"subject {i:5d} {p.sex}: stature {p.measure('stature_mm'):.0f} mm, lower thigh "
          f"{p.measure('lower_thigh_circumference_mm'):.0f} mm: served by {' '.join('1' if v else '0' for v in s)}")
fail = {"clearance": int((q[..., 0] < options["margin_m"] - DENSE_TOL_M).sum()),
        "protrusion": int((q[..., 1] > options["protrusion_max_m"] + DENSE_TOL_M).sum()),
        "assistance": int((q[..., 2] < TARGET).sum())}
print(f"of the {served.size} pairs {int(served.sum())} serve; failed checks: {fail}")

# %% [markdown]
# ## Coverage against the number of sizes, in sample and cross-validated
# "Best" counts a person served when some chosen size serves them; "rule" when the size the
# tape-measure rule gives them does. Cross-validated: chosen (sizes and rule) on the other folds.

# %%
build = choose_chart(pop, idx, pool["rows"], q, max_sizes=3, target_assist=TARGET, options=options, folds=FOLDS,
                     seed=0, slack_m=pool["prototype_slack_m"])
cov = build.chart["coverage"]
for k, a, c, r, rc in zip(cov["k"], cov["in_sample"], cov["cross_validated"], cov["rule_in_sample"],
                          cov["rule_cross_validated"]):
    print(f"K = {k}: best {round(a * N)}/{N} in sample, {round(c * N)}/{N} cross-validated; rule {round(r * N)}/{N} "
          f"in sample, {round(rc * N)}/{N} cross-validated")
ch = cov["chart"]
print(f"chart of at most 3 sizes: {ch['k']} sizes, best {round(ch['best_in_sample'] * N)}/{N} in sample, rule "
      f"{round(ch['rule_in_sample'] * N)}/{N} in sample ({100 * ch['rule_cross_validated']:.0f} % cross-validated)")

# %% [markdown]
# ## The tape-measure rule
# Lower-thigh circumference bands (one stature band: a chain serves every stature of its girth window),
# their edges the best ones for the sample, found exactly by dynamic programming; the outer edges are the
# survey's range, and anyone beyond them takes the outer band's size. Each band takes the size that
# serves most of its people, with the overall shares as a tie-breaker; on a small sample the rule can
# end up giving fewer sizes than were chosen (the last line of the table says how many).

# %%
rule = build.chart["rule"]
for s in build.chart["sizes"]:
    print(f"{s['name']} = {s['prototype']['subject_id']}, served in sample {round(s['served_in_sample'] * N)}/{N}")
se, ge = rule["stature_edges_m"], rule["lower_thigh_circumference_edges_m"]
print("girth edges [mm]: " + " ".join(f"{1e3 * v:.6f}" for v in ge))
print("stature edges [mm]: " + " ".join(f"{1e3 * v:.6f}" for v in se))
for i, trow in enumerate(rule["table"]):
    print(f"  stature band {i}: " + " ".join(trow))
# the sizes the rule gives (with few people per cell it may give fewer than were chosen)
used = sorted({v for trow in rule["table"] for v in trow})
print(f"the rule gives {len(used)} of the {len(build.chart['sizes'])} sizes: {' '.join(used)}")
png = size_chart_png(se, ge, rule["table"], cov, points=build.points_m)
fig, ax = plt.subplots(figsize=(10, 4.2))
ax.imshow(plt.imread(io.BytesIO(png)))  # the chart.png that exodesign sizes writes
ax.axis("off")
plt.show()

# %% [markdown]
# ## The chart file and its API
# `write_chart` writes what `exodesign sizes` writes (but the figure); `load_chart` reads it back.
# `assign` is the tape-measure rule, `design` the size's record, `serves` the checks of
# `exodesign check` and the assistance target on the assigned size.

# %%
with tempfile.TemporaryDirectory() as tmp:
    write_chart(build, tmp)
    chart = load_chart(Path(tmp) / "chart.json")
    print(f"load_chart: sizes {', '.join(chart.names)}; criteria {chart.criteria}")
    for m in ({"sex": "F", "stature_mm": 1580, "lower_thigh_circumference_mm": 380, "mass_kg": 55.0},
              {"sex": "M", "stature_mm": 1760, "lower_thigh_circumference_mm": 410, "mass_kg": 80.0},
              {"sex": "M", "stature_mm": 1890, "lower_thigh_circumference_mm": 440, "mass_kg": 100.0}):
        person = person_from_measures(m)
        name = chart.assign(person)
        c = chart.check(person)
        print(f"person {m['sex']} {m['stature_mm']} mm, {m['lower_thigh_circumference_mm']} mm, {m['mass_kg']:g} kg: "
              f"{name} ({chart.design(name).name}), serves {chart.serves(person)}: clearance "
              f"{c['min_clearance_m'] * 1e3:.2f} mm, protrusion {c['max_protrusion_m'] * 1e3:.2f} mm, assistance "
              f"{100 * c['max_assist_fraction']:.2f} %")

# %% [markdown]
# Reading the numbers: the in-sample share is what the chart does on the people it was chosen on;
# the cross-validated share is what to expect on new people. With 10 people, one person is 10 %, so
# the two differ by a person or two; run `exodesign sizes --sample 600` for survey figures.
