"""Per-subject optimization: parametrisation, CasADi/NumPy agreement, convergence, constraints."""

import casadi as ca
import numpy as np
import pytest

import exodesign as ex
from exodesign.checks import InfeasibleDesignError, InputError
from exodesign.human import Subject
from exodesign.optimize import (
    DesignSpace,
    _profile_to_vector,
    _sym_hull,
    design_vector_to_profile,
    evaluate_design,
    optimize_design,
    pareto_protrusion,
    scaled_baseline,
)
from exodesign.routing import taut_hull
from exodesign.routing_casadi import route_on_hull

DEG = np.pi / 180


def random_vectors(rng, n):
    lo, hi = np.array(DesignSpace().lower), np.array(DesignSpace().upper)
    z0 = _profile_to_vector(*scaled_baseline(Subject(1.75, 75, "M")))
    return [np.clip(z0 * (1 + 0.15 * rng.standard_normal(9)), lo, hi) for _ in range(n)]


def test_parametrisation_is_c1_with_A_at_the_vertex(rng):
    for z in random_vectors(rng, 20):
        prof, att = design_vector_to_profile(z)
        assert abs(prof.c0_gap) < 1e-12
        assert abs(prof.slope_jump) < 1e-9
        assert prof.slope(0.0) == -np.inf
        assert taut_hull(prof).bridge is None
        assert prof.x_c < prof.x_b < 0


def test_symbolic_hull_equals_numpy_routing(rng):
    zs = ca.SX.sym("z", 9)
    th = ca.SX.sym("th")
    hull, _ = _sym_hull(zs)
    r = route_on_hull(hull, dict(c1=zs[5], c2=zs[6], c3=zs[7], c4=zs[8]), th, with_length=False)
    f = ca.Function("f", [zs, th], [r["moment_arm"], ca.vertcat(*r["E"])])
    for z in random_vectors(rng, 8):
        prof, att = design_vector_to_profile(z)
        thetas = np.linspace(0, 145, 30) * DEG
        try:
            ref = ex.route(prof, att, thetas)
        except ex.InputError:
            continue
        for k, t in enumerate(thetas):
            la, E = f(z, t)
            assert float(la) == pytest.approx(ref.moment_arm[k], abs=1e-12)
            np.testing.assert_allclose(np.array(E).ravel(), ref.E[k], atol=1e-12)


@pytest.mark.parametrize("height, sex, mass", [(1.55, "F", 55.0), (1.75, "M", 75.0), (1.95, "M", 95.0)])
def test_converges_across_heights(height, sex, mass):
    s = Subject(height, mass, sex)
    r = optimize_design(s, n_starts=2)
    ev, base = r.evaluation, r.baseline
    assert r.success and r.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    # dense NumPy/shapely check of the optimum meets the NLP's constraints
    assert ev.min_clearance_m >= 0.010 - 5e-4
    assert ev.max_protrusion_m <= 0.050 + 5e-4
    assert abs(ev.shapely_clearance_m - ev.min_clearance_m) < 5e-4
    # feasible where the scaled Table I is not, or less force at the same clearance
    assert base.min_clearance_m < 0.010 or ev.peak_force_N < base.peak_force_N
    # the reported peak force is the dense maximum of demand / moment arm
    np.testing.assert_allclose(ev.force_N, ev.demand_Nm / ev.moment_arm_m)
    assert ev.peak_force_N == pytest.approx(ev.force_N.max())


def test_eight_starts_report_spread():
    r = optimize_design(Subject(1.89, 100.0, "M"), n_starts=8)
    first = [s for s in r.starts if s.label.startswith("start")]
    assert len(first) == 8 and sum(s.success for s in first) >= 6
    lo, hi = r.spread_peak_force_N
    assert lo <= hi < 1.1 * lo
    # the paper's Table I, scaled, does not clear the 1.89 m tissue model; the optimum does
    assert r.baseline.min_clearance_m < 0.010 <= r.evaluation.min_clearance_m + 5e-4


def test_require_assist_infeasible_names_constraint():
    with pytest.raises(InfeasibleDesignError, match=r"required assistance 100 %") as info:
        optimize_design(Subject(1.75, 75.0, "M"), n_starts=1, require_assist=1.0)
    assert info.value.constraint == "require_assist"


def test_require_assist_feasible_level_is_met():
    s = Subject(1.75, 75.0, "M")
    r = optimize_design(s, n_starts=1, require_assist=0.15)
    assert r.evaluation.max_assist_fraction >= 0.15 - 0.01


def test_pareto_trade_off_is_monotone():
    p = pareto_protrusion(Subject(1.75, 75.0, "M"), [0.035, 0.05, 0.065], n_starts=1)
    assert p.success.all()
    assert np.all(np.diff(p.peak_force_N) < 0)  # more protrusion allowed, less force needed
    assert np.all(p.max_protrusion_m <= p.protrusion_max_m + 5e-4)


def test_reference_design_infeasible_for_tall_subject(reference_design):
    ev = evaluate_design(reference_design.profile, reference_design.attachment, Subject(1.89, 100.0, "M"))
    assert ev.min_clearance_m < 0.0
    assert "upper_thigh" in ev.part_at_min


@pytest.mark.parametrize("kwargs, match", [
    (dict(margin_m=-0.01), r"margin_m = -0\.01 m is outside the valid range \[0, 0\.05\] m"),
    (dict(protrusion_max_m=0.5), r"protrusion_max_m = 0\.5 m is outside"),
    (dict(assist=1.5), r"assist = 1\.5 is outside the valid range"),
    (dict(n_starts=0), r"n_starts = 0 is outside"),
    (dict(kfa_step_deg=30.0), r"kfa_step_deg = 30 deg is outside"),
    (dict(standoff_max_m=0.005), r"standoff_max_m = 0\.005 m is outside the valid range \[0\.01, 0\.1\] m"),
    (dict(workers=0), r"workers = 0 is outside"),
    (dict(mean_weight=-1.0), r"mean_weight = -1 is outside"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        optimize_design(Subject(1.75, 75.0, "M"), **kwargs)


def test_scaled_baseline_uses_the_reference_calibration(reference_design):
    """The starting guess carries the calibrated attachment by value: it must match the record."""
    prof, att = scaled_baseline(Subject(1.75, 75.0, "M"))
    ref = reference_design.attachment
    np.testing.assert_allclose([att.c1, att.c2, att.c4], [ref.c1, ref.c2, ref.c4], atol=1e-6)
    assert att.c3 == pytest.approx(min(ref.c3, 0.45), abs=1e-6)
    assert prof == ex.ChainProfile.paper().scaled(1.0)


def test_evaluate_design_bad_assist(reference_design):
    with pytest.raises(InputError, match=r"assist = 0 is outside the valid range"):
        evaluate_design(reference_design.profile, reference_design.attachment, Subject(1.75, 75.0, "M"), assist=0.0)
