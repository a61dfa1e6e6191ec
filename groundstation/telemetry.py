"""What the ground station knows of its vehicle, decoded from MAVLink into the model's frames.

`VehicleTelemetry` keeps the latest of everything (mode, arming, landed state, position,
velocity, attitude, GPS, battery, home, the setpoint the vehicle uses) and is updated by the
link's reader thread, one message at a time. Frames change here, at the one boundary on
the ground station's side: LOCAL_POSITION_NED, ATTITUDE and friends arrive NED/FRD and are
kept as world ENU / body FLU (`common.frames`), like the trajectories they are compared with.
Readers on other threads take `snapshot()`, a consistent copy.
"""

from __future__ import annotations

import copy
import math
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from common.frames import euler_ned_to_enu, local_to_geodetic, ned_to_enu
from common.mavlink.dialect import mavlink
from common.mavlink.px4 import Px4Mode

__all__ = ["Position", "StatusText", "VehicleTelemetry"]

M = mavlink
LANDED = {
    M.MAV_LANDED_STATE_UNDEFINED: "unknown",
    M.MAV_LANDED_STATE_ON_GROUND: "on ground",
    M.MAV_LANDED_STATE_IN_AIR: "in air",
    M.MAV_LANDED_STATE_TAKEOFF: "taking off",
    M.MAV_LANDED_STATE_LANDING: "landing",
}
TEXTS_KEPT = 200


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT: when (ground station clock), how severe, what."""

    time: float
    severity: int
    text: str


@dataclass(frozen=True)
class Position:
    """A position sample (world ENU) stamped with the ground station's clock."""

    time: float
    pos: np.ndarray
    vel: np.ndarray


@dataclass
class VehicleTelemetry:
    """Latest known state of the vehicle (world ENU, body FLU, SI)."""

    sysid: int = 0
    mode: Px4Mode | None = None
    armed: bool = False
    system_status: int = 0
    landed_state: int = M.MAV_LANDED_STATE_UNDEFINED
    pos_enu: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    vel_enu: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    euler_enu: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    rates_flu: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    target_enu: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    gps_fix: int = 0
    satellites: int = 0
    battery_voltage: float = math.nan
    battery_remaining: float = math.nan  # 0..1
    prearm_ok: bool = False
    home_lla: tuple[float, float, float] | None = None
    home_enu: np.ndarray | None = None
    origin_lla: tuple[float, float, float] | None = None
    mission_current: int = -1
    mission_state: int = 0
    position_time: float = math.nan  # when pos_enu was sampled (ground clock)
    heartbeat_time: float = math.nan
    texts: deque = field(default_factory=lambda: deque(maxlen=TEXTS_KEPT))
    _chunks: dict = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __getstate__(self) -> dict:
        # a snapshot crosses to the console's process; its lock stays here
        state = self.__dict__.copy()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    @property
    def landed(self) -> str:
        """'on ground', 'in air', 'taking off', 'landing' or 'unknown'."""
        return LANDED.get(self.landed_state, "unknown")

    def _join_chunks(self, msg: object) -> str | None:
        """MAVLink 2 splits long texts into 50-character chunks sharing an id; the whole
        text, once its last (shorter) chunk is in, or None while parts are missing."""
        chunk_id = getattr(msg, "id", 0)
        if not chunk_id:
            return msg.text
        parts = self._chunks.setdefault(chunk_id, {})
        parts[getattr(msg, "chunk_seq", 0)] = msg.text
        if len(msg.text.encode("utf-8")) < 50:
            del self._chunks[chunk_id]
            return "".join(parts[k] for k in sorted(parts))
        if len(self._chunks) > 16:  # abandoned texts
            self._chunks.pop(next(iter(self._chunks)))
        return None

    def snapshot(self) -> VehicleTelemetry:
        """A consistent copy for another thread."""
        with self._lock:
            out = copy.copy(self)
            out.pos_enu = self.pos_enu.copy()
            out.vel_enu = self.vel_enu.copy()
            out.target_enu = self.target_enu.copy()
            out.texts = deque(self.texts, maxlen=TEXTS_KEPT)
            out._lock = threading.Lock()
            return out

    def update(self, msg: object, now: float) -> Position | StatusText | None:
        """Take one message from the vehicle; returns a new position or text, if it was one."""
        kind = msg.get_type()
        with self._lock:
            if kind == "HEARTBEAT":
                self.heartbeat_time = now
                self.mode = (
                    Px4Mode.from_custom_mode(msg.custom_mode)
                    if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    else None
                )
                self.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                self.system_status = msg.system_status
            elif kind == "LOCAL_POSITION_NED":
                self.pos_enu = ned_to_enu((msg.x, msg.y, msg.z))
                self.vel_enu = ned_to_enu((msg.vx, msg.vy, msg.vz))
                self.position_time = now
                return Position(now, self.pos_enu.copy(), self.vel_enu.copy())
            elif kind == "ATTITUDE":
                self.euler_enu = euler_ned_to_enu(msg.roll, msg.pitch, msg.yaw)
                self.rates_flu = (msg.rollspeed, -msg.pitchspeed, -msg.yawspeed)
            elif kind == "POSITION_TARGET_LOCAL_NED":
                self.target_enu = ned_to_enu((msg.x, msg.y, msg.z))
            elif kind == "EXTENDED_SYS_STATE":
                self.landed_state = msg.landed_state
            elif kind == "GPS_RAW_INT":
                self.gps_fix = msg.fix_type
                self.satellites = msg.satellites_visible
            elif kind == "SYS_STATUS":
                self.battery_voltage = msg.voltage_battery / 1000.0
                if msg.battery_remaining >= 0:
                    self.battery_remaining = msg.battery_remaining / 100.0
                self.prearm_ok = bool(
                    msg.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
                )
            elif kind == "BATTERY_STATUS" and msg.battery_remaining >= 0:
                self.battery_remaining = msg.battery_remaining / 100.0
            elif kind == "HOME_POSITION":
                self.home_lla = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
                self.home_enu = ned_to_enu((msg.x, msg.y, msg.z))
                self.origin_lla = _origin_of(self.home_lla, self.home_enu)
            elif kind == "MISSION_CURRENT":
                self.mission_current = msg.seq
                self.mission_state = getattr(msg, "mission_state", 0)
            elif kind == "STATUSTEXT":
                whole = self._join_chunks(msg)
                if whole is None:
                    return None
                text = StatusText(now, msg.severity, whole)
                self.texts.append(text)
                return text
        return None


def _origin_of(
    home_lla: tuple[float, float, float], home_enu: np.ndarray
) -> tuple[float, float, float]:
    """The geodetic point of the local origin, from home's geodetic and local positions."""
    return local_to_geodetic(-home_enu, home_lla)
