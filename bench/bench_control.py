"""Controller benchmark: one step of the eqs. 15-19 controller, and closed-loop tracking.

Run: python bench/bench_control.py
"""

import math
import timeit
from pathlib import Path

import numpy as np

from exodesign.control import TendonForceController, simulate
from exodesign.design import load_design

design = load_design(Path(__file__).resolve().parent.parent / "designs" / "exo-muscle-paper.json")

if __name__ == "__main__":
    for src in ("table", "poly", "exact"):
        c = TendonForceController(design, assist=0.15, moment_arm=src)
        t = min(timeit.repeat(lambda: c.step(100.0, 1.0, 150.0), number=5000, repeat=7)) / 5000
        print(f"controller step, L_a from {src:5s}: {t * 1e6:6.2f} us   (1 kHz loop: 1000 us)")
    t = np.arange(0.0, 2.0, 1e-3)
    th = np.radians(60 + 30 * np.sin(math.pi * t))
    tau = 120 + 40 * np.sin(math.pi * t)
    runs = {
        "feedforward only (eq. 17)": TendonForceController(design, assist=0.15, kp=0.0, ki=0.0),
        "feedforward + PI (eqs. 16-19, kp 1, ki 100/s)": TendonForceController(design, assist=0.15),
        "+ path-change feedforward (exact geometry)": TendonForceController(design, assist=0.15, path_feedforward=True),
    }
    print("closed loop, 15 % of a 120 +- 40 N m torque while the knee swings 30-90 deg at 0.5 Hz,")
    print("belt slack at full extension, 20 ms actuator position loop; RMS force error over the last second:")
    for label, c in runs.items():
        print(f"  {label:48s} {simulate(c, t, tau, th).rms_error_N:8.2f} N")
