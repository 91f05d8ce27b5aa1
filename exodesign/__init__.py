"""exodesign: design optimization toolkit for the Exo-Muscle semi-rigid knee exoskeleton.

SI units inside (m, rad, N, N·m, kg); degrees only at the CLI, in plots and
in the paper's eq. 6 polynomial; millimetres in STL/3MF files.
"""

from .checks import ConvergenceWarning, InfeasibleDesignError, InputError, InputTypeError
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

__version__ = "0.1.0"

__all__ = [
    "ChainProfile",
    "Attachment",
    "Route",
    "CONTACT_STATES",
    "route",
    "tangent_point",
    "moment_arm",
    "path_length",
    "contact_state",
    "InputError",
    "InputTypeError",
    "InfeasibleDesignError",
    "ConvergenceWarning",
]
