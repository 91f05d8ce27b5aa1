"""The design record ``designs/<name>.json`` and its I/O.

One JSON file per design, schema ``exodesign.design/1``. Every field name
carries its unit (``_m``, ``_deg``, ``_N``, ``_Nm``, ``_s``) or sits in a group
whose unit the ``units`` entry of the file states (``profile`` and
``attachment`` are in metres). :func:`save_design` and :func:`load_design`
round-trip exactly (floats are written with ``repr`` precision). Files are
written atomically and never overwritten without ``force=True``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .checks import InputError, InputTypeError, check_int, check_range
from .profile import ChainProfile
from .routing import Attachment, moment_arm

__all__ = [
    "Design",
    "load_design",
    "save_design",
    "atomic_write",
    "validate_record",
    "check_name",
    "TABLE_RANGE_DEG",
    "check_moment_arm_table",
    "paper_reference_design",
    "design_from_optimization",
    "default_mass_kg",
    "DEFAULT_BMI",
    "SCHEMA",
    "UNITS",
]

SCHEMA = "exodesign.design/1"

#: Units of every group and field of the record, written into each file.
UNITS = {
    "subject": {"height_m": "m", "mass_kg": "kg", "sex": "M or F"},
    "profile": "m (eq. 1 constants, profile frame)",
    "attachment": "m (eqs. 2-3 constants, knee frame)",
    "moment_arm_table": {"theta_deg": "deg knee flexion", "moment_arm_m": "m"},
    "moment_arm_poly_deg": "eq. 6 form: m, argument in deg, highest power first",
    "elastic": {"l0_m": "m", "max_elongation": "fraction of l0 (2.0 = 200 %)",
                "elongation_poly_N": "eq. 8 form: elongation fraction, argument in N, highest power first"},
    "max_required_force_N": "N at 100 % assistance",
    "worst_pose_deg": "deg (ankle dorsiflexion, knee flexion, hip flexion)",
    "max_assist_fraction": "fraction of the knee torque demand (1.0 = 100 %)",
    "min_clearance_m": "m",
    "max_assist_torque_Nm": "N m",
    "optimizer": {"seconds": "s", "on_bounds": "value in m or rad", "active": "value in its unit; multiplier in "
                  "N of objective per unit of the constraint", "objective_terms": "N"},
    "postures": "deg (angles), fractions of the foot length (CoP margins), kg (masses)",
    "assist_torque_at_145_deg_Nm": "N m",
}


@dataclass(frozen=True)
class Design:
    """A complete Exo-Muscle design for one subject.

    Attributes
    ----------
    name : str
    profile : ChainProfile, eq. 1 constants [m]
    attachment : Attachment, eqs. 2-3 constants [m]
    theta_deg : (n,) float, knee flexion of the moment-arm table [deg]
    moment_arm_m : (n,) float, exact moment arm at ``theta_deg`` [m]
    subject : dict or None, ``{height_m, mass_kg, sex}``
    moment_arm_poly_deg : (6,) float or None, eq. 6 coefficients, highest power first
    elastic : dict or None, ``{name, l0_m, max_elongation, elongation_poly_N}``
    n_elements : int, number of chain elements
    metrics : dict, the scalar results (``max_required_force_N``, ``worst_pose_deg``,
        ``max_assist_fraction``, ``min_clearance_m``, ``max_assist_torque_Nm``, ...)
    optimizer : dict or None, ``{status, iterations, seconds}``
    notes : dict, free-form provenance (e.g. the calibration error)
    postures : dict or None, the posture envelope of the demand
        (:meth:`exodesign.body.postures.PostureLimits.to_dict`; None in records before it existed)
    """

    name: str
    profile: ChainProfile
    attachment: Attachment
    theta_deg: np.ndarray
    moment_arm_m: np.ndarray
    subject: dict | None = None
    moment_arm_poly_deg: np.ndarray | None = None
    elastic: dict | None = None
    n_elements: int = 5
    metrics: dict = field(default_factory=dict)
    optimizer: dict | None = None
    notes: dict = field(default_factory=dict)
    postures: dict | None = None

    def __post_init__(self):
        check_name(self.name, "design name")
        th, la = check_moment_arm_table(self.theta_deg, self.moment_arm_m, f"design {self.name!r}")
        th.flags.writeable = la.flags.writeable = False  # a frozen record: its tables cannot change underneath
        object.__setattr__(self, "theta_deg", th)
        object.__setattr__(self, "moment_arm_m", la)
        object.__setattr__(self, "n_elements", check_int("n_elements", self.n_elements, *N_ELEMENTS_RANGE))

    def replace(self, **changes) -> "Design":
        """A copy with some fields changed."""
        return replace(self, **changes)

    def to_json_dict(self) -> dict:
        """The record as JSON-ready plain types."""
        d = {
            "schema": SCHEMA,
            "name": self.name,
            "units": UNITS,
            "subject": self.subject,
            "profile": self.profile.to_dict(),
            "attachment": self.attachment.to_dict(),
            "moment_arm_table": {
                "theta_deg": [float(v) for v in self.theta_deg],
                "moment_arm_m": [float(v) for v in self.moment_arm_m],
            },
            "moment_arm_poly_deg": None if self.moment_arm_poly_deg is None else [float(v) for v in self.moment_arm_poly_deg],
            "elastic": self.elastic,
            "chain": {"n_elements": int(self.n_elements)},
            "optimizer": self.optimizer,
            "notes": self.notes,
            "postures": self.postures,
        }
        d.update(self.metrics)
        return d

    @classmethod
    def from_json_dict(cls, d: dict, *, source: str = "design record") -> "Design":
        """Inverse of :meth:`to_json_dict`, after :func:`validate_record`.

        Raises
        ------
        InputError, InputTypeError
            If a group or field is missing, of the wrong type or out of range; the
            message starts with ``source`` and names the field.
        """
        validate_record(d, source=source)
        tab = d["moment_arm_table"]
        poly = d.get("moment_arm_poly_deg")
        try:
            return cls(
                name=d["name"],
                profile=ChainProfile.from_dict(d["profile"]),
                attachment=Attachment.from_dict(d["attachment"]),
                theta_deg=np.asarray(tab["theta_deg"], dtype=float),
                moment_arm_m=np.asarray(tab["moment_arm_m"], dtype=float),
                subject=d.get("subject"),
                moment_arm_poly_deg=None if poly is None else np.asarray(poly, dtype=float),
                elastic=d.get("elastic"),
                n_elements=d["chain"]["n_elements"],
                metrics={k: v for k, v in d.items() if k not in _GROUPS},
                optimizer=d.get("optimizer"),
                notes=d.get("notes") or {},
                postures=d.get("postures"),
            )
        except (InputError, InputTypeError) as exc:  # a profile/attachment check: say which file
            raise type(exc)(f"{source}: {exc}") from None


# ---------------------------------------------------------------------------- validation
_GROUPS = ("schema", "name", "units", "subject", "profile", "attachment", "moment_arm_table",
           "moment_arm_poly_deg", "elastic", "chain", "optimizer", "notes", "postures")
#: Knee flexion the moment-arm table must cover [deg] (the working range).
TABLE_RANGE_DEG = (0.0, 145.0)
#: Chain element counts a record may hold (``exodesign.fabrication`` also checks the smallest chain
#: that straightens for the record's profile; its upper end is the same).
N_ELEMENTS_RANGE = (2, 40)
#: Longest design name [bytes, UTF-8]: the longest file made from it (``<name>_report.png``) fits a
#: 255-byte file name.
NAME_MAX_BYTES = 200


def check_name(name, what: str = "name") -> str:
    """A design name usable as a file name: a non-empty string without a path separator or ``..``.

    Raises
    ------
    InputTypeError, InputError
        Naming ``what``, the value and the rule.
    """
    if not isinstance(name, str):
        raise InputTypeError(f"{what} must be a string, got {name!r}")
    bad = (not name or name in (".", "..") or ".." in name or "/" in name or "\\" in name
           or (os.altsep is not None and os.altsep in name) or name != name.strip()
           or any(ord(c) < 32 or ord(c) == 127 for c in name))
    if bad:
        raise InputError(f"{what} = {name!r} is not a valid design name: a non-empty file name without a path "
                         "separator, '..', control characters or surrounding spaces")
    n = len(name.encode("utf-8", "surrogatepass"))
    if n > NAME_MAX_BYTES:
        raise InputError(f"{what} is {n} bytes long; a design name has at most {NAME_MAX_BYTES} bytes")
    return name


def _type_name(v) -> str:
    return "null" if v is None else {dict: "object", list: "array", str: "string", bool: "boolean"}.get(
        type(v), type(v).__name__)


def _object(d, key, where, *, optional=False, prefix=""):
    v = d.get(key)
    if v is None and optional:
        return None
    if not isinstance(v, dict):
        raise InputTypeError(f"{where}: {prefix}{key} must be an object, got {_type_name(v)}"
                             + (f" {v!r}" if isinstance(v, (str, int, float)) and not isinstance(v, bool) else ""))
    return v


def _reals(v, field, where, *, min_len=1):
    if not isinstance(v, list) or len(v) < min_len:
        raise InputTypeError(f"{where}: {field} must be an array of at least {min_len} numbers, got {_type_name(v)}")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise InputTypeError(f"{where}: {field}[{i}] must be a number, got {x!r}")
        if not math.isfinite(x):
            raise InputError(f"{where}: {field}[{i}] = {x} is not finite")
    return np.asarray(v, dtype=float)


def _non_finite_path(obj, path=""):
    """The JSON path of the first NaN or infinity in ``obj``, or None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return path or "(top level)"
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple)):
        items = ((f"[{i}]", v) for i, v in enumerate(obj))
    else:
        return None
    for k, v in items:
        sub = f"{path}{k}" if str(k).startswith("[") else (f"{path}.{k}" if path else str(k))
        found = _non_finite_path(v, sub)
        if found:
            return found
    return None


def check_moment_arm_table(theta_deg, moment_arm_m, where: str = "design") -> tuple[np.ndarray, np.ndarray]:
    """Check a moment-arm table and return it as float arrays ([deg], [m]).

    Finite real numbers (no strings or bools), equal lengths (>= 2), strictly increasing
    angles covering :data:`TABLE_RANGE_DEG` (0-145 deg), every moment arm > 0 m.

    Raises
    ------
    InputError, InputTypeError
        Naming ``where``, the field, the index and the value.
    """
    out = []
    for field_, v in (("theta_deg", theta_deg), ("moment_arm_m", moment_arm_m)):
        a = np.asarray(v)
        if a.ndim != 1 or a.dtype.kind not in "iuf" or a.size < 2:
            raise InputTypeError(f"{where}: moment_arm_table.{field_} must be a 1-D array of at least 2 real "
                                 f"numbers, got {a.dtype} of shape {a.shape}")
        a = a.astype(float)
        if not np.all(np.isfinite(a)):
            i = int(np.argmax(~np.isfinite(a)))
            raise InputError(f"{where}: moment_arm_table.{field_}[{i}] = {a[i]} is not finite")
        out.append(a)
    th, la = out
    if th.size != la.size:
        raise InputError(f"{where}: moment_arm_table has {th.size} angles but {la.size} moment arms")
    if np.any(np.diff(th) <= 0.0):
        i = int(np.argmax(np.diff(th) <= 0.0))
        raise InputError(f"{where}: moment_arm_table.theta_deg must be strictly increasing, got "
                         f"{th[i]:g} then {th[i + 1]:g} deg at index {i + 1}")
    lo, hi = TABLE_RANGE_DEG
    if th[0] > lo or th[-1] < hi:
        raise InputError(f"{where}: moment_arm_table.theta_deg spans {th[0]:g}-{th[-1]:g} deg; it must cover "
                         f"{lo:g}-{hi:g} deg")
    if np.any(la <= 0.0):
        i = int(np.argmax(la <= 0.0))
        raise InputError(f"{where}: moment_arm_table.moment_arm_m[{i}] = {la[i]:g} m must be > 0 (at {th[i]:g} deg)")
    return th, la


def validate_record(d, *, source: str = "design record") -> None:
    """Check a design record (the JSON object) group by group; return None or raise naming the field.

    Checked: the schema; the name (a file name, see :func:`check_name`); every group's type;
    ``subject`` (stature in :data:`exodesign.human.HEIGHT_RANGE_M`, mass, sex); ``profile`` and
    ``attachment`` (their constructors' checks); ``moment_arm_table`` (finite, equal lengths,
    strictly increasing angles covering 0-145 deg, moment arms > 0 m); ``moment_arm_poly_deg``;
    ``elastic`` (:class:`exodesign.elastic.ElasticElement`'s checks); ``chain.n_elements``;
    ``notes.calibration`` if present; no NaN or infinity anywhere.

    Parameters
    ----------
    d : dict, the parsed JSON
    source : str, the file (or "design record"), first in every message

    Raises
    ------
    InputError, InputTypeError
    """
    from .elastic import ElasticElement
    from .human import HEIGHT_RANGE_M, MASS_RANGE_KG

    where = source
    if not isinstance(d, dict):
        raise InputTypeError(f"{where}: holds a JSON {_type_name(d)}, not a design record object")
    if d.get("schema") != SCHEMA:
        raise InputError(f"{where}: schema = {d.get('schema')!r}, expected {SCHEMA!r}")
    bad = _non_finite_path(d)
    if bad:
        raise InputError(f"{where}: {bad} is not finite (NaN or infinity)")
    missing = [k for k in ("name", "profile", "attachment", "moment_arm_table", "chain") if k not in d]
    if missing:
        raise InputError(f"{where}: missing the field{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    check_name(d["name"], f"{where}: name")
    subj = _object(d, "subject", where, optional=True)
    if subj is not None:
        for k in ("height_m", "mass_kg", "sex"):
            if k not in subj:
                raise InputError(f"{where}: subject is missing the field {k}")
        check_range(f"{where}: subject.height_m", subj["height_m"], *HEIGHT_RANGE_M, "m")
        check_range(f"{where}: subject.mass_kg", subj["mass_kg"], *MASS_RANGE_KG, "kg")
        if subj["sex"] not in ("M", "F"):
            raise InputError(f"{where}: subject.sex = {subj['sex']!r}, expected 'M' or 'F'")
    for g in ("profile", "attachment"):
        _object(d, g, where)
    tab = _object(d, "moment_arm_table", where)
    th = _reals(tab.get("theta_deg"), "moment_arm_table.theta_deg", where, min_len=2)
    la = _reals(tab.get("moment_arm_m"), "moment_arm_table.moment_arm_m", where, min_len=2)
    check_moment_arm_table(th, la, where)
    if d.get("moment_arm_poly_deg") is not None:
        _reals(d["moment_arm_poly_deg"], "moment_arm_poly_deg", where, min_len=2)
    el = _object(d, "elastic", where, optional=True)
    if el is not None:
        missing = [k for k in ("name", "l0_m", "max_elongation", "elongation_poly_N") if k not in el]
        if missing:
            raise InputError(f"{where}: elastic is missing the field{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(missing)}")
        try:
            ElasticElement.from_dict(el)
        except (InputError, InputTypeError) as exc:
            raise type(exc)(f"{where}: {exc}") from None
    chain = _object(d, "chain", where)
    if "n_elements" not in chain:
        raise InputError(f"{where}: chain is missing the field n_elements")
    check_int(f"{where}: chain.n_elements", chain["n_elements"], *N_ELEMENTS_RANGE)
    _object(d, "optimizer", where, optional=True)
    _object(d, "postures", where, optional=True)
    notes = _object(d, "notes", where, optional=True)
    if notes is not None and "calibration" in notes:
        cal = _object(notes, "calibration", where, prefix="notes.")
        for k in ("rms_error_m", "max_error_m"):
            if k not in cal:
                raise InputError(f"{where}: notes.calibration is missing the field {k}")
            check_range(f"{where}: notes.calibration.{k}", cal[k], 0.0, 1.0, "m")


def _finite_json(obj):
    """Refuse NaN/inf before writing: JSON has no NaN and a silent one must not leak."""
    if isinstance(obj, float) and not math.isfinite(obj):
        raise InputError(f"design value {obj!r} is not finite; refusing to write it")
    if isinstance(obj, dict):
        for v in obj.values():
            _finite_json(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            _finite_json(v)


def atomic_write(path, data: bytes | str, *, force: bool = False) -> Path:
    """Write ``data`` to ``path`` via a temporary file and rename.

    Raises
    ------
    FileExistsError
        If ``path`` exists and ``force`` is False.
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass force=True (CLI: --force) to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode("utf-8")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a normal file is what users expect
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def save_design(design: Design, path, *, force: bool = False) -> Path:
    """Write ``design`` as JSON to ``path`` atomically; refuses to overwrite without ``force``.

    The record is validated (:func:`validate_record`) before anything is written.
    """
    d = design.to_json_dict()
    _finite_json(d)
    validate_record(json.loads(json.dumps(d)), source=f"design {design.name!r}")
    return atomic_write(path, json.dumps(d, indent=1) + "\n", force=force)


def load_design(path) -> Design:
    """Read a design record written by :func:`save_design`.

    Raises
    ------
    InputError
        If the file is not a valid design record.
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"design file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"design file {str(path)!r} cannot be read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"design file {str(path)!r} is not valid JSON: {exc}") from None
    return Design.from_json_dict(d, source=f"design file {str(path)!r}")


def paper_reference_design(name: str = "exo-muscle-paper") -> Design:
    """The paper's design: Table I with an attachment calibrated to eq. 6 over 0-145 deg.

    The moment-arm table is the exact routing every 1 deg; the record's notes
    hold the calibration error against eq. 6.
    """
    from .calibration import PAPER_EQ6_DEG, calibrate_attachment, paper_eq6
    from .elastic import max_assist_torque, type1_belt
    from .fitting import fit_moment_arm_poly

    profile = ChainProfile.paper()
    theta_deg = np.arange(0.0, 145.0 + 0.5, 1.0)
    cal = calibrate_attachment(profile, np.radians(theta_deg), paper_eq6(theta_deg))
    la = moment_arm(profile, cal.attachment, np.radians(theta_deg))
    fit = fit_moment_arm_poly(theta_deg, la, degree=5)
    belt = type1_belt()
    return Design(
        name=name,
        profile=profile,
        attachment=cal.attachment,
        theta_deg=theta_deg,
        moment_arm_m=la,
        moment_arm_poly_deg=np.asarray(fit.coefficients, dtype=float),
        elastic=belt.to_dict(),
        n_elements=5,
        metrics={"max_assist_torque_Nm": float(np.max(max_assist_torque(belt, la)))},
        notes={
            "moment_arm_fit": {"rms_error_m": float(fit.rms_error_m), "max_error_m": float(fit.max_error_m)},
            "source": "Zhang, Ajoudani, Tsagarakis, Exo-Muscle, IEEE RA-L 2021 (DOI 10.1109/LRA.2021.3100609): "
            "Table I with x_b = -0.034 m, x_c = -0.171 m; c1..c4 are not published and were calibrated "
            "by exodesign.calibration.calibrate_attachment against eq. 6 over 0-145 deg",
            "calibration": {
                "target": "eq. 6",
                "target_poly_deg": list(PAPER_EQ6_DEG),
                "rms_error_m": cal.rms_error_m,
                "max_error_m": cal.max_error_m,
                "n_starts": cal.n_starts,
            },
        },
    )


#: Body-mass index used when no mass is given [kg/m^2] (WHO boundary of the normal range).
DEFAULT_BMI = 25.0


def default_mass_kg(height_m: float) -> float:
    """Body mass from :data:`DEFAULT_BMI` and the stature [kg]."""
    return DEFAULT_BMI * float(height_m) ** 2


def design_from_optimization(result, subject, *, name: str, payload_kg: float | None = None, elastic=None,
                             n_elements: int = 5, postures=None) -> Design:
    """The design record of an :class:`exodesign.optimize.OptimizationResult`.

    Computes the exact moment-arm table (0-145 deg every 1 deg), its eq. 6 fit,
    the workspace scan at 100 % assistance over the posture envelope (the
    maximum required force and its pose; ``postures`` default: the one the
    optimization used), the belt's torque capacity and the tendon travel.
    """
    from .body.postures import posture_limits
    from .elastic import max_assist_torque, tendon_travel, type1_belt
    from .fitting import fit_moment_arm_poly
    from .body.workspace import rescale_scan
    from .human import scan_workspace
    from .paper import PAPER_MAX_FORCE_N
    from .routing import path_length

    el = elastic or type1_belt()
    prof, att = result.profile, result.attachment
    theta_deg = np.arange(0.0, 145.0 + 0.5, 1.0)
    th = np.radians(theta_deg)
    la = moment_arm(prof, att, th)
    fit = fit_moment_arm_poly(theta_deg, la, degree=5)
    lim = posture_limits(postures if postures is not None else result.options.get("postures"), payload_kg=payload_kg)
    payload_kg = lim.payload_kg
    own = getattr(result, "demand", None)  # the optimizer's scan of this subject (unit moment arm)
    if own is not None and getattr(result, "subject", None) == subject and own.postures == lim \
            and np.array_equal(own.kfa, th):
        scan = rescale_scan(own, la)  # the same numbers as scanning again (tests/test_human.py)
    else:
        scan = scan_workspace(subject, la, postures=lim, kfa=th)
    travel = tendon_travel(path_length(prof, att, th), el)
    ev, base = result.evaluation, result.baseline
    ada, kfa, hfa = scan.worst_pose_deg
    metrics = {
        "max_required_force_N": float(scan.max_force_N),
        "worst_pose_deg": {"ada": ada, "kfa": kfa, "hfa": hfa},
        "max_assist_fraction": float(ev.max_assist_fraction),
        "min_clearance_m": float(ev.min_clearance_m),
        "max_assist_torque_Nm": float(np.max(max_assist_torque(el, la))),
        "max_protrusion_m": float(ev.max_protrusion_m),
        "tendon_travel_m": float(travel.total_m),
        "pulley_rotation_deg": float(travel.pulley_rotation_deg),
        # the paper's "up to 38 N m", both readings: the belt at 200 % and its 323.9 N, at L_a(145 deg)
        "assist_torque_at_145_deg_Nm": {"belt_max_elongation": float(max_assist_torque(el, la[-1])),
                                        "paper_force_323_9_N": float(PAPER_MAX_FORCE_N * la[-1])},
        "worst_trunk_inclination_deg": float(scan.worst_trunk_inclination_deg),
    }
    return Design(
        name=name,
        profile=prof,
        attachment=att,
        theta_deg=theta_deg,
        moment_arm_m=la,
        subject={"height_m": subject.height_m, "mass_kg": subject.mass_kg, "sex": subject.sex},
        moment_arm_poly_deg=np.asarray(fit.coefficients, dtype=float),
        elastic=el.to_dict(),
        n_elements=n_elements,
        metrics=metrics,
        optimizer={"status": result.status, "iterations": int(result.iterations), "seconds": float(result.seconds),
                   "n_starts": len(result.starts),
                   "spread_peak_force_N": [float(v) for v in result.spread_peak_force_N],
                   "on_bounds": list(getattr(result, "on_bounds", [])),
                   "active": list(getattr(result, "active", [])),
                   "objective_terms": dict(getattr(result, "objective_terms", {}))},
        postures=lim.to_dict(),
        notes={
            "payload_kg": float(payload_kg),
            "options": {k: v for k, v in result.options.items() if isinstance(v, (int, float, str, type(None)))},
            "moment_arm_fit": {"rms_error_m": float(fit.rms_error_m), "max_error_m": float(fit.max_error_m)},
            "baseline_scaled_table_i": {
                "profile": result.baseline_profile.to_dict(),
                "attachment": result.baseline_attachment.to_dict(),
                "peak_force_N": float(base.peak_force_N),
                "min_clearance_m": float(base.min_clearance_m),
                "max_protrusion_m": float(base.max_protrusion_m),
                "max_assist_fraction": float(base.max_assist_fraction),
            },
        },
    )
