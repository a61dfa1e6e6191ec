"""The real Hummingbird as a `VehicleBackend`: the serial cycle that reads the LLP and
commands it, with the paper's outer loops on the bridge and the LLP's attitude and rate
loops on the vehicle.

Each serial cycle (at the rate `PollSchedule` chose for the baud) the bridge polls
(`poll()`) and, as soon as the IMU reply is in (`control()`), updates its estimate and
commands: the outer loops' CTRL_INPUT (`bridge.outer_loops`) when it flies the vehicle, the
motor switch's gesture (`bridge.motor_switch`) while it starts or stops the motors, hands
off (every ctrl bit clear) otherwise.

Who flies is `bridge.ownership`'s: the bridge commands only motors it started or took over
(a forced arm with `allow_takeover`, ramping from the pilot's throttle); motors the R/C
started are the pilot's, reported as not landed. It lets go to the R/C (the endpoint is
told by `take_release` and disarms without a kill; a new arm is needed) when the serial
link is lost, LL_STATUS (`bridge.llp_status`) shows the serial switch off, another flight
mode or an emergency, IMU frames stop, the motors stop under it, or its loop stalls
(`hands_off`). What an arm needs is `bridge.safety`'s.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from asctec import units
from asctec.gesture import Gesture
from asctec.packets import CTRL_ALL, CtrlInput, GpsData, ImuCalcData, RcData
from asctec.protocol import encode_ctrl_input, encode_poll
from autopilot.vehicle_backend import VehicleState
from bridge.estimator import BridgeEstimator
from bridge.hover import BOUNDS, at_rest_problem
from bridge.kernels import kernels_ready
from bridge.llp_link import LlpLink
from bridge.llp_mode import IMU_SENSORS
from bridge.llp_status import STATUS_STALE, LlpStatus
from bridge.motor_switch import STATUS_LAG, MotorSwitch
from bridge.outer_loops import OuterLoops
from bridge.ownership import Event, Owner, Ownership
from bridge.param_file import ParamFile
from bridge.safety import BridgeSafety
from bridge.schedule import FixTracker, PollSchedule
from common.mavlink.dialect import Severity
from sim.battery import BatteryState, charge_from_voltage
from sim.params import SimParams

__all__ = ["BridgeBackend"]

log = logging.getLogger("hummingbird.bridge")

IMU_STALE = 0.25
"""Seconds without IMU_CALCDATA after which the bridge lets go (other frames may still come)."""
TAKEOVER_RAMP = 1.0
"""Seconds over which a take-over blends the pilot's throttle into the cascade's."""
HANDS_OFF = CtrlInput.make(0, 0, 0, 0, 0)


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
        safety: BridgeSafety | None = None,
        param_file: ParamFile | None = None,
    ) -> None:
        self.link = link
        self.schedule = schedule
        self.axes = axes
        self.clock = clock
        self.safety = safety or BridgeSafety()
        self.param_file = param_file
        """Where every change of the parameters is kept (None: in memory only)."""
        self._t0 = clock()
        self.estimator = BridgeEstimator(axes, params.estimator, origin)
        check = self.safety.check.vehicle if self.safety.check else None
        self.params = params
        self.loops = OuterLoops(params, axes, check)
        self.switch = MotorSwitch(gesture, clock, check.status_lag if check else STATUS_LAG)
        self.status = LlpStatus(link, clock)
        self.ownership = Ownership()
        self.cycles = 0
        self.last_command = CtrlInput()
        self._notices: list[tuple[Severity, str]] = []
        self._lock = threading.Lock()
        self._last_motors = False  # what the last fresh LL_STATUS said
        self._switch_problem: str | None = None
        self._gps_seen: float | None = None
        self.fixes = FixTracker(1.0 / schedule.rate)
        self.last_write = -math.inf  # clock time of the last CTRL_INPUT written

    # -- the VehicleBackend protocol -----------------------------------------------------

    @property
    def time(self) -> float:
        """Seconds since the bridge started."""
        return self.clock() - self._t0

    def update_params(self, params: SimParams) -> None:
        """New gains and limits from the parameter table: the outer loops' and the
        estimator's, kept in the parameter file."""
        self.params = params
        self.loops.update_params(params)
        self.estimator.gains = params.estimator
        if self.param_file is not None:
            try:
                self.param_file.save(params)
            except OSError as exc:
                self.notice(Severity.WARNING, f"Parameters not saved: {exc.strerror or exc}")

    def arm(self) -> None:
        """Start the motors with the stick gesture, or take over motors the R/C started
        (once per request: the endpoint asks again every tick until the motors turn)."""
        if self.ownership.ours:
            return
        take_over = self.motors_on
        why = self.arm_problem()
        if why is None and take_over:
            why = self.safety.takeover_problem(self.estimator.position_ok(self.clock()))
        if why is not None:
            self.ownership.update(Event.TAKE_OVER if take_over else Event.START, problem=why)
            return
        if self.safety.unchecked:
            self.notice(Severity.WARNING, "Arming WITHOUT a props-off check of this vehicle")
        if take_over:
            self._take_over()
        elif self.ownership.update(Event.START):
            self.switch.start()

    def disarm(self) -> None:
        """Stop the motors: thrust to zero at once, and the stop gesture (in the air, a
        kill). Until LL_STATUS shows them stopped, the thrust stays at zero."""
        self.ownership.update(Event.DISARM)
        if self.switch.busy or self.status.motors() is True or self._last_motors:
            self.switch.stop()

    def release(self) -> None:
        """Hand the vehicle to the R/C pilot: every ctrl bit clear from the next command."""
        self.ownership.update(Event.RELEASE)

    def take_release(self) -> str | None:
        """Why the bridge let go since last asked (an arm refused or a start that came to
        nothing, or control handed to the R/C), once; None if it did not."""
        failed = self.switch.take_failed_start()
        if failed:
            self.ownership.update(Event.START_FAILED)
            return failed
        return self.ownership.take_reason()

    def take_notices(self) -> list[tuple[Severity, str]]:
        """What the operator should hear (STATUSTEXT) since last asked."""
        with self._lock:
            out, self._notices = self._notices, []
        return out

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Fly to a `sim.setpoint` record from the next cycle on."""
        self.loops.set_setpoint(sp)

    def state(self) -> VehicleState:
        """The vehicle as the bridge sees it."""
        e, c = self.estimator, self.loops.ctrl[0]
        now = self.clock()
        volts = self.status.volts()
        cells = self.params.battery.cells
        battery = BatteryState(
            volts, 0.0, charge_from_voltage(volts / cells) if volts else 0.0, 0.0
        )
        position_ok = e.position_ok(now)
        ready = not self.link.lost and e.initialized and e.heading_ok and position_ok
        known = self.status.motors()
        motors = known if known is not None else self._last_motors  # stale: as last seen
        ours = self.ownership.ours
        faults = self.status.sensor_faults()
        imu_time = e.imu_time
        if imu_time is None or now - imu_time > IMU_STALE:  # PX4: no data, unhealthy
            faults |= IMU_SENSORS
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
            landed=not motors or (ours and bool(c["landed"])),
            estimator_ok=ready,
            thrust=float(c["thrust"]) / self.loops.u1_max,
            vel_sp_enu=c["vel_sp"].copy(),
            att_sp_enu=tuple(c["att_sp"].tolist()),
            link_errors=self.link.errors,
            position_ok=position_ok,
            vehicle_problem=self.arm_problem(),
            rc_ok=self.status.rc_ok(now),
            sensor_faults=faults,
            pilot=motors and not ours and not self.switch.stopping,
        )

    # -- what the LLP says ----------------------------------------------------------------

    @property
    def motors_on(self) -> bool:
        """A fresh LL_STATUS says the motors turn."""
        return self.status.motors() is True

    def arm_problem(self) -> str | None:
        """Why the bridge may not arm now (None: it may)."""
        if not kernels_ready():  # compiled in the first commanded cycle: a stall
            return "the bridge's kernels are not compiled yet"
        problem = self.safety.arm_problem(self.link.lost, self.status.fresh(), self.link.ack_code)
        if problem is None and self.estimator.imu_time is not None and not self.motors_on:
            problem = at_rest_problem(self.estimator.specific_force)  # still, on the ground
        if problem is None and self.ratio in BOUNDS:
            # learned so in a flight before (or started there): in the air it lets go in 3 s
            problem = (
                f"thrust per count at its bound {self.ratio:.2f}: not the vehicle the model "
                "describes (its thrust scale or accelerometer); restart the bridge"
            )
        return problem

    def notice(self, severity: Severity, text: str) -> None:
        """Something for the operator (logged, and sent as STATUSTEXT)."""
        log.log(logging.WARNING if severity <= Severity.WARNING else logging.INFO, "%s", text)
        with self._lock:
            self._notices.append((severity, text))

    def _watch_status(self) -> None:
        """Tell the operator when flightMode changes (the serial switch, the mode, an
        emergency), and what the motor switch found."""
        news = self.status.mode_news()
        if news is not None:
            bad, text = news
            self.notice(Severity.WARNING if bad else Severity.INFO, text)
        if self.switch.problem != self._switch_problem:
            self._switch_problem = self.switch.problem
            if self.switch.problem:
                self.notice(Severity.WARNING, self.switch.problem)

    # -- who has the vehicle --------------------------------------------------------------

    def _take_over(self) -> None:
        """Fly motors the R/C started, from the current height, ramping from the throttle."""
        rc = self.link.latest(RcData)
        loops = self.loops
        throttle = float(rc[1].out2) if rc is not None else loops.hover_counts() / loops.ratio
        if self.ownership.update(Event.TAKE_OVER, ramp=(self.clock(), throttle)):
            loops.start(self.estimator.euler[2], ground=0.0, landed=False)
            self.notice(Severity.CRITICAL, f"Taking over from the R/C at {throttle:.0f} counts")

    def hands_off(self, why: str) -> None:
        """Let go at once, from any thread (the watchdog, the exit path): a command with
        every ctrl bit clear goes out now, and the next cycle lets go for good."""
        self.ownership.update(Event.HANDS_OFF, why)
        self.link.write(encode_ctrl_input(HANDS_OFF), "di")

    @property
    def commanding(self) -> bool:
        """The bridge's cycle flies the vehicle (motors it started or took over), or has a
        hands-off still to take (`hands_off`)."""
        return self.ownership.commanding

    @property
    def ratio(self) -> float:
        """Thrust per count against the model's (estimated in flight)."""
        return self.loops.ratio

    # -- the cycle ------------------------------------------------------------------------

    def poll(self) -> None:
        """The first half of a serial cycle: ask for this cycle's packets."""
        self.link.imu_fresh.clear()
        now = self.clock()
        gps = self.fixes.wanted(now)
        # a reply overdue (lost on the line) is asked for again at the fast rate at once:
        # at 2 Hz, three lost in a row would leave it stale and let a flying vehicle go
        mask = self.schedule.mask(
            self.cycles,
            gps,
            status_fast=self.switch.busy or self.ownership.commanding or self.status.overdue(now),
            rc=self._pilot_flies(),
        )
        self.link.write(encode_poll(mask), "p")
        self.cycles += 1

    def _pilot_flies(self) -> bool:
        return self.motors_on and not self.ownership.commanding

    def control(self) -> CtrlInput:
        """The second half, once the IMU reply is in (or the cycle is nearly over):
        estimate, control, command. Returns the command sent."""
        lost = self.link.check_health()
        gps = self.link.latest(GpsData)
        if gps is not None and gps[0] != self._gps_seen:
            self._gps_seen = gps[0]
            self.fixes.seen(gps[1])
            self.estimator.take_fix(gps[1], gps[0])
        imu = self.link.latest(ImuCalcData)
        dt = None  # no new sample
        if imu is not None and imu[0] != self.estimator.imu_time:
            nominal = 1.0 / self.schedule.rate
            dt = min(max(self.estimator.take_imu(*imu), 0.5 * nominal), 3.0 * nominal)
        self._watch_status()
        cmd = self._command(lost, dt)
        self.link.write(encode_ctrl_input(cmd), "di")
        self.last_write = self.clock()
        self.last_command = cmd
        return cmd

    def cycle(self) -> CtrlInput:
        """A whole cycle without waiting for the reply (before the endpoint is up)."""
        self.poll()
        return self.control()

    def _command_problem(self) -> str | None:
        """Why the bridge must let go now, while it commands (None: it may go on)."""
        problem = self.status.mode_problem()
        if problem is not None:
            return problem
        imu_time = self.estimator.imu_time
        if imu_time is None or self.clock() - imu_time > IMU_STALE:
            return f"no IMU_CALCDATA for {IMU_STALE:g} s"
        return self.loops.fault

    def _command(self, lost: bool, dt: float | None) -> CtrlInput:
        """The command of this cycle; `dt`: the time since the last IMU sample, None when
        no new one came."""
        own = self.ownership
        if own.state is Owner.LETTING_GO:
            own.update(Event.HANDED_OVER)
        motors = self._take_estimate(lost)
        if lost:
            self.switch.abandon("the serial link to the LLP is lost")
            own.update(Event.LET_GO, "serial link to the LLP lost")
            return HANDS_OFF  # the R/C has it
        problem = self.status.mode_problem()
        if problem is not None and self.switch.stopping:
            self.switch.abandon(problem)
        status = self.status.newest()
        gesture = self.switch.command(motors, status[0] if status else -math.inf)
        if gesture is not None:
            return gesture
        if motors is None:
            if own.commanding:
                why = f"no LL_STATUS for {STATUS_STALE:g} s: the motors cannot be seen"
                own.update(Event.LET_GO, why)
            return HANDS_OFF
        if not motors:
            if own.commanding:
                own.update(Event.LET_GO, "the motors stopped")
            return HANDS_OFF
        if not own.commanding:
            if own.state is Owner.PILOT:
                self._learn_from_pilot(dt)
                return HANDS_OFF  # motors the R/C started: the pilot's
            own.update(Event.STARTED)  # the start worked
            est = self.estimator
            self.loops.start(est.euler[2], ground=float(est.pos[2]), landed=True)
        problem = self._command_problem()
        if problem is not None:
            own.update(Event.LET_GO, problem)
            return HANDS_OFF
        return self._fly(dt)

    def _take_estimate(self, lost: bool) -> bool | None:
        """The estimate into the outer loops; what LL_STATUS says of the motors."""
        motors = None if lost else self.status.motors()
        if motors is not None:
            self._last_motors = motors
        self.loops.take_estimate(self.estimator, bool(motors))
        return motors

    def _learn_from_pilot(self, dt: float | None) -> None:
        """The pilot's hover teaches the thrust estimate too (RC_DATA's throttle), in acc
        mode only: elsewhere the stick is a climb rate."""
        rc = self.link.latest(RcData)
        if rc is not None and self.status.acc_mode():
            self.loops.learn(rc[1].out2, self.estimator, dt)

    def _fly(self, dt: float | None) -> CtrlInput:
        """The outer loops on a new sample (the last command again without one)."""
        if dt is None:
            if self.last_command.ctrl == CTRL_ALL:
                return self.last_command  # no new sample: the loops wait for one
            return self._sticks(0.0)
        self.loops.step(self.estimator, self.last_command.thrust, dt)
        return self._sticks(dt)

    def _sticks(self, dt: float) -> CtrlInput:
        """The outer loops' command, a take-over's thrust ramping from the pilot's."""
        counts = self.loops.thrust_counts()
        ramp = self.ownership.ramp
        if ramp is not None:
            since, throttle = ramp
            a = (self.clock() - since) / TAKEOVER_RAMP
            if a >= 1.0:
                self.ownership.update(Event.RAMPED)
            else:
                counts = throttle + a * (counts - throttle)
        return self.loops.command(self.estimator.euler[2], counts, dt)
