"""A person from measures: Subject and tissue from ANSUR II columns, checked files, population files."""

import json
import math
import warnings

import numpy as np
import pytest

from exodesign.checks import InputError, InputTypeError
from exodesign.cli import main
from exodesign.design import default_mass_kg
from exodesign.human import Subject
from exodesign.population.anthropometry import (
    ExtrapolationWarning, person_from_measures, predicted_measure, read_person, survey_range, survey_table)
from exodesign.population.survey import load_population, sample_population
from exodesign.tissue import knee_tissue


def test_stature_only_is_the_height_path():
    p = person_from_measures({"sex": "F", "stature_mm": 1650})
    assert p.subject() == Subject(1.65, default_mass_kg(1.65), "F")
    assert p.tissue() == knee_tissue(1.65, "F")
    assert "lower_thigh_circumference_mm" in p.predicted


def test_measured_girth_sets_the_knee_front():
    # the tissue docstring: kneecap front at 0.42 d_k, d_k = lower-thigh circumference / pi
    p = person_from_measures({"sex": "M", "stature_mm": 1800, "lower_thigh_circumference_mm": 450.0, "mass_kg": 80})
    assert p.tissue().knee_front_m == pytest.approx(0.42 * 0.450 / math.pi, rel=1e-12)
    assert p.subject().mass_kg == 80.0
    assert p.tissue().measures_m["lower_thigh_circumference"] == 0.450


def test_predictions_match_the_published_full_survey_lines():
    # ansur2_leg.csv: lines fitted on all 6068 subjects; ours on the 70 % file: agree within 3 mm
    assert predicted_measure("knee_height_mid_patella_mm", 1756.0, "M") == pytest.approx(-112.1 + 0.3419 * 1756, abs=3)
    assert predicted_measure("calf_circumference_mm", 1628.0, "F") == pytest.approx(125.4 + 0.1522 * 1628, abs=3)


def test_a_survey_row_round_trips_through_csv(tmp_path):
    sex, ids, cols = survey_table()
    i = 17
    row = {"sex": str(sex[i]), "subject_id": str(ids[i]), **{k: float(v[i]) for k, v in cols.items()}}
    f = tmp_path / "p.csv"
    f.write_text("# one subject\n" + ",".join(row) + "\n" + ",".join(str(v) for v in row.values()) + "\n")
    p = read_person(f)
    assert p.measures == {k: v for k, v in row.items() if k not in ("sex", "subject_id")}
    assert p.thigh_length_m == pytest.approx((row["trochanterion_height_mm"]
                                              - row["lateral_femoral_epicondyle_height_mm"]) / 1000)
    g = tmp_path / "p.json"
    g.write_text(json.dumps(row))
    assert read_person(g) == p


def test_survey_range_is_the_data_rounded_out():
    lo, hi = survey_range("calf_circumference_mm")
    v = survey_table()[2]["calf_circumference_mm"]
    assert lo <= v.min() < lo + 10 and hi - 10 < v.max() <= hi
    assert survey_range("stature_mm") == (1400.0, 2000.0)


@pytest.mark.parametrize("data, exc, match", [
    ({"sex": "F", "stature_mm": "1650"}, InputTypeError, "stature_mm = '1650' must be a number"),
    ({"sex": "F", "stature_mm": True}, InputTypeError, "stature_mm = True"),
    ({"sex": "F", "stature_mm": 1650, "mass_kg": None}, InputTypeError, "mass_kg = None"),
    ({"sex": "F", "stature_mm": float("nan")}, InputError, "finite"),
    ({"sex": "F", "stature_mm": 1650, "calf_circ_mm": 400}, InputError, r"unknown field\(s\) \['calf_circ_mm'\]"),
    ({"stature_mm": 1650}, InputError, r"missing field\(s\) \['sex'\]"),
    ({"sex": "X", "stature_mm": 1650}, InputError, "sex = 'X'"),
    ({"sex": "M", "stature_mm": 2100}, InputError, r"stature_mm = 2100 mm is outside .* \[1400, 2000\] mm"),
    ({"sex": "M", "stature_mm": 1800, "calf_circumference_mm": 700}, InputError,
     r"calf_circumference_mm = 700 mm is outside the ANSUR II survey's range \[280, 520\] mm"),
    ([1, 2], InputTypeError, "object of fields"),
])
def test_bad_measures(data, exc, match):
    with pytest.raises(exc, match=match):
        person_from_measures(data)


def test_mass_outside_the_survey_warns_then_refuses_beyond_the_subject_range():
    with pytest.warns(ExtrapolationWarning, match=r"mass_kg = 160 kg is outside the ANSUR II survey's range"):
        p = person_from_measures({"sex": "M", "stature_mm": 1900, "mass_kg": 160})
    assert p.subject().mass_kg == 160
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        with pytest.raises(InputError, match=r"mass_kg = 260 kg is outside the valid range \[30, 250\]"):
            person_from_measures({"sex": "M", "stature_mm": 1900, "mass_kg": 260})


@pytest.mark.parametrize("text, match", [
    ("sex,stature_mm\nM,1800\nM,1700\n", "one data line, got 3"),
    ("sex,stature_mm\nM,abc\n", "stature_mm = 'abc' is not a number"),
    ("sex,stature_mm\nM,nan\n", "not a finite number"),
    ("sex,stature_mm\nM,\n", "stature_mm = '' is not a number"),
    ("sex,stature_mm\nM\n", "1 fields, the header 2"),
])
def test_bad_csv(tmp_path, text, match):
    f = tmp_path / "p.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        read_person(f)


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_person(tmp_path / "none.json")
    (tmp_path / "p.txt").write_text("{}")
    with pytest.raises(InputError, match=r"must end in \.json or \.csv"):
        read_person(tmp_path / "p.txt")
    (tmp_path / "p.json").write_text("{")
    with pytest.raises(InputError, match="not valid JSON"):
        read_person(tmp_path / "p.json")


def test_check_cli_with_measures(tmp_path, capsys):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"sex": "F", "stature_mm": 1650, "lower_thigh_circumference_mm": 420, "mass_kg": 62.5}))
    rc = main(["check", "designs/exo-muscle-paper.json", "--measures", str(f)])
    out = capsys.readouterr()
    assert rc == 1 and "1.65 m, 62.5 kg" in out.out and "sex F" in out.out
    assert main(["check", "designs/exo-muscle-paper.json", "--measures", str(f), "--mass", "70"]) == 2
    assert "--mass cannot be given with --measures" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["check", "designs/exo-muscle-paper.json", "--measures", str(f), "--height", "1.7"])
    assert e.value.code == 2


# ---------------------------------------------------------------------------- population files
def test_the_packaged_survey():
    pop = load_population("ansur2")
    assert len(pop) == 4247
    assert sum(p.sex == "F" for p in pop.people) == 4247 - 2868
    assert np.all(pop.column("stature_mm") == survey_table()[2]["stature_mm"])


def _write(tmp_path, text):
    f = tmp_path / "pop.csv"
    f.write_text(text)
    return str(f)


HEAD = ("sex,subject_id,stature_mm,mass_kg,knee_height_mid_patella_mm,thigh_circumference_mm,"
        "lower_thigh_circumference_mm,calf_circumference_mm\n")


def test_population_file_errors(tmp_path):
    with pytest.raises(InputError, match=r"missing column\(s\) \['calf_circumference_mm'\]"):
        load_population(_write(tmp_path, HEAD.replace(",calf_circumference_mm", "") + "M,1,1800,80,500,600,400\n"))
    with pytest.raises(InputError, match=r"line 2: lower_thigh_circumference_mm = 'x' is not a number"):
        load_population(_write(tmp_path, HEAD + "M,1,1800,80,500,600,x,390\n"))
    with pytest.raises(InputError, match="has no subjects"):
        load_population(_write(tmp_path, HEAD))
    with pytest.raises(InputError, match="does not exist"):
        load_population(str(tmp_path / "nothing.csv"))
    pop = load_population(_write(tmp_path, HEAD + "M,1,1800,80,500,600,400,390\nF,2,1600,60,450,600,400,370\n"))
    assert len(pop) == 2 and pop.people[1].tissue().measures_m["calf_circumference"] == 0.370


def test_samples():
    pop = load_population("ansur2")
    a = sample_population(pop, sample=50, sex="F", seed=3)
    assert a.size == 50 and len(set(a)) == 50 and all(pop.people[i].sex == "F" for i in a)
    assert np.array_equal(a, sample_population(pop, sample=50, sex="F", seed=3))
    with pytest.raises(InputError, match="--sample = 0 gives an empty sample"):
        sample_population(pop, sample=0)
    with pytest.raises(InputError, match="--sample = 2.5 must be an integer"):
        sample_population(pop, sample=2.5)
    b = sample_population(pop, stature_range_m=(1.80, 1.85))
    h = pop.column("stature_mm")
    assert np.array_equal(b, np.flatnonzero((h >= 1800) & (h <= 1850)))
    with pytest.raises(InputError, match=r"--stature-range 1.9 1.7: the range is reversed or empty"):
        sample_population(pop, stature_range_m=(1.9, 1.7))
    with pytest.raises(InputError, match=r"--stature-range 1.7 1.7: the range is reversed or empty"):
        sample_population(pop, stature_range_m=(1.7, 1.7))
    with pytest.raises(InputError, match=r"--stature-range 1.995 1.999 m: nobody"):
        sample_population(pop, stature_range_m=(1.995, 1.999))


def test_fit_cli_with_measures(tmp_path, capsys):
    from exodesign.design import load_design

    f = tmp_path / "p.csv"
    f.write_text("sex,stature_mm,mass_kg,lower_thigh_circumference_mm,calf_circumference_mm\nF,1640,58,380,350\n")
    assert main(["fit", "--measures", str(f), "--starts", "1", "--no-cad", "--out", str(tmp_path)]) == 0
    assert "1.64 m, 58.0 kg; measures from" in capsys.readouterr().out
    d = load_design(tmp_path / "exo-164cm-F.json")
    assert d.subject == {"height_m": 1.64, "mass_kg": 58.0, "sex": "F"}
    # the design was sized on the measured tissue: it passes the check on it
    assert main(["check", str(tmp_path / "exo-164cm-F.json"), "--measures", str(f)]) == 0
