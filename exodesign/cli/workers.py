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

A :class:`Forked` is a lighter helper for a helper: one call ``fn(*args)`` in a child forked right away from a
process that already holds the inputs (a built kit: manifold3d solids, which do not pickle), so that nothing but the
result crosses the pipe (``multiprocessing`` refuses children to its daemon helpers, hence a bare ``os.fork``). The
same clean-up rules hold: the child dies with its parent, ignores SIGINT/SIGHUP, and writes no file. It forks only
where no native thread pool runs (not after a manifold3d boolean: TBB's workers make a fork deadlock-prone), so the
kit helper of ``exodesign fit``, which has built the kit, measures the elements itself.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import time
import traceback

__all__ = ["Worker", "Forked", "can_fork"]


def can_fork() -> bool:
    """Whether helpers can be forked here (``multiprocessing``'s ``fork`` start method exists)."""
    import multiprocessing as mp

    return "fork" in mp.get_all_start_methods()


class _RemoteTraceback(Exception):
    """The traceback of an exception raised in a helper process (its text)."""

    def __str__(self):
        return self.args[0]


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


def _native_threads():
    """The number of threads of this process, native ones included (Linux ``/proc/self/task``), or None."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return None


#: [pid, threads]: the fewest threads this process was seen to run (at this module's import, and after each fork of
#: a Forked): the interpreter's and numpy's BLAS pool, before any manifold3d boolean could start TBB's workers.
#: OpenBLAS is fork-safe (it stops its pool around a fork), so the count may drop: hence the fewest.
_LEAST_THREADS = [os.getpid(), _native_threads()]


def _no_foreign_threads() -> bool:
    """Whether this process runs no more threads than the fewest it was seen to run, in the process that imported
    this module.

    ``threading`` sees only Python's threads, not a library's own pool: manifold3d starts TBB worker threads at its
    first boolean. A child forked beside such a thread inherits the locks it held at that instant and may wait for
    them for ever (reproduced: a child stuck on a futex, its parent blocked reading the pipe for ever). So: False in a
    process with more threads than that, in a forked child of the importer (its parent's pool state was copied,
    perhaps mid-lock), or where threads cannot be counted (no ``/proc``); the caller then runs inline.
    """
    pid, n0 = _LEAST_THREADS
    n = _native_threads()
    return n is not None and n0 is not None and pid == os.getpid() and n <= n0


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


def _serve(conn, parent_end, prepare, parent_pid) -> None:
    """The helper's life: prepare (import), wait for one job, run it, send back the outcome."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # a SIGTERM sent meanwhile ends it now
    _die_with_parent()
    parent_end.close()  # so that recv() sees EOF when the parent goes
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
    try:
        out = ("ok", fn(*args))
    except BaseException as exc:  # noqa: BLE001 - every outcome goes back to the main process
        out = ("err", exc, "".join(traceback.format_exception(exc)))
    times = {"prepare_s": t_prep, "job_s": time.perf_counter() - t0}
    try:
        try:
            conn.send((*out, times))
        except Exception as exc:  # noqa: BLE001 - an unpicklable result or exception: send its text
            conn.send(("err", RuntimeError(f"helper process: {type(exc).__name__}: {exc}"),
                       out[-1] if out[0] == "err" else "", times))
    except OSError:
        pass
    os._exit(0)


class Worker:
    """One helper process for one job (see the module docstring).

    Parameters
    ----------
    name : str, what it does (in error messages)
    prepare : tuple of str, modules to import while waiting for the job
    parallel : bool, fork a process; False: run the job inline in :meth:`result`

    Attributes
    ----------
    parallel : bool, the job runs in a helper process (False: inline)
    times : dict, ``prepare_s`` (imports in the helper), ``job_s`` (the job), ``wait_s`` (the main
        process waiting in :meth:`result`) [s]
    """

    def __init__(self, name: str, prepare=(), *, parallel: bool = True):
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
            self._proc = ctx.Process(target=_serve, args=(theirs, ours, tuple(prepare), os.getpid()),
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
            out = fn(*args)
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
        exc = msg[1]
        exc.__cause__ = _RemoteTraceback(msg[2])
        raise exc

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


class Forked:
    """``fn(*args)`` in a child process forked now, its result sent back pickled; inline where that cannot be.

    The child shares the parent's memory as it was at the fork (``args`` are not pickled). It is forked only from a
    process that runs one Python thread and no native thread started since this module's import, in the process that
    imported it (:func:`_no_foreign_threads`: Linux), with ``parallel`` True; otherwise :meth:`result` calls
    ``fn(*args)`` itself: the same result. A process that has run a manifold3d boolean has TBB's worker threads, and
    a fork beside them can deadlock the child: a Forked there runs inline (so the kit helper of ``exodesign fit``,
    itself a forked child that has built the kit, measures every part itself). An exception in the child is raised
    again by :meth:`result`, with the child's traceback as its ``__cause__``.

    Parameters
    ----------
    fn : callable
    *args : its arguments
    parallel : bool, keyword only, fork a child (False: run inline in :meth:`result`)
    """

    def __init__(self, fn, *args, parallel: bool = True):
        self._fn, self._args = fn, args
        self._pid = self._fd = None
        self.parallel = bool(parallel and hasattr(os, "fork") and threading.active_count() == 1
                             and _no_foreign_threads())
        if not self.parallel:
            return
        r, w = os.pipe()
        _flush_std()
        parent = os.getpid()
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            pid = os.fork()
        except OSError:  # no process to be had: inline
            os.close(r)
            os.close(w)
            self.parallel = False
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            return
        if pid == 0:  # the child: never returns
            try:
                os.close(r)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                for sig in (signal.SIGINT, signal.SIGHUP):
                    signal.signal(sig, signal.SIG_IGN)
                signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
                _die_with_parent()
                if os.getppid() != parent:  # the parent died before the death signal was asked for: an orphan
                    os._exit(1)
                try:
                    out = ("ok", fn(*args))
                except BaseException as exc:  # noqa: BLE001 - every outcome goes back to the parent
                    out = ("err", exc, "".join(traceback.format_exception(exc)))
                try:
                    data = pickle.dumps(out)
                except Exception as exc:  # noqa: BLE001 - an unpicklable result or exception: its text
                    data = pickle.dumps(("err", RuntimeError(f"helper process: {type(exc).__name__}: {exc}"),
                                         out[-1] if out[0] == "err" else ""))
                with os.fdopen(w, "wb") as f:
                    f.write(data)
            finally:
                os._exit(0)
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        os.close(w)
        self._pid, self._fd = pid, r
        n = _native_threads()
        if n is not None and _LEAST_THREADS[1] is not None and _LEAST_THREADS[0] == os.getpid():
            _LEAST_THREADS[1] = min(_LEAST_THREADS[1], n)  # a fork-safe pool stopped for the fork

    @property
    def pid(self):
        """The child's process id while it runs, None inline or once collected."""
        return self._pid

    def result(self):
        """``fn(*args)``'s return value (the child's, or computed here); its exception is raised here."""
        if not self.parallel:
            return self._fn(*self._args)
        if self._pid is None:
            raise RuntimeError("the helper process was stopped or its result already taken")
        with os.fdopen(self._fd, "rb") as f:
            self._fd = None
            data = f.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        try:
            msg = pickle.loads(data)  # nothing or a part of it: the child was killed (a signal, the OOM killer)
        except (pickle.UnpicklingError, EOFError, ValueError) as exc:
            raise RuntimeError(f"the helper process ended without a result (wait status {status})") from exc
        if msg[0] == "ok":
            return msg[1]
        exc = msg[1]
        exc.__cause__ = _RemoteTraceback(msg[2])
        raise exc

    def stop(self) -> None:
        """Terminate the child if it runs and reap it (idempotent)."""
        pid, self._pid = self._pid, None
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if pid is None:
            return
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
