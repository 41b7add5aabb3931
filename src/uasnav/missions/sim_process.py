"""The simulator as its own process, for SITL missions: ``python -m uasnav.missions.sim_process CONFIG``.

``CONFIG`` is a JSON :class:`~uasnav.sim.simulator.SimConfig` (the mission runner writes it: the
world folder, the start position over the start landmark, free ports, the log folder). Once the
simulator is up, one line ``UASNAV_SIM_READY {json urls}`` on stdout tells the runner where to
connect; SIGINT/SIGTERM stop it cleanly (logs flushed, sockets closed). Everything else a user
would want from this process, ``uasnav sim`` offers interactively; this entry exists because a
runner needs a machine-readable readiness line and the start position.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from pathlib import Path

READY_PREFIX = "UASNAV_SIM_READY "


def main(argv: list[str]) -> int:
    import logging

    from uasnav.sim.simulator import SimConfig, Simulator

    if len(argv) != 1:
        print("usage: python -m uasnav.missions.sim_process CONFIG.json", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    config = SimConfig.model_validate(json.loads(Path(argv[0]).read_text(encoding="utf-8")))
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    with Simulator(config) as sim:
        print(READY_PREFIX + json.dumps(sim.urls()), flush=True)
        sim.run(None, stop=stop)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
