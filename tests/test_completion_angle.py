"""The NLP's "chain end C as it forms" constraint against the NumPy routing, on random designs.

Review of 693db59: Newton from the last angle diverged for chains that complete well before 145 deg
(f'(145 deg) <= 0 or the root far away) and checked C at an arbitrary angle; the closed form does not.
"""
import math

import numpy as np
import pytest

import exodesign as ex
from exodesign.human import Subject
from exodesign.routing import taut_hull
from exodesign.sizing.evaluate import ChainSection, demand_curve
from exodesign.sizing.nlp import COMPLETION_MIN_DEG, NLPStructure, design_nlp
from exodesign.sizing.space import DesignSpace, design_vector_to_profile
from exodesign.tissue import signed_distance


def _formed(prof, att, C, th):
    return np.linalg.norm(ex.route(prof, att, np.array([th])).E[0] - C) < 1e-9


def _nlp_of(s, t):
    """The default NLP, its parameters for ``s`` (default options) and its completion rows."""
    nlp = design_nlp(NLPStructure.default(t))
    kfa = np.asarray(nlp.structure.kfa)
    p = nlp.parameters(t, demand_curve(s, kfa)[0], force_scale_N=1500.0, belt_extension_m=0.11,
                       standoff_min_m=0.0118, standoff_max_m=0.03, travel_weight=0.0, margin_m=0.010,
                       protrusion_max_m=0.050)
    rows = [j for j, (nm, *_) in enumerate(nlp.info) if nm.startswith("clearance chain end C as it forms to ")]
    return nlp, p, rows


@pytest.mark.parametrize("height, sex", [(1.40, "F"), (2.00, "M")])
def test_the_chain_end_is_checked_at_the_completion_angle_of_random_designs(height, sex):
    """For random designs of the design space that the NumPy routing forms at 145 deg and not at 0 deg,
    the constraint is C's clearance (with the body, less the margin) at max(completion, 110 deg), the
    completion found by bisection on |E - C|; never less strict than that."""
    s, t = Subject(height, 25.0 * height**2, sex), ex.knee_tissue(height, sex)
    nlp, p, rows = _nlp_of(s, t)
    half = [j for j, (nm, *_) in enumerate(nlp.info) if nm == "C within the circle's upper half"][0]
    sp = DesignSpace.for_subject(s, t)
    lo_z, hi_z = np.asarray(sp.lower, dtype=float), np.asarray(sp.upper, dtype=float)
    rng = np.random.default_rng(0)
    body, early, window, upper_half = ChainSection().body_depth_m, 0, 0, 0
    for _ in range(40):
        z = lo_z + rng.random(9) * (hi_z - lo_z)
        prof, att = design_vector_to_profile(z)
        hull = taut_hull(prof)
        g = np.asarray(nlp.evaluate(z, 0.9, p)[1])
        if g[half] < 0.0:  # C past the circle's upper half: outside the NLP's feasible set, where its
            upper_half += 1  # symbolic hull's end is not the NumPy taut hull's
            continue
        C = hull.arcs[1].point(np.array([hull.arcs[1].t1]))[0] + att.offset
        try:
            if not _formed(prof, att, C, math.radians(145.0)) or _formed(prof, att, C, 0.0):
                continue
            lo, hi = 0.0, math.radians(145.0)
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if _formed(prof, att, C, mid) else (mid, hi)
        except ex.InputError as e:  # D inside the profile at some angle: no routing, not a design
            assert "lies inside the chain profile" in str(e)
            continue
        at = max(hi, math.radians(COMPLETION_MIN_DEG))
        want = float(signed_distance(t, C[None], np.array([at]))[0]) - body - 0.010
        got = float(g[rows].min())
        if hi < math.radians(COMPLETION_MIN_DEG):
            early += 1
            assert got == pytest.approx(want, abs=1e-9)  # the same angle, 110 deg: exact
        else:
            window += 1
            assert got == pytest.approx(want, abs=1e-6)  # 1 um: the bisection's E-at-C tolerance
    assert early >= 5 and window >= 3 and upper_half < 20  # both branches were exercised


def test_the_completion_constraint_has_a_finite_jacobian_everywhere_in_the_space():
    """The completion angle's derivative stays finite where the chain never or always completes (|K| >= R),
    and at the anchors: IPOPT's cold starts roam there (a clipped asin gave inf * 0 = NaN)."""
    import casadi as ca

    from exodesign.sizing.space import nearest_anchors

    s, t = Subject(1.62, 60.0, "F"), ex.knee_tissue(1.62, "F")
    nlp, p, rows = _nlp_of(s, t)
    x = ca.MX.sym("x", 10)
    jac = ca.Function("completion_jacobian", [x], [ca.jacobian(nlp.fun(x, p)[1][rows], x)])
    sp = DesignSpace.for_subject(s, t)
    lo_z, hi_z = np.asarray(sp.lower, dtype=float), np.asarray(sp.upper, dtype=float)
    rng = np.random.default_rng(1)
    zs = [nearest_anchors(s, t, 1)[0]["z"]] + [lo_z + rng.random(9) * (hi_z - lo_z) for _ in range(60)]
    for z in zs:
        J = np.asarray(jac(np.r_[z, 0.9]), dtype=float)
        assert np.all(np.isfinite(J)), z
