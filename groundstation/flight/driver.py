"""The flight clock's pace: one step of the time driver lets `tick` seconds of flight pass.

In real time a step sleeps (the streamer's own thread sends meanwhile); in lockstep (fast
mode) it sends the step's setpoints stamped ahead and grants the vehicle the step
(`SetpointStreamer.advance`): a round trip per step is the cost of fast mode, so steps
are long (0.2 s for a mission; the console's idle driver steps 0.1 s, paced at real time
while nothing is being flown). Whatever waits for flight time (the mission runner, the
console's actions, the console's driver thread) waits through a driver.
"""

from __future__ import annotations

from groundstation.flight.clock import Clock
from groundstation.flight.streamer import SetpointStreamer

__all__ = ["TimeDriver"]


class TimeDriver:
    """Steps of `tick` seconds of the session's clock."""

    def __init__(self, clock: Clock, streamer: SetpointStreamer, tick: float) -> None:
        if not tick > 0:
            raise ValueError("a time driver's tick must be positive")
        self.clock = clock
        self.streamer = streamer
        self.tick = tick

    def step(self) -> None:
        """Let one tick of flight time pass (in lockstep, the vehicle runs it)."""
        if self.clock.lockstep:
            self.streamer.advance(self.clock.now() + self.tick)
        else:
            self.clock.sleep_until(self.clock.now() + self.tick)

    def pass_time(self, seconds: float) -> None:
        """Let `seconds` of flight time pass, in whole ticks (counted, so that the number of
        steps does not depend on how the clock's time rounds)."""
        for _ in range(round(seconds / self.tick)):
            self.step()
