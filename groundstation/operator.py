"""The operator's console without its screen: connect, arm, take off, fly a trajectory or a
mission, hold, land, return, kill, set a parameter, with every refusal explained.

The terminal UI (`groundstation.tui`) is a thin view over an `Operator`: it calls the
actions (each raises `Refused` with a reason the operator can read, or returns what it did)
and draws `state()` ten times a second. The operator keeps flying when nothing draws: its
driver thread records the track for the plots, watches the geofence, logs the flight, and in
lockstep (`--speed max`) is the one that advances the vehicle's time (as fast as it can while
the vehicle is busy, at real time while it waits: `racing`). The safeguards of the
core stay in force: a trajectory enters offboard the PX4 way (setpoints first), and nothing
here stops streaming while the vehicle is in offboard (hold and land switch mode first).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.mavlink.px4 import Px4Mode
from groundstation.link import CommandError, LinkLost, LinkState, LinkStatus
from groundstation.logs import FlightLog
from groundstation.mission.runner import FlightResult, MissionRunner, Phase
from groundstation.mission.schema import Mission, MissionError, load_mission
from groundstation.mission.settings import Safety
from groundstation.session import Session, open_session
from groundstation.streamer import SetpointStreamer, StreamStats
from groundstation.telemetry import StatusText, VehicleTelemetry
from groundstation.trajectories import Setpoint, Trajectory, TrajectoryError
from groundstation.trajectories.catalog import check_fence, choice_of, sample_path
from sim.mavlink.server import ServerConfig

__all__ = ["LogLine", "Operator", "OperatorState", "Refused"]

log = logging.getLogger("hummingbird.operator")

TRACK_KEPT = 3000
"""Samples kept for the plots (at 20 Hz: two and a half minutes)."""
TRACK_EVERY = 0.05
"""[s] Sampling of the plotted track."""
MESSAGES_KEPT = 500
TELEMETRY_RATES = ((32, 20.0), (30, 20.0), (245, 5.0), (1, 2.0), (242, 1.0))
"""(message id, Hz) asked for: LOCAL_POSITION_NED and ATTITUDE for the plots, then
EXTENDED_SYS_STATE, SYS_STATUS, HOME_POSITION."""
LOCKSTEP_TICK = 0.1
FLYABLE = (Px4Mode.LOITER, Px4Mode.POSCTL, Px4Mode.OFFBOARD)
"""Modes from which a trajectory may start."""
RACING_MODES = (Px4Mode.TAKEOFF, Px4Mode.LAND, Px4Mode.RTL)
"""Modes in which fast mode runs as fast as it can (see `Operator.racing`)."""


class Refused(Exception):
    """An action the vehicle's or the console's state does not allow; says why (the UI
    shows it and writes it to the message log)."""


@dataclass(frozen=True)
class LogLine:
    """One line of the message log."""

    wall: float  # time.time()
    kind: str  # "vehicle", "ack", "refused", "link", "info"
    text: str
    severity: int = 6


@dataclass
class OperatorState:
    """Everything the screen shows, as one consistent snapshot."""

    connected: bool
    link: LinkStatus | None
    telemetry: VehicleTelemetry
    reference: Setpoint | None
    stream: StreamStats | None
    streaming: bool
    trajectory: str | None  # name of the trajectory being flown
    paused: bool
    flight_time: float  # [s] since arming (0 when disarmed)
    clock: float  # the flight clock [s]
    mission: str | None  # mission running, if any
    mission_phase: Phase | None
    mission_result: FlightResult | None
    track: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    """Rows t, x, y, z, ref x, ref y, ref z (world ENU; NaN reference when none)."""
    lockstep: bool = False
    home: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world ENU
    progress: tuple[float, float] | None = None  # trajectory (elapsed, duration) [s]
    planned: np.ndarray | None = None  # the trajectory's whole path, world ENU


class Operator:
    """The console's logic over one session."""

    def __init__(
        self,
        connect: str | None = None,
        speed: float = 1.0,
        sim: ServerConfig | None = None,
        log_dir: Path | None = Path("logs"),
        safety: Safety | None = None,
    ) -> None:
        self.connect_url = connect
        self.speed = speed
        self.sim = sim
        self.log_dir = log_dir
        self.safety = safety or Safety()
        self.session: Session | None = None
        self.streamer: SetpointStreamer | None = None
        self.messages: deque[LogLine] = deque(maxlen=MESSAGES_KEPT)
        self.message_count = 0
        self.takeoff_height = 3.0
        self.parameters: dict[str, float] = {}
        self._lock = threading.RLock()
        self._track = np.full((TRACK_KEPT, 7), np.nan)
        self._track_n = 0  # rows written so far (the buffer is a ring)
        self._source_traj: Trajectory | None = None
        self._traj_name: str | None = None
        self._traj_t0 = 0.0
        self._paused_at: Setpoint | None = None
        self._pause_t = 0.0
        self._home: np.ndarray | None = None
        self._finished_noted = False
        self._planned: np.ndarray | None = None
        self._advance_lock = threading.Lock()
        self._log_lock = threading.Lock()
        self._pending_result: FlightResult | None = None
        self._armed_at: float | None = None
        self._flight_log: FlightLog | None = None
        self._runner: MissionRunner | None = None
        self._mission: Mission | None = None
        self._mission_phase: Phase | None = None
        self._mission_result: FlightResult | None = None
        self._stop = threading.Event()
        self._connecting = False
        self._driver: threading.Thread | None = None
        self._last_track = -math.inf
        self._fenced = False

    # -- messages -----------------------------------------------------------------------

    def note(self, kind: str, text: str, severity: int = 6) -> None:
        """Add a line to the message log."""
        with self._lock:
            self.messages.append(LogLine(time.time(), kind, text, severity))
            self.message_count += 1
        log.info("%s: %s", kind, text)

    def messages_since(self, count: int) -> tuple[int, list[LogLine]]:
        """The lines added after the first `count` (those still kept), and the new count."""
        with self._lock:
            new = min(self.message_count - count, len(self.messages))
            return self.message_count, list(self.messages)[len(self.messages) - new :]

    def _on_link_item(self, item: object) -> None:
        if isinstance(item, StatusText):
            self.note("vehicle", item.text, item.severity)
        elif isinstance(item, LinkState):
            self.note("link", f"link {item.value}", 3 if item == LinkState.LOST else 6)

    # -- connection ---------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """A session is open."""
        return self.session is not None

    def connect(self) -> str:
        """Open the session (blocking: the UI runs it in a worker); starts the driver.
        `connected` turns true only when the console is ready (rates set, parameters
        read)."""
        with self._lock:
            if self.session is not None or self._connecting:
                raise Refused("already connected" if self.session else "connecting already")
            self._connecting = True
        try:
            return self._connect()
        finally:
            self._connecting = False

    def _connect(self) -> str:
        self.note("link", f"connecting to {self.connect_url or 'the simulated vehicle'}")
        try:
            session = open_session(self.connect_url, self.speed, sim=self.sim)
        except (OSError, ValueError, LinkLost) as exc:
            raise Refused(f"cannot connect: {exc}") from None
        link = session.link
        link.add_listener(self._on_link_item)
        self.streamer = SetpointStreamer(link, session.clock, 50.0)
        for msg_id, hz in TELEMETRY_RATES:
            try:
                link.set_rate(msg_id, hz)
            except CommandError as exc:
                self.note("refused", str(exc))
        try:
            self.parameters = link.get_all_params()
        except (CommandError, LinkLost) as exc:
            self.note("info", f"parameters not read: {exc}", 4)
        if not session.clock.lockstep:
            self.streamer.start()
        self._stop.clear()
        self.session = session
        self._driver = threading.Thread(target=self._drive, name="operator", daemon=True)
        self._driver.start()
        sysid = link.target[0]
        self.note("link", f"connected to system {sysid} on {link.spec.url}")
        return f"connected to system {sysid}"

    def close(self) -> None:
        """Stop everything and close the session (the vehicle's failsafes take over)."""
        self._stop.set()
        if self._runner is not None:
            self._runner.abort("the console is closing")
        if self._driver is not None and self._driver is not threading.current_thread():
            self._driver.join(2.0)
        if self.streamer is not None:
            self.streamer.stop()
        self._finish_flight_log()
        if self.session is not None:
            self.session.close()
            self.session = None

    # -- the driver ---------------------------------------------------------------------

    def _drive(self) -> None:
        while not self._stop.is_set():
            session = self.session
            if session is None:
                return
            try:
                if session.clock.lockstep:
                    started = time.monotonic()
                    with self._advance_lock:
                        running = self._runner is not None
                        if not running:  # a running mission drives the clock itself
                            self.streamer.advance(session.clock.now() + LOCKSTEP_TICK)
                    if running:
                        time.sleep(0.01)
                    elif not self.racing():
                        time.sleep(max(0.0, LOCKSTEP_TICK - (time.monotonic() - started)))
                else:
                    time.sleep(TRACK_EVERY)
                self._watch()
            except LinkLost as exc:
                self.note("link", str(exc), 3)
                time.sleep(0.5)
            except Exception as exc:  # the console must not die with its driver
                log.exception("operator driver")
                self.note("info", f"internal error: {exc}", 3)
                time.sleep(0.5)

    def racing(self) -> bool:
        """In fast mode, time races while the vehicle is doing something (taking off,
        flying a trajectory or a mission, landing, returning) and runs at real time while it
        waits for the operator (on the ground, holding), so that waiting does not drain the
        battery or trip the vehicle's timeouts in a blink."""
        if self._runner is not None:
            return True
        tel = self.session.link.telemetry if self.session else None
        if tel is None or not tel.armed:
            return False
        if tel.mode in RACING_MODES or tel.landed in ("taking off", "landing"):
            return True
        progress = self._progress(self.session.clock.now())
        return progress is not None and progress[0] < progress[1] and self._paused_at is None

    def _watch(self) -> None:
        tel = self.session.link.telemetry
        now = self.session.clock.now()
        if tel.armed and self._armed_at is None:
            self._armed_at = now
            self._home = tel.pos_enu.copy() if np.all(np.isfinite(tel.pos_enu)) else None
            self._start_flight_log()
        elif not tel.armed and self._armed_at is not None:
            self._armed_at = None
            if self._runner is None:  # a mission's log ends with its results
                self._finish_flight_log(self._pending_result)
        if now - self._last_track >= TRACK_EVERY and np.all(np.isfinite(tel.pos_enu)):
            self._last_track = now
            ref = self.reference()
            row = self._track[self._track_n % TRACK_KEPT]
            row[0], row[1:4] = now, tel.pos_enu
            row[4:7] = ref.pos if ref is not None else np.nan
            self._track_n += 1
        progress = self._progress(now)
        if progress is not None and progress[0] >= progress[1] and not self._finished_noted:
            self._finished_noted = True
            self.note("info", f"{self._traj_name} finished: holding its end point")
        if tel.armed and tel.mode == Px4Mode.OFFBOARD and self._runner is None:
            offset = tel.pos_enu - self.home()
            out = (
                math.hypot(offset[0], offset[1]) > self.safety.geofence_radius
                or offset[2] > self.safety.geofence_height
            )
            if out and not self._fenced:
                self._fenced = True
                self.note("refused", "geofence breached: holding", 2)
                threading.Thread(target=self._safe_hold, daemon=True).start()
            self._fenced = out

    def _safe_hold(self) -> None:
        try:
            self.hold()
        except Refused as exc:
            self.note("refused", str(exc), 2)

    def _start_flight_log(self) -> None:
        with self._log_lock:
            if self.log_dir is not None and self._flight_log is None:
                self._open_flight_log()

    def _open_flight_log(self) -> None:
        try:
            self._flight_log = FlightLog(
                self.log_dir, self._mission.name if self._mission else "console"
            )
        except OSError as exc:
            self.note("info", f"cannot log this flight: {exc}", 3)
            return
        self._flight_log.update(
            vehicle=self.connect_url or "in-process simulated vehicle",
            source="terminal UI",
            speed=None if math.isinf(self.speed) else self.speed,
            parameters=self.parameters,
            mission=self._mission.name if self._mission else None,
            mission_file=self._mission.source if self._mission else None,
        )
        self.session.link.tlog = self._flight_log.tlog
        self.note("info", f"logging to {self._flight_log.dir}")

    def _finish_flight_log(self, result: FlightResult | None = None) -> None:
        with self._log_lock:
            if self._flight_log is not None:
                self._close_flight_log(result)

    def _close_flight_log(self, result: FlightResult | None) -> None:
        self._pending_result = None
        if self.session is not None:
            self.session.link.tlog = None
        stream = self.streamer.stats() if self.streamer else None
        if result is not None:
            self._flight_log.finish(
                status=result.outcome.value,
                reason=result.reason,
                checks=[FlightLog.record(c) | {"passed": c.passed} for c in result.checks],
                stream=FlightLog.record(result.stream) if result.stream else None,
                flight_time=result.flight_time,
            )
        else:
            self._flight_log.finish(
                status="disarmed" if self.session else "console closed",
                stream=FlightLog.record(stream) if stream else None,
            )
        self._flight_log = None

    # -- state --------------------------------------------------------------------------

    def home(self) -> np.ndarray:
        """Where this flight's coordinates start (world ENU): where the vehicle armed, or
        the vehicle's home before that."""
        if self._home is not None:
            return self._home
        tel = self.session.link.telemetry if self.session else None
        if tel is not None and tel.home_enu is not None:
            return tel.home_enu
        return np.zeros(3)

    def start_point(self) -> tuple[float, float, float]:
        """Where a trajectory started now would begin (relative to home): the vehicle, or
        above home at the take-off height when it is not flying."""
        tel = self.session.link.telemetry if self.session else None
        if (
            tel is None
            or not tel.armed
            or tel.landed != "in air"
            or not np.all(np.isfinite(tel.pos_enu))
        ):
            return (0.0, 0.0, self.takeoff_height)
        return tuple((tel.pos_enu - self.home()).tolist())

    def _progress(self, now: float) -> tuple[float, float] | None:
        with self._lock:
            if self._source_traj is None:
                return None
            end = self._pause_t if self._paused_at is not None else now
            return max(0.0, end - self._traj_t0), self._source_traj.duration

    def stream_lateness(self, last: int) -> np.ndarray:
        """The setpoint stream's last `last` lateness figures [s] (for its benchmark)."""
        return self.streamer.lateness(last) if self.streamer else np.zeros(0)

    def track(self) -> np.ndarray:
        """The recorded track, oldest first (a copy)."""
        n = self._track_n
        if n <= TRACK_KEPT:
            return self._track[:n].copy()
        k = n % TRACK_KEPT
        return np.concatenate((self._track[k:], self._track[:k]))

    def reference(self) -> Setpoint | None:
        """The setpoint being streamed now (world ENU), if any."""
        if self.streamer is None or not self.streamer.streaming:
            return None
        return self.streamer.last_setpoint

    def state(self) -> OperatorState:
        """A snapshot for the screen."""
        session = self.session
        if session is None:
            return OperatorState(
                False,
                None,
                VehicleTelemetry(),
                None,
                None,
                False,
                None,
                False,
                0.0,
                0.0,
                None,
                None,
                self._mission_result,
                home=self.home(),
            )
        now = session.clock.now()
        return OperatorState(
            True,
            session.link.status(),
            session.link.telemetry.snapshot(),
            self.reference(),
            self.streamer.stats() if self.streamer else None,
            bool(self.streamer and self.streamer.streaming),
            self._traj_name,
            self._paused_at is not None,
            now - self._armed_at if self._armed_at is not None else 0.0,
            now,
            self._mission.name if self._runner is not None else None,
            self._mission_phase,
            self._mission_result,
            self.track(),
            session.clock.lockstep,
            self.home(),
            self._progress(now),
            self._planned,
        )

    # -- actions ------------------------------------------------------------------------

    def _need(self, connected: bool = True) -> tuple[Session, VehicleTelemetry]:
        if connected and self.session is None:
            raise Refused("not connected (press c)")
        if self._runner is not None:
            raise Refused(f"mission {self._mission.name} is flying: abort it first (x)")
        return self.session, self.session.link.telemetry

    def _command(self, what: str, fn: object, *args: object) -> str:
        try:
            fn(*args)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"{what}: {exc}") from None
        self.note("ack", f"{what}: accepted")
        return f"{what}: accepted"

    def arm(self) -> str:
        """Arm (the vehicle's pre-arm checks apply)."""
        session, tel = self._need()
        if tel.armed:
            raise Refused("already armed")
        return self._command("arm", session.link.arm)

    def disarm(self) -> str:
        """Disarm on the ground."""
        session, tel = self._need()
        if not tel.armed:
            raise Refused("not armed")
        if tel.landed != "on ground":
            raise Refused("in the air: land first (l), or kill (k)")
        return self._command("disarm", session.link.disarm)

    def takeoff(self, height: float | None = None) -> str:
        """Take off to `height` (default `takeoff_height`) above home; arms first."""
        session, tel = self._need()
        height = self.takeoff_height if height is None else height
        if tel.armed and tel.landed != "on ground":
            raise Refused("already flying")
        if not 0.5 <= height <= self.safety.geofence_height:
            raise Refused(
                f"take-off height {height:g} m is outside 0.5-{self.safety.geofence_height:g} m"
            )
        try:
            session.link.set_param("MIS_TAKEOFF_ALT", float(height))
        except CommandError as exc:
            raise Refused(str(exc)) from None
        if not tel.armed:
            self._command("arm", session.link.arm)
        return self._command(f"take-off to {height:g} m", session.link.takeoff)

    def plan(self, build: object) -> tuple[Trajectory, np.ndarray]:
        """The trajectory `build(start_point())` makes, with its path (n x 3, relative to
        home) checked against the geofence; TrajectoryError names what is wrong."""
        traj = build(self.start_point())
        path = sample_path(traj)
        check_fence(path, self.safety.geofence_radius, self.safety.geofence_height)
        return traj, path

    def plan_choice(self, key: str, values: dict[str, str]) -> tuple[float, np.ndarray]:
        """`plan` for a trajectory of the console's menu (`catalog.CATALOG`) from its form's
        text values: its duration and path."""
        traj, path = self.plan(lambda start: choice_of(key).build(values, start))
        return traj.duration, path

    def start_choice(self, key: str, values: dict[str, str]) -> str:
        """`start_trajectory` for a trajectory of the menu, from its form's values."""
        choice = choice_of(key)
        return self.start_trajectory(choice.title, lambda start: choice.build(values, start))

    def start_trajectory(self, name: str, build: object) -> str:
        """Fly a trajectory that `build(start)` makes from where the vehicle is (relative
        to home); enters offboard after streaming its start (PX4's way)."""
        session, tel = self._need()
        if not tel.armed or tel.landed == "on ground":
            raise Refused("not flying: take off first (t)")
        if tel.mode not in FLYABLE:
            raise Refused(
                f"the vehicle is in {tel.mode.label if tel.mode else '?'}: hold first (h)"
            )
        try:
            traj, path = self.plan(build)
        except TrajectoryError as exc:
            raise Refused(str(exc)) from None
        with self._lock:
            self._planned = path + self.home()
            self._source_traj = traj
            self._traj_name = name
            self._paused_at = None
            self._traj_t0 = session.clock.now() + 0.5
            self._finished_noted = False
            self.streamer.set_source(self._trajectory_setpoint)
        if tel.mode != Px4Mode.OFFBOARD:
            self._settle(0.5)
            self._command("offboard", session.link.set_mode, Px4Mode.OFFBOARD)
        self.note("info", f"flying {name} ({traj.duration:.0f} s)")
        return f"flying {name}"

    def _settle(self, seconds: float) -> None:
        """Let `seconds` of flight time pass (setpoints go out meanwhile)."""
        clock = self.session.clock
        end = clock.now() + seconds
        while clock.now() < end:
            if clock.lockstep:
                time.sleep(0.005)  # the driver advances time
            else:
                time.sleep(0.02)

    def _trajectory_setpoint(self, t: float) -> Setpoint:
        with self._lock:
            if self._paused_at is not None:
                return self._paused_at
            sp = self._source_traj.sample(t - self._traj_t0)
        return Setpoint(sp.pos + self.home(), sp.vel, sp.acc, sp.yaw, sp.yaw_rate)

    def toggle_pause(self) -> str:
        """Pause the trajectory (hold its current point, still in offboard) or resume it."""
        session, _ = self._need()
        with self._lock:
            if self._source_traj is None or not self.streamer.streaming:
                raise Refused("no trajectory is flying")
            now = session.clock.now()
            if self._paused_at is None:
                sp = self._trajectory_setpoint(now)
                self._paused_at = Setpoint(sp.pos, np.zeros(3), np.zeros(3), sp.yaw)
                self._pause_t = now
                self.note("info", f"{self._traj_name} paused")
                return "paused"
            self._traj_t0 += now - self._pause_t  # resume where it stopped
            self._paused_at = None
            self.note("info", f"{self._traj_name} resumed")
            return "resumed"

    def _leave_offboard(self, mode: Px4Mode, what: str, fn: object = None) -> str:
        session, tel = self._need()
        if not tel.armed:
            raise Refused("not armed")
        if fn is None:
            result = self._command(what, session.link.set_mode, mode)
        else:
            result = self._command(what, fn)
        self._clear_trajectory()  # only after the vehicle left offboard
        return result

    def _clear_trajectory(self) -> None:
        with self._lock:
            if self.streamer is not None:
                self.streamer.set_source(None)
            self._source_traj = None
            self._planned = None
            self._traj_name = None
            self._paused_at = None

    def hold(self) -> str:
        """Hold where the vehicle is (AUTO.LOITER), then stop streaming."""
        return self._leave_offboard(Px4Mode.LOITER, "hold")

    def land(self) -> str:
        """Land where the vehicle is."""
        _, tel = self._need()
        if tel.armed and tel.landed == "on ground":
            raise Refused("on the ground already")
        return self._leave_offboard(Px4Mode.LAND, "land", self.session.link.land)

    def return_to_launch(self) -> str:
        """Return home and land."""
        return self._leave_offboard(Px4Mode.RTL, "return", self.session.link.return_to_launch)

    def kill(self) -> str:
        """Motors off now, wherever the vehicle is (the UI asks first). Always sent."""
        if self.session is None:
            raise Refused("not connected")
        self.session.link.kill()
        if self._runner is not None:
            self._runner.abort("killed by the operator")
        self._clear_trajectory()
        self.note("refused", "KILL sent: motors off", 1)
        return "kill sent"

    def set_param(self, name: str, value: float) -> str:
        """Set a vehicle parameter (its range is checked by the vehicle)."""
        session, _ = self._need()
        name = name.strip().upper()
        if not name:
            raise Refused("which parameter?")
        try:
            current = session.link.get_param(name)
        except CommandError:
            raise Refused(f"the vehicle has no parameter {name}") from None
        integer = isinstance(current, int)
        if integer and float(value) != int(value):
            raise Refused(f"{name} takes whole numbers")
        try:
            got = session.link.set_param(
                name, int(value) if integer else float(value), integer=integer
            )
        except CommandError as exc:
            raise Refused(str(exc)) from None
        self.parameters[name] = got
        self.note("ack", f"{name} = {got:g}")
        return f"{name} = {got:g}"

    # -- missions -----------------------------------------------------------------------

    def fly_mission_file(self, path: str) -> str:
        """`fly_mission` of a mission file."""
        try:
            mission = load_mission(path)
        except MissionError as exc:
            raise Refused(str(exc)) from None
        return self.fly_mission(mission)

    def get_parameters(self) -> dict[str, float]:
        """The vehicle's parameters as last read or set."""
        return dict(self.parameters)

    def fly_mission(self, mission: Mission, done: object = None) -> str:
        """Fly a mission in a thread of its own (from the ground: it arms and takes off);
        `done(result)` is called when it ends."""
        session, tel = self._need()
        if tel.armed:
            raise Refused("a mission starts on the ground, disarmed: land first")
        self._mission = mission
        self._mission_result = None
        self.streamer.set_source(None)

        def progress(phase: Phase, segment: str, t: float, total: float, err: float) -> None:
            if phase != self._mission_phase:
                self.note("info", f"mission {mission.name}: {phase.value}")
            self._mission_phase = phase

        runner = MissionRunner(mission, session.link, session.clock, progress)

        def run() -> None:
            result = runner.run()
            self._mission_result = result
            self._runner = None
            self._pending_result = result
            if not session.link.telemetry.armed:
                self._finish_flight_log(result)
            self._mission = None
            passed = sum(c.passed for c in result.checks)
            self.note(
                "info",
                f"mission {mission.name}: {result.outcome.value}, {passed} of "
                f"{len(result.checks)} checks passed"
                + (f" ({result.reason})" if result.reason else ""),
            )
            if done is not None:
                done(result)

        with self._advance_lock:  # the driver's advance in flight ends first
            self._runner = runner
        threading.Thread(target=run, name=f"mission {mission.name}", daemon=True).start()
        return f"flying mission {mission.name}"

    def abort_mission(self) -> str:
        """Abort the mission being flown (it holds, then lands)."""
        if self._runner is None:
            raise Refused("no mission is flying")
        self._runner.abort()
        self.note("info", "mission abort asked: holding, then landing")
        return "aborting"

    @property
    def mission_running(self) -> bool:
        """A mission is being flown."""
        return self._runner is not None
