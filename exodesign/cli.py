"""Command line interface: ``exodesign <command> ...``.

The CLI parses and prints; the work is done by the library. Bad input exits
with status 2 and one line on stderr (no traceback); an infeasible design
exits with status 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .checks import InfeasibleDesignError

__all__ = ["main", "build_parser", "REFERENCE_DESIGN"]

#: The reference design shipped with the repository (Table I, calibrated attachment).
REFERENCE_DESIGN = Path(__file__).resolve().parent.parent / "designs" / "exo-muscle-paper.json"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, as for every other bad input
        self.exit(2, f"exodesign: error: {message}\n")


def _reference_path() -> Path:
    if not REFERENCE_DESIGN.exists():  # e.g. a non-editable install away from the repository
        raise FileNotFoundError(f"reference design {REFERENCE_DESIGN} not found; give a design file, or write one "
                                "with `exodesign reference --out PATH`")
    return REFERENCE_DESIGN


def cmd_table(args) -> int:
    """Print a design's Table I and moment-arm table."""
    from .design import load_design

    from .checks import check_range

    step = int(check_range("--step", args.step, 1, 145, "deg"))
    design = load_design(args.design or _reference_path())
    print(f"design: {design.name}")
    print(design.profile.summary())
    a = design.attachment
    print(f"attachment [m]: c1={a.c1:.4f} c2={a.c2:.4f} c3={a.c3:.4f} c4={a.c4:.4f}")
    if "calibration" in design.notes:
        cal = design.notes["calibration"]
        print(f"calibrated against eq. 6: RMS {cal['rms_error_m'] * 1e3:.3f} mm, max {cal['max_error_m'] * 1e3:.3f} mm")
    print(" KFA [deg]  moment arm [mm]")
    for th, la in zip(design.theta_deg, design.moment_arm_m):
        if th % step == 0:
            print(f"{th:9.0f}  {la * 1e3:10.2f}")
    return 0


def cmd_reference(args) -> int:
    """Recompute the reference design (Table I, attachment calibrated to eq. 6) and write it."""
    from .design import paper_reference_design, save_design

    design = paper_reference_design()
    path = save_design(design, args.out, force=args.force)
    cal = design.notes["calibration"]
    print(f"wrote {path}: RMS {cal['rms_error_m'] * 1e3:.3f} mm, max {cal['max_error_m'] * 1e3:.3f} mm against eq. 6")
    return 0


def cmd_export(args) -> int:
    """Write a design's chain elements and locked assembly (STL or 3MF, mm) and a preview PNG."""
    from .design import load_design
    from .mesh import ChainGeometry, export_chain
    from .plots import chain_preview

    design = load_design(args.design)
    n = design.n_elements if args.elements is None else args.elements
    out = Path(args.out) if args.out else Path("cad_out") / design.name
    report = export_chain(design.profile, out, ChainGeometry(n_elements=n), fmt=args.format, force=args.force,
                          preview=chain_preview)
    print(f"design: {design.name}   elements: {n}   out: {out}")
    print(report.summary())
    if not (all(report.watertight.values()) and report.min_wall_ok):
        print("exodesign: error: a mesh failed the watertight or wall check", file=sys.stderr)
        return 1
    return 0


def _fit_paths(args, name):
    design = Path(args.out) / f"{name}.json"
    report = Path(args.out) / f"{name}_report.png"
    cad = None if args.no_cad else Path(args.cad) / name
    return design, report, cad


def cmd_fit(args) -> int:
    """Size a design for one person: optimize, record, report figure, chain meshes."""
    from .checks import check_range
    from .design import atomic_write, design_from_optimization, save_design
    from .optimize import optimize_design, required_force_map

    subject, mass_note = _subject_from_args(args)
    height, mass = subject.height_m, subject.mass_kg
    payload = check_range("--payload", args.payload, 0.0, 60.0, "kg")
    margin = check_range("--margin", args.margin, 0.0, 0.05, "m")
    protrusion = check_range("--protrusion", args.protrusion, 0.01, 0.15, "m")
    assist = check_range("--assist", args.assist, 0.1, 100.0, "%") / 100.0
    require = None if args.require_assist is None else check_range("--require-assist", args.require_assist, 0.1, 100.0, "%") / 100.0
    starts = int(check_range("--starts", args.starts, 1, 64))
    name = args.name or f"exo-{round(height * 100):d}cm-{args.sex}"
    design_path, report_path, cad_dir = _fit_paths(args, name)
    if not args.force:  # refuse before any work, so nothing is half-written
        for p in (design_path, report_path):
            if p.exists():
                raise FileExistsError(f"{p} exists; pass --force to overwrite it")
        if cad_dir is not None and cad_dir.exists() and any(cad_dir.iterdir()):
            raise FileExistsError(f"{cad_dir} is not empty; pass --force to overwrite its files")
    print(f"subject: {height:.2f} m, {mass:.1f} kg{mass_note}, sex {args.sex}; payload {payload:g} kg; "
          f"assistance {assist * 100:.0f} %", flush=True)

    def progress(line):
        print("  " + line, file=sys.stderr, flush=True)

    res = optimize_design(subject, margin_m=margin, protrusion_max_m=protrusion, assist=assist,
                          require_assist=require, payload_kg=payload, n_starts=starts, progress=progress)
    design = design_from_optimization(res, subject, name=name, payload_kg=payload)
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
    print(f"max assistive torque (belt at 200 %): {m['max_assist_torque_Nm']:.1f} N m; tendon travel "
          f"{m['tendon_travel_m'] * 1e3:.0f} mm = {m['pulley_rotation_deg']:.0f} deg of pulley")
    lo, hi = res.spread_peak_force_N
    print(f"optimizer: {res.status}, {len(res.starts)} solves, peak-force spread {lo:.1f}-{hi:.1f} N, "
          f"{res.seconds:.1f} s")
    if not res.success:
        raise InfeasibleDesignError(
            f"the optimum fails the dense check (clearance {ev.min_clearance_m * 1e3:.1f} mm, protrusion "
            f"{ev.max_protrusion_m * 1e3:.1f} mm)", constraint="clearance")
    save_design(design, design_path, force=args.force)
    print(f"wrote {design_path}")
    from .plots import report_png

    fmap = required_force_map(subject, design.profile, design.attachment, payload)
    png = report_png(design, res.tissue, force_map=fmap, capacity=(ev.theta_deg, ev.capacity_Nm, ev.demand_Nm / assist),
                     baseline=(base.theta_deg, base.moment_arm_m))
    atomic_write(report_path, png, force=args.force)
    print(f"wrote {report_path}")
    if cad_dir is not None:
        from .mesh import ChainGeometry, export_chain
        from .plots import chain_preview

        rep = export_chain(design.profile, cad_dir, ChainGeometry(n_elements=design.n_elements), force=args.force,
                           preview=chain_preview)
        print(f"wrote {design.n_elements} elements, the locked assembly and a preview to {cad_dir}")
        print(rep.summary())
    return 0


def _subject_from_args(args):
    from .checks import check_range
    from .design import DEFAULT_BMI, default_mass_kg
    from .human import Subject

    height = check_range("--height", args.height, 1.50, 2.00, "m")
    if args.mass is None:
        return Subject(height, default_mass_kg(height), args.sex), f" (no --mass: BMI {DEFAULT_BMI:g} kg/m^2 default)"
    return Subject(height, check_range("--mass", args.mass, 30.0, 250.0, "kg"), args.sex), ""


def cmd_check(args) -> int:
    """Check an existing design for a person: clearance, protrusion, force, deliverable assistance."""
    from .checks import check_range
    from .design import load_design
    from .optimize import evaluate_design

    design = load_design(args.design)
    subject, note = _subject_from_args(args)
    payload = check_range("--payload", args.payload, 0.0, 60.0, "kg")
    margin = check_range("--margin", args.margin, 0.0, 0.05, "m")
    protrusion = check_range("--protrusion", args.protrusion, 0.01, 0.15, "m")
    ev = evaluate_design(design.profile, design.attachment, subject, payload_kg=payload)
    print(f"design {design.name} on {subject.height_m:.2f} m, {subject.mass_kg:.1f} kg{note}, sex {subject.sex}; "
          f"payload {payload:g} kg (checked every 1 deg, NumPy and shapely)")
    print(f"  min clearance      {ev.min_clearance_m * 1e3:7.1f} mm at {ev.clearance_at_deg:.0f} deg ({ev.part_at_min}); "
          f"shapely {ev.shapely_clearance_m * 1e3:.1f} mm; margin {margin * 1e3:.0f} mm")
    print(f"  max protrusion     {ev.max_protrusion_m * 1e3:7.1f} mm; limit {protrusion * 1e3:.0f} mm")
    print(f"  peak force (100 %) {ev.peak_force_N:7.0f} N; deliverable assistance {ev.max_assist_fraction * 100:.1f} %")
    failed = [name for name, bad in (("clearance", ev.min_clearance_m < margin),
                                     ("protrusion", ev.max_protrusion_m > protrusion)) if bad]
    if failed:
        raise InfeasibleDesignError(f"design {design.name} fails the {' and '.join(failed)} check for this subject",
                                    constraint=failed[0])
    print("  passes")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    p = _Parser(prog="exodesign", description="Exo-Muscle design toolkit (SI inside; degrees at this CLI).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    t = sub.add_parser("table", help="print a design's Table I and moment-arm table (default: the reference design)")
    t.add_argument("design", nargs="?", help="design JSON (default: designs/exo-muscle-paper.json)")
    t.add_argument("--step", type=int, default=5, help="print every STEP degrees [deg] (default 5)")
    t.set_defaults(func=cmd_table)

    x = sub.add_parser("export", help="write the chain elements and locked assembly as STL/3MF (mm)")
    x.add_argument("design", help="design JSON")
    x.add_argument("--out", help="output directory (default: cad_out/NAME)")
    x.add_argument("--elements", type=int, help="number of chain elements (default: the design's)")
    x.add_argument("--format", choices=("stl", "3mf"), default="stl", help="file format (default stl)")
    x.add_argument("--force", action="store_true", help="overwrite existing files")
    x.set_defaults(func=cmd_export)

    f = sub.add_parser("fit", help="size a design for a person: optimize, write JSON, report and meshes")
    f.add_argument("--height", type=float, required=True, help="stature [m], 1.50-2.00")
    f.add_argument("--mass", type=float, help="body mass [kg], 30-250 (default: BMI 25 for the height)")
    f.add_argument("--sex", choices=("M", "F"), default="M", help="sex for the anthropometry (default M)")
    f.add_argument("--payload", type=float, default=20.0, help="payload in the hands [kg] (default 20)")
    f.add_argument("--margin", type=float, default=0.010, help="tissue clearance margin [m] (default 0.010)")
    f.add_argument("--protrusion", type=float, default=0.050,
                   help="largest distance of the chain from the skin [m] (default 0.050)")
    f.add_argument("--assist", type=float, default=100.0, help="assistance level P [%%] (default 100)")
    f.add_argument("--require-assist", type=float, help="require the drive to deliver this assistance [%%]")
    f.add_argument("--starts", type=int, default=8, help="optimizer multistart count (default 8)")
    f.add_argument("--name", help="design name (default exo-<height cm>cm-<sex>)")
    f.add_argument("--out", default="designs", help="directory for the design JSON and report (default designs)")
    f.add_argument("--cad", default="cad_out", help="directory for the meshes (default cad_out)")
    f.add_argument("--no-cad", action="store_true", help="do not write meshes")
    f.add_argument("--force", action="store_true", help="overwrite existing files")
    f.set_defaults(func=cmd_fit)

    k = sub.add_parser("check", help="check a design for a person (clearance, protrusion, force)")
    k.add_argument("design", help="design JSON")
    k.add_argument("--height", type=float, required=True, help="stature [m], 1.50-2.00")
    k.add_argument("--mass", type=float, help="body mass [kg], 30-250 (default: BMI 25 for the height)")
    k.add_argument("--sex", choices=("M", "F"), default="M", help="sex for the anthropometry (default M)")
    k.add_argument("--payload", type=float, default=20.0, help="payload in the hands [kg] (default 20)")
    k.add_argument("--margin", type=float, default=0.010, help="tissue clearance margin [m] (default 0.010)")
    k.add_argument("--protrusion", type=float, default=0.050, help="protrusion limit [m] (default 0.050)")
    k.set_defaults(func=cmd_check)

    r = sub.add_parser("reference", help="recalibrate the paper's reference design and write its JSON")
    r.add_argument("--out", default=str(REFERENCE_DESIGN), help="output JSON path")
    r.add_argument("--force", action="store_true", help="overwrite an existing file")
    r.set_defaults(func=cmd_reference)
    return p


def main(argv=None) -> int:
    """Entry point of the ``exodesign`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InfeasibleDesignError as exc:
        print(f"exodesign: infeasible: {exc}", file=sys.stderr)
        return 1
    except (ValueError, TypeError, OSError) as exc:  # OSError: exists, not found, permission, a directory
        print(f"exodesign: error: {exc}".splitlines()[0], file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
