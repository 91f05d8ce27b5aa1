"""``exodesign robustness``, ``sweep`` and ``sizes``: population-scale commands."""

from __future__ import annotations

import time
from pathlib import Path

from ..checks import InputError

__all__ = ["register", "cmd_robustness", "cmd_sweep", "cmd_sizes", "optimizer_default"]


def _folder_outputs(out: Path, names=(), patterns=()):
    """The output folder ``out`` holding the files ``names`` (and any matching ``patterns``), for staging."""
    import re

    from ..outputs import OutputSet

    return OutputSet(folders=[(out, [re.escape(n) for n in names] + list(patterns))])


def _person_for(design, subject_path):
    from ..population.anthropometry import person_from_measures, read_person

    if subject_path is not None:
        return read_person(subject_path)
    s = design.subject
    if not s:
        raise InputError(f"design {design.name} records no subject; give --subject person.json|csv")
    return person_from_measures({"sex": s["sex"], "stature_mm": round(1000.0 * s["height_m"], 6),
                                 "mass_kg": s["mass_kg"]}, where=f"design {design.name} subject: ")


def cmd_robustness(args) -> int:
    """Donning, moving-knee and IMU Monte Carlo of one or more designs: CSV and figure."""
    from ..checks import check_range
    from ..design import load_design
    from ..outputs import preflight, staged
    from ..plots import robustness_png
    from ..population.robustness import draw_perturbations, robustness
    from ..population.tables import rows_to_csv

    d_mm = check_range("--d-mm", args.d_mm, 0.0, 50.0, "mm")
    a_mm = check_range("--a-mm", args.a_mm, 0.0, 50.0, "mm")
    imu = check_range("--imu-deg", args.imu_deg, 0.0, 30.0, "deg")
    designs = [load_design(p) for p in args.designs]
    out = Path(args.out)
    csv_path, png_path = out / "robustness.csv", out / "robustness.png"
    outputs = _folder_outputs(out, ("robustness.csv", "robustness.png"))
    preflight(outputs, force=args.force)
    person = _person_for(designs[0], args.subject)
    subject = person.subject()
    pert = draw_perturbations(args.samples, args.seed, d_half_m=d_mm / 1000.0, a_half_m=a_mm / 1000.0,
                              imu_half_deg=imu)
    results = [robustness(d, subject, pert, thigh_length_m=person.thigh_length_m, moving_knee=not args.fixed_knee)
               for d in designs]
    rows = [row for r in results for row in r.table()]
    comments = [f"exodesign robustness: {args.samples} samples, seed {args.seed}; subject {subject.height_m:.3f} m, "
                f"{subject.mass_kg:.1f} kg, {subject.sex}, thigh {person.thigh_length_m * 1e3:.0f} mm",
                f"donning D uniform +-{args.d_mm:g} mm per axis, A uniform +-{args.a_mm:g} mm, IMU pitch uniform "
                f"+-{args.imu_deg:g} deg; knee {'fixed' if args.fixed_knee else 'gait2392 moving centre'}",
                "moment arm in mm, torque error in % of the intended assistive torque, demand in N m"]
    with staged(outputs, force=args.force) as st:  # the CSV and the figure, both or neither
        folder = st.folder(out)
        (folder / csv_path.name).write_text(rows_to_csv(rows, comments=comments))
        (folder / png_path.name).write_bytes(robustness_png(results))
    for r in results:
        b = r.bands()
        la, te = 1e3 * b["moment_arm_error_m"], 100 * b["torque_error"]
        i = int(r.demand_Nm.argmax())
        print(f"{r.name}: at KFA {r.theta_deg[i]:.0f} deg (largest demand) moment arm error median {la[1, i]:+.1f} mm "
              f"[{la[0, i]:+.1f}, {la[2, i]:+.1f}], torque error median {te[1, i]:+.1f} % [{te[0, i]:+.1f}, "
              f"{te[2, i]:+.1f}] (5-95 %)")
    print(f"wrote {csv_path} and {png_path}")
    return 0


def optimizer_default(name: str):
    """The default of ``exodesign.optimize.optimize_design``'s argument ``name`` (read from its signature, so
    that the commands' defaults cannot drift from the library's). Imports the optimizer (CasADi): call it
    after the output preflight."""
    import inspect

    from ..optimize import optimize_design

    return inspect.signature(optimize_design).parameters[name].default


def _sizing_opts(args) -> dict:
    from ..checks import check_int, check_range

    max_iter = optimizer_default("max_iter") if args.max_iter is None else args.max_iter
    return {"margin_m": check_range("--margin", args.margin, 0.0, 0.05, "m"),
            "protrusion_max_m": check_range("--protrusion", args.protrusion, 0.01, 0.15, "m"),
            "assist": check_range("--assist", args.assist, 0.1, 100.0, "%") / 100.0,
            "payload_kg": check_range("--payload", args.payload, 0.0, 60.0, "kg"),
            "n_starts": check_int("--starts", args.starts, 1, 64),
            "max_iter": check_int("--max-iter", max_iter, 10, 10000)}


def _selection(args):
    from ..population.survey import load_population, sample_population

    pop = load_population(args.population)
    idx = sample_population(pop, sample=args.sample, sex=args.sex, seed=args.seed, stature_range_m=args.stature_range)
    return pop, idx


def cmd_sweep(args) -> int:
    """Size every selected person of a population (resumable), then the summary table and figure."""
    from ..design import atomic_write
    from ..plots import sweep_png
    from ..population.executor import open_executor
    from ..population.progress import progress_bar
    from ..population.sizing_task import sizing_options
    from ..population.sweep import run_sweep, summary_columns, sweep_plan
    from ..population.tables import have_pyarrow, rows_to_csv, rows_to_parquet

    pop, idx = _selection(args)
    opts = _sizing_opts(args)
    name = f"{Path(args.population).stem}-{args.sex or 'all'}-{args.sample or 'all'}-seed{args.seed}"
    out = Path(args.out or f"designs/sweep-{name}")
    sweep_plan(out, pop, idx, sizing_options(**opts))  # a folder that is not this sweep's: before any work
    with open_executor(args.workers, args.scheduler) as ex:
        print(f"sweep of {len(idx)} subjects of {pop.name} into {out} on {ex!r}", flush=True)
        bar = progress_bar("sweep", len(idx), plain=args.plain_progress)
        try:
            res = run_sweep(pop, idx, out, ex, progress=bar, **opts)
        finally:
            bar.close()
    s = summary_columns(res.rows)
    cols = s["csv_columns"]
    atomic_write(out / "summary.csv", rows_to_csv(res.rows, cols, comments=[
        f"exodesign sweep of {pop.name}: {len(res.rows)} subjects; profile (xc..x_c) and attachment (c1..c4) in m"]),
        force=True)
    written = ["summary.csv"]
    if have_pyarrow():
        atomic_write(out / "summary.parquet", rows_to_parquet(res.rows, cols), force=True)
        written.append("summary.parquet")
    atomic_write(out / "population.png", sweep_png(s["stature_m"], s["girth_m"], s["columns"], ok=s["ok"]), force=True)
    written.append("population.png")
    ok = int(s["ok"].sum())
    print(f"{ok}/{len(res.rows)} sized ({res.computed} now, {res.resumed} resumed); {len(res.failed)} failed")
    for r in res.failed[:10]:
        print(f"  subject {r['index']} ({r['subject_id']}): {r['status']}: {r['reason'][:160]}")
    if ok:
        import numpy as np

        peak = np.array([r["peak_force_N"] for r in res.rows if r["status"] == "ok"])
        assist = np.array([r["max_assist_fraction"] for r in res.rows if r["status"] == "ok"])
        print(f"peak force at 100 %: median {np.median(peak):.0f} N (5-95 % {np.percentile(peak, 5):.0f}-"
              f"{np.percentile(peak, 95):.0f}); deliverable assistance median {100 * np.median(assist):.1f} %")
    print(f"wrote {', '.join(written)} in {out}")
    return 0


def cmd_sizes(args) -> int:
    """Choose at most K designs for a population; write the chart, one design per size, figure and coverage."""
    from ..checks import check_int, check_range
    from ..outputs import preflight, staged
    from ..plots import size_chart_png
    from ..population.executor import open_executor
    from ..population.progress import stage_progress
    from ..population.sizes import build_chart, chart_files, coverage_rows, write_chart

    check_int("--max-sizes", args.max_sizes, 1, 12)
    target = check_range("--target-assist", args.target_assist, 0.0, 100.0, "%") / 100.0
    grid = [check_int(o, v, 1, 6) for o, v in (("--grid-stature", args.grid_stature),
                                                ("--grid-girth", args.grid_girth))]
    folds = check_int("--folds", args.folds, 2, 20)
    slack = check_range("--slack", args.slack, 0.0, 20.0, "mm") / 1000.0
    out = Path(args.out)
    outputs = _folder_outputs(out, [p.name for p in chart_files(out)], [r"size-\d+\.json"])
    preflight(outputs, force=args.force)
    opts = _sizing_opts(args)
    pop, idx = _selection(args)
    t0 = time.perf_counter()
    with open_executor(args.workers, args.scheduler) as ex:
        print(f"size chart for {len(idx)} subjects of {pop.name}, at most {args.max_sizes} sizes, target assistance "
              f"{target * 100:g} %, {len({p.sex for p in pop.people}) * grid[0] * grid[1]} prototypes, on {ex!r}", flush=True)
        bar = stage_progress(plain=args.plain_progress)
        try:
            b = build_chart(pop, idx, ex, max_sizes=args.max_sizes, target_assist=target, n_stature=grid[0],
                            n_girth=grid[1], folds=folds, seed=args.seed, slack_m=slack, progress=bar, **opts)
        finally:
            bar.close()
    cov, ch = b.chart["coverage"], b.chart["coverage"]["chart"]
    rows = coverage_rows(b.chart)
    r = b.chart["rule"]
    with staged(outputs, force=args.force) as st:  # the chart, its figure, the coverage and every size, or nothing
        folder = st.folder(out)
        write_chart(b, folder)
        (folder / "chart.png").write_bytes(size_chart_png(r["stature_edges_m"], r["lower_thigh_circumference_edges_m"],
                                                         r["table"], cov, points=b.points_m))
    print(f"{'K':>3} {'best, in sample':>16} {'cross-validated':>16} {'rule, in sample':>16} {'rule, CV':>9}")
    for row in rows:
        print(f"{row['k']:3d} {100 * row['best_in_sample']:15.1f}% {100 * row['best_cross_validated']:15.1f}% "
              f"{100 * row['rule_in_sample']:15.1f}% {100 * row['rule_cross_validated']:8.1f}%")
    print(f"chart: {ch['k']} sizes serve {100 * ch['best_in_sample']:.1f} % in sample "
          f"({100 * ch['best_cross_validated']:.1f} % cross-validated); the tape-measure rule "
          f"{100 * ch['rule_in_sample']:.1f} % ({100 * ch['rule_cross_validated']:.1f} %)")
    why = cov["unserved_by_every_candidate"]
    print(f"served by no candidate: {100 * sum(why.values()):.1f} % (" + ", ".join(
        f"{100 * v:.1f} % by {k}" for k, v in why.items()) + ")")
    se, ge = r["stature_edges_m"], r["lower_thigh_circumference_edges_m"]
    print("stature [mm] \\ lower-thigh circumference [mm]: " + "  ".join(
        f"{1e3 * ge[j]:.0f}-{1e3 * ge[j + 1]:.0f}" for j in range(len(ge) - 1)))
    for i, trow in enumerate(r["table"]):
        print(f"  {1e3 * se[i]:.0f}-{1e3 * se[i + 1]:.0f}: " + "  ".join(f"{v:>9s}" for v in trow))
    print(f"wrote {out}/chart.json, chart.png, coverage.csv and {len(b.designs)} design(s) "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0


def _population_args(p) -> None:
    p.add_argument("--population", default="ansur2", help="'ansur2' (the packaged survey) or a CSV in its format")
    p.add_argument("--sample", type=int, help="a seeded random sample of this many subjects (default: all)")
    p.add_argument("--sex", choices=("M", "F"), help="only this sex (default both)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    p.add_argument("--stature-range", type=float, nargs=2, metavar=("LO", "HI"),
                   help="only statures in [LO, HI] [m] (default all)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786 (needs [dask])")
    p.add_argument("--margin", type=float, default=0.010, help="tissue clearance margin [m] (default 0.010)")
    p.add_argument("--protrusion", type=float, default=0.050, help="protrusion limit [m] (default 0.050)")
    p.add_argument("--assist", type=float, default=100.0, help="assistance level P for the sizing [%%] (default 100)")
    p.add_argument("--payload", type=float, default=20.0, help="payload in the hands [kg] (default 20)")
    p.add_argument("--starts", type=int, default=1, help="optimizer starts per subject (default 1)")
    p.add_argument("--max-iter", type=int, default=None,
                   help="IPOPT iterations per start (default: that of exodesign.optimize.optimize_design)")
    p.add_argument("--plain-progress", action="store_true", help="plain progress lines instead of a bar")


def _out_args(p, default, what, func) -> None:
    """``--out`` (a folder, default ``default``), ``--force`` and the command's function."""
    p.add_argument("--out", default=default, help=f"folder for {what} (default {default})")
    p.add_argument("--force", action="store_true", help="overwrite the files this command wrote before")
    p.set_defaults(func=func)


def register(sub) -> None:
    """Add ``robustness``, ``sweep`` and ``sizes``."""
    r = sub.add_parser("robustness", help="Monte Carlo of donning errors, the moving knee and IMU misplacement")
    r.add_argument("designs", nargs="+", help="design JSON(s); two or more are compared in one figure")
    r.add_argument("--samples", type=int, default=10000, help="Monte Carlo samples (default 10000)")
    r.add_argument("--subject", metavar="PATH", help="person.json|csv of measures (default: the first design's subject)")
    r.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    r.add_argument("--d-mm", type=float, default=10.0, help="half-width of the D offset per axis [mm] (default 10)")
    r.add_argument("--a-mm", type=float, default=5.0, help="half-width of the A offset per axis [mm] (default 5)")
    r.add_argument("--imu-deg", type=float, default=5.0, help="half-width of each IMU pitch error [deg] (default 5)")
    r.add_argument("--fixed-knee", action="store_true", help="keep the knee centre fixed (no gait2392 translation)")
    _out_args(r, "robustness", "robustness.csv and robustness.png", cmd_robustness)

    w = sub.add_parser("sweep", help="size every subject of a population (resumable), summary table and plots")
    _population_args(w)
    w.add_argument("--out", help="sweep folder (default designs/sweep-<population>-<sex>-<sample>-seed<seed>); "
                   "an existing sweep there is resumed")
    w.set_defaults(func=cmd_sweep)

    z = sub.add_parser("sizes", help="a size chart: at most K designs, a tape-measure rule, coverage (K = 1-6)")
    _population_args(z)
    z.add_argument("--max-sizes", type=int, required=True, help="largest number of sizes K (>= 1)")
    z.add_argument("--target-assist", type=float, default=15.0,
                   help="assistance a served person must get [%%] (default 15)")
    z.add_argument("--grid-stature", type=int, default=1, help="prototype statures per sex, 1-6 (default 1: a chain "
                   "serves every stature of its girth window)")
    z.add_argument("--grid-girth", type=int, default=4, help="prototype lower-thigh girths per sex, 1-6, at the centres "
                   "of equal-width bands over the sex's 1-99 %% girth quantiles (default 4)")
    z.add_argument("--folds", type=int, default=5, help="cross-validation folds (default 5)")
    z.add_argument("--slack", type=float, default=5.0,
                   help="size the prototypes this much inside the margin and protrusion limits [mm] (default 5)")
    _out_args(z, "sizes", "chart.json, chart.png, coverage.csv and the size designs", cmd_sizes)
