"""The sizing NLP (CasADi + IPOPT), built once per process and reused across subjects and starts.

What the problem is (objective, constraints, why this form) is described in
:mod:`exodesign.optimize`; this module builds it. Everything that differs between two
subjects, or between two solves of one subject, is a CasADi *parameter* of the NLP
(``nlpsol`` with ``p``, layout :meth:`DesignNLP.parameters`):

* the tissue: every primitive's segment ends and radius, and the skin bridges' segments [m];
* the demand ``P tau(KFA)`` on the grid [N m] and the weights of the mean force;
* the limits: clearance margin, protrusion limit, drive capacity, tendon travel [m, N], the
  weight of the mean force, D's standoff range (``max(margin, THIGH_MOUNT_DEPTH_M)`` to
  ``standoff_max_m``) [m], the force scale [N], the belt's extension [m] and the weight of the
  tendon travel [N/rad].

What stays fixed (:class:`NLPStructure`, the cache key): the knee-flexion grid, the tissue's
primitives by name, body and kind, the number of skin bridges, the chain and tendon samples,
the chain section and the IPOPT iteration limit. :func:`design_nlp` returns the cached
:class:`DesignNLP` for a structure and builds it only the first time in a process.

Why a map, expanded. The NLP is the same small problem at each knee angle (the routing, the
free tendon's clearance, the protrusion at E): one SX function of the design, the parameters and
the angle, mapped over the grid, then expanded to one SX graph for IPOPT (exact first and second
derivatives). Measured on this machine (shared, 1.89 m, the same 67 iterations): the unexpanded
MX map takes about 2x the time per IPOPT iteration of the expanded SX graph for the same set-up
time, so the graph is expanded. The set-up (the SX Hessian of about 1600 constraints) is the
cost of a build, about 2 s, paid once per process instead of once per subject.
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..elastic import PULLEY_RADIUS_M
from ..routing_casadi import route_on_hull
from ..tissue import KneeTissue, primitive_distances_ca, skin_bridge_segments, skin_distance_along_ca
from .space import STRAIGHT_RADIUS_M, YE_M, sym_hull

__all__ = ["NLPStructure", "DesignNLP", "design_nlp", "LIMITS", "NO_CAP", "IPOPT_OPTIONS", "MU_INIT",
           "clear_nlp_cache", "MU_STRATEGY", "DUAL_OPTIONS", "SHIPPED_NLP", "NLP_SOURCES", "nlp_source_hash", "DUAL_MAX_ITER", "MX_HESSIAN",
           "write_shipped", "TENDON_SAMPLES", "DEFAULT_TENDON_SAMPLES",
           "constraint_keys", "map_multipliers"]

#: Limits that are NLP parameters (cheap re-solves): name -> index in the ``lim`` block.
LIMITS = {"margin": 0, "protrusion": 1, "force_cap": 2, "travel": 3, "mean_weight": 4}
#: The value of a force cap or travel limit that is not set [N, m].
NO_CAP = 1e9
#: Free-tendon samples per knee angle in the NLP (:class:`NLPStructure`), evenly from E (u = 0, with the
#: chain body) to D (u = 1).
TENDON_SAMPLES = 6
#: The same with the default options (``optimize_design``'s defaults, which the shipped anchors and the
#: population use): E and D only. The interior samples (u = 0.2-0.8, 840 of the 1628 constraints with six) had
#: multipliers below 1e-3 of the largest (5e-3 against 12.7, scaled) at every one of the 106 anchors'
#: optima, so the NLP leaves them out there; the dense check's exact distance of the whole free tendon
#: segment is still the guarantee of the clearance, and a violation is refined like any other. Other
#: options keep all six: a tendon-travel weight pulls the tendon onto the patella (1.75 m M with
#: ``travel_weight=100``: the dense minimum is the tendon's, and without the interior samples IPOPT
#: stops infeasible). Measured over 30 survey subjects (same run, the anchors' multipliers carried over
#: by name): 0.39 against 0.58 s CPU per subject, the peak forces within 0.07 %.
DEFAULT_TENDON_SAMPLES = 2
#: The earliest angle at which the NLP checks the chain's end as it completes [deg] (:class:`DesignNLP`).
COMPLETION_MIN_DEG = 110.0
#: IPOPT options: exact Hessian (MUMPS), tol 1e-3 on the scaled problem (forces / F_s, lengths in m;
#: the constraint violation keeps IPOPT's 1e-4 m, and the dense NumPy check of the optimum is the
#: guarantee of the limits). Measured on 24 survey subjects from their anchors: tol 1e-4 took 742
#: IPOPT iterations in all (one subject 326), 1e-3 took 291 (at most 30), to peak forces within
#: 0.05 % (the three that moved went down). An "acceptable" stop (a stall, counted as success) must be as
#: feasible as a converged one: IPOPT's acceptable_constr_viol_tol (default 1e-2: 10 mm of D's standoff
#: or the moment arm, 1 % of the force scale on the drive capacity, which the dense clearance and
#: protrusion check does not see) is set to the constraint violation of a converged solve, 1e-4.
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-3,
                 "ipopt.acceptable_tol": 1e-2, "ipopt.acceptable_iter": 5, "ipopt.acceptable_constr_viol_tol": 1e-4}
#: IPOPT's initial barrier parameter by kind of start (None: IPOPT's default, 0.1); see DesignNLP.solver.
MU_INIT = {"warm": 1e-5, "dual": 1e-5, "cold": None}
#: IPOPT's barrier update by kind of start (None: IPOPT's default, "monotone"); see DesignNLP.solver.
MU_STRATEGY = {"warm": None, "dual": None, "cold": "adaptive"}
#: IPOPT's iteration limit of a primal-dual start: from a good anchor IPOPT needs 5-30 iterations,
#: from a poor one it can crawl for hundreds (181, then "Infeasible_Problem_Detected", for a survey
#: subject whose next-nearest anchors took 5-55); the caller then tries another start.
DUAL_MAX_ITER = 100
#: IPOPT's Hessian on the MX solver (``expand=False``): a quasi-Newton (L-BFGS) one, whose build skips
#: the exact Hessian's: for 1.89 m from its anchor (load 9) 1.1 s to build against 6.9 s, 14 iterations
#: against 9 in about the same time, to a peak 0.015 % apart. The expanded solver keeps the exact one.
MX_HESSIAN = "limited-memory"
#: IPOPT's options of a primal-dual start (``"dual"``: the start's multipliers are given); see DesignNLP.solver.
DUAL_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-4,
                "ipopt.warm_start_mult_bound_push": 1e-4, "ipopt.warm_start_slack_bound_push": 1e-4}
_EXTRA = ("fs", "belt_extension", "standoff_min", "standoff_max", "travel_weight")
#: The serialized functions of the default structure in ``exodesign/data`` (CasADi's text form,
#: gzipped) and their record (the structure, the sources' hash, the constraint list); made by
#: ``python bench/make_warm_starts.py nlp``.
SHIPPED_NLP = ("sizing_nlp.casadi.gz", "sizing_nlp.json")
#: The modules whose source makes the NLP (their hash keys the shipped copy: any edit invalidates it).
NLP_SOURCES = ("sizing/nlp.py", "sizing/space.py", "routing_casadi.py", "routing.py", "tissue.py", "body/tissue_distance.py",
               "elastic.py")
_SymPrimitive = namedtuple("_SymPrimitive", "name body p0 p1 radius kind")
_SymTissue = namedtuple("_SymTissue", "primitives")


@dataclass(frozen=True)
class NLPStructure:
    """What fixes the NLP's shape (the cache key of :func:`design_nlp`).

    Attributes
    ----------
    kfa : tuple of float, the knee-flexion grid [rad]
    primitives : tuple of (name, body, kind), the tissue's primitives in order
    n_bridges : int, skin-bridge segments of the tissue
    n_chain_samples, n_tendon_samples : int, formed-chain samples at 145 deg, free-tendon samples per angle
    groove_depth_m, body_depth_m : float, the chain section [m]
    max_iter : int, IPOPT iteration limit per solve
    """

    kfa: tuple
    primitives: tuple
    n_bridges: int
    n_chain_samples: int
    n_tendon_samples: int
    groove_depth_m: float
    body_depth_m: float
    max_iter: int

    @classmethod
    def of(cls, tissue: KneeTissue, kfa, section, *, n_chain_samples: int, n_tendon_samples: int = TENDON_SAMPLES,
           max_iter: int = 1000) -> "NLPStructure":
        return cls(tuple(float(v) for v in kfa), tuple((p.name, p.body, p.kind) for p in tissue.primitives),
                   len(skin_bridge_segments(tissue)), int(n_chain_samples), int(n_tendon_samples),
                   float(section.groove_depth_m), float(section.body_depth_m), int(max_iter))

    @classmethod
    def default(cls, tissue: KneeTissue) -> "NLPStructure":
        """The structure of ``optimize_design``'s default options: the 5 deg grid over 0-145 deg, the
        default :class:`~exodesign.sizing.evaluate.ChainSection`, 28 chain samples, the
        :data:`DEFAULT_TENDON_SAMPLES` and 1000 iterations (the shipped NLP's and the anchors' layout)."""
        from .evaluate import ChainSection

        return cls.of(tissue, np.radians(np.arange(0.0, 145.0 + 1e-9, 5.0)), ChainSection(), n_chain_samples=28,
                      n_tendon_samples=DEFAULT_TENDON_SAMPLES)


def _soft_min(ca, values, width):
    """Smooth lower bound of ``min(values)`` (log-sum-exp over ``width`` [m])."""
    v = ca.vertcat(*values)
    m0 = ca.mmin(v)
    return m0 - width * ca.log(ca.sum1(ca.exp(-(v - m0) / width)))


class DesignNLP:
    """The parametric sizing NLP of one :class:`NLPStructure` (use :func:`design_nlp`).

    Attributes
    ----------
    structure : NLPStructure
    info : list of (name, theta_deg, unit, scale), one per constraint ``g >= 0`` (``g * scale`` in unit)
    n_p : int, parameter count
    fingerprint : str, hash of the constraint layout (``info``'s names and angles): multipliers stored
        for one NLP (the shipped anchors') fit another only when the fingerprints agree
    build_seconds : float, wall time of the build [s]
    """

    def __init__(self, st: NLPStructure, *, with_solver: bool = False, ipopt_options: dict | None = None,
                 shipped: bool = True):
        """Build the NLP of ``st``: its functions, and with ``with_solver`` the expanded ``"dual"``
        solver too (otherwise each solver is built on its first use, :meth:`solver`);
        ``ipopt_options`` update :data:`IPOPT_OPTIONS` (for benchmarks of the options).

        With ``shipped``, the functions of the default structure are loaded from the package's
        serialized copy (:data:`SHIPPED_NLP`, about 0.1 s) when it was made from exactly this
        structure and these sources (:func:`nlp_source_hash`); otherwise they are built (about 0.7 s).
        """
        import casadi as ca

        t0 = time.perf_counter()
        self.structure = st
        k, nb = len(st.primitives), st.n_bridges
        n = len(st.kfa)
        self._sl = {}
        off = 0
        for name, size in (("lim", len(LIMITS)), ("tissue", 5 * k), ("bridges", 4 * nb), ("tau", n),
                           ("w_mean", n), ("extra", len(_EXTRA))):
            self._sl[name] = slice(off, off + size)
            off += size
        self.n_p = off
        loaded = _load_shipped(st, self.n_p) if shipped else None
        if loaded is None:
            self._build(st)
        else:
            self.fun, self.info, self._n_once, self._n_angle = loaded
            x, P = ca.MX.sym("x", 10), ca.MX.sym("p", self.n_p)
            out = self.fun(x, P)
            self._nlp = {"x": x, "p": P, "f": out[0], "g": out[1]}
        self.shipped = loaded is not None
        # the constraint layout (names and angles), to which stored multipliers (the anchors') belong
        self.keys = constraint_keys(self.info)
        self.fingerprint = hashlib.sha1(repr(self.keys).encode()).hexdigest()[:16]
        self._opts = dict(IPOPT_OPTIONS, **{"ipopt.max_iter": st.max_iter, "expand": True}, **(ipopt_options or {}))
        self._solvers = {}
        # one solve at a time per NLP: a Dask worker runs tasks in threads, and the nlpsol's stats()
        # (status, iterations) are those of its memory 0, not of the caller's solve; MUMPS is not
        # re-entrant either. Threads of one process then share the build, not the solve.
        self._solve_lock = threading.RLock()
        if with_solver:
            self.solver("dual")
        self.n_g = int(self._nlp["g"].shape[0])
        self.build_seconds = time.perf_counter() - t0

    def _build(self, st: NLPStructure) -> None:
        """Build the NLP's functions from the CasADi routing and tissue (about 0.7 s)."""
        import casadi as ca

        k, nb = len(st.primitives), st.n_bridges
        n = len(st.kfa)
        ns = self._sl["tau"].start
        # the shared parameters (everything but the per-angle demand), symbolic, for the SX functions
        sh = ca.SX.sym("shared", ns + len(_EXTRA))
        lim = sh[self._sl["lim"]]
        tis = sh[self._sl["tissue"]]
        brg = sh[self._sl["bridges"]]
        ext = sh[ns:]
        fs, standoff_min, standoff_max = ext[0], ext[2], ext[3]
        prims = tuple(_SymPrimitive(nm, body, (tis[5 * i], tis[5 * i + 1]), (tis[5 * i + 2], tis[5 * i + 3]),
                                    tis[5 * i + 4], kind) for i, (nm, body, kind) in enumerate(st.primitives))
        tissue = _SymTissue(prims)
        bridges = [((brg[4 * j], brg[4 * j + 1]), (brg[4 * j + 2], brg[4 * j + 3])) for j in range(nb)]
        names = [p[0] for p in st.primitives]
        z, peak, th, tq = ca.SX.sym("z", 9), ca.SX.sym("peak"), ca.SX.sym("theta"), ca.SX.sym("tau")
        hull, g = sym_hull(z)
        att = dict(c1=z[5], c2=z[6], c3=z[7], c4=z[8])
        ox, oy = z[6], -z[5]
        margin, protr = lim[LIMITS["margin"]], lim[LIMITS["protrusion"]]
        body, flange = st.body_depth_m, st.groove_depth_m

        def felt(p, nrm, theta):  # protrusion as felt: the ray along the inward normal, plus the flange
            return _soft_min(ca, skin_distance_along_ca(tissue, p, nrm, theta, bridges=bridges), 2e-4) + flange

        # ---- one knee angle: moment arm, force, free-tendon clearance, protrusion at E
        r = route_on_hull(hull, att, th, with_length=False)
        E, D, la = r["E"], r["D"], r["moment_arm"]
        F = tq / la
        ga, ia = [la - 0.02, peak - F / fs, (lim[LIMITS["force_cap"]] - F) / fs], \
            [("moment arm >= 20 mm", "m", 1.0), ("peak force", "N", None), ("drive capacity (require_assist)", "N", None)]
        for u in np.linspace(0.0, 1.0, st.n_tendon_samples):
            p = (E[0] + u * (D[0] - E[0]), E[1] + u * (D[1] - E[1]))
            extra = body if u == 0.0 else 0.0
            for name, d in zip(names, primitive_distances_ca(tissue, p, th)):
                ga.append(d - extra - margin)
                ia.append((f"clearance {'chain body at E' if u == 0.0 else f'tendon u={u:.1f}'} to {name}", "m", 1.0))
        ux, uy = D[0] - E[0], D[1] - E[1]
        un = ca.sqrt(ux * ux + uy * uy)
        ga.append(protr - felt(E, (-uy / un, ux / un), th))
        ia.append(("protrusion at E", "m", 1.0))
        angle = ca.Function("design_angle", [z, peak, sh, th, tq], [ca.vertcat(*ga), la, F])

        # ---- once: the shape's own constraints, D's standoff, the formed chain at the last angle
        gs, info = [], []

        def add(expr, name, th_deg=float("nan"), unit="m", scale=1.0):
            gs.append(expr)
            info.append((name, th_deg, unit, scale))

        add(math.pi - 1e-3 - g["tC"], "C within the circle's upper half", unit="rad")
        # the ellipse bends tightest at B (towards its y-end): the element bodies, body_depth_m inside the
        # groove, need an inner radius >= 5 mm there (printable, and neighbouring inner faces do not collide)
        a_, b_, tB = z[0], z[1], z[2]
        rho_B = (a_ * a_ * ca.sin(tB) ** 2 + b_ * b_ * ca.cos(tB) ** 2) ** 1.5 / (a_ * b_)
        add(rho_B - (body + 0.005), "bend radius at B >= body depth + 5 mm")
        add(z[3] - (body + 0.005), "circle radius >= body depth + 5 mm")
        # a -> 0 is a straight start up the shin (the radius at A, b^2 / a, grows without bound); a 1 m
        # radius is straight for any practical purpose (0.8 mm off a line over 40 mm), so stop there
        add(a_ - b_ * b_ / STRAIGHT_RADIUS_M, "straight start (radius at A <= 1 m)")
        add(-0.01 - (-YE_M - z[5]), "A below the knee centre")
        # D sits on the thigh cuff, at the bottom of the thigh mount's ferrule seat: its standoff from
        # the thigh surface at theta = 0 is at least the mount's depth (and the margin), at most the bracket
        d_thigh = None
        for pr, d in zip(prims, primitive_distances_ca(tissue, (z[8], z[7]), 0.0)):
            if pr.body == "thigh" and pr.kind == "capsule":  # the thigh's capsules, not the knee's circles
                d_thigh = d if d_thigh is None else ca.fmin(d_thigh, d)
        add(d_thigh - standoff_min, "D standoff >= thigh mount depth")
        add(standoff_max - d_thigh, "D standoff <= standoff_max")
        # fully formed at the last angle: D on the inner side of C's tangent line
        th_last = st.kfa[-1]
        thd = math.degrees(th_last)
        r = route_on_hull(hull, att, th_last, with_length=False)
        D = r["D"]
        tCx, tCy = hull.arcs[1].tangent(hull.arcs[1].t1)
        Cx, Cy = hull.vertices[3]
        add(tCx * (D[1] - (Cy + oy)) - tCy * (D[0] - (Cx + ox)), "chain fully formed", thd)
        # the chain's end C as it forms: E reaches C at the angle theta_C where D, turning with the thigh,
        # crosses C's tangent line; the end's clearance from the thigh is smallest there (before it E
        # runs towards C, after it the thigh turns away), and a 5 deg grid steps over it: up to 4 mm
        # less than at the grid's angles, for the women of the survey (the dense check's minimum sat
        # at 131-134 deg, chain against lower thigh, and a refinement raised the margin everywhere).
        # f(theta) = tC x (D(theta) - C) = A sin + B cos + K = R sin(theta + phi) + K, D(theta) the rotated
        # (c4, c3); the chain completes where f rises through 0: theta + phi = asin(-K / R), in closed form.
        # (Newton from the last angle diverged where the root was far from it or f'(145 deg) <= 0: of 62
        # random designs formed before 110 deg, 4 were checked at another angle, up to 142 deg, up to
        # 6 mm less strict; the 45 completing at 110-145 deg agreed.) The root is taken in
        # [last - 3 pi / 2, last + pi / 2), so the wrap's jump lies far from the clamp's window, then
        # clamped to [COMPLETION_MIN_DEG, the last angle]: a chain formed earlier is checked at 110 deg
        # (formed there too), one not yet formed at the last angle (infeasible) at the last angle
        A = tCx * att["c4"] + tCy * att["c3"]
        B = tCx * att["c3"] - tCy * att["c4"]
        K = tCy * (Cx + ox) - tCx * (Cy + oy)
        # asin(-K / R) as atan2(-K, sqrt(R^2 - K^2)); |K| >= R: f keeps its sign (no completion), the angle
        # is then f's extremum, a continuous limit. The floor under the root keeps the derivative finite
        # (asin's is infinite at +-1: clipping it gave NaN Jacobians, inf * 0, in IPOPT's cold starts)
        thc = ca.atan2(-K, ca.sqrt(ca.fmax(A * A + B * B - K * K, 1e-12))) - ca.atan2(B, A)
        lo_wrap = th_last - 1.5 * math.pi
        thc = thc - 2.0 * math.pi * ca.floor((thc - lo_wrap) / (2.0 * math.pi))
        thc = ca.fmin(ca.fmax(thc, math.radians(COMPLETION_MIN_DEG)), th_last)
        for name, d in zip(names, primitive_distances_ca(tissue, (Cx + ox, Cy + oy), thc)):
            add(d - body - margin, f"clearance chain end C as it forms to {name}")
        # the whole chain, now formed, clears the tissue with its body and stays within the limit
        ns_ = st.n_chain_samples
        k_s = 0
        for arc, nn, first in ((hull.arcs[0], ns_ // 2, 0), (hull.arcs[1], ns_ - ns_ // 2, 1)):
            for u in np.linspace(0.0, 1.0, nn + 1)[first:]:  # A itself too: its ray to the shin
                t = arc.t0 + u * (arc.t1 - arc.t0)
                px, py = arc.point(t)
                tx, ty = arc.tangent(t)
                tn = ca.sqrt(tx * tx + ty * ty)
                pnt, nrm = (px + ox, py + oy), (-ty / tn, tx / tn)
                for name, d in zip(names, primitive_distances_ca(tissue, pnt, th_last)):
                    add(d - body - margin, f"clearance chain body sample {k_s} to {name}", thd)
                add(protr - felt(pnt, nrm, th_last), f"protrusion chain sample {k_s}", thd)
                k_s += 1
        once = ca.Function("design_once", [z, sh], [ca.vertcat(*gs)])
        n_once = len(gs)

        # ---- the NLP: the angle function mapped over the grid (MX), with the demand as parameters
        x = ca.MX.sym("x", 10)
        P = ca.MX.sym("p", self.n_p)
        zx, px_ = x[:9], x[9]
        shx = ca.vertcat(P[:ns], P[ns + 2 * n:])
        kfa = ca.DM(list(st.kfa)).T
        G, LA, FF = angle.map(n)(ca.repmat(zx, 1, n), ca.repmat(px_, 1, n), ca.repmat(shx, 1, n), kfa,
                                 P[self._sl["tau"]].T)
        dk = ca.DM(np.diff(np.asarray(st.kfa))).T
        travel = ca.sum2(0.5 * (LA[:, 1:] + LA[:, :-1]) * dk) + P[self._sl["extra"]][1]
        w = P[self._sl["w_mean"]]
        fsx, twx = P[self._sl["extra"]][0], P[self._sl["extra"]][4]
        limx = P[self._sl["lim"]]
        mean = ca.mtimes(FF, w) / fsx
        terms = ca.vertcat(px_, limx[LIMITS["mean_weight"]] * mean, twx * travel / PULLEY_RADIUS_M)
        gx = ca.vertcat(once(zx, shx), ca.vec(G), limx[LIMITS["travel"]] - travel)
        for thk in st.kfa:
            for name, unit, scale in ia:
                info.append((name, math.degrees(thk), unit, scale))
        info.append(("tendon travel <= travel_max", float("nan"), "m", 1.0))
        self.info = info
        self._n_once, self._n_angle = n_once, len(ia)
        f = ca.sum1(terms)
        self.fun = ca.Function("design_nlp", [x, P], [f, gx, FF.T, terms, travel],
                               ["x", "p"], ["f", "g", "force", "terms", "travel"])
        self._nlp = {"x": x, "p": P, "f": f, "g": gx}


    def scales(self, force_scale_N: float) -> np.ndarray:
        """Per-constraint factor to the constraint's unit (the force constraints are scaled by F_s)."""
        return np.array([force_scale_N if s is None else s for (_, _, _, s) in self.info])

    def parameters(self, tissue: KneeTissue, tau_Nm, *, force_scale_N: float, belt_extension_m: float,
                   standoff_min_m: float, standoff_max_m: float, travel_weight: float, margin_m: float,
                   protrusion_max_m: float, force_cap_N: float | None = None, travel_max_m: float | None = None,
                   mean_weight: float = 0.5) -> np.ndarray:
        """The parameter vector of one solve.

        Parameters
        ----------
        tissue : KneeTissue, of this structure's primitives
        tau_Nm : (n,) float, assisted demand ``P tau`` on the grid [N m] (0 where none is needed)
        force_scale_N : float, the force scale F_s of the objective and the force constraints [N]
        belt_extension_m : float, the belt's extension added to the tendon travel [m]
        standoff_min_m, standoff_max_m : float, D's standoff range from the thigh [m]
        travel_weight : float, weight of the pulley rotation [N/rad]
        margin_m, protrusion_max_m : float, clearance margin and protrusion limit [m]
        force_cap_N, travel_max_m : float or None, drive capacity [N] and travel limit [m] (None: none)
        mean_weight : float, weight of the mean force

        Returns
        -------
        (n_p,) float
        """
        st = self.structure
        if tuple((p.name, p.body, p.kind) for p in tissue.primitives) != st.primitives:
            raise ValueError("the tissue's primitives differ from this NLP's structure")
        tau = np.asarray(tau_Nm, dtype=float)
        if tau.shape != (len(st.kfa),):
            raise ValueError(f"tau_Nm has shape {tau.shape}, the grid has {len(st.kfa)} angles")
        tau = np.maximum(tau, 0.0)
        pos = tau > 0
        w = np.where(pos, 1.0 / max(int(pos.sum()), 1), 0.0)
        lim = np.zeros(len(LIMITS))
        lim[LIMITS["margin"]], lim[LIMITS["protrusion"]] = margin_m, protrusion_max_m
        lim[LIMITS["force_cap"]] = NO_CAP if force_cap_N is None else force_cap_N
        lim[LIMITS["travel"]] = NO_CAP if travel_max_m is None else travel_max_m
        lim[LIMITS["mean_weight"]] = mean_weight
        tis = np.array([[p.p0[0], p.p0[1], p.p1[0], p.p1[1], p.radius] for p in tissue.primitives]).ravel()
        brg = np.array(skin_bridge_segments(tissue), dtype=float).reshape(-1)
        if brg.size != 4 * st.n_bridges:
            raise ValueError("the tissue's skin bridges differ from this NLP's structure")
        extra = np.array([force_scale_N, belt_extension_m, standoff_min_m, standoff_max_m, travel_weight])
        return np.concatenate([lim, tis, brg, tau, w, extra])

    def with_limits(self, p, *, margin_m=None, protrusion_max_m=None, force_cap_N="keep", standoff_min_m=None):
        """A copy of the parameter vector ``p`` with some limits changed [m, N]."""
        q = np.array(p, dtype=float)
        sl = self._sl["lim"].start
        if margin_m is not None:
            q[sl + LIMITS["margin"]] = margin_m
        if protrusion_max_m is not None:
            q[sl + LIMITS["protrusion"]] = protrusion_max_m
        if force_cap_N != "keep":
            q[sl + LIMITS["force_cap"]] = NO_CAP if force_cap_N is None else force_cap_N
        if standoff_min_m is not None:
            q[self._sl["extra"].start + 2] = standoff_min_m
        return q

    def solver(self, start: str = "warm", *, expand: bool = True):
        """The IPOPT solver for a ``"warm"`` start (a point near an optimum), a ``"dual"`` one (a point
        and its constraint multipliers, near an optimum: a neighbour's from the shipped anchors, or the
        optimum a refinement starts from) or a ``"cold"`` one (the scaled Table I, a perturbed start),
        built on first use.

        They differ in the barrier parameter's start, :data:`MU_INIT`. IPOPT's default 0.1 pushes a
        start near the optimum far into the interior and then takes hundreds of iterations back. A
        small one keeps it there: restarted at the 1.89 m optimum, IPOPT took 72 iterations with 1e-3,
        20 with 1e-4 and 14 with 1e-5; from the shipped table's rows for 12 survey subjects 1509
        iterations in all with 1e-3 and 675 with 1e-5, to optima 0-5 % lower (bench/bench_optimizer.py).
        Given the multipliers too (:data:`DUAL_OPTIONS`, IPOPT's warm-start initial point, the bound
        pushes at 1e-4), the restart at the 1.89 m optimum took 6 iterations, and the 12 subjects
        started from their nearest of 60 solved survey subjects 258 in all (0.5 s per subject).

        A cold start updates the barrier adaptively (:data:`MU_STRATEGY`): from the scaled Table I for
        1.89 m, 100 kg the monotone update took 858 iterations, the adaptive one 92 (each about twice
        as dear), to the same optimum (dense peak force 1743.6 N against 1750.1 N with the refinement);
        near an optimum the monotone update from a small mu is the quicker one.

        ``expand``: IPOPT on the NLP expanded to one SX graph (exact derivatives of the whole graph),
        or on the MX graph of the mapped per-angle function with a quasi-Newton Hessian
        (:data:`MX_HESSIAN`). Measured for 1.89 m on this machine: the expanded solver takes about
        1.9 s to build and 20 ms per iteration; the MX one with the exact Hessian 0.9 s and 48 ms, with
        L-BFGS a sixth of that build. So the MX solver suits a few iterations once in a process
        (``exodesign fit`` from its anchor), the expanded one every solve of a population or a multistart.
        """
        import casadi as ca

        with self._solve_lock:
            if start not in MU_INIT:
                raise ValueError(f"start = {start!r}: expected one of {sorted(MU_INIT)}")
            key = (start, bool(expand))
            slv = self._solvers.get(key)
            if slv is None:
                opts = dict(self._opts, **({"ipopt.mu_init": MU_INIT[start]} if MU_INIT.get(start) else {}),
                            **({"ipopt.mu_strategy": MU_STRATEGY[start]} if MU_STRATEGY.get(start) else {}),
                            **(dict(DUAL_OPTIONS, **{"ipopt.max_iter": min(DUAL_MAX_ITER, self.structure.max_iter)})
                               if start == "dual" else {}),
                            **({} if expand else {"ipopt.hessian_approximation": MX_HESSIAN}), expand=bool(expand))
                slv = self._solvers[key] = ca.nlpsol(f"design_{start}{'' if expand else '_mx'}", "ipopt",
                                                     self._nlp, opts)
        return slv

    def solve(self, z0, peak0, p, lower, upper, *, start: str = "warm", lam_g0=None, expand: bool = True):
        """One IPOPT run from ``z0`` (9,) and ``peak0`` (scaled peak) with parameters ``p``.

        ``start`` is ``"warm"``, ``"dual"`` or ``"cold"`` (:meth:`solver`); a ``"dual"`` start takes the
        constraint multipliers ``lam_g0`` (n_g,) of the scaled problem; ``expand`` chooses the expanded
        or the MX solver (:meth:`solver`).

        Returns
        -------
        dict: ``z`` (9,), ``peak`` (scaled), ``f`` (scaled objective), ``g`` (constraints) and
        ``lam_g`` (their multipliers), ``status`` (IPOPT's return status), ``success`` (bool),
        ``iterations`` (int), ``seconds`` (wall) [s]
        """
        t0 = time.perf_counter()
        x0 = np.r_[np.asarray(z0, dtype=float), float(peak0)]
        if (start == "dual") != (lam_g0 is not None):
            raise ValueError("a 'dual' start, and only it, takes the multipliers lam_g0")
        extra = {} if lam_g0 is None else {"lam_g0": np.asarray(lam_g0, dtype=float).reshape(-1)}
        if lam_g0 is not None and extra["lam_g0"].shape != (self.n_g,):
            raise ValueError(f"lam_g0 has {extra['lam_g0'].size} multipliers, the NLP {self.n_g} constraints")
        lbx, ubx = np.r_[np.asarray(lower, dtype=float), 0.0], np.r_[np.asarray(upper, dtype=float), 100.0]
        with self._solve_lock:
            slv = self.solver(start, expand=expand)
            sol = slv(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=0.0, ubg=np.inf, **extra)
            st = slv.stats()
        status = st.get("return_status", "unknown")
        x = np.asarray(sol["x"], dtype=float).ravel()
        return dict(z=x[:9], peak=float(x[9]), f=float(sol["f"]), g=np.asarray(sol["g"], dtype=float).ravel(),
                    lam_g=np.asarray(sol["lam_g"], dtype=float).ravel(), status=status,
                    success=bool(st.get("success", False)) and status in ("Solve_Succeeded",
                                                                         "Solved_To_Acceptable_Level"),
                    iterations=int(st.get("iter_count", 0)), seconds=time.perf_counter() - t0)

    def evaluate(self, z, peak, p):
        """``(f, g, force (n,), terms (3,), travel)`` at a point (scaled as built; NumPy)."""
        out = self.fun(np.r_[np.asarray(z, dtype=float), float(peak)], p)
        return tuple(np.asarray(v, dtype=float).ravel() if i in (1, 2, 3) else float(v) for i, v in enumerate(out))


def constraint_keys(info) -> list:
    """``(name, angle [deg] rounded to 1e-6, or None)`` of each constraint of a layout (``DesignNLP.info``):
    what identifies a constraint across layouts."""
    return [(nm, None if th != th else round(float(th), 6)) for nm, th, _, _ in info]


def map_multipliers(lam, keys, to_keys) -> tuple:
    """Multipliers of the layout ``keys`` carried over to the layout ``to_keys``, by constraint name and angle.

    A constraint of ``to_keys`` that ``keys`` lacks gets 0 (inactive); one of ``keys`` that ``to_keys``
    lacks is dropped. Exact for a layout that only adds or drops constraints inactive at the point.

    Parameters
    ----------
    lam : (n,) float, multipliers in the order of ``keys``
    keys, to_keys : lists of :func:`constraint_keys`

    Returns
    -------
    ((m,) float, int): the multipliers in the order of ``to_keys``, and how many were found
    """
    where = {k: j for j, k in enumerate(keys)}
    idx = np.array([where.get(k, -1) for k in to_keys], dtype=int)
    lam = np.asarray(lam, dtype=float)
    return np.where(idx >= 0, lam[np.maximum(idx, 0)], 0.0), int(np.sum(idx >= 0))


def nlp_source_hash() -> str:
    """SHA-1 of the sources that make the NLP (:data:`NLP_SOURCES`, as installed)."""
    from importlib import resources

    h = hashlib.sha1()
    for rel in NLP_SOURCES:
        h.update(rel.encode())
        h.update((resources.files("exodesign") / rel).read_bytes())
    return h.hexdigest()


def _structure_record(st: NLPStructure) -> str:
    return repr(st)


def _load_shipped(st: NLPStructure, n_p: int):
    """The shipped functions of ``st``: (fun, info, n_once, n_angle), or None when there are none for this
    structure, these sources (:func:`nlp_source_hash`) and this CasADi version, or CasADi cannot read them."""
    import gzip
    import json
    from importlib import resources

    import casadi as ca

    data = resources.files("exodesign") / "data"
    try:
        rec = json.loads((data / SHIPPED_NLP[1]).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    if rec.get("structure") != _structure_record(st) or rec.get("sources") != nlp_source_hash() or rec["n_p"] != n_p:
        return None
    # another CasADi may read the text form yet build another graph from it (its operations' meaning, its
    # serializer's defaults): the copy is used with the CasADi that wrote it only, otherwise built (0.7 s)
    if rec.get("casadi") != ca.__version__:
        return None
    try:
        fun = ca.Function.deserialize(gzip.decompress((data / SHIPPED_NLP[0]).read_bytes()).decode())
    except Exception:  # noqa: BLE001 - another CasADi's serialization: build instead
        return None
    info = [(nm, float("nan") if th is None else th, unit, scale) for nm, th, unit, scale in rec["info"]]
    return fun, info, rec["n_once"], rec["n_angle"]


def write_shipped(nlp: "DesignNLP", folder) -> list:
    """Write ``nlp``'s functions and record to ``folder`` (:data:`SHIPPED_NLP`); returns the paths."""
    import gzip
    import json
    from pathlib import Path

    import casadi as ca

    folder = Path(folder)
    rec = {"structure": _structure_record(nlp.structure), "sources": nlp_source_hash(), "n_p": nlp.n_p,
           "n_g": nlp.n_g, "fingerprint": nlp.fingerprint, "casadi": ca.__version__,
           "n_once": nlp._n_once, "n_angle": nlp._n_angle,
           "info": [(nm, None if th != th else th, unit, scale) for nm, th, unit, scale in nlp.info]}
    paths = [folder / SHIPPED_NLP[0], folder / SHIPPED_NLP[1]]
    paths[0].write_bytes(gzip.compress(nlp.fun.serialize().encode(), 6, mtime=0))
    paths[1].write_text(json.dumps(rec, indent=0) + "\n", encoding="utf-8")
    return paths


_CACHE: dict = {}
_LOCK = threading.Lock()


def design_nlp(structure: NLPStructure) -> DesignNLP:
    """The :class:`DesignNLP` of ``structure``, built on first use in this process and then reused.

    A solve keeps no state between calls (IPOPT starts from the given point, with no multipliers
    carried over), so a subject's result does not depend on which subjects the process solved
    before; tests/test_optimize.py checks that the NLP built for one subject gives another
    subject's numbers exactly as a fresh build does. A lock keeps threads (a Dask worker's) from
    building the same structure twice.
    """
    with _LOCK:
        nlp = _CACHE.get(structure)
        if nlp is None:
            nlp = _CACHE[structure] = DesignNLP(structure)
    return nlp


def clear_nlp_cache() -> None:
    """Forget the built NLPs (the next :func:`design_nlp` builds afresh)."""
    with _LOCK:
        _CACHE.clear()
