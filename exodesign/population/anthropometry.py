"""A person from body measures: the ANSUR II columns -> :class:`~exodesign.human.Subject` and the knee tissue.

Measures are named and scaled as the columns of the ANSUR II survey file
``data/ansur2_subjects.csv`` (lengths and girths in mm, mass in kg, age in
years; see :data:`MEASURES`). A person gives ``sex`` and ``stature_mm`` and any
subset of the others:

* the four measures the tissue model uses (``lower_thigh_circumference_mm``,
  ``calf_circumference_mm``, ``thigh_circumference_mm``,
  ``knee_height_mid_patella_mm``) override the ANSUR II line for the stature
  (:func:`exodesign.tissue.knee_tissue`); when absent the line is used, as for
  ``exodesign fit --height``;
* ``mass_kg`` sets the body mass (absent: BMI 25, as ``fit --height``);
* the other columns are recorded and, where absent, predicted from stature and
  sex by a least-squares line fitted to the survey file (:func:`predicted_measure`).
  ``trochanterion_height_mm - lateral_femoral_epicondyle_height_mm`` gives the
  thigh length used to scale the moving knee centre (:attr:`Person.thigh_length_m`).
  :class:`Subject` scales its segments from stature alone (de Leva), so a
  measured foot length or segment height does not change the statics today.

Ranges. Every geometric measure must lie inside the survey's range over both
sexes rounded out to 10 mm (:func:`survey_range`; stature 1400-2000 mm, the
range of ``human.HEIGHT_RANGE_M``); outside it the tissue fractions are
extrapolated, so it is an :class:`InputError` naming the field, the value and
the range. Mass and age only scale de Leva's mass fractions linearly or are
not used: outside the survey's range (rounded out to 1 kg / 1 year) they give
an :class:`ExtrapolationWarning`, and mass must still lie in the Subject's
30-250 kg.

Files. ``person.json`` is one JSON object ``{"sex": "F", "stature_mm": 1650, ...}``
whose numbers are JSON numbers (a string, a bool or a null is refused: no
coercion). ``person.csv`` is a header line and one data line (``#`` comment
lines allowed), as a row of the survey file. Unknown fields are refused, so a
misspelt measure is not silently ignored.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..checks import InputError, InputTypeError
from ..human import HEIGHT_RANGE_M, Subject
from ..tissue import KneeTissue, knee_tissue

__all__ = [
    "MEASURES",
    "TISSUE_MEASURES",
    "ExtrapolationWarning",
    "Person",
    "person_from_measures",
    "read_person",
    "parse_number",
    "read_text",
    "survey_range",
    "survey_table",
    "predicted_measure",
    "SURVEY_FILE",
]

SURVEY_FILE = "ansur2_subjects.csv"

#: Every numeric ANSUR II column a person may give, with its unit.
MEASURES = {
    "stature_mm": "mm",
    "mass_kg": "kg",
    "knee_height_mid_patella_mm": "mm",
    "lateral_femoral_epicondyle_height_mm": "mm",
    "popliteal_height_mm": "mm",
    "trochanterion_height_mm": "mm",
    "buttock_knee_length_mm": "mm",
    "thigh_circumference_mm": "mm",
    "lower_thigh_circumference_mm": "mm",
    "calf_circumference_mm": "mm",
    "ankle_circumference_mm": "mm",
    "foot_length_mm": "mm",
    "lateral_malleolus_height_mm": "mm",
    "age_years": "years",
}
#: Column -> keyword of :func:`exodesign.tissue.knee_tissue` (value in m).
TISSUE_MEASURES = {
    "lower_thigh_circumference_mm": "lower_thigh_circumference_m",
    "calf_circumference_mm": "calf_circumference_m",
    "thigh_circumference_mm": "thigh_circumference_m",
    "knee_height_mid_patella_mm": "knee_height_m",
}
_SOFT = {"mass_kg": 1.0, "age_years": 1.0}  # outside the survey: a warning, rounded to this step
_TEXT = ("sex", "subject_id")


class ExtrapolationWarning(UserWarning):
    """A measure lies outside the survey's range; the model extrapolates (see the module docstring)."""


def _data_text(name: str) -> str:
    return resources.files("exodesign").joinpath("data", name).read_text(encoding="utf-8")


def read_text(path, what: str) -> str:
    """The UTF-8 text of ``path``, or an :class:`InputError` saying ``what`` it is and why it cannot be read."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} {str(path)!r} cannot be read: {exc}") from None


def parse_number(where: str, text: str) -> float:
    """A finite float from CSV text (``"1650"``, ``"53.4"``), or an :class:`InputError` naming ``where``.

    CSV fields are text, so a decimal number is the only thing accepted: empty,
    ``nan``, ``inf``, ``1e400`` and words are refused.
    """
    t = text.strip()
    try:
        v = float(t)
    except ValueError:
        raise InputError(f"{where} = {text!r} is not a number") from None
    if not math.isfinite(v) or t.lower() in ("nan", "inf", "-inf", "+inf", "infinity"):
        raise InputError(f"{where} = {text!r} is not a finite number")
    return v


@lru_cache(maxsize=1)
def survey_table():
    """The survey file as ``(sex (n,) str, ids (n,) str, columns {name: (n,) float})``."""
    lines = [ln for ln in _data_text(SURVEY_FILE).splitlines() if ln.strip() and not ln.startswith("#")]
    rows = list(csv.reader(lines))
    head, body = rows[0], rows[1:]
    sex = np.array([r[0] for r in body])
    ids = np.array([r[1] for r in body])
    cols = {n: np.array([float(r[i]) for r in body]) for i, n in enumerate(head) if n in MEASURES}
    return sex, ids, cols


@lru_cache(maxsize=None)
def survey_range(name: str) -> tuple:
    """The survey's range of ``name`` over both sexes, rounded out (10 mm; 1 kg, 1 year) -> (lo, hi)."""
    if name not in MEASURES:
        raise InputError(f"measure {name!r} is not one of {sorted(MEASURES)}")
    if name == "stature_mm":
        return tuple(v * 1000.0 for v in HEIGHT_RANGE_M)
    v = survey_table()[2][name]
    step = _SOFT.get(name, 10.0)
    return (math.floor(v.min() / step) * step, math.ceil(v.max() / step) * step)


@lru_cache(maxsize=None)
def _line(sex: str, name: str) -> tuple:
    s, _, cols = survey_table()
    m = s == sex
    slope, icpt = np.polyfit(cols["stature_mm"][m], cols[name][m], 1)
    return float(icpt), float(slope)


def predicted_measure(name: str, stature_mm: float, sex: str) -> float:
    """Least-squares line of ``name`` against stature for ``sex``, fitted to the survey file [the column's unit]."""
    if name not in MEASURES:
        raise InputError(f"measure {name!r} is not one of {sorted(MEASURES)}")
    if name == "stature_mm":
        return float(stature_mm)
    a, b = _line(sex, name)
    return a + b * float(stature_mm)


@dataclass(frozen=True)
class Person:
    """A person's measures (ANSUR II columns), checked; builds the Subject and the tissue.

    Attributes
    ----------
    sex : str, ``"M"`` or ``"F"``
    measures : dict, the given measures {column: value} in the column's unit (mm, kg, years);
        ``stature_mm`` always present
    subject_id : str, an identifier (the survey's, or ``""``)
    """

    sex: str
    measures: dict = field(default_factory=dict)
    subject_id: str = ""

    @property
    def stature_m(self) -> float:
        """Stature [m]."""
        return self.measures["stature_mm"] / 1000.0

    @property
    def predicted(self) -> tuple:
        """The columns not given, predicted from stature and sex."""
        return tuple(n for n in MEASURES if n not in self.measures)

    def measure(self, name: str) -> float:
        """The given value of ``name``, else its prediction from stature and sex [the column's unit]."""
        if name in self.measures:
            return self.measures[name]
        return predicted_measure(name, self.measures["stature_mm"], self.sex)

    @property
    def mass_kg(self) -> float:
        """Body mass [kg]: given, else BMI 25 for the stature (as ``exodesign fit --height``)."""
        from ..design import default_mass_kg

        return self.measures.get("mass_kg", default_mass_kg(self.stature_m))

    @property
    def thigh_length_m(self) -> float:
        """Greater trochanter to lateral femoral epicondyle height difference [m] (given or predicted)."""
        return (self.measure("trochanterion_height_mm") - self.measure("lateral_femoral_epicondyle_height_mm")) / 1000.0

    def subject(self) -> Subject:
        """The :class:`Subject` (stature, mass, sex)."""
        return Subject(self.stature_m, self.mass_kg, self.sex)

    def tissue(self) -> KneeTissue:
        """The knee tissue from the measured girths and knee height (the ANSUR II line where absent)."""
        kw = {kw: self.measures[c] / 1000.0 for c, kw in TISSUE_MEASURES.items() if c in self.measures}
        return knee_tissue(self.stature_m, self.sex, **kw)

    def to_dict(self) -> dict:
        """``{"sex", "subject_id", **measures}`` (the file format of :func:`read_person`)."""
        return {"sex": self.sex, "subject_id": self.subject_id, **self.measures}


def _check_value(where: str, name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{where}{name} = {value!r} must be a number in {MEASURES[name]}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where}{name} = {v!r} must be a finite number in {MEASURES[name]}")
    lo, hi = survey_range(name)
    if not lo <= v <= hi:
        u = MEASURES[name]
        msg = f"{where}{name} = {v:g} {u} is outside the ANSUR II survey's range [{lo:g}, {hi:g}] {u}"
        if name not in _SOFT:
            raise InputError(msg)
        warnings.warn(msg + "; the model extrapolates", ExtrapolationWarning, stacklevel=3)
    return v


def person_from_measures(data: dict, *, where: str = "") -> Person:
    """Check a mapping of measures and build a :class:`Person`.

    Parameters
    ----------
    data : dict, ``sex`` (``"M"`` | ``"F"``), ``stature_mm`` and any other columns of :data:`MEASURES`
        (numbers, in the column's unit); ``subject_id`` (str) optional
    where : str, prefix for the messages (e.g. the file name)

    Returns
    -------
    Person

    Raises
    ------
    InputError
        For a missing sex or stature, an unknown field, or a measure outside the survey's range.
    InputTypeError
        For a value that is not a number (a string, a bool, None).
    """
    if not isinstance(data, dict):
        raise InputTypeError(f"{where}measures must be an object of fields, got {type(data).__name__}")
    unknown = sorted(k for k in data if k not in MEASURES and k not in _TEXT)
    if unknown:
        raise InputError(f"{where}unknown field(s) {unknown}; expected sex, subject_id and {sorted(MEASURES)}")
    if "sex" not in data or "stature_mm" not in data:
        missing = [k for k in ("sex", "stature_mm") if k not in data]
        raise InputError(f"{where}missing field(s) {missing}: sex and stature_mm are required")
    sex = data["sex"]
    if sex not in ("M", "F"):
        raise InputError(f"{where}sex = {sex!r} must be 'M' or 'F'")
    sid = data.get("subject_id", "")
    if isinstance(sid, bool) or not isinstance(sid, (str, int)):
        raise InputTypeError(f"{where}subject_id = {sid!r} must be a string")
    measures = {n: _check_value(where, n, data[n]) for n in MEASURES if n in data}
    if "mass_kg" in measures and not 30.0 <= measures["mass_kg"] <= 250.0:
        raise InputError(f"{where}mass_kg = {measures['mass_kg']:g} kg is outside the valid range [30, 250] kg")
    return Person(sex=sex, measures=measures, subject_id=str(sid))


def read_person(path) -> Person:
    """Read ``person.json`` or ``person.csv`` (see the module docstring) into a checked :class:`Person`.

    Raises
    ------
    InputError
        Naming the file (and the field) for a missing file, bad JSON/CSV, or a bad measure.
    """
    path = Path(path)
    where = f"{path}: "
    text = read_text(path, "measures file")
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}not valid JSON: {exc}") from None
        return person_from_measures(data, where=where)
    if path.suffix.lower() != ".csv":
        raise InputError(f"measures file {str(path)!r} must end in .json or .csv")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    rows = list(csv.reader(io.StringIO("\n".join(lines))))
    if len(rows) != 2:
        raise InputError(f"{where}expected a header line and one data line, got {len(rows)} line(s)")
    head, row = [h.strip() for h in rows[0]], rows[1]
    if len(row) != len(head):
        raise InputError(f"{where}the data line has {len(row)} fields, the header {len(head)}")
    data = {}
    for k, v in zip(head, row):
        if k in data:
            raise InputError(f"{where}column {k!r} appears twice")
        if k in _TEXT:
            data[k] = v.strip()
        elif k in MEASURES:
            data[k] = parse_number(f"{where}{k}", v)
        else:
            data[k] = v  # refused as unknown below
    return person_from_measures(data, where=where)
