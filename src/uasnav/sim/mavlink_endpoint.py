"""The vehicle's MAVLink endpoint: two PX4-style UDP links serving one commander.

* **API link** (offboard; MAVSDK ``udpin://0.0.0.0:14540``): binds 14580, sends to 14540, PX4
  ONBOARD-mode stream rates. **GCS link** (QGroundControl, MAVProxy on 14550): binds 18570,
  sends to 14550, NORMAL-mode rates. Each answers whoever talks to it; all ports configurable.
* HEARTBEAT (PX4 mode encoding) at 1 Hz and on every arm/mode change; AUTOPILOT_VERSION with the
  capability bits; COMMAND_ACK for every COMMAND_LONG/COMMAND_INT addressed to us, retransmissions
  (same sender, command and parameters within :data:`DUPLICATE_WINDOW_S`) answered with the
  first result without running the command again; REQUEST_MESSAGE, SET_MESSAGE_INTERVAL;
  the parameter protocol; offboard setpoints; the mission protocol; PING and TIMESYNC replies;
  STATUSTEXT for the commander's messages.
* ``SET_ATTITUDE_TARGET`` and the position targets (``mavlink_offboard.py``), ``MANUAL_CONTROL``,
  ``FOLLOW_TARGET``; ``DO_ORBIT``, ``INJECT_FAILURE``, ``PREFLIGHT_CALIBRATION``.
* The logs: the log protocol (``mavlink_logs.py``) and MAVLink FTP (``mavlink_ftp.py``) over the
  log directory, and the shell (``SERIAL_CONTROL``, ``mavlink_shell.py``).
* A command with NaN where PX4 reads a number is DENIED before anything changes; every refusal
  (DENIED, TEMPORARILY_REJECTED, FAILED) is told in a STATUSTEXT.
* Everything sent and every valid packet received goes to the ``.tlog`` when one is given.

The endpoint is serviced from the simulator loop (:meth:`service`), single-threaded with the
commander. Telemetry is scheduled on simulation time; HEARTBEAT and link timeouts on
``link_time_s`` (wall time when paced), so slow-motion runs keep MAVSDK's 3 s watchdog fed.
"""

from __future__ import annotations

import logging
import math
import select
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from uasnav import ports
from uasnav.config import FrozenModel
from uasnav.errors import ConfigError
from uasnav.frames import GeoReference, enu_from_ned
from uasnav.sim.calibration import CalibrationKind
from uasnav.sim.commander import (
    ACCEPTED,
    Commander,
    CommandOutcome,
    MissionCurrentChanged,
    MissionItemReached,
    OffboardSetpoint,
    StatusText,
)
from uasnav.sim.flight_modes import CommandResult, Px4Mode, Severity
from uasnav.sim.follow_target import TargetFix
from uasnav.sim.manual_control import StickInput
from uasnav.sim.mavlink_ftp import FtpServer
from uasnav.sim.mavlink_link import VEHICLE_COMPONENT_ID, VEHICLE_SYSTEM_ID, LinkConfig, LinkStats, UdpLink
from uasnav.sim.mavlink_logs import LogService
from uasnav.sim.mavlink_mission import MissionProtocol
from uasnav.sim.mavlink_offboard import attitude_target_setpoint, position_target_setpoint
from uasnav.sim.mavlink_shell import Shell, shell_chunks
from uasnav.sim.mavlink_telemetry import (
    API_LINK_RATES_HZ,
    FLIGHT_SW_VERSION,
    GCS_LINK_RATES_HZ,
    GPS_ONLY_MESSAGES,
    MAX_STREAM_RATE_HZ,
    TelemetryContext,
    TelemetrySnapshot,
    autopilot_version,
    build,
    buildable,
    carries_horizontal_position,
    message_name,
)
from uasnav.sim.mission_items import MavCmd, MavFrame
from uasnav.sim.px4_params import ParamStore, ParamType, decode_param_value, encode_param_value
from uasnav.sim.sensor_noise import TelemetryNoiseModel
from uasnav.sim.state import VehicleState
from uasnav.sim.telemetry_log import TlogWriter

logger = logging.getLogger(__name__)

M = mavlink2
DUPLICATE_WINDOW_S = 1.0
STATUSTEXT_CHUNK = 50  # characters in one STATUSTEXT
BATCH_DATAGRAMS = 1  # datagrams per turn of a budgeted read: handled before the next is read
MAX_STATUSTEXT_CHUNKS = 20
FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that forces arming/disarming
# REQUEST_MESSAGE ids QGroundControl asks for that this vehicle does not implement.
_UNIMPLEMENTED_REQUESTS = {397, 435}
# Queries change nothing: a repeat is answered again in full (a reply may have been lost).
_QUERY_COMMANDS = {MavCmd.REQUEST_MESSAGE, MavCmd.REQUEST_AUTOPILOT_CAPABILITIES, MavCmd.GET_MESSAGE_INTERVAL}


class MavlinkConfig(FrozenModel):
    """Addresses and ports of the two links (PX4 SITL defaults, loopback only)."""

    bind_host: str = ports.LOOPBACK
    remote_host: str = ports.LOOPBACK
    api_local_port: int = ports.API_VEHICLE_PORT
    api_remote_port: int = ports.API_CLIENT_PORT
    gcs_enabled: bool = True
    gcs_local_port: int = ports.GCS_VEHICLE_PORT
    gcs_remote_port: int = ports.GCS_CLIENT_PORT
    max_datagrams_per_poll: int = 256
    # Share of each control cycle's wall time (period / speed factor) that reading and handling
    # incoming MAVLink may take when the simulator runs paced; None: unbudgeted (only the count
    # bound above). A flood beyond it waits in, and overflows from, the kernel's socket buffer.
    # 0.05 by measurement (benchmarks/mavlink_flood.py, load 7-10 on 2 cores): the loop keeps
    # its speed under a flood at x1 and x4 (0.25 kept x1 but fell to 0.6 of x4, and to 0.3 of x1
    # beside 4 busy processes: long runs of link work get the process preempted), and still
    # handles about 600-900 datagrams/s of a flood, far more than any client sends.
    link_wall_share: float | None = 0.05

    def model_post_init(self, __context: object) -> None:
        for name in ("api_local_port", "api_remote_port", "gcs_local_port", "gcs_remote_port"):
            port = getattr(self, name)
            if not 0 <= port <= 65535:
                raise ConfigError(f"mavlink.{name} must be a UDP port 0..65535, got {port}")
        if self.max_datagrams_per_poll < 1:
            raise ConfigError(
                f"mavlink.max_datagrams_per_poll must be >= 1, got {self.max_datagrams_per_poll}"
            )
        share = self.link_wall_share
        if share is not None and not (math.isfinite(share) and 0.0 < share <= 1.0):
            raise ConfigError(f"mavlink.link_wall_share must be in (0, 1] or null, got {share!r}")


@dataclass
class _Stream:
    rates_hz: dict[str, float]
    next_due_s: dict[str, float] = field(default_factory=dict)


@dataclass
class _Link:
    link: UdpLink
    stream: _Stream


@dataclass
class EndpointStats:
    """What the endpoint did, summed over links."""

    commands_handled: int = 0
    duplicate_commands: int = 0
    offboard_setpoints: int = 0
    offboard_setpoints_rejected: int = 0
    build_errors: int = 0
    incoming_wall_s: float = 0.0  # wall time spent reading and handling incoming traffic
    budget_exhausted: int = 0  # reads cut short by the wall-time budget (traffic left pending)
    links: dict[str, LinkStats] = field(default_factory=dict)

    @property
    def position_messages_sent(self) -> int:
        return sum(s.position_messages_sent for s in self.links.values())

    @property
    def rejected_signature(self) -> int:
        return sum(s.rejected_signature for s in self.links.values())

    @property
    def bad_packets(self) -> int:
        return sum(s.bad_packets for s in self.links.values())


@dataclass(frozen=True)
class _RecentCommand:
    """The last copy of one sender's command: enough to tell a retransmission from a repeat."""

    #: the command's parameters, frame and encoding (repr'd: NaN equals NaN)
    fingerprint: tuple[object, ...]
    #: link time it arrived
    link_time_s: float
    outcome: CommandOutcome
    #: the vehicle state it left behind (armed, mode, mission item)
    state_key: object


@dataclass(frozen=True)
class _Command:
    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int
    is_int: bool
    confirmation: int

    @property
    def latitude_deg(self) -> float:
        return self.params[4] * 1e-7 if self.is_int else self.params[4]

    @property
    def longitude_deg(self) -> float:
        return self.params[5] * 1e-7 if self.is_int else self.params[5]


def _nan_to(value: float, default: float) -> float:
    return default if not math.isfinite(value) else value


# The parameters PX4 reads as numbers (0-based: param1 is 0; x/y of COMMAND_INT are 4/5): a NaN
# there is garbage, and the command is DENIED before anything changes (issue 18: a fuzz of NaN
# COMMAND_LONGs must not change a mode). NaN elsewhere keeps its MAVLink meaning ("default",
# "current position", "no change").
_REQUIRED_PARAMS: dict[int, tuple[int, ...]] = {
    MavCmd.COMPONENT_ARM_DISARM: (0,),
    MavCmd.DO_SET_MODE: (0, 1, 2),
    MavCmd.DO_CHANGE_SPEED: (1,),
    MavCmd.DO_SET_HOME: (0,),
    MavCmd.DO_SET_MISSION_CURRENT: (0,),
    MavCmd.DO_REPOSITION: (1,),
    MavCmd.REQUEST_MESSAGE: (0,),
    MavCmd.SET_MESSAGE_INTERVAL: (0, 1),
    MavCmd.GET_MESSAGE_INTERVAL: (0,),
    MavCmd.INJECT_FAILURE: (0, 1, 2),
    MavCmd.PREFLIGHT_CALIBRATION: (0, 1, 2, 3, 4),  # MAVSDK sends NaN in param6 and param7 (unused)
}
# Results that refuse a command the vehicle knows: each one is told in a STATUSTEXT.
_REFUSALS = {CommandResult.DENIED, CommandResult.TEMPORARILY_REJECTED, CommandResult.FAILED}


def _command_name(command: int) -> str:
    try:
        return MavCmd(command).name
    except ValueError:
        return str(command)


class VehicleEndpoint:
    """See the module docstring. Construct, then call :meth:`service` every control cycle."""

    def __init__(
        self,
        config: MavlinkConfig,
        commander: Commander,
        params: ParamStore,
        georef: GeoReference,
        *,
        signing_key: bytes | None = None,
        tlog: TlogWriter | None = None,
        log_time_origin_s: float | None = None,
        telemetry_noise: TelemetryNoiseModel | None = None,
        wall_clock: Callable[[], float] = time.perf_counter,
        log_dir: Path | None = None,
        flush_logs: Callable[[], None] | None = None,
        max_stream_rate_hz: float = MAX_STREAM_RATE_HZ,
    ) -> None:
        self.config = config
        #: the fastest a SET_MESSAGE_INTERVAL may ask (the simulator's physics rate: streams
        #: faster than the control cycle sample its physics ticks)
        self.max_stream_rate_hz = max_stream_rate_hz
        self.wall_clock = wall_clock  # what the incoming-traffic budget is measured with
        self.last_incoming_wall_s = 0.0
        self.telemetry_noise = telemetry_noise
        self.commander = commander
        self.params = params
        self.georef = georef
        self.tlog = tlog
        self.stats = EndpointStats()
        self._log_origin_s = time.time() if log_time_origin_s is None else log_time_origin_s
        self._sim_time_s = 0.0
        self._link_time_s = 0.0
        self._mission = MissionProtocol(commander)
        self._state: VehicleState | None = None
        self._reported: VehicleState | None = None  # what telemetry says (noisy when configured)
        # (sender sysid, compid, command) -> its last copy
        self._recent_commands: dict[tuple[int, int, int], _RecentCommand] = {}
        self._last_heartbeat_key: tuple[bool, Px4Mode] | None = None
        self._statustext_id = 0  # id of the last chunked STATUSTEXT
        self._ftp = FtpServer(log_dir, before_read=flush_logs)
        self._logs = LogService(
            log_dir, flush=flush_logs, notify=lambda text: commander.notify(Severity.WARNING, text)
        )
        version = (
            (FLIGHT_SW_VERSION >> 24) & 0xFF,
            (FLIGHT_SW_VERSION >> 16) & 0xFF,
            (FLIGHT_SW_VERSION >> 8) & 0xFF,
        )
        self._shell = Shell(params, version=version)
        self._links: list[_Link] = []
        raw = self._log_raw if tlog is not None else None
        try:
            api = UdpLink(
                LinkConfig(
                    "api", config.bind_host, config.api_local_port, config.remote_host, config.api_remote_port
                ),
                signing_key=signing_key,
                raw_logger=raw,
                max_datagrams_per_poll=config.max_datagrams_per_poll,
            )
            self._links.append(_Link(api, _Stream(dict(API_LINK_RATES_HZ))))
            if config.gcs_enabled:
                gcs = UdpLink(
                    LinkConfig(
                        "gcs",
                        config.bind_host,
                        config.gcs_local_port,
                        config.remote_host,
                        config.gcs_remote_port,
                    ),
                    signing_key=signing_key,
                    raw_logger=raw,
                    max_datagrams_per_poll=config.max_datagrams_per_poll,
                )
                self._links.append(_Link(gcs, _Stream(dict(GCS_LINK_RATES_HZ))))
        except Exception:
            self.close()
            raise
        for entry in self._links:
            self.stats.links[entry.link.config.name] = entry.link.stats

    # --- lifecycle ---------------------------------------------------------------------------

    @property
    def api_port(self) -> int:
        """The bound local port of the API link (useful when configured as 0)."""
        return self._links[0].link.local_port

    @property
    def gcs_port(self) -> int | None:
        return self._links[1].link.local_port if len(self._links) > 1 else None

    @property
    def reported_state(self) -> VehicleState | None:
        """The state telemetry last reported: the truth, or the truth plus telemetry noise."""
        return self._reported

    def link(self, name: str) -> UdpLink:
        for entry in self._links:
            if entry.link.config.name == name:
                return entry.link
        raise ConfigError(
            f"no MAVLink link named {name!r}; links: {[e.link.config.name for e in self._links]}"
        )

    def close(self) -> None:
        self._ftp.close()
        self._logs.close()
        for entry in self._links:
            entry.link.close()

    def _log_raw(self, packet: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(self._log_origin_s + self._sim_time_s, packet)

    # --- the cycle ---------------------------------------------------------------------------

    def service(
        self,
        state: VehicleState,
        *,
        link_time_s: float,
        budget_s: float | None = None,
        tick_states: Sequence[VehicleState] = (),
    ) -> None:
        """Read and handle what is pending (within ``budget_s`` of wall time), then send what is due.

        ``tick_states``: the state after each physics tick of the last control cycle, ``state``
        last; a stream faster than the control cycle sends from them (HIGHRES_IMU at 200 Hz).
        """
        self._sim_time_s = state.time_s
        self._state = state
        ticks = list(tick_states) if tick_states and tick_states[-1] is state else [state]
        if len(ticks) > 1 and not self._sub_cycle_streams(ticks):
            ticks = [state]
        noise = self.telemetry_noise
        if noise is not None:
            ticks = [noise.apply(tick) for tick in ticks]
        self._reported = ticks[-1]
        self.handle_incoming(link_time_s=link_time_s, budget_s=budget_s)
        self._mission.tick(link_time_s)
        self._logs.tick()
        self._send_streams(ticks)

    @staticmethod
    def _cycle_s(ticks: Sequence[VehicleState]) -> float:
        """The control cycle's length, from its physics ticks (0 for a single state)."""
        if len(ticks) < 2:
            return 0.0
        return (ticks[-1].time_s - ticks[0].time_s) * len(ticks) / (len(ticks) - 1)

    def _sub_cycle_streams(self, ticks: Sequence[VehicleState]) -> bool:
        """Whether any stream is due more than once a control cycle."""
        cycle_s = self._cycle_s(ticks)
        return any(
            rate_hz * cycle_s > 1.0 + 1e-9
            for entry in self._links
            for name, rate_hz in entry.stream.rates_hz.items()
            if name != "HEARTBEAT"
        )

    def handle_incoming(self, *, link_time_s: float, budget_s: float | None = None) -> int:
        """Handle what has arrived (commands are ACKed at once); the number of messages.

        Without ``budget_s``: at most ``max_datagrams_per_poll`` per link. With it, the links
        are read in turns of up to :data:`BATCH_DATAGRAMS` until each is drained or ``budget_s``
        of wall time is spent (a flood on one link does not lock out the other); at least one
        datagram of each link with traffic is read, so commands keep flowing under any load.
        :attr:`last_incoming_wall_s` is the wall time this call took.
        """
        clock = self.wall_clock
        started = clock()
        self._link_time_s = link_time_s
        handled = 0
        if budget_s is None:
            for entry in self._links:
                for msg, address in entry.link.poll():
                    handled += 1
                    self._handle_safely(entry, msg, address)
        else:
            deadline = started + max(budget_s, 0.0)
            active = list(self._links)
            left = {id(entry): self.config.max_datagrams_per_poll for entry in active}
            for _ in range(self.config.max_datagrams_per_poll):  # bounded: one datagram a link a turn
                for entry in list(active):
                    batch, drained = entry.link.read_batch(
                        min(BATCH_DATAGRAMS, left[id(entry)]), deadline_s=deadline, clock=clock
                    )
                    left[id(entry)] -= BATCH_DATAGRAMS
                    for msg, address in batch:
                        handled += 1
                        self._handle_safely(entry, msg, address)
                    if drained or left[id(entry)] <= 0:
                        active.remove(entry)
                if not active:
                    break
                if clock() >= deadline:
                    self.stats.budget_exhausted += 1
                    break
        self._send_events()
        self.last_incoming_wall_s = clock() - started
        self.stats.incoming_wall_s += self.last_incoming_wall_s
        return handled

    def _handle_safely(self, entry: _Link, msg: mavlink2.MAVLink_message, address: tuple[str, int]) -> None:
        try:
            self._handle(entry, msg, address)
        except Exception:  # a malformed but parseable message must not kill the vehicle
            logger.exception("error handling %s from %s", msg.get_type(), address)

    def wait_readable(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` until a link has data; whether one has."""
        links = [entry.link for entry in self._links if not entry.link.closed]
        if not links or timeout_s <= 0:
            return False
        try:
            ready, _, _ = select.select(links, [], [], timeout_s)
        except (OSError, ValueError):  # a socket closed under us during shutdown
            return False
        return bool(ready)

    def _send(
        self, entry: _Link, msg: mavlink2.MAVLink_message, address: tuple[str, int] | None = None
    ) -> None:
        entry.link.send(msg, address=address)
        if carries_horizontal_position(msg):
            entry.link.stats.position_messages_sent += 1

    def _broadcast(self, msg: mavlink2.MAVLink_message) -> None:
        for entry in self._links:
            self._send(entry, msg)

    def _context(self, state: VehicleState) -> TelemetrySnapshot:
        return TelemetrySnapshot(TelemetryContext(state, self.commander.status(), self.georef))

    def _send_streams(self, ticks: Sequence[VehicleState]) -> None:
        """Send every stream that is due; ``ticks``: the cycle's reported states, the newest last.

        A stream due at most once a cycle sends from the newest state; a faster one (up to the
        physics rate) from each physics tick at or after its due times, stamped with its time.
        """
        snaps: dict[int, TelemetrySnapshot] = {}
        status = self.commander.status()
        key = (status.armed, status.mode)
        force_heartbeat = key != self._last_heartbeat_key
        self._last_heartbeat_key = key
        link_t = self._link_time_s
        cycle_s = self._cycle_s(ticks)
        newest = (len(ticks) - 1,)
        for entry in self._links:
            due = entry.stream.next_due_s
            for name, rate_hz in entry.stream.rates_hz.items():
                if rate_hz <= 0:
                    continue
                interval = 1.0 / rate_hz
                sampled = range(len(ticks)) if rate_hz * cycle_s > 1.0 + 1e-9 else newest
                for index in sampled:
                    # HEARTBEAT goes on link time (wall time when paced, simulation time in
                    # lockstep): clients drop the link after 3 s of wall time without one, so at
                    # speed 0.25x a 1 Hz heartbeat on simulation time would lose MAVSDK.
                    now = link_t if name == "HEARTBEAT" else ticks[index].time_s
                    next_s = due.get(name, now)
                    if next_s - now > interval:  # the timeline jumped back (lockstep after run())
                        next_s = now
                    if now < next_s and not (force_heartbeat and name == "HEARTBEAT"):
                        continue
                    due[name] = next_s + interval if now - next_s < interval else now + interval
                    snap = snaps.get(index)
                    if snap is None:
                        snap = snaps[index] = self._context(ticks[index])
                    try:
                        msg = build(entry.link.mav, name, snap)
                    except (ValueError, OverflowError, struct.error) as error:
                        # A non-finite state must not stop the link (e.g. after a crash into NaN).
                        self.stats.build_errors += 1
                        logger.debug("cannot build %s: %s", name, error)
                        continue
                    if msg is not None:
                        self._send(entry, msg)

    def _send_events(self) -> None:
        for event in self.commander.drain_events():
            mav = self._links[0].link.mav
            if isinstance(event, StatusText):
                self._statustext_id = self._statustext_id % 0xFFFF + 1  # 1..65535; 0 = one chunk
                for msg in statustext_messages(mav, event, self._statustext_id):
                    self._broadcast(msg)
            elif isinstance(event, MissionItemReached):
                self._broadcast(mav.mission_item_reached_encode(event.seq))
            elif isinstance(event, MissionCurrentChanged):
                status = self.commander.status()
                in_mission = 1 if status.mode is Px4Mode.AUTO_MISSION else 0
                self._broadcast(
                    mav.mission_current_encode(
                        event.seq, status.mission_count, int(status.mission_state), in_mission
                    )
                )

    # --- dispatch ----------------------------------------------------------------------------

    def _for_us(self, msg: mavlink2.MAVLink_message) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, VEHICLE_SYSTEM_ID) and component in (0, VEHICLE_COMPONENT_ID)

    def _handle(self, entry: _Link, msg: mavlink2.MAVLink_message, address: tuple[str, int]) -> None:
        if msg.get_srcSystem() == VEHICLE_SYSTEM_ID and msg.get_srcComponent() == VEHICLE_COMPONENT_ID:
            return  # our own traffic reflected back (e.g. a forwarder); never act on it
        entry.link.learn_peer(address)
        kind = msg.get_type()
        client = (msg.get_srcSystem(), msg.get_srcComponent())
        mav = entry.link.mav
        if kind == "HEARTBEAT":
            if msg.type == M.MAV_TYPE_GCS:  # what PX4's data-link check counts (MAVSDK, QGC, MAVProxy)
                self.commander.note_gcs_heartbeat(link_time_s=self._link_time_s)
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if self._for_us(msg):
                self._handle_command(entry, msg, client)
            return
        if kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
            if self._for_us(msg):
                self._take_setpoint(position_target_setpoint(msg, self.georef, self.commander.home_enu_m[2]))
            return
        if kind == "SET_ATTITUDE_TARGET":
            if self._for_us(msg):
                self._take_setpoint(attitude_target_setpoint(msg))
            return
        if kind == "MANUAL_CONTROL":
            sticks = StickInput.from_mavlink(msg.x, msg.y, msg.z, msg.r)
            if msg.target in (0, VEHICLE_SYSTEM_ID) and sticks is not None:
                self.commander.manual_control(sticks, link_time_s=self._link_time_s)
            return
        if kind == "FOLLOW_TARGET":
            self._follow_target(msg)
            return
        if kind == "FILE_TRANSFER_PROTOCOL":
            if msg.target_system in (0, VEHICLE_SYSTEM_ID) and msg.target_component in (
                0,
                VEHICLE_COMPONENT_ID,
            ):
                for reply in self._ftp.handle(bytes(msg.payload)):
                    self._send(entry, mav.file_transfer_protocol_encode(0, client[0], client[1], list(reply)))
            return
        if kind.startswith("LOG_"):
            if self._for_us(msg):
                self._logs.handle(msg, lambda m: self._send(entry, m), mav)
            return
        if kind == "SERIAL_CONTROL":
            self._shell_input(entry, msg)
            return
        if kind.startswith("PARAM_"):
            if self._for_us(msg):
                self._handle_param(entry, msg)
            return
        if kind.startswith("MISSION_"):
            if self._for_us(msg):
                self._mission.handle(msg, client, mav, lambda m: self._send(entry, m), self._link_time_s)
            return
        if kind == "PING":
            if msg.target_system == 0 and msg.target_component == 0:
                self._send(entry, mav.ping_encode(msg.time_usec, msg.seq, client[0], client[1]))
            return
        if kind == "TIMESYNC":
            if msg.tc1 == 0:
                self._send(entry, mav.timesync_encode(time.monotonic_ns(), msg.ts1))
            return
        # REQUEST_DATA_STREAM is ignored (by PX4 too), and so is what this vehicle has no use for.

    def _follow_target(self, msg: mavlink2.MAVLink_message) -> None:
        """A ``FOLLOW_TARGET``: the target's latitude/longitude/altitude (AMSL) and NED velocity."""
        lat, lon = msg.lat * 1e-7, msg.lon * 1e-7
        if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
            return
        enu = self.georef.enu_from_geodetic(lat, lon, self.georef.altitude_m)
        up = float(msg.alt) - self.georef.altitude_m if math.isfinite(msg.alt) else math.nan
        velocity = tuple(float(v) if math.isfinite(v) else 0.0 for v in enu_from_ned(list(msg.vel)))
        if not (math.isfinite(enu[0]) and math.isfinite(enu[1])):
            return
        self.commander.follow_target_fix(
            TargetFix(
                (float(enu[0]), float(enu[1]), up), (velocity[0], velocity[1], velocity[2]), self._link_time_s
            )
        )

    def _shell_input(self, entry: _Link, msg: mavlink2.MAVLink_message) -> None:
        """``SERIAL_CONTROL`` to the shell device: typed bytes in, the shell's output back in chunks."""
        if int(msg.device) != M.SERIAL_CONTROL_DEV_SHELL:
            return
        count = max(0, min(int(msg.count), len(msg.data)))
        output = self._shell.feed(bytes(msg.data[:count]))
        for chunk in shell_chunks(output):
            self._send(
                entry,
                entry.link.mav.serial_control_encode(
                    M.SERIAL_CONTROL_DEV_SHELL,
                    M.SERIAL_CONTROL_FLAG_REPLY,
                    0,
                    0,
                    len(chunk),
                    list(chunk.ljust(70, b"\0")),
                ),
            )

    # --- commands ----------------------------------------------------------------------------

    def _handle_command(self, entry: _Link, msg: mavlink2.MAVLink_message, client: tuple[int, int]) -> None:
        if msg.get_type() == "COMMAND_INT":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            cmd = _Command(int(msg.command), params, int(msg.frame), True, 0)
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            cmd = _Command(int(msg.command), params, MavFrame.GLOBAL, False, int(msg.confirmation))
        key = (client[0], client[1], cmd.command)
        fingerprint = (*(repr(p) for p in cmd.params), cmd.frame, cmd.is_int)
        now = self._link_time_s
        previous = self._recent_commands.get(key)
        # A retransmission is the same command from the same sender, soon after, with the
        # vehicle still in the state the first copy left it in; a later, deliberate repeat
        # (e.g. take-off again after arming) runs again.
        if (
            previous is not None
            and cmd.command not in _QUERY_COMMANDS
            and previous.fingerprint == fingerprint
            and now - previous.link_time_s <= DUPLICATE_WINDOW_S
            and previous.state_key == self._state_key()
        ):
            outcome = previous.outcome
            self.stats.duplicate_commands += 1
            self._recent_commands[key] = _RecentCommand(fingerprint, now, outcome, previous.state_key)
            follow_up = None
        else:
            outcome, follow_up = self._run_command(entry, cmd)
            self._recent_commands[key] = _RecentCommand(fingerprint, now, outcome, self._state_key())
            self.stats.commands_handled += 1
        self._announce_state_change()
        ack = entry.link.mav.command_ack_encode(cmd.command, int(outcome.result), 0, 0, client[0], client[1])
        self._send(entry, ack)
        if follow_up is not None:
            follow_up()
        if len(self._recent_commands) > 512:  # bounded memory against command floods
            self._recent_commands.clear()

    def _announce_state_change(self) -> None:
        """Send the HEARTBEAT of a new arm state or mode now, before the command's ACK.

        A client reads the ACK as "done" and goes on at once: MAVSDK's Offboard drops its
        setpoint on a heartbeat that is not in Offboard mode, so a heartbeat of the arming
        that arrived a cycle after the arm's ACK fell between ``set_attitude()`` and
        ``start()`` and failed it with NO_SETPOINT_SET. Sent first, it is read before the ACK;
        the regular 1 Hz heartbeats keep their phase.
        """
        status = self.commander.status()
        key = (status.armed, status.mode)
        if key == self._last_heartbeat_key or self._reported is None:
            return
        self._last_heartbeat_key = key
        snap = self._context(self._reported)
        for entry in self._links:
            if entry.stream.rates_hz.get("HEARTBEAT", 0.0) <= 0:
                continue
            try:
                msg = build(entry.link.mav, "HEARTBEAT", snap)
            except (ValueError, OverflowError, struct.error):  # the next cycle's stream retries
                self.stats.build_errors += 1
                continue
            if msg is not None:
                self._send(entry, msg)

    def _state_key(self) -> object:
        c = self.commander
        return (c.armed, c.mode, c.status().mission_current)

    def _run_command(self, entry: _Link, cmd: _Command) -> tuple[CommandOutcome, Callable[[], None] | None]:
        outcome, follow_up = self._dispatch_command(entry, cmd)
        if outcome.result in _REFUSALS and outcome.text and not outcome.said:
            self.commander.notify(Severity.CRITICAL, outcome.text)  # every refusal says why
        return outcome, follow_up

    def _dispatch_command(
        self, entry: _Link, cmd: _Command
    ) -> tuple[CommandOutcome, Callable[[], None] | None]:
        c = self.commander
        p1, p2, p3, p4, p5, p6, p7 = cmd.params
        command = cmd.command
        for index in _REQUIRED_PARAMS.get(command, ()):
            value = cmd.params[index]
            if not math.isfinite(value):
                return CommandOutcome(
                    CommandResult.DENIED,
                    f"Command {_command_name(command)} denied: param{index + 1} is {value!r}; a number is required",
                ), None
        if command == MavCmd.COMPONENT_ARM_DISARM:
            force = math.isfinite(p2) and round(p2) == FORCE_MAGIC
            action = round(p1)
            if action not in (0, 1):
                return CommandOutcome(
                    CommandResult.DENIED,
                    f"Arm/disarm denied: param1 {p1:g} is neither 1 (arm) nor 0 (disarm)",
                ), None
            return (c.arm(force=force) if action == 1 else c.disarm(force=force)), None
        if command == MavCmd.NAV_TAKEOFF:
            return c.takeoff(p7), None
        if command == MavCmd.NAV_LAND:
            return c.land(), None
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            return c.return_to_launch(), None
        if command == MavCmd.NAV_LOITER_UNLIM:
            return c.set_mode(Px4Mode.AUTO_LOITER), None
        if command == MavCmd.DO_SET_MODE:
            if not round(p1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return CommandOutcome(
                    CommandResult.DENIED,
                    f"Mode change denied: base mode {p1:g} has no MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (PX4 modes are custom)",
                ), None
            mode = Px4Mode.from_main_sub(round(p2), round(p3))
            if mode is None:
                return CommandOutcome(CommandResult.UNSUPPORTED, f"unknown PX4 mode {p2:g}/{p3:g}"), None
            return c.set_mode(mode), None
        if command == MavCmd.DO_REPOSITION:
            return self._reposition(cmd), None
        if command == MavCmd.DO_CHANGE_SPEED:
            return c.change_speed(p2), None
        if command == MavCmd.DO_SET_HOME:
            use_current = _nan_to(p1, 0.0) >= 0.5
            return c.set_home(
                use_current=use_current,
                latitude_deg=cmd.latitude_deg,
                longitude_deg=cmd.longitude_deg,
                altitude_amsl_m=p7,
            ), None
        if command == MavCmd.MISSION_START:
            first = int(p1) if math.isfinite(p1) and p1 > 0 else None
            return c.start_mission(first), None
        if command == MavCmd.DO_SET_MISSION_CURRENT:
            return c.set_mission_current(int(_nan_to(p1, 0.0))), None
        if command == MavCmd.REQUEST_MESSAGE:
            return self._request_message(entry, int(_nan_to(p1, -1.0)))
        if command == MavCmd.REQUEST_AUTOPILOT_CAPABILITIES:
            return ACCEPTED, lambda: self._send(entry, autopilot_version(entry.link.mav))
        if command == MavCmd.SET_MESSAGE_INTERVAL:
            return self._set_message_interval(entry, int(_nan_to(p1, -1.0)), _nan_to(p2, 0.0)), None
        if command == MavCmd.GET_MESSAGE_INTERVAL:
            return self._get_message_interval(entry, p1), None
        if command == MavCmd.DO_ORBIT:
            # PX4 reads the altitude as AMSL whatever the frame (MAVSDK's do_orbit sends frame 3,
            # GLOBAL_RELATIVE_ALT, with its absolute_altitude_m): so does this vehicle.
            alt = p7
            lat, lon = cmd.latitude_deg, cmd.longitude_deg
            if cmd.is_int and p5 == 0 and p6 == 0:
                lat = lon = math.nan  # 0/0: here
            return c.orbit(
                radius_m=p1,
                speed_m_s=p2,
                yaw_behaviour=p3,
                turns=p4,
                latitude_deg=lat,
                longitude_deg=lon,
                altitude_amsl_m=alt,
            ), None
        if command == MavCmd.INJECT_FAILURE:
            return c.inject_failure(round(p1), round(p2), round(p3)), None
        if command == MavCmd.PREFLIGHT_CALIBRATION:
            return self._calibration(cmd), None
        return CommandOutcome(CommandResult.UNSUPPORTED, f"command {command} not supported"), None

    def _calibration(self, cmd: _Command) -> CommandOutcome:
        """``MAV_CMD_PREFLIGHT_CALIBRATION``: param1 1 gyro, param5 2 level horizon (calibration.py)."""
        p1, p2, p3, p4, p5, p6, p7 = (round(_nan_to(v, 0.0)) for v in cmd.params)
        c = self.commander
        if p1 == 1:
            return c.calibrate(CalibrationKind.GYRO, "gyro")
        if p5 == 2:
            return c.calibrate(CalibrationKind.LEVEL, "level")
        named = {"mag": p2 == 1, "baro": p3 == 1, "radio": p4 == 1, "accel": p5 in (1, 4), "esc": p7 == 1}
        asked = [name for name, wanted in named.items() if wanted]
        if asked:
            return c.calibrate(None, asked[0])
        if not any((p1, p2, p3, p4, p5, p6, p7)):
            text = c.calibrations.cancel()  # all zero: PX4 cancels a running calibration
            if text is not None:
                c.notify(Severity.INFO, text)
            return ACCEPTED
        return CommandOutcome(CommandResult.UNSUPPORTED, f"calibration {cmd.params} not supported")

    def _reposition(self, cmd: _Command) -> CommandOutcome:
        p1, p2, _, p4, _, _, z = cmd.params
        flags = int(_nan_to(p2, 0.0))
        frame = cmd.frame
        if frame in (MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT) and math.isfinite(z):
            z = z + self.commander.home_amsl_m
        elif frame not in (MavFrame.GLOBAL, MavFrame.GLOBAL_INT) and cmd.is_int:
            return CommandOutcome(CommandResult.UNSUPPORTED, f"DO_REPOSITION frame {frame} not supported")
        lat, lon = cmd.latitude_deg, cmd.longitude_deg
        if cmd.is_int and cmd.params[4] == 0 and cmd.params[5] == 0:
            lat = lon = math.nan  # PX4 reads 0/0 as "here"
        return self.commander.reposition(
            lat, lon, z, yaw_ned_rad=p4, speed_m_s=_nan_to(p1, math.nan), change_mode=bool(flags & 1)
        )

    def _request_message(self, entry: _Link, msg_id: int) -> tuple[CommandOutcome, Callable[[], None] | None]:
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return ACCEPTED, lambda: self._send(entry, autopilot_version(entry.link.mav))
        name = message_name(msg_id)
        if msg_id in _UNIMPLEMENTED_REQUESTS or name is None or not buildable(name):
            return CommandOutcome(CommandResult.UNSUPPORTED, f"message {msg_id} not available"), None
        if not self.commander.gps_enabled and name in GPS_ONLY_MESSAGES:
            return CommandOutcome(CommandResult.DENIED, f"{name} not available without GPS"), None
        if not self.commander.global_position_valid and name in GPS_ONLY_MESSAGES:
            return CommandOutcome(CommandResult.TEMPORARILY_REJECTED, f"{name}: no global position now"), None

        def send_once() -> None:
            if self._reported is None:
                return
            msg = build(entry.link.mav, name, self._context(self._reported))
            if msg is not None:
                self._send(entry, msg)

        return ACCEPTED, send_once

    def _set_message_interval(self, entry: _Link, msg_id: int, interval_us: float) -> CommandOutcome:
        name = message_name(msg_id)
        if name is None or not buildable(name) or name == "AUTOPILOT_VERSION":
            return CommandOutcome(CommandResult.UNSUPPORTED, f"message {msg_id} cannot be streamed")
        if name == "HEARTBEAT":  # clients drop a vehicle without one: not a stream to configure
            return CommandOutcome(
                CommandResult.DENIED, "SET_MESSAGE_INTERVAL denied: HEARTBEAT is always 1 Hz"
            )
        if not self.commander.gps_enabled and name in GPS_ONLY_MESSAGES:
            return CommandOutcome(CommandResult.DENIED, f"{name} not available without GPS")
        rates = entry.stream.rates_hz
        if interval_us < 0:
            rates[name] = 0.0
        elif interval_us == 0:
            defaults = API_LINK_RATES_HZ if entry is self._links[0] else GCS_LINK_RATES_HZ
            rates[name] = defaults.get(name, 1.0)
        else:
            # At most the physics rate (PX4 caps at its sensor rates too): a stream faster than
            # the control cycle samples the cycle's physics ticks (_send_streams).
            rates[name] = min(1e6 / interval_us, self.max_stream_rate_hz)
        entry.stream.next_due_s.pop(name, None)
        return ACCEPTED

    def _get_message_interval(self, entry: _Link, param1: float) -> CommandOutcome:
        """As PX4 answers it: MESSAGE_INTERVAL on this link (sent before the ACK), then ACCEPTED.

        ``interval_us``: the stream's interval; -1 for a message this vehicle can stream but does
        not (SET_MESSAGE_INTERVAL turns it on); 0 for one it cannot send (MAVLink's meanings).
        """
        if not (math.isfinite(param1) and 0 <= param1 <= 0xFFFF):
            return CommandOutcome(CommandResult.DENIED, f"message id {param1!r} is not a MAVLink message id")
        msg_id = round(param1)
        name = message_name(msg_id)
        rate_hz = entry.stream.rates_hz.get(name, 0.0) if name is not None else 0.0
        streamable = (
            name is not None
            and buildable(name)
            and name != "AUTOPILOT_VERSION"
            and (self.commander.gps_enabled or name not in GPS_ONLY_MESSAGES)
        )
        if rate_hz > 0 and streamable:
            interval_us = max(1, round(1e6 / rate_hz))
        else:
            interval_us = -1 if streamable else 0
        self._send(entry, entry.link.mav.message_interval_encode(msg_id, interval_us))
        return ACCEPTED

    # --- offboard setpoints ------------------------------------------------------------------

    def _take_setpoint(self, setpoint: OffboardSetpoint | None) -> None:
        if setpoint is not None and self.commander.offboard_setpoint(setpoint, link_time_s=self._link_time_s):
            self.stats.offboard_setpoints += 1
        else:
            self.stats.offboard_setpoints_rejected += 1

    # --- parameters --------------------------------------------------------------------------

    def _param_value(self, entry: _Link, index: int) -> mavlink2.MAVLink_message:
        spec = self.params.spec_at(index)
        value = self.params.get(spec.name)
        return entry.link.mav.param_value_encode(
            spec.name.encode("ascii"),
            encode_param_value(value, spec.type),
            int(spec.type),
            len(self.params),
            index,
        )

    def _handle_param(self, entry: _Link, msg: mavlink2.MAVLink_message) -> None:
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            for index in range(len(self.params)):
                self._send(entry, self._param_value(entry, index))
            return
        if kind == "PARAM_REQUEST_READ":
            index = int(msg.param_index)
            if index < 0:
                name = _param_name(msg.param_id)
                try:
                    index = self.params.index_of(name)
                except ConfigError:
                    # PX4 says so (its "[pm] unknown param"); there is no PARAM_VALUE to send.
                    self.commander.notify(Severity.WARNING, f"[pm] unknown param: {name}")
                    return
            if 0 <= index < len(self.params):
                self._send(entry, self._param_value(entry, index))
            else:
                self.commander.notify(Severity.WARNING, f"[pm] unknown param ID: {index}")
            return
        if kind == "PARAM_SET":
            name = _param_name(msg.param_id)
            try:
                index = self.params.index_of(name)
            except ConfigError:
                self.commander.notify(Severity.WARNING, f"[pm] unknown param: {name}")
                return
            spec = self.params.spec_at(index)
            wire_type = ParamType.REAL32 if int(msg.param_type) in (9, 10) else ParamType.INT32
            # INT32 values travel bytewise: their float may be a NaN pattern (-1 is), only REAL32 is checked.
            if wire_type is ParamType.REAL32 and not math.isfinite(msg.param_value):
                self.commander.notify(
                    Severity.WARNING, f"parameter {name} must be finite, got {msg.param_value!r}"
                )
                self._send(entry, self._param_value(entry, index))
                return
            value = decode_param_value(float(msg.param_value), wire_type)
            try:
                self.params.set(name, value)
            except ConfigError as error:
                self.commander.notify(Severity.WARNING, str(error))
            # Echo the stored value (unchanged on error: the client sees its set did not take).
            self._send(entry, self._param_value(entry, index))
            logger.debug("param %s = %g", spec.name, self.params.get(name))


def statustext_messages(
    mav: mavlink2.MAVLink, event: StatusText, text_id: int
) -> list[mavlink2.MAVLink_statustext_message]:
    """A STATUSTEXT as MAVLink sends a long one: chunks of 50 characters with ``id`` and ``chunk_seq``.

    A text of up to 50 characters is one message with ``id`` 0 (shown at once). A longer one is
    split; the receiver (MAVSDK, QGroundControl) joins the chunks of one ``id`` until a chunk
    shorter than 50 characters, so a text whose length is a multiple of 50 ends with an empty
    chunk. At most :data:`MAX_STATUSTEXT_CHUNKS` chunks.
    """
    data = event.text.encode("ascii", errors="replace")[: STATUSTEXT_CHUNK * MAX_STATUSTEXT_CHUNKS]
    severity = int(event.severity)
    if len(data) <= STATUSTEXT_CHUNK:
        return [mav.statustext_encode(severity, data, 0, 0)]
    chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
    if len(chunks[-1]) == STATUSTEXT_CHUNK:
        chunks.append(b"")
    return [mav.statustext_encode(severity, chunk, text_id, seq) for seq, chunk in enumerate(chunks)]


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0].strip()


__all__ = ["EndpointStats", "MavlinkConfig", "VehicleEndpoint", "statustext_messages"]
