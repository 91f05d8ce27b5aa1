"""Calibrate the attachment constants c1..c4 to a target moment-arm curve.

The paper publishes Table I and the fitted moment arm (eq. 6) but not c1..c4.
:func:`calibrate_attachment` recovers a physically plausible attachment by
bounded least squares on the exact routing (multistart, since the problem
has several local minima).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .checks import InputError, check_array_range, warn_convergence
from .paper import PAPER_EQ6_DEG
from .profile import ChainProfile
from .routing import THETA_MAX_DEG, THETA_MIN_DEG, Attachment, moment_arm

__all__ = ["CalibrationResult", "calibrate_attachment", "DEFAULT_BOUNDS", "PAPER_EQ6_DEG", "paper_eq6"]


#: Bounds on (c1, c2, c3, c4) [m]: A below the knee centre and in front of it, D on the
#: front of the thigh 0.05-0.45 m above the knee.
DEFAULT_BOUNDS = ((0.0, 0.0, 0.05, 0.0), (0.20, 0.15, 0.45, 0.20))


def paper_eq6(theta_deg):
    """Moment arm of eq. 6 [m] at knee flexion ``theta_deg`` [deg]."""
    return np.polyval(PAPER_EQ6_DEG, np.asarray(theta_deg, dtype=float))


@dataclass(frozen=True)
class CalibrationResult:
    """Result of :func:`calibrate_attachment`.

    Attributes
    ----------
    attachment : Attachment, best fit [m]
    success : bool, the best start converged
    rms_error_m, max_error_m : float, fit error against the target [m]
    n_starts : int, starts tried
    spread_rms_m : (n_starts,) float, final RMS error of every start [m]
    seconds : float, wall time [s]
    """

    attachment: Attachment
    success: bool
    rms_error_m: float
    max_error_m: float
    n_starts: int
    spread_rms_m: np.ndarray
    seconds: float


def calibrate_attachment(
    profile: ChainProfile,
    theta,
    target_moment_arm,
    *,
    bounds=DEFAULT_BOUNDS,
    starts=None,
) -> CalibrationResult:
    """Least-squares fit of c1..c4 so that the exact moment arm matches a target curve.

    Parameters
    ----------
    profile : ChainProfile
    theta : (n,) float, knee flexion [rad]
    target_moment_arm : (n,) float, target moment arm [m]
    bounds : ((4,), (4,)) float, lower and upper bounds on (c1, c2, c3, c4) [m]
    starts : (k, 4) float or None, initial guesses [m]; default a 3x3x2x3 grid in the bounds

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        If the inputs have mismatched shapes, NaN, or theta out of range.
    """
    th = check_array_range("theta", theta, THETA_MIN_DEG, THETA_MAX_DEG, "deg", scale=180 / np.pi)
    tgt = np.asarray(target_moment_arm, dtype=float)
    if th.ndim != 1 or tgt.shape != th.shape or th.size < 4:
        raise InputError(
            f"theta and target_moment_arm must be 1-D of equal length >= 4, got shapes {th.shape} and {tgt.shape}"
        )
    if not np.all(np.isfinite(tgt)):
        raise InputError("target_moment_arm contains NaN or inf")
    lo, hi = (np.asarray(b, dtype=float) for b in bounds)
    if lo.shape != (4,) or hi.shape != (4,) or np.any(lo >= hi):
        raise InputError(f"bounds must be two length-4 sequences with lower < upper, got {bounds!r}")
    if starts is None:
        frac = [(0.25, 0.5, 0.75), (0.3, 0.5, 0.7), (0.4, 0.9), (0.2, 0.45, 0.7)]
        starts = [lo + (hi - lo) * np.array(f) for f in itertools.product(*frac)]
    penalty = np.full(th.shape, 1.0)  # 1 m error where D enters the profile: far worse than any fit

    def residual(c):
        try:
            return moment_arm(profile, Attachment(*c), th) - tgt
        except InputError:
            return penalty

    t0 = time.perf_counter()
    best, rms_all = None, []
    for x0 in starts:
        r = least_squares(residual, np.clip(x0, lo, hi), bounds=(lo, hi), x_scale=0.01, xtol=1e-12, ftol=1e-12)
        rms = float(np.sqrt(np.mean(r.fun**2)))
        rms_all.append(rms)
        if best is None or rms < best[0]:
            best = (rms, r)
    rms, r = best
    if not r.success:
        warn_convergence(f"attachment calibration did not converge: {r.message}")
    return CalibrationResult(
        attachment=Attachment(*map(float, r.x)),
        success=bool(r.success),
        rms_error_m=rms,
        max_error_m=float(np.max(np.abs(r.fun))),
        n_starts=len(starts),
        spread_rms_m=np.array(rms_all),
        seconds=time.perf_counter() - t0,
    )
