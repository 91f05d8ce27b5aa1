"""Command line interface: ``exodesign <command> ...``.

The CLI parses and prints; the work is done by the library. Bad input exits
with status 2 and one line on stderr (no traceback); an infeasible design
exits with status 1.
"""

from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path

from .checks import InfeasibleDesignError

__all__ = ["main", "build_parser", "REFERENCE_DESIGN"]

#: The reference design shipped with the repository (Table I, calibrated attachment).
REFERENCE_DESIGN = Path(__file__).resolve().parent.parent / "designs" / "exo-muscle-paper.json"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2, as for every other bad input
        self.exit(2, f"exodesign: error: {message}\n")


def _reference_path() -> Path:
    if REFERENCE_DESIGN.exists():
        return REFERENCE_DESIGN
    return Path(str(resources.files("exodesign") / "data" / "exo-muscle-paper.json"))


def cmd_table(args) -> int:
    """Print a design's Table I and moment-arm table."""
    from .design import load_design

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
        if th % args.step == 0:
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

    design = load_design(args.design)
    n = design.n_elements if args.elements is None else args.elements
    out = Path(args.out) if args.out else Path("cad_out") / design.name
    report = export_chain(design.profile, out, ChainGeometry(n_elements=n), fmt=args.format, force=args.force)
    print(f"design: {design.name}   elements: {n}   out: {out}")
    print(report.summary())
    if not (all(report.watertight.values()) and report.min_wall_ok):
        print("exodesign: error: a mesh failed the watertight or wall check", file=sys.stderr)
        return 1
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
    except (ValueError, TypeError, FileExistsError, FileNotFoundError) as exc:
        print(f"exodesign: error: {exc}".splitlines()[0], file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
