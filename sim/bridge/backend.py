"""The real Hummingbird as a `VehicleBackend`: the paper's outer loops on the bridge, the
LLP's attitude and rate loops on the vehicle.

Each serial cycle (at the rate `PollSchedule` chose for the baud) the bridge polls
(`poll()`) and, as soon as the IMU reply is in (`control()`), updates its estimate, runs
the same cascade kernel as the simulated vehicle (`sim.control.cascade`: position PID,
speed PID, altitude sliding mode, land detector) on the setpoint the endpoint gave, and
sends the result as a CTRL_INPUT: roll and pitch as tilt sticks, the heading hold as a
yaw-rate stick kept below the motor gesture (|yaw| <= `YAW_LIMIT`), the collective as
thrust counts. A body-rates setpoint (SET_ATTITUDE_TARGET with rates) is integrated into
an attitude, since the LLP's sticks are attitude.

Arming and disarming are the stick gesture (minimum thrust, full yaw), held until LL_STATUS
shows the motors changed, at most `GESTURE_MAX` seconds, then a neutral command. A start
that does nothing is given up (`take_refusal` tells the endpoint, which disarms); a stop
(a kill) keeps the thrust at zero and repeats the gesture until the motors stop. Motors
the bridge did not start (a bridge restarted in flight) are left to the R/C. When the
serial link is lost every command has its ctrl bits clear, so the safety pilot's R/C has
the vehicle; it is reported as not ready (no estimate) until the link is back.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from common.asctec import units
from common.asctec.gesture import Gesture, gesture_yaw
from common.asctec.packets import (
    CTRL_ALL,
    CTRL_THRUST,
    CTRL_YAW,
    CtrlInput,
    GpsData,
    ImuCalcData,
    LLStatus,
)
from common.asctec.protocol import encode_ctrl_input, encode_poll
from common.param_schema import to_record
from sim.battery import BatteryState, charge_from_voltage
from sim.bridge.estimator import BridgeEstimator
from sim.bridge.llp_link import LlpLink
from sim.bridge.schedule import FixTracker, PollSchedule
from sim.control.cascade import CTRL_DTYPE, cascade_update, thrust_max
from sim.estimator import EST_DTYPE
from sim.mavlink.vehicle_backend import VehicleState
from sim.params import SimParams
from sim.rotation import wrap_pi
from sim.setpoint import KIND_RATES, as_setpoint, empty_setpoint

__all__ = ["BridgeBackend"]

log = logging.getLogger("hummingbird.bridge")

YAW_LIMIT = 1700
"""Largest yaw stick in flight: well below the motor start/stop gesture (ETH clamps here)."""
GESTURE_MAX = 1.5
GESTURE_RETRY = 2.0
NEUTRAL_AFTER = 0.2
STATUS_STALE = 1.5


class BridgeBackend:
    """The vehicle on the other end of an `LlpLink`; `poll()` then `control()` once per
    serial cycle. Computing the command on a fresh IMU sample matters: at 57600 baud the
    reply takes most of a 25 ms cycle, and a command computed on a sample that is sometimes
    new and sometimes not makes the speed loop's derivative ring at the cycle rate."""

    def __init__(
        self,
        link: LlpLink,
        schedule: PollSchedule,
        params: SimParams,
        axes: units.Axes = "ned",
        gesture: Gesture = "sdk",
        origin: tuple[float, float, float] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.link = link
        self.schedule = schedule
        self.axes = axes
        self.gesture = gesture
        self.clock = clock
        self._t0 = clock()
        self.estimator = BridgeEstimator(axes, params.estimator, origin)
        self.ctrl = np.zeros(1, CTRL_DTYPE)
        self.ctrl[0]["landed"] = 1.0
        self.est = np.zeros(1, EST_DTYPE)
        self.setpoint = empty_setpoint()
        self.update_params(params)
        self.cycles = 0
        self.last_command = CtrlInput()
        self._want_motors: bool | None = None  # a gesture under way: motors on or off
        self._armed_wanted = False  # the endpoint wants the motors on
        self._stopping = False  # disarmed (killed): thrust zero until off
        self._refusal: str | None = None
        self._gesture_start = 0.0
        self._neutral_until = -math.inf
        self.problem: str | None = None  # the last thing that went wrong, once
        self._gps_seen: float | None = None
        self._rates_att = np.zeros(2)  # attitude a body-rates setpoint has reached
        self.fixes = FixTracker(1.0 / schedule.rate)

    # -- the VehicleBackend protocol -----------------------------------------------------

    @property
    def time(self) -> float:
        """Seconds since the bridge started."""
        return self.clock() - self._t0

    def update_params(self, params: SimParams) -> None:
        """New gains and limits from the parameter table."""
        self.params = params
        self._cg = to_record(params.controller).view(np.ndarray)
        self._vp = to_record(params.vehicle).view(np.ndarray)
        self._u1_max = float(thrust_max(self._vp[0]))

    def arm(self) -> None:
        """Start the motors with the stick gesture (once per request: the endpoint asks
        again every tick until the motors turn)."""
        if self._armed_wanted:
            return
        self._armed_wanted, self._stopping = True, False
        if not self.motors_on:
            self._start_gesture(True)

    def disarm(self) -> None:
        """Stop the motors: thrust to zero at once, and the stop gesture (in the air, a
        kill). Until LL_STATUS shows them stopped, the thrust stays at zero."""
        self._armed_wanted = False
        if not self._stopping and (self.motors_on or self._want_motors):
            self._stopping = True
            self._start_gesture(False)

    def take_refusal(self) -> str | None:
        """Why the last arm request came to nothing (once), or None."""
        why, self._refusal = self._refusal, None
        return why

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Fly to a `sim.setpoint` record from the next cycle on."""
        self.setpoint[0] = as_setpoint(sp)

    def state(self) -> VehicleState:
        """The vehicle as the bridge sees it."""
        e, c = self.estimator, self.ctrl[0]
        status = self.link.latest(LLStatus)
        volts = status[1].battery_voltage_1 * 1e-3 if status else 0.0
        cells = self.params.battery.cells
        battery = BatteryState(
            volts, 0.0, charge_from_voltage(volts / cells) if volts else 0.0, 0.0
        )
        ready = not self.link.lost and e.initialized and e.heading_ok and e.gps.fix_type >= 3
        motors = self.motors_on
        return VehicleState(
            time=self.time,
            pos_enu=e.pos.copy(),
            vel_enu=e.vel.copy(),
            q_enu_flu=e.q.copy(),
            euler_enu=e.euler,
            omega_flu=e.omega.copy(),
            baro_height=e.baro_height,
            gps=e.gps,
            battery=battery,
            armed=motors,
            landed=bool(c["landed"]) or not motors,
            estimator_ok=ready,
            thrust=float(c["thrust"]) / self._u1_max,
            vel_sp_enu=c["vel_sp"].copy(),
            att_sp_enu=tuple(c["att_sp"].tolist()),
            link_errors=self.link.errors,
        )

    # -- what the LLP says ----------------------------------------------------------------

    @property
    def motors_on(self) -> bool:
        """LL_STATUS says the motors turn (False when it is stale)."""
        status = self.link.latest(LLStatus)
        return bool(status and status[1].motors_on and self.clock() - status[0] < STATUS_STALE)

    # -- the cycle ------------------------------------------------------------------------

    def poll(self) -> None:
        """The first half of a serial cycle: ask for this cycle's packets."""
        self.link.imu_fresh.clear()
        gesture = self._want_motors is not None
        gps = self.fixes.wanted(self.clock())
        self.link.write(encode_poll(self.schedule.mask(self.cycles, gps, gesture)), "p")
        self.cycles += 1

    def control(self) -> CtrlInput:
        """The second half, once the IMU reply is in (or the cycle is nearly over):
        estimate, control, command. Returns the command sent."""
        lost = self.link.check_health()
        gps = self.link.latest(GpsData)
        if gps is not None and gps[0] != self._gps_seen:
            self._gps_seen = gps[0]
            self.fixes.seen(gps[1])
            self.estimator.take_fix(gps[1])
        imu = self.link.latest(ImuCalcData)
        dt = None  # no new sample
        if imu is not None and imu[0] != self.estimator.imu_time:
            nominal = 1.0 / self.schedule.rate
            dt = min(max(self.estimator.take_imu(*imu), 0.5 * nominal), 3.0 * nominal)
        cmd = self._command(lost, dt)
        self.link.write(encode_ctrl_input(cmd), "di")
        self.last_command = cmd
        return cmd

    def cycle(self) -> CtrlInput:
        """A whole cycle without waiting for the reply (before the endpoint is up)."""
        self.poll()
        return self.control()

    def _start_gesture(self, on: bool) -> None:
        self._want_motors = on
        self._gesture_start = self.clock()
        log.info("motors %s: stick gesture", "start" if on else "stop")

    def _gesture_command(self) -> CtrlInput | None:
        """The gesture, or the neutral command after it, while one is under way."""
        now = self.clock()
        if self._want_motors is not None:
            if self.motors_on == self._want_motors:
                self._want_motors = None
                self._neutral_until = now + NEUTRAL_AFTER
            elif now - self._gesture_start > GESTURE_MAX:
                what = "start" if self._want_motors else "stop"
                self.problem = (
                    f"the motors did not {what} within {GESTURE_MAX:g} s of the "
                    "stick gesture: is the serial switch on?"
                )
                log.warning("%s", self.problem)
                if self._want_motors:
                    self._armed_wanted = False
                    self._refusal = self.problem
                self._want_motors = None
                self._neutral_until = now + NEUTRAL_AFTER
            else:
                return CtrlInput.make(
                    0, 0, gesture_yaw(self.gesture, self._want_motors), 0, CTRL_YAW | CTRL_THRUST
                )
        if now < self._neutral_until:
            return CtrlInput.make(0, 0, 0, 0, CTRL_YAW | CTRL_THRUST)
        return None

    def _command(self, lost: bool, dt: float | None) -> CtrlInput:
        """The command of this cycle; `dt`: the time since the last IMU sample, None when
        no new one came."""
        c, e = self.ctrl[0], self.est[0]
        est = self.estimator
        e["q"], e["euler"], e["omega"] = est.q, est.euler, est.omega
        e["pos"], e["vel"] = est.pos, est.vel
        motors = self.motors_on and not lost
        c["armed"] = 1.0 if motors else 0.0
        if lost:
            self._want_motors = None
            return CtrlInput.make(0, 0, 0, 0, 0)  # hands off: the R/C has it
        gesture = self._gesture_command()
        if gesture is not None:
            return gesture
        if not motors:
            self._stopping = False
        elif self._stopping:  # killed, the motors still turn
            if self.clock() - self._gesture_start > GESTURE_RETRY:
                self._start_gesture(False)
            return CtrlInput.make(0, 0, 0, 0, CTRL_YAW | CTRL_THRUST)
        elif not self._armed_wanted:
            # motors on that the bridge did not start (it was restarted in flight, or the
            # R/C started them): hands off
            return CtrlInput.make(0, 0, 0, 0, 0)
        if dt is None:
            if motors and self.last_command.ctrl == CTRL_ALL:
                return self.last_command  # no new sample: the loops wait for one
            dt = 0.0
        else:
            cascade_update(
                c,
                self.setpoint[0],
                e,
                self._cg[0],
                self._vp[0],
                self.params.environment.gravity,
                dt,
            )
        if not motors:
            return CtrlInput.make(0, 0, 0, 0, 0)
        roll, pitch, yaw_sp = (float(v) for v in c["att_sp"])
        yaw_rate = self._cg[0]["yaw_p"] * wrap_pi(yaw_sp - est.euler[2])
        if self.setpoint[0]["kind"] == KIND_RATES:
            # the LLP takes an attitude: body rates are integrated into one (small angles)
            tilt = math.radians(self._cg[0]["tilt_max_deg"])
            self._rates_att = np.clip(self._rates_att + c["rate_sp"][:2] * dt, -tilt, tilt)
            roll, pitch = (float(v) for v in self._rates_att)
            yaw_rate = float(c["rate_sp"][2])
        else:
            self._rates_att = np.array([roll, pitch])
        pitch_stick, roll_stick = units.sticks_from_tilt(roll, pitch, self.axes)
        yaw_stick = units.yaw_rate_to_stick(yaw_rate, self.axes, YAW_LIMIT)
        thrust = round(float(c["thrust"]) / self._u1_max * units.THRUST_MAX)
        thrust = max(0, min(units.THRUST_MAX, thrust))
        return CtrlInput.make(pitch_stick, roll_stick, yaw_stick, thrust, CTRL_ALL)
