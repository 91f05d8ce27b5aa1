"""A design on a body: demand, clearance and protrusion as the wearer feels them, drive capacity.

Demand. :func:`demand_curve` is the largest per-leg knee torque over the posture
envelope (:class:`exodesign.body.postures.PostureLimits`, default ``"lifting"``) at
each knee flexion, the workspace scan of :func:`exodesign.human.scan_workspace`.

The chain's section. The tendon runs in a groove whose bottom is the profile
curve (eq. 1). The element's flanges stand ``groove_depth_m`` outside it and its
body reaches ``body_depth_m`` inside it, towards the leg (:class:`ChainSection`,
the defaults of :class:`exodesign.fabrication.ChainGeometry`: 4.6 mm and 14 - 4.6 = 9.4 mm).

Clearance counts the chain's body: the formed chain's clearance is its groove
bottom's distance from the tissue minus ``body_depth_m``; the free tendon D-E
counts as a line. The design's clearance is the smaller of the two.

Protrusion is the chain's outer surface distance from the skin under it: from each
formed-chain point, the ray along the groove's inward normal (towards the leg) is
cast to the tissue (:func:`exodesign.tissue.skin_distance_along`), and the flange
height is added. Over the shank this is the distance to the shin (A is mounted
over the calf), over the knee in flexion the distance to the kneecap and the
femoral condyles in front of it: not the distance to the nearest tissue in any
direction, which near A is the femur circle centred on the knee axis.

Two parts. :func:`design_geometry` computes what does not depend on the person (the routing,
the formed chains, their normals and rays, the moment arm and the capacity) as a
:class:`DesignGeometry`; :func:`evaluate_geometry` checks it on a person (the tissue distances
and the demand). :func:`evaluate_design` is the two in a row, and the size chart computes a
design's geometry once for many people.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..body.postures import PostureLimits, posture_limits
from ..checks import InputError, check_range
from ..elastic import ElasticElement, type1_belt
from ..human import Subject, scan_workspace
from ..paper import ACTUATOR_FORCE_N
from ..profile import ChainProfile
from ..routing import Attachment, moment_arm, route
from ..tissue import (clearance_check, formed_chain, knee_tissue, polyline_min_distance, polyline_segments,
                      segment_distance, skin_distance_along, skin_distance_max)

__all__ = [
    "DENSE_TOL_M",
    "DENSE_HULL_POINTS",
    "ChainSection",
    "DesignEvaluation",
    "DesignGeometry",
    "design_geometry",
    "evaluate_geometry",
    "protrusion_rays",
    "rays_protrusion",
    "demand_curve",
    "demand_scan",
    "scan_demand",
    "evaluate_design",
    "geometry_extremes",
    "assist_fraction",
    "force_capacity_N",
    "felt_protrusion",
    "chain_normals",
]


#: Tolerance of the dense check against a limit [m]: the optimizer's NLP sees a 5 deg grid and
#: sampled chain points, so ``fit`` and ``check`` both accept a design within 0.5 mm of its
#: clearance margin and protrusion limit (one number, so that what ``fit`` writes ``check`` passes).
DENSE_TOL_M = 5e-4
#: Points of the formed chain's polyline in the dense clearance check. Its chords lie inside the
#: convex hull, towards the leg, by at most ds^2 / (8 rho): with the hull under 0.2 m long (ds 1.25 mm)
#: and its tightest bend rho >= 14.4 mm (the bend-radius constraint), 14 um, conservative and far
#: below DENSE_TOL_M (with ``tissue.formed_chain``'s default of 400 points a dense check took 1.5-1.7 times
#: as long; the clearances of four test designs agreed to 0.01 um).
DENSE_HULL_POINTS = 160


@dataclass(frozen=True)
class ChainSection:
    """The chain element's section around the groove bottom (the profile curve) [m].

    Attributes
    ----------
    groove_depth_m : float, flange top above the groove bottom (the outer surface) [m]
    body_depth_m : float, the element body's inner face below the groove bottom [m]

    The defaults are those of :class:`exodesign.fabrication.ChainGeometry` (``groove_depth_m``
    and ``block_height_m - groove_depth_m``); :meth:`from_geometry` reads any other one
    (``tests/test_optimize.py`` checks that the defaults agree).
    """

    groove_depth_m: float = 4.6e-3
    body_depth_m: float = 9.4e-3

    def __post_init__(self):
        for k in ("groove_depth_m", "body_depth_m"):
            object.__setattr__(self, k, check_range(f"ChainSection.{k}", getattr(self, k), 0.0, 0.05, "m"))

    @classmethod
    def from_geometry(cls, geometry) -> "ChainSection":
        """The section of a :class:`exodesign.fabrication.ChainGeometry` (read by attribute)."""
        return cls(float(geometry.groove_depth_m), float(geometry.block_height_m - geometry.groove_depth_m))


def demand_scan(subject: Subject, kfa, payload_kg: float | None = None, *, postures=None):
    """The workspace scan behind :func:`demand_curve` (unit moment arm): its demand and, through
    :func:`exodesign.body.workspace.rescale_scan`, the required force of any design on the same grid.

    Parameters
    ----------
    kfa : (n,) float, knee flexion [rad]
    payload_kg : float or None, payload [kg]; None: the envelope's
    postures : str, PostureLimits or None (default ``"lifting"``)

    Returns
    -------
    WorkspaceScan (``moment_arm_m`` 1 m everywhere)
    """
    return scan_workspace(subject, np.ones(np.size(kfa)), payload_kg, postures=postures,
                          kfa=np.asarray(kfa, dtype=float))


def scan_demand(scan):
    """``(tau, poses)`` of a :func:`demand_scan`: the torque [N m] (0 where no posture is in the envelope
    or no extension torque is needed) and the (ADA, KFA, HFA) of each maximum [rad]."""
    tau = np.where(scan.feasible, scan.tau_max_Nm, 0.0)
    return np.maximum(np.nan_to_num(tau, nan=0.0), 0.0), scan.argmax_pose_rad


def demand_curve(subject: Subject, kfa, payload_kg: float | None = None, *, postures=None):
    """Largest per-leg knee torque over the posture envelope at each KFA (the workspace scan) [N m].

    The parameters are :func:`demand_scan`'s (``kfa`` (n,) [rad]).

    Returns
    -------
    tau : (n,) float [N m] (0 where no posture is in the envelope or no extension torque is needed)
    poses : (n, 3) float, (ADA, KFA, HFA) of the maximum [rad]
    """
    return scan_demand(demand_scan(subject, kfa, payload_kg, postures=postures))


def force_capacity_N(elastic: ElasticElement | None = None) -> float:
    """Largest tendon force the drive can give: min(actuator, belt at its max elongation) [N]."""
    el = elastic or type1_belt()
    return float(min(ACTUATOR_FORCE_N, el.force(el.max_elongation)))


def chain_normals(chain):
    """Unit inward normals (towards the leg) of formed-chain polylines.

    The chain runs from A over the knee front, turning about the knee, so the
    inside is on its left: the normal is the tangent turned +90 deg.

    Parameters
    ----------
    chain : (n, m, 2) float, polylines A..E (:func:`exodesign.tissue.formed_chain`) [m]

    Returns
    -------
    (n, m, 2) float, per vertex (central differences; repeated end points get the last
    segment's normal; a polyline that is only A gets A's normal, -x) [m/m]
    """
    c = np.asarray(chain, dtype=float)
    t = np.gradient(c, axis=1)
    norm = np.linalg.norm(t, axis=-1, keepdims=True)
    # padded repeats of E have a zero or half tangent: carry the last good one forward
    good = norm[..., 0] > 1e-12
    t = np.where(good[..., None], t / np.where(norm > 0, norm, 1.0), np.nan)
    # a chain formed only at A (E = A) runs straight down the shank there: tangent +y
    t[:, 0] = np.where(np.isnan(t[:, 0]), np.array([0.0, 1.0]), t[:, 0])
    for i in range(1, t.shape[1]):
        t[:, i] = np.where(np.isnan(t[:, i]), t[:, i - 1], t[:, i])
    return np.stack([-t[..., 1], t[..., 0]], axis=-1)


def protrusion_rays(profile: ChainProfile, attachment: Attachment, theta, *, n_hull: int = 120):
    """The rays :func:`felt_protrusion` casts, without the repeats of an identical ray (design only).

    From each formed-chain point (``n_hull`` hull samples) along the groove's inward normal; the
    chain is padded with E, and a padded point repeats E and its normal, so one copy of each run
    gives the same largest distance, bit for bit.

    Parameters
    ----------
    profile, attachment : the design
    theta : (n,) float, knee flexion [rad]
    n_hull : int, hull samples of the formed chain

    Returns
    -------
    points, directions : (s, 2) float, ray origins [m] and directions (unnormalised inward normals;
        1 where the normal is not finite) [m/m]
    theta : (s,) float, knee flexion of each ray [rad]
    ok : (s,) bool, the normal is finite (else the ray does not count)
    start : (n,) int, index of each angle's first ray (for ``np.maximum.reduceat``)
    """
    th = np.asarray(theta, dtype=float)
    r = route(profile, attachment, th)
    chain = formed_chain(profile, attachment, r.E, n_hull=n_hull)
    nrm = chain_normals(chain)
    ok = np.all(np.isfinite(nrm), axis=-1)
    nrm = np.where(ok[..., None], nrm, 1.0)
    keep = np.ones(ok.shape, dtype=bool)
    keep[:, 1:] = ~(np.all(chain[:, 1:] == chain[:, :-1], axis=-1) & np.all(nrm[:, 1:] == nrm[:, :-1], axis=-1)
                    & (ok[:, 1:] == ok[:, :-1]))
    thb = np.broadcast_to(th[:, None], chain.shape[:2])
    start = np.r_[0, np.cumsum(keep.sum(axis=1))[:-1]]
    return chain[keep], nrm[keep], thb[keep], ok[keep], start


def rays_protrusion(tissue, points, directions, theta, ok, start, groove_depth_m: float):
    """The largest outer-surface distance from the skin per group of rays [m] (the tissue part).

    Parameters
    ----------
    tissue : KneeTissue
    points, directions, theta, ok, start : the rays of :func:`protrusion_rays` (several designs' rays
        may be concatenated, their ``start`` offset)
    groove_depth_m : float, flange height above the groove bottom [m]

    Returns
    -------
    (n,) float, per group: the largest ray distance to the skin plus the flange height [m]; rays with
    no skin under them are skipped
    """
    d = skin_distance_along(tissue, points, directions, theta)
    d = np.where(ok & np.isfinite(d), d, -np.inf)
    return np.maximum.reduceat(d, start) + groove_depth_m


def felt_protrusion(tissue, profile: ChainProfile, attachment: Attachment, theta, section: ChainSection | None = None,
                    *, n_hull: int = 120):
    """The chain's outer surface distance from the skin under it, per knee angle [m] (module docstring).

    Parameters
    ----------
    tissue : KneeTissue
    profile, attachment : the design
    theta : (n,) float, knee flexion [rad]
    section : ChainSection or None (default :class:`ChainSection`)
    n_hull : int, hull samples of the formed chain

    Returns
    -------
    (n,) float, largest over the formed chain A..E [m] (its groove bottom's ray distance to the skin
    plus the flange height); points with no skin under them are skipped
    """
    sec = section or ChainSection()
    return rays_protrusion(tissue, *protrusion_rays(profile, attachment, theta, n_hull=n_hull), sec.groove_depth_m)


@dataclass(frozen=True)
class DesignGeometry:
    """What the dense check of one design computes without a person (1 deg steps over 0-145 deg).

    Build it with :func:`design_geometry`; :func:`evaluate_geometry` checks it on a person, and many
    people reuse one (the size chart's design x person checks).

    Attributes
    ----------
    profile, attachment : the design
    section : ChainSection
    theta : (146,) float, knee flexion 0-145 deg [rad]
    moment_arm_m : (146,) float [m]
    capacity_N : float, the drive's largest tendon force (:func:`force_capacity_N` of the belt) [N]
    D, E : (146, 2) float, Bowden termination and tangent point [m]
    chain : (146, m, 2) float, the formed chain at :data:`DENSE_HULL_POINTS`, padded with E [m]
    seg_a, seg_b : (s, 2) float, its segments without repeats (:func:`exodesign.tissue.polyline_segments`) [m]
    seg_theta : (s,) float [rad]; seg_start : (146,) int, first segment of each angle
    ray_points, ray_directions, ray_theta, ray_ok, ray_start : the protrusion rays
        (:func:`protrusion_rays`, 120 hull samples)
    """

    profile: ChainProfile
    attachment: Attachment
    section: ChainSection
    theta: np.ndarray
    moment_arm_m: np.ndarray
    capacity_N: float
    D: np.ndarray
    E: np.ndarray
    chain: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_theta: np.ndarray
    seg_start: np.ndarray
    ray_points: np.ndarray
    ray_directions: np.ndarray
    ray_theta: np.ndarray
    ray_ok: np.ndarray
    ray_start: np.ndarray

    @property
    def theta_deg(self) -> np.ndarray:
        """(146,) float, the grid [deg]."""
        return np.arange(0.0, 146.0, 1.0)


def design_geometry(profile: ChainProfile, attachment: Attachment, *, section: ChainSection | None = None,
                    elastic: ElasticElement | None = None) -> DesignGeometry:
    """The person-independent part of :func:`evaluate_design`: routing, formed chains, normals, moment arm
    and capacity on the 1 deg grid 0-145 deg.

    Parameters
    ----------
    profile, attachment : the design (eqs. 1-3) [m]
    section : ChainSection or None (default :class:`ChainSection`)
    elastic : ElasticElement or None, the belt for the capacity (default Type 1)

    Returns
    -------
    DesignGeometry
    """
    sec = section or ChainSection()
    th = np.radians(np.arange(0.0, 146.0, 1.0))
    la = moment_arm(profile, attachment, th)
    r = route(profile, attachment, th)
    chain = formed_chain(profile, attachment, r.E, n_hull=DENSE_HULL_POINTS)
    a, b, row, start = polyline_segments(chain)
    rays = protrusion_rays(profile, attachment, th)
    return DesignGeometry(profile, attachment, sec, r.theta, la, force_capacity_N(elastic), r.D, r.E, chain,
                          a, b, r.theta[row], start, *rays)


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
    min_clearance_m : float, clearance of the chain's body and the free tendon [m] (module docstring)
    shapely_clearance_m : float, the same by shapely [m]
    groove_clearance_m : float, the groove bottom's clearance (the body not counted) [m]
    clearance_at_deg : float [deg], part_at_min : str
    max_protrusion_m : float, largest outer-surface distance from the skin under the chain [m]
    protrusion_m : (n,) float, the same per angle [m]
    capacity_Nm : (n,) float, torque the drive can give, F_cap L_a [N m]
    max_assist_fraction : float, largest P with P tau <= capacity at every KFA
    max_shapely_diff_m : float, largest |analytic - shapely| clearance where it is > 0 [m]
    postures : PostureLimits, the envelope of the demand
    section : ChainSection, the chain section used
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
    groove_clearance_m: float = float("nan")
    protrusion_m: np.ndarray | None = None
    postures: PostureLimits | None = None
    section: ChainSection | None = None


def evaluate_design(profile: ChainProfile, attachment: Attachment, subject: Subject, *, tissue=None,
                    assist: float = 1.0, payload_kg: float | None = None, postures=None, elastic=None,
                    section: ChainSection | None = None, use_shapely: bool = True, demand_Nm=None,
                    summary: bool = False) -> DesignEvaluation:
    """Check a design densely (every 1 deg of knee flexion) with the NumPy geometry and shapely.

    Parameters
    ----------
    profile, attachment : the design (eqs. 1-3) [m]
    subject : Subject, the person it is checked for
    tissue : KneeTissue or None, default :func:`exodesign.tissue.knee_tissue` of the subject
    assist : float, assistance level P as a fraction of the knee torque, in (0, 1]
    payload_kg : float or None, payload in the hands [kg]; None: the envelope's
    postures : str, PostureLimits or None, the posture envelope (default ``"lifting"``)
    elastic : ElasticElement or None, the belt for the capacity (default Type 1)
    section : ChainSection or None, the chain section (default :class:`ChainSection`)
    use_shapely : bool, also compute the shapely clearance (slower)
    summary : bool, the clearance and protrusion as their extremes only (:func:`evaluate_geometry`)
    demand_Nm : (146,) float or None, the subject's demand ``tau`` (100 %) on the 1 deg grid 0-145 deg
        [N m], as :func:`demand_curve` gives it for these postures: pass it to check many designs on
        one subject without repeating the workspace scan; None computes it

    Returns
    -------
    DesignEvaluation

    Raises
    ------
    InputError
        For an assistance level out of range, or a subject who needs no extension torque anywhere.
    """
    assist = check_range("assist", assist, 1e-3, 1.0)
    geometry = design_geometry(profile, attachment, section=section, elastic=elastic)
    return evaluate_geometry(geometry, subject, tissue=tissue, assist=assist, payload_kg=payload_kg, postures=postures,
                             use_shapely=use_shapely, demand_Nm=demand_Nm, summary=summary)


def _demand(subject, th, lim, demand_Nm):
    """The subject's demand ``tau`` (100 %) on the grid ``th``, computed or checked [N m]."""
    if demand_Nm is None:
        tau, _ = demand_curve(subject, th, postures=lim)
    else:
        tau = np.asarray(demand_Nm, dtype=float)
        if tau.shape != th.shape or not np.all(np.isfinite(tau)):
            raise InputError(f"demand_Nm must be {th.size} finite torques on the 1 deg grid [N m], got shape {tau.shape}")
    if not np.any(tau > 0):
        raise InputError("no knee flexion of the workspace needs extension torque: nothing to assist")
    return tau


def assist_fraction(capacity_Nm, tau) -> float:
    """Largest P with P tau <= capacity at every KFA (at most 10).

    Parameters
    ----------
    capacity_Nm, tau : (n,) float, the drive's torque capacity and the demand on one grid [N m]
    """
    with np.errstate(divide="ignore"):
        ratio = np.where(tau > 0, capacity_Nm / np.where(tau > 0, tau, 1.0), np.inf)
    return float(min(ratio.min(), 10.0))


def geometry_extremes(geometry: DesignGeometry, tissue) -> tuple:
    """The smallest clearance and the largest felt protrusion of a design on a tissue [m], exactly, by pruning.

    The ``min_clearance_m`` and ``max_protrusion_m`` of :func:`evaluate_geometry`, bit for bit, without
    its per-angle record: the free tendon's segment distances, the formed chain's by
    :func:`exodesign.tissue.polyline_min_distance` less the body, the rays by
    :func:`exodesign.tissue.skin_distance_max` plus the flange.

    Parameters
    ----------
    geometry : DesignGeometry
    tissue : KneeTissue

    Returns
    -------
    (float, float): min clearance [m], max protrusion [m]
    """
    g = geometry
    off = g.section.body_depth_m
    dt = segment_distance(tissue, g.D, g.E, g.theta)
    # min over angles of min(tendon, chain - off) is min(min tendon, min chain - off): x - off is monotone
    clear = np.minimum(dt.min(), polyline_min_distance(tissue, g.seg_a, g.seg_b, g.seg_theta, g.seg_start) - off)
    # the largest over angles of (the largest ray + flange) is the largest ray + flange (monotone)
    protr = skin_distance_max(tissue, g.ray_points, g.ray_directions, g.ray_theta, g.ray_ok) + g.section.groove_depth_m
    return float(clear.min()), float(protr)


def evaluate_geometry(geometry: DesignGeometry, subject: Subject, *, tissue=None, assist: float = 1.0,
                      payload_kg: float | None = None, postures=None, use_shapely: bool = True,
                      demand_Nm=None, summary: bool = False) -> DesignEvaluation:
    """The person's part of :func:`evaluate_design`: a :class:`DesignGeometry` checked on a subject.

    ``evaluate_design(p, a, s, ...)`` is ``evaluate_geometry(design_geometry(p, a, ...), s, ...)``, the
    same numbers bit for bit; the parameters are :func:`evaluate_design`'s. With ``summary`` the clearance
    and protrusion are only their extremes (:func:`geometry_extremes`, the same numbers, about a third of
    the cost): ``clearance_at_deg`` and ``groove_clearance_m`` are NaN, ``part_at_min`` is ``""``,
    ``protrusion_m`` is None and the shapely cross-check is not run (a baseline's figures, not a check to read).

    Returns
    -------
    DesignEvaluation
    """
    assist = check_range("assist", assist, 1e-3, 1.0)
    lim = posture_limits(postures, payload_kg=payload_kg)
    g = geometry
    sec = g.section
    tissue = tissue or knee_tissue(subject.height_m, subject.sex)
    thd, th, la = g.theta_deg, g.theta, g.moment_arm_m
    tau = _demand(subject, th, lim, demand_Nm)
    demand = assist * tau
    force = demand / la
    cap = g.capacity_N * la
    if summary:
        clear, protr_max = geometry_extremes(g, tissue)
        return DesignEvaluation(
            theta_deg=thd, moment_arm_m=la, demand_Nm=demand, force_N=force,
            peak_force_N=float(force.max()), mean_force_N=float(force[tau > 0].mean()), min_clearance_m=clear,
            shapely_clearance_m=clear, clearance_at_deg=float("nan"), part_at_min="", max_protrusion_m=protr_max,
            capacity_Nm=cap, max_assist_fraction=assist_fraction(cap, tau), max_shapely_diff_m=0.0, postures=lim,
            section=sec)
    rep = clearance_check(tissue, th, g.D, g.E, g.chain, use_shapely=use_shapely, chain_offset_m=sec.body_depth_m)
    # the groove bottom's clearance: the same distances without the body (one routing, one distance pass)
    groove = float(np.min(np.minimum(rep.tendon_m, rep.chain_m + sec.body_depth_m)))
    protr = rays_protrusion(tissue, g.ray_points, g.ray_directions, g.ray_theta, g.ray_ok, g.ray_start,
                            sec.groove_depth_m)
    return DesignEvaluation(
        theta_deg=thd, moment_arm_m=la, demand_Nm=demand, force_N=force,
        peak_force_N=float(force.max()), mean_force_N=float(force[tau > 0].mean()),
        min_clearance_m=rep.min_clearance_m,
        shapely_clearance_m=float(rep.shapely_m.min()) if use_shapely else rep.min_clearance_m,
        clearance_at_deg=rep.theta_at_min_deg, part_at_min=rep.part_at_min,
        max_protrusion_m=float(protr.max()), capacity_Nm=cap, max_assist_fraction=assist_fraction(cap, tau),
        max_shapely_diff_m=rep.max_shapely_diff_m, groove_clearance_m=groove,
        protrusion_m=protr, postures=lim, section=sec,
    )
