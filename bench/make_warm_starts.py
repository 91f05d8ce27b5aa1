"""Rebuild the sizing's warm-start tables in ``exodesign/data``.

Run: python bench/make_warm_starts.py anchors [--per-sex K] [--starts N] [--workers W]
     python bench/make_warm_starts.py table [N]
     python bench/make_warm_starts.py nlp
     python bench/make_warm_starts.py remap --from-tendon-samples N

* ``nlp``: ``sizing_nlp.casadi.gz`` and ``sizing_nlp.json``, the default structure's NLP functions
  serialized (loaded in 0.1 s instead of built in 0.7 s; used only while the sources they were made
  from are unchanged, :func:`exodesign.sizing.nlp.nlp_source_hash`). Rerun after any change of them.
* ``remap``: the anchors' multipliers carried over to the current NLP's constraint layout when that
  layout only lost constraints (the free-tendon samples per angle went from N to
  :data:`exodesign.sizing.nlp.TENDON_SAMPLES`): each kept constraint keeps its multiplier, found by
  name and angle, and the run refuses if a dropped one was not negligible at some anchor (above
  1e-3 of the largest kept one; then the
  anchors are not optima of the new NLP's KKT system: rerun ``anchors``). Seconds.
* ``table``: ``fit_warm_starts.csv``, stage 1, the N-start optima (default 8) over stature for each
  sex (default options, "lifting" postures, BMI 25, ``warm_start=False``: it does not feed on any
  table). About 15 min on the 2-core machine. It seeds the anchors.
* ``anchors``: ``sizing_anchors.csv``, what ``optimize_design`` starts from
  (:func:`exodesign.sizing.space.warm_start_row`): for each sex, the K survey subjects nearest to
  the k-means centres (seeded) of the ANSUR II features (:data:`ANCHOR_FEATURES`, scaled), and the
  BMI-25 subjects of ``exodesign fit --height`` every 0.05 m over 1.40-2.00 m. Each is sized with the
  default options from N starts (default 3, ``accept_warm_start=False``: all run), the first from
  stage 1's nearest stature (never from the anchors themselves), and stored with its optimum's
  constraint multipliers (``sizing_anchors_multipliers.npz``, float32) and the NLP's
  constraint-layout fingerprint. About 10 min on
  2 workers with K = 40.
"""

import argparse
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "exodesign" / "data"


def _stage1_row(subject, tissue=None):
    """Stage 1's nearest-stature optimum (no multipliers): the anchors' first start."""
    rows = [ln.split(",") for ln in (DATA / "fit_warm_starts.csv").read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]
    head, rows = rows[0], [r for r in rows[1:] if r[0] == subject.sex]
    from exodesign.sizing.space import DESIGN_VARIABLES

    r = min(rows, key=lambda r: abs(float(r[head.index("height_m")]) - subject.height_m))
    h = float(r[head.index("height_m")])
    return {"z": np.array([float(r[head.index(n)]) for n in DESIGN_VARIABLES]), "height_m": h,
            "mass_kg": 25.0 * h * h, "peak_force_N": float(r[head.index("peak_force_N")]), "multipliers": np.zeros(0),
            "fingerprint": None, "source": f"stage 1 {h:.2f} m"}


def _size(item):
    """Worker: size one anchor subject; returns its CSV cells."""
    import exodesign.optimize as opt
    from exodesign.human import Subject
    from exodesign.population.anthropometry import person_from_measures
    from exodesign.sizing.space import anchor_features
    from exodesign.tissue import knee_tissue

    label, kind, data, n_starts = item
    opt.nearest_anchors = lambda s, t=None, k=1: [_stage1_row(s, t)]  # from stage 1, never from themselves
    if kind == "survey":
        person = person_from_measures(data)
        subject, tissue = person.subject(), person.tissue()
    else:
        subject, tissue = Subject(*data), knee_tissue(data[0], data[2])
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = opt.optimize_design(subject, tissue=tissue, n_starts=n_starts, accept_warm_start=False, workers=1,
                                shapely_check=False)
    best = [s for s in r.starts if s.success and np.array_equal(s.z, r.z)][-1]
    from exodesign.sizing.nlp import _CACHE

    fingerprint = next(iter(_CACHE.values())).fingerprint
    f = anchor_features(subject, tissue)
    cells = [subject.sex, *(f"{v:.6g}" for v in f), f"{r.evaluation.peak_force_N:.2f}", *(repr(float(v)) for v in r.z),
             label]
    return cells, np.asarray(best.lam, dtype=np.float32), fingerprint, r.success, time.perf_counter() - t0


def make_anchors(per_sex: int, n_starts: int, workers: int):
    from scipy.cluster.vq import kmeans2

    from exodesign.design import default_mass_kg
    from exodesign.population.survey import load_population
    from exodesign.sizing.space import ANCHOR_FEATURES, ANCHORS_FILE, ANCHORS_MULTIPLIERS_FILE, anchor_features

    pop = load_population("ansur2")
    scale = np.array(list(ANCHOR_FEATURES.values()))
    items = []
    for sex in ("M", "F"):
        people = [p for p in pop.people if p.sex == sex]
        X = np.array([anchor_features(p.subject(), p.tissue()) for p in people]) / scale
        centres, _ = kmeans2(X, per_sex, seed=np.random.default_rng(0), minit="++")
        chosen = sorted({int(np.argmin(np.sum((X - c) ** 2, axis=1))) for c in centres})
        items += [(f"survey {people[i].subject_id}", "survey", people[i].to_dict(), n_starts) for i in chosen]
        items += [(f"fit {h:.2f} m BMI 25", "fit", (round(h, 2), default_mass_kg(round(h, 2)), sex), n_starts)
                  for h in np.arange(1.40, 2.0 + 1e-9, 0.05)]
    print(f"{len(items)} anchors, {n_starts} starts each, {workers} workers", flush=True)
    rows, lams, prints = [], [], set()
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as ex:
        for k, (cells, lam, fp, ok, sec) in enumerate(ex.map(_size, items), 1):
            prints.add(fp)
            if ok:
                rows.append(cells)
                lams.append(lam)
            print(f"[{k}/{len(items)}] {cells[-1]}: {cells[7]} N, success {ok}, {sec:.1f} s "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    assert len(prints) == 1, prints
    head = ["sex", *ANCHOR_FEATURES, "peak_force_N", "a", "b", "t_B", "R", "dt_C", "c1", "c2", "c3", "c4", "source"]
    fingerprint = prints.pop()
    lines = [f"# warm-start anchors of exodesign.optimize.optimize_design (default options, lifting postures); made by "
             f"bench/make_warm_starts.py anchors --per-sex {per_sex} --starts {n_starts}",
             "# survey rows: ANSUR II subjects (public domain; exodesign/data/ansur2_subjects.csv) nearest to k-means "
             "centres; fit rows: exodesign fit --height subjects, BMI 25, predicted tissue",
             f"# multipliers: {ANCHORS_MULTIPLIERS_FILE}, one row per anchor (float32)",
             f"# fingerprint={fingerprint}", ",".join(head)] + [",".join(c) for c in rows]
    (DATA / ANCHORS_FILE).write_text("\n".join(lines) + "\n")
    from exodesign.sizing.nlp import design_nlp

    nlp = design_nlp(_default_structure())
    assert nlp.fingerprint == fingerprint, (nlp.fingerprint, fingerprint)  # the workers solved the default layout
    _save_multipliers(np.array(lams), nlp)
    print(f"wrote {DATA / ANCHORS_FILE}: {len(rows)} anchors of {len(items)} in {time.perf_counter() - t0:.0f} s")


def _default_structure():
    """The NLP structure of ``optimize_design``'s default options (the shipped one, the anchors' layout)."""
    from exodesign.sizing.evaluate import ChainSection
    from exodesign.sizing.nlp import DEFAULT_TENDON_SAMPLES, NLPStructure
    from exodesign.tissue import knee_tissue

    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, 5.0))
    return NLPStructure.of(knee_tissue(1.75, "M"), kfa, ChainSection(), n_chain_samples=28,
                           n_tendon_samples=DEFAULT_TENDON_SAMPLES)


def _save_multipliers(lam, nlp):
    """The anchors' multipliers (one row per anchor) with their layout: fingerprint, names and angles."""
    from exodesign.sizing.space import ANCHORS_MULTIPLIERS_FILE

    names = np.array([k[0] for k in nlp.keys])
    theta = np.array([np.nan if k[1] is None else k[1] for k in nlp.keys], dtype=float)
    np.savez_compressed(DATA / ANCHORS_MULTIPLIERS_FILE, lam_g=np.asarray(lam, dtype=np.float32),
                        fingerprint=np.array(nlp.fingerprint), names=names, theta_deg=theta)


def make_nlp():
    """The default structure's NLP built from the sources (not loaded) and written as package data."""
    from exodesign.sizing.nlp import DesignNLP, write_shipped

    nlp = DesignNLP(_default_structure(), shipped=False)
    for p in write_shipped(nlp, DATA):
        print(f"wrote {p} ({p.stat().st_size / 1e3:.0f} kB)")


def remap(from_tendon_samples: int, tol: float = 1e-3):
    """Re-key the anchors' multipliers from the layout with ``from_tendon_samples`` to the current one;
    a dropped constraint's multiplier must be below ``tol`` times the largest kept one (an inactive
    constraint's multiplier in IPOPT's interior point is small, not zero)."""
    from exodesign.sizing.evaluate import ChainSection
    from exodesign.sizing.nlp import DesignNLP, NLPStructure
    from exodesign.sizing.space import ANCHORS_FILE, ANCHORS_MULTIPLIERS_FILE
    from exodesign.tissue import knee_tissue

    kfa = np.radians(np.arange(0.0, 145.0 + 1e-9, 5.0))
    t = knee_tissue(1.75, "M")
    old = DesignNLP(NLPStructure.of(t, kfa, ChainSection(), n_chain_samples=28, n_tendon_samples=from_tendon_samples),
                    shipped=False, with_solver=False)
    new = DesignNLP(_default_structure(), shipped=False, with_solver=False)
    npz = np.load(DATA / ANCHORS_MULTIPLIERS_FILE)
    if str(npz["fingerprint"]) != old.fingerprint:
        raise SystemExit(f"the shipped multipliers belong to layout {npz['fingerprint']}, not to {from_tendon_samples} "
                         f"tendon samples ({old.fingerprint})")
    where = {k: j for j, k in enumerate(old.keys)}
    idx = [where[k] for k in new.keys]  # KeyError: a constraint the old layout lacks
    lam = np.asarray(npz["lam_g"], dtype=float)
    dropped = np.setdiff1d(np.arange(old.n_g), idx)
    worst = float(np.abs(lam[:, dropped]).max()) if dropped.size else 0.0
    kept = float(np.abs(lam[:, idx]).max())
    print(f"{dropped.size} constraints dropped, their largest multiplier {worst:.2e} (kept: {kept:.3g})")
    if worst > tol * kept:
        raise SystemExit(f"a dropped constraint's multiplier is {worst:.3g} > {tol:g} x {kept:.3g}: rerun 'anchors'")
    _save_multipliers(lam[:, idx], new)
    text = (DATA / ANCHORS_FILE).read_text()
    (DATA / ANCHORS_FILE).write_text(text.replace(f"# fingerprint={old.fingerprint}", f"# fingerprint={new.fingerprint}"))
    print(f"wrote {DATA / ANCHORS_MULTIPLIERS_FILE} ({new.n_g} multipliers per anchor, layout {new.fingerprint})")


def make_table(n: int):
    from exodesign.design import default_mass_kg
    from exodesign.human import Subject
    from exodesign.optimize import DESIGN_VARIABLES, optimize_design

    lines = [f"# {n}-start optima of exodesign.optimize.optimize_design (default options, lifting "
             "postures, BMI 25, warm_start=False); made by bench/make_warm_starts.py table",
             "sex,height_m,peak_force_N," + ",".join(DESIGN_VARIABLES)]
    for sex in ("M", "F"):
        for h in (1.40, 1.50, 1.60, 1.70, 1.80, 1.90, 2.00):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = optimize_design(Subject(h, default_mass_kg(h), sex), n_starts=n, warm_start=False)
            lines.append(f"{sex},{h:.2f},{r.evaluation.peak_force_N:.2f}," + ",".join(repr(float(v)) for v in r.z))
            print(lines[-1], f"({time.perf_counter() - t0:.0f} s, success {r.success})", flush=True)
    (DATA / "fit_warm_starts.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("anchors")
    a.add_argument("--per-sex", type=int, default=40)
    a.add_argument("--starts", type=int, default=3)
    a.add_argument("--workers", type=int, default=2)
    sub.add_parser("nlp", help="the serialized functions of the default NLP (exodesign/data/sizing_nlp.*)")
    m = sub.add_parser("remap", help="carry the anchors' multipliers over to the current constraint layout")
    m.add_argument("--from-tendon-samples", type=int, required=True)
    t = sub.add_parser("table")
    t.add_argument("n", type=int, nargs="?", default=8)
    args = ap.parse_args()
    if args.what == "anchors":
        make_anchors(args.per_sex, args.starts, args.workers)
    elif args.what == "nlp":
        make_nlp()
    elif args.what == "remap":
        remap(args.from_tendon_samples)
    else:
        make_table(args.n)
