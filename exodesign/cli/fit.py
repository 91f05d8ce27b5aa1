"""``exodesign fit`` (size a design for a person) and ``exodesign check`` (a design on a person)."""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
from pathlib import Path

from ..checks import InfeasibleDesignError, InputError
from .workers import PEER, Channel, Worker, can_fork, remote_error, send_outcome

__all__ = ["register", "cmd_fit", "cmd_check"]


def _fit_paths(args, name):
    design = Path(args.out) / f"{name}.json"
    report = Path(args.out) / f"{name}_report.png"
    cad = None if args.no_cad else Path(args.cad) / name
    return design, report, cad


def _fit_outputs(design_path, report_path, cad_dir):
    from ..outputs import OutputSet
    from .export import kit_outputs

    return OutputSet(files=[design_path, report_path], folders=[] if cad_dir is None else [kit_outputs(cad_dir)])


def cmd_fit(args) -> int:
    """Size a design for one person: optimize, record, report figure, chain meshes.

    The report and the kit are built in two helper processes (:mod:`exodesign.cli.workers`), forked
    after the preflight: they import matplotlib and trimesh while the optimizer runs, then build at the
    same time. ``--serial`` builds both here, one after the other: the same files.
    """
    from ..body.postures import posture_limits
    from ..checks import check_int, check_range
    from ..design import check_name
    from ..outputs import OutputSet, preflight, staged

    if getattr(args, "measures", None) is not None:  # the output folders first, as with --height; the file names
        folders = {Path(args.out)} | (set() if args.no_cad else {Path(args.cad)})  # need the person's stature
        preflight(OutputSet(folders=[(f, []) for f in sorted(folders)]), force=args.force)
    subject, mass_note, tissue = _subject_from_args(args)
    height, mass = subject.height_m, subject.mass_kg
    payload = check_range("--payload", args.payload, 0.0, 60.0, "kg")
    standoff = check_range("--standoff-max", args.standoff_max, 0.01, 0.10, "m")
    margin = check_range("--margin", args.margin, 0.0, 0.10, "m")
    if margin > standoff:
        raise InputError(f"--margin = {margin:g} m is outside the valid range [0, {standoff:g}] m: it may not exceed "
                         "--standoff-max (D, on the thigh cuff, must clear the thigh by the margin)")
    protrusion = check_range("--protrusion", args.protrusion, 0.01, 0.15, "m")
    travel_max = None if args.travel_max is None else check_range("--travel-max", args.travel_max, 0.05, 2.0, "m")
    assist = check_range("--assist", args.assist, 0.1, 100.0, "%") / 100.0
    require = None if args.require_assist is None else check_range("--require-assist", args.require_assist, 0.1, 100.0, "%") / 100.0
    starts = check_int("--starts", args.starts, 1, 64)
    dpi = check_int("--dpi", args.dpi, 50, 300)
    name = check_name(args.name, "--name") if args.name is not None else f"exo-{round(height * 100):d}cm-{subject.sex}"
    design_path, report_path, cad_dir = _fit_paths(args, name)
    outputs = _fit_outputs(design_path, report_path, cad_dir)
    preflight(outputs, force=args.force)  # every location, before any work (and before CasADi is imported)
    # fork only a single-threaded process (a thread holding a lock at the fork would hang the child)
    parallel = not args.serial and threading.active_count() == 1
    t_start = time.perf_counter()
    # the helpers fork now (no threads yet, CasADi not imported) and import matplotlib / trimesh on the
    # second core while the optimizer runs on this one; each is stopped before the staging is removed
    # the report helper, once the report is written, measures chain elements for the kit helper (over this pipe)
    channel = Channel(parallel and cad_dir is not None and _cores() >= 2)
    with Worker("report", _REPORT_IMPORTS, parallel=parallel, peer=channel.end(0)) as report_w, \
            Worker("kit", _KIT_IMPORTS, parallel=parallel and cad_dir is not None, peer=channel.end(1)) as kit_w:
        channel.close()  # each helper holds its own end now
        t_forked = time.perf_counter()
        from ..design import design_from_optimization, save_design
        from ..optimize import optimize_design

        postures = posture_limits(args.postures, payload_kg=payload)
        print(f"subject: {height:.2f} m, {mass:.1f} kg{mass_note}, sex {subject.sex}; payload {payload:g} kg; "
              f"assistance {assist * 100:.0f} %; postures {postures.name!r}", flush=True)

        def progress(line):
            print("  " + line, file=sys.stderr, flush=True)

        t0 = time.perf_counter()
        res = optimize_design(subject, tissue=tissue, margin_m=margin, protrusion_max_m=protrusion, assist=assist,
                              require_assist=require, postures=postures, n_starts=starts, standoff_max_m=standoff,
                              travel_max_m=travel_max, warm_start=not args.cold, progress=progress,
                              expand=bool(args.cold))  # one subject from its anchor: the MX solver builds quicker
        t_opt = time.perf_counter() - t0
        t0 = time.perf_counter()
        design = design_from_optimization(res, subject, name=name, postures=postures)
        t_record = time.perf_counter() - t0
        _print_fit(design, res)
        if not res.success:
            ev = res.evaluation
            raise InfeasibleDesignError(
                f"the optimum fails the dense check (clearance {ev.min_clearance_m * 1e3:.1f} mm, protrusion "
                f"{ev.max_protrusion_m * 1e3:.1f} mm)", constraint="clearance")
        ev, base = res.evaluation, res.baseline  # the optimizer's dense check: not evaluated again
        kit = None
        with staged(outputs, force=args.force) as st:  # all outputs or none
            try:
                t0 = time.perf_counter()
                if cad_dir is not None:  # the kit first: it is the longer job
                    kit_w.submit(_kit_job, design, str(st.folder(cad_dir)), PEER)
                report_w.submit(_report_job, design, res.tissue, subject, postures,
                                (ev.theta_deg, ev.capacity_Nm, ev.demand_Nm / assist),
                                (base.theta_deg, base.moment_arm_m), dpi, PEER)
                save_design(design, st.file(design_path))
                png, for_kit = report_w.result()
                st.file(report_path).write_bytes(png)  # inline: the report before the kit
                if cad_dir is not None:
                    kit = kit_w.result()
                t_out = time.perf_counter() - t0
            except BaseException:
                kit_w.stop()  # no helper may write into the staging folders while they are removed
                report_w.stop()
                raise
    print(f"wrote {design_path}")
    print(f"wrote {report_path}")
    if kit is not None:
        n_files, summary, kit_where = kit
        print(f"wrote the kit of {design.n_elements} elements ({n_files} files) to {cad_dir}")
        print(summary)
    if args.timings:
        _print_timings(report_w.parallel, time.perf_counter() - t_start, t_forked - t_start, t_opt, t_record,
                       t_out, report_w.times, kit_w.times if cad_dir is not None else None,
                       kit_where if kit is not None else None, for_kit)
    return 0


#: Modules the helpers import while the optimizer runs (each also imported by its job, if this failed).
_REPORT_IMPORTS = ("matplotlib.figure", "matplotlib.backends.backend_agg", "shapely", "exodesign.plots",
                   "exodesign.calibration",  # its scipy.optimize (0.3 s) for eq. 6 in the moment-arm panel
                   "exodesign.plots.design", "exodesign.plots.device", "exodesign.tissue", "exodesign.optimize")
_KIT_IMPORTS = ("trimesh", "manifold3d", "exodesign.fabrication", "exodesign.cli.export", "exodesign.plots")


def _print_fit(design, res) -> None:
    """The design, its figures against the scaled Table I, and the optimizer's outcome (stdout)."""
    ev, base = res.evaluation, res.baseline
    print(design.profile.summary())
    a = design.attachment
    print(f"attachment [m]: c1={a.c1:.4f} c2={a.c2:.4f} c3={a.c3:.4f} c4={a.c4:.4f}")
    m = design.metrics
    print(f"{'':28s}{'optimized':>12s}{'scaled Table I':>16s}")
    rows = [
        ("peak force @ assist [N]", ev.peak_force_N, base.peak_force_N, "{:.0f}"),
        ("min clearance [mm]", ev.min_clearance_m * 1e3, base.min_clearance_m * 1e3, "{:.1f}"),
        ("max protrusion [mm]", ev.max_protrusion_m * 1e3, base.max_protrusion_m * 1e3, "{:.1f}"),
        ("deliverable assistance [%]", ev.max_assist_fraction * 100, base.max_assist_fraction * 100, "{:.1f}"),
    ]
    for label, v1, v2, f in rows:
        print(f"{label:28s}{f.format(v1):>12s}{f.format(v2):>16s}")
    wp = m["worst_pose_deg"]
    print(f"max required force at 100 % assistance: {m['max_required_force_N']:.0f} N at ADA {wp['ada']:.0f}, "
          f"KFA {wp['kfa']:.0f}, HFA {wp['hfa']:.0f} deg (paper: 323.9 N at -30, 50, 14 deg)")
    t145 = m["assist_torque_at_145_deg_Nm"]
    print(f"max assistive torque (belt at 200 %): {m['max_assist_torque_Nm']:.1f} N m; at 145 deg "
          f"{t145['belt_max_elongation']:.1f} N m (belt at 200 %) or {t145['paper_force_323_9_N']:.1f} N m "
          f"(323.9 N), the two readings of the paper's 38 N m; tendon travel "
          f"{m['tendon_travel_m'] * 1e3:.0f} mm = {m['pulley_rotation_deg']:.0f} deg of pulley")
    lo, hi = res.spread_peak_force_N
    print(f"optimizer: {res.status}, {len(res.starts)} solves, peak-force spread {lo:.1f}-{hi:.1f} N, "
          f"{res.seconds:.1f} s")
    print("  on a bound: " + (", ".join(f"{b['name']} ({b['bound']}, {b['kind']})" for b in res.on_bounds)
                              or "none"))
    print("  active constraints (multiplier [N per unit]): " + ("; ".join(
        f"{a['name']}" + ("" if a["theta_deg"] is None else f" at {a['theta_deg']:.0f} deg")
        + f" ({a['multiplier']:.3g} N/{a['unit']})" for a in res.active[:8]) or "none"))


def _print_timings(parallel, total, fork, opt, record, out, report, kit, kit_where=None, for_kit=None) -> None:
    """``--timings``: the stages of this run on stderr [s] (``bench/bench_fit.py`` reads them).

    ``report`` is the report's own job; ``for_kit`` (:func:`_measure_for_kit`'s times, or None) what the report
    helper did for the kit helper after it, given apart."""
    mode = "parallel (report and kit in helper processes)" if parallel else "serial (one process)"
    extra = 0.0 if for_kit is None else for_kit["wait_s"] + for_kit["measure_s"]
    elements = "" if for_kit is None else (f"; then waited {for_kit['wait_s']:.2f} for the kit's chain elements, "
                                           f"measured {for_kit['measure_s']:.2f}")
    parts = [f"fork {fork:.2f}", f"optimizer {opt:.2f}", f"record {record:.2f}",
             f"report {report['job_s'] - extra:.2f} (helper imports {report['prepare_s']:.2f}{elements})"]
    if kit is not None:
        here, there = kit_where if kit_where is not None else ("?", "?")
        parts.append(f"kit {kit['job_s']:.2f} (helper imports {kit['prepare_s']:.2f}; chain element parts measured: "
                     f"{here} here, {there} in the report helper)")
    parts += [f"outputs {out:.2f}", f"total {total:.2f}"]
    print(f"timings [s], {mode}: " + "; ".join(parts), file=sys.stderr)


def _report_job(design, tissue, subject, postures, capacity, baseline, dpi, peer=None):
    """The report PNG: the required-force map over the design's envelope, masked where nothing balances.

    ``peer`` (the report helper's end of the channel to the kit helper, or None): once the report is made, measure
    the chain elements the kit helper sends (:func:`_measure_for_kit`) before returning.

    Returns
    -------
    (bytes, dict or None): the PNG, and the times of the chain elements measured for the kit helper (``wait_s``,
    ``measure_s`` [s], :func:`_measure_for_kit`; None when none came), for ``--timings``
    """
    from ..human import torque_map
    from ..optimize import required_force_map
    from ..plots import report_png

    ada, kfa, force = required_force_map(subject, design.profile, design.attachment, postures=postures)
    _, balanced = torque_map(subject, ada, kfa, postures=postures)  # the same envelope as the map
    png = report_png(design, tissue, force_map=(ada, kfa, force, balanced), capacity=capacity, baseline=baseline,
                     dpi=dpi)
    return png, (None if peer is None else _measure_for_kit(peer))


def _measure_for_kit(peer):
    """The report helper's second task: measure chain elements for the kit helper.

    The kit helper sends the elements' print-pose meshes as arrays over ``peer`` and offers their indices
    (:meth:`~exodesign.cli.workers.PeerEnd.offer`); this process takes them from the front, the kit helper from
    the back once its own parts are done, so that whichever is free measures (:meth:`~.PeerEnd.take`), and sends
    back the figures of those it took (:func:`~exodesign.fabrication.part_checks.check_posed_arrays`); an exception
    goes back too (raised in the kit helper). Nothing comes (EOF) when the kit helper measured everything itself or
    is gone: None. Else dict(wait_s: until the meshes came, measure_s: until the figures were sent [s], n: how many
    it measured).
    """
    from ..fabrication.part_checks import check_posed_arrays  # while the kit is being built

    t0 = time.perf_counter()
    try:
        profile, arrays = peer.recv()
    except (EOFError, OSError):
        return None
    t1 = time.perf_counter()
    names, got = list(arrays), {}
    try:
        while (k := peer.take()) is not None:
            got[names[k]] = check_posed_arrays(profile, {names[k]: arrays[names[k]]})[names[k]]
        out = ("ok", got)
    except Exception as exc:  # noqa: BLE001 - every outcome goes back to the kit helper
        out = ("err", exc, "".join(traceback.format_exception(exc)))
    send_outcome(peer, out, "report helper")  # nothing if the kit helper is gone
    return dict(wait_s=t1 - t0, measure_s=time.perf_counter() - t1, n=len(got))


def _elements_elsewhere(peer):
    """``check_kit``'s ``helper`` in the kit helper: share the chain elements with the report helper over ``peer``.

    The meshes are sent from a thread (the report helper may still be drawing the report, and a pipe holds 64 kB)
    and the elements offered on the channel's counters; this process measures its own parts meanwhile, then takes
    elements from the back while the report helper takes them from the front (:func:`_measure_for_kit`), and
    collects the report helper's figures if it took any (it is at most one element behind). Every element is
    measured on the same rebuilt mesh either way (:func:`~exodesign.fabrication.part_checks.check_part`), so the
    figures are the same floats. If the report helper is gone before it answers (killed, or its report failed), the
    elements it took are measured here. If the meshes could not be sent
    (:func:`~exodesign.fabrication.part_checks.posed_arrays` raised in the thread), the report helper never takes
    one, this process measures them all (raising what the measuring raises) and the report helper reads EOF when
    this job ends. ``where`` records ``[n measured here, n there]``.
    """
    import threading

    where = [0, 0]

    def helper(kit, names):
        from ..fabrication.part_checks import check_part, posed_arrays

        def send():
            try:
                peer.send((kit.print_profile, posed_arrays(kit, names)))
            except Exception:  # noqa: BLE001 - nothing reached the report helper, so it takes nothing: all here
                pass

        peer.offer(len(names))
        sender = threading.Thread(target=send, name="exodesign-send-elements", daemon=True)
        sender.start()

        def wait():
            got = {}
            while (k := peer.take(back=True)) is not None:  # the report helper takes from the front meanwhile
                got[names[k]] = check_part(kit, names[k])
            if len(got) < len(names):  # the report helper took the others: it has the meshes, it answers
                sender.join()
                try:
                    msg = peer.recv()
                except (EOFError, OSError):
                    msg = ("gone",)
                if msg[0] == "err":
                    raise remote_error(msg[1], msg[2])
                if msg[0] == "ok":
                    got.update(msg[1])
                    where[1] = len(msg[1])
            for name in names:  # what the report helper took and never reported (it is gone): here
                if name not in got:
                    got[name] = check_part(kit, name)
            where[0] = len(names) - where[1]
            return {name: got[name] for name in names}

        return wait

    return helper, where


def _kit_job(design, folder, peer=None):
    """Write the kit of ``design`` into the staging ``folder``; returns (number of files, the report's summary, how
    many chain element parts were measured here and how many in the report helper).

    ``peer`` (the kit helper's end of the channel to the report helper, or None): the elements are measured there
    (:func:`_elements_elsewhere`) while this process measures the rest and writes the part files.
    """
    from . import export

    helper, where = (None, None) if peer is None else _elements_elsewhere(peer)
    try:
        rep = export.write_kit(design, folder, quick=True, helper=helper)  # no sweep, no figures: export makes them
    except BaseException:
        if peer is not None:  # withdraw the elements nobody took: the report helper stops after the one it is on
            peer.offer(0)  # (else it measured them all for nobody, and the main process waits for the report first)
        raise
    n = sum(1 for name in rep.parts if name.startswith("element_"))
    return len(rep.files), rep.summary(), ((n, 0) if where is None else tuple(where))


def _cores() -> int:
    """CPUs this process may run on (a second process on one core only adds its overhead)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _subject_from_args(args):
    from ..checks import InputError, check_range
    from ..design import DEFAULT_BMI, default_mass_kg
    from ..human import HEIGHT_RANGE_M, Subject

    if getattr(args, "measures", None) is not None:  # a person from measures (exodesign.population.anthropometry)
        from ..population.anthropometry import read_person

        clash = [o for o, v in (("--mass", args.mass), ("--sex", args.sex)) if v is not None]
        if clash:
            raise InputError(f"{', '.join(clash)} cannot be given with --measures {args.measures} (the file gives them)")
        person = read_person(args.measures)
        note = "" if "mass_kg" in person.measures else f" (no mass_kg: BMI {DEFAULT_BMI:g} kg/m^2 default)"
        given = sorted(set(person.measures) - {"stature_mm"})
        note += f"; measures from {args.measures} ({', '.join(given) or 'stature only'})"
        return person.subject(), note, person.tissue()
    height = check_range("--height", args.height, *HEIGHT_RANGE_M, "m")
    sex = args.sex or "M"
    if args.mass is None:
        return (Subject(height, default_mass_kg(height), sex), f" (no --mass: BMI {DEFAULT_BMI:g} kg/m^2 default)",
                None)
    return Subject(height, check_range("--mass", args.mass, 30.0, 250.0, "kg"), sex), "", None


def cmd_check(args) -> int:
    """Check an existing design for a person: clearance, protrusion, force, deliverable assistance."""
    from ..body.postures import PostureLimits, posture_limits
    from ..checks import check_range
    from ..design import load_design
    from ..elastic import ElasticElement
    from ..sizing.evaluate import DENSE_TOL_M, evaluate_design

    design = load_design(args.design)
    subject, note, tissue = _subject_from_args(args)
    payload = check_range("--payload", args.payload, 0.0, 60.0, "kg")
    margin = check_range("--margin", args.margin, 0.0, 0.10, "m")
    protrusion = check_range("--protrusion", args.protrusion, 0.01, 0.15, "m")
    if args.postures is None and design.postures is not None:  # the envelope the design was sized for
        postures = posture_limits(PostureLimits.from_dict(design.postures), payload_kg=payload)
    else:
        postures = posture_limits(args.postures, payload_kg=payload)
    belt = ElasticElement.from_dict(design.elastic) if design.elastic else None  # the design's own belt
    ev = evaluate_design(design.profile, design.attachment, subject, tissue=tissue, postures=postures, elastic=belt)
    print(f"design {design.name} on {subject.height_m:.2f} m, {subject.mass_kg:.1f} kg{note}, sex {subject.sex}; "
          f"payload {payload:g} kg; postures {postures.name!r}; belt {belt.name if belt else 'Type 1'} "
          "(checked every 1 deg, NumPy and shapely)")
    print(f"  min clearance      {ev.min_clearance_m * 1e3:7.1f} mm (chain body and tendon) at {ev.clearance_at_deg:.0f} deg ({ev.part_at_min}); "
          f"shapely {ev.shapely_clearance_m * 1e3:.1f} mm; margin {margin * 1e3:.0f} mm (tolerance 0.5 mm)")
    print(f"  max protrusion     {ev.max_protrusion_m * 1e3:7.1f} mm (outer surface from the skin under it); limit {protrusion * 1e3:.0f} mm")
    print(f"  peak force (100 %) {ev.peak_force_N:7.0f} N; deliverable assistance {ev.max_assist_fraction * 100:.1f} %")
    tol = DENSE_TOL_M  # the same tolerance as fit's dense check: what fit writes, check passes
    failed = [name for name, bad in (("clearance", ev.min_clearance_m < margin - tol),
                                     ("protrusion", ev.max_protrusion_m > protrusion + tol)) if bad]
    if failed:
        raise InfeasibleDesignError(f"design {design.name} fails the {' and '.join(failed)} check for this subject",
                                    constraint=failed[0])
    print("  passes")
    return 0


def _person_args(p) -> None:
    """``--height`` or ``--measures``, exactly one."""
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--height", type=float, help="stature [m], 1.40-2.00")
    who.add_argument("--measures", metavar="PATH", help="person.json or person.csv of ANSUR II measures "
                     "(sex, stature_mm and any others; mm, kg), instead of --height/--mass/--sex")


def register(sub) -> None:
    """Add ``fit`` and ``check`` to the sub-command parsers ``sub``."""
    f = sub.add_parser("fit", help="size a design for a person: optimize, write JSON, report and meshes")
    _person_args(f)
    f.add_argument("--mass", type=float, help="body mass [kg], 30-250 (default: BMI 25 for the height)")
    f.add_argument("--sex", choices=("M", "F"), help="sex for the anthropometry (default M)")
    f.add_argument("--payload", type=float, default=20.0, help="payload in the hands [kg] (default 20)")
    f.add_argument("--margin", type=float, default=0.010,
                   help="clearance of the chain body and tendon from the tissue [m], 0 to --standoff-max (default 0.010)")
    f.add_argument("--protrusion", type=float, default=0.050,
                   help="largest distance of the chain from the skin [m] (default 0.050)")
    f.add_argument("--standoff-max", type=float, default=0.03,
                   help="largest distance of the Bowden termination D from the thigh [m], 0.01-0.10 (default 0.03)")
    f.add_argument("--travel-max", type=float,
                   help="largest tendon travel (path change 0-145 deg + belt stretch) [m], 0.05-2 (default: free)")
    f.add_argument("--postures", choices=("paper", "lifting", "extreme"), default="lifting",
                   help="posture envelope of the demand (default lifting; see exodesign.body.postures)")
    f.add_argument("--assist", type=float, default=100.0, help="assistance level P [%%] (default 100)")
    f.add_argument("--require-assist", type=float, help="require the drive to deliver this assistance [%%]")
    f.add_argument("--starts", type=int, default=2,
                   help="optimizer multistart count (default 2: the shipped table of optima gives the first start)")
    f.add_argument("--cold", action="store_true", help="start from the scaled Table I, not the table of optima")
    f.add_argument("--dpi", type=int, default=72, help="report figure resolution [dpi], 50-300 (default 72)")
    f.add_argument("--name", help="design name (default exo-<height cm>cm-<sex>)")
    f.add_argument("--out", default="designs", help="directory for the design JSON and report (default designs)")
    f.add_argument("--cad", default="cad_out", help="directory for the meshes (default cad_out)")
    f.add_argument("--no-cad", action="store_true", help="do not write meshes")
    f.add_argument("--force", action="store_true", help="overwrite existing files")
    f.add_argument("--serial", action="store_true",
                   help="build the report and the kit one after the other in this process (slower; the same files)")
    f.add_argument("--timings", action="store_true", help="print the time of each stage on stderr")
    f.set_defaults(func=cmd_fit)

    k = sub.add_parser("check", help="check a design for a person (clearance, protrusion, force)")
    k.add_argument("design", help="design JSON")
    _person_args(k)
    k.add_argument("--mass", type=float, help="body mass [kg], 30-250 (default: BMI 25 for the height)")
    k.add_argument("--sex", choices=("M", "F"), help="sex for the anthropometry (default M)")
    k.add_argument("--payload", type=float, default=20.0, help="payload in the hands [kg] (default 20)")
    k.add_argument("--margin", type=float, default=0.010, help="tissue clearance margin [m] (default 0.010)")
    k.add_argument("--protrusion", type=float, default=0.050, help="protrusion limit [m] (default 0.050)")
    k.add_argument("--postures", choices=("paper", "lifting", "extreme"),
                   help="posture envelope of the demand (default: the design's own, else lifting)")
    k.set_defaults(func=cmd_check)
