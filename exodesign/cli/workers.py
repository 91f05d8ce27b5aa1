"""Helper processes of a command: forked early, importing their libraries while the main process works.

``exodesign fit`` spends its first seconds in the optimizer, on one core. A :class:`Worker` forked
before that (before CasADi is imported, while the process has no threads) imports what its job
needs (matplotlib for the report, trimesh and manifold3d for the kit) on the other core, then
waits for one job. On Linux it imports in the idle scheduling class where it may leave it again
(root, or an RLIMIT_NICE allowing nice 0), so that on a loaded machine the imports never take CPU
from the optimizer; the job itself runs at normal priority. The main process sends the job when its inputs exist and collects the result.

Clean-up is the point of this module, not an afterthought:

- :meth:`Worker.stop` terminates the process (SIGTERM, then SIGKILL) and waits for it; a command
  calls it before its staging folders are removed, so no helper writes into a folder being deleted.
- A helper resets SIGTERM to its default action (it dies at once) and ignores SIGINT and SIGHUP
  (a Ctrl-C or a closed terminal reaches the main process, whose clean-up stops the helpers). The
  three are blocked over the fork, so that none can run the parent's handler in the new process.
- On Linux a helper asks the kernel for SIGTERM when its parent dies (``PR_SET_PDEATHSIG``), and
  everywhere it exits when its pipe to the parent closes: a killed parent leaves no helper running.
- An exception in the job is sent back and raised again in the main process, with the helper's
  traceback as its ``__cause__`` (shown with ``--debug``).

Without ``fork`` (Windows), or with ``parallel=False``, a :class:`Worker` runs its job inline when
the result is asked for: the same functions, in the same order, in one process.

Two helpers can talk to each other over a :class:`Channel`, a duplex pipe made before both are forked (so each
inherits its end; the main process closes its copies once both run): a job gets its end where its arguments hold
:data:`PEER`. ``exodesign fit`` uses it to let the report helper, done with the report, measure chain elements for
the kit helper: their meshes go over as arrays, since a process that has run a manifold3d boolean must not fork
(TBB's worker threads make a fork deadlock-prone) and manifold3d's solids do not pickle. A job inline gets None.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import time
import traceback

__all__ = ["Worker", "Channel", "PeerEnd", "PEER", "RemoteTraceback", "remote_error", "send_outcome", "can_fork"]


def can_fork() -> bool:
    """Whether helpers can be forked here (``multiprocessing``'s ``fork`` start method exists)."""
    import multiprocessing as mp

    return "fork" in mp.get_all_start_methods()


class _Peer:
    """The placeholder :data:`PEER` (pickled by reference, so it stays itself across the pipe)."""

    def __reduce__(self):
        return "PEER"

    def __repr__(self):
        return "PEER"


#: In a job's arguments: the helper's end of its :class:`Channel` (a :class:`PeerEnd`), or None when it
#: has none or the job runs inline.
PEER = _Peer()


class PeerEnd:
    """One helper's end of a :class:`Channel`: the pipe (``send``, ``recv``, ``close``, as a
    ``multiprocessing`` connection) and the channel's shared task counters (:meth:`offer`, :meth:`take`).

    The counters let two helpers share one list of tasks without doing one twice: one helper offers ``n`` tasks
    (indices ``0 .. n-1``), each takes the next free index, one from the front and the other from the back, under a
    lock, until they meet. So whichever is free first does more, and a task is never done twice. The lock is a
    POSIX record lock (``fcntl.lockf``) on a file the channel opened, not a semaphore in shared memory: the kernel
    releases it when its holder dies, so a helper killed inside :meth:`take` cannot leave the other waiting for ever.

    Parameters
    ----------
    conn : ``multiprocessing`` connection, this helper's end of the pipe
    counters : (2,) shared int64 array (``multiprocessing`` ``RawArray`` or ``Array``)
    lockfile : file or None, opened before the fork (:class:`Channel` does); None: the lock of ``counters`` (a
        synchronized ``Array``, for a process that cannot inherit the file, e.g. a spawned one), which stays taken
        if its holder is killed
    """

    def __init__(self, conn, counters, lockfile=None):
        self._conn, self._counters, self._lockfile = conn, counters, lockfile

    @contextlib.contextmanager
    def _locked(self):
        if self._lockfile is None:
            with self._counters.get_lock():
                yield
            return
        import fcntl

        fcntl.lockf(self._lockfile, fcntl.LOCK_EX)  # per process: released by the kernel if this one dies
        try:
            yield
        finally:
            fcntl.lockf(self._lockfile, fcntl.LOCK_UN)

    def send(self, obj) -> None:
        self._conn.send(obj)

    def recv(self):
        return self._conn.recv()

    def close(self) -> None:
        self._conn.close()

    @property
    def counters(self) -> tuple:
        """``(next from the front, end)``: the tasks not taken yet are ``front .. end-1``."""
        with self._locked():
            return self._counters[0], self._counters[1]

    def offer(self, n: int) -> None:
        """Offer tasks ``0 .. n-1`` (replacing whatever was offered before)."""
        with self._locked():
            self._counters[0], self._counters[1] = 0, int(n)

    def take(self, *, back: bool = False):
        """The next free task's index (from the front, or with ``back`` from the back), or None when none is left."""
        with self._locked():
            front, end = self._counters[0], self._counters[1]
            if front >= end:
                return None
            if back:
                self._counters[1] = end - 1
                return end - 1
            self._counters[0] = front + 1
            return front


class Channel:
    """A duplex pipe and two shared task counters between two helpers, made before both are forked (each inherits
    the parent's two ends and the counters' shared memory).

    ``Worker(..., peer=channel.end(0))`` and ``Worker(..., peer=channel.end(1))``: each helper keeps its end and
    closes the other; its job gets a :class:`PeerEnd` for :data:`PEER`. The creator calls :meth:`close` once both
    are forked, so that an end reads EOF as soon as the other helper is gone (ended, killed or never started).
    Without ``fork`` (or ``parallel=False``) there is no pipe: :meth:`end` gives None and the jobs get None.

    Parameters
    ----------
    parallel : bool, make the pipe (False: none)
    """

    def __init__(self, parallel: bool = True):
        self._ends = self._counters = self._lockfile = None
        if parallel and can_fork():
            import multiprocessing as mp

            ctx = mp.get_context("fork")
            self._ends = ctx.Pipe(duplex=True)
            # [next from the front, end (exclusive)]: nothing offered yet; guarded by a record lock on _lockfile
            self._counters = ctx.RawArray("q", 2)  # (a shared-memory semaphore stays taken if its holder is killed)
            self._lockfile = tempfile.TemporaryFile()

    def end(self, k: int):
        """``(keep, drop, counters, lock file)`` for helper ``k`` (0 or 1), or None without a pipe."""
        if self._ends is None:
            return None
        return self._ends[k], self._ends[1 - k], self._counters, self._lockfile

    def close(self) -> None:
        """Close this process's copies of both ends and of the lock file (idempotent)."""
        ends, self._ends = self._ends, None
        for c in ends or ():
            c.close()
        lockfile, self._lockfile = self._lockfile, None
        if lockfile is not None:
            lockfile.close()


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a helper process (its text)."""

    def __str__(self):
        return self.args[0]


def send_outcome(conn, out, who: str, *extra) -> None:
    """Send a job's outcome over ``conn``: ``("ok", value)`` or ``("err", exception, traceback text)``, followed by
    ``extra``. If it does not pickle (whatever pickle raised; nothing was written), its text goes instead, as a
    RuntimeError naming ``who``; if the reader is gone (OSError), nothing."""
    try:
        try:
            conn.send((*out, *extra))
        except OSError:
            raise
        except Exception as exc:  # noqa: BLE001 - an unpicklable result or exception: send its text
            conn.send(("err", RuntimeError(f"{who}: {type(exc).__name__}: {exc}"),
                       out[-1] if out[0] == "err" else "", *extra))
    except OSError:
        pass


def remote_error(exc: BaseException, text: str) -> BaseException:
    """``exc``, raised in another process, with that process's traceback ``text`` as its ``__cause__``."""
    exc.__cause__ = RemoteTraceback(text)
    return exc


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


#: Blocked in the parent from just before the fork until the child has its own handlers: a signal in
#: between would otherwise run the parent's handler (an exception) in the child, outside its job.
_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


def _flush_std() -> None:
    """Flush stdout and stderr before a fork: a buffer copied into the child would be written twice."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def _can_leave_idle() -> bool:
    """Whether a process of ours may leave SCHED_IDLE again: the kernel allows it to root, or with an
    RLIMIT_NICE that permits nice 0 (>= 20; the default 0 does not), else a helper would stay idle."""
    if not hasattr(os, "SCHED_IDLE"):
        return False
    import resource

    soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
    return os.geteuid() == 0 or soft == resource.RLIM_INFINITY or soft >= 20


def _set_idle(pid: int, idle: bool) -> None:
    """Linux: put process ``pid`` (0: this one) in or out of the idle scheduling class (SCHED_IDLE).

    Only where it can leave it again (:func:`_can_leave_idle`); elsewhere, or if refused, nothing changes.
    """
    if _can_leave_idle():
        try:
            os.sched_setscheduler(pid, os.SCHED_IDLE if idle else os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


def _serve(conn, parent_end, prepare, parent_pid, peer=None) -> None:
    """The helper's life: prepare (import), wait for one job, run it, send back the outcome."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # a SIGTERM sent meanwhile ends it now
    _die_with_parent()
    parent_end.close()  # so that recv() sees EOF when the parent goes
    keep = None
    if peer is not None:
        ours, drop, counters, lockfile = peer
        drop.close()  # the other helper's end: our recv() sees EOF when that helper goes
        keep = PeerEnd(ours, counters, lockfile)
    if os.getppid() != parent_pid:  # the parent died before the death signal was armed
        os._exit(1)
    _set_idle(0, True)  # the imports take only CPU nobody else wants: never slow the optimizer down
    t0 = time.perf_counter()
    for name in prepare:
        try:
            __import__(name)
        except Exception:  # noqa: BLE001 - the job imports it again and its error goes back to the parent
            pass
    t_prep = time.perf_counter() - t0
    try:
        fn, args = conn.recv()
    except (EOFError, OSError):
        os._exit(0)  # no job came: the command ended early (bad input, infeasible, a signal)
    t0 = time.perf_counter()
    args = tuple(keep if a is PEER else a for a in args)
    try:
        out = ("ok", fn(*args))
    except BaseException as exc:  # noqa: BLE001 - every outcome goes back to the main process
        out = ("err", exc, "".join(traceback.format_exception(exc)))
    times = {"prepare_s": t_prep, "job_s": time.perf_counter() - t0}
    if keep is not None:  # the job is over: the other helper reads EOF now, not once the main process has read
        keep.close()  # our outcome (a send to it blocks while the main process waits for that other helper)
    send_outcome(conn, out, "helper process", times)
    os._exit(0)


class Worker:
    """One helper process for one job (see the module docstring).

    Parameters
    ----------
    name : str, what it does (in error messages)
    prepare : tuple of str, modules to import while waiting for the job
    parallel : bool, fork a process; False: run the job inline in :meth:`result`
    peer : ``Channel.end(k)`` or None, the helper's end of a :class:`Channel` (its job gets it for :data:`PEER`)

    Attributes
    ----------
    parallel : bool, the job runs in a helper process (False: inline)
    times : dict, ``prepare_s`` (imports in the helper), ``job_s`` (the job), ``wait_s`` (the main
        process waiting in :meth:`result`) [s]
    """

    def __init__(self, name: str, prepare=(), *, parallel: bool = True, peer=None):
        self.name = name
        self.times: dict = {}
        self._job = None
        self._proc = self._conn = None
        self._inline = not (parallel and can_fork())
        self.parallel = not self._inline
        if not self._inline:
            import multiprocessing as mp

            ctx = mp.get_context("fork")
            ours, theirs = ctx.Pipe()
            _flush_std()
            self._proc = ctx.Process(target=_serve, args=(theirs, ours, tuple(prepare), os.getpid(), peer),
                                     name=f"exodesign-{name}", daemon=True)
            blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
            try:
                self._proc.start()
            except OSError:  # no process to be had (EAGAIN, ENOMEM): the job runs inline
                self._proc = None
                ours.close()
                self._inline, self.parallel = True, False
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)  # a pending signal reaches us here
            theirs.close()
            if self._proc is not None:
                self._conn = ours

    @property
    def pid(self):
        """The helper's process id, or None when the job runs inline."""
        return None if self._proc is None else self._proc.pid

    def submit(self, fn, *args) -> None:
        """Start ``fn(*args)`` in the helper (``fn`` and ``args`` are pickled), or keep it for :meth:`result`."""
        if self._inline:
            self._job = (fn, args)
            return
        if self._proc is None:
            raise RuntimeError(f"the {self.name} process was stopped")
        _set_idle(self._proc.pid, False)  # the job runs at normal priority (its imports may still be going)
        try:
            self._conn.send((fn, args))
        except OSError:  # the helper is gone (killed); a BrokenPipeError would read as `| head` (exit 0) in main
            self._proc.join(1.0)
            raise RuntimeError(f"the {self.name} process ended before it got its input "
                               f"(exit code {self._proc.exitcode})") from None

    def result(self):
        """The job's return value; its exception is raised here."""
        t0 = time.perf_counter()
        if self._inline:
            fn, args = self._job
            out = fn(*(None if a is PEER else a for a in args))
            self.times = {"prepare_s": 0.0, "job_s": time.perf_counter() - t0, "wait_s": time.perf_counter() - t0}
            return out
        if self._proc is None:
            raise RuntimeError(f"the {self.name} process was stopped")
        try:
            msg = self._conn.recv()
        except (EOFError, OSError):
            self._proc.join(1.0)
            raise RuntimeError(f"the {self.name} process ended without a result "
                               f"(exit code {self._proc.exitcode})") from None
        self.times = {**msg[-1], "wait_s": time.perf_counter() - t0}
        self.stop()
        if msg[0] == "ok":
            return msg[1]
        raise remote_error(msg[1], msg[2])

    def stop(self, timeout: float = 2.0) -> None:
        """Terminate the helper if it runs and wait for it (idempotent)."""
        p, self._proc = self._proc, None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if p is None:
            return
        if p.is_alive():
            p.terminate()
            p.join(timeout)
            if p.is_alive():
                p.kill()
        p.join()
        p.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
