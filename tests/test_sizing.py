"""exodesign.sizing and the fit/check options of issue 9: the design's own belt, postures, ranges."""

import json

import numpy as np
import pytest

from conftest import ROOT
from exodesign.body.postures import PostureLimits
from exodesign.cli import main
from exodesign.design import load_design
from exodesign.elastic import ElasticElement, type1_belt
from exodesign.human import Subject
from exodesign.routing import moment_arm
from exodesign.sizing.evaluate import demand_curve, evaluate_design

REF = ROOT / "designs" / "exo-muscle-paper.json"


def check_line(out, key):
    return next(ln for ln in out.splitlines() if ln.strip().startswith(key))


def test_check_uses_the_designs_own_belt(tmp_path, capsys):
    """A design with a softer belt: check reports its deliverable assistance, not Type 1's."""
    d = json.loads(REF.read_text())
    t1 = type1_belt()
    soft = ElasticElement("half-force belt", t1.l0_m, 0.5, t1.elongation_poly_N)  # stops at 50 % elongation
    d["elastic"] = soft.to_dict()
    path = tmp_path / "soft.json"
    path.write_text(json.dumps(d))
    assert main(["check", str(path), "--height", "1.60", "--mass", "55", "--sex", "F"]) in (0, 1)
    out = capsys.readouterr().out
    got = float(check_line(out, "peak force").split("deliverable assistance")[1].split("%")[0])
    # by hand: the drive gives min(400 N, belt force at its largest elongation) at every angle
    s = Subject(1.60, 55.0, "F")
    th = np.radians(np.arange(0.0, 146.0))
    des = load_design(path)
    la = moment_arm(des.profile, des.attachment, th)
    tau, _ = demand_curve(s, th, postures="lifting")
    cap = min(400.0, float(soft.force(0.5)))
    want = min(cap * la[i] / tau[i] for i in range(th.size) if tau[i] > 0)
    assert got == pytest.approx(100 * want, abs=0.06)
    assert cap < min(400.0, float(t1.force(2.0)))  # the soft belt really is the weaker drive
    assert "belt half-force belt" in out


def test_check_uses_the_recorded_postures(tmp_path, capsys):
    d = json.loads(REF.read_text())
    d["postures"] = PostureLimits(name="extreme", hfa_reading="hip", trunk_inclination_deg=(-180.0, 180.0),
                                  cop_heel_margin=0.0, cop_toe_margin=0.0, device_mass_kg=0.0).to_dict()
    path = tmp_path / "ext.json"
    path.write_text(json.dumps(d))
    main(["check", str(path), "--height", "1.75", "--mass", "75"])
    out = capsys.readouterr().out
    assert "postures 'extreme'" in out
    main(["check", str(path), "--height", "1.75", "--mass", "75", "--postures", "lifting"])
    assert "postures 'lifting'" in capsys.readouterr().out


def test_fit_margin_above_standoff_is_bad_input(tmp_path, capsys):
    rc = main(["fit", "--height", "1.75", "--margin", "0.04", "--out", str(tmp_path / "o"), "--no-cad"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "--margin = 0.04 m is outside the valid range [0, 0.03] m" in err and "--standoff-max" in err
    assert not (tmp_path / "o").exists()


def test_evaluate_design_counts_the_chain_body(reference_design):
    s = Subject(1.75, 75.0, "M")
    ev = evaluate_design(reference_design.profile, reference_design.attachment, s, use_shapely=True)
    if ev.part_at_min.startswith("chain"):
        assert ev.min_clearance_m == pytest.approx(ev.groove_clearance_m - 0.0094, abs=1e-9)
    assert ev.min_clearance_m <= ev.groove_clearance_m
    assert abs(ev.shapely_clearance_m - ev.min_clearance_m) < 5e-4
    assert ev.postures.name == "lifting" and ev.section.body_depth_m == pytest.approx(0.0094)
