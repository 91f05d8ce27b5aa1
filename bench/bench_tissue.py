"""Timing of the tissue clearance: vectorised NumPy and CasADi against the shapely check (same run).

Run: python bench/bench_tissue.py
"""

import time

import casadi as ca
import numpy as np

from exodesign.cli import REFERENCE_DESIGN
from exodesign.design import load_design
from exodesign.routing import route
from exodesign.tissue import (
    clearance_check,
    formed_chain,
    knee_tissue,
    polyline_distance,
    segment_distance,
    segment_distance_ca,
)


def best(f, n=5):
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def main():
    d = load_design(REFERENCE_DESIGN)
    tissue = knee_tissue(1.75, "M")
    th = np.radians(np.arange(0.0, 146.0, 1.0))
    r = route(d.profile, d.attachment, th)
    ch = formed_chain(d.profile, d.attachment, r.E)
    t_np = best(lambda: (segment_distance(tissue, r.D, r.E, th), polyline_distance(tissue, ch, th)))
    t_shp = best(lambda: clearance_check(tissue, th, r.D, r.E, ch), n=2)
    t_np_only = best(lambda: clearance_check(tissue, th, r.D, r.E, ch, use_shapely=False))
    P, Q, T = ca.SX.sym("p", 2), ca.SX.sym("q", 2), ca.SX.sym("t")
    f = ca.Function("f", [P, Q, T], [segment_distance_ca(tissue, P, Q, T)]).map(len(th))
    t_ca = best(lambda: f(r.D.T, r.E.T, th[None, :]))
    rep = clearance_check(tissue, th, r.D, r.E, ch)
    print(f"146 angles, chain polyline of {ch.shape[1]} points, {len(tissue.primitives)} primitives")
    print(f"numpy distances (tendon + chain)  {t_np * 1e3:8.2f} ms  (1.00)")
    print(f"clearance_check without shapely   {t_np_only * 1e3:8.2f} ms  ({t_np_only / t_np:.2f})")
    print(f"clearance_check with shapely      {t_shp * 1e3:8.2f} ms  ({t_shp / t_np:.2f})")
    print(f"casadi tendon distance (map)      {t_ca * 1e3:8.2f} ms  ({t_ca / t_np:.2f})")
    print(f"min clearance {rep.min_clearance_m * 1e3:.2f} mm at {rep.theta_at_min_deg:.0f} deg ({rep.part_at_min}); "
          f"max |analytic - shapely| {rep.max_shapely_diff_m * 1e6:.1f} um")


if __name__ == "__main__":
    main()
