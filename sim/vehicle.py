"""One simulated AscTec Hummingbird: its arrays, its noise streams, and stepping them.

`SimVehicle` owns every array the 1 kHz kernel (`sim.step.run_steps`) works on, the one row
(and one tile) of a `sim.step.StepArrays`, and exposes what a caller needs: arm and disarm, a
setpoint, stepping by n control steps, the estimate (what the vehicle believes; what MAVLink
reports) and the truth (for tests and analysis), and parameter changes in flight. It has no
clock: time is the step count times `DT`; pacing to the wall clock is `sim.clock`'s job. Who
uses it: the MAVLink vehicle endpoint, the offline harness `sim.offline`, tests and benchmarks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

from common.param_schema import record_dtype, to_record
from sim.control.cascade import thrust_max
from sim.dynamics.integrate import LANES, ROTOR_CMD, TILE_ROWS, WIND_W
from sim.dynamics.rigid_body import NX, OMEGA, ON_GROUND, POS, QUAT, ROTOR, VEL
from sim.jit import Record, cache_ready, entry_point, kernel_records
from sim.noise import STREAMS, NoiseStream
from sim.params import SimParams
from sim.reduced import DELAY_LEN, NR, R_ATT, R_GROUND, R_POS, ReducedParams
from sim.rotation import euler_from_quat, quat_from_euler
from sim.sensors.delay import history_fill
from sim.setpoint import empty_setpoint, setpoint_bytes
from sim.step import STATE_DTYPE, StepArrays, run_steps

__all__ = ["DT", "SimVehicle", "TrueState", "compile_kernels"]

DT = 0.001
"""Control step [s]: every onboard loop runs at 1 kHz (paper Sec. V)."""

Model = Literal["full", "reduced"]


@dataclass(frozen=True)
class TrueState:
    """The vehicle's true state at one instant (world ENU, body FLU, SI)."""

    time: float
    pos_W: np.ndarray
    vel_W: np.ndarray
    q_WB: np.ndarray
    euler: tuple[float, float, float]
    omega_B: np.ndarray
    rotor_speed: np.ndarray
    on_ground: bool


class SimVehicle:
    """A simulated Hummingbird with the paper's onboard loops, stepped in 1 ms lockstep.

    Parameters
    ----------
    params : the vehicle, sensors, environment, controller and estimator parameters.
    seed : seeds every random stream (sensors, wind); the same seed and parameters give
        bit-identical runs.
    model : "full" (rigid body, motors, drag, sensors, estimator) or "reduced" (the identified
        transfer functions of eqs. 12 and 14, the paper's Fig. 4 loop).
    position, yaw : where it starts [m, world ENU] and its heading [rad].
    airborne : start hovering (rotors at hover speed, armed, not landed) instead of resting
        on the ground, disarmed.
    """

    def __init__(
        self,
        params: SimParams | None = None,
        *,
        seed: int = 0,
        model: Model = "full",
        position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
        airborne: bool = False,
        reduced_params: ReducedParams | None = None,
    ) -> None:
        if model not in ("full", "reduced"):
            raise ValueError(f"model must be 'full' or 'reduced', not {model!r}")
        self.params = params or SimParams()
        self.model: Model = model
        self._reduced = model == "reduced"
        self.seed = int(seed)
        self.reduced_params = reduced_params or ReducedParams()
        self.step_index = 0
        sens = self.params.sensors
        env = self.params.environment
        on = {
            "imu": sens.imu_noise,
            "baro": sens.baro_noise,
            "mag": sens.mag_noise,
            "gps": sens.gps_noise,
            "wind": env.wind,
        }
        streams = {name: NoiseStream(name, seed, on[name]) for name in STREAMS}
        bias = streams["imu"].initial(6)  # before the kernel takes the streams over
        self.arrays = StepArrays(
            x=np.zeros((1, TILE_ROWS * LANES)),
            state=kernel_records(np.zeros(1, STATE_DTYPE)),
            setpoint=kernel_records(empty_setpoint()),
            rstate=np.zeros((1, NR)),
            rdelay=np.zeros((1, DELAY_LEN, 2)),
            params=self._param_records(),
        )
        """The kernel's arrays, this vehicle their one row (and the first lane of one tile)."""
        self._kernel_arrays = tuple(self.arrays)
        a = self.arrays  # the row's own arrays, views (`update_params` replaces only `params`)
        self._rows = a.x[0].reshape(TILE_ROWS, LANES)[:, 0]
        """The vehicle's rows of its tile: the state, then the physics' inputs."""
        self.x, self.rstate = self._rows[:NX], a.rstate[0]
        self.sensors, self.est, self.ctrl = (a.state[f] for f in ("sensors", "est", "ctrl"))
        self.setpoint = a.setpoint
        self._setpoint_bytes = self.setpoint.data.cast("B")
        a.state[0]["noise"]["state"] = [streams[name].kernel_state() for name in STREAMS]
        if env.wind:
            self._rows[WIND_W : WIND_W + 3] = env.wind_mean
        self.sensors[0]["gyro_bias"] = bias[:3] * sens.gyro_bias_std
        self.sensors[0]["accel_bias"] = bias[3:] * sens.accel_bias_std
        self._place(np.asarray(position, dtype=float), float(yaw), airborne)

    # -- set-up -------------------------------------------------------------------------

    def _param_records(self) -> np.ndarray:
        """The parameters' records, one record of them by the sections' names."""
        p = self.params
        sections = {
            "vehicle": p.vehicle,
            "sensors": p.sensors,
            "environment": p.environment,
            "controller": p.controller,
            "estimator": p.estimator,
            "reduced": self.reduced_params,
        }
        dtype = [(name, record_dtype(type(obj))) for name, obj in sections.items()]
        records = np.zeros(1, np.dtype(dtype, align=True))
        for name, obj in sections.items():
            records[0][name] = to_record(obj)[0]
        return kernel_records(records)

    def _place(self, pos: np.ndarray, yaw: float, airborne: bool) -> None:
        x = self.x
        x[POS : POS + 3] = pos
        x[QUAT : QUAT + 4] = quat_from_euler(0.0, 0.0, yaw)
        vp = self.params.vehicle
        c = self.ctrl[0]
        c["yaw_hold"] = yaw
        if airborne:
            hover = math.sqrt(vp.total_mass * self.params.environment.gravity / 4 / vp.k_thrust)
            x[ROTOR : ROTOR + 4] = hover
            x[ON_GROUND] = 0.0
            c["armed"] = 1.0
            c["landed"] = 0.0
        else:
            if pos[2] != 0.0:
                raise ValueError("a vehicle on the ground starts at height 0")
            x[ON_GROUND] = 1.0
            c["landed"] = 1.0
        self.est[0]["q"] = quat_from_euler(0.0, 0.0, yaw)  # until the first readings
        r = self.rstate
        r[R_POS : R_POS + 3] = pos
        r[R_GROUND] = 0.0 if airborne else 1.0
        r[R_ATT + 2] = yaw
        history_fill(self.sensors[0], x)
        if self.model == "reduced":
            e = self.est[0]
            e["pos"] = pos
            e["euler"] = (0.0, 0.0, yaw)
            e["q"] = quat_from_euler(0.0, 0.0, yaw)
            e["initialized"] = 1.0

    def update_params(self, params: SimParams) -> None:
        """Take new parameters in flight (gains, limits, even the airframe), keeping the state.

        A parameter that switches a noise stream on or off takes effect on the next vehicle.
        """
        self.params = params
        self.arrays = self.arrays._replace(params=self._param_records())
        self._kernel_arrays = tuple(self.arrays)

    # -- commands -----------------------------------------------------------------------

    def arm(self) -> None:
        """Enable the motors (they idle until a setpoint asks to climb)."""
        self.ctrl[0]["armed"] = 1.0

    def disarm(self) -> None:
        """Stop the motors at once, wherever the vehicle is (a kill)."""
        self.ctrl[0]["armed"] = 0.0

    @property
    def armed(self) -> bool:
        """Motors enabled."""
        return bool(self.ctrl[0]["armed"])

    @property
    def landed(self) -> bool:
        """The onboard land detector says the vehicle is on the ground."""
        return bool(self.ctrl[0]["landed"])

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Use setpoint `sp` (a `sim.setpoint` record array) from the next step on."""
        self._setpoint_bytes[:] = setpoint_bytes(sp)

    # -- stepping -----------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time [s] since the vehicle was created."""
        return self.step_index * DT

    @cached_property
    def _run_steps(self) -> Callable[..., int]:
        """`run_steps` compiled for this vehicle's arguments, called with no dispatch."""
        return entry_point(run_steps, 0, 0, DT, False, self._kernel_arrays, 0)

    def step(self, n: int = 1) -> None:
        """Advance `n` control steps (n ms)."""
        # at 50 Hz the Python around the kernel costs as much as a third of its work: nothing
        # here that can be done once, not even a call of a method of its own
        if n > 0:
            self.step_index = self._run_steps(
                n, self.step_index, DT, self._reduced, self._kernel_arrays, 0
            )

    def warm_up(self) -> None:
        """Compile (first run) or load the kernels now rather than at the first step."""
        self._run_steps(0, self.step_index, DT, self._reduced, self._kernel_arrays, 0)

    # -- what the vehicle believes, and the truth ---------------------------------------

    @property
    def estimate(self) -> Record:
        """The onboard estimate record (pos, vel, q, euler, omega, ...), world ENU."""
        return self.est[0]

    @property
    def controller(self) -> Record:
        """The cascade's record (setpoints in use, outputs, land detector)."""
        return self.ctrl[0]

    def truth(self) -> TrueState:
        """The true state now (copies)."""
        if self.model == "reduced":
            e = self.est[0]
            return TrueState(
                self.time,
                e["pos"].copy(),
                e["vel"].copy(),
                e["q"].copy(),
                (float(e["euler"][0]), float(e["euler"][1]), float(e["euler"][2])),
                e["omega"].copy(),
                np.zeros(4),
                bool(self.rstate[R_GROUND]),
            )
        x = self.x
        q = x[QUAT : QUAT + 4].copy()
        return TrueState(
            self.time,
            x[POS : POS + 3].copy(),
            x[VEL : VEL + 3].copy(),
            q,
            euler_from_quat(q),
            x[OMEGA : OMEGA + 3].copy(),
            x[ROTOR : ROTOR + 4].copy(),
            bool(x[ON_GROUND]),
        )

    @property
    def rotor_cmd(self) -> np.ndarray:
        """The rotor speed commands the mixer held over the last step [rad/s] (a view)."""
        return self._rows[ROTOR_CMD : ROTOR_CMD + 4]

    @property
    def thrust_max(self) -> float:
        """Largest collective thrust [N]."""
        return float(thrust_max(self.arrays.params[0]["vehicle"]))


def compile_kernels(say: Callable[[str], None]) -> None:
    """Compile the 1 kHz loop now if the disk cache lacks it (the first run after an install
    or an update), telling the user through `say` what is happening and how long it took."""
    if cache_ready():
        return
    say(
        "compiling the simulator (first run after an install or an update: about 30 s, "
        "once; later runs load it from the cache)..."
    )
    from sim.batch import VehicleBatch  # noqa: PLC0415 (it imports this module)

    start = time.monotonic()
    SimVehicle().warm_up()
    VehicleBatch([SimVehicle()]).step(1)  # the sweeps' kernel
    say(f"compiled in {time.monotonic() - start:.0f} s")
