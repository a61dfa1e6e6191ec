"""The cascade's output as the LLP's sticks: a CTRL_INPUT of tilt sticks, a yaw-rate stick
from the heading hold kept clear of the motor gesture, and thrust counts.

In acc mode the LLP's roll and pitch sticks are an attitude, so a body-rates setpoint is
integrated into one (small angles), its tilt limited as a whole. The yaw stick stays within
`YAW_LIMIT` in flight, and within a lower limit at a thrust near the gesture's minimum
(`LOW_THRUST`): the start/stop gesture is full yaw at minimum thrust.
"""

from __future__ import annotations

import math

import numpy as np

from asctec import units
from asctec.packets import CTRL_ALL, CtrlInput
from bridge.check_file import VehicleCheck
from sim.control.control_math import limit_norm2
from sim.rotation import wrap_pi
from sim.setpoint import KIND_RATES

__all__ = ["LOW_THRUST", "YAW_LIMIT", "YAW_LIMIT_LOW", "Sticks", "low_thrust_yaw_limit"]

YAW_LIMIT = 1700
"""Largest yaw stick in flight: well below the motor start/stop gesture (ETH clamps here)."""
YAW_LIMIT_LOW = 1000
"""Largest yaw stick while the thrust is below `LOW_THRUST` (near the gesture's minimum
thrust), unless the props-off check measured what is safe at zero thrust."""
LOW_THRUST = 400
"""Thrust counts below which the yaw stick is held to the low limit."""
YAW_MARGIN = 200
"""Counts kept below the largest yaw the props-off check found safe at zero thrust."""


def low_thrust_yaw_limit(check: VehicleCheck | None) -> int:
    """The yaw stick's limit below `LOW_THRUST` on the vehicle `check` measured (None: not
    measured)."""
    if check is None:
        return YAW_LIMIT_LOW
    return max(0, min(YAW_LIMIT, check.zero_thrust_yaw - YAW_MARGIN))


class Sticks:
    """Turns the cascade's attitude, rates and thrust into a CTRL_INPUT, in the firmware's
    `axes` and at its tilt per stick count; keeps the attitude a body-rates setpoint has
    reached."""

    def __init__(
        self, axes: units.Axes, yaw_limit_low: int = YAW_LIMIT_LOW, stick_scale: float = 1.0
    ) -> None:
        self.axes = axes
        self.yaw_limit_low = yaw_limit_low
        self.stick_scale = stick_scale
        """The firmware's tilt per stick count against 25 mdeg (the props-off check's)."""
        self._rates_att = np.zeros(2)  # attitude a body-rates setpoint has reached

    def attitude(
        self, c: np.void, cg: np.void, yaw: float, kind: int, dt: float
    ) -> tuple[float, float, float]:
        """(roll, pitch [rad], yaw rate [rad/s]) for the LLP from the cascade's record `c`
        with gains `cg`, at heading `yaw`, for a setpoint of `kind`, `dt` after the last."""
        roll, pitch, yaw_sp = (float(v) for v in c["att_sp"])
        ymax = math.radians(cg["yaw_rate_max_deg"])
        yaw_rate = min(ymax, max(-ymax, cg["yaw_p"] * wrap_pi(yaw_sp - yaw)))
        if kind == KIND_RATES:
            tilt = math.radians(cg["tilt_max_deg"])
            r, p = self._rates_att + c["rate_sp"][:2] * dt
            self._rates_att = np.array(limit_norm2(float(r), float(p), tilt))
            roll, pitch = (float(v) for v in self._rates_att)
            yaw_rate = float(c["rate_sp"][2])
        else:
            self._rates_att = np.array([roll, pitch])
        return roll, pitch, yaw_rate

    def command(self, roll: float, pitch: float, yaw_rate: float, counts: float) -> CtrlInput:
        """The CTRL_INPUT of an attitude, a yaw rate and `counts` of thrust, with every
        ctrl bit set."""
        thrust = max(0, min(units.THRUST_MAX, round(counts)))
        limit = YAW_LIMIT if thrust >= LOW_THRUST else self.yaw_limit_low
        scale = self.stick_scale
        pitch_stick, roll_stick = units.sticks_from_tilt(roll / scale, pitch / scale, self.axes)
        yaw_stick = units.yaw_rate_to_stick(yaw_rate, self.axes, limit)
        return CtrlInput.make(pitch_stick, roll_stick, yaw_stick, thrust, CTRL_ALL)
