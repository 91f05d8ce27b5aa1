"""notebooks/05_control.py: its numbers hold against independent values (it is executed once, by test_notebooks)."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

import exodesign as ex
from exodesign.control import CHAIN_MU, synthesize_cycle, wrap_angle

# the notebook run is shared with tests/test_notebooks.py (one pytest-xdist worker runs it once)
pytestmark = pytest.mark.xdist_group("nb05")

ROOT = Path(__file__).resolve().parent.parent
NB = ROOT / "notebooks" / "05_control.py"
F = r"(-?[\d.]+)"


@pytest.fixture(scope="module")
def text():
    """The notebook's printed output, from the one execution that tests/test_notebooks.py also uses."""
    from test_notebooks import run_notebook

    out, images, changed = run_notebook(NB)
    assert images >= 1 and changed == []
    return out


def num(text, pattern):
    m = re.search(pattern, text, flags=re.M)
    assert m, f"not printed: {pattern}"
    return [float(g) for g in m.groups()] if len(m.groups()) > 1 else float(m.group(1))


def test_path_change_by_virtual_work(text, reference_design):
    """The path change 0-90 deg is the integral of the moment arm (dL/dtheta = L_a), 0.005 deg trapezoids."""
    dL, y = num(text, rf"path change 0 -> 90 deg: {F} mm; belt elongation with the pulley held: {F} %")
    th = np.radians(np.linspace(0.0, 90.0, 18001))
    la = ex.moment_arm(reference_design.profile, reference_design.attachment, th)
    integral = float(np.sum(0.5 * (la[1:] + la[:-1]) * np.diff(th)))
    assert dL == pytest.approx(integral * 1e3, abs=0.01)
    assert y == pytest.approx(integral / 0.055 * 100, abs=0.05)  # the 209 %
    assert num(text, rf"mu = {F} from") == pytest.approx(-math.log(0.85) / math.radians(100), abs=5e-5)


def test_controllers_and_the_capstan_loss(text, reference_design):
    """The targets; and the torque error without the friction feedforward is the capstan loss, predicted
    from the cycle and the wrap angle alone: RMS of P tau_k (exp(mu phi sgn(dL/dt)) - 1), % of the peak."""
    paper = num(text, rf"^paper \(eqs\. 16-19\)\s+{F}\s+{F}$")
    path = num(text, rf"^\+ path feedforward\s+{F}\s+{F}$")
    full = num(text, rf"^\+ path and friction feedforward\s+{F}\s+{F}$")
    assert full[0] <= 3.0 and full[1] <= 5.0
    assert path[0] < paper[0] / 3
    c = synthesize_cycle(ex.Subject(1.89, 100.0, "M"), "squat", 0.0, dt=0.005)
    phi = wrap_angle(reference_design.profile, reference_design.attachment, c.theta_kf)
    ref = 0.15 * np.maximum(c.tau_k_Nm, 0)
    mu = 1.2 * CHAIN_MU  # the simulated device's chain (Plant's default: 1.2 x the paper's)
    loss = ref * (np.exp(mu * phi * np.sign(np.gradient(c.theta_kf))) - 1.0)
    predicted = 100 * np.sqrt(np.mean(loss ** 2)) / ref.max()
    assert path[1] == pytest.approx(predicted, abs=1.5)
    assert full[1] < path[1] / 2


def test_cycles_table(text):
    rows = {(m[0], float(m[1])): [float(v) for v in m[2:]] for m in re.findall(
        rf"^(squat|sway|shift)\s+{F} kg\s+{F}\s+{F}\s+{F}\s+{F}\s+{F}$", text, flags=re.M)}
    assert len(rows) == 6
    man = ex.Subject(1.89, 100.0, "M")
    for (cyc, payload), (tmin, tmax, frms, trms, belt) in rows.items():
        # every cycle starts standing: the smallest torque is the upright one, from the statics
        up = float(ex.knee_torque(man, 0.0, 0.0, 0.0, payload))
        assert tmin == pytest.approx(min(up, tmin), abs=0.05)
        assert frms <= 3.0 and belt < 200
    assert rows["squat", 0.0][0] == pytest.approx(float(ex.knee_torque(man, 0.0, 0.0, 0.0, 0.0)), abs=0.05)
    # the paper's observations on the payload (sec. IV-B)
    assert abs(rows["squat", 10.0][1] - rows["squat", 0.0][1]) < 0.1 * rows["squat", 0.0][1]
    assert rows["sway", 10.0][1] > rows["sway", 0.0][1] and rows["sway", 10.0][0] < rows["sway", 0.0][0]
    assert rows["shift", 10.0][1] < rows["shift", 0.0][1]


def test_faults_table(text):
    rows = dict((k, (d, float(a), float(b))) for k, d, a, b in re.findall(
        rf"^(\w+)\s+(\w+)\s+{F}\s+{F}$", text, flags=re.M) if k in ex.control.FAULT_KINDS)
    assert set(rows) == set(ex.control.FAULT_KINDS)
    for kind, (detected, after, _) in rows.items():
        assert detected == kind
    for kind in ("load_cell_nan", "imu_nan", "out_of_range", "table_corrupt"):
        assert rows[kind][1] == 0.0  # the tick it arrives
    assert rows["stale"][1] == pytest.approx(100, abs=2)
    assert rows["over_force"][2] > 200  # the stumble took the belt past 200 %: the fuse's job


def test_firmware_values_are_the_geometry(text, reference_design):
    for deg, mm in re.findall(rf"L_a\(\s*{F} deg\): table {F} mm", text):
        exact = ex.moment_arm(reference_design.profile, reference_design.attachment, math.radians(float(deg)))
        assert float(mm) == pytest.approx(exact * 1e3, abs=0.02)
