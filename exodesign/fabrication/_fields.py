"""Validation of a frozen dataclass whose every field has a valid range (the kit's parameter sets)."""

from __future__ import annotations

from dataclasses import fields

from ..checks import check_range

__all__ = ["check_ranged_fields"]


def check_ranged_fields(obj, prefix: str, ranges: dict) -> None:
    """Check every field of the frozen dataclass ``obj`` against ``ranges[name] = (lo, hi[, unit])`` and store the
    checked value (``check_range``: a real number, no bool, no string, finite, in range; unit ``"m"`` unless
    given). Errors name ``prefix.name``."""
    for f in fields(obj):
        lo, hi, *unit = ranges[f.name]
        object.__setattr__(obj, f.name, check_range(f"{prefix}.{f.name}", getattr(obj, f.name), lo, hi,
                                                    unit[0] if unit else "m"))
