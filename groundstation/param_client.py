"""The MAVLink parameter protocol on the ground station's side: read one, read them all
(re-asking by index for any that went missing), set one and check what the vehicle took.

A `ParameterClient` works over a `VehicleLink` (a session has one: `session.params`); its
calls block, are safe from any thread, and raise `CommandError` with the vehicle's reason
when a value is refused.
Values travel as `common.mavlink.param_codec` encodes them (integers bytewise, as on PX4).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from common.mavlink.dialect import Message, mavlink
from common.mavlink.param_codec import INT_TYPES, decode_value, encode_value
from groundstation.link import COMMAND_RETRIES, COMMAND_TIMEOUT, CommandError, VehicleLink

__all__ = ["ParameterClient"]

M = mavlink


def _param_at(index: int) -> Callable[[Message], bool]:
    """Matches the PARAM_VALUE of parameter `index`."""
    return lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == index


class ParameterClient:
    """The parameters of the vehicle at the other end of `link`."""

    def __init__(self, link: VehicleLink) -> None:
        self.link = link

    def get(self, name: str, timeout: float = COMMAND_TIMEOUT) -> float | int:
        """A parameter's value (PARAM_REQUEST_READ), retried."""
        sysid, compid = self.link.vehicle_id()
        for _ in range(COMMAND_RETRIES + 1):
            waiter = self.link.expect(
                lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name
            )
            self.link.send(M.MAVLink_param_request_read_message(sysid, compid, name.encode(), -1))
            msg = self.link.wait(waiter, timeout)
            if msg is not None:
                return decode_value(msg.param_value, msg.param_type)
        raise CommandError(f"read {name}", None)

    def get_all(self, timeout: float = 5.0) -> dict[str, float | int]:
        """Every parameter (PARAM_REQUEST_LIST), re-asking by index for any that went
        missing; waits at most `timeout` s of wall time in all."""
        sysid, compid = self.link.vehicle_id()
        got: dict[int, Message] = {}
        count: list[int | None] = [None]

        def collect(msg: Message) -> bool:
            if msg.get_type() == "PARAM_VALUE":
                got[msg.param_index] = msg
                count[0] = msg.param_count
            return count[0] is not None and len(got) >= count[0]

        waiter = self.link.expect(collect)
        self.link.send(M.MAVLink_param_request_list_message(sysid, compid))
        deadline = self.link.wall() + timeout
        if self.link.wait(waiter, timeout) is None and count[0]:
            for index in range(count[0]):
                if index not in got and self.link.wall() < deadline:
                    w = self.link.expect(_param_at(index))
                    self.link.send(M.MAVLink_param_request_read_message(sysid, compid, b"", index))
                    msg = self.link.wait(w, COMMAND_TIMEOUT)
                    if msg is not None:
                        got[index] = msg
        return {
            m.param_id: decode_value(m.param_value, m.param_type) for _, m in sorted(got.items())
        }

    def set(self, name: str, value: float | int, integer: bool = False) -> float | int:
        """Set a parameter; returns the value the vehicle took, raises CommandError if it
        kept another (out of range, read-only), with its reason."""
        sysid, compid = self.link.vehicle_id()
        ptype = M.MAV_PARAM_TYPE_INT32 if integer else M.MAV_PARAM_TYPE_REAL32
        since = self.link.now()
        for _ in range(COMMAND_RETRIES + 1):
            waiter = self.link.expect(
                lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name
            )
            self.link.send(
                M.MAVLink_param_set_message(
                    sysid, compid, name.encode(), encode_value(value, ptype), ptype
                )
            )
            msg = self.link.wait(waiter, COMMAND_TIMEOUT)
            if msg is None:
                continue
            got = decode_value(msg.param_value, msg.param_type)
            same = (
                got == value
                if msg.param_type in INT_TYPES
                else math.isclose(got, value, rel_tol=1e-6, abs_tol=1e-7)
            )
            if not same:
                raise CommandError(
                    f"set {name} = {value:g}",
                    M.MAV_RESULT_DENIED,
                    self.link.reason_since(since) or f"it kept {got:g}",
                )
            return got
        raise CommandError(f"set {name}", None)
