"""The lockstep clock's grants on a lossy link: a lost grant is asked again after about
four of its usual round trips (at least 10 ms), doubling up to 50 ms, not after 50 ms."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from common.mavlink.px4 import LOCKSTEP_COMMAND
from groundstation.flight.clock import GRANT_RESEND, GRANT_RESEND_MIN, LockstepClock


class FakeLink:
    """Answers each grant after `round_trip` s of its fake wall time, except those listed
    in `lose` (by the try's number); records how long each try was waited for."""

    def __init__(self, round_trip: float, lose: set[int]) -> None:
        self.t, self.round_trip, self.lose = 0.0, round_trip, lose
        self.target = (1, 1)
        self.tries = 0
        self.waits: list[float] = []
        self._match = None

    def wall(self) -> float:
        return self.t

    def expect(self, match):
        self._match = match
        return match

    def send(self, msg) -> None:
        self._sent = msg

    def wait(self, waiter, timeout: float):
        self.tries += 1
        self.waits.append(timeout)
        if self.tries in self.lose or self.round_trip > timeout:
            self.t += timeout
            return None
        self.t += self.round_trip
        ack = SimpleNamespace(
            get_type=lambda: "COMMAND_ACK", command=LOCKSTEP_COMMAND, result_param2=self._sent.x
        )
        assert waiter(ack)
        return ack


def test_a_lost_grant_is_asked_again_after_four_round_trips_then_backs_off():
    link = FakeLink(0.001, lose=set())
    clock = LockstepClock(link)  # type: ignore[arg-type]
    for ms in range(1, 41):  # learn the round trip: 1 ms
        clock.sleep_until(ms * 0.02)
    assert link.waits[0] == GRANT_RESEND  # nothing learnt yet: 4 x 12.5 ms
    assert link.waits[-1] == pytest.approx(GRANT_RESEND_MIN)  # 4 x ~1 ms, at least 10 ms
    link.lose = {link.tries + 1, link.tries + 2}  # the next grant lost twice
    before = link.tries
    clock.sleep_until(41 * 0.02)
    assert link.waits[before:] == pytest.approx([0.01, 0.02, 0.04])
    assert clock.now() == pytest.approx(0.82)
