"""The real-vehicle backend: a PX4 drone (or any MAVLink vehicle) through MAVSDK, and a camera URL.

* **Link**: an ``udpin://HOST:PORT`` connection goes through the
  :class:`~uasnav.missions.mavlink_relay.MavlinkRelay`, which takes the vehicle's packets on
  that address and records every packet both ways into ``telemetry.tlog`` (MAVProxy and
  QGroundControl replay it); MAVSDK talks to the relay on loopback. Other links (serial, TCP,
  ``udpout``) connect directly and write no tlog (``result.json`` says so).
* **Pre-flight checks** (:func:`preflight`), each passed or failed with the reason: heartbeat,
  mode (reported, disarmed, on the ground), battery, camera frames at the expected rate and
  size and not blank, and the start landmark recognised in the live frame (``required`` only
  when the camera can already see the start area: in a dry run, or with
  ``start_check="ground"``; otherwise the navigator confirms it at altitude right after
  take-off and lands if it cannot). Any required failure refuses to arm.
* **Flight**: the failsafe is forced to ``land`` (without GPS the vehicle cannot return home);
  SIGINT or SIGTERM (Ctrl-C): before arming, the run unwinds at once (nothing flies); from
  take-off on, the navigator holds, then lands, and the run ends ``interrupted`` once the vehicle
  is down (a signal during the climb takes effect at the top of it).
* **No ground truth**: success is the agent's arrival at the goal and the vehicle's landing;
  the trajectory plot shows the navigator's estimate (and the vehicle's own position reports,
  when the tlog has any).

Faults are refused: injecting a blank camera or a link loss is for the simulator.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from uasnav.agent.navigator import is_blank
from uasnav.agent.sighting import SightingRecognizer
from uasnav.errors import ConfigError, MissionError
from uasnav.link.frame_source import CameraFrame, FrameSource, open_frame_source
from uasnav.link.vehicle import FlightMode, LandedState, Vehicle
from uasnav.missions.backend import MissionBackend, MissionLink, VehicleFailsafe
from uasnav.missions.plan import MissionPlan

_log = logging.getLogger(__name__)

DEFAULT_FRAME_SIZE_PX = (640, 480)
#: frames whose pixel standard deviation is below this are blank (the navigator's default)
BLANK_STD_THRESHOLD = 3.0


@dataclass(frozen=True)
class RealLinkOptions:
    """How to reach the vehicle and its camera, and how strict the pre-flight checks are."""

    connect_url: str
    camera_url: str
    min_battery: float = 0.5
    expected_size_px: tuple[int, int] = DEFAULT_FRAME_SIZE_PX
    start_check: Literal["auto", "ground", "air"] = "auto"
    connect_timeout_s: float = 20.0
    camera_open_timeout_s: float = 10.0
    camera_sample_s: float = 3.0
    #: the start landmark must be recognised before arming (a dry run, or ``start_check="ground"``)
    require_start_landmark: bool = False


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str
    required: bool = True


def battery_check(battery_remaining: float, min_battery: float) -> Check:
    """The charge fraction reported (NaN: none) is at least ``min_battery``; no telemetry refuses."""
    if not math.isfinite(battery_remaining):
        return Check("battery", False, "no battery telemetry")
    return Check(
        "battery",
        battery_remaining >= min_battery,
        f"{100 * battery_remaining:.0f}% (minimum {100 * min_battery:.0f}%)",
    )


def _camera_check(
    camera: FrameSource, options: RealLinkOptions, rate_hz: float
) -> tuple[Check, CameraFrame | None]:
    deadline = time.monotonic() + options.camera_sample_s
    frames: list[CameraFrame] = []
    while time.monotonic() < deadline:
        frame = camera.read(timeout_s=max(0.1, deadline - time.monotonic()))
        if frame is not None:
            frames.append(frame)
    if len(frames) < 2:
        return Check(
            "camera",
            False,
            f"{len(frames)} frame(s) in {options.camera_sample_s:.1f} s from {options.camera_url}",
        ), None
    span = frames[-1].timestamp_s - frames[0].timestamp_s
    measured_hz = (len(frames) - 1) / span if span > 0 else math.inf
    height, width = frames[-1].image_bgr.shape[:2]
    problems = []
    if measured_hz < 0.8 * rate_hz:
        problems.append(f"{measured_hz:.1f} frames/s < 80% of the expected {rate_hz:.1f}")
    if (width, height) != options.expected_size_px:
        problems.append(
            f"size {width}x{height}, expected {options.expected_size_px[0]}x{options.expected_size_px[1]}"
        )
    if is_blank(frames[-1].image_bgr, BLANK_STD_THRESHOLD):
        problems.append("frames are blank (lens cap? exposure?)")
    detail = "; ".join(problems) or f"{measured_hz:.1f} frames/s at {width}x{height}"
    return Check("camera", not problems, detail), frames[-1]


def preflight(
    vehicle: Vehicle,
    camera: FrameSource,
    recognizer: SightingRecognizer,
    plan: MissionPlan,
    options: RealLinkOptions,
) -> tuple[list[Check], CameraFrame | None]:
    """The checks of the module docstring (the vehicle is already connected)."""
    spec, grid, start = plan.spec, plan.grid, plan.start
    checks: list[Check] = []
    telemetry = vehicle.telemetry()
    checks.append(Check("heartbeat", telemetry.connected, f"autopilot on {options.connect_url}"))
    mode_ok = telemetry.flight_mode is not FlightMode.UNKNOWN and not telemetry.armed
    on_ground = telemetry.landed_state in (LandedState.ON_GROUND, LandedState.UNKNOWN)
    checks.append(
        Check(
            "mode",
            mode_ok and on_ground,
            f"mode {telemetry.flight_mode.value}, armed {telemetry.armed}, {telemetry.landed_state.value}",
        )
    )
    checks.append(battery_check(telemetry.battery_remaining, options.min_battery))
    camera_check, frame = _camera_check(camera, options, spec.vision.frame_rate_hz)
    checks.append(camera_check)
    required = options.require_start_landmark or options.start_check == "ground"
    if frame is None:
        checks.append(Check("start landmark", False, "no frame to recognise", required=required))
    else:
        candidates = [start, *grid.neighbours(start).values()]
        sighting = recognizer.recognise(frame.image_bgr, candidates)
        if sighting is not None and sighting.landmark_id == start.id:
            best = sighting.best
            detail = f"{start.id} recognised ({best.offset_east_m:+.1f} m east, {best.offset_north_m:+.1f} m north)"
            checks.append(Check("start landmark", True, detail, required=required))
        else:
            seen = "nothing" if sighting is None else sighting.landmark_id
            note = "" if required else "; will be confirmed at altitude after take-off"
            checks.append(
                Check(
                    "start landmark",
                    False,
                    f"{start.id} not recognised (saw {seen}){note}",
                    required=required,
                )
            )
    for check in checks:
        _log.info("pre-flight %-15s %s: %s", check.name, "ok" if check.passed else "FAIL", check.detail)
    return checks, frame


def refused(checks: list[Check]) -> str | None:
    """Why the checks refuse to arm (the failed required ones), or None when they pass."""
    failed = [c for c in checks if c.required and not c.passed]
    return "; ".join(f"{c.name}: {c.detail}" for c in failed) or None


def relay_address(url: str) -> tuple[str, int] | None:
    """``(host, port)`` of an ``udpin://HOST:PORT`` URL (the relay can stand there), else None."""
    if not url.startswith("udpin://"):
        return None
    host, _, port = url[len("udpin://") :].rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError(f"connection URL {url!r}: expected udpin://HOST:PORT, e.g. udpin://0.0.0.0:14540")
    return host, int(port)


class RealBackend(MissionBackend):
    """See the module docstring."""

    mode = "real"
    failsafe = "land"
    on_stop = "failsafe"

    def __init__(
        self, plan: MissionPlan, out: Path, options: RealLinkOptions, *, progress: bool = False
    ) -> None:
        super().__init__(plan, out, progress=progress)
        faults = plan.spec.faults
        if faults.blank_camera_at_s is not None or faults.link_loss_at_s is not None:
            raise ConfigError(
                f"mission {plan.spec.name!r}: faults are for the simulator; a real flight refuses them "
                f"(got {faults.model_dump(exclude_none=True)})"
            )
        self.options = options
        self._vehicle: Vehicle | None = None
        self._camera: FrameSource | None = None
        self.checks: list[Check] = []

    def _open(self, stack: contextlib.ExitStack) -> MissionLink:
        from uasnav.link.mavsdk_vehicle import MavsdkVehicle, validate_connection_url
        from uasnav.missions.mavlink_relay import MavlinkRelay

        options = self.options
        url = validate_connection_url(options.connect_url)
        address = relay_address(url)
        if address is not None:
            relay = stack.enter_context(
                MavlinkRelay(host=address[0], vehicle_port=address[1], tlog_path=self.out / "telemetry.tlog")
            )
            url = relay.agent_url
        else:
            self.report.extra["tlog"] = (
                f"not recorded: only udpin:// links pass through the relay (got {url})"
            )
        vehicle = MavsdkVehicle(url)
        stack.callback(vehicle.close)
        vehicle.connect(timeout_s=options.connect_timeout_s)
        camera = open_frame_source(options.camera_url, open_timeout_s=options.camera_open_timeout_s)
        stack.callback(camera.close)
        self._vehicle, self._camera = vehicle, camera

        def watch_failsafe() -> VehicleFailsafe:
            return VehicleFailsafe(mode=vehicle.telemetry().flight_mode.value)

        def cut_link() -> None:
            raise MissionError("a real flight has no link-loss fault to inject")

        return MissionLink(
            vehicle=vehicle,
            frames=camera,
            cut_link=cut_link,
            watch_failsafe=watch_failsafe,
            ground_truth_path=None,
        )

    def preflight(self, recognizer: SightingRecognizer) -> None:
        if self._vehicle is None or self._camera is None:
            raise MissionError(
                "pre-flight checks need the connected vehicle and camera: run them inside the backend"
            )
        self.checks, _ = preflight(self._vehicle, self._camera, recognizer, self.plan, self.options)
        self.report.extra["preflight"] = [dataclasses.asdict(c) for c in self.checks]
        reason = refused(self.checks)
        if reason is not None:
            raise MissionError(f"refusing to arm: {reason}")

    def _close(self) -> None:
        self.report.files["tlog"] = "telemetry.tlog" if (self.out / "telemetry.tlog").is_file() else ""


__all__ = [
    "Check",
    "RealBackend",
    "RealLinkOptions",
    "battery_check",
    "preflight",
    "refused",
    "relay_address",
]
