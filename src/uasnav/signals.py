"""One way for a long-running command to stop on SIGINT or SIGTERM: :func:`stop_on_signals`.

Both signals end a run the same way: they set an event the run polls (the simulator loop, the
navigator's operator stop), so that results are written and children ended by the code that
owns them, not by an exception at an arbitrary line. Outside the main thread (where Python
cannot install handlers) the event is returned unarmed.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def stop_on_signals(signals: tuple[signal.Signals, ...] = STOP_SIGNALS) -> Iterator[threading.Event]:
    """An event set by any of ``signals`` while the block runs; the previous handlers come back after."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in signals}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


__all__ = ["STOP_SIGNALS", "stop_on_signals"]
