"""``exodesign export``: a design's printable parts."""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["register", "cmd_export"]


def cmd_export(args) -> int:
    """Write a design's chain elements and locked assembly (STL or 3MF, mm) and a preview PNG."""
    from ..design import load_design
    from ..mesh import ChainGeometry, export_chain
    from ..plots import chain_preview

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


def register(sub) -> None:
    """Add ``export`` to the sub-command parsers ``sub``."""
    x = sub.add_parser("export", help="write the chain elements and locked assembly as STL/3MF (mm)")
    x.add_argument("design", help="design JSON")
    x.add_argument("--out", help="output directory (default: cad_out/NAME)")
    x.add_argument("--elements", type=int, help="number of chain elements (default: the design's)")
    x.add_argument("--format", choices=("stl", "3mf"), default="stl", help="file format (default stl)")
    x.add_argument("--force", action="store_true", help="overwrite existing files")
    x.set_defaults(func=cmd_export)
