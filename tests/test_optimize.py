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
    # the design record derives the required force from the optimizer's own demand scan: the same record as
    # scanning the workspace again
    from dataclasses import replace

    from exodesign.design import design_from_optimization

    reuse = design_from_optimization(r, s, name="x").to_json_dict()
    assert r.demand is not None and r.subject == s
    assert reuse == design_from_optimization(replace(r, demand=None), s, name="x").to_json_dict()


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


def test_eight_starts_report_spread_and_the_fast_path_finds_their_optimum():
    """8 cold starts from the scaled Table I (no anchor) report their spread; `fit`'s fast path (the
    anchor's start, accepted alone when it lands near the anchor) reaches their peak force within
    0.5 % (issue 9's acceptance; bench/bench_optimizer.py --sweep checks 1.50-2.00 m, both sexes)."""
    s = Subject(1.89, 100.0, "M")
    r = optimize_design(s, n_starts=8, warm_start=False)
    first = [s for s in r.starts if s.label.startswith("start")]
    assert len(first) == 8 and sum(s.success for s in first) >= 6
    lo, hi = r.spread_peak_force_N
    assert lo <= hi < 1.1 * lo
    # the paper's Table I, scaled, does not clear the 1.89 m tissue model; the optimum does
    assert r.baseline.min_clearance_m < 0.010 <= r.evaluation.min_clearance_m + 5e-4
    fast = optimize_design(s, n_starts=2, expand=False)  # fit's path: the anchor, the MX solver
    assert fast.success and fast.options["warm_start"] and fast.options["starts_run"] in (1, 2)
    assert fast.evaluation.peak_force_N <= r.evaluation.peak_force_N * 1.005


def test_require_assist_infeasible_names_constraint():
    with pytest.raises(InfeasibleDesignError, match=r"required assistance 100 %.*best of 2 starts") as info:
        optimize_design(Subject(1.75, 75.0, "M"), n_starts=2, require_assist=1.0)
    assert info.value.constraint == "require_assist"


def test_require_assist_binds_between_free_optimum_and_maximum():
    """Requiring a level between the free optimum's assistance and the maximum makes the capacity
    constraint active: its multiplier is reported and the design delivers the level.

    Both ends are measured in this run (not pinned to one optimizer version): 1.55 m / 60 kg F, one start
    from the shipped warm start (deterministic), a heavy mean-force weight (10) that pulls the free
    optimum's assistance down, against the peak-force-only optimum (mean_weight 0, one start), the most
    assistance found (a local optimum, so the level below it is feasible: that solve reaches it). The problem is multimodal: a level low in the gap lets the constrained
    solve end in a basin where the constraint is slack (with the optimizer of 2026-12, levels at 90 % and
    95 % of the gap ended 0.07 and 0.05 points above the level), so the level sits 0.05 points below the
    maximum, well above the free optimum (the gap is > 1 point): every feasible design is then next to
    the maximum, and the mean-force term pulls it onto the constraint. (With the protrusion backoff of
    2026-12, 1.75 m / 75 kg M, the subject before, had a gap of 0.8 points only and its constrained solve
    ended in a basin above the peak-only optimum, slack: 1.62 m F had a gap of 3 points. From the shipped
    anchors with their multipliers, both solves of 1.62 m F stay next to the anchor's optimum, 0.4 points
    apart; 1.55 m / 60 kg F has a gap of about 1 point (0.96 when the heavy-mean solve gives up on its
    nearest anchor after DUAL_MAX_ITER and starts from the next).)
    """
    s = Subject(1.55, 60.0, "F")
    free = optimize_design(s, n_starts=1, mean_weight=10.0)
    best = optimize_design(s, n_starts=1, mean_weight=0.0)
    lo, hi = free.evaluation.max_assist_fraction, best.evaluation.max_assist_fraction
    assert hi - lo > 0.005, (lo, hi)  # a gap to bind in (the level below sits 0.05 points under hi)
    want = hi - 0.0005
    r = optimize_design(s, n_starts=1, mean_weight=10.0, require_assist=want)
    binding = [a for a in r.active if a["name"] == "drive capacity (require_assist)"]
    assert binding and all(a["multiplier"] > 0 for a in binding), (want, r.active)
    ev = r.evaluation
    # it delivers the level, checked densely (every 1 deg; the NLP's grid is 5 deg): P tau <= F_cap L_a
    assert ev.max_assist_fraction == pytest.approx(want, abs=0.002)
    assert np.all(ev.force_N * (want - 0.002) <= force_capacity_N())


def test_require_assist_screens_on_the_capacity_alone_with_a_travel_weight():
    """With a tendon-travel weight the free optimum delivers less than the space can; the screening
    for ``require_assist`` must ask what the space can deliver (the peak force alone), not what the
    travel-weighted objective happens to reach, so a level between the two is found and delivered
    (checked densely: P tau <= F_cap L_a at every 1 deg)."""
    from exodesign.sizing.nlp import TENDON_SAMPLES

    s = Subject(1.75, 75.0, "M")
    free = optimize_design(s, n_starts=1, mean_weight=0.0)
    # other options than the default: all the tendon samples, the anchors' multipliers carried over by name
    assert free.options["n_tendon_samples"] == TENDON_SAMPLES and free.options["warm_start_multipliers"]
    pmax = free.evaluation.max_assist_fraction
    p_trav = optimize_design(s, n_starts=1, travel_weight=100.0).evaluation.max_assist_fraction
    assert p_trav < pmax - 0.02
    want = 0.5 * (p_trav + pmax)
    r = optimize_design(s, n_starts=1, travel_weight=100.0, require_assist=want)
    assert r.evaluation.max_assist_fraction >= want - 0.005
    assert np.all(r.evaluation.force_N * want <= force_capacity_N() * (1 + 0.01))
    assert r.objective_terms["travel_term_N"] > 0  # the travel term is back in the final objective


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


# ---------------------------------------------------------------------------- the parametric NLP
def _nlp_at(subject, tissue, nlp, z, tau_grid):
    p = nlp.parameters(tissue, tau_grid, force_scale_N=1500.0, belt_extension_m=0.11, standoff_min_m=0.0118,
                       standoff_max_m=0.03, travel_weight=0.0, margin_m=0.010, protrusion_max_m=0.050)
    return nlp.evaluate(z, 0.9, p)


def test_parametric_nlp_equals_a_fresh_build_and_the_numpy_geometry():
    """The NLP built for one subject, given another subject's parameters, gives the numbers of an NLP
    built afresh for that other subject; and its clearance, moment arm and force entries are the
    NumPy routing's and tissue distances' (an independent code path)."""
    from exodesign.sizing.nlp import DesignNLP, NLPStructure, design_nlp
    from exodesign.sizing.evaluate import demand_curve
    from exodesign.tissue import signed_distance, skin_distance_along

    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, 5.0))
    sec = ChainSection()
    a, b = Subject(1.89, 89.3, "M"), Subject(1.58, 55.0, "F")
    ta = ex.knee_tissue(1.89, "M")
    tb = ex.knee_tissue(1.58, "F", lower_thigh_circumference_m=0.36, calf_circumference_m=0.33)
    st = NLPStructure.of(ta, kfa, sec, n_chain_samples=28)
    assert NLPStructure.of(tb, kfa, sec, n_chain_samples=28) == st
    cached = design_nlp(st)
    _nlp_at(a, ta, cached, _profile_to_vector(*scaled_baseline(a)), demand_curve(a, kfa)[0])  # used for A first
    z = np.clip(_profile_to_vector(*scaled_baseline(b)), DesignSpace.for_subject(b, tb).lower,
                DesignSpace.for_subject(b, tb).upper)
    tau = demand_curve(b, kfa)[0]
    got = _nlp_at(b, tb, cached, z, tau)
    fresh = _nlp_at(b, tb, DesignNLP(st, shipped=False), z, tau)  # built from the sources, not loaded
    for u, v in zip(got, fresh):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
    # independent: NumPy routing and distances at the same design
    g, force = got[1], got[2]
    prof, att = design_vector_to_profile(z)
    r = ex.route(prof, att, kfa)
    info = cached.info
    idx = {(n, None if t != t else round(t, 6)): i for i, (n, t, _, _) in enumerate(info)}
    names = tb.names
    for k, th in enumerate(kfa):
        thd = round(float(np.degrees(th)), 6)
        assert g[idx[("moment arm >= 20 mm", thd)]] + 0.02 == pytest.approx(r.moment_arm[k], abs=1e-12)
        assert force[k] == pytest.approx(tau[k] / r.moment_arm[k], rel=1e-12)
        # tendon samples (E with the chain body, and D): the minimum over the primitives is the signed distance
        for u, what, body in ((0.0, "chain body at E", sec.body_depth_m), (1.0, "tendon u=1.0", 0.0)):
            pt = r.E[k] + u * (r.D[k] - r.E[k])
            d = min(g[idx[(f"clearance {what} to {n}", thd)]] for n in names) + 0.010 + body
            assert d == pytest.approx(float(signed_distance(tb, pt, th)), abs=1e-12)
        # protrusion at E: a soft minimum (log-sum-exp, 0.2 mm wide) of the ray distance, from below
        dv = r.D[k] - r.E[k]
        nrm = np.array([-dv[1], dv[0]]) / np.hypot(*dv)
        true = float(skin_distance_along(tb, r.E[k], nrm, th)) + sec.groove_depth_m
        felt = 0.050 - g[idx[("protrusion at E", thd)]]
        if np.isfinite(true):
            assert true - 2e-4 * np.log(12) - 1e-9 <= felt <= true + 1e-9
    # D's standoff: its distance from the thigh capsules at theta = 0, minus the mount's depth
    dD = min(float(signed_distance(ex.KneeTissue(tuple(p for p in tb.primitives if p.body == "thigh"
                                                         and p.kind == "capsule")), (att.c4, att.c3), 0.0)), 1.0)
    assert g[idx[("D standoff >= thigh mount depth", None)]] == pytest.approx(dD - 0.0118, abs=1e-12)


@pytest.mark.parametrize("height, sex", [(1.50, "F"), (1.62, "F"), (1.89, "M")])
def test_the_chain_end_is_checked_where_the_chain_completes(height, sex):
    """The NLP's clearance of the chain end C "as it forms" is C's signed distance at the angle where E
    reaches C, found independently: bisection on the NumPy routing's |E - C| (E is C from there on)."""
    from exodesign.sizing.evaluate import demand_curve
    from exodesign.sizing.nlp import NLPStructure, design_nlp
    from exodesign.sizing.space import nearest_anchors
    from exodesign.tissue import signed_distance, taut_hull

    s, t = Subject(height, 25.0 * height**2, sex), ex.knee_tissue(height, sex)
    nlp = design_nlp(NLPStructure.default(t))
    kfa = np.asarray(nlp.structure.kfa)
    z = nearest_anchors(s, t, 1)[0]["z"]
    g = _nlp_at(s, t, nlp, z, demand_curve(s, kfa)[0])[1]
    rows = [j for j, (nm, *_) in enumerate(nlp.info) if nm.startswith("clearance chain end C as it forms to ")]
    assert len(rows) == len(t.names)
    prof, att = design_vector_to_profile(z)
    hull = taut_hull(prof)
    C = hull.arcs[1].point(np.array([hull.arcs[1].t1]))[0] + att.offset
    lo, hi = np.radians(110.0), np.radians(145.0)
    assert np.linalg.norm(ex.route(prof, att, np.array([hi])).E[0] - C) < 1e-9  # formed at the last angle
    assert np.linalg.norm(ex.route(prof, att, np.array([lo])).E[0] - C) > 1e-3  # not yet at 110 deg
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if np.linalg.norm(ex.route(prof, att, np.array([mid])).E[0] - C) < 1e-9 else (mid, hi)
    want = float(signed_distance(t, C[None], np.array([hi]))[0]) - ChainSection().body_depth_m - 0.010
    assert g[rows].min() == pytest.approx(want, abs=1e-7)  # 0.1 um: the closed form against 50 bisections


def test_fast_path_is_the_eight_start_optimum():
    """`fit`'s path (the anchor's start, accepted alone when it lands near the anchor) against 8
    cold starts from the scaled Table I, an independent search: the peak force within 0.5 %."""
    for s in (Subject(1.62, 65.6, "F"),):  # and 1.89 m, 100 kg above
        fast = optimize_design(s, n_starts=2, expand=False)  # fit's path
        ref = optimize_design(s, n_starts=8, warm_start=False)
        assert fast.success and ref.success
        assert fast.options["warm_start"] and fast.options["starts_run"] in (1, 2)
        assert fast.evaluation.peak_force_N <= ref.evaluation.peak_force_N * 1.005


def test_d_stands_off_the_thigh_by_the_mount_depth(monkeypatch):
    """D is the bottom of the thigh mount's ferrule seat: its standoff is at least THIGH_MOUNT_DEPTH_M,
    measured by NumPy on the optimum, and the named constraint is reported when it binds.

    A case where it binds: 1.89 m / 89.3 kg without the protrusion backoff (D 3 um off the mount;
    with the backoff D ends 16 um off it, free, and the reporting would go untested)."""
    import exodesign.optimize as opt
    from exodesign.optimize import THIGH_MOUNT_DEPTH_M
    from exodesign.tissue import signed_distance

    assert THIGH_MOUNT_DEPTH_M == pytest.approx(0.0118)
    s = Subject(1.89, 89.3, "M")
    monkeypatch.setattr(opt, "GRID_PROTRUSION_BACKOFF_M", 0.0)
    r = optimize_design(s, n_starts=1)
    thigh = ex.KneeTissue(tuple(p for p in r.tissue.primitives if p.body == "thigh" and p.kind == "capsule"))
    d = float(signed_distance(thigh, (r.attachment.c4, r.attachment.c3), 0.0))
    assert THIGH_MOUNT_DEPTH_M - 1e-6 <= d < THIGH_MOUNT_DEPTH_M + 1e-5  # it binds (``_active``'s 1e-5 m)
    assert "D standoff >= thigh mount depth" in [a["name"] for a in r.active]
    with pytest.raises(InputError, match=r"standoff_max_m = 0\.011 m is below the thigh mount's depth 0\.0118 m"):
        optimize_design(s, standoff_max_m=0.011, margin_m=0.005)


def test_warm_start_far_from_the_table_runs_every_start(monkeypatch):
    """The documented fallback: a warm-start solve landing far above the anchor's optimum (here an
    anchor claiming half the force this subject can reach) is not accepted alone; every start runs."""
    import exodesign.optimize as opt

    s = Subject(1.89, 89.3, "M")
    real = opt.warm_start_row(s)
    monkeypatch.setattr(opt, "nearest_anchors", lambda subject, tissue=None, k=1: [dict(real, peak_force_N=0.5 * real["peak_force_N"])])
    r = optimize_design(s, n_starts=2, workers=1)
    assert r.options["starts_run"] == 2 and len([x for x in r.starts if x.label.startswith("start")]) == 2
    monkeypatch.setattr(opt, "nearest_anchors", lambda subject, tissue=None, k=1: [real])
    assert optimize_design(s, n_starts=2, workers=1).options["starts_run"] == 1


def test_a_retry_from_the_next_anchor_is_judged_and_named_by_that_anchor(monkeypatch):
    """When the nearest anchor's start fails and the next one's converges, the acceptance compares the
    solve with the next anchor's optimum (not the failed one's) and the options name that anchor. The
    nearest here is a broken row (no start: NaN, IPOPT fails at once) claiming half the force: judged
    against it the converged retry would be rejected and start 2/2 run."""
    import exodesign.optimize as opt

    s = Subject(1.89, 89.3, "M")
    real = opt.warm_start_row(s)
    broken = dict(real, z=np.full(9, np.nan), source="broken", peak_force_N=0.5 * real["peak_force_N"])
    monkeypatch.setattr(opt, "nearest_anchors", lambda subject, tissue=None, k=1: [broken, real][:k])
    r = optimize_design(s, n_starts=2, workers=1, expand=False, shapely_check=False)  # fit's path: seconds
    first = [x for x in r.starts if x.label.startswith("start")]
    assert len(first) == 2 and not first[0].success and first[1].success, [(x.label, x.status) for x in r.starts]
    assert first[1].label == "start 1/2 from the anchor %r (a nearer one failed)" % real["source"]
    assert r.options["starts_run"] == 2 and r.success  # the retry accepted alone: start 2/2 not run
    assert r.options["warm_start_anchor"] == real["source"] and r.options["warm_start_multipliers"]
    assert r.options["anchors_tried"] == ["broken", real["source"]]
    expected = real["peak_force_N"] * s.mass_kg / real["mass_kg"]
    assert first[1].peak_force_N <= expected * (1 + opt.WARM_ACCEPT_FRACTION)


def test_threads_sharing_the_cached_nlp_get_their_own_solves():
    """A Dask worker runs tasks in threads of one process, all on the cached NLP: two subjects solved
    at once in two threads give exactly the status, iterations and optimum of the same solves in turn."""
    import threading

    from exodesign.sizing.evaluate import demand_curve
    from exodesign.sizing.nlp import NLPStructure, design_nlp
    from exodesign.sizing.space import warm_start_vector

    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, 5.0))
    cases = []
    for s in (Subject(1.62, 65.6, "F"), Subject(1.89, 89.3, "M")):
        t = ex.knee_tissue(s.height_m, s.sex)
        nlp = design_nlp(NLPStructure.of(t, kfa, ChainSection(), n_chain_samples=28))
        p = nlp.parameters(t, demand_curve(s, kfa)[0], force_scale_N=1500.0, belt_extension_m=0.11,
                           standoff_min_m=0.0118, standoff_max_m=0.03, travel_weight=0.0, margin_m=0.010,
                           protrusion_max_m=0.050)
        sp = DesignSpace.for_subject(s, t)
        cases.append((np.clip(warm_start_vector(s), sp.lower, sp.upper), p, sp.lower, sp.upper))
    assert len({id(design_nlp(NLPStructure.of(ex.knee_tissue(1.62, "F"), kfa, ChainSection(), n_chain_samples=28))),
                id(nlp)}) == 1  # one NLP for both subjects
    serial = [nlp.solve(z, 0.5, p, lo, hi) for z, p, lo, hi in cases]
    out = [None, None]

    def run(i):
        out[i] = nlp.solve(cases[i][0], 0.5, *cases[i][1:])

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert serial[0]["iterations"] != serial[1]["iterations"] or serial[0]["f"] != serial[1]["f"]
    for a, b in zip(serial, out):
        assert (b["status"], b["iterations"]) == (a["status"], a["iterations"])
        np.testing.assert_array_equal(b["z"], a["z"])


def test_protrusion_backoff_makes_the_refinement_the_exception():
    """The NLP's protrusion limit sits GRID_PROTRUSION_BACKOFF_M below the limit, so that the dense
    check (every 1 deg, every chain point: an independent NumPy check) rarely finds it exceeded and the
    refinement solve is rarely needed. Three survey subjects spread over stature (5th, 50th and 95th
    percentile), one start from the table as ``exodesign sweep`` sizes them: each passes the dense check
    at the true limits, and at most one needs a refinement (without the backoff most of them do: 12/16
    of a survey sample in bench/bench_optimizer.py --backoff)."""
    from exodesign.optimize import GRID_PROTRUSION_BACKOFF_M
    from exodesign.population.survey import load_population

    assert 0.0 < GRID_PROTRUSION_BACKOFF_M <= 5e-4  # below the dense check's tolerance DENSE_TOL_M
    pop = load_population("ansur2")
    order = np.argsort([p.measures["stature_mm"] for p in pop.people])
    refined = 0
    for q in (0.05, 0.50, 0.95):
        person = pop.people[int(order[int(q * (len(order) - 1))])]
        r = optimize_design(person.subject(), tissue=person.tissue(), n_starts=1, workers=1, shapely_check=False)
        ev = r.evaluation
        assert r.success and ev.min_clearance_m >= 0.010 - 5e-4 and ev.max_protrusion_m <= 0.050 + 5e-4
        # the backoff costs no more protrusion than the dense check tolerates: the optimum uses the limit
        assert ev.max_protrusion_m >= 0.050 - 5e-4
        # what the NLP solved against is recorded (its active constraints refer to it)
        assert r.options["protrusion_max_m"] == 0.050
        assert r.options["protrusion_backoff_m"] == pytest.approx(GRID_PROTRUSION_BACKOFF_M, abs=1e-12)
        assert r.options["nlp_protrusion_max_m"] <= 0.050 - GRID_PROTRUSION_BACKOFF_M + 1e-12
        refined += any(s.label.startswith("refine") for s in r.starts)
    assert refined <= 1


def test_protrusion_backoff_never_makes_a_feasible_limit_infeasible(monkeypatch):
    """Where the backed-off limit is infeasible and the true one is not (here forced: a backoff that
    leaves the NLP 5 mm, less than the chain's own depth), the starts are re-run at the true limit;
    the design passes the dense check at it, the failed start stays reported and the JSON's options
    say that no backoff was applied. (About 3 IPOPT runs, one of them infeasible: ~15 s when idle.)"""
    import exodesign.optimize as opt

    monkeypatch.setattr(opt, "GRID_PROTRUSION_BACKOFF_M", 0.045)
    r = optimize_design(Subject(1.75, 75.0, "M"), n_starts=1, warm_start=False, workers=1, shapely_check=False)
    assert r.success and r.evaluation.max_protrusion_m <= 0.050 + 5e-4 and r.evaluation.min_clearance_m >= 0.0095
    assert not r.starts[0].success and r.starts[0].label == "start 1/1"
    assert r.starts[1].success and r.starts[1].label == "start 1/1 (without the protrusion backoff)"
    assert r.options["protrusion_backoff_m"] == 0.0 and r.options["nlp_protrusion_max_m"] <= 0.050


def test_a_refinement_that_fails_both_ways_is_said(monkeypatch):
    """A refining solve that fails dual and cold leaves the optimum before it: a ConvergenceWarning says
    so (also when the dense check passes within its tolerance). Forced: the NLP's protrusion limit 2 mm
    loose (a refinement is needed) and every solve after the first start made to fail."""
    import exodesign.optimize as opt
    from exodesign.checks import ConvergenceWarning
    from exodesign.sizing.nlp import NLPStructure, design_nlp

    s = Subject(1.75, 76.6, "M")
    t = ex.knee_tissue(s.height_m, s.sex)
    nlp = design_nlp(NLPStructure.default(t))
    real, calls = nlp.solve, []

    def first_only(*a, **k):
        r = real(*a, **k)
        calls.append(r["status"])
        return r if len(calls) == 1 else dict(r, success=False, status="forced failure")

    monkeypatch.setattr(opt, "GRID_PROTRUSION_BACKOFF_M", -0.002)
    monkeypatch.setattr(nlp, "solve", first_only)
    with pytest.warns(ConvergenceWarning, match=r"the refining solve \(refine 1 .*\) failed, dual and cold"):
        r = optimize_design(s, tissue=t, n_starts=1, workers=1, shapely_check=False)
    assert [x.status for x in r.starts][1:] == ["forced failure", "forced failure"]  # dual, then cold
    assert not r.success  # 2 mm over the limit: the dense check says so too


def test_a_summary_evaluation_has_the_full_checks_extremes(reference_design):
    """evaluate_design(summary=True), the optimizer's baseline: the same clearance, protrusion, forces and
    assistance as the full check, bit for bit, for the paper design and the scaled Table I of two subjects."""
    cases = [(reference_design.profile, reference_design.attachment, Subject(1.741, 65.0, "M"))]
    for s in (Subject(1.55, 60.0, "F"), Subject(1.95, 95.0, "M")):
        cases.append((*scaled_baseline(s), s))
    for prof, att, s in cases:
        full = evaluate_design(prof, att, s, use_shapely=False)
        summ = evaluate_design(prof, att, s, use_shapely=False, summary=True)
        for k in ("min_clearance_m", "max_protrusion_m", "peak_force_N", "mean_force_N", "max_assist_fraction"):
            assert getattr(summ, k) == getattr(full, k), k
        np.testing.assert_array_equal(summ.force_N, full.force_N)
        assert summ.protrusion_m is None and np.isnan(summ.clearance_at_deg)
