"""A minimal pymavlink ground station for testing the vehicle endpoint in lockstep.

It is deliberately not the project's ground station (groundstation.link.vehicle_link): the
endpoint's tests talk raw MAVLink, so that a bug in one side cannot hide one in the other.
"""

from __future__ import annotations

import math
import time

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.px4 import LOCKSTEP_COMMAND
from common.mavlink.signing import sign

WAIT = 5.0  # wall seconds for any single answer (the vehicle answers in microseconds)


class Client:
    """Talks to one vehicle; in lockstep, `run(seconds)` advances the vehicle's time."""

    def __init__(
        self,
        url: str,
        target: int = 1,
        sysid: int = 255,
        compid: int = 190,
        signing_key: bytes | None = None,
        link_id: int = 0,
    ) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid)
        if signing_key is not None:
            sign(self.conn.mav, signing_key, link_id=link_id)
        self.target = target
        self.received: list = []
        self.t_ms = 0
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.heartbeat = self.wait("HEARTBEAT")

    def close(self) -> None:
        self.conn.close()

    def _recv(self, timeout: float):
        m = self.conn.recv_match(blocking=True, timeout=timeout)
        if m is not None and m.get_type() != "BAD_DATA":
            if m.get_srcSystem() == self.target:
                self.received.append(m)
            return m
        return None

    def wait(self, kind: str, cond=None, timeout: float = WAIT):
        """The next message of `kind` from the target (matching `cond`), or AssertionError."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self._recv(end - time.monotonic())
            if (
                m is not None
                and m.get_type() == kind
                and m.get_srcSystem() == self.target
                and (cond is None or cond(m))
            ):
                return m
        raise AssertionError(f"no {kind} within {timeout} s")

    def drain(self) -> list:
        """Everything that has arrived so far."""
        out = []
        while (m := self._recv(0.05)) is not None:
            out.append(m)
        return out

    def run(self, seconds: float) -> list:
        """Grant the vehicle `seconds` of time; returns the messages it sent meanwhile."""
        start = len(self.received)
        self.t_ms += round(seconds * 1000)
        self.conn.mav.command_int_send(
            self.target, 1, 0, LOCKSTEP_COMMAND, 0, 0, 0, 0, 0, 0, self.t_ms, 0, 0
        )
        self.wait(
            "COMMAND_ACK",
            lambda m: m.command == LOCKSTEP_COMMAND and m.result_param2 >= self.t_ms,
            timeout=60.0,
        )
        return self.received[start:]

    def command(
        self,
        command: int,
        *params: float,
        use_int: bool = False,
        x: int = 0,
        y: int = 0,
        z: float = 0.0,
        frame: int = 0,
    ):
        """COMMAND_LONG (or COMMAND_INT); returns its COMMAND_ACK."""
        p = list(params) + [math.nan] * (7 - len(params))
        if use_int:
            self.conn.mav.command_int_send(self.target, 1, frame, command, 0, 0, *p[:4], x, y, z)
        else:
            self.conn.mav.command_long_send(self.target, 1, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command)

    def set_mode(self, main: int, sub: int = 0):
        """DO_SET_MODE the way MAVSDK sends it for PX4."""
        return self.command(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub
        )

    def position_target(
        self,
        x: float,
        y: float,
        z: float,
        yaw: float = 0.0,
        vel=(0.0, 0.0, 0.0),
        mask: int = 0b0000_1001_1100_0000,
        frame: int = mavlink.MAV_FRAME_LOCAL_NED,
    ) -> None:
        """SET_POSITION_TARGET_LOCAL_NED (default mask: position + velocity + yaw)."""
        self.conn.mav.set_position_target_local_ned_send(
            0, self.target, 1, frame, mask, x, y, z, *vel, 0, 0, 0, yaw, 0
        )

    def last(self, kind: str):
        """The latest message of `kind` received from the target."""
        for m in reversed(self.received):
            if m.get_type() == kind:
                return m
        raise AssertionError(f"no {kind} received")
