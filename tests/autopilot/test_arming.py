"""The arm state machine: every transition it makes, each refusal, and which of the
commander's requests moves it where (a test per transition).

GIVEN an arm state, WHEN a transition or a request asks for another, THEN the state is the
one `TRANSITIONS` allows, and a refused move changes nothing and says why in the log."""

from __future__ import annotations

import logging
from dataclasses import replace

import pytest

from autopilot.arming import TRANSITIONS, ArmState, ArmStateMachine
from autopilot.commander import Commander
from common.mavlink.px4 import Px4Mode
from sim.gains import CommanderParams
from tests.autopilot.conftest import vehicle_state as state

ORIGIN = (31.0, 121.0, 5.0)
DISARMED, ARMED, RELEASED = ArmState.DISARMED, ArmState.ARMED, ArmState.RELEASED


def machine_in(where: ArmState) -> ArmStateMachine:
    m = ArmStateMachine()
    m.state = where
    return m


# -- the machine -----------------------------------------------------------------------


def test_it_starts_disarmed_and_lists_four_moves():
    assert ArmStateMachine().state is DISARMED
    assert set(TRANSITIONS) == {
        (DISARMED, ARMED),
        (RELEASED, ARMED),
        (ARMED, DISARMED),
        (ARMED, RELEASED),
    }


@pytest.mark.parametrize(
    ("start", "to"),
    [(DISARMED, ARMED), (RELEASED, ARMED), (ARMED, DISARMED), (ARMED, RELEASED)],
    ids=["arm", "take over", "disarm", "release"],
)
def test_each_move_it_makes(start, to):
    m = machine_in(start)
    assert m.transition(to, "asked") and m.state is to


@pytest.mark.parametrize(("start", "to"), [(DISARMED, RELEASED), (RELEASED, DISARMED)])
def test_a_move_it_does_not_make_is_refused_and_logged(start, to, caplog):
    m = machine_in(start)
    with caplog.at_level(logging.WARNING, "hummingbird.vehicle"):
        assert not m.transition(to, "because")
    assert m.state is start
    assert f"arm state {start.value} to {to.value} refused (because)" in caplog.text


@pytest.mark.parametrize("where", list(ArmState))
def test_asked_for_the_state_it_is_in_it_stays_without_a_refusal(where, caplog):
    m = machine_in(where)
    with caplog.at_level(logging.WARNING, "hummingbird.vehicle"):
        assert not m.transition(where, "again")
    assert m.state is where and caplog.text == ""


# -- the commander's requests ----------------------------------------------------------


def armed_in_flight() -> Commander:
    c = Commander(CommanderParams(), ORIGIN)
    assert c.arm(state(0.0, landed=True)).ok
    c.update(state(0.1, (0.0, 0.0, 3.0)))
    c.events.clear()
    return c


def texts(c: Commander) -> list[str]:
    out = [e.text for e in c.events]
    c.events.clear()
    return out


def test_an_arm_moves_disarmed_to_armed():
    c = Commander(CommanderParams(), ORIGIN)
    assert c.arm(state(0.0, landed=True)).ok
    assert c.arming.state is ARMED and c.armed and not c.released
    assert texts(c) == ["Armed"]


def test_an_arm_when_armed_is_accepted_and_changes_nothing():
    c = armed_in_flight()
    assert c.arm(state(1.0, (0.0, 0.0, 3.0))).ok  # in the air: no checks, no move
    assert c.arming.state is ARMED and texts(c) == []


def test_a_refused_arm_stays_disarmed():
    c = Commander(CommanderParams(), ORIGIN)
    assert not c.arm(state(0.0, (0.0, 0.0, 3.0))).ok  # not landed
    assert c.arming.state is DISARMED


def test_a_disarm_on_the_ground_moves_armed_to_disarmed():
    c = Commander(CommanderParams(), ORIGIN)
    c.arm(state(0.0, landed=True))
    assert c.disarm(state(1.0, landed=True)).ok
    assert c.arming.state is DISARMED and not c.released


def test_a_disarm_in_the_air_is_refused_and_stays_armed():
    c = armed_in_flight()
    assert not c.disarm(state(1.0, (0.0, 0.0, 3.0))).ok
    assert c.arming.state is ARMED


def test_a_kill_in_flight_moves_armed_to_disarmed():
    c = armed_in_flight()
    assert c.disarm(state(1.0, (0.0, 0.0, 3.0)), force=True).ok
    assert c.arming.state is DISARMED and texts(c)[0] == "Killed in flight: motors off"


def test_a_termination_moves_armed_to_disarmed():
    c = armed_in_flight()
    assert c.terminate().ok
    assert c.arming.state is DISARMED and texts(c)[0] == "Flight termination: motors off"


def test_a_release_to_the_pilot_moves_armed_to_released():
    c = armed_in_flight()
    c.release(state(1.0, (0.0, 0.0, 3.0)), "switch off")  # the motors turn: the pilot flies
    assert c.arming.state is RELEASED and c.released and not c.armed
    assert texts(c)[0] == "Released to the R/C pilot: switch off; arm to take over"


def test_an_arm_that_came_to_nothing_moves_armed_to_released():
    c = Commander(CommanderParams(), ORIGIN)
    c.arm(state(0.0, landed=True))
    c.release(replace(state(0.5, landed=True), armed=False), "motors did not start")
    assert c.arming.state is RELEASED
    assert texts(c) == ["Armed", "Disarmed: motors did not start"]


def test_a_take_over_moves_released_to_armed_and_holds_where_it_is():
    c = armed_in_flight()
    c.release(state(1.0, (0.0, 0.0, 3.0)), "switch off")
    assert c.arm(state(2.0, (1.0, 0.0, 3.0)), force=True).ok
    assert c.arming.state is ARMED and c.mode == Px4Mode.POSCTL
    assert "Armed (forced)" in texts(c)


def test_nothing_to_release_or_disarm_when_released():
    c = armed_in_flight()
    c.release(state(1.0, (0.0, 0.0, 3.0)), "switch off")
    texts(c)
    c.release(state(1.1, (0.0, 0.0, 3.0)), "again")
    assert c.disarm(state(1.2, (0.0, 0.0, 3.0))).ok
    assert c.arming.state is RELEASED and texts(c) == []
