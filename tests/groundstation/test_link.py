"""The ground station's link: discovery, its heartbeat, link loss and recovery, packet loss
and latency, reconnection, bad URLs, messages sharing a datagram. Against a scripted fake
vehicle (`link_fakes`) on the test's wall clock: the tests wait for messages, never for
time."""

import math
import socket
import threading

import pytest

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.impair import parse_impairment
from common.mavlink.px4 import Px4Mode
from groundstation.link.vehicle_link import SILENCE_TIMEOUT, LinkError, LinkState, VehicleLink
from tests.groundstation.link_fakes import JUST, PATIENCE, FakeWall, eventually, fake_link

M = mavlink


@pytest.fixture
def fake():
    with fake_link() as parts:
        yield parts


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


def test_link_loss_shows_and_recovers(fake):
    v, link, wall = fake
    v.beating = False
    v.silent = True  # an answer would be the vehicle heard
    v.heard_by(link)  # the last message is in, heard at the clock's time now
    assert link.status().silence == 0.0
    last = wall()
    wall.to(last + SILENCE_TIMEOUT)  # the link looks (its last look was at `last`)
    assert link.state == LinkState.CONNECTED  # silent for the timeout, not more: not yet
    assert link.status().silence == SILENCE_TIMEOUT
    wall.to(last + SILENCE_TIMEOUT + 1.0)  # its next look, a second on
    assert link.state == LinkState.LOST
    assert link.status().silence > SILENCE_TIMEOUT
    v.silent = False
    v.beating = True
    eventually(lambda: link.state == LinkState.CONNECTED, "the link back")


def _attitude_from(v, mav, link) -> None:
    """The vehicle's thread sends an ATTITUDE from `mav`'s ids; back once the link has it."""
    ids = (mav.srcSystem, mav.srcComponent)
    waiter = link.expect(
        lambda m: m.get_type() == "ATTITUDE" and (m.get_srcSystem(), m.get_srcComponent()) == ids
    )
    v.soon(lambda: mav.attitude_send(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert link.wait(waiter, PATIENCE) is not None


def test_the_vehicles_telemetry_without_its_heartbeats_keeps_the_link(fake):
    # over a radio losing 10%, three heartbeats in a row are lost once in 1,000: the
    # link is not lost while the rest of the vehicle's stream comes
    v, link, wall = fake
    v.beating = False
    v.silent = True  # the ATTITUDEs alone are heard
    last = wall()
    for k in range(1, 7):
        _attitude_from(v, v.conn.mav, link)
        wall.to(last + k)
        assert link.state == LinkState.CONNECTED, k
    assert link.status().silence == 1.0


def test_a_radios_status_or_another_components_messages_do_not_keep_the_link(fake):
    v, link, wall = fake
    v.beating = False
    v.silent = True
    camera = M.MAVLink(v.conn, srcSystem=1, srcComponent=M.MAV_COMP_ID_CAMERA)
    last = wall()
    for k in range(1, 5):
        # a SiK radio's own status, even stamped with the vehicle's ids, is the radio's
        v.soon(lambda: v.conn.mav.radio_status_send(200, 180, 100, 50, 40, 0, 0))
        _attitude_from(v, camera, link)
        wall.to(last + k)
    assert link.state == LinkState.LOST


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
            parser = mavutil.mavlink.MAVLink(None)
            # its first heartbeat goes as it starts: before the sends, not flushing them
            (beat,) = parser.parse_buffer(rx.recv(4096))
            assert beat.get_type() == "HEARTBEAT"
            for i in range(3):
                link.send(M.MAVLink_named_value_int_message(i, b"held", i), flush=False)
            link.send(M.MAVLink_named_value_int_message(3, b"grant", 3))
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
