"""Gains set in flight last for the flight (`autopilot.flight_gains`): put back by the
vehicle itself when a failsafe takes over and when it disarms, said and announced; a gain
set on the ground stays."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.flight_gains import FlightGains
from sim.params import SimParams
from tests.autopilot.endpoint_harness import ACCEPTED, M, take_off


def texts(msgs) -> list[str]:
    """STATUSTEXTs, long ones joined from their chunks."""
    out, parts = [], {}
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            out.append(m.text)
            continue
        parts.setdefault(m.id, []).append(m.text)
        if len(m.text) < 50:
            out.append("".join(parts.pop(m.id)))
    return out


def set_param(c, name: str, value: float) -> float:
    c.conn.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    return c.wait("PARAM_VALUE", lambda m: m.param_id == name).param_value


def read_param(c, name: str) -> float:
    c.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    return c.wait("PARAM_VALUE", lambda m: m.param_id == name).param_value


def values(msgs, name: str) -> list[float]:
    return [m.param_value for m in msgs if m.get_type() == "PARAM_VALUE" and m.param_id == name]


def test_nothing_changed_in_flight_puts_nothing_back():
    gains = FlightGains()
    p = SimParams()
    assert gains.restored(p, ended=True) is None  # no flight
    gains.armed(p)
    assert gains.restored(p, ended=False) is None and gains.flying
    assert gains.restored(p, ended=True) is None and not gains.flying


def test_only_the_loops_sections_come_back():
    gains = FlightGains()
    armed_with = SimParams()
    gains.armed(armed_with)
    changed = armed_with.replace(
        controller=dataclasses.replace(armed_with.controller, vel_p=0.4),
        commander=dataclasses.replace(armed_with.commander, takeoff_altitude=5.0),
    )
    back = gains.restored(changed, ended=False)
    assert back is not None and back.controller == armed_with.controller
    assert back.commander == changed.commander  # not a gain: stays as set
    assert gains.flying  # a failsafe: the flight goes on, and so does the record


def test_a_failsafe_puts_back_the_gains_set_in_flight(sim):
    _, c = sim
    take_off(c, 3.0)
    for i in range(10):
        c.position_target(0.0, 0.0, -3.0)
        c.run(0.1)
        if i == 0:
            assert c.set_mode(6).result == ACCEPTED
    assert set_param(c, "HB_VEL_P", 0.42) == pytest.approx(0.42)  # as a gain sweep does
    assert set_param(c, "HB_VEL_TI", 1e4) == pytest.approx(1e4)
    msgs = c.run(2.0)  # the ground station goes silent: offboard lost after 1 s
    said = texts(msgs)
    assert any("offboard setpoints lost" in t for t in said)
    assert "Gains set in flight restored (failsafe): HB_VEL_P, HB_VEL_TI" in said
    assert values(msgs, "HB_VEL_P") == [pytest.approx(0.24)]  # announced
    assert read_param(c, "HB_VEL_P") == pytest.approx(0.24)
    assert read_param(c, "HB_VEL_TI") == pytest.approx(1.25)


def test_a_gain_set_in_flight_is_put_back_at_the_disarm_and_one_set_on_the_ground_stays(sim):
    _, c = sim
    assert set_param(c, "HB_POS_P", 0.8) == pytest.approx(0.8)  # on the ground: kept
    take_off(c, 2.5)
    assert set_param(c, "HB_VEL_P", 0.3) == pytest.approx(0.3)
    assert c.command(M.MAV_CMD_NAV_LAND, *[float("nan")] * 7).result == ACCEPTED
    msgs = c.run(15.0)
    assert c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED == 0
    assert "Gains set in flight restored (flight over): HB_VEL_P" in texts(msgs)
    assert read_param(c, "HB_VEL_P") == pytest.approx(0.24)
    assert read_param(c, "HB_POS_P") == pytest.approx(0.8)
