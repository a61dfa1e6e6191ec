"""SITL regression: every shipped mission flown against the simulated vehicle in lockstep,
full model with wind and GPS noise on (fixed seeds), then the identified model; each must
pass all its checks, which are the paper's figures (Sec. V):

- altitude steps (Fig. 6): steady error < 0.5 m, delay < 7 s;
- ramps (Fig. 7): steady error < 0.5 m, overshoot < 15 %, delay < 3 s;
- rectangle and circle (Figs. 10, 11): trajectory error < 0.5 m;
- rectangle_fast and circle_fast, beyond the paper (0.9 m/s): the 3-D error < 0.5 m, the
  stop at the end included, with the gains their [params] set (the position integral off);
- figure_eight, a path through waypoints with rounded corners: trajectory error < 0.5 m.

And a one-run sweep of the rectangle and the circle flies what these flights fly: its checks
agree with theirs within `AGREEMENT` (docs/sweeps.md).
"""

import functools
import math
from pathlib import Path

import pytest

from groundstation.flight.result import Outcome
from groundstation.flight.session import open_session, sim_params
from groundstation.mission.runner import MissionRunner
from groundstation.mission.schema import load_mission
from groundstation.sweep import runner
from groundstation.sweep.flight import fly_task
from groundstation.sweep.spec import parse_sweep
from sim.params import EnvironmentParams, SensorParams, SimParams
from sim.server import ServerConfig

MISSIONS = sorted((Path(__file__).resolve().parents[2] / "missions").glob("*.toml"))


def fly(path: Path, model: str = "full", seed: int | None = None):
    mission = load_mission(path)
    sim = ServerConfig(
        seed=mission.vehicle.seed if seed is None else seed,
        model=model,
        params=sim_params(SimParams(), mission.vehicle.wind, mission.vehicle.gps_noise),
    )
    session = open_session(None, math.inf, sim=sim)
    try:
        return mission, MissionRunner(mission, session).run()
    finally:
        session.close()


@functools.cache
def flown(path: Path, model: str = "full"):
    """`fly(path, model)`, once a test run: the agreement test judges the same flights."""
    return fly(path, model)


def describe(result) -> str:
    return (
        "; ".join(
            f"{c.segment} {c.check} {c.value:.3f}/{c.limit:g}"
            for c in result.checks
            if not c.passed
        )
        or result.reason
    )


@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_mission_passes_on_the_full_model(path):
    mission, result = flown(path)
    assert result.outcome == Outcome.COMPLETED, result.reason
    assert result.checks or not any(s.checks.limits() for s in mission.segments)
    assert result.passed, describe(result)
    assert mission.vehicle.wind and mission.vehicle.gps_noise  # flown in the weather


@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_mission_passes_on_the_reduced_model(path):
    _, result = flown(path, "reduced")
    assert result.passed, describe(result)


AGREEMENT = {"m": 1e-5, "%": 1e-3, "s": 1e-9}
"""How close a sweep's run comes to `fly`, by the check's unit: the float32 of MAVLink's
fields on the way (1e-7 m measured); a delay, counted in samples, the same."""


@pytest.mark.parametrize("model", ["full", "reduced"])
@pytest.mark.parametrize("stem", ["rectangle", "circle"])
def test_a_one_run_sweep_flies_what_fly_flies(stem: str, model: str):
    path = next(p for p in MISSIONS if p.stem == stem)
    mission, result = flown(path, model)
    text = f'mission = "{path}"\nmodel = "{model}"\n[list]\n"vehicle.payload_mass" = [0.0]\n'
    (task,) = runner.tasks_of(parse_sweep(text, "one.toml"), 1)
    (row,) = fly_task(task)
    assert row["seed"] == mission.vehicle.seed and result.checks
    for c in result.checks:
        swept = row[f"{c.segment}.{c.check}"]
        assert abs(swept - c.value) <= AGREEMENT[c.unit], (c, swept)
    assert row["passed"] == result.passed


def test_a_seed_gives_the_same_flight():
    smoke = next(p for p in MISSIONS if p.stem == "smoke")
    _, a = fly(smoke, seed=3)
    _, b = fly(smoke, seed=3)
    assert [c.value for c in a.checks] == [c.value for c in b.checks]
    assert (a.positions == b.positions).all()
    _, c = fly(smoke, seed=4)
    assert [x.value for x in a.checks] != [x.value for x in c.checks]


def test_fast_mode_gives_the_result_of_a_paced_flight():
    # lockstep is an idealised radio: the same flight paced on the wall clock (here at 4x,
    # with the streamer's own thread and real UDP timing) must come out the same. In still
    # air with exact sensors (commands land at other instants in a paced flight, so with
    # wind and noise the segments would meet other gusts), only timing can differ.
    smoke = next(p for p in MISSIONS if p.stem == "smoke")
    mission = load_mission(smoke)
    quiet = SimParams(
        environment=EnvironmentParams(wind=False),
        sensors=SensorParams(imu_noise=False, baro_noise=False, mag_noise=False, gps_noise=False),
    )
    results = []
    for speed in (math.inf, 4.0):
        session = open_session(None, speed, sim=ServerConfig(seed=5, params=quiet))
        try:
            results.append(MissionRunner(mission, session).run())
        finally:
            session.close()
    fast, paced = results
    assert paced.passed and fast.passed
    for a, b in zip(fast.checks, paced.checks, strict=True):
        tolerance = {"m": 0.03, "%": 1.5, "s": 0.15}[a.unit]
        assert abs(a.value - b.value) < tolerance, (a, b)
