"""Strength of the chain's joints under the design's peak tendon force: pin shear, bearing, lock contact (SI).

A simple, documented check, not a finite-element analysis. In the locked pose the tendon wraps the chain from A
to its contact point E and leaves along the free leg E -> D. Cut the chain at joint ``j`` (pin ``p``, tangent
``t`` towards C, outward normal ``n``) with E beyond the cut: the tendon on the part beyond the cut (the tendon
beyond the cut, in equilibrium with what the chain and the free leg apply to it) acts on that part as

* ``T t_ED`` along the free leg's line (through E, direction E -> D) and ``-T t`` at the cut (towards A),

i.e. a net force ``T (t_ED - t)`` and a moment about the pin ``M = T (E - p) x t_ED`` (the tendon's own offset
from the groove bottom cancels between the two). Near full flexion E is the chain's end C and the free leg leaves it at an angle
(15 deg at 145 deg for the paper design): the two end forces include the kink's point force at C. ``M`` closes the joint (``n x t = 1`` by construction, and
``M > 0`` bends towards the profile's curvature): the lock faces react it with a contact force
``F_L = M / L`` along ``t``, ``L`` the lever of the lock band's centroid below the pin (uniform contact pressure
over the band; the kit report's ``lock.lever_mm`` is another lever of the same band, the contact nearest the pin,
which a face error moves first: ``lock.strength_lever_mm`` is this ``L``, both on ``lock.contact_mm``), and the pins take the
rest, ``F_P = -(T (t_ED - t) + F_L t)``. ``F_L`` is several times ``T`` (``L`` is a few mm, the wrap's lever
tens of mm), so ``F_P`` pulls the two elements together: it bears on each boss on the side facing the
neighbour.

Stresses (each joint has two pins, one per flange, each in single shear at the knuckle interface):

* pin shear ``tau = (|F_P| / 2) / (pi d^2 / 4)``, against ``PrintProfile.pin_shear_allowable_pa``;
* bearing on the printed knuckles, ``(|F_P| / 2) / A``, ``A`` the smaller projected bearing area a pin presses
  on: the inner link's middle knuckle, ``(d / 2) (knuckle/2 - groove/2 - joint_clearance)`` (a half ring below the
  groove bottom), or the outer link's outer one, ``d (block/2 - knuckle/2 - joint_clearance)``,
  against ``tensile_xy_pa`` (the load lies in the layer plane);
* lock-face contact ``F_L / (lock_band x block_width)``, against ``tensile_xy_pa``.

The margin is ``allowable / (safety_factor x stress) - 1`` (>= 0: passes). The peak tendon force is the belt's
capacity (``force_max_N``): the belt is in series with the tendon, so no more passes in use, whatever the design
would need for full assistance (a ``max_required_force_N`` above it is an assistance the belt cannot give, not a
load: 1569 N for the 1.89 m fit against 333 N). Without a belt it is the design's ``max_required_force_N``, or the
actuator's continuous force when the design records neither. The belt's capacity is the
paper's own operating point ("up to 38 N m ... when the KFA is 145 deg": 333 N on the 0.117 m arm), so the check
takes it at every angle of the sweep; a controller driving the belt past its maximum elongation reaches the
actuator's 400 N, 20 % more. The moment at joint 1 (58.8 N m for the paper design) exceeds the knee torque (39 N m)
because its pin is farther from the free leg (0.177 m) than the knee centre is (0.117 m). Not checked: pin bending
across the axial gap, tear-out of the boss wall, fatigue, creep; the model takes the joints as rigid and the tendon as
frictionless (friction lowers ``T`` towards A, so this is the conservative side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..routing import route
from .assembly import SWEEP_DEG, _arc_length_of, _curve

__all__ = ["JointLoads", "joint_loads", "peak_tendon_force_N", "joint_strength"]

MM = 1e3


def peak_tendon_force_N(design) -> tuple:
    """``(force [N], where it comes from)``: the design's peak tendon force for the strength check."""
    from ..elastic import ElasticElement
    from ..paper import ACTUATOR_FORCE_N

    if design.elastic:  # in series with the tendon: the most that passes in use
        return ElasticElement.from_dict(design.elastic).force_max_N, "the belt's capacity at its maximum elongation"
    req = (design.metrics or {}).get("max_required_force_N")
    if req is not None:
        return float(req), "the design's max_required_force_N (the design records no belt)"
    return float(ACTUATOR_FORCE_N), "the actuator's continuous force (the design records no force)"


@dataclass(frozen=True)
class JointLoads:
    """Loads of each joint at the worst knee angle, tendon force ``tendon_N`` (SI).

    Attributes
    ----------
    tendon_N : float, tendon force [N]
    theta_deg : (N-1,) float, knee flexion of each joint's peak pin force [deg] (nan: never loaded)
    moment_Nm : (N-1,) float, tendon moment closing the joint there [N m]
    lock_N : (N-1,) float, lock-face contact force [N]
    pin_N : (N-1, 2) float, force of the element behind on the element ahead through the pins, profile frame [N]
    lever_m : float, lock band centroid below the pin [m]
    """

    tendon_N: float
    theta_deg: np.ndarray
    moment_Nm: np.ndarray
    lock_N: np.ndarray
    pin_N: np.ndarray
    lever_m: float


def joint_loads(chain, profile, attachment, tendon_N: float, theta_deg=SWEEP_DEG, *, curve=None) -> JointLoads:
    """Each joint's lock and pin forces at its worst angle of ``theta_deg`` [deg] (see the module docstring).

    ``curve``: samples of eq. 1 (internal, shared with :func:`~.assembly.interference_sweep`), or None to sample here.
    """
    geo = chain.geometry
    L = geo.core_height_m - 0.5 * geo.lock_band_m
    th = np.radians(np.asarray(theta_deg, dtype=float))
    r = route(profile, attachment, th)
    off = attachment.offset
    pts, s_pts = _curve(profile) if curve is None else curve
    s_pin = np.array([_arc_length_of(pts, s_pts, p) for p in chain.pins])
    pins = chain.pins / MM
    tg = chain.tangents[1:-1]
    nj = len(pins)
    best = dict(F=np.zeros(nj), th=np.full(nj, np.nan), M=np.zeros(nj), FL=np.zeros(nj), FP=np.zeros((nj, 2)))
    for k in range(len(th)):
        E = r.E[k] - off
        u = r.D[k] - r.E[k]
        u = u / np.linalg.norm(u)
        s_E = _arc_length_of(pts, s_pts, E * MM)
        for j in range(nj):
            if s_pin[j] >= s_E - 1e-9:
                continue  # the tendon leaves the chain before this joint: nothing loads it
            d = E - pins[j]
            M = tendon_N * float(d[0] * u[1] - d[1] * u[0])
            FL = max(M, 0.0) / L  # a moment opening the joint is not carried by the lock (the joint unbends)
            FP = -(tendon_N * (u - tg[j]) + FL * tg[j])
            if np.linalg.norm(FP) > best["F"][j]:
                best["F"][j] = np.linalg.norm(FP)
                best["th"][j], best["M"][j], best["FL"][j], best["FP"][j] = math.degrees(th[k]), M, FL, FP
    return JointLoads(float(tendon_N), best["th"], best["M"], best["FL"], best["FP"], L)


def joint_strength(chain, design, print_profile, theta_deg=SWEEP_DEG, *, curve=None) -> dict:
    """The strength check of every joint, JSON-ready (forces [N], stresses [MPa], margins [-]).

    Returns
    -------
    dict(tendon_N [N], tendon_source, safety_factor [-], lever_mm, pin_diameter_mm, knuckle_mm, lock_area_mm2,
    allowables_MPa, joints (per joint: theta_deg, moment_Nm, lock_force_N, pin_force_N, stress_MPa, margin [-],
    tendon_allowable_N: the tendon force at which its worst margin is 0 [N], ok), ok, note (the warning when not
    ok), tendon_allowable_N (the least over the joints [N]), strength_needed (per failure mode, how many times
    stronger it must be to carry ``tendon_N`` [-]; <= 1 passes))
    """
    geo = chain.geometry
    pp = print_profile
    T, src = peak_tendon_force_N(design)
    loads = joint_loads(chain, design.profile, design.attachment, T, theta_deg, curve=curve)
    d = geo.pin_diameter_m
    b_mid = 0.5 * (geo.knuckle_width_m - geo.groove_width_m) - geo.joint_clearance_m
    b_out = 0.5 * (geo.block_width_m - geo.knuckle_width_m) - geo.joint_clearance_m
    b = min(b_mid, b_out)
    # projected bearing areas: the inner link's middle rings are half rings below the groove bottom (chain), so the
    # pin bears on d / 2 of their height; the outer link's outer rings are full, d
    a_bear = min(0.5 * d * b_mid, d * b_out)
    a_lock = geo.lock_band_m * geo.block_width_m
    allow = dict(pin_shear=pp.pin_shear_allowable_pa, bearing=pp.tensile_xy_pa, lock_contact=pp.tensile_xy_pa)
    sf = pp.safety_factor
    joints = []
    for j in range(len(chain.pins)):
        fp = float(np.linalg.norm(loads.pin_N[j]))
        stress = dict(pin_shear=0.5 * fp / (0.25 * math.pi * d * d), bearing=0.5 * fp / a_bear,
                      lock_contact=float(loads.lock_N[j]) / a_lock)
        margin = {k: (allow[k] / (sf * v) - 1.0 if v > 0 else math.inf) for k, v in stress.items()}
        joints.append(dict(joint=j + 1, theta_deg=float(loads.theta_deg[j]), moment_Nm=float(loads.moment_Nm[j]),
                           lock_force_N=float(loads.lock_N[j]), pin_force_N=fp,
                           stress_MPa={k: v / 1e6 for k, v in stress.items()},
                           margin={k: (float(v) if math.isfinite(v) else None) for k, v in margin.items()},
                           ok=bool(all(v >= 0.0 for v in margin.values()))))
    ok = all(jt["ok"] for jt in joints)
    # every stress is proportional to T: the force at which a joint's worst margin is 0 [N], and how much stronger
    # each failure mode must get to carry T (the largest sf x stress / allowable over the joints) [-]
    for jt in joints:  # None: the joint is never loaded
        m = [1.0 + v for v in jt["margin"].values() if v is not None]
        jt["tendon_allowable_N"] = T * min(m) if m else None
    t_all = [jt["tendon_allowable_N"] for jt in joints if jt["tendon_allowable_N"] is not None]
    t_allow = min(t_all) if t_all else None
    need = {k: max((1.0 / (1.0 + jt["margin"][k]) for jt in joints if jt["margin"][k] is not None), default=0.0)
            for k in allow}
    note = ""
    if not ok:
        names = dict(pin_shear="pin shear", bearing="bearing", lock_contact="lock contact")
        bad = [f"joint {jt['joint']} (" + ", ".join(f"{names[k]} {jt['stress_MPa'][k]:.0f} MPa" for k, v in
                                                    jt["margin"].items() if v is not None and v < 0) + ")"
               for jt in joints if not jt["ok"]]
        j0 = joints[int(np.argmax([jt["moment_Nm"] for jt in joints]))]
        weak = ", ".join(f"{names[k]} x{v:.1f}" for k, v in sorted(need.items(), key=lambda kv: -kv[1]) if v > 1.0)
        note = (f"WARNING: the chain's joints are too weak for the peak tendon force {T:.0f} N ({src}): "
                f"{'; '.join(bad)} against allowables of "
                + ", ".join(f"{names[k]} {v / 1e6:.0f} MPa" for k, v in allow.items())
                + f" divided by the safety factor {sf:g}. Why: the locked chain is a cantilever from the calf mount "
                f"(nothing else holds it: the design keeps it off the body), and the tendon bends it by "
                f"{j0['moment_Nm']:.1f} N m "
                f"at joint {j0['joint']} ({j0['theta_deg']:.0f} deg knee flexion); the lock faces, "
                f"{loads.lever_m * MM:.1f} mm below the pin, react that with {j0['lock_force_N']:.0f} N and the two "
                f"{d * MM:.1f} mm pins hold the joint together with {j0['pin_force_N']:.0f} N. As printed the joints "
                f"carry at most {t_allow:.0f} N of tendon force: keep the actuator's force below that (a fit and "
                f"motion mock-up otherwise). To carry {T:.0f} N each failure mode must get stronger by: {weak}. "
                f"The pin and lock forces go as "
                f"1 / lock lever (ChainGeometry.block_height_m), pin shear as 1 / d^2 (pin_diameter_m; steel dowels: "
                f"PrintProfile.pin_shear_pa), bearing as 1 / (d x knuckle width), lock contact as 1 / (lever x "
                f"lock_band_m x block_width_m); that is a larger chain or metal joints (pins, bushings, lock "
                f"inserts), not a print setting")
    return dict(tendon_N=T, tendon_source=src, safety_factor=sf, lever_mm=loads.lever_m * MM,
                pin_diameter_mm=d * MM, knuckle_mm=b * MM, bearing_area_mm2=a_bear * MM * MM, lock_area_mm2=a_lock * MM * MM,
                allowables_MPa={k: v / 1e6 for k, v in allow.items()}, joints=joints, ok=bool(ok), note=note,
                tendon_allowable_N=t_allow, strength_needed=need)
