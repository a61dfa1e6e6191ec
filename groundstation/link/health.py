"""The link's health: whether the vehicle is heard (`LinkState`), how many of its packets
are lost (`PacketCount`, from their sequence numbers), and the `LinkStatus` the operator
sees.

The link counts as lost after `SILENCE_TIMEOUT` s of wall time in which nothing came from the
vehicle's autopilot (its system and component); `groundstation.link.reader` checks that once
a second and counts every packet that comes in.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import Enum

__all__ = ["SILENCE_TIMEOUT", "LinkLost", "LinkState", "LinkStatus", "PacketCount"]

SILENCE_TIMEOUT = 3.0
"""Seconds in which nothing came from the vehicle's autopilot (a SiK radio's RADIO_STATUS is
the radio's, not the vehicle's) before the link counts as lost. QGroundControl waits 3.5 s
for any message but RADIO_STATUS; MAVSDK 3 s for a heartbeat, which over a radio losing 10%
is three lost in a row about once in 1,000 heartbeats: one 155 s flight in seven."""
LOSS_WINDOW = 500
"""Packets, received or lost, over which `PacketCount.loss` is measured."""
MAX_GAP_COUNTED = 50
"""Lost packets one gap adds to the loss window at most (a long dropout does not fill it)."""


class LinkState(Enum):
    """Where the link stands."""

    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"


class LinkLost(Exception):
    """The vehicle stopped answering."""


@dataclass(frozen=True)
class LinkStatus:
    """Link quality, for the operator."""

    state: LinkState
    target: tuple[int, int] | None
    received: int
    lost: int
    loss: float  # fraction of packets lost, recent window
    rtt_ms: float  # TIMESYNC round trip (NaN until measured)
    silence: float  # seconds since anything came from the vehicle's autopilot (wall)
    url: str


class PacketCount:
    """Packets received from the vehicle and lost on the way, told apart by the gaps in each
    sender's sequence numbers."""

    def __init__(self) -> None:
        self.received = 0
        self.lost = 0
        self._seq: dict[tuple[int, int], int] = {}
        self._window: deque[int] = deque(maxlen=LOSS_WINDOW)  # 1 received, 0 lost

    def count(self, src: tuple[int, int], seq: int) -> None:
        """One packet from `src` (system, component) with sequence number `seq`."""
        last = self._seq.get(src)
        self._seq[src] = seq
        self.received += 1
        self._window.append(1)
        if last is not None:
            gap = (seq - last - 1) % 256
            if 0 < gap < 128:  # a big jump is a restart, not 200 lost packets
                self.lost += gap
                self._window.extend([0] * min(gap, MAX_GAP_COUNTED))

    def loss(self) -> float:
        """The fraction of the recent packets that was lost (0 before any came)."""
        window = list(self._window)
        return 1.0 - sum(window) / len(window) if window else 0.0
