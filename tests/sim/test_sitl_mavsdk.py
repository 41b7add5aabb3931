"""The real PyPI ``mavsdk`` 4.x flying the simulated vehicle over UDP on 127.0.0.1 (no mocks).

Each test starts one simulator (free ports, speed factor > 1) and groups several checks, to
keep the suite short. Ground truth comes from the simulator object in the same process.
"""

from __future__ import annotations

import math

import pytest
from mavsdk.plugins.action import ActionError, ActionResult
from mavsdk.plugins.mission import MissionItem, MissionPlan
from mavsdk.plugins.offboard import OffboardError, OffboardResult, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, LandedState
from sitl_support import horizontal_distance_m, mavsdk_client, running_sim, sleep_sim, wait_until

from uasnav.frames import euler_rpy_from_quat_wxyz, quat_ned_frd_from_enu_flu

pytestmark = pytest.mark.sitl


def _height(sim) -> float:
    return sim.state.position_enu_m[2] - sim.commander.home_enu_m[2]


def test_connect_params_takeoff_telemetry_offboard_goto_land() -> None:
    with running_sim(params={"MIS_TAKEOFF_ALT": 5.0, "RTL_RETURN_ALT": 25.0}) as sim, mavsdk_client(sim) as c:
        from mavsdk import Autopilot

        assert c.system.autopilot_type() == Autopilot.PX4
        # The two parameters every takeoff_and_land example reads.
        assert c.action.get_takeoff_altitude() == pytest.approx(5.0)
        assert c.action.get_return_to_launch_altitude() == pytest.approx(25.0)
        c.action.set_takeoff_altitude(6.0)
        assert (
            c.action.get_takeoff_altitude() == pytest.approx(6.0) and sim.params.get("MIS_TAKEOFF_ALT") == 6.0
        )
        # Params: float, INT32 (bytewise on the wire), full list.
        assert c.param.get_param_float("MPC_XY_CRUISE") == pytest.approx(5.0)
        c.param.set_param_int("NAV_DLL_ACT", 2)
        assert c.param.get_param_int("NAV_DLL_ACT") == 2 and sim.params.get("NAV_DLL_ACT") == 2
        c.param.set_param_int("NAV_DLL_ACT", 0)
        all_params = c.param.get_all_params()
        names = {p.name for p in all_params.int_params} | {p.name for p in all_params.float_params}
        assert len(names) == len(sim.params) and "COM_OF_LOSS_T" in names

        # Take-off while disarmed selects Takeoff mode (PX4 v1.14 on); back to Hold before arming.
        c.action.takeoff()
        c.wait_for("flight_mode", lambda m: m == FlightMode.TAKEOFF, 5)
        assert not sim.commander.armed and sim.state.on_ground
        c.action.hold()
        c.wait_for("flight_mode", lambda m: m == FlightMode.HOLD, 5)
        # Rejections as PX4 rejects them.
        with pytest.raises(OffboardError) as no_setpoint:
            c.offboard.start()
        assert no_setpoint.value.result == OffboardResult.NO_SETPOINT_SET

        c.action.arm()
        c.wait_for("armed", bool, 5)
        c.action.takeoff()
        c.wait_for("flight_mode", lambda m: m == FlightMode.TAKEOFF, 5)
        c.wait_for("flight_mode", lambda m: m == FlightMode.HOLD, 20)
        assert _height(sim) == pytest.approx(6.0, abs=0.4)
        c.wait_for("landed_state", lambda s: s == LandedState.IN_AIR, 5)
        assert c.latest("in_air") is True

        # Telemetry matches ground truth (position within 0.3 m, attitude within 1 deg).
        sleep_sim(sim, 0.5)
        truth = sim.state
        position = c.latest("position")
        lat, lon, alt = sim.georef.geodetic_from_enu(truth.position_enu_m)
        north_err = (position.latitude_deg - float(lat)) * 111_000.0
        east_err = (position.longitude_deg - float(lon)) * 111_000.0 * math.cos(math.radians(float(lat)))
        assert math.hypot(north_err, east_err) < 0.3
        assert position.absolute_altitude_m == pytest.approx(float(alt), abs=0.3)
        assert position.relative_altitude_m == pytest.approx(_height(sim), abs=0.3)
        euler = c.latest("attitude_euler")
        roll, pitch, yaw = euler_rpy_from_quat_wxyz(quat_ned_frd_from_enu_flu(sim.state.quat_enu_flu_wxyz))
        assert euler.roll_deg == pytest.approx(math.degrees(roll), abs=1.0)
        assert euler.pitch_deg == pytest.approx(math.degrees(pitch), abs=1.0)
        assert math.remainder(euler.yaw_deg - math.degrees(yaw), 360.0) == pytest.approx(0.0, abs=1.0)
        health = c.latest("health")
        assert health.is_global_position_ok and health.is_local_position_ok and health.is_home_position_ok

        # Disarming in the air is denied.
        with pytest.raises(ActionError) as in_air:
            c.action.disarm()
        assert in_air.value.result == ActionResult.COMMAND_DENIED and sim.commander.armed

        # Offboard velocity: 2 m/s north.
        c.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        c.offboard.start()
        c.wait_for("flight_mode", lambda m: m == FlightMode.OFFBOARD, 5)
        c.offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
        wait_until(lambda: abs(sim.state.velocity_enu_m_s[1] - 2.0) < 0.1, 5, what="2 m/s north", sim=sim)
        sleep_sim(sim, 0.5)
        assert sim.state.velocity_enu_m_s[1] == pytest.approx(2.0, abs=0.15)
        pv = c.latest("position_velocity_ned")
        assert pv.velocity.north_m_s == pytest.approx(2.0, abs=0.15)
        # Offboard position: 10 m east of home, 8 m up, facing east.
        c.offboard.set_position_ned(PositionNedYaw(0.0, 10.0, -8.0, 90.0))
        target = (10.0, 0.0)
        wait_until(
            lambda: horizontal_distance_m(sim.state.position_enu_m, target) < 0.3,
            15,
            what="offboard position",
            sim=sim,
        )
        assert _height(sim) == pytest.approx(8.0, abs=0.4)
        c.offboard.stop()
        c.wait_for("flight_mode", lambda m: m == FlightMode.HOLD, 5)

        # Go-to (DO_REPOSITION, frame 0 as MAVSDK 4.1 sends it): 15 m north of home.
        glat, glon, _ = sim.georef.geodetic_from_enu((0.0, 15.0, 0.0))
        home_amsl = sim.georef.altitude_m + sim.commander.home_enu_m[2]
        c.action.goto_location(float(glat), float(glon), home_amsl + 7.0, 0.0)
        wait_until(
            lambda: horizontal_distance_m(sim.state.position_enu_m, (0.0, 15.0)) < 0.5,
            20,
            what="go-to",
            sim=sim,
        )
        assert _height(sim) == pytest.approx(7.0, abs=0.5)
        assert c.latest("flight_mode") == FlightMode.HOLD

        # Land, then auto-disarm.
        c.action.land()
        c.wait_for("flight_mode", lambda m: m == FlightMode.LAND, 5)
        c.wait_for("armed", lambda a: not a, 40)
        c.wait_for("landed_state", lambda s: s == LandedState.ON_GROUND, 5)
        assert sim.state.on_ground and horizontal_distance_m(sim.state.position_enu_m, (0.0, 15.0)) < 1.0


def test_mission_upload_start_pause_resume_finish_then_return_and_disarm() -> None:
    with running_sim(params={"MIS_TAKEOFF_ALT": 5.0, "RTL_RETURN_ALT": 10.0}) as sim, mavsdk_client(sim) as c:
        c.wait_for("health", lambda h: h.is_global_position_ok and h.is_home_position_ok, 10)

        def waypoint(east: float, north: float) -> MissionItem:
            lat, lon, _ = sim.georef.geodetic_from_enu((east, north, 0.0))
            return MissionItem(
                latitude_deg=float(lat),
                longitude_deg=float(lon),
                relative_altitude_m=8.0,
                speed_m_s=4.0,
                is_fly_through=False,
                gimbal_pitch_deg=-90.0,
                gimbal_yaw_deg=0.0,
                camera_action=MissionItem.CameraAction.TAKE_PHOTO,
                acceptance_radius_m=1.0,
            )

        corners = [(0.0, 20.0), (20.0, 20.0), (20.0, 0.0)]
        c.mission.set_return_to_launch_after_mission(False)
        c.mission.upload_mission(MissionPlan([waypoint(e, n) for e, n in corners]))
        downloaded = c.mission.download_mission()
        assert len(downloaded.mission_items) == 3
        assert downloaded.mission_items[1].latitude_deg == pytest.approx(
            float(sim.georef.geodetic_from_enu((20.0, 20.0, 0.0))[0]), abs=1e-6
        )
        c.action.arm()
        c.mission.start_mission()
        c.wait_for("flight_mode", lambda m: m == FlightMode.MISSION, 5)
        wait_until(lambda: c.mission.mission_progress().current >= 1, 30, what="first waypoint", sim=sim)
        assert horizontal_distance_m(sim.state.position_enu_m, corners[0]) < 2.5
        c.mission.pause_mission()
        c.wait_for("flight_mode", lambda m: m == FlightMode.HOLD, 5)
        sleep_sim(sim, 1.5)
        paused_at = sim.state.position_enu_m
        sleep_sim(sim, 1.0)
        assert horizontal_distance_m(sim.state.position_enu_m, paused_at) < 0.5  # really holding
        assert not c.mission.is_mission_finished()
        c.mission.start_mission()  # resume from the current item
        wait_until(c.mission.is_mission_finished, 40, what="mission finished", sim=sim)
        progress = c.mission.mission_progress()
        assert progress.current == progress.total == 3
        assert horizontal_distance_m(sim.state.position_enu_m, corners[2]) < 2.0
        c.action.return_to_launch()
        c.wait_for("flight_mode", lambda m: m == FlightMode.RETURN_TO_LAUNCH, 5)
        c.wait_for("armed", lambda a: not a, 60)
        assert horizontal_distance_m(sim.state.position_enu_m, sim.commander.home_enu_m) < 1.0
        assert sim.state.on_ground


def test_asyncio_api_takeoff_and_land_like_the_official_example() -> None:
    """The flow of MAVSDK's ``examples/asyncio/takeoff_and_land.py``, with bounded waits."""
    import asyncio

    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def first(generator, predicate, timeout_s: float):
        async def scan():
            async for value in generator:
                if predicate(value):
                    return value
            return None

        return await asyncio.wait_for(scan(), timeout_s)

    async def fly(port: int, sim) -> None:
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as mavsdk:
            await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            drone = await mavsdk.first_autopilot(timeout_s=30.0)
            assert drone is not None
            action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
            assert await action.get_takeoff_altitude() == pytest.approx(4.0)
            assert await action.get_return_to_launch_altitude() == pytest.approx(30.0)
            await action.arm()
            await action.takeoff()
            await first(telemetry.subscribe_in_air(), bool, 60.0)
            # In the air, Hold means the take-off has completed (it switches automatically).
            await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 90.0)
            assert _height(sim) == pytest.approx(4.0, abs=0.4)
            await action.land()
            await first(telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, 120.0)
            await first(telemetry.subscribe_armed(), lambda armed: not armed, 60.0)

    with running_sim(params={"MIS_TAKEOFF_ALT": 4.0}) as sim:
        asyncio.run(asyncio.wait_for(fly(sim.endpoint.config.api_remote_port, sim), 300.0))
        assert not sim.commander.armed and sim.state.on_ground
