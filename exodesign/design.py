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

from .checks import InputError
from .human import DEFAULT_PAYLOAD_KG
from .profile import ChainProfile
from .routing import Attachment, moment_arm

__all__ = [
    "Design",
    "load_design",
    "save_design",
    "atomic_write",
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
    def from_json_dict(cls, d: dict) -> "Design":
        """Inverse of :meth:`to_json_dict`; raises :class:`InputError` on a bad record."""
        if d.get("schema") != SCHEMA:
            raise InputError(f"design schema = {d.get('schema')!r}, expected {SCHEMA!r}")
        try:
            tab = d["moment_arm_table"]
            known = {"schema", "name", "units", "subject", "profile", "attachment", "moment_arm_table",
                     "moment_arm_poly_deg", "elastic", "chain", "optimizer", "notes", "postures"}
            poly = d.get("moment_arm_poly_deg")
            return cls(
                name=str(d["name"]),
                profile=ChainProfile.from_dict(d["profile"]),
                attachment=Attachment.from_dict(d["attachment"]),
                theta_deg=np.asarray(tab["theta_deg"], dtype=float),
                moment_arm_m=np.asarray(tab["moment_arm_m"], dtype=float),
                subject=d.get("subject"),
                moment_arm_poly_deg=None if poly is None else np.asarray(poly, dtype=float),
                elastic=d.get("elastic"),
                n_elements=int(d.get("chain", {}).get("n_elements", 5)),
                metrics={k: v for k, v in d.items() if k not in known},
                optimizer=d.get("optimizer"),
                notes=d.get("notes") or {},
                postures=d.get("postures"),
            )
        except KeyError as exc:
            raise InputError(f"design record is missing the field {exc.args[0]!r}") from None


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
    """Write ``design`` as JSON to ``path`` atomically; refuses to overwrite without ``force``."""
    d = design.to_json_dict()
    _finite_json(d)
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
    if not isinstance(d, dict):
        raise InputError(f"design file {str(path)!r} holds a JSON {type(d).__name__}, not a design record object")
    return Design.from_json_dict(d)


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
