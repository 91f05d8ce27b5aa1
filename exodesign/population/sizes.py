"""A size chart: at most K chain designs for a population, a tape-measure rule, coverage in and out of sample.

Method
------
1. **Candidates.** Prototype people per sex (:func:`prototype_people`): statures at the
   ``(i + 1/2) / n_stature`` quantiles, lower-thigh girths at the centres of ``n_girth``
   equal-width bands over the sex's 1-99 % girth range (a chain serves a girth window of
   about 80 mm wherever it sits: equal-share quantiles crowd the middle and leave the tails
   unserved), and mass, thigh and calf circumference and knee height from the sex's
   least-squares line on stature and girth (a prototype with a large girth is heavy, as
   the people it stands for are; a sex with fewer than :data:`PROTOTYPE_LINE_MIN_PEOPLE`
   people takes the packaged ANSUR II survey's lines, recorded in chart.json
   ``sample.prototype_lines``). Each is sized by
   :func:`~exodesign.population.sizing_task.size_subject`, with
   ``slack_m`` of margin added and of protrusion taken off (the optimum sits on its
   limits, so a design sized exactly for its prototype fails everyone slimmer). The
   pool is made from the whole population, not from the evaluation sample or its folds:
   the held-out people of step 5 take part in the girth quantiles and the lines (leaving
   out one fold of five of the survey moves a prototype girth by at most 6 mm, against a
   chain's girth window of about 80 mm), so the cross-validated coverage is honest about the
   choice of sizes and rule among the candidates, not about the candidates themselves.
2. **Who is served.** A design serves a person when it clears the tissue by the margin,
   keeps within the protrusion limit (the checks of ``exodesign check``) and delivers the
   target assistance (:func:`~exodesign.population.sizing_task.check_matrix` for every
   candidate x person pair).
3. **Choice.** For each K the set of K candidates that serves the most people: exhaustive
   over all combinations (at most :data:`EXHAUSTIVE_LIMIT` of them), greedy beyond.
   The chart takes the smallest set reaching the best coverage with at most
   ``max_sizes`` designs.
4. **Tape-measure rule.** Lower-thigh-circumference bands (x optional stature bands, quantiles
   of the sample): the girth edges are the best ones for "one size per band", found exactly
   by dynamic programming (:func:`girth_band_edges`); each cell gets the chosen size that
   serves most of its people, counting one extra pseudo-person served at the overall shares
   (so an empty cell, or a tie, takes the size that serves most people overall). Values
   beyond the outer bands take the outer band's size.
5. **Cross-validation.** ``folds``-fold (seeded): choose the sizes and the rule on the
   other folds, count the served people of the held-out fold; reported beside the
   in-sample figure for both "best of the K sizes" and "the size the rule assigns".

Step 1 is :func:`size_prototypes`, step 2 :func:`check_candidates`, steps 3-5 :func:`choose_chart`;
:func:`build_chart` runs the three, :func:`write_chart` writes the result (``exodesign sizes``), and
:func:`load_chart` reads it back as a :class:`SizeChart`.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checks import InputError
from ..design import Design, load_design
from ..human import HEIGHT_RANGE_M, Subject
from ..tissue import knee_tissue
from .anthropometry import Person, person_from_measures, survey_range, survey_table
from .sizing_task import check_design, matrix_task, serves_mask, sizing_options, sweep_task

__all__ = [
    "CHART_SCHEMA",
    "EXHAUSTIVE_LIMIT",
    "SizeChart",
    "TapeRule",
    "ChartBuild",
    "PROTOTYPE_CONDITIONED",
    "PROTOTYPE_GIRTH_SPAN",
    "PROTOTYPE_LINE_MIN_PEOPLE",
    "prototype_line_source",
    "prototype_girths_mm",
    "prototype_people",
    "UNSERVED_REASONS",
    "unserved_reasons",
    "best_set",
    "girth_band_edges",
    "tape_rule",
    "cross_validate",
    "size_prototypes",
    "check_candidates",
    "choose_chart",
    "build_chart",
    "write_chart",
    "coverage_rows",
    "chart_files",
    "load_chart",
]

CHART_SCHEMA = "exodesign.size_chart/1"
#: Largest number of K-combinations searched exhaustively.
EXHAUSTIVE_LIMIT = 200_000


#: Measures of a prototype predicted from its stature and lower-thigh girth (a within-sex least-squares
#: line of the population), so that a prototype with a large girth is also heavy, with a large thigh
#: and calf, as the people it stands for are.
PROTOTYPE_CONDITIONED = ("mass_kg", "thigh_circumference_mm", "calf_circumference_mm", "knee_height_mid_patella_mm")
#: The prototype's measures recorded in chart.json beside its Subject (the tissue model's inputs, so
#: that the person each size was sized for can be rebuilt and re-sized) [mm].
_PROTOTYPE_RECORD = ("lower_thigh_circumference_mm", "thigh_circumference_mm", "calf_circumference_mm",
                     "knee_height_mid_patella_mm")
#: Fewest people of a sex whose own least-squares lines give its prototypes' measures; below it the lines
#: of the same sex in the packaged ANSUR II survey are used (a line with 3 coefficients through 3 people
#: is exact and extrapolates wildly: a slim prototype of 102 kg beside a large one of 46 kg).
PROTOTYPE_LINE_MIN_PEOPLE = 30
#: The prototype girths span these quantiles of each sex's lower-thigh girth (1-99 %).
PROTOTYPE_GIRTH_SPAN = (0.01, 0.99)


def prototype_girths_mm(girth_mm, n_girth: int) -> np.ndarray:
    """Prototype lower-thigh girths [mm]: the centres of ``n_girth`` equal-width bands over the
    :data:`PROTOTYPE_GIRTH_SPAN` quantiles of ``girth_mm`` ((n,) float [mm]).

    Equal widths, not equal shares: a chain serves a girth window of about the same width wherever
    it sits (its clearance and protrusion both fall about 0.13 mm per mm of girth, and the window
    between the margin and the protrusion limit is fixed), so prototypes at equal-share quantiles
    crowd the middle, where the windows overlap, and leave the tails, where the unserved are.
    """
    lo, hi = np.quantile(np.asarray(girth_mm, float), PROTOTYPE_GIRTH_SPAN)
    return lo + (np.arange(n_girth) + 0.5) * (hi - lo) / n_girth


def prototype_people(population, n_stature: int = 1, n_girth: int = 4) -> list:
    """Prototype persons per sex: statures at the ``(i + 1/2) / n_stature`` quantiles x lower-thigh
    girths from :func:`prototype_girths_mm`, the measures :data:`PROTOTYPE_CONDITIONED` from the
    sex's least-squares line on stature and girth (:func:`prototype_line_source`: the population's own,
    or the survey's for a sex with few people; the rest predicted from stature and sex).

    Parameters
    ----------
    population : Population, the people the quantiles and lines are taken from (every one of them,
        whatever sample the chart is later evaluated on)
    n_stature, n_girth : int, 1-64, statures and girths per sex

    Returns
    -------
    list of Person, ``n_stature * n_girth`` per sex present, female first

    Raises
    ------
    InputError, InputTypeError
        For a grid size that is not an integer in 1-64 (naming ``n_stature`` or ``n_girth``).
    """
    from ..checks import check_int

    n_stature, n_girth = check_int("n_stature", n_stature, 1, 64), check_int("n_girth", n_girth, 1, 64)
    out = []
    for sex in ("F", "M"):
        ppl = [p for p in population.people if p.sex == sex]
        if not ppl:
            continue
        h = np.array([p.measure("stature_mm") for p in ppl])
        g = np.array([p.measure("lower_thigh_circumference_mm") for p in ppl])
        lines = _conditioned_lines(sex, ppl)
        for qh in (np.arange(n_stature) + 0.5) / n_stature:
            hq = round(float(np.quantile(h, qh)))
            for gq in (round(float(v)) for v in prototype_girths_mm(g, n_girth)):
                m = {c: round(float(b @ (1.0, hq, gq)), 1 if c == "mass_kg" else 0) for c, b in lines.items()}
                out.append(person_from_measures({"sex": sex, "stature_mm": hq, "lower_thigh_circumference_mm": gq,
                                                 **m, "subject_id": f"prototype-{sex}-h{qh:.2f}-g{gq}mm"}))
    return out


def prototype_line_source(population) -> dict:
    """Per sex present, whose least-squares lines give the prototypes' measures: ``"population"`` (at least
    :data:`PROTOTYPE_LINE_MIN_PEOPLE` people of the sex) or ``"ansur2"`` (the packaged survey's)."""
    n = {s: sum(p.sex == s for p in population.people) for s in ("F", "M")}
    return {s: "population" if k >= PROTOTYPE_LINE_MIN_PEOPLE else "ansur2" for s, k in n.items() if k}


def _conditioned_lines(sex: str, people) -> dict:
    """{measure: (3,) coefficients of 1, stature [mm], lower-thigh girth [mm]} for :data:`PROTOTYPE_CONDITIONED`,
    fitted to ``people`` (of ``sex``), or to the survey's people of ``sex`` when they are too few."""
    if len(people) >= PROTOTYPE_LINE_MIN_PEOPLE:
        cols = {c: np.array([p.measure(c) for p in people])
                for c in ("stature_mm", "lower_thigh_circumference_mm", *PROTOTYPE_CONDITIONED)}
    else:
        s, _, table = survey_table()
        cols = {c: table[c][s == sex] for c in ("stature_mm", "lower_thigh_circumference_mm", *PROTOTYPE_CONDITIONED)}
    X = np.c_[np.ones_like(cols["stature_mm"]), cols["stature_mm"], cols["lower_thigh_circumference_mm"]]
    return {c: np.linalg.lstsq(X, cols[c], rcond=None)[0] for c in PROTOTYPE_CONDITIONED}


#: Why nobody serves a person, in the order :func:`unserved_reasons` tests them.
UNSERVED_REASONS = ("clearance", "protrusion", "assist")


def unserved_reasons(min_clearance_m, max_protrusion_m, max_assist_fraction, *, margin_m: float,
                     protrusion_max_m: float, target_assist: float) -> np.ndarray:
    """Why no candidate serves a person: the first of the checks that no candidate passes with the ones before it.

    ``"clearance"``: no design clears the tissue by the margin (the leg is too large for every chain);
    ``"protrusion"``: every design that clears it stands out beyond the limit (too slim);
    ``"assist"``: some design passes both, none of them delivers the target (the demand is beyond the
    drive's capacity on that moment arm); ``""``: served.

    Parameters
    ----------
    min_clearance_m, max_protrusion_m : (n, m) float, person x candidate [m]
    max_assist_fraction : (n, m) float, fraction
    margin_m, protrusion_max_m : float [m]; target_assist : float, fraction

    Returns
    -------
    (n,) str
    """
    lim = dict(margin_m=margin_m, protrusion_max_m=protrusion_max_m)
    c = serves_mask(min_clearance_m, -np.inf, np.inf, **lim)
    cp = c & serves_mask(np.inf, max_protrusion_m, np.inf, **lim)
    cpa = cp & (np.asarray(max_assist_fraction) >= target_assist)
    out = np.full(c.shape[0], "", dtype=object)
    out[~cpa.any(axis=1)] = "assist"
    out[~cp.any(axis=1)] = "protrusion"
    out[~c.any(axis=1)] = "clearance"
    return out


def _masks(served) -> list:
    """One Python int bitmask of served people per candidate (column of ``served``)."""
    served = np.asarray(served, bool)
    return [int("".join("1" if v else "0" for v in served[::-1, j]) or "0", 2) for j in range(served.shape[1])]


def best_set(served, k: int) -> tuple:
    """The ``k`` candidates serving the most people: ``(indices, count)``.

    Parameters
    ----------
    served : (n, m) bool, person x candidate
    k : int, >= 1 (more than m gives all m)
    """
    served = np.asarray(served, bool)
    m = served.shape[1]
    k = min(int(k), m)
    if k < 1 or m == 0:
        return (), 0
    masks = _masks(served)
    if math.comb(m, k) <= EXHAUSTIVE_LIMIT:
        best, cnt = (), -1
        for combo in itertools.combinations(range(m), k):
            acc = 0
            for j in combo:
                acc |= masks[j]
            c = acc.bit_count()
            if c > cnt:
                best, cnt = combo, c
        return best, cnt
    chosen, acc = [], 0
    for _ in range(k):  # greedy: (1 - 1/e) of the optimum at worst
        j = max((j for j in range(m) if j not in chosen), key=lambda j: (acc | masks[j]).bit_count())
        chosen.append(j)
        acc |= masks[j]
    return tuple(sorted(chosen)), acc.bit_count()


@dataclass(frozen=True)
class TapeRule:
    """Stature x lower-thigh-circumference bands -> size index.

    Attributes
    ----------
    stature_edges_m : (a+1,) float, band edges [m] (outer edges the survey's range)
    girth_edges_m : (b+1,) float, band edges [m]
    table : (a, b) int, index into the chart's sizes
    """

    stature_edges_m: np.ndarray
    girth_edges_m: np.ndarray
    table: np.ndarray

    def cell(self, stature_m, girth_m):
        """Band indices (clamped to the outer bands) of (...) statures and girths [m]."""
        i = np.clip(np.searchsorted(self.stature_edges_m[1:-1], stature_m, side="right"), 0, self.table.shape[0] - 1)
        j = np.clip(np.searchsorted(self.girth_edges_m[1:-1], girth_m, side="right"), 0, self.table.shape[1] - 1)
        return i, j

    def assign(self, stature_m, girth_m):
        """(...) int, the size index for each person."""
        i, j = self.cell(stature_m, girth_m)
        return self.table[i, j]


def girth_band_edges(girth_m, served, n_bands: int) -> np.ndarray:
    """Interior girth band edges [m] of the best rule "one size per girth band" with at most ``n_bands`` bands.

    Exact, by dynamic programming over the people sorted by girth: the bands are contiguous, each
    gets the size that serves most of its people, and the edges (midway between two neighbouring
    distinct girths) maximise the people served. A chain serves a girth window, so the edges the
    rule needs sit where one window hands over to the next; bands at fixed quantiles miss them.
    Of equal counts the fewest bands win, and each edge sits in the middle of the girths it can
    move over without serving fewer people.

    Parameters
    ----------
    girth_m : (n,) float, lower-thigh circumferences [m]
    served : (n, K) bool, person x size
    n_bands : int, >= 1

    Returns
    -------
    (b - 1,) float, increasing edges [m], b <= n_bands bands
    """
    g, served = np.asarray(girth_m, float), np.asarray(served, bool)
    if n_bands < 1:
        raise InputError(f"n_bands = {n_bands!r} must be >= 1")
    if g.size == 0:
        return np.zeros(0)
    u, inv = np.unique(g, return_inverse=True)
    counts = np.zeros((u.size, served.shape[1]))
    np.add.at(counts, inv, served)
    P = np.vstack([np.zeros(served.shape[1]), np.cumsum(counts, axis=0)])  # (d+1, K) served before group t
    d = u.size
    # f[l, t]: most people of groups [0, t) served by l bands. The last band [a, t) with size s adds
    # P[t, s] - P[a, s], so f[l, t] = max_s (P[t, s] + max_{a < t} (f[l-1, a] - P[a, s])): a running
    # maximum, O(d K) per band
    f = np.full((n_bands + 1, d + 1), -np.inf)
    f[0, 0] = 0.0
    for band in range(1, n_bands + 1):
        run = np.maximum.accumulate(f[band - 1, :, None] - P, axis=0)  # (d+1, K) max over a <= t
        f[band, 1:] = (P[1:] + run[:-1]).max(axis=1)
    nb = int(np.argmax(f[:, d]))  # the first (fewest bands) of the maxima
    cuts, t = [], d
    for band in range(nb, 0, -1):  # back through the bands: the size and the start of each
        V = f[band - 1, :t, None] - P[:t]
        size = int(np.argmax(P[t] + V.max(axis=0)))
        t = int(np.argmax(V[:, size]))
        cuts.append(t)
    cuts = sorted(c for c in cuts if 0 < c < d)
    # each edge to the middle of the girths over which it can slide without serving fewer people (the
    # hand-over between two windows): a new person near an edge is then most likely served by either size
    bounds, edges = [0, *cuts, d], []
    for k in range(1, len(bounds) - 1):
        a, c, b = bounds[k - 1], bounds[k], bounds[k + 1]
        left, right = int(np.argmax(P[c] - P[a])), int(np.argmax(P[b] - P[c]))
        t = np.arange(a + 1, b)
        score = (P[t, left] - P[a, left]) + (P[b, right] - P[t, right])
        ok = score == score.max()
        lo = hi = c - a - 1  # the run of optimal cuts holding c
        while lo > 0 and ok[lo - 1]:
            lo -= 1
        while hi < ok.size - 1 and ok[hi + 1]:
            hi += 1
        x = (u[t[lo] - 1] + u[t[hi]]) / 2.0
        bounds[k] = int(np.searchsorted(u, x, side="left"))  # groups below x stay left
        edges.append(x)
    return np.array(edges)


def tape_rule(stature_m, girth_m, served, *, n_stature: int = 1, n_girth: int = 6) -> TapeRule:
    """The rule of the module docstring for people (n,) served by the chosen sizes ``served`` (n, K).

    The girth edges are :func:`girth_band_edges`' (at most ``n_girth`` bands), the stature edges the
    sample's quantiles (``n_stature`` bands); each cell takes the size serving most of its people,
    and neighbouring girth bands with the same sizes are merged.
    """
    h, g, served = np.asarray(stature_m, float), np.asarray(girth_m, float), np.asarray(served, bool)
    lo_g, hi_g = (v / 1000.0 for v in survey_range("lower_thigh_circumference_mm"))
    se = np.r_[HEIGHT_RANGE_M[0], np.quantile(h, np.arange(1, n_stature) / n_stature), HEIGHT_RANGE_M[1]]
    inner = girth_band_edges(g, served, n_girth)
    ge = np.r_[lo_g, inner[(inner > lo_g) & (inner < hi_g)], hi_g]
    table = _cell_sizes(TapeRule(se, ge, np.zeros((n_stature, len(ge) - 1), int)), h, g, served)
    keep = [0] + [b for b in range(1, table.shape[1]) if not np.array_equal(table[:, b], table[:, b - 1])]
    ge = np.r_[ge[keep], ge[-1]]
    return TapeRule(se, ge, table[:, keep])


def _cell_sizes(rule: TapeRule, h, g, served) -> np.ndarray:
    """(a, b) int, per cell of ``rule``'s bands the size serving most of its people."""
    i, j = rule.cell(h, g)
    share = served.mean(axis=0) if len(served) else np.zeros(served.shape[1])
    table = np.empty(rule.table.shape, int)
    for a in range(table.shape[0]):
        for b in range(table.shape[1]):
            sel = (i == a) & (j == b)
            # served count in the cell plus one pseudo-person at the overall shares: a small cell
            # does not overturn the overall best size on a tie or one person
            table[a, b] = int(np.argmax(served[sel].sum(axis=0) + share))
    return table


def cross_validate(served, stature_m, girth_m, k: int, *, folds: int = 5, seed: int = 0) -> dict:
    """Held-out coverage of choosing ``k`` sizes (and their rule) on the other folds.

    Returns
    -------
    dict, ``best`` (share of held-out people served by some chosen size) and ``rule`` (served by
    the size the rule assigns), pooled over the folds
    """
    served = np.asarray(served, bool)
    n = served.shape[0]
    folds = max(2, min(int(folds), n))
    perm = np.random.default_rng(seed).permutation(n)
    hit_best = hit_rule = 0
    for f in range(folds):
        test = perm[f::folds]
        train = np.setdiff1d(perm, test)
        S, _ = best_set(served[train], k)
        S = list(S)
        hit_best += int(np.any(served[np.ix_(test, S)], axis=1).sum())
        rule = tape_rule(stature_m[train], girth_m[train], served[np.ix_(train, S)])
        a = rule.assign(stature_m[test], girth_m[test])
        hit_rule += int(served[test, np.asarray(S)[a]].sum())
    return {"best": hit_best / n, "rule": hit_rule / n}


@dataclass(frozen=True)
class SizeChart:
    """A size chart read from ``chart.json`` (see :func:`load_chart`).

    Attributes
    ----------
    names : tuple of str, the size names
    files : tuple of str, design JSON file per size (relative to ``folder``)
    rule : TapeRule
    criteria : dict, ``margin_m``, ``protrusion_max_m``, ``target_assist`` (fraction), ``payload_kg``
    coverage : dict, the coverage figures recorded when the chart was made
    folder : Path
    """

    names: tuple
    files: tuple
    rule: TapeRule
    criteria: dict
    coverage: dict = field(default_factory=dict)
    folder: Path = Path(".")

    def _measures(self, person):
        if isinstance(person, Person):
            return person.stature_m, person.tissue().measures_m["lower_thigh_circumference"]
        if isinstance(person, Subject):
            return person.height_m, knee_tissue(person.height_m, person.sex).measures_m["lower_thigh_circumference"]
        raise InputError(f"expected a Person or a Subject, got {type(person).__name__}")

    def assign(self, person) -> str:
        """The size a tape measure gives: from stature and lower-thigh circumference (Person: measured,
        Subject: the ANSUR II line for its stature)."""
        h, g = self._measures(person)
        return self.names[int(self.rule.assign(h, g))]

    def design(self, name: str) -> Design:
        """The design record of size ``name``."""
        if name not in self.names:
            raise InputError(f"size = {name!r} is not one of {list(self.names)}")
        return load_design(self.folder / self.files[self.names.index(name)])

    def check(self, person, name: str | None = None) -> dict:
        """The checks of ``exodesign check`` plus the assistance target, of size ``name`` (default the assigned)."""
        subject, tissue = (person.subject(), person.tissue()) if isinstance(person, Person) else (
            person, knee_tissue(person.height_m, person.sex))
        c = self.criteria
        return check_design(self.design(name or self.assign(person)), subject, tissue, margin_m=c["margin_m"],
                            protrusion_max_m=c["protrusion_max_m"], target_assist=c["target_assist"],
                            payload_kg=c["payload_kg"])

    def serves(self, person) -> bool:
        """True if the assigned size passes the clearance, protrusion and assistance checks for ``person``."""
        return bool(self.check(person)["serves"])


def load_chart(path) -> SizeChart:
    """Read ``sizes/chart.json`` (written by ``exodesign sizes``).

    Raises
    ------
    InputError
        For a missing file or a record that is not a size chart (naming the field).
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"size chart {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"size chart {str(path)!r} cannot be read: {exc}") from None
    if not isinstance(d, dict) or d.get("schema") != CHART_SCHEMA:
        raise InputError(f"size chart {str(path)!r}: schema is not {CHART_SCHEMA!r}")
    try:
        sizes, r = d["sizes"], d["rule"]
        names = tuple(s["name"] for s in sizes)
        index = {n: i for i, n in enumerate(names)}
        table = np.array([[index[v] for v in row] for row in r["table"]], dtype=int)
        rule = TapeRule(np.asarray(r["stature_edges_m"], float), np.asarray(r["lower_thigh_circumference_edges_m"], float),
                        table)
        crit = {k: float(d["criteria"][k]) for k in ("margin_m", "protrusion_max_m", "target_assist", "payload_kg")}
    except KeyError as exc:
        raise InputError(f"size chart {str(path)!r} is missing the field or size {exc.args[0]!r}") from None
    if table.shape != (len(rule.stature_edges_m) - 1, len(rule.girth_edges_m) - 1):
        raise InputError(f"size chart {str(path)!r}: rule table shape {table.shape} does not match its band edges")
    return SizeChart(names, tuple(s["design"] for s in sizes), rule, crit, d.get("coverage", {}), path.parent)


# ---------------------------------------------------------------------------- building a chart
@dataclass(frozen=True)
class ChartBuild:
    """Everything ``exodesign sizes`` writes: the chart record, the design records, the figure data."""

    chart: dict
    designs: dict  # size name -> Design
    served: np.ndarray  # (n, m) bool, sample x candidate
    candidates: list  # sweep rows of the prototypes
    points_m: np.ndarray  # (n, 2) stature, girth of the sample [m]


def _check_build_args(max_sizes, target_assist, indices):
    """K, the target and the sample of a chart, checked (naming the CLI options)."""
    from ..checks import check_range

    if isinstance(max_sizes, bool) or not isinstance(max_sizes, (int, np.integer)) or max_sizes < 1:
        raise InputError(f"--max-sizes = {max_sizes!r} must be an integer >= 1")
    target = check_range("--target-assist", target_assist, 0.0, 1.0)
    indices = [int(i) for i in indices]
    if not indices:
        raise InputError("--sample: the selection is empty")
    if len(indices) < 2:  # the cross-validation chooses on some people and counts on others
        raise InputError(f"--sample: the selection has {len(indices)} person; a size chart's cross-validation "
                         "needs at least 2")
    return int(max_sizes), target, indices


def size_prototypes(population, executor, *, n_stature: int = 1, n_girth: int = 4, slack_m: float = 0.0,
                    progress=None, **opts) -> tuple:
    """Step 1 of the module docstring: size the prototype people (:func:`prototype_people`).

    Parameters
    ----------
    population : Population
    executor : LocalExecutor or DaskExecutor
    n_stature, n_girth : int, prototype grid per sex
    slack_m : float, the prototypes are sized with the margin raised and the protrusion limit lowered by
        this much [m], 0-0.02, and checked against the plain limits: a design sized exactly to the limit
        for its prototype fails it for anyone slimmer
    progress : callable(stage, done, total, row) or None, called after each prototype with its sweep row
    opts : sizing options

    Returns
    -------
    rows : list of dict, one sweep row per prototype (a failure is a row with its reason)
    options : dict, the sizing options with the plain limits (the ones a person is checked against)
    """
    from ..checks import check_range

    o = sizing_options(**opts)
    slack = check_range("--slack", slack_m, 0.0, 0.02, "m")
    o_proto = dict(o, margin_m=o["margin_m"] + slack, protrusion_max_m=o["protrusion_max_m"] - slack)
    protos = prototype_people(population, n_stature, n_girth)
    cands = {}
    items = ((i, (i, p.to_dict(), o_proto)) for i, p in enumerate(protos))
    for k, (key, row) in enumerate(executor.run(sweep_task, items)):
        cands[key] = row
        if progress:
            progress("size prototypes", k + 1, len(protos), row)  # the row: a failed prototype is counted
    return [cands[i] for i in range(len(protos))], o


def check_candidates(population, indices, designs, executor, *, payload_kg: float, batch: int = 20,
                     progress=None) -> np.ndarray:
    """Step 2: every candidate design on every person of the sample (the checks of ``exodesign check``).

    Returns
    -------
    (n, m, 3) float, per person and design: min clearance [m], max protrusion [m], deliverable
    assistance (fraction), from :func:`~exodesign.population.sizing_task.check_matrix`
    """
    design_dicts = [d.to_json_dict() if isinstance(d, Design) else d for d in designs]
    people = [(int(i), population.people[int(i)].to_dict()) for i in indices]
    batches = [people[b:b + batch] for b in range(0, len(people), batch)]
    res = {}
    for k, (key, out) in enumerate(executor.run(matrix_task, ((b, (b, pb, design_dicts, payload_kg))
                                                               for b, pb in enumerate(batches)))):
        res.update(out["rows"])
        if progress:
            progress("check sample", k + 1, len(batches))
    return np.array([res[int(i)] for i in indices], dtype=float).reshape(len(people), len(design_dicts), 3)


def choose_chart(population, indices, rows, checks, *, max_sizes: int, target_assist: float, options: dict,
                 folds: int = 5, seed: int = 0, slack_m: float = 0.0) -> ChartBuild:
    """Steps 3-5: choose the sizes and the rule from the checks, and the coverage in and out of sample.

    Parameters
    ----------
    population : Population
    indices : (n,) int, the evaluation sample
    rows : list of dict, the prototypes' sweep rows (:func:`size_prototypes`)
    checks : (n, m, 3) float, :func:`check_candidates` of the rows that have a design, in their order
    max_sizes : int, K >= 1
    target_assist : float, assistance fraction a served person must get, in [0, 1]
    options : dict, the sizing options (``margin_m``, ``protrusion_max_m``, ``payload_kg``, ...)
    folds, seed : cross-validation folds and their seed
    slack_m : float, the prototypes' slack [m], recorded

    Returns
    -------
    ChartBuild
    """
    max_sizes, target, indices = _check_build_args(max_sizes, target_assist, indices)
    o = options
    good = [r for r in rows if r["status"] == "ok"]
    if not good:
        raise InputError(f"rows: none of the {len(rows)} prototypes has a design")
    q = np.asarray(checks, dtype=float)
    if q.shape != (len(indices), len(good), 3):
        raise InputError(f"checks has shape {q.shape}, expected {(len(indices), len(good), 3)} (people x sized "
                         "prototypes x 3)")
    served = serves_mask(q[..., 0], q[..., 1], q[..., 2], margin_m=o["margin_m"], protrusion_max_m=o["protrusion_max_m"],
                         target_assist=target)
    h = np.array([population.people[i].stature_m for i in indices])
    g = np.array([population.people[i].tissue().measures_m["lower_thigh_circumference"] for i in indices])
    n = len(indices)
    why = unserved_reasons(q[..., 0], q[..., 1], q[..., 2], margin_m=o["margin_m"],
                           protrusion_max_m=o["protrusion_max_m"], target_assist=target)
    ks = list(range(1, 7))
    cov = {"k": ks, "in_sample": [], "cross_validated": [], "rule_in_sample": [], "rule_cross_validated": []}
    sets = {}
    for k in sorted(set(ks) | {int(max_sizes)}):
        S, cnt = best_set(served, k)
        sets[k] = (S, cnt)
        if k in ks:
            cv = cross_validate(served, h, g, k, folds=folds, seed=seed)
            rule_k = tape_rule(h, g, served[:, list(S)])
            cov["in_sample"].append(cnt / n)
            cov["cross_validated"].append(cv["best"])
            cov["rule_in_sample"].append(float(served[np.arange(n), np.asarray(S)[rule_k.assign(h, g)]].mean()))
            cov["rule_cross_validated"].append(cv["rule"])
    # the smallest set reaching the best coverage with at most max_sizes designs
    best_cnt = sets[int(max_sizes)][1]
    k_use = next(k for k in sorted(sets) if k <= max_sizes and sets[k][1] == best_cnt)
    S = list(sets[k_use][0])
    # named in the order of the girth windows they serve (the tape rule reads girth first)
    order = sorted(S, key=lambda j: (good[j]["lower_thigh_circumference_mm"], good[j]["stature_mm"], good[j]["sex"]))
    names = [f"size-{i + 1}" for i in range(len(order))]
    served_S = served[:, order]
    rule = tape_rule(h, g, served_S)
    cvk = cross_validate(served, h, g, k_use, folds=folds, seed=seed)  # the choice is made inside each fold
    designs = {nm: Design.from_json_dict(good[j]["design"]).replace(name=nm) for nm, j in zip(names, order)}
    chart = {
        "schema": CHART_SCHEMA,
        "units": {"stature_edges_m": "m", "lower_thigh_circumference_edges_m": "m", "criteria": "m; target_assist "
                  "and coverage are fractions (1.0 = 100 %)", "prototype": "height_m in m, mass_kg in kg, the *_mm girths and knee height in mm"},
        "sizes": [{"name": nm, "design": f"{nm}.json", "prototype": good[j]["design"]["subject"] | {
            c: good[j][c] for c in _PROTOTYPE_RECORD} | {"subject_id": good[j]["subject_id"]},
            "served_in_sample": float(served[:, j].mean())} for nm, j in zip(names, order)],
        "rule": {"stature_edges_m": rule.stature_edges_m.tolist(),
                 "lower_thigh_circumference_edges_m": rule.girth_edges_m.tolist(),
                 "table": [[names[v] for v in row] for row in rule.table],
                 "beyond_the_outer_bands": "the outer band's size"},
        "criteria": {"margin_m": o["margin_m"], "protrusion_max_m": o["protrusion_max_m"], "target_assist": target,
                     "payload_kg": o["payload_kg"]},
        "coverage": cov | {"chart": {"k": len(order), "best_in_sample": best_cnt / n, "best_cross_validated": cvk["best"],
                                     "rule_in_sample": float(served_S[np.arange(n), rule.assign(h, g)].mean()),
                                     "rule_cross_validated": cvk["rule"]},
                           # the share of the sample no candidate serves, by the check that fails
                           "unserved_by_every_candidate": {r: float(np.mean(why == r)) for r in UNSERVED_REASONS}},
        "sample": {"population": population.name, "population_sha256": population.digest, "n": n, "folds": folds,
                   "seed": seed, "candidates": len(rows), "candidates_sized": len(good),
                   "prototype_lines": prototype_line_source(population),
                   "failed_candidates": [{"subject_id": r["subject_id"], "status": r["status"], "reason": r["reason"]}
                                         for r in rows if r["status"] != "ok"]},
        "sizing": {k: v for k, v in o.items()} | {"prototype_slack_m": slack_m},
    }
    return ChartBuild(chart, designs, served, rows, np.c_[h, g])


def build_chart(population, indices, executor, *, max_sizes: int, target_assist: float, n_stature: int = 1,
                n_girth: int = 4, folds: int = 5, seed: int = 0, batch: int = 20, slack_m: float = 0.0, progress=None,
                **opts) -> ChartBuild:
    """Size the prototypes, check every candidate on the sample, choose the sizes and the rule
    (:func:`size_prototypes`, :func:`check_candidates`, :func:`choose_chart`).

    Parameters
    ----------
    population : Population
    indices : (n,) int, the evaluation sample
    executor : LocalExecutor or DaskExecutor
    max_sizes : int, K >= 1
    target_assist : float, assistance fraction a served person must get, in [0, 1]
    n_stature, n_girth : int, prototype grid per sex
    folds : int, cross-validation folds
    seed : int, seed of the folds
    batch : int, people per check task
    slack_m : float, see :func:`size_prototypes` [m], 0-0.02
    progress : callable(stage, done, total, row=None) or None (``row``: a prototype's sweep row, else None)
    opts : sizing options

    Raises
    ------
    InputError
        For K < 1, an empty sample or a target out of range.
    InfeasibleDesignError
        If no prototype could be sized.
    """
    from ..checks import InfeasibleDesignError

    _check_build_args(max_sizes, target_assist, indices)
    rows, o = size_prototypes(population, executor, n_stature=n_stature, n_girth=n_girth, slack_m=slack_m,
                              progress=progress, **opts)
    good = [r for r in rows if r["status"] == "ok"]
    if not good:
        raise InfeasibleDesignError(f"none of the {len(rows)} prototypes could be sized: {rows[0]['reason']}",
                                    constraint=rows[0]["status"])
    q = check_candidates(population, indices, [r["design"] for r in good], executor, payload_kg=o["payload_kg"],
                         batch=batch, progress=progress)
    return choose_chart(population, indices, rows, q, max_sizes=max_sizes, target_assist=target_assist, options=o,
                        folds=folds, seed=seed, slack_m=slack_m)


def write_chart(build: ChartBuild, folder, *, force: bool = False) -> list:
    """Write ``chart.json``, ``coverage.csv`` and one design JSON per size into ``folder`` (the figure,
    ``chart.png``, is the caller's: :func:`exodesign.plots.size_chart_png`). Returns the paths written.

    Every file is written atomically (:func:`exodesign.design.atomic_write`), and only after every
    path has been checked: without ``force`` an existing one is refused before anything is written.

    Raises
    ------
    InputError
        If a file to be written exists and ``force`` is False (naming it), or a figure is not finite.
    """
    from ..design import atomic_write, save_design
    from .tables import rows_to_csv

    folder = Path(folder)
    designs = [(d, folder / f"{name}.json") for name, d in build.designs.items()]
    paths = [p for _, p in designs] + [folder / "coverage.csv", folder / "chart.json"]
    if not force:
        for p in paths:
            if p.exists():
                raise InputError(f"{p} exists; pass force=True (CLI: --force) to overwrite it")
    try:
        chart_text = json.dumps(build.chart, indent=1, allow_nan=False) + "\n"
    except ValueError:
        raise InputError("the chart record holds a non-finite number") from None
    coverage_text = rows_to_csv(coverage_rows(build.chart), comments=[
        "share of the sample served (fractions) against the number of sizes k"])
    for d, p in designs:
        save_design(d, p, force=force)
    atomic_write(folder / "coverage.csv", coverage_text, force=force)
    atomic_write(folder / "chart.json", chart_text, force=force)
    return paths


def coverage_rows(chart: dict) -> list:
    """The chart's coverage as rows ``k, best_in_sample, best_cross_validated, rule_in_sample,
    rule_cross_validated`` (fractions), one per number of sizes k."""
    cov = chart["coverage"]
    return [{"k": k, "best_in_sample": a, "best_cross_validated": c, "rule_in_sample": r, "rule_cross_validated": rc}
            for k, a, c, r, rc in zip(cov["k"], cov["in_sample"], cov["cross_validated"], cov["rule_in_sample"],
                                      cov["rule_cross_validated"])]


def chart_files(out) -> list:
    """The files :func:`build_chart`'s output is written to, without the per-size designs."""
    out = Path(out)
    return [out / "chart.json", out / "chart.png", out / "coverage.csv"]
