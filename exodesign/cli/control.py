"""``exodesign simulate`` (a Fig. 10 cycle in closed loop) and ``exodesign tables`` (firmware tables)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["register", "cmd_simulate", "cmd_tables"]


def _arg(name: str, value, lo: float, hi: float, unit: str) -> float:
    """``value`` in ``[lo, hi]``, else InputError naming ``name``, the value and the range (NaN and inf too)."""
    import math

    from ..checks import InputError, check_range

    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{name} = {value} {unit} is outside the valid range [{lo:g}, {hi:g}] {unit} (not finite)")
    return check_range(name, value, lo, hi, unit)


def cmd_simulate(args) -> int:
    """Simulate a cycle on a design at an assistance level; print the metrics, write the figure and CSV.

    Exit 0 for a run that ends as planned (no trip, or the trip of an injected fault); exit 1 naming the
    fault for a run whose controller tripped with no fault injected (the figure and CSV are still written:
    they show what tripped it); exit 2 for bad input, a fault time outside the run included.
    """
    from ..checks import InfeasibleDesignError, InputError, check_int
    from ..outputs import OutputSet, preflight, staged

    out = Path(args.out) if args.out else None
    csv = Path(args.csv) if args.csv else None
    outputs = OutputSet(files=[p for p in (out, csv) if p is not None])
    preflight(outputs, force=args.force)  # before any work: nothing half-written
    from ..control import Plant, parse_fault, simulate
    from ..design import load_design

    design = load_design(args.design)
    assist = _arg("--assist", args.assist, 0.0, 100.0, "%") / 100.0
    payload = _arg("--payload", args.payload, 0.0, 60.0, "kg")
    duration = _arg("--duration", args.duration, 4.0, 120.0, "s")
    faults = [parse_fault(f) for f in args.fault or ()]
    for text, f in zip(args.fault or (), faults):
        if f.at_s > duration:
            raise InputError(f"--fault = {text!r}: {f.at_s:g} s is outside the run [0, {duration:g}] s")
    plant = Plant.ideal() if args.ideal_plant else None
    ctrl = {"stale_s": None} if args.ideal_plant else None  # noise-free sensors repeat legitimately
    seed = check_int("--seed", args.seed, 0, 2**32 - 1)
    r = simulate(design, args.cycle, assist, payload, plant=plant, faults=faults, seed=seed,
                 duration_s=duration, controller=ctrl)
    m = r.metrics
    print(f"design {design.name}: cycle {args.cycle}, P = {assist * 100:g} %, payload {payload:g} kg, "
          f"{'ideal' if args.ideal_plant else 'realistic'} plant, {duration:g} s at 1 kHz")
    print(f"  force RMS        {m['force_rms_pct']:7.2f} % of the peak reference ({m['force_rms_N']:.2f} N)")
    print(f"  torque RMS       {m['torque_rms_pct']:7.2f} % of the peak P tau_k ({m['torque_rms_Nm']:.2f} N m, at the knee)")
    print(f"  delay            {m['delay_s'] * 1e3:7.1f} ms (knee torque behind P tau_k)")
    print(f"  estimate delay   {m['estimate_delay_s'] * 1e3:7.1f} ms (eqs. 9-14 on the sensors behind tau_k)")
    print(f"  saturated        {m['saturated_s']:7.3f} s")
    print(f"  max belt         {m['max_belt_elongation'] * 100:7.0f} % elongation")
    if r.fault_kind:
        print(f"  FAULT {r.fault_kind} at {r.fault_time_s:.3f} s: {r.fault_detail}; safe state held to the end")
    else:
        print("  no fault")
    with staged(outputs, force=args.force) as st:  # the figure and the CSV, both or neither
        if out is not None:
            from ..plots import run_png

            st.file(out).write_bytes(run_png(r))
        if csv is not None:
            st.file(csv).write_text(r.to_csv())
    for p in outputs.files:
        print(f"wrote {p}")
    if r.fault_kind and not faults:
        raise InfeasibleDesignError(f"the controller tripped {r.fault_kind} at {r.fault_time_s:.3f} s with no fault "
                                    f"injected: {r.fault_detail}", constraint=r.fault_kind)
    return 0


def cmd_tables(args) -> int:
    """Write a design's firmware tables (C header, CSV or JSON) into a directory."""
    from ..control.firmware import firmware_tables, render_tables, write_tables
    from ..design import load_design
    from ..outputs import OutputSet, preflight

    out = Path(args.out)
    design = load_design(args.design)
    tables = firmware_tables(design)
    names = list(render_tables(tables, args.format))
    preflight(OutputSet(files=[out / n for n in names]), force=args.force)
    for p in write_tables(tables, out, args.format, force=args.force):  # all files or none (staged)
        print(f"wrote {p}")
    print(f"design {design.name}: sha256 {tables.design_hash}, tables version {tables.version}, "
          f"{len(tables.moment_arm_m)} knee nodes every {tables.dtheta_deg:g} deg, {len(tables.belt_force_N)} belt nodes")
    return 0


def register(sub) -> None:
    """Add ``simulate`` and ``tables`` to the sub-command parsers ``sub``."""
    from ..control.cycles import CYCLES
    from ..control.firmware import FORMATS

    s = sub.add_parser("simulate", help="simulate a Fig. 10 cycle in closed loop; print the metrics")
    s.add_argument("design", help="design JSON")
    s.add_argument("--cycle", choices=CYCLES, default="squat", help="motion cycle (default squat)")
    s.add_argument("--assist", type=float, default=15.0, help="assistance level P [%%], 0-100 (default 15)")
    s.add_argument("--payload", type=float, default=0.0, help="payload in the hands [kg], 0-60 (default 0)")
    s.add_argument("--fault", action="append", metavar="KIND@SECONDS",
                   help="inject a fault (repeatable): load_cell_nan, imu_nan, out_of_range, stale, over_force, "
                        "over_elongation, actuator_stall, table_corrupt")
    s.add_argument("--duration", type=float, default=10.0, help="cycle length [s], 4-120 (default 10)")
    s.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
    s.add_argument("--ideal-plant", action="store_true", help="a plant without friction, play, noise or delay")
    s.add_argument("--out", help="figure PNG (rows like Fig. 10)")
    s.add_argument("--csv", help="time series CSV")
    s.add_argument("--force", action="store_true", help="overwrite existing files")
    s.set_defaults(func=cmd_simulate)

    t = sub.add_parser("tables", help="write the firmware tables of a design for a 1 kHz C loop")
    t.add_argument("design", help="design JSON")
    t.add_argument("--format", choices=FORMATS, default="c", help="c (one header), csv or json (default c)")
    t.add_argument("--out", required=True, help="output directory")
    t.add_argument("--force", action="store_true", help="overwrite existing files")
    t.set_defaults(func=cmd_tables)
