"""The split of ``evaluate_design`` into a design-only part (:class:`DesignGeometry`) and a tissue part,
and the size chart's batched ``check_matrix``: the same numbers, bit for bit.

The reference is stored: ``tests/data/evaluate_reference.json`` holds every figure of
``evaluate_design`` for 4 designs x 6 people, computed with the code before the split (main at
0e8fa80, the function unchanged since), as float hex strings and, for the per-angle arrays, the
SHA-256 of their bytes. ``python tests/test_sizing_geometry.py --write OUT`` writes the same record
from the code installed (it was run once on 0e8fa80; rerunning it on new code proves nothing).
"""

import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from exodesign.checks import InputError

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parent.parent


def _designs():
    from exodesign.design import load_design
    from exodesign.routing import Attachment

    paper = load_design(ROOT / "designs" / "exo-muscle-paper.json")
    a = paper.attachment
    moved = paper.replace(name="moved", attachment=Attachment(a.c1 + 0.004, a.c2 + 0.003, a.c3, a.c4 + 0.005))
    return [paper, moved] + [load_design(DATA / "fits" / f) for f in ("exo-162cm-M.json", "exo-200cm-M.json")]


#: people: (label, measures) -- two built from stature, four survey subjects (indices into ansur2)
PEOPLE = (("1.50 m F", {"sex": "F", "stature_mm": 1500, "mass_kg": 56.25}),
          ("1.89 m M", {"sex": "M", "stature_mm": 1890, "mass_kg": 100.0}))
SURVEY = (17, 905, 2400, 4100)


def _people():
    from exodesign.population.anthropometry import person_from_measures
    from exodesign.population.survey import load_population

    pop = load_population("ansur2")
    return ([(lab, person_from_measures(m)) for lab, m in PEOPLE]
            + [(f"ansur2[{i}]", pop.people[i]) for i in SURVEY])


def _digest(a) -> str:
    a = np.ascontiguousarray(np.asarray(a, dtype=float))
    return hashlib.sha256(a.tobytes()).hexdigest()


def _record(ev) -> dict:
    out = {}
    for f in dataclasses.fields(ev):
        v = getattr(ev, f.name)
        if isinstance(v, np.ndarray):
            out[f.name] = _digest(v)
        elif isinstance(v, float):
            out[f.name] = float(v).hex()
        elif isinstance(v, str):
            out[f.name] = v
    return out


def _evaluate_all():
    from exodesign.sizing.evaluate import evaluate_design

    recs = {}
    for d in _designs():
        for lab, p in _people():
            ev = evaluate_design(d.profile, d.attachment, p.subject(), tissue=p.tissue(), use_shapely=False)
            recs[f"{d.name} / {lab}"] = _record(ev)
    return recs


if __name__ == "__main__" and "--write" in sys.argv:
    out = Path(sys.argv[sys.argv.index("--write") + 1])
    out.write_text(json.dumps({"source": "evaluate_design (use_shapely=False) at exodesign main 0e8fa80, before the "
                               "DesignGeometry split; floats as float.hex, arrays as sha256 of their float64 bytes",
                               "pairs": _evaluate_all()}, indent=1) + "\n")


def test_evaluate_design_is_unchanged_bit_for_bit():
    """Every figure of evaluate_design for 4 designs x 6 people equals the stored record of the code
    before the split (floats exactly, per-angle arrays by the SHA-256 of their bytes)."""
    ref = json.loads((DATA / "evaluate_reference.json").read_text())["pairs"]
    got = _evaluate_all()
    assert sorted(got) == sorted(ref) and len(ref) == 24
    for key in ref:
        assert got[key] == ref[key], key


def test_check_matrix_rows_are_evaluate_design_exactly():
    """The size chart's batched path (geometries once, then per person) gives evaluate_design's
    figures exactly, for 4 designs x 6 people, with the geometries passed and computed inside."""
    from exodesign.population.sizing_task import check_matrix, design_geometries
    from exodesign.sizing.evaluate import evaluate_design

    designs = _designs()
    geoms = design_geometries(designs)
    for lab, p in _people():
        q = check_matrix(designs, p.subject(), p.tissue(), geometries=geoms)
        for d, row in zip(designs, q):
            ev = evaluate_design(d.profile, d.attachment, p.subject(), tissue=p.tissue(), use_shapely=False)
            assert tuple(row) == (ev.min_clearance_m, ev.max_protrusion_m, ev.max_assist_fraction), (d.name, lab)
    assert np.array_equal(check_matrix(designs[:2], p.subject(), p.tissue()), q[:2])
    with pytest.raises(InputError, match=r"geometries: 4 for 2 designs"):
        check_matrix(designs[:2], p.subject(), p.tissue(), geometries=geoms)


def test_polyline_distance_drops_only_repeated_segments(rng):
    """polyline_distance skips the repeats of an identical segment; the distances and nearest primitives
    are those of every segment taken one by one (segment_distance), on random polylines padded with
    runs of repeated points in the middle and at the end."""
    from exodesign.tissue import knee_tissue, polyline_distance, polyline_segments, segment_distance

    tissue = knee_tissue(1.75, "M")
    pts = rng.uniform(-0.08, 0.12, (30, 12, 2))
    pts[:, 4:7] = pts[:, 4:5]  # a run of repeats inside
    pts[:, 9:] = pts[:, 9:10]  # padding at the end
    th = rng.uniform(0.0, np.radians(145.0), 30)
    d, i = polyline_distance(tissue, pts, th, return_index=True)
    each = segment_distance(tissue, pts[:, :-1], pts[:, 1:], th[:, None])  # (30, 11), every segment
    assert np.array_equal(d, each.min(axis=1))
    a, b, row, start = polyline_segments(pts)
    assert len(a) == 30 * (11 - 1 - 1)  # one of the two repeats inside and one of the two at the end go
    assert np.array_equal(start, np.arange(30) * 9) and np.array_equal(row, np.repeat(np.arange(30), 9))
    _, i_each = segment_distance(tissue, pts[np.arange(30), each.argmin(axis=1)],
                                 pts[np.arange(30), each.argmin(axis=1) + 1], th, return_index=True)
    assert np.array_equal(i, i_each)


def test_pruned_minimum_and_maximum_are_the_brute_force_ones(rng):
    """polyline_min_distance and skin_distance_max (the chart's pruned searches) give exactly the
    minimum and maximum of the full distance arrays, over random chains about the knee (some points
    inside the tissue, some rays that miss it, some rays not counted)."""
    from exodesign.tissue import (knee_tissue, polyline_min_distance, polyline_segments, segment_distances,
                                  skin_distance_along, skin_distance_max)

    for trial in range(24):
        tissue = knee_tissue(float(rng.uniform(1.45, 1.95)), "MF"[trial % 2])
        # 20 angles x a wavy chain of 50 points in front of the knee, padded at the end
        th = np.radians(rng.uniform(0.0, 145.0, 20))
        s = np.linspace(-1.0, 1.0, 50)
        x0 = rng.uniform(0.03, 0.08, (20, 1))
        pts = np.stack([x0 + 0.02 * np.sin(5 * s + rng.uniform(0, 6, (20, 1))), 0.09 * s + 0 * x0], axis=-1)
        pts[:, 40:] = pts[:, 40:41]
        a, b, row, start = polyline_segments(pts)
        full = segment_distances(tissue, a, b, th[row]).min()
        assert polyline_min_distance(tissue, a, b, th[row], start) == full
        dirs = rng.normal(size=(len(a), 2))
        valid = rng.random(len(a)) > 0.2
        d = skin_distance_along(tissue, a, dirs, th[row])
        assert np.any(d < 0) or trial  # the first trial's chain dips into the tissue
        want = d[valid & np.isfinite(d)].max()
        assert np.any(~np.isfinite(d)) and skin_distance_max(tissue, a, dirs, th[row], valid) == want
    with pytest.raises(InputError, match=r"a, b \(s, 2\) and theta \(s,\) must agree"):
        polyline_min_distance(tissue, a, b, th, start)
    # the pruning's lower bound needs connected polylines: disconnected segments or a wrong start are refused
    with pytest.raises(InputError, match=r"a, b: segment 0 does not end where segment 1 of its polyline starts"):
        polyline_min_distance(tissue, a[::-1], b, th[row], start)
    with pytest.raises(InputError, match=r"start must rise strictly from 0 below s = "):
        polyline_min_distance(tissue, a, b, th[row], start[::-1])
    with pytest.raises(InputError, match=r"start must rise strictly from 0 below s = "):
        polyline_min_distance(tissue, a, b, th[row], np.r_[start, len(a)])
    with pytest.raises(InputError, match=r"points, directions \(s, 2\), theta and valid \(s,\) must agree"):
        skin_distance_max(tissue, a, dirs, th[row], valid[:3])


def test_pruning_is_exact_at_the_edges(rng):
    """The pruned searches at the edges of their input: a chain formed only at A (every point the
    same, all padding), single segments, points deep inside the tissue, polylines far from it (1 km),
    rays that all miss; the brute-force minimum and maximum exactly; non-finite points refused."""
    from exodesign.tissue import (knee_tissue, polyline_min_distance, polyline_segments, segment_distances,
                                  skin_distance_along, skin_distance_max)

    tissue = knee_tissue(1.40, "F")
    th = np.radians(rng.uniform(0.0, 145.0, 6))
    cases = {"all padding": np.repeat(rng.uniform(-0.05, 0.1, (6, 1, 2)), 10, axis=1),
             "single segment": rng.uniform(-0.05, 0.1, (6, 2, 2)),
             "inside": rng.uniform(-0.02, 0.02, (6, 8, 2)),
             "far": rng.uniform(-1e3, 1e3, (6, 30, 2))}
    for label, pts in cases.items():
        a, b, row, start = polyline_segments(pts)
        want = segment_distances(tissue, pts[:, :-1], pts[:, 1:], th[:, None]).min()
        assert polyline_min_distance(tissue, a, b, th[row], start) == want, label
    assert len(polyline_segments(cases["all padding"])[0]) == 6  # one zero-length segment per chain
    assert polyline_min_distance(tissue, *polyline_segments(cases["inside"])[:2],
                                 th[polyline_segments(cases["inside"])[2]], np.arange(6) * 7) < 0
    p = np.tile([[1.0, 0.0]], (9, 1))  # 1 m in front, looking away: every ray misses
    assert np.all(np.isinf(skin_distance_along(tissue, p, p, np.zeros(9))))
    assert skin_distance_max(tissue, p, p, np.zeros(9), np.ones(9, bool)) == -np.inf
    bad = cases["single segment"].copy()
    bad[2, 1, 0] = np.nan
    a, b, row, start = polyline_segments(bad)
    with pytest.raises(InputError, match=r"b has 1 non-finite coordinates"):
        polyline_min_distance(tissue, a, b, th[row], start)
    with pytest.raises(InputError, match=r"points has 1 non-finite coordinates"):
        skin_distance_max(tissue, b, np.ones_like(b), th[row], np.ones(len(b), bool))


def test_check_matrix_takes_the_designs_own_postures_as_exodesign_check(tmp_path, capsys):
    """A design sized for another posture envelope (``design.postures``) is checked on that envelope's
    demand, as ``exodesign check`` does: check_matrix's row is evaluate_design's on it, exactly, the
    deliverable assistance ``exodesign check`` prints, and not the default envelope's."""
    import re

    from exodesign.body.postures import posture_limits
    from exodesign.cli import main
    from exodesign.design import save_design
    from exodesign.population.sizing_task import check_design, check_matrix
    from exodesign.sizing.evaluate import evaluate_design

    paper = _designs()[0]
    ext = paper.replace(name="extreme", postures=posture_limits("extreme").to_dict())
    lab, p = _people()[1]  # 1.89 m M
    s, t = p.subject(), p.tissue()
    q = check_matrix([paper, ext], s, t)
    ev = evaluate_design(ext.profile, ext.attachment, s, tissue=t, postures=posture_limits("extreme", payload_kg=20.0),
                         use_shapely=False)
    assert tuple(q[1]) == (ev.min_clearance_m, ev.max_protrusion_m, ev.max_assist_fraction)
    assert q[1, 2] != q[0, 2] and tuple(q[1, :2]) == tuple(q[0, :2])  # the demand differs, the geometry not
    assert check_design(ext, s, t)["max_assist_fraction"] == ev.max_assist_fraction
    path = save_design(ext, tmp_path / "extreme.json")
    (tmp_path / "person.json").write_text(json.dumps(PEOPLE[1][1]))
    main(["check", str(path), "--measures", str(tmp_path / "person.json")])
    printed = float(re.search(r"deliverable assistance\s+([0-9.]+) %", capsys.readouterr().out).group(1))
    assert printed == round(q[1, 2] * 100, 1)
