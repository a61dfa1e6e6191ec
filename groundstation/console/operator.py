"""The operator's console without its screen: connect, arm, take off, fly a trajectory or a
mission, pause, hold, land, return, kill, set a parameter, with every refusal explained.

The terminal UI (`groundstation.tui`) is a thin view over an `Operator` (through
`groundstation.console.api.OperatorApi`): it calls the actions, each of which returns what
it did or raises `Refused` with a reason (written to the message log), and draws `state()`
ten times a second. The `Operator` is a facade over parts with one job each, sharing one
`ConsoleContext` (the session, the mode, the message log, the limits):
- `actions.Actions`: the vehicle actions and their refusals;
- `trajectory.TrajectoryControl`: the trajectory in flight, from the form's plan;
- `driver.ConsoleDriver`: the thread that keeps the flight going when nothing draws;
- `flight_record.FlightRecord`: the flight log, from arming to disarming;
- `modes.ModeMachine`: what the console is doing, its transitions in one place.
They are built from the flight core the mission runner uses (`groundstation.flight`: the
session's one streamer, the trajectory player, the offboard entry, the flight watch), so a
trajectory enters offboard the PX4 way (setpoints first), and nothing here stops streaming
while the vehicle is in offboard (hold and land switch mode first). A mission flies in a
thread of its own through the mission runner (`missions.MissionControl`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from common.mavlink.dialect import Severity
from common.mavlink.impair import Impairment
from groundstation.console.actions import Actions
from groundstation.console.api import OperatorState, Refused
from groundstation.console.context import ConsoleContext, records_refusal
from groundstation.console.driver import TRACK_EVERY, ConsoleDriver
from groundstation.console.flight_record import FlightRecord
from groundstation.console.message_log import LogKind, MessageLog
from groundstation.console.missions import SETPOINT_RATE, MissionControl
from groundstation.console.modes import Mode
from groundstation.console.track import Track
from groundstation.console.trajectory import TrajectoryControl
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.result import FlightResult
from groundstation.flight.session import Session, open_session
from groundstation.flight.streamer import SetpointStreamer
from groundstation.link.telemetry import StatusText
from groundstation.link.vehicle_link import CommandError, LinkLost, LinkState
from groundstation.mission.schema import Mission
from groundstation.mission.settings import Safety
from groundstation.trajectories import Setpoint
from groundstation.trajectories.catalog import Plan

if TYPE_CHECKING:
    from sim.server import ServerConfig

__all__ = ["Operator"]

TELEMETRY_RATES = ((32, 20.0), (30, 20.0), (245, 5.0), (1, 2.0), (242, 1.0))
"""(message id, Hz) asked for: LOCAL_POSITION_NED and ATTITUDE for the plots, then
EXTENDED_SYS_STATE, SYS_STATUS, HOME_POSITION."""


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
        self.ctx = ConsoleContext(safety or Safety())
        self.track = Track()
        self.trajectory = TrajectoryControl(self.ctx)
        self.actions = Actions(self.ctx, self.trajectory)
        self.trajectory.hold = self.actions.hold
        self.record = FlightRecord(self.ctx, log_dir, self._describe)
        self.missions = MissionControl(self.ctx, self.trajectory, self.record, self.actions)
        self.actions.abort_mission = self.missions.abort_for
        self.driver: ConsoleDriver | None = None
        self._last_track = -math.inf

    # -- what the parts hold, by name ----------------------------------------------------

    @property
    def session(self) -> Session | None:
        """The session, once connected."""
        return self.ctx.session

    @property
    def connected(self) -> bool:
        """A session is open."""
        return self.ctx.session is not None

    @property
    def messages(self) -> MessageLog:
        """The message log."""
        return self.ctx.messages

    @property
    def parameters(self) -> dict[str, float]:
        """The vehicle's parameters as last read or set."""
        return self.ctx.parameters

    @property
    def safety(self) -> Safety:
        """The console's limits."""
        return self.ctx.safety

    @property
    def mode(self) -> Mode:
        """What the console is doing."""
        return self.ctx.modes.mode

    def note(self, kind: LogKind, text: str, severity: int = Severity.INFO) -> None:
        """Add a line to the message log."""
        self.ctx.note(kind, text, severity)

    # -- connection ---------------------------------------------------------------------

    @records_refusal("connect")
    def connect(self) -> str:
        """Open the session (blocking: the UI runs it in a worker); starts the driver.
        `connected` turns true only when the console is ready (rates set, parameters
        read)."""
        modes = self.ctx.modes
        if modes.transition(Mode.CONNECTING, "connect", when=(Mode.DISCONNECTED,)) is None:
            raise Refused("already connected" if self.session else "connecting already")
        try:
            session = self._open()
        except BaseException:
            modes.transition(Mode.DISCONNECTED, "not connected", when=(Mode.CONNECTING,))
            raise
        self.ctx.session = session
        self.driver = ConsoleDriver(self.ctx, session, self._tick, self.trajectory.flying)
        self.driver.start()
        modes.transition(Mode.READY, "connected", when=(Mode.CONNECTING,))
        link = session.link
        sysid = link.wait_connected(0.0)[0]
        self.note(LogKind.LINK, f"connected to system {sysid} on {link.spec.url}")
        return f"connected to system {sysid}"

    def _open(self) -> Session:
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
        for msg_id, hz in TELEMETRY_RATES:
            try:
                link.set_rate(msg_id, hz)
            except CommandError as exc:
                self.note(LogKind.REFUSED, str(exc))
        try:
            self.ctx.parameters.update(session.params.get_all())
        except (CommandError, LinkLost) as exc:
            self.note(LogKind.INFO, f"parameters not read: {exc}", Severity.WARNING)
        return session

    def _on_link_item(self, item: object) -> None:
        if isinstance(item, StatusText):
            self.note(LogKind.VEHICLE, item.text, item.severity)
        elif isinstance(item, LinkState):
            lost = item == LinkState.LOST
            self.note(LogKind.LINK, f"link {item.value}", Severity.ERROR if lost else Severity.INFO)

    def close(self) -> None:
        """Stop everything and close the session (the vehicle's failsafes take over)."""
        self.ctx.modes.transition(Mode.CLOSED, "the console is closing")
        self.missions.abort_for("the console is closing")
        if self.driver is not None:
            self.driver.stop()
        session = self.ctx.session
        if session is not None:
            session.streamer.stop()
        self.record.finish(session, closing=True)
        if session is not None:
            session.close()
            self.ctx.session = None

    # -- what the driver thread does each turn -------------------------------------------

    def _tick(self, session: Session) -> None:
        tel = session.link.telemetry
        now = session.clock.now()
        self.record.watch(session, now)
        if now - self._last_track >= TRACK_EVERY and np.all(np.isfinite(tel.pos_enu)):
            self._last_track = now
            ref = self.reference()
            ref_pos = ref.pos if ref is not None else np.full(3, np.nan)
            self.track.append(np.concatenate(([now], tel.pos_enu, ref_pos)))
        self.trajectory.tick(session, now)

    def racing(self) -> bool:
        """Fast mode runs as fast as it can now (`ConsoleDriver.racing`)."""
        return self.driver is not None and self.driver.racing()

    # -- the actions (`actions`, `trajectory`) -------------------------------------------

    def arm(self) -> str:
        """Arm (the vehicle's pre-arm checks apply)."""
        return self.actions.arm()

    def disarm(self) -> str:
        """Disarm on the ground."""
        return self.actions.disarm()

    def takeoff(self, height: float | None = None) -> str:
        """Take off to `height` (default 3 m) above home; arms first."""
        return self.actions.takeoff(height)

    def hold(self) -> str:
        """Hold where the vehicle is (AUTO.LOITER), then stop streaming."""
        return self.actions.hold()

    def land(self) -> str:
        """Land where the vehicle is."""
        return self.actions.land()

    def return_to_launch(self) -> str:
        """Return home and land."""
        return self.actions.return_to_launch()

    def kill(self) -> str:
        """Motors off now, wherever the vehicle is (the UI asks first). Always sent."""
        return self.actions.kill()

    def set_param(self, name: str, value: float) -> str:
        """Set a vehicle parameter (its range is checked by the vehicle)."""
        return self.actions.set_param(name, value)

    def get_parameters(self) -> dict[str, float]:
        """The vehicle's parameters as last read or set."""
        return dict(self.ctx.parameters)

    def start_plan(self, plan: Plan) -> str:
        """Fly a trajectory the form planned (`catalog.plan`) from where it begins."""
        return self.trajectory.start(plan)

    def toggle_pause(self) -> str:
        """Pause the trajectory (hold its current point, still in offboard) or resume it."""
        return self.trajectory.toggle_pause()

    @property
    def player(self) -> TrajectoryPlayer | None:
        """The trajectory being flown, if any."""
        return self.trajectory.player

    # -- missions (`missions`) ----------------------------------------------------------

    def fly_mission_file(self, path: str) -> str:
        """Fly a mission file (from the ground: it arms and takes off)."""
        return self.missions.fly_file(path)

    def fly_mission(
        self, mission: Mission, done: Callable[[FlightResult], None] | None = None
    ) -> str:
        """Fly a mission in a thread of its own; `done(result)` is called when it ends."""
        return self.missions.fly(mission, done)

    def abort_mission(self) -> str:
        """Abort the mission being flown (it holds, then lands)."""
        return self.missions.abort()

    @property
    def mission_running(self) -> bool:
        """A mission is being flown."""
        return self.missions.runner is not None

    # -- state --------------------------------------------------------------------------

    def _describe(self) -> dict[str, Any]:
        runner = self.missions.runner
        mission = runner.mission if runner else None
        return {
            "vehicle": self.connect_url or "in-process simulated vehicle",
            "source": "terminal UI",
            "speed": None if math.isinf(self.speed) else self.speed,
            "parameters": self.ctx.parameters,
            "mission": mission.name if mission else None,
            "mission_file": mission.source if mission else None,
        }

    def home(self) -> np.ndarray:
        """Where this flight's coordinates start (world ENU)."""
        return self.ctx.home()

    def start_point(self) -> tuple[float, float, float]:
        """Where a trajectory started now would begin (relative to home)."""
        return self.ctx.start_point()

    def stream_lateness(self, last: int) -> np.ndarray:
        """The setpoint stream's last `last` lateness figures [s] (for its benchmark)."""
        return self.session.streamer.lateness(last) if self.session else np.zeros(0)

    def reference(self) -> Setpoint | None:
        """The setpoint being streamed now (world ENU), if any."""
        streamer: SetpointStreamer | None = self.session.streamer if self.session else None
        if streamer is None or not streamer.streaming:
            return None
        return streamer.last_setpoint

    def state(self, track_since: int = 0, messages_since: int = 0) -> OperatorState:
        """A snapshot for the screen, with the track rows and message lines after the
        counts given."""
        message_count, lines = self.ctx.messages.since(messages_since)
        session = self.session
        common: dict[str, Any] = {
            "mission_result": self.missions.result,
            "messages": lines,
            "message_count": message_count,
            "home": self.home(),
            "start_point": self.start_point(),
            "fence": self.ctx.fence,
            "max_speed": self.ctx.safety.max_speed,
        }
        if session is None:
            return OperatorState(False, **common)
        now = session.clock.now()
        player = self.trajectory.player
        armed_at = self.record.armed_at
        return OperatorState(
            connected=True,
            link=session.link.status(),
            telemetry=session.link.telemetry.snapshot(),
            reference=self.reference(),
            stream=session.streamer.stats(),
            streaming=session.streamer.streaming,
            trajectory=player.name if player else None,
            paused=bool(player and player.paused),
            flight_time=now - armed_at if armed_at is not None else 0.0,
            clock=now,
            mission=self.ctx.mission_name,
            mission_phase=self.missions.phase,
            track=self.track.since(track_since),
            track_count=self.track.count,
            lockstep=session.clock.lockstep,
            progress=player.progress(now) if player else None,
            planned=self.trajectory.planned,
            **common,
        )
