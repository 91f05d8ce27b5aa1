"""OpenSim export: the design's tendon as an actuator with exactly its moment arm.

:func:`export_opensim` adds to an OpenSim model (the user's ``.osim``, or a minimal planar leg built
from de Leva for the design's subject) a ``PathActuator`` named ``exo_tendon`` on a
``FunctionBasedPath`` of the knee coordinate:

* ``length_function``: the exact path length D..A (:func:`exodesign.routing.path_length`) as a
  natural cubic spline (``SimmSpline``) through exact values near every 0.5 deg [m];
* ``moment_arm_functions``: the exact moment arm (:func:`exodesign.routing.moment_arm`) as a spline
  through knots every 0.5 deg [m].

  OpenSim writes spline knots with 6 significant digits (a length near 0.5 m to 1 um, an angle
  near 2 rad to 1e-5 rad). A moment arm taken as the derivative of a length spline through
  rounded knots misses by up to 0.22 mm; so each length knot is moved (by <= 0.23 deg) to an angle
  whose exact length is a 6-digit number (:func:`_length_knots`): nothing is rounded, and -dL/dq
  of the stored length agrees with the stored moment arm within 0.01 mm (at the 34 deg kink of
  the moment arm, where the tendon reaches B; 0.001 mm elsewhere). The moment-arm spline itself
  is what ``computeMomentArm`` returns: within 0.01 mm of the design;
* ``optimal_force``: the actuator limit (400 N, :data:`exodesign.paper.ACTUATOR_FORCE_N`), with the
  control in [0, 1] (a tendon only pulls).

What the actuator is. The tendon acts on the knee coordinate only, as a generalised force
(tension x moment arm) on ``q``: its path is a function of ``q``, not a line between points on the
thigh and the shank, so the cuffs' reaction forces (the tendon pulling D towards the chain, the
straps pressing on the tissue) do not appear in the model and never reach a joint-reaction or a
contact analysis; joint reactions computed with it miss the device's compressive load.

Signs. Our knee flexion ``theta`` is positive in flexion and ``l_a = dL/dtheta > 0`` extends the knee.
OpenSim's moment arm is ``-dL/dq``. The coordinate ``q`` of the model may grow in flexion (Rajagopal
2016, and our minimal leg) or fall (gait2392's ``knee_angle_r``): the export detects which from
the model's kinematics (flexion swings the shank's mass centre posteriorly in the thigh frame),
so ``q = s theta`` with ``s = +-1`` and OpenSim's moment arm is ``-s l_a``: a pulling tendon gives
an extension torque in both conventions.

OpenSim runs in a child process with a clean environment (:func:`clean_env`): the opensim 4.6
wheel bundles libcasadi 3.7, which cannot share a process with casadi 3.8 in either order, and
``import opensim`` puts its folder on ``LD_LIBRARY_PATH``, which would break casadi in later
children. The child writes no ``opensim.log`` and works in a temporary directory. opensim is an
optional extra: ``pip install -e '.[opensim]'``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checks import InputError

__all__ = [
    "OpenSimExport",
    "export_opensim",
    "inspect_opensim",
    "opensim_available",
    "clean_env",
    "path_tables",
    "minimal_leg_spec",
    "KNOT_STEP_DEG",
    "MOMENT_ARM_TOL_M",
    "ACTUATOR_NAME",
]

#: Spacing of the spline knots [deg].
KNOT_STEP_DEG = 0.5
#: Largest moment-arm error accepted after a save and a reload [m].
MOMENT_ARM_TOL_M = 0.05e-3
ACTUATOR_NAME = "exo_tendon"
_KNOT_MISS_M = 1e-8  # a length knot this close to the exact length is good enough (0.01 um)
_WORKER = Path(__file__).with_name("_opensim_worker.py")
_TIMEOUT_S = 300.0
_ENV_KEEP = ("PATH", "HOME", "LANG", "LC_ALL", "TMPDIR", "SYSTEMROOT", "USER")


_PROBE = "import importlib.util, sys; sys.exit(0 if importlib.util.find_spec('opensim') else 1)"


def opensim_available() -> bool:
    """True if the OpenSim child can import ``opensim``: probed as the child runs (``python -I`` with
    :func:`clean_env`), since this process's ``sys.path`` may differ (``PYTHONPATH``, the working
    directory); found without importing it (tens of ms)."""
    try:
        proc = subprocess.run([sys.executable, "-I", "-c", _PROBE], env=clean_env(), capture_output=True,
                              timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


def clean_env() -> dict:
    """The environment for an OpenSim child: only ``PATH``, ``HOME``, the locale and ``TMPDIR``.

    Drops ``LD_LIBRARY_PATH`` (``import opensim`` in an earlier child may have polluted it),
    ``PYTHONPATH`` and the rest of the caller's variables.
    """
    return {k: os.environ[k] for k in _ENV_KEEP if k in os.environ}


def _run(task: dict, *, timeout_s: float = _TIMEOUT_S) -> dict:
    """Run one worker task in a child ``python -I`` with :func:`clean_env`; returns its result dict."""
    if not opensim_available():
        raise InputError("the opensim package is not installed: pip install -e '.[opensim]' (or pip install opensim)")
    with tempfile.TemporaryDirectory(prefix="exodesign_osim_") as tmp:
        task = dict(task, result=str(Path(tmp) / "result.json"))
        tpath = Path(tmp) / "task.json"
        tpath.write_text(json.dumps(task))
        proc = subprocess.run([sys.executable, "-I", str(_WORKER), str(tpath)], cwd=tmp, env=clean_env(),
                              capture_output=True, text=True, timeout=timeout_s)
        rpath = Path(task["result"])
        if not rpath.exists():
            raise RuntimeError(f"the OpenSim child process failed (exit {proc.returncode}): "
                               f"{(proc.stderr or proc.stdout).strip()[-2000:]}")
        res = json.loads(rpath.read_text())
    if not res.get("ok"):
        if "input_error" in res:
            raise InputError(res["input_error"])
        raise RuntimeError(f"OpenSim: {res.get('error')}\n{res.get('traceback', '')}")
    return res


def _g6(x) -> np.ndarray:
    """``x`` rounded to 6 significant digits, as OpenSim writes a spline's knots (``%g``)."""
    return np.array([float(f"{v:.6g}") for v in np.ravel(x)])


def _length_knots(profile, attachment, theta_rad, *, window: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Knots (theta [rad], L [m]) of the length spline that OpenSim stores without rounding them.

    OpenSim writes a spline's knots with 6 significant digits: a path length near 0.5 m is stored
    to 1 um, an angle near 2 rad to 1e-5 rad, and the derivative of a spline through knots rounded
    so is noisy (0.22 mm of moment arm with 0.5 deg knots). So each knot is moved, by at most
    ``window`` steps of the angle's last stored digit (<= 4e-3 rad), to the nearest 6-digit angle
    whose exact path length lies within 10 nm of a 6-digit length (or closest to one): both numbers are stored as they are, and
    the knot misses the exact curve by nanometres.

    Parameters
    ----------
    theta_rad : (n,) float, the nominal knot angles [rad]

    Returns
    -------
    theta (n,) [rad], L (n,) [m]: both exactly representable with 6 significant digits
    """
    from ..routing import path_length

    th = np.asarray(theta_rad, dtype=float)
    ulp = 10.0 ** (np.floor(np.log10(np.maximum(np.abs(th), 0.1))) - 5)  # the last stored digit [rad]
    k = np.arange(-window, window + 1)
    cand = _g6(np.round(th / ulp)[:, None] * ulp[:, None] + k[None, :] * ulp[:, None]).reshape(len(th), -1)
    inside = (cand >= th.min()) & (cand <= th.max())  # the end knots move only inwards
    L = path_length(profile, attachment, np.where(inside, cand, th[:, None]).ravel()).reshape(cand.shape)
    miss = np.where(inside, np.abs(L - _g6(L).reshape(L.shape)), np.inf)
    # the candidate nearest the nominal angle among those within 10 nm, else the closest miss
    good = miss <= _KNOT_MISS_M
    j = np.where(good.any(axis=1), np.argmin(np.where(good, np.abs(k)[None, :], np.inf), axis=1),
                 np.argmin(miss, axis=1))
    i = np.arange(len(th))
    return cand[i, j], _g6(L[i, j])


def path_tables(profile, attachment, *, step_deg: float = KNOT_STEP_DEG, lo_deg: float = -10.0,
                hi_deg: float = 160.0) -> dict:
    """Knots of the length and moment-arm splines, near every ``step_deg``.

    The moment-arm knots are the exact moment arm every ``step_deg``. The length knots are exact
    path lengths that OpenSim's 6-digit format stores exactly, at angles within 4e-3 rad (0.23 deg) of
    the same grid (:func:`_length_knots`), so that ``-dL/dq`` of the stored length agrees with the
    stored moment arm. The knots run over ``lo_deg..hi_deg`` (beyond the 0-145 deg working range,
    so that a model whose coordinate range is wider still sees the exact geometry near its ends);
    where the geometry has no tendon line (D inside the chain) the range shrinks to 0-145 deg.

    Returns
    -------
    dict of lists: ``theta_rad`` (n,), ``moment_arm_m`` (n,) [rad, m]; ``length_theta_rad`` (n,),
    ``length_m`` (n,) [rad, m]
    """
    from ..routing import route

    for lo, hi in ((lo_deg, hi_deg), (0.0, 145.0)):
        th = np.radians(np.arange(lo, hi + 0.5 * step_deg, step_deg))
        try:
            r = route(profile, attachment, th, with_length=True)
        except InputError:
            continue
        th_L, L = _length_knots(profile, attachment, th)
        return {"theta_rad": th.tolist(), "moment_arm_m": r.moment_arm.tolist(), "length_theta_rad": th_L.tolist(),
                "length_m": L.tolist()}
    raise InputError("the design has no tendon line over 0-145 deg: D lies inside the chain")  # pragma: no cover


def minimal_leg_spec(subject, *, coordinate: str, thigh: str, shank: str) -> dict:
    """The minimal planar leg: thigh, shank and foot of one side with de Leva masses [kg, m, kg m^2].

    The thigh is fixed (hanging, hip 1 m above the ground), the knee a pin joint with the coordinate
    ``coordinate`` positive in flexion over 0-145 deg, the foot welded to the shank (foot flat at
    extension). Inertias about the CoM from de Leva's radii of gyration, in the body frames (x
    anterior, y up, z to the right, the knee's axis): the thigh's and the shank's longitudinal axis
    is y, the foot's (heel to toe, foot flat) is x; de Leva's transverse axis is z for all three.
    """
    from ..human import GRAVITY

    def seg(name, model_name, com_xy, long_axis="y"):
        s = subject.segment(name)
        rs, rt, rl = s.r_gyr_m
        m = s.mass_kg
        ixx, iyy = (m * rl * rl, m * rs * rs) if long_axis == "x" else (m * rs * rs, m * rl * rl)
        return {"name": model_name, "mass_kg": m, "length_m": s.length_m, "com_m": [com_xy[0], com_xy[1], 0.0],
                "inertia_kgm2": [ixx, iyy, m * rt * rt]}

    th, sh = subject.segment("thigh"), subject.segment("shank")
    h_a = subject.ankle_height_m
    foot_com = (subject.foot_com_x_m, -0.5 * h_a)  # from the ankle joint centre, foot flat
    return {
        "model_name": f"exodesign_leg_{subject.sex}_{subject.height_m:g}m_{subject.mass_kg:g}kg",
        "gravity_m_s2": GRAVITY,
        "hip_height_m": 1.0,
        "knee_joint": "knee_r" if coordinate.endswith("_r") else "knee",
        "coordinate": coordinate,
        "range_rad": [0.0, math.radians(145.0)],
        "default_rad": math.radians(30.0),
        # de Leva: thigh CoM from the hip joint centre, shank (shank_alt) CoM from the knee joint centre
        "thigh": seg("thigh", thigh, (0.0, -th.com_m)),
        "shank": seg("shank", shank, (0.0, -sh.com_m)),
        "foot": seg("foot", "foot_r" if shank.endswith("_r") else "foot", foot_com, long_axis="x"),
    }


@dataclass(frozen=True)
class OpenSimExport:
    """What :func:`export_opensim` wrote and checked.

    Attributes
    ----------
    path : Path, the ``.osim`` file
    model_kind : str, ``"given"`` or ``"minimal planar leg"``
    coordinate : str, the knee coordinate's name; ``coordinate_path`` its path in the model
    flexion_sign : int, +1 if the coordinate grows in flexion (Rajagopal 2016), -1 if it falls (gait2392)
    convention : str, a sentence saying which convention was detected and how
    theta_deg : (n,) float, the checked angles [deg]: the design's table angles (spline knots) and the
        midpoints between the spline knots, ascending
    moment_arm_m : (n,) float, OpenSim's ``computeMomentArm`` on the reloaded file [m] (sign: OpenSim's)
    expected_m : (n,) float, ``-flexion_sign x`` the design's table at its angles and the exact
        moment arm (:func:`exodesign.routing.moment_arm`) between the knots [m]
    max_error_m : float, ``max |moment_arm_m - expected_m|`` [m]
    length_slope_error_m : float, ``max |-dL/dq - moment_arm_m|`` [m]: how far the derivative of the
        stored length function is from the stored moment-arm function (what a finite-difference moment
        arm or a work integral of F dL sees)
    optimal_force_N : float [N]
    seconds : float, wall time of the export, child process included [s]
    """

    path: Path
    model_kind: str
    coordinate: str
    coordinate_path: str
    flexion_sign: int
    convention: str
    theta_deg: np.ndarray
    moment_arm_m: np.ndarray
    expected_m: np.ndarray
    max_error_m: float
    length_slope_error_m: float
    optimal_force_N: float
    seconds: float
    opensim_version: str = ""
    detection: dict = field(default_factory=dict)

    def summary(self) -> str:
        """A few lines for the CLI."""
        return "\n".join([
            f"model: {self.model_kind}; actuator {ACTUATOR_NAME!r}: PathActuator on a FunctionBasedPath of "
            f"{self.coordinate_path}, optimal force {self.optimal_force_N:.0f} N",
            f"sign convention: {self.convention}",
            f"moment arm after a save and a reload: max error {self.max_error_m * 1e3:.4f} mm at "
            f"{len(self.theta_deg)} angles over {self.theta_deg[0]:.0f}-{self.theta_deg[-1]:.0f} deg, knots and "
            f"between them (limit {MOMENT_ARM_TOL_M * 1e3:.2f} mm)",
            f"-dL/dq of the stored length against the stored moment arm: max {self.length_slope_error_m * 1e3:.4f} mm "
            f"(limit {MOMENT_ARM_TOL_M * 1e3:.2f} mm)",
        ])


def _convention(sign: int, coordinate: str, detection: dict, kind: str) -> str:
    lo, hi = (math.degrees(v) for v in detection.get("range_rad", (math.nan, math.nan)))
    what = ("positive in flexion (as Rajagopal 2016)" if sign > 0 else "negative in flexion (as gait2392)")
    how = ("built so" if kind != "given" else
           f"detected from the kinematics: the shank swings posteriorly as {coordinate} "
           f"{'grows' if sign > 0 else 'falls'}")
    rng = f"range {lo:.0f}..{hi:.0f} deg"
    if kind == "given" and ((sign > 0 and hi <= 0.0) or (sign < 0 and lo >= 0.0)):
        rng += ", which does not look like this convention: check the model"
    return f"{coordinate} is {what}, {how} ({rng})"


def export_opensim(design, out, *, model=None, coordinate: str = "knee_angle_r", thigh: str = "femur_r",
                   shank: str = "tibia_r", flexion_sign: int | None = None, force: bool = False,
                   timeout_s: float = _TIMEOUT_S) -> OpenSimExport:
    """Write ``out`` (.osim): ``model`` (or a minimal planar leg) with the design's tendon as an actuator.

    Parameters
    ----------
    design : exodesign.design.Design
    out : path of the ``.osim`` to write (atomically; not overwritten without ``force``)
    model : path of an OpenSim model or None (a minimal planar leg of the design's subject; the
        paper's 1.89 m, 100 kg man when the design has none)
    coordinate, thigh, shank : names of the knee coordinate and of the bodies it joins
    flexion_sign : +1, -1 or None; asserts the convention (an error if the model disagrees)
    force : bool, overwrite an existing ``out``

    Returns
    -------
    OpenSimExport

    Raises
    ------
    InputError
        opensim not installed; ``out`` exists without ``force``; ``model`` missing; a name not in
        the model.
    RuntimeError
        The reloaded model misses the design's moment arm, or the slope of its length function misses
        its moment-arm function, by more than ``MOMENT_ARM_TOL_M`` (nothing is written).
    """
    from ..design import atomic_write
    from ..human import Subject
    from ..paper import ACTUATOR_FORCE_N
    from ..routing import moment_arm

    t0 = time.perf_counter()
    out = Path(out)
    if out.exists() and not force:
        raise InputError(f"--out {out} exists: use --force to overwrite it")
    if out.suffix.lower() != ".osim":
        raise InputError(f"--out {out} must end in .osim")
    if model is not None and not Path(model).is_file():
        raise InputError(f"--model {model} is not a file")
    if flexion_sign not in (None, 1, -1):
        raise InputError(f"flexion_sign = {flexion_sign!r} must be +1, -1 or None")
    subj = design.subject or {"height_m": 1.89, "mass_kg": 100.0, "sex": "M"}
    tables = path_tables(design.profile, design.attachment)
    # the check: at the table's angles (spline knots) against the table, and midway between the knots
    # (where a spline misses most) against the exact routing
    th_tab = np.radians(np.asarray(design.theta_deg, dtype=float))
    knots = np.asarray(tables["theta_rad"])
    mids = 0.5 * (knots[:-1] + knots[1:])
    mids = mids[(mids > th_tab.min()) & (mids < th_tab.max())]
    check_th = np.r_[th_tab, mids]
    want_la = np.r_[np.asarray(design.moment_arm_m, dtype=float), moment_arm(design.profile, design.attachment, mids)]
    order = np.argsort(check_th, kind="stable")
    check_th, want_la = check_th[order], want_la[order]
    task = {"task": "export", "coordinate": coordinate, "thigh": thigh, "shank": shank, "actuator": ACTUATOR_NAME,
            "optimal_force_N": float(ACTUATOR_FORCE_N), "flexion_sign": flexion_sign,
            "check_theta_rad": check_th.tolist(), **tables}
    if model is not None:
        task["model"] = str(Path(model).resolve())
    else:
        task["leg"] = minimal_leg_spec(Subject(subj["height_m"], subj["mass_kg"], subj["sex"]), coordinate=coordinate,
                                       thigh=thigh, shank=shank)
    with tempfile.TemporaryDirectory(prefix="exodesign_osim_out_") as tmp:
        task["out"] = str(Path(tmp) / out.name)
        res = _run(task, timeout_s=timeout_s)
        sign = int(res["flexion_sign"])
        got = np.asarray(res["moment_arm_m"], dtype=float)
        want = -sign * want_la
        err = float(np.max(np.abs(got - want)))
        slope_err = float(np.max(np.abs(np.asarray(res["length_slope_m"], dtype=float) - got)))
        if not err <= MOMENT_ARM_TOL_M:
            raise RuntimeError(f"the exported model misses the design's moment arm by {err * 1e3:.3f} mm "
                               f"(limit {MOMENT_ARM_TOL_M * 1e3:.2f} mm); nothing written")
        if not slope_err <= MOMENT_ARM_TOL_M:
            raise RuntimeError(f"the exported length function's slope misses its moment arm by {slope_err * 1e3:.3f} "
                               f"mm (limit {MOMENT_ARM_TOL_M * 1e3:.2f} mm); nothing written")
        data = Path(task["out"]).read_bytes()
    atomic_write(out, data, force=force)
    kind = res["model_kind"]
    return OpenSimExport(
        path=out, model_kind=kind, coordinate=coordinate, coordinate_path=res["coordinate_path"], flexion_sign=sign,
        convention=_convention(sign, coordinate, res["detection"], kind), theta_deg=np.degrees(check_th),
        moment_arm_m=got, expected_m=want, max_error_m=err, length_slope_error_m=slope_err, optimal_force_N=float(res["optimal_force_N"]),
        seconds=time.perf_counter() - t0, opensim_version=res.get("opensim_version", ""), detection=res["detection"])


def inspect_opensim(path, *, coordinate: str = "knee_angle_r", actuator: str = ACTUATOR_NAME, q_rad=(),
                    simulate_s: float | None = None, excitation: float = 0.5, q0_rad: float = 0.0,
                    timeout_s: float = _TIMEOUT_S) -> dict:
    """Load an exported model in OpenSim (its own process): initSystem, moment arms, a simulation.

    Parameters
    ----------
    path : the ``.osim``
    coordinate, actuator : names in the model
    q_rad : (k,) float, coordinate values at which to report ``computeMomentArm`` and the path length [rad]
    simulate_s : float or None, run a forward simulation this long [s] with a constant excitation
    excitation : float in [0, 1], the actuator's constant control
    q0_rad : float, the coordinate's value at the start of the simulation [rad]

    Returns
    -------
    dict: ``init_system`` (bool), ``optimal_force_N``, ``range_rad``, ``moment_arm_m``, ``length_m`` and
    ``length_slope_m`` (-dL/dq of the stored length, a central difference) (lists at ``q_rad``; OpenSim's
    sign) [m], and with ``simulate_s`` a ``simulation`` dict
    (``final_time_s``, ``q_start_rad``, ``udot_start_rad_s2`` the coordinate's acceleration at the start,
    ``q_end_rad``, ``u_end_rad_s``, ``tension_end_N``, ``wall_s``)
    """
    task = {"task": "inspect", "model": str(Path(path).resolve()), "coordinate": coordinate, "actuator": actuator,
            "q_rad": [float(q) for q in q_rad]}
    if simulate_s is not None:
        task["simulate"] = {"duration_s": float(simulate_s), "excitation": float(excitation), "q0_rad": float(q0_rad)}
    return _run(task, timeout_s=timeout_s)
