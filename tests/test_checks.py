"""Argument checks: no silent coercion, every refusal names the argument, the value and the range."""

import numpy as np
import pytest

import exodesign as ex
from exodesign.checks import InputError, InputTypeError, check_array_range, check_int, check_range, check_real


@pytest.mark.parametrize("value", ["0.125", b"1", True, np.bool_(False), None, [0.1], np.array([0.1])])
def test_check_real_refuses_non_numbers(value):
    with pytest.raises(InputTypeError, match=r"x must be a real number, got "):
        check_real("x", value)


@pytest.mark.parametrize("value, expected", [(3, 3.0), (0.125, 0.125), (np.float32(0.5), 0.5), (np.int64(-2), -2.0),
                                             (np.array(1.5), 1.5)])
def test_check_real_accepts_numbers(value, expected):
    out = check_real("x", value)
    assert out == expected and type(out) is float


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -np.inf])
def test_check_real_refuses_non_finite(value):
    with pytest.raises(InputError, match=r"x must be finite"):
        check_real("x", value)


@pytest.mark.parametrize("value", [4.9, 5.0, "5", True, None, np.float64(2.0)])
def test_check_int_refuses_non_integers(value):
    with pytest.raises(InputTypeError, match=r"n must be an integer in \[1, 9\], got "):
        check_int("n", value, 1, 9)


def test_check_int_range_and_numpy_ints():
    assert check_int("n", np.int32(4), 1, 9) == 4
    with pytest.raises(InputError, match=r"--seed = -1 is outside the valid range \[0, 10\]"):
        check_int("--seed", -1, 0, 10)


def test_check_range_message():
    with pytest.raises(InputError, match=r"h = 2.5 m is outside the valid range \[1.4, 2\] m"):
        check_range("h", 2.5, 1.4, 2.0, "m")


@pytest.mark.parametrize("value", [["0.1", "0.2"], [True, False], [None, 1.0], np.array(["1"])])
def test_check_array_range_refuses_non_numbers(value):
    with pytest.raises(InputTypeError, match=r"theta must be real numbers"):
        check_array_range("theta", value, 0.0, 1.0)


def test_library_constructors_do_not_coerce():
    with pytest.raises(InputTypeError, match=r"height_m must be a real number, got '1.8'"):
        ex.Subject("1.8", 80.0, "M")
    d = ex.ChainProfile.paper().to_dict()
    d["a"] = "0.125"
    with pytest.raises(InputTypeError, match=r"profile.a must be a real number, got '0.125'"):
        ex.ChainProfile(**d)
    with pytest.raises(InputTypeError, match=r"attachment.c3 must be a real number, got None"):
        ex.Attachment(c1=0.07, c2=0.07, c3=None, c4=0.07)


@pytest.mark.parametrize("kwargs, err, match", [
    (dict(n_starts=2.9), InputTypeError, r"n_starts must be an integer in \[1, 64\], got 2.9"),
    (dict(n_starts=0), InputError, r"n_starts = 0 is outside the valid range \[1, 64\]"),
    (dict(seed=-3), InputError, r"seed = -3 is outside the valid range"),
    (dict(seed=1.5), InputTypeError, r"seed must be an integer"),
])
def test_optimizer_counts_are_integers(kwargs, err, match):
    with pytest.raises(err, match=match):
        ex.optimize_design(ex.Subject(1.75, 75.0, "M"), **kwargs)
