"""The MAVLink parameter protocol over the vehicle's parameter set (PX4 style).

Every parameter declared with a `px4_name` in `sim.gains` (the paper's gains, the altitude
sliding mode, limits, the estimator, the commander's failsafe times) is a MAVLink parameter,
plus a few PX4 identity parameters clients look for (SYS_AUTOSTART, MAV_SYS_ID). Floats are
REAL32; integers and booleans are INT32 sent bytewise in the float field, as PX4 does
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE). The list is sorted by name; that order is
the parameter index. A set out of range is refused and the old value echoed.
`ParameterProtocol` answers PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET for the
endpoint. Reads are open to anyone (a vehicle locked to one ground station too), so their
replies go to the requester alone, a list at most once every `LIST_EVERY` seconds per
requester (another request meanwhile is the same list, still going out) and at most
`READS_PER_S` reads a second: a flood of requests cannot drown the radio in PARAM_VALUEs.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar, get_type_hints

import numpy as np

from autopilot.flight_gains import FlightGains
from common.mavlink.dialect import Message, mavlink
from common.mavlink.param_codec import INT32, INT_TYPES, REAL32, decode_value, encode_value
from common.param_schema import ParamError, ParamSpec, specs
from sim.params import SimParams

if TYPE_CHECKING:
    from autopilot.endpoint import Px4Endpoint
    from common.mavlink.links import Link

log = logging.getLogger("hummingbird.vehicle")
T = TypeVar("T")

__all__ = ["LIST_EVERY", "READS_PER_S", "ParamEntry", "ParameterProtocol", "ParameterTable"]

LIST_EVERY = 1.0
"""[s] One parameter list per requester this often at most."""
READS_PER_S = 200
"""Parameter reads answered per requester per second at most."""
REQUESTERS_KEPT = 64
"""Requesters remembered for the limits (more: the memory starts again)."""


@dataclass(frozen=True)
class ParamEntry:
    """One MAVLink parameter: its name, where it lives, and its type."""

    name: str
    section: str | None  # SimParams section; None for a read-only identity parameter
    field: str
    param_type: int
    spec: ParamSpec | None


class ParameterTable:
    """Names, indices, values and checked sets of a vehicle's MAVLink parameters."""

    def __init__(self, params: SimParams, read_only: dict[str, int]) -> None:
        self.params = params
        self._read_only = dict(read_only)
        entries = []
        for section in dataclasses.fields(SimParams):
            obj = getattr(params, section.name)
            hints = get_type_hints(type(obj))
            for name, spec in specs(obj).items():
                if spec.px4_name:
                    kind = INT32 if hints[name] in (int, bool) else REAL32
                    entries.append(ParamEntry(spec.px4_name, section.name, name, kind, spec))
        for name in read_only:
            entries.append(ParamEntry(name, None, name, INT32, None))
        entries.sort(key=lambda e: e.name)
        names = [e.name for e in entries]
        if len(set(names)) != len(names):
            raise ValueError("two parameters share a MAVLink name")
        self.entries = entries
        self._by_name = {e.name: i for i, e in enumerate(entries)}

    def __len__(self) -> int:
        return len(self.entries)

    def index(self, name: str) -> int | None:
        """The index of a parameter name (None if there is no such parameter)."""
        return self._by_name.get(name)

    def value(self, entry: ParamEntry) -> float | int:
        """A parameter's current value (booleans as 0/1)."""
        if entry.section is None:
            return self._read_only[entry.name]
        v = getattr(getattr(self.params, entry.section), entry.field)
        return int(v) if entry.param_type == INT32 else float(v)

    def differ(self, old: SimParams, new: SimParams) -> list[int]:
        """The indices of the parameters whose values differ between `old` and `new`."""
        return [
            i
            for i, e in enumerate(self.entries)
            if e.section is not None
            and getattr(getattr(old, e.section), e.field)
            != getattr(getattr(new, e.section), e.field)
        ]

    def message(self, index: int) -> Message:
        """PARAM_VALUE for the parameter at `index`."""
        e = self.entries[index]
        name = e.name.encode("ascii")
        return mavlink.MAVLink_param_value_message(
            name, encode_value(self.value(e), e.param_type), e.param_type, len(self.entries), index
        )

    def set(self, name: str, raw: float, param_type: int) -> tuple[SimParams | None, str]:
        """Check a PARAM_SET: (new parameter set, "") or (None, why refused)."""
        i = self.index(name)
        if i is None:
            return None, f"no parameter {name}"
        e = self.entries[i]
        if e.section is None:
            return None, f"{name} is read-only"
        value: float | int = decode_value(raw, INT32 if param_type in INT_TYPES else REAL32)
        if e.param_type == INT32:
            if isinstance(value, float):
                if not (math.isfinite(value) and value.is_integer()):
                    return None, f"{name} must be a whole number"
                value = int(value)
            hint = get_type_hints(type(getattr(self.params, e.section)))[e.field]
            if hint is bool:
                if value not in (0, 1):
                    return None, f"{name} must be 0 or 1"
                value = bool(value)
        elif not math.isfinite(value):
            return None, f"{name}: {value} is not a number"
        section = getattr(self.params, e.section)
        try:
            new_section = dataclasses.replace(section, **{e.field: value})
        except ParamError as exc:
            bounds = e.spec.bounds_text() if e.spec else ""
            return None, f"{name} = {value:g} refused: must be {bounds}" if bounds else str(exc)
        return dataclasses.replace(self.params, **{e.section: new_section}), ""


class ParameterProtocol:
    """The vehicle's side of the MAVLink parameter protocol, over the endpoint's table."""

    def __init__(self, endpoint: Px4Endpoint, table: ParameterTable) -> None:
        self.ep = endpoint
        self.table = table
        self.flight = FlightGains()
        self._failsafes = 0
        self._lists: dict[tuple[object, ...], float] = {}  # requester: its last list
        self._reads: dict[tuple[object, ...], tuple[float, int]] = {}  # (second, reads)

    def watch_flight(self, armed: bool, failsafes: int) -> None:
        """Once per tick, with the commander's arm and the count of failsafe actions it has
        taken: the loops' parameters kept as a flight arms, put back as a failsafe takes over
        and as the flight ends (`autopilot.flight_gains`)."""
        failsafe, self._failsafes = failsafes != self._failsafes, failsafes
        if armed and not self.flight.flying:
            self.flight.armed(self.table.params)
        elif failsafe or not armed:
            restored = self.flight.restored(self.table.params, ended=not armed)
            if restored is not None:
                self._restore(restored, "failsafe" if armed else "flight over")

    def _restore(self, params: SimParams, why: str) -> None:
        changed = self.table.differ(self.table.params, params)
        self.ep.apply_params(params)
        self.table.params = params
        names = [self.table.entries[i].name for i in changed]
        log.warning("%s: parameters set in flight put back: %s", why, ", ".join(names))
        self.ep.statustext(
            mavlink.MAV_SEVERITY_WARNING,
            f"Gains set in flight restored ({why}): {', '.join(names)}",
        )
        for i in changed:
            self.ep.send(self.table.message(i))

    def handle(self, msg: Message, link: Link) -> None:
        """PARAM_REQUEST_LIST, PARAM_REQUEST_READ or PARAM_SET."""
        kind = msg.get_type()
        to = getattr(msg, "_peer", None)  # a udpin's requester
        requester = (id(link), to, msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "PARAM_REQUEST_LIST":
            now = time.monotonic()
            if now - self._lists.get(requester, -math.inf) < LIST_EVERY:
                self.ep.counters.refused += 1  # the same list, going out
                return
            self._remember(self._lists)[requester] = now
            for i in range(len(self.table)):
                self.ep.send(self.table.message(i), link, to)
        elif kind == "PARAM_REQUEST_READ":
            if self._read_allowed(requester):
                self._read(msg, link, to)
            else:
                self.ep.counters.refused += 1
        else:
            self._set(msg)

    def _remember(self, kept: dict[tuple[object, ...], T]) -> dict[tuple[object, ...], T]:
        """`kept`, emptied first if it holds `REQUESTERS_KEPT` requesters."""
        if len(kept) >= REQUESTERS_KEPT:
            kept.clear()
        return kept

    def _read_allowed(self, requester: tuple[object, ...]) -> bool:
        second = math.floor(time.monotonic())
        start, count = self._reads.get(requester, (second, 0))
        count = count + 1 if start == second else 1
        self._remember(self._reads)[requester] = (second, count)
        return count <= READS_PER_S

    def _read(self, msg: Message, link: Link, to: tuple[str, int] | None) -> None:
        if msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(self.table) else None
        else:
            index = self.table.index(param_name(msg.param_id))
        if index is None:
            self.ep.complain(f"PARAM_REQUEST_READ: no parameter {param_name(msg.param_id)!r}")
            return
        self.ep.send(self.table.message(index), link, to)

    def _set(self, msg: Message) -> None:
        name = param_name(msg.param_id)
        index = self.table.index(name)
        new, why = self.table.set(name, msg.param_value, msg.param_type)
        st = self.ep.state
        if new is not None and (self.ep.commander.armed or st.armed or not st.landed):
            # the commander's arm, motors turning (a pilot's, after a hand-over), or flying
            why = loosened(name, self.table.params, new)
            new = None if why else new
        if new is None:
            self.ep.counters.refused += 1
            self.ep.statustext(mavlink.MAV_SEVERITY_WARNING, f"Parameter {why}")
            if index is not None:
                self.ep.send(self.table.message(index))  # the old value, as PX4 echoes it
            return
        assert index is not None  # a set was taken: the name exists
        self.ep.apply_params(new)
        self.table.params = new
        self.ep.send(self.table.message(index))
        log.info("parameter %s set to %s", name, self.table.value(self.table.entries[index]))


SAFETY_LIMITS = {
    "GF_MAX_HOR_DIST": ("commander", "geofence_radius"),
    "GF_MAX_VER_DIST": ("commander", "geofence_height"),
    "MPC_TILTMAX_AIR": ("controller", "tilt_max_deg"),
}
"""Limits that no parameter set loosens while armed (0 is off: the loosest of all)."""


def loosened(name: str, old: SimParams, new: SimParams) -> str:
    """Why setting `name` from `old` to `new` is refused in the air: it loosens a safety
    limit ("" if it does not, or `name` is no such limit)."""
    where = SAFETY_LIMITS.get(name)
    if where is None:
        return ""
    # as the wire carries them (float32): the value read back and sent again is no change
    was, wants = (float(np.float32(getattr(getattr(p, where[0]), where[1]))) for p in (old, new))
    if wants != was and (wants == 0 or (was != 0 and wants > was)):
        return f"{name} {wants:g}: armed, not loosened"  # one STATUSTEXT: 50 characters
    return ""


def param_name(raw: object) -> str:
    """A param_id as text (pymavlink gives bytes or str, NUL-padded)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\0", 1)[0]
