"""What the terminal UI may ask of the operator: the `OperatorApi` protocol, the state snapshot
it draws (`OperatorState`), and `Refused`.

Two objects satisfy the protocol: the `Operator` itself (`groundstation.console.operator`, in the
same process, as the tests use it) and `RemoteOperator` (`groundstation.console.host`, the
operator in a process of its own, as `groundstation` runs it); `tests/groundstation/
test_operator.py` checks that the remote side exposes every member. The screen fetches one
snapshot per frame, with only the track rows and message lines it has not seen yet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from groundstation.console.message_log import LogKind, LogLine
from groundstation.flight.fence import Geofence
from groundstation.flight.result import FlightResult
from groundstation.flight.streamer import StreamStats
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.link.vehicle_link import LinkStatus
from groundstation.mission.runner import Phase
from groundstation.mission.settings import Safety
from groundstation.trajectories import Setpoint
from groundstation.trajectories.catalog import Plan

__all__ = ["OperatorApi", "OperatorState", "Refused"]

_SAFETY = Safety()


class Refused(Exception):
    """An action the vehicle's or the console's state does not allow; says why (the operator
    writes it to the message log, the UI shows it)."""

    noted = False
    """Written to the message log already."""


@dataclass
class OperatorState:
    """Everything the screen shows, as one consistent snapshot."""

    connected: bool
    link: LinkStatus | None = None
    telemetry: VehicleTelemetry = field(default_factory=VehicleTelemetry)
    reference: Setpoint | None = None
    stream: StreamStats | None = None
    streaming: bool = False
    trajectory: str | None = None  # name of the trajectory being flown
    paused: bool = False
    flight_time: float = 0.0  # [s] since arming (0 when disarmed)
    clock: float = 0.0  # the flight clock [s]
    mission: str | None = None  # mission running, if any
    mission_phase: Phase | None = None
    mission_result: FlightResult | None = None
    track: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    """The track rows recorded since the count asked for (`groundstation.console.track`)."""
    track_count: int = 0
    """Track rows recorded in all."""
    messages: list[LogLine] = field(default_factory=list)
    """The message-log lines added since the count asked for."""
    message_count: int = 0
    lockstep: bool = False
    home: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world ENU
    progress: tuple[float, float] | None = None  # trajectory (elapsed, duration) [s]
    planned: np.ndarray | None = None  # the trajectory's whole path, world ENU
    start_point: tuple[float, float, float] = (0.0, 0.0, 3.0)
    """Where a trajectory started now would begin, relative to home (the form plans from it)."""
    fence: Geofence = field(default_factory=lambda: _SAFETY.fence)
    max_speed: float = field(default_factory=lambda: _SAFETY.max_speed)
    """The console's limits a plan is checked against (the geofence, [m/s])."""


class OperatorApi(Protocol):
    """The operator's console without its screen: every action returns what it did or
    raises `Refused` with the reason (already in the message log)."""

    def state(self, track_since: int = 0, messages_since: int = 0) -> OperatorState:
        """A snapshot, with the track rows and message lines after the counts given."""

    def note(self, kind: LogKind, text: str, severity: int = ...) -> None:
        """Add a line to the message log (the screen's own refusals)."""

    def start_plan(self, plan: Plan) -> str:
        """Fly a trajectory the form planned, from where it begins."""

    def connect(self) -> str:
        """Open the session (blocking)."""

    def arm(self) -> str:
        """Arm."""

    def disarm(self) -> str:
        """Disarm on the ground."""

    def takeoff(self, height: float | None = None) -> str:
        """Arm if needed, and take off."""

    def toggle_pause(self) -> str:
        """Pause or resume the trajectory."""

    def hold(self) -> str:
        """Hold where the vehicle is."""

    def land(self) -> str:
        """Land where the vehicle is."""

    def return_to_launch(self) -> str:
        """Return home and land."""

    def kill(self) -> str:
        """Motors off now."""

    def set_param(self, name: str, value: float) -> str:
        """Set a vehicle parameter."""

    def get_parameters(self) -> dict[str, float]:
        """The vehicle's parameters as last read or set."""

    def fly_mission_file(self, path: str) -> str:
        """Fly a mission file (from the ground)."""

    def abort_mission(self) -> str:
        """Abort the mission being flown: hold, then land."""

    def stream_lateness(self, last: int) -> np.ndarray:
        """The setpoint stream's last `last` lateness figures [s] (for its benchmark)."""

    def close(self) -> None:
        """Stop everything and close the session."""


API = tuple(name for name in OperatorApi.__dict__ if not name.startswith("_"))
"""The names of the protocol's members."""
