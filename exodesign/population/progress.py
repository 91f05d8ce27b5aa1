"""Progress of a long run: a tqdm bar, else a rich bar, when installed; a plain line on stderr otherwise.

Both bar libraries are optional (``pip install 'exodesign[population]'`` brings tqdm) and imported
only here, when a bar is made. ``plain=True`` (the commands' ``--plain-progress``) asks for the plain
lines even when a library is there, e.g. for a log file.
"""

from __future__ import annotations

import sys
import time

__all__ = ["progress_bar", "stage_progress", "bar_backend"]


class _Plain:
    """``desc: done/total (pct), failed, elapsed, ETA`` on ``stream``, at most every ``every_s`` seconds
    (and always at the first and the last step)."""

    def __init__(self, desc, total, stream, every_s=5.0):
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
        print(f"{self.desc}: {done}/{total} ({100.0 * done / max(total, 1):.0f} %), {failed} failed, "
              f"{now - self.t0:.0f} s, ETA {eta:.0f} s", file=self.stream, flush=True)

    def close(self):
        pass


class _Tqdm:
    def __init__(self, desc, total, stream):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, file=stream, unit="task", dynamic_ncols=True)

    def __call__(self, done, total, failed):
        self.bar.update(done - self.bar.n)
        self.bar.set_postfix(failed=failed, refresh=False)

    def close(self):
        self.bar.close()


class _Rich:
    def __init__(self, desc, total, stream):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[failed]} failed"), TimeRemainingColumn(),
                                 console=Console(file=stream))
        self.task = self.progress.add_task(desc, total=total, failed=0)
        self.progress.start()

    def __call__(self, done, total, failed):
        self.progress.update(self.task, completed=done, total=total, failed=failed)

    def close(self):
        self.progress.stop()


def bar_backend(plain: bool = False) -> str:
    """``"tqdm"``, ``"rich"`` or ``"plain"``: what :func:`progress_bar` draws with (the first importable)."""
    if plain:
        return "plain"
    for name in ("tqdm", "rich"):
        try:
            __import__(name)
        except ImportError:
            continue
        return name
    return "plain"


def progress_bar(desc: str, total: int, *, stream=None, plain: bool = False):
    """A progress callback ``cb(done, total, row)`` with ``cb.close()``; counts rows whose status is not ok.

    Parameters
    ----------
    desc : str, what is counted (shown before the bar)
    total : int, number of steps
    stream : file or None, where the bar goes (default stderr)
    plain : bool, plain lines even when tqdm or rich is installed (:func:`bar_backend`)
    """
    stream = stream or sys.stderr
    kind = bar_backend(plain)
    inner = {"tqdm": _Tqdm, "rich": _Rich, "plain": _Plain}[kind](desc, total, stream)
    failed = [0]

    def cb(done, total_, row):
        if row is not None and row.get("status", "ok") != "ok":
            failed[0] += 1
        inner(done, total_, failed[0])

    cb.close = inner.close
    cb.backend = kind
    return cb


def stage_progress(*, stream=None, plain: bool = False):
    """A progress callback ``cb(stage, done, total, row=None)`` for a run in stages (``exodesign sizes``):
    one bar per stage (:func:`progress_bar`), the previous one closed when a new stage starts;
    ``cb.close()`` closes the last. ``row`` (a sweep row, or None) counts as failed when its status is
    not ok, as in :func:`progress_bar`."""
    state = {"stage": None, "bar": None}

    def cb(stage, done, total, row=None):
        if stage != state["stage"]:
            if state["bar"] is not None:
                state["bar"].close()
            state["stage"], state["bar"] = stage, progress_bar(stage, total, stream=stream, plain=plain)
        state["bar"](done, total, row)

    def close():
        if state["bar"] is not None:
            state["bar"].close()
            state["bar"] = None

    cb.close = close
    return cb
