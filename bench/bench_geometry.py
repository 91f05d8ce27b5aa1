"""Geometry benchmark: vectorised moment arm, scalar fast path, and a brentq baseline.

Run: python bench/bench_geometry.py
Prints absolute times and the speed-up over solving eq. 4 per angle with
scipy.optimize.brentq, measured in the same run (the machine is shared).
"""

import math
import time
import timeit

import numpy as np
from scipy.optimize import brentq

import exodesign as ex
from exodesign.design import load_design
from pathlib import Path

design = load_design(Path(__file__).resolve().parent.parent / "designs" / "exo-muscle-paper.json")
P, ATT = design.profile, design.attachment
TH = np.radians(np.arange(0.0, 145.0 + 1e-9, 0.01))
assert TH.size == 14501


def _pieces():
    """eq. 1 pieces as plain-float (f, f') pairs with their x domains (profile frame)."""
    xc, yc, R, xe, ye, a, b = P.xc, P.yc, P.R, P.xe, P.ye, P.a, P.b
    fe = lambda x: b * math.sqrt(max(1 - ((x + xe) / a) ** 2, 0.0)) - ye
    dfe = lambda x: -b * (x + xe) / (a * a * math.sqrt(max(1 - ((x + xe) / a) ** 2, 1e-300)))
    fc = lambda x: math.sqrt(max(R * R - (x + xc) ** 2, 0.0)) - yc
    dfc = lambda x: -(x + xc) / math.sqrt(max(R * R - (x + xc) ** 2, 1e-300))
    return ((P.x_b, -1e-12, fe, dfe), (P.x_c, P.x_b - 1e-12, fc, dfc))


PIECES = _pieces()
CORNERS = [tuple(P.A), tuple(P.B), tuple(P.B_circle), tuple(P.C)]


def brentq_moment_arm(theta):
    """Eq. 4 solved per angle with brentq on each piece (the paper's vpasolve approach).

    Candidates are the roots of eq. 4 on each piece and the piece ends; E is the
    one most counter-clockwise seen from D (the supporting line).
    """
    c, s = math.cos(theta), math.sin(theta)
    dkx, dky = c * ATT.c4 - s * ATT.c3, s * ATT.c4 + c * ATT.c3
    dx, dy = dkx - ATT.c2, dky + ATT.c1
    cands = list(CORNERS)
    for lo, hi, f, df in PIECES:
        g = lambda x: df(x) * (x - dx) - (f(x) - dy)  # eq. 4 times (x_E - x_D)
        if g(lo) * g(hi) < 0:
            x = brentq(g, lo, hi, xtol=1e-15)
            cands.append((x, f(x)))
    ex_, ey_ = cands[0]
    for x, y in cands[1:]:
        if (ex_ - dx) * (y - dy) - (ey_ - dy) * (x - dx) > 0:
            ex_, ey_ = x, y
    rx, ry = ex_ - dx, ey_ - dy
    return (rx * dky - ry * dkx) / math.hypot(rx, ry)


def best_of(f, number, repeat=7):
    return min(timeit.repeat(f, number=number, repeat=repeat)) / number


if __name__ == "__main__":
    t_vec = best_of(lambda: ex.moment_arm(P, ATT, TH), 20)
    t0 = time.perf_counter()
    base = np.array([brentq_moment_arm(t) for t in TH])
    t_brentq = time.perf_counter() - t0
    exact = ex.moment_arm(P, ATT, TH)
    route = ex.Route(P, ATT)
    t_scalar = best_of(lambda: route.moment_arm(0.9), 20000)
    t_scalar_fn = best_of(lambda: ex.moment_arm(P, ATT, 0.9), 20000)
    t_path = best_of(lambda: ex.path_length(P, ATT, TH), 5)
    print(f"moment_arm, 14,501 angles (0-145 deg, 0.01 deg): {t_vec * 1e3:.3f} ms   (target <= 2 ms)")
    print(f"brentq on eq. 4 per angle, same angles:           {t_brentq * 1e3:.1f} ms")
    print(f"speed-up over brentq:                             {t_brentq / t_vec:.0f}x   (target >= 300x)")
    print(f"  max |closed form - brentq|:                     {np.max(np.abs(exact - base)) * 1e3:.2e} mm")
    print(f"single angle, Route.moment_arm(float):            {t_scalar * 1e6:.2f} us   (target <= 5 us)")
    print(f"single angle, exodesign.moment_arm(p, a, float):  {t_scalar_fn * 1e6:.2f} us")
    print(f"path_length, 14,501 angles:                       {t_path * 1e3:.2f} ms")
