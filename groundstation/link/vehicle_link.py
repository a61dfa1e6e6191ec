"""The ground station's MAVLink link to one vehicle, as the rest of the ground station uses
it: `VehicleLink` and its commands (`arm`, `takeoff`, `set_mode`, `set_rate`, `kill`, ...),
blocking calls that are safe from any thread, retried when an ACK is lost, and raising
`CommandError` with the vehicle's own reason (its STATUSTEXT) when refused.

The connection under them, its reader thread, the waiting for answers and the housekeeping
on the wall clock are `groundstation.link.reader`'s; whether the link is up and how much it
loses, `groundstation.link.health`'s (its names are importable from here too). The
parameter protocol is `groundstation.link.param_client`, the mission protocol
`groundstation.link.mission_transfer`.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable

from common.mavlink.dialect import Message, mavlink
from common.mavlink.links import LinkError
from common.mavlink.px4 import FORCE_MAGIC, Px4Mode
from groundstation.link.health import SILENCE_TIMEOUT, LinkLost, LinkState, LinkStatus
from groundstation.link.reader import LinkReader

__all__ = [
    "COMMAND_RETRIES",
    "COMMAND_TIMEOUT",
    "KILL_CONFIRM",
    "REQUEST_RETRIES",
    "SILENCE_TIMEOUT",
    "CommandError",
    "LinkError",
    "LinkLost",
    "LinkState",
    "LinkStatus",
    "VehicleLink",
]

log = logging.getLogger("hummingbird.link")
M = mavlink

COMMAND_TIMEOUT = 1.0
"""[s of wall time] How long a command waits for its ACK before it is sent again (three
times as long after each IN_PROGRESS)."""
COMMAND_RETRIES = 5
"""6 tries: on a radio losing a tenth each way, a chance of 5e-5 that none is answered (4,
as MAVSDK and QGroundControl try: 1e-3); the confirmation field tells the vehicle a try is
a repeat, and this vehicle's commands do nothing more when repeated."""
REQUEST_RETRIES = 8
"""Asking for a rate or a message changes nothing if done twice: 9 tries leave a chance of
3e-7 that none is answered."""
KILL_REPEAT = 0.5
"""[s of wall time] A kill not yet seen in the heartbeat is sent again this often: a radio
dropout can swallow the three copies sent at once."""
KILL_CONFIRM = 3.0
"""[s of wall time] How long `confirm_kill` waits for a heartbeat saying disarmed (the
vehicle beats at 1 Hz)."""
RESULT_NAMES = {
    M.MAV_RESULT_ACCEPTED: "accepted",
    M.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
    M.MAV_RESULT_DENIED: "denied",
    M.MAV_RESULT_UNSUPPORTED: "unsupported",
    M.MAV_RESULT_FAILED: "failed",
    M.MAV_RESULT_IN_PROGRESS: "in progress",
}


class CommandError(Exception):
    """A command was refused (with the vehicle's reason) or never acknowledged."""

    def __init__(self, what: str, result: int | None, reason: str = "") -> None:
        verdict = "no answer" if result is None else RESULT_NAMES.get(result, str(result))
        super().__init__(f"{what}: {verdict}" + (f" ({reason})" if reason else ""))
        self.what = what
        self.result = result
        self.reason = reason


class VehicleLink(LinkReader):
    """A MAVLink connection to one vehicle, with its reader thread and its commands."""

    kills: int = 0
    """Kills sent: an arm whose ACK came after one may have been answered by the kill's
    (both are MAV_CMD_COMPONENT_ARM_DISARM)."""

    def command(
        self,
        command: int,
        *params: float,
        what: str | None = None,
        use_int: bool = False,
        x: int = 0,
        y: int = 0,
        z: float = math.nan,
        frame: int = M.MAV_FRAME_GLOBAL,
        timeout: float = COMMAND_TIMEOUT,
        retries: int = COMMAND_RETRIES,
        stop: Callable[[], str] | None = None,
    ) -> Message:
        """Send a command until acknowledged; returns the ACK, raises CommandError. `stop`
        says why not to send it (again), or "" to go on."""
        sysid, compid = self.vehicle_id()
        what = what or f"command {command}"
        p = [float(v) for v in params] + [math.nan] * (7 - len(params))
        since = self.now()
        working = threading.Event()

        def final(m: Message) -> bool:
            """The command's final ACK; an IN_PROGRESS one only says the vehicle is at it
            (one waiter for both: the final ACK may be right behind it)."""
            if m.get_type() != "COMMAND_ACK" or m.command != command:
                return False
            if m.result == M.MAV_RESULT_IN_PROGRESS:
                working.set()
                return False
            return True

        for attempt in range(retries + 1):
            if stop is not None and (why := stop()):
                raise CommandError(what, None, why)
            working.clear()
            waiter = self.expect(final)
            if use_int:
                msg = M.MAVLink_command_int_message(
                    sysid, compid, frame, command, 0, 0, *p[:4], x, y, z
                )
            else:
                msg = M.MAVLink_command_long_message(sysid, compid, command, attempt, *p)
            self.send(msg)
            patience = timeout
            while not waiter.event.wait(patience) and working.is_set():
                working.clear()  # each IN_PROGRESS gives the vehicle longer
                patience = 3 * timeout
            ack = self.wait(waiter, 0.0)
            if ack is None:
                log.info("%s: no ACK (attempt %d)", what, attempt + 1)
                continue
            if ack.result != M.MAV_RESULT_ACCEPTED:
                raise CommandError(what, ack.result, self.reason_since(since))
            return ack
        raise CommandError(what, None)

    def arm(
        self, force: bool = False, kills: int | None = None, stop: Callable[[], str] | None = None
    ) -> None:
        """Arm (force: without the vehicle's checks); the position the vehicle reports as it
        accepts is this flight's home (`telemetry.armed_at_enu`). A kill sent since `kills`
        (the count when the caller's action began; default: now) makes it fail, before the
        ARM or after (its ACK may have been the kill's); so does `stop` saying why."""
        since = self.kills if kills is None else kills

        def refused() -> str:  # never arm after a kill, and never on the kill's ACK
            if self.kills != since:
                return "a kill was sent meanwhile"
            return stop() if stop is not None else ""

        force_p = FORCE_MAGIC if force else math.nan
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, force_p, what="arm", stop=refused)
        if why := refused():
            raise CommandError("arm", None, why)
        self.telemetry.mark_armed()

    def disarm(self) -> None:
        """Disarm (refused in the air)."""
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, what="disarm")

    def kill(self) -> None:
        """Stop the motors now, in the air too: sent three times without waiting (and
        `confirm_kill` sends it again until the vehicle says it is disarmed)."""
        self.kills += 1
        sysid, compid = self.target or (self._want_target or 1, 1)
        for _ in range(3):
            self.send(
                M.MAVLink_command_long_message(
                    sysid, compid, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, FORCE_MAGIC, 0, 0, 0, 0, 0
                )
            )

    def confirm_kill(self, timeout: float = KILL_CONFIRM) -> bool:
        """After `kill`: send it again every `KILL_REPEAT` s until the vehicle's heartbeat
        says disarmed; whether it did within `timeout` s of wall time."""
        end = self._wall() + timeout
        while self.telemetry.armed:
            if self._wall() >= end:
                return False
            if self._stop.wait(KILL_REPEAT):
                return not self.telemetry.armed
            if self.telemetry.armed:
                self.kill()
        return True

    def takeoff(self, altitude_amsl: float = math.nan) -> None:
        """AUTO.TAKEOFF to an altitude (NaN: the vehicle's MIS_TAKEOFF_ALT)."""
        self.command(M.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 6), altitude_amsl, what="take-off")

    def land(self) -> None:
        """AUTO.LAND where the vehicle is."""
        self.command(M.MAV_CMD_NAV_LAND, what="land")

    def return_to_launch(self) -> None:
        """AUTO.RTL."""
        self.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, what="return")

    def set_mode(self, mode: Px4Mode) -> None:
        """A PX4 flight mode (DO_SET_MODE, as MAVSDK sends it)."""
        main, sub = mode.value
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            M.MAV_MODE_FLAG_SAFETY_ARMED if self.telemetry.armed else 0
        )
        self.command(M.MAV_CMD_DO_SET_MODE, base, main, sub, what=f"mode {mode.label}")

    def set_rate(self, msg_id: int, hz: float) -> None:
        """Ask for a message at `hz` (0: its default rate, negative: off)."""
        interval = 0 if hz == 0 else -1 if hz < 0 else 1e6 / hz
        self.command(
            M.MAV_CMD_SET_MESSAGE_INTERVAL,
            msg_id,
            interval,
            what=f"rate of message {msg_id}",
            retries=REQUEST_RETRIES,
        )

    def request(self, msg_id: int) -> None:
        """Ask for one message now (REQUEST_MESSAGE)."""
        self.command(
            M.MAV_CMD_REQUEST_MESSAGE, msg_id, what=f"message {msg_id}", retries=REQUEST_RETRIES
        )
