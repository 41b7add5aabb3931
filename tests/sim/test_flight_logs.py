"""The logs PX4 users analyse: the flight's ULog (read with pyulog, compared with the ground truth),
its download over the MAVLink log protocol and over MAVLink FTP, and the MAVLink shell.

The ULog tests run in lockstep; the protocol tests talk to a running simulator on 127.0.0.1
with a plain pymavlink client (``sitl``).
"""

from __future__ import annotations

import bisect
import csv
import math
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from sitl_support import running_sim

from uasnav.frames import quat_ned_frd_from_enu_flu
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.mavlink_ftp import FtpError, Opcode, parse_reply, request_payload
from uasnav.sim.simulator import SimConfig, Simulator
from uasnav.sim.ulog_writer import MAGIC

pyulog = pytest.importorskip("pyulog", reason="pyulog (dev extra) reads the ULog: pip install pyulog")
M = mavlink2


def _fly_and_log(log_dir: Path, **config: object) -> None:
    """Take off, fly a go-to 30 m north-east, land; the logs written to ``log_dir``."""
    sim = Simulator(
        SimConfig(mavlink=None, camera=False, log_dir=str(log_dir), params={"MIS_TAKEOFF_ALT": 6.0}, **config)
    )
    with sim:
        c = sim.commander
        assert c.arm().accepted and c.takeoff().accepted
        sim.advance(8.0)
        lat, lon, _ = sim.georef.geodetic_from_enu_point(20.0, 22.0, 0.0)
        assert c.reposition(lat, lon, math.nan).accepted
        sim.advance(12.0)
        assert c.land().accepted
        sim.advance(12.0)


def _ground_truth(log_dir: Path) -> dict[str, np.ndarray]:
    with (log_dir / "ground_truth.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    keys = ("time_s", "east_m", "north_m", "up_m", "qw", "qx", "qy", "qz")
    return {k: np.array([float(r[k]) for r in rows]) for k in keys}


def test_flight_ulog_follows_the_ulog_spec_and_pyulog_reads_the_ground_truth(tmp_path: Path) -> None:
    _fly_and_log(tmp_path)
    raw = (tmp_path / "flight.ulg").read_bytes()
    # Header: magic, version 1, timestamp; then the flag-bits message first (size 40, type 'B').
    assert raw[:7] == MAGIC and raw[7] == 1
    size, kind = struct.unpack_from("<HB", raw, 16)
    assert (size, chr(kind)) == (40, "B") and raw[19:59] == bytes(40)
    ulog = pyulog.ULog(str(tmp_path / "flight.ulg"))
    assert not ulog.file_corruption
    assert ulog.msg_info_dict["sys_name"] == "PX4" and ulog.msg_info_dict["ver_hw"] == "PX4_SITL"
    assert ulog.initial_parameters["MIS_TAKEOFF_ALT"] == pytest.approx(6.0)
    topics = {d.name for d in ulog.data_list}
    assert {
        "vehicle_local_position",
        "vehicle_attitude",
        "vehicle_status",
        "actuator_outputs",
        "sensor_combined",
        "battery_status",
    } <= topics
    truth = _ground_truth(tmp_path)

    def at(t_s: np.ndarray, key: str) -> np.ndarray:
        return np.interp(t_s, truth["time_s"], truth[key])

    # The position trace (NED from the origin) is the ground truth (ENU), to a centimetre.
    lp = ulog.get_dataset("vehicle_local_position").data
    t = lp["timestamp"] * 1e-6
    inside = (t > truth["time_s"][0]) & (t < truth["time_s"][-1])
    assert inside.sum() > 300
    t = t[inside]
    assert np.max(np.abs(lp["x"][inside] - at(t, "north_m"))) < 0.05
    assert np.max(np.abs(lp["y"][inside] - at(t, "east_m"))) < 0.05
    assert np.max(np.abs(-lp["z"][inside] - at(t, "up_m"))) < 0.05
    assert np.max(lp["x"]) > 20.0 and np.max(lp["y"]) > 18.0 and np.min(lp["z"]) < -5.5  # the flight
    # Attitude: PX4's q (NED <- FRD), the truth's quaternion converted.
    att = ulog.get_dataset("vehicle_attitude").data
    index = len(att["timestamp"]) // 2
    ts = att["timestamp"][index] * 1e-6
    row = bisect.bisect_left(list(truth["time_s"]), ts)
    q_truth = quat_ned_frd_from_enu_flu([truth[k][row] for k in ("qw", "qx", "qy", "qz")])
    q_log = np.array([att[f"q[{i}]"][index] for i in range(4)])
    assert min(np.abs(q_log - q_truth).max(), np.abs(q_log + q_truth).max()) < 0.02
    # Status: Takeoff (17, selected before the first record) -> Hold (4) -> Land (18) -> Hold once
    # disarmed; armed, then disarmed.
    status = ulog.get_dataset("vehicle_status").data
    navs = [int(n) for n in status["nav_state"]]
    seen = [n for i, n in enumerate(navs) if i == 0 or navs[i - 1] != n]
    assert seen == [17, 4, 18, 4]
    assert 2 in set(status["arming_state"]) and int(status["arming_state"][-1]) == 1
    # An accelerometer at rest reads -g on its z (FRD); PWM 1000-2000 armed, 900 once disarmed.
    sensors = ulog.get_dataset("sensor_combined").data
    assert sensors["accelerometer_m_s2[2]"][0] == pytest.approx(-9.80665, abs=0.01)
    outputs = ulog.get_dataset("actuator_outputs").data
    assert outputs["output[0]"][-1] == pytest.approx(900.0) and max(outputs["output[0]"]) > 1400.0
    assert ulog.get_dataset("battery_status").data["remaining"][-1] < 1.0
    texts = [m.message for m in ulog.logged_messages]
    assert "Armed by external command" in texts and "Landing detected" in texts


def test_gps_denied_ulog_has_no_horizontal_position(tmp_path: Path) -> None:
    """The log can be downloaded over MAVLink: in GPS-denied flight it holds no position either."""
    sim = Simulator(SimConfig(mavlink=None, camera=False, gps=False, log_dir=str(tmp_path)))
    with sim:
        c = sim.commander
        assert c.takeoff().accepted and c.arm().accepted
        sim.advance(6.0)
    ulog = pyulog.ULog(str(tmp_path / "flight.ulg"))
    lp = ulog.get_dataset("vehicle_local_position").data
    assert np.all(np.isnan(lp["x"])) and np.all(np.isnan(lp["y"])) and np.nanmin(lp["z"]) < -1.0
    assert "vehicle_global_position" not in {d.name for d in ulog.data_list}


class Client:
    """A pymavlink ground station (245/190) on the simulator's API link."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=245, source_component=190, dialect="common"
        )
        self.mav = self.conn.mav
        assert self.conn.wait_heartbeat(timeout=10) is not None

    def recv(self, kind: str, timeout_s: float = 5.0, condition=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(
                type=kind, blocking=True, timeout=max(0.01, deadline - time.monotonic())
            )
            if msg is not None and (condition is None or condition(msg)):
                return msg
        return None

    def close(self) -> None:
        self.conn.close()


def _download_over_log_protocol(client: Client, log_id: int, size: int, timeout_s: float = 60.0) -> bytes:
    data = bytearray(size)
    have = [False] * ((size + 89) // 90)
    client.mav.log_request_data_send(1, 1, log_id, 0, size)
    deadline = time.monotonic() + timeout_s
    while not all(have) and time.monotonic() < deadline:
        msg = client.recv("LOG_DATA", 2.0)
        if msg is None:  # lost chunks: ask for what is missing (as MAVSDK and QGroundControl do)
            first = have.index(False)
            client.mav.log_request_data_send(1, 1, log_id, first * 90, size - first * 90)
            continue
        data[msg.ofs : msg.ofs + msg.count] = bytes(msg.data[: msg.count])
        have[msg.ofs // 90] = True
    client.mav.log_request_end_send(1, 1)
    assert all(have), f"{have.count(False)} chunks missing"
    return bytes(data)


@pytest.mark.sitl
def test_log_protocol_lists_and_downloads_the_flight_ulog(tmp_path: Path) -> None:
    with running_sim(log_dir=str(tmp_path)) as sim:
        client = Client(sim.endpoint.config.api_remote_port)
        try:
            client.mav.log_request_list_send(1, 1, 0, 0xFFFF)
            entry = client.recv("LOG_ENTRY")
            assert entry is not None and (entry.id, entry.num_logs, entry.last_log_num) == (0, 1, 0)
            assert entry.size > 1000 and abs(entry.time_utc - time.time()) < 600
            data = _download_over_log_protocol(client, 0, entry.size)
            past_end = None
            client.mav.log_request_data_send(1, 1, 0, entry.size + 1000, 90)
            past_end = client.recv("LOG_DATA")
            assert past_end is not None and past_end.count == 0
        finally:
            client.close()
    assert (tmp_path / "flight.ulg").read_bytes().startswith(data)
    (tmp_path / "download.ulg").write_bytes(data)
    assert {"vehicle_attitude"} <= {d.name for d in pyulog.ULog(str(tmp_path / "download.ulg")).data_list}


@pytest.mark.sitl
def test_no_log_directory_lists_no_logs() -> None:
    with running_sim() as sim:
        client = Client(sim.endpoint.config.api_remote_port)
        try:
            client.mav.log_request_list_send(1, 1, 0, 0xFFFF)
            entry = client.recv("LOG_ENTRY")
            assert entry is not None and (entry.id, entry.num_logs) == (0, 0)  # MAVSDK: "no log files"
        finally:
            client.close()


class FtpClient:
    def __init__(self, client: Client) -> None:
        self.client = client
        self.seq = 0

    def request(self, opcode: int, **kw: object) -> list[tuple[int, int, int, int, int, int, bytes]]:
        self.seq += 1
        payload = request_payload(self.seq, opcode, **kw)  # type: ignore[arg-type]
        self.client.mav.file_transfer_protocol_send(0, 1, 1, list(payload))
        replies = []
        while True:
            msg = self.client.recv("FILE_TRANSFER_PROTOCOL", 5.0)
            assert msg is not None, f"no FTP reply to opcode {opcode}"
            reply = parse_reply(bytes(msg.payload))
            replies.append(reply)
            if opcode != Opcode.BURST_READ_FILE or reply[4] or reply[2] == Opcode.NAK:
                return replies


@pytest.mark.sitl
def test_mavlink_ftp_lists_and_reads_the_log_directory_read_only(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("x" * 600)
    with running_sim(log_dir=str(tmp_path)) as sim:
        client = Client(sim.endpoint.config.api_remote_port)
        ftp = FtpClient(client)
        try:
            ((seq, _, opcode, req, _, _, data),) = ftp.request(Opcode.LIST_DIRECTORY, data=b"/")
            assert (seq, opcode, req) == (ftp.seq + 1, Opcode.ACK, Opcode.LIST_DIRECTORY)
            assert set(data.split(b"\0")[:-1]) == {b"Dfs", b"Dlog"}
            ((_, _, opcode, _, _, _, data),) = ftp.request(Opcode.LIST_DIRECTORY, data=b"/log")
            entries = {e[1:].split(b"\t")[0]: e for e in data.split(b"\0")[:-1]}
            assert {b"flight.ulg", b"flight.tlog", b"ground_truth.csv", b"notes.txt"} <= set(entries)
            assert entries[b"notes.txt"] == b"Fnotes.txt\t600"
            ((_, _, opcode, _, _, _, _),) = ftp.request(Opcode.LIST_DIRECTORY, data=b"/log", offset=99)
            assert opcode == Opcode.NAK  # past the last entry: EOF
            ((_, session, opcode, _, _, _, data),) = ftp.request(
                Opcode.OPEN_FILE_RO, data=b"/fs/microsd/log/notes.txt"
            )
            assert opcode == Opcode.ACK and struct.unpack("<I", data) == (600,)
            ((_, _, opcode, _, _, offset, data),) = ftp.request(
                Opcode.READ_FILE, session=session, offset=100, size=239
            )
            assert (opcode, offset, data) == (Opcode.ACK, 100, b"x" * 239)
            burst = ftp.request(Opcode.BURST_READ_FILE, session=session, offset=0, size=239)
            assert b"".join(r[6] for r in burst) == b"x" * 600 and burst[-1][4] == 1
            ((_, _, opcode, _, _, _, data),) = ftp.request(
                Opcode.READ_FILE, session=session, offset=600, size=10
            )
            assert opcode == Opcode.NAK and data[0] == FtpError.EOF
            ((_, _, opcode, _, _, _, _),) = ftp.request(Opcode.TERMINATE_SESSION, session=session)
            assert opcode == Opcode.ACK
            ((_, _, _, _, _, _, data),) = ftp.request(Opcode.CALC_FILE_CRC32, data=b"/log/notes.txt")
            assert struct.unpack("<I", data)[0] == zlib.crc32(b"x" * 600)
            # Nothing is written, nothing outside the directory is reachable.
            ((_, _, opcode, _, _, _, data),) = ftp.request(Opcode.REMOVE_FILE, data=b"/log/notes.txt")
            assert opcode == Opcode.NAK and data[0] == FtpError.FILE_PROTECTED
            ((_, _, opcode, _, _, _, data),) = ftp.request(Opcode.OPEN_FILE_RO, data=b"/log/../../etc/passwd")
            assert opcode == Opcode.NAK and data[0] == FtpError.FILE_NOT_FOUND
        finally:
            client.close()
    assert (tmp_path / "notes.txt").read_text() == "x" * 600


def _shell(client: Client, line: str) -> str:
    data = (line + "\n").encode()
    client.mav.serial_control_send(
        M.SERIAL_CONTROL_DEV_SHELL,
        M.SERIAL_CONTROL_FLAG_RESPOND | M.SERIAL_CONTROL_FLAG_EXCLUSIVE,
        0,
        0,
        len(data),
        list(data.ljust(70, b"\0")),
    )
    out = b""
    while not out.endswith(b"pxh> "):
        msg = client.recv("SERIAL_CONTROL", 5.0)
        assert msg is not None, f"shell did not answer {line!r}; so far {out!r}"
        out += bytes(msg.data[: msg.count])
    return out.decode()


@pytest.mark.sitl
def test_shell_answers_ver_all_and_param_show_in_px4s_formats() -> None:
    with running_sim(params={"MIS_TAKEOFF_ALT": 4.0}) as sim:
        client = Client(sim.endpoint.config.api_remote_port)
        try:
            ver = _shell(client, "ver all")
            assert ver.startswith("ver all\r\n")  # the shell echoes what is typed
            lines = ver.splitlines()
            assert "HW arch: PX4_SITL" in lines and "PX4 version: Release 1.15.0 (17760511)" in lines
            assert any(line.startswith("OS version: Release ") for line in lines)
            assert any(line.startswith("Build datetime: ") for line in lines)
            shown = _shell(client, "param show MIS_*")
            assert "Symbols: x = used, + = saved, * = unsaved" in shown
            assert "x * MIS_TAKEOFF_ALT [0,0] : 4.0000" in shown  # changed from its default, not saved
            assert "COM_RC_IN_MODE" not in shown
            assert "x   NAV_DLL_ACT" in _shell(client, "param show NAV_DLL_ACT") and " : 0\n" in _shell(
                client, "param show NAV_DLL_ACT"
            )
            assert _shell(client, "param set RTL_RETURN_ALT 45").endswith("pxh> ")
            assert sim.params.get("RTL_RETURN_ALT") == 45.0
            assert "frobnicate: command not found" in _shell(client, "frobnicate")
        finally:
            client.close()
    assert sim.commander.mode is Px4Mode.AUTO_LOITER
