"""The motor start/stop stick gesture of the AscTec LLP, in the three conventions the
sources describe (docs/asctec-protocol.md §1.8.1, §7.4): thrust stick at its minimum and the
yaw stick at full deflection, held. The emulated LLP recognises it; the bridge sends it.
"""

from __future__ import annotations

from typing import Literal

from asctec.units import STICK_MAX

__all__ = ["GESTURES", "GESTURE_THRUST", "GESTURE_YAW", "Gesture", "gesture_yaw"]

Gesture = Literal["sdk", "toggle-negative", "toggle-positive"]
""""sdk": full negative yaw starts, full positive stops (SDK 2/3); "toggle-negative"
(CCNY's driver): -2047 toggles; "toggle-positive" (ETH's): +2047 toggles."""
GESTURES: tuple[str, ...] = ("sdk", "toggle-negative", "toggle-positive")
GESTURE_YAW = 2000
"""|yaw| counts that make the gesture (full stick is 2047)."""
GESTURE_THRUST = 100
"""Thrust counts below which the thrust stick is "at minimum"."""


def gesture_yaw(gesture: Gesture, start: bool) -> int:
    """The yaw stick of the motor start (or stop) gesture in a convention."""
    if gesture == "sdk":
        return -STICK_MAX if start else STICK_MAX
    return -STICK_MAX if gesture == "toggle-negative" else STICK_MAX
