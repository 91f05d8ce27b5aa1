"""The body: segments (de Leva scaled to a person), the sagittal link model and its statics, posture
envelopes and the workspace scan of the demand. ``exodesign.human`` re-exports all of it."""

from .postures import DEFAULT_POSTURES, PRESETS, PostureLimits, posture_limits
from .segments import Segment, Subject
from .statics import Statics, knee_torque  # not statics(): exodesign.body.statics is the module
from .workspace import WorkspaceScan, scan_workspace, torque_map

__all__ = ["PostureLimits", "PRESETS", "DEFAULT_POSTURES", "posture_limits", "Subject", "Segment", "Statics",
           "knee_torque", "WorkspaceScan", "scan_workspace", "torque_map"]
