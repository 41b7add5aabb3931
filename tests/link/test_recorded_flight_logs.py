"""Recorded-flight readers: tlog, ULog, SRT and CSV files written here are read back to their values."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from uasnav.errors import ConfigError
from uasnav.frames import quat_enu_flu_from_ned_frd, quat_wxyz_from_euler_rpy
from uasnav.link.recorded.flight_log import FlightLog, detect_format
from uasnav.link.recorded.read_log import read_flight_log
from uasnav.link.recorded.srt import read_srt, video_clock
from uasnav.link.recorded.ulog import read_ulog

# --- tlog -------------------------------------------------------------------------------------------


def _write_tlog(path: Path, *, gps: bool = True, start_unix_s: float = 1.7e9) -> None:
    from pymavlink.dialects.v20 import common as mavlink

    class _Sink:
        def write(self, data: bytes) -> None:  # pymavlink wants a file-like target
            pass

    vehicle = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    gimbal = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=154)
    with path.open("wb") as out:

        def record(t_s: float, msg, sender) -> None:
            out.write(struct.pack(">Q", int((start_unix_s + t_s) * 1e6)) + msg.pack(sender))

        record(0.0, gcs.heartbeat_encode(6, 8, 0, 0, 0), gcs)  # a GCS first: not the vehicle
        for i in range(50):
            t = 10.0 + 0.1 * i
            if i % 10 == 0:
                record(t, vehicle.heartbeat_encode(2, 12, 0, 0, 4), vehicle)
            record(
                t,
                vehicle.attitude_encode(int(t * 1000), 0.01, -0.02, math.radians(170 + 4 * i), 0, 0, 0),
                vehicle,
            )
            if gps:
                record(
                    t,
                    vehicle.global_position_int_encode(
                        int(t * 1000),
                        int((40.0 + 1e-5 * i) * 1e7),
                        int(-83.0 * 1e7),
                        250_000,
                        60_000,
                        300,
                        -100,
                        0,
                        0,
                    ),
                    vehicle,
                )
            q = quat_wxyz_from_euler_rpy(0.0, math.radians(-70.0), math.radians(15.0))
            flags = 16  # yaw lock: earth frame
            record(
                t,
                gimbal.gimbal_device_attitude_status_encode(0, 0, int(t * 1000), flags, list(q), 0, 0, 0, 0),
                gimbal,
            )
            record(t, gcs.heartbeat_encode(6, 8, 0, 0, 0), gcs)


def test_a_tlog_gives_the_vehicles_channels_on_its_boot_clock(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    _write_tlog(path)
    assert detect_format(path) == "tlog"
    log = read_flight_log(path)
    assert log.format == "tlog" and log.time_range_s == pytest.approx((10.0, 14.9))
    state = log.at(10.55)
    assert state.latitude_deg == pytest.approx(40.0 + 5.5e-5, abs=1e-9)
    assert state.longitude_deg == pytest.approx(-83.0)
    assert state.height_m == pytest.approx(60.0)  # relative_alt, above home
    assert state.velocity_north_m_s == pytest.approx(3.0) and state.velocity_east_m_s == pytest.approx(-1.0)
    assert state.pitch_rad == pytest.approx(-0.02)
    # Heading interpolated through +-180 deg: 170 + 4 * 5.5 = 192 deg = -168 deg.
    assert math.degrees(log.at(10.55).yaw_ned_rad) == pytest.approx(-168.0, abs=1e-4)  # float32 on the wire
    assert math.degrees(state.gimbal_pitch_rad) == pytest.approx(-70.0)
    assert math.degrees(state.gimbal_yaw_rad) == pytest.approx(15.0)
    assert math.isnan(log.at(30.0).roll_rad)  # outside the log


def test_a_gps_denied_tlog_has_no_position(tmp_path: Path) -> None:
    path = tmp_path / "denied.tlog"
    _write_tlog(path, gps=False)
    log = read_flight_log(path)
    assert not log.has("latitude_deg") and log.has("roll_rad")


# --- ULog -------------------------------------------------------------------------------------------


class _ULogWriter:
    """A minimal ULog writer (the spec's header, flag bits, formats, subscriptions and data)."""

    def __init__(self, path: Path) -> None:
        self.out = path.open("wb")
        self.out.write(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 1000))
        self._message("B", bytes(8) + bytes(8) + bytes(24))
        self._message("I", self._info("char[5] sys_name", b"PX4_1"))
        self.ids: dict[str, int] = {}

    @staticmethod
    def _info(key: str, value: bytes) -> bytes:
        return bytes([len(key)]) + key.encode() + value

    def _message(self, kind: str, body: bytes) -> None:
        self.out.write(struct.pack("<HB", len(body), ord(kind)) + body)

    def format(self, name: str, fields: str) -> None:
        self._message("F", f"{name}:{fields}".encode())

    def subscribe(self, name: str) -> None:
        self.ids[name] = len(self.ids)
        self._message("A", struct.pack("<BH", 0, self.ids[name]) + name.encode())

    def data(self, name: str, payload: bytes) -> None:
        self._message("D", struct.pack("<H", self.ids[name]) + payload)

    def close(self, *, cut: bool = False) -> None:
        if cut:
            self.out.write(struct.pack("<HB", 200, ord("D")) + b"\x00\x01")  # a message cut off
        self.out.close()


def _write_ulog(path: Path, *, cut: bool = False) -> None:
    writer = _ULogWriter(path)
    writer.format("vehicle_attitude", "uint64_t timestamp;float[4] q;uint8_t[4] _padding0;")
    writer.format("vehicle_global_position", "uint64_t timestamp;double lat;double lon;float alt;")
    writer.format(
        "vehicle_local_position",
        "uint64_t timestamp;float x;float y;float z;float vx;float vy;float dist_bottom;bool dist_bottom_valid;",
    )
    for topic in ("vehicle_attitude", "vehicle_global_position", "vehicle_local_position"):
        writer.subscribe(topic)
    for i in range(20):
        t_us = 5_000_000 + 100_000 * i
        q = quat_wxyz_from_euler_rpy(0.0, 0.05, math.radians(90.0))
        # The last padding field is not written (the spec allows it).
        writer.data("vehicle_attitude", struct.pack("<Q4f", t_us, *q))
        writer.data("vehicle_global_position", struct.pack("<Qddf", t_us, 47.0 + 1e-6 * i, 8.5, 500.0))
        valid = i >= 10
        writer.data(
            "vehicle_local_position",
            struct.pack("<Q6fB", t_us, 0.1 * i, 0.0, -50.0, 1.0, 2.0, 48.0, int(valid)),
        )
    writer.close(cut=cut)


def test_a_ulog_is_parsed_by_the_spec(tmp_path: Path) -> None:
    path = tmp_path / "flight.ulg"
    _write_ulog(path, cut=True)
    data = read_ulog(path)
    assert data.info["sys_name"] == "PX4_1" and data.truncated
    attitude = data.topic("vehicle_attitude")
    assert attitude is not None and len(attitude) == 20
    log = read_flight_log(path)
    assert log.format == "ulog"
    state = log.at(5.55)
    assert math.degrees(state.yaw_ned_rad) == pytest.approx(90.0, abs=1e-4)
    assert state.pitch_rad == pytest.approx(0.05, abs=1e-6)
    assert state.latitude_deg == pytest.approx(47.0 + 5.5e-6, abs=1e-9) and state.longitude_deg == 8.5
    # The range finder is valid from the 11th sample: the height is dist_bottom there.
    assert log.at(6.55).height_m == pytest.approx(48.0) and math.isnan(log.at(5.05).height_m)
    assert (state.velocity_north_m_s, state.velocity_east_m_s) == (1.0, 2.0)


def test_a_ulog_with_unknown_incompatible_flags_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "new.ulg"
    with path.open("wb") as out:
        out.write(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
        body = bytes(8) + bytes([0x02]) + bytes(7) + bytes(24)
        out.write(struct.pack("<HB", len(body), ord("B")) + body)
    with pytest.raises(ConfigError, match="incompatible"):
        read_ulog(path)


# --- SRT ----------------------------------------------------------------------------------------------

MAVIC3 = """1
00:00:00,000 --> 00:00:00,033
<font size="28">FrameCnt: 1, DiffTime: 33ms
2023-05-01 10:00:00.000
[iso: 100] [shutter: 1/500.0] [fnum: 2.8] [ev: 0] [color_md: default] [focal_len: 24.00] [latitude: 40.001000] [longitude: -83.002000] [rel_alt: 60.100 abs_alt: 300.200] [ct: 5500] </font>

2
00:00:00,033 --> 00:00:00,066
<font size="28">FrameCnt: 2, DiffTime: 33ms
2023-05-01 10:00:00.033
[iso: 100] [latitude: 40.001100] [longtitude: -83.002100] [rel_alt: 60.300 abs_alt: 300.400] </font>
"""

P4RTK = """1
00:00:01,000 --> 00:00:02,000
F/2.8, SS 500, ISO 100, EV 0, GPS (-83.0020, 40.0010, 19), D 12.5m, H 55.20m, H.S 3.10m/s, V.S 0.00m/s, F.PRY (-3.1°, 0.5°, 92.0°), G.PRY (-70.0°, 0.0°, 91.5°)
"""

M300 = """1
00:00:00,000 --> 00:00:01,000
2021.06.01 12:00:00
GPS(40.0010,-83.0020,0.0M) BAROMETER:45.6M
"""


def test_dji_srt_styles(tmp_path: Path) -> None:
    (tmp_path / "m3.SRT").write_text(MAVIC3)
    (tmp_path / "rtk.SRT").write_text(P4RTK, encoding="utf-8")
    (tmp_path / "m300.srt").write_text(M300)
    log = read_flight_log(tmp_path / "m3.SRT")
    assert log.format == "srt"
    assert log.at(0.033).latitude_deg == pytest.approx(40.0011) and log.at(
        0.033
    ).longitude_deg == pytest.approx(-83.0021)
    assert log.at(0.0).height_m == pytest.approx(60.1)
    rtk = read_flight_log(tmp_path / "rtk.SRT").at(1.0)
    assert (rtk.latitude_deg, rtk.longitude_deg) == (40.0010, -83.0020)  # GPS(lon, lat, satellites)
    assert rtk.height_m == 55.2
    assert math.degrees(rtk.gimbal_pitch_rad) == pytest.approx(-70.0)
    assert math.degrees(rtk.gimbal_yaw_rad) == pytest.approx(91.5)
    assert math.degrees(rtk.yaw_ned_rad) == pytest.approx(92.0)
    m300 = read_flight_log(tmp_path / "m300.srt").at(0.0)
    assert (m300.latitude_deg, m300.longitude_deg) == (40.0010, -83.0020)  # latitude first ("0.0M")
    assert m300.height_m == pytest.approx(45.6)


def test_the_projects_camera_srt_maps_video_time_to_vehicle_time(tmp_path: Path) -> None:
    path = tmp_path / "camera.srt"
    path.write_text(
        "1\n00:00:00,000 --> 00:00:01,000\nuasnav frame 0 [time_s: 21.200]\ntransit r1c0 -> r0c0\n\n"
        "2\n00:00:01,000 --> 00:00:02,000\nuasnav frame 1 [time_s: 22.200]\nno match\n"
    )
    assert video_clock(path) == [(0.0, 21.2), (1.0, 22.2)]
    assert [e.index for e in read_srt(path)] == [1, 2]


def test_a_broken_srt_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "broken.SRT"
    path.write_text("1\nnot a timing line\n")
    with pytest.raises(ConfigError, match="no SubRip entries"):
        read_srt(path)


# --- CSV ----------------------------------------------------------------------------------------------


def test_a_generic_csv(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    path.write_text(
        "time_s,lat,lon,height_m,roll_deg,pitch_deg,yaw_deg,gimbal_pitch_deg\n0,40,-83,60,0,-2,359,-70\n1,40.001,-83,62,0,-2,1,-70\n"
    )
    state = read_flight_log(path).at(0.5)
    assert state.latitude_deg == pytest.approx(40.0005) and state.height_m == 61.0
    assert math.degrees(state.yaw_ned_rad) == pytest.approx(0.0, abs=1e-9)  # 359 -> 1 through north
    assert math.degrees(state.gimbal_pitch_rad) == pytest.approx(-70.0)
    path.write_text("time_s,lat,lon\n0,forty,-83\n")
    with pytest.raises(ConfigError, match="line 2: column lat = 'forty'"):
        read_flight_log(path)


def test_the_projects_ground_truth_csv(tmp_path: Path) -> None:
    path = tmp_path / "ground_truth.csv"
    # Nose 30 deg east of north, pitched 5 deg down (NED/FRD), as the simulator writes it (ENU/FLU).
    q_ned = quat_wxyz_from_euler_rpy(0.0, math.radians(-5.0), math.radians(30.0))
    qw, qx, qy, qz = quat_enu_flu_from_ned_frd(q_ned)
    path.write_text(
        "time_s,east_m,north_m,up_m,velocity_east_m_s,velocity_north_m_s,velocity_up_m_s,qw,qx,qy,qz\n"
        f"1.0,10,20,60,1,2,0,{qw},{qx},{qy},{qz}\n2.0,12,24,60,1,2,0,{qw},{qx},{qy},{qz}\n"
    )
    log: FlightLog = read_flight_log(path)
    assert log.format == "ground-truth csv"
    state = log.at(1.5)
    assert (state.east_m, state.north_m, state.height_m) == (11.0, 22.0, 60.0)
    assert math.degrees(state.yaw_ned_rad) == pytest.approx(30.0)
    assert math.degrees(state.pitch_rad) == pytest.approx(-5.0)
    assert state.velocity_north_m_s == 2.0
    np.testing.assert_allclose(log.channels["east_m"][0], [1.0, 2.0])
