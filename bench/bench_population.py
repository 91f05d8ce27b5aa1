"""Population benchmarks: moment-arm evaluation rate, sizing time per subject, survey projections.

Run: python bench/bench_population.py [--subjects N] [--workers W] [--samples S] [--sizes 600] [--convergence]
     python bench/bench_population.py --checks 12 [--designs 12] [--against 0e8fa80] [--only-checks]

Prints
* the vectorised perturbed moment-arm rate (donning offsets + moving knee) against the
  plain fixed-knee ``routing.moment_arm`` on the same number of angles, measured in the same
  run (the machine may be shared: compare the ratio, not the absolute figure);
* the sizing cost per subject of ``exodesign sweep`` (one start), in one process, started as before
  the anchors (stage 1's nearest-stature optimum, a primal start: the baseline) and from the nearest
  anchor with its multipliers (now), on the same subjects in the same run; then N survey subjects
  through the local executor with W workers,
  and the projections for the whole survey (4247 subjects) on this machine and on a 64-core Dask
  cluster (the median per-subject time divided over the cores, plus one NLP build per worker);
* with --checks N, the size chart's check stage (``matrix_task``: every candidate design on N survey
  people, one task as a worker runs it) in this tree and at ``--against REV`` (the per-pair
  ``evaluate_design`` before the DesignGeometry split), each in a fresh subprocess, alternating, the
  best of 2 CPU times each; the rows of both must agree bit for bit. Prints the pairs per CPU second,
  the ratio, and the projected check time of ``sizes --sample 600`` on 2 workers;
* with --sizes N, ``exodesign sizes --sample N`` end to end;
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


def _stage1_row(subject, tissue=None):
    """The start before the anchors: stage 1's nearest-stature optimum, no multipliers."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("mws", os.path.join(ROOT, "bench", "make_warm_starts.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod._stage1_row(subject, tissue)


def bench_sizing(subjects: int, workers: int):
    import exodesign.optimize as opt
    import exodesign.sizing.nlp as nlp_mod
    from exodesign.population.sizing_task import sweep_task, SIZING_DEFAULTS

    pop = load_population("ansur2")
    idx = sample_population(pop, sample=subjects, seed=1)
    # in this process, serially, on the same subjects: the start before the anchors (stage 1's
    # nearest-stature optimum, a primal start with IPOPT's mu_init 1e-3) and now (the nearest anchor's
    # optimum with its multipliers, mu_init 1e-5); the NLP is built once for both
    items = [(int(i), pop.people[int(i)].to_dict(), dict(SIZING_DEFAULTS)) for i in idx[:min(8, len(idx))]]
    sweep_task(items[0])  # the NLP's build and the solvers outside the timing
    per, peaks = {}, {}
    real_row, mu = opt.nearest_anchors, dict(nlp_mod.MU_INIT)
    for mode in ("stage-1 table, primal, mu 1e-3 (before)", "anchors, primal-dual (now)"):
        before = mode.endswith("(before)")
        opt.nearest_anchors = (lambda s, t=None, k=1: [_stage1_row(s, t)]) if before else real_row
        nlp_mod.MU_INIT["warm"] = 1e-3 if before else mu["warm"]
        for n in nlp_mod._CACHE.values():
            n._solvers.clear()
        sweep_task(items[0])  # this mode's solvers built outside the timing
        ts, pk = [], []
        for it in items:
            c0 = time.process_time()
            row = sweep_task(it)
            ts.append(time.process_time() - c0)
            pk.append(row.get("peak_force_N", np.nan))
        per[mode], peaks[mode] = np.array(ts), np.array(pk)
        print(f"  per subject, {mode:40s}: {np.mean(ts):.2f} s CPU mean, {np.median(ts):.2f} median "
              f"({len(ts)} subjects, one process)")
    opt.nearest_anchors, nlp_mod.MU_INIT["warm"] = real_row, mu["warm"]
    (b, bt), (n_, nt) = per.items()
    print(f"  ratio now / before (mean CPU): {nt.mean() / bt.mean():.2f}; peak force now / before: "
          f"{np.nanmin(peaks[n_] / peaks[b]):.4f}-{np.nanmax(peaks[n_] / peaks[b]):.4f}")
    with tempfile.TemporaryDirectory() as tmp:
        ex = LocalExecutor(workers)
        try:
            t0 = time.perf_counter()
            res = run_sweep(pop, idx, os.path.join(tmp, "sweep"), ex)
            wall = time.perf_counter() - t0
        finally:
            ex.close()
    sec = np.array([r["seconds"] for r in res.rows])
    cpu = np.array([r["cpu_seconds"] for r in res.rows])
    ok = sum(r["status"] == "ok" for r in res.rows)
    print(f"  sweep of {subjects} subjects, {workers} worker(s): wall {wall:.1f} s, {ok}/{subjects} sized; per task "
          f"{np.median(sec):.2f} s wall median ({sec.min():.2f}-{sec.max():.2f}), {np.median(cpu):.2f} s CPU median "
          "(the first task of each worker also builds the NLP)")
    # the survey's time is the sum over its subjects: the mean per subject (a few slow ones count),
    # less the first task of each worker, which also builds the NLP (counted once per worker)
    firsts = sorted(cpu)[-workers:]
    build = max(float(np.mean(firsts) - np.median(cpu)), 0.0)
    per_cpu = float((cpu.sum() - build * workers) / cpu.size)
    per_wall = float((sec.sum() - build * workers) / sec.size)
    print(f"  per subject (mean, the NLP build taken out): {per_wall:.2f} s wall, {per_cpu:.2f} s CPU")
    n = len(pop)
    for label, t in (("as measured (shared machine, wall)", per_wall), ("unshared cores (CPU time)", per_cpu)):
        here = n * t / workers + build
        print(f"  whole survey ({n} subjects), {workers} worker(s), {label}: {here / 60:.1f} min projected "
              f"(target 15 min: {'met' if here <= 900 else 'NOT met'})")
    cores = 64
    print(f"  whole survey on a {cores}-core Dask cluster: {(n * per_cpu / cores + build) / 60:.1f} min "
          f"projected from the CPU time (+ one NLP build per worker, {build:.1f} s), a core as fast as one here")


def bench_sizes(sample: int, workers: int):
    """`exodesign sizes --sample N` end to end (a subprocess), the issue-12 quick study (< 4 min at 600)."""
    import subprocess
    import sys

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "exodesign.cli", "sizes", "--population", "ansur2", "--max-sizes", "3",
                            "--sample", str(sample), "--workers", str(workers), "--out", os.path.join(tmp, "sizes")],
                           capture_output=True, text=True)
        t = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr[-2000:]
    print(f"  exodesign sizes --population ansur2 --max-sizes 3 --sample {sample} --workers {workers}: {t / 60:.2f} min "
          f"(target < 4 min at 600: {'met' if t < 240 else 'NOT met'})")
    print("  " + "\n  ".join(ln for ln in r.stdout.splitlines() if "chart" in ln)[:400])


_CHECK_CHILD = r"""
import json, sys, time
from exodesign.population.sizing_task import matrix_task
from exodesign.population.survey import load_population, sample_population
spec = json.load(open(sys.argv[1]))
pop = load_population("ansur2")
idx = sample_population(pop, sample=spec["people"], seed=0)
people = [(int(i), pop.people[int(i)].to_dict()) for i in idx]
matrix_task((0, people[:1], spec["designs"][:1], spec["payload_kg"]))  # warm imports and caches
c0 = time.process_time()
out = matrix_task((0, people, spec["designs"], spec["payload_kg"]))
cpu = time.process_time() - c0
rows = {str(k): [[float(x).hex() for x in r] for r in v] for k, v in out["rows"].items()}
print(json.dumps({"cpu_s": cpu, "rows": rows}))
"""


def _check_designs(n: int) -> list:
    """``n`` candidate designs from the repository's three (the paper's and two fits), their
    attachments moved by a few mm (the size chart's candidates differ by about as much)."""
    from exodesign.routing import Attachment

    base = [load_design(os.path.join(ROOT, "designs", "exo-muscle-paper.json"))] + [
        load_design(os.path.join(ROOT, "tests", "data", "fits", f)) for f in ("exo-162cm-M.json", "exo-200cm-M.json")]
    out = []
    for i in range(n):
        d = base[i % 3]
        k = i // 3
        a = d.attachment
        out.append(d.replace(name=f"cand-{i}", attachment=Attachment(a.c1 + 0.001 * (k % 3), a.c2 + 0.001 * (k // 3),
                                                                     a.c3, a.c4 + 0.002 * (k % 2))))
    return out


def bench_checks(people: int, n_designs: int, against: str, workers: int):
    """The check stage of ``exodesign sizes``, here and at ``against`` (module docstring)."""
    import json
    import subprocess
    import sys

    from exodesign.human import DEFAULT_PAYLOAD_KG

    designs = [d.to_json_dict() for d in _check_designs(n_designs)]
    pairs = people * n_designs
    with tempfile.TemporaryDirectory() as tmp:
        old_tree = os.path.join(tmp, "old")
        os.makedirs(old_tree)
        arch = subprocess.run(["git", "-C", ROOT, "archive", against, "exodesign"], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", old_tree], input=arch.stdout, check=True)
        spec = os.path.join(tmp, "spec.json")
        with open(spec, "w") as f:
            json.dump({"people": people, "designs": designs, "payload_kg": DEFAULT_PAYLOAD_KG}, f)
        child = os.path.join(tmp, "child.py")
        with open(child, "w") as f:
            f.write(_CHECK_CHILD)
        trees = {"now": ROOT, f"{against} (per-pair evaluate_design)": old_tree}
        best, rows = {}, {}
        for _ in range(2):  # alternate, so that both see the same load
            for label, tree in trees.items():
                env = dict(os.environ, PYTHONPATH=tree)
                r = subprocess.run([sys.executable, child, spec], capture_output=True, text=True, env=env, cwd=tmp)
                assert r.returncode == 0, r.stderr[-2000:]
                res = json.loads(r.stdout.strip().splitlines()[-1])
                best[label] = min(best.get(label, float("inf")), res["cpu_s"])
                rows[label] = res["rows"]
    now, old = (best[k] for k in trees)
    same = rows["now"] == rows[f"{against} (per-pair evaluate_design)"]
    for label, t in best.items():
        print(f"  {label:40s}: {t:6.2f} s CPU for {people} people x {n_designs} designs = {pairs / t:6.1f} pairs/s "
              "(one matrix_task, geometries included, best of 2)")
    print(f"  ratio old / now CPU time: {old / now:.2f}; rows identical bit for bit: {same}")
    assert same, "the check rows differ from the old code path"
    for m in sorted({12, 18, n_designs}):
        t = 600 * m * now / pairs / workers
        print(f"  projected `sizes --sample 600` check stage, {m} candidates, {workers} workers: {t:5.1f} s "
              f"(was {600 * m * old / pairs / workers:5.1f} s; CPU time divided over unshared cores)")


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
    ap.add_argument("--sizes", type=int, default=0, help="also time `exodesign sizes --sample N` (0: skip)")
    ap.add_argument("--checks", type=int, default=0, help="also time the size chart's checks on N people (0: skip)")
    ap.add_argument("--designs", type=int, default=12, help="candidate designs of --checks (default 12)")
    ap.add_argument("--against", default="0e8fa80", help="git revision of the old check path (default 0e8fa80)")
    ap.add_argument("--only-checks", action="store_true", help="skip the moment-arm and sizing parts")
    a = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared: figures are noisy)")
    if a.checks:
        print("size-chart checks")
        bench_checks(a.checks, a.designs, a.against, a.workers)
    if a.only_checks:
        raise SystemExit(0)
    print("moment-arm evaluation rate")
    bench_moment_arm(a.samples)
    print("sizing")
    bench_sizing(a.subjects, a.workers)
    if a.sizes:
        print("size chart")
        bench_sizes(a.sizes, a.workers)
    if a.convergence:
        convergence(a.starts)
