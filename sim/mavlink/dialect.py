"""pymavlink, set up once for MAVLink 2 and the common dialect, and PX4's flight modes.

Import `mavlink` and `mavutil` from here, never from pymavlink directly: pymavlink picks the
protocol version from the MAVLINK20 environment variable when `mavutil` is first imported.
PX4 packs its flight mode into HEARTBEAT.custom_mode as main_mode << 16 | sub_mode << 24
(`px4_custom_mode.h`); DO_SET_MODE carries main and sub as separate params 2 and 3.
"""

from __future__ import annotations

import os
from enum import Enum

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # the environment must be set first

mavutil.set_dialect("common")
mavlink = mavutil.mavlink

__all__ = ["Px4Mode", "mavlink", "mavutil"]

PX4_AUTO = 4


class Px4Mode(Enum):
    """PX4 flight modes as (main_mode, sub_mode)."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    READY = (4, 1)
    TAKEOFF = (4, 2)
    LOITER = (4, 3)
    MISSION = (4, 4)
    RTL = (4, 5)
    LAND = (4, 6)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT custom_mode word."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def label(self) -> str:
        """The name PX4's ground stations show (e.g. 'AUTO.LOITER', 'OFFBOARD')."""
        return f"AUTO.{self.name}" if self.value[0] == PX4_AUTO else self.name

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> Px4Mode | None:
        """The mode of DO_SET_MODE's params 2 and 3 (None if unknown). A main mode without
        a sub mode of AUTO is taken as AUTO.LOITER, as PX4 does."""
        if main == PX4_AUTO and sub == 0:
            return cls.LOITER
        if main != PX4_AUTO:
            sub = 0
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        return None

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> Px4Mode | None:
        """The mode of a packed custom_mode word (SET_MODE #11, HEARTBEAT)."""
        return cls.from_main_sub((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
