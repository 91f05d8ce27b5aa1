"""``exodesign table`` and ``exodesign reference``: the paper's reference design."""

from __future__ import annotations

from pathlib import Path

from ..checks import InputError

__all__ = ["register", "cmd_table", "cmd_reference", "REFERENCE_DESIGN", "PACKAGED_REFERENCE"]

#: The reference design shipped with the repository (Table I, calibrated attachment).
REFERENCE_DESIGN = Path(__file__).resolve().parent.parent.parent / "designs" / "exo-muscle-paper.json"


#: The same design shipped as package data, for an install away from the repository (a wheel).
PACKAGED_REFERENCE = "exo-muscle-paper.json"


def _reference_path() -> Path:
    """The repository's reference design, or the package's copy of it when there is no repository."""
    if REFERENCE_DESIGN.exists():
        return REFERENCE_DESIGN
    from importlib import resources

    packaged = resources.files("exodesign") / "data" / PACKAGED_REFERENCE
    if not packaged.is_file():
        raise InputError(f"reference design {REFERENCE_DESIGN} not found, nor the package's copy; give a design "
                         "file, or write one with `exodesign reference --out PATH`")
    return Path(str(packaged))


def cmd_table(args) -> int:
    """Print a design's Table I and moment-arm table."""
    from ..design import load_design

    from ..checks import check_int

    step = check_int("--step", args.step, 1, 145, "deg")
    design = load_design(args.design or _reference_path())
    print(f"design: {design.name}")
    print(design.profile.summary())
    a = design.attachment
    print(f"attachment [m]: c1={a.c1:.4f} c2={a.c2:.4f} c3={a.c3:.4f} c4={a.c4:.4f}")
    if "calibration" in design.notes:  # validated by load_design: both errors are there
        cal = design.notes["calibration"]
        print(f"calibrated against eq. 6: RMS {cal['rms_error_m'] * 1e3:.3f} mm, max {cal['max_error_m'] * 1e3:.3f} mm")
    print(" KFA [deg]  moment arm [mm]")
    for th, la in zip(design.theta_deg, design.moment_arm_m):
        if th % step == 0:
            print(f"{th:9.0f}  {la * 1e3:10.2f}")
    return 0


def cmd_reference(args) -> int:
    """Recompute the reference design (Table I, attachment calibrated to eq. 6) and write it."""
    from ..outputs import OutputSet, preflight, staged

    out = Path(args.out)
    outputs = OutputSet(files=[out])
    preflight(outputs, force=args.force)  # before the calibration: fail in well under a second
    from ..design import paper_reference_design, save_design

    design = paper_reference_design()
    with staged(outputs, force=args.force) as st:
        save_design(design, st.file(out))
    cal = design.notes["calibration"]
    print(f"wrote {out}: RMS {cal['rms_error_m'] * 1e3:.3f} mm, max {cal['max_error_m'] * 1e3:.3f} mm against eq. 6")
    return 0


def register(sub) -> None:
    """Add ``table`` and ``reference`` to the sub-command parsers ``sub``."""
    t = sub.add_parser("table", help="print a design's Table I and moment-arm table (default: the reference design)")
    t.add_argument("design", nargs="?", help="design JSON (default: designs/exo-muscle-paper.json)")
    t.add_argument("--step", type=int, default=5, help="print every STEP degrees [deg] (default 5)")
    t.set_defaults(func=cmd_table)

    r = sub.add_parser("reference", help="recalibrate the paper's reference design and write its JSON")
    r.add_argument("--out", default=str(REFERENCE_DESIGN), help="output JSON path")
    r.add_argument("--force", action="store_true", help="overwrite an existing file")
    r.set_defaults(func=cmd_reference)
