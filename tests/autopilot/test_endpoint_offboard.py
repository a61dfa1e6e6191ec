"""Offboard control through the endpoint, in lockstep: position, velocity, body-frame and
attitude setpoints, the heartbeat's mode, the loss failsafe on time, and the onboard limits
said once."""

import math

import pytest

from common.mavlink.px4 import Px4Mode
from tests.autopilot.endpoint_harness import ACCEPTED, M, mode_of, take_off
from tests.autopilot.mavlink_client import Client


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
