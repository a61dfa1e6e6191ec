"""The simulated vehicle on MAVLink, seen by a raw pymavlink client in lockstep: heartbeat and
identity, and the telemetry rates. Its commands, offboard setpoints, parameters, missions and
input are each tested in their own `test_endpoint_*` file, one test per behaviour (and per
pitfall of docs/px4-mavlink.md, §9).
"""

import math
import time

import pytest

from common.mavlink.px4 import Px4Mode
from sim.params import SimParams
from sim.server import InProcessVehicle, ServerConfig
from tests.autopilot.endpoint_harness import ACCEPTED, UNSUPPORTED, M, mode_of, take_off
from tests.autopilot.mavlink_client import Client

# -- heartbeat and identity -----------------------------------------------------------------


def test_heartbeat_is_a_px4_quadrotor_from_component_1(sim):
    _, c = sim
    hb = c.last("HEARTBEAT")
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert hb.get_srcComponent() == 1
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert mode_of(hb) == Px4Mode.POSCTL
    assert hb.system_status == M.MAV_STATE_STANDBY


def test_a_new_ground_station_is_answered_at_once_and_once():
    """Before any grant the vehicle's own heartbeat comes once a wall second (on udpin the
    first went to nobody): a ground station's first heartbeat gets one back at once."""
    vehicle = InProcessVehicle(ServerConfig(speed=math.inf, params=SimParams())).start()
    try:
        started = time.monotonic()
        c = Client(vehicle.url)  # sends its heartbeat, waits for the vehicle's
        answered = time.monotonic() - started
        for _ in range(5):
            c.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        end = time.monotonic() + 0.5
        beats = []
        while (left := end - time.monotonic()) > 0:
            if (m := c.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=left)) is not None:
                beats.append(m)
        c.close()
    finally:
        vehicle.stop()
    assert answered < 0.5
    assert len(beats) <= 1  # no answer to a known peer (the 1 Hz one may fall in)


def test_heartbeat_tracks_arming_and_mode(sim):
    _, c = sim
    take_off(c, 2.5)
    hb = c.last("HEARTBEAT")
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert mode_of(hb) == Px4Mode.LOITER  # after take-off PX4 holds
    assert hb.system_status == M.MAV_STATE_ACTIVE
    ext = c.last("EXTENDED_SYS_STATE")
    assert ext.landed_state == M.MAV_LANDED_STATE_IN_AIR


def test_autopilot_version_on_request_and_on_legacy_request(sim):
    _, c = sim
    assert (
        c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == ACCEPTED
    )
    av = c.wait("AUTOPILOT_VERSION")
    assert av.get_srcComponent() == 1
    assert av.flight_sw_version >> 24 == 1 and (av.flight_sw_version >> 16) & 0xFF >= 4
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert not av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE  # honest
    assert not av.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    assert c.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == ACCEPTED
    c.wait("AUTOPILOT_VERSION")


@pytest.mark.parametrize("msg_id", [300, 395, 397, 435])
def test_unsupported_requests_say_so(sim, msg_id):
    # QGroundControl asks for these on connect; UNSUPPORTED makes it fall back quietly
    _, c = sim
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id).result == UNSUPPORTED


def test_health_bits_for_mavsdk(sim):
    _, c = sim
    s = c.last("SYS_STATUS")
    need = 0x1 | 0x2 | 0x4 | 0x20 | M.MAV_SYS_STATUS_PREARM_CHECK
    assert s.onboard_control_sensors_present & need == need
    assert s.onboard_control_sensors_health & need == need
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION).result == ACCEPTED
    home = c.wait("HOME_POSITION")
    assert abs(home.latitude * 1e-7 - 31.0252) < 1e-4
    assert c.last("GPS_RAW_INT").fix_type >= 3


# -- telemetry rates ------------------------------------------------------------------------


def rate(msgs, kind: str) -> float:
    """Messages per second of vehicle time (from time stamps, not arrival)."""
    stamps = [m.time_boot_ms for m in msgs if m.get_type() == kind]
    if len(stamps) < 3:
        return 0.0
    return (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-3)


def test_default_rates_are_px4_normal_within_10_percent(sim):
    _, c = sim
    msgs = c.run(20.0)
    for kind, hz in (
        ("ATTITUDE", 15.0),
        ("ATTITUDE_QUATERNION", 10.0),
        ("GLOBAL_POSITION_INT", 5.0),
        ("LOCAL_POSITION_NED", 1.0),
        ("POSITION_TARGET_LOCAL_NED", 1.5),
        ("SYSTEM_TIME", 1.0),
    ):
        assert rate(msgs, kind) == pytest.approx(hz, rel=0.1), kind
    counts = {
        k: sum(1 for m in msgs if m.get_type() == k)
        for k in (
            "HEARTBEAT",
            "SYS_STATUS",
            "EXTENDED_SYS_STATE",
            "HOME_POSITION",
            "BATTERY_STATUS",
            "GPS_RAW_INT",
            "ALTITUDE",
            "VFR_HUD",
        )
    }
    expected = {
        "HEARTBEAT": 20,
        "SYS_STATUS": 20,
        "EXTENDED_SYS_STATE": 20,
        "HOME_POSITION": 10,
        "BATTERY_STATUS": 10,
        "GPS_RAW_INT": 20,
        "ALTITUDE": 20,
        "VFR_HUD": 80,
    }
    for k, n in expected.items():
        assert counts[k] == pytest.approx(n, rel=0.1), k


@pytest.mark.parametrize("hz", [2.0, 20.0, 50.0, 100.0])
def test_message_interval_sets_the_rate(sim, hz):
    _, c = sim
    assert (
        c.command(
            M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / hz
        ).result
        == ACCEPTED
    )
    msgs = c.run(10.0)
    assert rate(msgs, "LOCAL_POSITION_NED") == pytest.approx(hz, rel=0.1)


def test_message_interval_off_and_back_to_default(sim):
    _, c = sim
    assert (
        c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1).result == ACCEPTED
    )
    assert rate(c.run(3.0), "ATTITUDE") == 0.0
    assert (
        c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0).result == ACCEPTED
    )
    assert rate(c.run(5.0), "ATTITUDE") == pytest.approx(15.0, rel=0.1)
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000).result == UNSUPPORTED


def test_the_ground_truth_comes_only_when_asked_for(sim):
    _, c = sim
    assert rate(c.run(3.0), "HIL_STATE_QUATERNION") == 0.0  # as PX4: in no default list
    hil = M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, hil, 20_000).result == ACCEPTED
    truths = [m for m in c.run(5.0) if m.get_type() == "HIL_STATE_QUATERNION"]
    seconds = (truths[-1].time_usec - truths[0].time_usec) * 1e-6  # its own stamps
    assert (len(truths) - 1) / seconds == pytest.approx(50.0, rel=0.1)
    truth = truths[-1]
    q = truth.attitude_quaternion
    assert sum(v * v for v in q) == pytest.approx(1.0, abs=1e-6) and truth.lat != 0
