"""End-to-end benchmark of `exodesign fit --height 1.89` (optimization, record, report figure, meshes).

Run: python bench/bench_fit.py
Prints the wall time of the whole command (target <= 15 s on the 2-core machine)
and of its parts, measured in the same run.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exodesign.human import Subject
from exodesign.optimize import optimize_design

if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "exodesign.cli", "fit", "--height", "1.89",
                            "--out", str(Path(d) / "designs"), "--cad", str(Path(d) / "cad")],
                           capture_output=True, text=True)
        t_cli = time.perf_counter() - t0
        assert r.returncode == 0, r.stderr
    t0 = time.perf_counter()
    res = optimize_design(Subject(1.89, 25.0 * 1.89**2, "M"))
    t_opt = time.perf_counter() - t0
    per_start = np.array([s.seconds for s in res.starts])
    print(f"exodesign fit --height 1.89, end to end: {t_cli:.1f} s   (target <= 15 s)")
    print(f"  optimize_design (8 starts + refinement): {t_opt:.1f} s; per IPOPT solve median "
          f"{np.median(per_start):.2f} s, max {per_start.max():.2f} s over {per_start.size} solves")
    print(f"  peak force spread over the starts: {res.spread_peak_force_N[0]:.1f}-{res.spread_peak_force_N[1]:.1f} N")
    e, b = res.evaluation, res.baseline
    print(f"{'1.89 m, BMI 25, dense check':28s}{'optimized':>12s}{'scaled Table I':>16s}")
    for label, v1, v2, f in (("peak force @ 100 % [N]", e.peak_force_N, b.peak_force_N, "{:.0f}"),
                             ("min clearance [mm]", e.min_clearance_m * 1e3, b.min_clearance_m * 1e3, "{:.1f}"),
                             ("max protrusion [mm]", e.max_protrusion_m * 1e3, b.max_protrusion_m * 1e3, "{:.1f}"),
                             ("deliverable assistance [%]", e.max_assist_fraction * 100, b.max_assist_fraction * 100,
                              "{:.1f}")):
        print(f"{label:28s}{f.format(v1):>12s}{f.format(v2):>16s}")
