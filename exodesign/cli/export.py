"""``exodesign export``: a design's printable kit."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..checks import InfeasibleDesignError

__all__ = ["register", "cmd_export", "write_kit", "kit_outputs"]


def _whole_number(text: str) -> int:
    """``--elements``: digits only (4.9 and 5.0 are refused, not rounded)."""
    s = str(text).strip()
    if not (s.isdigit() or (s.startswith("-") and s[1:].isdigit())):
        raise argparse.ArgumentTypeError(f"n_elements = {text!r} must be a whole number of chain elements")
    return int(s)


def kit_outputs(folder) -> tuple:
    """``(folder, patterns)``: a kit folder as an output of :class:`exodesign.outputs.OutputSet`.

    ``--force`` replaces only the files whose names match ``exodesign.fabrication.KIT_FILE_PATTERNS``;
    a user's ``element_notes.stl`` beside them stays.
    """
    from ..fabrication import KIT_FILE_PATTERNS

    return (Path(folder), tuple(rx.pattern for rx in KIT_FILE_PATTERNS))


def write_kit(design, out_dir, *, n_elements=None, fmt: str = "stl", quick: bool = False, helper=None):
    """Write the kit of ``design`` into ``out_dir`` (a fresh staging folder) and print its summary.

    Parameters
    ----------
    design : Design
    out_dir : path, an empty folder (the caller stages and moves the files into place)
    n_elements : int or None, element count (default: the design's)
    fmt : ``"stl"`` or ``"3mf"``
    quick : bool, every part, the plate, the BOM and the report with every per-part check, but no
        interference sweep and no figures (what ``exodesign fit`` writes beside a design, within its
        time budget; the report says the sweep was skipped and ``exodesign export`` runs it)
    helper : callable or None, measures chain elements in another process meanwhile
        (:func:`exodesign.fabrication.check_kit`; ``exodesign fit``'s report helper): the same figures and files

    Returns
    -------
    exodesign.fabrication.KitReport

    Raises
    ------
    InfeasibleDesignError
        If a part is not watertight or not on the bed (nothing is moved into place then).
    """
    from ..fabrication import ChainGeometry, PrintProfile, check_n_elements, export_kit
    from ..plots import KIT_FIGURES

    n = check_n_elements(design.profile, design.n_elements if n_elements is None else n_elements)
    out_dir = Path(out_dir)
    pp = PrintProfile()
    geo = ChainGeometry(n_elements=n, pin_clearance_m=pp.clearance_m, joint_clearance_m=pp.clearance_m,
                        min_wall_m=pp.min_wall_m)
    report = export_kit(design, out_dir, geometry=geo, print_profile=pp, fmt=fmt,
                        figures=None if quick else KIT_FIGURES, sweep=not quick, helper=helper)
    bad = [name for name, p in report.parts.items() if not (p["watertight"] and p["on_bed"])]
    if bad:
        raise InfeasibleDesignError(f"part {bad[0]} of {design.name} is not watertight or not on the bed",
                                    constraint="mesh")
    return report


def cmd_export(args) -> int:
    """Write a design's kit: elements, pins, mounts, end cap, plate, BOM, report and figures."""
    from ..design import load_design
    from ..outputs import OutputSet, preflight, staged

    design = load_design(args.design)
    out = Path(args.out) if args.out else Path("cad_out") / design.name
    outputs = OutputSet(folders=[kit_outputs(out)])
    preflight(outputs, force=args.force)
    with staged(outputs, force=args.force) as st:
        report = write_kit(design, st.folder(out), n_elements=args.elements, fmt=args.format)
    n = len(report.locking_angles_deg) + 1
    print(f"design: {design.name}   elements: {n}   out: {out}   ({len(report.files)} files)")
    print(report.summary())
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
