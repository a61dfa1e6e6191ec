"""Who flies the vehicle: each transition `Ownership.update` allows, every one it refuses,
and what the endpoint hears of them."""

from __future__ import annotations

import logging
import threading

import pytest

from bridge.ownership import Event, Owner, Ownership

RAMP = (10.0, 1300.0)
REACHED_BY = {
    Owner.PILOT: [],
    Owner.STARTING: [Event.START],
    Owner.BRIDGE: [Event.START, Event.STARTED],
    Owner.TAKING_OVER: [Event.TAKE_OVER],
    Owner.LETTING_GO: [Event.START, Event.STARTED, Event.HANDS_OFF],
}
"""A way to each state from the start, by allowed events only."""

ALLOWED = [
    (Owner.PILOT, Event.START, Owner.STARTING),
    (Owner.PILOT, Event.TAKE_OVER, Owner.TAKING_OVER),
    (Owner.PILOT, Event.START_FAILED, Owner.PILOT),
    (Owner.PILOT, Event.HANDS_OFF, Owner.PILOT),
    (Owner.PILOT, Event.LET_GO, Owner.PILOT),
    (Owner.PILOT, Event.DISARM, Owner.PILOT),
    (Owner.PILOT, Event.RELEASE, Owner.PILOT),
    (Owner.STARTING, Event.STARTED, Owner.BRIDGE),
    (Owner.STARTING, Event.START_FAILED, Owner.PILOT),
    (Owner.STARTING, Event.HANDS_OFF, Owner.LETTING_GO),
    (Owner.STARTING, Event.LET_GO, Owner.PILOT),
    (Owner.STARTING, Event.DISARM, Owner.PILOT),
    (Owner.STARTING, Event.RELEASE, Owner.PILOT),
    (Owner.BRIDGE, Event.HANDS_OFF, Owner.LETTING_GO),
    (Owner.BRIDGE, Event.LET_GO, Owner.PILOT),
    (Owner.BRIDGE, Event.DISARM, Owner.PILOT),
    (Owner.BRIDGE, Event.RELEASE, Owner.PILOT),
    (Owner.TAKING_OVER, Event.RAMPED, Owner.BRIDGE),
    (Owner.TAKING_OVER, Event.HANDS_OFF, Owner.LETTING_GO),
    (Owner.TAKING_OVER, Event.LET_GO, Owner.PILOT),
    (Owner.TAKING_OVER, Event.DISARM, Owner.PILOT),
    (Owner.TAKING_OVER, Event.RELEASE, Owner.PILOT),
    (Owner.LETTING_GO, Event.HANDED_OVER, Owner.PILOT),
    (Owner.LETTING_GO, Event.RAMPED, Owner.LETTING_GO),
    (Owner.LETTING_GO, Event.HANDS_OFF, Owner.LETTING_GO),
    (Owner.LETTING_GO, Event.LET_GO, Owner.PILOT),
    (Owner.LETTING_GO, Event.DISARM, Owner.PILOT),
    (Owner.LETTING_GO, Event.RELEASE, Owner.PILOT),
]
REFUSED = [
    (state, event)
    for state in Owner
    for event in Event
    if not any(a == state and e == event for a, e, _ in ALLOWED)
]


def in_state(state: Owner) -> Ownership:
    own = Ownership()
    for event in REACHED_BY[state]:
        assert own.update(event, "why", ramp=RAMP if event is Event.TAKE_OVER else None)
    assert own.state is state
    own.take_reason()
    return own


@pytest.mark.parametrize(("state", "event", "after"), ALLOWED, ids=lambda v: v.name)
def test_an_allowed_event_leads_where_it_should(state, event, after):
    own = in_state(state)
    assert own.update(event, "a reason", ramp=RAMP if event is Event.TAKE_OVER else None)
    assert own.state is after


@pytest.mark.parametrize(("state", "event"), REFUSED, ids=lambda v: v.name)
def test_any_other_event_is_refused_and_logged(state, event, caplog):
    own = in_state(state)
    with caplog.at_level(logging.WARNING, "hummingbird.bridge"):
        assert not own.update(event, "a reason", ramp=RAMP)
    assert own.state is state
    assert f"{event.name} refused in {state.name}" in caplog.text
    assert own.take_reason() is None


def test_the_states_the_bridge_flies_in():
    flies = {s for s in Owner if in_state(s).commanding}
    assert flies == {Owner.BRIDGE, Owner.TAKING_OVER, Owner.LETTING_GO}
    assert {s for s in Owner if in_state(s).ours} == set(Owner) - {Owner.PILOT}


def test_a_failed_check_refuses_the_arm_and_the_endpoint_hears_it_once():
    own = Ownership()
    assert not own.update(Event.START, problem="R/C serial switch off")
    assert own.state is Owner.PILOT
    assert own.take_reason() == "R/C serial switch off"
    assert own.take_reason() is None
    assert not own.update(Event.TAKE_OVER, problem="no position", ramp=RAMP)
    assert own.state is Owner.PILOT and own.ramp is None
    assert own.take_reason() == "no position"


@pytest.mark.parametrize("state", [Owner.STARTING, Owner.BRIDGE, Owner.TAKING_OVER])
def test_letting_go_of_a_vehicle_the_bridge_had_tells_the_endpoint(state, caplog):
    own = in_state(state)
    with caplog.at_level(logging.WARNING, "hummingbird.bridge"):
        own.update(Event.LET_GO, "the motors stopped")
    assert "released to the R/C: the motors stopped" in caplog.text
    assert own.take_reason() == "the motors stopped" and own.take_reason() is None


def test_the_pilots_vehicle_has_nothing_to_let_go_of():
    own = Ownership()
    own.update(Event.LET_GO, "serial link to the LLP lost")
    own.update(Event.HANDS_OFF, "the bridge is stopping")
    assert own.state is Owner.PILOT and own.take_reason() is None


@pytest.mark.parametrize("event", [Event.DISARM, Event.RELEASE, Event.START_FAILED])
def test_the_endpoints_own_change_is_not_told_back(event):
    own = in_state(Owner.STARTING)
    own.update(event)
    assert own.state is Owner.PILOT and own.take_reason() is None


def test_a_hands_off_is_handed_over_with_its_own_reason():
    own = in_state(Owner.BRIDGE)
    own.update(Event.HANDS_OFF, "the loop stalled (0.21 s)")
    own.update(Event.HANDS_OFF, "the loop stalled (0.26 s)")  # the watchdog, again
    assert own.take_reason() is None  # not yet: the cycle has not begun
    own.update(Event.HANDED_OVER)
    assert own.state is Owner.PILOT
    assert own.take_reason() == "the loop stalled (0.26 s)"


def test_a_reason_found_after_a_hands_off_is_the_one_told():
    own = in_state(Owner.LETTING_GO)
    own.update(Event.LET_GO, "the motors stopped")
    assert own.take_reason() == "the motors stopped"
    assert not own.update(Event.HANDED_OVER) and own.take_reason() is None


def test_the_take_over_ramp_lasts_until_it_is_done_or_the_bridge_lets_go():
    own = in_state(Owner.TAKING_OVER)
    assert own.ramp == RAMP
    own.update(Event.HANDS_OFF, "stalled")
    assert own.ramp == RAMP  # the cycle under way still ramps
    own.update(Event.RAMPED)
    assert own.state is Owner.LETTING_GO and own.ramp is None
    own = in_state(Owner.TAKING_OVER)
    own.update(Event.RAMPED)
    assert own.state is Owner.BRIDGE and own.ramp is None
    for event in (Event.LET_GO, Event.DISARM, Event.RELEASE):
        own = in_state(Owner.TAKING_OVER)
        own.update(event, "why")
        assert own.ramp is None


def test_a_hands_off_from_another_thread_is_one_update():
    own = in_state(Owner.BRIDGE)
    threads = [
        threading.Thread(target=own.update, args=(Event.HANDS_OFF, f"stalled {k}"))
        for k in range(8)
    ]
    for t in threads:
        t.start()
    own.update(Event.LET_GO, "the motors stopped")
    for t in threads:
        t.join()
    own.update(Event.HANDED_OVER)
    assert own.state is Owner.PILOT
    assert own.take_reason() in {"the motors stopped", *(f"stalled {k}" for k in range(8))}
