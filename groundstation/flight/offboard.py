"""Entering offboard the PX4 way: setpoints first, then the mode switch.

PX4 accepts OFFBOARD only while setpoints arrive (COM_OF_LOSS_T; otherwise "Switching to
Offboard is currently not available"), and falls back to its failsafe if they stop. So the
new source streams from now, a little flight time passes (`settle`: the first setpoints go
out), and only then is the mode asked for; a vehicle already in offboard just flies the new
source. Both the mission runner and the console enter offboard this way.
"""

from __future__ import annotations

from collections.abc import Callable

from common.mavlink.px4 import Px4Mode
from groundstation.link import VehicleLink
from groundstation.streamer import SetpointStreamer, Source

__all__ = ["enter_offboard"]


def enter_offboard(
    link: VehicleLink, streamer: SetpointStreamer, source: Source, settle: Callable[[], None]
) -> bool:
    """Stream `source`, let `settle()` pass and switch to OFFBOARD unless the vehicle is in it
    already; True if the mode was asked for. Raises CommandError when the vehicle refuses."""
    streamer.set_source(source)
    if link.telemetry.mode == Px4Mode.OFFBOARD:
        return False
    settle()
    link.set_mode(Px4Mode.OFFBOARD)
    return True
