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
    middle = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"import subprocess, sys; subprocess.Popen([sys.executable, '-c', {child!r}]); import time; time.sleep(30)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert middle.stdout is not None
        assert middle.stdout.readline().strip() == "ready"
        middle.kill()
        middle.wait()
        assert middle.stdout.readline().strip() == "SIGTERM", "the orphan saw its parent go and stopped"
    finally:
        if middle.poll() is None:
            middle.kill()


def test_outside_the_main_thread_the_event_is_unarmed() -> None:
    results: list[StopEvent] = []

    def worker() -> None:
        with stop_on_signals(interrupt_while_starting=True) as stop:
            results.append(stop)

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert results and not results[0].is_set()
