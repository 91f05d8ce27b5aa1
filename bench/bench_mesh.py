"""Timing of the printable kit (issue 11 budget: the full kit of one design <= 5 s).

Prints, for the reference design with 5 elements and a few other element counts and sizes: the time
to build every part (chain, pins, mounts), to check them (print pose, walls, overhang, clearances,
lock, plate), the interference sweep (0-145 deg in 5 deg steps), the figures, and the full
``export_kit`` with every file, plus the ratio of the full export against a baseline measured in
the same run (one plain manifold3d extrusion + boolean of a box with a hole, 200 times), so that
figures from a shared machine can be compared.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from exodesign.design import load_design
from exodesign.fabrication import ChainGeometry, build_kit, check_kit, export_kit
from exodesign.plots import KIT_FIGURES

DESIGN = Path(__file__).resolve().parent.parent / "designs" / "exo-muscle-paper.json"


def _baseline() -> float:
    from manifold3d import CrossSection

    from exodesign.manifold_compat import cylinder

    t = time.perf_counter()
    for _ in range(200):
        box = CrossSection.square((20.0, 10.0)).extrude(14.0)
        (box - cylinder(20.0, 2.0, 48).translate((10.0, 5.0, -3.0))).num_vert()
    return time.perf_counter() - t


def _one(design, n):
    geo = ChainGeometry(n_elements=n)
    t0 = time.perf_counter()
    kit = build_kit(design, geometry=geo)
    for solid, _ in kit.parts.values():
        solid.num_vert()  # force the lazy booleans
    t1 = time.perf_counter()
    rep, _, _ = check_kit(kit, sweep=False)
    t2 = time.perf_counter()
    from exodesign.fabrication import interference_sweep, motion_parts

    # what check_kit sweeps: the elements whole (their printed halves are bolted together), not the halves
    interference_sweep(motion_parts(kit), kit.chain, design.profile, design.attachment)
    t3 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        full = export_kit(design, d, geometry=geo, figures=KIT_FIGURES)
        n_files = len(full.files)
    t4 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        export_kit(design, d, geometry=geo)
    t5 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:  # what `exodesign fit` writes (write_kit(quick=True))
        export_kit(design, d, geometry=geo, sweep=False)
    t6 = time.perf_counter()
    return dict(build=t1 - t0, checks=t2 - t1, sweep=t3 - t2, full=t4 - t3, nofig=t5 - t4, quick=t6 - t5,
                files=n_files, ok=full.sweep["ok"])


def main():
    base = _baseline()
    print(f"baseline (200 x box-with-hole extrude + boolean): {base:.3f} s")
    print(f"{'design':16s} {'N':>2s} {'build':>6s} {'checks':>6s} {'sweep':>6s} {'export':>7s} {'no figs':>7s} "
          f"{'quick':>6s} {'x base':>6s} {'files':>5s} sweep")
    ref = load_design(DESIGN)
    for name, design, n in (("reference", ref, 5), ("reference", ref, 4), ("reference", ref, 7),
                            ("reference x1.1", ref.replace(profile=ref.profile.scaled(1.1)), 5)):
        r = _one(design, n)
        print(f"{name:16s} {n:2d} {r['build']:6.2f} {r['checks']:6.2f} {r['sweep']:6.2f} {r['full']:7.2f} "
              f"{r['nofig']:7.2f} {r['quick']:6.2f} {r['full'] / base:6.1f} {r['files']:5d} {'ok' if r['ok'] else 'INTERFERENCE'}")
    print("target: the full kit (export, every file and figure) <= 5 s on an idle machine (issue 11); "
          "'x base' = export / baseline; 'quick' = the kit `exodesign fit` writes (no sweep, no figures)")


if __name__ == "__main__":
    main()
