"""exodesign: design optimization toolkit for the Exo-Muscle semi-rigid knee exoskeleton.

SI units inside (m, rad, N, N·m, kg); degrees only at the CLI, in plots and
in the paper's eq. 6 polynomial; millimetres in STL/3MF files.

The modules, bottom to top: ``profile``, ``conic``, ``routing``,
``routing_casadi`` (geometry, with ``paper`` the published constants); ``human``, ``estimator``, ``tissue``,
``elastic``; ``fitting``, ``calibration``, ``optimize``; ``design`` (the
record); ``mesh``, ``control``; ``plots``, ``cli``.
"""

from .calibration import calibrate_attachment
from .control import TendonForceController
from .checks import ConvergenceWarning, InfeasibleDesignError, InputError, InputTypeError
from .design import Design, load_design, save_design
from .elastic import ElasticElement, load_tensile_csv, max_assist_torque, tendon_travel, type1_belt
from .estimator import estimate_knee_torque
from .fitting import fit_elastic, fit_moment_arm_poly
from .human import Subject, knee_torque, posture_to_q, scan_workspace, statics, to_urdf
from .body.postures import PostureLimits, posture_limits
from .sizing.evaluate import ChainSection, evaluate_design
from .optimize import optimize_design, pareto_protrusion
from .profile import ChainProfile
from .routing import (
    CONTACT_STATES,
    Attachment,
    Route,
    contact_state,
    moment_arm,
    path_length,
    route,
    tangent_point,
)
from .tissue import KneeTissue, check_design_clearance, knee_tissue

__version__ = "0.1.0"

__all__ = [
    # geometry
    "ChainProfile",
    "Attachment",
    "Route",
    "CONTACT_STATES",
    "route",
    "tangent_point",
    "moment_arm",
    "path_length",
    "contact_state",
    "calibrate_attachment",
    # human, tissue, elastic
    "Subject",
    "knee_torque",
    "statics",
    "posture_to_q",
    "to_urdf",
    "scan_workspace",
    "PostureLimits",
    "posture_limits",
    "ChainSection",
    "evaluate_design",
    "estimate_knee_torque",
    "KneeTissue",
    "knee_tissue",
    "check_design_clearance",
    "ElasticElement",
    "type1_belt",
    "load_tensile_csv",
    "max_assist_torque",
    "tendon_travel",
    # fits and optimization
    "fit_moment_arm_poly",
    "fit_elastic",
    "optimize_design",
    "pareto_protrusion",
    # controller (eqs. 15-19)
    "TendonForceController",
    # design record
    "Design",
    "load_design",
    "save_design",
    # errors
    "InputError",
    "InputTypeError",
    "InfeasibleDesignError",
    "ConvergenceWarning",
]
