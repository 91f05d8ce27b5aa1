"""Controller benchmark: one 1 kHz tick, 10 s of closed loop, and the tracking targets of issue 10.

Run: python bench/bench_control.py [--design-189 PATH]

Without ``--design-189`` the 1.89 m, 100 kg design (the paper's subject) is sized here with
``optimize_design`` (about 15 s), as ``exodesign fit --height 1.89 --mass 100 --payload 10`` would.
Targets (squat, P = 15 %, realistic plant): force_rms_pct <= 3 %, torque_rms_pct <= 5 %,
one tick <= 20 us, 10 s simulated at 1 kHz <= 1 s. The machine may be shared: the call-overhead
baseline printed first scales the timings.
"""

import argparse
import math
import time
import timeit
from pathlib import Path

from exodesign.control import Plant, TendonForceController, simulate
from exodesign.design import design_from_optimization, load_design
from exodesign.estimator import KneeTorqueEstimator
from exodesign.human import Subject

ROOT = Path(__file__).resolve().parent.parent


def _baseline(a, b, c, d, e, f, g):
    return a * b + c * d + e * f + g


def design_189(path):
    if path:
        return load_design(path)
    from exodesign.optimize import optimize_design

    subject = Subject(1.89, 100.0, "M")
    res = optimize_design(subject, payload_kg=10.0)
    return design_from_optimization(res, subject, name="exo-189cm-M", payload_kg=10.0)


def tick_us(c):
    """Time one tick in the run state: the pulley at its last reference, the sensors varying (no stale)."""
    state = {"i": 0, "cmd": 0.0}

    def one():
        state["i"] += 1
        j = state["i"] & 7
        out = c.tick(-0.3, 0.0, 1.0 + j * 1e-4, 1000.0, 0.01, 0.05, 150.0 + j * 0.01, state["cmd"])
        state["cmd"] = out.theta_ref

    t = min(timeit.repeat(one, number=5000, repeat=7)) / 5000 * 1e6
    if c.state != "run":
        raise RuntimeError(f"the timed controller tripped {c.fault_kind}: {c.fault_detail}")
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--design-189", help="design JSON of the 1.89 m subject (default: size it here)")
    args = ap.parse_args()
    ref = load_design(ROOT / "designs" / "exo-muscle-paper.json")
    base = min(timeit.repeat(lambda: _baseline(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0), number=20000, repeat=7)) / 20000 * 1e6
    print(f"baseline: one Python call with 7 float arguments {base:.3f} us (the machine's speed today)")
    est = KneeTorqueEstimator(Subject(1.89, 100.0, "M"), 0.22, device_mass_kg=0.0)
    for src in ("table", "poly", "exact"):
        c = TendonForceController(ref, assist=0.15, moment_arm=src, estimator=est, path_feedforward=True,
                                  friction_compensation=True)
        t = tick_us(c)
        print(f"one tick (sensor checks, eqs. 9-14, 15-19, path and friction feedforward), L_a from {src:5s}: "
              f"{t:6.2f} us = {t / base:5.0f} calls   (target 20 us; 1 kHz period 1000 us)")
    t0 = time.perf_counter()
    r = simulate(ref, "squat", 0.15, 0.0, duration_s=10.0)
    el = time.perf_counter() - t0
    print(f"10 s of squat at 1 kHz, realistic plant (cycle synthesis + loop): {el:.2f} s = {el * 1e6 / base:.0f} calls"
          f"   (target 1 s)")
    print()
    print("squat, P = 15 %, realistic plant (Plant() defaults), seed 0:")
    print(f"  {'design':22s} {'payload':>7s} {'controller':34s} {'force rms':>9s} {'torque rms':>10s} {'delay':>6s} "
          f"{'sat':>6s} {'max belt':>8s}")
    d189 = design_189(args.design_189)
    variants = (
        ("eqs. 16-19 + path + friction ff", {}),
        ("eqs. 16-19 + path ff", {"friction_compensation": False}),
        ("eqs. 16-19 (the paper's)", {"friction_compensation": False, "path_feedforward": False}),
    )
    for name, d in (("reference (Table I)", ref), ("1.89 m, 100 kg", d189)):
        for payload in (0.0, 10.0):
            for label, opts in variants:
                r = simulate(d, "squat", 0.15, payload, controller=opts)
                m = r.metrics
                fault = f"  FAULT {r.fault_kind} at {r.fault_time_s:.2f} s" if r.fault_kind else ""
                print(f"  {name:22s} {payload:5.0f} kg {label:34s} {m['force_rms_pct']:7.2f} % {m['torque_rms_pct']:8.2f} % "
                      f"{m['delay_s'] * 1e3:4.0f} ms {m['saturated_s']:5.2f} s {m['max_belt_elongation'] * 100:6.0f} %{fault}")
    print()
    print("ideal plant (no friction, play, mismatch, noise or delay), reference design, squat, no payload:")
    for label, opts in variants[1:]:
        r = simulate(ref, "squat", 0.15, 0.0, plant=Plant.ideal(), controller=dict(opts, stale_s=None))
        print(f"  {label:34s} force rms {r.metrics['force_rms_pct']:6.2f} %   ({r.metrics['force_rms_N']:.2f} N)")
    print()
    print("motor stalled at the start, belt slack at 0 deg (what the mechanical fuse must take):")
    from exodesign.control import Fault

    r = simulate(ref, "squat", 0.15, 0.0, faults=[Fault("actuator_stall", 0.0)])
    print(f"  max belt elongation {r.metrics['max_belt_elongation'] * 100:.0f} % at KFA "
          f"{math.degrees(r.theta_kf_rad.max()):.0f} deg; peak belt tension {r.force_N.max():.0f} N "
          f"(fault {r.fault_kind or 'not detected: the pulley is at its reference'})")


if __name__ == "__main__":
    main()
