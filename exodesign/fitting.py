"""Least-squares polynomial fits solved with CasADi: the moment arm (eq. 6) and the elastic belt (eq. 8).

Two public fits and the generic solver they share:

* :func:`fit_moment_arm_poly` -- the eq. 6 form: the moment arm as a polynomial
  in the knee flexion angle **in degrees**, highest power first, degree 5 by
  default. The result reports its own RMS and maximum error on the data.
* :func:`fit_elastic` -- the eq. 8 form: the belt elongation ``Y(F)`` as a
  polynomial in the force [N] with no constant term (``Y(0) = 0``) and
  ``dY/dF >= min_slope`` enforced at dense points of its working range, so that
  it has a monotone inverse ``F(Y)``. Returns an
  :class:`exodesign.elastic.ElasticElement`.
* :func:`polyfit_casadi` -- the solver: ``min ||V c - y||^2`` over the
  coefficients ``c``, optionally without the constant term and with
  ``p'(x_j) >= min_slope`` at ``n_monotone`` points, posed as a CasADi
  ``Opti`` problem and solved by IPOPT (exact Hessian; an unconstrained fit is
  one Newton step). :func:`fit_monotone_through_origin` is its shorthand.

Conditioning. The raw Vandermonde matrix of degrees up to 145 has a condition
number beyond 1e20, so the problem is solved in the scaled variable
``u = x / max|x|`` with unit-norm columns (as :func:`numpy.polyfit` does) and
the scaled data ``y / max|y|``; the coefficients are mapped back to the raw
power basis at the end. Without constraints the result equals
``numpy.polyfit`` to rounding (the independent check in the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import InputError, check_real, warn_convergence
from .elastic import TYPE1_L0_M, ElasticElement, check_tensile_data
from .paper import PAPER_EQ6_DEG

__all__ = [
    "PolyFit",
    "MomentArmFit",
    "polyfit_casadi",
    "fit_monotone_through_origin",
    "fit_moment_arm_poly",
    "fit_elastic",
    "PAPER_EQ6_DEG",
]



_MAX_DEGREE = 10


@dataclass(frozen=True)
class PolyFit:
    """A fitted polynomial ``p(x) = sum c_i x^(deg - i)`` (:func:`numpy.polyval` order).

    Attributes
    ----------
    coefficients : (degree + 1,) float, highest power first; the last is 0 for a fit through the origin
    rms_error : float, RMS of ``p(x) - y`` over the data [unit of y]
    max_error : float, max ``|p(x) - y|`` over the data [unit of y]
    min_slope : float, min of ``p'`` over the monotone check points (NaN-free; ``inf`` if unconstrained
        and not checked) [unit of y / unit of x]
    success : bool, the solver reported convergence
    status : str, the solver's return status
    iterations : int, solver iterations
    """

    coefficients: np.ndarray
    rms_error: float
    max_error: float
    min_slope: float
    success: bool
    status: str
    iterations: int

    def __call__(self, x):
        """Evaluate the polynomial at ``x`` (any shape)."""
        return np.polyval(self.coefficients, np.asarray(x, dtype=float))


@dataclass(frozen=True)
class MomentArmFit:
    """Eq. 6 form of the moment arm: ``L_a(theta_deg)``, argument in degrees.

    Attributes
    ----------
    coefficients : (degree + 1,) float, [m / deg^k], highest power first (as in eq. 6)
    rms_error_m : float, RMS error of the fit on its data [m]
    max_error_m : float, max absolute error of the fit on its data [m]
    theta_range_deg : (2,) float, range of the fitted data [deg]
    success : bool, the solver reported convergence
    """

    coefficients: np.ndarray
    rms_error_m: float
    max_error_m: float
    theta_range_deg: tuple
    success: bool

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    def __call__(self, theta_deg):
        """Moment arm [m] at ``theta_deg`` (any shape) [deg]."""
        return np.polyval(self.coefficients, np.asarray(theta_deg, dtype=float))


def _check_xy(x, y, degree: int, through_origin: bool, names=("x", "y")):
    xn, yn = names
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or not 1 <= degree <= _MAX_DEGREE:
        raise InputError(f"degree = {degree!r} must be an integer in [1, {_MAX_DEGREE}]")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or y.shape != x.shape:
        raise InputError(f"{xn} and {yn} must be 1-D arrays of equal length, got shapes {x.shape} and {y.shape}")
    for name, v in ((xn, x), (yn, y)):
        if not np.all(np.isfinite(v)):
            raise InputError(f"{name} has {int(np.sum(~np.isfinite(v)))} non-finite entries (NaN or inf)")
    n_coef = degree + (0 if through_origin else 1)
    if len(np.unique(x)) < n_coef:
        raise InputError(
            f"{xn} has {len(np.unique(x))} distinct values; a degree-{degree} fit needs at least {n_coef}"
        )
    return x, y


def polyfit_casadi(
    x,
    y,
    degree: int,
    *,
    through_origin: bool = False,
    monotone_range=None,
    n_monotone: int = 400,
    min_slope: float = 0.0,
    tol: float = 1e-12,
) -> PolyFit:
    """Least-squares polynomial fit with CasADi Opti / IPOPT.

    Parameters
    ----------
    x, y : (n,) float, data
    degree : int, polynomial degree in [1, 10]
    through_origin : bool, fix the constant term to 0
    monotone_range : (2,) float or None, if given enforce ``p'(x) >= min_slope`` at
        ``n_monotone`` evenly spaced points of this closed interval
    n_monotone : int, number of constraint points (>= 2)
    min_slope : float, lower bound of the derivative at the constraint points
    tol : float, IPOPT tolerance

    Returns
    -------
    PolyFit

    Raises
    ------
    InputError
        On mismatched or non-finite data, too few distinct x, a bad degree or range.
    """
    import casadi as ca

    x, y = _check_xy(x, y, degree, through_origin)
    min_slope = check_real("min_slope", min_slope)
    powers = np.arange(1 if through_origin else 0, degree + 1)
    xs = float(np.max(np.abs(x)))
    ys = float(np.max(np.abs(y))) or 1.0
    u = x / xs
    V = u[:, None] ** powers[None, :]
    cn = np.linalg.norm(V, axis=0)
    V = V / cn
    opti = ca.Opti()
    z = opti.variable(len(powers))
    r = ca.mtimes(ca.DM(V), z) - ca.DM(y / ys)
    opti.minimize(ca.sumsqr(r))
    xm = None
    if monotone_range is not None:
        rng = np.asarray(monotone_range, dtype=float).ravel()
        if rng.size != 2 or not np.all(np.isfinite(rng)) or not rng[0] < rng[1]:
            raise InputError(f"monotone_range = {monotone_range!r} must be finite (lo, hi) with lo < hi")
        lo, hi = float(rng[0]), float(rng[1])
        if isinstance(n_monotone, bool) or not isinstance(n_monotone, (int, np.integer)) or n_monotone < 2:
            raise InputError(f"n_monotone = {n_monotone!r} must be an integer >= 2")
        xm = np.linspace(lo, hi, int(n_monotone))
        um = xm / xs
        # d/dx of sum z_k u^k / cn_k = sum z_k k u^(k-1) / (cn_k xs); in units of y: times ys
        G = np.where(powers > 0, powers * um[:, None] ** np.maximum(powers - 1, 0), 0.0) / cn
        opti.subject_to(ca.mtimes(ca.DM(G), z) >= min_slope * xs / ys)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": tol})
    try:
        sol = opti.solve()
        zv = np.atleast_1d(np.asarray(sol.value(z), dtype=float)).ravel()
        stats = sol.stats()
    except RuntimeError:  # not converged: keep the last iterate, report failure
        zv = np.atleast_1d(np.asarray(opti.debug.value(z), dtype=float)).ravel()
        stats = opti.stats()
    c_pow = zv / cn / xs**powers * ys  # coefficient of x^k, k in powers
    coef = np.zeros(degree + 1)
    coef[degree - powers] = c_pow
    res = np.polyval(coef, x) - y
    if xm is not None:
        slope = float(np.min(np.polyval(np.polyder(coef), xm)))
    else:
        slope = math.inf
    ok = bool(stats.get("success", False))
    if not ok:
        warn_convergence(f"polynomial fit did not converge: {stats.get('return_status', '')}")
    return PolyFit(
        coefficients=coef,
        rms_error=float(np.sqrt(np.mean(res**2))),
        max_error=float(np.max(np.abs(res))),
        min_slope=slope,
        success=ok,
        status=str(stats.get("return_status", "")),
        iterations=int(stats.get("iter_count", -1)),
    )


def fit_monotone_through_origin(x, y, degree: int = 5, *, x_range=None, n_monotone: int = 400,
                                min_slope: float = 0.0) -> PolyFit:
    """Fit ``p(x)`` with ``p(0) = 0`` and ``p' >= min_slope`` on ``x_range`` (default ``[min(x, 0), max x]``).

    Parameters
    ----------
    x, y : (n,) float, data
    degree : int, polynomial degree in [1, 10]
    x_range : (2,) float or None, working range where monotonicity is enforced
    n_monotone : int, constraint points on the range
    min_slope : float, lower bound of ``p'`` at the constraint points

    Returns
    -------
    PolyFit
    """
    x, y = _check_xy(x, y, degree, True)
    if x_range is None:
        x_range = (min(0.0, float(x.min())), float(x.max()))
    return polyfit_casadi(x, y, degree, through_origin=True, monotone_range=x_range,
                          n_monotone=n_monotone, min_slope=min_slope)


def fit_moment_arm_poly(theta_deg, moment_arm_m, degree: int = 5) -> MomentArmFit:
    """Fit the eq. 6 form ``L_a(theta_deg)`` to a moment-arm table.

    Parameters
    ----------
    theta_deg : (n,) float, knee flexion [deg] (degrees, as in the paper's eq. 6)
    moment_arm_m : (n,) float, moment arm [m]
    degree : int, polynomial degree (5 as in eq. 6)

    Returns
    -------
    MomentArmFit
        Coefficients highest power first; evaluate with ``numpy.polyval(fit.coefficients, theta_deg)``.

    Raises
    ------
    InputError
        On mismatched, non-finite or too few data, or a bad degree.
    """
    th, la = _check_xy(theta_deg, moment_arm_m, degree, False, names=("theta_deg", "moment_arm_m"))
    f = polyfit_casadi(th, la, degree)
    return MomentArmFit(
        coefficients=f.coefficients,
        rms_error_m=f.rms_error,
        max_error_m=f.max_error,
        theta_range_deg=(float(th.min()), float(th.max())),
        success=f.success,
    )


def fit_elastic(force_N, elongation, degree: int = 5, *, name: str = "fitted belt", l0_m: float = TYPE1_L0_M,
                max_elongation: float = 2.0, force_range_N=None, n_monotone: int = 400):
    """Fit the eq. 8 form ``Y(F)`` to tensile data: through the origin, monotone on the working range.

    Parameters
    ----------
    force_N : (n,) float, tension [N], >= 0
    elongation : (n,) float, elongation as a fraction of ``l0_m`` (2.0 = 200 %), >= 0
    degree : int, polynomial degree (5 as in eq. 8)
    name : str, element name
    l0_m : float, unstretched length of the element [m] (default 55 mm, see :mod:`exodesign.elastic`)
    max_elongation : float, working limit of the elongation (fraction; default 2.0 = 200 %)
    force_range_N : (2,) float or None, where ``dY/dF > 0`` is enforced (default ``[0, max force]``)
    n_monotone : int, constraint points on that range

    Returns
    -------
    element : ElasticElement
    fit : PolyFit, with the fit's RMS and max elongation error (fraction) on the data

    Raises
    ------
    InputError
        On bad data (see :func:`exodesign.elastic.check_tensile_data`), data that does not
        reach ``max_elongation``, or a fitted polynomial that does not reach it monotonically.
    """
    F, Y = check_tensile_data(force_N, elongation)
    max_elongation = check_real("max_elongation", max_elongation)
    if Y.max() < max_elongation:
        raise InputError(
            f"tensile data reaches elongation {Y.max():g} only, below max_elongation = {max_elongation:g}; "
            "the fit would extrapolate: measure up to the working limit or lower max_elongation"
        )
    if force_range_N is None:
        force_range_N = (0.0, float(F.max()))
    # a strictly positive floor on the slope keeps the inverse F(Y) well defined
    floor = 1e-6 * float(Y.max() / F.max()) if F.max() > 0 else 0.0
    fit = fit_monotone_through_origin(F, Y, degree, x_range=force_range_N, n_monotone=n_monotone, min_slope=floor)
    coef = fit.coefficients.copy()
    coef[-1] = 0.0
    element = ElasticElement(name=name, l0_m=l0_m, max_elongation=max_elongation,
                             elongation_poly_N=tuple(float(c) for c in coef))
    return element, fit
