"""Entering offboard the PX4 way: setpoints first, then the mode switch; and leaving it on
the ground before an arm.

PX4 accepts OFFBOARD only while setpoints arrive (COM_OF_LOSS_T; otherwise "Switching to
Offboard is currently not available"), and falls back to its failsafe if they stop. So the
new source streams from now, `LEAD_IN` seconds of flight time pass (the source holds its
start point meanwhile), and only then is the mode asked for; a vehicle already in offboard
just flies the new source. Both the mission runner and the console enter offboard this way,
each waiting for the lead-in in its own way (the runner drives the flight's time, the
console's driver thread drives it while an action waits).

A landing from offboard leaves the vehicle in OFFBOARD (PX4 keeps the mode after disarming),
where it arms only while setpoints stream: "Arming denied: no offboard setpoints"; a vehicle
disarmed in AUTO.LAND or AUTO.RTL (killed as a landing was asked for) may not arm at all.
Before arming, the runner and the console take such a vehicle to AUTO.LOITER (`mode_to_arm`).
"""

from __future__ import annotations

from collections.abc import Callable

from common.mavlink.px4 import Px4Mode
from groundstation.flight.streamer import SetpointStreamer, Source
from groundstation.link.vehicle_link import VehicleLink

__all__ = ["LEAD_IN", "enter_offboard", "mode_to_arm"]

LEAD_IN = 1.0
"""[s] Setpoints streamed before the switch to OFFBOARD (PX4's proof of life); a path
begins this long after it starts streaming."""


def enter_offboard(
    link: VehicleLink,
    streamer: SetpointStreamer,
    source: Source,
    lead_in: Callable[[float], None],
) -> bool:
    """Stream `source`, let `lead_in(LEAD_IN)` pass the lead-in's flight time and switch to
    OFFBOARD unless the vehicle is in it already; True if the mode was asked for. Raises
    CommandError when the vehicle refuses."""
    streamer.set_source(source)
    if link.telemetry.mode == Px4Mode.OFFBOARD:
        return False
    lead_in(LEAD_IN)
    link.set_mode(Px4Mode.OFFBOARD)
    return True


def mode_to_arm(link: VehicleLink) -> bool:
    """Before an arm: a disarmed vehicle in a mode it cannot arm in here (OFFBOARD with no
    stream, AUTO.LAND or AUTO.RTL) switches to AUTO.LOITER, where it arms and holds; whether
    it did. Raises CommandError when the vehicle refuses."""
    tel = link.telemetry
    if tel.armed or tel.mode not in (Px4Mode.OFFBOARD, Px4Mode.LAND, Px4Mode.RTL):
        return False
    link.set_mode(Px4Mode.LOITER)
    return True
