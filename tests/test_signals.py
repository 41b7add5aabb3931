"""``uasnav.signals``: stop scopes nest, only the first signal unwinds, a watch on the parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from uasnav.signals import SignalInterrupt, StopEvent, stop_on_signals


def test_a_signal_sets_every_enclosing_stop_and_the_handlers_come_back() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with stop_on_signals() as outer:
        with stop_on_signals() as inner:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            assert inner.is_set() and inner.signal_name == "SIGTERM"
        assert outer.is_set() and outer.signal_name == "SIGTERM", "the sweep sees its mission's stop"
    assert signal.getsignal(signal.SIGTERM) == before


def test_only_the_first_signal_unwinds_a_starting_command() -> None:
    with stop_on_signals(interrupt_while_starting=True) as stop:
        with pytest.raises(SignalInterrupt) as unwound:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        assert unwound.value.signum == signal.SIGINT
        os.kill(os.getpid(), signal.SIGTERM)  # during the teardown the first one started
        time.sleep(0.05)
        assert stop.signal_name == "SIGINT", "the first signal is the one reported"


def test_after_start_up_a_signal_only_sets_the_event() -> None:
    with stop_on_signals(interrupt_while_starting=True) as stop:
        stop.started()
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert stop.is_set()


def test_a_signal_while_held_unwinds_when_the_block_ends_not_inside_it() -> None:
    """What a results folder needs between its lock and the run: the signal is kept, not lost."""
    reached_the_end_of_the_block = False
    with stop_on_signals(interrupt_while_starting=True) as stop:
        with pytest.raises(SignalInterrupt) as raised, stop.held():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the handler runs meanwhile: it must not unwind here
            reached_the_end_of_the_block = True
        assert raised.value.signum == signal.SIGTERM and stop.is_set()
        with stop.held():  # only the first signal unwinds: a second, held, does not
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
    assert reached_the_end_of_the_block and stop.signum == signal.SIGTERM


def test_nothing_held_nothing_raised() -> None:
    with stop_on_signals(interrupt_while_starting=True) as stop:
        with stop.held():
            pass
        assert not stop.is_set()
        with pytest.raises(SignalInterrupt):  # and the start-up unwinds on a signal again
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.5)


def test_a_signal_that_arrives_while_the_event_is_being_set_does_not_deadlock() -> None:
    """A second SIGTERM whose handler runs inside the first one's ``set()`` (the kernel's, after an
    agent's ``kill -9``, and another): with ``threading.Event``'s plain lock the nested ``set()``
    waited for itself and the simulator outlived its agent. The lock held here is the one
    ``set()`` holds."""
    child = (
        "import os, signal\n"
        "from uasnav.signals import stop_on_signals\n"
        "with stop_on_signals() as stop:\n"
        "    with stop._cond:  # as inside set(), when the next signal's handler runs\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "        for _ in range(1000):\n"
        "            pass  # the handler runs here, between bytecodes\n"
        "    print(stop.signal_name, stop.is_set(), flush=True)\n"
    )
    run = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0 and run.stdout.split() == ["SIGTERM", "True"], run.stderr


def _parent_of(child: str, sleep_s: float) -> subprocess.Popen[str]:
    """A process that starts ``child`` (Python code; its stdout is the parent's) and sleeps, to be
    killed so that the child is orphaned."""
    spawn = f"import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', {child!r}]); time.sleep({sleep_s})"
    return subprocess.Popen([sys.executable, "-c", spawn], stdout=subprocess.PIPE, text=True)


def test_the_parent_watch_stops_an_orphan() -> None:
    """``watch_parent`` as a simulator child uses it: its parent dies, it stops as on SIGTERM."""
    child = (
        "import os, sys, time\n"
        "from uasnav.signals import StopEvent, watch_parent\n"
        "stop = StopEvent(interrupt_while_starting=False)\n"
        "watch_parent(os.getppid(), stop, interval_s=0.05)\n"
        "print('ready', flush=True)\n"
        "stop.wait(30)\n"
        "print(stop.signal_name, flush=True)\n"
    )
    middle = _parent_of(child, 30.0)
    try:
        assert middle.stdout is not None
        assert middle.stdout.readline().strip() == "ready"
        middle.kill()
        middle.wait()
        assert middle.stdout.readline().strip() == "SIGTERM", "the orphan saw its parent go and stopped"
    finally:
        if middle.poll() is None:
            middle.kill()


def test_a_stop_whose_teardown_hangs_still_ends_the_process_and_says_where() -> None:
    """The simulator child's last resort: stopped, it ends within the deadline even if its main
    thread never returns from a call, and its log shows where it was stuck."""
    child = (
        "import threading, time\n"
        "from uasnav.signals import end_within_deadline_once_stopped\n"
        "stop = threading.Event()\n"
        "end_within_deadline_once_stopped(stop, 1.0)\n"
        "def stuck_in_teardown():\n"
        "    stop.set()\n"
        "    time.sleep(60)\n"
        "stuck_in_teardown()\n"
    )
    started = time.monotonic()
    run = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=50)
    assert run.returncode == 1, run.stderr
    assert time.monotonic() - started < 45.0  # 1 s after the stop, not the 60 s sleep
    assert "stuck_in_teardown" in run.stderr, run.stderr  # the stacks, main thread included


def _running(pid: int) -> bool:
    """Alive and not a zombie (an orphan's reaper may be slow)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_an_orphan_that_never_sees_its_stop_still_ends() -> None:
    """The deadline is armed by the parent's death too, not only by the event (which a thread
    stuck inside it would never let be set)."""
    child = (
        "import os, threading, time\n"
        "from uasnav.signals import end_within_deadline_once_stopped\n"
        "end_within_deadline_once_stopped(threading.Event(), 1.0, parent_pid=os.getppid(), poll_s=0.05)\n"
        "print(os.getpid(), flush=True)\n"
        "time.sleep(60)\n"
    )
    middle = _parent_of(child, 60.0)
    try:
        assert middle.stdout is not None
        orphan = int(middle.stdout.readline())
        middle.kill()
        middle.wait()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and _running(orphan):
            time.sleep(0.1)
        assert not _running(orphan), "the orphan outlived its deadline"
    finally:
        if middle.poll() is None:
            middle.kill()


def test_a_stop_that_ends_in_time_exits_as_it_would() -> None:
    child = (
        "import threading, time\n"
        "from uasnav.signals import end_within_deadline_once_stopped\n"
        "stop = threading.Event()\n"
        "end_within_deadline_once_stopped(stop, 30.0)\n"
        "stop.set()\n"
        "time.sleep(0.2)\n"
    )
    run = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=25)
    assert run.returncode == 0 and "Timeout" not in run.stderr, run.stderr


def test_outside_the_main_thread_the_event_is_unarmed() -> None:
    results: list[StopEvent] = []

    def worker() -> None:
        with stop_on_signals(interrupt_while_starting=True) as stop:
            results.append(stop)

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert results and not results[0].is_set()
