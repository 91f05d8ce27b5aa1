"""Population scale: people from measures, survey samples, sweeps, size charts, robustness, executors.

Modules: ``anthropometry`` (a person from the ANSUR II measures), ``survey`` (a population
file and its samples), ``sizing_task`` (the one adapter to the per-subject sizing),
``executor`` (local processes or Dask), ``sweep``, ``sizes`` (the size chart),
``robustness`` (donning, moving knee, IMU Monte Carlo).
"""

from .anthropometry import ExtrapolationWarning, Person, person_from_measures, read_person
from .survey import Population, load_population, sample_population

__all__ = [
    "ExtrapolationWarning",
    "Person",
    "person_from_measures",
    "read_person",
    "Population",
    "load_population",
    "sample_population",
]
