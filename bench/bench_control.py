"""Controller benchmark: one 1 kHz tick, 10 s of closed loop, and the tracking targets of issue 10.

Run: python bench/bench_control.py [--design-189 PATH]

Without ``--design-189`` the 1.89 m, 100 kg design (the paper's subject) is sized here with
``optimize_design`` (about 15 s), as ``exodesign fit --height 1.89 --mass 100 --payload 10`` would.
Targets (squat, P = 15 %, realistic plant): force_rms_pct <= 3 %, torque_rms_pct <= 5 %,
one tick <= 20 us, 10 s simulated at 1 kHz <= 1 s; each printed with PASS or FAIL. Faster squats,
sway and shift are reported beside them (not targets). The machine may be shared: the call-overhead
baseline measured in the same run scales the timings.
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
        e = j * 1e-4  # every sensor varying: none is stale
        out = c.tick(-0.3 + e, e, 1.0 + e, 1000.0 + j, 0.01 + e, 0.05 + e, 150.0 + j * 0.01, state["cmd"])
        state["cmd"] = out.theta_ref

    t = min(timeit.repeat(one, number=5000, repeat=7)) / 5000 * 1e6
    if c.state != "run":
        raise RuntimeError(f"the timed controller tripped {c.fault_kind}: {c.fault_detail}")
    return t


def _verdict(ok):
    return "PASS" if ok else "FAIL"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--design-189", help="design JSON of the 1.89 m subject (default: size it here)")
    args = ap.parse_args()
    ref = load_design(ROOT / "designs" / "exo-muscle-paper.json")
    base = min(timeit.repeat(lambda: _baseline(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0), number=20000, repeat=7)) / 20000 * 1e6
    print("(the machine is shared: each timing is also given as a ratio to a baseline measured in this run)")
    print(f"baseline: one Python call with 7 float arguments {base:.3f} us")
    est = KneeTorqueEstimator(Subject(1.89, 100.0, "M"), 0.22, device_mass_kg=0.0)
    fails = []
    for src in ("table", "poly", "exact"):
        c = TendonForceController(ref, assist=0.15, moment_arm=src, estimator=est, path_feedforward=True,
                                  friction_compensation=True)
        t = tick_us(c)
        ok = t <= 20.0
        if src == "table" and not ok:
            fails.append("tick")
        print(f"one tick (all checks, eqs. 9-14, 15-19, path and friction ff), L_a from {src:5s}: "
              f"{t:6.2f} us = {t / base:5.0f} baselines   target 20 us: {_verdict(ok)}"
              + ("" if src == "table" else " (the default is the table)"))
    t0 = time.perf_counter()
    simulate(ref, "squat", 0.15, 0.0, duration_s=10.0)
    el = time.perf_counter() - t0
    ok = el <= 1.0
    fails += [] if ok else ["10 s in 1 s"]
    print(f"10 s of squat at 1 kHz, realistic plant (cycle synthesis + loop): {el:.2f} s = {el * 1e6 / base:.0f} "
          f"baselines   target 1 s: {_verdict(ok)}")
    print()
    print("P = 15 %, realistic plant (Plant() defaults: mismatched mu, geometry, belt, estimator), seed 0;")
    print("targets of issue 10 on the squat (10 s: two 5 s squats): force rms <= 3 %, torque rms <= 5 %")
    print(f"  {'design':16s} {'cycle':16s} {'payload':>7s} {'controller':28s} {'force rms':>9s} {'torque rms':>10s} "
          f"{'delay':>6s} {'est.delay':>9s} {'sat':>6s} {'max belt':>8s}  verdict")
    d189 = design_189(args.design_189)
    full = ("eqs. 16-19 + path + friction ff", {})
    variants = (
        full,
        ("eqs. 16-19 + path ff", {"friction_compensation": False}),
        ("eqs. 16-19 (the paper's)", {"friction_compensation": False, "path_feedforward": False}),
    )
    rows = []
    for name, d in (("reference", ref), ("1.89 m, 100 kg", d189)):
        for payload in (0.0, 10.0):
            for label, opts in variants:
                rows.append((name, d, "squat", 10.0, payload, label, opts, True))
    for name, d in (("reference", ref), ("1.89 m, 100 kg", d189)):  # beyond the targets' case: reported
        for dur in (5.0, 4.0):
            rows.append((name, d, "squat", dur, 0.0, full[0], {}, False))
        for cyc in ("sway", "shift"):
            for payload in (0.0, 10.0):
                rows.append((name, d, cyc, 10.0, payload, full[0], {}, False))
    for name, d, cyc, dur, payload, label, opts, target in rows:
        r = simulate(d, cyc, 0.15, payload, duration_s=dur, controller=opts)
        m = r.metrics
        fault = f"  FAULT {r.fault_kind} at {r.fault_time_s:.2f} s" if r.fault_kind else ""
        ok = m["force_rms_pct"] <= 3.0 and m["torque_rms_pct"] <= 5.0 and not r.fault_kind
        if target and opts == {}:
            verdict = _verdict(ok)
            fails += [] if ok else [f"{name} {payload:g} kg"]
        else:
            verdict = ("meets" if ok else "misses") + (" (a partial controller, no target)" if target else
                                                       " (not a target case)")
        cname = f"{cyc} {dur / 2:g} s" if cyc == "squat" else f"{cyc} {dur:g} s"
        print(f"  {name:16s} {cname:16s} {payload:5.0f} kg {label:28.28s} {m['force_rms_pct']:7.2f} % "
              f"{m['torque_rms_pct']:8.2f} % {m['delay_s'] * 1e3:4.0f} ms {m['estimate_delay_s'] * 1e3:7.0f} ms "
              f"{m['saturated_s']:5.2f} s {m['max_belt_elongation'] * 100:6.0f} %  {verdict}{fault}")
    print("  (squat N s: squats of N s each; delay: knee torque behind P tau_k; est.delay: eqs. 9-14 behind tau_k)")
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
    print()
    print("targets: " + ("all PASS" if not fails else "FAIL: " + ", ".join(fails)))


if __name__ == "__main__":
    main()
