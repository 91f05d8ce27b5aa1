"""Population sweep: size every selected person, resumably, with every failure recorded.

The output folder (``--out``) holds only this tool's files::

    sweep.json              manifest: schema, population (name, SHA-256), the selected indices, options
    subjects/NNNNN.json     one row per finished subject (index NNNNN in the population file), written
                            atomically when the subject finishes; a failure is a row with its reason
    summary.csv             every row (units in the column names), written at the end
    summary.parquet         the same, when pyarrow is installed
    population.png          profile constants, peak force and deliverable assistance against
                            stature and lower-thigh girth

Resume: run the same command again. The manifest must match (same population file, same
selection, same options), every file must be one of the above, and the subjects already
written are skipped. Anything else in the folder is refused, naming the file.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..checks import InputError
from ..design import atomic_write
from .sizing_task import ROW_COLUMNS, sizing_options, sweep_task

__all__ = ["SWEEP_SCHEMA", "SweepResult", "run_sweep", "sweep_plan", "summary_columns", "read_rows"]

SWEEP_SCHEMA = "exodesign.sweep/1"
_SUBJECT_FILE = re.compile(r"^\d{5}\.json$")
_OUTPUTS = {"sweep.json", "subjects", "summary.csv", "summary.parquet", "population.png"}


@dataclass(frozen=True)
class SweepResult:
    """Rows of a sweep in index order, and how many were computed in this run (not resumed)."""

    rows: list
    computed: int
    resumed: int

    @property
    def failed(self) -> list:
        return [r for r in self.rows if r["status"] != "ok"]


def sweep_plan(out, population, indices, options) -> tuple:
    """Check the output folder against this run; return ``(manifest, done {index: row})``.

    Raises
    ------
    InputError
        If the folder holds files that are not this tool's, or a sweep with another
        population, selection or options (naming the file or the field).
    """
    out = Path(out)
    manifest = {"schema": SWEEP_SCHEMA, "population": population.name, "population_sha256": population.digest,
                "indices": [int(i) for i in indices], "options": options,
                "units": {"options": "m, fraction (assist), kg (payload)", "rows": "in the column names; profile "
                          "and attachment constants in m"}}
    if not out.exists():
        return manifest, {}
    if not out.is_dir():
        raise InputError(f"--out {out} is a file, not a folder")
    names = {p.name for p in out.iterdir()}
    if not names:
        return manifest, {}
    foreign = sorted(names - _OUTPUTS)
    if "sweep.json" not in names or foreign:
        raise InputError(f"--out {out} holds files that are not this tool's ({', '.join(foreign or sorted(names))}); "
                         "choose a new or empty folder")
    try:
        old = json.loads((out / "sweep.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"--out {out}: sweep.json cannot be read ({exc})") from None
    if not isinstance(old, dict) or old.get("schema") != SWEEP_SCHEMA:
        raise InputError(f"--out {out}: sweep.json is not an {SWEEP_SCHEMA} manifest")
    for k in ("population_sha256", "indices", "options"):
        if old.get(k) != manifest[k]:
            what = {"population_sha256": "population file", "indices": "selection (--sample/--sex/--seed)",
                    "options": "sizing options"}[k]
            raise InputError(f"--out {out} holds a sweep with another {what}; resume with the same arguments "
                             "or choose a new folder")
    done = {}
    sub = out / "subjects"
    if sub.exists():
        wanted = set(manifest["indices"])
        for p in sorted(sub.iterdir()):
            if not _SUBJECT_FILE.match(p.name):
                raise InputError(f"--out {out}: subjects/{p.name} is not this tool's file")
            try:
                row = json.loads(p.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise InputError(f"--out {out}: subjects/{p.name} cannot be read ({exc})") from None
            if not isinstance(row, dict) or row.get("index") != int(p.stem) or int(p.stem) not in wanted:
                raise InputError(f"--out {out}: subjects/{p.name} is not a row of this sweep")
            done[int(p.stem)] = row
    return manifest, done


def run_sweep(population, indices, out, executor, *, progress=None, **opts) -> SweepResult:
    """Size the people ``population.people[indices]``, writing each row into ``out`` as it completes.

    Parameters
    ----------
    population : Population
    indices : (m,) int, the selection (:func:`~exodesign.population.survey.sample_population`)
    out : path, the sweep folder (see the module docstring); resumed if it holds this sweep
    executor : LocalExecutor or DaskExecutor
    progress : callable(done, total, row) or None, called after each subject
    opts : sizing options (:data:`~exodesign.population.sizing_task.SIZING_DEFAULTS`)

    Returns
    -------
    SweepResult
    """
    indices = [int(i) for i in indices]
    if not indices:
        raise InputError("--sample: the selection is empty")
    options = sizing_options(**opts)
    out = Path(out)
    manifest, done = sweep_plan(out, population, indices, options)
    if not (out / "sweep.json").exists():
        atomic_write(out / "sweep.json", json.dumps(manifest, indent=1) + "\n")
    (out / "subjects").mkdir(parents=True, exist_ok=True)
    todo = [i for i in indices if i not in done]
    rows = dict(done)
    n0 = len(done)
    if progress is not None and n0:
        progress(n0, len(indices), None)
    items = ((i, (i, population.people[i].to_dict(), options)) for i in todo)
    for k, (i, row) in enumerate(executor.run(sweep_task, items)):
        atomic_write(out / "subjects" / f"{i:05d}.json", json.dumps(row) + "\n")
        rows[i] = row
        if progress is not None:
            progress(n0 + k + 1, len(indices), row)
    return SweepResult([rows[i] for i in indices], len(todo), n0)


def read_rows(out) -> list:
    """The rows already written into a sweep folder (index order)."""
    sub = Path(out) / "subjects"
    return [json.loads(p.read_text()) for p in sorted(sub.glob("*.json"))]


def summary_columns(rows) -> dict:
    """Arrays for the summary plots: stature and lower-thigh girth [m], ``ok`` and the plotted columns."""
    ok = np.array([r["status"] == "ok" for r in rows])

    def col(k, scale=1.0):
        return np.array([scale * r[k] if r.get(k) is not None else np.nan for r in rows], dtype=float)

    cols = {"ellipse a [mm]": col("a", 1e3), "ellipse b [mm]": col("b", 1e3), "circle R [mm]": col("R", 1e3),
            "D height c3 [mm]": col("c3", 1e3), "peak force at 100 % [N]": col("peak_force_N"),
            "deliverable assistance [%]": col("max_assist_fraction", 100.0)}
    return {"stature_m": col("stature_mm", 1e-3), "girth_m": col("lower_thigh_circumference_mm", 1e-3), "ok": ok,
            "columns": cols, "csv_columns": list(ROW_COLUMNS)}
