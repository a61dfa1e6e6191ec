"""A sweep run's parameters: the mission's simulated vehicle with the run's values set.

Keys are `section.field`: a section of the simulator's parameter files or `reduced` (the
reduced model's identified loops). Every value goes through the parameter's own bounds.
Loads `sim.params` (plain dataclasses, no numba) when called.
"""

from __future__ import annotations

import dataclasses
import re
from typing import TYPE_CHECKING, Any

from common.param_schema import ParamError, from_table, to_table

if TYPE_CHECKING:
    from groundstation.mission.schema import Mission
    from sim.params import SimParams
    from sim.reduced import ReducedParams

__all__ = ["check_values", "noiseless", "run_params", "with_mission_params", "with_values"]

REDUCED = "reduced"


def _sections(params: SimParams) -> list[str]:
    return [f.name for f in dataclasses.fields(params)]


def with_values(
    params: SimParams, reduced: ReducedParams, values: dict[str, Any]
) -> tuple[SimParams, ReducedParams]:
    """`params` and `reduced` with `values` ({"vehicle.mass": 0.6, ...}) set; a bad key or
    value raises a one-line `ParamError` naming it."""
    changes: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        section, dot, name = key.partition(".")
        known = [*_sections(params), REDUCED]
        if not dot or section not in known:
            raise ParamError(
                f"unknown key '{key}': keys are section.field, the section one of "
                + ", ".join(known)
            )
        changes.setdefault(section, {})[name] = value
    for section, fields in changes.items():
        current = reduced if section == REDUCED else getattr(params, section)
        table = {**to_table(current), **fields}
        updated = from_table(type(current), table, f"[{section}]")
        if section == REDUCED:
            reduced = updated
        else:
            params = params.replace(**{section: updated})
    return params, reduced


def check_values(values: dict[str, Any]) -> None:
    """Raise `ParamError` if a key is unknown or the values, together, are out of bounds
    (on the simulator's defaults)."""
    from sim.params import SimParams  # noqa: PLC0415
    from sim.reduced import ReducedParams  # noqa: PLC0415

    try:
        with_values(SimParams(), ReducedParams(), values)
    except ParamError as exc:
        # from_table names the table: the key alone is clearer in a sweep file
        raise ParamError(re.sub(r"^\[\w+\]: ", "", str(exc))) from None


def with_mission_params(params: SimParams, mission_params: dict[str, float]) -> SimParams:
    """`params` with a mission's [params] (MAVLink names) set as the simulated vehicle's
    parameter protocol sets them, with its types and bounds; a name it does not have, or a
    value it refuses, raises `ParamError`."""
    from autopilot.parameters import ParameterTable  # noqa: PLC0415
    from common.mavlink.param_codec import REAL32  # noqa: PLC0415

    table = ParameterTable(params, {})
    for name, value in mission_params.items():
        if table.index(name) is None:
            raise ParamError(f"params.{name}: the simulated vehicle has no such parameter")
        updated, why = table.set(name, value, REAL32)  # a number, as a mission file gives it
        if updated is None:
            raise ParamError(f"params.{name}: {why}")
        table.params = updated
    return table.params


def run_params(
    mission: Mission, values: dict[str, Any]
) -> tuple[SimParams, SimParams, ReducedParams]:
    """A run's parameters: as its vehicle boots (the simulator's, the mission's wind and GPS
    noise, the run's `values`), as it flies (the mission's [params] set too, which a key of
    the run overrides), and its reduced model's."""
    from groundstation.flight.session import sim_params  # noqa: PLC0415
    from sim.params import SimParams  # noqa: PLC0415
    from sim.reduced import ReducedParams  # noqa: PLC0415

    base = sim_params(SimParams(), mission.vehicle.wind, mission.vehicle.gps_noise)
    booted, reduced = with_values(base, ReducedParams(), values)
    flown, _ = with_values(with_mission_params(base, mission.params), reduced, values)
    return booted, flown, reduced


def noiseless(params: SimParams, model: str) -> bool:
    """Whether a run with these parameters draws no random number: the reduced model never
    does; the full one with every sensor's noise and the wind off."""
    sensors, env = params.sensors, params.environment
    noises = (sensors.imu_noise, sensors.baro_noise, sensors.mag_noise, sensors.gps_noise)
    return model == "reduced" or not (any(noises) or env.wind)
