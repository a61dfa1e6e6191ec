"""What the endpoint must survive or refuse, in lockstep: bad bytes and values, NaN params,
SET_MODE's packed word, TIMESYNC and PING, two vehicles side by side, a vehicle locked to its
ground station, and a signed vehicle."""

import math
import socket

import pytest

from common.mavlink.param_codec import decode_value
from common.mavlink.px4 import Px4Mode
from common.mavlink.signing import sign
from sim.params import SimParams
from sim.server import InProcessVehicle, ServerConfig
from tests.autopilot.endpoint_harness import ACCEPTED, NAN7, M, mode_of, start, take_off
from tests.autopilot.mavlink_client import Client
from tests.sim.conftest import NO_WIND

# -- bad input ------------------------------------------------------------------------------


def raw_socket_to(url: str) -> tuple[socket.socket, tuple[str, int]]:
    _, host, port = url.split(":")
    return socket.socket(socket.AF_INET, socket.SOCK_DGRAM), (host, int(port))


def test_bad_input_is_dropped_counted_and_harmless(sim):
    vehicle, c = sim
    sock, addr = raw_socket_to(vehicle.url)
    good = M.MAVLink_command_long_message(
        1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
    ).pack(M.MAVLink(None, 255, 190))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(good)
    unknown[7:10] = (60000).to_bytes(3, "little")  # a message id nobody defines
    for junk in (
        b"\x00" * 40,
        bytes(range(256)),
        bytes(bad_crc),
        good[:9],
        bytes(unknown),
        b"\xfd" * 300,
    ):
        sock.sendto(junk, addr)
    other = M.MAVLink_command_long_message(
        7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
    )
    c.conn.mav.send(other)  # for system 7, not us
    c.position_target(math.nan, 0.0, -3.0, mask=0x09F8)  # NaN in a used field
    c.position_target(1e9, 0.0, -3.0, mask=0x09F8)  # absurdly far
    c.conn.mav.set_position_target_local_ned_send(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DFF, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    )  # all ignored
    c.run(1.5)
    s = c.last("SYS_STATUS")
    assert s.errors_comm >= 4  # the garbage
    assert s.errors_count1 >= 3  # the refused setpoints
    assert s.errors_count2 >= 1  # the message for another system
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    # and it still answers right away
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    c.run(0.5)


def test_nan_params_from_mavsdk_do_not_poison_anything(sim):
    _, c = sim
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, *[math.nan] * 6).result == ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, *NAN7).result == ACCEPTED
    c.run(6.0)
    lp = c.last("LOCAL_POSITION_NED")
    assert all(math.isfinite(v) for v in (lp.x, lp.y, lp.z))
    assert -lp.z == pytest.approx(2.5, abs=0.3)  # MIS_TAKEOFF_ALT
    assert c.command(M.MAV_CMD_DO_SET_MODE, 129, 4, 3, *[math.nan] * 4).result == ACCEPTED


def test_set_mode_message_carries_the_packed_word(sim):
    # QGroundControl: SET_MODE #11 with main << 16 | sub << 24, no ACK; watch the heartbeat
    _, c = sim
    take_off(c, 2.5)
    c.conn.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | 128, Px4Mode.LAND.custom_mode)
    c.run(1.2)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.LAND


def test_timesync_and_ping_are_answered(sim):
    _, c = sim
    c.conn.mav.timesync_send(0, 123456789)
    ts = c.wait("TIMESYNC")
    assert ts.ts1 == 123456789 and ts.tc1 > 0
    c.conn.mav.ping_send(42, 7, 0, 0)
    p = c.wait("PING")
    assert (p.seq, p.target_system, p.target_component) == (7, 255, 190)


# -- other systems: two vehicles, a vehicle locked to its ground station, signing -----------


def test_two_vehicles_side_by_side():
    a, ca = start(sysid=1)
    b, cb = start(sysid=2, seed=2)
    try:
        assert ca.heartbeat.get_srcSystem() == 1 and cb.heartbeat.get_srcSystem() == 2
        cb.run(2.0)
        assert cb.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
        ca.run(2.0)
        cb.run(1.1)
        assert cb.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert not ca.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        cb.conn.mav.param_request_read_send(2, 1, b"MAV_SYS_ID", -1)
        m = cb.wait("PARAM_VALUE")
        assert decode_value(m.param_value, m.param_type) == 2
    finally:
        for c, v in ((ca, a), (cb, b)):
            c.close()
            v.stop()


def test_a_vehicle_locked_to_its_ground_station_ignores_the_others():
    cfg = ServerConfig(speed=math.inf, gcs_sysid=255, params=SimParams(environment=NO_WIND))
    vehicle = InProcessVehicle(cfg).start()
    c = Client(vehicle.url)  # system 255: the one it obeys
    intruder = Client(vehicle.url, sysid=200)
    try:
        c.run(2.0)
        intruder.conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, *[0] * 6)
        intruder.conn.mav.param_set_send(1, 1, b"HB_POS_P", 0.9, M.MAV_PARAM_TYPE_REAL32)
        intruder.conn.mav.param_request_read_send(1, 1, b"HB_POS_P", -1)  # reading: allowed
        assert intruder.wait("PARAM_VALUE").param_value != pytest.approx(0.9)
        c.run(1.2)
        assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert c.last("SYS_STATUS").errors_count2 >= 2
        assert vehicle.server.endpoint.counters.other_system >= 2
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    finally:
        intruder.close()
        c.close()
        vehicle.stop()


def test_a_signed_vehicle_obeys_only_what_is_signed_with_its_key(caplog):
    key, other_key = bytes(range(32)), bytes(range(1, 33))
    cfg = ServerConfig(speed=math.inf, signing_key=key, params=SimParams(environment=NO_WIND))
    vehicle = InProcessVehicle(cfg).start()
    c = Client(vehicle.url, signing_key=key)  # the ground station: signs, with the key
    try:
        c.run(2.0)  # lockstep grants are commands too: signed, taken
        hb = c.last("HEARTBEAT")
        assert hb.get_signed() and hb.get_link_id() == 0  # it signs what it sends
        sock, addr = raw_socket_to(vehicle.url)
        arm = M.MAVLink_command_long_message(
            1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
        unsigned = arm.pack(M.MAVLink(None, 255, 190))
        stranger = M.MAVLink(None, 255, 190)
        sign(stranger, other_key)
        wrongly_signed = arm.pack(stranger)
        for packet in (unsigned, wrongly_signed):
            sock.sendto(bytes(packet), addr)
        c.run(0.5)
        assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        replayed = arm.pack(c.conn.mav)  # signed with the key: taken, and kept
        c.conn.write(replayed)
        c.run(0.5)
        assert c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ACCEPTED  # disarm
        sock.sendto(bytes(replayed), addr)  # again: its timestamp is old, a replay
        c.run(1.2)
        assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        counters = vehicle.server.endpoint.counters
        assert counters.bad_signatures == 3  # unsigned, wrongly signed, replayed
        assert c.last("SYS_STATUS").errors_comm >= 3
        assert "rejected 1 unsigned, wrongly signed or replayed" in caplog.text  # the replay
    finally:
        c.close()
        vehicle.stop()
