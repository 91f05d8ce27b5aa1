"""Error types and argument checks shared by every exodesign module.

Every bad input raises :class:`InputError` (a ``ValueError``) or
:class:`InputTypeError` (a ``TypeError``) whose message names the argument,
the value and the valid range, so the CLI can print it as one line.
"""

from __future__ import annotations

import math
import numbers
import warnings

import numpy as np

__all__ = [
    "InputError",
    "InputTypeError",
    "InfeasibleDesignError",
    "ConvergenceWarning",
    "check_real",
    "check_int",
    "check_range",
    "check_positive",
    "check_array_range",
    "warn_convergence",
    "check_real_fields",
    "require_keys",
]


class InputError(ValueError):
    """An argument has a bad value: the message names it, its value and the valid range."""


class InputTypeError(TypeError):
    """An argument has the wrong type."""


class InfeasibleDesignError(RuntimeError):
    """An optimization found no design that meets a named constraint."""

    def __init__(self, message: str, constraint: str = ""):
        super().__init__(message)
        self.constraint = constraint


class ConvergenceWarning(RuntimeWarning):
    """A numerical solver stopped without meeting its convergence test."""


def _is_real_number(value) -> bool:
    """A real scalar that is not a bool and not a string: int, float, NumPy number or 0-d numeric array."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def check_real(name: str, value) -> float:
    """Return ``value`` as a finite float or raise naming ``name``.

    No coercion: a string (``"0.125"``), a bool or ``None`` is refused with an
    :class:`InputTypeError`, not parsed; NaN and infinities with an :class:`InputError`.
    """
    if not _is_real_number(value):
        raise InputTypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite, got {value}")
    return value


def check_int(name: str, value, lo: int, hi: int, unit: str = "") -> int:
    """Return ``value`` as an int in ``[lo, hi]`` or raise naming ``name`` and the range.

    Only integers are accepted (Python or NumPy ints, not bools): ``4.9`` and
    ``5.0`` are refused, never rounded or truncated.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputTypeError(f"{name} must be an integer in [{lo}, {hi}], got {value!r} ({type(value).__name__})")
    value = int(value)
    if not lo <= value <= hi:
        u = f" {unit}" if unit else ""
        raise InputError(f"{name} = {value}{u} is outside the valid range [{lo}, {hi}]{u}")
    return value


def check_range(name: str, value, lo: float, hi: float, unit: str = "") -> float:
    """Return ``value`` as a float in ``[lo, hi]`` or raise naming the range."""
    value = check_real(name, value)
    if not lo <= value <= hi:
        u = f" {unit}" if unit else ""
        raise InputError(f"{name} = {value:g}{u} is outside the valid range [{lo:g}, {hi:g}]{u}")
    return value


def check_positive(name: str, value, unit: str = "") -> float:
    """Return ``value`` as a float > 0 or raise."""
    value = check_real(name, value)
    if value <= 0.0:
        u = f" {unit}" if unit else ""
        raise InputError(f"{name} = {value:g}{u} must be > 0")
    return value


def check_array_range(name: str, value, lo: float, hi: float, unit: str = "", scale: float = 1.0):
    """Return ``value`` as a float ndarray with every entry finite and in ``[lo, hi]``.

    ``scale`` converts the value for the message only (e.g. rad -> deg with
    ``scale=180/pi`` and the bounds given in the scaled unit).
    """
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":  # strings, bools, objects, None: refused, never parsed
        raise InputTypeError(f"{name} must be real numbers, got {value!r}")
    arr = arr.astype(float)
    bad = ~((arr * scale >= lo) & (arr * scale <= hi))  # also catches NaN
    if np.any(bad):
        first = arr[bad].flat[0] if arr.ndim else float(arr)
        u = f" {unit}" if unit else ""
        raise InputError(
            f"{name} = {first * scale:g}{u} is outside the valid range [{lo:g}, {hi:g}]{u}"
            + (f" ({int(bad.sum())} bad entries)" if arr.ndim and bad.sum() > 1 else "")
        )
    return arr


def warn_convergence(message: str) -> None:
    """Emit a :class:`ConvergenceWarning` pointing at the caller's caller."""
    warnings.warn(message, ConvergenceWarning, stacklevel=3)


def check_real_fields(obj, prefix: str) -> None:
    """Check every dataclass field of the frozen ``obj`` is a finite real and store it as float, naming ``prefix.field``."""
    from dataclasses import fields

    for f in fields(obj):
        object.__setattr__(obj, f.name, check_real(f"{prefix}.{f.name}", getattr(obj, f.name)))


def require_keys(d: dict, names, what: str) -> dict:
    """``{name: d[name]}`` for ``names``, or an :class:`InputError` listing the missing ones."""
    missing = [n for n in names if n not in d]
    if missing:
        raise InputError(f"{what} is missing fields {missing}")
    return {n: d[n] for n in names}
