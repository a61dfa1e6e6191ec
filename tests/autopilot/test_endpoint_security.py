"""What an attacker on the vehicle's network cannot do through the endpoint, in lockstep:
make it answer parameter reads to everyone or in floods, run its time on with an unbounded
grant (or one of its own), pass the ground-station lock with another signed stream; and a
ground station restarted on a new port is greeted again."""

from __future__ import annotations

import math

from common.mavlink.px4 import LOCKSTEP_COMMAND
from sim.params import SimParams
from sim.server import InProcessVehicle, ServerConfig
from tests.autopilot.endpoint_harness import M, start
from tests.autopilot.mavlink_client import Client
from tests.sim.conftest import NO_WIND

KEY = bytes(range(32))


def test_a_parameter_list_goes_to_its_requester_once_a_second_at_most():
    vehicle, gcs = start()
    other = Client(vehicle.url, sysid=42)
    try:
        gcs.run(1.0)
        gcs.received.clear()
        other.received.clear()
        for _ in range(20):  # a flood of list requests from another system
            other.conn.mav.param_request_list_send(1, 1)
        gcs.run(0.5)  # the ground station grants the time; the lists go out meanwhile
        other.drain()
        gcs.drain()
        to_other = [m for m in other.received if m.get_type() == "PARAM_VALUE"]
        to_gcs = [m for m in gcs.received if m.get_type() == "PARAM_VALUE"]
        count = to_other[0].param_count if to_other else 0
        assert count > 50 and len(to_other) == count  # one list, not twenty
        assert to_gcs == []  # nothing of it to the ground station's radio
    finally:
        other.close()
        gcs.close()
        vehicle.stop()


def _grant(c: Client, x: int) -> int:
    c.conn.mav.command_int_send(1, 1, 0, LOCKSTEP_COMMAND, 0, 0, 0, 0, 0, 0, x, 0, 0)
    mine = c.conn.mav.srcSystem
    ack = c.wait("COMMAND_ACK", lambda m: m.command == LOCKSTEP_COMMAND and m.target_system == mine)
    return ack.result


def test_a_lockstep_grant_is_bounded_and_only_the_clients():
    vehicle, gcs = start()
    stranger = Client(vehicle.url, sysid=42)
    try:
        gcs.run(1.0)
        assert _grant(gcs, 2**31 - 1) == M.MAV_RESULT_DENIED  # weeks of vehicle time
        assert _grant(stranger, gcs.t_ms + 500) == M.MAV_RESULT_DENIED  # not the client
        gcs.run(1.0)  # the client's own grants go on
    finally:
        stranger.close()
        gcs.close()
        vehicle.stop()


def test_a_command_is_heard_within_a_long_grant():
    vehicle, gcs = start()
    try:
        gcs.run(1.0)
        gcs.t_ms += 30_000
        gcs.conn.mav.command_int_send(1, 1, 0, LOCKSTEP_COMMAND, 0, 0, 0, 0, 0, 0, gcs.t_ms, 0, 0)
        gcs.conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        acks = []
        while not any(a.command == LOCKSTEP_COMMAND for a in acks):
            acks.append(gcs.wait("COMMAND_ACK"))
        assert acks[0].command == M.MAV_CMD_REQUEST_MESSAGE  # answered before the grant ended
    finally:
        gcs.close()
        vehicle.stop()


def test_a_ground_station_restarted_on_a_new_port_is_greeted_again():
    vehicle, first = start()
    try:
        first.run(0.5)
        second = Client(vehicle.url)  # the same ids, a new port: its first heartbeat answered
        assert second.heartbeat.get_srcSystem() == 1
        second.close()
    finally:
        first.close()
        vehicle.stop()


def test_with_signing_the_lock_is_the_first_signed_stream_of_its_system_id():
    cfg = ServerConfig(
        speed=math.inf,
        gcs_sysid=255,
        signing_key=KEY,
        params=SimParams(environment=NO_WIND),
    )
    vehicle = InProcessVehicle(cfg).start()
    gcs = Client(vehicle.url, signing_key=KEY)  # link id 0
    other = Client(vehicle.url, signing_key=KEY, link_id=7)  # another stream, the same ids
    try:
        gcs.run(1.0)
        other.conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # arm
        gcs.run(1.0)
        assert not gcs.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert gcs.last("SYS_STATUS").errors_count2 >= 1
    finally:
        other.close()
        gcs.close()
        vehicle.stop()


def test_an_error_counter_past_its_16_bits_is_said_once():
    vehicle, gcs = start()
    try:
        gcs.run(1.0)
        vehicle.server.endpoint.counters.bad_packets = 70_000  # a long flood's count
        texts = [m.text for m in gcs.run(3.0) if m.get_type() == "STATUSTEXT"]
        assert texts.count("errors_comm past 65535: the log has the count") == 1
        assert gcs.last("SYS_STATUS").errors_comm == 65535
    finally:
        gcs.close()
        vehicle.stop()
