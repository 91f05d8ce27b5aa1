"""Progress of a long run: tqdm or rich when installed, a plain line on stderr otherwise."""

from __future__ import annotations

import sys
import time

__all__ = ["progress_bar"]


class _Plain:
    """``done/total (pct), failed, ETA`` on stderr, at most every ``every_s`` seconds (and at the end)."""

    def __init__(self, desc, stream, every_s=5.0):
        self.desc, self.stream, self.every_s = desc, stream, every_s
        self.t0 = time.perf_counter()
        self.last = -1e9

    def __call__(self, done, total, failed):
        now = time.perf_counter()
        if done < total and now - self.last < self.every_s:
            return
        self.last = now
        rate = done / max(now - self.t0, 1e-9)
        eta = (total - done) / rate if rate > 0 else float("inf")
        print(f"{self.desc}: {done}/{total} ({100.0 * done / total:.0f} %), {failed} failed, "
              f"{now - self.t0:.0f} s, ETA {eta:.0f} s", file=self.stream, flush=True)

    def close(self):
        pass


class _Tqdm:
    def __init__(self, desc, total, stream):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, file=stream, unit="subject", dynamic_ncols=True)

    def __call__(self, done, total, failed):
        self.bar.update(done - self.bar.n)
        self.bar.set_postfix(failed=failed, refresh=False)

    def close(self):
        self.bar.close()


def progress_bar(desc: str, total: int, *, stream=None, plain: bool = False):
    """A progress callback ``cb(done, total, row)`` with ``cb.close()``; counts rows whose status is not ok.

    Uses tqdm when importable (and ``plain`` is False), else plain lines on ``stream`` (stderr).
    """
    stream = stream or sys.stderr
    inner = None
    if not plain:
        try:
            inner = _Tqdm(desc, total, stream)
        except ImportError:
            inner = None
    inner = inner or _Plain(desc, stream)
    failed = [0]

    def cb(done, total_, row):
        if row is not None and row.get("status", "ok") != "ok":
            failed[0] += 1
        inner(done, total_, failed[0])

    cb.close = inner.close
    return cb
