"""The console's modes: every step of the transition table taken, every other refused, and
the conditional step that goes back only if nothing changed meanwhile."""

from __future__ import annotations

import itertools

import pytest

from groundstation.console.modes import TRANSITIONS, Mode, ModeMachine


def machine_in(mode: Mode) -> ModeMachine:
    m = ModeMachine()
    m._mode = mode  # GIVEN: a console in `mode` (as a run of allowed steps would leave it)
    return m


def test_a_console_begins_disconnected():
    assert ModeMachine().mode == Mode.DISCONNECTED


@pytest.mark.parametrize(("old", "new"), list(itertools.product(Mode, Mode)))
def test_each_step_is_taken_exactly_when_the_table_allows_it(old, new):
    m = machine_in(old)
    left = m.transition(new, "test")
    if new in TRANSITIONS[old]:
        assert left == old and m.mode == new
    else:
        assert left is None and m.mode == old


def test_closed_is_the_end_and_every_mode_reaches_it():
    assert TRANSITIONS[Mode.CLOSED] == frozenset()
    assert all(Mode.CLOSED in TRANSITIONS[m] for m in Mode if m != Mode.CLOSED)


def test_no_trajectory_starts_while_landing_or_returning_nor_a_mission_in_flight():
    for mode in (Mode.LANDING, Mode.RETURNING):
        m = machine_in(mode)
        assert Mode.MISSION not in TRANSITIONS[mode]
        assert m.transition(Mode.TRAJECTORY, "refused land, put back") == mode
    assert Mode.TRAJECTORY not in TRANSITIONS[Mode.MISSION]
    assert Mode.MISSION not in TRANSITIONS[Mode.TRAJECTORY]


def test_a_step_back_is_taken_only_from_the_mode_it_expects():
    # a hold refused goes back to the trajectory, unless a land was asked for meanwhile
    m = machine_in(Mode.TRAJECTORY)
    before = m.transition(Mode.LEAVING, "hold")
    assert before == Mode.TRAJECTORY
    assert m.transition(Mode.LANDING, "land") == Mode.LEAVING
    assert m.transition(before, "hold refused", when=(Mode.LEAVING,)) is None
    assert m.mode == Mode.LANDING
    assert m.transition(Mode.TRAJECTORY, "land refused", when=(Mode.LANDING,)) == Mode.LANDING
    assert m.mode == Mode.TRAJECTORY
