"""What the ground station knows of its vehicle, decoded from MAVLink into the model's frames.

`VehicleTelemetry` keeps the latest of everything (mode, arming, landed state, position,
velocity, attitude, GPS, battery, home, the setpoint the vehicle uses) and is updated by the
link's reader thread, one message at a time. Frames change here, at the one boundary on
the ground station's side: LOCAL_POSITION_NED, ATTITUDE and friends arrive NED/FRD and are
kept as world ENU / body FLU (`common.frames`), like the trajectories they are compared with.
Readers on other threads take `snapshot()`, a consistent copy.

A vehicle can send any number (PX4's NaN, a bad radio's, a buggy one's): what cannot be taken
is not, and is counted (`ignored`): a LOCAL_POSITION_NED or HOME_POSITION that is not a
place (a NaN or infinity in it, a home off the globe) leaves the last good one in place, so
that a watch judging the position is not blinded by a NaN; MAVLink's "unknown" values stay
unknown (a battery at -1 % or above 100 %, a voltage of UINT16_MAX, a landed state this
dialect does not have). tests/groundstation/test_telemetry_boundaries.py sends every field
of every message decoded here at the extremes of its type.
"""

from __future__ import annotations

import copy
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from common.frames import euler_ned_to_enu, local_to_geodetic, ned_to_enu, rates_frd_to_flu
from common.mavlink.dialect import LandedState, Message, mavlink
from common.mavlink.px4 import Px4Mode

__all__ = ["Position", "StatusText", "VehicleTelemetry"]

M = mavlink
TEXTS_KEPT = 200
UNKNOWN_VOLTAGE = 2**16 - 1
"""SYS_STATUS.voltage_battery when the vehicle does not know it (MAVLink: UINT16_MAX)."""
LANDED_STATES = frozenset(s.value for s in LandedState)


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
    landed: LandedState = LandedState.UNDEFINED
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
    armed_at_enu: np.ndarray | None = None
    """Where the vehicle was when it armed (this flight's home for the ground station: the
    position it reported as it accepted the arm command, or as its heartbeat first showed it
    armed); None while disarmed."""
    origin_lla: tuple[float, float, float] | None = None
    mission_current: int = -1
    mission_state: int = 0
    ignored: int = 0
    """Messages whose values could not be taken (a position of no number, a home off the
    globe): the last good values stay."""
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

    def mark_armed(self) -> None:
        """The vehicle accepted an arm command: where it is now is this flight's home."""
        with self._lock:
            if np.all(np.isfinite(self.pos_enu)):
                self.armed_at_enu = self.pos_enu.copy()

    def _join_chunks(self, msg: Message) -> str | None:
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

    def update(self, msg: Message, now: float) -> Position | StatusText | None:
        """Take one message from the vehicle; returns a new position or text, if it was one."""
        take = _DECODERS.get(msg.get_type())
        if take is None:
            return None
        with self._lock:
            return take(self, msg, now)

    def _on_heartbeat(self, msg: Message, now: float) -> None:
        self.heartbeat_time = now
        custom = msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        self.mode = Px4Mode.from_custom_mode(msg.custom_mode) if custom else None
        armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        if not armed:
            self.armed_at_enu = None
        elif self.armed_at_enu is None and np.all(np.isfinite(self.pos_enu)):
            self.armed_at_enu = self.pos_enu.copy()  # armed by someone else
        self.armed = armed
        self.system_status = msg.system_status

    def _on_local_position(self, msg: Message, now: float) -> Position | None:
        if not all(map(math.isfinite, (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))):
            self.ignored += 1  # not a position: the last one stays
            return None
        self.pos_enu = ned_to_enu((msg.x, msg.y, msg.z))
        self.vel_enu = ned_to_enu((msg.vx, msg.vy, msg.vz))
        self.position_time = now
        return Position(now, self.pos_enu.copy(), self.vel_enu.copy())

    def _on_attitude(self, msg: Message, now: float) -> None:
        self.euler_enu = euler_ned_to_enu(msg.roll, msg.pitch, msg.yaw)
        rates = rates_frd_to_flu((msg.rollspeed, msg.pitchspeed, msg.yawspeed))
        self.rates_flu = (float(rates[0]), float(rates[1]), float(rates[2]))

    def _on_target(self, msg: Message, now: float) -> None:
        self.target_enu = ned_to_enu((msg.x, msg.y, msg.z))

    def _on_extended_state(self, msg: Message, now: float) -> None:
        known = msg.landed_state in LANDED_STATES
        self.landed = LandedState(msg.landed_state) if known else LandedState.UNDEFINED

    def _on_gps(self, msg: Message, now: float) -> None:
        self.gps_fix = msg.fix_type
        self.satellites = msg.satellites_visible

    def _on_sys_status(self, msg: Message, now: float) -> None:
        volts = msg.voltage_battery
        self.battery_voltage = math.nan if volts == UNKNOWN_VOLTAGE else volts / 1000.0
        self._take_remaining(msg.battery_remaining)
        self.prearm_ok = bool(msg.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)

    def _on_battery(self, msg: Message, now: float) -> None:
        self._take_remaining(msg.battery_remaining)

    def _take_remaining(self, percent: int) -> None:
        """A battery's charge [%]: -1 is unknown, and so is anything beyond 0-100."""
        if 0 <= percent <= 100:
            self.battery_remaining = percent / 100.0

    def _on_home(self, msg: Message, now: float) -> None:
        lla = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        enu = ned_to_enu((msg.x, msg.y, msg.z))
        origin = _origin_of(lla, enu) if np.all(np.isfinite(enu)) else (math.nan,) * 3
        if not (_on_the_globe(lla) and _on_the_globe(origin)):
            self.ignored += 1  # no home (nor origin): the last one stays
            return
        self.home_lla, self.home_enu, self.origin_lla = lla, enu, origin

    def _on_mission_current(self, msg: Message, now: float) -> None:
        self.mission_current = msg.seq
        self.mission_state = getattr(msg, "mission_state", 0)

    def _on_statustext(self, msg: Message, now: float) -> StatusText | None:
        whole = self._join_chunks(msg)
        if whole is None:
            return None
        text = StatusText(now, msg.severity, whole)
        self.texts.append(text)
        return text


_DECODERS: dict[str, Callable[[VehicleTelemetry, Message, float], Position | StatusText | None]]
_DECODERS = {
    "HEARTBEAT": VehicleTelemetry._on_heartbeat,
    "LOCAL_POSITION_NED": VehicleTelemetry._on_local_position,
    "ATTITUDE": VehicleTelemetry._on_attitude,
    "POSITION_TARGET_LOCAL_NED": VehicleTelemetry._on_target,
    "EXTENDED_SYS_STATE": VehicleTelemetry._on_extended_state,
    "GPS_RAW_INT": VehicleTelemetry._on_gps,
    "SYS_STATUS": VehicleTelemetry._on_sys_status,
    "BATTERY_STATUS": VehicleTelemetry._on_battery,
    "HOME_POSITION": VehicleTelemetry._on_home,
    "MISSION_CURRENT": VehicleTelemetry._on_mission_current,
    "STATUSTEXT": VehicleTelemetry._on_statustext,
}
"""What each message updates (others are not kept)."""


def _on_the_globe(lla: tuple[float, float, float]) -> bool:
    """A latitude, longitude and altitude of a place (NaN: none)."""
    return abs(lla[0]) <= 90 and abs(lla[1]) <= 180 and math.isfinite(lla[2])


def _origin_of(
    home_lla: tuple[float, float, float], home_enu: np.ndarray
) -> tuple[float, float, float]:
    """The geodetic point of the local origin, from home's geodetic and local positions."""
    return local_to_geodetic(-home_enu, home_lla)
