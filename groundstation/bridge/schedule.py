"""Which LLP packets the bridge polls in each serial cycle, and how fast it cycles, so that
the replies fit the baud rate.

Each cycle sends a CTRL_INPUT (17 bytes, answered by a 5-byte acknowledge) and one poll (6
bytes). The replies: IMU_CALCDATA (103 bytes) every cycle, GPS_DATA (55) at the receiver's
5 Hz, LL_STATUS (27) at 2 Hz, 10 Hz while the motors are being started or stopped.
8N1 carries baud/10 bytes a second; the cycle rate is the fastest of `RATES` whose
vehicle-to-host load stays under `LOAD_LIMIT` (headroom for jitter and retransmitted
bytes): 40 Hz at 57600 baud (84 % with status at 10 Hz), 50 Hz at 115200 (the ground
station's setpoint rate; faster would only send the same setpoint twice).
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.asctec.packets import GpsData, ImuCalcData, LLStatus, Packet

__all__ = ["LOAD_LIMIT", "PollSchedule", "frame_bytes"]

RATES = (50, 40, 25, 20, 10)
LOAD_LIMIT = 0.85
ACK_BYTES = 5
GPS_HZ = 5.0
STATUS_HZ = 2.0
STATUS_FAST_HZ = 10.0


def frame_bytes(cls: type[Packet]) -> int:
    """A packet's frame on the wire: 11 bytes of framing around the struct."""
    return cls.size() + 11


def downlink_load(rate: float, baud: int, status_hz: float = STATUS_FAST_HZ) -> float:
    """Fraction of the vehicle-to-host bandwidth used at a cycle rate."""
    per_s = (rate * (frame_bytes(ImuCalcData) + ACK_BYTES) + GPS_HZ * frame_bytes(GpsData)
             + status_hz * frame_bytes(LLStatus))
    return per_s / (baud / 10.0)


@dataclass
class PollSchedule:
    """The request mask of each cycle, decimating the slow packets."""

    baud: int
    rate: float = 0.0

    def __post_init__(self) -> None:
        if not self.rate:
            fitting = [r for r in RATES if downlink_load(r, self.baud) <= LOAD_LIMIT]
            if not fitting:
                raise ValueError(f"{self.baud} baud is too slow for the bridge: even "
                                 f"{RATES[-1]} Hz polling needs "
                                 f"{downlink_load(RATES[-1], self.baud):.0%} of it")
            self.rate = float(fitting[0])
        self._gps_every = max(1, round(self.rate / GPS_HZ))
        self._status_every = max(1, round(self.rate / STATUS_HZ))
        self._status_fast_every = max(1, round(self.rate / STATUS_FAST_HZ))

    @property
    def load(self) -> float:
        """The downlink load of this schedule (status at its fast rate)."""
        return downlink_load(self.rate, self.baud)

    def mask(self, cycle: int, status_fast: bool = False) -> int:
        """The poll mask of cycle number `cycle`."""
        m = ImuCalcData.REQUEST
        if cycle % self._gps_every == 0:
            m |= GpsData.REQUEST
        every = self._status_fast_every if status_fast else self._status_every
        if cycle % every == 0:
            m |= LLStatus.REQUEST
        return m
