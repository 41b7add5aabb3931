"""The README's "Flying it from your own MAVSDK script": both scripts, exactly as printed, against
``uasnav sim`` (issue 18, "a client snippet"). Each must exit 0 after the vehicle took off and
landed, judged from the simulator's ground truth.

The scripts connect to the default port 14540 (and the gRPC one starts ``mavsdk_server`` on
50051): run in a network namespace (``unshare -n``).
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mavsdk3_support import mavsdk3_python, requires_mavsdk3
from sitl_support import sim_process

pytestmark = pytest.mark.sitl
README = Path(__file__).parents[2] / "README.md"


def readme_script(marker: str) -> str:
    """The ```python block of the README whose first line is ``# readme: <marker>``."""
    text = README.read_text(encoding="utf-8")
    head = f"```python\n# readme: {marker}\n"
    start = text.index(head) + len("```python\n")
    return text[start : text.index("```", start)]


def _fly(python: str, script: str, tmp_path: Path) -> None:
    path = tmp_path / "fly.py"
    path.write_text(script)
    with sim_process(["--no-camera", "--log-dir", str(tmp_path)], dict(os.environ)) as sim:
        sim.wait_for_banner()
        run = subprocess.run(
            [python, str(path)],
            capture_output=True,
            text=True,
            timeout=180,
            cwd=tmp_path,
            start_new_session=True,
        )
        assert sim.stop(signal.SIGINT) == 0, sim.output[-2000:]
    assert run.returncode == 0, f"{run.stdout[-2000:]}\n{run.stderr[-2000:]}"
    assert run.stdout.strip().endswith("landed")
    with (tmp_path / "ground_truth.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert max(float(r["up_m"]) for r in rows) > 2.0  # it took off ...
    assert rows[-1]["armed"] == "0" and rows[-1]["on_ground"] == "1"  # ... and landed, disarmed


def test_readme_mavsdk4_script_takes_off_and_lands(tmp_path: Path) -> None:
    _fly(sys.executable, readme_script("mavsdk 4.x"), tmp_path)


@requires_mavsdk3
def test_readme_grpc_mavsdk_script_takes_off_and_lands(tmp_path: Path) -> None:
    python = mavsdk3_python()
    assert python is not None
    _fly(str(python), readme_script("mavsdk<4 (gRPC)"), tmp_path)
