"""OpenSim export: OpenSim itself (a second engine, in its own process) reads the exported model back.

Skipped only when the optional opensim package is absent (``pip install -e '.[opensim]'``; CI
installs it). OpenSim is never imported into this process: it bundles libcasadi 3.7, and the
rest of the suite has casadi 3.8 loaded.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exodesign.checks import InputError
from exodesign.interop import opensim as xo

needs_opensim = pytest.mark.skipif(not xo.opensim_available(), reason="opensim not installed (pip install -e '.[opensim]')")

REF_CSV = "knee_gait2392_translation.csv"
ROOT = Path(__file__).resolve().parent.parent

# A child script that builds two knee models as the published ones do it: a CustomJoint whose
# rotation is the knee coordinate and whose translations are natural cubic splines of it (the knots
# of gait2392, Delp 1990). gait2392: rotation about +z, coordinate range -120..10 deg (negative in
# flexion). Rajagopal 2016: the same joint with the rotation's function -q (range 0..120 deg,
# positive in flexion). Both have a femur fixed to the ground and a tibia with a mass.
#
# Built, not the published files: gait2392_simbody.osim and Rajagopal2016.osim do not ship in the
# opensim 4.6 wheel (it holds no .osim at all), there is no internet here beyond the package
# registries, and the reference library has neither file. What these stand-ins leave untested is
# the rest of a published model (other joints and coordinates named knee_*, muscles, the patella's
# coupled coordinate): a trimmed leg of the real files should replace them as fixtures when they can
# be copied in (with their licence note) under tests/data/.
_BUILD = r'''
import json, math, sys
import opensim as osim
osim.Logger.removeFileSink(); osim.Logger.setLevelString("warn")
spec = json.load(open(sys.argv[1]))

def spline(xs, ys):
    f = osim.SimmSpline()
    for x, y in zip(xs, ys):
        f.addPoint(x, y)
    return f

for name, flex_sign, rng in (("gait2392_like", -1, (-120.0, 10.0)), ("rajagopal_like", 1, (0.0, 120.0))):
    m = osim.Model(); m.setName(name)
    femur = osim.Body("femur_r", 9.3, osim.Vec3(0, -0.17, 0), osim.Inertia(0.13, 0.034, 0.13))
    tibia = osim.Body("tibia_r", 3.7, osim.Vec3(0, -0.187, 0), osim.Inertia(0.05, 0.005, 0.05))
    m.addBody(femur); m.addBody(tibia)
    m.addJoint(osim.WeldJoint("hip_fixed", m.getGround(), osim.Vec3(0, 1.0, 0), osim.Vec3(0, 0, 0),
                              femur, osim.Vec3(0, 0, 0), osim.Vec3(0, 0, 0)))
    st = osim.SpatialTransform()
    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    for i, ax in enumerate(axes):
        st.updTransformAxis(i).setAxis(osim.Vec3(*ax))
        st.updTransformAxis(i).set_function(osim.Constant(0.0))
    coords = osim.ArrayStr(); coords.append("knee_angle_r")
    r3 = st.updTransformAxis(2); r3.setCoordinateNames(coords)
    # gait2392: the rotation is q; Rajagopal: -q (so that q grows in flexion)
    r3.set_function(osim.LinearFunction(-1.0 if flex_sign > 0 else 1.0, 0.0))
    for i, key in ((3, "tx"), (4, "ty")):
        xs, ys = spec[key]
        if flex_sign > 0:  # the same knee, its coordinate mirrored
            xs, ys = [-x for x in reversed(xs)], list(reversed(ys))
        t = st.updTransformAxis(i); t.setCoordinateNames(coords); t.set_function(spline(xs, ys))
    knee = osim.CustomJoint("knee_r", femur, osim.Vec3(0, 0, 0), osim.Vec3(0, 0, 0), tibia, osim.Vec3(0, 0, 0),
                            osim.Vec3(0, 0, 0), st)
    m.addJoint(knee)
    q = knee.updCoordinate(0)
    q.setRangeMin(math.radians(rng[0])); q.setRangeMax(math.radians(rng[1]))
    m.finalizeConnections(); m.initSystem()
    m.printToXML(spec["out"] + "/" + name + ".osim")
'''


def _knots():
    from importlib import resources

    text = resources.files("exodesign").joinpath("data", REF_CSV).read_text()
    rows = [r for r in csv.reader(line for line in text.splitlines() if not line.startswith("#"))][1:]
    out = {}
    for fn, q, v in rows:
        out.setdefault(fn, ([], []))
        out[fn][0].append(float(q))
        out[fn][1].append(float(v))
    return out


@pytest.fixture(scope="module")
def knee_models(tmp_path_factory):
    """gait2392-like and Rajagopal-like knee models, written by OpenSim in a child process."""
    d = tmp_path_factory.mktemp("osim_models")
    spec = d / "spec.json"
    spec.write_text(json.dumps({**_knots(), "out": str(d)}))
    proc = subprocess.run([sys.executable, "-I", "-c", _BUILD, str(spec)], cwd=d, env=xo.clean_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {"gait2392": d / "gait2392_like.osim", "rajagopal": d / "rajagopal_like.osim"}


@pytest.fixture(scope="module")
def minimal_export(reference_design, tmp_path_factory):
    out = tmp_path_factory.mktemp("osim_min") / "exo.osim"
    return xo.export_opensim(reference_design, out)


def _check_moment_arm(reference_design, path, sign):
    """OpenSim's computeMomentArm on the file, at the table's angles and between them, against the
    design (table; exact routing between the 1-deg table points): within 0.05 mm, sign -s l_a."""
    from exodesign.routing import moment_arm

    th_tab = np.asarray(reference_design.theta_deg)
    th_mid = np.arange(0.25, 145.0, 1.0)  # between the table points and the 0.5-deg knots
    res = xo.inspect_opensim(path, q_rad=sign * np.radians(np.r_[th_tab, th_mid]))
    got = np.asarray(res["moment_arm_m"])
    want = np.r_[reference_design.moment_arm_m,
                 moment_arm(reference_design.profile, reference_design.attachment, np.radians(th_mid))]
    assert np.max(np.abs(got - (-sign) * want)) <= 0.05e-3
    # a pulling tendon extends the knee: its generalised force (tension x OpenSim moment arm) opposes flexion
    assert np.all(sign * got < 0)
    # the stored length and the stored moment arm agree: -dL/dq by central differences of OpenSim's
    # getLength every 0.1 deg (truncation h^2/6 x the third derivative: nanometres) against
    # computeMomentArm over 0-145 deg
    q = sign * np.radians(np.arange(0.0, 145.0001, 0.1))
    fine = xo.inspect_opensim(path, q_rad=q)
    slope = -np.gradient(np.asarray(fine["length_m"]), q)[1:-1]
    assert np.max(np.abs(slope - np.asarray(fine["moment_arm_m"])[1:-1])) <= 0.02e-3
    return res


@needs_opensim
def test_minimal_leg_moment_arm_init_and_simulation(reference_design, minimal_export):
    r = minimal_export
    assert r.model_kind == "minimal planar leg" and r.flexion_sign == 1
    assert "positive in flexion" in r.convention
    assert r.max_error_m <= xo.MOMENT_ARM_TOL_M and r.optimal_force_N == 400.0
    assert r.length_slope_error_m <= 0.02e-3 and "-dL/dq of the stored length" in r.summary()
    # the self-check's figure is the true maximum, between the spline knots too: OpenSim read here at
    # the table's angles and midway between the 0.5-deg knots, against the table and the exact routing
    from exodesign.routing import moment_arm

    th_mid = np.arange(0.25, 145.0, 0.5)
    th_all = np.r_[reference_design.theta_deg, th_mid]
    got = np.asarray(xo.inspect_opensim(r.path, q_rad=np.radians(th_all))["moment_arm_m"])
    want = np.r_[reference_design.moment_arm_m,
                 moment_arm(reference_design.profile, reference_design.attachment, np.radians(th_mid))]
    assert r.max_error_m == pytest.approx(float(np.max(np.abs(got + want))), rel=1e-6)
    assert f"at {len(th_all)} angles" in r.summary()
    res = _check_moment_arm(reference_design, r.path, +1)
    assert res["init_system"] is True and res["optimal_force_N"] == 400.0
    # the length function is the exact path length (6 significant digits in the file: ~1 um)
    from exodesign.routing import path_length

    L = path_length(reference_design.profile, reference_design.attachment, np.radians(reference_design.theta_deg))
    res2 = xo.inspect_opensim(r.path, q_rad=np.radians(reference_design.theta_deg))
    assert np.max(np.abs(np.asarray(res2["length_m"]) - L)) < 5e-6
    # a 1 s forward simulation with a constant excitation runs; the tendon holds 0.5 x 400 N
    sim = xo.inspect_opensim(r.path, simulate_s=1.0, excitation=0.5, q0_rad=math.radians(60.0))["simulation"]
    assert sim["final_time_s"] == pytest.approx(1.0)
    assert sim["tension_end_N"] == pytest.approx(200.0)
    assert np.isfinite(sim["q_end_rad"]) and sim["q_end_rad"] < sim["q_start_rad"]  # gravity and the tendon extend


@needs_opensim
def test_the_tendon_drives_the_knee_with_its_moment_arm(reference_design, minimal_export):
    """Virtual work in OpenSim's dynamics: switching the tendon from 0 to 200 N at rest changes the knee's
    angular acceleration by -200 N x l_a / I_knee, with I_knee of shank and foot about the knee axis
    computed here from de Leva (parallel axis theorem)."""
    from exodesign.human import Subject
    from exodesign.routing import moment_arm

    s = Subject(1.89, 100.0, "M")
    sh, ft = s.segment("shank"), s.segment("foot")
    foot_com = np.array([s.foot_com_x_m, -sh.length_m - 0.5 * s.ankle_height_m])
    I_knee = (sh.mass_kg * (sh.r_gyr_m[1] ** 2 + sh.com_m ** 2)  # transverse radius of gyration: the knee's axis
              + ft.mass_kg * (ft.r_gyr_m[1] ** 2 + float(foot_com @ foot_com)))
    q0 = math.radians(60.0)
    acc = [xo.inspect_opensim(minimal_export.path, simulate_s=0.01, excitation=u, q0_rad=q0)["simulation"]["udot_start_rad_s2"]
           for u in (0.0, 0.5)]
    la = moment_arm(reference_design.profile, reference_design.attachment, q0)
    assert acc[1] - acc[0] == pytest.approx(-200.0 * la / I_knee, rel=1e-6)


@needs_opensim
def test_minimal_leg_has_de_leva_masses(reference_design, minimal_export):
    import xml.etree.ElementTree as ET

    from exodesign.human import Subject

    s = Subject(1.89, 100.0, "M")  # the reference design has no subject: the paper's experiment subject
    bodies = {b.get("name"): float(b.find("mass").text) for b in ET.parse(minimal_export.path).iter("Body")}
    # de Leva 1996 (male): thigh 14.16 %, shank 4.33 %, foot 1.37 % of the body mass
    assert bodies["femur_r"] == pytest.approx(0.1416 * s.mass_kg, abs=1e-6)
    assert bodies["tibia_r"] == pytest.approx(0.0433 * s.mass_kg, abs=1e-6)
    assert bodies["foot_r"] == pytest.approx(0.0137 * s.mass_kg, abs=1e-6)
    # radii of gyration (de Leva Table 4, male foot: sagittal 25.7, transverse 24.5, longitudinal 12.4 % of its
    # length): the foot lies flat, its long axis on x (anterior), its transverse axis on z (the knee's)
    inertia = {b.get("name"): [float(v) for v in b.find("inertia").text.split()[:3]]
               for b in ET.parse(minimal_export.path).iter("Body")}
    ixx, iyy, izz = inertia["foot_r"]
    assert ixx / izz == pytest.approx((12.4 / 24.5) ** 2, rel=1e-6)
    assert iyy / izz == pytest.approx((25.7 / 24.5) ** 2, rel=1e-6)
    ixx, iyy, izz = inertia["tibia_r"]  # the shank stands: its long axis is y
    assert iyy < ixx and iyy < izz


@needs_opensim
@pytest.mark.parametrize("kind, sign", [("gait2392", -1), ("rajagopal", +1)])
def test_published_conventions_are_detected(reference_design, knee_models, tmp_path, kind, sign):
    r = xo.export_opensim(reference_design, tmp_path / "exo.osim", model=knee_models[kind])
    assert r.flexion_sign == sign and r.model_kind == "given"
    assert ("negative in flexion" if sign < 0 else "positive in flexion") in r.convention
    assert "does not look like" not in r.convention
    _check_moment_arm(reference_design, r.path, sign)
    with pytest.raises(InputError, match="contradicts the model"):
        xo.export_opensim(reference_design, tmp_path / "exo2.osim", model=knee_models[kind], flexion_sign=-sign)
    assert not (tmp_path / "exo2.osim").exists()


@needs_opensim
def test_opensim_stays_out_of_this_process(reference_design, tmp_path, monkeypatch):
    import casadi

    monkeypatch.chdir(tmp_path)
    before = os.environ.get("LD_LIBRARY_PATH")
    xo.export_opensim(reference_design, tmp_path / "exo.osim")
    assert "opensim" not in sys.modules and os.environ.get("LD_LIBRARY_PATH") == before
    assert not (tmp_path / "opensim.log").exists()
    x = casadi.SX.sym("x")  # casadi 3.8 still works here after the export
    assert float(casadi.Function("f", [x], [x * x])(3.0)) == 9.0


@needs_opensim
def test_bad_input(reference_design, tmp_path, minimal_export):
    out = tmp_path / "exo.osim"
    out.write_text("mine")
    with pytest.raises(InputError, match="exists: use --force"):
        xo.export_opensim(reference_design, out)
    assert out.read_text() == "mine"
    with pytest.raises(InputError, match="must end in .osim"):
        xo.export_opensim(reference_design, tmp_path / "exo.xml")
    with pytest.raises(InputError, match="--model .* is not a file"):
        xo.export_opensim(reference_design, tmp_path / "a.osim", model=tmp_path / "none.osim")
    bad = tmp_path / "bad.osim"
    bad.write_text("this is not XML <")
    with pytest.raises(InputError, match="--model .* not a readable OpenSim model: .+"):
        xo.export_opensim(reference_design, tmp_path / "a.osim", model=bad)
    with pytest.raises(InputError, match="--coordinate = 'knee' is not a coordinate"):
        xo.export_opensim(reference_design, tmp_path / "a.osim", model=minimal_export.path, coordinate="knee")
    with pytest.raises(InputError, match="--shank = 'shin' is not a body"):
        xo.export_opensim(reference_design, tmp_path / "a.osim", model=minimal_export.path, shank="shin")
    with pytest.raises(InputError, match="already has a force named 'exo_tendon'"):
        xo.export_opensim(reference_design, tmp_path / "a.osim", model=minimal_export.path)
    assert not (tmp_path / "a.osim").exists()


@needs_opensim
def test_cli(tmp_path, capsys):
    from exodesign.cli import main

    design = str(ROOT / "designs" / "exo-muscle-paper.json")
    out = tmp_path / "exo.osim"
    assert main(["opensim", design, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "positive in flexion" in text and "max error" in text and out.exists()
    assert main(["opensim", design, "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    bad = tmp_path / "bad.osim"
    bad.write_text("<OpenSimDocument><Model")  # a cut-off file: the user's input, exit 2 (not 3)
    assert main(["opensim", design, "--out", str(tmp_path / "b.osim"), "--model", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"--model {bad.resolve()} is not a readable OpenSim model" in err and not (tmp_path / "b.osim").exists()


def test_without_opensim_the_command_says_how_to_install_it(reference_design, tmp_path, monkeypatch):
    monkeypatch.setattr(xo, "opensim_available", lambda: False)
    with pytest.raises(InputError, match=r"pip install -e '\.\[opensim\]'"):
        xo.export_opensim(reference_design, tmp_path / "exo.osim")
    assert not (tmp_path / "exo.osim").exists()


def test_clean_env_drops_the_library_path(monkeypatch):
    monkeypatch.setenv("LD_LIBRARY_PATH", "/somewhere/opensim")
    monkeypatch.setenv("PYTHONPATH", "/elsewhere")
    env = xo.clean_env()
    assert "LD_LIBRARY_PATH" not in env and "PYTHONPATH" not in env and env.get("PATH") == os.environ["PATH"]


def test_cli_names_the_users_out_path(tmp_path, capsys):
    """The suffix is checked on the path the user typed, not on the staging file (no opensim needed)."""
    from exodesign.cli import main

    out = tmp_path / "a.xml"
    assert main(["opensim", str(ROOT / "designs" / "exo-muscle-paper.json"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out} must end in .osim" in err and "staging" not in err and not out.exists()


def test_opensim_available_asks_the_child_not_this_process(tmp_path, monkeypatch):
    """An ``opensim`` on this process's path only (not on the child's ``python -I``) is not available."""
    fake = tmp_path / "site"
    (fake / "opensim").mkdir(parents=True)
    (fake / "opensim" / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(fake))  # this process finds a package named opensim ...
    wrapper = tmp_path / "python_without_site"
    wrapper.write_text(f"#!/bin/sh\nexec {sys.executable} -S \"$@\"\n")  # ... the child, without site-packages, none
    wrapper.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(wrapper))
    assert xo.opensim_available() is False
    monkeypatch.undo()
    assert xo.opensim_available() is (subprocess.run(
        [sys.executable, "-I", "-c", "import opensim"], env=xo.clean_env(), capture_output=True).returncode == 0)


@pytest.mark.parametrize("height_m", [1.40, 2.00])
def test_length_knots_are_stored_as_they_are(height_m):
    """Over the survey's statures (scaled Table I): every length knot is a 6-significant-digit angle and
    length (OpenSim's %g: nothing rounded on save) within 50 nm of the exact path length there, the
    angles ascending and within 0.25 deg of the 0.5-deg grid. No opensim needed."""
    from exodesign.human import Subject
    from exodesign.optimize import scaled_baseline
    from exodesign.routing import path_length

    p, a = scaled_baseline(Subject(height_m, 22.0 * height_m**2, "M"))
    t = xo.path_tables(p, a)
    x, y = np.asarray(t["length_theta_rad"]), np.asarray(t["length_m"])
    assert [float(f"{v:.6g}") for v in x] == x.tolist() and [float(f"{v:.6g}") for v in y] == y.tolist()
    assert np.max(np.abs(path_length(p, a, x) - y)) < 5e-8
    assert np.all(np.diff(x) > 0) and np.max(np.abs(x - np.asarray(t["theta_rad"]))) <= math.radians(0.25)
