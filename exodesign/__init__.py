"""exodesign: design optimization toolkit for the Exo-Muscle semi-rigid knee exoskeleton.

SI units inside (m, rad, N, N·m, kg); degrees only at the CLI, in plots and
in the paper's eq. 6 polynomial; millimetres in STL/3MF files.

The modules, bottom to top: ``profile``, ``conic``, ``routing``,
``routing_casadi`` (geometry, with ``paper`` the published constants); ``human``, ``estimator``, ``tissue``,
``elastic``; ``fitting``, ``calibration``, ``optimize``; ``design`` (the
record); ``fabrication`` (the printable kit), ``control``; ``plots``, ``cli``.
"""

from importlib import import_module as _import_module

__version__ = "0.1.0"

# name -> module: the public names load their module on first use (PEP 562), so that the CLI
# starts, checks its arguments and outputs, and fails in well under a second without CasADi or SciPy.
_EXPORTS = {
    "calibrate_attachment": "calibration",
    "TendonForceController": "control",
    "ConvergenceWarning": "checks",
    "InfeasibleDesignError": "checks",
    "InputError": "checks",
    "InputTypeError": "checks",
    "Design": "design",
    "load_design": "design",
    "save_design": "design",
    "ElasticElement": "elastic",
    "load_tensile_csv": "elastic",
    "max_assist_torque": "elastic",
    "tendon_travel": "elastic",
    "type1_belt": "elastic",
    "estimate_knee_torque": "estimator",
    "fit_elastic": "fitting",
    "fit_moment_arm_poly": "fitting",
    "Subject": "human",
    "knee_torque": "human",
    "posture_to_q": "human",
    "scan_workspace": "human",
    "statics": "human",
    "to_urdf": "human",
    "optimize_design": "optimize",
    "pareto_protrusion": "optimize",
    "ChainProfile": "profile",
    "CONTACT_STATES": "routing",
    "Attachment": "routing",
    "Route": "routing",
    "contact_state": "routing",
    "moment_arm": "routing",
    "path_length": "routing",
    "route": "routing",
    "tangent_point": "routing",
    "KneeTissue": "tissue",
    "check_design_clearance": "tissue",
    "knee_tissue": "tissue",
    "PostureLimits": "body.postures",
    "posture_limits": "body.postures",
    "ChainSection": "sizing.evaluate",
    "evaluate_design": "sizing.evaluate",
    "sizes": "population",
}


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


def __getattr__(name):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'exodesign' has no attribute {name!r}") from None
    value = getattr(_import_module(f".{module}", __name__), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
