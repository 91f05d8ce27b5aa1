"""The anatomical design space over the working range: 1.50-2.00 m in 5 cm steps, both sexes.

Run: python bench/bench_sizing_sweep.py [n_starts]
For each subject (BMI 25, "lifting" postures, default options) prints the peak force, the dense
check (clearance of the chain body, felt protrusion), the design variables on a bound with their
kind, and the first active constraints. The issue-9 acceptance: no variable on a "search" bound
and every dense check passing. (tests/test_optimize.py runs four of these subjects.)
"""

import sys
import time
import warnings

import numpy as np

from exodesign.checks import InfeasibleDesignError
from exodesign.design import default_mass_kg
from exodesign.human import Subject
from exodesign.optimize import optimize_design

if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    bad = 0
    print(f"{'sex':>3s} {'H [m]':>6s} {'peak [N]':>9s} {'clear [mm]':>10s} {'protr [mm]':>10s} {'ok':>3s}  on a bound")
    for sex in ("M", "F"):
        for h in np.round(np.arange(1.50, 2.001, 0.05), 2):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    r = optimize_design(Subject(float(h), default_mass_kg(float(h)), sex), n_starts=n)
                except InfeasibleDesignError as exc:
                    bad += 1
                    print(f"{sex:>3s} {h:6.2f}  FAILED: {exc}", flush=True)
                    continue
            e = r.evaluation
            search = [b["name"] for b in r.on_bounds if b["kind"] == "search"]
            ok = r.success and not search
            bad += not ok
            print(f"{sex:>3s} {h:6.2f} {e.peak_force_N:9.0f} {e.min_clearance_m * 1e3:10.1f} "
                  f"{e.max_protrusion_m * 1e3:10.1f} {'yes' if ok else 'NO':>3s}  "
                  f"{[(b['name'], b['bound'], b['kind']) for b in r.on_bounds]}  "
                  f"active: {[a['name'] for a in r.active[:3]]}  ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"{bad} subjects failed the acceptance")
