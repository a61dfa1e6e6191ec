"""`groundstation replay`: a logged flight's setpoints flown again on the simulated vehicle.

The stretch replayed is the log's longest flown in OFFBOARD: there the vehicle flew the
setpoints the log recorded (SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration
feed-forward, heading), and nothing else. The simulated vehicle (`sim`, offline, no MAVLink)
starts airborne where the log's vehicle was when that stretch began (its position and
heading) and holds there until its clock is the log's vehicle's then (`CLOCK`; else for
`SETTLE` seconds): a vehicle made airborne starts with its estimator and integrators empty,
its integrals must take up the wind, and on the same clock a simulator's log replayed with
its seed meets the same gusts and sensor noise at the same instants. Then it flies each
logged setpoint from its stamp, one every 20 ms as the ground station streamed them, held
until the next, as the vehicle holds a setpoint. The take-off is not flown: a log need not
say how its vehicle took off. What the replayed vehicle reports (its estimate) is
put on the log's clock as a `FlightData` of its own, which `groundstation.analysis`
compares, plots and identifies as it does a log (`replay_compare`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from groundstation.analysis.flight_data import FlightData, LogError, Series
from groundstation.analysis.segments import mission_of

if TYPE_CHECKING:
    from sim.params import SimParams
    from sim.reduced import ReducedParams

__all__ = ["MULTIROTORS", "SETTLE", "Replay", "ReplayError", "fly_replay", "replay_stretch"]

SETTLE = 20.0
"""[s] The hover before the logged setpoints, when the log's vehicle clock does not give
it: the estimator converged and the speed and position integrals filled against the wind."""
CLOCK = (5.0, 300.0)
"""[s] The vehicle clock at the stretch's start within which the replayed vehicle hovers
until that time (its clock then the logged one's, for the same noise at the same instants)."""
SHORTEST = 2.0
"""[s] A stretch of setpoints shorter than this is not replayed."""
MULTIROTORS = {2: "quadrotor", 3: "coaxial", 13: "hexarotor", 14: "octorotor", 15: "tricopter"}
"""MAV_TYPEs the simulated quadrotor stands in for; any other vehicle is refused."""
PERIOD = 0.02
"""[s] The setpoint stream's period (50 Hz), the replay's too."""


class ReplayError(Exception):
    """The simulated vehicle could not fly the log's setpoints (one line; exit status 3)."""


@dataclass(frozen=True)
class Replay:
    """A log's setpoints flown on the model: the replayed flight on the log's clock, and how."""

    logged: FlightData
    replayed: FlightData
    start: float
    """[s, log clock] The first setpoint replayed (the vehicle's start there)."""
    end: float
    """[s, log clock] The last."""
    model: str
    seed: int
    settings: str
    """Where the vehicle's parameters came from, in words."""


def replay_stretch(data: FlightData) -> tuple[float, float]:
    """(first, last) setpoint time [s] of the stretch to replay: the longest flown in
    OFFBOARD; a `LogError` (one line) when the log cannot be replayed."""
    data.require("pos", "vel", "att", "ref_pos")
    kind = MULTIROTORS.get(data.vehicle_type)
    if kind is None:
        raise LogError(
            f"{data.path}: the vehicle is of MAV_TYPE {data.vehicle_type}, not a multirotor: "
            "the simulated quadrotor cannot stand in for it"
        )
    spans = data.offboard_spans()
    if not spans:
        raise LogError(f"{data.path}: no stretch flown in OFFBOARD: no setpoints were flown")
    a, b = max(spans, key=lambda s: s[1] - s[0])
    ref = data.ref_pos.between(a, b)
    if len(ref) < 2 or ref.t[-1] - ref.t[0] < SHORTEST:
        raise LogError(
            f"{data.path}: under {SHORTEST:g} s of setpoints in its OFFBOARD stretch "
            f"({a:.1f}-{b:.1f} s): nothing to replay"
        )
    z = data.pos.at(np.array([ref.t[0]]))[0, 2]
    if not math.isfinite(z) or z < 0.3:
        raise LogError(
            f"{data.path}: the vehicle was on the ground when OFFBOARD began ({ref.t[0]:.1f} s): "
            "the replay starts in the air"
        )
    return float(ref.t[0]), float(ref.t[-1])


def _settings(
    data: FlightData, params_file: Path | None, seed: int | None, model: str | None
) -> tuple[SimParams, ReducedParams, int, str, str]:
    """The replayed vehicle: the parameter file's (or the defaults), with the wind, GPS
    noise and [params] of the log's mission where its summary.json has one; its seed and
    model as given, else as the summary says, else 0 and full."""
    from common.param_schema import ParamError  # noqa: PLC0415
    from groundstation.flight.session import sim_params  # noqa: PLC0415
    from groundstation.sweep.params import with_mission_params  # noqa: PLC0415
    from sim.param_file import load_param_file  # noqa: PLC0415
    from sim.params import SimParams  # noqa: PLC0415
    from sim.reduced import ReducedParams  # noqa: PLC0415

    try:
        params, reduced = (
            load_param_file(params_file) if params_file else (SimParams(), ReducedParams())
        )
    except ParamError as exc:
        raise LogError(f"--params: {exc}") from None
    said = [f"parameters {params_file}" if params_file else "the default parameters"]
    found = mission_of(data, None)
    summary: dict = {}
    if isinstance(found, tuple):
        mission, summary = found
        params = sim_params(params, mission.vehicle.wind, mission.vehicle.gps_noise)
        try:
            params = with_mission_params(params, mission.params)
        except ParamError as exc:
            raise LogError(f"{data.path}: its mission's {exc}") from None
        said.append(f"the wind, GPS noise and [params] of mission '{mission.name}'")
    if seed is None:
        logged = summary.get("seed")
        seed = logged if isinstance(logged, int) and logged >= 0 else 0
        said.append(f"seed {seed} ({'the log' if isinstance(logged, int) else 'default'})")
    if model is None:
        logged = summary.get("model")
        model = logged if logged in ("full", "reduced") else "full"
    return params, reduced, seed, model, ", ".join(said)


def fly_replay(
    data: FlightData,
    params_file: Path | None = None,
    seed: int | None = None,
    model: str | None = None,
) -> Replay:
    """Fly the log's setpoints on the simulated vehicle (`LogError` for a log or a
    parameter file that cannot be replayed, `ReplayError` when the vehicle cannot fly it)."""
    from sim.offline import fly  # noqa: PLC0415
    from sim.setpoint import local_setpoint  # noqa: PLC0415
    from sim.vehicle import SimVehicle  # noqa: PLC0415

    start, end = replay_stretch(data)
    params, reduced, seed, model, said = _settings(data, params_file, seed, model)
    at = np.array([start])
    pos, yaw = data.pos.at(at)[0], float(data.att.at(at)[0, 2])
    vehicle = SimVehicle(
        params,
        seed=seed,
        model="reduced" if model == "reduced" else "full",
        position=(float(pos[0]), float(pos[1]), float(pos[2])),
        yaw=yaw,
        airborne=True,
        reduced_params=reduced,
    )
    first = local_setpoint(pos=pos, yaw=yaw)
    settle = SETTLE
    clock = start - data.boot  # the log's vehicle's clock at the start (NaN: none)
    if CLOCK[0] <= clock <= CLOCK[1]:
        settle = round(clock / PERIOD) * PERIOD
    series = (data.ref_pos, data.ref_vel, data.ref_acc, data.ref_yaw)

    def setpoint(t: float) -> np.ndarray:
        if t < settle - 1e-9:
            return first
        when = np.array([start + (t - settle) + 1e-4])  # the stamp's own sample
        p, v, a, y = (s.held(when)[0] for s in series)
        return local_setpoint(p, v, a, float(y[0]) if math.isfinite(y[0]) else None)

    n = round((end - start) / PERIOD) + 1
    record = fly(vehicle, setpoint, settle + n * PERIOD, rate=1.0 / PERIOD)
    bad = ~np.all(np.isfinite(record.true_pos), axis=1) | (record.true_pos[:, 2] < 0.05)
    if np.any(bad):
        when = record.t[np.argmax(bad)] - settle + start
        what = f"at {when:.1f} s of the log" if when > start else "in its hover before them"
        raise ReplayError(
            f"the simulated vehicle ({model} model) could not fly the log's setpoints: it came "
            f"down {what}"
        )
    keep = record.t > settle - 1e-9
    t = record.t[keep] - settle + start
    empty = Series(np.zeros(0), np.zeros((0, 3)))
    replayed = dataclasses.replace(
        data,
        pos=Series(t, record.est_pos[keep]),
        vel=Series(t, record.est_vel[keep]),
        att=Series(t, record.est_euler[keep]),
        rates=empty,
        rate_sp=empty,
        att_sp=empty,
        truncated=False,
        damaged=0,
    )
    return Replay(data, replayed, start, end, model, seed, said)
