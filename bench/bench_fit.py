"""End-to-end benchmark of `exodesign fit --height 1.89` and its split by stage.

Run: python bench/bench_fit.py [n_starts]
Prints the wall time of the whole command (target <= 5 s on the 2-core machine), then the
stages measured in-process in the same run: imports, optimization (warm start from the shipped
table, n_starts, default 2 here), the record, the report PNG and the meshes; and the peak force
against an 8-start run without the warm start (target: within 0.5 %). The machine is shared:
compare the ratios of one run, not absolute seconds across runs.
"""

import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

t_imp0 = time.perf_counter()
import numpy as np  # noqa: E402

from exodesign.design import default_mass_kg, design_from_optimization  # noqa: E402
from exodesign.human import Subject  # noqa: E402
from exodesign.optimize import optimize_design, required_force_map  # noqa: E402

t_imp = time.perf_counter() - t_imp0

if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "exodesign.cli", "fit", "--height", "1.89", "--starts", str(n),
                            "--out", str(Path(d) / "designs"), "--cad", str(Path(d) / "cad")],
                           capture_output=True, text=True)
        t_cli = time.perf_counter() - t0
        assert r.returncode == 0, r.stderr
        s = Subject(1.89, default_mass_kg(1.89), "M")
        stages = {"imports (exodesign, numpy, casadi)": t_imp}
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = optimize_design(s, n_starts=n)
        stages[f"optimize_design ({n} starts, warm start {res.options['warm_start']})"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        design = design_from_optimization(res, s, name="bench")
        stages["design record"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        from exodesign.plots import report_png

        ev = res.evaluation
        fmap = required_force_map(s, design.profile, design.attachment)
        report_png(design, res.tissue, force_map=fmap, capacity=(ev.theta_deg, ev.capacity_Nm, ev.demand_Nm),
                   baseline=(res.baseline.theta_deg, res.baseline.moment_arm_m))
        stages["report PNG"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        from exodesign.cli.export import write_kit

        (Path(d) / "kit").mkdir()
        write_kit(design, Path(d) / "kit")
        stages["the kit (in parallel with the report in fit)"] = time.perf_counter() - t0
    print(f"exodesign fit --height 1.89 --starts {n}, end to end: {t_cli:.1f} s   (target <= 5 s)")
    for k, v in stages.items():
        print(f"  {k:48s} {v:6.2f} s")
    per = np.array([st.seconds for st in res.starts])
    print(f"  per IPOPT solve: median {np.median(per):.2f} s, max {per.max():.2f} s over {per.size} solves")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = optimize_design(s, n_starts=8, warm_start=False)
    a, b = res.evaluation.peak_force_N, ref.evaluation.peak_force_N
    print(f"peak force: {a:.1f} N ({n} starts, warm) vs {b:.1f} N (8 starts, cold): {100 * (a / b - 1):+.2f} % "
          "(target within 0.5 %)")
    e, bl = ref.evaluation, ref.baseline
    print(f"{'1.89 m, BMI 25, lifting, dense check':36s}{'optimized':>12s}{'scaled Table I':>16s}")
    for label, v1, v2, f in (("peak force @ 100 % [N]", e.peak_force_N, bl.peak_force_N, "{:.0f}"),
                             ("clearance, chain body [mm]", e.min_clearance_m * 1e3, bl.min_clearance_m * 1e3, "{:.1f}"),
                             ("clearance, groove bottom [mm]", e.groove_clearance_m * 1e3, bl.groove_clearance_m * 1e3,
                              "{:.1f}"),
                             ("protrusion, as felt [mm]", e.max_protrusion_m * 1e3, bl.max_protrusion_m * 1e3, "{:.1f}"),
                             ("deliverable assistance [%]", e.max_assist_fraction * 100, bl.max_assist_fraction * 100,
                              "{:.1f}")):
        print(f"{label:36s}{f.format(v1):>12s}{f.format(v2):>16s}")
