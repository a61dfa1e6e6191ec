"""The mark a gain sweep leaves on the speed loop, and the refusal to fly on it: a vehicle
whose sweep was not put back (a lost link mid-`tune`) has its speed loop as P alone, and a
flight that read those gains as the loop's own would "put back" the sweep's afterwards."""

from __future__ import annotations

from common.mavlink.dialect import mavlink
from groundstation.link.param_client import ParameterClient
from groundstation.link.vehicle_link import CommandError

__all__ = ["SWEPT_MARKS", "SWEPT_TI", "refuse_swept_gains"]

SWEPT_TI = 1e4
"""[s] The integral time that leaves a PID proportional (the parameter's maximum): with an
integral limit of 0, the mark of the speed loop's gains as a gain sweep flies them."""
SWEPT_MARKS = (("HB_VEL_TI", SWEPT_TI), ("HB_VEL_IMAX", 0.0))
"""(parameter, value) that together say the speed loop has a sweep's gains, not its own."""


def refuse_swept_gains(params: ParameterClient) -> None:
    """CommandError, before any parameter is set, if the speed loop's gains read as a gain
    sweep's, naming them."""
    values = {name: float(params.get(name)) for name, _ in SWEPT_MARKS}
    if all(values[name] == mark for name, mark in SWEPT_MARKS):
        said = ", ".join(f"{name} {value:g}" for name, value in values.items())
        raise CommandError(
            "pre-flight",
            mavlink.MAV_RESULT_DENIED,
            f"the speed loop has a gain sweep's gains ({said}): set its own back first",
        )
