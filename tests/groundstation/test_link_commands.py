"""The link's commands and the parameter protocol: retries when an ACK is lost, IN_PROGRESS,
refusals with the vehicle's reason, no answer, kills (never taken for an arm's ACK, sent
again until the heartbeat says disarmed), a parameter list answered at once. Against a
scripted fake vehicle (`link_fakes`) where the behaviour must be controlled, and against the
simulated vehicle where the real answers matter."""

import math
import threading
import time

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.px4 import Px4Mode
from groundstation.flight.clock import session_clock
from groundstation.link.param_client import ParameterClient
from groundstation.link.vehicle_link import (
    COMMAND_RETRIES,
    COMMAND_TIMEOUT,
    CommandError,
    VehicleLink,
)
from sim.server import InProcessVehicle, ServerConfig
from tests.groundstation.link_fakes import PATIENCE, eventually, fake_link

M = mavlink


@pytest.fixture
def fake():
    with fake_link() as parts:
        yield parts


def test_a_lost_ack_is_retried(fake):
    v, link, _ = fake
    v.drop_commands = 2
    link.arm()
    assert [m.confirmation for m in v.commands] == [0, 1, 2]


def test_a_final_ack_right_behind_in_progress_is_taken(fake):
    """A long command's IN_PROGRESS and its final ACK back to back (the reader can handle
    both before the sender wakes): the final one is not missed and nothing is sent again."""
    v, link, _ = fake
    v.in_progress_first = True
    for _ in range(5):
        ack = link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arm")
        assert ack.result == M.MAV_RESULT_ACCEPTED
    assert [m.confirmation for m in v.commands] == [0] * 5


def test_in_progress_buys_a_long_command_more_time(fake):
    """A final ACK later than the timeout, after an IN_PROGRESS: waited for, not sent again."""
    v, link, _ = fake
    v.in_progress_first, v.final_after = True, 1.5 * COMMAND_TIMEOUT
    ack = link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arm")
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert [m.confirmation for m in v.commands] == [0]


def test_no_answer_is_a_clear_error(fake):
    v, link, _ = fake
    v.drop_commands = 100
    with pytest.raises(CommandError, match="arm: no answer") as info:
        link.arm()
    assert info.value.result is None
    v.hears_all_from(link)
    assert len(v.commands) == 1 + COMMAND_RETRIES  # the first and the retries


def test_a_refusal_carries_the_vehicles_reason(fake):
    v, link, _ = fake
    v.answer = M.MAV_RESULT_TEMPORARILY_REJECTED
    with pytest.raises(CommandError) as info:
        link.arm()
    assert info.value.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert info.value.reason == "Arming denied: testing"
    assert "temporarily rejected (Arming denied: testing)" in str(info.value)


def test_kill_goes_out_without_waiting(fake):
    v, link, _ = fake
    link.kill()
    kills = lambda: [m for m in v.commands if m.command == M.MAV_CMD_COMPONENT_ARM_DISARM]  # noqa: E731
    eventually(lambda: len(kills()) == 3, "three kills")
    assert all(m.param1 == 0 and m.param2 == 21196 for m in kills())


def test_an_arm_waiting_when_a_kill_goes_out_fails_and_is_never_sent_again(fake):
    # the ARM's ACK is lost; the operator kills: the kill's ACK (the same command) must not
    # pass for the arm's, and the arm must not be retried after the kill
    v, link, _ = fake
    v.drop_commands = 1
    failed = []

    def arm():
        with pytest.raises(CommandError, match="a kill was sent meanwhile"):
            link.arm()
        failed.append(True)

    t = threading.Thread(target=arm)
    t.start()
    eventually(lambda: v.commands, "the ARM")
    link.kill()
    t.join(PATIENCE)
    assert failed  # the arm has returned: whatever it sent is on its way
    v.hears_all_from(link)
    assert [m.param1 for m in v.commands] == [1, 0, 0, 0]
    assert link.telemetry.armed_at_enu is None  # no home taken: not armed


def test_a_kill_is_sent_again_until_the_heartbeat_says_disarmed(fake):
    v, link, _ = fake
    v.armed = True
    eventually(lambda: link.telemetry.armed, "armed in the heartbeat")
    v.drop_commands = 3  # a dropout swallows the first three copies
    link.kill()
    assert link.confirm_kill()
    v.hears_all_from(link)
    # the three lost, then sent again (once more, if the heartbeat came late under load)
    assert not link.telemetry.armed and len(v.commands) in (6, 9)


def test_against_the_simulated_vehicle():
    with InProcessVehicle(ServerConfig(speed=math.inf)) as vehicle:
        link = VehicleLink(vehicle.url)
        try:
            link.wait_connected(30)
            clock = session_clock(link, math.inf)
            params = ParameterClient(link)
            clock.sleep_until(2.0)
            assert params.get("HB_VEL_P") == pytest.approx(0.24)
            assert params.set("HB_POS_P", 0.6) == pytest.approx(0.6)
            with pytest.raises(CommandError, match=r"must be > 0 and <= 51\.2"):
                params.set("MPC_TILTMAX_AIR", 80.0)
            with pytest.raises(CommandError, match="Offboard is currently not available"):
                link.set_mode(Px4Mode.OFFBOARD)
            assert params.get("COM_OBL_RC_ACT") == 4
            link.arm()
            clock.sleep_until(3.2)
            assert link.telemetry.armed
        finally:
            link.close()


class InstantParameters:
    """A link to a vehicle that answers a parameter list before `send` returns (a fast
    vehicle, on loopback, while the sender's thread waits for the GIL)."""

    def __init__(self, count: int) -> None:
        self.count = count
        self.requests = 0
        self._waiters: list[tuple[object, threading.Event, list]] = []

    def vehicle_id(self) -> tuple[int, int]:
        return 1, 1

    def wall(self) -> float:
        return time.monotonic()

    def expect(self, match):
        waiter = (match, threading.Event(), [])
        self._waiters.append(waiter)
        return waiter

    def wait(self, waiter, timeout: float):
        if waiter in self._waiters and not waiter[1].wait(timeout):
            self._waiters.remove(waiter)
            return None
        return waiter[2][0] if waiter[2] else None

    def send(self, msg) -> None:
        if msg.get_type() != "PARAM_REQUEST_LIST":
            return
        self.requests += 1
        for i in range(self.count):
            value = M.MAVLink_param_value_message(
                f"P{i}".encode(), float(i), M.MAV_PARAM_TYPE_REAL32, self.count, i
            )
            for waiter in list(self._waiters):
                if waiter[0](value):
                    waiter[2].append(value)
                    waiter[1].set()
                    self._waiters.remove(waiter)


def test_a_parameter_list_answered_at_once_is_taken_whole_from_one_request():
    link = InstantParameters(26)
    params = ParameterClient(link)  # duck-typed: the calls get_all makes, no more
    values = params.get_all(timeout=3.0)
    assert values == {f"P{i}": float(i) for i in range(26)}
    assert link.requests == 1 and params.retries == 0
