"""Timing of the chain CAD export (issue 5 budget: all elements + the locked assembly <= 5 s).

Prints, for Table I with 5 elements and a few other designs: the time to build the solids,
the locked assembly, the trimesh conversion, the wall check, and the full export_chain
(files and preview included), plus the ratio against a baseline measured in the same run
(one plain manifold3d extrusion + boolean of a box with a hole, 200 times).
"""

from __future__ import annotations

import tempfile
import time

from exodesign.mesh import ChainGeometry, build_chain, export_chain, to_trimesh, wall_thickness
from exodesign.profile import ChainProfile


def _baseline() -> float:
    from manifold3d import CrossSection

    from exodesign.manifold_compat import cylinder

    t = time.perf_counter()
    for _ in range(200):
        box = CrossSection.square((20.0, 10.0)).extrude(14.0)
        (box - cylinder(20.0, 2.0, 48).translate((10.0, 5.0, -3.0))).num_vert()
    return time.perf_counter() - t


def _one(profile, n):
    geo = ChainGeometry(n_elements=n)
    t0 = time.perf_counter()
    chain = build_chain(profile, geo)
    for e in chain.elements:
        e.num_vert()  # force the lazy booleans
    t1 = time.perf_counter()
    chain.assembly.num_vert()
    t2 = time.perf_counter()
    meshes = [to_trimesh(e) for e in chain.elements] + [to_trimesh(chain.assembly)]
    t3 = time.perf_counter()
    walls = [wall_thickness(e) for e in chain.elements]
    t4 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        rep = export_chain(profile, d, geo)
    t5 = time.perf_counter()
    return dict(build=t1 - t0, assembly=t2 - t1, trimesh=t3 - t2, walls=t4 - t3, export=t5 - t4,
                export_core=rep.seconds, tris=sum(len(m.faces) for m in meshes), wall=min(walls))


def main():
    base = _baseline()
    print(f"baseline (200 x box-with-hole extrude + boolean): {base:.3f} s")
    print(f"{'design':22s} {'N':>2s} {'solids':>7s} {'assembly':>8s} {'trimesh':>7s} {'walls':>6s} "
          f"{'export':>7s} {'core':>6s} {'x base':>6s} {'tris':>7s} {'wall mm':>7s}")
    paper = ChainProfile.paper()
    for name, prof, n in (("Table I", paper, 5), ("Table I", paper, 4), ("Table I", paper, 7),
                          ("Table I x1.1", paper.scaled(1.1), 5), ("Table I x0.9", paper.scaled(0.9), 5)):
        r = _one(prof, n)
        print(f"{name:22s} {n:2d} {r['build']:7.2f} {r['assembly']:8.2f} {r['trimesh']:7.2f} {r['walls']:6.2f} "
              f"{r['export']:7.2f} {r['export_core']:6.2f} {r['export_core'] / base:6.1f} {r['tris']:7d} "
              f"{r['wall']:7.3f}")
    print("solids+assembly must be <= 5 s (issue 5); 'core' = export_chain without file writing and preview")


if __name__ == "__main__":
    main()
