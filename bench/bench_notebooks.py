"""Wall time of every notebook, executed as the test suite does, against the 60 s budget.

Run: python bench/bench_notebooks.py [NAME ...]
Each ``notebooks/NN_name.py`` (jupytext percent format) is converted and executed by nbclient in a
fresh ``python3`` kernel with a temporary working directory; the time includes the kernel start.
As a baseline measured in the same run, an empty notebook (kernel start only) is timed first, so
that a loaded machine shows up as a large baseline rather than as a slow notebook. The
suite (``tests/test_notebooks.py``) checks what each notebook prints; the budget is kept here,
not in a timed unit test.
"""

import sys
import tempfile
import time
from pathlib import Path

import jupytext
import nbclient
import nbformat

ROOT = Path(__file__).resolve().parent.parent
BUDGET_S = 60.0  # per notebook, kernel start included [s]


def run(nb) -> float:
    """Execute ``nb`` in a fresh kernel; wall time [s]."""
    with tempfile.TemporaryDirectory(prefix="exodesign_nb_") as tmp:
        client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": tmp}})
        t0 = time.perf_counter()
        client.execute()
        return time.perf_counter() - t0


if __name__ == "__main__":
    wanted = set(sys.argv[1:])
    paths = [p for p in sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.py")) if not wanted or p.stem in wanted]
    base = run(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")]))
    print(f"baseline (kernel start, one empty cell): {base:6.1f} s")
    worst = 0.0
    for p in paths:
        t = run(jupytext.read(p))
        worst = max(worst, t)
        print(f"{p.name:24s} {t:6.1f} s  ({t / base:5.1f} x baseline)  {'ok' if t < BUDGET_S else 'OVER'} "
              f"the {BUDGET_S:.0f} s budget")
    print(f"slowest: {worst:.1f} s of {BUDGET_S:.0f} s")
