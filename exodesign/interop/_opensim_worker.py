"""The OpenSim side of :mod:`exodesign.interop.opensim`, run as a script in a child process.

Run as ``python -I _opensim_worker.py TASK.json`` with a clean environment: it imports ``opensim``
and nothing of exodesign (the opensim 4.6 wheel bundles libcasadi 3.7, which cannot share a
process with casadi 3.8, and ``import opensim`` puts its folder on ``LD_LIBRARY_PATH``). ``-I``
keeps this folder off ``sys.path``, so ``import opensim`` finds the package, not our
``opensim.py``. The task is a JSON object; the result is written as JSON to ``task["result"]``.
OpenSim's own log goes to no file (and the working directory is a temporary one).

Tasks (``task["task"]``):

``export``   add the tendon (PathActuator on a FunctionBasedPath) to a model (a given .osim or a
             minimal planar leg built from ``task["leg"]``), write it, reload it and report the
             moment arms ``computeMomentArm`` gives at ``task["check_theta_rad"]``;
``inspect``  load a model: initSystem, moment arms and path lengths at angles, and optionally a
             forward simulation with a constant excitation.
"""

import json
import math
import sys
import time
import traceback

import opensim as osim

__all__ = ["main", "task_export", "task_inspect"]


class TaskError(Exception):
    """A problem with the user's input (a name not in the model, ...): reported, not a crash."""


def _quiet():
    osim.Logger.removeFileSink()  # no opensim.log
    osim.Logger.setLevelString("warn")


def _spline(xs, ys, name):
    f = osim.SimmSpline()
    f.setName(name)
    for x, y in zip(xs, ys):
        f.addPoint(float(x), float(y))
    return f


def _body(spec):
    m = spec["mass_kg"]
    c = spec["com_m"]
    i = spec["inertia_kgm2"]  # about the CoM: xx, yy, zz
    return osim.Body(spec["name"], m, osim.Vec3(*c), osim.Inertia(*i))


def _minimal_leg(leg):
    """Thigh fixed to the ground (hanging, hip at ``hip_height_m``), shank on a knee pin joint,
    foot welded to the shank (ankle locked, foot flat at extension). OpenSim axes: x anterior, y up,
    z to the right. The pin axis is -z so that the coordinate is positive in flexion (the distal
    shank swings posteriorly), as in Rajagopal 2016."""
    m = osim.Model()
    m.setName(leg["model_name"])
    m.setGravity(osim.Vec3(0.0, -leg["gravity_m_s2"], 0.0))
    thigh, shank, foot = (_body(leg[k]) for k in ("thigh", "shank", "foot"))
    for b in (thigh, shank, foot):
        m.addBody(b)
    hip = osim.WeldJoint("hip_fixed", m.getGround(), osim.Vec3(0.0, leg["hip_height_m"], 0.0), osim.Vec3(0, 0, 0),
                         thigh, osim.Vec3(0, 0, 0), osim.Vec3(0, 0, 0))
    flip = osim.Vec3(0.0, math.pi, 0.0)  # joint frames turned about y: their z is the body's -z
    knee = osim.PinJoint(leg["knee_joint"], thigh, osim.Vec3(0.0, -leg["thigh"]["length_m"], 0.0), flip,
                         shank, osim.Vec3(0, 0, 0), flip)
    ankle = osim.WeldJoint("ankle_locked", shank, osim.Vec3(0.0, -leg["shank"]["length_m"], 0.0), osim.Vec3(0, 0, 0),
                           foot, osim.Vec3(0, 0, 0), osim.Vec3(0, 0, 0))
    for j in (hip, knee, ankle):
        m.addJoint(j)
    q = knee.updCoordinate()
    q.setName(leg["coordinate"])
    lo, hi = leg["range_rad"]
    q.setRangeMin(lo)
    q.setRangeMax(hi)
    q.setDefaultValue(leg["default_rad"])
    # soft stops at the ends of the range [deg, N m/deg] so a simulation stays in the knee's range
    lim = osim.CoordinateLimitForce(leg["coordinate"], math.degrees(hi), 5.0, math.degrees(lo), 5.0, 0.5, 2.0)
    lim.setName("knee_range_stops")
    m.addForce(lim)
    return m


def _find(model, kind, name, option):
    s = model.getBodySet() if kind == "body" else model.getCoordinateSet()
    names = [s.get(i).getName() for i in range(s.getSize())]
    if name not in names:
        raise TaskError(f"{option} = {name!r} is not a {kind} of the model; it has: {', '.join(names)}")
    return s.get(name)


def _flexion_sign(model, coord, thigh, shank):
    """+1 if the coordinate grows in flexion, -1 if it falls, from the kinematics of the model.

    Knee flexion swings the distal shank posteriorly (-x in the thigh frame, x anterior). The
    shank's mass centre is followed in the thigh frame while the coordinate moves by a small step
    inside its range.
    """
    s = model.initSystem()
    lo, hi = coord.getRangeMin(), coord.getRangeMax()
    q0 = min(max(0.5 * (lo + hi), lo), hi)
    h = min(0.05, 0.25 * (hi - lo))
    pt = shank.getMassCenter()
    if math.sqrt(pt.get(0) ** 2 + pt.get(1) ** 2 + pt.get(2) ** 2) < 1e-6:
        pt = osim.Vec3(0.0, -0.3, 0.0)
    xs = []
    for q in (q0 - h, q0 + h):
        coord.setValue(s, q, True)
        model.realizePosition(s)
        xs.append(shank.findStationLocationInAnotherFrame(s, pt, thigh).get(0))
    dx = xs[1] - xs[0]
    if abs(dx) < 1e-6:
        raise TaskError(f"moving {coord.getName()} does not swing {shank.getName()} relative to {thigh.getName()}: "
                        "check --coordinate, --thigh and --shank")
    return (1 if dx < 0 else -1), {"q0_rad": q0, "step_rad": 2 * h, "dx_m": dx, "range_rad": [lo, hi]}


def _coordinate_path(coord):
    return coord.getAbsolutePathString()


def _check_values(model, state, act, coord, qs, *, slope_step_rad=1e-5):
    """computeMomentArm, getLength and the length's slope -dL/dq (central difference, step
    ``slope_step_rad``: 1e-10 m/rad of truncation) at each ``qs`` [rad]; lists [m, m, m]."""
    out_ma, out_len, out_slope = [], [], []

    def length(q):
        coord.setValue(state, float(q), True)
        model.realizePosition(state)
        return act.getLength(state)

    for q in qs:
        lp, lm = length(q + slope_step_rad), length(q - slope_step_rad)
        out_slope.append(-(lp - lm) / (2.0 * slope_step_rad))
        out_len.append(length(q))
        out_ma.append(act.computeMomentArm(state, coord))
    return out_ma, out_len, out_slope


def _load(path):
    """``osim.Model(path)``; a file OpenSim cannot read is the user's input (TaskError), not a crash."""
    try:
        return osim.Model(path)
    except Exception as exc:  # SimTK/OpenSim exceptions arrive as RuntimeError with a multi-line message
        lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
        raise TaskError(f"--model {path} is not a readable OpenSim model: {lines[-1] if lines else type(exc).__name__}") \
            from None


def task_export(t):
    if t.get("model"):
        model = _load(t["model"])
        kind = "given"
    else:
        model = _minimal_leg(t["leg"])
        kind = "minimal planar leg"
    model.finalizeConnections()
    model.initSystem()
    coord = _find(model, "coordinate", t["coordinate"], "--coordinate")
    thigh = _find(model, "body", t["thigh"], "--thigh")
    shank = _find(model, "body", t["shank"], "--shank")
    sign, detail = _flexion_sign(model, coord, thigh, shank)
    if t.get("flexion_sign") not in (None, sign):
        raise TaskError(f"--flexion {'positive' if t['flexion_sign'] > 0 else 'negative'} contradicts the model: "
                        f"{coord.getName()} {'grows' if sign > 0 else 'falls'} as the knee flexes")
    names = [model.getForceSet().get(i).getName() for i in range(model.getForceSet().getSize())]
    if t["actuator"] in names:
        raise TaskError(f"the model already has a force named {t['actuator']!r}")
    # knots in the coordinate: q = sign * theta, ascending; moment arm of OpenSim = -dL/dq = -sign * l_a
    # (the length has knots of its own, coarser: see exodesign.interop.opensim.LENGTH_KNOT_STEP_DEG)
    len_knots = sorted(zip((sign * v for v in t["length_theta_rad"]), t["length_m"]))
    ma_knots = sorted(zip((sign * v for v in t["theta_rad"]), (-sign * v for v in t["moment_arm_m"])))
    path = osim.FunctionBasedPath()
    path.setName("path")
    path.appendCoordinatePath(_coordinate_path(coord))
    path.setLengthFunction(_spline([k[0] for k in len_knots], [k[1] for k in len_knots], "length_m"))
    path.appendMomentArmFunction(_spline([k[0] for k in ma_knots], [k[1] for k in ma_knots], "moment_arm_m"))
    act = osim.PathActuator()
    act.setName(t["actuator"])
    act.set_path(path)
    act.setOptimalForce(t["optimal_force_N"])
    act.setMinControl(0.0)  # a tendon pulls only
    act.setMaxControl(1.0)
    model.addForce(act)
    model.finalizeConnections()
    model.initSystem()
    model.printToXML(t["out"])
    # read the file back, as a user would
    m2 = osim.Model(t["out"])
    s2 = m2.initSystem()
    a2 = osim.PathActuator.safeDownCast(m2.getForceSet().get(t["actuator"]))
    c2 = m2.getCoordinateSet().get(t["coordinate"])
    qs = [sign * v for v in t["check_theta_rad"]]
    ma, ln, slope = _check_values(m2, s2, a2, c2, qs)
    return {"flexion_sign": sign, "detection": detail, "model_kind": kind, "moment_arm_m": ma, "length_m": ln,
            "length_slope_m": slope,
            "optimal_force_N": a2.getOptimalForce(), "coordinate_path": _coordinate_path(c2),
            "opensim_version": osim.GetVersion()}


def task_inspect(t):
    model = _load(t["model"])
    state = model.initSystem()
    act = osim.PathActuator.safeDownCast(model.getForceSet().get(t["actuator"]))
    coord = model.getCoordinateSet().get(t["coordinate"])
    out = {"init_system": True, "optimal_force_N": act.getOptimalForce(),
           "range_rad": [coord.getRangeMin(), coord.getRangeMax()]}
    out["moment_arm_m"], out["length_m"], out["length_slope_m"] = _check_values(model, state, act, coord, t.get("q_rad", []))
    sim = t.get("simulate")
    if sim:
        ctrl = osim.PrescribedController()
        ctrl.setName("constant_excitation")
        ctrl.addActuator(act)
        ctrl.prescribeControlForActuator(t["actuator"], osim.Constant(float(sim["excitation"])))
        model.addController(ctrl)
        state = model.initSystem()
        coord = model.getCoordinateSet().get(t["coordinate"])
        coord.setValue(state, float(sim["q0_rad"]), True)
        model.equilibrateMuscles(state)
        q_start = coord.getValue(state)
        model.realizeAcceleration(state)
        udot_start = coord.getAccelerationValue(state)
        t0 = time.perf_counter()
        manager = osim.Manager(model)
        state.setTime(0.0)
        manager.initialize(state)
        state = manager.integrate(float(sim["duration_s"]))
        model.realizeDynamics(state)
        out["simulation"] = {"final_time_s": state.getTime(), "q_start_rad": q_start, "udot_start_rad_s2": udot_start,
                             "q_end_rad": coord.getValue(state),
                             "u_end_rad_s": coord.getSpeedValue(state), "tension_end_N": act.getActuation(state),
                             "wall_s": time.perf_counter() - t0}
    return out


def main(argv):
    _quiet()
    with open(argv[1]) as f:
        t = json.load(f)
    try:
        res = {"ok": True, **{"export": task_export, "inspect": task_inspect}[t["task"]](t)}
    except TaskError as exc:
        res = {"ok": False, "input_error": str(exc)}
    except Exception as exc:  # reported to the parent, which raises it as an internal error
        res = {"ok": False, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    with open(t["result"], "w") as f:
        json.dump(res, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
