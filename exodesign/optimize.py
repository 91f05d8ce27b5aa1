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
``tau(KFA)`` = the largest per-leg knee torque of the workspace scan
(:func:`exodesign.human.scan_workspace`) times the assistance level P::

    minimise   F_peak + w_mean * mean_i F_i,   F_i = P tau_i / L_a(KFA_i)
    subject to F_i <= F_peak,  L_a >= 20 mm,
               the free tendon D-E (6 points along it, E included) >= margin from every
                   tissue primitive, at every KFA;
               E, the formed chain's leading point, <= protrusion limit from the skin;
               D on the thigh cuff: margin <= its distance from the thigh <= standoff_max;
               A below the knee centre; the chain fully formed (E at C) at 145 deg, where
                   every chain sample clears the tissue and keeps within the protrusion limit;
               optionally F_i <= F_capacity (``require_assist``).

Why this form. The peak alone is degenerate (it is set by the protrusion
limit), hence the mean term. A first version also constrained every formed
chain sample at every angle, switching each on when E passed it; the switches
made IPOPT stall (300 iterations, no convergence). The formed chain comes
nearest to the turning thigh where it meets the tendon, at E, which the tendon
constraint covers; with point-to-capsule distances (smooth almost everywhere)
and a log-sum-exp soft minimum for the skin distance, each solve converges in
about 30 iterations. The 5-deg grid and the E-only protrusion are then checked
densely (1 deg, every formed chain point, NumPy routing and shapely,
:func:`evaluate_design`); where the dense check exceeds a limit by more than
0.2 mm, the limit is tightened by the excess and the problem re-solved from the
optimum (the margin and limits are Opti parameters, so a re-solve is cheap).

Clearance is measured from the groove bottom (the profile curve): with the
default :class:`exodesign.mesh.ChainGeometry` the element body reaches 9.5 mm
below it, so the default 10 mm margin leaves 0.5 mm between body and skin.

Multistart from the subject-scaled Table I with seeded perturbations (the
first solve expands the NLP to SX; the other starts run in forked workers).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .checks import ConvergenceWarning, InfeasibleDesignError, InputError, check_int, check_range
from .elastic import ElasticElement, type1_belt
from .human import DEFAULT_PAYLOAD_KG, Subject, scan_workspace
from .paper import ACTUATOR_FORCE_N
from .profile import ChainProfile
from .routing import Attachment, moment_arm, route
from .routing_casadi import SymArc, SymHull, route_on_hull
from .tissue import KneeTissue, check_design_clearance, knee_tissue, primitive_distances_ca

__all__ = [
    "DesignSpace",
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


@dataclass(frozen=True)
class DesignSpace:
    """Bounds of the design vector ``z`` (see the module docstring) [m, rad]."""

    lower: tuple = (0.04, 0.05, 0.15, 0.04, 0.10, 0.0, 0.0, 0.05, 0.0)
    upper: tuple = (0.30, 0.35, 1.45, 0.20, 2.60, 0.20, 0.15, 0.45, 0.20)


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
    optimizer does not depend on the file.
    """
    k = subject.height_m / 1.75
    att = Attachment(0.0727917, 0.0739747, 0.45, 0.0779438)
    return ChainProfile.paper().scaled(k), Attachment(att.c1 * k, att.c2 * k, min(att.c3 * k, 0.45), att.c4 * k)


# ---------------------------------------------------------------------------- demand
def demand_curve(subject: Subject, kfa, payload_kg: float = DEFAULT_PAYLOAD_KG):
    """Largest per-leg knee torque over ADA and HFA at each KFA (the workspace scan) [N m].

    Parameters
    ----------
    kfa : (n,) float, knee flexion [rad]

    Returns
    -------
    tau : (n,) float [N m] (0 where no balanced posture or no extension torque is needed)
    poses : (n, 3) float, (ADA, KFA, HFA) of the maximum [rad]
    """
    scan = scan_workspace(subject, np.ones(np.size(kfa)), payload_kg, kfa=np.asarray(kfa, dtype=float))
    tau = np.where(scan.feasible, scan.tau_max_Nm, 0.0)
    return np.maximum(np.nan_to_num(tau, nan=0.0), 0.0), scan.argmax_pose_rad


# ---------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class DesignEvaluation:
    """Dense NumPy/shapely check of one design (1 deg steps over 0-145 deg).

    Attributes
    ----------
    theta_deg : (n,) float [deg]
    moment_arm_m : (n,) float [m]
    demand_Nm : (n,) float, assisted torque demand P tau_max [N m]
    force_N : (n,) float, required tendon force [N]
    peak_force_N, mean_force_N : float [N]
    min_clearance_m : float, analytic clearance [m]; ``shapely_clearance_m`` the same by shapely
    clearance_at_deg : float [deg], part_at_min : str
    max_protrusion_m : float, largest distance of the formed chain from the skin [m]
    capacity_Nm : (n,) float, torque the drive can give, F_cap L_a [N m]
    max_assist_fraction : float, largest P with P tau <= capacity at every KFA
    max_shapely_diff_m : float, largest |analytic - shapely| clearance where it is > 0 [m]
        (0 without shapely)
    """

    theta_deg: np.ndarray
    moment_arm_m: np.ndarray
    demand_Nm: np.ndarray
    force_N: np.ndarray
    peak_force_N: float
    mean_force_N: float
    min_clearance_m: float
    shapely_clearance_m: float
    clearance_at_deg: float
    part_at_min: str
    max_protrusion_m: float
    capacity_Nm: np.ndarray
    max_assist_fraction: float
    max_shapely_diff_m: float


def _protrusion(tissue: KneeTissue, profile, attachment, theta):
    from .tissue import formed_chain, signed_distance

    r = route(profile, attachment, theta)
    chain = formed_chain(profile, attachment, r.E, n_hull=120)
    th = np.broadcast_to(theta[:, None], chain.shape[:2])
    return float(np.max(signed_distance(tissue, chain, th)))


def force_capacity_N(elastic: ElasticElement | None = None) -> float:
    """Largest tendon force the drive can give: min(actuator, belt at its max elongation) [N]."""
    el = elastic or type1_belt()
    return float(min(ACTUATOR_FORCE_N, el.force(el.max_elongation)))


def evaluate_design(profile: ChainProfile, attachment: Attachment, subject: Subject, *, tissue=None,
                    assist: float = 1.0, payload_kg: float = DEFAULT_PAYLOAD_KG, elastic=None, use_shapely: bool = True):
    """Check a design densely (every 1 deg of knee flexion) with the NumPy geometry and shapely.

    Parameters
    ----------
    profile, attachment : the design (eqs. 1-3) [m]
    subject : Subject, the person it is checked for
    tissue : KneeTissue or None, default :func:`exodesign.tissue.knee_tissue` of the subject
    assist : float, assistance level P as a fraction of the knee torque, in (0, 1]
    payload_kg : float, payload in the hands [kg]
    elastic : ElasticElement or None, the belt for the capacity (default Type 1)
    use_shapely : bool, also compute the shapely clearance (slower)

    Returns
    -------
    DesignEvaluation

    Raises
    ------
    InputError
        For an assistance level out of range, or a subject who needs no extension torque anywhere.
    """
    assist = check_range("assist", assist, 1e-3, 1.0)
    tissue = tissue or knee_tissue(subject.height_m, subject.sex)
    thd = np.arange(0.0, 146.0, 1.0)
    th = np.radians(thd)
    la = moment_arm(profile, attachment, th)
    tau, _ = demand_curve(subject, th, payload_kg)
    if not np.any(tau > 0):
        raise InputError("no knee flexion of the workspace needs extension torque: nothing to assist")
    demand = assist * tau
    force = demand / la
    rep = check_design_clearance(tissue, profile, attachment, th, use_shapely=use_shapely)
    cap = force_capacity_N(elastic) * la
    with np.errstate(divide="ignore"):
        ratio = np.where(tau > 0, cap / np.where(tau > 0, tau, 1.0), np.inf)
    return DesignEvaluation(
        theta_deg=thd, moment_arm_m=la, demand_Nm=demand, force_N=force,
        peak_force_N=float(force.max()), mean_force_N=float(force[tau > 0].mean()),
        min_clearance_m=rep.min_clearance_m,
        shapely_clearance_m=float(rep.shapely_m.min()) if use_shapely else rep.min_clearance_m,
        clearance_at_deg=rep.theta_at_min_deg, part_at_min=rep.part_at_min,
        max_protrusion_m=_protrusion(tissue, profile, attachment, th),
        capacity_Nm=cap, max_assist_fraction=float(min(ratio.min(), 10.0)),
        max_shapely_diff_m=rep.max_shapely_diff_m,
    )


# ---------------------------------------------------------------------------- the NLP
@dataclass(frozen=True)
class StartResult:
    """One IPOPT run of the multistart (``label`` "start k/n" or "refine k")."""

    label: str
    status: str
    success: bool
    cost: float
    peak_force_N: float
    iterations: int
    seconds: float
    z: np.ndarray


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


def _constraints(tissue: KneeTissue, kfa, tau, opts):
    """Symbolic (SX) objective and constraints ``g >= 0`` of the design vector ``z`` and ``peak``.

    Built in SX and wrapped in one Function so that Opti's MX graph is a single
    call: IPOPT then gets exact first and second derivatives at SX speed.
    """
    z = ca.SX.sym("z", 9)
    peak = ca.SX.sym("peak")
    # (clearance margin [m], protrusion limit [m], force cap [N]): parameters, for cheap re-solves
    lim = ca.SX.sym("lim", 3)
    hull, g = _sym_hull(z)
    att = dict(c1=z[5], c2=z[6], c3=z[7], c4=z[8])
    ox, oy = z[6], -z[5]
    cons = [math.pi - 1e-3 - g["tC"], -0.01 - (-_YE - z[5])]  # C within the circle's upper half; A below O
    # D sits on the thigh cuff: its standoff from the thigh surface at theta = 0 is bounded
    d_thigh = None
    for pr, d in zip(tissue.primitives, primitive_distances_ca(tissue, (z[8], z[7]), 0.0)):
        if pr.body == "thigh" and pr.p0 != pr.p1:  # the thigh's capsules, not the knee's circles
            d_thigh = d if d_thigh is None else ca.fmin(d_thigh, d)
    cons += [d_thigh - lim[0], opts["standoff_max_m"] - d_thigh]
    ns = opts["n_chain_samples"]
    samples = []
    for arc, n in ((hull.arcs[0], ns // 2), (hull.arcs[1], ns - ns // 2)):
        for u in np.linspace(0.0, 1.0, n + 1)[1:]:
            px, py = arc.point(arc.t0 + u * (arc.t1 - arc.t0))
            samples.append((px + ox, py + oy))
    tCx, tCy = hull.arcs[1].tangent(hull.arcs[1].t1)
    margin, protr = lim[0], lim[1]
    fs = opts["force_scale_N"]
    forces = []
    for th, tq in zip(kfa, tau):
        r = route_on_hull(hull, att, float(th), with_length=False)
        E, D, la = r["E"], r["D"], r["moment_arm"]
        cons.append(la - 0.02)
        if tq > 0:
            F = opts["assist"] * tq / la
            forces.append(F)
            cons.append(peak - F / fs)  # peak is the scaled force F / force_scale_N
            cons.append((lim[2] - F) / fs)  # --require-assist (a huge cap when not required)
        # the free tendon D-E, sampled (point-capsule distances are smooth almost everywhere);
        # its end E is also where the formed chain comes nearest to the turning thigh
        for u in np.linspace(0.0, 1.0, opts["n_tendon_samples"]):
            p = (E[0] + u * (D[0] - E[0]), E[1] + u * (D[1] - E[1]))
            cons += [d - margin for d in primitive_distances_ca(tissue, p, float(th))]
        # protrusion: the chain's leading point E stays within the limit of the skin
        cons.append(protr - _soft_min(primitive_distances_ca(tissue, E, float(th))))
        if th == kfa[-1]:
            # fully formed at the last angle: D on the inner side of C's tangent line
            Cx, Cy = hull.vertices[3]
            cons.append(tCx * (D[1] - (Cy + oy)) - tCy * (D[0] - (Cx + ox)))
            # the whole chain, now formed, clears the tissue and stays within the limit of the skin
            for p in samples:
                ds = primitive_distances_ca(tissue, p, float(th))
                cons += [d - margin for d in ds]
                cons.append(protr - _soft_min(ds))
    fvec = ca.vertcat(*forces)
    obj = peak + opts["mean_weight"] * ca.sum1(fvec) / fvec.numel() / fs
    return ca.Function("design_nlp", [z, peak, lim], [obj, ca.vertcat(*cons), fvec], ["z", "peak", "lim"],
                       ["f", "g", "force"])


def _build_nlp(tissue: KneeTissue, kfa, tau, opts):
    """The Opti problem over the SX functions of :func:`_constraints`."""
    fun = _constraints(tissue, kfa, tau, opts)
    opti = ca.Opti()
    z = opti.variable(9)
    peak = opti.variable()
    lim = opti.parameter(3)
    opti.set_value(lim, [opts["margin_m"], opts["protrusion_max_m"], _NO_CAP])
    f, g, fvec = fun(z, peak, lim)
    lo, hi = DesignSpace().lower, DesignSpace().upper
    opti.subject_to(opti.bounded(np.array(lo), z, np.array(hi)))
    opti.subject_to(opti.bounded(0.0, peak, 100.0))
    opti.subject_to(g >= 0)
    opti.minimize(f)
    opti.solver("ipopt", {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                          "ipopt.max_iter": opts["max_iter"], "ipopt.tol": 1e-4,
                          "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5, "expand": True})
    return opti, z, peak, lim, fvec


_WORK = {}


def _work(k):
    fn, z0, label = _WORK["solve"], _WORK["inits"][k], _WORK["labels"][k]
    return fn(z0, label)


def _run_parallel(solve, inits, *, first, total, workers):
    """Run ``solve`` on each start, in forked worker processes where available."""
    import multiprocessing as mp

    labels = [f"start {first + i}/{total}" for i in range(len(inits))]
    if workers <= 1 or len(inits) < 2 or "fork" not in mp.get_all_start_methods():
        return [solve(z, lb) for z, lb in zip(inits, labels)]
    from concurrent.futures import ProcessPoolExecutor

    _WORK.update(solve=solve, inits=inits, labels=labels)
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as ex:
            return list(ex.map(_work, range(len(inits))))
    finally:
        _WORK.clear()


def optimize_design(subject: Subject, *, tissue: KneeTissue | None = None, margin_m: float = 0.010,
                    protrusion_max_m: float = 0.050, assist: float = 1.0, require_assist: float | None = None,
                    payload_kg: float = DEFAULT_PAYLOAD_KG, n_starts: int = 8, seed: int = 0, kfa_step_deg: float = 5.0,
                    mean_weight: float = 0.5, elastic: ElasticElement | None = None, max_iter: int = 300,
                    n_chain_samples: int = 14, standoff_max_m: float = 0.03, workers: int = 2, progress=None) -> OptimizationResult:
    """Choose the profile and attachment for one subject (see the module docstring).

    Parameters
    ----------
    subject : Subject
    tissue : KneeTissue or None, default :func:`exodesign.tissue.knee_tissue` of the subject
    margin_m : float, clearance margin [m], in [0, 0.05]
    protrusion_max_m : float, largest distance of the formed chain from the skin [m], in [0.01, 0.15]
    standoff_max_m : float, largest distance of D from the thigh surface (the cuff) [m]
    assist : float, assistance level P as a fraction of the knee torque, in (0, 1]
    require_assist : float or None, make ``P tau <= capacity`` a constraint at this fraction
    payload_kg : float, payload in the hands [kg]
    n_starts : int, multistart count (>= 1; 8 by default)
    seed : int, seed of the start perturbations
    kfa_step_deg : float, knee-flexion grid step of the NLP [deg]
    mean_weight : float, weight of the mean force beside the peak
    elastic : ElasticElement or None, the belt (default Type 1) for the capacity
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
    margin_m = check_range("margin_m", margin_m, 0.0, 0.05, "m")
    protrusion_max_m = check_range("protrusion_max_m", protrusion_max_m, 0.01, 0.15, "m")
    assist = check_range("assist", assist, 1e-3, 1.0)
    if require_assist is not None:
        require_assist = check_range("require_assist", require_assist, 1e-3, 1.0)
    n_starts = check_int("n_starts", n_starts, 1, 64)
    seed = check_int("seed", seed, 0, 2**32 - 1)
    kfa_step_deg = check_range("kfa_step_deg", kfa_step_deg, 1.0, 15.0, "deg")
    mean_weight = check_range("mean_weight", mean_weight, 0.0, 10.0)
    standoff_max_m = check_range("standoff_max_m", standoff_max_m, margin_m, 0.10, "m")
    max_iter = check_int("max_iter", max_iter, 10, 10000)
    n_chain_samples = check_int("n_chain_samples", n_chain_samples, 4, 100)
    workers = check_int("workers", workers, 1, 64)
    t_start = time.perf_counter()
    tissue = tissue or knee_tissue(subject.height_m, subject.sex)
    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, kfa_step_deg))
    if kfa[-1] < math.radians(145.0) - 1e-9:
        kfa = np.append(kfa, math.radians(145.0))
    tau, _ = demand_curve(subject, kfa, payload_kg)
    cap = force_capacity_N(elastic)
    base_prof, base_att = scaled_baseline(subject)
    baseline = evaluate_design(base_prof, base_att, subject, tissue=tissue, assist=assist,
                               payload_kg=payload_kg, elastic=elastic, use_shapely=False)
    opts = dict(margin_m=margin_m, protrusion_max_m=protrusion_max_m, assist=assist,
                require_force_cap_N=None if require_assist is None else cap * assist / require_assist,
                mean_weight=mean_weight, force_scale_N=max(baseline.peak_force_N, 100.0),
                max_iter=max_iter, n_chain_samples=n_chain_samples, standoff_max_m=standoff_max_m,
                n_tendon_samples=6)
    opti, z, peak, lim, fvec = _build_nlp(tissue, kfa, tau, opts)
    z0 = _profile_to_vector(base_prof, base_att)
    lo, hi = np.array(DesignSpace().lower), np.array(DesignSpace().upper)
    rng = np.random.default_rng(seed)
    def solve(zk, label):
        opti.set_initial(z, zk)
        opti.set_initial(peak, baseline.peak_force_N / opts["force_scale_N"])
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
        pk = float(np.max(opti.debug.value(fvec))) if ok else float("inf")
        res = StartResult(label=label, status=status, success=ok, cost=float(opti.debug.value(opti.f)) * opts["force_scale_N"],
                          peak_force_N=pk, iterations=int(st.get("iter_count", 0)),
                          seconds=time.perf_counter() - t0, z=zv)
        if progress is not None:
            progress(f"{label}: {status}, peak force {pk:.1f} N, {res.iterations} iterations, {res.seconds:.2f} s")
        return res

    inits = [z0] + [np.clip(z0 * (1 + 0.15 * rng.standard_normal(9)), lo, hi) for _ in range(n_starts - 1)]
    # The first solve expands the NLP to SX; forked workers then inherit the expanded solver.
    starts = [solve(inits[0], f"start 1/{n_starts}")]
    if require_assist is not None:
        # Minimising the peak force maximises the deliverable assistance F_cap / max(tau / L_a):
        # if the unconstrained optimum cannot deliver the level, no design of this space can.
        best_p = cap / starts[0].peak_force_N * assist if starts[0].success else 0.0
        if best_p < require_assist - 1e-3:
            raise InfeasibleDesignError(
                f"the required assistance {require_assist * 100:.0f} % cannot be delivered: the best design "
                f"reaches {best_p * 100:.1f} % (drive capacity {cap:.0f} N, margin {margin_m * 1e3:.0f} mm, "
                f"protrusion limit {protrusion_max_m * 1e3:.0f} mm)", constraint="require_assist")
        opti.set_value(lim, [margin_m, protrusion_max_m, opts["require_force_cap_N"]])
        starts = [solve(inits[0], f"start 1/{n_starts}")]
    starts += _run_parallel(solve, inits[1:], first=2, total=n_starts, workers=workers)
    good = [s for s in starts if s.success]
    if not good:
        worst = starts[0]
        raise InfeasibleDesignError(
            f"no start met the constraints (IPOPT: {worst.status}); the clearance margin {margin_m * 1e3:.0f} mm "
            f"with protrusion limit {protrusion_max_m * 1e3:.0f} mm"
            + ("" if require_assist is None else f" and the required assistance {require_assist * 100:.0f} %")
            + " cannot be met for this subject",
            constraint="clearance/protrusion" if require_assist is None else "require_assist",
        )
    best = min(good, key=lambda s: s.peak_force_N + 1e-9 * s.iterations)
    prof, att = design_vector_to_profile(best.z)
    ev = evaluate_design(prof, att, subject, tissue=tissue, assist=assist, payload_kg=payload_kg, elastic=elastic,
                         use_shapely=False)
    # The NLP sees a 5 deg grid and the chain's leading point; the dense check sees all of it.
    # Where the two disagree, tighten the limits by the excess and re-solve from the optimum.
    m_in, p_in = margin_m, protrusion_max_m
    for k in range(3):
        over_p = ev.max_protrusion_m - protrusion_max_m
        under_c = margin_m - ev.min_clearance_m
        if over_p <= 2e-4 and under_c <= 2e-4:
            break
        m_in += max(under_c, 0.0) + (1e-4 if under_c > 2e-4 else 0.0)
        p_in -= max(over_p, 0.0) + (1e-4 if over_p > 2e-4 else 0.0)
        opti.set_value(lim, [m_in, max(p_in, 0.005), opts["require_force_cap_N"] or _NO_CAP])
        ref = solve(best.z, f"refine {k + 1} (margin {m_in * 1e3:.1f} mm, protrusion {p_in * 1e3:.1f} mm)")
        if not ref.success:
            break
        best = ref
        starts.append(ref)
        prof, att = design_vector_to_profile(best.z)
        ev = evaluate_design(prof, att, subject, tissue=tissue, assist=assist, payload_kg=payload_kg,
                             elastic=elastic, use_shapely=False)
    ev = evaluate_design(prof, att, subject, tissue=tissue, assist=assist, payload_kg=payload_kg, elastic=elastic)
    dense_ok = ev.min_clearance_m >= margin_m - 5e-4 and ev.max_protrusion_m <= protrusion_max_m + 5e-4
    if not dense_ok:
        warnings.warn(f"dense check of the optimum: clearance {ev.min_clearance_m * 1e3:.2f} mm (margin "
                      f"{margin_m * 1e3:.1f} mm), protrusion {ev.max_protrusion_m * 1e3:.2f} mm (limit "
                      f"{protrusion_max_m * 1e3:.1f} mm)", ConvergenceWarning, stacklevel=2)
    return OptimizationResult(
        success=bool(dense_ok), status=best.status, cost=best.cost, profile=prof, attachment=att, z=best.z,
        evaluation=ev, baseline=baseline, baseline_profile=base_prof, baseline_attachment=base_att,
        starts=tuple(starts), iterations=best.iterations, seconds=time.perf_counter() - t_start, tissue=tissue,
        options=dict(opts, n_starts=n_starts, seed=seed, kfa_step_deg=kfa_step_deg, payload_kg=payload_kg,
                     require_assist=require_assist),
    )


def required_force_map(subject: Subject, profile: ChainProfile, attachment: Attachment, payload_kg: float = DEFAULT_PAYLOAD_KG,
                       *, ada=None, kfa=None):
    """Required tendon force at 100 % assistance over ADA x KFA (max over the balanced HFA) [N].

    Returns
    -------
    ada : (na,) float [rad], kfa : (nk,) float [rad], force : (na, nk) float [N] (0 where unbalanced)
    """
    from .human import torque_map

    ada = np.radians(np.arange(-40.0, 0.0 + 1e-9, 1.0)) if ada is None else np.asarray(ada, dtype=float)
    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, 1.0)) if kfa is None else np.asarray(kfa, dtype=float)
    tau, _ = torque_map(subject, ada, kfa, payload_kg=payload_kg)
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
