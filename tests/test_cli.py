"""CLI: output, exit codes, one-line errors, no overwrite."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import exodesign as ex
from exodesign.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "exodesign.cli", *args], capture_output=True, text=True)


def test_table_prints_reference(capsys, reference_design):
    """The printed numbers, parsed back: Table I as published, eq. 1's C0 gap at B, the stored table."""
    assert main(["table", "--step", "45"]) == 0
    out = capsys.readouterr().out.splitlines()
    consts = [float(v) for v in out[out.index(next(ln for ln in out if ln.split()[:2] == ["xc", "yc"])) + 1].split()[:7]]
    assert consts == [0.107, -0.076, 0.09, 0.125, -0.015, 0.125, 0.165]  # Table I of the paper [m]
    # eq. 1 at x_b = -0.034 m on both branches, evaluated here (f = sqrt(R^2 - (x + xc)^2) - yc and
    # f = b sqrt(1 - ((x + xe) / a)^2) - ye): circle minus ellipse
    xb = -0.034
    circle = math.sqrt(0.09**2 - (xb + 0.107) ** 2) + 0.076
    ellipse = 0.165 * math.sqrt(1 - ((xb + 0.125) / 0.125) ** 2) + 0.015
    gap_mm = float(next(ln for ln in out if ln.startswith("C0 gap at B")).split()[4])
    assert gap_mm == pytest.approx((circle - ellipse) * 1e3, abs=5e-4)
    rows = [ln.split() for ln in out if ln.strip()[:1].isdigit() and len(ln.split()) == 2]
    assert [float(r[0]) for r in rows] == [0.0, 45.0, 90.0, 135.0]
    for kfa, la_mm in rows:
        la = ex.moment_arm(reference_design.profile, reference_design.attachment, math.radians(float(kfa)))
        assert float(la_mm) == pytest.approx(la * 1e3, abs=0.005)  # printed to 0.01 mm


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


def test_table_without_the_repository_uses_the_packaged_reference(monkeypatch, capsys, reference_design_path, tmp_path):
    """An install away from the repository (a wheel) has no designs/ folder: `exodesign table` reads the
    package's copy, which is the repository's file byte for byte."""
    import exodesign.cli.reference as ref
    from importlib import resources

    packaged = resources.files("exodesign") / "data" / ref.PACKAGED_REFERENCE
    assert packaged.read_bytes() == reference_design_path.read_bytes()
    monkeypatch.setattr(ref, "REFERENCE_DESIGN", tmp_path / "no-repo" / "exo-muscle-paper.json")
    assert main(["table", "--step", "145"]) == 0
    assert "design: " in capsys.readouterr().out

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

    # fit writes the quick kit (no sweep, no figures: its time budget); the report says so
    assert sorted(p.name for p in (d / "cad" / "exo-189cm-M").iterdir()) == sorted(kit_file_names(5, figures=()))
    assert "assembly sweep: NOT run" in (d / "cad" / "exo-189cm-M" / "report.txt").read_text()
    # what it prints is what it wrote: the attachment and the maximum required force, parsed back
    c = dict(re.findall(r"(c[1-4])=([0-9.]+)", r.stdout))
    for k, v in c.items():
        assert float(v) == pytest.approx(getattr(design.attachment, k), abs=5e-5)
    fmax = float(re.search(r"max required force at 100 % assistance: ([0-9.]+) N", r.stdout).group(1))
    assert fmax == pytest.approx(m["max_required_force_N"], abs=0.5)
    # the stored table is the exact routing of the stored constants
    la = ex.moment_arm(design.profile, design.attachment, np.radians(design.theta_deg))
    np.testing.assert_allclose(design.moment_arm_m, la, rtol=0, atol=1e-12)
    # progress on the long run: every solve is a line (the warm start may be accepted alone, "start 1/2")
    assert re.search(r"start 1/2: \w+, peak force [0-9.]+ N", r.stderr)


def test_fit_never_overwrites_without_force(fitted):
    d, _ = fitted
    path = d / "designs" / "exo-189cm-M.json"
    before = path.read_bytes()
    r = run("fit", "--height", "1.89", "--mass", "100", "--starts", "1", "--out", str(d / "designs"),
            "--cad", str(d / "cad"))
    assert r.returncode == 2 and f"{path} exists; pass --force" in r.stderr and r.stderr.count("\n") == 1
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


# ------------------------------------------------------------------ all or nothing, exit codes
def snapshot(root: Path) -> dict:
    """Every file under ``root`` with its bytes, and every folder (a byte-for-byte picture)."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


@pytest.fixture
def workspace(tmp_path):
    """A user's folders: an earlier run's outputs and the user's own files beside them."""
    (tmp_path / "designs").mkdir()
    (tmp_path / "designs" / "exo-175cm-M.json").write_text("an earlier design")
    (tmp_path / "designs" / "notes.txt").write_text("mine")
    cad = tmp_path / "cad_out" / "exo-175cm-M"
    cad.mkdir(parents=True)
    (cad / "element_1.stl").write_bytes(b"old element")
    (cad / "element_notes.stl").write_bytes(b"user's file")
    (tmp_path / "a_file").write_text("not a folder")
    return tmp_path


FIT = ["fit", "--height", "1.75", "--mass", "75", "--starts", "1"]

# (extra arguments, the one line on stderr): every output location, every bad value, exit 2 before any work
BAD_FIT = [
    (["--force", "--name", "../escaped"], r"--name = '\.\./escaped' is not a valid design name"),
    (["--force", "--name", "a/b"], r"--name = 'a/b' is not a valid design name"),
    (["--force", "--name", ""], r"--name = '' is not a valid design name"),
    (["--out", "{ws}/a_file"], r"{ws}/a_file is a file, but {ws}/a_file/exo-175cm-M.json needs a folder there"),
    (["--force", "--cad", "{ws}/a_file"], r"{ws}/a_file is a file, but {ws}/a_file/exo-175cm-M needs a folder there"),
    (["--force", "--out", "/proc/exodesign-out"], r"/proc is not writable \(needed for /proc/exodesign-out/exo-175cm-M.json\)"),
    (["--name", "exo-175cm-M"], r"{ws}/designs/exo-175cm-M.json exists; pass --force to overwrite it"),
    (["--name", "x"], r"{ws}/cad_out/x holds files of an earlier run \(element_1.stl\); pass --force"),
    (["--starts", "2.9"], r"argument --starts: invalid int value: '2.9'"),
    (["--starts", "0"], r"--starts = 0 is outside the valid range \[1, 64\]"),
    (["--height", "1.3"], r"--height = 1.3 m is outside the valid range \[1.4, 2\] m"),
    (["--margin", "-0.01"], r"--margin = -0.01 m is outside the valid range"),
    (["--assist", "nan"], r"--assist must be finite, got nan"),
    (["--sex", "X"], r"argument --sex: invalid choice: 'X'"),
]


@pytest.mark.parametrize("extra, match", BAD_FIT, ids=[" ".join(e)[:30] for e, _ in BAD_FIT])
def test_fit_bad_input_exit_2_one_line_nothing_touched(workspace, extra, match):
    ws = str(workspace)
    if extra[:2] == ["--name", "x"]:
        (workspace / "cad_out" / "x").mkdir()
        (workspace / "cad_out" / "x" / "element_1.stl").write_bytes(b"old")
    before = snapshot(workspace)
    args = [a.replace("{ws}", ws) for a in extra]
    if "--out" not in args:
        args += ["--out", f"{ws}/designs"]
    if "--cad" not in args:
        args += ["--cad", f"{ws}/cad_out"]
    # the preflight comes before any work: CasADi is not even imported
    code = ("import sys; from exodesign.cli import main; rc = main(sys.argv[1:]); "
            "print('casadi' in sys.modules); sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code, *FIT, *args], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert re.search(match.replace("{ws}", re.escape(ws)), r.stderr), r.stderr
    assert r.stdout.strip().splitlines()[-1:] in (["False"], [])  # argparse errors exit before main returns
    assert snapshot(workspace) == before


def test_fit_mesh_stage_failure_leaves_everything_as_it_was(workspace, monkeypatch, capsys):
    """The mesh stage fails after the optimizer, the JSON and the report: nothing new, nothing changed."""
    import exodesign.cli.export as export_cmd

    def broken(*a, **k):
        raise RuntimeError("the mesh kernel gave up")

    monkeypatch.setattr(export_cmd, "write_kit", broken)
    before = snapshot(workspace)
    rc = main([*FIT, "--force", "--out", str(workspace / "designs"), "--cad", str(workspace / "cad_out")])
    err = capsys.readouterr().err
    assert rc == 3
    assert "internal error: RuntimeError: the mesh kernel gave up (rerun with --debug" in err
    assert snapshot(workspace) == before  # the old design JSON too, though --force was given


def test_fit_to_new_folders_failure_leaves_no_folder(tmp_path, monkeypatch, capsys):
    import exodesign.cli.export as export_cmd

    monkeypatch.setattr(export_cmd, "write_kit", lambda *a, **k: 1 / 0)
    rc = main([*FIT, "--out", str(tmp_path / "new" / "designs"), "--cad", str(tmp_path / "new" / "cad")])
    assert rc == 3 and "ZeroDivisionError" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_debug_prints_the_traceback(tmp_path, monkeypatch, capsys):
    import exodesign.optimize

    def broken(*a, **k):
        raise ValueError("a dependency's ValueError is not bad input")

    monkeypatch.setattr(exodesign.optimize, "optimize_design", broken)
    rc = main([*FIT, "--no-cad", "--out", str(tmp_path), "--debug"])
    err = capsys.readouterr().err
    assert rc == 3 and "Traceback (most recent call last)" in err
    assert err.strip().splitlines()[-1] == "exodesign: internal error: ValueError: a dependency's ValueError is not bad input"
    rc = main(["--debug", *FIT, "--no-cad", "--out", str(tmp_path)])  # before the command name too
    assert rc == 3 and "Traceback" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_export_force_removes_only_its_own_files(reference_design_path, tmp_path, capsys):
    from exodesign.fabrication import kit_file_names

    out = tmp_path / "cad"
    assert main(["export", str(reference_design_path), "--out", str(out), "--elements", "6"]) == 0
    (out / "element_notes.stl").write_bytes(b"user's file")
    (out / "element_7.stl.bak").write_bytes(b"user's backup")
    assert main(["export", str(reference_design_path), "--out", str(out), "--elements", "5"]) == 2
    assert f"{out} holds files of an earlier run" in capsys.readouterr().err
    assert main(["export", str(reference_design_path), "--out", str(out), "--elements", "5", "--force"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(kit_file_names(5) + ["element_notes.stl", "element_7.stl.bak"])
    assert "element_6.stl" not in names and "pin_10.stl" not in names  # the 6-element kit's extra parts are gone
    assert (out / "element_notes.stl").read_bytes() == b"user's file"


@pytest.mark.parametrize("field, value, match", [
    ("name", "../escaped", r"name = '\.\./escaped' is not a valid design name"),
    ("chain", None, r"chain must be an object, got null"),
])
def test_export_refuses_a_bad_design_file(reference_design_path, tmp_path, field, value, match):
    d = json.loads(reference_design_path.read_text())
    d[field] = value
    p = tmp_path / "d.json"
    p.write_text(json.dumps(d))
    before = snapshot(tmp_path)
    r = run("export", str(p), "--out", str(tmp_path / "cad"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and re.search(match, r.stderr)
    assert snapshot(tmp_path) == before


def test_table_of_a_nan_design_exit_2(reference_design_path, tmp_path):
    d = json.loads(reference_design_path.read_text())
    d["moment_arm_table"]["moment_arm_m"][30] = float("nan")
    p = tmp_path / "d.json"
    p.write_text(json.dumps(d))
    r = run("table", str(p))
    assert r.returncode == 2 and "moment_arm_table.moment_arm_m[30] is not finite" in r.stderr
    assert r.stderr.count("\n") == 1


@pytest.mark.parametrize("target, match", [("DIR", r"is a folder, but a file is expected there"),
                                           ("/proc/x.json", r"/proc is not writable")])
def test_reference_checks_its_output_first(tmp_path, target, match):
    t = str(tmp_path) if target == "DIR" else target
    code = ("import sys; from exodesign.cli import main; rc = main(sys.argv[1:]); "
            "print('casadi' in sys.modules); sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code, "reference", "--out", t], capture_output=True, text=True)
    assert r.returncode == 2 and re.search(match, r.stderr) and r.stderr.count("\n") == 1
    assert r.stdout.strip() == "False"  # the calibration (CasADi) never started


def test_sigterm_mid_run_leaves_nothing(reference_design_path, tmp_path):
    """A kill (SIGTERM) during the mesh stage: exit 143, no file, no staging folder, no new folder."""
    import signal
    import time

    out = tmp_path / "cad"
    p = subprocess.Popen([sys.executable, "-m", "exodesign.cli", "export", str(reference_design_path), "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not out.exists() and time.monotonic() < deadline and p.poll() is None:  # the staging has begun
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert "terminated by signal 15; nothing was written" in err
    assert list(tmp_path.iterdir()) == []


def test_a_closed_pipe_is_not_an_internal_error():
    """``exodesign table | head -1``: the reader has left (here before the first write, so the EPIPE is
    certain); no traceback, no 'internal error', status 0."""
    import os

    r_fd, w_fd = os.pipe()
    os.close(r_fd)
    try:
        r = subprocess.run([sys.executable, "-m", "exodesign.cli", "table", "--step", "1"], stdout=w_fd,
                           stderr=subprocess.PIPE, text=True)
    finally:
        os.close(w_fd)
    assert r.returncode == 0 and r.stderr == "", r.stderr


def test_a_broken_pipe_of_ours_is_an_internal_error(tmp_path, monkeypatch, capsys):
    """Only a reader gone from stdout is the quiet ``| head`` case: a BrokenPipeError from one of the tool's
    own pipes (a helper process that died) while stdout is a file is exit 3 and one line."""
    from exodesign import cli

    def broken(args):
        raise BrokenPipeError(32, "Broken pipe")

    parser = cli.build_parser()
    args = parser.parse_args(["table"])
    monkeypatch.setattr(cli, "build_parser", lambda: type("P", (), {"parse_args": lambda self, a: args})())
    monkeypatch.setattr(args, "func", broken)
    out = tmp_path / "out.txt"
    with open(out, "w") as f:
        monkeypatch.setattr(sys, "stdout", f)
        rc = cli.main(["table"])
    err = capsys.readouterr().err
    assert rc == 3 and err.count("\n") == 1 and "internal error: BrokenPipeError" in err, err


def _raise_in_table(monkeypatch, exc):
    from exodesign import cli

    args = cli.build_parser().parse_args(["table"])

    def boom(a):
        raise exc

    monkeypatch.setattr(args, "func", boom)
    monkeypatch.setattr(cli, "build_parser", lambda: type("P", (), {"parse_args": lambda self, a: args})())
    return cli


def test_a_broken_pipe_with_the_readers_still_there_is_ours(monkeypatch):
    """stdout and stderr pipes whose readers are still open: a BrokenPipeError is one of the tool's own
    pipes (exit 3, one line on stderr), not the ``| head`` case; the poll on fd 1 and 2 tells them apart."""
    import os

    cli = _raise_in_table(monkeypatch, BrokenPipeError(32, "Broken pipe"))
    saved = os.dup(1), os.dup(2)
    (r1, w1), (r2, w2) = os.pipe(), os.pipe()
    try:
        os.dup2(w1, 1)
        os.dup2(w2, 2)
        monkeypatch.setattr(sys, "stderr", open(2, "w", closefd=False))
        rc = cli.main(["table"])
        sys.stderr.flush()
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (w1, w2, *saved):
            os.close(fd)
    err = os.read(r2, 10000).decode()
    os.close(r1)
    os.close(r2)
    assert rc == 3 and err.count("\n") == 1 and "internal error: BrokenPipeError" in err, (rc, err)


def test_a_reader_gone_from_stderr_is_the_quiet_case(monkeypatch):
    """Progress written to stderr piped into ``head``: the reader of fd 2 left; status 0, as for stdout."""
    import os

    cli = _raise_in_table(monkeypatch, BrokenPipeError(32, "Broken pipe"))
    saved = os.dup(2)
    r, w = os.pipe()
    os.close(r)
    try:
        os.dup2(w, 2)
        rc = cli.main(["table"])
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(w)
    assert rc == 0


def test_the_console_script_is_the_fast_exit():
    """The installed ``exodesign`` script runs ``exodesign.cli.__main__:run`` (the exit without the teardown),
    as ``python -m exodesign.cli`` does."""
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="console_scripts") if e.name == "exodesign"]
    assert ep.value == "exodesign.cli.__main__:run"
