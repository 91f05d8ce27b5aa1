"""Execute every notebook ``notebooks/NN_name.py`` top to bottom and check the numbers it prints.

The notebooks are jupytext percent-format scripts. Each is converted with jupytext and run by
nbclient in a fresh ``python3`` kernel, with a temporary working directory and a per-cell timeout.
The printed figures are then compared with values got another way: the paper's published
numbers and equations (typed here from the paper, not imported), brute force (a dense polyline
for the tangent point, a numerical arc length), a second engine (Pinocchio on the URDF), or
first principles. A notebook that runs but shows a wrong number fails; a notebook without checks
here fails too. No committed ``.ipynb`` may carry outputs (local, gitignored pairs are the user's
own). The 60 s budget per notebook is measured by ``bench/bench_notebooks.py``, not here: a timed
assertion would fail on a loaded machine (or beside a parallel test worker) and prove nothing.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
jupytext = pytest.importorskip("jupytext")

ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "notebooks"
CELL_TIMEOUT_S = 180
_IGNORED = {".git", "__pycache__", ".pytest_cache", ".hypothesis", ".ipynb_checkpoints"}


NOTEBOOKS = sorted(NB_DIR.glob("[0-9][0-9]_*.py"))


def committed_ipynbs(root: Path) -> list[Path] | None:
    """The ``notebooks/*.ipynb`` files git tracks under ``root`` (None if ``root`` is not a git checkout)."""
    try:
        proc = subprocess.run(["git", "-C", str(root), "ls-files", "-z", "--", "notebooks/*.ipynb"],
                              capture_output=True, text=True, timeout=30)
    except FileNotFoundError:  # no git
        return None
    if proc.returncode != 0:
        return None
    return [root / f for f in proc.stdout.split("\0") if f]


def _repo_files() -> dict:
    """mtime of every file a notebook could plausibly write: the repository root, notebooks/, designs/,
    cad_out/ (the package and tests are left out: other work may touch them while the suite runs)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(ROOT):
        rel = Path(dirpath).relative_to(ROOT)
        if rel.parts and rel.parts[0] not in ("notebooks", "designs", "cad_out"):
            dirnames[:] = []
            continue
        dirnames[:] = [d for d in dirnames if d not in _IGNORED and not d.endswith(".egg-info")]
        for f in filenames:
            p = Path(dirpath) / f
            try:
                out[str(p.relative_to(ROOT))] = p.stat().st_mtime_ns
            except FileNotFoundError:  # pragma: no cover - removed while walking
                pass
    return out


_RUNS: dict = {}


def run_notebook(path: Path):
    """Execute a notebook once per session; returns (stdout text, number of images, files changed)."""
    if path.name not in _RUNS:
        nb = jupytext.read(path)
        before = _repo_files()
        with tempfile.TemporaryDirectory(prefix="exodesign_nb_") as tmp:
            client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", allow_errors=False,
                                             resources={"metadata": {"path": tmp}})
            client.execute()
        after = _repo_files()
        changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        text, images = [], 0
        for cell in nb.cells:
            for out in cell.get("outputs", []):
                if out.output_type == "stream" and out.name == "stdout":
                    text.append(out.text)
                elif out.output_type in ("display_data", "execute_result") and "image/png" in out.get("data", {}):
                    images += 1
        _RUNS[path.name] = ("".join(text), images, changed)
    return _RUNS[path.name]


def number(text: str, pattern: str) -> float:
    """The first float captured by ``pattern`` in ``text`` (fails the test if absent)."""
    m = re.search(pattern, text)
    assert m is not None, f"pattern {pattern!r} not found in the notebook output"
    return float(m.group(1))


FLOAT = r"([-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"

# ---------------------------------------------------------------------------- the paper, typed from its text
#: Table I [m] (eq. 1 constants) and the domain ends x_b, x_c of eq. 1
TABLE_I = dict(xc=0.107, yc=-0.076, R=0.09, xe=0.125, ye=-0.015, a=0.125, b=0.165, x_b=-0.034, x_c=-0.171)
#: eq. 6 [m], argument in deg, highest power first
EQ6 = (-2.271e-12, 1.096e-9, -2.462e-7, 2.87e-5, -1.012e-3, 0.074)
#: eq. 8: elongation (fraction of l0) against the tension [N], highest power first
EQ8 = (2.803e-12, -2.291e-9, 5.882e-7, -3.83e-5, 3.674e-3, 0.0)
ACTUATOR_N = 400.0
PULLEY_RADIUS_MM = 22.5


def eq8_force(Y: float) -> float:
    """Tension [N] at the elongation ``Y`` by bisection on eq. 8 (increasing up to 400 N)."""
    lo, hi = 0.0, 400.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.polyval(EQ8, mid) < Y else (lo, mid)
    return 0.5 * (lo + hi)


def eq1_polyline(c: dict, n: int = 200_001) -> np.ndarray:
    """Eq. 1 sampled from A (x = 0) to C, in the profile frame [m]; the circle piece starts at its own
    value at x_b, so a C0 step there appears as a short vertical piece."""
    x = np.linspace(0.0, c["x_c"], n)
    ell = x >= c["x_b"]
    y = np.where(ell, c["b"] * np.sqrt(np.clip(1 - (x + c["xe"]) ** 2 / c["a"] ** 2, 0, None)) - c["ye"],
                 np.sqrt(np.clip(c["R"] ** 2 - (x + c["xc"]) ** 2, 0, None)) - c["yc"])
    return np.column_stack([x, y])


def brute_route(c: dict, theta_deg: float, n: int = 200_001):
    """Tangent point E, moment arm and the taut chain length A..E by brute force over a dense polyline.

    D = Rot(theta) (c4, c3) (eq. 3), the profile placed by eq. 2; E is the polyline point the tendon
    from D touches: the one most counter-clockwise seen from D (the whole chain on the right of D->E).

    Returns
    -------
    E (2,) [m], moment arm [m] (distance of O from the line DE), s_E chain length A..E [m], D (2,) [m]
    """
    th = math.radians(theta_deg)
    D = np.array([math.cos(th) * c["c4"] - math.sin(th) * c["c3"], math.sin(th) * c["c4"] + math.cos(th) * c["c3"]])
    P = eq1_polyline(c, n) + np.array([c["c2"], -c["c1"]])
    ang = np.unwrap(np.arctan2(P[:, 1] - D[1], P[:, 0] - D[0]))
    k = int(np.argmax(ang))
    E = P[k]
    la = abs((E[0] - D[0]) * (0 - D[1]) - (E[1] - D[1]) * (0 - D[0])) / float(np.hypot(*(E - D)))
    # the taut string from E to A follows the convex hull of the chain (it bridges the step at B):
    # walk the hull's vertices counter-clockwise (the chain's direction from A to C) from A to E
    from scipy.spatial import ConvexHull

    if k < 2:  # E at A: nothing wraps
        return E, la, float(np.hypot(*(P[k] - P[0]))), D
    v = ConvexHull(P[: k + 1]).vertices  # counter-clockwise
    v = np.roll(v, -int(np.flatnonzero(v == 0)[0]))
    stop = int(np.flatnonzero(v == k)[0]) if k else 0
    walk = P[v[: stop + 1]]
    return E, la, float(np.sum(np.hypot(*np.diff(walk, axis=0).T))), D


def _record(name: str) -> dict:
    return json.loads((ROOT / "designs" / name).read_text())


def _reference_constants() -> dict:
    d = _record("exo-muscle-paper.json")
    return {**d["profile"], **d["attachment"]}


def _pinocchio_knee(subject_args, pose_deg, payload_kg=20.0):
    """Per-leg knee torque [N m]: half Pinocchio's generalised gravity at the knee of the URDF."""
    pin = pytest.importorskip("pinocchio")
    from exodesign import human as h

    model = pin.buildModelFromXML(h.to_urdf(h.Subject(*subject_args), payload_kg))
    data = model.createData()
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    ada, kfa, hfa = np.radians(pose_deg)
    # joint vector of the URDF chain (ankle, knee, hip about +y): q = (-ADA, -KFA, HFA)
    q = np.array([-ada, -kfa, hfa])
    return 0.5 * float(pin.computeGeneralizedGravity(model, data, q)[1])


# ---------------------------------------------------------------------------- per-notebook checks
def check_geometry(text: str):
    c = TABLE_I
    f_ell = lambda x: c["b"] * math.sqrt(1 - (x + c["xe"]) ** 2 / c["a"] ** 2) - c["ye"]  # noqa: E731
    f_circ = lambda x: math.sqrt(c["R"] ** 2 - (x + c["xc"]) ** 2) - c["yc"]  # noqa: E731
    for name, x, y in (("A", 0.0, f_ell(0.0)), ("B", c["x_b"], f_ell(c["x_b"])), ("C", c["x_c"], f_circ(c["x_c"]))):
        assert number(text, rf"{name} = \(\s*{FLOAT},") == pytest.approx(x * 1e3, abs=0.006)
        assert number(text, rf"{name} = \(\s*[-+]?[\d.]+,\s*{FLOAT}\) mm") == pytest.approx(y * 1e3, abs=0.006)
    assert number(text, rf"C0 step at B: {FLOAT} mm") == pytest.approx((f_circ(c["x_b"]) - f_ell(c["x_b"])) * 1e3,
                                                                       abs=6e-4)
    # eq. 1's arc length A..C by a dense polyline (the step at B not counted)
    P = eq1_polyline(c)
    seg = np.hypot(*np.diff(P, axis=0).T)
    step = abs(f_circ(c["x_b"]) - f_ell(c["x_b"]))
    assert number(text, rf"chain length A\.\.C: {FLOAT} mm") == pytest.approx((seg.sum() - step) * 1e3, abs=0.06)
    # the routing at six angles against the brute-force tangent point
    ref = _reference_constants()
    rows = re.findall(rf"KFA\s+(\d+) deg: E = \(\s*{FLOAT},\s*{FLOAT}\) mm, moment arm\s+{FLOAT} mm", text)
    assert len(rows) == 6
    for a, ex_, ey_, la_ in rows:
        E, la, _, _ = brute_route(ref, float(a))
        assert float(ex_) == pytest.approx(E[0] * 1e3, abs=0.15) and float(ey_) == pytest.approx(E[1] * 1e3, abs=0.15)
        assert float(la_) == pytest.approx(la * 1e3, abs=0.01)
    fast = number(text, rf"Route\.moment_arm\(63 deg\) = {FLOAT} mm")
    assert fast == pytest.approx(brute_route(ref, 63.0)[1] * 1e3, abs=0.005)
    assert fast == pytest.approx(number(text, rf"array path: {FLOAT} mm"), abs=1e-4)
    # Fig. 2: chain locked from A to E, D by eq. 3
    fig2 = re.findall(rf"KFA\s+(\d+) deg: E on (\w+)\s*, chain locked A\.\.E\s+{FLOAT} mm of {FLOAT} mm, "
                      rf"D at \(\s*{FLOAT},\s*{FLOAT}\) mm", text)
    assert [int(r[0]) for r in fig2] == [0, 60, 100, 145]
    total = seg.sum() * 1e3  # the polyline runs up the step: the taut string bridges it, a few um shorter
    for a, state, s_E, tot, dx, dy in fig2:
        E, _, s, D = brute_route(ref, float(a))
        assert float(tot) == pytest.approx(total, abs=0.1)
        assert float(s_E) == pytest.approx(s * 1e3, abs=0.15)
        assert (float(dx), float(dy)) == pytest.approx((D[0] * 1e3, D[1] * 1e3), abs=0.06)
    assert fig2[0][1] == "A" and float(fig2[0][2]) == 0.0  # straight knee: nothing wraps
    assert fig2[-1][1] == "C" and float(fig2[-1][2]) == pytest.approx(float(fig2[-1][3]), abs=0.05)  # fully formed
    # virtual work, continuity and the states
    assert number(text, rf"max \|dL/dtheta - l_a\| over 300 angles: {FLOAT} m") < 1e-6
    covered = re.search(r"states covered: (.*)", text).group(1)
    assert {s.strip() for s in covered.split(",")} == {"A", "ellipse", "B", "circle", "C"}
    assert number(text, rf"between 0\.01 deg steps: {FLOAT} mm") < 0.1
    # calibration against eq. 6 (typed from the paper) on the record's table; c3 at its 0.45 m bound
    tab = _record("exo-muscle-paper.json")["moment_arm_table"]
    th, la = np.asarray(tab["theta_deg"]), np.asarray(tab["moment_arm_m"])
    rms = float(np.sqrt(np.mean((la - np.polyval(EQ6, th)) ** 2)))
    assert number(text, rf"RMS error vs eq\. 6: {FLOAT} mm") == pytest.approx(rms * 1e3, abs=6e-4)
    assert rms < 1e-3
    assert number(text, rf"c3 = {FLOAT} mm") == pytest.approx(450.0, abs=0.05)


def check_human(text: str):
    # at the paper's own pose and at the worst poses: the notebook's torque against Pinocchio on the URDF
    tab = _record("exo-muscle-paper.json")["moment_arm_table"]
    la = dict(zip(np.asarray(tab["theta_deg"]).round().astype(int), tab["moment_arm_m"]))
    pin_force = {}
    for label, subj in (("de Leva ref\\. 1\\.741 m", (1.741, 73.0, "M")), ("1\\.89 m, 100 kg", (1.89, 100.0, "M"))):
        m = re.search(rf"{label}\s+{FLOAT}\s+\((-?\d+), (-?\d+), (-?\d+)\).*\n\s+at the paper's pose: {FLOAT} N m per leg"
                      rf" -> {FLOAT} N", text)
        assert m is not None, label
        force, a, k, hh, tau_p, f_p = (float(v) for v in m.groups())
        pin_force[subj] = _pinocchio_knee(subj, (a, k, hh)) / la[int(k)]
        # the URDF has no device; the default envelope's 0.85 kg device on the leg lowers the knee torque a little
        assert 0.98 * pin_force[subj] <= force <= pin_force[subj] + 0.1
        assert tau_p == pytest.approx(_pinocchio_knee(subj, (-30, 50, 14)), abs=0.05)
        assert f_p == pytest.approx(tau_p / float(np.interp(50.0, tab["theta_deg"], tab["moment_arm_m"])), rel=2e-3)
        assert force > 323.9  # the paper's number; the notebook explains the difference
    # the ratios to the paper's 323.9 N against Pinocchio's forces (not against the printed force)
    big = number(text, rf"1\.89 m subject: max required force {FLOAT} N")
    assert big == pytest.approx(pin_force[(1.89, 100.0, "M")], rel=0.02)  # the device mass, as above
    assert number(text, rf"max required force [\d.]+ N = {FLOAT} x the paper's 323\.9 N") == pytest.approx(
        pin_force[(1.89, 100.0, "M")] / 323.9, rel=0.02)
    assert number(text, rf"de Leva reference man: {FLOAT} x the paper's 323\.9 N") == pytest.approx(
        pin_force[(1.741, 73.0, "M")] / 323.9, rel=0.02)
    assert number(text, rf"implies {FLOAT} N m per leg") == pytest.approx(323.9 * np.polyval(EQ6, 50.0), abs=0.05)
    # the heel position and the payload: the worst case is at the heel, so a heel further back needs more
    f15 = number(text, rf"heel 15 % of the foot behind the ankle: max force {FLOAT} N")
    f30 = number(text, rf"heel 30 % of the foot behind the ankle: max force {FLOAT} N")
    f0 = number(text, rf"without the payload: max force {FLOAT} N")
    assert f15 < big < f30 and f0 < big
    assert number(text, rf"\|estimate - static model\| = {FLOAT} N m") < 1e-9
    # eq. 14 with the CoP a quarter of the stance width towards the right foot: 1/2 + 1/4 of the weight
    assert number(text, rf"eq\. 14 puts {FLOAT} % of the weight") == pytest.approx(75.0, abs=0.5)
    if importlib.util.find_spec("pinocchio") is not None:
        assert number(text, rf"max \|g_knee/2 - tau\| = {FLOAT} N m") < 1e-9
    else:
        assert "pinocchio is not installed" in text


def check_sizing(text: str):
    tab = number(text, rf"Table I min clearance: {FLOAT} mm")
    assert tab < 0.0  # the tendon cuts into the upper thigh (the 10 mm margin is far off)
    assert re.search(r"Table I min clearance: .*\(tendon:upper_thigh\)", text)
    assert 1 <= number(text, r"starts run: (\d+) of 8") <= 8  # the fit path: the warm start, the rest if needed
    assert number(text, rf"optimized min clearance: {FLOAT} mm") >= 10.0
    assert number(text, rf"optimized min clearance: [\d.]+ mm \(shapely {FLOAT} mm\)") >= 10.0
    assert number(text, rf"max protrusion from skin \[mm\]\s+{FLOAT}") <= 50.0 + 0.5
    opt_peak = number(text, rf"peak required force at 100 % \[N\]\s+{FLOAT}")
    # the optimized design rebuilt from its printed constants: brute-force moment arm at the printed
    # worst pose, Pinocchio's knee torque there
    consts = dict((k, float(v) * 1e-6) for k, v in
                  re.findall(rf"(\w+) {FLOAT}", re.search(r"optimized constants \[um\]: (.*)", text).group(1)))
    a, k, hh = (number(text, rf"optimized worst pose: .*{n} {FLOAT}") for n in ("ADA", "KFA", "HFA"))
    la = brute_route(consts, k)[1]
    # Pinocchio's URDF has no device: the envelope's 0.85 kg device lowers the model's torque by < 2 %
    pin = _pinocchio_knee((1.89, 100.0, "M"), (a, k, hh)) / la
    assert 0.98 * pin <= opt_peak <= pin * 1.001
    base_peak = number(text, rf"peak required force at 100 % \[N\]\s+[\d.]+\s+{FLOAT}")
    base_clear = number(text, rf"min clearance to tissue \[mm\]\s+[\d.]+\s+{FLOAT}")
    assert base_clear < 10.0 or opt_peak < base_peak  # feasible where the baseline is not, or less force
    assist = number(text, rf"deliverable assistance \[%\]\s+{FLOAT}")
    cap = number(text, rf"drive capacity {FLOAT} N")
    assert cap == pytest.approx(min(ACTUATOR_N, eq8_force(2.0)), abs=0.05)
    # min over KFA of F_cap L_a / tau is F_cap / max(tau / L_a): the capacity over the peak force
    assert assist == pytest.approx(100 * cap / opt_peak, abs=0.051)  # printed to 0.1 %
    # Pareto: every limit feasible, the peak force falls as the protrusion limit grows
    rows = re.findall(r"^\s+(\d+)\s+(\d+)\s+([\d.]+)\s+(True|False)$", text, flags=re.M)
    assert [float(r[0]) for r in rows] == [40.0, 50.0, 60.0, 70.0]
    peak = [float(r[1]) for r in rows]
    assert all(r[3] == "True" for r in rows) and all(float(r[2]) >= 10.0 for r in rows)
    assert all(b < a for a, b in zip(peak, peak[1:]))
    assert number(text, rf"eq\. 6 fit error: RMS {FLOAT} mm") <= 0.5
    assert number(text, rf"eq\. 6 fit error: RMS [\d.]+ mm, max {FLOAT} mm") <= 1.5
    # eq. 8 and the 38 N m of the paper, by hand: eq. 6 at 145 deg times eq. 8 inverted at 200 %
    t38 = number(text, rf"max assist torque at 145 deg, eq\. 6 moment arm: {FLOAT} N m")
    assert t38 == pytest.approx(np.polyval(EQ6, 145.0) * eq8_force(2.0), abs=0.06)
    assert t38 == pytest.approx(38.0, rel=0.05)
    # the travel from the brute-force path lengths at 0 and 145 deg (|DE| + the taut string E..A) and
    # 200 % of l0 = 55 mm, not from the printed sum
    L0, L145 = ((float(np.hypot(*(D - E))) + s_E) * 1e3
                for E, _, s_E, D in (brute_route(_reference_constants(), a) for a in (0.0, 145.0)))
    ref_travel = re.search(rf"reference \(Table I\)\s*: path change {FLOAT} mm \+ belt {FLOAT} mm = {FLOAT} mm "
                           rf"tendon travel -> pulley {FLOAT} deg", text)
    assert ref_travel is not None
    change, belt_mm, travel, rot = (float(v) for v in ref_travel.groups())
    assert change == pytest.approx(L145 - L0, abs=0.1) and belt_mm == pytest.approx(2.0 * 55.0, abs=0.05)
    assert travel == pytest.approx(L145 - L0 + 110.0, abs=0.15)
    assert rot == pytest.approx(math.degrees((L145 - L0 + 110.0) / PULLEY_RADIUS_MM), abs=0.6)
    # the test bed: belt force from eq. 8 times the reference design's moment-arm table
    ref = _record("exo-muscle-paper.json")["moment_arm_table"]
    la_t = np.asarray(ref["moment_arm_m"])
    bench = re.findall(rf"test bed, belt at\s+(\d+) % \(\s*{FLOAT} N\): torque\s+{FLOAT} N m at 0 deg,\s+{FLOAT} N m "
                       rf"minimum at (\d+) deg,\s+{FLOAT} N m at 145 deg", text)
    assert [int(r[0]) for r in bench] == [50, 100, 150, 200]
    for pct, fN, t0, tmin, at, t145 in bench:
        F = eq8_force(int(pct) / 100)
        assert float(fN) == pytest.approx(F, abs=0.06)
        assert float(t0) == pytest.approx(F * la_t[0], abs=0.06)
        assert float(t145) == pytest.approx(F * la_t[-1], abs=0.06)
        assert float(tmin) == pytest.approx(F * la_t.min(), abs=0.06)
        assert 20 <= int(at) <= 35  # the paper: the torque falls until about 30 deg, then rises


def check_fabrication(text: str):
    """The kit notebook: the section of the locked assembly against eq. 1, the files, the lock by bisection."""
    # on eq. 1 everywhere but at the joints, which open by the 0.3 mm print clearance
    mx, mean = (float(v) for v in re.search(rf"max deviation of eq\. 1 from the section boundary: {FLOAT} mm "
                                            rf"\(mean {FLOAT} mm\)", text).groups())
    assert mx <= 0.3 and mean <= 0.02
    assert number(text, rf"tendon side\): {FLOAT}") == 0
    # the assembly spans eq. 1 from A (x = 0) to C (x = -171 mm, Table I) plus the groove walls
    span = number(text, rf"chain_assembly_locked bbox\s+{FLOAT} x")
    assert 171.0 < span < 171.0 + 15.0
    files, pins = (int(v) for v in re.search(r"(\d+) files, (\d+) pins", text).groups())
    assert pins == 2 * (5 - 1) and files >= 5 + pins + 3  # elements, pins, two mounts and the end cap at least
    assert re.search(r"plate\.3mf: \d+ parts, every one watertight and on z = 0", text)
    brute, rep = (float(v) for v in re.search(rf"brute force {FLOAT} deg, report {FLOAT} deg", text).groups())
    assert rep == pytest.approx(brute, rel=0.05)


def check_control(text: str):
    """Notebook 05's numbers are checked in tests/test_control_notebook.py (virtual work, the capstan loss,
    the statics, the exact moment arm), on this same execution."""
    assert "path change 0 -> 90 deg" in text


def check_opensim(text: str):
    if "opensim installed: False" in text:
        pytest.skip("opensim not installed: notebook 08 ran without its OpenSim cells")
    assert "initSystem: True; optimal force 400 N" in text  # the actuator limit of the paper
    assert "positive in flexion" in text  # the minimal leg's convention, so OpenSim's moment arm is -l_a
    assert number(text, rf"max \|OpenSim moment arm - \(-s\) l_a\| over \d+ angles: {FLOAT} mm") <= 0.05
    ref = _reference_constants()
    rows = re.findall(rf"KFA\s+(\d+) deg: OpenSim moment arm\s+{FLOAT} mm, path length\s+{FLOAT} mm", text)
    assert [int(r[0]) for r in rows] == [0, 30, 60, 90, 120, 145]
    for a, ma, L in rows:
        E, la, s_E, D = brute_route(ref, float(a))
        assert float(ma) == pytest.approx(-la * 1e3, abs=0.05)
        assert float(L) == pytest.approx((float(np.hypot(*(D - E))) + s_E) * 1e3, abs=0.05)
    sims = re.findall(rf"^\s+([\d.]+)\s+{FLOAT}\s+{FLOAT}\s+[\d.]+$", text, flags=re.M)
    assert len(sims) == 3
    for u, tension, _ in sims:
        assert float(tension) == pytest.approx(float(u) * 400.0, abs=0.05)
    assert number(text, rf"simulated to t = {FLOAT} s") == pytest.approx(1.0)


#: notebook stem -> (check of its printed numbers, least number of figures)
def check_population(text: str):
    """Notebook 09 against the survey rows and the gait2392 knots read here, eq. arithmetic and brute force."""
    import csv

    data = ROOT / "exodesign" / "data"
    # the tissue model's kneecap front, 0.42 d_k, d_k = the measured 420 mm circumference / pi (typed here)
    k = number(text, rf"kneecap front {FLOAT} mm;")
    assert k == pytest.approx(0.42 * 420.0 / math.pi, abs=0.006)
    calf, near = (float(v) for v in re.search(
        rf"calf circumference predicted {FLOAT} mm; the \d+ surveyed women within 10 mm of 1650 mm: {FLOAT} mm",
        text).groups())
    rows = list(csv.DictReader(ln for ln in (data / "ansur2_subjects.csv").read_text().splitlines()
                               if not ln.startswith("#")))
    women = [float(r["calf_circumference_mm"]) for r in rows
             if r["sex"] == "F" and abs(float(r["stature_mm"]) - 1650.0) <= 10.0]
    assert near == pytest.approx(float(np.mean(women)), abs=0.5)
    assert abs(calf - near) < 15.0  # the stature line predicts the neighbourhood's mean girth
    knots = [ln.split(",") for ln in (data / "knee_gait2392_translation.csv").read_text().splitlines()
             if ln.startswith("ty,")]
    q, ty = np.array([[float(a), float(v)] for _, a, v in knots]).T
    ty0 = np.interp(0.0, q, ty)  # between the knots at -10 and +9 deg: the spline's curvature is negligible there
    assert number(text, rf"published knots: {FLOAT} mm") == pytest.approx((ty[0] - ty0) * 1e3, abs=0.1)
    ref = _reference_constants()
    rows = re.findall(rf"KFA\s+(\d+) deg: vectorised\s+{FLOAT} mm, dL/dtheta\s+{FLOAT} mm, nominal\s+{FLOAT} mm", text)
    assert len(rows) == 3
    for kfa, vec, dl, nominal in rows:
        assert float(vec) == pytest.approx(float(dl), abs=0.005)  # virtual work on the perturbed path
        assert float(nominal) == pytest.approx(brute_route(ref, float(kfa))[1] * 1e3, abs=0.01)


def check_size_chart(text: str):
    """Notebook 10 against a recount: every printed served bit by the dense check of ``exodesign check`` on
    each survey row (read here), the coverage for K = 1..6 by brute force over the candidate sets, the
    folds recounted, the rule applied by hand from its printed bands, and the chart API's answers."""
    import csv
    import itertools

    from exodesign.design import Design
    from exodesign.elastic import ElasticElement
    from exodesign.population.anthropometry import person_from_measures
    from exodesign.sizing.evaluate import evaluate_design

    pool = json.loads((NB_DIR / "data" / "size_candidates.json").read_text())
    designs = [Design.from_json_dict(r["design"]) for r in pool["rows"] if r["status"] == "ok"]
    o = pool["sizing"]
    target = number(text, rf"assistance >= {FLOAT} %") / 100.0

    def evaluate(d, person, shapely=False):  # exodesign check: the design's own belt, every 1 deg
        return evaluate_design(d.profile, d.attachment, person.subject(), tissue=person.tissue(),
                               payload_kg=o["payload_kg"], elastic=ElasticElement.from_dict(d.elastic) if d.elastic
                               else None, use_shapely=shapely)

    # the shipped candidates: each design re-evaluated on its prototype person (rebuilt from the row's
    # measures), the clearance by shapely (a second engine); sized inside the limits by the slack (the
    # clearance and the protrusion to 0.5 mm, the dense check's tolerance: the NLP's grid is 5 deg, the check's 1 deg)
    cand = re.findall(rf"^candidate (\d+): (\S+) \([MF], stature \d+ mm, lower thigh \d+ mm\): peak force (\d+) N, "
                      rf"deliverable assistance {FLOAT} %$", text, flags=re.M)
    ok_rows = [r for r in pool["rows"] if r["status"] == "ok"]
    assert [int(c[0]) for c in cand] == list(range(len(ok_rows))) and len(ok_rows) >= 2
    slack = pool["prototype_slack_m"]
    for (j, sid, peak, pct), r in zip(cand, ok_rows):
        assert sid == r["subject_id"]
        person = person_from_measures({k: r[k] for k in ("sex", "stature_mm", "mass_kg", "knee_height_mid_patella_mm",
                                                         "thigh_circumference_mm", "lower_thigh_circumference_mm",
                                                         "calf_circumference_mm")})
        ev = evaluate(designs[int(j)], person, shapely=True)
        assert int(peak) == round(ev.peak_force_N) and float(pct) == pytest.approx(100 * ev.max_assist_fraction, abs=0.051)
        assert ev.shapely_clearance_m >= o["margin_m"] + slack - 0.5e-3
        assert ev.max_protrusion_m <= o["protrusion_max_m"] - slack + 0.5e-3
    survey = list(csv.DictReader(ln for ln in (ROOT / "exodesign" / "data" / "ansur2_subjects.csv").read_text()
                                 .splitlines() if not ln.startswith("#")))
    printed = re.findall(r"^subject\s+(\d+) ([MF]): stature (\d+) mm, lower thigh (\d+) mm: served by ([01 ]+)$", text,
                         flags=re.M)
    n = int(number(text, r"sample: (\d+) of the"))
    assert len(printed) == n >= 10  # the notebook's N
    served, h, g, fails = [], [], [], []
    for i, sex, _, _, bits in printed:
        row = survey[int(i)]
        m = {k: (v if k in ("sex", "subject_id") else float(v)) for k, v in row.items() if v != ""}
        person = person_from_measures(m)
        ok = []
        for d in designs:  # exodesign check, plus the assistance target
            ev = evaluate(d, person)
            # exodesign check passes clearance and protrusion within 0.5 mm (its dense-check tolerance)
            bad = (ev.min_clearance_m < o["margin_m"] - 0.5e-3, ev.max_protrusion_m > o["protrusion_max_m"] + 0.5e-3,
                   ev.max_assist_fraction < target)
            fails.append(bad)
            ok.append(not any(bad))
        assert [int(b) for b in bits.split()] == [int(v) for v in ok], f"subject {i}"
        assert row["sex"] == sex
        served.append(ok)
        h.append(float(row["stature_mm"]))
        g.append(float(row["lower_thigh_circumference_mm"]))
    served = np.array(served, bool)
    m_cand = served.shape[1]
    f = np.array(fails, bool).sum(axis=0)
    assert re.search(rf"of the {served.size} pairs {int(served.sum())} serve; failed checks: \{{'clearance': {f[0]}, "
                     rf"'protrusion': {f[1]}, 'assistance': {f[2]}\}}", text), "failed checks"

    def best(rows, k):  # brute force: the first set (in combination order) that serves the most
        return max(itertools.combinations(range(m_cand), min(k, m_cand)),
                   key=lambda c: int(np.any(served[np.ix_(rows, c)], axis=1).sum()))

    cov = re.findall(r"^K = (\d): best (\d+)/\d+ in sample, (\d+)/\d+ cross-validated; rule (\d+)/\d+ in sample, "
                     r"(\d+)/\d+ cross-validated$", text, flags=re.M)
    assert [int(c[0]) for c in cov] == [1, 2, 3, 4, 5, 6]
    folds = 3
    perm = np.random.default_rng(0).permutation(n)  # the documented folds: a seeded permutation, every 3rd
    for k, b_in, b_cv, r_in, r_cv in (map(int, c) for c in cov):
        S = best(np.arange(n), k)
        assert b_in == int(np.any(served[:, S], axis=1).sum())
        held = 0
        for f in range(folds):
            test = perm[f::folds]
            S_f = best(np.setdiff1d(perm, test), k)
            held += int(np.any(served[np.ix_(test, S_f)], axis=1).sum())
        assert b_cv == held
        assert r_in <= b_in and r_cv <= b_cv  # the rule gives one of the chosen sizes
    # the chart: the printed rule applied by hand (bands closed below, the outer bands unbounded)
    names = dict(re.findall(r"^(size-\d) = (prototype-\S+), served", text, flags=re.M))
    ids = [r["subject_id"] for r in pool["rows"] if r["status"] == "ok"]
    ge = [float(v) for v in re.search(r"girth edges \[mm\]: ([\d. ]+)$", text, flags=re.M).group(1).split()]
    se = [float(v) for v in re.search(r"stature edges \[mm\]: ([\d. ]+)$", text, flags=re.M).group(1).split()]
    table = [ln.split() for ln in re.findall(r"^  stature band \d: (.+)$", text, flags=re.M)]
    assert len(table) == len(se) - 1 and all(len(t) == len(ge) - 1 for t in table)
    n_used, n_sizes, used = re.search(r"^the rule gives (\d+) of the (\d+) sizes: (.+)$", text, flags=re.M).groups()
    assert used.split() == sorted({v for t in table for v in t}) and int(n_used) == len(used.split())
    assert int(n_sizes) == len(names) and set(used.split()) <= set(names)

    def band(v, edges):
        return sum(v >= e - 1e-6 for e in edges[1:-1])  # edges printed to 1 nm

    def assign(stature, girth):
        return table[band(stature, se)][band(girth, ge)]

    chosen = [ids.index(names[nm]) for nm in sorted(names)]
    for nm, cnt in re.findall(r"^(size-\d) = prototype-\S+, served in sample (\d+)/", text, flags=re.M):
        assert int(cnt) == int(served[:, ids.index(names[nm])].sum()), nm
    rule_hits = sum(served[i, ids.index(names[assign(h[i], g[i])])] for i in range(n))
    best_hits = int(np.any(served[:, chosen], axis=1).sum())
    k_chart, b_chart, r_chart = (int(v) for v in re.search(
        r"chart of at most 3 sizes: (\d) sizes, best (\d+)/\d+ in sample, rule (\d+)/\d+ in sample", text).groups())
    assert k_chart == len(chosen) and b_chart == best_hits and r_chart == rule_hits
    assert best_hits == max(int(np.any(served[:, list(c)], axis=1).sum())
                            for c in itertools.combinations(range(m_cand), 3))  # at most 3 sizes: the best
    # the API: assign is the printed rule, serves is the dense check of the assigned size
    people = re.findall(rf"^person ([MF]) (\d+) mm, (\d+) mm, {FLOAT} kg: (size-\d) \((size-\d)\), serves (True|False): "
                        rf"clearance {FLOAT} mm, protrusion {FLOAT} mm, assistance {FLOAT} %$", text, flags=re.M)
    assert len(people) == 3
    for sex, stature, girth, mass, name, dname, serves, clear, prot, pct in people:
        assert name == dname == assign(float(stature), float(girth))
        person = person_from_measures({"sex": sex, "stature_mm": float(stature), "mass_kg": float(mass),
                                       "lower_thigh_circumference_mm": float(girth)})
        ev = evaluate(designs[ids.index(names[name])], person)  # with the design's belt, as exodesign check
        assert (serves == "True") == (ev.min_clearance_m >= o["margin_m"] and ev.max_protrusion_m <= o[
            "protrusion_max_m"] and ev.max_assist_fraction >= target)
        assert float(clear) == pytest.approx(ev.min_clearance_m * 1e3, abs=0.006)
        assert float(prot) == pytest.approx(ev.max_protrusion_m * 1e3, abs=0.006)
        assert float(pct) == pytest.approx(100 * ev.max_assist_fraction, abs=0.006)


CHECKS = {
    "01_geometry": (check_geometry, 6),
    "02_human_model": (check_human, 3),
    "03_sizing": (check_sizing, 7),
    "04_fabrication": (check_fabrication, 1),
    "05_control": (check_control, 1),
    "08_opensim": (check_opensim, 1),
    "09_population": (check_population, 1),
    "10_size_chart": (check_size_chart, 1),
}


#: notebook 05 is also read by tests/test_control_notebook.py: one worker runs it once (pytest-xdist)
_PARAMS = [pytest.param(p, marks=pytest.mark.xdist_group("nb05")) if p.stem == "05_control" else p for p in NOTEBOOKS]


@pytest.mark.parametrize("path", _PARAMS, ids=lambda p: p.name)
def test_notebook_runs_and_shows_the_numbers(path):
    assert path.stem in CHECKS, f"{path.name} has no number checks: add one to CHECKS in tests/test_notebooks.py"
    text, images, changed = run_notebook(path)
    check, n_images = CHECKS[path.stem]
    check(text)
    assert images >= n_images, f"{path.name}: {images} figures, expected at least {n_images}"
    assert changed == [], f"{path.name} wrote inside the repository: {changed[:5]}"


def test_notebooks_are_plain_text_without_outputs():
    assert NOTEBOOKS, "no notebooks found"
    assert not (NB_DIR / "_build.py").exists()
    for p in sorted(NB_DIR.glob("[0-9][0-9]_*.py")):
        nb = jupytext.read(p)
        assert nb.metadata["jupytext"]["text_representation"]["format_name"] == "percent", p.name
        assert sum(c.cell_type == "code" for c in nb.cells) >= 2 and any(c.cell_type == "markdown" for c in nb.cells)
    committed = committed_ipynbs(ROOT)
    if committed is None:
        pytest.skip("not a git checkout: which .ipynb files are committed is unknown")
    for p in committed:
        nb = nbformat.read(p, as_version=4)
        assert all(c.get("outputs", []) == [] for c in nb.cells if c.cell_type == "code"), f"{p.name} has outputs"


def test_only_committed_ipynbs_are_checked(tmp_path):
    """A gitignored local pair (with outputs) is the user's; a committed .ipynb is checked."""
    if committed_ipynbs(ROOT) is None:
        pytest.skip("not a git checkout")
    run = lambda *a: subprocess.run(["git", "-C", str(tmp_path), *a], check=True, capture_output=True)  # noqa: E731
    run("init", "-q")
    (tmp_path / "notebooks").mkdir()
    (tmp_path / ".gitignore").write_text("notebooks/local_*.ipynb\n")
    for name in ("kept.ipynb", "local_pair.ipynb"):
        (tmp_path / "notebooks" / name).write_text("{}")
    run("add", ".gitignore", "notebooks/kept.ipynb")
    assert committed_ipynbs(tmp_path) == [tmp_path / "notebooks" / "kept.ipynb"]
    assert committed_ipynbs(tmp_path / "notebooks" / "kept.ipynb") is None  # not a directory: not a checkout
