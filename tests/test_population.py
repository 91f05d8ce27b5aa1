"""Population machinery: check matrix, size choice and rule, sweep with resume, Dask = local, the chart API."""

import itertools
import json
import math

import numpy as np
import pytest

from exodesign.checks import InputError
from exodesign.cli import main
from exodesign.optimize import evaluate_design
from exodesign.population.anthropometry import person_from_measures
from exodesign.population.executor import LocalExecutor, open_executor
from exodesign.population.sizes import best_set, cross_validate, load_chart, tape_rule
from exodesign.population.sizing_task import check_matrix, size_subject, sizing_options
from exodesign.population.survey import load_population
from exodesign.population.sweep import run_sweep
from exodesign.routing import Attachment

HEAD = ("sex,subject_id,stature_mm,mass_kg,knee_height_mid_patella_mm,thigh_circumference_mm,"
        "lower_thigh_circumference_mm,calf_circumference_mm\n")
PEOPLE = "F,a1,1620,61.0,452,600,395,365\nM,b2,1790,82.0,500,640,420,400\n"


@pytest.fixture(scope="module")
def pop_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("pop") / "pop.csv"
    f.write_text("# two people in the survey's format\n" + HEAD + PEOPLE)
    return f


# ---------------------------------------------------------------------------- check matrix
def test_check_matrix_is_evaluate_design(reference_design):
    d2 = reference_design.replace(name="moved", attachment=Attachment(
        reference_design.attachment.c1 + 0.004, reference_design.attachment.c2 + 0.003,
        reference_design.attachment.c3, reference_design.attachment.c4 + 0.005))
    for pdata in ({"sex": "F", "stature_mm": 1600, "lower_thigh_circumference_mm": 360},
                  {"sex": "M", "stature_mm": 1900, "mass_kg": 95, "calf_circumference_mm": 420}):
        p = person_from_measures(pdata)
        q = check_matrix([reference_design, d2], p.subject(), p.tissue())
        for d, row in zip((reference_design, d2), q):
            ev = evaluate_design(d.profile, d.attachment, p.subject(), tissue=p.tissue(), use_shapely=False)
            assert tuple(row) == (ev.min_clearance_m, ev.max_protrusion_m, ev.max_assist_fraction)  # exactly


# ---------------------------------------------------------------------------- choice and rule
def test_best_set_is_the_brute_force_optimum(rng):
    served = rng.random((40, 7)) < 0.3
    for k in range(1, 5):
        S, cnt = best_set(served, k)
        brute = max(int(np.any(served[:, list(c)], axis=1).sum()) for c in itertools.combinations(range(7), k))
        assert cnt == brute == int(np.any(served[:, list(S)], axis=1).sum()) and len(S) == k


def test_greedy_beyond_the_exhaustive_limit(rng, monkeypatch):
    import exodesign.population.sizes as sz

    served = rng.random((60, 9)) < 0.2
    opt = best_set(served, 3)[1]
    monkeypatch.setattr(sz, "EXHAUSTIVE_LIMIT", 0)
    S, cnt = sz.best_set(served, 3)
    assert (1 - 1 / math.e) * opt <= cnt <= opt and len(S) == 3


def test_tape_rule_separates_short_and_tall():
    h = np.linspace(1.5, 1.9, 40)
    g = np.full(40, 0.40)
    served = np.c_[h < 1.7, h >= 1.7]
    rule = tape_rule(h, g, served, n_stature=2, n_girth=1)
    assert rule.assign(1.55, 0.4) == 0 and rule.assign(1.85, 0.4) == 1
    assert rule.assign(2.5, 0.9) == 1 and rule.assign(1.0, 0.1) == 0  # beyond the bands: the outer band
    assert float(np.mean(served[np.arange(40), rule.assign(h, g)])) == 1.0


def test_cross_validation_sees_what_does_not_generalise():
    n = 30
    h, g = np.linspace(1.5, 1.9, n), np.full(n, 0.4)
    assert cross_validate(np.ones((n, 3), bool), h, g, 1) == {"best": 1.0, "rule": 1.0}
    # each person served by their own candidate only: any choice made without them misses them
    assert cross_validate(np.eye(n, dtype=bool), h, g, 2)["best"] == 0.0


# ---------------------------------------------------------------------------- sizing adapter
def test_a_failure_is_a_row_with_its_reason():
    p = person_from_measures({"sex": "M", "stature_mm": 1750})
    row = size_subject(p.subject(), p.tissue(), 3, payload_kg=-1.0)
    assert row["status"] == "bad input" and "payload_kg = -1" in row["reason"] and row["design"] is None
    with pytest.raises(InputError, match=r"unknown sizing option\(s\) \['starts'\]"):
        sizing_options(starts=2)


# ---------------------------------------------------------------------------- sweep, resume, Dask
@pytest.fixture(scope="module")
def local_sweep(pop_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("sw") / "sweep"
    rc = main(["sweep", "--population", str(pop_file), "--out", str(out), "--plain-progress", "--max-iter", "1000"])
    assert rc == 0
    return out


def _rows(out):
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "subjects").glob("*.json"))}


def test_sweep_writes_rows_summary_and_plot(local_sweep):
    rows = _rows(local_sweep)
    assert sorted(rows) == ["00000.json", "00001.json"]
    # each subject is a row: a design, or the reason it has none (a failure never stops the sweep)
    assert all((r["status"] == "ok" and r["design"]["schema"] == "exodesign.design/1")
               or (r["status"] != "ok" and r["reason"] and r["design"] is None) for r in rows.values())
    assert any(r["status"] == "ok" for r in rows.values())
    text = (local_sweep / "summary.csv").read_text().splitlines()
    assert text[1].startswith("index,subject_id,sex,stature_mm") and len(text) == 4
    assert (local_sweep / "population.png").read_bytes()[:4] == b"\x89PNG"
    assert rows["00001.json"]["subject_id"] == "b2" and rows["00001.json"]["lower_thigh_circumference_mm"] == 420


def test_sweep_resumes_and_refuses_foreign_folders(local_sweep, pop_file, capsys, tmp_path):
    args = ["sweep", "--population", str(pop_file), "--out", str(local_sweep), "--plain-progress", "--max-iter", "1000"]
    before = _rows(local_sweep)
    assert main(args) == 0
    assert "(0 now, 2 resumed)" in capsys.readouterr().out and _rows(local_sweep) == before
    (local_sweep / "subjects" / "00001.json").unlink()  # as if the run had stopped before this subject
    assert main(args) == 0
    assert "(1 now, 1 resumed)" in capsys.readouterr().out
    again = _rows(local_sweep)["00001.json"]
    assert again["design"]["profile"] == before["00001.json"]["design"]["profile"]  # seeded by its index
    assert main(args[:-2] + ["--max-iter", "200"]) == 2
    assert "holds a sweep with another sizing options" in capsys.readouterr().err
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("my notes")
    assert main(["sweep", "--population", str(pop_file), "--out", str(other)]) == 2
    assert "holds files that are not this tool's (notes.txt)" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "my notes"


def test_dask_cluster_gives_the_same_designs(local_sweep, pop_file, tmp_path):
    distributed = pytest.importorskip("distributed")
    from exodesign.population.executor import DaskExecutor

    pop = load_population(str(pop_file))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        ex = DaskExecutor(cl.scheduler_address)
        try:
            res = run_sweep(pop, [0, 1], tmp_path / "dask", ex, max_iter=1000)
        finally:
            ex.close()
    local = _rows(local_sweep)
    for r in res.rows:
        ref = local[f"{r['index']:05d}.json"]
        assert (r["status"], r["reason"]) == (ref["status"], ref["reason"])  # a failure is the same failure
        if r["status"] == "ok":
            assert r["design"]["profile"] == ref["design"]["profile"]
            assert r["design"]["attachment"] == ref["design"]["attachment"]


def test_an_unreachable_scheduler_is_one_line_naming_it():
    pytest.importorskip("distributed")
    with pytest.raises(InputError, match=r"--scheduler tcp://127.0.0.1:9: cannot reach a Dask scheduler"):
        with open_executor(scheduler="tcp://127.0.0.1:9"):
            pass


def test_a_scheduler_without_dask_names_the_extra():
    try:
        import distributed  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("dask is installed: the unreachable-scheduler test covers --scheduler")
    with pytest.raises(InputError, match=r"--scheduler tcp://127.0.0.1:9: dask is not installed; pip install 'exodesign\[dask\]'"):
        with open_executor(scheduler="tcp://127.0.0.1:9"):
            pass


def test_executors_refuse_bad_arguments():
    with pytest.raises(InputError, match=r"--workers = 0 is outside the valid range \[1, 512\]"):
        LocalExecutor(0)
    with pytest.raises(InputError, match=r"--workers = 2.0 must be an integer"):
        LocalExecutor(2.0)
    assert list(LocalExecutor(1).run(abs, [("a", -2), ("b", 3)])) == [("a", 2), ("b", 3)]


def test_cli_bad_population_input(tmp_path, capsys):
    f = tmp_path / "p.csv"
    f.write_text(HEAD.replace("mass_kg,", "") + "F,a1,1620,452,600,395,365\n")
    assert main(["sweep", "--population", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "missing column(s) ['mass_kg']" in capsys.readouterr().err
    assert main(["sweep", "--sample", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--sample = 0 gives an empty sample" in capsys.readouterr().err
    assert main(["sizes", "--max-sizes", "0", "--out", str(tmp_path / "s")]) == 2
    assert "--max-sizes = 0 is outside the valid range [1, 12]" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "s").exists()


# ---------------------------------------------------------------------------- the size chart
@pytest.fixture(scope="module")
def chart_dir(pop_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("sizes") / "sizes"
    rc = main(["sizes", "--population", str(pop_file), "--max-sizes", "2", "--grid-stature", "1", "--grid-girth", "1",
               "--target-assist", "0", "--folds", "2", "--max-iter", "1000", "--slack", "2", "--out", str(out)])
    assert rc == 0
    return out


def test_chart_api_agrees_with_exodesign_check(chart_dir, tmp_path, capsys):
    import exodesign

    chart = exodesign.sizes.load_chart(chart_dir / "chart.json")
    assert 1 <= len(chart.names) <= 2 and (chart_dir / "chart.png").exists()
    for pdata in ({"sex": "F", "stature_mm": 1620, "lower_thigh_circumference_mm": 395},
                  {"sex": "M", "stature_mm": 1790, "lower_thigh_circumference_mm": 420, "mass_kg": 82}):
        p = person_from_measures(pdata)
        name = chart.assign(p)
        assert chart.design(name).name == name
        f = tmp_path / "p.json"
        f.write_text(json.dumps(pdata))
        rc = main(["check", str(chart_dir / f"{name}.json"), "--measures", str(f)])
        capsys.readouterr()
        assert chart.serves(p) == (rc == 0)
    # and a leg far outside every size's window (the slimmest and the largest of the survey's range): the
    # chart must say "not served" exactly where exodesign check fails, so the comparison can fail both ways
    outcomes = []
    for pdata in ({"sex": "F", "stature_mm": 1620, "lower_thigh_circumference_mm": 300, "thigh_circumference_mm": 450,
                   "calf_circumference_mm": 290},
                  {"sex": "M", "stature_mm": 1790, "lower_thigh_circumference_mm": 590, "thigh_circumference_mm": 860,
                   "calf_circumference_mm": 510, "mass_kg": 140}):
        p = person_from_measures(pdata)
        f = tmp_path / "p.json"
        f.write_text(json.dumps(pdata))
        rc = main(["check", str(chart_dir / f"{chart.assign(p)}.json"), "--measures", str(f)])
        capsys.readouterr()
        assert rc in (0, 1) and chart.serves(p) == (rc == 0)
        outcomes.append(rc)
    assert 1 in outcomes  # at least one of the two is not served
    with pytest.raises(InputError, match=r"size = 'XL' is not one of"):
        chart.design("XL")
    rec = json.loads((chart_dir / "chart.json").read_text())
    cov = rec["coverage"]
    assert cov["k"] == [1, 2, 3, 4, 5, 6] and all(0 <= v <= 1 for v in cov["cross_validated"])
    # the prototypes were sized 2 mm inside the protrusion limit (their dense check, in the record)
    assert rec["sizing"]["prototype_slack_m"] == 0.002
    for name in chart.names:
        assert chart.design(name).metrics["max_protrusion_m"] <= 0.048 + 5e-4


def test_chart_refuses_to_overwrite_and_bad_files(chart_dir, tmp_path, pop_file, capsys):
    assert main(["sizes", "--population", str(pop_file), "--max-sizes", "2", "--out", str(chart_dir)]) == 2
    assert f"{chart_dir} holds files of an earlier run (chart.json" in capsys.readouterr().err
    (tmp_path / "c.json").write_text(json.dumps({"schema": "nope"}))
    with pytest.raises(InputError, match="schema is not 'exodesign.size_chart/1'"):
        load_chart(tmp_path / "c.json")
    with pytest.raises(InputError, match="does not exist"):
        load_chart(tmp_path / "none.json")


def test_tables_have_no_silent_nan():
    from exodesign.population.tables import rows_to_csv

    text = rows_to_csv([{"a": 1.5, "b": float("nan")}, {"a": None, "c": "x"}], comments=["units: none"])
    assert text == "# units: none\na,b,c\n1.5,,\n,,x\n"


def test_parquet_round_trip():
    pq = pytest.importorskip("pyarrow.parquet")
    import io

    from exodesign.population.tables import rows_to_parquet

    t = pq.read_table(io.BytesIO(rows_to_parquet([{"a": 1.5, "s": "ok"}, {"a": 2.0, "s": None}])))
    assert t.column("a").to_pylist() == [1.5, 2.0] and t.column("s").to_pylist() == ["ok", None]


def test_sweep_writes_parquet_when_pyarrow_is_there(local_sweep):
    pq = pytest.importorskip("pyarrow.parquet")
    t = pq.read_table(local_sweep / "summary.parquet")
    assert t.num_rows == 2 and t.column("subject_id").to_pylist() == ["a1", "b2"]


def test_write_chart_checks_every_path_first_and_refuses_nan(chart_dir, tmp_path):
    """``write_chart`` (the library's, also used by notebook 10): an existing file of the set is refused
    before anything is written (all or nothing), ``force`` replaces them, and a non-finite figure in the
    record is refused rather than written as ``NaN``."""
    from exodesign.design import load_design
    from exodesign.population.sizes import ChartBuild, write_chart

    rec = json.loads((chart_dir / "chart.json").read_text())
    designs = {s["name"]: load_design(chart_dir / s["design"]) for s in rec["sizes"]}
    build = ChartBuild(rec, designs, np.zeros((1, 1), bool), [], np.zeros((1, 2)))
    out = tmp_path / "c"
    out.mkdir()
    (out / "chart.json").write_text("mine")
    with pytest.raises(InputError, match=r"c/chart\.json exists; pass force=True"):
        write_chart(build, out)
    assert sorted(p.name for p in out.iterdir()) == ["chart.json"] and (out / "chart.json").read_text() == "mine"
    written = write_chart(build, out, force=True)
    assert sorted(p.name for p in written) == sorted(p.name for p in out.iterdir())
    assert load_chart(out / "chart.json").names == tuple(designs)
    bad = ChartBuild(dict(rec, coverage=dict(rec["coverage"], in_sample=[float("nan")])), designs, build.served, [],
                     build.points_m)
    with pytest.raises(InputError, match="non-finite"):
        write_chart(bad, tmp_path / "d")
    assert not (tmp_path / "d").exists()


def _brute_band_rule(g, served, n_bands):
    """Most people served by any rule "contiguous girth bands (at most n_bands), any size per band"."""
    u = np.unique(g)
    best = 0
    for nc in range(n_bands):
        for cuts in itertools.combinations(range(1, u.size), nc):  # a cut before distinct value u[c]
            band = np.searchsorted(u[list(cuts)], g, side="right")
            for sizes in itertools.product(range(served.shape[1]), repeat=nc + 1):
                best = max(best, int(served[np.arange(g.size), np.asarray(sizes)[band]].sum()))
    return best


def test_girth_bands_are_the_brute_force_optimum(rng):
    from exodesign.population.sizes import girth_band_edges

    for trial in range(12):
        n, k, nb = 9, 3, 1 + trial % 3
        g = 0.30 + 0.01 * rng.integers(0, 7, n)  # repeated girths: one band each
        served = rng.random((n, k)) < 0.45
        edges = girth_band_edges(g, served, nb)
        assert len(edges) <= nb - 1 and np.all(np.diff(edges) > 0)
        rule = tape_rule(np.full(n, 1.7), g, served, n_stature=1, n_girth=nb)
        got = int(served[np.arange(n), rule.assign(np.full(n, 1.7), g)].sum())
        assert got == _brute_band_rule(g, served, nb)
    with pytest.raises(InputError, match=r"n_bands = 0 must be >= 1"):
        girth_band_edges(g, served, 0)


def test_girth_bands_find_the_window_hand_over():
    # two chains serving girth windows 320-410 and 400-500 mm: the edge falls in the middle of the
    # 400-410 overlap, where tercile bands (the old rule) would not put one
    g = np.linspace(0.32, 0.50, 181)
    served = np.c_[g <= 0.410 + 1e-9, g >= 0.400 - 1e-9]
    rule = tape_rule(np.full(g.size, 1.7), g, served)
    assert rule.table.shape == (1, 2) and rule.girth_edges_m[1] == pytest.approx(0.405, abs=1e-9)
    assert served[np.arange(g.size), rule.assign(np.full(g.size, 1.7), g)].all()


def test_unserved_reasons_name_the_check_no_candidate_passes():
    from exodesign.population.sizes import unserved_reasons
    from exodesign.population.sizing_task import serves_mask

    lim = dict(margin_m=0.010, protrusion_max_m=0.050, target_assist=0.15)
    # person x candidate: (clearance, protrusion, assistance)
    q = np.array([[(0.012, 0.045, 0.30), (0.005, 0.040, 0.30)],    # served by the first
                  [(0.004, 0.040, 0.30), (0.009, 0.039, 0.30)],    # too large for both (9 mm < 9.5 mm)
                  [(0.025, 0.055, 0.30), (0.004, 0.045, 0.30)],    # the one that clears stands out: too slim
                  [(0.012, 0.045, 0.12), (0.020, 0.052, 0.40)],    # the one within both gives too little
                  [(0.0096, 0.0504, 0.15), (0.0, 0.0, 0.0)]])      # on the 0.5 mm tolerance and the target
    why = unserved_reasons(q[..., 0], q[..., 1], q[..., 2], **lim)
    assert list(why) == ["", "clearance", "protrusion", "assist", ""]
    # served exactly when some candidate passes all three (an independent count over random figures)
    rng = np.random.default_rng(5)
    q = np.stack([rng.uniform(0, 0.03, (200, 4)), rng.uniform(0.03, 0.07, (200, 4)), rng.uniform(0, 0.4, (200, 4))], -1)
    why = unserved_reasons(q[..., 0], q[..., 1], q[..., 2], **lim)
    ok = serves_mask(q[..., 0], q[..., 1], q[..., 2], **lim).any(axis=1)
    assert np.array_equal(why == "", ok) and set(why[~ok]) <= {"clearance", "protrusion", "assist"}
    for i in np.where(~ok)[0]:
        c, p, a = q[i, :, 0] >= 0.0095, q[i, :, 1] <= 0.0505, q[i, :, 2] >= 0.15
        expect = "clearance" if not c.any() else "protrusion" if not (c & p).any() else "assist"
        assert why[i] == expect


def test_prototypes_span_the_girths_with_their_measures(tmp_path):
    from exodesign.population.sizes import prototype_people

    # 201 women, lower-thigh girth 300-500 mm in 1 mm steps (1 % / 99 % quantiles: 302 and 498 mm), the
    # other measures exact lines of stature and girth: the prototypes must sit at the centres of four
    # equal bands of 302-498 mm (326.5, 375.5, 424.5, 473.5) and carry the lines' values
    g = np.arange(300, 501)
    h = 1500 + (g * 37) % 300  # statures spread, not tied to girth
    lines = {"mass_kg": lambda h, g: -40 + 0.03 * h + 0.15 * g, "thigh_circumference_mm": lambda h, g: 60 + 1.3 * g,
             "calf_circumference_mm": lambda h, g: 100 + 0.05 * h + 0.5 * g,
             "knee_height_mid_patella_mm": lambda h, g: 0.28 * h}
    rows = [f"F,p{i},{hi},{lines['mass_kg'](hi, gi):.3f},{lines['knee_height_mid_patella_mm'](hi, gi):.3f},"
            f"{lines['thigh_circumference_mm'](hi, gi):.3f},{gi},{lines['calf_circumference_mm'](hi, gi):.3f}"
            for i, (hi, gi) in enumerate(zip(h, g))]
    f = tmp_path / "pop.csv"
    f.write_text(HEAD + "\n".join(rows) + "\n")
    protos = prototype_people(load_population(str(f)), n_stature=1, n_girth=4)
    assert [p.measure("lower_thigh_circumference_mm") for p in protos] == [326, 376, 424, 474]  # round half even
    hq = round(float(np.median(h)))
    for p in protos:
        gp = p.measure("lower_thigh_circumference_mm")
        assert p.sex == "F" and p.measure("stature_mm") == hq
        for c, fn in lines.items():
            assert p.measure(c) == pytest.approx(fn(hq, gp), abs=0.051 if c == "mass_kg" else 0.51), c


def test_girth_bands_edges_alone_are_optimal_for_one_size_one_person_and_spare_bands(rng):
    """The edges by themselves (each band then takes its best size) reach the brute-force optimum, with no
    empty band and no more bands than needed, also for one size, one person, all-unserved people and more
    bands allowed than there are distinct girths."""
    from exodesign.population.sizes import girth_band_edges

    cases = [(1, 1, 3), (5, 1, 4), (6, 2, 5), (7, 3, 6), (4, 2, 1)]
    for trial in range(30):
        n, k, nb = cases[trial % len(cases)]
        g = 0.30 + 0.01 * rng.integers(0, 3, n)  # at most 3 distinct girths, often fewer than nb
        served = rng.random((n, k)) < (0.0 if trial % 7 == 3 else 0.5)
        edges = girth_band_edges(g, served, nb)
        band = np.searchsorted(edges, g, side="right")
        got = sum(int(served[band == b].sum(axis=0).max()) for b in range(edges.size + 1) if (band == b).any())
        best = _brute_band_rule(g, served, nb)
        assert got == best
        assert all((band == b).any() for b in range(edges.size + 1))  # no empty band
        assert edges.size + 1 <= min(nb, np.unique(g).size)
        # fewest bands: no rule with fewer bands reaches the optimum
        assert edges.size == 0 or _brute_band_rule(g, served, edges.size) < best


def test_prototype_grid_sizes_are_checked(pop_file):
    from exodesign.checks import InputTypeError
    from exodesign.population.sizes import prototype_people

    pop = load_population(str(pop_file))
    with pytest.raises(InputError, match=r"n_girth = 0 is outside the valid range \[1, 64\]"):
        prototype_people(pop, 1, 0)
    with pytest.raises(InputTypeError, match=r"n_girth must be an integer in \[1, 64\], got 2.5"):
        prototype_people(pop, 1, 2.5)  # np.arange(2.5) would have made 3 girths
    with pytest.raises(InputTypeError, match=r"n_stature must be an integer in \[1, 64\], got True"):
        prototype_people(pop, True, 2)


def test_chart_records_each_prototypes_tissue_measures(chart_dir, pop_file):
    """chart.json names the person each size was sized for with the tissue model's inputs (not only the
    Subject's stature and mass): rebuilt from them, the prototype is the one prototype_people made."""
    from exodesign.population.sizes import prototype_people

    rec = json.loads((chart_dir / "chart.json").read_text())
    protos = {p.subject_id: p for p in prototype_people(load_population(str(pop_file)), 1, 1)}
    assert rec["sizes"]
    for size in rec["sizes"]:
        got, want = size["prototype"], protos[size["prototype"]["subject_id"]]
        assert got["height_m"] == pytest.approx(want.stature_m) and got["mass_kg"] == pytest.approx(want.mass_kg)
        for c in ("lower_thigh_circumference_mm", "thigh_circumference_mm", "calf_circumference_mm",
                  "knee_height_mid_patella_mm"):
            assert got[c] == pytest.approx(want.measure(c), abs=1e-6), c
    assert "knee height in mm" in rec["units"]["prototype"]
    assert rec["sample"]["prototype_lines"] == {"F": "ansur2", "M": "ansur2"}  # one person per sex


def test_prototypes_of_a_sex_with_few_people_take_the_survey_lines(tmp_path):
    """Three women: lines fitted through them are exact and extrapolate (the slimmest prototype came out
    at 102 kg with a 748 mm thigh, the largest at 46 kg); with fewer than PROTOTYPE_LINE_MIN_PEOPLE of a
    sex the survey's women give the measures, which grow with the girth as people's do."""
    from exodesign.population.anthropometry import survey_table
    from exodesign.population.sizes import prototype_line_source, prototype_people

    f = tmp_path / "few.csv"
    f.write_text(HEAD + "F,a1,1550,55.0,430,560,360,340\nF,a2,1720,75.0,470,640,430,380\nF,a3,1650,90.0,450,700,380,400\n")
    pop = load_population(str(f))
    assert prototype_line_source(pop) == {"F": "ansur2"}
    protos = prototype_people(pop, 1, 4)
    g = [p.measure("lower_thigh_circumference_mm") for p in protos]
    assert g == sorted(g) and len(g) == 4
    for c in ("mass_kg", "thigh_circumference_mm", "calf_circumference_mm"):
        v = [p.measure(c) for p in protos]
        assert np.all(np.diff(v) > 0), (c, v)
    # the survey women's plane by the normal equations (not lstsq), at each prototype's stature and girth
    sex, _, cols = survey_table()
    w = sex == "F"
    X = np.c_[np.ones(w.sum()), cols["stature_mm"][w], cols["lower_thigh_circumference_mm"][w]]
    for c in ("mass_kg", "thigh_circumference_mm", "knee_height_mid_patella_mm"):
        beta = np.linalg.solve(X.T @ X, X.T @ cols[c][w])
        for p in protos:
            want = beta @ (1.0, p.measure("stature_mm"), p.measure("lower_thigh_circumference_mm"))
            assert p.measure(c) == pytest.approx(want, abs=0.051 if c == "mass_kg" else 0.51), c


def test_unserved_png_draws_every_reason_and_a_candidate_that_serves_nobody():
    from exodesign.plots import unserved_png

    g = np.array([340.0, 380.0, 420.0, 470.0, 520.0])
    bmi = np.array([19.0, 23.0, 26.0, 31.0, 38.0])
    why = np.array(["protrusion", "", "", "assist", "clearance"], dtype=object)
    png = unserved_png(g, bmi, why, [(350.0, 430.0), (np.nan, np.nan)], ["size-1", "nobody"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
