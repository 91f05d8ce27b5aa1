"""Human body model: de Leva scaling, sagittal statics with payload, URDF, the demand (section II-B, Fig. 4).

The model lives in :mod:`exodesign.body`, one module per concern; this module keeps every public
name importable from one place (``from exodesign.human import Subject, scan_workspace``):

==============================  ==============================================================
:mod:`exodesign.body.segments`  :class:`Subject`, :class:`Segment`: de Leva (1996) scaled to a person
:mod:`exodesign.body.statics`   posture angles and frames, the link model, :func:`statics`,
                                :func:`knee_torque`, eq. 14, :func:`to_urdf`
:mod:`exodesign.body.postures`  :class:`PostureLimits`: the posture envelope of the demand
:mod:`exodesign.body.workspace` :func:`scan_workspace`, :func:`torque_map`: the required tendon force
==============================  ==============================================================
"""

from __future__ import annotations

from .body import segments as _segments
from .body import statics as _statics
from .body import workspace as _workspace
from .body.postures import PostureLimits, posture_limits
from .body.segments import HEIGHT_RANGE_M, MASS_RANGE_KG, REFERENCE_STATURE_MM, SEGMENT_ROWS, Segment, Subject, de_leva_table
from .body.statics import (ADA_RANGE_DEG, DEFAULT_PAYLOAD_KG, GRAVITY, HFA_RANGE_DEG, KFA_RANGE_DEG, Statics, check_angle,
                           check_posture, foot_load_fraction, knee_torque, posture_to_q, segment_points, statics, to_urdf)
from .body.workspace import WorkspaceScan, default_grids, rescale_scan, scan_workspace, torque_map

# every public name of the body modules, and the posture envelope
__all__ = [*_segments.__all__, *_statics.__all__, *_workspace.__all__, "PostureLimits", "posture_limits"]
