"""What a PX4 vehicle and its clients agree on beyond the MAVLink messages: the flight modes
and their encoding, the force-arm magic, the offboard-loss actions, and this project's
lockstep grant (docs/px4-compat.md has the sources).

PX4 packs its flight mode into HEARTBEAT.custom_mode as main_mode << 16 | sub_mode << 24
(`px4_custom_mode.h`); DO_SET_MODE carries main and sub as separate params 2 and 3.
"""

from __future__ import annotations

from enum import Enum, IntEnum

from common.mavlink.dialect import mavlink

__all__ = [
    "FORCE_MAGIC",
    "LOCKSTEP_COMMAND",
    "PX4_AUTO",
    "OffboardLossAction",
    "PositionLossAction",
    "Px4Mode",
]

PX4_AUTO = 4
"""PX4's main mode of the AUTO sub-modes (take-off, hold, mission, return, land)."""
FORCE_MAGIC = 21196
"""PX4's param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces: arms without the checks, or
disarms in the air (a kill)."""
LOCKSTEP_COMMAND = mavlink.MAV_CMD_USER_1
"""This project's lockstep grant: COMMAND_INT with x = a vehicle time [ms since boot]: run
until then, then acknowledge with result_param2 = the time reached. Only a vehicle in
lockstep (`--speed max`) accepts it."""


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
    def is_auto(self) -> bool:
        """One of the AUTO modes (main mode 4)."""
        return self.value[0] == PX4_AUTO

    @property
    def label(self) -> str:
        """The name PX4's ground stations show (e.g. 'AUTO.LOITER', 'OFFBOARD')."""
        return f"AUTO.{self.name}" if self.is_auto else self.name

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


class PositionLossAction(IntEnum):
    """COM_POSCTL_NAVL: what the vehicle does when its position estimate is lost in flight
    (PX4: 0 altitude mode, 1 land; 2, handing over to the R/C pilot, is this project's)."""

    ALTITUDE = 0  # level, hold the height; land after COM_FAIL_ACT_T
    LAND = 1  # level descent at once
    RC = 2  # the R/C safety pilot has it at once (where there is one; else: land)


class OffboardLossAction(IntEnum):
    """COM_OBL_RC_ACT: what PX4 does once the offboard-loss hold (COM_FAIL_ACT_T) is over."""

    POSITION = 0
    ALTITUDE = 1
    STABILIZED = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7
