"""Per-subject optimization of the chain profile and attachment (CasADi Opti + IPOPT).

Parametrisation (C0 and C1 at B hold by construction)
-----------------------------------------------------
``z = (a, b, t_B, R, dt_C, c1, c2, c3, c4)`` [m, rad]:

* the ellipse has semi-axes ``a`` (x) and ``b`` (y) and its vertex at A, so
  ``xe = a`` and the tendon leaves A straight down the shank;
* B is the ellipse point at parameter ``t_B``; the circle of radius ``R`` has
  its centre at ``B - R n_B`` (``n_B`` the ellipse's unit normal at B), so the
  two pieces share B and its tangent;
* C is the circle point ``dt_C`` further on (parameter ``t_Bc + dt_C <= pi``);
* ``ye`` is fixed (it enters only through ``ye + c1``, as ``yc`` does through
  the construction); ``c1..c4`` place A and D (eqs. 2-3).

Problem
-------
On a knee-flexion grid (0-145 deg, 5 deg steps by default) with the demand
``tau(KFA)`` = the largest per-leg knee torque over the posture envelope
(:func:`exodesign.sizing.evaluate.demand_curve`, ``postures``, default
``"lifting"``) times the assistance level P::

    minimise   F_peak + w_mean * mean_i F_i + w_travel * travel / R_p
               (F_i = P tau_i / L_a(KFA_i); all terms in N, see ``objective_terms``)
    subject to F_i <= F_peak,  L_a >= 20 mm,
               the free tendon D-E (6 points along it) >= margin from every tissue primitive, and
                   its end E, the chain's leading point, >= margin + the chain body's depth;
               E's outer surface <= protrusion limit from the skin under it (the ray along the
                   chain's inward normal, :func:`exodesign.tissue.skin_distance_along_ca`);
               D on the thigh cuff: margin <= its distance from the thigh <= standoff_max;
               A below the knee centre; the chain fully formed (E at C) at 145 deg, where
                   every chain sample clears the tissue with its body and keeps within the
                   protrusion limit;
               optionally F_i <= F_capacity (``require_assist``) and travel <= travel_max;
               z in the subject's design space (:meth:`DesignSpace.for_subject`: A on the shank and
                   D on the thigh cuff in anatomical ranges, the profile's shape in a search box).

Objective terms. ``F_peak`` is what the drive must deliver. The peak alone is
degenerate (a flat moment arm set by the protrusion limit gives it, whatever the
rest of the curve), so the mean force is the secondary term (``mean_weight``,
0.5 by default): of the designs with the same peak, the one needing less force
elsewhere. The tendon travel (the integral of L_a over 0-145 deg plus the belt's
stretch, an actuator limit: 356 mm, 906 deg of the 22.5 mm pulley for the
1.89 m design of exodesign 0.1) is a third term (``travel_weight`` [N per rad of
pulley], 0 by default) or a constraint (``travel_max_m``).

The result lists every design variable that ended on a bound
(``OptimizationResult.on_bounds``, with the bound's kind and source) and every
active constraint with its knee angle and multiplier (``active``).

Why this form. A first version also constrained every formed
chain sample at every angle, switching each on when E passed it; the switches
made IPOPT stall (300 iterations, no convergence). The formed chain comes
nearest to the turning thigh where it meets the tendon, at E, which the tendon
constraint covers; with point-to-capsule distances (smooth almost everywhere)
and a log-sum-exp soft minimum for the skin distance, each solve converges in
about 30 iterations. The 5-deg grid and the sampled chain are then checked
densely (1 deg, every formed chain point, NumPy routing and shapely,
:func:`evaluate_design`); where the dense check exceeds a limit by more than
0.2 mm, the limit is tightened by the excess and the problem re-solved from the
optimum (the margin and limits are Opti parameters, so a re-solve is cheap).

Clearance counts the chain's body: with the default :class:`ChainSection`
(:class:`exodesign.fabrication.ChainGeometry`'s) the element body reaches 9.5 mm below the
groove bottom, and the margin is measured from it. The unformed elements, which
lie along the tendon beyond E, are not modelled.

Multistart from the shipped table of optima (``data/fit_warm_starts.csv``,
interpolated in stature) or the subject-scaled Table I, with seeded
perturbations (the first solve expands the NLP to SX; the other starts run in
forked workers).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .body.postures import posture_limits
from .checks import ConvergenceWarning, InfeasibleDesignError, check_int, check_range
from .elastic import PULLEY_RADIUS_M, ElasticElement, type1_belt
from .human import Subject
from .paper import ACTUATOR_FORCE_N
from .profile import ChainProfile
from .routing import Attachment, moment_arm
from .routing_casadi import SymArc, SymHull, route_on_hull
from .sizing.evaluate import (DENSE_TOL_M, ChainSection, DesignEvaluation, demand_curve, evaluate_design,
                              force_capacity_N)
from .tissue import KneeTissue, knee_tissue, primitive_distances_ca, skin_distance_along_ca

__all__ = [
    "DesignSpace",
    "DESIGN_VARIABLES",
    "D_CUFF_FRACTION",
    "A_SHANK_FRACTION",
    "ChainSection",
    "warm_start_vector",
    "OptimizationResult",
    "StartResult",
    "demand_curve",
    "design_vector_to_profile",
    "scaled_baseline",
    "evaluate_design",
    "DesignEvaluation",
    "optimize_design",
    "ACTUATOR_FORCE_N",
    "required_force_map",
    "pareto_protrusion",
    "ParetoResult",
    "force_capacity_N",
]

_YE = -0.015  # fixed ellipse offset [m] (Table I); only ye + c1 matters
_NO_CAP = 1e9  # [N] force cap when no assistance level is required
_STRAIGHT_RADIUS_M = 1.0  # [m] the ellipse's radius at A beyond which the start counts as straight


#: Names of the design vector's entries (see the module docstring).
DESIGN_VARIABLES = ("a", "b", "t_B", "R", "dt_C", "c1", "c2", "c3", "c4")
#: Where D (the Bowden termination, the thigh cuff's centre) may sit above the knee centre, as
#: fractions of the thigh length (de Leva HJC-KJC). Upper: clear of the hip in 125 deg hip flexion.
#: In that posture the trunk axis is 55 deg from the thigh axis, so the abdomen's front (about
#: 0.10 m in front of the hip joint centre for the mean man) meets the front of the upper thigh
#: (radius thigh circumference / 2 pi, 0.09 m, ANSUR II) at s = (0.10 + 0.09 cos 55) / sin 55
#: = 0.19 m, 0.40 of the 0.46 m thigh, from the hip; a cuff of 0.05 of the thigh length above
#: and below D must end below that: D <= 1 - 0.40 - 0.05 = 0.55 of the thigh above the knee.
#: Lower: the cuff's lower edge above the kneecap's upper pole and the suprapatellar recess,
#: which the quadriceps tendon pulls up to about 0.15-0.20 of the thigh above the knee centre
#: in extension: D >= 0.25 of the thigh.
D_CUFF_FRACTION = (0.25, 0.55)
#: Where A (the chain's start, on the calf module) may sit below the knee centre, as fractions of
#: the shank length (de Leva KJC-AJC): below the joint line and the patellar tendon's insertion
#: at the tibial tuberosity (0.05), and within the calf module over the proximal third of the
#: shank (0.30; the paper's A is 0.13 of the shank below the knee).
A_SHANK_FRACTION = (0.05, 0.30)


@dataclass(frozen=True)
class DesignSpace:
    """Bounds of the design vector ``z`` (see the module docstring) [m, rad], with their kind and source.

    Attributes
    ----------
    lower, upper : (9,) float, bounds of ``DESIGN_VARIABLES`` [m, rad]
    kinds : (9,) of (str, str), kind of the lower and upper bound: ``"anatomical"``, ``"mechanical"``
        or ``"search"`` (a box around the plausible shapes; an optimum must not end on one)
    sources : (9,) str, where each bound comes from

    The default instance is the generic search box of exodesign <= 0.1; use
    :meth:`for_subject` for the subject-scaled, anatomical space the optimizer uses.
    """

    lower: tuple = (0.04, 0.05, 0.02, 0.04, 0.10, 0.0, 0.0, 0.05, 0.0)
    upper: tuple = (0.30, 0.35, 1.45, 0.20, 2.60, 0.20, 0.15, 0.45, 0.20)
    kinds: tuple = (("search", "search"),) * 9
    sources: tuple = ("generic box",) * 9

    @classmethod
    def for_subject(cls, subject: Subject, tissue: KneeTissue, section: ChainSection | None = None) -> "DesignSpace":
        """The anatomical design space of ``subject`` (bounds and sources in the module constants).

        * ``a, b, t_B, R, dt_C`` (the profile's shape): a search box (``a`` 0.0005-0.40 m, ``b``
          0.03-0.40 m, ``R`` 0.02-0.20 m, times stature / 1.75 m; ``t_B`` 0.02-1.50 rad, ``dt_C``
          0.05-3.10 rad); the clearance, protrusion and moment-arm constraints decide the shape, with
          two mechanical ones: the bend radius at B and the circle's radius >= the chain body's depth
          + 5 mm, and C within the circle's upper half (``t_C <= pi``); ``a`` -> 0 is a straight
          start up the shin, stopped by the constraint radius at A (``b^2 / a``) <= 1 m.
        * ``c1`` (A below the knee centre): :data:`A_SHANK_FRACTION` of the shank length (anatomical).
        * ``c2`` (A in front of the knee centre): the element body on the shin, so at least the shin's
          front (tissue model) plus the chain's ``body_depth_m`` (mechanical); at most 0.15 m in front of
          the shin (the largest protrusion limit accepted; search).
        * ``c3`` (D above the knee centre): :data:`D_CUFF_FRACTION` of the thigh length (anatomical).
        * ``c4`` (D in front of the thigh axis): 0-0.25 m (search); D's standoff from the thigh is
          the mechanical constraint ``standoff`` (the cuff's bracket), not a bound.
        """
        sec = section or ChainSection()
        k = subject.height_m / 1.75
        ls, lt = subject.segment("shank").length_m, subject.segment("thigh").length_m
        shin = tissue.primitive("shank")
        x_shin = shin.p0[0] + shin.radius
        lo = [0.0005 * k, 0.03 * k, 0.02, 0.02 * k, 0.05,
              -_YE + A_SHANK_FRACTION[0] * ls, x_shin + sec.body_depth_m, D_CUFF_FRACTION[0] * lt, 0.0]
        hi = [0.40 * k, 0.40 * k, 1.50, 0.20 * k, 3.10,
              -_YE + A_SHANK_FRACTION[1] * ls, x_shin + 0.15, D_CUFF_FRACTION[1] * lt, 0.25]
        kinds = (("search", "search"),) * 5 + (("anatomical", "anatomical"), ("mechanical", "search"),
                                               ("anatomical", "anatomical"), ("search", "search"))
        sources = ("search box", "search box", "search box", "search box", "search box",
                   f"A on the shank, {A_SHANK_FRACTION} of the shank length below the knee (A_SHANK_FRACTION)",
                   "A's element body on the shin (ChainSection.body_depth_m) .. 0.15 m in front of it",
                   f"D on the thigh cuff, {D_CUFF_FRACTION} of the thigh length above the knee (D_CUFF_FRACTION)",
                   "search box (D's standoff from the thigh is a constraint)")
        return cls(tuple(lo), tuple(hi), kinds, sources)

    def on_bounds(self, z, rtol: float = 1e-3) -> list:
        """The entries of ``z`` within ``rtol`` of the box width of a bound.

        Returns
        -------
        list of dict ``{name, bound ("lower" | "upper"), kind, value, source}`` (value in m or rad)
        """
        out = []
        for i, name in enumerate(DESIGN_VARIABLES):
            lo, hi, v = self.lower[i], self.upper[i], float(z[i])
            tol = rtol * (hi - lo)
            for side, b, kind in (("lower", lo, self.kinds[i][0]), ("upper", hi, self.kinds[i][1])):
                if abs(v - b) <= tol:
                    out.append(dict(name=name, bound=side, kind=kind, value=v, source=self.sources[i]))
        return out


# ---------------------------------------------------------------------------- parametrisation
def _construct(z, lib):
    """Profile constants from the design vector, with ``lib`` = numpy-like (math or casadi)."""
    a, b, tB, R, dtC = z[0], z[1], z[2], z[3], z[4]
    bx = a * lib.cos(tB) - a
    by = -_YE + b * lib.sin(tB)
    nx, ny = lib.cos(tB) / a, lib.sin(tB) / b
    nn = lib.sqrt(nx * nx + ny * ny)
    nx, ny = nx / nn, ny / nn
    ccx, ccy = bx - R * nx, by - R * ny
    tBc = lib.atan2(ny, nx)
    tC = tBc + dtC
    return dict(a=a, b=b, tB=tB, R=R, bx=bx, by=by, ccx=ccx, ccy=ccy, tBc=tBc, tC=tC,
                x_c=ccx + R * lib.cos(tC), y_c=ccy + R * lib.sin(tC))


def design_vector_to_profile(z) -> tuple[ChainProfile, Attachment]:
    """The eq. 1 profile and the attachment of a design vector ``z`` (9,) [m, rad]."""
    z = [float(v) for v in z]
    g = _construct(z, math)
    prof = ChainProfile(xc=-g["ccx"], yc=-g["ccy"], R=g["R"], xe=g["a"], ye=_YE, a=g["a"], b=g["b"],
                        x_b=g["bx"], x_c=g["x_c"])
    return prof, Attachment(*z[5:9])


def _profile_to_vector(profile: ChainProfile, attachment: Attachment) -> np.ndarray:
    """Approximate inverse of :func:`design_vector_to_profile` (for the Table I start)."""
    a, b = profile.a, profile.b
    tB = math.acos(max(-1.0, min(1.0, (profile.x_b + profile.xe) / a)))
    g = _construct([a, b, tB, profile.R, 0.0], math)
    tC = math.acos(max(-1.0, min(1.0, (profile.x_c - g["ccx"]) / profile.R)))
    c1 = attachment.c1 + (profile.ye - _YE)  # keep A where it is
    c2 = attachment.c2 + (profile.xe - a)
    return np.array([a, b, tB, profile.R, max(tC - g["tBc"], 0.1), c1, c2, attachment.c3, attachment.c4])


def _sym_hull(z) -> tuple[SymHull, dict]:
    """Symbolic C1 hull of the design vector (profile frame) and its construction values.

    Arc and vertex lengths are left at 0: the NLP routes without path length
    (``route_on_hull(..., with_length=False)``); do not ask it for one.
    """
    g = _construct(z, ca)
    ell = SymArc(-g["a"], -_YE, g["a"], g["b"], 0.0, g["tB"])
    cir = SymArc(g["ccx"], g["ccy"], g["R"], g["R"], g["tBc"], g["tC"])
    A = (0.0, -_YE)
    B = (g["bx"], g["by"])
    C = (g["x_c"], g["y_c"])
    hull = SymHull(arcs=(ell, cir), arc_states=(1, 3), arc_start_length=(0, 0), vertices=(A, B, B, C),
                   vertex_states=(0, 2, 2, 4), vertex_length=(0, 0, 0, 0))
    return hull, g


def scaled_baseline(subject: Subject) -> tuple[ChainProfile, Attachment]:
    """Table I and the reference attachment scaled by stature / 1.75 m (the starting guess).

    The reference attachment is the one calibrated to eq. 6
    (``designs/exo-muscle-paper.json``), reproduced here by value so that the
    optimizer does not depend on the file, with D moved down onto the thigh cuff
    (``c3`` at most ``D_CUFF_FRACTION[1]`` of the thigh length).
    """
    k = subject.height_m / 1.75
    att = Attachment(0.0727917, 0.0739747, 0.45, 0.0779438)
    # the calibration leaves D at its 0.45 m cap, next to the hip: put it on the cuff (D_CUFF_FRACTION)
    c3 = min(att.c3 * k, D_CUFF_FRACTION[1] * subject.segment("thigh").length_m)
    return ChainProfile.paper().scaled(k), Attachment(att.c1 * k, att.c2 * k, c3, att.c4 * k)


# ---------------------------------------------------------------------------- the NLP
@dataclass(frozen=True)
class StartResult:
    """One IPOPT run of the multistart (``label`` "start k/n" or "refine k").

    ``g`` and ``lam`` are the constraint values (``g >= 0``, scaled as built) and their multipliers
    at the end of the run (empty when it failed).
    """

    label: str
    status: str
    success: bool
    cost: float
    peak_force_N: float
    iterations: int
    seconds: float
    z: np.ndarray
    g: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lam: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class OptimizationResult:
    """Result of :func:`optimize_design` (NumPy at the boundary).

    Attributes
    ----------
    success : bool, the best start converged and passed the dense check
    status : str, IPOPT's return status of the best start
    cost : float, objective value [N]
    profile, attachment : the optimized design
    z : (9,) float, design vector [m, rad]
    evaluation : DesignEvaluation, dense check of the optimum
    baseline : DesignEvaluation, dense check of the scaled Table I
    starts : tuple of StartResult, every start (the spread)
    iterations : int, IPOPT iterations of the best start
    seconds : float, total wall time [s]
    tissue : KneeTissue, the tissue model the design was checked against
    options : dict, the options used
    space : DesignSpace, the subject's design space
    on_bounds : list of dict, design variables that ended on a bound (:meth:`DesignSpace.on_bounds`)
    active : list of dict, active constraints of the optimum: ``{name, theta_deg, value, unit,
        multiplier}`` with ``multiplier`` the objective's sensitivity [N per unit of the constraint]
    objective_terms : dict, the objective's terms at the optimum [N]
    """

    success: bool
    status: str
    cost: float
    profile: ChainProfile
    attachment: Attachment
    z: np.ndarray
    evaluation: DesignEvaluation
    baseline: DesignEvaluation
    baseline_profile: ChainProfile
    baseline_attachment: Attachment
    starts: tuple
    iterations: int
    seconds: float
    tissue: KneeTissue | None = None
    options: dict = field(default_factory=dict)
    space: DesignSpace | None = None
    on_bounds: list = field(default_factory=list)
    active: list = field(default_factory=list)
    objective_terms: dict = field(default_factory=dict)

    @property
    def spread_peak_force_N(self) -> tuple:
        """(min, max) peak force over the converged multistart runs (refinements excluded) [N]."""
        v = [s.peak_force_N for s in self.starts if s.success and s.label.startswith("start")]
        return (min(v), max(v)) if v else (float("nan"), float("nan"))


def _soft_min(values, width=0.002):
    """Smooth lower bound of ``min(values)`` (log-sum-exp over ``width`` [m])."""
    v = ca.vertcat(*values)
    m0 = ca.mmin(v)
    return m0 - width * ca.log(ca.sum1(ca.exp(-(v - m0) / width)))


#: Limits passed as Opti parameters (cheap re-solves): name -> index in ``lim``.
_LIM = {"margin": 0, "protrusion": 1, "force_cap": 2, "travel": 3, "mean_weight": 4}


def _constraints(tissue: KneeTissue, kfa, tau, opts):
    """Symbolic (SX) objective and constraints ``g >= 0`` of the design vector ``z`` and ``peak``.

    Built in SX and wrapped in one Function so that Opti's MX graph is a single
    call: IPOPT then gets exact first and second derivatives at SX speed.

    Returns
    -------
    casadi.Function ``(z, peak, lim) -> (f, g, force, terms)`` and the list of constraint
    descriptions ``(name, theta_deg, unit, scale)`` (``g_i * scale`` is in ``unit``)
    """
    z = ca.SX.sym("z", 9)
    peak = ca.SX.sym("peak")
    lim = ca.SX.sym("lim", len(_LIM))
    hull, g = _sym_hull(z)
    att = dict(c1=z[5], c2=z[6], c3=z[7], c4=z[8])
    ox, oy = z[6], -z[5]
    sec = opts["section"]
    fs = opts["force_scale_N"]
    cons, info = [], []

    def add(expr, name, th_deg=float("nan"), unit="m", scale=1.0):
        cons.append(expr)
        info.append((name, th_deg, unit, scale))

    add(math.pi - 1e-3 - g["tC"], "C within the circle's upper half", unit="rad")
    # the ellipse bends tightest at B (towards its y-end): the element bodies, body_depth_m inside the
    # groove, need an inner radius >= 5 mm there (printable, and neighbouring inner faces do not collide)
    a_, b_, tB = z[0], z[1], z[2]
    rho_B = (a_ * a_ * ca.sin(tB) ** 2 + b_ * b_ * ca.cos(tB) ** 2) ** 1.5 / (a_ * b_)
    add(rho_B - (sec.body_depth_m + 0.005), "bend radius at B >= body depth + 5 mm")
    add(z[3] - (sec.body_depth_m + 0.005), "circle radius >= body depth + 5 mm")
    # a -> 0 is a straight start up the shin (the radius at A, b^2 / a, grows without bound); a 1 m
    # radius is straight for any practical purpose (0.8 mm off a line over 40 mm), so stop there
    add(a_ - b_ * b_ / _STRAIGHT_RADIUS_M, "straight start (radius at A <= 1 m)")
    add(-0.01 - (-_YE - z[5]), "A below the knee centre")
    # D sits on the thigh cuff: its standoff from the thigh surface at theta = 0 is bounded
    d_thigh = None
    for pr, d in zip(tissue.primitives, primitive_distances_ca(tissue, (z[8], z[7]), 0.0)):
        if pr.body == "thigh" and pr.p0 != pr.p1:  # the thigh's capsules, not the knee's circles
            d_thigh = d if d_thigh is None else ca.fmin(d_thigh, d)
    add(d_thigh - lim[_LIM["margin"]], "D standoff >= margin")
    add(opts["standoff_max_m"] - d_thigh, "D standoff <= standoff_max")
    ns = opts["n_chain_samples"]
    samples = []  # (point, unit inward normal) on the formed chain
    for arc, n, first in ((hull.arcs[0], ns // 2, 0), (hull.arcs[1], ns - ns // 2, 1)):
        for u in np.linspace(0.0, 1.0, n + 1)[first:]:  # A itself too: its ray to the shin
            t = arc.t0 + u * (arc.t1 - arc.t0)
            px, py = arc.point(t)
            tx, ty = arc.tangent(t)
            tn = ca.sqrt(tx * tx + ty * ty)
            samples.append(((px + ox, py + oy), (-ty / tn, tx / tn)))
    tCx, tCy = hull.arcs[1].tangent(hull.arcs[1].t1)
    margin, protr = lim[_LIM["margin"]], lim[_LIM["protrusion"]]
    body, flange = sec.body_depth_m, sec.groove_depth_m
    forces, las = [], []
    # the tissue queries as Functions of a point and the angle, built once and called per use (the
    # SX graph is then assembled in C++, not op by op from Python)
    ps, nv, ths = ca.SX.sym("p", 2), ca.SX.sym("n", 2), ca.SX.sym("theta")
    dist_f = ca.Function("tissue_distances", [ps, ths], [ca.vertcat(*primitive_distances_ca(tissue, ps, ths))])
    # protrusion as felt: the ray from the groove bottom along the inward normal, plus the flange
    felt_f = ca.Function("felt", [ps, nv, ths], [_soft_min(skin_distance_along_ca(tissue, ps, nv, ths), 2e-4) + flange])
    names = [pr.name for pr in tissue.primitives]

    def felt(p, nrm, th):
        return felt_f(ca.vertcat(*p), ca.vertcat(*nrm), th)

    def dists(p, th):
        v = dist_f(ca.vertcat(*p), th)
        return [v[i] for i in range(len(names))]

    for th, tq in zip(kfa, tau):
        thd = math.degrees(float(th))
        r = route_on_hull(hull, att, float(th), with_length=False)
        E, D, la = r["E"], r["D"], r["moment_arm"]
        las.append(la)
        add(la - 0.02, "moment arm >= 20 mm", thd)
        if tq > 0:
            F = opts["assist"] * tq / la
            forces.append(F)
            add(peak - F / fs, "peak force", thd, "N", fs)  # peak is the scaled force F / force_scale_N
            add((lim[_LIM["force_cap"]] - F) / fs, "drive capacity (require_assist)", thd, "N", fs)
        # the free tendon D-E, sampled (point-capsule distances are smooth almost everywhere);
        # its end E is the formed chain's leading point, whose body reaches below the groove
        for u in np.linspace(0.0, 1.0, opts["n_tendon_samples"]):
            p = (E[0] + u * (D[0] - E[0]), E[1] + u * (D[1] - E[1]))
            extra = body if u == 0.0 else 0.0
            for name, d in zip(names, dists(p, float(th))):
                add(d - extra - margin, f"clearance {'chain body at E' if u == 0.0 else f'tendon u={u:.1f}'}"
                    f" to {name}", thd)
        # protrusion: the chain's leading point E, its inward normal across the tendon
        ux, uy = D[0] - E[0], D[1] - E[1]
        un = ca.sqrt(ux * ux + uy * uy)
        add(protr - felt(E, (-uy / un, ux / un), float(th)), "protrusion at E", thd)
        if th == kfa[-1]:
            # fully formed at the last angle: D on the inner side of C's tangent line
            Cx, Cy = hull.vertices[3]
            add(tCx * (D[1] - (Cy + oy)) - tCy * (D[0] - (Cx + ox)), "chain fully formed", thd)
            # the whole chain, now formed, clears the tissue with its body and stays within the limit
            for k, (p, nrm) in enumerate(samples):
                for name, d in zip(names, dists(p, float(th))):
                    add(d - body - margin, f"clearance chain body sample {k} to {name}", thd)
                add(protr - felt(p, nrm, float(th)), f"protrusion chain sample {k}", thd)
    # tendon travel over the knee range: the integral of the moment arm (dL/dtheta = L_a)
    la_v = ca.vertcat(*las)
    dk = np.diff(np.asarray(kfa, dtype=float))
    travel = ca.sum1(0.5 * (la_v[1:] + la_v[:-1]) * ca.DM(dk)) + opts["belt_extension_m"]
    add(lim[_LIM["travel"]] - travel, "tendon travel <= travel_max", unit="m")
    fvec = ca.vertcat(*forces)
    mean = ca.sum1(fvec) / fvec.numel() / fs
    terms = ca.vertcat(peak, lim[_LIM["mean_weight"]] * mean, opts["travel_weight"] * travel / PULLEY_RADIUS_M)
    obj = ca.sum1(terms)
    fun = ca.Function("design_nlp", [z, peak, lim], [obj, ca.vertcat(*cons), fvec, terms, travel],
                      ["z", "peak", "lim"], ["f", "g", "force", "terms", "travel"])
    return fun, info


def _lim_values(opts, margin_m, protrusion_m, force_cap_N=None, travel_m=None, mean_weight=None):
    v = [0.0] * len(_LIM)
    v[_LIM["mean_weight"]] = opts["mean_weight"] if mean_weight is None else mean_weight
    v[_LIM["margin"]], v[_LIM["protrusion"]] = margin_m, protrusion_m
    v[_LIM["force_cap"]] = _NO_CAP if force_cap_N is None else force_cap_N
    v[_LIM["travel"]] = _NO_CAP if travel_m is None else travel_m
    return v


def _build_nlp(tissue: KneeTissue, kfa, tau, opts, space: DesignSpace):
    """The Opti problem over the SX functions of :func:`_constraints`."""
    fun, info = _constraints(tissue, kfa, tau, opts)
    opti = ca.Opti()
    z = opti.variable(9)
    peak = opti.variable()
    lim = opti.parameter(len(_LIM))
    opti.set_value(lim, _lim_values(opts, opts["margin_m"], opts["protrusion_max_m"], None, opts["travel_max_m"]))
    f, g, fvec, _, _ = fun(z, peak, lim)
    opti.subject_to(opti.bounded(np.array(space.lower), z, np.array(space.upper)))
    opti.subject_to(opti.bounded(0.0, peak, 100.0))
    gcon = g >= 0
    opti.subject_to(gcon)
    opti.minimize(f)
    opti.solver("ipopt", {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                          "ipopt.max_iter": opts["max_iter"], "ipopt.tol": 1e-4,
                          "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5, "expand": True})
    return dict(opti=opti, z=z, peak=peak, lim=lim, fvec=fvec, g=g, gcon=gcon, fun=fun, info=info)


def _active(info, g, lam, fs, tol=1e-5):
    """Active constraints: value within ``tol`` of 0 (scaled) and a non-zero multiplier."""
    out = []
    for (name, thd, unit, scale), gi, li in zip(info, g, lam):
        if gi <= tol and abs(li) > 1e-9:
            out.append(dict(name=name, theta_deg=None if math.isnan(thd) else float(thd), value=float(gi * scale),
                            unit=unit, multiplier=float(abs(li) * fs / scale)))
    out.sort(key=lambda a: -a["multiplier"])
    return out


_WORK = {}


def _work(k):
    fn, z0, label = _WORK["solve"], _WORK["inits"][k], _WORK["labels"][k]
    return fn(z0, label)


def _run_parallel(solve, inits, labels, *, workers):
    """Run ``solve`` on each start, in forked worker processes where available."""
    import multiprocessing as mp

    if workers <= 1 or len(inits) < 2 or "fork" not in mp.get_all_start_methods():
        return [solve(z, lb) for z, lb in zip(inits, labels)]
    from concurrent.futures import ProcessPoolExecutor

    _WORK.update(solve=solve, inits=inits, labels=labels)
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as ex:
            return list(ex.map(_work, range(len(inits))))
    finally:
        _WORK.clear()


def warm_start_vector(subject: Subject):
    """A start from the shipped table of optima (``data/fit_warm_starts.csv``), or None.

    The table holds the design vector of multistart optima (default options, ``"lifting"``
    postures, BMI 25) over stature for each sex; the start is the optimum of the nearest
    tabulated stature. ``bench/make_warm_starts.py`` rebuilds it.
    """
    from importlib import resources

    try:
        text = (resources.files("exodesign") / "data" / "fit_warm_starts.csv").read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    rows = [ln.split(",") for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    head, rows = rows[0], rows[1:]
    rows = [r for r in rows if r[head.index("sex")] == subject.sex]
    if not rows:
        return None
    h = np.array([float(r[head.index("height_m")]) for r in rows])
    Z = np.array([[float(r[head.index(n)]) for n in DESIGN_VARIABLES] for r in rows])
    # the nearest tabulated stature: neighbouring optima can be different shape families, whose
    # average is no design at all
    return Z[int(np.argmin(np.abs(h - subject.height_m)))]


def optimize_design(subject: Subject, *, tissue: KneeTissue | None = None, margin_m: float = 0.010,
                    protrusion_max_m: float = 0.050, assist: float = 1.0, require_assist: float | None = None,
                    payload_kg: float | None = None, postures=None, n_starts: int = 8, seed: int = 0,
                    kfa_step_deg: float = 5.0, mean_weight: float = 0.5, travel_weight: float = 0.0,
                    travel_max_m: float | None = None, elastic: ElasticElement | None = None, max_iter: int = 1000,
                    n_chain_samples: int = 28, standoff_max_m: float = 0.03, section: ChainSection | None = None,
                    warm_start: bool = True, workers: int = 2, progress=None) -> OptimizationResult:
    """Choose the profile and attachment for one subject (see the module docstring).

    Parameters
    ----------
    subject : Subject
    tissue : KneeTissue or None, default :func:`exodesign.tissue.knee_tissue` of the subject
    margin_m : float, clearance of the chain body and the free tendon from the tissue [m],
        in [0, standoff_max_m] (D, on the cuff, must clear the thigh by it too)
    protrusion_max_m : float, largest outer-surface distance of the chain from the skin under it [m],
        in [0.01, 0.15]
    standoff_max_m : float, largest distance of D from the thigh surface (the cuff's bracket) [m],
        in [0.01, 0.10]
    assist : float, assistance level P as a fraction of the knee torque, in (0, 1]
    require_assist : float or None, make ``P tau <= capacity`` a constraint at this fraction
    payload_kg : float or None, payload in the hands [kg]; None: the envelope's
    postures : str, PostureLimits or None, the posture envelope of the demand (default ``"lifting"``)
    n_starts : int, multistart count (>= 1; 8 by default)
    seed : int, seed of the start perturbations
    kfa_step_deg : float, knee-flexion grid step of the NLP [deg]
    mean_weight : float, weight of the mean force beside the peak (objective terms, module docstring)
    travel_weight : float, weight of the pulley rotation [rad] for the tendon travel, 0-1000 N/rad
    travel_max_m : float or None, largest tendon travel (path change over 0-145 deg plus the belt's
        extension) [m], in [0.05, 2]; None: unconstrained
    elastic : ElasticElement or None, the belt (default Type 1) for the capacity and the travel
    section : ChainSection or None, the chain section (body depth and flange height)
    warm_start : bool, start from the shipped table of optima (:func:`warm_start_vector`) when it
        covers the subject's sex, else from the scaled Table I
    max_iter : int, IPOPT iteration limit per solve (1000: a few subjects need 400-600 iterations)
    workers : int, processes for the multistart (forked; 1 runs serially)
    progress : callable(str) or None, called with a line per start

    Returns
    -------
    OptimizationResult

    Raises
    ------
    InputError
        For an option out of range.
    InfeasibleDesignError
        If no start meets the constraints; the message names the constraint that failed.
    """
    standoff_max_m = check_range("standoff_max_m", standoff_max_m, 0.01, 0.10, "m")
    margin_m = check_range("margin_m", margin_m, 0.0, standoff_max_m, "m")
    protrusion_max_m = check_range("protrusion_max_m", protrusion_max_m, 0.01, 0.15, "m")
    assist = check_range("assist", assist, 1e-3, 1.0)
    if require_assist is not None:
        require_assist = check_range("require_assist", require_assist, 1e-3, 1.0)
    if travel_max_m is not None:
        travel_max_m = check_range("travel_max_m", travel_max_m, 0.05, 2.0, "m")
    n_starts = check_int("n_starts", n_starts, 1, 64)
    seed = check_int("seed", seed, 0, 2**32 - 1)
    kfa_step_deg = check_range("kfa_step_deg", kfa_step_deg, 1.0, 15.0, "deg")
    mean_weight = check_range("mean_weight", mean_weight, 0.0, 10.0)
    travel_weight = check_range("travel_weight", travel_weight, 0.0, 1000.0, "N/rad")
    max_iter = check_int("max_iter", max_iter, 10, 10000)
    n_chain_samples = check_int("n_chain_samples", n_chain_samples, 4, 100)
    workers = check_int("workers", workers, 1, 64)
    lim_post = posture_limits(postures, payload_kg=payload_kg)
    sec = section or ChainSection()
    el = elastic or type1_belt()
    t_start = time.perf_counter()
    tissue = tissue or knee_tissue(subject.height_m, subject.sex)
    space = DesignSpace.for_subject(subject, tissue, sec)
    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, kfa_step_deg))
    if kfa[-1] < math.radians(145.0) - 1e-9:
        kfa = np.append(kfa, math.radians(145.0))
    tau, _ = demand_curve(subject, kfa, postures=lim_post)
    cap = force_capacity_N(el)
    base_prof, base_att = scaled_baseline(subject)
    common = dict(tissue=tissue, assist=assist, postures=lim_post, elastic=el, section=sec)
    baseline = evaluate_design(base_prof, base_att, subject, use_shapely=False, **common)
    opts = dict(margin_m=margin_m, protrusion_max_m=protrusion_max_m, assist=assist,
                require_force_cap_N=None if require_assist is None else cap * assist / require_assist,
                mean_weight=mean_weight, travel_weight=travel_weight, travel_max_m=travel_max_m,
                belt_extension_m=float(el.l0_m * el.max_elongation),
                force_scale_N=max(baseline.peak_force_N, 100.0),
                max_iter=max_iter, n_chain_samples=n_chain_samples, standoff_max_m=standoff_max_m,
                n_tendon_samples=6, section=sec)
    nlp = _build_nlp(tissue, kfa, tau, opts, space)
    opti, z, peak = nlp["opti"], nlp["z"], nlp["peak"]
    fs = opts["force_scale_N"]
    lo, hi = np.array(space.lower), np.array(space.upper)
    z_table = warm_start_vector(subject) if warm_start else None
    z0 = np.clip(_profile_to_vector(base_prof, base_att) if z_table is None else z_table, lo, hi)
    rng = np.random.default_rng(seed)

    def solve(zk, label):
        opti.set_initial(z, zk)
        opti.set_initial(peak, baseline.peak_force_N / fs)
        t0 = time.perf_counter()
        try:
            opti.solve()
            ok = True
        except RuntimeError:
            ok = False
        st = opti.stats()
        status = st.get("return_status", "unknown")
        ok = ok and status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        zv = np.asarray(opti.debug.value(z), dtype=float).ravel()
        pk = float(np.max(opti.debug.value(nlp["fvec"]))) if ok else float("inf")
        gv = np.asarray(opti.debug.value(nlp["g"]), dtype=float).ravel() if ok else np.zeros(0)
        lam = np.asarray(opti.debug.value(opti.dual(nlp["gcon"])), dtype=float).ravel() if ok else np.zeros(0)
        res = StartResult(label=label, status=status, success=ok, cost=float(opti.debug.value(opti.f)) * fs,
                          peak_force_N=pk, iterations=int(st.get("iter_count", 0)),
                          seconds=time.perf_counter() - t0, z=zv, g=gv, lam=lam)
        if progress is not None:
            progress(f"{label}: {status}, peak force {pk:.1f} N, {res.iterations} iterations, {res.seconds:.2f} s")
        return res

    inits = [z0] + [np.clip(z0 * (1 + 0.15 * rng.standard_normal(9)), lo, hi) for _ in range(n_starts - 1)]
    labels = [f"start {i + 1}/{n_starts}" for i in range(n_starts)]
    # The first solve expands the NLP to SX; forked workers then inherit the expanded solver.
    if require_assist is not None:  # screen by the peak force alone (see below)
        opti.set_value(nlp["lim"], _lim_values(opts, margin_m, protrusion_max_m, None, travel_max_m, 0.0))
    starts = [solve(inits[0], labels[0])]
    starts += _run_parallel(solve, inits[1:], labels[1:], workers=workers)
    if z_table is not None and not any(s.success for s in starts):
        # the nearest tabulated optimum can be a poor start for this subject: fall back on Table I
        z_cold = np.clip(_profile_to_vector(base_prof, base_att), lo, hi)
        starts.append(solve(z_cold, "start from the scaled Table I"))
    if require_assist is not None:
        # Minimising the peak force alone maximises the deliverable assistance F_cap / max(tau / L_a):
        # if no start's peak-only optimum can deliver the level, no design of this space can.
        good = [s for s in starts if s.success]
        best_p = max((cap / s.peak_force_N * assist for s in good), default=0.0)
        if best_p < require_assist - 1e-3:
            raise InfeasibleDesignError(
                f"the required assistance {require_assist * 100:.0f} % cannot be delivered: the best of {n_starts} "
                f"starts reaches {best_p * 100:.1f} % (drive capacity {cap:.0f} N, margin {margin_m * 1e3:.0f} mm, "
                f"protrusion limit {protrusion_max_m * 1e3:.0f} mm)", constraint="require_assist")
        opti.set_value(nlp["lim"], _lim_values(opts, margin_m, protrusion_max_m, opts["require_force_cap_N"],
                                               travel_max_m))
        # solve with the capacity constraint and the full objective from the same starts (the
        # screening optima maximise the assistance: from there the constraint would rarely bind)
        starts = [solve(inits[0], labels[0])]
        starts += _run_parallel(solve, inits[1:], labels[1:], workers=workers)
    good = [s for s in starts if s.success]
    if not good:
        worst = starts[0]
        raise InfeasibleDesignError(
            f"no start met the constraints (IPOPT: {worst.status}); the clearance margin {margin_m * 1e3:.0f} mm "
            f"with protrusion limit {protrusion_max_m * 1e3:.0f} mm"
            + ("" if require_assist is None else f" and the required assistance {require_assist * 100:.0f} %")
            + ("" if travel_max_m is None else f" and the tendon travel limit {travel_max_m * 1e3:.0f} mm")
            + " cannot be met for this subject",
            constraint="clearance/protrusion" if require_assist is None else "require_assist",
        )
    best = min(good, key=lambda s: s.peak_force_N + 1e-9 * s.iterations)
    prof, att = design_vector_to_profile(best.z)
    ev = evaluate_design(prof, att, subject, use_shapely=False, **common)
    # The NLP sees a 5 deg grid and sampled chain points; the dense check sees all of it.
    # Where the two disagree, tighten the limits by the excess and re-solve from the optimum.
    m_in, p_in = margin_m, protrusion_max_m
    for k in range(3):
        over_p = ev.max_protrusion_m - protrusion_max_m
        under_c = margin_m - ev.min_clearance_m
        if over_p <= 2e-4 and under_c <= 2e-4:
            break
        m_in += max(under_c, 0.0) + (1e-4 if under_c > 2e-4 else 0.0)
        p_in -= max(over_p, 0.0) + (1e-4 if over_p > 2e-4 else 0.0)
        opti.set_value(nlp["lim"], _lim_values(opts, m_in, max(p_in, 0.005), opts["require_force_cap_N"],
                                               travel_max_m))
        ref = solve(best.z, f"refine {k + 1} (margin {m_in * 1e3:.1f} mm, protrusion {p_in * 1e3:.1f} mm)")
        if not ref.success:
            break
        best = ref
        starts.append(ref)
        prof, att = design_vector_to_profile(best.z)
        ev = evaluate_design(prof, att, subject, use_shapely=False, **common)
    ev = evaluate_design(prof, att, subject, **common)
    dense_ok = ev.min_clearance_m >= margin_m - DENSE_TOL_M and ev.max_protrusion_m <= protrusion_max_m + DENSE_TOL_M
    if not dense_ok:
        warnings.warn(f"dense check of the optimum: clearance {ev.min_clearance_m * 1e3:.2f} mm (margin "
                      f"{margin_m * 1e3:.1f} mm), protrusion {ev.max_protrusion_m * 1e3:.2f} mm (limit "
                      f"{protrusion_max_m * 1e3:.1f} mm)", ConvergenceWarning, stacklevel=2)
    _, _, _, tv, trav = nlp["fun"](best.z, best.peak_force_N / fs,
                                   _lim_values(opts, m_in, p_in, opts["require_force_cap_N"], travel_max_m))
    tv = np.asarray(tv, dtype=float).ravel()
    terms = {"peak_force_N": float(tv[0] * fs), "mean_force_term_N": float(tv[1] * fs),
             "travel_term_N": float(tv[2] * fs), "tendon_travel_grid_m": float(trav)}
    return OptimizationResult(
        success=bool(dense_ok), status=best.status, cost=best.cost, profile=prof, attachment=att, z=best.z,
        evaluation=ev, baseline=baseline, baseline_profile=base_prof, baseline_attachment=base_att,
        starts=tuple(starts), iterations=best.iterations, seconds=time.perf_counter() - t_start, tissue=tissue,
        options=dict({k: v for k, v in opts.items() if k != "section"}, n_starts=n_starts, seed=seed,
                     kfa_step_deg=kfa_step_deg, payload_kg=lim_post.payload_kg, require_assist=require_assist,
                     postures=lim_post.name, warm_start=z_table is not None),
        space=space, on_bounds=space.on_bounds(best.z), active=_active(nlp["info"], best.g, best.lam, fs),
        objective_terms=terms,
    )


def required_force_map(subject: Subject, profile: ChainProfile, attachment: Attachment,
                       payload_kg: float | None = None, *, postures=None, ada=None, kfa=None):
    """Required tendon force at 100 % assistance over ADA x KFA (max over the envelope's HFA) [N].

    Returns
    -------
    ada : (na,) float [rad], kfa : (nk,) float [rad], force : (na, nk) float [N] (0 outside the envelope)
    """
    from .human import torque_map

    ada = np.radians(np.arange(-40.0, 0.0 + 1e-9, 1.0)) if ada is None else np.asarray(ada, dtype=float)
    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, 1.0)) if kfa is None else np.asarray(kfa, dtype=float)
    tau, _ = torque_map(subject, ada, kfa, payload_kg=payload_kg, postures=postures)
    la = moment_arm(profile, attachment, kfa)
    return ada, kfa, np.maximum(tau, 0.0) / la[None, :]


@dataclass(frozen=True)
class ParetoResult:
    """Protrusion limit against peak force (:func:`pareto_protrusion`).

    Attributes
    ----------
    protrusion_max_m : (n,) float, the limits [m]
    peak_force_N : (n,) float, peak required force of the optimum, dense check [N] (inf where it failed)
    max_protrusion_m : (n,) float, protrusion of the optimum, dense check [m]
    min_clearance_m : (n,) float [m]
    success : (n,) bool
    """

    protrusion_max_m: np.ndarray
    peak_force_N: np.ndarray
    max_protrusion_m: np.ndarray
    min_clearance_m: np.ndarray
    success: np.ndarray


def pareto_protrusion(subject: Subject, limits_m, *, n_starts: int = 2, progress=None, **options) -> ParetoResult:
    """Sweep the protrusion limit and record the optimal peak force: the designer's trade-off.

    Parameters
    ----------
    limits_m : (n,) float, protrusion limits [m]
    n_starts : int, multistart per point
    options : passed to :func:`optimize_design`
    """
    lim = np.asarray(limits_m, dtype=float)
    rows = []
    for i, p in enumerate(lim):
        try:
            r = optimize_design(subject, protrusion_max_m=float(p), n_starts=n_starts, **options)
            ev = r.evaluation
            rows.append((ev.peak_force_N, ev.max_protrusion_m, ev.min_clearance_m, r.success))
        except InfeasibleDesignError:
            rows.append((np.inf, np.nan, np.nan, False))
        if progress is not None:
            progress(f"pareto {i + 1}/{lim.size}: protrusion {p * 1e3:.0f} mm -> peak force {rows[-1][0]:.0f} N")
    a = np.array(rows, dtype=float)
    return ParetoResult(lim, a[:, 0], a[:, 1], a[:, 2], a[:, 3].astype(bool))
