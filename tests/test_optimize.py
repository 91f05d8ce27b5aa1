"""Per-subject optimization: parametrisation, CasADi/NumPy agreement, convergence, constraints."""

import casadi as ca
import numpy as np
import pytest

import exodesign as ex
from exodesign.checks import InfeasibleDesignError, InputError
from exodesign.human import Subject
from exodesign.optimize import (
    ChainSection,
    force_capacity_N,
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


def virtual_work_force(subject, profile, attachment, theta_deg, postures="lifting"):
    """Tendon force at one knee angle from first principles: the demand by brute force over the
    posture grid (statics per posture) and the moment arm as dL/dtheta of the path length
    (virtual work), not the routing's moment arm."""
    lim = ex.human.posture_limits(postures)
    best = -np.inf
    for a in np.arange(-40.0, 0.5, 1.0):
        for hf in np.arange(125.0, -15.5, -1.0):
            st = ex.statics(subject, a * DEG, theta_deg * DEG, hf * DEG, lim.payload_kg, load_fraction=0.5)
            trunk = -a - theta_deg + hf
            foot = subject.segment("foot").length_m
            if lim.device_mass_kg == 0 and lim.trunk_inclination_deg[0] <= trunk <= lim.trunk_inclination_deg[1] \
                    and st.x_heel + lim.cop_heel_margin * foot <= st.cop_x <= st.x_toe - lim.cop_toe_margin * foot:
                best = max(best, float(st.knee_torque))
    h = 1e-5
    dL = ex.path_length(profile, attachment, np.radians([theta_deg + h, theta_deg - h]))
    return best / ((dL[0] - dL[1]) / (2 * np.radians(h)))


@pytest.mark.parametrize("height, sex", [(1.50, "F"), (1.75, "M"), (2.00, "M"), (1.70, "F")])
def test_converges_on_anatomical_space(height, sex):
    """1.50-2.00 m, both sexes: converges, passes the dense check, no variable on a non-anatomical bound."""
    s = Subject(height, 25.0 * height**2, sex)
    r = optimize_design(s, n_starts=1)
    ev, base = r.evaluation, r.baseline
    assert r.success and r.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert [b for b in r.on_bounds if b["kind"] == "search"] == []
    lo, hi = r.space.lower, r.space.upper
    assert hi[7] == pytest.approx(0.55 * s.segment("thigh").length_m) and lo[7] <= r.attachment.c3 <= hi[7]
    # dense NumPy/shapely check of the optimum meets the NLP's constraints
    assert ev.min_clearance_m >= 0.010 - 5e-4
    assert ev.max_protrusion_m <= 0.050 + 5e-4
    assert abs(ev.shapely_clearance_m - ev.min_clearance_m) < 5e-4
    # the chain body's 9.5 mm counts: the groove bottom clears by up to that much more
    assert ev.min_clearance_m <= ev.groove_clearance_m <= ev.min_clearance_m + 0.0095 + 1e-9
    # the active set is reported with names, angles and multipliers
    assert r.active and all(a["multiplier"] > 0 for a in r.active)
    assert any(a["name"].startswith("protrusion") for a in r.active)
    # the reported force at 100 % and 60 deg by first principles (lifting has a device mass, so use extreme)
    ev_x = evaluate_design(r.profile, r.attachment, s, postures="extreme", use_shapely=False)
    k = 60
    assert ev_x.force_N[k] == pytest.approx(virtual_work_force(s, r.profile, r.attachment, 60.0, "extreme"),
                                            rel=1e-4)


def test_chain_section_is_the_mesh_geometry():
    from exodesign.fabrication import ChainGeometry

    got, want = ChainSection.from_geometry(ChainGeometry()), ChainSection()
    assert (got.groove_depth_m, got.body_depth_m) == pytest.approx((want.groove_depth_m, want.body_depth_m), abs=1e-15)
    assert ChainSection().body_depth_m == pytest.approx(0.0094)


def test_felt_protrusion_at_A_is_the_shin_distance():
    """At A the chain runs straight down the shank: its outer surface is c2 + flange - shin front away."""
    s = Subject(1.75, 75.0, "M")
    t = ex.knee_tissue(1.75, "M")
    prof, att = scaled_baseline(s)
    r = ex.route(prof, att, np.radians([0.0]))
    from exodesign.tissue import formed_chain, skin_distance_along

    chain = formed_chain(prof, att, r.E, n_hull=120)
    A = chain[0, 0]
    shin = t.primitive("shank")
    d = skin_distance_along(t, A, np.array([-1.0, 0.0]), 0.0)
    assert float(d) == pytest.approx(A[0] - (shin.p0[0] + shin.radius), abs=1e-12)


def test_eight_starts_report_spread():
    r = optimize_design(Subject(1.89, 100.0, "M"), n_starts=8)
    first = [s for s in r.starts if s.label.startswith("start")]
    assert len(first) == 8 and sum(s.success for s in first) >= 6
    lo, hi = r.spread_peak_force_N
    assert lo <= hi < 1.1 * lo
    # the paper's Table I, scaled, does not clear the 1.89 m tissue model; the optimum does
    assert r.baseline.min_clearance_m < 0.010 <= r.evaluation.min_clearance_m + 5e-4


def test_require_assist_infeasible_names_constraint():
    with pytest.raises(InfeasibleDesignError, match=r"required assistance 100 %.*best of 2 starts") as info:
        optimize_design(Subject(1.75, 75.0, "M"), n_starts=2, require_assist=1.0)
    assert info.value.constraint == "require_assist"


def test_require_assist_binds_between_free_optimum_and_maximum():
    """Requiring a level between the free optimum's assistance and the maximum makes the capacity
    constraint active: its multiplier is reported and the design delivers the level.

    The problem is multimodal, so the case is pinned: 1.75 m / 75 kg, one start from the shipped warm
    start (deterministic), a heavy mean-force weight (10) that pulls the free optimum down to 24.5 %,
    against 26.6 % for the peak force alone (the maximum, measured with mean_weight 0). Lower levels
    (25.0, 25.6, 26.1 %) let the constrained solve end in basins at 25.9 and 26.5 %, where the constraint
    is slack; 26.52 % lies above them, so the optimum must sit on the constraint.
    """
    s = Subject(1.75, 75.0, "M")
    want = 0.2652
    free = optimize_design(s, n_starts=1, mean_weight=10.0)
    assert free.evaluation.max_assist_fraction < want - 0.01  # the level excludes the free optimum
    r = optimize_design(s, n_starts=1, mean_weight=10.0, require_assist=want)
    binding = [a for a in r.active if a["name"] == "drive capacity (require_assist)"]
    assert binding and all(a["multiplier"] > 0 for a in binding), r.active
    ev = r.evaluation
    # it delivers the level, checked densely (every 1 deg; the NLP's grid is 5 deg): P tau <= F_cap L_a
    assert ev.max_assist_fraction == pytest.approx(want, abs=0.002)
    assert np.all(ev.force_N * (want - 0.002) <= force_capacity_N())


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
    (dict(margin_m=-0.01), r"margin_m = -0\.01 m is outside the valid range \[0, 0\.03\] m"),
    (dict(margin_m=0.04, standoff_max_m=0.03), r"margin_m = 0\.04 m is outside the valid range \[0, 0\.03\] m"),
    (dict(travel_max_m=0.01), r"travel_max_m = 0\.01 m is outside the valid range \[0\.05, 2\] m"),
    (dict(postures="squat"), r"postures = 'squat' is not one of"),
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
    assert att.c3 == pytest.approx(min(ref.c3, 0.55 * Subject(1.75, 75.0, "M").segment("thigh").length_m), abs=1e-6)
    assert prof == ex.ChainProfile.paper().scaled(1.0)


def test_evaluate_design_bad_assist(reference_design):
    with pytest.raises(InputError, match=r"assist = 0 is outside the valid range"):
        evaluate_design(reference_design.profile, reference_design.attachment, Subject(1.75, 75.0, "M"), assist=0.0)
