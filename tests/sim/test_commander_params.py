"""The PX4 parameter table: names, types, INT32 bytewise encoding, validation messages."""

from __future__ import annotations

import struct

import pytest

from uasnav.errors import ConfigError
from uasnav.sim.px4_params import PARAM_SPECS, ParamStore, ParamType, decode_param_value, encode_param_value
from uasnav.sim.simulator import control_limits_from_params


def test_table_has_the_names_clients_read_with_px4_types() -> None:
    specs = {spec.name: spec for spec in PARAM_SPECS}
    for name in ("MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "COM_OF_LOSS_T", "MPC_XY_CRUISE", "GF_MAX_HOR_DIST"):
        assert specs[name].type is ParamType.REAL32
    for name in ("NAV_DLL_ACT", "GF_ACTION", "COM_LOW_BAT_ACT", "COM_OBL_RC_ACT"):
        assert specs[name].type is ParamType.INT32
    assert all(len(name) <= 16 for name in specs)  # PARAM_VALUE.param_id is char[16]
    assert all(spec.min <= spec.default <= spec.max for spec in PARAM_SPECS)


@pytest.mark.parametrize("value", [0, 1, 3, 7, 1310988, -1])
def test_int32_travels_bytewise(value: int) -> None:
    wire = encode_param_value(value, ParamType.INT32)
    assert struct.pack("<f", wire) == struct.pack("<i", value)  # the bits, not the number
    assert decode_param_value(wire, ParamType.INT32) == value
    assert encode_param_value(2.5, ParamType.REAL32) == 2.5


def test_store_validates_with_messages_that_name_the_fix() -> None:
    store = ParamStore({"MIS_TAKEOFF_ALT": 60.0})
    assert store.get("MIS_TAKEOFF_ALT") == 60.0
    with pytest.raises(ConfigError, match=r"MIS_TAKEOFF_ALT=500 out of range \[0, 80\] m"):
        store.set("MIS_TAKEOFF_ALT", 500.0)
    with pytest.raises(ConfigError, match=r"unknown PX4 parameter 'MIS_TAKEOF_ALT'.*MIS_TAKEOFF_ALT"):
        store.get("MIS_TAKEOF_ALT")
    assert store.set("NAV_DLL_ACT", 2.4) == 2.0  # INT32 rounds
    limits = control_limits_from_params(ParamStore({"MPC_XY_VEL_MAX": 8.0}))
    assert limits.max_speed_xy_m_s == 8.0
