"""Lockstep (`--speed max`) on the vehicle's side: the grants that let its time advance, and
the setpoints stamped for a later instant that wait for it.

A lockstep client (the ground station in fast mode) grants the vehicle a span with
`LOCKSTEP_COMMAND` (COMMAND_INT, x = the vehicle time to run to [ms]); the vehicle runs
there as fast as the CPU allows and acknowledges with the time reached. Everything the
client sends between grants takes effect at the instant the vehicle stands at, except
offboard setpoints stamped with a later time_boot_ms: they wait for that time, so that a
client may send a grant's worth of setpoints ahead and a seed gives the same flight every
time (docs/px4-compat.md, "Lockstep").
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from dataclasses import dataclass

from common.mavlink.dialect import Message
from common.mavlink.links import Link

__all__ = ["Grant", "StampedSetpoints"]


@dataclass(frozen=True)
class Grant:
    """A span granted: run until `target_ms`, then acknowledge to `src` on `link`."""

    target_ms: int
    src: tuple[int, int]
    link: Link


class StampedSetpoints:
    """Offboard setpoints stamped ahead of the vehicle's time, in the order they fall due
    (and, for one instant, the order they came)."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, object, Link]] = []
        self._arrivals = 0

    def __len__(self) -> int:
        return len(self._heap)

    def hold(self, msg: Message, link: Link, now_ms: int) -> bool:
        """Keep `msg` for later if it is stamped after `now_ms`; False if it is due now."""
        if msg.time_boot_ms <= now_ms:
            return False
        heapq.heappush(self._heap, (msg.time_boot_ms, self._arrivals, msg, link))
        self._arrivals += 1
        return True

    def next_ms(self) -> int | None:
        """When the next held setpoint falls due [ms of vehicle time], if any."""
        return self._heap[0][0] if self._heap else None

    def due(self, now_ms: int) -> Iterator[tuple[object, Link]]:
        """The held setpoints due at `now_ms`, removed as they are taken."""
        while self._heap and self._heap[0][0] <= now_ms:
            _, _, msg, link = heapq.heappop(self._heap)
            yield msg, link
