"""Population benchmarks: moment-arm evaluation rate, sizing time per subject, survey projections.

Run: python bench/bench_population.py [--subjects N] [--workers W] [--samples S] [--convergence]

Prints
* the vectorised perturbed moment-arm rate (donning offsets + moving knee) against the
  plain fixed-knee ``routing.moment_arm`` on the same number of angles, measured in the same
  run (the machine may be shared: compare the ratio, not the absolute figure);
* the sizing time per subject of ``exodesign sweep`` (one start, today's optimize_design) for N
  survey subjects run through the local executor with W workers, and the projections for the
  whole survey (4247 subjects) on this machine and on a 64-core Dask cluster (the per-subject
  time divided over the cores, plus the measured per-task overhead);
* with --convergence, the old table: status and figures of the optimum for statures 1.50-2.00 m.
"""

import argparse
import os
import tempfile
import time
import warnings

import numpy as np

from exodesign.design import default_mass_kg, load_design
from exodesign.human import Subject
from exodesign.optimize import optimize_design
from exodesign.population.executor import LocalExecutor
from exodesign.population.robustness import draw_perturbations, perturbed_moment_arm
from exodesign.population.survey import load_population, sample_population
from exodesign.population.sweep import run_sweep
from exodesign.routing import moment_arm

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def bench_moment_arm(samples: int):
    d = load_design(os.path.join(ROOT, "designs", "exo-muscle-paper.json"))
    th = np.radians(np.arange(0.0, 146.0, 1.0))
    pert = draw_perturbations(samples, 0)
    n = samples * th.size
    perturbed_moment_arm(d.profile, d.attachment, th, pert.dD[:10], pert.dA[:10], 1.0)  # warm caches
    best = {}
    for label, fn in (("fixed knee, routing.moment_arm (baseline)",
                       lambda: moment_arm(d.profile, d.attachment, np.broadcast_to(th, (samples, th.size)))),
                      ("donning + moving knee, perturbed_moment_arm",
                       lambda: perturbed_moment_arm(d.profile, d.attachment, th, pert.dD, pert.dA, 1.0))):
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        best[label] = min(ts)
        print(f"  {label:48s} {n / min(ts) / 1e6:6.2f} M evaluations/s (best of 5, {n} per call, one core)")
    base, pert_t = best.values()
    print(f"  ratio perturbed / baseline time: {pert_t / base:.2f}")


def bench_sizing(subjects: int, workers: int):
    pop = load_population("ansur2")
    idx = sample_population(pop, sample=subjects, seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        ex = LocalExecutor(workers)
        try:
            t0 = time.perf_counter()
            res = run_sweep(pop, idx, os.path.join(tmp, "sweep"), ex)
            wall = time.perf_counter() - t0
        finally:
            ex.close()
    per = np.array([r["seconds"] for r in res.rows])
    cpu = np.array([r["cpu_seconds"] for r in res.rows])
    ok = sum(r["status"] == "ok" for r in res.rows)
    print(f"  {subjects} subjects, {workers} worker(s): wall {wall:.1f} s, {ok}/{subjects} sized; per subject "
          f"{per.mean():.1f} s wall ({per.min():.1f}-{per.max():.1f}), {cpu.mean():.1f} s CPU ({cpu.min():.1f}-"
          f"{cpu.max():.1f}) inside the task")
    overhead = max(wall - per.sum() / workers, 0.0)
    n = len(pop)
    for label, t in (("as measured (shared machine, wall)", per.mean()), ("unshared cores (CPU time)", cpu.mean())):
        here = n * t / workers
        print(f"  whole survey ({n} subjects), {workers} worker(s), {label}: {here / 60:.0f} min projected "
              f"(target 15 min: {'met' if here <= 900 else 'NOT met'})")
    cores = 64
    print(f"  whole survey on a {cores}-core Dask cluster: {n * cpu.mean() / cores / 60:.1f} min projected from the "
          f"CPU time (+ ~{overhead:.0f} s start-up and scheduling, as measured here), a core as fast as one here")


def convergence(starts: int):
    print(f"{'sex':>3} {'H [m]':>6} {'status':>26} {'peak [N]':>9} {'base [N]':>9} {'clear [mm]':>10} "
          f"{'base clear':>10} {'protr [mm]':>10} {'assist [%]':>10} {'t [s]':>6}")
    ok = rows = 0
    for sex in ("F", "M"):
        for h in np.round(np.arange(1.50, 2.001, 0.05), 2):
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True):
                warnings.simplefilter("always")
                r = optimize_design(Subject(float(h), default_mass_kg(h), sex), n_starts=starts)
            e, b = r.evaluation, r.baseline
            rows += 1
            ok += r.success
            print(f"{sex:>3} {h:6.2f} {r.status:>26} {e.peak_force_N:9.0f} {b.peak_force_N:9.0f} "
                  f"{e.min_clearance_m * 1e3:10.1f} {b.min_clearance_m * 1e3:10.1f} {e.max_protrusion_m * 1e3:10.1f} "
                  f"{e.max_assist_fraction * 100:10.1f} {time.perf_counter() - t0:6.1f}", flush=True)
    print(f"converged and passed the dense check: {ok}/{rows}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=6, help="survey subjects to size (default 6)")
    ap.add_argument("--workers", type=int, default=2, help="local workers (default 2)")
    ap.add_argument("--samples", type=int, default=10000, help="Monte Carlo samples for the rate (default 10000)")
    ap.add_argument("--convergence", action="store_true", help="also the stature sweep of the optimizer")
    ap.add_argument("--starts", type=int, default=4, help="starts of the convergence table (default 4)")
    a = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared: figures are noisy)")
    print("moment-arm evaluation rate")
    bench_moment_arm(a.samples)
    print("sizing")
    bench_sizing(a.subjects, a.workers)
    if a.convergence:
        convergence(a.starts)
