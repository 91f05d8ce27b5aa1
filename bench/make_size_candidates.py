"""Size the candidate pool that notebook 10 chooses its size chart from (``notebooks/data/size_candidates.json``).

The candidates are the prototypes of ``exodesign sizes`` (:func:`exodesign.population.sizes.size_prototypes`):
1 stature x 3 lower-thigh girths per sex (the median stature; girths at the centres of three
equal-width bands of the sex's 1-99 % range, the other measures from the girth), sized with the command's
defaults (1 start, the optimizer's iteration limit, 5 mm of slack inside the 10 mm margin and the
50 mm protrusion limit). Sizing
takes minutes, the notebook has 60 s: it loads these rows and checks them on its sample live.

    python bench/make_size_candidates.py [--workers N]
"""

import argparse
import json
import time
from pathlib import Path

from exodesign.cli.population import optimizer_default
from exodesign.population.executor import open_executor
from exodesign.population.sizes import size_prototypes
from exodesign.population.survey import load_population

OUT = Path(__file__).resolve().parent.parent / "notebooks" / "data" / "size_candidates.json"
GRID = {"n_stature": 1, "n_girth": 3}
SLACK_M = 0.005

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args()
    pop = load_population("ansur2")
    t0 = time.perf_counter()
    with open_executor(a.workers) as ex:
        rows, options = size_prototypes(pop, ex, slack_m=SLACK_M, max_iter=optimizer_default("max_iter"), **GRID)
    print(f"{sum(r['status'] == 'ok' for r in rows)}/{len(rows)} prototypes sized in {time.perf_counter() - t0:.0f} s")
    for r in rows:
        print(f"  {r['subject_id']}: {r['status']} {r['reason'][:100]} ({r['cpu_seconds']:.1f} s CPU)")
    OUT.write_text(json.dumps({"schema": "exodesign.size_candidates/1", "made_by": "bench/make_size_candidates.py",
                               "population": pop.name, "population_sha256": pop.digest, "grid": GRID,
                               "prototype_slack_m": SLACK_M, "sizing": options, "rows": rows}, indent=1) + "\n")
    print(f"wrote {OUT}")
