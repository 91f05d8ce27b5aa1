"""``exodesign robustness``, ``sweep`` and ``sizes``: population-scale commands."""

from __future__ import annotations

import sys
from pathlib import Path

from ..checks import InputError

__all__ = ["register", "cmd_robustness"]


def _refuse_existing(paths, force: bool) -> None:
    """Refuse before any work if an output exists (so nothing is half-written)."""
    if force:
        return
    for p in paths:
        if Path(p).exists():
            raise FileExistsError(f"{p} exists; pass --force to overwrite it")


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
    from ..design import atomic_write, load_design
    from ..plots import robustness_png
    from ..population.robustness import draw_perturbations, robustness
    from ..population.tables import rows_to_csv

    d_mm = check_range("--d-mm", args.d_mm, 0.0, 50.0, "mm")
    a_mm = check_range("--a-mm", args.a_mm, 0.0, 50.0, "mm")
    imu = check_range("--imu-deg", args.imu_deg, 0.0, 30.0, "deg")
    designs = [load_design(p) for p in args.designs]
    out = Path(args.out)
    csv_path, png_path = out / "robustness.csv", out / "robustness.png"
    _refuse_existing((csv_path, png_path), args.force)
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
    atomic_write(csv_path, rows_to_csv(rows, comments=comments), force=args.force)
    atomic_write(png_path, robustness_png(results), force=args.force)
    for r in results:
        b = r.bands()
        la, te = 1e3 * b["moment_arm_error_m"], 100 * b["torque_error"]
        i = int(r.demand_Nm.argmax())
        print(f"{r.name}: at KFA {r.theta_deg[i]:.0f} deg (largest demand) moment arm error median {la[1, i]:+.1f} mm "
              f"[{la[0, i]:+.1f}, {la[2, i]:+.1f}], torque error median {te[1, i]:+.1f} % [{te[0, i]:+.1f}, "
              f"{te[2, i]:+.1f}] (5-95 %)")
    print(f"wrote {csv_path} and {png_path}")
    return 0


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
    r.add_argument("--out", default="robustness", help="directory for robustness.csv and .png (default robustness)")
    r.add_argument("--force", action="store_true", help="overwrite existing files")
    r.set_defaults(func=cmd_robustness)
