"""End-to-end benchmark of `exodesign fit --height 1.89`, its split by stage, and its optimum.

Run: python bench/bench_fit.py [n_starts] [--repeat N] [--against REV] [--no-optimum] [--kit-only]

1. The command as a user runs it (a fresh interpreter each time), N times each (default 2), the two
   pipelines alternating so that both see the same load:
   - parallel (the default): the report and the kit in helper processes forked before the optimizer
     (they import matplotlib / trimesh meanwhile), built at the same time;
   - serial (``--serial``): the report, then the kit, in the one process (the baseline).
   Each prints its stages (``--timings``); the table gives the median of each and the ratio
   serial / parallel. "start-up" is the wall time outside ``main`` (interpreter, imports, exit);
   "CPU" the user + system time of the command and its helpers (the work, whatever the load).
   ``--against REV`` also times the command of an earlier git revision (its ``exodesign/`` extracted
   and put first on PYTHONPATH) in the same alternation, e.g. ``--against b9f2be7``, the pipeline
   before the helpers (report in the main process, the kit forked after the optimizer).
   Targets (issue 9 section 5), on the 2-core machine when idle: the whole command <= 5 s; with the
   optimizer at about 2.5 s, everything else about 2.5 s: start-up <= 0.7 s, outputs (optimum -> every
   file staged) <= 1.5 s. On a loaded machine the helpers' imports (idle priority) wait for free CPU:
   compare the ratios of one run.
2. The kit job in this process (``--kit-only``: this part alone), by stage in CPU seconds (load-independent): build,
   the part checks, the clearances, the files; and the kit with the chain elements measured in another process (a spawned
   one here; in ``fit`` the report helper, once the report is drawn), with the idle estimate of the kit helper's
   path: build, then the longer of its own checks and part files and the other process's elements (begun once that
   process has drawn the report, timed there first: the report helper draws it while the kit is built), then the
   report files.
3. The report figure in this process: its fixed layout against the same figure laid out by
   ``tight_layout`` (the earlier report), the ratio of the medians of 3.
4. The peak force of the n-start warm run against an 8-start cold run (target: within 0.5 %), and
   the optimized design against the scaled Table I under the dense check (``--no-optimum`` skips).

The machine is shared: compare the ratios of one run, not absolute seconds across runs.
"""

import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

STAGES = ("start-up", "optimizer", "record", "report", "report helper imports", "  then: wait for the elements",
          "  then: measure the elements", "kit", "kit helper imports", "outputs", "total", "CPU, all processes")


def run_fit(d: Path, n: int, serial: bool, source=None) -> dict:
    """One `exodesign fit --height 1.89` in a fresh interpreter; its stages [s] (``source``: an older
    checkout of the package to run instead, timed as a whole)."""
    args = ["fit", "--height", "1.89", "--starts", str(n), "--out", str(d / "designs"), "--cad", str(d / "cad"),
            "--force"]
    if source is None:
        args = [sys.executable, "-m", "exodesign.cli", *args, "--timings"] + (["--serial"] if serial else [])
    else:
        args = [sys.executable, "-c", _FROM_SOURCE, str(source), *args]
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(args, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the command and the helpers it waited for
    cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
    assert r.returncode == 0, r.stderr
    if source is not None:
        return {"total": wall, "CPU, all processes": cpu}
    line = [ln for ln in r.stderr.splitlines() if ln.startswith("timings [s]")][-1]
    got = {k: float(v) for k, v in re.findall(r"(\w+) ([0-9.]+)", line.split(":", 1)[1])}
    helper = dict(re.findall(r"(report|kit) [0-9.]+ \(helper imports ([0-9.]+)[;)]", line))
    return {"start-up": wall - got["total"], "optimizer": got["optimizer"], "record": got["record"],
            "report": got["report"], "report helper imports": float(helper["report"]),
            "  then: wait for the elements": got.get("waited", 0.0),
            "  then: measure the elements": got.get("measured", 0.0), "kit": got["kit"],
            "kit helper imports": float(helper["kit"]), "outputs": got["outputs"],
            "total": wall,
            "CPU, all processes": cpu}


#: ``python -c`` code running the CLI of the package under argv[1] (the editable install's finder,
#: which would find this checkout first, set aside)
_FROM_SOURCE = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path if '__editable__' not in "
                "getattr(f, '__module__', '')]; sys.path.insert(0, sys.argv.pop(1)); "
                "import exodesign; from exodesign.cli import main; sys.exit(main(sys.argv[1:]))")


def _checkout(rev: str, into: Path) -> Path:
    """The package ``exodesign/`` of git revision ``rev`` extracted under ``into`` (for PYTHONPATH)."""
    root = Path(__file__).resolve().parents[1]
    tar = subprocess.run(["git", "-C", str(root), "archive", rev, "exodesign"], capture_output=True, check=True).stdout
    into.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=tar, check=True)
    code = _FROM_SOURCE.replace("from exodesign.cli import main; sys.exit(main(sys.argv[1:]))",
                                "print(exodesign.__file__)")
    out = subprocess.run([sys.executable, "-c", code, str(into)], capture_output=True, text=True, check=True).stdout
    assert Path(out.strip()).is_relative_to(into), out  # the old source, not this checkout
    return into


def bench_pipelines(n: int, repeat: int, against=None) -> None:
    runs = {"parallel": [], "serial": []}
    with tempfile.TemporaryDirectory() as tmp:
        old = None if against is None else _checkout(against, Path(tmp) / "old")
        if old is not None:
            runs["old"] = []
        for i in range(repeat):
            modes = list(runs) if i % 2 == 0 else list(runs)[::-1]
            for mode in modes:
                runs[mode].append(run_fit(Path(tmp) / mode, n, mode == "serial", old if mode == "old" else None))
    if against is not None:
        olds = runs.pop("old")
        o, oc = (statistics.median(r[k] for r in olds) for k in ("total", "CPU, all processes"))
        p, pc = (statistics.median(r[k] for r in runs["parallel"]) for k in ("total", "CPU, all processes"))
        print(f"exodesign fit at {against} (the earlier pipeline), same runs: {o:.2f} s ({oc:.2f} s CPU); "
              f"now {p:.2f} s ({pc:.2f} s CPU): {o / p:.2f}x wall, {oc / pc:.2f}x CPU")
    med = {m: {k: statistics.median(r[k] for r in rs) for k in STAGES} for m, rs in runs.items()}
    print(f"exodesign fit --height 1.89 --starts {n}: median of {repeat} runs each, alternating [s]")
    print(f"  {'stage':26s}{'parallel':>10s}{'serial':>10s}{'ratio':>8s}")
    for k in STAGES:
        p, s = med["parallel"][k], med["serial"][k]
        ratio = f"{s / p:7.2f}x" if p > 0.05 else ""
        print(f"  {k:26s}{p:10.2f}{s:10.2f}{ratio:>8s}")
    p, s = med["parallel"], med["serial"]
    print(f"  {'without the optimizer':26s}{p['total'] - p['optimizer']:10.2f}{s['total'] - s['optimizer']:10.2f}"
          f"{(s['total'] - s['optimizer']) / (p['total'] - p['optimizer']):7.2f}x   (target about 2.5 s)")
    print(f"  start-up {p['start-up']:.2f} s (target <= 0.7 s: {'met' if p['start-up'] <= 0.7 else 'not met'}); "
          f"outputs {p['outputs']:.2f} s (target <= 1.5 s: {'met' if p['outputs'] <= 1.5 else 'not met'})")
    print(f"  whole command: {p['total']:.1f} s parallel, {s['total']:.1f} s serial (target <= 5 s: "
          f"{'met' if p['total'] <= 5.0 else 'not met'})")
    print("  (report and kit: each helper's own job time; in parallel they overlap, 'outputs' is the wall "
          "time from the optimum to every file staged; a helper imports at idle priority (Linux), so its "
          "imports take whatever CPU is left)")


def _fit_inputs():
    """The 1.89 m design and the arguments of ``fit``'s report job (one optimizer start)."""
    from exodesign.body.postures import posture_limits
    from exodesign.design import default_mass_kg, design_from_optimization
    from exodesign.human import Subject
    from exodesign.optimize import optimize_design

    s = Subject(1.89, default_mass_kg(1.89), "M")
    post = posture_limits("lifting", payload_kg=20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = optimize_design(s, n_starts=1, postures=post)
    design = design_from_optimization(res, s, name="bench", postures=post)
    ev, base = res.evaluation, res.baseline
    return design, (design, res.tissue, s, post, (ev.theta_deg, ev.capacity_Nm, ev.demand_Nm),
                    (base.theta_deg, base.moment_arm_m), 72)


def bench_report() -> None:
    import exodesign.plots.design as pd
    from exodesign.cli.fit import _report_job
    from exodesign.plots import canvas

    _, args = _fit_inputs()

    def timed():
        t0 = time.perf_counter()
        png, _ = _report_job(*args)
        return time.perf_counter() - t0, len(png)

    timed()  # fonts and caches, as the helper has them after its imports
    fixed = [timed()[0] for _ in range(3)]
    own_figure, own_png = pd._figure, pd._png

    def earlier_figure(figsize):  # the earlier report: a grid without margins, then tight_layout
        fig = own_figure(figsize)
        grid = fig.add_gridspec
        fig.add_gridspec = lambda *a, **k: grid(*a, height_ratios=k["height_ratios"])
        return fig

    pd._figure, pd._png = earlier_figure, (lambda fig, dpi, tight=True: canvas.png(fig, dpi, tight=True))
    try:
        tight = [timed()[0] for _ in range(3)]
    finally:
        pd._figure, pd._png = own_figure, own_png
    f, t = statistics.median(fixed), statistics.median(tight)
    print(f"report PNG (force map, mask and figure, 1600 x 1050 px): fixed layout {f:.2f} s, with tight_layout "
          f"{t:.2f} s: {t / f:.2f}x")


def _cpu(children: bool = False) -> float:
    t = os.times()
    return t.children_user + t.children_system if children else t.user + t.system


def _report_side(conn, counters):
    """The spawned stand-in for ``fit``'s report helper: its report drawn once to warm up, then timed (that CPU time
    [s] sent first), then the chain elements measured for the kit (shared with it over the counters), as the helper
    does after its report."""
    from exodesign.cli.fit import _measure_for_kit, _report_job
    from exodesign.cli.workers import PeerEnd

    args = _fit_inputs()[1]
    _report_job(*args)
    c = _cpu()
    _report_job(*args)
    conn.send(_cpu() - c)
    _measure_for_kit(PeerEnd(conn, counters))


def _peer_process():
    """A spawned process serving ``fit``'s part checks once (the report helper's second task), our end of its pipe
    and the report's drawing time [s CPU] there; it has imported what it needs when this returns (spawned: this
    process has manifold3d's threads)."""
    import multiprocessing as mp

    from exodesign.cli.workers import PeerEnd

    ctx = mp.get_context("spawn")
    ours, theirs = ctx.Pipe()
    counters = ctx.Array("q", 2)  # the channel's shared task counters (fit makes them before it forks)
    proc = ctx.Process(target=_report_side, args=(theirs, counters), daemon=True)
    proc.start()
    theirs.close()
    return proc, PeerEnd(ours, counters), ours.recv()  # its imports and its report, outside the timing


def bench_kit(repeat: int) -> None:
    """The kit job of ``fit`` (the quick kit) in this process: its split by stage, and the chain elements measured in
    another process (what the report helper does for the kit helper) against all in one process. Each stage is
    given in CPU seconds of the process that does it (what an idle machine takes in wall time, whatever the load
    now); the idle estimate of the kit helper's critical path is the build, then the longer of its own share (its
    checks and the part files) and the other process's, then the report files."""
    from exodesign.cli import export
    from exodesign.cli.fit import _elements_elsewhere
    from exodesign.design import load_design
    from exodesign.fabrication import build_kit, check_kit, check_posed_arrays, posed_arrays

    with tempfile.TemporaryDirectory() as tmp:  # the optimizer in its own process: its solver threads stay there
        subprocess.run([sys.executable, "-m", "exodesign.cli", "fit", "--height", "1.89", "--no-cad", "--out", tmp],
                       capture_output=True, check=True)
        design = load_design(next(Path(tmp).glob("*.json")))
    rows = {k: [] for k in ("build", "checks (check_kit, no sweep)", "  of which the elements (arrays)",
                            "report (other process, first)",
                            "files (STL, 3MF, BOM, report)", "kit, one process", "kit, one process: wall now",
                            "kit, with a helper: this process", "kit, with a helper: wall now",
                            "  elements measured in this process")}
    with tempfile.TemporaryDirectory() as tmp:
        export.write_kit(design, Path(tmp) / "warm", quick=True)  # caches, as the helper has them after its imports
        for i in range(repeat):
            c = _cpu()
            kit = build_kit(design)
            for solid, _ in kit.parts.values():
                solid.num_vert()  # the CSG is evaluated lazily: count it in the build
            rows["build"].append(_cpu() - c)
            names = [n for n in kit.parts if n.startswith("element_")]
            c = _cpu()
            check_posed_arrays(kit.print_profile, posed_arrays(kit, names))
            rows["  of which the elements (arrays)"].append(_cpu() - c)
            c = _cpu()
            check_kit(kit, sweep=False)
            rows["checks (check_kit, no sweep)"].append(_cpu() - c)
            c, t = _cpu(), time.perf_counter()
            export.write_kit(design, Path(tmp) / f"one{i}", quick=True)
            rows["kit, one process"].append(_cpu() - c)
            rows["kit, one process: wall now"].append(time.perf_counter() - t)
            rows["files (STL, 3MF, BOM, report)"].append(rows["kit, one process"][-1] - rows["build"][-1]
                                                         - rows["checks (check_kit, no sweep)"][-1])
            proc, peer, draw = _peer_process()
            rows["report (other process, first)"].append(draw)
            try:
                helper, where = _elements_elsewhere(peer)
                c, t = _cpu(), time.perf_counter()
                export.write_kit(design, Path(tmp) / f"par{i}", quick=True, helper=helper)
                rows["kit, with a helper: wall now"].append(time.perf_counter() - t)
                rows["kit, with a helper: this process"].append(_cpu() - c)
                assert sum(where) == len(names) and where[1] > 0, where  # the other process took some
                rows["  elements measured in this process"].append(where[0])
            finally:
                peer.close()
                proc.join(10)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"the quick kit of the 1.89 m design (exodesign fit's kit job), median of {repeat} [s CPU of the process "
          f"doing it]")
    for k, v in med.items():
        print(f"  {k:36s}{v:7.2f}")
    build, files, el = med["build"], med["files (STL, 3MF, BOM, report)"], med["  of which the elements (arrays)"]
    own = med["checks (check_kit, no sweep)"] - el
    one = med["kit, one process"]
    draw = med["report (other process, first)"]
    # the report helper takes elements from the front once it has drawn the report (begun with the kit's build);
    # this process takes them from the back once its own checks and part files are done: they end together, unless
    # one process's own share is the longer
    late = max(draw - build, 0.0)
    shared = max(own + files, (own + files + el + late) / 2.0)
    idle = build + min(max(shared, late), own + files + el)
    print(f"  idle estimate of the kit helper's path: one process {one:.2f} s; the elements shared with the other "
          f"process {idle:.2f} s (build {build:.2f}; then its own checks and files {own + files:.2f} and the elements "
          f"{el:.2f}, shared with the other process from {late:.2f} s after the build): {one / idle:.2f}x")


def bench_optimum(n: int) -> None:
    from exodesign.design import default_mass_kg
    from exodesign.human import Subject
    from exodesign.optimize import optimize_design

    s = Subject(1.89, default_mass_kg(1.89), "M")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = optimize_design(s, n_starts=n)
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


if __name__ == "__main__":
    argv = sys.argv[1:]
    repeat = 2
    if "--repeat" in argv:
        i = argv.index("--repeat")
        repeat = int(argv[i + 1])
        del argv[i:i + 2]
    against = None
    if "--against" in argv:
        i = argv.index("--against")
        against = argv[i + 1]
        del argv[i:i + 2]
    kit_only = "--kit-only" in argv
    argv = [a for a in argv if a != "--kit-only"]
    skip_optimum = "--no-optimum" in argv
    argv = [a for a in argv if a != "--no-optimum"]
    n = int(argv[0]) if argv else 2
    la = os.getloadavg()
    print(f"load average {la[0]:.1f} / {la[1]:.1f} (1 / 5 min) on {os.cpu_count()} cores before the runs")
    if kit_only:
        bench_kit(repeat)
        sys.exit(0)
    bench_pipelines(n, repeat, against)
    bench_kit(repeat)
    bench_report()
    if not skip_optimum:
        bench_optimum(n)
