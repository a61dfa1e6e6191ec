"""The props-off check's record of one vehicle (`groundstation bridge --props-off-check`
writes it, the bridge loads it): what the real LLP was measured to do, and each step's
verdict.

A TOML file: a `[vehicle]` table of measured values (`VehicleCheck`, validated like every
parameter set: bounds, types, unknown keys named) and one `[[step]]` table per step of the
procedure (`StepResult`). The bridge takes its axis convention, gesture, status lag, yaw
limit at zero thrust, tilt per stick count and hover thrust from it, and refuses to arm
when a step failed or the live LLP does not match it (`mismatch`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from asctec.gesture import GESTURES
from asctec.units import AXES, STICK_MAX
from common.param_schema import ParamError, from_table, param, read_toml, to_table, validate

__all__ = ["CheckFile", "StepResult", "VehicleCheck", "load_check", "save_check"]

MEASURED = "measured by the props-off check"


@dataclass(frozen=True)
class VehicleCheck:
    """What the props-off check measured on one vehicle."""

    SECTION = "vehicle"

    name: str = param("", "", "the vehicle's name, as the person gave it", source="answered")
    date: str = param("", "", "when the check ran (ISO 8601)", source=MEASURED)
    baud: int = param(57600, "baud", "serial speed of the check", min=9600, max=230400)
    axes: str = param("ned", "", "axis convention that matched the IMU", choices=AXES)
    gesture: str = param("sdk", "", "motor gesture that started and stopped", choices=GESTURES)
    ack_code: int = param(0, "1", "the byte of the LLP's acknowledge", min=0, max=255)
    flight_mode_on: int = param(
        0, "bits", "flightMode, serial switch on, acc mode", min=0, max=65535, source=MEASURED
    )
    flight_mode_off: int = param(
        0, "bits", "flightMode, serial switch off", min=0, max=65535, source=MEASURED
    )
    start_time: float = param(
        0.0, "s", "gesture start to motors_on", min=0, max=10, source=MEASURED
    )
    stop_time: float = param(0.0, "s", "gesture start to motors off", min=0, max=10)
    status_lag: float = param(
        1.0, "s", "how late LL_STATUS shows the motors, with margin", min=0, max=5
    )
    held_gesture_toggles: bool = param(
        False, "", "a gesture held on toggles the motors again", source=MEASURED
    )
    zero_thrust_yaw: int = param(
        1700,
        "counts",
        "largest yaw stick at zero thrust that left the motors running",
        min=0,
        max=STICK_MAX,
        source=MEASURED,
    )
    command_timeout: float | None = param(
        None, "s", "commands stopped: the R/C has the vehicle after (absent: never)", min=0
    )
    hover_thrust: float | None = param(
        None, "counts", "thrust stick of an R/C hover (absent: not measured)", min=1, max=4095
    )
    heading_offset_deg: float = param(
        0.0, "deg", "compass heading minus true heading", min=-180, max=180, source=MEASURED
    )
    stick_scale: float = param(
        1.0,
        "1",
        "tilt per roll or pitch stick count against 25 mdeg (the firmware's K_stick)",
        min=0.1,
        max=10,
        source=MEASURED,
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class StepResult:
    """One step of the procedure: its name, whether it passed, what was seen."""

    name: str
    passed: bool
    note: str


@dataclass
class CheckFile:
    """A vehicle's props-off check."""

    vehicle: VehicleCheck
    steps: list[StepResult] = field(default_factory=list)

    @property
    def failed(self) -> list[StepResult]:
        """The steps that did not pass."""
        return [s for s in self.steps if not s.passed]

    def problem(self) -> str | None:
        """Why a flight may not use this check (None: it may)."""
        if not self.steps:
            return "the props-off check has no steps"
        bad = self.failed
        if bad:
            return f"props-off check failed at '{bad[0].name}': {bad[0].note}"
        return None

    def mismatch(self, ack_code: int | None, flight_mode: int | None) -> str | None:
        """Why the live LLP is not the checked one (None: nothing says it is not)."""
        v = self.vehicle
        if ack_code is not None and ack_code != v.ack_code:
            return (
                f"the LLP acknowledges with {ack_code:#04x}, the checked one with "
                f"{v.ack_code:#04x}: another vehicle or firmware? run the props-off check"
            )
        static = 0xFFFF & ~0x40  # serial active comes and goes with the commands
        if flight_mode is not None and (flight_mode & static) not in (
            v.flight_mode_on & static,
            v.flight_mode_off & static,
        ):
            return (
                f"flightMode {flight_mode & 0xFFFF:#06x} is neither of the checked "
                f"{v.flight_mode_on:#06x} (switch on) and {v.flight_mode_off:#06x} (off)"
            )
        return None


def save_check(check: CheckFile, path: str | Path) -> None:
    """Write a check file."""
    table = {k: v for k, v in to_table(check.vehicle).items() if v is not None}
    doc: dict[str, Any] = {
        "vehicle": table,
        "step": [dataclasses.asdict(s) for s in check.steps],
    }
    Path(path).write_text(tomli_w.dumps(doc), encoding="utf-8")


def load_check(path: str | Path) -> CheckFile:
    """Read a check file; a one-line `ParamError` naming the file and the key when bad."""
    doc = read_toml(path)
    unknown = set(doc) - {"vehicle", "step"}
    if unknown or not isinstance(doc.get("vehicle"), dict):
        what = f"unknown table [{sorted(unknown)[0]}]" if unknown else "no [vehicle] table"
        raise ParamError(f"{path}: {what}: not a props-off check file")
    vehicle = from_table(VehicleCheck, doc["vehicle"], f"{path}: [vehicle]")
    steps = []
    for i, raw in enumerate(doc.get("step", [])):
        try:
            name, passed, note = raw["name"], raw["passed"], raw["note"]
        except (KeyError, TypeError):
            raise ParamError(f"{path}: [[step]] {i + 1}: needs name, passed and note") from None
        if not (isinstance(name, str) and isinstance(passed, bool) and isinstance(note, str)):
            raise ParamError(f"{path}: [[step]] {i + 1}: name and note text, passed true/false")
        steps.append(StepResult(name, passed, note))
    return CheckFile(vehicle, steps)
