"""Faults the closed loop must survive: what can be injected, and how the controller reports one.

Each fault is injected into :func:`exodesign.control.simulate` as ``Fault(kind, at_s, ...)``:

====================  =====================================================================
kind                  what happens from ``at_s`` on
====================  =====================================================================
``load_cell_nan``     the load cell reads NaN
``imu_nan``           an IMU angle reads NaN (``sensor``: ``"kfa"`` default, ``"ada"``, ``"aia"``)
``out_of_range``      a sensor reads ``value`` outside its range (``sensor``: ``"load_cell"``
                      default with ``value`` -200 N, ``"kfa"``, ``"ada"``, ``"aia"``, ``"plate"``)
``stale``             a sensor repeats its last value (``sensor``: ``"load_cell"`` default, ``"kfa"``,
                      ``"ada"``, ``"aia"``, the force plate's ``"plate"``, ``"x_cop"``, ``"y_cop"``)
``over_force``        an external pull (a stumble: the knee side of the tendon is pulled by
                      ``value`` metres, default 0.15 m, within 20 ms) drives the force past the limit
``over_elongation``   the belt weakens to ``value`` of its stiffness (default 0.3, a torn belt):
                      the loop stretches it past 200 % to keep the force
``actuator_stall``    the motor stops following its reference (it holds its position); the
                      simulation goes on physically, the belt following the path change
``table_corrupt``     a controller table in memory is overwritten with ``value`` (default NaN;
                      ``sensor`` names the table: ``"moment_arm"`` default, ``"path"``, ``"wrap"``,
                      ``"theta"``, or ``"belt"``, whose coefficients are multiplied by ``value``)
====================  =====================================================================

The controller detects each within one tick of the condition appearing (``stale`` and
``actuator_stall`` need a condition that lasts: ``stale_s``, ``stall_s``), drops to its safe
state (zero force reference, the pulley to its slack position at a bounded speed) and stays
there until :meth:`~exodesign.control.TendonForceController.reset`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..checks import InputError, InputTypeError, check_range

__all__ = ["Fault", "FAULT_KINDS", "FAULT_SENSORS", "parse_fault"]

#: Every fault kind, in the order of the table above.
FAULT_KINDS = ("load_cell_nan", "imu_nan", "out_of_range", "stale", "over_force", "over_elongation",
               "actuator_stall", "table_corrupt")
#: The sensors a fault may name, per kind (the first is the default).
FAULT_SENSORS = {
    "imu_nan": ("kfa", "ada", "aia"),
    "out_of_range": ("load_cell", "kfa", "ada", "aia", "plate"),
    "stale": ("load_cell", "kfa", "ada", "aia", "plate", "x_cop", "y_cop"),
    "table_corrupt": ("moment_arm", "path", "wrap", "theta", "belt"),
}
_DEFAULT_VALUE = {"out_of_range": -200.0, "over_force": 0.15, "over_elongation": 0.3, "table_corrupt": math.nan}


@dataclass(frozen=True)
class Fault:
    """One injected fault.

    Parameters
    ----------
    kind : str, one of :data:`FAULT_KINDS`
    at_s : float, time of onset [s], >= 0
    sensor : str or None, the sensor it hits (``imu_nan``, ``out_of_range``, ``stale``; see
        :data:`FAULT_SENSORS`); None for the default
    value : float or None, the reading for ``out_of_range`` (SI: N, rad, or N for the plate's
        ground reaction), the pull [m] for ``over_force``, the remaining belt stiffness fraction
        for ``over_elongation``, the corrupt entry (or, for the belt, the factor) for
        ``table_corrupt``; None for the default

    Raises
    ------
    InputError
        For an unknown kind or sensor, a negative or non-finite time, or a bad value.
    """

    kind: str
    at_s: float
    sensor: str | None = None
    value: float | None = None

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in FAULT_KINDS:
            raise InputError(f"fault kind = {self.kind!r} is not one of {FAULT_KINDS}")
        object.__setattr__(self, "at_s", check_range("fault at_s", self.at_s, 0.0, math.inf, "s"))
        sensors = FAULT_SENSORS.get(self.kind)
        if self.sensor is None:
            object.__setattr__(self, "sensor", sensors[0] if sensors else None)
        elif sensors is None or self.sensor not in sensors:
            raise InputError(f"fault sensor = {self.sensor!r} is not valid for {self.kind!r}; "
                             f"expected one of {sensors or ()}")
        if self.value is None:
            object.__setattr__(self, "value", _DEFAULT_VALUE.get(self.kind))
        elif self.kind not in _DEFAULT_VALUE:
            raise InputError(f"fault value = {self.value!r} is not used by {self.kind!r}")
        elif isinstance(self.value, bool) or not isinstance(self.value, (int, float)):
            raise InputTypeError(f"fault value must be a number, got {self.value!r}")
        elif self.kind == "table_corrupt":
            object.__setattr__(self, "value", float(self.value))  # any bad value, NaN included
        elif self.kind == "over_force":
            object.__setattr__(self, "value", check_range("over_force value", self.value, 0.0, 0.3, "m"))
        elif self.kind == "over_elongation":
            object.__setattr__(self, "value", check_range("over_elongation value", self.value, 0.01, 1.0))
        else:
            object.__setattr__(self, "value", float(self.value))  # out_of_range: any reading, NaN aside
            if not math.isfinite(self.value):
                raise InputError(f"out_of_range value = {self.value!r} must be finite (NaN is imu_nan / load_cell_nan)")


def parse_fault(text: str) -> Fault:
    """``"KIND@SECONDS"`` (the CLI's ``--fault``) as a :class:`Fault`.

    Raises
    ------
    InputError
        Naming the text and the expected form.
    """
    kind, sep, at = str(text).partition("@")
    if not sep:
        raise InputError(f"--fault = {text!r} must be KIND@SECONDS, KIND one of {FAULT_KINDS}")
    try:
        at_s = float(at)
    except ValueError:
        raise InputError(f"--fault = {text!r}: {at!r} is not a time in seconds") from None
    return Fault(kind, at_s)
