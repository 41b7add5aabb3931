"""PX4's mode requirements without a global position, and its data-link-loss failsafe (issue 11, #3, #12).

Facts from PX4's commander (``ModeUtil/mode_requirements.cpp``, ``failsafe/framework.cpp``,
``failsafe/failsafe.cpp``, ``Commander.cpp``): Hold, Return and Mission need a global position,
Takeoff and Land a local one; a switch while armed needs the mode's requirements, arming too, a
switch while disarmed is always allowed; ``NAV_TAKEOFF`` only selects Takeoff (arming then
climbs); after take-off PX4 switches to Hold only if Hold can run; a failsafe falls back Hold ->
Return -> Land; the data-link loss counts GCS heartbeats, acts armed, not while landing, and not
in the modes ``COM_DLL_EXCEPT`` excepts.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from uasnav.sim.failsafes import FailsafeAction, resolve_action
from uasnav.sim.flight_modes import CommandResult, LandedState, Px4Mode
from uasnav.sim.mode_requirements import Estimates, Needs, can_run, missing
from uasnav.sim.simulator import SimConfig, Simulator

GPS_DENIED = Estimates.of_vehicle(gps_enabled=False)
WITH_GPS = Estimates.of_vehicle(gps_enabled=True)


def test_the_requirement_table_follows_px4_for_a_multicopter() -> None:
    for mode in (Px4Mode.AUTO_LOITER, Px4Mode.AUTO_RTL, Px4Mode.AUTO_MISSION):
        assert Needs.GLOBAL_POSITION in missing(mode, GPS_DENIED)
        assert can_run(mode, WITH_GPS)
    assert Needs.HOME_POSITION in missing(Px4Mode.AUTO_RTL, GPS_DENIED)
    for mode in (Px4Mode.AUTO_TAKEOFF, Px4Mode.AUTO_LAND, Px4Mode.OFFBOARD, Px4Mode.POSCTL, Px4Mode.ALTCTL):
        assert can_run(mode, GPS_DENIED), mode


def test_failsafe_actions_fall_back_hold_return_land() -> None:
    for action in (FailsafeAction.HOLD, FailsafeAction.RETURN, FailsafeAction.LAND):
        assert resolve_action(action, gps_enabled=True, landed=False) is action
        assert resolve_action(action, gps_enabled=False, landed=False) is FailsafeAction.LAND
    assert resolve_action(FailsafeAction.DISARM, gps_enabled=True, landed=False) is FailsafeAction.LAND
    assert resolve_action(FailsafeAction.DISARM, gps_enabled=False, landed=True) is FailsafeAction.DISARM


@contextmanager
def _vehicle(*, gps: bool, **params: float) -> Iterator[Simulator]:
    config = SimConfig(mavlink=None, camera=False, gps=gps, params={"MIS_TAKEOFF_ALT": 4.0, **params})
    with Simulator(config) as sim:
        yield sim


def _run_until(sim: Simulator, done, limit_s: float) -> float:  # type: ignore[no-untyped-def]
    start = sim.time_s
    while not done(sim):
        assert sim.time_s - start < limit_s, "condition not reached in simulated time"
        sim.step()
    return sim.time_s - start


def _height(sim: Simulator) -> float:
    return sim.state.position_enu_m[2] - sim.commander.home_enu_m[2]


def test_a_gps_denied_vehicle_arms_in_takeoff_and_holds_there_at_the_top() -> None:
    with _vehicle(gps=False) as sim:
        c = sim.commander
        assert c.mode is Px4Mode.AUTO_LOITER and c.set_mode(Px4Mode.AUTO_LOITER).accepted
        assert c.arm().result is CommandResult.TEMPORARILY_REJECTED, (
            "no arming in Hold without a global position"
        )
        assert c.set_mode(Px4Mode.AUTO_RTL).accepted, "disarmed: every switch is allowed (PX4)"
        assert c.set_mode(Px4Mode.AUTO_LOITER).accepted
        assert c.takeoff().accepted and c.mode is Px4Mode.AUTO_TAKEOFF and not c.armed
        assert c.arm().accepted
        _run_until(sim, lambda s: s.commander.landed_state is LandedState.IN_AIR, 20.0)
        sim.advance(4.0)
        assert c.mode is Px4Mode.AUTO_TAKEOFF and _height(sim) == pytest.approx(4.0, abs=0.3)
        assert math.hypot(*sim.state.velocity_enu_m_s) < 0.2, "it holds at the top"
        for mode in (Px4Mode.AUTO_LOITER, Px4Mode.AUTO_RTL):
            outcome = c.set_mode(mode)
            assert outcome.result is CommandResult.TEMPORARILY_REJECTED and "global position" in outcome.text
        assert c.land().accepted
        _run_until(sim, lambda s: not s.commander.armed, 30.0)


def test_with_gps_take_off_ends_in_hold() -> None:
    with _vehicle(gps=True) as sim:
        c = sim.commander
        assert c.takeoff().accepted and c.arm().accepted  # PX4's order works with GPS too
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 20.0)
        assert _height(sim) == pytest.approx(4.0, abs=0.4)
        assert c.landed_state is LandedState.IN_AIR


def _fly_to_the_top(sim: Simulator) -> None:
    c = sim.commander
    assert c.takeoff().accepted and c.arm().accepted
    _run_until(sim, lambda s: s.commander.landed_state is LandedState.IN_AIR and _height(s) > 3.6, 20.0)


def _heartbeats_then_silence(sim: Simulator, seconds: float) -> None:
    for _ in range(round(seconds * sim.config.control_rate_hz)):
        sim.commander.note_gcs_heartbeat(link_time_s=sim.time_s)
        sim.step()


def test_a_gps_denied_hold_failsafe_lands() -> None:
    """Offboard loss with COM_OBL_RC_ACT=5 (Hold): Hold cannot run without GPS, PX4 falls back to Land."""
    from uasnav.sim.commander import OffboardSetpoint

    with _vehicle(gps=False, COM_OBL_RC_ACT=5, COM_OF_LOSS_T=1.0) as sim:
        c = sim.commander
        _fly_to_the_top(sim)
        hover = OffboardSetpoint(velocity_enu_m_s=(0.0, 0.0, 0.0))
        for _ in range(30):
            c.offboard_setpoint(hover, link_time_s=sim.time_s)
            sim.step()
        assert c.set_mode(Px4Mode.OFFBOARD).accepted
        _run_until(sim, lambda s: s.commander.mode is not Px4Mode.OFFBOARD, 3.0)
        assert c.mode is Px4Mode.AUTO_LAND and "offboard" in (c.failsafe or "")


def test_the_data_link_loss_failsafe_lands_a_vehicle_nobody_commands() -> None:
    """An agent that dies before offboard starts: the vehicle holds in Takeoff, then lands."""
    with _vehicle(gps=False, NAV_DLL_ACT=3, COM_DL_LOSS_T=10.0) as sim:
        c = sim.commander
        _fly_to_the_top(sim)
        sim.advance(12.0)
        assert c.mode is Px4Mode.AUTO_TAKEOFF, "no ground station was ever heard: nothing was lost"
        _heartbeats_then_silence(sim, 2.0)
        took = _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LAND, 15.0)
        assert took == pytest.approx(10.0, abs=0.5) and c.failsafe == "data link lost"
        _run_until(sim, lambda s: not s.commander.armed, 40.0)


@pytest.mark.parametrize(
    ("mask", "mode", "acts"),
    [
        (0, Px4Mode.AUTO_LOITER, True),
        (2, Px4Mode.AUTO_LOITER, False),
        (4, Px4Mode.OFFBOARD, False),
        (2, Px4Mode.OFFBOARD, True),
    ],
    ids=["hold", "hold-excepted", "offboard-excepted", "offboard-not-excepted"],
)
def test_com_dll_except_excepts_its_modes(mask: int, mode: Px4Mode, acts: bool) -> None:
    from uasnav.sim.commander import OffboardSetpoint

    with _vehicle(gps=True, NAV_DLL_ACT=3, COM_DL_LOSS_T=5.0, COM_DLL_EXCEPT=mask) as sim:
        c = sim.commander
        _fly_to_the_top(sim)
        _run_until(sim, lambda s: s.commander.mode is Px4Mode.AUTO_LOITER, 10.0)
        hover = OffboardSetpoint(velocity_enu_m_s=(0.0, 0.0, 0.0))
        if mode is Px4Mode.OFFBOARD:
            c.offboard_setpoint(hover, link_time_s=sim.time_s)
            assert c.set_mode(Px4Mode.OFFBOARD).accepted
        c.note_gcs_heartbeat(link_time_s=sim.time_s)  # a ground station was heard, then went silent
        for _ in range(round(8.0 * sim.config.control_rate_hz)):
            if mode is Px4Mode.OFFBOARD:
                c.offboard_setpoint(hover, link_time_s=sim.time_s)  # the setpoints go on
            sim.step()
        assert (c.mode is Px4Mode.AUTO_LAND) is acts, c.mode


def test_only_ground_station_heartbeats_keep_the_data_link() -> None:
    """PX4 counts MAV_TYPE_GCS heartbeats (MAVSDK, QGroundControl, MAVProxy send those), not a companion's."""
    from pymavlink.dialects.v20 import common as mavlink2

    from uasnav.sim.mavlink_endpoint import MavlinkConfig

    config = SimConfig(
        camera=False, mavlink=MavlinkConfig(api_local_port=0, api_remote_port=0, gcs_enabled=False)
    )
    with Simulator(config) as sim:
        assert sim.endpoint is not None
        mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        seen = []
        real = sim.commander.note_gcs_heartbeat
        sim.commander.note_gcs_heartbeat = lambda **kw: seen.append(kw)  # type: ignore[method-assign]
        try:
            for kind in (mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_TYPE_GCS):
                packed = mav.heartbeat_encode(kind, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav)
                message = mavlink2.MAVLink(None).decode(bytearray(packed))
                sim.endpoint._handle(sim.endpoint._links[0], message, ("127.0.0.1", 9))  # type: ignore[attr-defined]
        finally:
            sim.commander.note_gcs_heartbeat = real  # type: ignore[method-assign]
        assert len(seen) == 1


def test_missions_set_the_data_link_loss_failsafe(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from uasnav.missions.sim_process import mission_params
    from uasnav.missions.spec import resolve_mission

    gps_denied = mission_params(resolve_mission("residential-block"))
    assert gps_denied["NAV_DLL_ACT"] == 3 and gps_denied["COM_OBL_RC_ACT"] == 4  # land, land
    assert gps_denied["COM_DL_LOSS_T"] == 10.0
    with_gps = mission_params(resolve_mission("residential-block", ["sim.gps=true", "failsafe=return"]))
    assert with_gps["NAV_DLL_ACT"] == 2 and with_gps["COM_OBL_RC_ACT"] == 3  # return, return
    mine = mission_params(resolve_mission("residential-block", ["sim.params={NAV_DLL_ACT: 1}"]))
    assert mine["NAV_DLL_ACT"] == 1 and mine["COM_OBL_RC_ACT"] == 4, "sim.params overrides, the rest stays"
