"""Execute the notebooks in notebooks/ top to bottom and check the numbers they print.

Each notebook runs in a fresh ``python3`` kernel (ipykernel of this interpreter: jupyter_client
replaces a kernelspec's bare ``python`` by ``sys.executable``) with the working directory
``notebooks/``. The checks parse the printed figures and compare them with the paper, the
issue's acceptance limits or an independent library call, so a notebook that runs but shows a
wrong number fails. The committed .ipynb files must carry no outputs and must equal what
``notebooks/_build.py`` generates.
"""

from __future__ import annotations

import importlib.util
import math
import os
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = ["01_geometry.ipynb", "02_human_model.ipynb", "03_sizing.ipynb", "04_fabrication.ipynb"]
_IGNORED = {".git", "__pycache__", ".pytest_cache", ".hypothesis", ".ipynb_checkpoints"}


def _load_builder():
    spec = importlib.util.spec_from_file_location("_nb_build", NB_DIR / "_build.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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


def run_notebook(name: str):
    """Execute a notebook once per session; returns (stdout text, number of images, files changed)."""
    if name not in _RUNS:
        nb = nbformat.read(NB_DIR / name, as_version=4)
        before = _repo_files()
        client = NotebookClient(nb, timeout=300, kernel_name="python3", allow_errors=False,
                                resources={"metadata": {"path": str(NB_DIR)}})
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
        _RUNS[name] = ("".join(text), images, changed)
    return _RUNS[name]


def number(text: str, pattern: str) -> float:
    """The first float captured by ``pattern`` in ``text`` (fails the test if absent)."""
    m = re.search(pattern, text)
    assert m is not None, f"pattern {pattern!r} not found in the notebook output"
    return float(m.group(1))


FLOAT = r"([-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"


# ---------------------------------------------------------------------------- per-notebook checks
def check_geometry(text: str):
    assert number(text, rf"RMS error vs eq\. 6: {FLOAT} mm") <= 1.0
    assert number(text, rf"C0 step at B: {FLOAT} mm") == pytest.approx(0.52, abs=0.005)
    for name, x, y in (("A", 0.0, 15.0), ("B", -34.0, 128.0), ("C", -171.0, 139.0)):
        assert number(text, rf"{name} = \(\s*{FLOAT},") == pytest.approx(x, abs=1.0)
        assert number(text, rf"{name} = \(\s*[-+]?[\d.]+,\s*{FLOAT}\) mm") == pytest.approx(y, abs=1.0)
    assert number(text, rf"max \|dL/dtheta - l_a\| over 300 angles: {FLOAT} m") < 1e-6
    covered = re.search(r"states covered: (.*)", text).group(1)
    assert {s.strip() for s in covered.split(",")} == {"A", "ellipse", "B", "circle", "C"}
    assert number(text, rf"between 0\.01 deg steps: {FLOAT} mm") < 0.1
    # the fast path and the array path print the same moment arm; eq. 6 at 63 deg is ~77 mm
    fast = number(text, rf"Route\.moment_arm\(63 deg\) = {FLOAT} mm")
    assert fast == pytest.approx(number(text, rf"array path: {FLOAT} mm"), abs=1e-4)
    from exodesign.calibration import paper_eq6

    assert fast == pytest.approx(paper_eq6(63.0) * 1e3, abs=2.0)


def check_human(text: str):
    from exodesign import human as h
    from exodesign.design import load_design

    big_force = number(text, rf"1\.89 m subject: max required force {FLOAT} N")
    d = load_design(ROOT / "designs" / "exo-muscle-paper.json")
    scan = h.scan_workspace(h.Subject(1.89, 100.0, "M"), d.moment_arm_m, kfa=np.radians(d.theta_deg))
    assert big_force == pytest.approx(scan.max_force_N, abs=1.0)
    assert big_force > 323.9  # the paper's number; the notebook explains the difference
    ref_force = number(text, rf"de Leva ref\. 1\.741 m\s+{FLOAT}")
    assert 323.9 < ref_force < big_force
    # at the paper's own worst pose the model's per-leg torque, by hand from the library
    tau_p = number(text, rf"1\.89 m, 100 kg\s+[\d.]+.*\n\s+at the paper's pose: {FLOAT} N m per leg")
    assert tau_p == pytest.approx(float(h.knee_torque(h.Subject(1.89, 100.0, "M"), *np.radians([-30, 50, 14]))),
                                  abs=0.05)
    assert number(text, rf"\|estimate - static model\| = {FLOAT} N m") < 1e-9
    assert number(text, rf"eq\. 14 puts {FLOAT} % of the weight") == pytest.approx(75.0, abs=0.5)
    if importlib.util.find_spec("pinocchio") is not None:
        assert number(text, rf"max \|g_knee/2 - tau\| = {FLOAT} N m") < 1e-9
        g0 = number(text, rf"Pinocchio knee gravity {FLOAT} N m")
        assert g0 / 2 == pytest.approx(tau_p, abs=0.05)
    else:
        assert "pinocchio is not installed" in text


def check_sizing(text: str):
    tab = number(text, rf"Table I min clearance: {FLOAT} mm")
    assert tab < 10.0  # infeasible against the 10 mm margin
    assert tab < 0.0  # the tendon cuts into the upper thigh
    assert re.search(r"Table I min clearance: .*\(tendon:upper_thigh\)", text)
    assert number(text, rf"optimized min clearance: {FLOAT} mm") >= 10.0
    assert number(text, rf"optimized min clearance: [\d.]+ mm \(shapely {FLOAT} mm\)") >= 10.0
    assert number(text, rf"max protrusion from skin \[mm\]\s+{FLOAT}") <= 50.0 + 0.5
    opt_peak = number(text, rf"peak required force at 100 % \[N\]\s+{FLOAT}")
    base_peak = number(text, rf"peak required force at 100 % \[N\]\s+[\d.]+\s+{FLOAT}")
    base_clear = number(text, rf"min clearance to tissue \[mm\]\s+[\d.]+\s+{FLOAT}")
    assert base_clear < 10.0 or opt_peak < base_peak  # feasible where the baseline is not, or less force
    assist = number(text, rf"deliverable assistance \[%\]\s+{FLOAT}")
    cap = number(text, rf"drive capacity {FLOAT} N")
    assert cap == pytest.approx(332.6, abs=0.5)
    # min over KFA of F_cap L_a / tau is F_cap / max(tau / L_a): the capacity over the peak force
    assert assist == pytest.approx(100 * cap / opt_peak, rel=2e-3)
    # Pareto: every limit feasible, the peak force falls as the protrusion limit grows
    rows = re.findall(r"^\s+(\d+)\s+(\d+)\s+([\d.]+)\s+(True|False)$", text, flags=re.M)
    assert len(rows) == 4
    lim = [float(r[0]) for r in rows]
    peak = [float(r[1]) for r in rows]
    assert lim == [30.0, 40.0, 50.0, 60.0]
    assert all(r[3] == "True" for r in rows) and all(float(r[2]) >= 10.0 for r in rows)
    assert all(b < a for a, b in zip(peak, peak[1:]))
    assert number(text, rf"eq\. 6 fit error: RMS {FLOAT} mm") <= 0.5
    assert number(text, rf"eq\. 6 fit error: RMS [\d.]+ mm, max {FLOAT} mm") <= 1.5
    t38 = number(text, rf"max assist torque at 145 deg, eq\. 6 moment arm: {FLOAT} N m")
    assert t38 == pytest.approx(38.0, rel=0.05)
    travel = number(text, rf"reference \(Table I\)\s*: path change [\d.]+ mm \+ belt [\d.]+ mm = {FLOAT} mm")
    rot = number(text, rf"reference \(Table I\)\s*:.*pulley {FLOAT} deg")
    assert rot == pytest.approx(math.degrees(travel / 22.5), abs=1.0)


def check_fabrication(text: str):
    assert number(text, rf"max deviation of eq\. 1 from the section boundary: {FLOAT} mm") <= 0.2
    assert "all meshes watertight: True" in text
    assert number(text, rf"tendon side\): {FLOAT}") == 0
    angles = [float(v) for v in re.search(r"locking angles \[deg\]: (.*)", text).group(1).split(",")]
    assert len(angles) == 4 and all(a > 0 for a in angles)
    assert number(text, rf"sum of locking angles: {FLOAT} deg") == pytest.approx(sum(angles), abs=0.01)
    # the assembly spans the profile: 171 mm along x plus the groove walls
    assert number(text, rf"chain_assembly_locked\s+bbox\s+{FLOAT} x") == pytest.approx(178.6, abs=5.0)


def check_control(text: str):
    pi = number(text, rf"RMS force error, feedforward \+ PI: {FLOAT} N")
    ff = number(text, rf"feedforward only: {FLOAT} N")
    assert pi < 3.0 and ff > 10 * pi  # the PI loop removes the path-change offset
    assert number(text, rf"with the path feedforward: {FLOAT} N") < pi
    rows = re.findall(r"^\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)$", text, flags=re.M)
    assert len(rows) == 6
    errs = {(float(a), float(b)): float(c) for a, b, c in rows}
    assert errs[(0.0, 0.0)] == pytest.approx(ff, abs=0.01)  # no gains: the feedforward alone
    assert errs[(1.0, 100.0)] == pytest.approx(pi, abs=0.01)
    assert number(text, rf"max \|F_ref\(table\) - F_ref\(exact\)\| = {FLOAT} N") < 0.1
    assert number(text, rf"max \|F_ref\(eq\. 6 fit\) - F_ref\(exact\)\| = {FLOAT} N") < 5.0


CHECKS = {
    "01_geometry.ipynb": (check_geometry, 5),
    "02_human_model.ipynb": (check_human, 3),
    "03_sizing.ipynb": (check_sizing, 7),
    "04_fabrication.ipynb": (check_fabrication, 2),
}


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_and_shows_the_numbers(name):
    text, images, changed = run_notebook(name)
    check, n_images = CHECKS[name]
    check(text)
    assert images >= n_images, f"{name}: {images} figures, expected at least {n_images}"
    assert changed == [], f"{name} wrote inside the repository: {changed[:5]}"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_committed_notebook_has_no_outputs_and_matches_generator(name):
    nb = nbformat.read(NB_DIR / name, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None
    builder = _load_builder()
    built = builder.build(name, builder.NOTEBOOKS[name])
    assert nbformat.writes(built).strip() == (NB_DIR / name).read_text().strip(), "regenerate: python notebooks/_build.py"
