"""The printable kit of one design: build every part, check it, and write the kit into a directory.

:func:`build_kit` computes (no I/O); :func:`check_kit` measures the parts on their meshes;
:func:`export_kit` writes the files into a directory the caller gives. It never deletes or
overwrites anything: every output path is checked before any work, and a file that exists is
an :class:`~exodesign.checks.InputError` naming it (``--force`` and the all-or-nothing staging are
the CLI's business; :data:`KIT_FILE_PATTERNS` tells it which files a kit writes).

Frames and units: parts are built in the profile frame of eq. 1 in millimetres (groove
mid-plane z = 0); the part files are in their print pose (on z = 0, the chosen face down,
centred on x = y = 0), the locked assembly stays in the profile frame. All inputs are SI.
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checks import InputError
from ..routing import path_length, route
from .assembly import SWEEP_DEG, _curve, interference_sweep
from .bom import bill_of_materials, bom_csv
from .chain import (ASSEMBLY_NAME, HALF_SUFFIXES, ChainGeometry, build_chain, check_n_elements, inner_link,
                    split_element, to_frame)
from .mounts import MountGeometry, calf_mount, end_cap, thigh_mount
from .pins import pin_length_mm, pin_solids
from .plate import layout_plate, plate_3mf
from .part_checks import check_part, pose_part
from .print_profile import PrintProfile
from .printability import gap, to_trimesh
from .strength import joint_strength

__all__ = [
    "Kit",
    "KitReport",
    "build_kit",
    "check_kit",
    "export_kit",
    "kit_file_names",
    "kit_bom",
    "chord_frame_meshes",
    "KIT_FILE_PATTERNS",
    "DEFAULT_SUBJECT",
    "SHIM_STEP_MM",
    "SHIM_TOL_MM",
    "motion_parts",
]

MM = 1e3
#: Subject used for the mounts when a design records none (the paper's: 1.89 m, male).
DEFAULT_SUBJECT = {"height_m": 1.89, "sex": "M"}
_FMT = r"(?:stl|3mf)"
#: The file names a kit writes (``re.fullmatch`` them against a bare file name).
KIT_FILE_PATTERNS = tuple(re.compile(p) for p in (
    rf"element_[0-9]+_(?:{'|'.join(HALF_SUFFIXES)})\.{_FMT}",
    rf"element_[0-9]+\.{_FMT}",  # the whole elements of kits before the halves: still this tool's (--force removes)
    rf"pin_[0-9]+\.{_FMT}",
    rf"calf_mount\.{_FMT}",
    rf"thigh_mount\.{_FMT}",
    rf"end_cap\.{_FMT}",
    rf"{ASSEMBLY_NAME}\.{_FMT}",
    r"plate\.3mf",
    r"bom\.csv",
    r"report\.json",
    r"report\.txt",
    r"preview\.png",
    r"exploded\.png",
    r"section\.png",
))
_FIGURES = ("preview", "exploded", "section")
_UNBEND_DEG = (-10.0,)  # joint angles (from the lock) at which the moving clearances are measured [deg]
#: Shim stock for the lock seats: steps and thickness tolerance of brass / steel shim sheet [mm].
SHIM_STEP_MM = 0.05
SHIM_TOL_MM = 0.005


def motion_parts(kit: Kit) -> dict:
    """The kit's parts as they move: each element whole (its two printed halves are bolted together), named
    ``element_<k>``, then the pins, mounts and end cap; name -> ``(manifold3d.Manifold, role)``, profile frame [mm]."""
    out = {f"element_{i + 1}": (el, ("element", i)) for i, el in enumerate(kit.chain.elements)}
    out.update({n: p for n, p in kit.parts.items() if not (isinstance(p[1], tuple) and p[1][0] == "element")})
    return out


def kit_file_names(n_elements: int, fmt: str = "stl", figures=_FIGURES) -> list:
    """Every file name a kit of ``n_elements`` writes, in writing order."""
    parts = ([f"element_{i}_{h}" for i in range(1, n_elements + 1) for h in HALF_SUFFIXES]
             + [f"pin_{k}" for k in range(1, 2 * (n_elements - 1) + 1)]
             + ["calf_mount", "thigh_mount", "end_cap", ASSEMBLY_NAME])
    return ([f"{p}.{fmt}" for p in parts] + ["plate.3mf", "bom.csv", "report.json", "report.txt"]
            + [f"{f}.png" for f in figures])


@dataclass(frozen=True)
class Kit:
    """Every part of a kit in the profile frame [mm], with what the checks need.

    Attributes
    ----------
    design : Design
    chain : ChainSolids
    parts : dict, name -> ``(manifold3d.Manifold, role)`` (roles as in :func:`~.assembly.pose_kit`)
    down : dict, name -> (3,) float, the direction that points down when the part is printed
    print_profile : PrintProfile
    mounts : MountGeometry
    fits : tuple of MountFit
    subject : dict, the subject the mounts were shaped to (``height_m``, ``sex``)
    notes : tuple of str
    """

    design: object
    chain: object
    parts: dict
    down: dict
    print_profile: PrintProfile
    mounts: MountGeometry
    fits: tuple
    subject: dict
    notes: tuple = ()
    tissue: object = field(default=None, repr=False)
    seat: tuple = field(default=None, repr=False)


def _thigh_capsule(tissue, y):
    """(axis x [m], radius [m]) of the thigh capsule at height ``y`` (theta = 0)."""
    best = None
    for p in tissue.primitives:
        if p.body != "thigh" or p.kind != "capsule":
            continue
        lo, hi = sorted((p.p0[1], p.p1[1]))
        dist = 0.0 if lo <= y <= hi else min(abs(y - lo), abs(y - hi))
        if best is None or dist < best[0]:
            best = (dist, p.p0[0], p.radius)
    return best[1], best[2]


def build_kit(design, *, geometry: ChainGeometry | None = None, print_profile: PrintProfile | None = None,
              mounts: MountGeometry | None = None) -> Kit:
    """Build every part of a design's kit (no I/O).

    Parameters
    ----------
    design : exodesign.design.Design
    geometry : ChainGeometry or None (defaults with the design's ``n_elements`` and the print clearance)
    print_profile : PrintProfile or None
    mounts : MountGeometry or None (the belt from the design's elastic element where it has one)

    Raises
    ------
    InputError
        A bad element count (:func:`~.chain.check_n_elements`) or a geometry that does not fit.
    """
    from ..design import Design
    from ..tissue import knee_tissue

    if not isinstance(design, Design):
        raise InputError(f"design must be an exodesign Design, got {type(design).__name__}")
    pp = PrintProfile() if print_profile is None else print_profile
    if not isinstance(pp, PrintProfile):
        raise InputError(f"print_profile must be a PrintProfile, got {type(pp).__name__}")
    if geometry is None:
        check_n_elements(design.profile, design.n_elements)
        geometry = ChainGeometry(n_elements=design.n_elements, pin_clearance_m=pp.clearance_m,
                                 joint_clearance_m=pp.clearance_m, min_wall_m=pp.min_wall_m,
                                 press_fit_m=pp.press_fit_m)
    if not isinstance(geometry, ChainGeometry):
        raise InputError(f"geometry must be a ChainGeometry, got {type(geometry).__name__}")
    check_n_elements(design.profile, geometry.n_elements, geometry)
    notes = []
    if mounts is None:
        el = design.elastic or {}
        mounts = MountGeometry(**({"belt_length_m": el["l0_m"]} if "l0_m" in el else {}),
                               **({"belt_max_elongation": el["max_elongation"]} if "max_elongation" in el else {}))
    subject = dict(design.subject) if design.subject else dict(DEFAULT_SUBJECT)
    if not design.subject:
        notes.append(f"the design records no subject: mounts shaped to {subject['height_m']:.2f} m, "
                     f"sex {subject['sex']} (the paper's)")
    tissue = knee_tissue(float(subject["height_m"]), str(subject.get("sex", "M")))
    chain = build_chain(design.profile, geometry)
    att = design.attachment
    off = att.offset
    c = pp.clearance_m * MM
    parts, down = {}, {}
    for i, el in enumerate(chain.elements):
        # two halves per element, split at z = 0: an outer link's on its outer faces, an inner link's on the split
        # face (chain.split_element); each half is an element part of its own, posed with the element
        for h, (half, d) in zip(HALF_SUFFIXES, split_element(el, inner_link(i))):
            parts[f"element_{i + 1}_{h}"] = (half, ("element", i))
            down[f"element_{i + 1}_{h}"] = d
    n_el = geometry.n_elements
    notes.append(f"assembly: every element prints as two halves, element_<k>_zpos and _zneg, split at the groove "
                 f"mid-plane; a half sits only on its own side's pins, so the pins do not join them: bolt the halves "
                 f"of elements 2..{n_el - 1} together with their two M3 bolts each ({2 * max(n_el - 2, 0)} bolts, bom.csv), "
                 f"those of elements 1 and {n_el} with the calf mount's and the end cap's bolts. The inner links' "
                 f"halves (even k) print on the split face, not on their largest flat face (the outer face): on that "
                 f"one their middle rings would hang over the groove")
    for k, (j, side, pin) in enumerate(pin_solids(chain), start=1):
        parts[f"pin_{k}"] = (pin, ("pin", j))
        down[f"pin_{k}"] = (0.0, 0.0, -1.0)  # standing on its end
    # calf mount: the shin front at the height of A, in the frame at A
    shank = tissue.primitive("shank")
    A_knee = (chain.joints[0] / MM) + off
    shin_front = np.array([shank.p0[0] + shank.radius, A_knee[1]]) - off  # profile frame [m]
    t_a = chain.tangents[0]
    u_a = np.array([t_a[1], -t_a[0]])
    x_front = float((shin_front * MM - chain.joints[0]) @ u_a)
    calf, calf_fit, _ = calf_mount(chain, (x_front, shank.radius * MM), mounts, c, geometry.tendon_diameter_m * MM)
    parts["calf_mount"] = (calf, "calf")
    down["calf_mount"] = (-t_a[0], -t_a[1], 0.0)  # standing on its belt-anchor end
    # thigh mount: D at theta = 0, the seat along the mean direction away from the chain (thigh frame)
    th = np.radians(SWEEP_DEG)
    r = route(design.profile, att, th)
    c_, s_ = np.cos(th), np.sin(th)
    E_thigh = np.stack([c_ * r.E[:, 0] + s_ * r.E[:, 1], -s_ * r.E[:, 0] + c_ * r.E[:, 1]], axis=-1)
    D0 = np.array([att.c4, att.c3])
    dirs = E_thigh - D0
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    seat = -dirs.mean(axis=0)
    seat /= np.linalg.norm(seat)
    x_ax, r_th = _thigh_capsule(tissue, att.c3)
    thigh, thigh_fit, _ = thigh_mount((D0 - off) * MM, seat, ((x_ax - att.c4) * MM, r_th * MM), mounts, c,
                                      geometry.tendon_diameter_m * MM)
    parts["thigh_mount"] = (thigh, "thigh")
    down["thigh_mount"] = (0.0, -1.0, 0.0)
    cap, _ = end_cap(chain, mounts, c)
    parts["end_cap"] = (cap, "cap")
    t_c = chain.tangents[-1]
    down["end_cap"] = (-t_c[1], t_c[0], 0.0)  # on its back plate (inner side)
    for fit in (calf_fit, thigh_fit):
        if not fit.ok:
            notes.append(f"{fit.name}: {fit.note}")
    return Kit(design, chain, parts, down, pp, mounts, (calf_fit, thigh_fit), subject, tuple(notes), tissue,
               (D0, seat))


@dataclass(frozen=True)
class KitReport:
    """What a kit is and whether it prints and moves (every length in mm, angles in deg).

    Attributes
    ----------
    files : dict, file name -> Path (empty from :func:`check_kit`)
    parts : dict, part name -> dict(volume_mm3, print_time_min, min_wall_mm, overhang_mm2, overhang_fraction,
        bridge_mm2, watertight, on_bed, down_face_mm2, largest_face_mm2, bbox_mm)
    clearances : list of dict(what, measured_mm, required_mm, ok, exact); a gap is measured exactly up to twice the
        required clearance + 0.1 mm, a larger one reads that distance (still a pass) with ``exact`` False (the
        summary prints it as ``>0.700 mm``)
    lock : dict, lock accuracy: ``lever_mm`` per joint, ``print_error_mm``, ``worst_deg`` (every face off by
        the print error in the worst direction, summed over the chain, before shimming), ``rss_deg``,
        ``shim`` (the shims' residual, ``built`` when the seats are), ``profile_error_deg`` (issue 11's figure: what
        the print error leaves in the kit as built, the shimmed figure with seats, else ``worst_deg``), ``target_deg``,
        ``ok`` (``profile_error_deg <= target_deg``, and the seats deep enough), ``pin_play`` (a separate error
        source, not in ``profile_error_deg`` or ``ok``: the running hole's radial play ``radial_mm``, what it can turn
        each joint about its lock contact, ``per_joint_deg`` = ``radial / lever``, and ``unloaded_worst_deg``, their
        sum with every pin free in its hole; ``loaded_deg`` 0: under the tendon every pin bears on the side towards
        the neighbour, the same side every time, so shims chosen with the joints loaded take that offset out),
        ``combined_unloaded_deg`` (``profile_error_deg + unloaded_worst_deg``: the unloaded chain's worst case),
        ``band_mm`` (the designed lock band, ``[core - lock_band, core]`` below the pin), ``contact_mm`` per joint (the
        measured lock contact on the z = 0 sections, ``[near, far]`` below the pin) and ``strength_lever_mm`` (the
        strength check's lever, the band's centroid ``core - lock_band / 2``: the lever of the contact pressure's
        resultant, where ``lever_mm`` is the lever of the contact a face error moves first; both lie on the contact)
    plate : dict(bed_mm, fits, placed, unplaced)
    sweep : dict(theta_deg, ok, interferences, locked, pairs_checked)
    fits : list of dict, mount fit on the body
    locking_angles_deg : list
    print_profile : dict
    notes : list of str
    seconds : float, build and checks (files excluded) [s]
    strength : dict, the joints under the peak tendon force (:func:`~.strength.joint_strength`: forces [N],
        stresses [MPa], margins per joint; ``ok`` False comes with a warning in ``notes``)
    """

    files: dict
    parts: dict
    clearances: list
    lock: dict
    plate: dict
    sweep: dict
    fits: list
    locking_angles_deg: list
    print_profile: dict
    notes: list
    seconds: float
    strength: dict = None

    @property
    def printable(self) -> bool:
        """Every part watertight, on the bed, walls >= the minimum and the overhang rule met."""
        mw = self.print_profile["min_wall_m"] * MM - 1e-3
        return all(p["watertight"] and p["on_bed"] and p["min_wall_mm"] >= mw and p["overhang_fraction"] <= 0.01
                   for p in self.parts.values())

    @property
    def clearances_ok(self) -> bool:
        return all(c["ok"] for c in self.clearances)

    def to_dict(self) -> dict:
        """JSON-ready (units in the keys)."""
        d = {k: getattr(self, k) for k in ("parts", "clearances", "lock", "plate", "sweep", "fits",
                                           "locking_angles_deg", "print_profile", "notes", "seconds", "strength")}
        d["files"] = sorted(self.files)
        d["printable"] = self.printable
        d["clearances_ok"] = self.clearances_ok
        d["schema"] = "exodesign.kit/1"
        return _plain(d)

    def summary(self) -> str:
        """The report as text."""
        L = [f"{'part':20s} {'vol mm3':>9s} {'time min':>8s} {'wall mm':>7s} {'overhang':>9s} {'watertight':>10s}"]
        for nm, p in self.parts.items():
            L.append(f"{nm:20s} {p['volume_mm3']:9.0f} {p['print_time_min']:8.1f} {p['min_wall_mm']:7.2f} "
                     f"{100 * p['overhang_fraction']:8.2f}% {str(p['watertight'] and p['on_bed']):>10s}")
        L.append("clearances (measured on the meshes):")
        for c in self.clearances:
            L.append(f"  {c['what']:46s} {'' if c.get('exact', True) else '>'}{c['measured_mm']:6.3f} mm "
                     f"(>= {c['required_mm']:.3f}) "
                     f"{'ok' if c['ok'] else 'TOO TIGHT'}")
        lk = self.lock
        L.append(f"lock accuracy: +-{lk['print_error_mm']:.2f} mm on every lock face moves the developed profile by "
                 f"{lk['worst_deg']:.2f} deg worst case ({lk['rss_deg']:.2f} deg RSS) over "
                 f"{len(lk['lever_mm'])} joints" + (" before shimming" if lk["shim"]["built"] else "")
                 + f"; target {lk['target_deg']:.1f} deg{' with the shims' if lk['shim']['built'] else ''}: "
                   f"{'met' if lk['ok'] else 'NOT met'}")
        L.append(f"  levers: a face error turns a lock about its contact nearest the pin, {min(lk['lever_mm']):.2f}-"
                 f"{max(lk['lever_mm']):.2f} mm below it (measured; the contact runs "
                 f"{min(c[0] for c in lk['contact_mm']):.2f}-{max(c[1] for c in lk['contact_mm']):.2f} mm below the "
                 f"pin); the strength check takes the band's centroid, {lk['strength_lever_mm']:.2f} mm (the "
                 f"{lk['band_mm'][0]:.2f}-{lk['band_mm'][1]:.2f} mm band under uniform pressure)")
        sh = lk["shim"]
        pl_ = lk["pin_play"]
        L.append(f"  pin play (separate, not in the figure above): {pl_['radial_mm']:.2f} mm radial in the running "
                 f"holes turns the unloaded joints by up to {pl_['unloaded_worst_deg']:.2f} deg in all "
                 f"({lk['combined_unloaded_deg']:.2f} deg with the print error); loaded, every pin bears towards its "
                 f"neighbour, the same side each time: shims chosen with the joints loaded take it out")
        L.append(("  shim seats built: " if sh["built"] else "  with shim seats (ChainGeometry.lock_shim_m = "
                  f"{sh['setback_mm']:.2f} mm): ") + f"a {sh['range_mm'][0]:.2f}-{sh['range_mm'][1]:.2f} mm shim per "
                 f"joint ({sh['step_mm']:.2f} mm steps, +-{sh['tol_mm']:.3f} mm) leaves {sh['worst_deg']:.2f} deg worst "
                 f"case ({sh['rss_deg']:.2f} deg RSS)" + ("" if sh["built"] else " (not built: the faces lock directly)"))
        pl = self.plate
        L.append(f"plate {pl['bed_mm'][0]:.0f} x {pl['bed_mm'][1]:.0f} mm: "
                 + ("every part fits" if pl["fits"] else f"does NOT fit: {', '.join(pl['unplaced'])}"))
        sw = self.sweep
        if sw.get("skipped"):
            L.append("assembly sweep: NOT run (quick kit; `exodesign export` runs it over 0-145 deg)")
        else:
            L.append(f"assembly sweep {sw['theta_deg'][0]:.0f}-{sw['theta_deg'][-1]:.0f} deg: "
                     + ("no interference" if sw["ok"] else f"{len(sw['interferences'])} interferences, first "
                                                          f"{sw['interferences'][0]}"))
        for f in self.fits:
            L.append(f"{f['name']}: needs {f['needed_mm']:.1f} mm between skin and chain/D, has "
                     f"{f['available_mm']:.1f} mm{'' if f['ok'] else '  <- ' + f['note']}")
        st = self.strength
        if st:
            L.append(f"strength at the peak tendon force {st['tendon_N']:.0f} N ({st['tendon_source']}), safety factor "
                     f"{st['safety_factor']:g}, margins (allowable / (factor x stress) - 1; < 0 fails):")
            for jt in st["joints"]:
                L.append(f"  joint {jt['joint']}: pin {jt['pin_force_N']:.0f} N, lock {jt['lock_force_N']:.0f} N at "
                         f"{jt['theta_deg']:.0f} deg: " + ", ".join(
                             f"{k} {v:.2f}" for k, v in jt["margin"].items() if v is not None)
                         + ("" if jt["ok"] else "  FAILS"))
        L.append("locking angles [deg]: " + ", ".join(f"{a:.3f}" for a in self.locking_angles_deg))
        L += [f"note: {n}" for n in self.notes]
        return "\n".join(L)


def _plain(o):
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return _plain(o.tolist())
    if isinstance(o, (np.bool_,)):
        return bool(o)
    return o


def _rotate_about(solid, centre, deg):
    a = math.radians(deg)
    ca, sa = math.cos(a), math.sin(a)
    cx, cy = centre
    return solid.transform(np.array([[ca, -sa, 0.0, cx - ca * cx + sa * cy],
                                     [sa, ca, 0.0, cy - sa * cx - ca * cy], [0.0, 0.0, 1.0, 0.0]]))


def _lock_levers(chain, error_mm):
    """Effective lever of each lock [mm] (:func:`_lock_measure`'s first item)."""
    return _lock_measure(chain, error_mm)[0]


def _lock_measure(chain, error_mm):
    """Effective lever of each lock [mm]: ``2 e / phi``, with ``phi`` the unbending that clears an interference
    of ``2 e`` (both faces ``e`` too fat), from the z = 0 sections (the lock runs through the groove slot); and the
    contact it is measured on.

    Every vertex of the element ahead that lies within ``2 e`` of the element behind must open by
    ``(2 e - gap) / r`` (``r`` its distance from the pin); ``phi`` is the largest such opening. With a shim seat
    (``lock_shim_m`` > 0) the designed set-back of the lock band is not a gap: the shim fills it.

    Returns
    -------
    (levers [mm] per joint, contacts: per joint ``[near, far]``, the depth below the pin of the first and the last of
    those vertices [mm], i.e. the lock contact's extent along the end face)
    """
    from shapely.geometry import MultiPoint

    from .printability import _shapely

    geo = chain.geometry
    band_top = -(geo.core_height_m - geo.lock_band_m) * MM + 1e-6
    out, contacts = [], []
    for j, q in enumerate(chain.pins):
        a = _shapely(chain.elements[j].slice(0.0))
        pts = np.vstack([np.asarray(p) for p in chain.elements[j + 1].slice(0.0).to_polygons()])
        d = np.array([a.distance(p) for p in MultiPoint(pts).geoms])
        depth = -(pts - q) @ chain.normals[j + 1]
        d = np.where(-depth < band_top, d - geo.lock_shim_m * MM, d)
        r = np.linalg.norm(pts - q, axis=1)
        near = (d < 2.0 * error_mm) & (r > 1e-6)
        phi = float(np.max((2.0 * error_mm - d[near]) / r[near])) if near.any() else 0.0
        out.append(2.0 * error_mm / phi if phi > 0 else float("inf"))
        contacts.append([float(depth[near].min()), float(depth[near].max())] if near.any() else [math.nan, math.nan])
    return out, contacts


def _gap_search_mm(required_mm):
    """How far :func:`check_kit` searches for a clearance [mm]: twice the required one + 0.1 mm. ``min_gap`` is exact
    below this distance and reads the distance itself above it (still a pass): its cost grows with the search."""
    return 2.0 * required_mm + 0.1


def _shim_option(levers, error_mm, setback_mm):
    """The lock accuracy with a shim seat per joint (see ``ChainGeometry.lock_shim_m``), in mm and deg.

    A shim of sheet stock (``SHIM_STEP_MM`` steps, ``SHIM_TOL_MM`` tolerance) is chosen per joint to fill the
    lock band gap of the printed parts, which lies within ``setback +- 2 e``; what is left per joint is half a
    step plus the tolerance, over the joint's lever.
    """
    res = SHIM_STEP_MM / 2.0 + SHIM_TOL_MM
    per = [math.degrees(res / r) for r in levers]
    return dict(setback_mm=setback_mm, range_mm=[setback_mm - 2.0 * error_mm, setback_mm + 2.0 * error_mm],
                step_mm=SHIM_STEP_MM, tol_mm=SHIM_TOL_MM, per_joint_deg=per, worst_deg=float(sum(per)),
                rss_deg=float(math.sqrt(sum(p * p for p in per))), ok=bool(sum(per) <= 1.0),
                built=False)


def check_kit(kit: Kit, *, bed_mm=(220.0, 220.0), sweep: bool = True, helper=None, on_meshes=None):
    """Measure every part of a kit on its mesh (print pose, walls, overhang, clearances, lock, plate, sweep).

    Parameters
    ----------
    kit : Kit
    bed_mm : (2,) float, print bed [mm]
    sweep : bool, run the interference sweep
    helper : callable or None, ``helper(kit, names) -> wait``: starts the measuring of the chain elements ``names``
        elsewhere (another process: :func:`~exodesign.fabrication.part_checks.posed_arrays` here,
        :func:`~exodesign.fabrication.part_checks.check_posed_arrays` there) and returns a callable that gives their
        ``{name: dict}``; meanwhile this process measures the other parts, the clearances, the lock and
        the strength. The figures are the same as with None (every part here), in the same order.
    on_meshes : callable or None, ``on_meshes(meshes, layout)`` once every part is posed and the plate laid out,
        before the helper's figures are collected (:func:`export_kit` writes the part files then, while the helper
        still measures)

    Returns
    -------
    (KitReport without files, dict name -> trimesh.Trimesh in its print pose, PlateLayout)
    """
    t0 = time.perf_counter()
    pp = kit.print_profile
    chain = kit.chain
    geo = chain.geometry
    bed = _check_bed(bed_mm)
    meshes, parts = {}, {}
    handed, wait = [], None
    if helper is not None:
        # the helper takes the chain elements: this process measures the pins, the mounts, the clearances, the lock
        # and the strength meanwhile, and the caller writes the part files (on_meshes), about as long
        # (bench/bench_fit.py --kit-only)
        handed = [n for n in kit.parts if n.startswith("element_")]
        wait = helper(kit, handed)
    first_pin = None
    for name, (solid, _) in kit.parts.items():
        posed, _ = pose_part(kit, name)
        tm = to_trimesh(posed)
        meshes[name] = tm
        if name in handed:
            parts[name] = None  # its place in the report's order; filled from the helper below
            continue
        if name.startswith("pin_") and first_pin is not None:
            parts[name] = dict(first_pin)  # every pin is the same solid, moved
            continue
        parts[name] = check_part(kit, name, posed)
        if name.startswith("pin_"):
            first_pin = parts[name]
    # clearances between surfaces that move against each other
    req = pp.clearance_m * MM
    # min_gap's cost grows with its search distance: search a little past the required clearance. A gap below the
    # search is measured exactly; a larger one reads the search distance, which is still above the requirement
    search = _gap_search_mm(req)
    cl = []
    pins = {(j, side): kit.parts[f"pin_{k}"][0] for k, (j, side, _) in enumerate(pin_solids(chain), start=1)}
    for j in range(1, geo.n_elements):
        behind, ahead = chain.elements[j - 1], chain.elements[j]
        running = chain.elements[chain.running_element(j)]  # the inner link: it turns on the pins
        g_pin = 2.0 * min(gap(pins[(j, s)], running, search) for s in (+1, -1))
        cl.append(dict(what=f"joint {j}: pin in the running hole (diametral)", measured_mm=g_pin, required_mm=req,
                       exact=bool(g_pin < 2.0 * search)))
        g_kn = min(gap(behind, _rotate_about(ahead, chain.pins[j - 1], d), search) for d in _UNBEND_DEG)
        cl.append(dict(what=f"joint {j}: knuckles, boss and core (unbent {', '.join(f'{d:g}' for d in _UNBEND_DEG)} "
                            f"deg)", measured_mm=g_kn, required_mm=req, exact=bool(g_kn < search)))
    for j in range(1, geo.n_elements):
        cl.append(dict(what=f"joint {j}: pin in the press-fit hole (diametral interference)",
                       measured_mm=_press_interference_mm(chain, kit.parts, j), required_mm=pp.press_fit_m * MM,
                       exact=True))
    for what, a, b in (("element 1 in the calf mount", chain.elements[0], kit.parts["calf_mount"][0]),
                       (f"element {geo.n_elements} in the end cap", chain.elements[-1], kit.parts["end_cap"][0])):
        g = gap(a, b, search)
        cl.append(dict(what=what, measured_mm=g, required_mm=req, exact=bool(g < search)))
    for c in cl:
        c["ok"] = bool(c["measured_mm"] >= c["required_mm"] - 1e-3)  # 1 um for the faceting of round holes
    # lock accuracy: an error e on both faces of a lock needs an opening of 2 e / r at the contact nearest the pin
    e = pp.print_error_m * MM
    levers, contacts = _lock_measure(chain, e)
    per = [math.degrees(2.0 * e / r) for r in levers]
    lock = dict(lever_mm=levers, print_error_mm=e, per_joint_deg=per, worst_deg=float(sum(per)),
                rss_deg=float(math.sqrt(sum((math.degrees(e / r)) ** 2 * 2 for r in levers))), target_deg=1.0)
    # one lock band, two levers: a face error turns the joint about the contact nearest the pin (lever_mm, measured),
    # the tendon's moment is reacted by the pressure over the whole band, whose resultant acts at the band's
    # centroid (the strength check's lever, core - band / 2); both lie on the measured contact
    core, band = geo.core_height_m * MM, geo.lock_band_m * MM
    lock["band_mm"] = [core - band, core]
    lock["contact_mm"] = contacts
    lock["strength_lever_mm"] = core - 0.5 * band
    # the running hole's play lets the pin shift towards or away from the neighbour: the joint turns about its lock
    # contact by play / lever. It is not the print error and stays out of its figure and of ``ok``: under the
    # tendon the pin force points from each joint towards its neighbour at every loaded angle (strength.joint_loads),
    # so the play is taken up on the same side every time, a systematic offset that shims chosen with the joints
    # loaded (README) remove. Unloaded, every pin free in its hole, it adds up to the sum below.
    play = 0.5 * geo.pin_clearance_m * MM
    play_per = [math.degrees(play / r) for r in levers]
    lock["pin_play"] = dict(radial_mm=play, per_joint_deg=play_per, unloaded_worst_deg=float(sum(play_per)),
                            loaded_deg=0.0, note="systematic under load: every pin bears towards its neighbour, the "
                            "same side each time; choose the shims with the joints loaded")
    s_mm = geo.lock_shim_m * MM
    if s_mm > 0.0:  # the seats are built: the shims carry the accuracy
        lock["shim"] = dict(_shim_option(levers, e, s_mm), built=True)
        if s_mm < 2.0 * e + SHIM_STEP_MM:
            lock["shim"]["ok"] = False
            lock["shim"]["note"] = (f"lock_shim_m = {s_mm:.3f} mm is thinner than 2 x print error + the thinnest "
                                    f"shim = {2 * e + SHIM_STEP_MM:.3f} mm")
        lock["profile_error_deg"] = lock["shim"]["worst_deg"]
        lock["ok"] = bool(lock["shim"]["ok"] and lock["profile_error_deg"] <= lock["target_deg"])
    else:  # the option, as the report's recommendation
        lock["shim"] = _shim_option(levers, e, 2.0 * e + SHIM_STEP_MM)
        lock["profile_error_deg"] = lock["worst_deg"]
        lock["ok"] = bool(lock["profile_error_deg"] <= lock["target_deg"])
    lock["combined_unloaded_deg"] = lock["profile_error_deg"] + lock["pin_play"]["unloaded_worst_deg"]
    layout = layout_plate({n: tuple(m.bounds[1][:2] - m.bounds[0][:2]) for n, m in meshes.items()
                           if n != ASSEMBLY_NAME}, bed)
    plate = dict(bed_mm=list(bed), fits=layout.fits, placed=list(layout.placed), unplaced=list(layout.unplaced))
    curve = _curve(kit.design.profile)  # sampled once for the sweep and the strength check
    if sweep:
        sw = interference_sweep(motion_parts(kit), chain, kit.design.profile, kit.design.attachment, curve=curve)
        swd = dict(theta_deg=sw.theta_deg.tolist(), ok=sw.ok, interferences=[list(i) for i in sw.interferences],
                   locked=sw.locked.tolist(), pairs_checked=sw.pairs_checked)
    else:
        swd = dict(theta_deg=[], ok=None, interferences=[], locked=[], pairs_checked=0, skipped=True)
    fits = [dict(name=f.name, skin_gap_mm=f.skin_gap_mm, needed_mm=f.needed_mm, available_mm=f.available_mm,
                 ok=f.ok, note=f.note) for f in kit.fits]
    strength = joint_strength(chain, kit.design, pp, curve=curve)
    notes = list(kit.notes) + ([strength["note"]] if strength["note"] else [])
    if geo.press_fit_m < 2.0 * pp.print_error_m:  # a hole's diameter is off by up to 2 e: the fit may be loose or burst
        notes.append(f"pin retention: the press fit's {geo.press_fit_m * MM:.2f} mm diametral interference is smaller "
                     f"than the print error on a hole's diameter (+-{2 * pp.print_error_m * MM:.2f} mm): drill or ream "
                     f"the outer knuckles' holes to {(geo.pin_diameter_m - geo.press_fit_m) * MM:.2f} mm, or glue the "
                     f"pins there")
    if on_meshes is not None:
        on_meshes(meshes, layout)
    if wait is not None:
        got = wait()
        if sorted(got) != sorted(handed):
            raise RuntimeError(f"the part checks' helper returned {sorted(got)}, not {sorted(handed)}")
        parts.update(got)
    rep = KitReport({}, parts, cl, lock, plate, swd, fits,
                    [float(v) for v in np.degrees(chain.locking_angles_rad)], pp.to_dict(), notes,
                    time.perf_counter() - t0, strength)
    return rep, meshes, layout


def _press_interference_mm(chain, parts, j):
    """Diametral interference of joint ``j``'s pins in their press-fit holes, on the z-sections [mm]: twice the
    smallest distance from the pin axis to the pin's section outline, less the largest to the hole's outline (the
    outer link's outer knuckles, at mid-knuckle height); the worse of the two pins."""
    from shapely.geometry import Point

    from .printability import _shapely

    geo = chain.geometry
    p = chain.pins[j - 1]
    k2, W2 = 0.5 * geo.knuckle_width_m * MM, 0.5 * geo.block_width_m * MM
    z = 0.5 * (k2 + geo.joint_clearance_m * MM + W2)
    ax = Point(float(p[0]), float(p[1]))
    pins = [parts[nm][0] for nm, (_, role) in parts.items() if role == ("pin", j)]
    out = math.inf
    for side in (+1, -1):
        el = _shapely(chain.elements[chain.press_element(j)].slice(side * z))
        hole = [h for g in getattr(el, "geoms", [el]) for h in g.interiors if h.distance(ax) < geo.pin_diameter_m * MM]
        pin = max((_shapely(s.slice(side * z)) for s in pins), key=lambda g: g.intersection(ax.buffer(0.1)).area)
        r_hole = max(ax.distance(Point(c)) for h in hole for c in h.coords) if hole else math.inf
        r_pin = ax.distance(pin.exterior)
        out = min(out, 2.0 * (r_pin - r_hole))
    return out


def _check_bed(bed_mm):
    from ..checks import check_range

    try:
        bx, by = bed_mm
    except (TypeError, ValueError):
        raise InputError(f"bed_mm = {bed_mm!r} must be two numbers (x, y) [mm]") from None
    return (check_range("bed_mm[0]", bx, 50.0, 2000.0, "mm"), check_range("bed_mm[1]", by, 50.0, 2000.0, "mm"))


def export_kit(design, out_dir, *, geometry: ChainGeometry | None = None, print_profile: PrintProfile | None = None,
               mounts: MountGeometry | None = None, fmt: str = "stl", bed_mm=(220.0, 220.0), figures=None,
               sweep: bool = True, helper=None) -> KitReport:
    """Build, check and write a design's kit into ``out_dir`` (created; nothing in it is overwritten).

    Parameters
    ----------
    design : exodesign.design.Design
    out_dir : path, the directory (it may be a staging directory)
    geometry, print_profile, mounts : see :func:`build_kit`
    fmt : ``"stl"`` (binary, mm) or ``"3mf"`` (unit millimetre) for the part files; the plate is always 3MF
    bed_mm : (2,) float, print bed [mm] (220 x 220)
    figures : dict or None, ``{"preview" | "exploded" | "section": callable(kit, report, meshes) -> PNG bytes}``
        (e.g. :data:`exodesign.plots.KIT_FIGURES`); passed in because drawing is the plotting layer's
    sweep : bool, run the interference sweep (0-145 deg, 5 deg steps)
    helper : callable or None, measures the elements elsewhere meanwhile (:func:`check_kit`); the same figures

    Returns
    -------
    KitReport

    Raises
    ------
    InputError
        Bad input, or an output file that exists (named; nothing is written then).

    If anything fails once the files are being written (the helper's figures, a figure, the report), the files this
    call wrote are removed again (and ``out_dir`` if it made it and it is empty): all the kit's files or none.
    """
    from ..design import atomic_write

    if fmt not in ("stl", "3mf"):
        raise InputError(f"fmt = {fmt!r} must be 'stl' or '3mf'")
    figures = dict(figures or {})
    bad = [k for k in figures if k not in _FIGURES]
    if bad:
        raise InputError(f"figures has unknown keys {bad}; valid: {list(_FIGURES)}")
    n = geometry.n_elements if isinstance(geometry, ChainGeometry) else getattr(design, "n_elements", None)
    out = Path(out_dir)
    if isinstance(n, int) and not isinstance(n, bool):  # before any work (a bad count is refused by build_kit)
        for nm in kit_file_names(n, fmt, [f for f in _FIGURES if f in figures]):
            if (out / nm).exists():
                raise InputError(f"{out / nm} exists; the kit never overwrites a file (CLI: --force)")
    kit = build_kit(design, geometry=geometry, print_profile=print_profile, mounts=mounts)
    files, written = {}, []  # written: the files this call has made, removed again if it fails
    made_dir = not out.exists()

    def write(name, data):
        path = atomic_write(out / name, data)
        written.append(path)
        files[name] = path

    def write_parts(meshes, layout):  # the part files, the plate and the BOM need no figure: written meanwhile
        asm = to_trimesh(kit.chain.assembly)
        out.mkdir(parents=True, exist_ok=True)
        for name, tm in list(meshes.items()) + [(ASSEMBLY_NAME, asm)]:
            write(f"{name}.{fmt}", tm.export(file_type=fmt))
        write("plate.3mf", plate_3mf(meshes, layout))
        write("bom.csv", bom_csv(kit_bom(kit)))

    try:  # all or none: the part files are written before the helper's figures come (or fail), and the figures
        rep, meshes, layout = check_kit(kit, bed_mm=bed_mm, sweep=sweep, helper=helper, on_meshes=write_parts)
        t0 = time.perf_counter()  # the report's seconds: the checks (the part files among them), then the rest
        for f in _FIGURES:
            if f in figures:
                write(f"{f}.png", figures[f](kit, rep, meshes))
        files["report.json"] = out / "report.json"  # listed in the report it is written into
        files["report.txt"] = out / "report.txt"
        rep = KitReport(files, rep.parts, rep.clearances, rep.lock, rep.plate, rep.sweep, rep.fits,
                        rep.locking_angles_deg, rep.print_profile, rep.notes, rep.seconds + time.perf_counter() - t0,
                        rep.strength)
        write("report.json", json.dumps(rep.to_dict(), indent=1))
        write("report.txt", rep.summary() + "\n")
    except BaseException:
        for path in written:  # only what this call wrote (the folder held none of these names: checked above)
            path.unlink(missing_ok=True)
        if made_dir:
            try:
                out.rmdir()  # only if empty: nothing else was put there meanwhile
            except OSError:
                pass
        raise
    return rep


def kit_bom(kit: Kit) -> list:
    """The bill of materials of a kit (sizes derived from its design, geometry and subject)."""
    geo = kit.chain.geometry
    g = kit.mounts
    d = kit.design
    th = np.radians(SWEEP_DEG)
    longest = float(np.max(path_length(d.profile, d.attachment, th)))
    run = (g.connector_length_m + 0.1) * MM
    el = d.elastic or {}
    belt = dict(name=str(el.get("name", "Type-1 rubber belt")), width_mm=g.belt_width_m * MM,
                thickness_mm=g.belt_thickness_m * MM, l0_mm=g.belt_length_m * MM, max_elongation=g.belt_max_elongation)
    m = kit.tissue.measures_m
    e = kit.print_profile.print_error_m * MM
    zc = 0.5 * geo.block_width_m * MM + kit.print_profile.clearance_m * MM + g.cheek_thickness_m * MM
    return bill_of_materials(
        n_elements=geo.n_elements, pin_diameter_mm=geo.pin_diameter_m * MM, pin_length_mm=pin_length_mm(geo),
        clamp_width_mm=2 * zc, tendon_diameter_mm=geo.tendon_diameter_m * MM, tendon_length_mm=longest * MM + run,
        housing_diameter_mm=g.housing_diameter_m * MM, ferrule_diameter_mm=g.ferrule_diameter_m * MM,
        ferrule_length_mm=g.ferrule_length_m * MM, belt=belt, strap_width_mm=g.strap_width_m * MM,
        calf_circumference_mm=m["calf_circumference"] * MM, thigh_circumference_mm=m["thigh_circumference"] * MM,
        pad_mm=g.pad_m * MM, element_width_mm=geo.block_width_m * MM, **({} if geo.lock_shim_m <= 0 else dict(
            shim_range_mm=[max(geo.lock_shim_m * MM - 2 * e, 0.0), geo.lock_shim_m * MM + 2 * e],
            lock_band_mm=geo.lock_band_m * MM, block_width_mm=geo.block_width_m * MM)))


def chord_frame_meshes(kit: Kit) -> dict:
    """Elements in their chord frames and the locked assembly (for :func:`exodesign.plots.chain_preview`)."""
    out = {f"element_{i + 1}": to_trimesh(to_frame(el, kit.chain.frames[i]))
           for i, el in enumerate(kit.chain.elements)}
    out[ASSEMBLY_NAME] = to_trimesh(kit.chain.assembly)
    return out
