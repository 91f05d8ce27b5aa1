"""Firmware tables: what a 1 kHz C/C++ loop needs to run eqs. 15-19 for one design.

On fixed, uniform grids (a C loop indexes them without a search):

* the moment arm ``L_a`` [m], the tendon path change ``L - L(theta0)`` [m] and the chain wrap angle
  [rad] against the knee flexion, 0-145 deg every 0.5 deg, from the exact geometry; and the eq. 6
  coefficients (highest power first, argument in degrees) when the design has them;
* the belt: ``Y -> F`` (elongation fraction to force [N], eq. 8 inverted) and ``F -> Y`` (eq. 8);
* the limits and gains of :class:`~exodesign.control.TendonForceController`;
* a format version and the SHA-256 of the design record, so the firmware can refuse tables that are
  not its design's; and a CRC-32 over every table, the limits and the gains (their IEEE-754 doubles,
  little-endian, in the header's order), which the C header recomputes in ``exo_tables_crc32()``, so
  the firmware can detect corrupted tables at start and periodically.

``exo_interp`` returns NaN for a non-finite argument (no undefined cast of NaN to int): the caller
must treat a NaN as a fault, as the Python controller does.

Every table is read with the same clamped linear interpolation, :func:`interp_uniform` here and
``exo_interp`` in the C header; both do the same floating-point operations in the same order.
Formats: ``"c"`` (one header, ``exo_tables.h``), ``"csv"`` (one file per table plus ``limits.csv``),
``"json"`` (``exo_tables.json``).
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..checks import InputError
from ..design import Design
from ..routing import moment_arm, path_length
from .chain import wrap_angle
from .controller import KNEE_SIDE_CAP, TendonForceController

__all__ = ["FirmwareTables", "firmware_tables", "write_tables", "render_tables", "interp_uniform", "design_hash",
           "tables_crc32", "TABLES_VERSION", "FORMATS"]

#: Version of the table layout; the firmware checks it.
TABLES_VERSION = 1
#: Output formats of :func:`write_tables`.
FORMATS = ("c", "csv", "json")
_THETA_STEP_DEG = 0.5
_N_BELT = 401


def interp_uniform(table, x0: float, dx: float, x: float) -> float:
    """Clamped linear interpolation on a uniform grid ``x0 + i dx`` (the C header's ``exo_interp``).

    Parameters
    ----------
    table : sequence of float, (n,) values, n >= 2
    x0, dx : float, first abscissa and step
    x : float, where to interpolate

    Returns
    -------
    float
    """
    n = len(table)
    u = (x - x0) / dx
    if not math.isfinite(u):
        return math.nan  # the C header's defined return, instead of an undefined cast
    if u <= 0.0:
        return float(table[0])
    if u >= n - 1:
        return float(table[n - 1])
    i = int(math.floor(u))
    w = u - i
    return float(table[i] + w * (table[i + 1] - table[i]))


def tables_crc32(tables: "FirmwareTables") -> int:
    """CRC-32 (zlib's, the IEEE 802.3 polynomial) of every table, the limits and the eq. 6 coefficients as
    little-endian IEEE-754 doubles, in the order the C header declares them."""
    crc = 0
    for arr in _crc_arrays(tables):
        crc = zlib.crc32(struct.pack(f"<{len(arr)}d", *map(float, arr)), crc)
    return crc


def _crc_arrays(t):
    arrs = [t.moment_arm_m, t.path_m, t.wrap_rad, t.belt_force_N, t.belt_elongation, list(t.limits.values())]
    return arrs + ([t.eq6_deg] if t.eq6_deg is not None else [])


def _c_string(text: str) -> str:
    """``text`` as the body of a C string literal: printable ASCII kept, everything else (quotes and
    backslashes included) as 3-digit octal escapes of its UTF-8 bytes."""
    out = []
    for b in text.encode("utf-8"):
        ch = chr(b)
        out.append(ch if 32 <= b < 127 and ch not in '"\\?' else f"\\{b:03o}")
    return "".join(out)


def design_hash(design: Design) -> str:
    """SHA-256 (hex) of the design record as canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(design.to_json_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class FirmwareTables:
    """The tables of one design (see the module). Grids are ``x0 + i dx``, ``i = 0..n-1``.

    Attributes
    ----------
    version : int; design_name : str; design_hash : str (SHA-256 hex)
    theta0_deg, dtheta_deg : float, knee grid [deg]
    moment_arm_m, path_m, wrap_rad : (n,) float, on the knee grid [m], [m], [rad]
    eq6_deg : tuple of float or None, eq. 6 coefficients (argument deg, result m)
    belt_dy : float, elongation step of ``belt_force_N`` (from 0) [fraction]
    belt_force_N : (m,) float, force at each elongation [N]
    belt_df_N : float, force step of ``belt_elongation`` (from 0) [N]
    belt_elongation : (m,) float, elongation at each force [fraction]
    limits : dict of float, name -> value, SI units in the names
    """

    version: int
    design_name: str
    design_hash: str
    theta0_deg: float
    dtheta_deg: float
    moment_arm_m: np.ndarray
    path_m: np.ndarray
    wrap_rad: np.ndarray
    eq6_deg: tuple | None
    belt_dy: float
    belt_force_N: np.ndarray
    belt_df_N: float
    belt_elongation: np.ndarray
    limits: dict

    def moment_arm(self, theta_deg: float) -> float:
        """L_a [m] at ``theta_deg`` [deg] as the firmware reads it."""
        return interp_uniform(self.moment_arm_m, self.theta0_deg, self.dtheta_deg, theta_deg)

    def to_json_dict(self) -> dict:
        """Plain JSON types, units in the names."""
        return {"version": self.version, "design_name": self.design_name, "design_hash": self.design_hash,
                "theta0_deg": self.theta0_deg, "dtheta_deg": self.dtheta_deg,
                "moment_arm_m": [float(v) for v in self.moment_arm_m], "path_m": [float(v) for v in self.path_m],
                "wrap_rad": [float(v) for v in self.wrap_rad],
                "eq6_deg": None if self.eq6_deg is None else list(self.eq6_deg),
                "belt_dy": self.belt_dy, "belt_force_N": [float(v) for v in self.belt_force_N],
                "belt_df_N": self.belt_df_N, "belt_elongation": [float(v) for v in self.belt_elongation],
                "limits": dict(self.limits), "tables_crc32": tables_crc32(self)}


def firmware_tables(design: Design, controller: TendonForceController | None = None) -> FirmwareTables:
    """The firmware tables of ``design`` with the limits and gains of ``controller`` (default settings).

    Raises
    ------
    InputError
        If the design's tables hold bad values (the controller refuses them) or a table comes out
        non-finite.
    """
    c = TendonForceController(design) if controller is None else controller
    if not isinstance(c, TendonForceController):
        raise TypeError(f"controller must be a TendonForceController, got {type(c).__name__}")
    n = int(round(145.0 / _THETA_STEP_DEG)) + 1
    th = np.radians(np.arange(n) * _THETA_STEP_DEG)
    la = moment_arm(design.profile, design.attachment, th)
    L = path_length(design.profile, design.attachment, th)
    L0 = float(path_length(design.profile, design.attachment, np.array(c.theta0_rad)))
    wrap = wrap_angle(design.profile, design.attachment, th)
    el = c.elastic
    dy = el.max_elongation / (_N_BELT - 1)
    fy = el.force(np.arange(_N_BELT) * dy)
    df = el.force_max_N / (_N_BELT - 1)
    yf = el.elongation(np.minimum(np.arange(_N_BELT) * df, el.force_max_N))
    limits = {
        "force_limit_N": c.force_limit_N, "over_force_N": c.over_force_N, "max_elongation": el.max_elongation,
        "belt_l0_m": el.l0_m, "pulley_radius_m": c.pulley_radius_m, "theta0_rad": c.theta0_rad,
        "theta_min_deg": 0.0, "theta_max_deg": 145.0, "theta_margin_deg": 5.0,
        "load_cell_min_N": c.load_cell_range_N[0], "load_cell_max_N": c.load_cell_range_N[1],
        "stale_s": -1.0 if c.stale_s is None else c.stale_s, "stall_rad": c.stall_rad, "stall_s": c.stall_s,
        "safe_speed_rad_s": c.safe_speed_rad_s, "kp": c.kp, "ki_per_s": c.ki, "dt_s": c.dt,
        "chain_mu": c.chain_mu, "moment_arm_min_m": float(la.min()), "moment_arm_max_m": float(la.max()),
        "safe_position_rad": -(float(L.max()) - L0 + 2e-3) / c.pulley_radius_m,
        # the controller's other run-time bounds: the encoder's valid range, the command's 200 % clamp
        # (stretch at most max_elongation l0), and the reference cap on the knee side (90 % of over_force
        # divided by exp(chain_mu wrap))
        "encoder_min_rad": c._enc_lo, "encoder_max_rad": c._enc_hi, "knee_side_cap_fraction": KNEE_SIDE_CAP,
        "knee_speed_max_rad_s": c.knee_speed_max_rad_s,
    }
    for name, arr in (("moment_arm_m", la), ("path_m", L - L0), ("wrap_rad", wrap), ("belt_force_N", fy),
                      ("belt_elongation", yf), ("limits", np.array(list(limits.values())))):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"firmware table {name} has a non-finite value; refusing to write it")
    eq6 = None if design.moment_arm_poly_deg is None else tuple(float(v) for v in design.moment_arm_poly_deg)
    return FirmwareTables(TABLES_VERSION, design.name, design_hash(design), 0.0, _THETA_STEP_DEG, la, L - L0, wrap,
                          eq6, dy, fy, df, yf, limits)


def _c_array(name: str, values) -> str:
    body = ",\n  ".join(", ".join(f"{float(v):.17g}" for v in values[i:i + 4]) for i in range(0, len(values), 4))
    return f"static const double {name}[{len(values)}] = {{\n  {body}\n}};\n"


def _c_header(t: FirmwareTables) -> str:
    ident = "".join(ch if ch.isascii() and ch.isalnum() else "_" for ch in t.design_name)
    comment_name = _c_string(t.design_name).replace("*/", "*\\057")  # a name must not end the comment
    lines = [
        f"/* Exo-Muscle firmware tables for design '{comment_name}' (exodesign, tables version {t.version}).",
        "   Generated: do not edit. SI units (m, N, rad, s); knee angles in degrees where named _deg.",
        "   Read every table with exo_interp(table, n, x0, dx, x): clamped linear interpolation. */",
        f"#ifndef EXO_TABLES_{ident.upper()}_H", f"#define EXO_TABLES_{ident.upper()}_H", "",
        "#include <math.h>", "#include <stdint.h>", "#include <stddef.h>", "#include <string.h>", "",
        f"#define EXO_TABLES_VERSION {t.version}",
        f'#define EXO_DESIGN_NAME "{_c_string(t.design_name)}"',
        f'#define EXO_DESIGN_SHA256 "{t.design_hash}"',
        f"#define EXO_TABLES_CRC32 0x{tables_crc32(t):08X}u", "",
        f"#define EXO_THETA0_DEG {t.theta0_deg:.17g}", f"#define EXO_DTHETA_DEG {t.dtheta_deg:.17g}",
        f"#define EXO_N_THETA {len(t.moment_arm_m)}",
        f"#define EXO_BELT_DY {t.belt_dy:.17g}", f"#define EXO_BELT_DF_N {t.belt_df_N:.17g}",
        f"#define EXO_N_BELT {len(t.belt_force_N)}", "",
    ]
    for k, v in t.limits.items():
        lines.append(f"#define EXO_{k.upper()} {float(v):.17g}")
    lines += ["", f"#define EXO_HAS_EQ6 {0 if t.eq6_deg is None else 1}", ""]
    text = "\n".join(lines) + "\n"
    text += _c_array("EXO_MOMENT_ARM_M", t.moment_arm_m) + _c_array("EXO_PATH_M", t.path_m)
    text += _c_array("EXO_WRAP_RAD", t.wrap_rad) + _c_array("EXO_BELT_FORCE_N", t.belt_force_N)
    text += _c_array("EXO_BELT_ELONGATION", t.belt_elongation)
    text += "/* the limits above, in this order, for the CRC: " + ", ".join(t.limits) + " */\n"
    text += _c_array("EXO_LIMITS", list(t.limits.values()))
    if t.eq6_deg is not None:
        text += _c_array("EXO_EQ6_DEG", t.eq6_deg)
    crc_calls = "\n".join(f"    crc = exo_crc32_update(crc, {name}, sizeof {name} / sizeof {name}[0]);" for name in
                          ["EXO_MOMENT_ARM_M", "EXO_PATH_M", "EXO_WRAP_RAD", "EXO_BELT_FORCE_N", "EXO_BELT_ELONGATION",
                           "EXO_LIMITS"] + (["EXO_EQ6_DEG"] if t.eq6_deg is not None else []))
    text += """
/* CRC-32 (IEEE 802.3, reflected 0xEDB88320) of the doubles' bytes, little-endian: compare
   exo_tables_crc32() with EXO_TABLES_CRC32 at start and periodically; a mismatch is a fault. */
static inline uint32_t exo_crc32_update(uint32_t crc, const double *v, size_t n)
{
    crc = ~crc;
    for (size_t k = 0; k < n; k++) {
        uint64_t bits;
        memcpy(&bits, &v[k], sizeof bits);
        for (int b = 0; b < 8; b++) {
            crc ^= (uint32_t)((bits >> (8 * b)) & 0xFFu);
            for (int j = 0; j < 8; j++) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return ~crc;
}

static inline uint32_t exo_tables_crc32(void)
{
    uint32_t crc = 0;
""" + crc_calls + """
    return crc;
}

/* Clamped linear interpolation on the uniform grid x0 + i dx (the same operations as exodesign's
   interp_uniform). A non-finite x gives NaN (never an undefined cast): treat it as a fault. */
static inline double exo_interp(const double *table, int n, double x0, double dx, double x)
{
    double u = (x - x0) / dx;
    if (!isfinite(u)) return NAN;
    if (u <= 0.0) return table[0];
    if (u >= (double)(n - 1)) return table[n - 1];
    int i = (int)u;
    double w = u - (double)i;
    return table[i] + w * (table[i + 1] - table[i]);
}

#endif
"""
    return text


def _csv(header, cols) -> str:
    rows = [",".join(header)]
    for i in range(len(cols[0])):
        rows.append(",".join(repr(float(c[i])) for c in cols))
    return "\n".join(rows) + "\n"


def render_tables(tables: FirmwareTables, fmt: str) -> dict:
    """``{file name: text}`` of ``tables`` in the format ``fmt`` (one of :data:`FORMATS`)."""
    if fmt not in FORMATS:
        raise InputError(f"--format = {fmt!r} is not one of {FORMATS}")
    t = tables
    if fmt == "c":
        return {"exo_tables.h": _c_header(t)}
    if fmt == "json":
        return {"exo_tables.json": json.dumps(t.to_json_dict(), indent=1) + "\n"}
    th = t.theta0_deg + t.dtheta_deg * np.arange(len(t.moment_arm_m))
    meta = [("version", t.version, "-"), ("design_name", t.design_name, "-"), ("design_sha256", t.design_hash, "-"),
            ("tables_crc32", f"0x{tables_crc32(t):08X}", "-")]
    lim = "name,value\n" + "".join(f"{k},{v}\n" for k, v, _ in meta)
    lim += "".join(f"{k},{float(v)!r}\n" for k, v in t.limits.items())
    out = {
        "knee_tables.csv": _csv(("theta_deg", "moment_arm_m", "path_m", "wrap_rad"), (th, t.moment_arm_m, t.path_m, t.wrap_rad)),
        "belt_y_to_f.csv": _csv(("elongation", "force_N"), (t.belt_dy * np.arange(len(t.belt_force_N)), t.belt_force_N)),
        "belt_f_to_y.csv": _csv(("force_N", "elongation"), (t.belt_df_N * np.arange(len(t.belt_elongation)), t.belt_elongation)),
        "limits.csv": lim,
    }
    if t.eq6_deg is not None:
        out["eq6_deg.csv"] = "power,coefficient\n" + "".join(
            f"{len(t.eq6_deg) - 1 - i},{c!r}\n" for i, c in enumerate(t.eq6_deg))
    return out


def write_tables(tables: FirmwareTables, out_dir, fmt: str, *, force: bool = False) -> list:
    """Write ``tables`` into ``out_dir`` in ``fmt``, all files or none.

    Every path is checked before anything is written; the files are written into a staging folder
    beside them (:func:`exodesign.outputs.staged`) and moved into place only when all are written, so a
    failure part-way leaves nothing new and nothing changed.

    Returns
    -------
    list of Path, the files written

    Raises
    ------
    InputError
        For an unknown format, or (without ``force``) a file that exists, named.
    """
    from ..outputs import OutputSet, staged

    files = render_tables(tables, fmt)
    out = Path(out_dir)
    paths = [out / name for name in files]
    with staged(OutputSet(files=paths), force=force) as st:
        for p, text in zip(paths, files.values()):
            st.file(p).write_text(text, encoding="utf-8")
    return paths
