"""Design record: exact JSON round trip, atomic writes, no overwrite, no NaN."""

import json
import re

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
    (json.dumps({"schema": "other/9"}), r"bad.json'?: schema = 'other/9', expected 'exodesign.design/1'"),
    (json.dumps({"schema": SCHEMA, "name": "x"}), r"missing the fields profile, attachment, moment_arm_table, chain"),
    ("[]", r"holds a JSON array, not a design record object"),
])
def test_bad_design_files(tmp_path, content, match):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises((ex.InputError, ex.InputTypeError), match=match):
        load_design(p)


def _set(d, path, value):
    """Set ``d[a][b]...`` for ``path = "a.b"`` (``[i]`` for list items); ``DELETE`` removes the key."""
    keys = [int(k) if k.isdigit() else k for k in path.replace("[", ".").replace("]", "").split(".")]
    for k in keys[:-1]:
        d = d[k]
    if value is DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


class _Delete:
    """The marker for "remove this field" (a stable repr, so that test ids agree across xdist workers)."""

    def __repr__(self):
        return "<delete>"


DELETE = _Delete()
N = 146  # the reference table: 0-145 deg every 1 deg

# (field path, new value, error type, message): every group type-checked, every table rule, errors name the field
BAD_RECORDS = [
    ("profile", "0.125", ex.InputTypeError, r"profile must be an object, got string '0.125'"),
    ("profile.a", "0.125", ex.InputTypeError, r"profile.a must be a real number, got '0.125'"),
    ("profile.R", True, ex.InputTypeError, r"profile.R must be a real number, got True"),
    ("attachment", [1, 2], ex.InputTypeError, r"attachment must be an object, got array"),
    ("attachment.c3", DELETE, ex.InputError, r"attachment is missing fields \['c3'\]"),
    ("chain", None, ex.InputTypeError, r"chain must be an object, got null"),
    ("chain.n_elements", 4.9, ex.InputTypeError, r"chain.n_elements must be an integer"),
    ("chain.n_elements", 1, ex.InputError, r"chain.n_elements = 1 is outside the valid range \[2, 40\]"),
    ("moment_arm_table.moment_arm_m[7]", None, ex.InputTypeError, r"moment_arm_table.moment_arm_m\[7\] must be a number, got None"),
    ("moment_arm_table.moment_arm_m", [0.0] * N, ex.InputError, r"moment_arm_table.moment_arm_m\[0\] = 0 m must be > 0 \(at 0 deg\)"),
    ("moment_arm_table.moment_arm_m", [0.07] * 10, ex.InputError, r"moment_arm_table has 146 angles but 10 moment arms"),
    ("moment_arm_table.theta_deg", list(range(N - 1)) + [100], ex.InputError,
     r"moment_arm_table.theta_deg must be strictly increasing, got 144 then 100 deg at index 145"),
    ("moment_arm_table.theta_deg", [float(k) for k in range(10, 10 + N)], ex.InputError,
     r"moment_arm_table.theta_deg spans 10-155 deg; it must cover 0-145 deg"),
    ("moment_arm_table.theta_deg", "0-145", ex.InputTypeError, r"moment_arm_table.theta_deg must be an array of at least 2 numbers"),
    ("moment_arm_poly_deg[2]", "x", ex.InputTypeError, r"moment_arm_poly_deg\[2\] must be a number"),
    ("elastic", "Type 1", ex.InputTypeError, r"elastic must be an object, got string"),
    ("elastic.l0_m", -0.05, ex.InputError, r"elastic.l0_m = -0.05 m is outside the valid range"),
    ("elastic.elongation_poly_N", DELETE, ex.InputError, r"elastic is missing the field elongation_poly_N"),
    ("elastic.elongation_poly_N[1]", "1e-9", ex.InputTypeError, r"elastic.elongation_poly_N\[1\] must be a real number"),
    ("notes.calibration.rms_error_m", DELETE, ex.InputError, r"notes.calibration is missing the field rms_error_m"),
    ("notes.calibration", "good", ex.InputTypeError, r"notes.calibration must be an object, got string"),
    ("subject", {"height_m": 1.3, "mass_kg": 70.0, "sex": "M"}, ex.InputError,
     r"subject.height_m = 1.3 m is outside the valid range \[1.4, 2\] m"),
    ("subject", {"height_m": 1.8, "mass_kg": 70.0, "sex": "X"}, ex.InputError, r"subject.sex = 'X', expected 'M' or 'F'"),
    ("name", "../escaped", ex.InputError, r"name = '../escaped' is not a valid design name"),
    ("name", "a/b", ex.InputError, r"name = 'a/b' is not a valid design name"),
    ("name", 7, ex.InputTypeError, r"name must be a string, got 7"),
    ("name", "a\nb", ex.InputError, r"name = 'a\\nb' is not a valid design name"),
    ("name", "x" * 201, ex.InputError, r"name is 201 bytes long; a design name has at most 200 bytes"),
]


@pytest.mark.parametrize("path, value, err, match", BAD_RECORDS, ids=[f"{p}={v!r}"[:40] for p, v, *_ in BAD_RECORDS])
def test_bad_record_is_refused_naming_the_field(reference_design_path, tmp_path, path, value, err, match):
    d = json.loads(reference_design_path.read_text())
    _set(d, path, value)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(err, match=r"bad.json'?: (.*: )?" + match):
        load_design(p)


@pytest.mark.parametrize("path", ["moment_arm_table.moment_arm_m[40]", "elastic.l0_m", "max_assist_torque_Nm"])
def test_nan_in_a_file_is_refused_naming_the_field(reference_design_path, tmp_path, path):
    """Python's json reads NaN; the record must not."""
    d = json.loads(reference_design_path.read_text())
    _set(d, path, float("nan"))
    p = tmp_path / "nan.json"
    p.write_text(json.dumps(d))  # writes the non-standard token NaN
    with pytest.raises(ex.InputError, match=re.escape(path) + r" is not finite"):
        load_design(p)


def test_every_bad_record_is_refused_on_write_too(reference_design, tmp_path):
    """save_design validates: an in-memory design cannot hold a corrupt table either."""
    th = reference_design.theta_deg
    with pytest.raises(ex.InputError, match=r"moment_arm_m\[3\] = nan is not finite"):
        reference_design.replace(moment_arm_m=np.where(th == 3.0, np.nan, reference_design.moment_arm_m))
    with pytest.raises(ex.InputError, match=r"must cover 0-145 deg"):
        reference_design.replace(theta_deg=th[:100], moment_arm_m=reference_design.moment_arm_m[:100])
    bad = reference_design.replace(elastic=dict(reference_design.elastic, max_elongation=-1.0))
    with pytest.raises(ex.InputError, match=r"elastic.max_elongation = -1 is outside"):
        save_design(bad, tmp_path / "x.json")
    assert list(tmp_path.iterdir()) == []


def test_the_table_is_read_only(reference_design):
    with pytest.raises(ValueError, match="read-only"):
        reference_design.moment_arm_m[0] = 0.0


def test_missing_design_file(tmp_path):
    with pytest.raises(ex.InputError, match=r"does not exist"):
        load_design(tmp_path / "nope.json")


def test_directory_is_not_a_design(tmp_path):
    with pytest.raises(ex.InputError, match=r"cannot be read"):
        load_design(tmp_path)
