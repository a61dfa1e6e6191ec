"""One task of a sweep: a chunk of runs flown together by the batched simulator.

Each run flies what `groundstation fly` flies with the mission on the simulated vehicle, its
seed and its parameters: the boot on the ground, the take-off, the lead-in and the path, with
the setpoints at the moments `fly` streams them (`groundstation.sweep.timeline`), and its
reported position, sampled when `fly` receives it, is judged by the mission's own checks
(`groundstation.mission.checks`), with the tracking metrics over the whole path. A task is a
plain picklable value and `fly_task` a plain function, so a process pool or a Dask worker
runs it the same way; it loads the simulator when called. `fly_recorded` flies one run and
keeps its time series, for its log (`groundstation.sweep.run_log`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from groundstation.mission.checks import CheckResult, evaluate
from groundstation.mission.runner import takeoff_timeout
from groundstation.mission.schema import Mission, parse_mission
from groundstation.sweep.spec import Run
from groundstation.sweep.timeline import Timeline

if TYPE_CHECKING:
    from sim.vehicle import Model

__all__ = ["RunRecord", "Task", "fly_recorded", "fly_task"]

GAINS = ("controller", "estimator")
"""The parameter sections of the kernel's records that a mission's [params] can reach
(MAVLink names are given to the gains and the commander's settings only)."""


@dataclass(frozen=True)
class Task:
    """Runs to fly in one batch, and what they fly (the mission as text: a worker on
    another machine parses it there)."""

    mission_text: str
    mission_source: str
    model: str
    runs: tuple[Run, ...]


@dataclass(frozen=True)
class RunRecord:
    """One run's flight as the ground station would have received it: the samples of its
    estimate (at the telemetry rate, times in s since the boot) and its moments."""

    t: np.ndarray
    pos: np.ndarray  # world ENU [m]
    vel: np.ndarray  # [m/s]
    euler: np.ndarray  # roll, pitch, yaw [rad]
    omega: np.ndarray  # body rates FLU [rad/s]
    home: np.ndarray
    """Where it armed; the path is relative to it."""
    climbed: float
    """[s] When its climb ended (AUTO.LOITER); NaN if it never did."""
    start: float
    """[s] When its path began (OFFBOARD); NaN if it never did."""
    checks: list[CheckResult]
    """The mission's checks, as its row has them."""


class _Flight:
    """A task's batch flown to the end of every run's path, its samples kept."""

    def __init__(self, task: Task, mission: Mission, record: bool) -> None:
        from groundstation.sweep.params import run_params  # noqa: PLC0415
        from sim.batch import VehicleBatch  # noqa: PLC0415
        from sim.vehicle import SimVehicle  # noqa: PLC0415

        model: Model = "reduced" if task.model == "reduced" else "full"
        params = [run_params(mission, run.values) for run in task.runs]
        vehicles = [
            SimVehicle(booted, seed=run.seed, model=model, reduced_params=reduced)
            for run, (booted, _, reduced) in zip(task.runs, params, strict=True)
        ]
        self.params = params
        self.batch = VehicleBatch(vehicles, threads=1)  # one task per core: the pool spreads
        self.timeline = Timeline(mission, params[0][1].commander, len(vehicles))
        self.fields = ("pos", "vel", "euler", "omega") if record else ("pos",)
        self.times: list[int] = []
        self.samples: dict[str, list[np.ndarray]] = {name: [] for name in self.fields}
        self.t = np.zeros(0)
        """[s since the boot] When each sample was taken, once flown."""
        self.columns: dict[str, np.ndarray] = {}
        """The samples of each field, (samples, vehicles, 3), once flown."""
        self.path = mission.path
        self._refs: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def fly(self) -> None:
        """From the boot to the end of the last path."""
        batch, timeline = self.batch, self.timeline
        arm, now, armed = timeline.arm_ms, 0, False
        while not timeline.finished(now):
            after = timeline.next_event(now)
            batch.step(after - now)
            now = after
            est = batch.est["pos"]
            if now > arm:
                if not armed:  # the commander arms it at its first tick after the arm
                    batch.ctrl["armed"], armed = 1.0, True
                timeline.tick_at(now, est)
                batch.set_setpoint(timeline.setpoints)
            if timeline.sampled(now):
                self.times.append(now)
                for name in self.fields:
                    self.samples[name].append(batch.est[name].copy())
                timeline.latest = self.samples["pos"][-1]
            if now >= arm and now % timeline.look_ms == 0:
                timeline.look(now, batch.ctrl["landed"] != 0.0)
            if now == arm:
                timeline.arm(est, batch.est["euler"][:, 2])
                self._set_mission_params()
        self.t = np.array(self.times) / 1000.0  # the vehicle's clock, as its messages say
        self.columns = {name: np.stack(rows) for name, rows in self.samples.items()}

    def _set_mission_params(self) -> None:
        """The mission's [params], which `fly` sets just before it arms."""
        from common.param_schema import to_record  # noqa: PLC0415

        for i, (booted, flown, _) in enumerate(self.params):
            for section in GAINS:
                if getattr(booted, section) != getattr(flown, section):
                    record = to_record(getattr(flown, section))[0]
                    self.batch.arrays.params[i][section] = record

    def series(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vehicle i's samples on its path: time since the path began [s], position from
        its home, and the path's position then."""
        tl = self.timeline
        start = float(tl.starts[i])
        if start not in self._refs:  # the vehicles that began together share them
            t = self.t - start
            flown = (t >= 0.0) & (t <= self.path.duration)
            self._refs[start] = (
                flown,
                t[flown],
                np.array([self.path.sample(x).pos for x in t[flown]]),
            )
        flown, t, ref = self._refs[start]
        return t, self.columns["pos"][flown, i] - tl.home[i], ref

    def record(self, i: int, checks: list[CheckResult]) -> RunRecord:
        """Vehicle i's whole flight, with its `checks`."""
        tl = self.timeline
        cols = {name: self.columns[name][:, i].copy() for name in self.fields}
        climbed = tl.done[i] / 1000.0 if tl.done[i] >= 0 else np.nan
        return RunRecord(
            self.t,
            **cols,
            home=tl.home[i].copy(),
            climbed=climbed,
            start=float(tl.starts[i]),
            checks=checks,
        )


def _fly(task: Task, record: bool) -> tuple[_Flight, Mission]:
    mission = parse_mission(task.mission_text, task.mission_source)
    flight = _Flight(task, mission, record)
    flight.fly()
    return flight, mission


def fly_task(task: Task) -> list[dict[str, Any]]:
    """Fly the task's runs; one row of metrics per run, in the task's order."""
    flight, mission = _fly(task, record=False)
    return [_row(run, flight, i, mission)[0] for i, run in enumerate(task.runs)]


def fly_recorded(task: Task) -> tuple[dict[str, Any], RunRecord]:
    """Fly a task of one run: its row, and its flight."""
    if len(task.runs) != 1:
        raise ValueError("a recorded task has one run")
    flight, mission = _fly(task, record=True)
    row, checks = _row(task.runs[0], flight, 0, mission)
    return row, flight.record(0, checks)


def _row(
    run: Run, flight: _Flight, i: int, mission: Mission
) -> tuple[dict[str, Any], list[CheckResult]]:
    """Run i's row, and its checks."""
    row: dict[str, Any] = {"run": run.index, "seed": run.seed, **_flat(run.values)}
    segments = [(seg.name, seg.checks) for seg in mission.segments]
    if flight.timeline.failed[i]:
        row["passed"] = False
        timeout = takeoff_timeout(mission.height)
        row["failure"] = f"no take-off to the mission height within {timeout:g} s"  # as fly says
        row.update(max_error=np.nan, rms_error=np.nan, final_error=np.nan)
        for name, limits in segments:
            row.update({f"{name}.{check}": np.nan for check in limits.limits()})
        return row, []
    t, pos, ref = flight.series(i)
    checks = evaluate(t, pos, mission.path, segments, ref)
    horizontal = np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)
    row["passed"] = all(c.passed for c in checks)
    row["failure"] = ""
    row["max_error"] = float(horizontal.max())
    row["rms_error"] = float(np.sqrt(np.mean(horizontal**2)))
    row["final_error"] = float(np.linalg.norm(pos[-1] - ref[-1]))
    for c in checks:
        row[f"{c.segment}.{c.check}"] = c.value
    return row, checks


def _flat(values: dict[str, Any]) -> dict[str, Any]:
    """Vector values (a wind vector) as one column per component."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, list | tuple):
            out.update({f"{key}[{i}]": float(v) for i, v in enumerate(value)})
        else:
            out[key] = value
    return out
