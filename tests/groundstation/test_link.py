"""The ground station's link: discovery, its heartbeat, commands with retries and reasons,
link loss and recovery, packet loss and latency, reconnection, bad URLs. Against a scripted
fake vehicle (raw pymavlink) where the behaviour must be controlled, and against the
simulated vehicle where the real answers matter."""

import math
import socket
import threading
import time

import pytest

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.px4 import Px4Mode
from groundstation.clock import LockstepClock
from groundstation.link import CommandError, LinkError, LinkState, VehicleLink
from sim.mavlink.server import InProcessVehicle, ServerConfig

M = mavlink


class FakeVehicle:
    """A PX4-looking vehicle on a UDP port whose behaviour the test scripts."""

    def __init__(self, kind: str = "udpin"):
        if kind == "udpin":
            self.conn = mavutil.mavlink_connection(
                "udpin:127.0.0.1:0", source_system=1, source_component=1
            )
            self.url = f"udpout:127.0.0.1:{self.conn.port.getsockname()[1]}"
        self.beating = True
        self.beat_period = 0.1
        self.drop_commands = 0  # ignore this many COMMAND_LONGs before answering
        self.answer = M.MAV_RESULT_ACCEPTED
        self.seq_jumps = 0  # skip this many sequence numbers once
        self.gcs_heartbeats = []
        self.commands = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        next_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.beating and now >= next_beat and self.conn.mav is not None:
                next_beat = now + self.beat_period
                if self.seq_jumps:
                    self.conn.mav.seq = (self.conn.mav.seq + self.seq_jumps) % 256
                    self.seq_jumps = 0
                self.conn.mav.heartbeat_send(
                    M.MAV_TYPE_QUADROTOR,
                    M.MAV_AUTOPILOT_PX4,
                    M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    Px4Mode.POSCTL.custom_mode,
                    M.MAV_STATE_STANDBY,
                )
            m = self.conn.recv_match(blocking=True, timeout=0.01)
            if m is None:
                continue
            kind = m.get_type()
            if kind == "HEARTBEAT":
                self.gcs_heartbeats.append((time.monotonic(), m))
            elif kind == "COMMAND_LONG":
                self.commands.append(m)
                if self.drop_commands > 0:
                    self.drop_commands -= 1
                    continue
                if self.answer != M.MAV_RESULT_ACCEPTED:
                    self.conn.mav.statustext_send(
                        M.MAV_SEVERITY_CRITICAL, b"Arming denied: testing"
                    )
                self.conn.mav.command_ack_send(
                    m.command, self.answer, 0, 0, m.get_srcSystem(), m.get_srcComponent()
                )
            elif kind == "TIMESYNC" and m.tc1 == 0:
                self.conn.mav.timesync_send(123, m.ts1)

    def close(self):
        self._stop.set()
        self._thread.join(1.0)
        self.conn.close()


@pytest.fixture
def fake():
    v = FakeVehicle()
    link = VehicleLink(v.url)
    link.wait_connected(5.0)
    yield v, link
    link.close()
    v.close()


def test_discovery_and_the_ground_station_heartbeat(fake):
    v, link = fake
    assert link.target == (1, 1)
    assert link.state == LinkState.CONNECTED
    time.sleep(2.2)
    beats = [m for _, m in v.gcs_heartbeats]
    assert 2 <= len(beats) <= 4  # 1 Hz
    assert all(m.type == M.MAV_TYPE_GCS and m.get_srcSystem() == 255 for m in beats)


def test_a_lost_ack_is_retried(fake):
    v, link = fake
    v.drop_commands = 2
    link.arm()
    assert [m.confirmation for m in v.commands] == [0, 1, 2]


def test_no_answer_is_a_clear_error(fake):
    v, link = fake
    v.drop_commands = 100
    with pytest.raises(CommandError, match="arm: no answer") as info:
        link.arm()
    assert info.value.result is None
    assert len(v.commands) == 4  # the first and 3 retries


def test_a_refusal_carries_the_vehicles_reason(fake):
    v, link = fake
    v.answer = M.MAV_RESULT_TEMPORARILY_REJECTED
    with pytest.raises(CommandError) as info:
        link.arm()
    assert info.value.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert info.value.reason == "Arming denied: testing"
    assert "temporarily rejected (Arming denied: testing)" in str(info.value)


def test_link_loss_shows_and_recovers(fake):
    v, link = fake
    v.beating = False
    deadline = time.monotonic() + 6.0
    while link.state != LinkState.LOST and time.monotonic() < deadline:
        time.sleep(0.1)
    assert link.state == LinkState.LOST
    v.beating = True
    deadline = time.monotonic() + 3.0
    while link.state != LinkState.CONNECTED and time.monotonic() < deadline:
        time.sleep(0.05)
    assert link.state == LinkState.CONNECTED


def test_packet_loss_from_sequence_numbers_and_latency(fake):
    v, link = fake
    time.sleep(0.3)
    before = link.lost
    v.seq_jumps = 5
    time.sleep(0.5)
    assert link.lost - before == 5
    assert 0 < link.status().loss < 0.5
    time.sleep(1.5)
    assert 0 < link.status().rtt_ms < 50


def test_kill_goes_out_without_waiting(fake):
    v, link = fake
    link.kill()
    time.sleep(0.3)
    kills = [m for m in v.commands if m.command == M.MAV_CMD_COMPONENT_ARM_DISARM]
    assert len(kills) == 3 and all(m.param1 == 0 and m.param2 == 21196 for m in kills)


@pytest.mark.parametrize(
    "url,words",
    [
        ("udpin:0.0.0.0:99999", "out of range"),
        ("udpout::14550", "missing host"),
        ("banana", "not a link"),
        ("/dev/no-such-serial:57600", "no such serial device"),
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

    def serve(seconds: float):
        conn = mavutil.mavlink_connection(
            f"tcpin:127.0.0.1:{port}", source_system=1, source_component=1
        )
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            conn.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 1, 0, 3)
            conn.recv_match(blocking=True, timeout=0.1)
        conn.close()

    server = threading.Thread(target=serve, args=(1.5,), daemon=True)
    server.start()
    time.sleep(0.2)
    link = VehicleLink(f"tcp:127.0.0.1:{port}")
    try:
        link.wait_connected(3.0)
        server.join()
        restarted = threading.Thread(target=serve, args=(6.0,), daemon=True)
        restarted.start()
        deadline = time.monotonic() + 6.0
        seen_lost = False
        while time.monotonic() < deadline:
            seen_lost |= link.state == LinkState.LOST
            if seen_lost and link.state == LinkState.CONNECTED:
                break
            time.sleep(0.05)
        assert seen_lost and link.state == LinkState.CONNECTED
    finally:
        link.close()


def test_against_the_simulated_vehicle():
    with InProcessVehicle(ServerConfig(speed=math.inf)) as vehicle:
        link = VehicleLink(vehicle.url)
        try:
            link.wait_connected(30)
            clock = LockstepClock(link)
            clock.sleep_until(2.0)
            assert link.get_param("HB_VEL_P") == pytest.approx(0.24)
            assert link.set_param("HB_POS_P", 0.6) == pytest.approx(0.6)
            with pytest.raises(CommandError, match=r"must be > 0 and <= 51\.2"):
                link.set_param("MPC_TILTMAX_AIR", 80.0)
            with pytest.raises(CommandError, match="Offboard is currently not available"):
                link.set_mode(Px4Mode.OFFBOARD)
            assert link.get_param("COM_OBL_RC_ACT") == 4
            link.arm()
            clock.sleep_until(3.2)
            assert link.telemetry.armed
        finally:
            link.close()
