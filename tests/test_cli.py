"""CLI: output, exit codes, one-line errors, no overwrite."""

import subprocess
import sys

import numpy as np
import pytest

from exodesign.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "exodesign.cli", *args], capture_output=True, text=True)


def test_table_prints_reference(capsys):
    assert main(["table", "--step", "45"]) == 0
    out = capsys.readouterr().out
    assert "0.1070" in out and "C0 gap at B: +0.520 mm" in out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit() and len(line.split()) == 2]
    assert [r[0] for r in rows] == ["0", "45", "90", "135"]
    assert 60.0 < float(rows[0][1]) < 90.0


def test_unknown_option_is_one_line_exit_2():
    r = run("table", "--step", "five")
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "invalid int value" in r.stderr and "Traceback" not in r.stderr


def test_reference_refuses_overwrite(tmp_path):
    out = tmp_path / "ref.json"
    out.write_text("user data")
    r = run("reference", "--out", str(out))
    assert r.returncode == 2 and "exists" in r.stderr and r.stderr.count("\n") == 1
    assert out.read_text() == "user data"


@pytest.mark.parametrize("args, match", [
    (["--step", "0"], r"--step = 0 deg is outside the valid range \[1, 145\] deg"),
    (["DIR"], "cannot be read"),
])
def test_table_bad_input_exit_2(tmp_path, args, match):
    import re

    r = run("table", *[str(tmp_path) if a == "DIR" else a for a in args])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and re.search(match, r.stderr)
    assert "Traceback" not in r.stderr


def test_table_of_bad_file_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    r = run("table", str(bad))
    assert r.returncode == 2 and "not valid JSON" in r.stderr and "Traceback" not in r.stderr


# ------------------------------------------------------------------ exodesign fit
@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit")
    r = run("fit", "--height", "1.89", "--mass", "100", "--starts", "2", "--out", str(d / "designs"),
            "--cad", str(d / "cad"))
    return d, r


def test_fit_writes_design_report_and_meshes(fitted):
    from exodesign.design import load_design

    d, r = fitted
    assert r.returncode == 0, r.stderr
    design = load_design(d / "designs" / "exo-189cm-M.json")
    assert design.subject == {"height_m": 1.89, "mass_kg": 100.0, "sex": "M"}
    m = design.metrics
    for key in ("max_required_force_N", "worst_pose_deg", "max_assist_fraction", "min_clearance_m",
                "max_assist_torque_Nm"):
        assert key in m
    assert m["min_clearance_m"] >= 0.0095
    assert 0.0 < m["max_assist_fraction"] < 1.0
    assert design.moment_arm_poly_deg.shape == (6,)
    assert design.optimizer["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    # the eq. 6 fit of the optimized table meets the accuracy
    err = np.polyval(design.moment_arm_poly_deg, design.theta_deg) - design.moment_arm_m
    assert np.sqrt(np.mean(err**2)) <= 0.5e-3 and np.max(np.abs(err)) <= 1.5e-3
    png = (d / "designs" / "exo-189cm-M_report.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    from exodesign.fabrication import kit_file_names

    assert sorted(p.name for p in (d / "cad" / "exo-189cm-M").iterdir()) == sorted(kit_file_names(5))
    assert "Table I" in r.stdout and "323.9 N" in r.stdout
    assert "start 2/2" in r.stderr  # progress on the long run


def test_fit_never_overwrites_without_force(fitted):
    d, _ = fitted
    path = d / "designs" / "exo-189cm-M.json"
    before = path.read_bytes()
    r = run("fit", "--height", "1.89", "--mass", "100", "--starts", "1", "--out", str(d / "designs"),
            "--cad", str(d / "cad"))
    assert r.returncode == 2 and "exists; pass --force" in r.stderr and r.stderr.count("\n") == 1
    assert path.read_bytes() == before


@pytest.mark.parametrize("args, match", [
    (["--height", "abc"], "invalid float value: 'abc'"),
    (["--height", "nan"], "--height must be finite"),
    (["--height", "2.5"], r"--height = 2.5 m is outside the valid range [1.4, 2] m"),
    (["--height", "1.8", "--mass", "20"], r"--mass = 20 kg is outside the valid range [30, 250] kg"),
    (["--height", "1.8", "--mass", "inf"], "--mass must be finite"),
])
def test_fit_bad_input_exit_2_nothing_written(tmp_path, args, match):
    r = run("fit", *args, "--out", str(tmp_path / "o"), "--cad", str(tmp_path / "c"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and match in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists() and not (tmp_path / "c").exists()


def test_fit_infeasible_exit_1_names_constraint(tmp_path):
    r = run("fit", "--height", "1.75", "--starts", "1", "--require-assist", "100", "--no-cad",
            "--out", str(tmp_path / "o"))
    assert r.returncode == 1
    assert "infeasible" in r.stderr and "required assistance 100 %" in r.stderr
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ exodesign check
def test_check_reference_design_fails_for_tall_subject():
    from conftest import ROOT

    r = run("check", str(ROOT / "designs" / "exo-muscle-paper.json"), "--height", "1.89", "--mass", "100")
    assert r.returncode == 1
    assert "fails the clearance and protrusion check" in r.stderr and r.stderr.count("\n") == 1
    lines = {ln.split()[0] + " " + ln.split()[1]: ln for ln in r.stdout.splitlines()[1:] if ln.strip()}
    clearance_mm = float(lines["min clearance"].split()[2])
    assert -6.0 < clearance_mm < -2.0  # the tendon cuts the upper thigh near D


def test_check_fitted_design_passes(fitted):
    d, _ = fitted
    r = run("check", str(d / "designs" / "exo-189cm-M.json"), "--height", "1.89", "--mass", "100")
    assert r.returncode == 0 and "passes" in r.stdout
