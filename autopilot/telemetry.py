"""Telemetry: the messages a PX4 quadrotor streams or sends on request, built from a
`VehicleState` and the commander, and the link counters that SYS_STATUS reports.

Frames change here and nowhere else on the way out: the state is world ENU / body FLU
(`common.frames`), MAVLink is local NED / body FRD. When each message is due on a link is
`autopilot.streams`' job.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from autopilot.commander import Commander
from autopilot.sensor_bits import sensor_bits
from autopilot.vehicle_backend import VehicleState
from common.frames import (
    enu_to_ned,
    enu_to_ned_floats,
    euler_enu_to_ned,
    local_to_geodetic,
    quat_enu_flu_to_ned_frd,
    rates_flu_to_frd,
    yaw_enu_to_ned,
)
from common.mavlink.dialect import IGNORE_YAW, IGNORE_YAW_RATE, VECTOR_BITS, Message, mavlink
from common.mavlink.px4 import Px4Mode
from sim.rotation import quat_from_euler
from sim.setpoint import empty_setpoint

if TYPE_CHECKING:
    from sim.vehicle import TrueState

__all__ = ["LinkCounters", "TelemetryBuilder"]

M = mavlink
PX4_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
"""AUTOPILOT_VERSION.flight_sw_version: the PX4 release whose MAVLink behaviour this follows
(1.15.0, official); QGroundControl warns below 1.4.1."""
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
"""What this vehicle really does (no fence or rally plans, no FTP, no terrain)."""

COUNT_MAX = 65535
"""The most a SYS_STATUS error counter holds (uint16)."""


@dataclass
class LinkCounters:
    """What went wrong on the links, reported in SYS_STATUS."""

    bad_packets: int = 0  # garbage, bad CRC, truncated, unknown ids, bad signatures
    bad_signatures: int = 0  # with signing on: unsigned, wrongly signed or replayed
    refused: int = 0  # setpoints and commands refused as invalid (NaN, absurd)
    other_system: int = 0  # messages addressed to another system
    faults: int = 0  # messages whose handling failed (a bug: logged with its traceback)
    received: int = 0
    setpoints: int = 0  # offboard setpoints that came (duplicates too)
    setpoints_applied: int = 0  # of those, given to the commander
    setpoints_refused: int = 0  # of those, refused as invalid (also in `refused`)
    _full: set[str] = field(default_factory=set)

    def reported(self, link_errors: int) -> dict[str, int]:
        """The counts SYS_STATUS carries, by field name (`link_errors`: the serial line's)."""
        return {
            "errors_comm": self.bad_packets,
            "errors_count1": self.refused,
            "errors_count2": self.other_system,
            "errors_count3": link_errors,
            "errors_count4": self.faults,
        }

    def newly_full(self, link_errors: int) -> list[str]:
        """The SYS_STATUS fields whose count passed their 16 bits since the last call: the
        field stays at 65535 from then on, so a reader must be told once."""
        full = [k for k, v in self.reported(link_errors).items() if v > COUNT_MAX]
        new = [k for k in full if k not in self._full]
        self._full.update(new)
        return new


@dataclass
class TelemetryBuilder:
    """Builds every streamed or requested message for one vehicle."""

    sysid: int
    origin: tuple[float, float, float]
    commander: Commander
    counters: LinkCounters
    epoch: float = 0.0  # wall time [s since 1970] at the vehicle's boot
    battery_cells: int = 3
    setpoint: np.ndarray = field(default_factory=empty_setpoint)
    """The setpoint record being flown (the endpoint sets it every tick)."""
    truth: Callable[[], TrueState] | None = None
    """The vehicle's true state, where it knows it (the simulator; not the bridge): sent as
    HIL_STATE_QUATERNION, which only a vehicle with one can build."""

    def __post_init__(self) -> None:
        if not self.epoch:
            self.epoch = time.time()
        self._builders: dict[int, Callable[[VehicleState], Message]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            M.MAVLINK_MSG_ID_ATTITUDE_TARGET: self.attitude_target,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: self.position_target_local_ned,
            M.MAVLINK_MSG_ID_ALTITUDE: self.altitude,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
        }
        if self.truth is not None:
            self._builders[M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION] = self.hil_state_quaternion

    def can_build(self, msg_id: int) -> bool:
        """This message can be streamed or requested."""
        return msg_id in self._builders

    def build(self, msg_id: int, st: VehicleState) -> Message:
        """The message `msg_id` for state `st`."""
        return self._builders[msg_id](st)

    # -- helpers ------------------------------------------------------------------------

    @staticmethod
    def _ms(st: VehicleState) -> int:
        return int(st.time * 1000) & 0xFFFFFFFF

    def _lla(self, pos_enu: np.ndarray) -> tuple[float, float, float]:
        return local_to_geodetic(pos_enu, self.origin)

    # -- messages -----------------------------------------------------------------------

    def heartbeat(self, st: VehicleState) -> Message:
        """HEARTBEAT as a PX4 quadrotor: custom-mode flag always, armed flag when armed."""
        c = self.commander
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if c.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if c.mode in (Px4Mode.POSCTL,):
            base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif c.mode == Px4Mode.OFFBOARD or c.mode.is_auto:
            base |= (
                M.MAV_MODE_FLAG_AUTO_ENABLED
                | M.MAV_MODE_FLAG_GUIDED_ENABLED
                | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            )
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR,
            M.MAV_AUTOPILOT_PX4,
            base,
            c.mode.custom_mode,
            c.system_status(),
            3,
        )

    def sys_status(self, st: VehicleState) -> Message:
        """SYS_STATUS: sensors, battery, and the link error counters."""
        b = st.battery
        n = self.counters
        drop = int(10000 * n.bad_packets / max(1, n.received + n.bad_packets))
        return M.MAVLink_sys_status_message(
            *sensor_bits(st, self.commander),
            100,
            int(b.voltage * 1000),
            int(b.current * 100),
            int(round(b.remaining * 100)),
            min(drop, 10000),
            *(min(v, COUNT_MAX) for v in n.reported(st.link_errors).values()),
        )

    def system_time(self, st: VehicleState) -> Message:
        """SYSTEM_TIME: wall time of boot plus the vehicle's time."""
        return M.MAVLink_system_time_message(int((self.epoch + st.time) * 1e6), self._ms(st))

    def gps_raw_int(self, st: VehicleState) -> Message:
        """GPS_RAW_INT of the receiver's latest fix."""
        g = st.gps
        lat, lon, alt = self._lla(g.pos_enu)
        speed = math.hypot(g.vel_enu[0], g.vel_enu[1])
        cog = (math.degrees(yaw_enu_to_ned(math.atan2(g.vel_enu[1], g.vel_enu[0]))) + 360) % 360
        return M.MAVLink_gps_raw_int_message(
            int(st.time * 1e6),
            g.fix_type,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            int(g.hdop * 100),
            int(g.hdop * 150),
            int(speed * 100),
            int(cog * 100) if speed > 0.2 else 65535,
            g.satellites,
        )

    def attitude(self, st: VehicleState) -> Message:
        """ATTITUDE (NED/FRD)."""
        roll, pitch, yaw = euler_enu_to_ned(*st.euler_enu)
        w = st.omega_flu  # FLU -> FRD as plain floats (50 Hz: no array to build)
        return M.MAVLink_attitude_message(
            self._ms(st), roll, pitch, yaw, float(w[0]), -float(w[1]), -float(w[2])
        )

    def attitude_quaternion(self, st: VehicleState) -> Message:
        """ATTITUDE_QUATERNION (FRD in NED)."""
        q = quat_enu_flu_to_ned_frd(st.q_enu_flu)
        w = rates_flu_to_frd(st.omega_flu)
        return M.MAVLink_attitude_quaternion_message(
            self._ms(st), q[0], q[1], q[2], q[3], w[0], w[1], w[2], (0, 0, 0, 0)
        )

    def attitude_target(self, st: VehicleState) -> Message:
        """ATTITUDE_TARGET: the attitude and body-rate setpoints the loops are given (for
        identifying the rate loop from a log)."""
        roll, pitch, yaw = st.att_sp_enu
        q = quat_enu_flu_to_ned_frd(quat_from_euler(roll, pitch, yaw))
        w = rates_flu_to_frd(np.nan_to_num(st.rate_sp_flu))
        return M.MAVLink_attitude_target_message(
            self._ms(st), 0, q.tolist(), w[0], w[1], w[2], min(1.0, max(0.0, st.thrust))
        )

    def local_position_ned(self, st: VehicleState) -> Message:
        """LOCAL_POSITION_NED of the estimate."""
        p, v = enu_to_ned_floats(st.pos_enu), enu_to_ned_floats(st.vel_enu)  # 50 Hz
        return M.MAVLink_local_position_ned_message(
            self._ms(st), p[0], p[1], p[2], v[0], v[1], v[2]
        )

    def hil_state_quaternion(self, st: VehicleState) -> Message:
        """HIL_STATE_QUATERNION of the simulator's true state, as PX4 SITL streams its ground
        truth (the `vehicle_*_groundtruth` topics): stamped with the truth's own time [us
        since boot], attitude (FRD in NED) and body rates as floats, the position geodetic
        (1e-7 degrees, mm AMSL), the velocity NED [cm/s]; airspeeds and accelerations 0
        (PX4 sends no airspeed either)."""
        if self.truth is None:
            raise ValueError("this vehicle has no ground truth")
        tr = self.truth()
        q = quat_enu_flu_to_ned_frd(tr.q_WB)
        wx, wy, wz = tr.omega_B.tolist()  # FLU -> FRD and ENU -> NED as plain floats (50 Hz)
        lat, lon, alt = self._lla(tr.pos_W)
        ve, vn, vu = tr.vel_W.tolist()
        return M.MAVLink_hil_state_quaternion_message(
            round(tr.time * 1e6),
            q.tolist(),
            wx,
            -wy,
            -wz,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            round(vn * 100),
            round(ve * 100),
            round(-vu * 100),
            0,
            0,
            0,
            0,
            0,
        )

    def global_position_int(self, st: VehicleState) -> Message:
        """GLOBAL_POSITION_INT from the estimate and the local origin."""
        lat, lon, alt = self._lla(st.pos_enu)
        v = enu_to_ned(st.vel_enu)
        rel = st.pos_enu[2] - self.commander.home_enu[2]
        hdg = (math.degrees(yaw_enu_to_ned(st.euler_enu[2])) + 360.0) % 360.0
        return M.MAVLink_global_position_int_message(
            self._ms(st),
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            round(rel * 1000),
            int(v[0] * 100),
            int(v[1] * 100),
            int(v[2] * 100),
            int(hdg * 100) % 36000,
        )

    def mission_current(self, st: VehicleState) -> Message:
        """MISSION_CURRENT: the item flown (or next) and the plan's size."""
        nav = self.commander.nav
        return M.MAVLink_mission_current_message(
            nav.mission_seq, len(nav.mission), nav.mission_state, 0
        )

    def vfr_hud(self, st: VehicleState) -> Message:
        """VFR_HUD: speeds, heading, throttle, altitude, climb."""
        ground = math.hypot(st.vel_enu[0], st.vel_enu[1])
        hdg = int((math.degrees(yaw_enu_to_ned(st.euler_enu[2])) + 360.0) % 360.0)
        return M.MAVLink_vfr_hud_message(
            ground,
            ground,
            hdg,
            int(round(st.thrust * 100)),
            self.origin[2] + st.pos_enu[2],
            st.vel_enu[2],
        )

    def position_target_local_ned(self, st: VehicleState) -> Message:
        """POSITION_TARGET_LOCAL_NED: the setpoint in use (unset fields NaN and masked)."""
        sp = self.setpoint[0]
        mask = 0
        pos = enu_to_ned(sp["pos"])
        vel = enu_to_ned(sp["vel"])
        acc = enu_to_ned(sp["acc"])
        for vector, bits in zip((pos, vel, acc), VECTOR_BITS, strict=True):
            for i in range(3):
                mask |= bits[i] if not math.isfinite(vector[i]) else 0
        yaw = yaw_enu_to_ned(sp["yaw"]) if math.isfinite(sp["yaw"]) else math.nan
        mask |= IGNORE_YAW if not math.isfinite(yaw) else 0
        mask |= IGNORE_YAW_RATE
        return M.MAVLink_position_target_local_ned_message(
            self._ms(st), M.MAV_FRAME_LOCAL_NED, int(mask), *pos, *vel, *acc, yaw, math.nan
        )

    def altitude(self, st: VehicleState) -> Message:
        """ALTITUDE: AMSL, local, relative to home."""
        amsl = self.origin[2] + st.pos_enu[2]
        rel = st.pos_enu[2] - self.commander.home_enu[2]
        return M.MAVLink_altitude_message(
            int(st.time * 1e6), amsl, amsl, st.pos_enu[2], rel, math.nan, max(0.0, rel)
        )

    def battery_status(self, st: VehicleState) -> Message:
        """BATTERY_STATUS of the flight pack (cell voltages as the pack's average)."""
        b = st.battery
        cells = self.battery_cells
        volts = [int(b.voltage / cells * 1000)] * cells + [65535] * (10 - cells)
        remaining_s = int(b.remaining * 1200) if b.current > 1.0 else 0
        return M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            32767,
            volts,
            int(b.current * 100),
            int(b.consumed_mah),
            -1,
            int(round(b.remaining * 100)),
            remaining_s,
        )

    def home_position(self, st: VehicleState) -> Message:
        """HOME_POSITION: where the vehicle was armed (or booted)."""
        home = self.commander.home_enu
        lat, lon, alt = self._lla(home)
        h = enu_to_ned(home)
        return M.MAVLink_home_position_message(
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            h[0],
            h[1],
            h[2],
            (1.0, 0.0, 0.0, 0.0),
            0.0,
            0.0,
            0.0,
            int(st.time * 1e6),
        )

    def extended_sys_state(self, st: VehicleState) -> Message:
        """EXTENDED_SYS_STATE: multicopter, and the landed state."""
        return M.MAVLink_extended_sys_state_message(
            M.MAV_VTOL_STATE_MC, self.commander.landed_state(st)
        )

    def autopilot_version(self, st: VehicleState) -> Message:
        """AUTOPILOT_VERSION with honest capability bits."""
        custom = list(b"hbgcs\0\0\0")
        return M.MAVLink_autopilot_version_message(
            CAPABILITIES,
            PX4_VERSION,
            0,
            0,
            0,
            custom,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x4842_0000_0000 | self.sysid,
        )
