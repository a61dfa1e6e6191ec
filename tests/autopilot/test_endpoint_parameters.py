"""The parameter protocol through the endpoint, in lockstep: the full list, reads by name
and index, sets that take effect or are refused (out of range, loosening a limit in the air),
and integers sent bytewise."""

import struct

import pytest

from common.mavlink.param_codec import decode_value, encode_value
from tests.autopilot.endpoint_harness import M, statustexts, take_off


def test_parameter_list_is_complete_and_indexed(sim):
    _, c = sim
    c.conn.mav.param_request_list_send(1, 0)
    first = c.wait("PARAM_VALUE")
    seen = {first.param_index: first}
    while len(seen) < first.param_count:
        m = c.wait("PARAM_VALUE")
        seen[m.param_index] = m
    assert sorted(seen) == list(range(first.param_count))
    names = {m.param_id for m in seen.values()}
    for name in (
        "COM_OF_LOSS_T",
        "COM_OBL_RC_ACT",
        "MIS_TAKEOFF_ALT",
        "RTL_RETURN_ALT",
        "SYS_AUTOSTART",
        "HB_RATE_P",
        "HB_ATT_P",
        "HB_VEL_P",
        "HB_VEL_TI",
        "HB_VEL_TD",
        "HB_POS_P",
        "HB_POS_TI",
        "HB_POS_TD",
        "HB_ALT_C1",
        "HB_ALT_K1",
        "HB_ALT_EPS",
        "HB_ALT_PHI",
        "MPC_TILTMAX_AIR",
        "COM_FAIL_ACT_T",
    ):
        assert name in names, name
    values = {m.param_id: m for m in seen.values()}
    assert values["HB_VEL_P"].param_value == pytest.approx(0.24)
    assert values["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
    rc = values["COM_OBL_RC_ACT"]
    assert rc.param_type == M.MAV_PARAM_TYPE_INT32
    assert decode_value(rc.param_value, rc.param_type) == 4  # bytewise, not 4.0


def test_parameter_read_by_name_and_by_index(sim):
    _, c = sim
    c.conn.mav.param_request_read_send(1, 1, b"HB_POS_P", -1)
    m = c.wait("PARAM_VALUE")
    assert m.param_id == "HB_POS_P" and m.param_value == pytest.approx(0.7)
    c.conn.mav.param_request_read_send(1, 1, b"", m.param_index)
    assert c.wait("PARAM_VALUE").param_id == "HB_POS_P"
    c.conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    c.run(0.5)
    assert not [x for x in c.drain() if x.get_type() == "PARAM_VALUE"]


def test_parameter_set_takes_effect_and_out_of_range_is_refused(sim):
    vehicle, c = sim
    c.conn.mav.param_set_send(1, 1, b"HB_POS_P", 0.5, M.MAV_PARAM_TYPE_REAL32)
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "HB_POS_P")
    assert m.param_value == pytest.approx(0.5)
    assert vehicle.server.vehicle.params.controller.pos_p == 0.5
    c.conn.mav.param_set_send(1, 1, b"MPC_TILTMAX_AIR", 80.0, M.MAV_PARAM_TYPE_REAL32)
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_TILTMAX_AIR")
    assert m.param_value == pytest.approx(35.0)  # the old value, echoed
    c.run(0.1)
    assert any("MPC_TILTMAX_AIR" in t for t in statustexts(c))
    c.conn.mav.param_set_send(
        1, 1, b"COM_OBL_RC_ACT", encode_value(5, M.MAV_PARAM_TYPE_INT32), M.MAV_PARAM_TYPE_INT32
    )
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert decode_value(m.param_value, m.param_type) == 5
    c.conn.mav.param_set_send(1, 1, b"SYS_AUTOSTART", encode_value(1, 6), 6)
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "SYS_AUTOSTART")
    assert decode_value(m.param_value, m.param_type) == 4001  # read-only


def test_int_parameters_travel_bytewise():
    for v in (-1, -2, 0, 4001, 0x7FC00001):
        assert decode_value(encode_value(v, 6), 6) == v
    assert struct.pack("<f", encode_value(3, 6)) == struct.pack("<i", 3)


def test_no_parameter_loosens_the_fence_or_the_tilt_limit_in_the_air(sim):
    vehicle, c = sim
    take_off(c, 2.5)

    def set_(name: bytes, value: float) -> float:
        c.conn.mav.param_set_send(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32)
        return c.wait("PARAM_VALUE", lambda m: m.param_id == name.decode()).param_value

    assert set_(b"GF_MAX_HOR_DIST", 0.0) == pytest.approx(100.0)  # off: refused
    assert set_(b"GF_MAX_HOR_DIST", 500.0) == pytest.approx(100.0)  # wider: refused
    assert set_(b"GF_MAX_VER_DIST", 0.0) == pytest.approx(30.0)
    assert set_(b"MPC_TILTMAX_AIR", 45.0) == pytest.approx(35.0)
    c.run(0.1)
    assert "Parameter GF_MAX_HOR_DIST 500: armed, not loosened" in statustexts(c)
    assert set_(b"GF_MAX_VER_DIST", 30.0) == pytest.approx(30.0)  # the same: taken
    assert set_(b"GF_MAX_HOR_DIST", 50.0) == pytest.approx(50.0)  # tighter: taken
    assert set_(b"MPC_TILTMAX_AIR", 30.0) == pytest.approx(30.0)
    assert vehicle.server.vehicle.params.commander.geofence_radius == 50.0
