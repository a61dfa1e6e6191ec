"""The LLP's fields at their boundaries, on the line into the bridge (#25): each field of each
packet the LLP sends (`asctec.packets.PACKETS`), in turn at both ends of its C type, framed
with a right CRC between the emulated LLP's own frames, to the bridge on the ground (its
estimate ready) and hovering at 2.5 m. For each: nothing raises in the bridge's cycle or the
endpoint's tick, no fault, the state the endpoint reports is numbers, every message it
streams can be built, and the vehicle flies on: armed, within 1 m of its height, not tilted
over (or, for a status or the sticks saying the pilot has it, handed to the R/C pilot); on
the ground it stays there. The whole line runs in virtual time (tests/bridge/bridge_line.py).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from dataclasses import fields, replace

import numpy as np
import pytest

from asctec.packets import PACKETS, Packet
from asctec.protocol import encode_packet
from autopilot.streams import DEFAULT_RATES
from common.mavlink.px4 import Px4Mode
from tests.bridge.flight import Flight

C_RANGES = {
    code: (-(2 ** (8 * struct.calcsize(code) - 1)), 2 ** (8 * struct.calcsize(code) - 1) - 1)
    for code in "bhi"
} | {code: (0, 2 ** (8 * struct.calcsize(code)) - 1) for code in "BHI"}
"""The range of each struct code of the LLP's layouts."""


def extremes(cls: type[Packet]) -> Iterator[tuple[str, int]]:
    """(field, value): each field of `cls` at both ends of its C type."""
    codes = [c for c in cls.LAYOUT.lstrip("<") if c != "x"]
    for f, code in zip(fields(cls), codes, strict=True):
        yield from ((f.name, v) for v in C_RANGES[code])


def state_problems(flight: Flight) -> list[str]:
    """What the endpoint reports that is not a number, or cannot be sent."""
    st = flight.ep.state
    found = [
        name
        for name in ("pos_enu", "vel_enu", "q_enu_flu", "omega_flu")
        if not np.all(np.isfinite(getattr(st, name)))
    ]
    if not all(map(math.isfinite, st.euler_enu)):
        found.append("euler_enu")
    for msg_id in filter(flight.ep.telemetry.can_build, DEFAULT_RATES):  # no ground truth
        try:
            flight.ep.telemetry.build(msg_id, st)
        except (ValueError, OverflowError) as exc:
            found.append(f"message {msg_id}: {exc}")
    return found


HANDED_OVER = ("LLStatus", "RcData")
"""Packets that say who flies: an LL_STATUS with the serial switch off, or sticks moved, is
the LLP saying its pilot has it, and the bridge lets go (as it must: the LLP ignores serial
commands then). For those, a release to the R/C pilot is the right answer."""


def fresh(where: str) -> Flight:
    flight = Flight()
    if where == "hovering":
        flight.take_off(2.5)
    else:
        flight.ready()
    return flight


def offset(flight: Flight) -> np.ndarray:
    """Where the bridge believes the vehicle is, less where it is."""
    return flight.ep.state.pos_enu - flight.line.truth_xy()


def hover_problem(flight: Flight, was: np.ndarray) -> str | None:
    """Why the vehicle is no longer hovering as it did when its estimate was off by `was`:
    disarmed, another mode (a failsafe), tilted over, or its estimate moved away."""
    moved = offset(flight) - was
    if not flight.commander.armed or flight.commander.mode is not Px4Mode.LOITER:
        return f"{flight.commander.mode.label}, armed {flight.commander.armed}"
    if flight.tilt_deg() > 45:
        return f"tilted {flight.tilt_deg():.0f} deg"
    if abs(moved[2]) > 0.5 or math.hypot(moved[0], moved[1]) > 2.0:
        return f"its estimate moved {moved.round(2)} m"
    return None


@pytest.mark.parametrize("where", ["on the ground", "hovering"])
def test_every_llp_field_at_its_boundaries(where):
    flight = fresh(where)
    was = offset(flight)
    problems = []
    n = 0
    try:
        for cls in PACKETS:
            for name, value in extremes(cls):
                n += 1
                got = flight.line.link.latest(cls)
                base = got[1] if got is not None else cls()
                flight.line.downlink += encode_packet(replace(base, **{name: value}))
                case = f"{cls.__name__}.{name}={value}"
                try:
                    flight.run(0.1 if where == "hovering" else 0.05)
                except Exception as exc:  # the finding, said with its case
                    problems.append(f"{case}: {exc!r}")
                    continue
                problems += [f"{case}: {p}" for p in state_problems(flight)]
                if flight.ep.counters.faults:
                    problems.append(f"{case}: a fault")
                if where == "on the ground" and flight.height() > 0.5:
                    problems.append(f"{case}: took off on its own")
                why = hover_problem(flight, was) if where == "hovering" else None
                if why is not None:
                    handed = flight.commander.released and cls.__name__ in HANDED_OVER
                    if not handed:
                        problems.append(f"{case}: no longer hovering: {why} {flight.texts[-2:]}")
                    flight.close()
                    flight = fresh(where)  # the next case from a hover again
                    was = offset(flight)
        assert not problems, "\n".join(problems[:40])
        assert n > 200
    finally:
        flight.close()
