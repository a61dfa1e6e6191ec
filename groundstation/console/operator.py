"""The operator's console without its screen: connect, arm, take off, fly a trajectory or a
mission, pause, hold, land, return, kill, set a parameter, with every refusal explained.

The terminal UI (`groundstation.tui`) is a thin view over an `Operator` (through
`groundstation.console.api.OperatorApi`): it calls the actions, each of which returns what
it did or raises `Refused` with a reason (written to the message log here), and draws
`state()` ten times a second. The operator keeps flying when nothing draws: its driver
thread records the track for the plots, watches the geofence, keeps the flight log, and in
lockstep (`--speed max`) is the one that advances the vehicle's time (as fast as it can
while the vehicle is busy, at real time while it waits: `racing`). It is built from the
flight core the mission runner uses (`groundstation.flight`: the session's one streamer,
the trajectory player, the time driver, the offboard entry, the geofence), so a
trajectory enters offboard the PX4 way (setpoints first), and nothing here stops streaming
while the vehicle is in offboard (hold and land switch mode first).

Why one module of 700 lines: the operator is the one object behind the `OperatorApi`, a
method per action with its refusals, and the driver thread that keeps the flight going
when nothing draws. Its parts live elsewhere (the message log, the track, the flight core,
the flight log, the mission runner); what is here is the console's own logic.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Concatenate, ParamSpec, TypeVar

import numpy as np

from common.mavlink.dialect import LandedState, Severity
from common.mavlink.impair import Impairment
from common.mavlink.px4 import Px4Mode
from groundstation.console.api import OperatorState, Refused
from groundstation.console.message_log import LogKind, MessageLog
from groundstation.console.track import Track
from groundstation.flight.clock import Clock
from groundstation.flight.driver import TimeDriver
from groundstation.flight.fence import Geofence
from groundstation.flight.flight_log import FlightLog
from groundstation.flight.offboard import enter_offboard, mode_to_arm
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.result import FlightResult
from groundstation.flight.session import Session, open_session
from groundstation.link.telemetry import StatusText, VehicleTelemetry
from groundstation.link.vehicle_link import (
    KILL_CONFIRM,
    CommandError,
    LinkLost,
    LinkState,
    VehicleLink,
)
from groundstation.mission.runner import MissionRunner, Phase
from groundstation.mission.schema import Mission, MissionError, load_mission
from groundstation.mission.settings import Safety
from groundstation.trajectories import Setpoint, Trajectory, TrajectoryError
from groundstation.trajectories.catalog import check_path, choice_of, sample_path

if TYPE_CHECKING:
    from sim.server import ServerConfig

__all__ = ["Operator"]

log = logging.getLogger("hummingbird.operator")

TRACK_EVERY = 0.05
"""[s] Sampling of the plotted track."""
SETPOINT_RATE = 50.0
"""[Hz] The console's setpoint stream (a mission streams at its own rate while it flies)."""
TELEMETRY_RATES = ((32, 20.0), (30, 20.0), (245, 5.0), (1, 2.0), (242, 1.0))
"""(message id, Hz) asked for: LOCAL_POSITION_NED and ATTITUDE for the plots, then
EXTENDED_SYS_STATE, SYS_STATUS, HOME_POSITION."""
LOCKSTEP_TICK = 0.1
"""[s] The console's time driver step in lockstep (a mission steps 0.2 s while it flies)."""
SETTLE = 0.5
"""[s] Setpoints streamed before a trajectory asks for offboard (PX4's proof of life)."""
FLYABLE = (Px4Mode.LOITER, Px4Mode.POSCTL, Px4Mode.OFFBOARD)
"""Modes from which a trajectory may start."""
REASON_AGE = 2.0
"""[s] A STATUSTEXT this much older than the heartbeat that showed the vehicle out of
offboard at most may say why it left."""
RACING_MODES = (Px4Mode.TAKEOFF, Px4Mode.LAND, Px4Mode.RTL)
"""Modes in which fast mode runs as fast as it can (see `Operator.racing`)."""

P = ParamSpec("P")
R = TypeVar("R")


def records_refusal(
    what: str,
) -> Callable[[Callable[Concatenate[Operator, P], R]], Callable[Concatenate[Operator, P], R]]:
    """An action whose refusal goes to the message log as "`what`: reason" (once, however
    deep the actions call each other) before it reaches the caller."""

    def wrap(
        action: Callable[Concatenate[Operator, P], R],
    ) -> Callable[Concatenate[Operator, P], R]:
        @functools.wraps(action)
        def act(self: Operator, *args: P.args, **kwargs: P.kwargs) -> R:
            try:
                return action(self, *args, **kwargs)
            except Refused as exc:
                if not exc.noted:
                    exc.noted = True
                    self.note(LogKind.REFUSED, f"{what}: {exc}", Severity.WARNING)
                raise

        return act

    return wrap


class Operator:
    """The console's logic over one session."""

    def __init__(
        self,
        connect: str | None = None,
        speed: float = 1.0,
        sim: ServerConfig | None = None,
        log_dir: Path | None = Path("logs"),
        safety: Safety | None = None,
        signing_key: bytes | None = None,
        impairment: Impairment | None = None,
    ) -> None:
        self.connect_url = connect
        self.signing_key = signing_key
        self.impairment = impairment
        self.speed = speed
        self.sim = sim
        self.log_dir = log_dir
        self.safety = safety or Safety()
        self.fence = Geofence(self.safety.geofence_radius, self.safety.geofence_height)
        self.session: Session | None = None
        self.driver: TimeDriver | None = None
        self.messages = MessageLog()
        self.track = Track()
        self.takeoff_height = 3.0
        self.parameters: dict[str, float] = {}
        self.player: TrajectoryPlayer | None = None
        self._planned: np.ndarray | None = None
        self._finished_noted = False
        self._in_offboard = False  # the trajectory has been flown in offboard
        self._leaving = 0  # switches out of offboard the console is making itself
        self._going_down: str | None = None  # "landing" or "returning" since asked for
        self._overrides = 0  # holds, lands, returns and kills asked for: a take-off yields
        self._lock = threading.RLock()
        self._advance_lock = threading.Lock()
        self._log_lock = threading.Lock()
        self._flight_log: FlightLog | None = None
        self._pending_result: FlightResult | None = None
        self._armed_at: float | None = None
        self._runner: MissionRunner | None = None
        self._mission: Mission | None = None
        self._mission_phase: Phase | None = None
        self._mission_result: FlightResult | None = None
        self._stop = threading.Event()
        self._connecting = False
        self._driver_thread: threading.Thread | None = None
        self._last_track = -math.inf
        self._fenced = False

    # -- messages -----------------------------------------------------------------------

    def note(self, kind: LogKind, text: str, severity: int = Severity.INFO) -> None:
        """Add a line to the message log."""
        self.messages.note(kind, text, severity)

    def _on_link_item(self, item: object) -> None:
        if isinstance(item, StatusText):
            self.note(LogKind.VEHICLE, item.text, item.severity)
        elif isinstance(item, LinkState):
            lost = item == LinkState.LOST
            self.note(LogKind.LINK, f"link {item.value}", Severity.ERROR if lost else Severity.INFO)

    # -- connection ---------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """A session is open."""
        return self.session is not None

    @records_refusal("connect")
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
        self.note(LogKind.LINK, f"connecting to {self.connect_url or 'the simulated vehicle'}")
        try:
            session = open_session(
                self.connect_url,
                self.speed,
                sim=self.sim,
                setpoint_rate=SETPOINT_RATE,
                signing_key=self.signing_key,
                impairment=self.impairment,
            )
        except (OSError, ValueError, LinkLost) as exc:
            raise Refused(f"cannot connect: {exc}") from None
        link = session.link
        link.add_listener(self._on_link_item)
        self.driver = TimeDriver(session.clock, session.streamer, LOCKSTEP_TICK)
        for msg_id, hz in TELEMETRY_RATES:
            try:
                link.set_rate(msg_id, hz)
            except CommandError as exc:
                self.note(LogKind.REFUSED, str(exc))
        try:
            self.parameters = session.params.get_all()
        except (CommandError, LinkLost) as exc:
            self.note(LogKind.INFO, f"parameters not read: {exc}", Severity.WARNING)
        self._stop.clear()
        self.session = session
        self._driver_thread = threading.Thread(target=self._drive, name="operator", daemon=True)
        self._driver_thread.start()
        sysid = link.wait_connected(0.0)[0]
        self.note(LogKind.LINK, f"connected to system {sysid} on {link.spec.url}")
        return f"connected to system {sysid}"

    def close(self) -> None:
        """Stop everything and close the session (the vehicle's failsafes take over)."""
        self._stop.set()
        if self._runner is not None:
            self._runner.abort("the console is closing")
        if (
            self._driver_thread is not None
            and self._driver_thread is not threading.current_thread()
        ):
            self._driver_thread.join(2.0)
        if self.session is not None:
            self.session.streamer.stop()
        self._finish_flight_log()
        if self.session is not None:
            self.session.close()
            self.session = None

    # -- the driver ---------------------------------------------------------------------

    def _drive(self) -> None:
        while not self._stop.is_set():
            session, driver = self.session, self.driver
            if session is None or driver is None:
                return
            try:
                if session.clock.lockstep:
                    started = time.monotonic()
                    with self._advance_lock:
                        running = self._runner is not None
                        if not running:  # a running mission drives the clock itself
                            driver.step()
                    if running:
                        time.sleep(0.01)
                    elif not self.racing():
                        time.sleep(max(0.0, LOCKSTEP_TICK - (time.monotonic() - started)))
                else:
                    time.sleep(TRACK_EVERY)
                self._watch(session)
            except LinkLost as exc:
                self.note(LogKind.LINK, str(exc), Severity.ERROR)
                time.sleep(0.5)
            except Exception as exc:  # the console must not die with its driver
                log.exception("operator driver")
                self.note(LogKind.INFO, f"internal error: {exc}", Severity.ERROR)
                time.sleep(0.5)

    def racing(self) -> bool:
        """In fast mode, time races while the vehicle is doing something (taking off,
        flying a trajectory or a mission, landing, returning) and runs at real time while it
        waits for the operator (on the ground, holding), so that waiting does not drain the
        battery or trip the vehicle's timeouts in a blink."""
        session = self.session
        if self._runner is not None:
            return True
        if session is None or not session.link.telemetry.armed:
            return False
        tel = session.link.telemetry
        if tel.mode in RACING_MODES or tel.landed in (LandedState.TAKEOFF, LandedState.LANDING):
            return True
        player = self.player
        now = session.clock.now()
        return player is not None and not player.paused and not player.finished(now)

    def _watch(self, session: Session) -> None:
        tel = session.link.telemetry
        now = session.clock.now()
        if tel.armed and self._armed_at is None:
            self._armed_at = now
            self._start_flight_log(session)
        elif not tel.armed and self._armed_at is not None:
            self._armed_at = None
            if self._runner is None:  # a mission's log ends with its results
                self._finish_flight_log(self._pending_result)
        if now - self._last_track >= TRACK_EVERY and np.all(np.isfinite(tel.pos_enu)):
            self._last_track = now
            ref = self.reference()
            ref_pos = ref.pos if ref is not None else np.full(3, np.nan)
            self.track.append(np.concatenate(([now], tel.pos_enu, ref_pos)))
        player = self.player
        if player is not None and self._runner is None and session.link.state == LinkState.LOST:
            # as the mission runner does: a stream the operator cannot watch stops, and the
            # vehicle's failsafe holds, then lands (a downlink lost alone would let it fly on)
            self._clear_trajectory()
            self.note(
                LogKind.LINK,
                f"link lost: {player.name} stopped; the vehicle's failsafe holds, then lands",
                Severity.CRITICAL,
            )
            return
        if player is not None and player.finished(now) and not self._finished_noted:
            self._finished_noted = True
            self.note(LogKind.INFO, f"{player.name} finished: holding its end point")
        if player is not None and self._runner is None:
            self._watch_offboard(player, tel)
        if tel.armed and tel.mode == Px4Mode.OFFBOARD and self._runner is None:
            breach = self.fence.breach(tel.pos_enu - self.home())
            if breach is not None and not self._fenced:
                self.note(
                    LogKind.REFUSED, f"geofence breached ({breach}): holding", Severity.CRITICAL
                )
                threading.Thread(target=self._safe_hold, daemon=True).start()
            self._fenced = breach is not None

    def _watch_offboard(self, player: TrajectoryPlayer, tel: VehicleTelemetry) -> None:
        """The vehicle left offboard on its own (a failsafe, another ground station, its
        pilot): say so and stop the trajectory, so that the console shows what the vehicle
        does, not what it was asked; the operator then takes over (a trajectory, land)."""
        with self._lock:
            if self.player is not player:  # the operator started another meanwhile
                return
            if tel.mode == Px4Mode.OFFBOARD:
                self._in_offboard = True
                return
            if not self._in_offboard or self._leaving:
                return
            self._clear_trajectory()
        # the vehicle's own reason, if one came with the change (it may be lost on the way)
        recent = [t for t in list(tel.texts) if t.time >= tel.heartbeat_time - REASON_AGE]
        why = recent[-1].text if recent else "no reason given"
        mode = tel.mode.label if tel.mode else "?"
        self.note(
            LogKind.REFUSED,
            f"the vehicle left offboard ({mode}: {why}): {player.name} stopped",
            Severity.CRITICAL,
        )

    def _safe_hold(self) -> None:
        with contextlib.suppress(Refused):  # a refusal is in the message log already
            self.hold()

    # -- the flight log -----------------------------------------------------------------

    def _start_flight_log(self, session: Session) -> None:
        with self._log_lock:
            if self.log_dir is None or self._flight_log is not None:
                return
            name = self._mission.name if self._mission else "console"
            try:
                self._flight_log = FlightLog(self.log_dir, name)
            except OSError as exc:
                self.note(LogKind.INFO, f"cannot log this flight: {exc}", Severity.ERROR)
                return
            self._flight_log.update(
                vehicle=self.connect_url or "in-process simulated vehicle",
                source="terminal UI",
                speed=None if math.isinf(self.speed) else self.speed,
                parameters=self.parameters,
                mission=self._mission.name if self._mission else None,
                mission_file=self._mission.source if self._mission else None,
            )
            session.link.tlog = self._flight_log.tlog
            self.note(LogKind.INFO, f"logging to {self._flight_log.dir}")

    def _finish_flight_log(self, result: FlightResult | None = None) -> None:
        with self._log_lock:
            if self._flight_log is None:
                return
            self._pending_result = None
            if self.session is not None:
                self.session.link.tlog = None
            armed = self.session is not None and self.session.link.telemetry.armed
            status = "disarmed"
            if self._stop.is_set():  # the console quit (asked first when armed)
                status = "console closed while armed" if armed else "console closed"
            stream = self.session.streamer.stats() if self.session else None
            self._flight_log.close_with(result, status=status, stream=stream)
            self._flight_log = None

    # -- state --------------------------------------------------------------------------

    def home(self) -> np.ndarray:
        """Where this flight's coordinates start (world ENU): where the vehicle armed, or
        the vehicle's home before that."""
        tel = self.session.link.telemetry if self.session else None
        if tel is not None and tel.armed_at_enu is not None:
            return tel.armed_at_enu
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
            or tel.landed != LandedState.IN_AIR
            or not np.all(np.isfinite(tel.pos_enu))
        ):
            return (0.0, 0.0, self.takeoff_height)
        return tuple((tel.pos_enu - self.home()).tolist())

    def stream_lateness(self, last: int) -> np.ndarray:
        """The setpoint stream's last `last` lateness figures [s] (for its benchmark)."""
        return self.session.streamer.lateness(last) if self.session else np.zeros(0)

    def reference(self) -> Setpoint | None:
        """The setpoint being streamed now (world ENU), if any."""
        streamer = self.session.streamer if self.session else None
        if streamer is None or not streamer.streaming:
            return None
        return streamer.last_setpoint

    def state(self, track_since: int = 0, messages_since: int = 0) -> OperatorState:
        """A snapshot for the screen, with the track rows and message lines after the
        counts given."""
        message_count, lines = self.messages.since(messages_since)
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
                messages=lines,
                message_count=message_count,
                home=self.home(),
            )
        now = session.clock.now()
        player = self.player
        return OperatorState(
            connected=True,
            link=session.link.status(),
            telemetry=session.link.telemetry.snapshot(),
            reference=self.reference(),
            stream=session.streamer.stats(),
            streaming=session.streamer.streaming,
            trajectory=player.name if player else None,
            paused=bool(player and player.paused),
            flight_time=now - self._armed_at if self._armed_at is not None else 0.0,
            clock=now,
            mission=self._mission.name if self._mission and self._runner else None,
            mission_phase=self._mission_phase,
            mission_result=self._mission_result,
            track=self.track.since(track_since),
            track_count=self.track.count,
            messages=lines,
            message_count=message_count,
            lockstep=session.clock.lockstep,
            home=self.home(),
            progress=player.progress(now) if player else None,
            planned=self._planned,
        )

    # -- actions ------------------------------------------------------------------------

    def _need(self) -> tuple[Session, VehicleTelemetry]:
        if self.session is None:
            raise Refused("not connected (press c)")
        if self._runner is not None:
            raise Refused(f"mission {self._runner.mission.name} is flying: abort it first (x)")
        return self.session, self.session.link.telemetry

    def _command(self, what: str, fn: Callable[..., None], *args: object) -> str:
        try:
            fn(*args)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"{what}: {exc}") from None
        self.note(LogKind.ACK, f"{what}: accepted")
        return f"{what}: accepted"

    @records_refusal("arm")
    def arm(self) -> str:
        """Arm (the vehicle's pre-arm checks apply)."""
        session, tel = self._need()
        if tel.armed:
            raise Refused("already armed")
        kills = session.link.kills
        self._mode_to_arm(session.link)
        return self._command("arm", session.link.arm, False, kills)

    @records_refusal("disarm")
    def disarm(self) -> str:
        """Disarm on the ground."""
        session, tel = self._need()
        if not tel.armed:
            raise Refused("not armed")
        if tel.landed != LandedState.ON_GROUND:
            raise Refused("in the air: land first (l), or kill (k)")
        return self._command("disarm", session.link.disarm)

    @records_refusal("take-off")
    def takeoff(self, height: float | None = None) -> str:
        """Take off to `height` (default `takeoff_height`) above home; arms first."""
        session, tel = self._need()
        height = self.takeoff_height if height is None else height
        if tel.armed and tel.landed != LandedState.ON_GROUND:
            raise Refused("already flying")
        if not 0.5 <= height <= self.safety.geofence_height:
            raise Refused(
                f"take-off height {height:g} m is outside 0.5-{self.safety.geofence_height:g} m"
            )
        link = session.link
        kills, overrides = link.kills, self._overrides
        try:
            session.params.set("MIS_TAKEOFF_ALT", float(height))
        except CommandError as exc:
            raise Refused(str(exc)) from None
        with self._lock:
            self._going_down = None

        def overridden() -> str:  # the operator killed, held, landed or returned meanwhile
            if link.kills != kills:
                return "killed: take-off cancelled"
            return "take-off cancelled by a later action" if self._overrides != overrides else ""

        if not tel.armed:
            self._mode_to_arm(link)
            self._command("arm", link.arm, False, kills, overridden)
        if why := overridden():
            raise Refused(why)
        return self._command(f"take-off to {height:g} m", link.takeoff)

    def _mode_to_arm(self, link: VehicleLink) -> None:
        """`mode_to_arm`, said in the log only when it switched the mode."""
        try:
            switched = mode_to_arm(link)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"arm: {exc}") from None
        if switched:
            self.note(LogKind.ACK, "mode AUTO.LOITER, to arm: accepted")

    def plan(
        self, build: Callable[[tuple[float, float, float]], Trajectory]
    ) -> tuple[Trajectory, np.ndarray]:
        """The trajectory `build(start_point())` makes, with its path (n x 3, relative to
        home) checked against the geofence; TrajectoryError names what is wrong."""
        traj = build(self.start_point())
        path = sample_path(traj)
        check_path(path, self.fence)
        return traj, path

    def plan_choice(self, key: str, values: dict[str, str]) -> tuple[float, np.ndarray]:
        """`plan` for a trajectory of the console's menu (`catalog.CATALOG`) from its form's
        text values: its duration and path."""
        traj, path = self.plan(lambda start: choice_of(key).build(values, start))
        return traj.duration, path

    @records_refusal("start")
    def start_choice(self, key: str, values: dict[str, str]) -> str:
        """`start_trajectory` for a trajectory of the menu, from its form's values."""
        choice = choice_of(key)
        return self.start_trajectory(choice.title, lambda start: choice.build(values, start))

    @records_refusal("start")
    def start_trajectory(
        self, name: str, build: Callable[[tuple[float, float, float]], Trajectory]
    ) -> str:
        """Fly a trajectory that `build(start)` makes from where the vehicle is (relative
        to home); enters offboard after streaming its start (PX4's way)."""
        session, tel = self._need()
        if not tel.armed or tel.landed == LandedState.ON_GROUND:
            raise Refused("not flying: take off first (t)")
        self._not_going_down()
        if tel.mode not in FLYABLE:
            raise Refused(
                f"the vehicle is in {tel.mode.label if tel.mode else '?'}: hold first (h)"
            )
        try:
            traj, path = self.plan(build)
        except TrajectoryError as exc:
            raise Refused(str(exc)) from None
        home = self.home()
        player = TrajectoryPlayer(traj, home, session.clock.now() + SETTLE, name)
        with self._lock:
            self._planned = path + home
            self.player = player
            self._finished_noted = False
            self._in_offboard = False

        def settle() -> None:
            self._settle(session.clock, SETTLE)
            self._not_going_down()  # a land or a return asked for meanwhile wins

        try:
            switched = enter_offboard(session.link, session.streamer, player.reference, settle)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"offboard: {exc}") from None
        except Refused:
            self._clear_trajectory()
            raise
        if switched:
            self.note(LogKind.ACK, "offboard: accepted")
        self.note(LogKind.INFO, f"flying {name} ({traj.duration:.0f} s)")
        return f"flying {name}"

    def _settle(self, clock: Clock, seconds: float) -> None:
        """Let `seconds` of flight time pass (setpoints go out meanwhile; in lockstep the
        driver thread advances the time)."""
        end = clock.now() + seconds
        while clock.now() < end:
            time.sleep(0.005 if clock.lockstep else 0.02)

    @records_refusal("pause")
    def toggle_pause(self) -> str:
        """Pause the trajectory (hold its current point, still in offboard) or resume it."""
        session, _ = self._need()
        with self._lock:
            player = self.player
            if player is None or not session.streamer.streaming:
                raise Refused("no trajectory is flying")
            now = session.clock.now()
            if not player.paused:
                player.pause(now)
                self.note(LogKind.INFO, f"{player.name} paused")
                return "paused"
            player.resume(now)
            self.note(LogKind.INFO, f"{player.name} resumed")
            return "resumed"

    def _not_going_down(self) -> None:
        if self._going_down:
            raise Refused(f"{self._going_down}: hold first (h)")

    def _leave_offboard(
        self, what: str, fn: Callable[[], None], going_down: str | None = None
    ) -> str:
        """Leave offboard by `fn`; `going_down` ("landing", "returning"): until a hold or a
        take-off, no trajectory may start (its OFFBOARD would cancel the landing), from the
        moment it is asked for (the heartbeat shows the new mode up to a second later)."""
        _, tel = self._need()
        with self._lock:
            self._overrides += 1  # first: a take-off under way yields, armed yet or not
        if not tel.armed:
            raise Refused("not armed")
        with self._lock:
            self._leaving += 1
            before, self._going_down = self._going_down, going_down
        try:
            result = self._command(what, fn)
            self._clear_trajectory()  # only after the vehicle left offboard
        except BaseException:
            with self._lock:
                if self._going_down == going_down:  # not changed since by another action
                    self._going_down = before
            raise
        finally:
            with self._lock:
                self._leaving -= 1
        return result

    def _clear_trajectory(self) -> None:
        with self._lock:
            if self.session is not None:
                self.session.streamer.set_source(None)
            self.player = None
            self._planned = None
            self._in_offboard = False

    @records_refusal("hold")
    def hold(self) -> str:
        """Hold where the vehicle is (AUTO.LOITER), then stop streaming."""
        session, _ = self._need()
        return self._leave_offboard("hold", lambda: session.link.set_mode(Px4Mode.LOITER))

    @records_refusal("land")
    def land(self) -> str:
        """Land where the vehicle is."""
        session, tel = self._need()
        if tel.armed and tel.landed == LandedState.ON_GROUND:
            raise Refused("on the ground already")
        return self._leave_offboard("land", session.link.land, "landing")

    @records_refusal("return")
    def return_to_launch(self) -> str:
        """Return home and land."""
        session, _ = self._need()
        return self._leave_offboard("return", session.link.return_to_launch, "returning")

    @records_refusal("kill")
    def kill(self) -> str:
        """Motors off now, wherever the vehicle is (the UI asks first). Always sent."""
        if self.session is None:
            raise Refused("not connected")
        link = self.session.link
        with self._lock:  # counted as the console's other actions count it
            self._overrides += 1
        link.kill()
        if self._runner is not None:
            self._runner.abort("killed by the operator")
        self._clear_trajectory()
        self.note(LogKind.INFO, "KILL sent: motors off", Severity.ALERT)
        threading.Thread(target=self._confirm_kill, args=(link,), daemon=True).start()
        return "kill sent"

    def _confirm_kill(self, link: VehicleLink) -> None:
        """Repeat the kill until the heartbeat says disarmed, and tell the operator which."""
        if link.confirm_kill():
            self.note(LogKind.INFO, "KILL confirmed: the vehicle reports disarmed")
        else:
            self.note(
                LogKind.INFO,
                f"KILL NOT confirmed: the vehicle still reports armed after {KILL_CONFIRM:g} s"
                " (kill again, or cut its power)",
                Severity.EMERGENCY,
            )

    @records_refusal("set")
    def set_param(self, name: str, value: float) -> str:
        """Set a vehicle parameter (its range is checked by the vehicle)."""
        session, _ = self._need()
        name = name.strip().upper()
        if not name:
            raise Refused("which parameter?")
        try:
            _, typed = session.params.read_for_set(name, value)
            got = session.params.set(name, typed, integer=isinstance(typed, int))
        except CommandError as exc:
            raise Refused(str(exc)) from None
        self.parameters[name] = got
        self.note(LogKind.ACK, f"{name} = {got:g}")
        return f"{name} = {got:g}"

    def _reread(self, session: Session, names: list[str]) -> None:
        """Read `names` again into the parameter list (those in it); one that does not
        answer leaves the list: its value is not known."""
        for name in names:
            if name in self.parameters:
                try:
                    self.parameters[name] = session.params.get(name)
                except CommandError:
                    del self.parameters[name]

    def get_parameters(self) -> dict[str, float]:
        """The vehicle's parameters as last read or set."""
        return dict(self.parameters)

    # -- missions -----------------------------------------------------------------------

    @records_refusal("mission")
    def fly_mission_file(self, path: str) -> str:
        """`fly_mission` of a mission file."""
        try:
            mission = load_mission(path)
        except MissionError as exc:
            raise Refused(str(exc)) from None
        return self.fly_mission(mission)

    @records_refusal("mission")
    def fly_mission(
        self, mission: Mission, done: Callable[[FlightResult], None] | None = None
    ) -> str:
        """Fly a mission in a thread of its own (from the ground: it arms and takes off);
        `done(result)` is called when it ends."""
        session, tel = self._need()
        if tel.armed:
            raise Refused("a mission starts on the ground, disarmed: land first")
        self._mission = mission
        self._mission_result = None
        self._clear_trajectory()

        def progress(phase: Phase, segment: str, t: float, total: float, err: float) -> None:
            if phase != self._mission_phase:
                self.note(LogKind.INFO, f"mission {mission.name}: {phase.value}")
            self._mission_phase = phase

        runner = MissionRunner(mission, session, progress)

        def run() -> None:
            result = runner.run()
            session.streamer.set_rate(SETPOINT_RATE)
            self._mission_result = result
            self._runner = None
            self._pending_result = result
            if not session.link.telemetry.armed:
                self._finish_flight_log(result)
            self._mission = None
            passed = sum(c.passed for c in result.checks)
            self.note(
                LogKind.INFO,
                f"mission {mission.name}: {result.outcome.value}, {passed} of "
                f"{len(result.checks)} checks passed"
                + (f" ({result.reason})" if result.reason else ""),
            )
            self._reread(session, [*result.params_set, "MIS_TAKEOFF_ALT"])  # what it touched
            if result.params_kept:
                self.note(
                    LogKind.REFUSED,
                    "not put back, the vehicle keeps the mission's value: "
                    + ", ".join(result.params_kept),
                    Severity.ALERT,
                )
            if done is not None:
                done(result)

        with self._advance_lock:  # the driver's advance in flight ends first
            self._runner = runner
        threading.Thread(target=run, name=f"mission {mission.name}", daemon=True).start()
        return f"flying mission {mission.name}"

    @records_refusal("abort")
    def abort_mission(self) -> str:
        """Abort the mission being flown (it holds, then lands)."""
        if self._runner is None:
            raise Refused("no mission is flying")
        self._runner.abort()
        self.note(LogKind.INFO, "mission abort asked: holding, then landing")
        return "aborting"

    @property
    def mission_running(self) -> bool:
        """A mission is being flown."""
        return self._runner is not None
