"""What the bridge commands when it flies: the paper's outer loops, the simulated vehicle's
cascade kernel (`sim.control.cascade`: position PID, speed PID, altitude sliding mode, land
detector), run on the bridge's estimate once per serial cycle, and their output as the
LLP's sticks (`bridge.sticks`).

The collective U1 [N] becomes thrust counts through the model's maximum thrust and the
thrust per count learned in flight (`bridge.hover`), which also doubts the land detector's
verdict in the air and says when the vehicle cannot be flown on it (`fault`). Whether the
bridge flies at all is the backend's (`bridge.backend`).
"""

from __future__ import annotations

import numpy as np

from asctec import units
from asctec.packets import CtrlInput
from bridge.check_file import VehicleCheck
from bridge.estimator import BridgeEstimator
from bridge.hover import HoverLearning, ThrustRatio
from bridge.sticks import Sticks, low_thrust_yaw_limit
from common.param_schema import to_record
from sim.control.cascade import CTRL_DTYPE, cascade_reset, cascade_update, thrust_max
from sim.estimator import EST_DTYPE
from sim.jit import kernel_records
from sim.params import SimParams
from sim.setpoint import as_setpoint, empty_setpoint

__all__ = ["OuterLoops"]


class OuterLoops:
    """The cascade's record, gains and setpoint for one vehicle, its hover estimate, and
    its sticks; `check`: what the props-off check measured (None: not measured)."""

    def __init__(self, params: SimParams, axes: units.Axes, check: VehicleCheck | None) -> None:
        self.ctrl = np.zeros(1, CTRL_DTYPE)
        self.ctrl[0]["landed"] = 1.0
        self.est = np.zeros(1, EST_DTYPE)
        self.setpoint = empty_setpoint()
        self.update_params(params)
        self.sticks = Sticks(axes, low_thrust_yaw_limit(check), check.stick_scale if check else 1.0)
        ratio = 1.0
        if check and check.hover_thrust:
            ratio = self.hover_counts() / check.hover_thrust
        self.hover = HoverLearning(ThrustRatio(self.weight, ratio))
        self.hover_reference = check.hover_thrust if check and check.hover_thrust else None
        """Thrust counts of a hover measured by the props-off check (None: the model's)."""
        self.fault: str | None = None
        """Why this vehicle cannot be flown on the hover estimate (`HoverLearning.fault`)."""

    def update_params(self, params: SimParams) -> None:
        """New gains and limits from the parameter table."""
        self.gravity = params.environment.gravity
        self._cg = kernel_records(to_record(params.controller))
        self._vp = kernel_records(to_record(params.vehicle))
        self.u1_max = float(thrust_max(self._vp[0]))
        """The collective [N] at full thrust counts, by the model."""
        v = params.vehicle
        self.mass = v.mass + v.payload_mass
        self.weight = self.mass * params.environment.gravity
        """The hover thrust [N] by the model."""

    def hover_counts(self) -> float:
        """Thrust counts of a hover by the model."""
        return self.weight / self.u1_max * units.THRUST_MAX

    @property
    def ratio(self) -> float:
        """Thrust per count against the model's (estimated in flight)."""
        return self.hover.ratio.value

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Fly to a `sim.setpoint` record from the next cycle on."""
        self.setpoint[0] = as_setpoint(sp)

    def take_estimate(self, est: BridgeEstimator, armed: bool) -> None:
        """The bridge's estimate into the cascade's record; `armed`: the motors turn."""
        e = self.est[0]
        e["q"], e["euler"], e["omega"] = est.q, est.euler, est.omega
        e["pos"], e["vel"] = est.pos, est.vel
        self.ctrl[0]["armed"] = 1.0 if armed else 0.0

    def start(self, yaw: float, ground: float, landed: bool) -> None:
        """The cascade from rest at heading `yaw`, on motors the bridge now flies from the
        height `ground` [m, the estimator's z] up, `landed` or in the air."""
        c = self.ctrl[0]
        cascade_reset(c, yaw)
        c["landed"] = 1.0 if landed else 0.0
        c["land_timer"] = 0.0
        self.hover.ground = ground
        self.hover.watch_from_rest()
        self.fault = None

    def step(self, est: BridgeEstimator, last_thrust: float, dt: float) -> None:
        """The cascade on a new sample `dt` after the last, the land detector's verdict
        doubted in the air; `last_thrust` [counts] flew the vehicle meanwhile."""
        c = self.ctrl[0]
        cascade_update(c, self.setpoint[0], self.est[0], self._cg[0], self._vp[0], self.gravity, dt)
        height, climb = float(est.pos[2]), float(est.vel[2])
        if self.hover.landing_doubted(bool(c["landed"]), bool(c["contact"]), height, climb, dt):
            c["landed"] = 0.0
            c["land_timer"] = 0.0
        if not c["landed"]:
            self.learn(last_thrust, est, dt)
            if self.hover.airborne(height):
                hover = self.hover_reference or self.hover_counts()
                along = float(est.specific_force[2]) / units.G
                self.fault = self.fault or self.hover.fault(last_thrust, hover, climb, along, dt)

    def learn(self, counts: float, est: BridgeEstimator, dt: float | None) -> None:
        """`counts` of thrust flew the vehicle for `dt`: a sample for the hover estimate."""
        modelled = counts / units.THRUST_MAX * self.u1_max  # what they give by the model
        given = self.mass * float(est.specific_force[2])
        self.hover.learn(modelled, given, self.weight, float(est.pos[2]), dt)

    def thrust_counts(self) -> float:
        """The cascade's collective in thrust counts, through the hover estimate."""
        return float(self.ctrl[0]["thrust"]) / (self.ratio * self.u1_max) * units.THRUST_MAX

    def command(self, yaw: float, counts: float, dt: float) -> CtrlInput:
        """The cascade's attitude at heading `yaw`, with `counts` of thrust, as a
        CTRL_INPUT; `dt` since the last sample."""
        kind = int(self.setpoint[0]["kind"])
        roll, pitch, yaw_rate = self.sticks.attitude(self.ctrl[0], self._cg[0], yaw, kind, dt)
        return self.sticks.command(roll, pitch, yaw_rate, counts)
