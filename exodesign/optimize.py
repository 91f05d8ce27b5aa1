"""Per-subject optimization of the chain profile and attachment (CasADi + IPOPT): the driver.

The design space and the starts are in :mod:`exodesign.sizing.space`, the NLP's construction
(parametric, built once per process) in :mod:`exodesign.sizing.nlp`; the names stay importable
from here.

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
               the free tendon D-E >= margin from every tissue primitive (at E and D with the
                   default options, 6 points along it otherwise: :data:`exodesign.sizing.nlp.DEFAULT_TENDON_SAMPLES`),
                   and its end E, the chain's leading point, >= margin + the chain body's depth;
               E's outer surface <= protrusion limit from the skin under it (the ray along the
                   chain's inward normal, :func:`exodesign.tissue.skin_distance_along_ca`);
               D on the thigh cuff: max(margin, THIGH_MOUNT_DEPTH_M) <= its distance from the thigh
                   <= standoff_max (D is the bottom of the thigh mount's ferrule seat, 11.8 mm deep);
               A below the knee centre; the chain fully formed (E at C) at 145 deg, where
                   every chain sample clears the tissue with its body and keeps within the
                   protrusion limit; the chain's end C clears the tissue with its body at the
                   angle where the chain completes (E reaches C, between the grid's angles);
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
constraint covers at the grid's angles and, where E arrives at C (the closest approach of the
chain's end to the thigh, which a 5 deg grid steps over), the completion constraint; with point-to-capsule distances (smooth almost everywhere)
and a log-sum-exp soft minimum for the skin distance, each solve converges in
about 30 iterations. The 5-deg grid and the sampled chain are then checked
densely (1 deg, every formed chain point, NumPy routing and shapely,
:func:`evaluate_design`); where the dense check exceeds a limit by more than
0.2 mm, the limit is tightened by the excess and the problem re-solved from the
optimum (the margin and limits are NLP parameters, so a re-solve is cheap).

Clearance counts the chain's body: with the default :class:`ChainSection`
(:class:`exodesign.fabrication.ChainGeometry`'s) the element body reaches 9.5 mm below the
groove bottom, and the margin is measured from it. The unformed elements, which
lie along the tendon beyond E, are not modelled.

Multistart from the nearest shipped anchor (:func:`exodesign.sizing.space.warm_start_row`:
optima of survey subjects and of ``fit --height`` subjects, with their constraint multipliers) or
the subject-scaled Table I, with seeded perturbations (the other starts run in forked workers). The
first start is the anchor's optimum with its multipliers (a primal-dual start,
:meth:`exodesign.sizing.nlp.DesignNLP.solver`), which IPOPT finishes in a few iterations when the
anchor is close. It is accepted alone when it converged and its peak force is within
:data:`WARM_ACCEPT_FRACTION` of the anchor's optimum scaled to the body weight; otherwise (it failed,
or it landed far above the anchor: another basin) the other starts run, and if none converged, the
scaled Table I. A sweep does not start a subject from the previous subject's optimum: a row must not
depend on which subjects a worker solved before it (issue 12: identical results on any executor);
the anchors are package data, the same for every worker.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .body.postures import posture_limits
from .checks import ConvergenceWarning, InfeasibleDesignError, InputError, check_int, check_range
from .elastic import ElasticElement, type1_belt
from .human import Subject
from .paper import ACTUATOR_FORCE_N
from .profile import ChainProfile
from .routing import Attachment, moment_arm
from .body.workspace import WorkspaceScan
from .sizing.evaluate import (DENSE_TOL_M, ChainSection, DesignEvaluation, demand_curve, demand_scan, evaluate_design,
                              force_capacity_N, scan_demand)
from .sizing.nlp import DEFAULT_TENDON_SAMPLES, NO_CAP, TENDON_SAMPLES, NLPStructure, design_nlp, map_multipliers
from .sizing.space import (A_SHANK_FRACTION, D_CUFF_FRACTION, DESIGN_VARIABLES, THIGH_MOUNT_DEPTH_M, DesignSpace,
                           design_vector_to_profile, nearest_anchors, profile_to_vector, scaled_baseline, sym_hull,
                           warm_start_row, warm_start_vector)
from .tissue import KneeTissue, knee_tissue

# the names of exodesign <= 0.2 (tests and notebooks import them from here)
_profile_to_vector, _sym_hull = profile_to_vector, sym_hull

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
    "THIGH_MOUNT_DEPTH_M",
    "WARM_ACCEPT_FRACTION",
    "ANCHOR_TRIES",
    "GRID_PROTRUSION_BACKOFF_M",
]

#: The warm start is accepted alone (the other starts skipped, ``accept_warm_start``) when its solve
#: converged and its peak force is at most this fraction above the anchor's optimum, scaled to the
#: subject's body weight (the demand, and so the force, is proportional to it at a given stature).
#: Otherwise all ``n_starts`` run. bench/bench_optimizer.py checks the
#: accepted solves against 8 cold starts over 1.50-2.00 m, both sexes. A heuristic: at 3 % the 1.89 m /
#: 100 kg problem let through a local optimum 4.5 % above its best (1810.8 vs 1732.6 N; the scaled
#: table says 1762 N). 1 % of the scaled table still admits up to 2.7 % above that best; issue 9's
#: 0.5 % against the 8-start optimum is what the bench sweep and tests/test_optimize.py check.
WARM_ACCEPT_FRACTION = 0.01


#: How far below the protrusion limit the NLP's own limit sits at the first solves [m]. The NLP sees
#: the protrusion on a 5 deg grid and at 28 chain samples; the dense check (every 1 deg, every chain
#: point) finds up to about 0.4 mm more (measured over the sizing sweep: the refinement's limits were
#: 49.6-49.7 mm). Backing the limit off a priori by that much makes the refinement, a second IPOPT run
#: of about as many iterations as the first, the exception instead of the rule; the refinement loop
#: stays the safety net, and the dense check against the true limit decides. Where the backed-off
#: limit is infeasible (no start converges, or the require_assist screening fails) the starts are
#: re-run at the true limit, so the backoff never turns a feasible limit infeasible. The price: the
#: design may sit up to the backoff below the limit (1.75 m / 75 kg: 49.80 mm dense, peak force
#: +0.44 % against the unbacked solve's 50.20 mm). ``options`` record the backoff applied and the
#: limits of the last solve (``nlp_margin_m``, ``nlp_protrusion_max_m``), to which ``active`` refers.
GRID_PROTRUSION_BACKOFF_M = 4e-4

_NO_CAP = NO_CAP


# ---------------------------------------------------------------------------- results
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
    baseline : DesignEvaluation, the scaled Table I under the dense check, as extremes only (``summary``: its
        clearance, protrusion, forces and assistance; no per-angle clearance or protrusion)
    starts : tuple of StartResult, every start (the spread)
    iterations : int, IPOPT iterations of the best start
    seconds : float, total wall time [s]
    tissue : KneeTissue, the tissue model the design was checked against
    options : dict, the options used, and: ``warm_start_anchor`` (str or None, the ``source`` of the
        anchor whose first start converged, :func:`nearest_anchors`; the nearest when none did),
        ``anchors_tried`` (list of str, the anchors the first start tried, nearest first),
        ``warm_start_multipliers`` (bool, that start had its multipliers),
        ``starts_run`` (int), ``nlp_build_s`` [s] (the NLP's functions built or loaded from the shipped
        copy in this call, about 0 when cached in the process; the IPOPT solvers are set up on their first use, and that
        time is in the first solve's ``seconds``)
    space : DesignSpace, the subject's design space
    on_bounds : list of dict, design variables that ended on a bound (:meth:`DesignSpace.on_bounds`)
    active : list of dict, active constraints of the optimum: ``{name, theta_deg, value, unit,
        multiplier}`` with ``multiplier`` the objective's sensitivity [N per unit of the constraint].
        They are the NLP's constraints on its 5 deg grid, at the NLP's limits
        ``options["nlp_margin_m"]`` and ``options["nlp_protrusion_max_m"]`` [m] (the protrusion limit
        backed off by ``options["protrusion_backoff_m"]``, :data:`GRID_PROTRUSION_BACKOFF_M`, and
        tightened by any refinement), not at ``margin_m``/``protrusion_max_m``: the dense check
        (``evaluation``) measures the design against those
    objective_terms : dict, the objective's terms at the optimum [N]
    demand : WorkspaceScan or None, the subject's demand scan (unit moment arm, 1 deg grid 0-145 deg) that
        the dense checks used (:func:`exodesign.sizing.evaluate.demand_scan`); the design record derives
        the required force from it (:func:`exodesign.body.workspace.rescale_scan`) instead of scanning again
    subject : Subject or None, the subject sized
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
    demand: WorkspaceScan | None = None
    subject: Subject | None = None

    @property
    def spread_peak_force_N(self) -> tuple:
        """(min, max) peak force over the converged multistart runs (refinements excluded) [N]."""
        v = [s.peak_force_N for s in self.starts if s.success and s.label.startswith("start")]
        return (min(v), max(v)) if v else (float("nan"), float("nan"))


def _active(info, g, lam, fs, tol=1e-5):
    """Active constraints: value within ``tol`` of 0 (scaled) and a non-zero multiplier."""
    out = []
    for (name, thd, unit, scale), gi, li in zip(info, g, lam):
        scale = fs if scale is None else scale  # the force constraints are scaled by the force scale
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


#: How many anchors the first start tries, nearest first, while their solves fail. Choosing instead
#: the nearest of 8 whose optimum meets the subject's constraints was measured worse: 582 IPOPT
#: iterations for 24 survey subjects against 291 from the nearest (feasibility does not predict it).
ANCHOR_TRIES = 3


def optimize_design(subject: Subject, *, tissue: KneeTissue | None = None, margin_m: float = 0.010,
                    protrusion_max_m: float = 0.050, assist: float = 1.0, require_assist: float | None = None,
                    payload_kg: float | None = None, postures=None, n_starts: int = 8, seed: int = 0,
                    kfa_step_deg: float = 5.0, mean_weight: float = 0.5, travel_weight: float = 0.0,
                    travel_max_m: float | None = None, elastic: ElasticElement | None = None, max_iter: int = 1000,
                    n_chain_samples: int = 28, standoff_max_m: float = 0.03, section: ChainSection | None = None,
                    warm_start: bool = True, accept_warm_start: bool = True, shapely_check: bool = True,
                    workers: int = 2, expand: bool = True, progress=None) -> OptimizationResult:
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
        in [0.01, 0.10], and at least the thigh mount's depth :data:`THIGH_MOUNT_DEPTH_M`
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
    warm_start : bool, start from the nearest shipped anchor (:func:`nearest_anchors`: its optimum and
        multipliers), and from the next nearest while that solve fails (:data:`ANCHOR_TRIES` in all);
        from the scaled Table I when there is none of the subject's sex
    accept_warm_start : bool, with a warm start, stop after its solve when it converged and its peak
        force is within :data:`WARM_ACCEPT_FRACTION` of the anchor's optimum scaled to the subject;
        otherwise (it failed, or landed far above the anchor) the other ``n_starts - 1`` starts run
        (``options["starts_run"]`` records how many did)
    shapely_check : bool, cross-check the optimum's clearance with shapely (``evaluation.shapely_clearance_m``)
    max_iter : int, IPOPT iteration limit per solve (1000: a few subjects need 400-600 iterations)
    workers : int, processes for the multistart (forked; 1 runs serially)
    expand : bool, solve the first start and the refinements on the NLP expanded to one SX graph
        (about 1.9 s to build once per process, 20 ms per IPOPT iteration) or, with False, on its MX
        graph with IPOPT's L-BFGS Hessian (a sixth of the build; :data:`exodesign.sizing.nlp.MX_HESSIAN`):
        False suits one subject solved from a close anchor in a fresh process (``exodesign fit``); the
        other starts always run expanded (:meth:`exodesign.sizing.nlp.DesignNLP.solver`). The two reach
        equally good optima (objective and peak within 0.05 % for 1.62-1.89 m) but not the same design:
        the optimum is a flat valley, so ``fit`` (False) and a sweep's row (True) of one subject and
        tissue can differ in the shape; either is the same for any process, worker or order of subjects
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

    Notes
    -----
    The NLP is built once per process for the grid, the tissue's structure, the chain samples,
    the section and ``max_iter`` (:func:`exodesign.sizing.nlp.design_nlp`); the subject, the
    demand and every limit are its parameters, so a second subject or start costs only its solves.
    """
    standoff_max_m = check_range("standoff_max_m", standoff_max_m, 0.01, 0.10, "m")
    margin_m = check_range("margin_m", margin_m, 0.0, standoff_max_m, "m")
    if standoff_max_m < THIGH_MOUNT_DEPTH_M:
        raise InputError(f"standoff_max_m = {standoff_max_m:g} m is below the thigh mount's depth "
                         f"{THIGH_MOUNT_DEPTH_M:g} m (THIGH_MOUNT_DEPTH_M): D cannot sit on the mount")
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
    # the dense check's demand (1 deg grid) once, for the baseline and every check of the optimum; the
    # NLP's grid takes its values where it is on the 1 deg grid (the scan is per angle: the same numbers)
    dense_scan = demand_scan(subject, np.radians(np.arange(0.0, 146.0, 1.0)), postures=lim_post)
    tau_dense, _ = scan_demand(dense_scan)
    kdeg = np.degrees(kfa)
    if np.all(np.abs(kdeg - np.round(kdeg)) < 1e-9):
        tau = tau_dense[np.round(kdeg).astype(int)]
    else:
        tau, _ = demand_curve(subject, kfa, postures=lim_post)
    cap = force_capacity_N(el)
    base_prof, base_att = scaled_baseline(subject)
    common = dict(tissue=tissue, assist=assist, postures=lim_post, elastic=el, section=sec, demand_Nm=tau_dense)
    # the scaled Table I: its force scales the NLP, its extremes are the record's comparison (not a check to read)
    baseline = evaluate_design(base_prof, base_att, subject, use_shapely=False, summary=True, **common)
    force_cap = None if require_assist is None else cap * assist / require_assist
    fs = max(baseline.peak_force_N, 100.0)
    opts = dict(margin_m=margin_m, protrusion_max_m=protrusion_max_m, assist=assist, require_force_cap_N=force_cap,
                mean_weight=mean_weight, travel_weight=travel_weight, travel_max_m=travel_max_m,
                belt_extension_m=float(el.l0_m * el.max_elongation), force_scale_N=fs, max_iter=max_iter,
                n_chain_samples=n_chain_samples, standoff_max_m=standoff_max_m,
                standoff_min_m=max(margin_m, THIGH_MOUNT_DEPTH_M))
    # the default options: those of the shipped anchors (their optima are comparable, and the NLP keeps
    # only the tendon samples their optima showed to matter, DEFAULT_TENDON_SAMPLES)
    table_options = (margin_m == 0.010 and protrusion_max_m == 0.050 and standoff_max_m == 0.03 and assist == 1.0
                     and require_assist is None and mean_weight == 0.5 and travel_weight == 0.0 and travel_max_m is None
                     and kfa_step_deg == 5.0 and n_chain_samples == 28 and section is None and elastic is None
                     and lim_post == posture_limits("lifting"))
    t_build = time.perf_counter()
    nlp = design_nlp(NLPStructure.of(tissue, kfa, sec, n_chain_samples=n_chain_samples, max_iter=max_iter,
                                     n_tendon_samples=DEFAULT_TENDON_SAMPLES if table_options else TENDON_SAMPLES))
    t_build = time.perf_counter() - t_build
    opts["n_tendon_samples"] = nlp.structure.n_tendon_samples

    def params(margin, protrusion, force_cap_N, mean_w=mean_weight, travel_w=travel_weight):
        return nlp.parameters(tissue, assist * tau, force_scale_N=fs, belt_extension_m=opts["belt_extension_m"],
                              standoff_min_m=max(margin, THIGH_MOUNT_DEPTH_M), standoff_max_m=standoff_max_m,
                              travel_weight=travel_w, margin_m=margin, protrusion_max_m=protrusion,
                              force_cap_N=force_cap_N, travel_max_m=travel_max_m, mean_weight=mean_w)

    lo, hi = np.array(space.lower), np.array(space.upper)
    p_nlp = max(protrusion_max_m - GRID_PROTRUSION_BACKOFF_M, 0.005)  # the first solves' limit (see the constant)
    rows = nearest_anchors(subject, tissue, ANCHOR_TRIES) if warm_start else []
    row = rows[0] if rows else None
    z_table = None if row is None else row["z"]

    def multipliers(r):  # an anchor's multipliers in this NLP's constraint layout (by name and angle)
        if r["fingerprint"] == nlp.fingerprint and r["multipliers"].shape == (nlp.n_g,):
            return r["multipliers"]
        if r.get("keys") is None:
            return None
        lam, found = map_multipliers(r["multipliers"], r["keys"], nlp.keys)
        return lam if found else None  # none of this layout's constraints: no dual start

    z0 = np.clip(profile_to_vector(base_prof, base_att) if z_table is None else z_table, lo, hi)
    rng = np.random.default_rng(seed)
    state = {"p": None}  # the parameters of the next solves (set by sized_starts and the refinement)
    used = {"row": None, "tried": []}  # the last first start's: the anchor that converged (or None), those tried

    def expected_of(r):  # an anchor's optimum scaled to this subject (the force goes as the body weight) [N]
        return r["peak_force_N"] * subject.mass_kg / r["mass_kg"]

    peak0 = (baseline.peak_force_N if row is None else expected_of(row)) / fs

    def solve(zk, label, start="cold", lam=None, quick=False, peak=None):
        # ``peak``: the scaled peak's start of a dual start (an anchor's optimum scaled to the subject)
        pk0 = (peak0 if peak is None else peak) if start == "dual" else baseline.peak_force_N / fs
        r = nlp.solve(zk, pk0, state["p"], lo, hi,
                      start=start, lam_g0=lam, expand=expand or not quick)
        ok = r["success"]
        pk = float(np.max(nlp.evaluate(r["z"], r["peak"], state["p"])[2])) if ok else float("inf")
        res = StartResult(label=label, status=r["status"], success=ok, cost=r["f"] * fs, peak_force_N=pk,
                          iterations=r["iterations"], seconds=r["seconds"], z=r["z"],
                          g=r["g"] if ok else np.zeros(0), lam=r["lam_g"] if ok else np.zeros(0))
        if progress is not None:
            progress(f"{label}: {r['status']}, peak force {pk:.1f} N, {res.iterations} iterations, {res.seconds:.2f} s")
        return res

    inits = [z0] + [np.clip(z0 * (1 + 0.15 * rng.standard_normal(9)), lo, hi) for _ in range(n_starts - 1)]
    labels = [f"start {i + 1}/{n_starts}" for i in range(n_starts)]

    def first_starts():
        """The first start: the anchor's optimum with its multipliers (or without them: another layout),
        the next nearest anchors while it fails (a dual start gives up after DUAL_MAX_ITER iterations:
        a far anchor is then the quicker way), or the scaled Table I without an anchor."""
        if not rows:
            return [solve(inits[0], labels[0], "cold", quick=True)]
        out = []
        used["row"], used["tried"] = None, []
        for k, r in enumerate(rows):  # the nearest, then the next nearest while it fails
            used["tried"].append(r["source"])
            lam = multipliers(r)
            z = inits[0] if k == 0 else np.clip(r["z"], lo, hi)
            lab = labels[0] if k == 0 else f"{labels[0]} from the anchor {r['source']!r} (a nearer one failed)"
            out.append(solve(z, lab, "warm" if lam is None else "dual", lam, quick=True, peak=expected_of(r) / fs))
            if out[-1].success:
                used["row"] = r  # the anchor whose start converged: acceptance and options refer to it
                break
        return out

    def run_starts():
        """The first start; the others unless the warm start is accepted alone."""
        out = first_starts()
        first = out[-1]
        # compared with the optimum of the anchor it started from (a retry's anchor is another subject's);
        # the anchors hold optima of the default options only
        accepted = (accept_warm_start and table_options and first.success and used["row"] is not None
                    and first.peak_force_N <= expected_of(used["row"]) * (1 + WARM_ACCEPT_FRACTION))
        if accepted:
            return out
        if n_starts > 1:
            nlp.solver("cold")  # built here, before the workers fork, not in each of them
        return out + _run_parallel(solve, inits[1:], labels[1:], workers=workers)

    def sized_starts(p_lim):
        """The starts at the NLP protrusion limit ``p_lim`` [m]: (starts, None), or (starts, the error to raise)."""
        if require_assist is None:
            state["p"] = params(margin_m, p_lim, force_cap)
        else:  # screen by the peak force alone (see below): no mean, no travel term
            state["p"] = params(margin_m, p_lim, None, mean_w=0.0, travel_w=0.0)
        starts = run_starts()
        if z_table is not None and not any(s.success for s in starts):
            # the nearest tabulated optimum can be a poor start for this subject: fall back on Table I
            z_cold = np.clip(profile_to_vector(base_prof, base_att), lo, hi)
            starts.append(solve(z_cold, "start from the scaled Table I"))
        if require_assist is not None:
            # Minimising the peak force alone maximises the deliverable assistance F_cap / max(tau / L_a):
            # if no start's peak-only optimum can deliver the level, no design of this space can.
            good = [s for s in starts if s.success]
            best_p = max((cap / s.peak_force_N * assist for s in good), default=0.0)
            if best_p < require_assist - 1e-3:
                return starts, InfeasibleDesignError(
                    f"the required assistance {require_assist * 100:.0f} % cannot be delivered: the best of {len(starts)} "
                    f"starts reaches {best_p * 100:.1f} % (drive capacity {cap:.0f} N, margin {margin_m * 1e3:.0f} mm, "
                    f"protrusion limit {protrusion_max_m * 1e3:.0f} mm)", constraint="require_assist")
            state["p"] = params(margin_m, p_lim, force_cap)
            # solve with the capacity constraint and the full objective from the same starts (the
            # screening optima maximise the assistance: from there the constraint would rarely bind)
            starts = first_starts()
            if n_starts > 1:
                nlp.solver("cold")
            starts += _run_parallel(solve, inits[1:], labels[1:], workers=workers)
        if not any(s.success for s in starts):
            worst = starts[0]
            return starts, InfeasibleDesignError(
                f"no start met the constraints (IPOPT: {worst.status}); the clearance margin {margin_m * 1e3:.0f} mm "
                f"with protrusion limit {protrusion_max_m * 1e3:.0f} mm"
                + ("" if require_assist is None else f" and the required assistance {require_assist * 100:.0f} %")
                + ("" if travel_max_m is None else f" and the tendon travel limit {travel_max_m * 1e3:.0f} mm")
                + " cannot be met for this subject",
                constraint="clearance/protrusion" if require_assist is None else "require_assist",
            )
        return starts, None

    starts, err = sized_starts(p_nlp)
    if err is not None and p_nlp < protrusion_max_m:
        # The backoff must never make a limit infeasible that is feasible (a limit at the edge of the
        # subject's feasible range, or a required assistance the 0.4 mm would cost): the true limit,
        # with the refinement below as the safety net. These starts replace the first ones (a failed
        # require_assist screening's optima are of another objective; the failed ones stay reported);
        # the labels say so.
        p_nlp = protrusion_max_m
        labels[:] = [f"{lb} (without the protrusion backoff)" for lb in labels]
        failed = [s for s in starts if not s.success]
        starts, err = sized_starts(p_nlp)
        starts = failed + starts
    if err is not None:
        raise err
    n_run = sum(s.label.startswith("start") for s in starts)
    good = [s for s in starts if s.success]
    best = min(good, key=lambda s: s.peak_force_N + 1e-9 * s.iterations)
    prof, att = design_vector_to_profile(best.z)
    ev = evaluate_design(prof, att, subject, use_shapely=shapely_check, **common)
    # The NLP sees a 5 deg grid and sampled chain points; the dense check sees all of it.
    # Where the two disagree, tighten the limits by the excess and re-solve from the optimum.
    m_in, p_in = margin_m, p_nlp
    best_lim = (m_in, p_in)  # the NLP limits of ``best``'s solve [m], to which its active constraints refer
    refine_failed = None  # the label of a refinement that failed both ways
    for k in range(3):
        over_p = ev.max_protrusion_m - protrusion_max_m
        under_c = margin_m - ev.min_clearance_m
        if over_p <= 2e-4 and under_c <= 2e-4:
            break
        m_in += max(under_c, 0.0) + (1e-4 if under_c > 2e-4 else 0.0)
        p_in -= max(over_p, 0.0) + (1e-4 if over_p > 2e-4 else 0.0)
        state["p"] = params(m_in, max(p_in, 0.005), force_cap)
        label = f"refine {k + 1} (margin {m_in * 1e3:.1f} mm, protrusion {p_in * 1e3:.1f} mm)"
        ref = solve(best.z, label, "dual", best.lam, quick=True)  # from the optimum and its multipliers (the peak
        # from peak0, the anchor's or Table I's, not the optimum's own: that one starts the epigraph
        # constraints active and was measured slower, for 1.75 m M with the NLP limit 2 mm loose 27 against
        # 21 iterations, 40 against 28 without an anchor)
        if not ref.success:  # the small barrier start can stall when the limits moved far: the robust one
            starts.append(ref)  # reported: the failed warm solve's iterations and status
            ref = solve(best.z, label + ", cold", "cold")
        starts.append(ref)
        if not ref.success:
            refine_failed = label
            break
        best, best_lim = ref, (m_in, max(p_in, 0.005))
        prof, att = design_vector_to_profile(best.z)
        ev = evaluate_design(prof, att, subject, use_shapely=shapely_check, **common)
    dense_ok = ev.min_clearance_m >= margin_m - DENSE_TOL_M and ev.max_protrusion_m <= protrusion_max_m + DENSE_TOL_M
    if refine_failed is not None:  # said even when the dense check passes within its tolerance
        warnings.warn(f"the refining solve ({refine_failed}) failed, dual and cold: the design is the optimum "
                      f"before it, clearance {ev.min_clearance_m * 1e3:.2f} mm (margin {margin_m * 1e3:.1f} mm), "
                      f"protrusion {ev.max_protrusion_m * 1e3:.2f} mm (limit {protrusion_max_m * 1e3:.1f} mm)",
                      ConvergenceWarning, stacklevel=2)
    if not dense_ok:
        warnings.warn(f"dense check of the optimum: clearance {ev.min_clearance_m * 1e3:.2f} mm (margin "
                      f"{margin_m * 1e3:.1f} mm), protrusion {ev.max_protrusion_m * 1e3:.2f} mm (limit "
                      f"{protrusion_max_m * 1e3:.1f} mm)", ConvergenceWarning, stacklevel=2)
    _, _, _, tv, trav = nlp.evaluate(best.z, best.peak_force_N / fs, params(*best_lim, force_cap))
    terms = {"peak_force_N": float(tv[0] * fs), "mean_force_term_N": float(tv[1] * fs),
             "travel_term_N": float(tv[2] * fs), "tendon_travel_grid_m": float(trav)}
    return OptimizationResult(
        success=bool(dense_ok), status=best.status, cost=best.cost, profile=prof, attachment=att, z=best.z,
        evaluation=ev, baseline=baseline, baseline_profile=base_prof, baseline_attachment=base_att,
        starts=tuple(starts), iterations=best.iterations, seconds=time.perf_counter() - t_start, tissue=tissue,
        options=dict(opts, n_starts=n_starts, seed=seed, kfa_step_deg=kfa_step_deg, payload_kg=lim_post.payload_kg,
                     require_assist=require_assist, postures=lim_post.name, warm_start=z_table is not None,
                     warm_start_anchor=None if row is None else (used["row"] or row)["source"],
                     warm_start_multipliers=row is not None and multipliers(used["row"] or row) is not None,
                     anchors_tried=list(used["tried"]),
                     starts_run=n_run, nlp_build_s=t_build, protrusion_backoff_m=protrusion_max_m - p_nlp,
                     nlp_margin_m=best_lim[0], nlp_protrusion_max_m=best_lim[1]),
        space=space, on_bounds=space.on_bounds(best.z), active=_active(nlp.info, best.g, best.lam, fs),
        objective_terms=terms, demand=dense_scan, subject=subject,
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
