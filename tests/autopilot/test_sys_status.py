"""SYS_STATUS's sensor bits as PX4 sets them, and the geofence's as MAVProxy and
QGroundControl read them (docs/px4-compat.md, "SYS_STATUS").

GIVEN the simulated vehicle in lockstep (or a scripted state, for the bridge's sensors),
WHEN a client connects, flies, and leaves the fence, THEN each bit is true to what the
vehicle has, and MAVProxy's own fence rule says "fence breach" only on a breach."""

from __future__ import annotations

import dataclasses

import numpy as np

from autopilot.commander import Commander
from autopilot.telemetry import LinkCounters, TelemetryBuilder
from sim.battery import BatteryState
from sim.gains import CommanderParams
from tests.autopilot.conftest import vehicle_state
from tests.autopilot.endpoint_harness import M, start, statustexts, take_off

GEOFENCE = M.MAV_SYS_STATUS_GEOFENCE
PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)
NOT_MAPPED_BY_PX4 = (
    M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_TERRAIN
    | M.MAV_SYS_STATUS_SENSOR_OPTICAL_FLOW
)
ATTITUDE = M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
RC = M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
BATTERY = M.MAV_SYS_STATUS_SENSOR_BATTERY


def bits(m, bit: int) -> tuple[bool, bool, bool]:
    """(present, enabled, healthy) of `bit` in SYS_STATUS `m`."""
    return (
        m.onboard_control_sensors_present & bit == bit,
        m.onboard_control_sensors_enabled & bit == bit,
        m.onboard_control_sensors_health & bit == bit,
    )


class MavproxyFence:
    """MAVProxy's fence module's rule, as written in ArduPilot/MAVProxy
    `MAVProxy/modules/mavproxy_fence.py` at f76c4d3d2f184228af6276f107526fd91b495414:
    `__init__` (lines 34-38) starts with present False, enabled False, healthy True, and
    `handle_sys_status` (lines 210-233), for every SYS_STATUS of the primary vehicle, says
    "fence present" / "fence removed", "fence enabled" / "fence disabled" on a change of the
    MAV_SYS_STATUS_GEOFENCE present and enabled bits, and "fence OK" / "fence breach" on a
    change of its health bit: the first SYS_STATUS with that bit clear says "fence breach",
    whatever present and enabled say. MAVProxy is not installed here, so the rule is
    copied (the module is loaded by default: `--default-modules` includes `fence`)."""

    def __init__(self) -> None:
        self.present = False
        self.enabled = False
        self.healthy = True
        self.said: list[str] = []

    def handle_sys_status(self, m) -> None:
        present, enabled, healthy = bits(m, GEOFENCE)
        if not self.present and present:
            self.said.append("fence present")
        elif self.present and not present:
            self.said.append("fence removed")
        self.present = present
        if not self.enabled and enabled:
            self.said.append("fence enabled")
        elif self.enabled and not enabled:
            self.said.append("fence disabled")
        self.enabled = enabled
        if not self.healthy and healthy:
            self.said.append("fence OK")
        elif self.healthy and not healthy:
            self.said.append("fence breach")
        self.healthy = healthy


def sys_statuses(messages) -> list:
    return [m for m in messages if m.get_type() == "SYS_STATUS"]


def set_param(c, name: bytes, value: float) -> None:
    c.conn.mav.param_set_send(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32)
    c.wait("PARAM_VALUE", lambda m: m.param_id == name.decode())


# -- the simulated vehicle -------------------------------------------------------------


def test_the_fence_and_the_sensors_on_connecting(sim):
    _, c = sim
    s = c.last("SYS_STATUS")
    assert bits(s, GEOFENCE) == (True, True, True)  # GF_MAX_HOR_DIST 100 m, GF_MAX_VER_DIST 30 m
    assert bits(s, PREARM) == (True, True, True)
    assert s.onboard_control_sensors_present & SENSORS == SENSORS
    assert s.onboard_control_sensors_enabled & SENSORS == SENSORS
    assert s.onboard_control_sensors_health & SENSORS == SENSORS
    # what PX4 maps but no check reports present: present 0, enabled 0, health 1
    assert bits(s, ATTITUDE) == (False, False, True)
    assert bits(s, RC) == (False, False, True)  # no R/C on the simulator
    # what PX4 does not map: 0 everywhere
    for field in ("present", "enabled", "health"):
        assert getattr(s, f"onboard_control_sensors_{field}") & NOT_MAPPED_BY_PX4 == 0


def test_no_fence_no_fence_bits_and_no_breach():
    vehicle, c = start()
    try:
        set_param(c, b"GF_MAX_HOR_DIST", 0.0)
        set_param(c, b"GF_MAX_VER_DIST", 0.0)
        statuses = sys_statuses(c.run(2.0))
        assert statuses
        assert all(bits(s, GEOFENCE) == (False, False, True) for s in statuses)
    finally:
        c.close()
        vehicle.stop()


def test_a_breach_clears_the_fence_and_prearm_health_until_back_inside():
    vehicle, c = start()
    try:
        set_param(c, b"GF_MAX_VER_DIST", 2.0)  # the take-off to 3 m leaves it
        c.run(2.0)  # the estimator settles
        fence = MavproxyFence()
        for s in sys_statuses(c.received):
            fence.handle_sys_status(s)
        take_off(c, 3.0)
        seen = c.received[:]
        seen += c.run(40.0)  # the return (RTL_RETURN_ALT 8 m, outside) and the landing
        statuses = sys_statuses(seen)
        breached = [s for s in statuses if not bits(s, GEOFENCE)[2]]
        assert breached, "no SYS_STATUS with the fence's health clear"
        assert all(bits(s, GEOFENCE)[:2] == (True, True) for s in statuses)
        assert all(not bits(s, PREARM)[2] for s in breached)  # PX4: no arming while outside
        assert "Geofence breached: returning" in statustexts(c)
        assert bits(statuses[-1], GEOFENCE) == (True, True, True)  # landed at home: inside
        for s in statuses:
            fence.handle_sys_status(s)
        assert fence.said == ["fence present", "fence enabled", "fence breach", "fence OK"]
    finally:
        c.close()
        vehicle.stop()


def test_mavproxy_says_no_fence_breach_on_connecting_or_flying():
    vehicle, c = start()
    try:
        fence = MavproxyFence()
        c.run(2.0)
        take_off(c, 3.0)
        c.run(10.0)
        statuses = sys_statuses(c.received)
        assert len(statuses) > 5
        for s in statuses:
            fence.handle_sys_status(s)
        assert fence.said == ["fence present", "fence enabled"]
    finally:
        c.close()
        vehicle.stop()


def test_the_rule_cries_breach_at_a_vehicle_without_fence_bits():
    # the vehicle before: no GEOFENCE bit at all, as PX4 sends it (the symptom)
    fence = MavproxyFence()
    s = M.MAVLink_sys_status_message(0x2F, 0x2F, 0x2F, 0, 12000, 0, 80, 0, 0, 0, 0, 0, 0)
    fence.handle_sys_status(s)
    fence.handle_sys_status(s)
    assert fence.said == ["fence breach"]


# -- a scripted state: the bridge's sensors ---------------------------------------------


def builder(params: CommanderParams | None = None) -> TelemetryBuilder:
    commander = Commander(params or CommanderParams(), (31.0, 121.0, 5.0))
    return TelemetryBuilder(1, (31.0, 121.0, 5.0), commander, LinkCounters(), epoch=1.0)


def test_the_bridge_reports_its_rc_and_a_battery_only_once_heard():
    t = builder()
    st = dataclasses.replace(vehicle_state(1.0, landed=True), rc_ok=True)
    s = t.sys_status(st)
    assert bits(s, RC) == (True, True, True)
    assert bits(s, BATTERY) == (True, True, True)
    s = t.sys_status(dataclasses.replace(st, rc_ok=False))  # the R/C link lost
    assert bits(s, RC) == (True, True, False)
    no_status = BatteryState(0.0, 0.0, 0.0, 0.0)  # no LL_STATUS yet: no voltage
    s = t.sys_status(dataclasses.replace(st, battery=no_status))
    assert bits(s, BATTERY) == (False, True, False)  # PX4: required and missing


def test_sensors_that_fail_are_enabled_and_unhealthy():
    t = builder()
    st = vehicle_state(1.0, landed=True)
    s = t.sys_status(dataclasses.replace(st, estimator_ok=False, position_ok=False))
    gps = M.MAV_SYS_STATUS_SENSOR_GPS
    assert bits(s, gps) == (False, False, True)  # not fused, but the fix is good
    assert bits(s, ATTITUDE) == (False, True, False)
    assert bits(s, M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL) == (True, True, False)
    assert not bits(s, PREARM)[2]
    low = BatteryState(11.0, 2.0, 0.2, 900.0)  # under BAT_LOW_THR (25 %): PX4 warns
    s = t.sys_status(dataclasses.replace(st, battery=low))
    assert bits(s, BATTERY) == (True, True, False)


def test_the_fence_bits_follow_the_position_from_home():
    t = builder(CommanderParams(geofence_radius=20.0, geofence_height=0.0))
    inside = t.sys_status(vehicle_state(1.0, (19.0, 0.0, 50.0)))
    assert bits(inside, GEOFENCE) == (True, True, True)
    outside = t.sys_status(vehicle_state(1.0, (21.0, 0.0, 3.0)))
    assert bits(outside, GEOFENCE) == (True, True, False)
    assert not bits(outside, PREARM)[2]
    t.commander.home_enu = np.array([10.0, 0.0, 0.0])  # a new home: inside again
    assert bits(t.sys_status(vehicle_state(1.0, (21.0, 0.0, 3.0))), GEOFENCE)[2]
