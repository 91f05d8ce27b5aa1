"""Who no size-chart candidate serves, and why: the failing check and where they sit in the survey.

Run: python bench/bench_unserved.py [--sample 600] [--seed 0] [--workers 2] [--old-grid] [--png unserved.png [--force]]

Sizes the prototypes of ``exodesign sizes`` (``--grid-stature``/``--grid-girth``, the command's
defaults; ``--old-grid``: the grid before this study, 3 stature x 2 girth quantiles per sex with
the other measures predicted from stature, BMI 25), checks every candidate on a seeded survey
sample (the checks of ``exodesign check``) and prints

* the share served by no candidate, by the check that fails (``sizes.unserved_reasons``);
* who they are: sex, and the median survey percentile of stature, mass, BMI and the girths;
* the lower-thigh girth window each candidate serves (5th-95th percentile of its served people);
* the coverage of the best K = 1..4 candidates.

With ``--png`` it draws the sample over lower-thigh girth and BMI, by reason, with each
candidate's window. The machine may be shared: the times are wall times.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from exodesign.cli.population import optimizer_default
from exodesign.design import atomic_write
from exodesign.population.anthropometry import person_from_measures
from exodesign.population.executor import open_executor
from exodesign.population.sizes import (UNSERVED_REASONS, best_set, check_candidates, prototype_people,
                                        size_prototypes, unserved_reasons)
from exodesign.population.sizing_task import serves_mask, sizing_options, sweep_task
from exodesign.population.survey import load_population, sample_population

COLUMNS = ("stature_mm", "mass_kg", "lower_thigh_circumference_mm", "thigh_circumference_mm", "calf_circumference_mm")


def old_prototypes(pop, n_stature=3, n_girth=2):
    """The grid before this study: girths at the (j + 1/2)/n quantiles, the rest from stature (BMI 25)."""
    out = []
    for sex in ("F", "M"):
        ppl = [p for p in pop.people if p.sex == sex]
        h = np.array([p.measure("stature_mm") for p in ppl])
        g = np.array([p.measure("lower_thigh_circumference_mm") for p in ppl])
        for qh in (np.arange(n_stature) + 0.5) / n_stature:
            for qg in (np.arange(n_girth) + 0.5) / n_girth:
                out.append(person_from_measures({"sex": sex, "stature_mm": round(float(np.quantile(h, qh))),
                                                 "lower_thigh_circumference_mm": round(float(np.quantile(g, qg))),
                                                 "subject_id": f"old-{sex}-h{qh:.2f}-g{qg:.2f}"}))
    return out


def size_old(pop, ex, slack_m):
    o = sizing_options(max_iter=optimizer_default("max_iter"))
    op = dict(o, margin_m=o["margin_m"] + slack_m, protrusion_max_m=o["protrusion_max_m"] - slack_m)
    protos = old_prototypes(pop)
    rows = dict(ex.run(sweep_task, ((i, (i, p.to_dict(), op)) for i, p in enumerate(protos))))
    return [rows[i] for i in range(len(protos))], o


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grid-stature", type=int, default=1)
    ap.add_argument("--grid-girth", type=int, default=4)
    ap.add_argument("--slack-mm", type=float, default=5.0)
    ap.add_argument("--target-assist", type=float, default=15.0, help="[%%]")
    ap.add_argument("--old-grid", action="store_true")
    ap.add_argument("--png")
    ap.add_argument("--force", action="store_true", help="overwrite the --png file")
    a = ap.parse_args()
    if a.png and Path(a.png).exists() and not a.force:  # before minutes of sizing, not after
        raise SystemExit(f"{a.png} exists; pass --force to overwrite it")
    pop = load_population("ansur2")
    idx = sample_population(pop, sample=a.sample, seed=a.seed)
    t0 = time.perf_counter()
    with open_executor(a.workers) as ex:
        if a.old_grid:
            rows, o = size_old(pop, ex, a.slack_mm / 1000.0)
        else:
            rows, o = size_prototypes(pop, ex, n_stature=a.grid_stature, n_girth=a.grid_girth,
                                      slack_m=a.slack_mm / 1000.0, max_iter=optimizer_default("max_iter"))
        good = [r for r in rows if r["status"] == "ok"]
        t1 = time.perf_counter()
        q = check_candidates(pop, idx, [r["design"] for r in good], ex, payload_kg=o["payload_kg"])
    t2 = time.perf_counter()
    target = a.target_assist / 100.0
    lim = dict(margin_m=o["margin_m"], protrusion_max_m=o["protrusion_max_m"])
    served = serves_mask(q[..., 0], q[..., 1], q[..., 2], target_assist=target, **lim)
    why = unserved_reasons(q[..., 0], q[..., 1], q[..., 2], target_assist=target, **lim)
    n = len(idx)
    print(f"{'old' if a.old_grid else 'new'} grid: {len(good)}/{len(rows)} prototypes sized in {t1 - t0:.0f} s, "
          f"checked on {n} survey subjects (seed {a.seed}) in {t2 - t1:.0f} s (wall, shared machine)")
    un = why != ""
    print(f"served by no candidate: {un.sum()} ({100 * un.mean():.1f} %): " + ", ".join(
        f"{int((why == r).sum())} {r}" for r in UNSERVED_REASONS))
    people = [pop.people[i] for i in idx]
    X = {c: np.array([p.measure(c) for p in people]) for c in COLUMNS}
    X["bmi_kg_m2"] = X["mass_kg"] / (X["stature_mm"] / 1000.0) ** 2
    sex = np.array([p.sex for p in people])
    allX = {c: pop.column(c) for c in COLUMNS}
    allX["bmi_kg_m2"] = allX["mass_kg"] / (allX["stature_mm"] / 1000.0) ** 2
    for r in UNSERVED_REASONS:
        sel = why == r
        if not sel.any():
            continue
        pct = {c: np.median([100.0 * np.mean(allX[c] < v) for v in X[c][sel]]) for c in X}
        print(f"  {r}: {int((sex[sel] == 'F').sum())} F, {int((sex[sel] == 'M').sum())} M; median survey percentile "
              + ", ".join(f"{c} {pct[c]:.0f}" for c in X))
        print("    medians: " + ", ".join(f"{c} {np.median(X[c][sel]):.1f}" for c in X)
              + f"; served people: lower-thigh {np.median(X['lower_thigh_circumference_mm'][~un]):.0f} mm, "
              f"BMI {np.median(X['bmi_kg_m2'][~un]):.1f}")
    g = X["lower_thigh_circumference_mm"]
    print("lower-thigh girth window each candidate serves (5-95 % of its served people) [mm]:")
    for j, r in enumerate(good):
        s = served[:, j]
        lo, hi = np.percentile(g[s], [5, 95]) if s.any() else (np.nan, np.nan)
        print(f"  {r['subject_id']:28s} girth {r['lower_thigh_circumference_mm']:.0f} mm, mass {r['mass_kg']:.1f} kg: "
              f"serves {100 * s.mean():5.1f} %, {lo:.0f}-{hi:.0f} mm")
    print("best K candidates: " + "  ".join(f"K={k} {100 * best_set(served, k)[1] / n:.1f} %" for k in range(1, 5)))
    print(f"survey lower-thigh girth percentiles 1/5/50/95/99: "
          f"{np.percentile(allX['lower_thigh_circumference_mm'], [1, 5, 50, 95, 99]).round(0)} mm")
    if a.png:
        from exodesign.plots import unserved_png

        windows = [np.percentile(g[served[:, j]], [0, 100]) if served[:, j].any() else (np.nan, np.nan)
                   for j in range(len(good))]
        atomic_write(a.png, unserved_png(g, X["bmi_kg_m2"], why, windows, [r["subject_id"] for r in good]),
                     force=a.force)
        print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
