"""Result tables as CSV text or Parquet bytes (pyarrow, optional): no file I/O here."""

from __future__ import annotations

import csv
import io
import math

__all__ = ["rows_to_csv", "rows_to_parquet", "have_pyarrow"]


def _cell(v):
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return "" if v is None else str(v)


def rows_to_csv(rows, columns=None, *, comments=()) -> str:
    """CSV text of a list of dicts (columns: ``columns`` or the union in first-seen order).

    Non-finite floats and None are written as empty cells (a CSV has no NaN); ``comments``
    are written first as ``# `` lines (units, provenance).
    """
    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    buf = io.StringIO()
    for c in comments:
        buf.write(f"# {c}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def have_pyarrow() -> bool:
    """True if pyarrow can be imported (Parquet output is then written beside the CSV)."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def rows_to_parquet(rows, columns=None) -> bytes:
    """Parquet bytes of a list of dicts (needs pyarrow; None/missing cells are nulls)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    return buf.getvalue().to_pybytes()
