"""The posture envelope of the demand: which static postures the device must assist (section II-B).

The paper scans ADA -40..0 deg and KFA 0..145 deg, sweeps HFA from 125 to -15
deg "to move the centre of pressure from the heel to the toe limit", holds 20 kg
in the hands and keeps the postures whose CoP lies in the support. Taken
literally (HFA as the thigh-trunk joint angle), the largest knee torque then sits
exactly on the heel with the trunk reclined up to 52 deg behind the vertical while
holding the payload: a posture nobody lifts in. A :class:`PostureLimits` names
the envelope instead, and every demand computation takes one
(:func:`exodesign.human.scan_workspace`, :func:`exodesign.optimize.demand_curve`,
``optimize_design``, ``evaluate_design``, ``exodesign fit/check --postures``).

Fields
------
``hfa_reading``
    ``"hip"``: HFA is the hip joint angle (thigh-trunk, the paper's text and
    de Leva's joint); the trunk inclination from vertical is then
    ``phi_t + HFA`` with ``phi_t = -ADA - KFA`` the thigh direction.
    ``"trunk"``: HFA is the trunk inclination from vertical itself (the reading
    under which the paper's Fig. 10 values, HFA -40 and -70 deg, and its
    maximum at HFA 14 deg are consistent). The hip joint angle is then
    ``HFA - phi_t`` and is not bounded separately.
``hfa_range_deg``
    the HFA sweep [deg].
``trunk_inclination_deg``
    (lo, hi) trunk inclination from vertical [deg], + leaning forward.
``cop_heel_margin``, ``cop_toe_margin``
    the CoP must stay this fraction of the foot length in front of the heel and
    behind the toe tip (0 = anywhere on the support).
``load_fraction``
    share of the body weight on the assisted leg (0.5 symmetric stance; the
    paper's cycle 3 shifts weight onto one leg, eq. 14).
``device_mass_kg``
    device mass carried on the assisted shank [kg] (the calf module, at the
    shank CoM as in eq. 10's ``l_dcom``); it enters the weight, the CoP and the
    assisted leg's free body.
``payload_kg``
    payload in the hands [kg].

Presets (:data:`PRESETS`, :func:`posture_limits`)
-------------------------------------------------
``"paper"``
    the paper's ranges, its -15..125 deg HFA range holding both for the hip joint
    angle and for the trunk inclination, the CoP anywhere in the support, 20 kg, no
    device mass. Why both: at the paper's own pose (ADA -30, KFA 50, HFA 14 deg) the
    hip reading gives 23.4 N m for 1.741 m / 65 kg, the paper's 323.9 N x 70.5 mm is
    22.8 N m, while reading HFA 14 deg as the trunk inclination gives -6.3 N m (a
    flexion torque): the paper's HFA is the hip angle. But the paper's Fig. 10 quotes
    HFA -40 and -70 deg, outside its hip range, and its maximum is far below the
    heel-limit postures with the trunk reclined 50 deg: the envelope also keeps the
    trunk within -15 deg of the vertical. Its maximum equals that of the pure trunk
    reading (``hfa_reading="trunk"``), 22 % below ``"extreme"`` for de Leva's
    reference man.
``"lifting"`` (the default)
    HFA the hip joint angle (-15..125 deg), the trunk not reclined (0-90 deg
    from vertical: the NIOSH lifting postures lean forward, never back), the
    CoP at least 20 % of the foot length from the heel and from the toe (a
    stability margin: standing subjects keep the CoP well inside the support,
    the functional limits of stability reach about 20-30 % inside the foot
    ends), 20 kg, the 0.85 kg calf module of the paper's prototype (sec. IV).
``"extreme"``
    the envelope of exodesign <= 0.1 (the paper's text taken literally): HFA the
    hip joint angle -15..125 deg, any trunk inclination, the CoP anywhere in the
    support, 20 kg, no device mass. It gives the largest demand of the three.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from ..checks import InputError, InputTypeError, check_range, check_real

__all__ = ["PostureLimits", "PRESETS", "DEFAULT_POSTURES", "posture_limits"]

_HFA_LIMITS_DEG = (-15.0, 125.0)  # the paper's hip range (BBHM), also the largest sweep accepted


@dataclass(frozen=True)
class PostureLimits:
    """A named posture envelope (see the module docstring for every field and the presets).

    Parameters
    ----------
    name : str, the preset name or a user label
    hfa_reading : str, ``"hip"`` (thigh-trunk joint angle) or ``"trunk"`` (trunk inclination)
    hfa_range_deg : (2,) float, HFA sweep (lo, hi) [deg], within -15..125
    trunk_inclination_deg : (2,) float, allowed trunk inclination from vertical (lo, hi) [deg], + forward,
        within -180..180
    cop_heel_margin, cop_toe_margin : float, CoP margins as fractions of the foot length, each 0-0.45,
        together < 1
    load_fraction : float, share of the body weight on the assisted leg, 0-1
    device_mass_kg : float, device mass on the assisted shank [kg], 0-10
    payload_kg : float, payload in the hands [kg], 0-60

    Raises
    ------
    InputError
        For a value out of its range.
    """

    name: str = "lifting"
    hfa_reading: str = "hip"
    hfa_range_deg: tuple = _HFA_LIMITS_DEG
    trunk_inclination_deg: tuple = (0.0, 90.0)
    cop_heel_margin: float = 0.20
    cop_toe_margin: float = 0.20
    load_fraction: float = 0.5
    device_mass_kg: float = 0.85
    payload_kg: float = 20.0

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputTypeError(f"PostureLimits.name must be a non-empty str, got {self.name!r}")
        if self.hfa_reading not in ("hip", "trunk"):
            raise InputError(f"PostureLimits.hfa_reading = {self.hfa_reading!r} must be 'hip' or 'trunk'")
        for key, (lo, hi) in (("hfa_range_deg", _HFA_LIMITS_DEG), ("trunk_inclination_deg", (-180.0, 180.0))):
            v = getattr(self, key)
            if not isinstance(v, (tuple, list)) or len(v) != 2:
                raise InputError(f"PostureLimits.{key} = {v!r} must be a (lo, hi) pair [deg]")
            pair = tuple(check_range(f"PostureLimits.{key}", x, lo, hi, "deg") for x in v)
            if pair[0] > pair[1]:
                raise InputError(f"PostureLimits.{key} = {pair} has lo > hi [deg]")
            object.__setattr__(self, key, pair)
        for key, lo, hi, unit in (("cop_heel_margin", 0.0, 0.45, ""), ("cop_toe_margin", 0.0, 0.45, ""),
                                  ("load_fraction", 0.0, 1.0, ""), ("device_mass_kg", 0.0, 10.0, "kg"),
                                  ("payload_kg", 0.0, 60.0, "kg")):
            object.__setattr__(self, key, check_range(f"PostureLimits.{key}", getattr(self, key), lo, hi, unit))

    @property
    def trunk_inclination_rad(self) -> tuple:
        """(lo, hi) trunk inclination [rad]."""
        return tuple(math.radians(v) for v in self.trunk_inclination_deg)

    def replace(self, **changes) -> "PostureLimits":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-ready fields (angles in deg, masses in kg, margins as fractions of the foot length)."""
        d = asdict(self)
        d["hfa_range_deg"] = list(self.hfa_range_deg)
        d["trunk_inclination_deg"] = list(self.trunk_inclination_deg)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PostureLimits":
        """Inverse of :meth:`to_dict`; raises :class:`InputError` on unknown or bad fields."""
        if not isinstance(d, dict):
            raise InputError(f"postures must be a JSON object, got {type(d).__name__}")
        known = set(cls.__dataclass_fields__)
        extra = sorted(set(d) - known)
        if extra:
            raise InputError(f"postures has unknown fields {extra}")
        kw = dict(d)
        for k in ("hfa_range_deg", "trunk_inclination_deg"):
            if k in kw and isinstance(kw[k], list):
                kw[k] = tuple(kw[k])
        return cls(**kw)


#: The named envelopes (see the module docstring).
PRESETS = {
    "paper": PostureLimits(name="paper", hfa_reading="hip", trunk_inclination_deg=(-15.0, 125.0),
                           cop_heel_margin=0.0, cop_toe_margin=0.0, device_mass_kg=0.0),
    "lifting": PostureLimits(),
    "extreme": PostureLimits(name="extreme", hfa_reading="hip", trunk_inclination_deg=(-180.0, 180.0),
                             cop_heel_margin=0.0, cop_toe_margin=0.0, device_mass_kg=0.0),
}
DEFAULT_POSTURES = "lifting"


def posture_limits(postures=None, *, payload_kg=None) -> PostureLimits:
    """Resolve a posture envelope: a preset name, a :class:`PostureLimits`, or None (the default preset).

    Parameters
    ----------
    postures : str, PostureLimits or None, one of ``PRESETS`` (``"paper"``, ``"lifting"``, ``"extreme"``)
    payload_kg : float or None, replaces the envelope's payload [kg] when given (0-60)

    Raises
    ------
    InputError
        For an unknown preset name or a payload out of range.
    """
    if postures is None:
        lim = PRESETS[DEFAULT_POSTURES]
    elif isinstance(postures, PostureLimits):
        lim = postures
    elif isinstance(postures, str):
        if postures not in PRESETS:
            raise InputError(f"postures = {postures!r} is not one of {sorted(PRESETS)}")
        lim = PRESETS[postures]
    else:
        raise InputTypeError(f"postures must be a preset name or a PostureLimits, got {postures!r}")
    if payload_kg is not None and check_real("payload_kg", payload_kg) != lim.payload_kg:
        lim = lim.replace(payload_kg=payload_kg)
    return lim
