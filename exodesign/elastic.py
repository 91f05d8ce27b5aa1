"""The series elastic element (eq. 8): belt model, tensile data, force inverse and capacity checks.

Units of eq. 8. The paper's fit of the Type-1 rubber belt,

.. math::

    Y(F) = 2.803e{-12} F^5 - 2.291e{-9} F^4 + 5.882e{-7} F^3 - 3.83e{-5} F^2 + 3.674e{-3} F,

gives ``Y(323.9 N) = 1.94`` and ``Y(400 N) = 3.04``. ``Y`` is the elongation as a
**fraction** of the unstretched length ``l0`` (2.0 = 200 %), not a percentage:
the text gives the belt's recommended range as 0-200 % and the working limit
"Y_max = 200 %", and the 323.9 N design force lands at 194 % -- just inside it;
eq. 17, ``theta_ff = Y(F) l0 / R_p``, is an angle only if ``Y l0`` is a length,
i.e. ``Y`` dimensionless; read as percent, the belt would stretch 1.7 mm at
400 N (3 % of 55 mm), which no 0-200 % rubber belt does. So here elongation is
always a fraction and ``max_elongation = 2.0``.

Unstretched length. Section IV-A gives ``l0 = 55 mm`` for the Type-3 belt on
the testbed; the paper gives none for Type-1. We assume the same 55 mm
(:data:`TYPE1_L0_M`), since both belts fit the same calf attachment; pass
your own ``l0_m`` for a measured belt.

Shipped data. ``exodesign/data/belt_type1_eq8.csv`` holds samples of eq. 8
(0-400 N, 5 N steps, where eq. 8 is monotone) -- samples of the paper's fit,
not measurements. Users bring their own measured CSVs (:func:`load_tensile_csv`)
and fit them with :func:`exodesign.fitting.fit_elastic`.

Checks. :func:`max_assist_torque` is ``F(Y_max) L_a(theta)``; for the paper's
design (eq. 6 at 145 deg, ``L_a = 0.1190 m``, and ``F(2.0) = 332.6 N``) it is
39.6 N m, 4.2 % above the paper's "up to 38 N m at KFA 145 deg".
:func:`tendon_travel` adds the tendon path-length change over the knee range
to the belt's extension and converts it to a rotation of the actuator pulley
(``R_p = 22.5 mm``, the 45 mm pulley of section IV).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .checks import InputError, InputTypeError, check_array_range, check_positive, check_range, check_real

__all__ = [
    "ElasticElement",
    "TendonTravel",
    "PAPER_EQ8_N",
    "TYPE1_L0_M",
    "PULLEY_RADIUS_M",
    "type1_belt",
    "type1_samples",
    "check_tensile_data",
    "load_tensile_csv",
    "max_assist_torque",
    "tendon_travel",
]

#: Eq. 8 of the paper: elongation (fraction of l0) against tension [N], highest power first.
PAPER_EQ8_N = (2.803e-12, -2.291e-9, 5.882e-7, -3.83e-5, 3.674e-3, 0.0)
#: Assumed unstretched length of the Type-1 belt [m] (the paper states 55 mm for Type-3).
TYPE1_L0_M = 0.055
#: Actuator output pulley radius (45 mm diameter, section IV) [m].
PULLEY_RADIUS_M = 0.0225

_N_GRID = 4097  # points of the dense inverse table


@dataclass(frozen=True)
class ElasticElement:
    """An elastic element in series with the tendon, modelled by eq. 8.

    Parameters
    ----------
    name : str
    l0_m : float, unstretched length [m], in [1e-6, 1]
    max_elongation : float, working limit of the elongation, fraction of l0 (2.0 = 200 %), in (0, 10]
    elongation_poly_N : (k,) float, ``Y(F)`` coefficients, highest power first, argument in N;
        the constant term must be 0 and ``Y`` must rise strictly from 0 to ``max_elongation``

    Raises
    ------
    InputError
        If a value is out of range, the polynomial does not pass through the origin, never
        reaches ``max_elongation`` for F > 0, or is not strictly increasing up to it.
    """

    name: str
    l0_m: float
    max_elongation: float
    elongation_poly_N: tuple

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputTypeError(f"elastic.name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "l0_m", check_range("elastic.l0_m", self.l0_m, 1e-6, 1.0, "m"))
        ymax = check_range("elastic.max_elongation", self.max_elongation, 0.0, 10.0)
        if ymax <= 0.0:
            raise InputError(f"elastic.max_elongation = {ymax:g} must be > 0 (a fraction, 2.0 = 200 %)")
        object.__setattr__(self, "max_elongation", ymax)
        if isinstance(self.elongation_poly_N, (str, bytes, dict)) or not hasattr(self.elongation_poly_N, "__iter__"):
            raise InputTypeError(
                f"elastic.elongation_poly_N must be a sequence of numbers, got {self.elongation_poly_N!r}")
        coef = tuple(check_real(f"elastic.elongation_poly_N[{i}]", c) for i, c in enumerate(self.elongation_poly_N))
        if len(coef) < 2 or not all(math.isfinite(c) for c in coef):
            raise InputError(f"elastic.elongation_poly_N = {coef} must have >= 2 finite coefficients")
        if coef[-1] != 0.0:
            raise InputError(f"elastic.elongation_poly_N constant term = {coef[-1]:g} must be 0 (Y(0) = 0)")
        object.__setattr__(self, "elongation_poly_N", coef)
        fmax = _first_crossing(np.array(coef), ymax)
        if fmax is None:
            raise InputError(
                f"elastic.elongation_poly_N never reaches max_elongation = {ymax:g} for F > 0 "
                "while increasing; the belt model is not monotone on its working range"
            )
        f = np.linspace(0.0, fmax, _N_GRID)
        y = np.polyval(coef, f)
        dy = np.polyval(np.polyder(coef), f)
        if np.any(dy[1:] <= 0.0) or np.any(np.diff(y) <= 0.0):
            bad = float(f[1:][dy[1:] <= 0.0][0]) if np.any(dy[1:] <= 0.0) else float(f[1:][np.diff(y) <= 0][0])
            raise InputError(
                f"elastic.elongation_poly_N is not increasing at F = {bad:.3f} N, inside the working range "
                f"[0, {fmax:.3f}] N (up to max_elongation = {ymax:g})"
            )
        self.__dict__["_grid"] = (f, y)  # frozen: cache outside the fields

    # ------------------------------------------------------------------ derived
    @property
    def force_max_N(self) -> float:
        """Force at ``max_elongation`` [N]: the belt's capacity."""
        return float(self.__dict__["_grid"][0][-1])

    def elongation(self, force_N):
        """Elongation ``Y(F)`` (fraction of l0) at ``force_N``.

        Parameters
        ----------
        force_N : (...) float, tension [N], in ``[0, force_max_N]``

        Returns
        -------
        (...) float, elongation [fraction]
        """
        F = check_array_range("force_N", force_N, 0.0, self.force_max_N * (1 + 1e-12), "N")
        return np.polyval(self.elongation_poly_N, F)

    def extension_m(self, force_N):
        """Belt extension ``Y(F) l0`` [m] at ``force_N`` (...) [N]."""
        return self.elongation(force_N) * self.l0_m

    def force(self, elongation):
        """Tension ``F(Y)`` [N], the inverse of eq. 8, at ``elongation`` (fraction of l0).

        A dense table gives the bracket and start, safeguarded Newton steps on the
        polynomial polish it to ~1e-12 relative.

        Parameters
        ----------
        elongation : (...) float, in ``[0, max_elongation]``

        Returns
        -------
        (...) float, tension [N]

        Raises
        ------
        InputError
            If an elongation is NaN or outside ``[0, max_elongation]``.
        """
        Y = check_array_range("elongation", elongation, 0.0, self.max_elongation * (1 + 1e-12))
        Y = np.minimum(Y, self.max_elongation)
        fg, yg = self.__dict__["_grid"]
        i = np.clip(np.searchsorted(yg, Y), 1, len(yg) - 1)
        lo, hi = fg[i - 1], fg[i]
        F = np.interp(Y, yg, fg)
        c = np.asarray(self.elongation_poly_N)
        dc = np.polyder(c)
        for _ in range(30):
            step = (np.polyval(c, F) - Y) / np.polyval(dc, F)
            Fn = np.clip(F - step, lo, hi)
            done = np.max(np.abs(Fn - F), initial=0.0) <= 1e-13 * self.force_max_N
            F = Fn
            if done:
                break
        return F

    def to_dict(self) -> dict:
        """The ``elastic`` group of the design record."""
        return {"name": self.name, "l0_m": self.l0_m, "max_elongation": self.max_elongation,
                "elongation_poly_N": list(self.elongation_poly_N)}

    @classmethod
    def from_dict(cls, d: dict) -> "ElasticElement":
        missing = [k for k in ("name", "l0_m", "max_elongation", "elongation_poly_N") if k not in d]
        if missing:
            raise InputError(f"elastic is missing fields {missing}")
        return cls(d["name"], d["l0_m"], d["max_elongation"], tuple(d["elongation_poly_N"]))


def _first_crossing(coef: np.ndarray, level: float):
    """Smallest F > 0 with ``p(F) = level`` (polished root of ``p - level``), or None."""
    c = coef.copy()
    c[-1] -= level
    roots = np.roots(c)
    real = roots[(np.abs(roots.imag) <= 1e-7 * np.maximum(np.abs(roots), 1.0)) & (roots.real > 0)].real
    if real.size == 0:
        return None
    F = float(real.min())
    dc = np.polyder(coef)
    for _ in range(8):  # polish (eigenvalue roots are good to ~1e-10 relative)
        d = float(np.polyval(dc, F))
        if d == 0.0:
            break
        F -= float(np.polyval(c, F)) / d
    return F if F > 0 else None


def type1_belt() -> ElasticElement:
    """The paper's Type-1 rubber belt: eq. 8, ``l0`` = :data:`TYPE1_L0_M` (assumed), ``Y_max`` = 200 %."""
    return ElasticElement("Type-1 rubber belt (paper eq. 8)", TYPE1_L0_M, 2.0, PAPER_EQ8_N)


# ---------------------------------------------------------------------------- tensile data
def check_tensile_data(force_N, elongation):
    """Validate tensile-test data and return it as float arrays.

    Parameters
    ----------
    force_N : (n,) float, tension [N], >= 0, strictly increasing
    elongation : (n,) float, elongation as a fraction of l0, >= 0, non-decreasing

    Returns
    -------
    force_N, elongation : (n,) float

    Raises
    ------
    InputError
        On mismatched shapes, fewer than 3 rows, NaN/inf, negative or non-monotone values.
    """
    F = np.asarray(force_N, dtype=float)
    Y = np.asarray(elongation, dtype=float)
    if F.ndim != 1 or F.shape != Y.shape:
        raise InputError(f"force_N and elongation must be 1-D of equal length, got {F.shape} and {Y.shape}")
    if F.size < 3:
        raise InputError(f"tensile data needs at least 3 rows, got {F.size}")
    for name, v in (("force_N", F), ("elongation", Y)):
        bad = ~np.isfinite(v)
        if np.any(bad):
            raise InputError(f"{name} has a non-finite value (NaN or inf) in row {int(np.argmax(bad))}")
        if np.any(v < 0):
            i = int(np.argmax(v < 0))
            raise InputError(f"{name} = {v[i]:g} in row {i} is negative; the valid range is >= 0")
    if np.any(np.diff(F) <= 0):
        i = int(np.argmax(np.diff(F) <= 0)) + 1
        raise InputError(f"force_N is not strictly increasing at row {i} ({F[i - 1]:g} -> {F[i]:g} N)")
    if np.any(np.diff(Y) < 0):
        i = int(np.argmax(np.diff(Y) < 0)) + 1
        raise InputError(f"elongation is not monotone (decreases) at row {i} ({Y[i - 1]:g} -> {Y[i]:g})")
    return F, Y


def _parse_tensile(text: str, source: str):
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{source}: no data (only comments or empty)")
    reader = csv.reader(io.StringIO("\n".join(lines)))
    header = [h.strip() for h in next(reader)]
    if "force_N" not in header:
        raise InputError(f"{source}: missing column 'force_N' (columns: {header})")
    if "elongation" in header:
        ycol, yscale = header.index("elongation"), 1.0
    elif "elongation_percent" in header:
        ycol, yscale = header.index("elongation_percent"), 0.01
    else:
        raise InputError(f"{source}: missing column 'elongation' (fraction) or 'elongation_percent' (columns: {header})")
    fcol = header.index("force_N")
    F, Y = [], []
    for k, row in enumerate(reader, start=2):
        try:
            F.append(float(row[fcol]))
            Y.append(float(row[ycol]) * yscale)
        except (ValueError, IndexError):
            raise InputError(f"{source}: data row {k} is not numeric or is short: {row!r}") from None
    try:
        return check_tensile_data(F, Y)
    except InputError as e:
        raise InputError(f"{source}: {e}") from None


def load_tensile_csv(path):
    """Read a tensile-test CSV: columns ``force_N`` and ``elongation`` (fraction) or ``elongation_percent``.

    Lines starting with ``#`` are comments. Rows must be sorted by strictly increasing force.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    force_N : (n,) float [N]
    elongation : (n,) float, fraction of l0

    Raises
    ------
    InputError
        If the file is missing or unreadable, a column is missing, a value is not numeric,
        NaN, negative, or the data is not monotone.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"tensile data file {str(p)!r} cannot be read: {e.__class__.__name__}") from None
    return _parse_tensile(text, str(p))


def type1_samples():
    """The shipped samples of eq. 8 (``data/belt_type1_eq8.csv``), not measurements.

    Returns
    -------
    force_N : (n,) float [N], 0-400 N
    elongation : (n,) float, fraction of l0
    """
    text = (resources.files("exodesign") / "data" / "belt_type1_eq8.csv").read_text(encoding="utf-8")
    return _parse_tensile(text, "belt_type1_eq8.csv")


# ---------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class TendonTravel:
    """Actuator travel needed for the knee range plus the belt's stretch.

    Attributes
    ----------
    path_change_m : float, max - min of the tendon path length over the knee range [m]
    belt_extension_m : float, belt extension at the elongation used, ``Y l0`` [m]
    total_m : float, their sum [m]
    pulley_rotation_rad : float, ``total_m / R_p`` [rad]
    pulley_rotation_deg : float, the same [deg]
    """

    path_change_m: float
    belt_extension_m: float
    total_m: float
    pulley_rotation_rad: float
    pulley_rotation_deg: float


def _elongation_arg(element: ElasticElement, elongation):
    if elongation is None:
        return element.max_elongation
    return check_range("elongation", elongation, 0.0, element.max_elongation)


def max_assist_torque(element: ElasticElement, moment_arm_m, elongation=None):
    """Largest assistive torque the belt can transmit: ``F(Y_max) L_a`` [N m].

    Parameters
    ----------
    element : ElasticElement
    moment_arm_m : (...) float, moment arm at each knee angle [m]
    elongation : float or None, elongation to use (default ``element.max_elongation``)

    Returns
    -------
    (...) float, torque [N m]
    """
    la = np.asarray(moment_arm_m, dtype=float)
    if not np.all(np.isfinite(la)):
        raise InputError(f"moment_arm_m has {int(np.sum(~np.isfinite(la)))} non-finite entries")
    return element.force(_elongation_arg(element, elongation)) * la


def tendon_travel(path_length_m, element: ElasticElement, *, pulley_radius_m: float = PULLEY_RADIUS_M,
                  elongation=None) -> TendonTravel:
    """Tendon travel over the knee range plus the belt's extension, and the pulley rotation it needs.

    Parameters
    ----------
    path_length_m : (n,) float, tendon path length D..A over the knee range (e.g. 0-145 deg) [m]
    element : ElasticElement
    pulley_radius_m : float, actuator output pulley radius R_p [m] (22.5 mm)
    elongation : float or None, belt elongation to add (default ``element.max_elongation``)

    Returns
    -------
    TendonTravel
    """
    L = np.asarray(path_length_m, dtype=float)
    if L.ndim != 1 or L.size < 2 or not np.all(np.isfinite(L)) or np.any(L <= 0):
        raise InputError(f"path_length_m must be a 1-D array of >= 2 finite positive lengths, got shape {L.shape}")
    rp = check_positive("pulley_radius_m", pulley_radius_m, "m")
    y = _elongation_arg(element, elongation)
    dL = float(L.max() - L.min())
    ext = float(y * element.l0_m)
    tot = dL + ext
    return TendonTravel(dL, ext, tot, tot / rp, math.degrees(tot / rp))
