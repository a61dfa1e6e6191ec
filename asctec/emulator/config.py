"""The emulated LLP's settings (`LlpConfig`): its firmware's choices where the sources leave
them open, the R/C pilot's habits, and the ways it may differ from the model.

What the sources leave open is a choice made here: the byte in the `>a..a<` acknowledge,
what happens when CTRL_INPUT stops (the axes go back to the R/C after `command_timeout`,
or never), the gesture's yaw sign, how long it must be held. So that tests can catch what
the bridge assumes of a real vehicle, the emulator can also be a vehicle that differs from
the model: a flipped axis, a compass offset, more or less thrust per count, a height zeroed
when the motors start, a lagging status flag, a lost or jumping GPS fix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from asctec import units
from asctec.gesture import GESTURES, Gesture
from asctec.packets import ACK_DESCRIPTOR

__all__ = ["GPS_JUMP", "LlpConfig"]

GPS_JUMP = 15.0
"""Metres a jumping fix (`gps_fault="jump"`) is off."""


@dataclass
class LlpConfig:
    """The emulated LLP's firmware and R/C settings."""

    axes: units.Axes = "ned"
    gesture: Gesture = "sdk"
    """Motor start/stop: "sdk" (full negative yaw starts, full positive stops; SDK 2/3),
    "toggle-negative" (CCNY: -2047 toggles), "toggle-positive" (ETH: +2047 toggles)."""
    gesture_hold: float = 0.3
    """Seconds the gesture must be held (the sources send it for 0.2-1.5 s)."""
    command_timeout: float | None = 0.5
    """Seconds without a CTRL_INPUT after which the R/C has the axes again (None: the last
    command is flown for ever)."""
    serial_switch: bool = True
    """The R/C's serial-interface switch (channel 5)."""
    rc_throttle: Literal["hover", "low"] = "hover"
    """The pilot's throttle stick when the R/C gets the vehicle: "hover" (at the hover
    thrust) or "low" (left at minimum: the thrust drops to the stick's)."""
    rc_reaction: float | None = None
    """The pilot's reaction time [s] once the R/C has the vehicle: until then the sticks stay
    where they are (level, the throttle as `rc_throttle` says), then the pilot, in attitude
    mode, stops the vehicle and holds its height. None: a pilot who at once holds it where
    it was let go (or, with the throttle low, never reacts)."""
    rc_takeoff: float = 0.0
    """The pilot takes off with the R/C to this height [m] when the LLP starts, and hovers
    there (0: the vehicle stays on the ground)."""
    flip: Literal["", "roll", "pitch", "yaw"] = ""
    """A firmware whose sign on one axis is the opposite of `axes`' (its angle, its rate and
    its stick): what the bench check must catch before a flight."""
    heading_offset_deg: float = 0.0
    """The compass's error: the reported heading is the true one plus this."""
    thrust_scale: float = 1.0
    """Collective thrust per thrust count against the model's (1.14: the vehicle hovers at
    12 % less thrust than the model says)."""
    rezero_height: bool = False
    """The reported height is zeroed when the motors start (as SDK 3's firmware does)."""
    baro_drift: float = 0.0
    """Metres the reported height reads above the truth from power-on (until a re-zero)."""
    status_lag: float = 0.0
    """Seconds LL_STATUS's motors_on and flying lag the motors (a slow firmware flag)."""
    rc_link: bool = True
    """The R/C receiver hears the transmitter (False: the LLP's emergency flag)."""
    gps_fault: Literal["", "lost", "jump"] = ""
    """The receiver loses its fix, or its fix jumps `GPS_JUMP` metres east."""
    flight_mode: Literal["acc", "gps"] = "acc"
    """The R/C's flight-mode switch: "acc" (attitude + thrust) or "gps" (GPS + height)."""
    ack_code: int = ACK_DESCRIPTOR
    stick_scale: float = 1.0
    """Tilt per roll or pitch stick count against the 25 mdeg the bridge assumes (the
    firmware's K_stick, which the AscTec tools can change)."""
    yaw_stick_reversed: bool = False
    """The serial yaw stick turns the other way from what the bridge assumes."""
    rc_yaw: int = 0
    """The pilot's R/C yaw stick [counts from the centre; + right: clockwise], which has the
    yaw while the serial interface's yaw bit is clear."""
    acc_scale: float = 1.0
    """acc_*_calib counts per g against the 10000 the bridge assumes (0.1: 1000 a g)."""
    acc_flip: Literal["", "z", "xy"] = ""
    """Accelerometer axes the firmware reports with the other sign."""

    def __post_init__(self) -> None:
        if self.axes not in units.AXES:
            raise ValueError(f"axes must be one of {', '.join(units.AXES)}, not {self.axes!r}")
        if self.gesture not in GESTURES:
            raise ValueError(f"gesture must be one of {', '.join(GESTURES)}, not {self.gesture!r}")
        if self.flight_mode not in ("acc", "gps"):
            raise ValueError(f"flight_mode must be acc or gps, not {self.flight_mode!r}")
        if not (self.gesture_hold >= 0 and (self.command_timeout or 1.0) > 0):
            raise ValueError("gesture_hold must be >= 0 and command_timeout > 0")
        if self.flip not in ("", "roll", "pitch", "yaw"):
            raise ValueError(f"flip must be roll, pitch or yaw, not {self.flip!r}")
        if not 0.5 <= self.thrust_scale <= 2.0:
            raise ValueError("thrust_scale must be within 0.5-2")
        if self.status_lag < 0:
            raise ValueError("status_lag must be >= 0")
        if self.rc_reaction is not None and not 0 <= self.rc_reaction <= 10:
            raise ValueError("rc_reaction must be within 0-10 s")
        if not (0.1 <= self.stick_scale <= 10 and 0.01 <= self.acc_scale <= 10):
            raise ValueError("stick_scale must be within 0.1-10, acc_scale within 0.01-10")
        if self.acc_flip not in ("", "z", "xy"):
            raise ValueError(f"acc_flip must be z or xy, not {self.acc_flip!r}")

    def flipped(self, roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
        """An ENU/FLU triple (angles or rates) with the `flip` axis negated."""
        flip = self.flip
        return (
            -roll if flip == "roll" else roll,
            -pitch if flip == "pitch" else pitch,
            -yaw if flip == "yaw" else yaw,
        )
