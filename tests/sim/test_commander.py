"""The commander in lockstep with the real PyBullet quadrotor (no MAVLink), and pure checks.

Lockstep runs are deterministic and fast (tens of times real time), so these tests check the
mode machine and the failsafes on physical quantities: altitudes reached, where the vehicle
stops, that it lands and disarms.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uasnav.frames import GeoReference
from uasnav.sim.commander import Commander, MissionItemReached, OffboardSetpoint
from uasnav.sim.flight_modes import CommandResult, LandedState, MissionState, Px4Mode
from uasnav.sim.manual_control import StickInput
from uasnav.sim.mission_items import MavCmd, MavFrame, MissionItem, deg_e7
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.simulator import SimConfig, Simulator
from uasnav.sim.state import VehicleState


def _lockstep(**params: float) -> Simulator:
    return Simulator(SimConfig(mavlink=None, camera=False, params=params))


def _run_until(sim: Simulator, predicate, max_s: float) -> float:
    """Advance until predicate(sim) holds; the sim time it took (fails after max_s)."""
    start = sim.time_s
    while sim.time_s - start < max_s:
        sim.step()
        if predicate(sim):
            return sim.time_s - start
    raise AssertionError(f"condition not reached within {max_s} s of simulation")


def _height(sim: Simulator) -> float:
    return sim.state.position_enu_m[2] - sim.commander.home_enu_m[2]


def test_takeoff_reaches_mis_takeoff_alt_then_holds_then_lands_and_disarms() -> None:
    with _lockstep(MIS_TAKEOFF_ALT=8.0, COM_DISARM_LAND=2.0) as sim:
        c = sim.commander
        assert c.landed_state is LandedState.ON_GROUND
        assert c.arm().accepted and c.takeoff().accepted
        sim.step()
        assert c.landed_state is LandedState.TAKEOFF
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        assert _height(sim) == pytest.approx(8.0, abs=0.35)
        sim.advance(5.0)
        # Hold keeps position and altitude.
        assert _height(sim) == pytest.approx(8.0, abs=0.15)
        assert math.hypot(*sim.state.position_enu_m[:2]) < 0.2
        assert c.landed_state is LandedState.IN_AIR
        assert c.land().accepted
        sim.step()
        assert c.landed_state is LandedState.LANDING
        _run_until(sim, lambda s: s.commander.landed, 25.0)
        assert c.armed  # still armed: COM_DISARM_LAND delays the disarm
        took = _run_until(sim, lambda s: not s.commander.armed, 5.0)
        assert took == pytest.approx(2.0, abs=0.1)
        assert sim.state.on_ground


def test_rejections_as_px4() -> None:
    with _lockstep(MIS_TAKEOFF_ALT=5.0) as sim:
        c = sim.commander
        # Take-off only selects Takeoff mode while disarmed (PX4 v1.14 on): nothing moves.
        assert c.takeoff().accepted and c.mode is Px4Mode.AUTO_TAKEOFF and not c.armed
        sim.advance(1.0)
        assert sim.state.on_ground and c.landed_state is LandedState.ON_GROUND
        assert c.set_mode(Px4Mode.AUTO_LOITER).accepted
        assert c.set_mode(Px4Mode.OFFBOARD).result is CommandResult.TEMPORARILY_REJECTED
        assert c.set_mode(Px4Mode.AUTO_MISSION).result is CommandResult.TEMPORARILY_REJECTED  # no mission
        # Disarmed, PX4 takes any mode; arming then checks it: Manual needs sticks (MANUAL_CONTROL).
        assert c.set_mode(Px4Mode.MANUAL).accepted
        outcome = c.arm()
        assert outcome.result is CommandResult.TEMPORARILY_REJECTED and "manual control" in outcome.text
        assert c.set_mode(Px4Mode.ACRO).result is CommandResult.UNSUPPORTED
        assert c.land().accepted
        assert c.arm().result is CommandResult.TEMPORARILY_REJECTED  # not in Land mode
        assert c.set_mode(Px4Mode.AUTO_LOITER).accepted
        assert c.arm().accepted and c.takeoff().accepted
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        # Position and Altitude need sticks: refused in the air without them, and hold with them centred.
        for mode in (Px4Mode.POSCTL, Px4Mode.ALTCTL):
            refused = c.set_mode(mode)
            assert refused.result is CommandResult.TEMPORARILY_REJECTED and "manual control" in refused.text
        for mode in (Px4Mode.POSCTL, Px4Mode.ALTCTL):
            c.manual_control(StickInput(0.0, 0.0, 0.0, 0.0), link_time_s=sim.time_s)
            assert c.set_mode(mode).accepted
            before = sim.state.position_enu_m
            for _ in range(20):  # sticks centred at 10 Hz, as a joystick sends them
                c.manual_control(StickInput(0.0, 0.0, 0.0, 0.0), link_time_s=sim.time_s)
                sim.advance(0.1)
            assert math.dist(sim.state.position_enu_m, before) < 0.3
        outcome = c.disarm()
        assert outcome.result is CommandResult.TEMPORARILY_REJECTED and "not landed" in outcome.text
        assert c.armed
        assert c.disarm(force=True).accepted and not c.armed
        # Forced disarm in the air: motors off, it falls.
        _run_until(sim, lambda s: s.state.on_ground, 5.0)


def test_offboard_velocity_flies_and_setpoint_loss_engages_hold() -> None:
    with _lockstep(MIS_TAKEOFF_ALT=5.0, COM_OF_LOSS_T=1.0) as sim:
        c = sim.commander
        c.arm()
        c.takeoff()
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        # A velocity setpoint east at 2 m/s, refreshed every cycle like a 60 Hz client.
        east = OffboardSetpoint(velocity_enu_m_s=(2.0, 0.0, 0.0))
        assert c.offboard_setpoint(east, link_time_s=sim.time_s)
        assert c.set_mode(Px4Mode.OFFBOARD).accepted
        for _ in range(4 * 60):
            c.offboard_setpoint(east, link_time_s=sim.time_s)
            sim.step()
        assert sim.state.velocity_enu_m_s[0] == pytest.approx(2.0, abs=0.1)
        assert abs(sim.state.velocity_enu_m_s[1]) < 0.1
        assert _height(sim) == pytest.approx(5.0, abs=0.4)
        # The client goes silent: after COM_OF_LOSS_T the failsafe brakes into Hold.
        lost_at = sim.time_s
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 3.0)
        assert sim.time_s - lost_at == pytest.approx(1.0, abs=0.05)
        assert c.failsafe is not None and "offboard" in c.failsafe
        sim.advance(6.0)
        assert math.hypot(*sim.state.velocity_enu_m_s[:2]) < 0.1  # stopped and holding


def test_body_velocity_is_rotated_by_heading() -> None:
    with Simulator(
        SimConfig(mavlink=None, camera=False, start_heading_deg=90.0, params={"MIS_TAKEOFF_ALT": 4.0})
    ) as sim:
        c = sim.commander
        c.arm()
        c.takeoff()
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        forward = OffboardSetpoint(velocity_heading_flu_m_s=(1.5, 0.0, 0.0))
        c.offboard_setpoint(forward, link_time_s=sim.time_s)
        assert c.set_mode(Px4Mode.OFFBOARD).accepted
        for _ in range(3 * 60):
            c.offboard_setpoint(forward, link_time_s=sim.time_s)
            sim.step()
        # Heading 90 deg (east): "forward" is east in ENU.
        ve, vn, _ = sim.state.velocity_enu_m_s
        assert ve == pytest.approx(1.5, abs=0.1) and abs(vn) < 0.1


def test_return_to_launch_climbs_flies_home_lands_and_disarms() -> None:
    with _lockstep(MIS_TAKEOFF_ALT=5.0, RTL_RETURN_ALT=12.0) as sim:
        c = sim.commander
        c.arm()
        c.takeoff()
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        lat, lon, _ = sim.georef.geodetic_from_enu((20.0, 15.0, 0.0))
        assert c.reposition(float(lat), float(lon), c.home_amsl_m + 6.0).accepted
        _run_until(
            sim,
            lambda s: math.hypot(s.state.position_enu_m[0] - 20, s.state.position_enu_m[1] - 15) < 0.3,
            20,
        )
        assert c.return_to_launch().accepted
        max_height = 0.0
        while c.armed and sim.time_s < 120:
            sim.step()
            max_height = max(max_height, _height(sim))
        assert not c.armed
        assert max_height == pytest.approx(12.0, abs=0.6)  # climbed to RTL_RETURN_ALT first
        assert math.hypot(*sim.state.position_enu_m[:2]) < 0.5  # landed at home


def _item(
    seq: int, command: int, georef: GeoReference, east: float, north: float, alt: float, **params: float
) -> MissionItem:
    lat, lon, _ = georef.geodetic_from_enu((east, north, 0.0))
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        command=command,
        current=int(seq == 0),
        autocontinue=1,
        param1=params.get("p1", 0.0),
        param2=params.get("p2", 0.0),
        param3=0.0,
        param4=math.nan,
        x=deg_e7(float(lat)),
        y=deg_e7(float(lon)),
        z=alt,
    )


def test_mission_flies_waypoints_in_order_and_lands() -> None:
    with _lockstep(MIS_TAKEOFF_ALT=5.0) as sim:
        c = sim.commander
        g = sim.georef
        speed = MissionItem(
            1, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, 0, 1, 1.0, 3.0, -1.0, 0.0, 0, 0, math.nan
        )
        items = [
            _item(0, MavCmd.NAV_WAYPOINT, g, 0.0, 15.0, 8.0, p2=1.0),
            speed,
            _item(2, MavCmd.NAV_WAYPOINT, g, 15.0, 15.0, 8.0, p1=1.0, p2=1.0),
            _item(3, MavCmd.NAV_LAND, g, 15.0, 0.0, 0.0),
        ]
        assert c.set_mission(items) == 0
        assert c.status().mission_state is MissionState.NOT_STARTED
        c.drain_events()
        c.arm()
        assert c.start_mission().accepted
        reached: list[int] = []
        positions = {}
        while c.armed and sim.time_s < 120:
            sim.step()
            for event in c.drain_events():
                if isinstance(event, MissionItemReached):
                    reached.append(event.seq)
                    positions[event.seq] = sim.state.position_enu_m
        assert reached == [0, 1, 2, 3]
        assert positions[0][1] == pytest.approx(15.0, abs=1.0) and positions[0][2] - 0.1 == pytest.approx(
            8.0, abs=0.8
        )
        assert positions[2][0] == pytest.approx(15.0, abs=1.0)
        assert c.status().mission_state is MissionState.COMPLETE
        assert not c.armed and sim.state.on_ground
        assert sim.state.position_enu_m[0] == pytest.approx(15.0, abs=1.0)
        assert abs(sim.state.position_enu_m[1]) < 1.0


def test_geofence_breach_holds_and_link_loss_returns() -> None:
    with _lockstep(
        MIS_TAKEOFF_ALT=5.0, GF_MAX_HOR_DIST=10.0, GF_ACTION=2, NAV_DLL_ACT=3, COM_DL_LOSS_T=5.0
    ) as sim:
        c = sim.commander
        c.arm()
        c.takeoff()
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        c.note_gcs_heartbeat(link_time_s=sim.time_s)
        lat, lon, _ = sim.georef.geodetic_from_enu((30.0, 0.0, 0.0))
        c.reposition(float(lat), float(lon), math.nan)
        for _ in range(20 * 60):
            c.note_gcs_heartbeat(link_time_s=sim.time_s)
            sim.step()
            if c.failsafe:
                break
        assert c.failsafe == "geofence violated" and c.mode is Px4Mode.AUTO_LOITER
        # From here on the ground station is silent: NAV_DLL_ACT=3 lands after COM_DL_LOSS_T.
        silent_at = sim.time_s
        sim.advance(4.0)
        assert sim.state.position_enu_m[0] < 13.0  # stopped near the fence, not at 30 m
        assert c.mode is Px4Mode.AUTO_LOITER
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LAND, 8.0)
        assert sim.time_s - silent_at == pytest.approx(5.0, abs=0.1)
        assert c.failsafe == "data link lost"


def test_an_uploaded_fence_polygon_holds_the_vehicle_at_its_edge() -> None:
    """A fence list (the mission protocol's type 1) is enforced like GF_MAX_HOR_DIST: GF_ACTION on
    leaving its inclusion square, 15 m east of home, while GF_MAX_HOR_DIST alone would allow 1 km."""
    with _lockstep(MIS_TAKEOFF_ALT=5.0, GF_MAX_HOR_DIST=1000.0, GF_ACTION=2) as sim:
        c = sim.commander

        def vertex(
            seq: int, east_m: float, north_m: float, command: int = 5001, count: float = 4
        ) -> MissionItem:
            lat, lon, _ = sim.georef.geodetic_from_enu((east_m, north_m, 0.0))
            return MissionItem(
                seq,
                int(MavFrame.GLOBAL),
                command,
                0,
                1,
                count,
                0,
                0,
                0,
                deg_e7(float(lat)),
                deg_e7(float(lon)),
                0.0,
                1,
            )

        square = [vertex(i, e, n) for i, (e, n) in enumerate([(-15, -15), (15, -15), (15, 15), (-15, 15)])]
        assert c.set_fence(square[:3]) == mavlink2.MAV_MISSION_ERROR  # 3 items of a 4-vertex polygon
        assert any("Geofence upload rejected" in t.text for t in c.drain_events() if hasattr(t, "text"))
        assert c.set_fence(square) == mavlink2.MAV_MISSION_ACCEPTED
        c.arm()
        c.takeoff()
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 15.0)
        lat, lon, _ = sim.georef.geodetic_from_enu((30.0, 0.0, 0.0))
        c.reposition(float(lat), float(lon), math.nan)
        _run_until(sim, lambda s: s.commander.failsafe is not None, 20.0)
        assert c.failsafe == "geofence violated" and c.mode is Px4Mode.AUTO_LOITER
        assert 15.0 <= sim.state.position_enu_m[0] < 16.0  # acted as it crossed the edge
        sim.advance(4.0)
        assert sim.state.position_enu_m[0] < 19.0  # held near the fence, not at 30 m


def _flying_state(time_s: float, battery: float) -> VehicleState:
    return VehicleState(
        time_s=time_s,
        position_enu_m=(0.0, 0.0, 10.0),
        velocity_enu_m_s=(0.0, 0.0, 0.0),
        quat_enu_flu_wxyz=(1.0, 0.0, 0.0, 0.0),
        angular_velocity_flu_rad_s=(0.0, 0.0, 0.0),
        on_ground=False,
        battery_voltage_v=14.0,
        battery_remaining=battery,
    )


@pytest.mark.parametrize(
    ("action", "battery", "mode"),
    [
        (2, 0.06, Px4Mode.AUTO_LAND),
        (3, 0.06, Px4Mode.AUTO_RTL),
        (3, 0.04, Px4Mode.AUTO_LAND),
        (0, 0.04, Px4Mode.AUTO_LOITER),
    ],
)
def test_battery_failsafe_follows_com_low_bat_act(action: int, battery: float, mode: Px4Mode) -> None:
    # Pure commander, fed states by hand (a battery cannot be drained quickly in physics).
    ground = VehicleState(0.0, (0.0, 0.0, 0.1), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    c = Commander(ParamStore({"COM_LOW_BAT_ACT": action}), GeoReference(40.0, -83.0, 200.0), ground)
    assert c.arm().accepted
    c.update(_flying_state(1.0, 0.5), link_time_s=1.0)
    assert not c.landed and c.mode is Px4Mode.AUTO_LOITER
    c.update(_flying_state(2.0, battery), link_time_s=2.0)
    assert c.mode is mode
    assert (c.failsafe is not None) == (action != 0)


def test_battery_failsafe_lands_a_real_vehicle_when_its_pack_runs_down() -> None:
    config = SimConfig(
        mavlink=None,
        camera=False,
        battery_initial_charge=0.075,
        params={"MIS_TAKEOFF_ALT": 5.0, "COM_LOW_BAT_ACT": 2, "BAT_CRIT_THR": 0.07},
    )
    with Simulator(config) as sim:
        c = sim.commander
        assert c.arm().accepted and c.takeoff().accepted
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LAND, 60.0)
        assert sim.state.battery_remaining < 0.07
        assert c.failsafe is not None and "battery critical" in c.failsafe
        _run_until(sim, lambda s: not s.commander.armed, 30.0)
        assert sim.state.on_ground


def test_wind_is_rejected_by_the_position_hold() -> None:
    with Simulator(
        SimConfig(
            mavlink=None,
            camera=False,
            wind_steady_enu_m_s=(4.0, 0.0, 0.0),
            wind_gust_std_m_s=1.0,
            params={"MIS_TAKEOFF_ALT": 5.0},
        )
    ) as sim:
        c = sim.commander
        c.arm()
        c.takeoff()
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 20.0)
        sim.advance(10.0)
        assert math.hypot(*sim.state.position_enu_m[:2]) < 1.0  # holds against a 4 m/s wind with gusts
        assert _height(sim) == pytest.approx(5.0, abs=0.5)


def test_gps_denied_commander_rejects_position_but_flies_velocity() -> None:
    with Simulator(SimConfig(mavlink=None, camera=False, gps=False, params={"MIS_TAKEOFF_ALT": 4.0})) as sim:
        c = sim.commander
        # PX4's mode requirements: Hold needs a global position, so no arming in Hold; take-off
        # (local position only) selects Takeoff mode, and arming there climbs.
        refused = c.arm()
        assert (
            refused.result is CommandResult.TEMPORARILY_REJECTED
            and "Hold needs a global position" in refused.text
        )
        assert c.takeoff().accepted and c.arm().accepted
        _run_until(sim, lambda s: _height(s) > 3.7 and s.commander.landed_state is LandedState.IN_AIR, 15.0)
        sim.advance(3.0)
        # At the top it stays in Takeoff (Hold cannot run), holding the take-off point.
        assert c.mode is Px4Mode.AUTO_TAKEOFF and c.landed_state is LandedState.IN_AIR
        assert _height(sim) == pytest.approx(4.0, abs=0.3) and math.hypot(*sim.state.velocity_enu_m_s) < 0.2
        held = c.set_mode(Px4Mode.AUTO_LOITER)
        assert held.result is CommandResult.TEMPORARILY_REJECTED and "global position" in held.text
        assert c.reposition(40.0, -83.0, 230.0).result is CommandResult.TEMPORARILY_REJECTED
        assert c.return_to_launch().result is CommandResult.TEMPORARILY_REJECTED
        assert not c.offboard_setpoint(
            OffboardSetpoint(position_enu_m=(5.0, 0.0, 4.0)), link_time_s=sim.time_s
        )
        north = OffboardSetpoint(velocity_enu_m_s=(0.0, 1.0, 0.0))
        assert c.offboard_setpoint(north, link_time_s=sim.time_s)
        assert c.set_mode(Px4Mode.OFFBOARD).accepted
        for _ in range(3 * 60):
            c.offboard_setpoint(north, link_time_s=sim.time_s)
            sim.step()
        assert sim.state.velocity_enu_m_s[1] == pytest.approx(1.0, abs=0.1)


def test_lockstep_is_deterministic_for_a_seed() -> None:
    def fly() -> tuple[float, ...]:
        with Simulator(SimConfig(mavlink=None, camera=False, seed=7, params={"MIS_TAKEOFF_ALT": 3.0})) as sim:
            sim.commander.arm()
            sim.commander.takeoff()
            sim.advance(4.0)
            return (*sim.state.position_enu_m, *sim.state.quat_enu_flu_wxyz)

    assert fly() == fly()
