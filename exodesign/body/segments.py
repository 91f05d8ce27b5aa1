"""A person's body segments: de Leva (1996) scaled to stature and mass (section II-B).

Subject and segments
--------------------
:class:`Subject` scales de Leva (1996, Table 4; ``data/de_leva_1996.csv``):
every segment length is ``length_mm / reference stature x height`` (male
reference 1741 mm, female 1735 mm), every mass ``mass_pct / 100 x body
mass``. The link model uses these de Leva definitions (all joint-centre to
joint-centre where de Leva offers it, since the links run between joints):

=========  ===========  ==========================================================
link       de Leva row  landmarks (origin..other); CoM measured from the origin
=========  ===========  ==========================================================
foot       foot         HEEL..TTIP (heel to toe tip), lies on the ground
shank      shank_alt    KJC..AJC (knee to ankle joint centre), *not* KJC..LMAL
thigh      thigh        HJC..KJC
trunk      trunk_alt2   MIDS..MIDH (mid shoulder to mid hip joint centres)
head       head_neck    VERT..MIDG, on the trunk axis, vertex at stature standing
upper arm  upper_arm    SJC..EJC
forearm    forearm      EJC..WJC
hand       hand         WJC..MET3
=========  ===========  ==========================================================

Two quantities are not in de Leva: the ankle joint height, ``0.039 H``
(Drillis & Contini, ``data/anthropometry_height_fractions.csv``), and the
position of the ankle over the foot, ``Subject.heel_to_ankle_fraction`` of the
foot length in front of the heel (0.25 by default, an assumption). The heel
is the rear end of the support, the toe tip its front end.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

from ..checks import InputError, check_range

__all__ = [
    "Subject",
    "Segment",
    "HEIGHT_RANGE_M",
    "MASS_RANGE_KG",
    "REFERENCE_STATURE_MM",
    "SEGMENT_ROWS",
    "de_leva_table",
]

#: Valid stature [m], everywhere in exodesign: the range of the ANSUR II survey (1.409-1.993 m in
#: ``ansur2_subjects.csv``), rounded out to the centimetre. The tissue model is fitted on that data.
HEIGHT_RANGE_M = (1.40, 2.00)
MASS_RANGE_KG = (30.0, 250.0)
#: de Leva's reference statures [mm]
REFERENCE_STATURE_MM = {"M": 1741.0, "F": 1735.0}

#: de Leva rows used by the link model: model name -> csv segment name
SEGMENT_ROWS = {
    "foot": "foot",
    "shank": "shank_alt",
    "thigh": "thigh",
    "trunk": "trunk_alt2",
    "head": "head_neck",
    "upper_arm": "upper_arm",
    "forearm": "forearm",
    "hand": "hand",
}
_PAIRED = {"foot", "shank", "thigh", "upper_arm", "forearm", "hand"}


def _read_csv(name: str) -> list[dict]:
    text = resources.files("exodesign").joinpath("data", name).read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return list(csv.DictReader(io.StringIO("\n".join(lines))))


@lru_cache(maxsize=None)
def de_leva_table() -> dict:
    """The de Leva (1996) table as ``{(sex, segment): row}`` with float fields.

    Returns
    -------
    dict, keys ``("M" | "F", segment)``, values dicts with ``origin, other`` (str),
    ``length_mm, length_over_stature, mass_pct, cm_pct_from_origin, r_sag_pct,
    r_trans_pct, r_long_pct`` (float)
    """
    out = {}
    for row in _read_csv("de_leva_1996.csv"):
        rec = {k: (v if k in ("sex", "segment", "origin", "other") else float(v)) for k, v in row.items()}
        out[(rec["sex"], rec["segment"])] = rec
    return out


@lru_cache(maxsize=None)
def _height_fraction(quantity: str) -> float:
    for row in _read_csv("anthropometry_height_fractions.csv"):
        if row["quantity"] == quantity:
            return float(row["fraction_of_H"])
    raise KeyError(quantity)  # pragma: no cover - packaged data


@dataclass(frozen=True)
class Segment:
    """One scaled body segment (a single side).

    Attributes
    ----------
    name : str, model name (``"shank"``, ...)
    origin, other : str, de Leva landmarks at the two ends
    length_m : float, origin-to-other length [m]
    mass_kg : float [kg]
    com_m : float, CoM distance from the origin landmark along the segment [m]
    r_gyr_m : (3,) float, radii of gyration about the sagittal, transverse and long axes [m]
    """

    name: str
    origin: str
    other: str
    length_m: float
    mass_kg: float
    com_m: float
    r_gyr_m: tuple


@dataclass(frozen=True)
class Subject:
    """A person scaled from de Leva (1996).

    Parameters
    ----------
    height_m : float, stature [m], in ``HEIGHT_RANGE_M`` (1.40-2.00, the ANSUR II range)
    mass_kg : float, body mass [kg], 30-250
    sex : str, ``"M"`` or ``"F"`` (selects de Leva's table)
    heel_to_ankle_fraction : float, horizontal heel-to-ankle distance over foot length, 0.05-0.5
        (not in de Leva; an assumption, 0.25 by default)

    Raises
    ------
    InputError
        If a value is outside its range.
    """

    height_m: float
    mass_kg: float
    sex: str
    heel_to_ankle_fraction: float = 0.25

    def __post_init__(self):
        object.__setattr__(self, "height_m", check_range("height_m", self.height_m, *HEIGHT_RANGE_M, "m"))
        object.__setattr__(self, "mass_kg", check_range("mass_kg", self.mass_kg, *MASS_RANGE_KG, "kg"))
        if self.sex not in ("M", "F"):
            raise InputError(f"sex = {self.sex!r} is not valid; expected 'M' or 'F'")
        object.__setattr__(
            self, "heel_to_ankle_fraction", check_range("heel_to_ankle_fraction", self.heel_to_ankle_fraction, 0.05, 0.5)
        )

    def segment(self, name: str) -> Segment:
        """The scaled segment ``name`` (a key of ``SEGMENT_ROWS``), one side.

        Raises
        ------
        InputError
            For an unknown name.
        """
        if name not in SEGMENT_ROWS:
            raise InputError(f"segment = {name!r} is not one of {sorted(SEGMENT_ROWS)}")
        row = de_leva_table()[(self.sex, SEGMENT_ROWS[name])]
        length = row["length_mm"] / REFERENCE_STATURE_MM[self.sex] * self.height_m
        return Segment(
            name=name,
            origin=row["origin"],
            other=row["other"],
            length_m=length,
            mass_kg=row["mass_pct"] / 100.0 * self.mass_kg,
            com_m=row["cm_pct_from_origin"] / 100.0 * length,
            r_gyr_m=tuple(row[k] / 100.0 * length for k in ("r_sag_pct", "r_trans_pct", "r_long_pct")),
        )

    @property
    def ankle_height_m(self) -> float:
        """Ankle joint centre above the ground [m] (Drillis & Contini, 0.039 H)."""
        return _height_fraction("ankle_height") * self.height_m

    @property
    def heel_x_m(self) -> float:
        """Heel (rear support limit) ahead of the ankle joint centre [m] (negative)."""
        return -self.heel_to_ankle_fraction * self.segment("foot").length_m

    @property
    def toe_x_m(self) -> float:
        """Toe tip (front support limit) ahead of the ankle joint centre [m]."""
        return self.heel_x_m + self.segment("foot").length_m

    @property
    def foot_com_x_m(self) -> float:
        """Foot CoM ahead of the ankle joint centre [m] (de Leva, from the heel)."""
        return self.heel_x_m + self.segment("foot").com_m

    @property
    def model_mass_kg(self) -> float:
        """Sum of the modelled segment masses, both sides [kg]; de Leva's fractions add to 100 % +- 0.01 %."""
        return sum(self.segment(n).mass_kg * (2 if n in _PAIRED else 1) for n in SEGMENT_ROWS)
