"""Which messages each link streams, at what rates, and when each is next due: PX4's default
rates and SET_MESSAGE_INTERVAL.

Default rates follow PX4's "normal" mode for ground-station links and its "onboard" mode
for the offboard-API link (14540). A message not in `DEFAULT_RATES` is never streamed; the
ones that can be asked for (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE) are those
`autopilot.telemetry` builds for the vehicle behind it.
"""

from __future__ import annotations

import math

from common.mavlink.dialect import mavlink

__all__ = ["DEFAULT_RATES", "StreamSchedule"]

M = mavlink

DEFAULT_RATES: dict[int, tuple[float, float]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: (1.0, 1.0),
    M.MAVLINK_MSG_ID_SYS_STATUS: (1.0, 5.0),
    M.MAVLINK_MSG_ID_SYSTEM_TIME: (1.0, 1.0),
    M.MAVLINK_MSG_ID_GPS_RAW_INT: (1.0, 5.0),
    M.MAVLINK_MSG_ID_ATTITUDE: (15.0, 50.0),
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (10.0, 50.0),
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: (0.0, 0.0),
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (1.0, 30.0),
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (5.0, 50.0),
    M.MAVLINK_MSG_ID_MISSION_CURRENT: (1.0, 1.0),
    M.MAVLINK_MSG_ID_VFR_HUD: (4.0, 10.0),
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: (1.5, 10.0),
    M.MAVLINK_MSG_ID_ALTITUDE: (1.0, 10.0),
    M.MAVLINK_MSG_ID_BATTERY_STATUS: (0.5, 0.5),
    M.MAVLINK_MSG_ID_HOME_POSITION: (0.5, 0.5),
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: (1.0, 5.0),
    M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: (0.0, 0.0),
}
"""Message id -> (normal rate, onboard rate) [Hz]; 0: streamed only once a
SET_MESSAGE_INTERVAL asks for it. HIL_STATE_QUATERNION is the simulator's ground truth, in
none of PX4's default stream lists either (`mavlink_main.cpp`); a vehicle without a truth
(the bridge) refuses it (`autopilot.commands`)."""


class StreamSchedule:
    """Which messages one link streams, at what interval, and when each is next due."""

    def __init__(self, onboard: bool, now: float) -> None:
        self.onboard = onboard
        self.interval: dict[int, float] = {}
        self.next_due: dict[int, float] = {}
        for msg_id in DEFAULT_RATES:
            self.set_rate(msg_id, 0, now)

    def default_interval(self, msg_id: int) -> float:
        """The default interval [s] of a streamable message."""
        normal, onboard = DEFAULT_RATES[msg_id]
        rate = onboard if self.onboard else normal
        return 1.0 / rate if rate > 0 else math.inf  # 0: streamed only when asked for

    def set_rate(self, msg_id: int, interval_us: float, now: float) -> bool:
        """SET_MESSAGE_INTERVAL: interval [us], 0 the default, -1 off. False if not streamable."""
        if msg_id not in DEFAULT_RATES:
            return False
        if interval_us < 0 or (interval_us == 0 and math.isinf(self.default_interval(msg_id))):
            self.interval.pop(msg_id, None)
            self.next_due.pop(msg_id, None)
            return True
        seconds = self.default_interval(msg_id) if interval_us == 0 else interval_us * 1e-6
        self.interval[msg_id] = max(seconds, 1e-3)
        self.next_due[msg_id] = now
        return True

    def due(self, now: float) -> list[int]:
        """Messages due at `now`; their next time is advanced by whole intervals (no drift)."""
        out = []
        for msg_id, t in self.next_due.items():
            if t <= now + 1e-9:
                out.append(msg_id)
                step = self.interval[msg_id]
                n = max(1, math.floor((now - t) / step) + 1)
                self.next_due[msg_id] = t + n * step
        return out
