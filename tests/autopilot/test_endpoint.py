"""The simulated vehicle on MAVLink, seen by a raw pymavlink client in lockstep: heartbeat,
telemetry rates, commands and their acks, offboard and its failsafe, the parameter and
mission protocols, bad input, and the pitfalls of docs/px4-mavlink.md (§9), one test each.
"""

import math
import socket
import struct
import time

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.param_codec import decode_value, encode_value
from common.mavlink.px4 import Px4Mode
from common.mavlink.signing import sign
from sim.gains import CommanderParams
from sim.params import SimParams
from sim.server import InProcessVehicle, ServerConfig
from tests.autopilot.mavlink_client import Client
from tests.sim.conftest import NO_WIND

M = mavlink
ACCEPTED, REJECTED, DENIED, UNSUPPORTED = (
    M.MAV_RESULT_ACCEPTED,
    M.MAV_RESULT_TEMPORARILY_REJECTED,
    M.MAV_RESULT_DENIED,
    M.MAV_RESULT_UNSUPPORTED,
)
NAN7 = [math.nan] * 7


def start(params: SimParams | None = None, sysid: int = 1, seed: int = 1):
    cfg = ServerConfig(
        speed=math.inf, sysid=sysid, seed=seed, params=params or SimParams(environment=NO_WIND)
    )
    vehicle = InProcessVehicle(cfg).start()
    return vehicle, Client(vehicle.url, target=sysid)


@pytest.fixture
def sim():
    vehicle, client = start()
    client.run(2.0)  # let the estimator settle and the GPS get its first fixes
    yield vehicle, client
    client.close()
    vehicle.stop()


def mode_of(hb) -> Px4Mode:
    return Px4Mode.from_custom_mode(hb.custom_mode)


def take_off(c: Client, height: float = 3.0) -> None:
    c.conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", height, M.MAV_PARAM_TYPE_REAL32)
    c.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, *NAN7).result == ACCEPTED
    c.run(height / 1.0 + 4.0)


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


# -- commands in allowed and refused states -------------------------------------------------


def statustexts(c: Client) -> list[str]:
    return [m.text for m in c.received if m.get_type() == "STATUSTEXT"]


def test_arm_and_disarm_on_the_ground(sim):
    _, c = sim
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # again: fine
    c.run(1.1)
    assert c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ACCEPTED
    c.run(1.1)
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_disarm_in_flight_is_denied_unless_forced(sim):
    _, c = sim
    take_off(c, 3.0)
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == DENIED
    c.run(0.1)
    assert any("not landed" in t for t in statustexts(c))
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == ACCEPTED
    c.run(3.0)
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert c.last("LOCAL_POSITION_NED").z > -0.5  # it fell: a kill


def test_arming_checks_refuse_with_a_reason():
    params = SimParams(
        environment=NO_WIND, commander=CommanderParams(battery_critical=0.95, battery_warn=0.96)
    )
    vehicle, c = start(params.replace(battery=params.battery.__class__(initial_charge=0.5)))
    try:
        c.run(2.0)
        ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == REJECTED
        c.run(0.1)
        assert any(t.startswith("Arming denied: battery") for t in statustexts(c))
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == ACCEPTED
    finally:
        c.close()
        vehicle.stop()


def test_takeoff_while_disarmed_is_accepted_and_climbs_on_arming(sim):
    # QGroundControl's order: NAV_TAKEOFF first, then arm
    _, c = sim
    ack = c.command(M.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, math.nan, math.nan, math.nan, 5.0 + 2.5)
    assert ack.result == ACCEPTED
    c.run(1.1)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.TAKEOFF
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    c.run(1.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_TAKEOFF
    c.run(6.0)
    assert -c.last("LOCAL_POSITION_NED").z == pytest.approx(2.5, abs=0.3)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.LOITER


def test_land_then_auto_disarm(sim):
    _, c = sim
    take_off(c, 2.5)
    assert c.command(M.MAV_CMD_NAV_LAND, *NAN7).result == ACCEPTED
    c.run(1.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_LANDING
    c.run(9.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert any("Disarmed: landed" in t for t in statustexts(c))


def test_return_to_launch(sim):
    _, c = sim
    take_off(c, 2.5)
    for _ in range(40):  # fly 6 m north in offboard, then return
        c.position_target(6.0, 0.0, -3.0)
        c.run(0.1)
        if _ == 3:
            assert c.set_mode(6).result == ACCEPTED
    assert c.last("LOCAL_POSITION_NED").x > 4.0
    assert c.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ACCEPTED
    c.run(1.0)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.RTL
    c.run(40.0)
    lp = c.last("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 0.6 and lp.z > -0.3


def test_refused_commands(sim):
    _, c = sim
    assert c.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == REJECTED  # not armed
    assert c.set_mode(6).result == REJECTED  # offboard, no setpoints
    c.run(0.1)
    assert "Switching to Offboard is currently not available" in statustexts(c)
    assert c.set_mode(1).result == REJECTED  # manual: no R/C
    assert c.set_mode(4, 4).result == REJECTED  # mission: none
    assert c.command(M.MAV_CMD_DO_SET_MODE, 0, 3, 0).result == DENIED  # no custom-mode flag
    assert c.set_mode(99).result == DENIED  # no such mode
    assert c.command(M.MAV_CMD_DO_SET_HOME, 1).result == UNSUPPORTED
    assert c.command(12345).result == UNSUPPORTED


def test_commands_come_as_command_int_too(sim):
    _, c = sim
    ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, use_int=True)
    assert ack.result == ACCEPTED and ack.get_srcComponent() == 1


def test_reposition_flies_to_a_geodetic_point(sim):
    _, c = sim
    take_off(c, 3.0)
    lat = 31.0252 + 5.0 / 111_000  # 5 m north of home
    ack = c.command(
        M.MAV_CMD_DO_REPOSITION,
        -1,
        1,
        0,
        math.nan,
        use_int=True,
        x=round(lat * 1e7),
        y=round(121.4337 * 1e7),
        z=3.0,
        frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    )
    assert ack.result == ACCEPTED
    c.run(12.0)
    lp = c.last("LOCAL_POSITION_NED")
    assert lp.x == pytest.approx(5.0, abs=0.4) and abs(lp.y) < 0.4
    assert -lp.z == pytest.approx(3.0, abs=0.3)


# -- offboard -------------------------------------------------------------------------------


def test_offboard_flies_position_then_velocity_setpoints(sim):
    _, c = sim
    take_off(c, 3.0)
    c.position_target(0.0, 0.0, -3.0)
    assert c.set_mode(6).result == ACCEPTED
    for corner in ((4, 0), (4, 4), (0, 4), (0, 0)):
        for _ in range(100):  # 10 s per corner, setpoints at 10 Hz
            c.position_target(corner[0], corner[1], -3.0)
            c.run(0.1)
        lp = c.last("LOCAL_POSITION_NED")
        assert math.hypot(lp.x - corner[0], lp.y - corner[1]) < 0.3, corner
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.OFFBOARD
    for _ in range(60):  # velocity only: 1 m/s east (mask 0x9C7)
        c.position_target(0, 0, 0, vel=(0.0, 1.0, 0.0), mask=0x09C7)
        c.run(0.1)
    lp = c.last("LOCAL_POSITION_NED")
    assert lp.vy == pytest.approx(1.0, abs=0.15) and lp.y > 3.0
    assert -lp.z == pytest.approx(3.0, abs=0.3)
    target = c.last("POSITION_TARGET_LOCAL_NED")
    assert target.vy == pytest.approx(1.0) and math.isnan(target.x)


def test_offboard_is_reported_in_the_next_heartbeat(sim):
    _, c = sim
    take_off(c, 2.5)
    c.position_target(0.0, 0.0, -2.5)
    assert c.set_mode(6).result == ACCEPTED
    msgs = [m for m in c.run(1.2) if m.get_type() == "HEARTBEAT"]
    assert mode_of(msgs[0]) == Px4Mode.OFFBOARD


def test_offboard_loss_holds_then_lands_on_time(sim):
    _, c = sim
    take_off(c, 3.0)
    for _ in range(20):
        c.position_target(0.0, 0.0, -3.0)
        c.run(0.05)
        if _ == 0:
            assert c.set_mode(6).result == ACCEPTED
    t_last = c.t_ms * 1e-3
    msgs = c.run(8.0)  # no more setpoints
    beats = [(m.get_header().seq, m) for m in msgs if m.get_type() == "HEARTBEAT"]
    assert beats
    texts = [m for m in msgs if m.get_type() == "STATUSTEXT"]
    lost = next(m for m in texts if "offboard setpoints lost" in m.text)
    landing = next(m for m in texts if "Failsafe: landing" in m.text)
    # the failsafe is stamped by the telemetry around it; find its vehicle time
    t_lost = _time_of(msgs, lost)
    t_land = _time_of(msgs, landing)
    assert t_lost - t_last == pytest.approx(1.0, abs=0.2)  # COM_OF_LOSS_T
    assert t_land - t_lost == pytest.approx(5.0, abs=0.2)  # COM_FAIL_ACT_T
    c.run(10.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND


def _time_of(msgs, target) -> float:
    """Vehicle time of a message without a time stamp: the last stamped one before it."""
    t = 0.0
    for m in msgs:
        if m is target:
            return t
        stamp = getattr(m, "time_boot_ms", None)
        if stamp is not None:
            t = stamp * 1e-3
    raise AssertionError("message not found")


def test_offboard_setpoints_in_body_frame(sim):
    _, c = sim
    take_off(c, 3.0)
    c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 2e4)
    # facing east (heading 90 deg), 2 m forward in BODY_NED goes 2 m east
    for _ in range(60):
        c.position_target(0.0, 0.0, -3.0, yaw=math.pi / 2)
        c.run(0.1)
        if _ == 0:
            assert c.set_mode(6).result == ACCEPTED
    here = c.last("LOCAL_POSITION_NED")
    c.position_target(
        2.0, 0.0, 0.0, yaw=math.pi / 2, mask=0x09F8, frame=M.MAV_FRAME_BODY_OFFSET_NED
    )
    c.run(0.1)
    target = c.last("POSITION_TARGET_LOCAL_NED")
    assert target.y == pytest.approx(here.y + 2.0, abs=0.1)
    assert target.x == pytest.approx(here.x, abs=0.1)


def test_attitude_target_keeps_offboard_alive(sim):
    _, c = sim
    take_off(c, 3.0)
    q = (1.0, 0.0, 0.0, 0.0)
    for _ in range(30):
        c.conn.mav.set_attitude_target_send(0, 1, 1, 0b0000_0111, q, 0, 0, 0, 0.36)
        c.run(0.05)
        if _ == 0:
            assert c.set_mode(6).result == ACCEPTED
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.OFFBOARD
    att = c.last("ATTITUDE")
    assert abs(att.roll) < 0.05 and abs(att.pitch) < 0.05


def _fly_velocity(c: Client, vel: tuple[float, float, float], seconds: float) -> list:
    """Velocity setpoints (NED) at 20 Hz for `seconds`; everything the vehicle sent."""
    msgs = []
    for _ in range(round(seconds * 20)):
        c.position_target(0, 0, 0, vel=vel, mask=0x09C7)
        msgs += c.run(0.05)
    return msgs


def _texts(msgs: list, start: str) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT" and m.text.startswith(start)]


def test_setpoints_beyond_the_onboard_limits_are_limited_and_said_once(sim):
    _, c = sim
    take_off(c, 3.0)
    c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 5e4)
    c.position_target(0.0, 0.0, -3.0)
    assert c.set_mode(6).result == ACCEPTED
    assert not _texts(_fly_velocity(c, (0.0, 0.0, 0.0), 1.0), "Offboard")  # within: silent
    climb = _fly_velocity(c, (0.0, 0.0, -5.0), 3.0)  # 5 m/s up asked, MPC_Z_VEL_MAX_UP 1.5
    climbs = [-m.vz for m in climb if m.get_type() == "LOCAL_POSITION_NED"]
    assert max(climbs) < 1.5 + 0.15 and climbs[-1] > 1.2
    assert _texts(climb, "Offboard") == ["Offboard climb 5.0 m/s limited to 1.5 m/s"]
    fall = _fly_velocity(c, (0.0, 0.0, 4.0), 2.0)  # 4 m/s down asked, MPC_Z_VEL_MAX_DN 1
    assert max(m.vz for m in fall if m.get_type() == "LOCAL_POSITION_NED") < 1.0 + 0.15
    assert _texts(fall, "Offboard") == ["Offboard descent 4.0 m/s limited to 1 m/s"]
    dash = _fly_velocity(c, (10.0, 0.0, 0.0), 6.0)  # 10 m/s asked, MPC_XY_VEL_MAX 6
    speeds = [math.hypot(m.vx, m.vy) for m in dash if m.get_type() == "LOCAL_POSITION_NED"]
    assert max(speeds) < 6.0 + 0.3 and speeds[-1] > 4.5  # it settles near 5
    assert _texts(dash, "Offboard") == ["Offboard speed 10.0 m/s limited to 6 m/s"]
    # back within the limit, then beyond it again: a new episode, said again
    again = _fly_velocity(c, (0.0, 0.0, 0.0), 1.5) + _fly_velocity(c, (8.0, 0.0, 0.0), 0.5)
    assert _texts(again, "Offboard") == ["Offboard speed 8.0 m/s limited to 6 m/s"]
    # a 60-degree attitude asked for (roll about x, ENU/FLU = NED/FRD here), 35 allowed
    q = (math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0, 0.0)
    lean = []
    for _ in range(10):
        c.conn.mav.set_attitude_target_send(0, 1, 1, 0b0000_0111, q, 0, 0, 0, 0.5)
        lean += c.run(0.05)
    rolls = [abs(math.degrees(m.roll)) for m in lean if m.get_type() == "ATTITUDE"]
    assert max(rolls) < 35.0 + 3.0
    assert _texts(lean, "Offboard") == ["Offboard tilt 60 deg limited to 35 deg"]
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.OFFBOARD


# -- parameters -----------------------------------------------------------------------------


def test_parameter_list_is_complete_and_indexed(sim):
    _, c = sim
    c.conn.mav.param_request_list_send(1, 0)
    first = c.wait("PARAM_VALUE")
    seen = {first.param_index: first}
    while len(seen) < first.param_count:
        m = c.wait("PARAM_VALUE")
        seen[m.param_index] = m
    assert sorted(seen) == list(range(first.param_count))
    names = {m.param_id for m in seen.values()}
    for name in (
        "COM_OF_LOSS_T",
        "COM_OBL_RC_ACT",
        "MIS_TAKEOFF_ALT",
        "RTL_RETURN_ALT",
        "SYS_AUTOSTART",
        "HB_RATE_P",
        "HB_ATT_P",
        "HB_VEL_P",
        "HB_VEL_TI",
        "HB_VEL_TD",
        "HB_POS_P",
        "HB_POS_TI",
        "HB_POS_TD",
        "HB_ALT_C1",
        "HB_ALT_K1",
        "HB_ALT_EPS",
        "HB_ALT_PHI",
        "MPC_TILTMAX_AIR",
        "COM_FAIL_ACT_T",
    ):
        assert name in names, name
    values = {m.param_id: m for m in seen.values()}
    assert values["HB_VEL_P"].param_value == pytest.approx(0.24)
    assert values["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
    rc = values["COM_OBL_RC_ACT"]
    assert rc.param_type == M.MAV_PARAM_TYPE_INT32
    assert decode_value(rc.param_value, rc.param_type) == 4  # bytewise, not 4.0


def test_parameter_read_by_name_and_by_index(sim):
    _, c = sim
    c.conn.mav.param_request_read_send(1, 1, b"HB_POS_P", -1)
    m = c.wait("PARAM_VALUE")
    assert m.param_id == "HB_POS_P" and m.param_value == pytest.approx(0.7)
    c.conn.mav.param_request_read_send(1, 1, b"", m.param_index)
    assert c.wait("PARAM_VALUE").param_id == "HB_POS_P"
    c.conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    c.run(0.5)
    assert not [x for x in c.drain() if x.get_type() == "PARAM_VALUE"]


def test_parameter_set_takes_effect_and_out_of_range_is_refused(sim):
    vehicle, c = sim
    c.conn.mav.param_set_send(1, 1, b"HB_POS_P", 0.5, M.MAV_PARAM_TYPE_REAL32)
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "HB_POS_P")
    assert m.param_value == pytest.approx(0.5)
    assert vehicle.server.vehicle.params.controller.pos_p == 0.5
    c.conn.mav.param_set_send(1, 1, b"MPC_TILTMAX_AIR", 80.0, M.MAV_PARAM_TYPE_REAL32)
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_TILTMAX_AIR")
    assert m.param_value == pytest.approx(35.0)  # the old value, echoed
    c.run(0.1)
    assert any("MPC_TILTMAX_AIR" in t for t in statustexts(c))
    c.conn.mav.param_set_send(
        1, 1, b"COM_OBL_RC_ACT", encode_value(5, M.MAV_PARAM_TYPE_INT32), M.MAV_PARAM_TYPE_INT32
    )
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert decode_value(m.param_value, m.param_type) == 5
    c.conn.mav.param_set_send(1, 1, b"SYS_AUTOSTART", encode_value(1, 6), 6)
    m = c.wait("PARAM_VALUE", lambda m: m.param_id == "SYS_AUTOSTART")
    assert decode_value(m.param_value, m.param_type) == 4001  # read-only


def test_int_parameters_travel_bytewise():
    for v in (-1, -2, 0, 4001, 0x7FC00001):
        assert decode_value(encode_value(v, 6), 6) == v
    assert struct.pack("<f", encode_value(3, 6)) == struct.pack("<i", 3)


# -- missions -------------------------------------------------------------------------------


def square_mission(c: Client, side_m: float = 4.0, alt: float = 3.0) -> list:
    lat0, lon0 = 31.0252, 121.4337
    dlat = side_m / 110_850
    dlon = side_m / (111_320 * math.cos(math.radians(lat0)))
    pts = [(lat0 + dlat, lon0), (lat0 + dlat, lon0 + dlon), (lat0, lon0 + dlon), (lat0, lon0)]
    items = [
        M.MAVLink_mission_item_int_message(
            1,
            1,
            i,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            math.nan,
            round(lat * 1e7),
            round(lon * 1e7),
            alt,
            0,
        )
        for i, (lat, lon) in enumerate(pts)
    ]
    return items


def upload(c: Client, items: list, drop_first_request_of: int | None = None) -> object:
    c.conn.mav.mission_count_send(1, 1, len(items), 0)
    dropped = False
    again = None
    while True:
        m = again or c.wait("MISSION_REQUEST_INT", timeout=10)
        again = None
        if m.seq == drop_first_request_of and not dropped:
            dropped = True  # the item got lost: after its timeout the vehicle asks again
            again = next(x for x in c.run(0.3) if x.get_type() == "MISSION_REQUEST_INT")
            assert again.seq == m.seq
            continue
        c.conn.mav.send(items[m.seq])
        if m.seq == len(items) - 1:
            return c.wait("MISSION_ACK")


def test_mission_upload_download_clear(sim):
    _, c = sim
    items = square_mission(c)
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    c.conn.mav.mission_request_list_send(1, 1, 0)
    count = c.wait("MISSION_COUNT")
    assert count.count == 4 and count.mission_type == 0
    for i in range(4):
        c.conn.mav.mission_request_int_send(1, 1, i, 0)
        got = c.wait("MISSION_ITEM_INT")
        assert (got.seq, got.x, got.y, got.z) == (i, items[i].x, items[i].y, items[i].z)
    c.conn.mav.mission_ack_send(1, 1, 0, 0)
    c.conn.mav.mission_request_list_send(1, 1, 1)  # geofence: none
    assert c.wait("MISSION_COUNT").count == 0
    c.conn.mav.mission_clear_all_send(1, 1, 0)
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    c.conn.mav.mission_request_list_send(1, 1, 0)
    assert c.wait("MISSION_COUNT").count == 0


def test_a_lost_mission_item_is_asked_for_again(sim):
    vehicle, c = sim
    items = square_mission(c)
    ack = upload(c, items, drop_first_request_of=2)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert vehicle.server.endpoint.mission.retries == 1


def test_a_last_item_sent_again_gets_the_ack_again(sim):
    # the ground station missed the MISSION_ACK and sends the last item again (MAVSDK does):
    # PX4 answers with the ACK again; without it MAVSDK's upload times out on a lossy link
    _, c = sim
    items = square_mission(c)
    assert upload(c, items).type == M.MAV_MISSION_ACCEPTED
    c.conn.mav.send(items[-1])
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED


def test_a_bad_mission_item_is_refused(sim):
    _, c = sim
    items = square_mission(c)
    bad = M.MAVLink_mission_item_int_message(
        1, 1, 1, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 3.0, 0
    )
    c.conn.mav.mission_count_send(1, 1, 2, 0)
    assert c.wait("MISSION_REQUEST_INT").seq == 0
    c.conn.mav.send(items[0])
    assert c.wait("MISSION_REQUEST_INT").seq == 1
    c.conn.mav.send(bad)
    assert c.wait("MISSION_ACK").type == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_fly_a_four_waypoint_mission(sim):
    _, c = sim
    assert upload(c, square_mission(c)).type == M.MAV_MISSION_ACCEPTED
    assert c.set_mode(4, 4).result == ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    msgs = c.run(60.0)
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached[:4] == [0, 1, 2, 3]
    currents = {m.seq for m in msgs if m.get_type() == "MISSION_CURRENT"}
    assert {0, 1, 2, 3} <= currents
    lp = c.last("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 0.6 and -lp.z == pytest.approx(3.0, abs=0.3)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.LOITER  # holds at the end


def test_mission_set_current(sim):
    _, c = sim
    upload(c, square_mission(c))
    c.conn.mav.mission_set_current_send(1, 1, 2)
    c.run(1.5)
    assert c.last("MISSION_CURRENT").seq == 2
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 7).result == DENIED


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


# -- two vehicles ---------------------------------------------------------------------------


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


def test_no_parameter_loosens_the_fence_or_the_tilt_limit_in_the_air(sim):
    vehicle, c = sim
    take_off(c, 2.5)

    def set_(name: bytes, value: float) -> float:
        c.conn.mav.param_set_send(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32)
        return c.wait("PARAM_VALUE", lambda m: m.param_id == name.decode()).param_value

    assert set_(b"GF_MAX_HOR_DIST", 0.0) == pytest.approx(100.0)  # off: refused
    assert set_(b"GF_MAX_HOR_DIST", 500.0) == pytest.approx(100.0)  # wider: refused
    assert set_(b"GF_MAX_VER_DIST", 0.0) == pytest.approx(30.0)
    assert set_(b"MPC_TILTMAX_AIR", 45.0) == pytest.approx(35.0)
    c.run(0.1)
    assert "Parameter GF_MAX_HOR_DIST 500: armed, not loosened" in statustexts(c)
    assert set_(b"GF_MAX_VER_DIST", 30.0) == pytest.approx(30.0)  # the same: taken
    assert set_(b"GF_MAX_HOR_DIST", 50.0) == pytest.approx(50.0)  # tighter: taken
    assert set_(b"MPC_TILTMAX_AIR", 30.0) == pytest.approx(30.0)
    assert vehicle.server.vehicle.params.commander.geofence_radius == 50.0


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
