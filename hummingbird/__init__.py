"""The Python API (docs/api.md): the simulated Hummingbird flown offline, alone or in batches;
setpoints and trajectories; mission files and their checks; flight logs; the fits of the
paper's models. One import, stable names:

    import hummingbird as hb

    vehicle = hb.SimVehicle(hb.SimParams(), seed=1, position=(0, 0, 3), airborne=True)
    circle = hb.Circle((0, 0, 3), radius=2.0, period=15.0)
    record = hb.fly(vehicle, hb.follow(circle), circle.duration)

Every name here keeps its meaning from version to version (a change is said in
CHANGELOG.md); where each one lives is the implementation's business and may move.
Importing this loads the simulator (numba, its compiled kernels from the cache) and the
analysis (scipy).
"""

from groundstation.analysis.flight_data import FlightData, LogError, Series, load_flight
from groundstation.analysis.identification import (
    FopdtFit,
    RateFit,
    fit_fopdt,
    fit_rate_subsystem,
    simulate_fopdt,
)
from groundstation.mission.checks import CheckResult, evaluate
from groundstation.mission.schema import Mission, MissionError, load_mission
from groundstation.trajectories import (
    AltitudeStep,
    Circle,
    Excite,
    GoTo,
    Hover,
    Path,
    Rectangle,
    Setpoint,
    Trajectory,
    TrajectoryError,
    Waypoints,
)
from hummingbird.follow import follow
from sim.batch import VehicleBatch
from sim.offline import FlightRecord, fly
from sim.params import SimParams
from sim.reduced import ReducedParams
from sim.setpoint import attitude_setpoint, local_setpoint, rates_setpoint
from sim.vehicle import DT, SimVehicle, TrueState

__all__ = [
    "DT",
    "AltitudeStep",
    "CheckResult",
    "Circle",
    "Excite",
    "FlightData",
    "FlightRecord",
    "FopdtFit",
    "GoTo",
    "Hover",
    "LogError",
    "Mission",
    "MissionError",
    "Path",
    "RateFit",
    "Rectangle",
    "ReducedParams",
    "Series",
    "Setpoint",
    "SimParams",
    "SimVehicle",
    "Trajectory",
    "TrajectoryError",
    "TrueState",
    "VehicleBatch",
    "Waypoints",
    "attitude_setpoint",
    "evaluate",
    "fit_fopdt",
    "fit_rate_subsystem",
    "fly",
    "follow",
    "load_flight",
    "load_mission",
    "local_setpoint",
    "rates_setpoint",
    "simulate_fopdt",
]
