"""Design record: exact JSON round trip, atomic writes, no overwrite, no NaN."""

import json

import numpy as np
import pytest

import exodesign as ex
from exodesign.design import SCHEMA, Design, atomic_write, load_design, save_design


def test_round_trip_exact(reference_design, tmp_path):
    d = reference_design.replace(
        subject={"height_m": 1.89, "mass_kg": 100.0, "sex": "M"},
        moment_arm_poly_deg=np.array([1e-12, -2e-9, 3e-7, 1 / 3, -1e-3, 0.074]),
        metrics={"max_required_force_N": 321.123456789, "worst_pose_deg": {"ada": -30.0, "kfa": 50.0, "hfa": 14.0}},
        optimizer={"status": "Solve_Succeeded", "iterations": 17, "seconds": 0.1},
    )
    path = save_design(d, tmp_path / "x.json")
    back = load_design(path)
    assert back.profile == d.profile and back.attachment == d.attachment
    np.testing.assert_array_equal(back.moment_arm_m, d.moment_arm_m)
    np.testing.assert_array_equal(back.moment_arm_poly_deg, d.moment_arm_poly_deg)
    assert back.metrics == d.metrics and back.subject == d.subject and back.optimizer == d.optimizer
    assert back.to_json_dict() == d.to_json_dict()


def test_units_in_field_names(reference_design):
    d = reference_design.to_json_dict()
    assert d["schema"] == SCHEMA
    assert set(d["moment_arm_table"]) == {"theta_deg", "moment_arm_m"}
    assert d["units"]["profile"].startswith("m")


def test_no_overwrite_without_force(reference_design, tmp_path):
    path = save_design(reference_design, tmp_path / "d.json")
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match=r"exists; pass force=True"):
        save_design(reference_design.replace(name="other"), path)
    assert path.read_bytes() == before
    save_design(reference_design.replace(name="other"), path, force=True)
    assert load_design(path).name == "other"


def test_nan_is_refused_and_nothing_written(reference_design, tmp_path):
    bad = reference_design.replace(metrics={"max_required_force_N": float("nan")})
    with pytest.raises(ex.InputError, match=r"nan.* is not finite"):
        save_design(bad, tmp_path / "n.json")
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_leaves_no_temp_on_error(tmp_path):
    with pytest.raises(TypeError):
        atomic_write(tmp_path / "f.bin", 12345)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content, match", [
    ("{not json", r"is not valid JSON"),
    (json.dumps({"schema": "other/9"}), r"design schema = 'other/9', expected 'exodesign.design/1'"),
    (json.dumps({"schema": SCHEMA, "name": "x"}), r"missing the field 'moment_arm_table'"),
    ("[]", r"holds a JSON list, not a design record object"),
])
def test_bad_design_files(tmp_path, content, match):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(ex.InputError, match=match):
        load_design(p)


def test_missing_design_file(tmp_path):
    with pytest.raises(ex.InputError, match=r"does not exist"):
        load_design(tmp_path / "nope.json")


def test_directory_is_not_a_design(tmp_path):
    with pytest.raises(ex.InputError, match=r"cannot be read"):
        load_design(tmp_path)
