"""The sizing's warm start: the shipped anchors, the primal-dual start, the MX solver and the shipped NLP."""

import csv
import io
from importlib import resources

import numpy as np
import pytest

import exodesign as ex
from exodesign.human import Subject
from exodesign.optimize import optimize_design
from exodesign.sizing.evaluate import ChainSection, demand_curve
from exodesign.sizing.nlp import NLPStructure, design_nlp
from exodesign.sizing.space import ANCHOR_FEATURES, DesignSpace, warm_start_row

KFA = np.radians(np.arange(0.0, 145.0 + 1e-9, 5.0))


def _shipped():
    """The anchors as an independent reader sees them: (rows of the CSV, the npz)."""
    data = resources.files("exodesign") / "data"
    text = (data / "sizing_anchors.csv").read_text(encoding="utf-8")
    rows = list(csv.DictReader(ln for ln in text.splitlines() if not ln.startswith("#")))
    npz = np.load(io.BytesIO((data / "sizing_anchors_multipliers.npz").read_bytes()))
    return rows, npz


def _nlp(subject, tissue):
    return design_nlp(NLPStructure.default(tissue))


def _params(nlp, subject, tissue):
    return nlp.parameters(tissue, demand_curve(subject, KFA)[0], force_scale_N=1500.0, belt_extension_m=0.11,
                          standoff_min_m=0.0118, standoff_max_m=0.03, travel_weight=0.0, margin_m=0.010,
                          protrusion_max_m=0.0496)


def _problem(height, mass, sex):
    """(subject, tissue, the cached NLP, its parameters, the design space) of a predicted-tissue subject."""
    s = Subject(height, mass, sex)
    t = ex.knee_tissue(s.height_m, s.sex)
    nlp = _nlp(s, t)
    return s, t, nlp, _params(nlp, s, t), DesignSpace.for_subject(s, t)


def test_the_anchors_belong_to_the_default_nlp():
    """The shipped multipliers are of the default NLP's constraint layout (a change of the formulation
    must regenerate them: bench/make_warm_starts.py anchors), one finite row per anchor, both sexes."""
    rows, npz = _shipped()
    t = ex.knee_tissue(1.75, "M")
    nlp = _nlp(Subject(1.75, 76.6, "M"), t)
    assert str(npz["fingerprint"]) == nlp.fingerprint
    lam = npz["lam_g"]
    assert lam.shape == (len(rows), nlp.n_g) and np.all(np.isfinite(lam))
    assert {r["sex"] for r in rows} == {"M", "F"} and len(rows) >= 40
    # every fit anchor (predicted tissue) is an optimum of its own subject: z in the subject's space
    fits = [r for r in rows if r["source"].startswith("fit")]
    assert len(fits) == 26
    for r in fits:
        s = Subject(float(r["stature_m"]), float(r["mass_kg"]), r["sex"])
        sp = DesignSpace.for_subject(s, ex.knee_tissue(s.height_m, s.sex))
        z = np.array([float(r[n]) for n in ("a", "b", "t_B", "R", "dt_C", "c1", "c2", "c3", "c4")])
        lo, hi = np.array(sp.lower), np.array(sp.upper)
        # IPOPT relaxes bounds by its bound_relax_factor (1e-8): an active bound is met to ~1e-8
        assert np.all(z >= lo - 1e-7) and np.all(z <= hi + 1e-7) and float(r["peak_force_N"]) > 0


@pytest.mark.parametrize("height, sex", [(1.52, "F"), (1.68, "F"), (1.89, "M"), (1.99, "M")])
def test_the_nearest_anchor_is_the_brute_force_nearest(height, sex):
    """warm_start_row's choice against a brute-force scan of the CSV read with the csv module."""
    rows, _ = _shipped()
    s = Subject(height, 25.0 * height ** 2, sex)
    t = ex.knee_tissue(height, sex)
    m = t.measures_m
    f = {"stature_m": height, "mass_kg": s.mass_kg, "lower_thigh_circumference_m": m["lower_thigh_circumference"],
         "calf_circumference_m": m["calf_circumference"], "thigh_circumference_m": m["thigh_circumference"],
         "knee_height_m": m["knee_height"]}
    d = [(sum(((float(r[k]) - f[k]) / w) ** 2 for k, w in ANCHOR_FEATURES.items()) ** 0.5, r["source"])
         for r in rows if r["sex"] == sex]
    best = min(d)
    got = warm_start_row(s, t)
    assert got["source"] == best[1] and got["distance"] == pytest.approx(best[0], rel=1e-9)
    assert got["sex"] == sex


def test_a_survey_anchor_finds_itself():
    """A survey subject who is an anchor gets their own row, at distance ~0 (the CSV's 6 digits)."""
    from exodesign.population.survey import load_population

    rows, _ = _shipped()
    src = next(r["source"] for r in rows if r["source"].startswith("survey"))
    pop = load_population("ansur2")
    person = next(p for p in pop.people if p.subject_id == src.split()[1])
    got = warm_start_row(person.subject(), person.tissue())
    assert got["source"] == src and got["distance"] < 1e-3


def test_a_primal_dual_restart_at_the_optimum_stays_there():
    """First principles: restarted at a KKT point with its multipliers, IPOPT stays at the point in a
    few iterations; restarted without them it wanders (takes more iterations) to the same point."""
    s, t, nlp, p, sp = _problem(1.80, 81.0, "M")
    z0 = np.clip(warm_start_row(s, t)["z"], sp.lower, sp.upper)
    ref = nlp.solve(z0, 0.9, p, sp.lower, sp.upper, start="warm")
    assert ref["success"]
    dual = nlp.solve(ref["z"], ref["peak"], p, sp.lower, sp.upper, start="dual", lam_g0=ref["lam_g"])
    primal = nlp.solve(ref["z"], ref["peak"], p, sp.lower, sp.upper, start="warm")
    assert dual["success"] and dual["iterations"] <= 10 and dual["iterations"] < primal["iterations"]
    assert dual["peak"] == pytest.approx(ref["peak"], rel=1e-4)
    assert dual["f"] == pytest.approx(ref["f"], rel=1e-4)
    # the optimum is a flat valley along the ellipse's shape (a, b, t_B, dt_C: one of them moved by 5.6 mm at
    # the same objective, 1.80 m M): IPOPT's tol 1e-3 fixes the attachment (c1-c4) to about 1e-3 m, the peak
    # and the objective to 1e-4
    np.testing.assert_allclose(dual["z"][5:], ref["z"][5:], atol=1e-3)


def test_the_mx_solver_gives_the_expanded_solvers_optimum():
    """`fit`'s MX solver (quasi-Newton Hessian) and the population's expanded one (exact Hessian), from
    the same anchor: equally good optima (objective and peak within 0.1 %). Not the same z: the optimum is a
    flat valley (for 1.89 m the two differ by 48 mm in the ellipse's a for objectives 0.05 % apart)."""
    s, t, nlp, p, sp = _problem(1.89, 89.3, "M")
    row = warm_start_row(s, t)
    z0, lam = np.clip(row["z"], sp.lower, sp.upper), row["multipliers"]
    a = nlp.solve(z0, 1.0, p, sp.lower, sp.upper, start="dual", lam_g0=lam, expand=True)
    b = nlp.solve(z0, 1.0, p, sp.lower, sp.upper, start="dual", lam_g0=lam, expand=False)
    assert a["success"] and b["success"]
    assert b["f"] == pytest.approx(a["f"], rel=1e-3) and b["peak"] == pytest.approx(a["peak"], rel=1e-3)


def test_fit_starts_from_its_anchor_with_the_multipliers():
    """`fit --height 1.89`'s subject starts from the 1.90 m fit anchor with its multipliers, and the one
    solve is accepted (its peak within WARM_ACCEPT_FRACTION of the anchor's, scaled to the mass)."""
    r = optimize_design(Subject(1.89, 89.3, "M"), n_starts=2, workers=1, expand=False, shapely_check=False)
    o = r.options
    assert o["warm_start_anchor"] == "fit 1.90 m BMI 25" and o["warm_start_multipliers"] and o["starts_run"] == 1
    assert r.success and r.starts[0].iterations < 30


def test_bad_starts_are_named():
    s, t, nlp, p, sp = _problem(1.75, 76.6, "M")
    z = 0.5 * (np.array(sp.lower) + np.array(sp.upper))
    with pytest.raises(ValueError, match="a 'dual' start, and only it, takes the multipliers"):
        nlp.solve(z, 1.0, p, sp.lower, sp.upper, start="dual")
    with pytest.raises(ValueError, match="a 'dual' start, and only it, takes the multipliers"):
        nlp.solve(z, 1.0, p, sp.lower, sp.upper, start="warm", lam_g0=np.zeros(nlp.n_g))
    with pytest.raises(ValueError, match=rf"lam_g0 has 3 multipliers, the NLP {nlp.n_g} constraints"):
        nlp.solve(z, 1.0, p, sp.lower, sp.upper, start="dual", lam_g0=np.zeros(3))
    with pytest.raises(ValueError, match=r"start = 'hot': expected one of \['cold', 'dual', 'warm'\]"):
        nlp.solver("hot")


def test_the_shipped_nlp_is_current():
    """The serialized NLP in the package was made from today's sources (else it is not used, and this
    fails: rerun bench/make_warm_starts.py nlp), and it is the NLP built from them: the same constraint
    list and bit-for-bit the same values at random points."""
    import json

    from exodesign.sizing.nlp import SHIPPED_NLP, DesignNLP, nlp_source_hash

    rec = json.loads((resources.files("exodesign") / "data" / SHIPPED_NLP[1]).read_text(encoding="utf-8"))
    assert rec["sources"] == nlp_source_hash(), "stale: rerun `python bench/make_warm_starts.py nlp`"
    st = NLPStructure.default(ex.knee_tissue(1.60, "F"))
    loaded, built = DesignNLP(st), DesignNLP(st, shipped=False)
    assert loaded.shipped and not built.shipped
    assert loaded.fingerprint == built.fingerprint == rec["fingerprint"] and loaded.n_g == built.n_g
    same = [(a[0], a[2], a[3]) == (b[0], b[2], b[3]) and (a[1] == b[1] or (a[1] != a[1] and b[1] != b[1]))
            for a, b in zip(loaded.info, built.info)]
    assert len(loaded.info) == len(built.info) and all(same)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x, p = rng.uniform(0.01, 0.2, 10), rng.uniform(0.01, 0.2, loaded.n_p)
        for u, v in zip(loaded.fun(x, p), built.fun(x, p)):
            np.testing.assert_array_equal(np.asarray(u), np.asarray(v))


def test_a_different_structure_is_built_not_loaded():
    """Another structure (a 10 deg grid) is built: the shipped copy holds the default one only."""
    from exodesign.sizing.nlp import DesignNLP

    st = NLPStructure.of(ex.knee_tissue(1.60, "F"), np.radians(np.arange(0.0, 145.0 + 1e-9, 10.0)), ChainSection(),
                         n_chain_samples=28)
    assert not DesignNLP(st).shipped


def test_a_failing_anchor_start_falls_back_to_the_next_anchors_then_table_i(monkeypatch):
    """The first start's fallback chain, forced: with the dual start's iteration limit at 2 every anchor
    start stops at the limit, so the next nearest anchors are tried (ANCHOR_TRIES in all, labelled),
    then the scaled Table I, which converges; the result passes the dense check."""
    import exodesign.sizing.nlp as nlp_mod
    from exodesign.optimize import ANCHOR_TRIES

    s, t, nlp, _, _ = _problem(1.75, 76.6, "M")
    monkeypatch.setattr(nlp_mod, "DUAL_MAX_ITER", 2)
    monkeypatch.setattr(nlp, "_solvers", {})  # the limit is a solver option: build them afresh (and drop them after)
    r = optimize_design(s, tissue=t, n_starts=1, workers=1, expand=False, shapely_check=False)
    first = [x for x in r.starts if x.label.startswith("start")]
    assert len(first) == ANCHOR_TRIES + 1 and r.options["starts_run"] == ANCHOR_TRIES + 1
    assert all(x.status == "Maximum_Iterations_Exceeded" and x.iterations == 2 for x in first[:-1])
    assert all("from the anchor" in x.label for x in first[1:-1])
    assert first[-1].label == "start from the scaled Table I" and first[-1].success and r.success


def test_a_tissue_without_measures_gets_the_anchor_of_its_stature_and_mass():
    """A KneeTissue made from primitives alone (no measures_m) chose no anchor before (KeyError); it
    gets the anchor of the predicted tissue, the same as fit --height's subject."""
    s = Subject(1.75, 76.6, "M")
    t = ex.knee_tissue(s.height_m, s.sex)
    bare = ex.KneeTissue(t.primitives, t.height_m, t.sex)
    assert bare.measures_m == {}
    got, ref = warm_start_row(s, bare), warm_start_row(s, t)
    assert got["source"] == ref["source"] and got["distance"] == pytest.approx(ref["distance"], rel=1e-12)


def test_the_fit_anchors_peak_force_is_the_dense_numpy_check():
    """The anchors' peak forces (what a warm start is accepted against) are today's model's: the
    NumPy dense check (no CasADi) of each fit anchor's design for its subject gives the CSV's figure.
    A change of the model that moves an optimum (demand, tissue, routing) makes them stale: this fails
    (rerun bench/make_warm_starts.py anchors)."""
    from exodesign.sizing.evaluate import evaluate_design
    from exodesign.sizing.space import design_vector_to_profile

    rows, _ = _shipped()
    for r in [r for r in rows if r["source"] in ("fit 1.60 m BMI 25", "fit 1.90 m BMI 25")]:
        s = Subject(float(r["stature_m"]), float(r["mass_kg"]), r["sex"])
        prof, att = design_vector_to_profile([float(r[n]) for n in ("a", "b", "t_B", "R", "dt_C", "c1", "c2", "c3",
                                                                     "c4")])
        ev = evaluate_design(prof, att, s, tissue=ex.knee_tissue(s.height_m, s.sex), use_shapely=False)
        assert ev.peak_force_N == pytest.approx(float(r["peak_force_N"]), abs=0.006)  # the CSV's 2 decimals


def test_the_shipped_multipliers_shorten_the_restart():
    """At the 1.90 m fit anchor's own subject, its shipped multipliers take IPOPT to the optimum in fewer
    iterations than the same start with zero multipliers or without any (a row of wrong or zeroed
    multipliers would not)."""
    s, t, nlp, p, sp = _problem(1.90, 90.25, "M")
    row = warm_start_row(s, t)
    assert row["source"] == "fit 1.90 m BMI 25"
    z0, peak0 = np.clip(row["z"], sp.lower, sp.upper), row["peak_force_N"] / 1500.0
    it = {k: nlp.solve(z0, peak0, p, sp.lower, sp.upper, start="dual", lam_g0=lam)
          for k, lam in (("shipped", row["multipliers"]), ("zero", 0.0 * row["multipliers"]))}
    it["none"] = nlp.solve(z0, peak0, p, sp.lower, sp.upper, start="warm")
    assert all(v["success"] for v in it.values())
    assert it["shipped"]["iterations"] < min(it["zero"]["iterations"], it["none"]["iterations"])
    assert it["shipped"]["peak"] == pytest.approx(it["none"]["peak"], rel=1e-4)


def test_another_casadi_builds_the_nlp(monkeypatch):
    """The shipped copy is used with the CasADi version that wrote it only: under another, built."""
    import casadi

    from exodesign.sizing.nlp import DesignNLP

    st = NLPStructure.default(ex.knee_tissue(1.60, "F"))
    monkeypatch.setattr(casadi, "__version__", casadi.__version__ + ".other")
    assert not DesignNLP(st).shipped
    monkeypatch.undo()
    assert DesignNLP(st).shipped


def test_nlp_sources_hold_every_module_the_build_reads():
    """NLP_SOURCES (the hash that keys the shipped copy) is a hand-kept list: a module that the build
    starts to use and that is not in it would let a stale copy load silently. Trace the build (every
    exodesign function it runs) and the names those functions import from other modules (constants
    such as PULLEY_RADIUS_M run no code): all of their modules must be in the list."""
    import ast
    import sys
    import types
    from pathlib import Path

    from exodesign.sizing.nlp import NLP_SOURCES, DesignNLP

    st = NLPStructure.default(ex.knee_tissue(1.60, "F"))
    codes = {}

    def prof(frame, event, arg):
        if event == "call" and frame.f_globals.get("__name__", "").startswith("exodesign"):
            codes.setdefault(frame.f_globals["__name__"], set()).add(frame.f_code)

    sys.setprofile(prof)
    try:
        DesignNLP(st, shipped=False)
    finally:
        sys.setprofile(None)
    root = Path(ex.__file__).parent

    def rel(modname):
        return modname.removeprefix("exodesign.").replace(".", "/") + ".py"

    def names(co):
        out = set(co.co_names)
        for c in co.co_consts:
            if isinstance(c, types.CodeType):
                out |= names(c)
        return out

    need = set()
    for mod, cos in codes.items():
        need.add(rel(mod))
        used = set().union(*(names(c) for c in cos))
        pkg = mod.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse((root / rel(mod)).read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level and any(a.name in used for a in node.names):
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                if (root / rel(target)).exists():
                    need.add(rel(target))
    assert {"sizing/nlp.py", "tissue.py", "routing_casadi.py", "elastic.py"} <= need  # the trace sees the build
    assert need <= set(NLP_SOURCES), f"add {sorted(need - set(NLP_SOURCES))} to NLP_SOURCES"


def test_a_solve_does_not_depend_on_what_the_process_solved_before():
    """Issue 12: the solvers are built lazily and kept per process; a subject's solve from its anchor is
    bit for bit the same before and after another subject's solve on the same solver (no state carried
    over: the anchor, not the previous optimum, is the start)."""
    def run(height, mass, sex):
        s, t, nlp, p, sp = _problem(height, mass, sex)
        row = warm_start_row(s, t)
        peak0 = row["peak_force_N"] * s.mass_kg / row["mass_kg"] / 1500.0
        return nlp.solve(np.clip(row["z"], sp.lower, sp.upper), peak0, p, sp.lower, sp.upper, start="dual",
                         lam_g0=row["multipliers"])

    first = run(1.63, 70.0, "F")
    other = run(1.84, 95.0, "M")
    again = run(1.63, 70.0, "F")
    assert first["success"] and other["success"] and again["success"]
    assert first["iterations"] == again["iterations"] and first["f"] == again["f"]
    np.testing.assert_array_equal(first["z"], again["z"])
    np.testing.assert_array_equal(first["lam_g"], again["lam_g"])


def test_multipliers_are_carried_over_by_constraint_name_and_angle():
    """map_multipliers: a constraint both layouts have keeps its multiplier, a new one gets 0, a dropped
    one is gone; and the default NLP's layout is the shipped anchors' (their keys are its keys)."""
    from exodesign.sizing.nlp import DEFAULT_TENDON_SAMPLES, map_multipliers
    from exodesign.sizing.space import nearest_anchors

    keys = [("a", None), ("b", 5.0), ("c", 10.0)]
    lam, found = map_multipliers([1.0, 2.0, 3.0], keys, [("b", 5.0), ("d", None), ("a", None), ("b", 10.0)])
    np.testing.assert_array_equal(lam, [2.0, 0.0, 1.0, 0.0])
    assert found == 2
    assert map_multipliers([1.0], [("a", None)], [("z", None)])[1] == 0
    t = ex.knee_tissue(1.75, "M")
    nlp = _nlp(None, t)
    assert nlp.structure.n_tendon_samples == DEFAULT_TENDON_SAMPLES
    row = nearest_anchors(Subject(1.75, 76.6, "M"), t, 1)[0]
    assert [tuple(k) for k in row["keys"]] == nlp.keys and row["fingerprint"] == nlp.fingerprint
