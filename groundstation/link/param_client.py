"""The MAVLink parameter protocol on the ground station's side: read one, read them all
(re-asking by index for any that went missing), set one and check what the vehicle took.

A `ParameterClient` works over a `VehicleLink` (a session has one: `session.params`); its
calls block, are safe from any thread, and raise `CommandError` with the vehicle's reason
when a value is refused.
Values travel as `common.mavlink.param_codec` encodes them (integers bytewise, as on PX4).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

from common.mavlink.dialect import Message, mavlink
from common.mavlink.param_codec import INT_TYPES, decode_value, encode_value
from groundstation.link.vehicle_link import (
    COMMAND_RETRIES,
    COMMAND_TIMEOUT,
    REQUEST_RETRIES,
    CommandError,
    VehicleLink,
)

__all__ = ["ParameterClient"]

M = mavlink
LIST_QUIET = 0.5
"""[s of wall time] A parameter list with no new value for this long has ended."""
ROUND_QUIET = 0.25
"""[s of wall time] A round of parameters asked for again by index has ended once none more
came for this long (its answers come in a burst: 32 values take 0.2 s at 57,600 baud)."""


def _value_of(name: str) -> Callable[[Message], bool]:
    """Matches the PARAM_VALUE of parameter `name`."""
    return lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name


class ParameterClient:
    """The parameters of the vehicle at the other end of `link`."""

    def __init__(self, link: VehicleLink) -> None:
        self.link = link
        self.retries = 0
        """Parameters asked for again by index, because their answer was lost."""

    def get(self, name: str, timeout: float = COMMAND_TIMEOUT) -> float | int:
        """A parameter's value (PARAM_REQUEST_READ), retried."""
        sysid, compid = self.link.vehicle_id()
        ask = M.MAVLink_param_request_read_message(sysid, compid, name.encode(), -1)
        msg, _ = self.link.exchange(ask, _value_of(name), timeout, COMMAND_RETRIES + 1)
        if msg is None:
            raise CommandError(f"read {name}", None)
        return decode_value(msg.param_value, msg.param_type)

    def read_for_set(self, name: str, value: float) -> tuple[float | int, float | int]:
        """A parameter's current value, and `value` as its type takes it (an int for an
        integer parameter): what to put back, and what to send to `set`. Raises
        `CommandError` if the vehicle has no such parameter (it does not answer then) or an
        integer one is given a fraction."""
        try:
            current = self.get(name)
        except CommandError:
            raise CommandError(
                f"parameter {name}", None, "the vehicle has no such parameter, or did not answer"
            ) from None
        if not isinstance(current, int):
            return current, float(value)
        if not float(value).is_integer():
            raise CommandError(
                f"set {name} = {value:g}", M.MAV_RESULT_DENIED, "a whole number is needed"
            )
        return current, int(value)

    def get_all(self, timeout: float = 10.0) -> dict[str, float | int]:
        """Every parameter (PARAM_REQUEST_LIST), then asking by index for those that went
        missing, all at once, in up to `REQUEST_RETRIES` + 1 rounds; at most `timeout` s of
        wall time in all. `retries` counts the re-asks."""
        sysid, compid = self.link.vehicle_id()
        got: dict[int, Message] = {}
        count: list[int | None] = [None]
        news = threading.Event()  # set by the reader at each value

        def collect(msg: Message) -> bool:
            if msg.get_type() == "PARAM_VALUE" and 0 <= msg.param_index < msg.param_count:
                got[msg.param_index] = msg
                count[0] = msg.param_count
                news.set()
            return count[0] is not None and len(got) >= count[0]

        deadline = self.link.wall() + timeout
        heard = -1
        while self.link.wall() < deadline:
            if count[0] is not None and len(got) == heard:
                break  # the list has ended
            # listening before asking: the answers can all be in before `send` returns
            waiter = self.link.expect(collect)
            if count[0] is None:  # nothing yet
                self.link.send(M.MAVLink_param_request_list_message(sysid, compid))
            heard = len(got)
            if self.link.wait(waiter, LIST_QUIET) is not None:
                break  # all of them
        total = count[0] or 0
        for _ in range(REQUEST_RETRIES + 1):  # rounds: every missing one asked for at once
            missing = [i for i in range(total) if i not in got]
            if not missing or self.link.wall() >= deadline:
                break
            news.clear()
            waiter = self.link.expect(lambda m: collect(m) or len(got) >= total)
            for index in missing:
                self.retries += 1
                self.link.send(M.MAVLink_param_request_read_message(sysid, compid, b"", index))
            self._round(news, got, total, deadline)
            self.link.wait(waiter, 0.0)  # no longer collecting (if not all came)
        return {
            m.param_id: decode_value(m.param_value, m.param_type) for _, m in sorted(got.items())
        }

    def _round(
        self, news: threading.Event, got: dict[int, Message], total: int, deadline: float
    ) -> None:
        """Wait out one round of re-asks (`news` set at each value that comes): until every
        value is in, none came within `COMMAND_TIMEOUT`, or none more within `ROUND_QUIET` of
        the last (the rest was lost: the next round asks again, not a whole timeout later)."""
        patience = COMMAND_TIMEOUT
        while len(got) < total and (left := deadline - self.link.wall()) > 0:
            if not news.wait(min(patience, left)):
                return
            news.clear()  # before looking again: a value from now on sets it anew
            patience = ROUND_QUIET

    def set(self, name: str, value: float | int, integer: bool = False) -> float | int:
        """Set a parameter; returns the value the vehicle took, raises CommandError if it
        kept another (out of range, read-only), with its reason."""
        sysid, compid = self.link.vehicle_id()
        ptype = M.MAV_PARAM_TYPE_INT32 if integer else M.MAV_PARAM_TYPE_REAL32
        since = self.link.now()
        ask = M.MAVLink_param_set_message(
            sysid, compid, name.encode(), encode_value(value, ptype), ptype
        )
        msg, _ = self.link.exchange(ask, _value_of(name), COMMAND_TIMEOUT, COMMAND_RETRIES + 1)
        if msg is None:
            raise CommandError(f"set {name}", None)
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
