"""Population commands: bad input as a user meets it (a subprocess: exit 2, one line naming the argument,
no file touched), progress bars with and without tqdm/rich, the sizing defaults the commands pass on."""

import inspect
import io
import re
import subprocess
import sys

import pytest

from exodesign.cli import build_parser, main
from exodesign.population.progress import bar_backend, progress_bar, stage_progress

HEAD = ("sex,subject_id,stature_mm,mass_kg,knee_height_mid_patella_mm,thigh_circumference_mm,"
        "lower_thigh_circumference_mm,calf_circumference_mm\n")
ROW = "F,a1,1620,61.0,452,600,395,365\n"


def snapshot(root):
    """Every file below ``root`` with its bytes (folders as None)."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def _population_file(ws, name, text):
    (ws / name).write_text(text)
    return str(ws / name)


def _foreign_folder(ws, layout):
    out = ws / "resume"
    for rel, text in layout.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)
    return str(out)


def _manifest(argv):
    """The manifest ``exodesign sweep argv`` writes (from the library's own plan of that run)."""
    import json

    from exodesign.cli.population import _selection, _sizing_opts
    from exodesign.population.sizing_task import sizing_options
    from exodesign.population.sweep import sweep_plan

    args = build_parser().parse_args(argv)
    pop, idx = _selection(args)
    manifest, _ = sweep_plan("/nonexistent/exodesign-test", pop, idx, sizing_options(**_sizing_opts(args)))
    return json.dumps(manifest)


#: (id, command line with {ws} for the work folder, setup(ws) -> extra substitutions, expected one-line error)
BAD = [
    ("empty sample", ["sweep", "--sample", "0", "--out", "{ws}/o"], None,
     r"--sample = 0 gives an empty sample; it must be >= 1"),
    ("empty sample, sizes", ["sizes", "--max-sizes", "2", "--sample", "0", "--out", "{ws}/s"], None,
     r"--sample = 0 gives an empty sample; it must be >= 1"),
    ("nobody selected", ["sweep", "--sex", "F", "--stature-range", "1.95", "1.99", "--out", "{ws}/o"], None,
     r"--stature-range 1.95 1.99 m: nobody of the selection has a stature in it"),
    ("not an integer", ["sweep", "--sample", "2.5", "--out", "{ws}/o"], None,
     r"argument --sample: invalid int value: '2.5'"),
    ("K = 0", ["sizes", "--max-sizes", "0", "--out", "{ws}/s"], None,
     r"--max-sizes = 0 is outside the valid range \[1, 12\]"),
    ("K = -1", ["sizes", "--max-sizes", "-1", "--out", "{ws}/s"], None,
     r"--max-sizes = -1 is outside the valid range \[1, 12\]"),
    ("no prototype girths", ["sizes", "--max-sizes", "2", "--grid-girth", "0", "--out", "{ws}/s"], None,
     r"--grid-girth = 0 is outside the valid range \[1, 6\]"),
    ("reversed range", ["sweep", "--stature-range", "1.9", "1.7", "--out", "{ws}/o"], None,
     r"--stature-range 1.9 1.7: the range is reversed or empty \(lo must be < hi\) \[m\]"),
    ("empty range", ["sizes", "--max-sizes", "2", "--stature-range", "1.7", "1.7", "--out", "{ws}/s"], None,
     r"--stature-range 1.7 1.7: the range is reversed or empty"),
    ("missing column", ["sweep", "--population", "{pop}", "--out", "{ws}/o"],
     lambda ws: {"pop": _population_file(ws, "p.csv", HEAD.replace("mass_kg,", "") + "F,a1,1620,452,600,395,365\n")},
     r"--population .*p\.csv: missing column\(s\) \['mass_kg'\]"),
    ("non-numeric value", ["sizes", "--max-sizes", "1", "--population", "{pop}", "--out", "{ws}/s"],
     lambda ws: {"pop": _population_file(ws, "p.csv", HEAD + ROW + "M,b2,1790,heavy,500,640,420,400\n")},
     r"--population .*p\.csv, line 3: mass_kg = 'heavy' is not a number"),
    ("non-finite value", ["sweep", "--population", "{pop}", "--out", "{ws}/o"],
     lambda ws: {"pop": _population_file(ws, "p.csv", HEAD + "M,b2,1790,82,500,640,nan,400\n")},
     r"line 2: lower_thigh_circumference_mm = 'nan' is not a finite number"),
    ("no subjects", ["sweep", "--population", "{pop}", "--out", "{ws}/o"],
     lambda ws: {"pop": _population_file(ws, "p.csv", "# only a header\n" + HEAD)},
     r"--population .*p\.csv: the file has no subjects"),
    ("no such file", ["sweep", "--population", "{ws}/none.csv", "--out", "{ws}/o"], None,
     r"--population: file \(or 'ansur2'\) .*none\.csv.* does not exist"),
    ("foreign file in the resume folder", ["sweep", "--sample", "2", "--out", "{out}"],
     lambda ws: {"out": _foreign_folder(ws, {"notes.txt": "mine"})},
     r"--out .*resume holds files that are not this tool's \(notes\.txt\); choose a new or empty folder"),
    ("foreign manifest", ["sweep", "--sample", "2", "--out", "{out}"],
     lambda ws: {"out": _foreign_folder(ws, {"sweep.json": '{"schema": "someone-else/1"}'})},
     r"--out .*resume: sweep\.json is not an exodesign\.sweep/1 manifest"),
    ("foreign row file", ["sweep", "--sample", "2", "--out", "{out}"],
     lambda ws: {"out": _foreign_folder(ws, {"sweep.json": _manifest(["sweep", "--sample", "2"]),
                                             "subjects/mine.json": "{}"})},
     r"--out .*resume: subjects/mine\.json is not this tool's file"),
    ("row of another sweep", ["sweep", "--sample", "2", "--out", "{out}"],
     lambda ws: {"out": _foreign_folder(ws, {"sweep.json": _manifest(["sweep", "--sample", "2"]),
                                             "subjects/00007.json": '{"index": 7}'})},
     r"--out .*resume: subjects/00007\.json is not a row of this sweep"),
    ("output folder is a file", ["sweep", "--sample", "2", "--out", "{out}"],
     lambda ws: {"out": _population_file(ws, "afile", "not a folder")},
     r"--out .*afile is a file, not a folder"),
]


@pytest.mark.parametrize("argv, setup, match", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_population_input_exit_2_one_line_nothing_touched(tmp_path, argv, setup, match):
    subs = {"ws": str(tmp_path)}
    if setup is not None:
        subs.update(setup(tmp_path))
    before = snapshot(tmp_path)
    args = [re.sub(r"\{(\w+)\}", lambda m: subs[m.group(1)], a) for a in argv]
    r = subprocess.run([sys.executable, "-m", "exodesign.cli", *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert re.search(match, r.stderr), r.stderr
    assert snapshot(tmp_path) == before


def test_a_bad_output_is_found_before_the_measures_are_read(tmp_path):
    """``fit --measures``: the output locations are checked first (as with --height); neither CasADi nor the
    population package is imported for a bad --out, and a bad measures file next to it is not reached."""
    person = tmp_path / "p.json"
    person.write_text('{"sex": "F", "stature_mm": 99999}')  # out of range: would be the error if read first
    (tmp_path / "afile").write_text("x")
    before = snapshot(tmp_path)
    code = ("import sys; from exodesign.cli import main; rc = main(sys.argv[1:]); "
            "print(sorted(m for m in ('casadi', 'exodesign.population') if m in sys.modules)); sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code, "fit", "--measures", str(person), "--out", str(tmp_path / "afile"),
                        "--no-cad"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and re.search(r"afile is a file, but .* needs a folder there|afile is a file, but "
                                                   r"a folder is expected there", r.stderr), r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
    assert snapshot(tmp_path) == before
    # with a good --out the measures are read, and their error is the one reported
    r = subprocess.run([sys.executable, "-m", "exodesign.cli", "fit", "--measures", str(person), "--out",
                        str(tmp_path / "d"), "--no-cad"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "stature_mm = 99999" in r.stderr, r.stderr
    assert not (tmp_path / "d").exists()


# ---------------------------------------------------------------------------- defaults passed on
def test_max_iter_default_is_the_optimizers(tmp_path, monkeypatch, capsys):
    """``--max-iter`` defaults to ``optimize_design``'s own default, read from its signature, and that is
    what reaches the optimizer."""
    from exodesign.cli.population import _sizing_opts
    from exodesign.optimize import optimize_design
    import exodesign.population.sizing_task as task

    default = inspect.signature(optimize_design).parameters["max_iter"].default
    for argv in (["sweep"], ["sizes", "--max-sizes", "2"]):
        args = build_parser().parse_args(argv)
        assert args.max_iter is None and _sizing_opts(args)["max_iter"] == default
    assert _sizing_opts(build_parser().parse_args(["sweep", "--max-iter", "77"]))["max_iter"] == 77
    seen = []

    def recording(subject, **kw):  # stands in for IPOPT: records what the sweep passed, then refuses
        seen.append(kw["max_iter"])
        raise task.InputError("recorded")

    monkeypatch.setattr(task, "optimize_design", recording)
    pop = tmp_path / "p.csv"
    pop.write_text(HEAD + ROW)
    assert main(["sweep", "--population", str(pop), "--out", str(tmp_path / "o"), "--plain-progress"]) == 0
    assert seen == [default] and "subject 0 (a1): bad input: recorded" in capsys.readouterr().out


# ---------------------------------------------------------------------------- progress
def _block(monkeypatch, *names):
    for n in names:
        monkeypatch.setitem(sys.modules, n, None)  # import raises ImportError, as when not installed


def test_plain_progress_without_tqdm_or_rich(monkeypatch):
    _block(monkeypatch, "tqdm", "rich")
    assert bar_backend() == "plain"
    s = io.StringIO()
    cb = stage_progress(stream=s)
    cb("size prototypes", 1, 2)
    cb("size prototypes", 2, 2)
    cb("check sample", 1, 1)
    cb.close()
    lines = s.getvalue().splitlines()
    assert [ln.split(",")[0] for ln in lines] == ["size prototypes: 1/2 (50 %)", "size prototypes: 2/2 (100 %)",
                                                  "check sample: 1/1 (100 %)"]
    s = io.StringIO()
    bar = progress_bar("sweep", 2, stream=s)
    bar(1, 2, {"status": "infeasible"})
    bar(2, 2, {"status": "ok"})
    assert s.getvalue().splitlines()[-1].startswith("sweep: 2/2 (100 %), 1 failed")


def test_tqdm_bar_when_installed(monkeypatch):
    pytest.importorskip("tqdm")
    s = io.StringIO()
    bar = progress_bar("sweep", 3, stream=s)
    assert bar.backend == "tqdm"
    for k in (1, 2, 3):
        bar(k, 3, {"status": "ok" if k < 3 else "error"})
    bar.close()
    assert re.search(r"sweep: 100%\|.*\| 3/3 .*failed=1", s.getvalue()), s.getvalue()
    assert bar_backend(plain=True) == "plain"


def test_rich_bar_without_tqdm(monkeypatch):
    pytest.importorskip("rich")
    _block(monkeypatch, "tqdm")
    s = io.StringIO()
    cb = stage_progress(stream=s)
    cb("check sample", 2, 4)
    cb("check sample", 4, 4)
    cb.close()
    assert bar_backend() == "rich"
    assert re.search(r"check sample .*4/4 0 failed", s.getvalue()), s.getvalue()


def test_sizes_shows_a_bar_per_stage_and_counts_a_failed_prototype(tmp_path):
    """``exodesign sizes`` draws its stages with the bar (here the plain fallback, as without tqdm and rich),
    and a prototype the optimizer could not size is counted as failed on it. A 25 mm clearance margin with a
    15 mm protrusion limit (the prototypes' 5 mm slack included) cannot hold (the chain's outer surface is
    farther from the skin than its inner one), so the one prototype of a one-person, one-sex population
    fails (10 IPOPT iterations per start keep it quick) and the run is infeasible: exit 1, one line
    naming the constraint, the bar's "1 failed", and no output folder. (Two people: a chart's
    cross-validation needs at least two, see the next test.)"""
    pop = tmp_path / "p.csv"
    pop.write_text(HEAD + ROW + "F,a2,1650,63.0,460,610,400,370\n")
    r = subprocess.run([sys.executable, "-m", "exodesign.cli", "sizes", "--population", str(pop), "--max-sizes", "1",
                        "--grid-stature", "1", "--grid-girth", "1", "--sex", "F", "--folds", "2", "--max-iter", "10",
                        "--margin", "0.02", "--protrusion", "0.02",
                        "--plain-progress", "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr
    assert ", 1 prototypes, on " in r.stdout, r.stdout  # one sex in the file: one prototype, not two
    lines = r.stderr.splitlines()
    assert lines[0].startswith("size prototypes: 1/1 (100 %), 1 failed"), r.stderr
    assert len(lines) == 2 and re.match(r"exodesign: infeasible: none of the 1 prototypes could be sized: .*"
                                        r"\(constraint: \w+\)$", lines[1]), r.stderr
    assert not (tmp_path / "s").exists()


def test_sizes_of_one_person_is_bad_input(tmp_path):
    """A chart's cross-validation chooses on some people and counts on others: a one-person selection is
    bad input naming --sample (it was an internal error, an empty training fold), before any sizing."""
    pop = tmp_path / "p.csv"
    pop.write_text(HEAD + ROW)
    r = subprocess.run([sys.executable, "-m", "exodesign.cli", "sizes", "--population", str(pop), "--max-sizes", "1",
                        "--plain-progress", "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1] == ("exodesign: error: --sample: the selection has 1 person; a size chart's "
                                                 "cross-validation needs at least 2")
    assert not (tmp_path / "s").exists()


def test_sizes_grid_defaults_are_the_librarys_and_in_the_help(capsys):
    """`exodesign sizes --help` states the prototype grid's defaults and range, and they are those of
    build_chart / prototype_people (a user running the library gets the chart the command makes)."""
    from exodesign.population.sizes import build_chart, prototype_people, size_prototypes

    with pytest.raises(SystemExit):
        main(["sizes", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "prototype statures per sex, 1-6 (default 1" in text
    assert "prototype lower-thigh girths per sex, 1-6, at the centres of equal-width bands" in text
    assert "(default 4)" in text
    for fn in (build_chart, prototype_people, size_prototypes):
        p = inspect.signature(fn).parameters
        assert (p["n_stature"].default, p["n_girth"].default) == (1, 4), fn.__name__
