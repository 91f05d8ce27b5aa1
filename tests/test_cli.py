"""CLI: output, exit codes, one-line errors, no overwrite."""

import subprocess
import sys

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


def test_table_of_bad_file_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    r = run("table", str(bad))
    assert r.returncode == 2 and "not valid JSON" in r.stderr and "Traceback" not in r.stderr
