"""Attachment calibration against eq. 6."""

import numpy as np
import pytest

import exodesign as ex
from exodesign.calibration import DEFAULT_BOUNDS, calibrate_attachment, paper_eq6

DEG = np.pi / 180


def test_eq6_values():
    # eq. 6 at 0 deg is its constant term; 145 deg reproduces the paper's curve end
    assert paper_eq6(0.0) == pytest.approx(0.074)
    assert paper_eq6(145.0) == pytest.approx(0.11903, abs=1e-5)


def test_calibration_reaches_1mm_rms(paper_profile):
    thd = np.arange(0, 146.0)
    res = calibrate_attachment(paper_profile, thd * DEG, paper_eq6(thd))
    assert res.success
    assert res.rms_error_m <= 1.0e-3
    # recompute the error independently from the returned attachment
    err = ex.moment_arm(paper_profile, res.attachment, thd * DEG) - paper_eq6(thd)
    assert res.rms_error_m == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-9)
    assert res.max_error_m == pytest.approx(np.max(np.abs(err)), rel=1e-9)
    lo, hi = DEFAULT_BOUNDS
    c = np.array([res.attachment.c1, res.attachment.c2, res.attachment.c3, res.attachment.c4])
    assert np.all(c >= np.array(lo) - 1e-12) and np.all(c <= np.array(hi) + 1e-12)
    assert res.spread_rms_m.shape == (res.n_starts,)


def test_calibration_recovers_known_attachment(paper_profile):
    truth = ex.Attachment(0.07, 0.075, 0.3, 0.07)
    th = np.linspace(0, 145, 60) * DEG
    res = calibrate_attachment(paper_profile, th, ex.moment_arm(paper_profile, truth, th))
    assert res.rms_error_m < 1e-7
    np.testing.assert_allclose(
        [res.attachment.c1, res.attachment.c2, res.attachment.c3, res.attachment.c4], [0.07, 0.075, 0.3, 0.07], atol=1e-5
    )


def test_reference_design_file_matches_calibration(reference_design):
    cal = reference_design.notes["calibration"]
    assert cal["rms_error_m"] <= 1.0e-3
    la = ex.moment_arm(reference_design.profile, reference_design.attachment, reference_design.theta_deg * DEG)
    np.testing.assert_allclose(reference_design.moment_arm_m, la, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(reference_design.theta_deg, np.arange(0, 146.0))


@pytest.mark.parametrize("kwargs, match", [
    (dict(theta=np.zeros(3), target_moment_arm=np.zeros(3)), r"1-D of equal length >= 4"),
    (dict(theta=np.zeros(5), target_moment_arm=np.zeros(4)), r"1-D of equal length"),
    (dict(theta=np.full(5, np.nan), target_moment_arm=np.zeros(5)), r"theta = nan deg is outside"),
    (dict(theta=np.zeros(5), target_moment_arm=np.full(5, np.nan)), r"target_moment_arm contains NaN"),
    (dict(theta=np.zeros(5), target_moment_arm=np.zeros(5), bounds=((0, 0, 0, 0), (0, 1, 1, 1))), r"lower < upper"),
])
def test_calibration_bad_input(paper_profile, kwargs, match):
    with pytest.raises(ex.InputError, match=match):
        calibrate_attachment(paper_profile, **kwargs)
