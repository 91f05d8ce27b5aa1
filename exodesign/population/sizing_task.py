"""The one adapter between the population machinery and the per-subject sizing and check.

Everything population-scale sizes a person through :func:`size_subject` and checks a
design on a person through :func:`check_design` (the checks of ``exodesign check``)
or, for the size chart's many design x person pairs, :func:`check_matrix` (the same
quantities with the routing and the formed chain computed once per design). To move
the population to another sizing (issue 9's posture envelope and design space) only
this module changes.

Tasks are plain functions of picklable items, seeded by their subject index, so the
same item gives the same row in any process, local or on a Dask worker.
"""

from __future__ import annotations

import inspect
import time
import traceback
import warnings

import numpy as np

from ..checks import InfeasibleDesignError, InputError, InputTypeError
from ..design import Design, design_from_optimization
from ..human import DEFAULT_PAYLOAD_KG, Subject
from ..optimize import evaluate_design, optimize_design
from ..sizing.evaluate import DENSE_TOL_M
from ..tissue import KneeTissue
from .anthropometry import Person, person_from_measures

__all__ = [
    "SIZING_DEFAULTS",
    "size_subject",
    "check_design",
    "serves_mask",
    "check_matrix",
    "design_geometries",
    "design_postures",
    "geometry_figures",
    "sizing_options",
    "sweep_task",
    "matrix_task",
    "ROW_COLUMNS",
]

#: Options of the sizing, their defaults and units (the population runs one start per subject; the
#: IPOPT iteration limit is optimize_design's own, so that a person sized here is sized as ``fit`` would).
SIZING_DEFAULTS = {"margin_m": 0.010, "protrusion_max_m": 0.050, "assist": 1.0, "payload_kg": DEFAULT_PAYLOAD_KG,
                   "n_starts": 1, "max_iter": inspect.signature(optimize_design).parameters["max_iter"].default}

#: Columns of a sweep row (units in the names; profile and attachment constants in m).
ROW_COLUMNS = ("index", "subject_id", "sex", "stature_mm", "mass_kg", "lower_thigh_circumference_mm",
               "thigh_circumference_mm", "calf_circumference_mm", "knee_height_mid_patella_mm", "seed", "status",
               "reason", "seconds", "cpu_seconds", "peak_force_N", "mean_force_N", "max_assist_fraction", "min_clearance_m",
               "max_protrusion_m", "xc", "yc", "R", "xe", "ye", "a", "b", "x_b", "x_c", "c1", "c2", "c3", "c4")


def sizing_options(**opts) -> dict:
    """:data:`SIZING_DEFAULTS` updated by ``opts``; an unknown option is an :class:`InputError`."""
    bad = sorted(set(opts) - set(SIZING_DEFAULTS))
    if bad:
        raise InputError(f"unknown sizing option(s) {bad}; expected {sorted(SIZING_DEFAULTS)}")
    return {**SIZING_DEFAULTS, **opts}


def _person_columns(person: Person, tissue: KneeTissue) -> dict:
    m = tissue.measures_m
    return {"subject_id": person.subject_id, "sex": person.sex, "stature_mm": person.measures["stature_mm"],
            "mass_kg": person.mass_kg, "lower_thigh_circumference_mm": 1e3 * m["lower_thigh_circumference"],
            "thigh_circumference_mm": 1e3 * m["thigh_circumference"],
            "calf_circumference_mm": 1e3 * m["calf_circumference"],
            "knee_height_mid_patella_mm": 1e3 * m["knee_height"]}


def size_subject(subject: Subject, tissue: KneeTissue, seed: int, *, name: str = "design", **opts) -> dict:
    """Size one person with today's :func:`exodesign.optimize.optimize_design` (the adapter).

    Parameters
    ----------
    subject : Subject
    tissue : KneeTissue, the person's tissue (from their measures)
    seed : int, seed of the multistart perturbations
    name : str, name of the design record
    opts : options of :data:`SIZING_DEFAULTS`

    Returns
    -------
    dict, ``status`` ("ok", "infeasible", "not converged", "bad input" or "error"), ``reason`` (str, ""
    when ok), ``seconds`` (wall) and ``cpu_seconds`` (this process) [s], the evaluation figures, the profile and attachment constants [m] and
    ``design`` (the JSON record of :class:`~exodesign.design.Design`, None unless ok). A failure is a
    row, never an exception, so that the rest of a sweep goes on.
    """
    o = sizing_options(**opts)
    t0, c0 = time.perf_counter(), time.process_time()
    row = {"seed": int(seed), "status": "ok", "reason": "", "design": None}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = optimize_design(subject, tissue=tissue, margin_m=o["margin_m"], protrusion_max_m=o["protrusion_max_m"],
                                  assist=o["assist"], payload_kg=o["payload_kg"], n_starts=o["n_starts"], seed=seed,
                                  max_iter=o["max_iter"], workers=1, shapely_check=False)
        ev = res.evaluation
        row.update(peak_force_N=ev.peak_force_N, mean_force_N=ev.mean_force_N,
                   max_assist_fraction=ev.max_assist_fraction, min_clearance_m=ev.min_clearance_m,
                   max_protrusion_m=ev.max_protrusion_m, **res.profile.to_dict(), **res.attachment.to_dict())
        if not res.success:
            msgs = "; ".join(str(w.message) for w in caught) or "the dense check failed"
            row.update(status="not converged", reason=msgs)
        else:
            row["design"] = design_from_optimization(res, subject, name=name, payload_kg=o["payload_kg"]).to_json_dict()
    except InfeasibleDesignError as exc:
        row.update(status="infeasible", reason=f"{exc.constraint}: {exc}")
    except (InputError, InputTypeError) as exc:
        row.update(status="bad input", reason=str(exc))
    except Exception as exc:  # noqa: BLE001 - recorded with its reason; the sweep goes on
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        row.update(status="error", reason=f"{type(exc).__name__}: {exc} ({tb.filename.rsplit('/', 1)[-1]}:{tb.lineno})")
    # wall time, and this process's CPU time (what an unshared core would take)
    row["seconds"], row["cpu_seconds"] = time.perf_counter() - t0, time.process_time() - c0
    return row


def serves_mask(min_clearance_m, max_protrusion_m, max_assist_fraction, *, margin_m: float,
                protrusion_max_m: float, target_assist: float = 0.0):
    """Whether designs serve people: the pass rule of ``exodesign check`` plus the assistance target.

    Clearance and protrusion pass within :data:`exodesign.sizing.evaluate.DENSE_TOL_M` (0.5 mm) of
    the margin and the limit, as ``exodesign check`` and ``fit``'s dense check accept them, so that a
    size chart counts as served exactly the people ``exodesign check`` passes.

    Parameters
    ----------
    min_clearance_m, max_protrusion_m : array_like float, dense-check figures [m] (any shape, broadcast)
    max_assist_fraction : array_like float, deliverable assistance (fraction of the demand)
    margin_m, protrusion_max_m : float, clearance margin and protrusion limit [m]
    target_assist : float, assistance fraction that must be deliverable

    Returns
    -------
    bool ndarray of the broadcast shape
    """
    return ((np.asarray(min_clearance_m) >= margin_m - DENSE_TOL_M)
            & (np.asarray(max_protrusion_m) <= protrusion_max_m + DENSE_TOL_M)
            & (np.asarray(max_assist_fraction) >= target_assist))


def check_design(design: Design, subject: Subject, tissue: KneeTissue, *, margin_m: float = 0.010,
                 protrusion_max_m: float = 0.050, target_assist: float = 0.0, payload_kg: float = DEFAULT_PAYLOAD_KG,
                 use_shapely: bool = False) -> dict:
    """The checks of ``exodesign check`` (and the assistance target) of one design on one person.

    The design's own belt (``design.elastic``, Type 1 when absent) gives the deliverable assistance,
    and the pass rule is :func:`serves_mask`'s (``exodesign check``'s 0.5 mm tolerance).

    Returns
    -------
    dict, ``serves`` (bool), ``failed`` (list of "clearance", "protrusion", "assist"),
    ``min_clearance_m``, ``max_protrusion_m``, ``max_assist_fraction``
    """
    from ..elastic import ElasticElement

    belt = ElasticElement.from_dict(design.elastic) if design.elastic else None  # the design's own belt
    ev = evaluate_design(design.profile, design.attachment, subject, tissue=tissue, elastic=belt,
                         postures=design_postures(design, payload_kg), use_shapely=use_shapely)
    lim = dict(margin_m=margin_m, protrusion_max_m=protrusion_max_m)
    failed = [n for n, ok in (("clearance", serves_mask(ev.min_clearance_m, -np.inf, np.inf, **lim)),
                              ("protrusion", serves_mask(np.inf, ev.max_protrusion_m, np.inf, **lim)),
                              ("assist", ev.max_assist_fraction >= target_assist)) if not ok]
    return {"serves": not failed, "failed": failed, "min_clearance_m": ev.min_clearance_m,
            "max_protrusion_m": ev.max_protrusion_m, "max_assist_fraction": ev.max_assist_fraction}


def design_geometries(designs) -> list:
    """The person-independent part of the dense check of each design, each with its own belt
    (:func:`exodesign.sizing.evaluate.design_geometry`): compute it once and pass it to
    :func:`check_matrix` for every person.

    Parameters
    ----------
    designs : sequence of Design

    Returns
    -------
    list of DesignGeometry
    """
    from ..elastic import ElasticElement
    from ..sizing.evaluate import design_geometry

    return [design_geometry(d.profile, d.attachment, elastic=ElasticElement.from_dict(d.elastic) if d.elastic else None)
            for d in designs]


def check_matrix(designs, subject: Subject, tissue: KneeTissue, *, payload_kg: float = DEFAULT_PAYLOAD_KG,
                 geometries=None):
    """Clearance, protrusion and deliverable assistance of several designs on one person.

    Exactly the checks of ``exodesign check`` (:func:`exodesign.sizing.evaluate.evaluate_design`,
    every 1 deg, NumPy, without the shapely cross-check), each design with its own belt and posture
    envelope (:func:`design_postures`): the same
    numbers bit for bit, from the designs' :class:`~exodesign.sizing.evaluate.DesignGeometry` (routing,
    formed chains, normals, moment arm and capacity, which do not depend on the person) and the
    person's demand, both computed once.

    Parameters
    ----------
    designs : sequence of Design (m of them)
    subject : Subject
    tissue : KneeTissue, the person's tissue
    payload_kg : float, payload in the hands [kg]
    geometries : list of DesignGeometry or None, :func:`design_geometries` of ``designs`` (None
        computes them: pass them to check many people)

    Returns
    -------
    (m, 3) float: min clearance [m], max protrusion [m], max assist fraction, one row per design
    """
    from ..sizing.evaluate import demand_curve

    geoms = design_geometries(designs) if geometries is None else list(geometries)
    if len(geoms) != len(designs):
        raise InputError(f"geometries: {len(geoms)} for {len(designs)} designs")
    out = np.empty((len(geoms), 3))
    # the subject's demand once per posture envelope (a chart's designs share one), for every design
    th = np.radians(np.arange(0.0, 146.0, 1.0))
    taus = {}
    for i, (d, g) in enumerate(zip(designs, geoms)):
        lim = design_postures(d, payload_kg)
        if lim not in taus:
            taus[lim] = demand_curve(subject, th, postures=lim)[0]
        out[i] = geometry_figures(g, tissue, taus[lim])
    return out


def design_postures(design: Design, payload_kg: float = DEFAULT_PAYLOAD_KG):
    """The posture envelope ``exodesign check`` takes the demand from: the design's own (the one it was
    sized for, ``design.postures``), else the default preset, with the payload ``payload_kg`` [kg].

    Returns
    -------
    PostureLimits
    """
    from ..body.postures import PostureLimits, posture_limits

    own = PostureLimits.from_dict(design.postures) if design.postures is not None else None
    return posture_limits(own, payload_kg=payload_kg)


def geometry_figures(geometry, tissue: KneeTissue, tau) -> tuple:
    """Min clearance [m], max protrusion [m] and deliverable assistance (at most 10) of one design's
    :class:`~exodesign.sizing.evaluate.DesignGeometry` on a person's tissue and demand ``tau``
    ((146,) float [N m] on the 1 deg grid): the figures of ``evaluate_design`` without the rest of its
    record (:func:`exodesign.sizing.evaluate.geometry_extremes`)."""
    from ..sizing.evaluate import _demand, assist_fraction, geometry_extremes

    tau = _demand(None, geometry.theta, None, tau)
    clear, protr = geometry_extremes(geometry, tissue)
    return clear, protr, assist_fraction(geometry.capacity_N * geometry.moment_arm_m, tau)  # at most 10


# ---------------------------------------------------------------------------- executor tasks
def sweep_task(item) -> dict:
    """Executor task: ``item = (index, person dict, options)`` -> sweep row (seed = index)."""
    index, pdata, opts = item
    person = person_from_measures(pdata)
    tissue = person.tissue()
    row = {"index": int(index), **_person_columns(person, tissue)}
    row.update(size_subject(person.subject(), tissue, int(index), name=f"subject-{index:05d}", **opts))
    return row


def matrix_task(item) -> dict:
    """Executor task: ``item = (key, [(index, person dict)], design dicts, payload_kg)`` -> check rows."""
    key, people, design_dicts, payload_kg = item
    designs = [Design.from_json_dict(d) for d in design_dicts]
    geoms = design_geometries(designs)  # once per task, for every person of it
    rows = {}
    for index, pdata in people:
        person = person_from_measures(pdata)
        rows[int(index)] = check_matrix(designs, person.subject(), person.tissue(), payload_kg=payload_kg,
                                        geometries=geoms).tolist()
    return {"key": key, "rows": rows}
