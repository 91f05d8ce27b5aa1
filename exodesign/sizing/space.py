"""The design space of the sizing: the design vector, its bounds on a subject, the starts.

The design vector ``z = (a, b, t_B, R, dt_C, c1, c2, c3, c4)`` [m, rad] and its construction
(C0 and C1 at B hold by construction) are described in :mod:`exodesign.optimize`;
:class:`DesignSpace` bounds it on a subject with every bound's kind and source;
:func:`scaled_baseline` and :func:`warm_start_vector` give the starts.

The thigh mount. D is the bottom of the Bowden ferrule's seat in the thigh mount
(:func:`exodesign.fabrication.mounts.thigh_mount`), so D must stand off the thigh by at least the
mount's depth below it, :data:`THIGH_MOUNT_DEPTH_M`; the optimizer's standoff constraint is
``standoff >= max(margin, THIGH_MOUNT_DEPTH_M)`` ("D standoff >= thigh mount depth").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..human import Subject
from ..profile import ChainProfile
from ..routing import Attachment
from .evaluate import ChainSection

__all__ = [
    "DESIGN_VARIABLES",
    "D_CUFF_FRACTION",
    "A_SHANK_FRACTION",
    "THIGH_MOUNT_DEPTH_M",
    "YE_M",
    "STRAIGHT_RADIUS_M",
    "DesignSpace",
    "construct",
    "design_vector_to_profile",
    "profile_to_vector",
    "sym_hull",
    "scaled_baseline",
    "warm_start_vector",
    "warm_start_row",
    "nearest_anchors",
    "anchor_features",
    "ANCHOR_FEATURES",
]

#: Fixed ellipse offset [m] (Table I); only ye + c1 matters.
YE_M = -0.015
#: The ellipse's radius at A beyond which the start counts as straight [m].
STRAIGHT_RADIUS_M = 1.0
#: Depth of the thigh mount under D [m]: D is the bottom of the Bowden ferrule's seat, which sits
#: on the mount's saddle over its foam pad. With :class:`exodesign.fabrication.MountGeometry`'s
#: defaults and the print profile's 0.3 mm clearance: pad 3 + saddle shell 4 + ferrule seat radius
#: (6 / 2 + 0.3 / 2) + seat wall 1.6 = 11.75 mm (``thigh_mount``'s ``need``), rounded up to 11.8 mm.
#: D's standoff from the thigh is at least this (and at least the clearance margin).
THIGH_MOUNT_DEPTH_M = 0.0118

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
          a mechanical constraint, not a bound: at least the thigh mount's depth
          (:data:`THIGH_MOUNT_DEPTH_M`) and the margin, at most ``standoff_max_m`` (the cuff's bracket).
        """
        sec = section or ChainSection()
        k = subject.height_m / 1.75
        ls, lt = subject.segment("shank").length_m, subject.segment("thigh").length_m
        shin = tissue.primitive("shank")
        x_shin = shin.p0[0] + shin.radius
        lo = [0.0005 * k, 0.03 * k, 0.02, 0.02 * k, 0.05,
              -YE_M + A_SHANK_FRACTION[0] * ls, x_shin + sec.body_depth_m, D_CUFF_FRACTION[0] * lt, 0.0]
        hi = [0.40 * k, 0.40 * k, 1.50, 0.20 * k, 3.10,
              -YE_M + A_SHANK_FRACTION[1] * ls, x_shin + 0.15, D_CUFF_FRACTION[1] * lt, 0.25]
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
def construct(z, lib):
    """Profile constants from the design vector, with ``lib`` = numpy-like (math or casadi)."""
    a, b, tB, R, dtC = z[0], z[1], z[2], z[3], z[4]
    bx = a * lib.cos(tB) - a
    by = -YE_M + b * lib.sin(tB)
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
    g = construct(z, math)
    prof = ChainProfile(xc=-g["ccx"], yc=-g["ccy"], R=g["R"], xe=g["a"], ye=YE_M, a=g["a"], b=g["b"],
                        x_b=g["bx"], x_c=g["x_c"])
    return prof, Attachment(*z[5:9])


def profile_to_vector(profile: ChainProfile, attachment: Attachment) -> np.ndarray:
    """Approximate inverse of :func:`design_vector_to_profile` (for the Table I start)."""
    a, b = profile.a, profile.b
    tB = math.acos(max(-1.0, min(1.0, (profile.x_b + profile.xe) / a)))
    g = construct([a, b, tB, profile.R, 0.0], math)
    tC = math.acos(max(-1.0, min(1.0, (profile.x_c - g["ccx"]) / profile.R)))
    c1 = attachment.c1 + (profile.ye - YE_M)  # keep A where it is
    c2 = attachment.c2 + (profile.xe - a)
    return np.array([a, b, tB, profile.R, max(tC - g["tBc"], 0.1), c1, c2, attachment.c3, attachment.c4])


def sym_hull(z):
    """Symbolic C1 hull of the design vector (profile frame) and its construction values.

    Arc and vertex lengths are left at 0: the NLP routes without path length
    (``route_on_hull(..., with_length=False)``); do not ask it for one.
    """
    import casadi as ca

    from ..routing_casadi import SymArc, SymHull

    g = construct(z, ca)
    ell = SymArc(-g["a"], -YE_M, g["a"], g["b"], 0.0, g["tB"])
    cir = SymArc(g["ccx"], g["ccy"], g["R"], g["R"], g["tBc"], g["tC"])
    A = (0.0, -YE_M)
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


#: The shipped anchors of the warm start in ``exodesign/data``: their CSV, and their multipliers (one
#: float32 row per anchor, with the constraint layout's fingerprint).
ANCHORS_FILE = "sizing_anchors.csv"
ANCHORS_MULTIPLIERS_FILE = "sizing_anchors_multipliers.npz"
#: The features by which the nearest anchor is chosen (same sex), and their scales (about one
#: ANSUR II standard deviation, so that each counts alike): stature [m], mass [kg], and the tissue's
#: lower-thigh, calf and thigh circumferences and knee height [m].
ANCHOR_FEATURES = {"stature_m": 0.07, "mass_kg": 14.0, "lower_thigh_circumference_m": 0.03,
                   "calf_circumference_m": 0.025, "thigh_circumference_m": 0.05, "knee_height_m": 0.03}


_MEASURES = ("lower_thigh_circumference", "calf_circumference", "thigh_circumference", "knee_height")


def anchor_features(subject: Subject, tissue=None) -> np.ndarray:
    """The anchor features of a subject and its tissue, in :data:`ANCHOR_FEATURES`' order [m, kg].

    Without a tissue, or with one built from primitives alone (``KneeTissue.measures_m`` empty or
    partial), there are no measures to match: the missing ones are those of the tissue predicted from the subject's
    stature and sex (:func:`exodesign.tissue.knee_tissue`), so the anchor is chosen by stature and
    mass, as for a ``fit --height`` subject.

    Returns
    -------
    (6,) float: stature [m], mass [kg], the three circumferences and knee height [m]
    """
    m = {} if tissue is None else tissue.measures_m
    if not all(k in m for k in _MEASURES):
        from ..tissue import knee_tissue

        m = dict(knee_tissue(subject.height_m, subject.sex).measures_m, **m)
    return np.array([subject.height_m, subject.mass_kg, m["lower_thigh_circumference"], m["calf_circumference"],
                     m["thigh_circumference"], m["knee_height"]], dtype=float)


def _read_anchors():
    """The shipped anchors: (fingerprint, rows); each row a dict (see :func:`warm_start_row`)."""
    import io
    from importlib import resources

    data = resources.files("exodesign") / "data"
    try:
        text = (data / ANCHORS_FILE).read_text(encoding="utf-8")
        npz = np.load(io.BytesIO((data / ANCHORS_MULTIPLIERS_FILE).read_bytes()))
    except FileNotFoundError:
        return None, []
    fingerprint = str(npz["fingerprint"])
    lam = np.asarray(npz["lam_g"], dtype=float)
    # the layout's constraints by name and angle (NaN: none), to carry the multipliers over to another layout
    keys = ([(str(n), None if t != t else float(t)) for n, t in zip(npz["names"], npz["theta_deg"])]
            if "names" in npz else None)
    if keys is not None and len(keys) != lam.shape[1]:
        raise RuntimeError(f"{ANCHORS_MULTIPLIERS_FILE}: {len(keys)} constraint names for {lam.shape[1]} multipliers")
    lines = [ln.split(",") for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    head, lines = lines[0], lines[1:]
    if len(lines) != lam.shape[0]:
        raise RuntimeError(f"{ANCHORS_FILE}: {len(lines)} anchors but {lam.shape[0]} rows of multipliers")
    rows = []
    for cells, lm in zip(lines, lam):
        r = dict(zip(head, cells))
        rows.append({"sex": r["sex"], "features": np.array([float(r[k]) for k in ANCHOR_FEATURES]),
                     "z": np.array([float(r[n]) for n in DESIGN_VARIABLES]), "height_m": float(r["stature_m"]),
                     "mass_kg": float(r["mass_kg"]), "peak_force_N": float(r["peak_force_N"]),
                     "multipliers": lm, "keys": keys, "source": r["source"]})
    return fingerprint, rows


_ANCHORS = {}


def nearest_anchors(subject: Subject, tissue=None, k: int = 1) -> list:
    """The ``k`` shipped anchors of ``subject``'s sex nearest to it, nearest first (see
    :func:`warm_start_row` for the rows and the distance); an empty list when there are none."""
    if "rows" not in _ANCHORS:  # read once per process: the file is package data, it does not change
        _ANCHORS["fingerprint"], _ANCHORS["rows"] = _read_anchors()
    rows = [r for r in _ANCHORS["rows"] if r["sex"] == subject.sex]
    if not rows:
        return []
    f = anchor_features(subject, tissue)
    scale = np.array(list(ANCHOR_FEATURES.values()))
    d = np.array([float(np.sqrt(np.sum(((r["features"] - f) / scale) ** 2))) for r in rows])
    order = np.argsort(d, kind="stable")[:max(int(k), 1)]
    return [dict(rows[i], fingerprint=_ANCHORS["fingerprint"], distance=float(d[i])) for i in order]


def warm_start_row(subject: Subject, tissue=None):
    """The shipped anchor (``data/sizing_anchors.csv``) nearest to ``subject``, or None.

    The anchors are optima of the default sizing (``bench/make_warm_starts.py``): survey subjects
    spread over the ANSUR II (the members nearest to k-means centres of each sex's features) and
    the BMI-25 subjects of ``exodesign fit --height`` every 0.05 m, each with the constraint
    multipliers of its optimum. The nearest is the one of the subject's sex at the smallest scaled
    distance (:data:`ANCHOR_FEATURES`) from the subject's stature, mass and ``tissue``'s measures
    (default: the tissue predicted from stature and sex).

    Returns
    -------
    None, or dict ``z`` (9,) [m, rad]; ``height_m`` [m], ``mass_kg`` [kg] and ``peak_force_N`` [N] of
    the anchor (its optimum's dense peak force at 100 % assistance); ``multipliers`` ((n_g,) float,
    the constraint multipliers of the scaled NLP at the optimum, ``data/sizing_anchors_multipliers.npz``)
    and ``fingerprint`` (the constraint layout they belong to,
    :attr:`exodesign.sizing.nlp.DesignNLP.fingerprint`); ``keys`` (that layout's constraints by name and
    angle, :func:`exodesign.sizing.nlp.constraint_keys`, to carry them over to another layout); ``source``
    (str) and ``distance`` (the scaled distance)
    """
    rows = nearest_anchors(subject, tissue, 1)
    return rows[0] if rows else None


def warm_start_vector(subject: Subject, tissue=None):
    """A start from the shipped anchors (:func:`warm_start_row`), or None."""
    row = warm_start_row(subject, tissue)
    return None if row is None else row["z"]
