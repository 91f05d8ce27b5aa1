"""One executor interface: local processes (``concurrent.futures``) or a Dask distributed cluster.

``with open_executor(workers=N, scheduler=ADDRESS) as ex: for key, result in ex.run(fn, items): ...``
runs ``fn(item)`` for every ``(key, item)`` pair and yields the results as they
complete. ``fn`` must be a module-level function and the items picklable; every
task is a pure function of its item (seeded by its subject or sample index), so
the results do not depend on which executor runs them, nor in what order.

* ``workers=1`` and no scheduler: in this process, in order (no pickling).
* ``workers=N``: a ``ProcessPoolExecutor`` with the ``spawn`` start method (a fresh
  interpreter per worker: no forked solver or thread state).
* ``scheduler="tcp://host:8786"``: a ``dask.distributed.Client`` connected to an
  existing cluster. dask is optional (``pip install -e .[dask]``); an unreachable
  scheduler is an :class:`InputError` naming the address.
"""

from __future__ import annotations

import multiprocessing as mp
from contextlib import contextmanager

from ..checks import InputError, check_range

__all__ = ["LocalExecutor", "DaskExecutor", "open_executor", "DEFAULT_CONNECT_TIMEOUT_S"]

#: Seconds to wait for a Dask scheduler before giving up.
DEFAULT_CONNECT_TIMEOUT_S = 5.0


class LocalExecutor:
    """Tasks in this process (``workers=1``) or in ``workers`` spawned processes."""

    def __init__(self, workers: int = 1):
        if isinstance(workers, bool) or not isinstance(workers, int):
            raise InputError(f"--workers = {workers!r} must be an integer")
        self.workers = int(check_range("--workers", workers, 1, 512))
        self._pool = None

    def __repr__(self) -> str:
        return f"LocalExecutor(workers={self.workers})"

    def run(self, fn, items):
        """Yield ``(key, fn(item))`` for ``items`` = iterable of ``(key, item)``, as they complete."""
        items = list(items)
        if self.workers == 1 or len(items) <= 1:
            for key, item in items:
                yield key, fn(item)
            return
        from concurrent.futures import ProcessPoolExecutor, as_completed

        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"))
        futs = {self._pool.submit(fn, item): key for key, item in items}
        try:
            for f in as_completed(futs):
                yield futs[f], f.result()
        finally:
            for f in futs:
                f.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _probe(address: str, timeout_s: float) -> None:
    """Fail fast, in one line, on a malformed or unreachable TCP address (before a Client exists)."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address, strict=True)
        if scheme not in ("tcp", "tls"):
            return  # inproc://, ucx://: left to the Client
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {address}: not a scheduler address like tcp://host:8786 ({exc})") from None
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot reach a Dask scheduler ({exc.strerror or exc})") from None


class DaskExecutor:
    """Tasks on a Dask distributed cluster at ``address`` (``tcp://host:port``)."""

    def __init__(self, address: str, *, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S):
        try:
            from distributed import Client
        except ImportError:
            raise InputError(f"--scheduler {address}: dask is not installed; pip install 'exodesign[dask]'") from None
        self.address = address
        _probe(address, timeout_s)
        try:
            self.client = Client(address, timeout=f"{float(timeout_s)}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(f"--scheduler {address}: cannot reach a Dask scheduler ({reason})") from None

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r})"

    @property
    def workers(self) -> int:
        return sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values())

    def run(self, fn, items):
        """Yield ``(key, fn(item))`` as the cluster completes them."""
        from distributed import as_completed

        items = list(items)
        futs = {}
        for key, item in items:
            f = self.client.submit(fn, item, pure=False)
            futs[f] = key
        try:
            for f in as_completed(list(futs), loop=self.client.loop):
                yield futs[f], f.result()
        finally:
            self.client.cancel([f for f in futs if not f.done()])

    def close(self) -> None:
        self.client.close()


@contextmanager
def open_executor(workers: int = 1, scheduler: str | None = None):
    """The executor for ``--workers`` / ``--scheduler`` (the scheduler wins), closed on exit."""
    ex = DaskExecutor(scheduler) if scheduler else LocalExecutor(workers)
    try:
        yield ex
    finally:
        ex.close()
