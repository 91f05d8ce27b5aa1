"""The README's model numbers, recomputed: a number in prose is checked by a test, never only typed."""

import re
from pathlib import Path

import numpy as np
import pytest

import exodesign as ex

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def test_demand_per_posture_envelope(reference_design):
    """The maximum tendon force of the 1.89 m, 100 kg subject under each preset, as the README states it."""
    person = ex.Subject(1.89, 100.0, "M")
    th = np.radians(reference_design.theta_deg)
    for preset in ("lifting", "paper", "extreme"):
        stated = float(re.search(rf"\*\*(\d+) N\*\*\s+\({preset}\)", README).group(1))
        scan = ex.scan_workspace(person, reference_design.moment_arm_m, postures=preset, kfa=th)
        assert stated == pytest.approx(scan.max_force_N, abs=0.5), preset


def test_the_paper_pose_torque():
    """23.4 N m at ADA -30, KFA 50, HFA 14 deg for 1.741 m, 65 kg, against 323.9 N x 70.5 mm = 22.8 N m."""
    model, paper = (float(v) for v in re.search(r"model gives (\d+\.\d) N m for a 1\.741 m, 65 kg subject where "
                                                 r"the paper's 323\.9 N x 70\.5 mm is (\d+\.\d) N m", README).groups())
    assert paper == pytest.approx(323.9 * 0.0705, abs=0.05)
    tau = ex.knee_torque(ex.Subject(1.741, 65.0, "M"), np.radians(-30.0), np.radians(50.0), np.radians(14.0))
    assert model == pytest.approx(float(tau), abs=0.05)


def test_calibration_error_is_the_records(reference_design):
    stated = float(re.search(r"RMS\s+error of \*\*([\d.]+) mm\*\*", README).group(1))
    assert stated == pytest.approx(reference_design.notes["calibration"]["rms_error_m"] * 1e3, abs=5e-4)


def test_the_bill_of_materials_is_the_paper_kits(paper_chain_kit):
    """Every row of the README's BOM table is a row of ``kit_bom`` for the paper's design, and every row of it is
    in the README (item, quantity and size as written)."""
    from exodesign.fabrication import kit_bom

    sec = README[README.index("**Bill of materials**"):]
    rows = re.findall(r"^\| (.+?) \| (\d+) \| (.+?) \| .*\|$", sec[:sec.index("\n\n", sec.index("| item |"))],
                      flags=re.M)
    want = [(b.item, str(b.quantity), b.size) for b in kit_bom(paper_chain_kit)]
    assert rows == want
    assert any("M3" in size for _, _, size in rows) and any("element_1_zpos" in size for _, _, size in rows)
