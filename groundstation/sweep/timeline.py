"""A sweep run's flight moment for moment as `groundstation fly` flies the simulated vehicle,
without MAVLink: the boot, the take-off, the lead-in, when each setpoint is flown and when
the position is sampled, so that a run and `fly` of the same mission and seed agree.

What `fly` does in lockstep with its in-process vehicle, which `Timeline` replays for each
vehicle of a batch (where in brackets):
- the vehicle boots on the ground at home; the ground station finds it ready at `ARM_AT`,
  arms it there and asks for the take-off; home is the position it reports then
  [mission.runner];
- from the endpoint's next tick the commander climbs straight up to the mission's height,
  a `LineMove` at MPC_TKO_SPEED and MPC_ACC_HOR, and holds the top (AUTO.LOITER) from the
  first tick after the climb's profile has ended within `CLIMB_RADIUS` of it
  [autopilot.navigator]; the 1 Hz heartbeat says so at the next whole second;
- the ground station looks every `LOCKSTEP_TICK` (0.2 s): once the vehicle holds, in the
  air, within `TAKEOFF_TOLERANCE` of the height, it streams the path's start for `LEAD_IN`
  and switches to OFFBOARD; the path begins there [mission.runner, flight.offboard]. A
  vehicle not there within `takeoff_timeout` fails, as `fly` does;
- setpoints are stamped with the stream's deadlines (multiples of 1/setpoint_rate from the
  boot) and flown from their stamps; the endpoint runs the commander every `tick` ms and at
  each grant's end, and samples the estimate for LOCAL_POSITION_NED at the telemetry rate
  [sim.server, autopilot.streams].
Exact when the setpoint period is a multiple of the tick (the shipped 50 Hz); otherwise a
stamp the vehicle would not yet have (before its stream begins) is a tick for all the
batch's vehicles, and a sample may come a few milliseconds early.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from common.mavlink.dialect import mavlink
from common.motion import LineMove
from groundstation.flight.offboard import LEAD_IN
from groundstation.mission.runner import (
    LOCKSTEP_TICK,
    STATUS,
    TAKEOFF_TOLERANCE,
    TELEMETRY,
    takeoff_timeout,
)
from groundstation.mission.schema import Mission

if TYPE_CHECKING:
    from sim.gains import CommanderParams

__all__ = ["ARM_AT", "Timeline"]

ARM_AT = 1.0
"""[s] When `fly` arms the simulated vehicle: its pre-flight checks wait for a GPS fix, which
GPS_RAW_INT (at its default 1 Hz: `fly` does not ask for more) first says at 1 s, the one
at the boot having none yet."""


def _ms(seconds: float) -> int:
    return round(seconds * 1000.0)


class Timeline:
    """The moments of `size` vehicles' flights of `mission`, each at its own pace: where
    each is (climbing, holding, on the path), which setpoint it flies and when the ground
    station samples it. World ENU; times in ms since the boot, as the vehicle counts them."""

    def __init__(self, mission: Mission, commander: CommanderParams, size: int) -> None:
        from autopilot.navigator import CLIMB_RADIUS, SETTLE_TIMEOUT  # noqa: PLC0415
        from autopilot.streams import StreamSchedule  # noqa: PLC0415
        from sim.server import LOCKSTEP_TICK_STEPS  # noqa: PLC0415
        from sim.setpoint import local_setpoint  # noqa: PLC0415

        self.mission = mission
        self.commander = commander
        self.climb_radius, self.settle = CLIMB_RADIUS, SETTLE_TIMEOUT
        self.schedule = StreamSchedule(onboard=False, now=0.0)
        """The in-process vehicle's streams as the runner sets them before it arms."""
        rates = [(msg_id, mission.link.telemetry_rate) for msg_id in TELEMETRY]
        for msg_id, hz in (*rates, *STATUS):
            # the interval as SET_MESSAGE_INTERVAL carries it: a float32 of microseconds
            self.schedule.set_rate(msg_id, float(np.float32(1e6 / hz)), 0.0)
        fastest = int(min(self.schedule.interval.values()) * 1000)
        self.tick = min(LOCKSTEP_TICK_STEPS, max(1, fastest))
        """[ms] The endpoint's tick: the commander runs, telemetry goes."""
        self.period = 1.0 / mission.link.setpoint_rate
        self.arm_ms = _ms(ARM_AT)
        self.look_ms = _ms(LOCKSTEP_TICK)
        self.lead_ms = _ms(LEAD_IN)
        self.give_up_ms = self.arm_ms + _ms(takeoff_timeout(mission.height))
        self.home = np.full((size, 3), np.nan)
        """Where each vehicle reported it was when it armed: its path is relative to it."""
        self.latest = np.full((size, 3), np.nan)
        """The last position each reported (LOCAL_POSITION_NED)."""
        self.climbs: list[LineMove] = []
        self.done = np.full(size, -1)
        """[ms] When each vehicle's climb ended (AUTO.LOITER), -1 before."""
        self.primed = np.full(size, -1)
        """[ms] When the ground station saw each at the height and began its stream."""
        self.starts = np.full(size, np.nan)
        """[s since the boot] When each vehicle's path begins (NaN until it is seen at the
        height), as the runner takes it: its clock when the stream began, plus the lead-in."""
        self.failed = np.zeros(size, dtype=bool)
        self.offboard = np.zeros(size, dtype=bool)
        """In OFFBOARD, flying its path."""
        self._climbing = list(range(size))
        """The vehicles not in OFFBOARD yet: the commander flies them."""
        self._streams: dict[int, tuple[float, np.ndarray | slice]] = {}
        """The path's start [s] and the vehicles whose streams began at each moment [ms]:
        they fly the same path time."""
        self._switched: set[int] = set()
        """The moments of `_streams` whose vehicles are in OFFBOARD."""
        self._end: int | None = None
        """[ms] When the last path ends, once every vehicle is on its way or failed."""
        self.setpoints = np.repeat(local_setpoint(), size)
        """What each vehicle flies (a `sim.setpoint` record each)."""

    # -- when ----------------------------------------------------------------------------

    def _stamp(self, k: int) -> int:
        """[ms] The stamp of the stream's deadline k."""
        return _ms(k * self.period)

    def _last_deadline(self, now: int) -> int:
        k = int(now * 1e-3 / self.period) + 1
        while self._stamp(k) > now:
            k -= 1
        return k

    def next_event(self, now: int) -> int:
        """[ms] The next moment anything happens: a tick, a look of the ground station, a
        stamp."""
        tick = (now // self.tick + 1) * self.tick
        look = (now // self.look_ms + 1) * self.look_ms
        return min(tick, look, self._stamp(self._last_deadline(now) + 1))

    def finished(self, now: int) -> bool:
        """Every vehicle has flown its whole path, or failed."""
        return self._end is not None and now > self._end

    # -- what ----------------------------------------------------------------------------

    def arm(self, est: np.ndarray, yaw: np.ndarray) -> None:
        """At `ARM_AT`: each vehicle's home (what it last reported) and its climb, from where
        it believes it is (`est`, (N, 3)) at its heading `yaw` (N,)."""
        cp, h = self.commander, self.mission.height
        self.home = self.latest.copy()
        self.climbs = [
            LineMove(p.copy(), [p[0], p[1], p[2] + h], cp.takeoff_speed, cp.auto_accel) for p in est
        ]
        self.setpoints["yaw"] = yaw

    def tick_at(self, now: int, est: np.ndarray) -> None:
        """The endpoint's tick at `now` (after `ARM_AT`) on the estimates `est` (N, 3): the
        setpoint each vehicle flies from now on (`setpoints`), and the climbs that end."""
        sp = self.setpoints
        for primed, (start, rows) in self._streams.items():
            if now <= primed + self.lead_ms:
                continue  # switched to OFFBOARD once the lead-in has passed, flown from after
            if primed not in self._switched:
                self._switched.add(primed)
                self.offboard[rows] = True
                self._climbing = [i for i in self._climbing if not self.offboard[i]]
            s = self.mission.path.sample(self._last_deadline(now) * self.period - start)
            sp["pos"][rows] = s.pos + self.home[rows]
            sp["vel"][rows], sp["acc"][rows], sp["yaw"][rows] = s.vel, s.acc, s.yaw
        t = now * 1e-3  # the vehicle's clock: its step count times the step
        for i in self._climbing:
            self._climb(i, t, est[i])

    def _climb(self, i: int, t: float, est: np.ndarray) -> None:
        """The commander's take-off: the climb's profile, then (once it has ended within
        reach of its top) the hold there, with no feed-forward."""
        climb, sp = self.climbs[i], self.setpoints
        if self.done[i] < 0:
            elapsed = t - ARM_AT - climb.duration
            near = np.linalg.norm(est - climb.end) <= self.climb_radius
            if elapsed >= 0 and (near or elapsed > self.settle):
                self.done[i] = round(t * 1000.0)
                sp["pos"][i], sp["vel"][i], sp["acc"][i] = climb.end, 0.0, np.nan
        if self.done[i] < 0:
            s = climb.sample(t - ARM_AT)
            sp["pos"][i], sp["vel"][i], sp["acc"][i] = s.pos, s.vel, s.acc

    def sampled(self, now: int) -> bool:
        """Whether LOCAL_POSITION_NED goes at this tick."""
        return mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED in self.schedule.due(now * 1e-3)

    def look(self, now: int, landed: np.ndarray) -> None:
        """The ground station's look at `now` (after `ARM_AT`, a multiple of
        `LOCKSTEP_TICK`): each vehicle that holds in the air at the height (by what it last
        reported, and its last heartbeat) begins its stream; one still short of it at
        `takeoff_timeout` fails. `landed` (N,): the vehicles' land detectors."""
        heartbeat = now // 1000 * 1000
        with np.errstate(invalid="ignore"):
            holds = (self.done >= 0) & (self.done <= heartbeat) & ~landed
            height = self.latest[:, 2] - self.home[:, 2] - self.mission.height
            ready = holds & (np.abs(height) < TAKEOFF_TOLERANCE)
        waiting = (self.primed < 0) & ~self.failed
        seen = np.flatnonzero(waiting & ready)
        if len(seen):
            self.primed[seen] = now
            self.starts[seen] = now / 1000.0 + LEAD_IN  # as the runner's clock says it
            everyone = len(seen) == len(self.primed)  # (a slice sets a field faster)
            self._streams[now] = (float(self.starts[seen[0]]), slice(None) if everyone else seen)
        if now >= self.give_up_ms:
            self.failed |= waiting & ~ready
        if self._end is None and np.all(self.failed | (self.primed >= 0)):
            last = self.starts[~self.failed]
            self._end = _ms(float(last.max()) + self.mission.duration) if len(last) else now
