"""Elastic element: eq. 8 units, inverse, tensile CSVs, torque capacity, tendon travel."""

import math
from importlib import resources

import numpy as np
import pytest
from scipy.optimize import brentq

from exodesign.checks import InputError, InputTypeError
from exodesign.elastic import (
    PAPER_EQ8_N,
    ElasticElement,
    load_tensile_csv,
    max_assist_torque,
    tendon_travel,
    type1_belt,
    type1_samples,
)

EQ6_145 = float(np.polyval((-2.271e-12, 1.096e-9, -2.462e-7, 2.87e-5, -1.012e-3, 0.074), 145.0))


def eq8(F):
    return np.polyval(PAPER_EQ8_N, F)


def test_eq8_is_a_fraction_and_capacity():
    belt = type1_belt()
    # Y is a fraction: the design force 323.9 N sits just inside the 200 % working limit
    assert 1.9 < eq8(323.9) < 2.0
    F2 = brentq(lambda f: eq8(f) - 2.0, 1.0, 400.0, xtol=1e-12)
    assert belt.force_max_N == pytest.approx(F2, rel=1e-12)
    assert belt.force_max_N == pytest.approx(332.649, abs=1e-3)
    assert belt.l0_m == 0.055 and belt.max_elongation == 2.0


def test_inverse_against_brentq():
    belt = type1_belt()
    rng = np.random.default_rng(3)
    y = np.r_[0.0, rng.uniform(0, 2.0, 50), 2.0]
    F = belt.force(y)
    ref = np.array([brentq(lambda f, t=t: eq8(f) - t, 0.0, 340.0, xtol=1e-13) if t > 0 else 0.0 for t in y])
    np.testing.assert_allclose(F, ref, atol=1e-9)
    np.testing.assert_allclose(belt.elongation(F), y, atol=1e-12)
    assert belt.force(1.0).shape == ()
    assert belt.force(np.ones((2, 3))).shape == (2, 3)
    assert belt.extension_m(F[-1]) == pytest.approx(0.11, rel=1e-12)


@pytest.mark.parametrize("y, match", [(2.01, "elongation = 2.01"), (-0.1, "elongation = -0.1"), (np.nan, "elongation")])
def test_inverse_out_of_range(y, match):
    with pytest.raises(InputError, match=match):
        type1_belt().force([0.5, y])


def test_forward_out_of_range():
    with pytest.raises(InputError, match=r"force_N = 400 N is outside the valid range \[0, 332"):
        type1_belt().elongation(400.0)
    with pytest.raises(InputError, match="force_N = -1"):
        type1_belt().elongation(-1.0)


def test_element_validation():
    with pytest.raises(InputError, match="constant term = 0.01 must be 0"):
        ElasticElement("x", 0.05, 2.0, (1e-2, 1e-2))
    with pytest.raises(InputError, match="never reaches max_elongation"):
        ElasticElement("x", 0.05, 2.0, (-1e-4, 1e-2, 0.0))  # peaks at 0.25 (F = 50 N)
    with pytest.raises(InputError, match="not increasing at F"):
        # Y' = (F - 1)^2 - 0.01 < 0 on (0.9, 1.1) N, then Y rises through 2.0
        ElasticElement("x", 0.05, 2.0, (1 / 3, -1.0, 0.99, 0.0))
    with pytest.raises(InputError, match="l0_m = 0 m is outside"):
        ElasticElement("x", 0.0, 2.0, PAPER_EQ8_N)
    with pytest.raises(InputError, match="max_elongation = 0 must be > 0"):
        ElasticElement("x", 0.05, 0.0, PAPER_EQ8_N)
    with pytest.raises(InputTypeError, match="name"):
        ElasticElement("", 0.05, 2.0, PAPER_EQ8_N)
    with pytest.raises(InputError, match="finite"):
        ElasticElement("x", 0.05, 2.0, (np.nan, 1.0, 0.0))


def test_round_trip_dict():
    b = type1_belt()
    assert ElasticElement.from_dict(b.to_dict()) == b
    with pytest.raises(InputError, match="missing fields"):
        ElasticElement.from_dict({"name": "x"})


def test_paper_38_Nm_at_145_deg():
    belt = type1_belt()
    assert EQ6_145 == pytest.approx(0.11903, abs=1e-5)
    tau = max_assist_torque(belt, np.array([EQ6_145]))
    assert tau.shape == (1,)
    assert tau[0] == pytest.approx(332.649 * EQ6_145, rel=1e-5)  # 39.6 N m
    assert abs(tau[0] / 38.0 - 1.0) < 0.05
    la = np.polyval((-2.271e-12, 1.096e-9, -2.462e-7, 2.87e-5, -1.012e-3, 0.074), np.arange(146.0))
    t = max_assist_torque(belt, la)
    assert int(np.argmax(t)) == 145 and t.max() == pytest.approx(tau[0])
    assert max_assist_torque(belt, 0.1, elongation=1.0) == pytest.approx(0.1 * belt.force(1.0))
    with pytest.raises(InputError, match="elongation = 2.5"):
        max_assist_torque(belt, 0.1, elongation=2.5)
    with pytest.raises(InputError, match="moment_arm_m has 1 non-finite"):
        max_assist_torque(belt, [0.1, np.nan])


def test_tendon_travel():
    belt = type1_belt()
    th = np.radians(np.arange(0, 146.0))
    L = 0.30 + 0.08 * th + 0.005 * np.sin(3 * th)  # not monotone: change is max - min
    tr = tendon_travel(L, belt)
    assert tr.path_change_m == pytest.approx(L.max() - L.min())
    assert tr.belt_extension_m == pytest.approx(0.110)
    assert tr.total_m == pytest.approx(L.max() - L.min() + 0.110)
    assert tr.pulley_rotation_rad == pytest.approx(tr.total_m / 0.0225)
    assert tr.pulley_rotation_deg == pytest.approx(math.degrees(tr.total_m / 0.0225))
    tr1 = tendon_travel(L, belt, pulley_radius_m=0.045, elongation=1.0)
    assert tr1.belt_extension_m == pytest.approx(0.055)
    assert tr1.pulley_rotation_rad == pytest.approx((L.max() - L.min() + 0.055) / 0.045)
    with pytest.raises(InputError, match="path_length_m"):
        tendon_travel([0.3], belt)
    with pytest.raises(InputError, match="path_length_m"):
        tendon_travel([0.3, np.nan], belt)
    with pytest.raises(InputError, match="pulley_radius_m = 0 m must be > 0"):
        tendon_travel(L, belt, pulley_radius_m=0.0)


def test_shipped_samples_are_eq8_and_labelled():
    text = (resources.files("exodesign") / "data" / "belt_type1_eq8.csv").read_text()
    assert "NOT MEASUREMENTS" in text and "eq. 8" in text
    F, Y = type1_samples()
    assert F[0] == 0.0 and F[-1] == 400.0 and F.size == 81
    np.testing.assert_allclose(Y, eq8(F), rtol=1e-13, atol=1e-15)


def test_load_tensile_csv(tmp_path):
    p = tmp_path / "belt.csv"
    p.write_text("# my belt\nforce_N,elongation\n0,0\n10,0.1\n20,0.25\n")
    F, Y = load_tensile_csv(p)
    np.testing.assert_array_equal(F, [0, 10, 20])
    np.testing.assert_array_equal(Y, [0, 0.1, 0.25])
    p.write_text("elongation_percent,force_N\n0,0\n10,10\n25,20\n")
    F, Y = load_tensile_csv(p)
    np.testing.assert_allclose(Y, [0, 0.1, 0.25])


@pytest.mark.parametrize(
    "text, match",
    [
        ("force,elongation\n0,0\n1,1\n2,2\n", "missing column 'force_N'"),
        ("force_N,strain\n0,0\n1,1\n2,2\n", "missing column 'elongation'"),
        ("force_N,elongation\n0,0\n2,1\n1,2\n", "force_N is not strictly increasing at row 2"),
        ("force_N,elongation\n0,0\n1,1\n2,0.5\n", "elongation is not monotone"),
        ("force_N,elongation\n0,0\n1,-1\n2,2\n", "elongation = -1 in row 1 is negative"),
        ("force_N,elongation\n0,0\n1,nan\n2,2\n", "non-finite"),
        ("force_N,elongation\n0,0\n1,abc\n2,2\n", "row 3 is not numeric"),
        ("force_N,elongation\n0,0\n1,1\n", "at least 3 rows"),
        ("# only a comment\n", "no data"),
    ],
)
def test_load_tensile_csv_errors(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        load_tensile_csv(p)


def test_load_tensile_csv_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot be read"):
        load_tensile_csv(tmp_path / "nope.csv")
