"""GPS-denied mode through real MAVSDK: it flies on velocity, and no position ever leaves.

The proof is counted twice: by the endpoint as it sends, and by replaying the .tlog with
pymavlink afterwards; both must be zero. MAVSDK's ``position`` callback never fires.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from mavsdk.plugins.action import ActionError, ActionResult
from mavsdk.plugins.mission import MissionError, MissionItem, MissionPlan
from mavsdk.plugins.offboard import OffboardError, VelocityBodyYawspeed, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, LandedState
from sitl_support import mavsdk_client, running_sim, wait_until

from uasnav.sim.telemetry_log import count_position_messages, read_tlog

pytestmark = pytest.mark.sitl


def test_gps_denied_flies_velocity_and_sends_no_position(tmp_path: Path) -> None:
    with (
        running_sim(gps=False, log_dir=str(tmp_path), params={"MIS_TAKEOFF_ALT": 6.0}) as sim,
        mavsdk_client(sim) as c,
    ):
        c.wait_for("health", lambda h: h.is_gyrometer_calibration_ok, 5)
        health = c.latest("health")
        assert (
            not health.is_global_position_ok
            and health.is_local_position_ok
            and not health.is_home_position_ok
        )

        # PX4's mode requirements: Hold needs a global position, so arming in Hold is refused;
        # take-off first (Takeoff mode needs a local position only), then arm: it climbs.
        with pytest.raises(ActionError) as hold_arm:
            c.action.arm()
        assert hold_arm.value.result == ActionResult.COMMAND_DENIED
        c.action.takeoff()
        c.wait_for("flight_mode", lambda m: m == FlightMode.TAKEOFF, 5)
        c.action.arm()
        # At the top it stays in Takeoff, holding (Hold cannot run), and reports in air.
        c.wait_for("landed_state", lambda s: s == LandedState.IN_AIR, 30)
        time.sleep(0.5)
        assert c.latest("flight_mode") == FlightMode.TAKEOFF
        height = sim.state.position_enu_m[2] - sim.commander.home_enu_m[2]
        assert height == pytest.approx(6.0, abs=0.4)
        with pytest.raises(ActionError) as hold:
            c.action.hold()
        assert hold.value.result == ActionResult.COMMAND_DENIED
        # Altitude and heading are still reported (ALTITUDE, ATTITUDE).
        time.sleep(0.3)
        assert c.latest("altitude").altitude_relative_m == pytest.approx(height, abs=0.3)
        assert math.isfinite(c.latest("attitude_euler").yaw_deg)

        # Position-based commands are refused.
        with pytest.raises(ActionError) as goto:
            c.action.goto_location(40.0, -83.0, 300.0, 0.0)
        assert goto.value.result == ActionResult.COMMAND_DENIED
        with pytest.raises(ActionError) as rtl:
            c.action.return_to_launch()
        assert rtl.value.result == ActionResult.COMMAND_DENIED
        c.mission.upload_mission(MissionPlan([MissionItem(40.0, -83.0, 10.0, 3.0, False)]))
        with pytest.raises(MissionError):
            c.mission.start_mission()

        # Velocity setpoints fly (flow-aided estimation): NED and body frame.
        c.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        c.offboard.start()
        c.wait_for("flight_mode", lambda m: m == FlightMode.OFFBOARD, 5)
        c.offboard.set_velocity_ned(VelocityNedYaw(1.5, 0.0, 0.0, 0.0))
        wait_until(lambda: abs(sim.state.velocity_enu_m_s[1] - 1.5) < 0.1, 6, what="1.5 m/s north", sim=sim)
        time.sleep(0.3)
        pv = c.latest("position_velocity_ned")
        assert math.isnan(pv.position.north_m) and math.isnan(pv.position.east_m)
        assert pv.position.down_m == pytest.approx(-sim.state.position_enu_m[2], abs=0.3)
        assert pv.velocity.north_m_s == pytest.approx(1.5, abs=0.15)
        c.offboard.set_velocity_body(
            VelocityBodyYawspeed(0.0, 1.0, 0.0, 0.0)
        )  # right = east when facing north
        wait_until(
            lambda: abs(sim.state.velocity_enu_m_s[0] - 1.0) < 0.1,
            6,
            what="1 m/s to the right (east)",
            sim=sim,
        )
        # Leaving offboard for Hold is refused as well (MAVSDK's stop() asks for Hold); Land
        # needs a local position only.
        with pytest.raises(OffboardError) as stop:
            c.offboard.stop()
        assert "COMMAND_DENIED" in str(stop.value)
        c.action.land()
        c.wait_for("armed", lambda a: not a, 40)

        assert c.count("position") == 0 and c.count("home") == 0
        assert sim.endpoint.stats.position_messages_sent == 0
    assert count_position_messages(tmp_path / "flight.tlog") == 0
    kinds = {m.get_type() for m in read_tlog(tmp_path / "flight.tlog") if m.get_srcSystem() == 1}
    assert "GLOBAL_POSITION_INT" not in kinds and "HOME_POSITION" not in kinds
    assert {"ATTITUDE", "ALTITUDE", "LOCAL_POSITION_NED", "GPS_RAW_INT", "EXTENDED_SYS_STATE"} <= kinds
