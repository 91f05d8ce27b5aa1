"""A population of people: the ANSUR II survey (packaged) or a user's CSV in its format; seeded samples.

The file format is the survey's (``data/ansur2_subjects.csv``): ``#`` comment
lines, a header, one row per person with ``sex``, ``subject_id`` and numeric
columns of :data:`~exodesign.population.anthropometry.MEASURES`. Every row is
checked as a :class:`~exodesign.population.anthropometry.Person`.
"""

from __future__ import annotations

import csv
import hashlib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..checks import InputError
from .anthropometry import MEASURES, SURVEY_FILE, _data_text, parse_number, person_from_measures, read_text

__all__ = ["Population", "load_population", "REQUIRED_COLUMNS", "sample_population"]

#: Columns a population file must have: the Subject's and the tissue model's inputs.
REQUIRED_COLUMNS = ("sex", "subject_id", "stature_mm", "mass_kg", "knee_height_mid_patella_mm",
                    "thigh_circumference_mm", "lower_thigh_circumference_mm", "calf_circumference_mm")


@dataclass(frozen=True)
class Population:
    """People in file order.

    Attributes
    ----------
    name : str, ``"ansur2"`` or the file path
    people : tuple of Person
    digest : str, SHA-256 of the file text (identifies it for resume)
    """

    name: str
    people: tuple
    digest: str

    def __len__(self) -> int:
        return len(self.people)

    def column(self, name: str) -> np.ndarray:
        """(n,) float, the column ``name`` (given or predicted) [its unit]."""
        return np.array([p.measure(name) for p in self.people])


def load_population(source: str = "ansur2") -> Population:
    """Read and check a population: ``"ansur2"`` (the packaged survey) or a CSV path in its format.

    Raises
    ------
    InputError
        For a missing file, missing columns (named), a non-numeric or out-of-range value (the line
        and column named) or an empty file.
    """
    if source == "ansur2":
        text, name = _data_text(SURVEY_FILE), "ansur2"
    else:
        text, name = read_text(source, "--population: file (or 'ansur2')"), str(Path(source))
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise InputError(f"--population {name}: the file has no header line")
    head = [h.strip() for h in next(csv.reader([numbered[0][1]]))]
    missing = [c for c in REQUIRED_COLUMNS if c not in head]
    if missing:
        raise InputError(f"--population {name}: missing column(s) {missing}")
    use = [(j, h) for j, h in enumerate(head) if h in MEASURES or h in ("sex", "subject_id")]
    people = []
    for lineno, ln in numbered[1:]:
        row = next(csv.reader(io.StringIO(ln)))
        if len(row) != len(head):
            raise InputError(f"--population {name}, line {lineno}: {len(row)} fields, the header has {len(head)}")
        where = f"--population {name}, line {lineno}: "
        data = {h: (row[j].strip() if h in ("sex", "subject_id") else parse_number(f"{where}{h}", row[j]))
                for j, h in use}
        people.append(person_from_measures(data, where=where))
    if not people:
        raise InputError(f"--population {name}: the file has no subjects")
    return Population(name, tuple(people), hashlib.sha256(text.encode()).hexdigest())


def sample_population(pop: Population, *, sample: int | None = None, sex: str | None = None, seed: int = 0,
                      stature_range_m=None):
    """Indices into ``pop.people``: the people of ``sex`` (all if None) with a stature in ``stature_range_m``
    ((lo, hi) [m], inclusive; all if None), a seeded random ``sample`` of them.

    Returns
    -------
    (m,) int, sorted indices

    Raises
    ------
    InputError
        For a sample < 1, a reversed or empty stature range, or a selection with nobody in it (naming
        --sample, --sex or --stature-range).
    """
    idx = np.arange(len(pop))
    if sex is not None:
        if sex not in ("M", "F"):
            raise InputError(f"--sex = {sex!r} must be M or F")
        idx = idx[[pop.people[i].sex == sex for i in idx]]
        if idx.size == 0:
            raise InputError(f"--sex {sex}: the population {pop.name} has nobody of that sex")
    if stature_range_m is not None:
        lo, hi = (float(v) for v in stature_range_m)
        if not lo < hi:
            raise InputError(f"--stature-range {lo:g} {hi:g}: the range is reversed or empty (lo must be < hi) [m]")
        h = np.array([pop.people[i].stature_m for i in idx])
        idx = idx[(h >= lo) & (h <= hi)]
        if idx.size == 0:
            raise InputError(f"--stature-range {lo:g} {hi:g} m: nobody of the selection has a stature in it")
    if sample is not None:
        if isinstance(sample, bool) or not isinstance(sample, (int, np.integer)):
            raise InputError(f"--sample = {sample!r} must be an integer")
        if sample < 1:
            raise InputError(f"--sample = {sample} gives an empty sample; it must be >= 1")
        if sample < idx.size:
            idx = np.sort(np.random.default_rng(seed).choice(idx, size=int(sample), replace=False))
    return idx
