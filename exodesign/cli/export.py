"""``exodesign export``: a design's printable parts."""

from __future__ import annotations

from pathlib import Path

from ..checks import InfeasibleDesignError

__all__ = ["register", "cmd_export", "write_meshes", "CAD_FILE_PATTERNS"]


#: The files ``export`` and ``fit`` write into a mesh folder (full-match regexes): ``--force`` removes only these.
CAD_FILE_PATTERNS = (r"element_\d+\.(stl|3mf)", r"chain_assembly_locked\.(stl|3mf)", r"preview\.png")


def write_meshes(design, folder, *, n_elements=None, fmt="stl"):
    """Build a design's chain and write its files into ``folder`` (a fresh staging folder); the export report."""
    from ..mesh import ChainGeometry, export_chain
    from ..plots import chain_preview

    n = design.n_elements if n_elements is None else n_elements
    return export_chain(design.profile, folder, ChainGeometry(n_elements=n), fmt=fmt, preview=chain_preview)


def cmd_export(args) -> int:
    """Write a design's chain elements and locked assembly (STL or 3MF, mm) and a preview PNG."""
    from ..design import load_design
    from ..outputs import OutputSet, preflight, staged

    design = load_design(args.design)
    out = Path(args.out) if args.out else Path("cad_out") / design.name
    outputs = OutputSet(folders=[(out, CAD_FILE_PATTERNS)])
    preflight(outputs, force=args.force)
    n = design.n_elements if args.elements is None else args.elements
    with staged(outputs, force=args.force) as st:
        report = write_meshes(design, st.folder(out), n_elements=n, fmt=args.format)
        if not (all(report.watertight.values()) and report.min_wall_ok):  # nothing is moved into place
            raise InfeasibleDesignError(f"a mesh of {design.name} failed the watertight or wall check:\n"
                                        + report.summary(), constraint="mesh")
    print(f"design: {design.name}   elements: {n}   out: {out}")
    print(report.summary())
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
