"""``exodesign fit``'s pipeline: the report and the kit in helper processes (exodesign.cli.workers).

The parallel run writes what the serial run writes (the JSON numbers exactly, the same PNG, the
same meshes), and no helper outlives a failure, a SIGTERM or a killed parent.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exodesign.checks import InputError, check_range
from exodesign.cli import main
from exodesign.cli.workers import PEER, Channel, Worker, can_fork

pytestmark = pytest.mark.skipif(not can_fork(), reason="helpers need the fork start method")

FIT = ["fit", "--height", "1.75", "--mass", "75", "--starts", "1"]


def _children(pid):
    """Live (not zombie) child processes of ``pid``, from /proc."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def _alive(pid):
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] != "Z"


def _drop_seconds(obj):
    """``obj`` without its wall times (``seconds``, ``nlp_build_s``: the only things two runs may differ in)."""
    if isinstance(obj, dict):
        return {k: _drop_seconds(v) for k, v in obj.items() if k not in ("seconds", "nlp_build_s")}
    if isinstance(obj, list):
        return [_drop_seconds(v) for v in obj]
    return obj


def _files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def _ran_alone(request) -> bool:
    """Run this test again in a fresh, single-threaded pytest process when this one has other threads.

    ``fit`` forks its helpers only from a single-threaded process (it runs both jobs inline otherwise); a
    pytest-xdist worker has threads of its own. True when the child ran the test (and it passed).
    """
    import threading

    if threading.active_count() == 1:
        return False
    # the child must not recurse: it runs the test itself or fails
    assert os.environ.get("EXODESIGN_TEST_ALONE") != "1", f"{threading.active_count()} threads in the rerun"
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist",
                        request.node.nodeid], cwd=request.config.rootpath, capture_output=True, text=True,
                       env={**os.environ, "EXODESIGN_TEST_ALONE": "1"})
    assert r.returncode == 0 and re.search(r"\b1 passed\b", r.stdout), r.stdout[-4000:] + r.stderr[-2000:]
    return True


def test_parallel_fit_writes_what_a_serial_fit_writes(tmp_path, capsys, request):
    if _ran_alone(request):
        return
    par, ser = tmp_path / "par", tmp_path / "ser"
    assert main([*FIT, "--out", str(par / "designs"), "--cad", str(par / "cad"), "--timings"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"timings \[s\], parallel .*report [0-9.]+ \(helper imports [0-9.]+(; then waited [0-9.]+ for "
                     r"the kit's chain elements, measured [0-9.]+)?\); kit [0-9.]+", err), err
    if len(os.sched_getaffinity(0)) >= 2:  # the two helpers shared the chain elements' checks
        here, there = (int(v) for v in re.search(r"chain element parts measured: (\d+) here, (\d+) in the report "
                                                   r"helper", err).groups())
        n_parts = len(list((par / "cad" / "exo-175cm-M").glob("element_*.stl")))
        assert here + there == n_parts and n_parts >= 6, (here, there, n_parts)
        if there:  # it got the meshes (with none taken, the kit helper may have ended before they were all sent)
            assert re.search(r"report [0-9.]+ \(helper imports [0-9.]+; then waited [0-9.]+ for the kit's chain "
                             r"elements, measured [0-9.]+\)", err), err  # the report's own time apart from that
    assert _children(os.getpid()) == []  # both helpers are gone
    assert main([*FIT, "--out", str(ser / "designs"), "--cad", str(ser / "cad"), "--serial", "--timings"]) == 0
    assert "timings [s], serial (one process)" in capsys.readouterr().err
    _assert_same_outputs(par, ser)


def _assert_same_outputs(par, ser):
    """Two ``fit`` output trees (designs/, cad/) hold the same files, but for wall times and 3MF UUIDs."""
    from PIL import Image

    assert _files(par) == _files(ser)
    # the design JSON: every number identical, only the optimizer's wall time may differ
    jp = json.loads((par / "designs" / "exo-175cm-M.json").read_text())
    js = json.loads((ser / "designs" / "exo-175cm-M.json").read_text())
    assert _drop_seconds(jp) == _drop_seconds(js) and jp != {}
    # the report: the same pixels, of the size the report promises (16 x 10.5 in at 100 dpi)
    png = (par / "designs" / "exo-175cm-M_report.png").read_bytes()
    assert png == (ser / "designs" / "exo-175cm-M_report.png").read_bytes()
    with Image.open(par / "designs" / "exo-175cm-M_report.png") as im:
        assert im.format == "PNG" and im.size == (1600, 1050)
    # the kit: the same meshes byte for byte, the same BOM and report (but for its timing)
    kp, ks = par / "cad" / "exo-175cm-M", ser / "cad" / "exo-175cm-M"
    for name in _files(kp):
        a, b = (kp / name).read_bytes(), (ks / name).read_bytes()
        if name == "report.json":
            assert _drop_seconds(json.loads(a)) == _drop_seconds(json.loads(b))
        elif name == "plate.3mf":  # a zip whose model carries fresh UUIDs per run
            import zipfile

            def model(p):
                with zipfile.ZipFile(p) as z:
                    return re.sub(rb'p:UUID="[^"]*"', b"", z.read("3D/3dmodel.model"))

            assert model(kp / name) == model(ks / name)
        elif name == "report.txt":
            assert re.sub(r"[0-9.]+ s\b", "", a.decode()) == re.sub(r"[0-9.]+ s\b", "", b.decode())
        else:
            assert a == b, name


def test_a_failing_report_stops_the_running_kit(tmp_path, tmp_path_factory, monkeypatch, capsys, request):
    """The report fails while the kit is being built: the kit's helper is stopped, not awaited."""
    if _ran_alone(request):
        return
    request.getfixturevalue("remembered_optimum")
    import exodesign.cli.export as export_cmd
    import exodesign.plots

    marks = tmp_path_factory.mktemp("marks")

    def slow_kit(design, folder, **kw):  # in the kit's helper
        (Path(folder) / "element_1.stl").write_bytes(b"half a kit")
        (marks / "kit_pid").write_text(str(os.getpid()))
        time.sleep(120)

    def broken_report(*a, **k):  # in the report's helper
        deadline = time.monotonic() + 60
        while not (marks / "kit_pid").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        (marks / "failed_at").write_text(repr(time.monotonic()))
        raise RuntimeError("the figure could not be drawn")

    monkeypatch.setattr(export_cmd, "write_kit", slow_kit)
    monkeypatch.setattr(exodesign.plots, "report_png", broken_report)
    rc = main([*FIT, "--out", str(tmp_path / "designs"), "--cad", str(tmp_path / "cad")])
    returned = time.monotonic()
    err = capsys.readouterr().err
    assert rc == 3 and "internal error: RuntimeError: the figure could not be drawn" in err
    assert returned - float((marks / "failed_at").read_text()) < 15  # not the kit's 120 s
    assert not _alive(int((marks / "kit_pid").read_text()))
    assert _children(os.getpid()) == []
    assert list(tmp_path.iterdir()) == []  # no design, no report, no half kit, no staging folder


def test_a_helper_killed_before_its_job_is_an_internal_error(tmp_path, monkeypatch, capsys, request):
    """Its pipe is broken: exit 3 and one line, not main's `| head` case (exit 0, silent), nothing written."""
    if _ran_alone(request):
        return
    request.getfixturevalue("remembered_optimum")
    import exodesign.cli.fit as fit_cmd

    (tmp_path / "mods").mkdir()  # a module whose import kills the helper that imports it (as the OOM killer would)
    (tmp_path / "mods" / "exodesign_test_dies_on_import.py").write_text("import os\nos._exit(9)\n")
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    monkeypatch.setattr(fit_cmd, "_KIT_IMPORTS", ("exodesign_test_dies_on_import",))
    rc = main([*FIT, "--out", str(tmp_path / "designs"), "--cad", str(tmp_path / "cad")])
    err = capsys.readouterr().err
    assert rc == 3, err
    # "before it got its input" when it died before the job was sent; at idle priority on a loaded machine it
    # may import only once the job has made it normal: then "without a result" (the worker test below is exact)
    assert re.fullmatch(r"(.*\n)*exodesign: internal error: RuntimeError: the (kit|report) process ended (before it got "
                        r"its input|without a result) \(exit code 9\) \(rerun with --debug for the traceback\)\n", err), err
    assert _children(os.getpid()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["mods"]


def test_sigterm_during_the_kit_leaves_no_file_and_no_process(tmp_path):
    out, cad = tmp_path / "designs", tmp_path / "cad"
    p = subprocess.Popen([sys.executable, "-m", "exodesign.cli", *FIT, "--out", str(out), "--cad", str(cad)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while not cad.exists() and time.monotonic() < deadline and p.poll() is None:  # the kit has begun
            time.sleep(0.02)
        time.sleep(0.2)
        helpers = _children(p.pid)
        assert len(helpers) == 2, helpers  # the report's and the kit's
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + signal.SIGTERM, err
    assert "terminated by signal 15; nothing was written" in err
    assert not any(_alive(h) for h in helpers)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ the helper itself
def test_a_helper_returns_the_result_and_raises_the_error():
    with Worker("power") as w:
        assert w.pid is not None and _alive(w.pid)
        w.submit(pow, 2, 10)
        assert w.result() == 1024
        assert w.times["prepare_s"] >= 0 and w.times["job_s"] >= 0
    w = Worker("check", ("json",))
    w.submit(check_range, "--x", 5.0, 0.0, 1.0, "m")
    with pytest.raises(InputError, match=r"--x = 5 m is outside the valid range \[0, 1\] m") as info:
        w.result()
    assert "check_range" in str(info.value.__cause__)  # the helper's traceback, for --debug
    assert w.pid is None


def test_sending_to_a_killed_helper_raises_a_runtime_error_naming_it():
    w = Worker("power")
    os.kill(w.pid, signal.SIGKILL)
    deadline = time.monotonic() + 30
    while _alive(w.pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    with pytest.raises(RuntimeError, match=r"the power process ended before it got its input \(exit code -9\)"):
        w.submit(pow, 2, 3)
    w.stop()


def test_inline_helper_runs_in_this_process():
    w = Worker("inline", parallel=False)
    assert w.pid is None
    w.submit(os.getpid)
    assert w.result() == os.getpid()


def test_stop_terminates_a_busy_helper():
    w = Worker("sleeper")
    pid = w.pid
    w.submit(time.sleep, 120)
    time.sleep(0.2)
    t0 = time.monotonic()
    w.stop()
    assert time.monotonic() - t0 < 5 and not _alive(pid)
    with pytest.raises(RuntimeError, match="the sleeper process was stopped"):
        w.result()


def test_a_helper_dies_with_its_killed_parent(tmp_path):
    """SIGKILL leaves the parent no clean-up: the kernel (PR_SET_PDEATHSIG) or the closed pipe ends the helper."""
    code = ("import sys, time; from exodesign.cli.workers import Worker; w = Worker('orphan'); "
            "w.submit(time.sleep, 120) if sys.argv[1] == 'busy' else None; print(w.pid, flush=True); time.sleep(120)")
    for state in ("busy", "idle"):
        assert not _alive(_killed_parents_child(code, state)), state


def _killed_parents_child(code, *argv):
    """Run ``code`` (it prints its child's pid), SIGKILL it, give its child 10 s to die: the child's pid."""
    p = subprocess.Popen([sys.executable, "-c", code, *argv], stdout=subprocess.PIPE, text=True)
    pid = int(p.stdout.readline())
    assert _alive(pid)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    deadline = time.monotonic() + 10
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return pid


def test_a_helper_stopped_at_once_never_runs_its_parents_code():
    """SIGTERM right after the fork (a command failing at once): the new process dies, it never returns
    into the parent's code (where, as a copy of the parent, it would go on with the parent's work)."""
    code = ("import os, signal; from exodesign.cli import main; from exodesign.cli.workers import Worker\n"
            "signal.signal(signal.SIGTERM, lambda *a: 1 / 0)  # as main() does: the handler raises\n"
            "for _ in range(40):\n"
            "    Worker('x').stop()\n"
            "print('done', os.getpid(), flush=True)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["done", r.stdout.split()[1]] and r.stderr == "", (r.stdout, r.stderr)


@pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="Linux scheduling classes")
def test_a_helper_imports_idle_and_works_at_normal_priority():
    from exodesign.cli.workers import _can_leave_idle

    with Worker("prio", ("json",)) as w:
        time.sleep(0.2)
        waiting = os.sched_getscheduler(w.pid)
        w.submit(os.sched_getscheduler, 0)
        assert w.result() == os.SCHED_OTHER  # never a job starved by the idle class
    assert waiting == (os.SCHED_IDLE if _can_leave_idle() else os.SCHED_OTHER)


# ------------------------------------------------------------------ python -m exodesign.cli: the fast exit
def _run_cli_module(tmp_path, before, argv, **kw):
    """``python -m exodesign.cli *argv`` with ``before`` (Python) run first, in a fresh interpreter whose output
    is buffered as a user's is (no PYTHONUNBUFFERED), its stdout a pipe."""
    script = tmp_path / "run.py"
    script.write_text(f"import runpy, sys\nsys.argv = ['exodesign', *{argv!r}]\n{before}\n"
                      "runpy.run_module('exodesign.cli', run_name='__main__')\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    return subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, **kw)


def test_the_fast_exit_keeps_c_stdio_exit_handlers_and_the_exit_status(tmp_path):
    """What ``exit()`` would flush (C's stdio buffers: CasADi's and IPOPT's printf) and the ``atexit``
    handlers (here one that prints and one that writes a file) are not lost; the status is main's."""
    before = ("import atexit, ctypes\nctypes.CDLL(None).printf(b'printed by C\\n')\n"
              f"atexit.register(lambda: open({str(tmp_path / 'mark')!r}, 'w').write('handler'))\n"
              "atexit.register(print, 'printed at exit')")
    p = _run_cli_module(tmp_path, before, ["table"])
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert b"printed by C\n" in out and b"printed at exit\n" in out and b"design: exo-muscle-paper" in out
    assert (tmp_path / "mark").read_text() == "handler"
    p = _run_cli_module(tmp_path, "", ["table", str(tmp_path / "missing.json")])
    out, err = p.communicate(timeout=120)
    assert p.returncode == 2 and err.decode().count("\n") == 1 and "missing.json" in err.decode(), err
    # a console script may point at run(): importing the module runs nothing
    r = subprocess.run([sys.executable, "-c", "import sys; sys.argv = ['exodesign', 'table']; "
                        "import exodesign.cli.__main__ as m; print(callable(m.run))"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout == "True\n", r.stderr


def test_the_fast_exit_is_quiet_and_successful_when_the_reader_left(tmp_path):
    """``exodesign table | head -1``: the reader is gone before the buffered lines are flushed at the exit."""
    before = "import time\nprint('first line', flush=True)\ntime.sleep(1.0)"
    p = _run_cli_module(tmp_path, before, ["table"])
    assert p.stdout.readline() == b"first line\n"
    p.stdout.close()  # as head does
    err = p.stderr.read()
    assert p.wait(timeout=120) == 0, err
    assert b"Exception ignored" not in err and b"BrokenPipeError" not in err, err


# ------------------------------------------------------------------ Channel: one helper talking to another
def _ask(peer, x):
    """Helper 0's job: send ``x`` to the other helper, return its answer (or what recv raised)."""
    if peer is None:
        return ("inline", x)
    peer.send(x)
    try:
        return ("answer", peer.recv(), os.getpid())
    except (EOFError, ConnectionResetError):  # a socket pair: reset when our message was left unread
        return ("gone", os.getpid())


def _answer(peer, add):
    """Helper 1's job: answer the other helper's number plus ``add``."""
    if peer is None:
        return ("inline", add)
    x = peer.recv()
    peer.send(x + add)
    return ("served", os.getpid())


def _hang_up(peer):
    """Helper 1's job: read one message, then end without answering (its end closes with it)."""
    peer.recv()
    return "gone"


def test_two_helpers_talk_over_a_channel_and_inline_jobs_get_none():
    ch = Channel()
    with Worker("a", peer=ch.end(0)) as a, Worker("b", peer=ch.end(1)) as b:
        ch.close()
        ch.close()  # idempotent
        a.submit(_ask, PEER, 20)
        b.submit(_answer, PEER, 22)
        got_a, got_b = a.result(), b.result()
    assert got_a[:2] == ("answer", 42) and got_b[0] == "served"
    assert len({got_a[2], got_b[1], os.getpid()}) == 3  # two helpers, neither of them this process
    # inline (no fork, or parallel=False): no pipe, the jobs get None for PEER
    ch = Channel(parallel=False)
    assert ch.end(0) is None and ch.end(1) is None
    with Worker("a", parallel=False, peer=ch.end(0)) as a:
        a.submit(_ask, PEER, 5)
        assert a.result() == ("inline", 5)


def test_a_channel_reads_eof_when_the_other_helper_is_gone():
    """The other helper ended (its job returned without answering) or was never given a job and was stopped: the
    end reads EOF (or a reset, when what it sent was left unread), not a hang, because the creator and each helper
    closed the ends they do not use."""
    ch = Channel()
    with Worker("a", peer=ch.end(0)) as a, Worker("b", peer=ch.end(1)) as b:
        ch.close()
        b.submit(_hang_up, PEER)
        a.submit(_ask, PEER, 1)
        assert b.result() == "gone"
        assert a.result()[0] == "gone"
    ch = Channel()
    with Worker("a", peer=ch.end(0)) as a, Worker("b", peer=ch.end(1)) as b:
        ch.close()
        a.submit(_ask, PEER, 1)
        b.stop()  # killed before its job
        t0 = time.monotonic()
        assert a.result()[0] == "gone" and time.monotonic() - t0 < 30


# ------------------------------------------------------------------ fit's two helpers: the chain elements' hand-over
def _watchdog(seconds, *pids):
    """SIGKILL ``pids`` after ``seconds`` (a hang then fails the test instead of stalling the suite)."""
    import threading

    def kill():
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, TypeError):
                pass

    t = threading.Timer(seconds, kill)
    t.daemon = True
    t.start()
    return t


def _listen(peer):
    """A helper's job: wait for the other helper's message; what came and how long it took [s]."""
    t0 = time.monotonic()
    try:
        got = ("message", peer.recv())
    except (EOFError, OSError) as exc:
        got = ("eof", type(exc).__name__)
    return got, time.monotonic() - t0


def _big_outcome(peer, n):
    """A helper's job that never uses its end and returns ``n`` bytes (more than a socket buffer holds)."""
    return b"x" * n


def test_a_finished_job_closes_its_end_before_the_main_process_reads_its_outcome():
    """Helper b's job is over but its outcome waits for the main process, which waits for helper a first: a must
    read EOF now (b closed its end when its job returned), not once the main process has read b's outcome."""
    ch = Channel()
    with Worker("a", peer=ch.end(0)) as a, Worker("b", peer=ch.end(1)) as b:
        ch.close()
        dog = _watchdog(40, b.pid)
        try:
            a.submit(_listen, PEER)
            b.submit(_big_outcome, PEER, 16 << 20)
            got, waited = a.result()
            assert len(b.result()) == 16 << 20
        finally:
            dog.cancel()
    assert got[0] == "eof" and waited < 20, (got, waited)


def _report_and_kit_helpers(kit_job):
    """``fit``'s two helpers over a channel: the report helper's second task (:func:`_measure_timed`) against
    ``kit_job(peer)``; (the kit job's outcome, the report helper's wait [s]), a hang killed after 60 s."""
    ch = Channel()
    with Worker("report", peer=ch.end(0)) as rep, Worker("kit", peer=ch.end(1)) as kit:
        ch.close()
        dog = _watchdog(60, rep.pid, kit.pid)
        try:
            rep.submit(_measure_timed, PEER)
            kit.submit(kit_job, PEER)
            return kit.result(), rep.result()
        finally:
            dog.cancel()


def _hand_over_unposable(peer):
    """The kit helper's side of ``fit``: hand chain elements that cannot be posed (a kit without parts); the outcome
    of the helper's ``wait`` ("hung" after 20 s)."""
    import threading
    import types

    from exodesign.cli.fit import _elements_elsewhere

    helper, where = _elements_elsewhere(peer)
    kit = types.SimpleNamespace(print_profile=None, parts={}, down={})
    out = []

    def run():
        try:
            out.append(("returned", helper(kit, ["element_1"])()))
        except Exception as exc:  # noqa: BLE001 - what the caller of wait() sees
            out.append(("raised", repr(exc)))

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(20)
    return (out[0] if out else ("hung",)), where[0]


def _measure_timed(peer):
    """The report helper's second task, timed [s]."""
    from exodesign.cli.fit import _measure_for_kit

    t0 = time.monotonic()
    _measure_for_kit(peer)
    return time.monotonic() - t0


def test_meshes_that_cannot_be_sent_raise_in_the_kit_helper_and_release_the_report_helper():
    """posed_arrays fails in the sender thread: nothing is sent, so the report helper takes nothing. The kit
    helper's wait() measures the element itself and raises what that raises (here the same KeyError, from
    check_part; it does not wait for an answer to a question never asked), and the report helper reads EOF at
    once."""
    (outcome, where), waited = _report_and_kit_helpers(_hand_over_unposable)
    assert outcome == ("raised", "KeyError('element_1')") and where == 0, outcome
    assert waited < 15, waited


class _Unpicklable(Exception):
    def __reduce__(self):
        raise ValueError("this exception does not pickle")


def _failing_checks(print_profile, arrays):
    raise _Unpicklable("the elements could not be measured")


def _hand_over_arrays(peer):
    """The kit helper's side with arrays that pickle: the outcome of ``wait`` (its error's text)."""
    import types

    import numpy as np

    from exodesign.cli.fit import _elements_elsewhere

    helper, _ = _elements_elsewhere(peer)
    kit = types.SimpleNamespace(print_profile=None, parts={"element_1": (None, None)}, down={"element_1": None})
    import exodesign.fabrication.part_checks as pc

    pc.pose_part = lambda kit, name: (None, None)  # this helper's copy only: arrays without a solid
    pc._arrays = lambda posed: (np.zeros((3, 3)), np.zeros((1, 3), dtype=np.uint64))
    wait = helper(kit, ["element_1"])
    deadline = time.monotonic() + 30
    while peer.counters[0] < 1 and time.monotonic() < deadline:  # let the report helper take the element
        time.sleep(0.01)
    try:
        return ("returned", wait())
    except Exception as exc:  # noqa: BLE001 - what the caller of wait() sees
        return ("raised", type(exc).__name__, str(exc))


def test_an_error_that_does_not_pickle_reaches_the_kit_helper_as_its_text(monkeypatch):
    """The report helper's measuring raises an exception whose pickling raises (ValueError, not a PicklingError):
    its text goes to the kit helper, and the report helper's job (the report) still returns."""
    import exodesign.fabrication.part_checks as pc

    monkeypatch.setattr(pc, "check_posed_arrays", _failing_checks)  # before the fork: the report helper's copy
    outcome, waited = _report_and_kit_helpers(_hand_over_arrays)
    assert outcome[:2] == ("raised", "RuntimeError"), outcome
    assert re.fullmatch(r"report helper: ValueError: this exception does not pickle", outcome[2]), outcome
    assert waited < 15


def _take_all(peer, back, offer):
    """A helper's job: (offer ``offer`` tasks first, if not None), then take tasks from the front or the back until
    none is left, 5 ms each; the indices it took."""
    if offer is not None:
        peer.offer(offer)
        peer.send("offered")
    else:
        peer.recv()
    took = []
    while (k := peer.take(back=back)) is not None:
        took.append(k)
        time.sleep(0.005)
    return took


def test_two_helpers_share_the_tasks_from_both_ends_each_once():
    """The channel's counters: one helper offers 200 tasks and takes from the back, the other from the front; every
    task is taken once, both take some, each its own end's run of indices."""
    ch = Channel()
    with Worker("front", peer=ch.end(0)) as a, Worker("back", peer=ch.end(1)) as b:
        ch.close()
        b.submit(_take_all, PEER, True, 200)
        a.submit(_take_all, PEER, False, None)
        front, back = a.result(), b.result()
    assert sorted(front + back) == list(range(200))
    assert front and back and front == list(range(len(front))) and back == list(range(199, len(front) - 1, -1))


def _die_taking(peer, n):
    """A helper's job: offer ``n`` tasks, tell the other helper, then be killed (SIGKILL) inside the counters' lock,
    the way the OOM killer or a user's ``kill -9`` can catch a helper in :meth:`PeerEnd.take`."""
    peer.offer(n)
    peer.send("offered")
    with peer._locked():
        os.kill(os.getpid(), signal.SIGKILL)


def test_a_helper_killed_holding_the_counters_lock_does_not_stall_the_other():
    """The kit helper killed inside take() (while the report helper takes from the front, and the main process waits
    for the report first): the lock is released with its holder, so the other helper takes every task and answers
    within seconds; with a semaphore in shared memory it waited for ever, and ``fit`` with it."""
    ch = Channel()
    with Worker("front", peer=ch.end(0)) as a, Worker("dies", peer=ch.end(1)) as b:
        ch.close()
        b.submit(_die_taking, PEER, 7)
        a.submit(_take_all, PEER, False, None)
        assert a._conn.poll(30), "the other helper is stuck on the dead helper's lock"
        assert a.result() == list(range(7))
        with pytest.raises(RuntimeError, match=r"the dies process ended without a result \(exit code -9\)"):
            b.result()


def _slow_checks(print_profile, arrays):
    time.sleep(0.5)
    return {name: {"n": 1} for name in arrays}


def _kit_job_failing_after_the_hand_over(peer):
    """``fit``'s kit job whose kit fails (a pin's check raises) after ten chain elements were handed over."""
    import types

    import numpy as np

    import exodesign.cli.export as export
    import exodesign.fabrication.part_checks as pc
    from exodesign.cli.fit import _kit_job

    pc.pose_part = lambda kit, name: (None, None)  # this helper's copy only: arrays without a solid
    pc._arrays = lambda posed: (np.zeros((3, 3)), np.zeros((1, 3), dtype=np.uint64))

    def write_kit(design, folder, quick, helper):
        names = [f"element_{k}" for k in range(1, 11)]
        helper(types.SimpleNamespace(print_profile=None, parts=dict.fromkeys(names)), names)
        deadline = time.monotonic() + 30
        while peer.counters[0] < 1 and time.monotonic() < deadline:  # the report helper is on its first element
            time.sleep(0.01)
        raise ValueError("part pin_1: no manifold")

    export.write_kit = write_kit
    try:
        return ("returned", _kit_job(None, "unused", peer))
    except ValueError as exc:
        return ("raised", str(exc))


def test_a_failed_kit_withdraws_the_elements_the_report_helper_has_not_taken(monkeypatch):
    """The kit fails after handing ten elements over (0.5 s each in the report helper): the report helper finishes
    the one it is on and stops, instead of measuring all ten for nobody while the main process waits for it."""
    import exodesign.fabrication.part_checks as pc

    monkeypatch.setattr(pc, "check_posed_arrays", _slow_checks)  # before the fork: the report helper's copy
    outcome, waited = _report_and_kit_helpers(_kit_job_failing_after_the_hand_over)
    assert outcome == ("raised", "part pin_1: no manifold"), outcome
    assert waited < 2.5, waited  # 5 s and more when it measured all ten
