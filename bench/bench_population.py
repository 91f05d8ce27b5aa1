"""Population sweep: the optimizer converges for statures 1.50-2.00 m, both sexes.

Run: python bench/bench_population.py [--starts N]
Prints one row per subject (BMI 25 mass): status, peak force, dense clearance and
protrusion of the optimum, deliverable assistance, against the scaled Table I.
"""

import argparse
import time
import warnings

import numpy as np

from exodesign.design import default_mass_kg
from exodesign.human import Subject
from exodesign.optimize import optimize_design

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--starts", type=int, default=4)
    args = ap.parse_args()
    print(f"{'sex':>3} {'H [m]':>6} {'status':>26} {'peak [N]':>9} {'base [N]':>9} {'clear [mm]':>10} "
          f"{'base clear':>10} {'protr [mm]':>10} {'assist [%]':>10} {'t [s]':>6}")
    ok = 0
    rows = 0
    for sex in ("F", "M"):
        for h in np.round(np.arange(1.50, 2.001, 0.05), 2):
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True):
                warnings.simplefilter("always")
                r = optimize_design(Subject(float(h), default_mass_kg(h), sex), n_starts=args.starts)
            e, b = r.evaluation, r.baseline
            rows += 1
            ok += r.success
            print(f"{sex:>3} {h:6.2f} {r.status:>26} {e.peak_force_N:9.0f} {b.peak_force_N:9.0f} "
                  f"{e.min_clearance_m * 1e3:10.1f} {b.min_clearance_m * 1e3:10.1f} {e.max_protrusion_m * 1e3:10.1f} "
                  f"{e.max_assist_fraction * 100:10.1f} {time.perf_counter() - t0:6.1f}", flush=True)
    print(f"converged and passed the dense check: {ok}/{rows}")
