"""``exodesign export``: a design's printable kit."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["register", "cmd_export", "write_kit"]


def _whole_number(text: str) -> int:
    """``--elements``: digits only (4.9 and 5.0 are refused, not rounded)."""
    s = str(text).strip()
    if not (s.isdigit() or (s.startswith("-") and s[1:].isdigit())):
        raise argparse.ArgumentTypeError(f"n_elements = {text!r} must be a whole number of chain elements")
    return int(s)


def write_kit(design, out_dir, *, n_elements=None, fmt: str = "stl", replace: bool = False):
    """Write the kit of ``design`` into ``out_dir`` and print its summary.

    Parameters
    ----------
    design : Design
    out_dir : path
    n_elements : int or None, element count (default: the design's)
    fmt : ``"stl"`` or ``"3mf"``
    replace : bool, first remove the files of an earlier kit there (only names in ``KIT_FILE_PATTERNS``;
        a user's other files stay); without it an existing kit file is an error

    Returns
    -------
    exodesign.fabrication.KitReport
    """
    from ..fabrication import KIT_FILE_PATTERNS, ChainGeometry, PrintProfile, check_n_elements, export_kit
    from ..plots import KIT_FIGURES

    n = check_n_elements(design.profile, design.n_elements if n_elements is None else n_elements)
    out_dir = Path(out_dir)
    if replace and out_dir.is_dir():  # the lead's all-or-nothing staging layer will replace this
        for p in out_dir.iterdir():
            if p.is_file() and any(rx.fullmatch(p.name) for rx in KIT_FILE_PATTERNS):
                p.unlink()
    pp = PrintProfile()
    geo = ChainGeometry(n_elements=n, pin_clearance_m=pp.clearance_m, joint_clearance_m=pp.clearance_m,
                        min_wall_m=pp.min_wall_m)
    report = export_kit(design, out_dir, geometry=geo, print_profile=pp, fmt=fmt, figures=KIT_FIGURES)
    print(f"design: {design.name}   elements: {n}   out: {out_dir}   ({len(report.files)} files)")
    print(report.summary())
    return report


def cmd_export(args) -> int:
    """Write a design's kit: elements, pins, mounts, end cap, plate, BOM, report and figures."""
    from ..design import load_design

    design = load_design(args.design)
    out = Path(args.out) if args.out else Path("cad_out") / design.name
    report = write_kit(design, out, n_elements=args.elements, fmt=args.format, replace=args.force)
    if not all(p["watertight"] and p["on_bed"] for p in report.parts.values()):
        print("exodesign: error: a part failed the watertight or bed check", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    """Add ``export`` to the sub-command parsers ``sub``."""
    x = sub.add_parser("export", help="write the printable kit (parts in STL/3MF mm, plate, BOM, report)")
    x.add_argument("design", help="design JSON")
    x.add_argument("--out", help="output directory (default: cad_out/NAME)")
    x.add_argument("--elements", type=_whole_number, help="number of chain elements (default: the design's)")
    x.add_argument("--format", choices=("stl", "3mf"), default="stl", help="part file format (default stl)")
    x.add_argument("--force", action="store_true", help="replace the kit files of an earlier export")
    x.set_defaults(func=cmd_export)
