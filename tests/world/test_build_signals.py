"""Signals during a world build: pool workers never inherit the parent's handlers (issue 11, #1).

``uasnav sim`` installs SIGINT/SIGTERM handlers that only set a stop flag. The world builder's
forked pool used to inherit them, so ``Pool.terminate()`` could wait forever for a worker that
ignored SIGTERM, and a SIGTERM during the first start (which builds the world) did nothing.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uasnav.signals import init_worker, signals_blocked

# A small procedural world with enough conditions that its render pool is busy for seconds.
_SMALL_SPEC = {
    "area_width_m": 240.0,
    "area_height_m": 180.0,
    "grid": {"rows": 2, "cols": 2, "spacing_east_m": 40.0, "spacing_north_m": 30.0},
    "conditions": [
        "reference",
        "spring-noon-clear",
        "summer-evening-clear",
        "autumn-noon-clear",
        "autumn-morning-haze",
        "winter-bare-noon-clear",
        "winter-snow-noon-clear",
        "winter-snow-evening-clear",
    ],
}

# `uasnav sim --world residential-block` as a user runs it, with the preset made small.
_SIM_WITH_SMALL_PRESET = """
import json, sys
import uasnav.world
from uasnav.cli import main
from uasnav.world.spec import load_preset as _load_preset
changes = json.loads(sys.argv[1])
uasnav.world.load_preset = lambda name="residential-block": _load_preset(name).replaced(**changes)
sys.exit(main(["sim", "--world", "residential-block", "--no-camera", "--stream-port", "0",
               "--api-local-port", "0", "--gcs-local-port", "0"]))
"""


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    found: set[int] = set()
    frontier = [pid]
    while frontier:
        parent = frontier.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                kids = {int(k) for k in (task / "children").read_text().split()}
            except OSError:
                continue
            frontier.extend(kids - found)
            found |= kids
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _handlers_in_worker() -> tuple[int, int]:
    return int(signal.getsignal(signal.SIGTERM)), int(signal.getsignal(signal.SIGINT))  # type: ignore[arg-type]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_pool_workers_reset_inherited_handlers_and_terminate_at_once() -> None:
    previous = {s: signal.signal(s, lambda *_: None) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        context = multiprocessing.get_context("fork")
        with signals_blocked():
            pool = context.Pool(1, initializer=init_worker, initargs=(os.getpid(),))
        with pool:
            assert pool.apply(_handlers_in_worker) == (int(signal.SIG_DFL), int(signal.SIG_IGN))
            busy = pool.apply_async(time.sleep, (60.0,))
            time.sleep(0.2)
            assert not busy.ready()
            started = time.monotonic()
            pool.terminate()  # a worker with the parent's no-op handler would ignore this forever
            pool.join()
            assert time.monotonic() - started < 10.0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_sigterm_during_the_first_world_build_of_uasnav_sim_ends_promptly_without_orphans(
    tmp_path: Path,
) -> None:
    home = tmp_path / "home"  # an empty cache: `uasnav sim` builds the preset first
    env = dict(os.environ, HOME=str(home), UASNAV_CACHE=str(home / ".cache" / "uasnav"))
    env["UASNAV_WORLD_WORKERS"] = "2"
    process = subprocess.Popen(
        [sys.executable, "-c", _SIM_WITH_SMALL_PRESET, json.dumps(_SMALL_SPEC)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen: set[int] = set()
    try:
        # Wait until the reference render process and two pool workers run (bounded).
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and process.poll() is None:
            seen |= _children(process.pid)
            if len(seen) >= 3:
                break
            time.sleep(0.05)
        assert len(seen) >= 3, f"the build never started its render pool (children {sorted(seen)})"
        time.sleep(0.3)  # the workers are busy rendering now
        seen |= _children(process.pid)
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=30)  # a hang here is the bug
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(10)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "interrupted (SIGTERM)" in stderr and "Traceback" not in stderr
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(_alive(pid) for pid in seen):
        time.sleep(0.05)
    assert not [pid for pid in seen if _alive(pid)], "render processes outlived uasnav sim"
    cache = home / ".cache" / "uasnav" / "worlds" / "residential-block"
    assert not (cache / "manifest.json").exists()  # an interrupted build is never taken for a world
