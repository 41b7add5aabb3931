"""The pure failsafe rules, the land detector and mission-upload checks, without a simulator."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uasnav.sim.failsafes import (
    BatteryLevel,
    FailsafeAction,
    FailsafeEngage,
    FailsafeLatches,
    FailsafeStatus,
    FailsafeWarning,
    check_failsafes,
    resolve_action,
)
from uasnav.sim.flight_modes import Px4Mode
from uasnav.sim.land_detector import LANDED_TRIGGER_S, LandDetector, LandEvent
from uasnav.sim.mission_items import MavCmd, MavFrame, MissionItem, deg_e7
from uasnav.sim.mission_progress import MAX_MISSION_ITEMS, check_mission
from uasnav.sim.px4_params import ParamStore
from uasnav.sim.state import VehicleState


def _state(east_m: float = 0.0, up_m: float = 20.0, battery: float = 0.9) -> VehicleState:
    return VehicleState(
        time_s=10.0,
        position_enu_m=(east_m, 0.0, up_m),
        velocity_enu_m_s=(0.0, 0.0, 0.0),
        quat_enu_flu_wxyz=(1.0, 0.0, 0.0, 0.0),
        angular_velocity_flu_rad_s=(0.0, 0.0, 0.0),
        on_ground=False,
        battery_remaining=battery,
    )


def _status(
    mode: Px4Mode = Px4Mode.OFFBOARD, *, gps: bool = True, landed: bool = False, **times: float
) -> FailsafeStatus:
    return FailsafeStatus(
        mode=mode,
        landed=landed,
        gps_enabled=gps,
        link_time_s=times.get("now", 10.0),
        offboard_time_s=times.get("offboard", 9.9),
        gcs_heartbeat_s=times.get("gcs", math.nan),
        home_enu_m=(0.0, 0.0, 0.0),
    )


def test_nothing_happens_while_everything_is_fine() -> None:
    check = check_failsafes(ParamStore(), _status(), _state(), FailsafeLatches())
    assert check.decisions == () and check.latches == FailsafeLatches()


@pytest.mark.parametrize(
    ("com_obl_rc_act", "gps", "expected"),
    [
        (3, True, FailsafeAction.RETURN),
        (3, False, FailsafeAction.LAND),  # no return without GPS
        (4, True, FailsafeAction.LAND),
        (5, True, FailsafeAction.HOLD),
        (6, True, FailsafeAction.LAND),  # terminate lands here
        (7, True, FailsafeAction.LAND),  # disarm in the air lands
    ],
)
def test_offboard_loss_follows_com_obl_rc_act(
    com_obl_rc_act: int, gps: bool, expected: FailsafeAction
) -> None:
    params = ParamStore({"COM_OBL_RC_ACT": com_obl_rc_act})
    stale = _status(gps=gps, offboard=10.0 - params.get("COM_OF_LOSS_T") - 0.1)
    check = check_failsafes(params, stale, _state(), FailsafeLatches())
    assert check.decisions == (FailsafeEngage(expected, "offboard setpoints lost"),)
    fresh = _status(gps=gps, offboard=10.0 - params.get("COM_OF_LOSS_T") + 0.1)
    assert check_failsafes(params, fresh, _state(), FailsafeLatches()).decisions == ()


def test_a_landed_vehicle_may_be_disarmed_by_a_failsafe() -> None:
    assert resolve_action(FailsafeAction.DISARM, gps_enabled=True, landed=True) is FailsafeAction.DISARM
    assert resolve_action(FailsafeAction.DISARM, gps_enabled=True, landed=False) is FailsafeAction.LAND


def test_data_link_loss_acts_once_and_after_an_earlier_land_does_nothing() -> None:
    params = ParamStore({"NAV_DLL_ACT": 2, "COM_OBL_RC_ACT": 4})
    silent = _status(Px4Mode.AUTO_LOITER, gcs=10.0 - params.get("COM_DL_LOSS_T") - 1.0)
    first = check_failsafes(params, silent, _state(), FailsafeLatches())
    assert first.decisions == (FailsafeEngage(FailsafeAction.RETURN, "data link lost"),)
    assert first.latches.link_lost
    assert check_failsafes(params, silent, _state(), first.latches).decisions == ()
    # Offboard loss lands first; the data-link check sees Land and leaves it alone (as PX4).
    both = _status(Px4Mode.OFFBOARD, gcs=silent.gcs_heartbeat_s, offboard=0.0)
    check = check_failsafes(params, both, _state(), FailsafeLatches())
    assert check.decisions == (FailsafeEngage(FailsafeAction.LAND, "offboard setpoints lost"),)
    assert check.latches.link_lost


def test_geofence_acts_once_per_breach_and_warns_with_gf_action_1() -> None:
    params = ParamStore({"GF_MAX_HOR_DIST": 50.0, "GF_ACTION": 3})
    hold = _status(Px4Mode.AUTO_LOITER)
    outside = check_failsafes(params, hold, _state(east_m=60.0), FailsafeLatches())
    assert outside.decisions == (FailsafeEngage(FailsafeAction.RETURN, "geofence violated"),)
    assert check_failsafes(params, hold, _state(east_m=60.0), outside.latches).decisions == ()
    back = check_failsafes(params, hold, _state(east_m=10.0), outside.latches)
    assert not back.latches.geofence_breached
    warn = check_failsafes(
        ParamStore({"GF_MAX_HOR_DIST": 50.0, "GF_ACTION": 1}), hold, _state(60.0), FailsafeLatches()
    )
    assert warn.decisions == (FailsafeWarning("Geofence violated"),)


def test_battery_levels_are_mavlink_charge_states_and_each_acts_once() -> None:
    assert BatteryLevel.LOW == mavlink2.MAV_BATTERY_CHARGE_STATE_LOW
    params = ParamStore({"COM_LOW_BAT_ACT": 3})
    hold = _status(Px4Mode.AUTO_LOITER)
    critical = params.get("BAT_CRIT_THR") - 0.01
    check = check_failsafes(params, hold, _state(battery=critical), FailsafeLatches())
    assert check.decisions == (FailsafeEngage(FailsafeAction.RETURN, f"battery critical ({critical:.0%})"),)
    assert check.latches.battery_level is BatteryLevel.CRITICAL
    assert check_failsafes(params, hold, _state(battery=critical), check.latches).decisions == ()
    low = params.get("BAT_LOW_THR") - 0.01
    warned = check_failsafes(params, hold, _state(battery=low), FailsafeLatches())
    assert warned.decisions == (FailsafeWarning(f"Battery low: {low:.0%} remaining"),)


def test_land_detector_needs_rest_for_its_trigger_time() -> None:
    detector = LandDetector(landed=True)
    assert detector.update(0.4, (0.0, 0.0, 1.0), False, 0.1) is None  # not high enough yet
    assert detector.update(0.6, (0.0, 0.0, 1.0), False, 0.1) is LandEvent.TOOK_OFF
    events = [
        detector.update(0.05, (0.0, 0.0, 0.0), True, 0.1) for _ in range(round(LANDED_TRIGGER_S / 0.1) + 1)
    ]
    assert events[:-2] == [None] * (len(events) - 2) and LandEvent.LANDED in events[-2:]
    assert detector.landed
    moving = LandDetector(landed=False)
    assert all(moving.update(0.05, (1.0, 0.0, 0.0), True, 0.1) is None for _ in range(10))


def _item(
    seq: int, frame: int = MavFrame.GLOBAL_RELATIVE_ALT, lat: float = 40.0, lon: float = -83.0
) -> MissionItem:
    return MissionItem(
        seq, frame, MavCmd.NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, math.nan, deg_e7(lat), deg_e7(lon), 20.0
    )


def test_mission_checks_answer_with_pymavlink_results_and_name_the_item() -> None:
    ok = lambda lat, lon: True  # noqa: E731
    accepted = check_mission([_item(0), _item(1)], ok)
    assert accepted.accepted and accepted.result == mavlink2.MAV_MISSION_ACCEPTED and accepted.item is None
    frame = check_mission([_item(0), _item(1, frame=MavFrame.LOCAL_NED)], ok)
    assert frame.result == mavlink2.MAV_MISSION_UNSUPPORTED_FRAME and frame.item is not None
    assert frame.item.seq == 1
    far = check_mission([_item(0)], lambda lat, lon: False)
    assert far.result == mavlink2.MAV_MISSION_INVALID_PARAM5_X and far.item is not None and not far.accepted
    full = check_mission([_item(i) for i in range(MAX_MISSION_ITEMS + 1)], ok)
    assert full.result == mavlink2.MAV_MISSION_NO_SPACE and full.item is None
