"""The ground station's link: discovery, its heartbeat, commands with retries and reasons,
link loss and recovery, packet loss and latency, reconnection, bad URLs. Against a scripted
fake vehicle (raw pymavlink) where the behaviour must be controlled, and against the
simulated vehicle where the real answers matter. The link's wall clock is the test's
(`FakeWall`): what the link does on time (its heartbeat, TIMESYNC, declaring the link lost)
happens when the test moves the clock, and moving it returns once the link has looked at the
new time. The tests wait for messages, never for time; that something did not happen is
read after a mark sent behind it has arrived (one socket to another on loopback keeps the
order)."""

import math
import queue
import socket
import threading
import time
from collections.abc import Callable

import pytest

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.impair import parse_impairment
from common.mavlink.px4 import Px4Mode
from groundstation.flight.clock import session_clock
from groundstation.link.param_client import ParameterClient
from groundstation.link.vehicle_link import (
    COMMAND_RETRIES,
    COMMAND_TIMEOUT,
    HEARTBEAT_TIMEOUT,
    CommandError,
    LinkError,
    LinkState,
    VehicleLink,
)
from sim.server import InProcessVehicle, ServerConfig

M = mavlink
PATIENCE = 5.0
"""[s of real time] The longest a message may take on loopback before a test fails."""
JUST = 1e-6
"""[s of wall time] Just short of a moment the link acts at."""


class FakeWall:
    """Monotonic seconds that move only when the test says. Once `drive` has given it the
    link, moving it returns only when the link's housekeeping (its heartbeat, TIMESYNC and
    loss check, the link's work on the wall clock) has run at the new time."""

    def __init__(self) -> None:
        self.t = 1000.0
        self._driven = False
        self._passes = 0
        self._passed = threading.Condition()

    def __call__(self) -> float:
        return self.t

    def drive(self, link: VehicleLink) -> None:
        """Count `link`'s housekeeping passes, so that moving the clock can wait for one."""
        housekeeping = link._housekeeping

        def counted() -> None:
            housekeeping()
            with self._passed:
                self._passes += 1
                self._passed.notify_all()

        link._housekeeping = counted
        self._driven = True

    def to(self, t: float) -> None:
        """Move to `t`."""
        self.t = t
        if not self._driven:
            return
        with self._passed:
            # the pass under way may have read the clock before it moved: the one after it
            # is the first sure to see the new time, and done once counted
            target = self._passes + 2
            if not self._passed.wait_for(lambda: self._passes >= target, PATIENCE):
                raise AssertionError(f"the link's housekeeping did not run within {PATIENCE} s")

    def advance(self, seconds: float) -> None:
        """Move `seconds` on."""
        self.to(self.t + seconds)


def eventually(condition, what: str, patience: float = PATIENCE) -> None:
    """Wait (real time) for something the link or the vehicle does on a message."""
    end = time.monotonic() + patience
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {patience:g} s")
        time.sleep(0.005)


class FakeVehicle:
    """A PX4-looking vehicle on a UDP port whose behaviour the test scripts. What it sends
    other than its heartbeat and answers goes out from its own thread (`soon`), in order
    with them."""

    def __init__(self):
        self.conn = mavutil.mavlink_connection(
            "udpin:127.0.0.1:0", source_system=1, source_component=1
        )
        self.url = f"udpout:127.0.0.1:{self.conn.port.getsockname()[1]}"
        self.beating = True
        self.beat_period = 0.1
        self.armed = False  # as the heartbeat says; ARM_DISARM commands answered change it
        self.drop_commands = 0  # ignore this many COMMAND_LONGs before answering
        self.answer = M.MAV_RESULT_ACCEPTED
        self.in_progress_first = False  # an IN_PROGRESS ACK just before the final one
        self.final_after = 0.0  # [s] between the IN_PROGRESS and the final ACK
        self.seq_jumps = 0  # skip this many sequence numbers once
        self.answer_timesync = threading.Event()  # reply to a TIMESYNC only when set
        self.answer_timesync.set()
        self.gcs_heartbeats = []
        self.timesyncs = []
        self.commands = []
        self.marks: list[int] = []  # the marks heard from the link
        self._marks = 0
        self._soon: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        next_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.beating and now >= next_beat and self.conn.mav is not None:
                next_beat = now + self.beat_period
                self._beat()
            while not self._soon.empty():
                self._soon.get()()
            m = self.conn.recv_match(blocking=True, timeout=0.01)
            if m is not None:
                self._take(m)

    def _beat(self):
        if self.seq_jumps:
            self.conn.mav.seq = (self.conn.mav.seq + self.seq_jumps) % 256
            self.seq_jumps = 0
        self.conn.mav.heartbeat_send(
            M.MAV_TYPE_QUADROTOR,
            M.MAV_AUTOPILOT_PX4,
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | (M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0),
            Px4Mode.POSCTL.custom_mode,
            M.MAV_STATE_STANDBY,
        )

    def _take(self, m):
        kind = m.get_type()
        if kind == "HEARTBEAT":
            self.gcs_heartbeats.append(m)
        elif kind == "NAMED_VALUE_INT" and m.name == "mark":
            self.marks.append(m.value)
        elif kind == "COMMAND_LONG":
            self.commands.append(m)
            if self.drop_commands > 0:
                self.drop_commands -= 1
                return
            if m.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = m.param1 == 1
            if self.answer != M.MAV_RESULT_ACCEPTED:
                self.conn.mav.statustext_send(M.MAV_SEVERITY_CRITICAL, b"Arming denied: testing")
            src = (m.get_srcSystem(), m.get_srcComponent())
            if self.in_progress_first:
                self.conn.mav.command_ack_send(m.command, M.MAV_RESULT_IN_PROGRESS, 50, 0, *src)
                time.sleep(self.final_after)  # the vehicle at work: scripted, not a wait
            self.conn.mav.command_ack_send(m.command, self.answer, 0, 0, *src)
        elif kind == "TIMESYNC" and m.tc1 == 0:
            self.timesyncs.append(m)
            self.answer_timesync.wait(PATIENCE)
            self.conn.mav.timesync_send(123, m.ts1)

    def soon(self, send: Callable[[], None]) -> None:
        """Have the vehicle's thread call `send` next, after its heartbeat if one is due."""
        self._soon.put(send)

    def _mark(self) -> int:
        self._marks += 1
        return self._marks

    def hears_all_from(self, link: VehicleLink) -> None:
        """Wait until this vehicle has taken in all that `link` has sent so far."""
        mark = self._mark()
        link.send(M.MAVLink_named_value_int_message(0, b"mark", mark))
        eventually(lambda: mark in self.marks, "the link's mark")

    def heard_by(self, link: VehicleLink) -> None:
        """Wait until `link` has handled all that this vehicle has sent so far (and all that
        `soon` has queued)."""
        mark = self._mark()
        waiter = link.expect(
            lambda m: m.get_type() == "NAMED_VALUE_INT" and m.name == "mark" and m.value == mark
        )
        self.soon(lambda: self.conn.mav.named_value_int_send(0, b"mark", mark))
        assert link.wait(waiter, PATIENCE) is not None, f"the vehicle's mark: not in {PATIENCE} s"

    def close(self):
        self._stop.set()
        self.answer_timesync.set()
        self._thread.join(1.0)
        self.conn.close()


@pytest.fixture
def fake():
    v = FakeVehicle()
    wall = FakeWall()
    link = VehicleLink(v.url, wall=wall)
    wall.drive(link)
    link.wait_connected(PATIENCE)
    yield v, link, wall
    link.close()
    v.close()


def test_discovery_and_the_ground_station_heartbeat_once_a_second(fake):
    v, link, wall = fake
    assert link.target == (1, 1)
    assert link.state == LinkState.CONNECTED
    eventually(lambda: len(v.gcs_heartbeats) == 1, "the first heartbeat")
    start = wall()  # the first went out as the link started, the clock unmoved since
    for n in (2, 3):
        due = start + (n - 1) * 1.0
        wall.to(due - JUST)
        v.hears_all_from(link)
        assert len(v.gcs_heartbeats) == n - 1  # not due yet
        wall.to(due)
        v.hears_all_from(link)
        assert len(v.gcs_heartbeats) == n
    assert all(m.type == M.MAV_TYPE_GCS and m.get_srcSystem() == 255 for m in v.gcs_heartbeats)


def test_another_components_heartbeat_does_not_change_the_vehicles_mode_or_arming(fake):
    v, link, _ = fake
    eventually(lambda: link.telemetry.mode == Px4Mode.POSCTL, "the autopilot's mode")
    camera = M.MAVLink(v.conn, srcSystem=1, srcComponent=M.MAV_COMP_ID_CAMERA)

    def camera_beats():
        for _ in range(5):
            camera.heartbeat_send(
                M.MAV_TYPE_CAMERA,
                M.MAV_AUTOPILOT_INVALID,
                M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                Px4Mode.OFFBOARD.custom_mode,
                M.MAV_STATE_ACTIVE,
            )

    v.beating = False  # the camera's heartbeats are the last the link hears
    v.soon(camera_beats)
    v.heard_by(link)
    assert link.telemetry.mode == Px4Mode.POSCTL and not link.telemetry.armed
    assert link.target == (1, 1)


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


def test_link_loss_shows_and_recovers(fake):
    v, link, wall = fake
    v.beating = False
    v.heard_by(link)  # the last heartbeat is in, heard at the clock's time now
    assert link.status().heartbeat_age == 0.0
    last = wall()
    wall.to(last + HEARTBEAT_TIMEOUT)  # the link looks (its last look was at `last`)
    assert link.state == LinkState.CONNECTED  # silent for the timeout, not more: not yet
    assert link.status().heartbeat_age == HEARTBEAT_TIMEOUT
    wall.to(last + HEARTBEAT_TIMEOUT + 1.0)  # its next look, a second on
    assert link.state == LinkState.LOST
    assert link.status().heartbeat_age > HEARTBEAT_TIMEOUT
    v.beating = True
    eventually(lambda: link.state == LinkState.CONNECTED, "the link back")


def test_packet_loss_from_sequence_numbers(fake):
    v, link, _ = fake
    eventually(lambda: link.received >= 3, "a few heartbeats")
    before, received = link.lost, link.received
    v.seq_jumps = 5
    eventually(lambda: link.received >= received + 2, "heartbeats after the gap")
    assert link.lost - before == 5
    assert link.status().loss == pytest.approx(link.lost / (link.received + link.lost))


def test_round_trip_latency_from_timesync(fake):
    v, link, wall = fake
    v.answer_timesync.clear()
    wall.advance(1.0)  # the next housekeeping sends a TIMESYNC
    eventually(lambda: v.timesyncs, "a TIMESYNC")
    wall.advance(0.025)  # the vehicle takes 25 ms to answer
    v.answer_timesync.set()
    eventually(lambda: not math.isnan(link.rtt_ms), "the answer")
    assert link.rtt_ms == pytest.approx(25.0, abs=1e-3)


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


@pytest.mark.parametrize(
    "url,words",
    [
        ("udpin:0.0.0.0:99999", "out of range"),
        ("udpout::14550", "missing host"),
        ("banana", "not a link"),
        ("/dev/no-such-serial:57600", "no such serial device"),
        (f"{__file__}:57600", "not a serial device"),  # a file: pymavlink's reader failed
        ("/tmp:57600", "not a serial device"),
        ("tcp:127.0.0.1:1", "cannot open"),
    ],
)
def test_bad_urls_are_one_line_errors(url, words):
    with pytest.raises(LinkError) as info:
        VehicleLink(url)
    assert words in str(info.value) and "\n" not in str(info.value)


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_tcp_link_reconnects_after_the_vehicle_restarts():
    port = free_tcp_port()

    def serve(listening: threading.Event, stop: threading.Event):
        conn = mavutil.mavlink_connection(
            f"tcpin:127.0.0.1:{port}", source_system=1, source_component=1
        )
        listening.set()
        while not stop.is_set():
            conn.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 1, 0, 3)
            conn.recv_match(blocking=True, timeout=0.1)
        conn.close()

    def start_vehicle() -> tuple[threading.Thread, threading.Event]:
        listening, stop = threading.Event(), threading.Event()
        thread = threading.Thread(target=serve, args=(listening, stop), daemon=True)
        thread.start()
        assert listening.wait(PATIENCE), "the vehicle's TCP port: not open"
        return thread, stop

    server, stop = start_vehicle()
    link = VehicleLink(f"tcp:127.0.0.1:{port}")
    states: list[LinkState] = []
    link.add_listener(lambda item: isinstance(item, LinkState) and states.append(item))
    try:
        link.wait_connected(PATIENCE)
        stop.set()  # the vehicle goes away
        server.join(PATIENCE)
        server, stop = start_vehicle()  # and comes back
        # reopened after 0.5 s, then 1, 2, 4 s while the port is closed
        eventually(
            lambda: LinkState.LOST in states and states[-1] == LinkState.CONNECTED,
            "the link lost, then back",
            patience=3 * PATIENCE,
        )
    finally:
        link.close()
        stop.set()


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


def test_messages_held_for_the_next_send_share_its_datagram():
    """A lockstep grant's setpoints go with the grant, in one datagram, in order; on an
    impaired link each goes alone (its loss is per message, as a radio's)."""
    for impair, datagrams in ((None, 1), (parse_impairment("delay=0ms,seed=1"), 4)):
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(PATIENCE)
        # the test's wall clock: no heartbeat of the link's comes between the sends
        link = VehicleLink(
            f"udpout:127.0.0.1:{rx.getsockname()[1]}", impairment=impair, wall=FakeWall()
        )
        try:
            for i in range(3):
                link.send(M.MAVLink_named_value_int_message(i, b"held", i), flush=False)
            link.send(M.MAVLink_named_value_int_message(3, b"grant", 3))
            parser = mavutil.mavlink.MAVLink(None)
            got, count = [], 0
            while len(got) < 4:
                data = rx.recv(4096)
                msgs = parser.parse_buffer(data) or []
                named = [m for m in msgs if m.get_type() == "NAMED_VALUE_INT"]
                count += bool(named)
                got += [m.value for m in named]
            assert got == [0, 1, 2, 3] and count == datagrams
        finally:
            link.close()
            rx.close()
