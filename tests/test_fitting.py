"""CasADi least-squares fits against numpy.polyfit, scipy and the paper's polynomials."""

import numpy as np
import pytest
from scipy.optimize import minimize

from exodesign.checks import InputError
from exodesign.elastic import PAPER_EQ8_N, type1_samples
from exodesign.fitting import (
    PAPER_EQ6_DEG,
    fit_elastic,
    fit_moment_arm_poly,
    fit_monotone_through_origin,
    polyfit_casadi,
)

TH = np.arange(0.0, 146.0, 1.0)


def test_eq6_samples_recover_eq6():
    la = np.polyval(PAPER_EQ6_DEG, TH)
    fit = fit_moment_arm_poly(TH, la)
    assert fit.success and fit.degree == 5
    np.testing.assert_allclose(fit.coefficients, PAPER_EQ6_DEG, rtol=1e-6)
    assert fit.max_error_m < 1e-10
    assert fit.theta_range_deg == (0.0, 145.0)
    # evaluated in degrees: eq. 6 at 145 deg
    assert fit(145.0) == pytest.approx(0.1190284494, abs=1e-9)


def test_noisy_fit_matches_polyfit_and_reports_its_error():
    rng = np.random.default_rng(4)
    sigma = 5e-4
    la = np.polyval(PAPER_EQ6_DEG, TH) + rng.normal(0, sigma, TH.size)
    fit = fit_moment_arm_poly(TH, la)
    ref = np.polyfit(TH, la, 5)
    np.testing.assert_allclose(fit.coefficients, ref, rtol=1e-6)
    np.testing.assert_allclose(fit(TH), np.polyval(ref, TH), atol=1e-12)
    res = np.polyval(fit.coefficients, TH) - la
    assert fit.rms_error_m == pytest.approx(np.sqrt(np.mean(res**2)), rel=1e-10)
    assert fit.max_error_m == pytest.approx(np.max(np.abs(res)), rel=1e-10)
    assert 0.8 * sigma < fit.rms_error_m < 1.1 * sigma  # least squares with 6 of 146 dof


def test_low_degree_fit_has_a_real_error_that_it_reports():
    la = np.polyval(PAPER_EQ6_DEG, TH)
    fit = fit_moment_arm_poly(TH, la, degree=2)
    ref = np.polyfit(TH, la, 2)
    np.testing.assert_allclose(fit.coefficients, ref, rtol=1e-8)
    res = np.polyval(ref, TH) - la
    assert fit.max_error_m == pytest.approx(np.max(np.abs(res)), rel=1e-8)
    assert fit.max_error_m > 1e-3  # a quadratic cannot follow eq. 6's dip and rise


def test_through_origin_matches_lstsq_without_constant_column():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 3, 40)
    y = 2 * x - 0.4 * x**2 + 0.05 * x**3 + rng.normal(0, 0.01, x.size)
    f = polyfit_casadi(x, y, 3, through_origin=True)
    V = np.stack([x**3, x**2, x], axis=1)
    ref = np.linalg.lstsq(V, y, rcond=None)[0]
    np.testing.assert_allclose(f.coefficients[:3], ref, rtol=1e-8)
    assert f.coefficients[-1] == 0.0


def test_monotone_constraint_is_active_and_matches_scipy():
    # data with a dip: the unconstrained fit decreases somewhere, the constrained one may not
    x = np.linspace(0, 1, 60)
    y = x + 0.12 * np.sin(3 * np.pi * x)
    free = polyfit_casadi(x, y, 5, through_origin=True)
    xd = np.linspace(0, 1, 5001)
    assert np.min(np.polyval(np.polyder(free.coefficients), xd)) < -0.1
    con = fit_monotone_through_origin(x, y, 5, n_monotone=400)
    assert con.success and con.coefficients[-1] == 0.0
    assert con.min_slope >= -1e-6  # IPOPT's constraint tolerance; unconstrained: < -0.1
    assert np.min(np.polyval(np.polyder(con.coefficients), xd)) > -1e-3  # between constraint points
    assert con.rms_error > free.rms_error
    # independent solver: SLSQP on the same problem (raw basis is fine on [0, 1])
    xm = np.linspace(0, 1, 400)
    V = np.stack([x**k for k in range(5, 0, -1)], axis=1)
    G = np.stack([k * xm ** (k - 1) for k in range(5, 0, -1)], axis=1)
    r = minimize(lambda c: np.sum((V @ c - y) ** 2), free.coefficients[:5], jac=lambda c: 2 * V.T @ (V @ c - y),
                 constraints=[{"type": "ineq", "fun": lambda c: G @ c, "jac": lambda c: G}],
                 method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
    assert r.success
    np.testing.assert_allclose(np.polyval(con.coefficients, x), V @ r.x, atol=2e-5)
    assert con.rms_error == pytest.approx(np.sqrt(np.mean((V @ r.x - y) ** 2)), rel=1e-4)


def test_fit_elastic_recovers_eq8_on_shipped_samples():
    F, Y = type1_samples()
    belt, fit = fit_elastic(F, Y, name="Type-1 refit")
    assert fit.success
    Fd = np.linspace(0, 400, 4001)
    err = np.abs(np.polyval(belt.elongation_poly_N, Fd) - np.polyval(PAPER_EQ8_N, Fd))
    assert err.max() < 1e-3  # 0.1 % elongation
    assert err.max() < 1e-8  # in fact exact: eq. 8 is itself such a polynomial
    assert belt.elongation_poly_N[-1] == 0.0
    assert belt.force_max_N == pytest.approx(332.649, abs=1e-2)


def test_fit_elastic_noisy_measurement_is_monotone_and_invertible():
    rng = np.random.default_rng(8)
    F = np.linspace(0, 400, 120)
    Y = np.maximum.accumulate(np.clip(np.polyval(PAPER_EQ8_N, F) + rng.normal(0, 0.02, F.size), 0, None))
    belt, fit = fit_elastic(F, Y)
    dY = np.polyval(np.polyder(belt.elongation_poly_N), np.linspace(0, 400, 4001))
    assert dY.min() > 0
    assert fit.rms_error < 0.03
    y = np.array([0.1, 1.0, 2.0])
    np.testing.assert_allclose(belt.elongation(belt.force(y)), y, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(theta_deg=[0, 1, 2], moment_arm_m=[0.07, 0.07]), "equal length"),
        (dict(theta_deg=[0, 1, np.nan, 3, 4, 5], moment_arm_m=np.ones(6)), "theta_deg has 1 non-finite"),
        (dict(theta_deg=np.arange(6.0), moment_arm_m=[0, 0, 0, np.inf, 0, 0]), "moment_arm_m has 1 non-finite"),
        (dict(theta_deg=[0, 1, 2, 3], moment_arm_m=[1, 2, 3, 4]), "at least 6"),
        (dict(theta_deg=np.arange(9.0), moment_arm_m=np.ones(9), degree=0), "degree = 0"),
        (dict(theta_deg=np.arange(20.0), moment_arm_m=np.ones(20), degree=11), "degree = 11"),
        (dict(theta_deg=np.arange(9.0), moment_arm_m=np.ones(9), degree=True), "degree = True"),
    ],
)
def test_moment_arm_fit_errors(kwargs, match):
    with pytest.raises(InputError, match=match):
        fit_moment_arm_poly(**kwargs)


def test_monotone_fit_errors():
    x = np.linspace(0, 1, 10)
    with pytest.raises(InputError, match="monotone_range"):
        polyfit_casadi(x, x, 2, monotone_range=(1.0, 0.0))
    with pytest.raises(InputError, match="monotone_range"):
        polyfit_casadi(x, x, 2, monotone_range=(0.0, np.nan))
    with pytest.raises(InputError, match="n_monotone"):
        polyfit_casadi(x, x, 2, monotone_range=(0.0, 1.0), n_monotone=1)


def test_fit_elastic_errors():
    F = np.linspace(0, 300, 30)
    with pytest.raises(InputError, match="reaches elongation 1 only"):
        fit_elastic(F, F / 300.0)  # only to 100 %: would extrapolate to 200 %
    with pytest.raises(InputError, match="force_N = -1 in row 0 is negative"):
        fit_elastic(np.r_[-1.0, F[1:]], np.linspace(0, 2.5, 30))
    with pytest.raises(InputError, match="elongation is not monotone"):
        fit_elastic(F, np.r_[np.linspace(0, 2.5, 29), 2.4])


def test_moment_arm_fit_on_reference_design(reference_design):
    """The eq. 6 form fit of the exact reference table meets RMS <= 0.5 mm, max <= 1.5 mm."""
    d = reference_design
    fit = fit_moment_arm_poly(d.theta_deg, d.moment_arm_m, degree=5)
    err = np.polyval(fit.coefficients, d.theta_deg) - d.moment_arm_m
    assert fit.rms_error_m == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-9)
    assert fit.max_error_m == pytest.approx(np.max(np.abs(err)), rel=1e-9)
    assert fit.rms_error_m <= 0.5e-3 and fit.max_error_m <= 1.5e-3
    np.testing.assert_allclose(fit.coefficients, np.polyfit(d.theta_deg, d.moment_arm_m, 5), rtol=1e-6, atol=1e-15)
