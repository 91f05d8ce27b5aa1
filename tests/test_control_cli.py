"""``exodesign simulate`` and ``exodesign tables``: what they print and write, and their errors."""

import re
from pathlib import Path

import numpy as np
import pytest

from exodesign.cli import main

DESIGN = str(Path(__file__).resolve().parent.parent / "designs" / "exo-muscle-paper.json")


def test_simulate_prints_the_metrics_and_writes_figure_and_csv(tmp_path, capsys):
    png, csv = tmp_path / "run.png", tmp_path / "run.csv"
    assert main(["simulate", DESIGN, "--cycle", "squat", "--assist", "15", "--payload", "10", "--duration", "5",
                 "--out", str(png), "--csv", str(csv)]) == 0
    out = capsys.readouterr().out
    f = float(re.search(r"force RMS\s+([\d.]+) %", out).group(1))
    data = np.genfromtxt(csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    # the printed figure is the CSV's: recomputed from the written columns
    rms = np.sqrt(np.mean((data["force_N"] - data["force_ref_N"]) ** 2)) / data["force_ref_N"].max() * 100
    assert f == pytest.approx(rms, abs=0.006)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "no fault" in out


def test_simulate_with_a_fault(capsys):
    assert main(["simulate", DESIGN, "--duration", "5", "--fault", "load_cell_nan@1.5"]) == 0
    out = capsys.readouterr().out
    assert "FAULT load_cell_nan at 1.500 s" in out


@pytest.mark.parametrize("argv, match", [
    (["--assist", "150"], r"--assist = 150 % is outside the valid range \[0, 100\] %"),
    (["--fault", "boom@1"], r"fault kind = 'boom' is not one of"),
    (["--fault", "stale"], r"--fault = 'stale' must be KIND@SECONDS"),
    (["--payload", "-2"], r"--payload = -2 kg is outside"),
    (["--assist", "nan"], r"--assist = nan % is outside the valid range \[0, 100\] % \(not finite\)"),
    (["--duration", "inf"], r"--duration = inf s is outside the valid range \[4, 120\] s"),
    (["--fault", "stale@1e9"], r"--fault = 'stale@1e9': 1e\+09 s is outside the run \[0, 10\] s"),
    (["--duration", "5", "--fault", "stale@5.5"], r"--fault = 'stale@5.5': 5.5 s is outside the run \[0, 5\] s"),
])
def test_simulate_bad_input_exits_2(argv, match, capsys):
    assert main(["simulate", DESIGN, *argv]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err) and len(err.strip().splitlines()) == 1


def test_simulate_refuses_to_overwrite_before_any_work(tmp_path, capsys):
    png = tmp_path / "run.png"
    png.write_bytes(b"mine")
    assert main(["simulate", DESIGN, "--out", str(png)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err and png.read_bytes() == b"mine"


@pytest.mark.parametrize("fmt, names", [("c", {"exo_tables.h"}), ("json", {"exo_tables.json"}),
                                        ("csv", {"knee_tables.csv", "belt_y_to_f.csv", "belt_f_to_y.csv",
                                                 "limits.csv", "eq6_deg.csv"})])
def test_tables(tmp_path, capsys, fmt, names):
    assert main(["tables", DESIGN, "--format", fmt, "--out", str(tmp_path)]) == 0
    assert {p.name for p in tmp_path.iterdir()} == names
    assert "sha256" in capsys.readouterr().out
    assert main(["tables", DESIGN, "--format", fmt, "--out", str(tmp_path)]) == 2
    assert main(["tables", DESIGN, "--format", fmt, "--out", str(tmp_path), "--force"]) == 0


def test_an_unplanned_trip_exits_1_naming_the_fault(tmp_path, capsys):
    """Review finding 12: P = 100 % with 20 kg asks the belt for more than the loop can hold below the knee-side
    over_force limit; with no fault injected that trip is worth exit 1, naming it, and the outputs that show
    it are written."""
    csv = tmp_path / "run.csv"
    assert main(["simulate", DESIGN, "--assist", "100", "--payload", "20", "--duration", "5", "--csv", str(csv)]) == 1
    cap = capsys.readouterr()
    assert re.search(r"infeasible: the controller tripped over_force at [\d.]+ s with no fault injected", cap.err)
    assert "(constraint: over_force)" in cap.err and len(cap.err.strip().splitlines()) == 1
    assert csv.read_text().splitlines()[-1].endswith(",fault")


def test_a_planned_trip_exits_0(capsys):
    assert main(["simulate", DESIGN, "--duration", "5", "--fault", "over_force@2.0"]) == 0
    assert "FAULT over_force" in capsys.readouterr().out


def test_an_internal_error_exits_3(monkeypatch, capsys):
    """A bug inside the library (injected: the simulation raises) is exit 3, one line, not a traceback."""
    import exodesign.control as control

    def broken(*args, **kwargs):
        raise ZeroDivisionError("injected")

    monkeypatch.setattr(control, "simulate", broken)
    assert main(["simulate", DESIGN, "--duration", "5"]) == 3
    err = capsys.readouterr().err
    assert "internal error" in err and "ZeroDivisionError" in err or "injected" in err
