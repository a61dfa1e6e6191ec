"""One task of a sweep: a chunk of runs flown together by the batched simulator.

Each vehicle starts hovering at the mission path's start (the take-off is not the sweep's
subject), holds it for `LEAD_IN` seconds while its estimator settles, then flies the path
with the setpoints a ground station streams (position, velocity, acceleration and yaw at the
mission's setpoint rate). Its reported position is sampled at that rate and judged by the
mission's own checks (`groundstation.mission.checks`), with the tracking metrics over the
whole path. A task is a plain picklable value and `fly_task` a plain function, so a process
pool or a Dask worker runs it the same way; it loads the simulator when called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.mission.checks import evaluate
from groundstation.mission.schema import Mission, parse_mission
from groundstation.sweep.spec import Run

__all__ = ["LEAD_IN", "Task", "fly_task"]

LEAD_IN = 5.0
"""[s] Hover at the path's start before it begins."""


@dataclass(frozen=True)
class Task:
    """Runs to fly in one batch, and what they fly (the mission as text: a worker on
    another machine parses it there)."""

    mission_text: str
    mission_source: str
    model: str
    runs: tuple[Run, ...]


def _vehicles(task: Task, mission: Mission, start: np.ndarray, yaw: float) -> list:
    from groundstation.flight.session import sim_params  # noqa: PLC0415
    from groundstation.sweep.params import with_mission_params, with_values  # noqa: PLC0415
    from sim.params import SimParams  # noqa: PLC0415
    from sim.reduced import ReducedParams  # noqa: PLC0415
    from sim.vehicle import SimVehicle  # noqa: PLC0415

    base = sim_params(SimParams(), mission.vehicle.wind, mission.vehicle.gps_noise)
    base = with_mission_params(base, mission.params)
    out = []
    for run in task.runs:
        params, reduced = with_values(base, ReducedParams(), run.values)
        out.append(
            SimVehicle(
                params,
                seed=run.seed,
                model="reduced" if task.model == "reduced" else "full",
                position=(float(start[0]), float(start[1]), float(start[2])),
                yaw=yaw,
                airborne=True,
                reduced_params=reduced,
            )
        )
    return out


def fly_task(task: Task) -> list[dict[str, Any]]:
    """Fly the task's runs; one row of metrics per run, in the task's order."""
    from sim.batch import VehicleBatch  # noqa: PLC0415
    from sim.setpoint import local_setpoint  # noqa: PLC0415

    mission = parse_mission(task.mission_text, task.mission_source)
    path = mission.path
    first = path.sample(0.0)
    batch = VehicleBatch(
        _vehicles(task, mission, first.pos, first.yaw),
        threads=1,  # one task per core: the pool or the cluster spreads the tasks
    )
    every = max(1, round(1000.0 / mission.link.setpoint_rate))
    period = every / 1000.0
    lead = round(LEAD_IN / period)
    ticks = lead + math.ceil(path.duration / period)
    times = np.zeros(ticks)
    est = np.zeros((ticks, batch.size, 3))
    for k in range(ticks):
        t = (k - lead) * period
        s = path.sample(min(max(t, 0.0), path.duration))
        batch.set_setpoint(local_setpoint(pos=s.pos, vel=s.vel, acc=s.acc, yaw=s.yaw))
        batch.step(every)
        times[k] = t + period
        est[k] = batch.est["pos"]
    flown = (times >= 0.0) & (times <= path.duration)
    ref = np.array([path.sample(x).pos for x in times[flown]])
    segments = [(seg.name, seg.checks) for seg in mission.segments]
    return [
        _row(run, times[flown], est[flown, i], ref, path, segments)
        for i, run in enumerate(task.runs)
    ]


def _row(
    run: Run, t: np.ndarray, pos: np.ndarray, ref: np.ndarray, path: Any, segments: list
) -> dict[str, Any]:
    checks = evaluate(t, pos, path, segments, ref)
    horizontal = np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)
    row: dict[str, Any] = {"run": run.index, "seed": run.seed, **_flat(run.values)}
    row["passed"] = all(c.passed for c in checks)
    row["max_error"] = float(horizontal.max())
    row["rms_error"] = float(np.sqrt(np.mean(horizontal**2)))
    row["final_error"] = float(np.linalg.norm(pos[-1] - ref[-1]))
    for c in checks:
        row[f"{c.segment}.{c.check}"] = c.value
    return row


def _flat(values: dict[str, Any]) -> dict[str, Any]:
    """Vector values (a wind vector) as one column per component."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, list | tuple):
            out.update({f"{key}[{i}]": float(v) for i, v in enumerate(value)})
        else:
            out[key] = value
    return out
