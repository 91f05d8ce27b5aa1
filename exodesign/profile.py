"""The guiding profile of the semi-rigid chain, eq. 1 of the paper.

In the profile frame (Fig. 2, right) the groove bottom is

.. math::

    f(x) = b \\sqrt{1 - (x + x_e)^2 / a^2} - y_e,   x_b \\le x \\le 0      (ellipse, A..B)
    f(x) = \\sqrt{R^2 - (x + x_c)^2} - y_c,         x_C \\le x < x_b      (circle, B..C)

so the ellipse has centre ``(-xe, -ye)`` and semi-axes ``a`` (along x) and
``b`` (along y), and the circle centre ``(-xc, -yc)`` and radius ``R``. The chain
starts at A (x = 0), changes from ellipse to circle at B (x = x_b) and ends at
C (x = x_C). Both pieces are upper halves, so the profile is traversed
counter-clockwise from A to C. All values in metres.

Note the name clash inherited from the paper: ``xc`` is the circle's centre
constant, ``x_c`` the x of the chain end C.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from .checks import InputError, check_positive, check_real_fields, require_keys
from .conic import ConicArc

__all__ = ["ChainProfile", "PAPER_TABLE_I"]

#: Table I of the paper (rounded to 3 significant digits), with B and C of Fig. 2 [m].
PAPER_TABLE_I = dict(xc=0.107, yc=-0.076, R=0.09, xe=0.125, ye=-0.015, a=0.125, b=0.165, x_b=-0.034, x_c=-0.171)


@dataclass(frozen=True)
class ChainProfile:
    """Constants of eq. 1 [m].

    Parameters
    ----------
    xc, yc : float, minus the circle centre, ``centre = (-xc, -yc)`` [m]
    R : float, circle radius [m], > 0
    xe, ye : float, minus the ellipse centre, ``centre = (-xe, -ye)`` [m]
    a, b : float, ellipse semi-axes along x and y [m], > 0
    x_b : float, x of the ellipse-to-circle transition B [m], ``x_c < x_b < 0``
    x_c : float, x of the chain end C [m]

    Raises
    ------
    InputError
        If a constant is not finite, a radius or axis is not positive, the
        domain is empty, or a square root of eq. 1 is negative on its domain.
    """

    xc: float
    yc: float
    R: float
    xe: float
    ye: float
    a: float
    b: float
    x_b: float
    x_c: float

    def __post_init__(self):
        check_real_fields(self, "profile")
        for name in ("R", "a", "b"):
            check_positive(f"profile.{name}", getattr(self, name), "m")
        if not self.x_b < 0.0:
            raise InputError(f"profile.x_b = {self.x_b:g} m must be < 0 (B lies beyond A at x = 0)")
        if not self.x_c < self.x_b:
            raise InputError(f"profile.x_c = {self.x_c:g} m must be < x_b = {self.x_b:g} m")
        tol = 1e-12
        # the radicands are concave in x, so checking both ends of each domain suffices
        for x in (self.x_b, 0.0):
            if abs(x + self.xe) > self.a * (1 + tol):
                raise InputError(
                    f"profile.xe = {self.xe:g} m makes the ellipse of eq. 1 complex at x = {x:g} m: "
                    f"need |x + xe| <= a = {self.a:g} m on [{self.x_b:g}, 0]"
                )
        for x in (self.x_c, self.x_b):
            if abs(x + self.xc) > self.R * (1 + tol):
                raise InputError(
                    f"profile.xc = {self.xc:g} m makes the circle of eq. 1 complex at x = {x:g} m: "
                    f"need |x + xc| <= R = {self.R:g} m on [{self.x_c:g}, {self.x_b:g}]"
                )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls) -> "ChainProfile":
        """Table I of the paper with ``x_b = -0.034`` m and ``x_c = -0.171`` m."""
        return cls(**PAPER_TABLE_I)

    @classmethod
    def from_dict(cls, d: dict) -> "ChainProfile":
        """Build from a mapping with the nine field names (values in metres)."""
        return cls(**require_keys(d, [f.name for f in fields(cls)], "profile"))

    def to_dict(self) -> dict:
        """The nine constants as a plain dict [m]."""
        return asdict(self)

    def scaled(self, k: float) -> "ChainProfile":
        """The profile scaled uniformly by ``k`` about the profile-frame origin (A's x)."""
        k = check_positive("k", k)
        return ChainProfile(**{n: v * k for n, v in self.to_dict().items()})

    # ------------------------------------------------------------------ pieces
    @property
    def ellipse_arc(self) -> ConicArc:
        """The ellipse piece A..B as a counter-clockwise arc in the profile frame."""
        return ConicArc(-self.xe, -self.ye, self.a, self.b, self._t_ell(0.0), self._t_ell(self.x_b))

    @property
    def circle_arc(self) -> ConicArc:
        """The circle piece B..C as a counter-clockwise arc in the profile frame."""
        return ConicArc(-self.xc, -self.yc, self.R, self.R, self._t_circ(self.x_b), self._t_circ(self.x_c))

    def _t_ell(self, x):
        return np.arccos(np.clip((np.asarray(x, dtype=float) + self.xe) / self.a, -1.0, 1.0))

    def _t_circ(self, x):
        return np.arccos(np.clip((np.asarray(x, dtype=float) + self.xc) / self.R, -1.0, 1.0))

    def _check_x(self, x):
        x = np.asarray(x, dtype=float)
        tol = 1e-12
        bad = ~((x >= self.x_c - tol) & (x <= tol))
        if np.any(bad):
            v = x[bad].flat[0] if x.ndim else float(x)
            raise InputError(f"x = {v:g} m is outside the profile domain [{self.x_c:g}, 0] m")
        return x

    # ------------------------------------------------------------------ eq. 1
    def ellipse_y(self, x):
        """Ellipse branch of eq. 1 at ``x`` [m] (no domain check beyond realness)."""
        x = np.asarray(x, dtype=float)
        return self.b * np.sqrt(np.clip(1.0 - ((x + self.xe) / self.a) ** 2, 0.0, None)) - self.ye

    def circle_y(self, x):
        """Circle branch of eq. 1 at ``x`` [m]."""
        x = np.asarray(x, dtype=float)
        return np.sqrt(np.clip(self.R**2 - (x + self.xc) ** 2, 0.0, None)) - self.yc

    def y(self, x):
        """Groove height f(x) of eq. 1.

        Parameters
        ----------
        x : (...) float, profile-frame x in ``[x_c, 0]`` [m]

        Returns
        -------
        (...) float, f(x) [m]; the ellipse branch on ``[x_b, 0]``, the circle on ``[x_c, x_b)``.
        """
        x = self._check_x(x)
        return np.where(x >= self.x_b, self.ellipse_y(x), self.circle_y(x))

    def slope(self, x):
        """df/dx of eq. 1 [m/m] at ``x`` in ``[x_c, 0]``; ``-inf``/``inf`` where the tangent is vertical.

        At the vertex of the ellipse (``x + xe = a``, point A for Table I) the
        slope is minus infinity: the tendon leaves A straight down the shank.
        """
        x = self._check_x(x)
        ue = x + self.xe
        uc = x + self.xc
        with np.errstate(divide="ignore", invalid="ignore"):
            se = -self.b * ue / (self.a**2 * np.sqrt(np.clip(1.0 - (ue / self.a) ** 2, 0.0, None)))
            sc = -uc / np.sqrt(np.clip(self.R**2 - uc**2, 0.0, None))
        return np.where(x >= self.x_b, se, sc)

    @property
    def A(self) -> np.ndarray:
        """(2,) chain start A = (0, f(0)) [m]."""
        return np.array([0.0, float(self.ellipse_y(0.0))])

    @property
    def B(self) -> np.ndarray:
        """(2,) transition B on the ellipse, (x_b, f(x_b)) [m] (eq. 1 assigns x_b to the ellipse)."""
        return np.array([self.x_b, float(self.ellipse_y(self.x_b))])

    @property
    def B_circle(self) -> np.ndarray:
        """(2,) the circle's end at x_b [m]; differs from :attr:`B` by :attr:`c0_gap`."""
        return np.array([self.x_b, float(self.circle_y(self.x_b))])

    @property
    def C(self) -> np.ndarray:
        """(2,) chain end C = (x_c, f(x_c)) [m]."""
        return np.array([self.x_c, float(self.circle_y(self.x_c))])

    @property
    def c0_gap(self) -> float:
        """Height of the circle above the ellipse at x_b [m] (0 for a C0-continuous profile)."""
        return float(self.circle_y(self.x_b) - self.ellipse_y(self.x_b))

    @property
    def slope_jump(self) -> float:
        """Circle slope minus ellipse slope at x_b [m/m] (0 for a C1-continuous profile)."""
        ue, uc = self.x_b + self.xe, self.x_b + self.xc
        se = -self.b * ue / (self.a**2 * math.sqrt(max(1.0 - (ue / self.a) ** 2, 0.0)))
        sc = -uc / math.sqrt(max(self.R**2 - uc**2, 0.0))
        return sc - se

    def arc_length_to_A(self, x):
        """Length along the eq. 1 curve from ``x`` back to A [m].

        The C0 gap at B is not counted (it is a step across the groove, not a
        length along it); the taut tendon's length over a discontinuous
        profile is :func:`exodesign.routing.path_length`.

        Parameters
        ----------
        x : (...) float, in ``[x_c, 0]`` [m]
        """
        x = self._check_x(x)
        e, c = self.ellipse_arc, self.circle_arc
        on_e = x >= self.x_b
        le = e.length_from_start(np.where(on_e, self._t_ell(x), e.t1))
        lc = np.where(on_e, 0.0, c.length_from_start(self._t_circ(np.minimum(x, self.x_b))))
        return le + lc

    @property
    def length(self) -> float:
        """Curve length A..C [m] (sum of the two arcs)."""
        return float(self.arc_length_to_A(self.x_c))

    def points(self, n: int = 200) -> np.ndarray:
        """(n, 2) points of eq. 1 from A to C, evenly spaced in x [m]."""
        x = np.linspace(0.0, self.x_c, int(n))
        return np.stack([x, self.y(x)], axis=-1)

    def summary(self) -> str:
        """A Table I style text table of the constants [m] and the points A, B, C."""
        d = self.to_dict()
        head = " ".join(f"{k:>8s}" for k in ("xc", "yc", "R", "xe", "ye", "a", "b"))
        vals = " ".join(f"{d[k]:8.4f}" for k in ("xc", "yc", "R", "xe", "ye", "a", "b"))
        pts = "  ".join(f"{n}({p[0]:+.4f}, {p[1]:+.4f})" for n, p in (("A", self.A), ("B", self.B), ("C", self.C)))
        return (
            f"          circle                 ellipse\n{head}\n{vals}   [m]\n{pts} m\n"
            f"C0 gap at B: {self.c0_gap * 1e3:+.3f} mm   slope jump at B: {self.slope_jump:+.4f}"
        )
