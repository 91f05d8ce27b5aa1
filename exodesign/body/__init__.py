"""The body: posture envelopes (``postures``). The human link model and the tissue will move here."""

from .postures import DEFAULT_POSTURES, PRESETS, PostureLimits, posture_limits

__all__ = ["PostureLimits", "PRESETS", "DEFAULT_POSTURES", "posture_limits"]
