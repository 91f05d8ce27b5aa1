"""The sagittal link model: posture angles, static equilibrium, the URDF (section II-B, Fig. 4).

Posture and frames (the figure of the conventions)
--------------------------------------------------
The plane is sagittal: ``x`` anterior, ``z`` up, the origin on the ground
below the ankle joint centre. Link directions are measured from the vertical,
positive tilting forward (clockwise seen from the person's right):

* shank (ankle -> knee):      ``phi_s  = -ADA``       (ADA 0 to -40 deg; -30 deg = knee 30 deg ahead)
* thigh (knee -> hip):        ``phi_t  = phi_s - KFA`` (KFA 0-145 deg)
* trunk (hip -> shoulder):    ``phi_tr = phi_t + HFA`` (HFA -15 to 125 deg; flexion leans the trunk forward)

All zero is upright standing. A link with direction ``phi`` has the axis
``u = (sin phi, cos phi)`` and the anterior normal ``n = (cos phi, -sin phi)``.
The upper body (head, trunk, both arms, payload) is one rigid posture: the
upper arms hang along the trunk axis, the elbows are flexed 90 deg, so the
forearms and hands point along ``n``; the payload is a point mass at the hand
CoM, in front of the body. Both legs are lumped into one chain (the joints lie
in the frontal plane, as in the paper); :func:`segment_points` gives every
joint, end point and CoM for a drawing.

Statics
-------
The foot is flat; all forces are vertical, so the centre of pressure (CoP) is
the ground projection of the whole-body CoM (payload included), and it is
inside the support when ``x_heel <= x_cop <= x_toe``. The knee torque of one
leg follows from the shank-and-foot free body of that leg:

.. math::

    \\tau_k = w\\,W\\,(x_K - x_{cop}) + m_s g\\,(x_{cs} - x_K) + m_f g\\,(x_f - x_K)

with ``W`` the total weight, ``w`` the fraction of it on this leg (1/2 when
standing symmetrically, eq. 14 otherwise, see :func:`foot_load_fraction`),
``m_s, m_f`` the mass of one shank and one foot. Positive means the knee
extensors must act (the body above the knee is behind it). With ``w = 1/2``
this equals half the weight moment of everything above the knee, which is
what the URDF chain of :func:`to_urdf` gives at its knee joint. The device's
own mass is not in :func:`statics` (the envelope of :func:`scan_workspace` can put
it on the assisted shank, as eq. 10 of the online estimator does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..checks import InputError, check_array_range, check_range, check_real
from .segments import _PAIRED, SEGMENT_ROWS, Subject

__all__ = [
    "GRAVITY",
    "DEFAULT_PAYLOAD_KG",
    "ADA_RANGE_DEG",
    "KFA_RANGE_DEG",
    "HFA_RANGE_DEG",
    "Statics",
    "check_angle",
    "check_posture",
    "posture_to_q",
    "segment_points",
    "statics",
    "knee_torque",
    "foot_load_fraction",
    "to_urdf",
]

GRAVITY = 9.81  # [m/s^2], also Pinocchio's default
DEFAULT_PAYLOAD_KG = 20.0
ADA_RANGE_DEG = (-40.0, 0.0)
KFA_RANGE_DEG = (0.0, 145.0)
HFA_RANGE_DEG = (-15.0, 125.0)
_ANGLE_TOL_DEG = 1e-9  # slack for radians converted from whole degrees


# ---------------------------------------------------------------------------- link model
@dataclass(frozen=True)
class _Body:
    """A point of the link model: ``link`` -1 is the foot (world), 0 shank, 1 thigh, 2 upper body.

    ``a`` runs along the link axis from its proximal joint, ``b`` along its
    anterior normal (for the foot: ``a`` is z, ``b`` is x).
    """

    name: str
    link: int
    a: float
    b: float
    mass: float = 0.0
    inertia: tuple = (0.0, 0.0, 0.0)
    segment: str = ""


@dataclass(frozen=True)
class _Model:
    ankle_height: float
    lengths: tuple  # shank, thigh, trunk [m]
    x_heel: float
    x_toe: float
    bodies: tuple  # of _Body (both sides lumped, payload included)
    points: tuple  # massless points for drawing
    payload_kg: float

    @property
    def total_mass(self) -> float:
        return sum(b.mass for b in self.bodies)


def _check_payload(payload_kg) -> float:
    p = check_real("payload_kg", payload_kg)
    if p < 0.0:
        raise InputError(f"payload_kg = {p:g} kg is outside the valid range [0, inf) kg")
    return p


@lru_cache(maxsize=256)
def _model(subject: Subject, payload_kg: float) -> _Model:
    s = {n: subject.segment(n) for n in SEGMENT_ROWS}
    h_a = subject.ankle_height_m
    ls, lt, ltr = s["shank"].length_m, s["thigh"].length_m, s["trunk"].length_m
    lua, lfa, lha = s["upper_arm"].length_m, s["forearm"].length_m, s["hand"].length_m
    x_heel = subject.heel_x_m
    a_vertex = subject.height_m - h_a - ls - lt  # vertex above the hip when standing
    if a_vertex - s["head"].length_m < ltr:  # pragma: no cover - de Leva proportions
        raise InputError("head and trunk overlap: de Leva table inconsistent with the stature")

    def body(name, link, a, b):
        sg = s[name]
        m = (2.0 if name in _PAIRED else 1.0) * sg.mass_kg
        return _Body(name, link, a, b, m, tuple(m * r * r for r in sg.r_gyr_m), sg.name)

    bodies = (
        body("foot", -1, 0.5 * h_a, subject.foot_com_x_m),
        body("shank", 0, ls - s["shank"].com_m, 0.0),  # com_m from KJC
        body("thigh", 1, lt - s["thigh"].com_m, 0.0),  # com_m from HJC
        body("trunk", 2, ltr - s["trunk"].com_m, 0.0),  # com_m from MIDS
        body("head", 2, a_vertex - s["head"].com_m, 0.0),  # com_m from VERT
        body("upper_arm", 2, ltr - s["upper_arm"].com_m, 0.0),
        body("forearm", 2, ltr - lua, s["forearm"].com_m),
        body("hand", 2, ltr - lua, lfa + s["hand"].com_m),
        _Body("payload", 2, ltr - lua, lfa + s["hand"].com_m, payload_kg, (0.0, 0.0, 0.0), "payload"),
    )
    points = (
        _Body("heel", -1, 0.0, x_heel),
        _Body("toe", -1, 0.0, subject.toe_x_m),
        _Body("ankle", 0, 0.0, 0.0),
        _Body("knee", 1, 0.0, 0.0),
        _Body("hip", 2, 0.0, 0.0),
        _Body("shoulder", 2, ltr, 0.0),
        _Body("vertex", 2, a_vertex, 0.0),
        _Body("elbow", 2, ltr - lua, 0.0),
        _Body("wrist", 2, ltr - lua, lfa),
        _Body("fingers", 2, ltr - lua, lfa + lha),
    )
    return _Model(h_a, (ls, lt, ltr), x_heel, subject.toe_x_m, bodies, points, payload_kg)


def check_angle(name: str, value, lo_deg: float, hi_deg: float) -> np.ndarray:
    """``value`` [rad] as a float ndarray in ``[lo_deg, hi_deg]`` (1e-9 deg of slack for converted degrees).

    Raises
    ------
    InputError
        Naming ``name``, the first bad value in degrees and the range.
    """
    try:
        return check_array_range(name, value, lo_deg - _ANGLE_TOL_DEG, hi_deg + _ANGLE_TOL_DEG, scale=180.0 / math.pi)
    except InputError:  # repeat with the nominal range in the message
        check_array_range(name, value, lo_deg, hi_deg, "deg", scale=180.0 / math.pi)
        raise  # pragma: no cover - the nominal range is narrower


def check_posture(ada, kfa, hfa):
    """Validate and broadcast posture angles.

    Parameters
    ----------
    ada : (...) float, ankle dorsiflexion [rad], -40 to 0 deg
    kfa : (...) float, knee flexion [rad], 0 to 145 deg
    hfa : (...) float, hip flexion [rad], -15 to 125 deg

    Returns
    -------
    tuple of three broadcast float ndarrays [rad]

    Raises
    ------
    InputError
        Naming the angle, its value in degrees and the valid range.
    """
    out = []
    for name, val, (lo, hi) in (("ada", ada, ADA_RANGE_DEG), ("kfa", kfa, KFA_RANGE_DEG), ("hfa", hfa, HFA_RANGE_DEG)):
        out.append(check_angle(name, val, lo, hi))
    try:
        return tuple(np.broadcast_arrays(*out))
    except ValueError:
        raise InputError(f"ada, kfa, hfa shapes {[a.shape for a in out]} do not broadcast") from None


def _link_angles(ada, kfa, hfa):
    phi_s = -ada
    phi_t = phi_s - kfa
    return phi_s, phi_t, phi_t + hfa


def posture_to_q(ada, kfa, hfa) -> np.ndarray:
    """The URDF joint vector ``q = (ankle, knee, hip)`` of :func:`to_urdf` for a posture.

    All three joint axes are +y (the person's left), so a positive joint angle
    tilts the distal links forward: ``q = (-ADA, -KFA, HFA)``. A positive knee
    torque in this convention is an extension torque.

    Parameters
    ----------
    ada, kfa, hfa : (...) float, posture angles [rad] (see :func:`check_posture`)

    Returns
    -------
    (..., 3) float, joint positions [rad]
    """
    ada, kfa, hfa = check_posture(ada, kfa, hfa)
    return np.stack([-ada, -kfa, hfa], axis=-1)


def _joints(model: _Model, phis):
    """World (x, z) of the ankle, knee, hip for link angles ``phis``."""
    ls, lt, _ = model.lengths
    zero = np.zeros_like(phis[0])
    ax, az = zero, zero + model.ankle_height
    kx, kz = ax + ls * np.sin(phis[0]), az + ls * np.cos(phis[0])
    hx, hz = kx + lt * np.sin(phis[1]), kz + lt * np.cos(phis[1])
    return ((ax, az), (kx, kz), (hx, hz))


def _place(model, bodies, phis):
    joints = _joints(model, phis)
    trig = [(np.sin(p), np.cos(p)) for p in phis]
    out = {}
    for b in bodies:
        if b.link < 0:
            out[b.name] = np.stack(np.broadcast_arrays(b.b, b.a + 0.0 * phis[0]), axis=-1)
            continue
        (jx, jz), (sn, cs) = joints[b.link], trig[b.link]
        out[b.name] = np.stack([jx + b.a * sn + b.b * cs, jz + b.a * cs - b.b * sn], axis=-1)
    return out


def segment_points(subject: Subject, ada, kfa, hfa, payload_kg: float = DEFAULT_PAYLOAD_KG) -> dict:
    """2D joint, end and CoM positions of a posture, for drawing the conventions.

    Parameters
    ----------
    subject : Subject
    ada, kfa, hfa : (...) float, posture angles [rad]
    payload_kg : float, payload in the hands [kg] (moves the whole-body CoM only)

    Returns
    -------
    dict of (..., 2) float arrays, (x anterior, z up) [m], origin on the ground below the ankle:
    ``heel, toe, ankle, knee, hip, shoulder, vertex, elbow, wrist, fingers`` (joints and ends),
    ``com_<segment>`` for ``foot, shank, thigh, trunk, head, upper_arm, forearm, hand, payload``
    and ``com`` (whole body with payload).
    """
    model = _model(subject, _check_payload(payload_kg))
    phis = _link_angles(*check_posture(ada, kfa, hfa))
    pts = _place(model, model.points, phis)
    coms = _place(model, model.bodies, phis)
    pts.update({f"com_{k}": v for k, v in coms.items()})
    m = np.array([b.mass for b in model.bodies])
    pts["com"] = sum(mi * coms[b.name] for mi, b in zip(m, model.bodies)) / m.sum()
    return pts


# ---------------------------------------------------------------------------- statics
@dataclass(frozen=True)
class Statics:
    """Static equilibrium of a set of postures (shape ``(...)`` of the broadcast angles).

    Attributes
    ----------
    com : (..., 2) float, whole-body CoM with payload (x anterior, z up) [m]
    cop_x : (...) float, centre of pressure, anterior of the ankle [m]
    cop_inside : (...) bool, ``x_heel <= cop_x <= x_toe``
    knee_torque : (...) float, knee torque of one leg, + = extension needed [N m]
    ground_reaction_N : float, total vertical ground reaction, both feet [N]
    x_heel, x_toe : float, support limits [m]
    """

    com: np.ndarray
    cop_x: np.ndarray
    cop_inside: np.ndarray
    knee_torque: np.ndarray
    ground_reaction_N: float
    x_heel: float
    x_toe: float


def _link_moments(model: _Model):
    """Per link: mass, sum m a, sum m b (for the CoM)."""
    out = []
    for link in range(-1, 3):
        bs = [b for b in model.bodies if b.link == link]
        out.append((sum(b.mass for b in bs), sum(b.mass * b.a for b in bs), sum(b.mass * b.b for b in bs)))
    return out


def _statics_x(model: _Model, phis, load_fraction, device_kg: float = 0.0):
    """CoP x and per-leg knee torque, vectorised; returns (cop_x, tau).

    ``device_kg`` sits at the shank CoM of the assisted leg (eq. 10): it adds to the
    weight and the CoP, and to the assisted leg's free body below the knee.
    """
    (ax, _), (kx, _), (hx, _) = _joints(model, phis)
    mom = _link_moments(model)
    first = mom[0][2]  # foot: b is x
    for link, jx in zip(range(3), (ax, kx, hx)):
        m, ma, mb = mom[link + 1]
        first = first + m * jx + ma * np.sin(phis[link]) + mb * np.cos(phis[link])
    foot = model.bodies[0]
    shank = model.bodies[1]
    xs = ax + shank.a * np.sin(phis[0])
    mtot = model.total_mass + device_kg
    cop = (first + device_kg * xs) / mtot
    tau = GRAVITY * (
        load_fraction * mtot * (kx - cop) + (0.5 * shank.mass + device_kg) * (xs - kx)
        + 0.5 * foot.mass * (foot.b - kx)
    )
    return cop, tau


def _envelope_statics(model: _Model, limits, ada, kfa, hfa):
    """CoP, per-leg knee torque, trunk inclination and the envelope mask of postures (broadcast).

    ``hfa`` is read as ``limits.hfa_reading`` says (hip joint angle or trunk inclination).
    """
    phi_s = -ada
    phi_t = phi_s - kfa
    phi_tr = phi_t + hfa if limits.hfa_reading == "hip" else hfa + 0.0 * phi_t
    cop, tau = _statics_x(model, (phi_s, phi_t, phi_tr), limits.load_fraction, limits.device_mass_kg)
    foot = model.x_toe - model.x_heel
    lo, hi = limits.trunk_inclination_rad
    tol = math.radians(_ANGLE_TOL_DEG)
    ok = ((cop >= model.x_heel + limits.cop_heel_margin * foot) & (cop <= model.x_toe - limits.cop_toe_margin * foot)
          & (phi_tr >= lo - tol) & (phi_tr <= hi + tol))
    return cop, tau, phi_tr, ok


def foot_load_fraction(x_cop, l_fs):
    """Share of the ground reaction on the right foot, eq. 14: ``(2 x_cop + l_fs) / (2 l_fs)``.

    Parameters
    ----------
    x_cop : (...) float, lateral CoP from the midpoint between the ankles, + towards the right foot [m],
        within ``[-l_fs/2, l_fs/2]``
    l_fs : float, distance between the ankle joints [m], > 0

    Returns
    -------
    (...) float, fraction in [0, 1]
    """
    l_fs = check_range("l_fs", l_fs, 1e-3, 2.0, "m")
    x = check_array_range("x_cop", x_cop, -l_fs / 2, l_fs / 2, "m")
    return (2.0 * x + l_fs) / (2.0 * l_fs)


def statics(subject: Subject, ada, kfa, hfa, payload_kg: float = DEFAULT_PAYLOAD_KG, *, load_fraction=0.5) -> Statics:
    """Whole-body CoM, static CoP, support test and per-leg knee torque.

    Parameters
    ----------
    subject : Subject
    ada, kfa, hfa : (...) float, posture angles [rad] (broadcast together)
    payload_kg : float, payload in the hands [kg], >= 0
    load_fraction : (...) float, share of the ground reaction on the leg whose knee torque is
        returned, 0-1 (0.5 symmetric stance; :func:`foot_load_fraction` gives eq. 14)

    Returns
    -------
    Statics
    """
    model = _model(subject, _check_payload(payload_kg))
    angles = check_posture(ada, kfa, hfa)
    w = check_array_range("load_fraction", load_fraction, 0.0, 1.0)
    phis = _link_angles(*angles)
    cop, tau = _statics_x(model, phis, w)
    com = segment_points(subject, *angles, payload_kg=payload_kg)["com"]
    inside = (cop >= model.x_heel) & (cop <= model.x_toe)
    return Statics(com, cop, inside, tau, GRAVITY * model.total_mass, model.x_heel, model.x_toe)


def knee_torque(subject: Subject, ada, kfa, hfa, payload_kg: float = DEFAULT_PAYLOAD_KG, *, load_fraction=0.5):
    """Per-leg knee torque of the static model [N m], + = extension needed.

    Covers the body and the payload (not the device). With the default even
    split it is half the knee gravity torque of :func:`to_urdf`'s chain.

    Parameters
    ----------
    subject : Subject
    ada, kfa, hfa : (...) float, posture angles [rad]
    payload_kg : float, payload in the hands [kg], >= 0
    load_fraction : (...) float, share of the ground reaction on this leg (eq. 14), default 0.5

    Returns
    -------
    (...) float, knee torque [N m]
    """
    model = _model(subject, _check_payload(payload_kg))
    angles = check_posture(ada, kfa, hfa)
    w = check_array_range("load_fraction", load_fraction, 0.0, 1.0)
    return _statics_x(model, _link_angles(*angles), w)[1]


# ---------------------------------------------------------------------------- URDF
def _f(v: float) -> str:
    return repr(float(v))


def to_urdf(subject: Subject, payload_kg: float = DEFAULT_PAYLOAD_KG) -> str:
    """The link model as a URDF string (both legs lumped, one chain).

    Root link ``foot`` (fixed to the world: load it without a free-flyer),
    revolute joints ``ankle``, ``knee``, ``hip`` about +y (x anterior, z up, y to
    the person's left), joint vector :func:`posture_to_q`. The upper body is
    the link ``upper_body`` (trunk) with ``head``, ``upper_arm``, ``forearm``,
    ``hand`` and ``payload`` on fixed joints. Masses are those of both sides;
    inertias use de Leva's radii of gyration about the link frame's x, y, z
    (gravity does not depend on them). For a symmetric stance the per-leg knee
    torque of :func:`knee_torque` is half the knee's generalised gravity.

    Parameters
    ----------
    subject : Subject
    payload_kg : float, payload in the hands [kg], >= 0

    Returns
    -------
    str, URDF XML
    """
    model = _model(subject, _check_payload(payload_kg))
    ls, lt, _ = model.lengths

    def inertial(b: _Body, xyz):
        ixx, iyy, izz = (max(i, 1e-9) for i in b.inertia)
        return (
            f'    <inertial><origin xyz="{_f(xyz[0])} 0 {_f(xyz[1])}" rpy="0 0 0"/><mass value="{_f(max(b.mass, 1e-12))}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>\n'
        )

    def link(name, body=None, xyz=(0.0, 0.0)):
        inner = inertial(body, xyz) if body is not None else ""
        return f'  <link name="{name}">\n{inner}  </link>\n'

    def joint(name, kind, parent, child, x, z, limits=None):
        s = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/><child link="{child}"/>\n'
        s += f'    <origin xyz="{_f(x)} 0 {_f(z)}" rpy="0 0 0"/>\n'
        if kind == "revolute":
            lo, hi = limits
            s += f'    <axis xyz="0 1 0"/>\n    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="10000" velocity="10"/>\n'
        return s + "  </joint>\n"

    by = {b.name: b for b in model.bodies}
    rad = math.radians
    parts = [f'<?xml version="1.0"?>\n<robot name="exodesign_human_{subject.sex}_{subject.height_m:g}m_{subject.mass_kg:g}kg">\n']
    parts.append(link("foot", by["foot"], (by["foot"].b, by["foot"].a)))
    parts.append(joint("ankle", "revolute", "foot", "shank", 0.0, model.ankle_height, (rad(0), rad(40))))
    parts.append(link("shank", by["shank"], (0.0, by["shank"].a)))
    parts.append(joint("knee", "revolute", "shank", "thigh", 0.0, ls, (-rad(145), 0.0)))
    parts.append(link("thigh", by["thigh"], (0.0, by["thigh"].a)))
    parts.append(joint("hip", "revolute", "thigh", "upper_body", 0.0, lt, (rad(-15), rad(125))))
    parts.append(link("upper_body", by["trunk"], (0.0, by["trunk"].a)))
    for name in ("head", "upper_arm", "forearm", "hand", "payload"):
        b = by[name]
        if b.mass <= 0.0:
            continue
        parts.append(joint(f"{name}_fixed", "fixed", "upper_body", name, b.b, b.a))
        parts.append(link(name, b))
    parts.append("</robot>\n")
    return "".join(parts)
