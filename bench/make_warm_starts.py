"""Rebuild ``exodesign/data/fit_warm_starts.csv``: multistart optima over stature for each sex.

Run: python bench/make_warm_starts.py [n_starts]   (default options, "lifting" postures, BMI 25,
no warm start, so the table does not feed on itself). About 15 min on the 2-core machine.
"""

import sys
import time
import warnings
from pathlib import Path

from exodesign.design import default_mass_kg
from exodesign.human import Subject
from exodesign.optimize import DESIGN_VARIABLES, optimize_design

if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    out = Path(__file__).resolve().parent.parent / "exodesign" / "data" / "fit_warm_starts.csv"
    lines = [f"# {n}-start optima of exodesign.optimize.optimize_design (default options, lifting "
             "postures, BMI 25, warm_start=False); made by bench/make_warm_starts.py",
             "sex,height_m,peak_force_N," + ",".join(DESIGN_VARIABLES)]
    for sex in ("M", "F"):
        for h in (1.40, 1.50, 1.60, 1.70, 1.80, 1.90, 2.00):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = optimize_design(Subject(h, default_mass_kg(h), sex), n_starts=n, warm_start=False)
            lines.append(f"{sex},{h:.2f},{r.evaluation.peak_force_N:.2f}," + ",".join(repr(float(v)) for v in r.z))
            print(lines[-1], f"({time.perf_counter() - t0:.0f} s, success {r.success}, on bounds "
                  f"{[b['name'] for b in r.on_bounds]})", flush=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
