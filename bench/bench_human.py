"""Benchmark and report of the workspace scan (section II-B): speed and the required tendon force.

Run: ``python bench/bench_human.py [design.json]``. Prints

* the time of the full scan (41 ADA x 146 KFA x 141 HFA, the target is <= 2 s)
  and its speed ratio against a plain per-posture Python loop (math module,
  same model, timed on a subset of the grid in the same run, and checked to
  give the same torques);
* the maximum required tendon force and its pose for the reference design,
  for de Leva's reference man (1.741 m, 73 kg) and the paper's 1.89 m, 100 kg
  subject, beside the paper's 323.9 N (ADA -30, KFA 50, HFA 14 deg), plus the
  force at the paper's pose and the sensitivity to the assumed heel position.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from exodesign import human as h
from exodesign.design import load_design
from exodesign.routing import moment_arm

ROOT = Path(__file__).resolve().parent.parent
PAPER_FORCE_N = 323.9
PAPER_POSE_DEG = (-30.0, 50.0, 14.0)


def loop_knee_torque(subject: h.Subject, payload: float, ada: float, kfa: float, hfa: float):
    """Baseline: one posture at a time with the math module, from the segment table (no numpy)."""
    s = {n: subject.segment(n) for n in h.SEGMENT_ROWS}
    pair = {n: 2 * s[n].mass_kg for n in ("foot", "shank", "thigh", "upper_arm", "forearm", "hand")}
    ls, lt, ltr, lua, lfa = (s[n].length_m for n in ("shank", "thigh", "trunk", "upper_arm", "forearm"))
    ps, pt = -ada, -ada - kfa
    ptr = pt + hfa
    kx = ls * math.sin(ps)
    hx = kx + lt * math.sin(pt)
    st, ct = math.sin(ptr), math.cos(ptr)
    a_vertex = subject.height_m - subject.ankle_height_m - ls - lt
    x_hand = hx + (ltr - lua) * st + (lfa + s["hand"].com_m) * ct
    masses_x = [
        (pair["foot"], subject.foot_com_x_m),
        (pair["shank"], (ls - s["shank"].com_m) * math.sin(ps)),
        (pair["thigh"], kx + (lt - s["thigh"].com_m) * math.sin(pt)),
        (s["trunk"].mass_kg, hx + (ltr - s["trunk"].com_m) * st),
        (s["head"].mass_kg, hx + (a_vertex - s["head"].com_m) * st),
        (pair["upper_arm"], hx + (ltr - s["upper_arm"].com_m) * st),
        (pair["forearm"], hx + (ltr - lua) * st + s["forearm"].com_m * ct),
        (pair["hand"], x_hand),
        (payload, x_hand),
    ]
    m = sum(mi for mi, _ in masses_x)
    cop = sum(mi * xi for mi, xi in masses_x) / m
    above = sum(mi * (kx - xi) for mi, xi in masses_x[2:])
    return cop, 0.5 * h.GRAVITY * above


def loop_scan(subject, payload, la, ada_g, kfa_g, hfa_g):
    x_heel, x_toe = subject.heel_x_m, subject.toe_x_m
    best = -math.inf
    taus = np.full((len(ada_g), len(kfa_g), len(hfa_g)), -math.inf)
    for i, a in enumerate(ada_g):
        for j, k in enumerate(kfa_g):
            for m, hf in enumerate(hfa_g):
                cop, tau = loop_knee_torque(subject, payload, float(a), float(k), float(hf))
                if x_heel <= cop <= x_toe:
                    taus[i, j, m] = tau
                    best = max(best, tau / la[j])
    return best, taus


def timed(fn, repeat=5):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    design = load_design(argv[0] if argv else ROOT / "designs" / "exo-muscle-paper.json")
    ada_g, kfa_g, hfa_g = h.default_grids()
    la = moment_arm(design.profile, design.attachment, kfa_g)
    n = ada_g.size * kfa_g.size * hfa_g.size
    man = h.Subject(1.89, 100.0, "M")

    h.scan_workspace(man, la)  # warm the model cache
    t_scan, scan = timed(lambda: h.scan_workspace(man, la))
    t_geom, _ = timed(lambda: h.scan_workspace(man, lambda k: moment_arm(design.profile, design.attachment, k)))
    sub = (slice(None, None, 10), slice(None, None, 5), slice(None))  # 5 x 30 x 141 postures
    ada_s, kfa_s = ada_g[sub[0]], kfa_g[sub[1]]
    t0 = time.perf_counter()
    _, taus = loop_scan(man, 20.0, la[sub[1]], ada_s, kfa_s, hfa_g)
    t_loop = time.perf_counter() - t0
    n_loop = taus.size
    ref = h.scan_workspace(man, la[sub[1]], ada=ada_s, kfa=kfa_s)
    loop_tau = np.max(taus, axis=(0, 2))
    agree = np.max(np.abs(loop_tau - ref.tau_max_Nm))
    print(f"design: {design.name}")
    print(f"full scan: {ada_g.size} ADA x {kfa_g.size} KFA x {hfa_g.size} HFA = {n} postures")
    print(f"  vectorised, moment-arm table:    {t_scan * 1e3:8.1f} ms  (target <= 2000 ms)")
    print(f"  vectorised, moment arm callable: {t_geom * 1e3:8.1f} ms")
    print(f"  per-posture Python loop: {t_loop * 1e6 / n_loop:.2f} us/posture on {n_loop} postures "
          f"-> {t_loop / n_loop * n:.2f} s extrapolated; ratio {t_loop / n_loop * n / t_scan:.0f}x; "
          f"max |tau_max difference| {agree:.1e} N m")
    print()
    print(f"paper: {PAPER_FORCE_N} N at ADA {PAPER_POSE_DEG[0]:g}, KFA {PAPER_POSE_DEG[1]:g}, HFA {PAPER_POSE_DEG[2]:g} deg "
          "(20 kg payload, subject not given)")
    ip = int(round(PAPER_POSE_DEG[1]))
    for subj in (h.Subject(1.741, 73.0, "M"), man, h.Subject(1.735, 61.9, "F")):
        sc = h.scan_workspace(subj, la)
        a, k, hf = sc.worst_pose_deg
        st = h.statics(subj, *sc.worst_pose_rad)
        tau_p = float(h.knee_torque(subj, *np.radians(PAPER_POSE_DEG)))
        cop_p = float(h.statics(subj, *np.radians(PAPER_POSE_DEG)).cop_x)
        print(f"{subj.sex} {subj.height_m:.3f} m {subj.mass_kg:5.1f} kg: max F = {sc.max_force_N:7.1f} N "
              f"({sc.max_force_N / PAPER_FORCE_N:.2f}x paper) at ADA {a:.0f}, KFA {k:.0f}, HFA {hf:.0f} deg; "
              f"tau = {float(st.knee_torque):.1f} N m/leg, L_a = {sc.moment_arm_m[int(round(k))] * 1e3:.1f} mm, "
              f"CoP {1e3 * (float(st.cop_x) - subj.heel_x_m):.1f} mm ahead of the heel")
        print(f"    at the paper's pose: tau = {tau_p:.1f} N m/leg, F = {tau_p / la[ip]:.1f} N "
              f"(L_a = {la[ip] * 1e3:.1f} mm), CoP {1e3 * (cop_p - subj.heel_x_m):.0f} mm ahead of the heel"
              f" (support {1e3 * (subj.toe_x_m - subj.heel_x_m):.0f} mm)")
    print()
    print("sensitivity of the maximum to the assumed heel-to-ankle distance (1.89 m, 100 kg):")
    for frac in (0.15, 0.20, 0.25, 0.30):
        subj = h.Subject(1.89, 100.0, "M", heel_to_ankle_fraction=frac)
        sc = h.scan_workspace(subj, la)
        print(f"    heel {frac:.2f} x foot ({-subj.heel_x_m * 1e3:4.0f} mm behind the ankle): "
              f"max F = {sc.max_force_N:7.1f} N at {tuple(round(v) for v in sc.worst_pose_deg)} deg")
    print("payload (1.89 m, 100 kg): " + ", ".join(
        f"{p:g} kg -> {h.scan_workspace(man, la, p).max_force_N:.0f} N" for p in (0.0, 10.0, 20.0)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
