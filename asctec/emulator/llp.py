"""The emulated AscTec low-level processor: the simulated Hummingbird behind the stock LLP's
serial protocol.

`EmulatedLlp` takes parsed host commands (`asctec.protocol.Command`) and returns the
bytes the LLP answers; `advance(ms)` runs the vehicle at 1 kHz with the LLP's own loops (the
paper's attitude P and rate P on the full model): in acc mode the sticks of CTRL_INPUT are
tilt, yaw rate and collective thrust; position, speed and altitude are the host's job, as
on a stock vehicle. In GPS mode the sticks are speeds and climb rate, and the waypoint
commands fly (the LLP's own GPS navigation, here the model's position loops).

The simulated R/C pilot holds the vehicle whenever the serial interface is not in command
(switch off, ctrl bits clear, commands stopped), or leaves the throttle low; it can take off
by itself before the bridge commands. The firmware's choices and the ways the vehicle may
differ from the model are `LlpConfig`'s (`asctec.emulator.config`); the packets it answers
polls with are built by `asctec.emulator.reports` from what this module knows; the codec it
speaks is `asctec`.
"""

from __future__ import annotations

import math

import numpy as np

from asctec import units
from asctec.emulator.config import LlpConfig
from asctec.emulator.reports import (
    controller_output,
    current_way,
    gps_data,
    gps_data_advanced,
    imu_calc,
    imu_raw,
    ll_status,
    rc_data,
    rc_yaw_rate,
)
from asctec.gesture import GESTURE_THRUST, GESTURE_YAW, gesture_yaw
from asctec.packets import (
    CTRL_PITCH,
    CTRL_ROLL,
    CTRL_THRUST,
    CTRL_YAW,
    FM_ACC,
    FM_EMERGENCY,
    FM_HEIGHT,
    FM_POS,
    FM_SERIAL_ACTIVE,
    FM_SERIAL_ENABLED,
    PACKETS,
    WP_ABSCOORDS,
    WP_AUTOMATICGOTO,
    WP_HEIGHTENABLED,
    ControllerOutput,
    CtrlInput,
    CurrentWay,
    GpsData,
    ImuCalcData,
    ImuRawData,
    LLStatus,
    Packet,
    RcData,
    Waypoint,
)
from asctec.protocol import Command, encode_ack, encode_packet
from autopilot.vehicle_backend import VehicleState
from common.frames import geodetic_to_local
from sim.backend import SimBackend
from sim.jit import Record
from sim.rotation import quat_from_euler, rot_from_euler, wrap_pi
from sim.setpoint import attitude_setpoint, empty_setpoint, local_setpoint

__all__ = ["EmulatedLlp", "LlpConfig"]  # LlpConfig: `config`'s, the settings it takes

RC_LOW_THRUST = 0.05
"""The collective (fraction of the maximum) of a throttle stick left low: not enough to fly."""
ACC_FILTER_TAU = 0.02
"""Time constant [s] of the low pass on the accelerations IMU_CALCDATA reports (the LLP
filters at 1 kHz; a host polling at 40 Hz must not see single noisy samples)."""


class EmulatedLlp:
    """A stock Hummingbird LLP in front of a simulated vehicle (time in 1 ms steps)."""

    def __init__(
        self, backend: SimBackend, home: tuple[float, float, float], config: LlpConfig | None = None
    ) -> None:
        self.backend = backend
        self.home = home
        self.config = config or LlpConfig()
        self.cmd = CtrlInput()  # the latest accepted CTRL_INPUT
        self.cmd_time = -math.inf
        self.commands = 0
        self.ignored = 0  # commands while the serial switch was off
        self._gesture_since: float | None = None
        self._gesture_done = False
        self._yaw_target = 0.0
        self._motors_since = 0.0
        self.waypoint: Waypoint | None = None
        self._goto: np.ndarray | None = None  # ENU target of a waypoint flight
        self._landing = False
        self._home_enu = np.zeros(3)
        self._accel = np.array([0.0, 0.0, units.G])  # low-passed specific force, FLU
        self._rc_hold: np.ndarray | None = None  # where the pilot holds the vehicle
        self._rc_flown = False  # the pilot's take-off is done
        self._was_active = False
        self._rc_since = 0.0  # when the R/C last got the vehicle
        self._rc_height: float | None = None  # the height the reacting pilot holds
        self._height_zero = -self.config.baro_drift  # the true height reported as zero
        self.hand = (0.0, 0.0, 0.0)
        """A person's hands on the frame on the ground: roll, pitch, yaw [rad] added to the
        true attitude (tilting it, turning it on the bench)."""
        self._motors_seen = (False, -math.inf)  # the motors, and when they last changed

    # -- time ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Seconds since the LLP booted."""
        return self.backend.time

    def advance(self, ms: int) -> None:
        """Run `ms` control steps with the current commands."""
        self._rc_pilot()
        self._motor_gesture()
        self.backend.set_setpoint(self._setpoint(ms * 1e-3))
        self.backend.advance(ms)
        accel = self.backend.vehicle.sensors[0]["accel"]
        self._accel += (accel - self._accel) * min(1.0, ms * 1e-3 / ACC_FILTER_TAU)
        armed = bool(self.backend.vehicle.armed)
        if armed != self._motors_seen[0]:
            self._motors_seen = (armed, self.time)

    # -- the serial interface -----------------------------------------------------------

    def handle(self, command: Command) -> bytes:
        """The LLP's answer to one host command (poll replies, acknowledges)."""
        if isinstance(command.value, int):  # "p": the poll mask
            return self.poll(command.value)
        if isinstance(command.value, CtrlInput):  # "di"
            self.commands += 1
            if self.config.serial_switch:
                self.cmd = command.value
                self.cmd_time = self.time
            else:
                self.ignored += 1
            return encode_ack(self.config.ack_code)
        self._waypoint_command(command)
        return encode_ack(self.config.ack_code)

    def poll(self, mask: int) -> bytes:
        """One frame per requested packet, in request-bit order."""
        state = self.backend.state()
        return b"".join(
            encode_packet(self._packet(cls, state)) for cls in PACKETS if mask & cls.REQUEST
        )

    @property
    def serial_active(self) -> bool:
        """The serial interface has the axes: switch on, ctrl bits set, commands recent."""
        timeout = self.config.command_timeout
        recent = timeout is None or self.time - self.cmd_time <= timeout
        return self.config.serial_switch and self.cmd.ctrl != 0 and recent

    def _rc_pilot(self) -> None:
        """The pilot's own take-off (`rc_takeoff`), and where the R/C holds the vehicle: a
        pilot who took off holds it where the serial interface lets it go."""
        v = self.backend.vehicle
        active = self.serial_active
        if self.config.rc_takeoff > 0 and not self._rc_flown and not v.armed and v.landed:
            self.pilot_takeoff(self.config.rc_takeoff)
        if self._was_active and not active:
            self._rc_since, self._rc_height = self.time, None
            if self._rc_hold is not None and not v.landed:
                self._rc_hold = np.array(v.estimate["pos"])
        self._was_active = active

    def pilot_takeoff(self, height: float) -> None:
        """The R/C pilot starts the motors and takes off to `height` [m], then hovers."""
        self._rc_flown = True
        pos = self.backend.vehicle.estimate["pos"]
        self._rc_hold = np.array([pos[0], pos[1], height])
        self._start_motors()

    def pilot_land(self) -> None:
        """The R/C pilot lands where the vehicle is and stops the motors."""
        self._goto = None
        self._landing = True

    def flight_mode_bits(self) -> int:
        """LL_STATUS.flightMode."""
        bits = FM_ACC if self.config.flight_mode == "acc" else FM_ACC | FM_HEIGHT | FM_POS
        if self.config.serial_switch:
            bits |= FM_SERIAL_ENABLED
        if self.serial_active:
            bits |= FM_SERIAL_ACTIVE
        if not self.config.rc_link:
            bits |= FM_EMERGENCY
        return bits

    def _motors_reported(self) -> bool:
        """motors_on as LL_STATUS says it: the motors, `status_lag` late."""
        armed, changed = self._motors_seen
        return armed if self.time - changed >= self.config.status_lag else not armed

    # -- motors -------------------------------------------------------------------------

    def _gesture_direction(self) -> int:
        """+1 for a full-positive-yaw, -1 full-negative, 0 no gesture, on the serial sticks."""
        c = self.cmd
        if not self.serial_active or (c.ctrl & (CTRL_YAW | CTRL_THRUST)) != (
            CTRL_YAW | CTRL_THRUST
        ):
            return 0
        if c.thrust >= GESTURE_THRUST or abs(c.yaw) < GESTURE_YAW:
            return 0
        return 1 if c.yaw > 0 else -1

    def _motor_gesture(self) -> None:
        direction = self._gesture_direction()
        if direction == 0:
            self._gesture_since = None
            self._gesture_done = False
            return
        if self._gesture_done:
            return  # the stick must go back to neutral before the next toggle
        if self._gesture_since is None:
            self._gesture_since = self.time
        if self.time - self._gesture_since < self.config.gesture_hold:
            return
        self._gesture_done = True
        armed = self.backend.vehicle.armed
        if direction * units.STICK_MAX != gesture_yaw(self.config.gesture, not armed):
            return
        if armed:
            self.backend.disarm()
        elif self.backend.vehicle.landed:
            self._start_motors()

    def _start_motors(self) -> None:
        self.backend.arm()
        self._motors_since = self.time
        self._yaw_target = float(self.backend.vehicle.estimate["euler"][2])
        if self.config.rezero_height:
            self._height_zero = float(self.backend.vehicle.estimate["pos"][2])

    # -- what the vehicle is asked to do ------------------------------------------------

    def _setpoint(self, dt: float) -> np.ndarray:
        v = self.backend.vehicle
        if not v.armed:
            return empty_setpoint()
        est = v.estimate  # the LLP's own estimate (a full snapshot costs more)
        yaw = float(est["euler"][2])
        if self._goto is not None or self._landing:
            return self._navigate(est["pos"])
        if not self.serial_active:
            self._yaw_target = yaw
            if self.config.rc_reaction is not None:
                return self._reacting_pilot(est, yaw)
            if self.config.rc_throttle == "low":  # level, the thrust the stick says
                return attitude_setpoint(quat_from_euler(0.0, 0.0, yaw), RC_LOW_THRUST)
            if self._rc_hold is not None:
                return local_setpoint(pos=self._rc_hold, yaw=yaw)
            return local_setpoint(vel=(0.0, 0.0, 0.0))  # the R/C pilot holds
        c = self.cmd
        if c.ctrl & CTRL_YAW and abs(c.yaw) < GESTURE_YAW:
            self._yaw_target = wrap_pi(self._yaw_target + self._serial_yaw_rate() * dt)
        pitch_stick = c.pitch if c.ctrl & CTRL_PITCH else 0
        roll_stick = c.roll if c.ctrl & CTRL_ROLL else 0
        if self.config.flight_mode == "gps":
            forward = -pitch_stick / units.STICK_MAX * units.GPS_SPEED_FULL
            right = roll_stick / units.STICK_MAX * units.GPS_SPEED_FULL
            ve = forward * math.cos(yaw) + right * math.sin(yaw)
            vn = forward * math.sin(yaw) - right * math.cos(yaw)
            climb = units.climb_from_stick(c.thrust) if c.ctrl & CTRL_THRUST else 0.0
            return local_setpoint(vel=(ve, vn, climb), yaw=self._yaw_target)
        tilt = self._tilt_from_sticks(pitch_stick, roll_stick)
        roll, pitch = self.config.flipped(*tilt, 0.0)[:2]
        thrust = c.thrust / units.THRUST_MAX if c.ctrl & CTRL_THRUST else 0.0
        thrust = min(1.0, thrust * self.config.thrust_scale)
        return attitude_setpoint(quat_from_euler(roll, pitch, self._yaw_target), thrust)

    def _reacting_pilot(self, est: Record, yaw: float) -> np.ndarray:
        """A pilot with a reaction time: the sticks as they were (level, the throttle low or
        at the hover thrust), then, in attitude mode, the vehicle stopped at its height."""
        if self.time - self._rc_since < (self.config.rc_reaction or 0.0):
            v = self.backend.vehicle
            weight = v.params.vehicle.total_mass * v.params.environment.gravity
            thrust = RC_LOW_THRUST if self.config.rc_throttle == "low" else weight / v.thrust_max
            return attitude_setpoint(quat_from_euler(0.0, 0.0, yaw), thrust)
        if self._rc_height is None:
            self._rc_height = float(est["pos"][2])
        nan = math.nan
        return local_setpoint(pos=(nan, nan, self._rc_height), vel=(0.0, 0.0, nan), yaw=yaw)

    def _navigate(self, p: np.ndarray) -> np.ndarray:
        if self._landing:
            if self.backend.vehicle.landed:
                self.backend.disarm()
                self._landing = False
                return empty_setpoint()
            return local_setpoint(pos=(p[0], p[1], math.nan), vel=(math.nan, math.nan, -0.5))
        return local_setpoint(pos=self._goto)

    def _waypoint_command(self, command: Command) -> None:
        if not self.config.serial_switch or self.config.flight_mode != "gps":
            self.ignored += 1  # waypoints need the GPS + height mode (§1.8.2)
            return
        state = self.backend.state()
        if isinstance(command.value, Waypoint):  # "ws"
            self.waypoint = command.value
            if command.value.properties & WP_AUTOMATICGOTO:
                self._goto = self._waypoint_enu(command.value, state)
        elif command.kind == "wg" and self.waypoint is not None:
            self._goto = self._waypoint_enu(self.waypoint, state)
        elif command.kind == "wl":
            self._home_enu = state.pos_enu.copy()
        elif command.kind == "we":
            self._goto = None
            self._landing = True
        elif command.kind == "wh":
            self._goto = np.array([self._home_enu[0], self._home_enu[1], state.pos_enu[2]])

    def _waypoint_enu(self, wp: Waypoint, state: VehicleState) -> np.ndarray:
        if wp.properties & WP_ABSCOORDS:
            target = geodetic_to_local(wp.y * 1e-7, wp.x * 1e-7, self.home[2], self.home)
        else:
            target = state.pos_enu + np.array([wp.x * 1e-3, wp.y * 1e-3, 0.0])
        target[2] = wp.height * 1e-3 if wp.properties & WP_HEIGHTENABLED else state.pos_enu[2]
        return target

    # -- telemetry ----------------------------------------------------------------------

    def _packet(self, cls: type[Packet], s: VehicleState) -> Packet:
        """Packet `cls` as the LLP reports it now, the vehicle's state being `s`."""
        config, v = self.config, self.backend.vehicle
        if cls is LLStatus:
            up = int(self.time - self._motors_since) if v.armed else 0
            return ll_status(s, self._motors_reported(), v.landed, self.flight_mode_bits(), up)
        if cls is ImuCalcData:
            seen = self._seen_attitude(s)
            return imu_calc(s, seen, config, self._held_accel(s), self._height_zero)
        if cls is ImuRawData:
            return imu_raw(s, v.sensors[0], config.axes)
        if cls is RcData:
            return rc_data(config, self._rc_throttle_counts(s))
        if cls is ControllerOutput:
            return controller_output(self._controller_u(s), s.thrust)
        if cls is CurrentWay:
            return current_way(s, self._goto, self.waypoint)
        gps = gps_data(s, self.home, config)
        if cls is GpsData:
            return gps
        return gps_data_advanced(gps, s, self.home)

    def _rc_throttle_counts(self, s: VehicleState) -> int:
        """The pilot's throttle stick [0..4095]: what it takes to fly as the R/C flies now
        (the collective over the thrust per count), 0 on the ground or left low."""
        if self.serial_active or not self.backend.vehicle.armed or self.config.rc_throttle == "low":
            return 0
        return min(units.THRUST_MAX, round(s.thrust / self.config.thrust_scale * units.THRUST_MAX))

    def _controller_u(self, s: VehicleState) -> np.ndarray:
        """The attitude loop's output (roll, pitch, yaw; -1..1). On the ground with the
        motors on (a bench, props off) the loop acts on its own view of the attitude and the
        sticks, as a firmware does whether or not the frame can move."""
        v = self.backend.vehicle
        if not (v.armed and v.landed):
            return np.clip(np.asarray(v.controller["u"]), -1.0, 1.0)
        c = self.cmd
        sp = (0.0, 0.0)
        rate = rc_yaw_rate(self.config)
        if self.serial_active:
            pitch_stick = c.pitch if c.ctrl & CTRL_PITCH else 0
            roll_stick = c.roll if c.ctrl & CTRL_ROLL else 0
            sp = self._tilt_from_sticks(pitch_stick, roll_stick)
            if c.ctrl & CTRL_YAW and abs(c.yaw) < GESTURE_YAW:
                rate = self._serial_yaw_rate()
        want = self.config.flipped(sp[0], sp[1], 0.0)
        seen = self._seen_attitude(s)
        gain = self.backend.params.controller.att_p
        err = np.array([gain * (want[0] - seen[0]), gain * (want[1] - seen[1]), rate])
        return np.clip(err, -1.0, 1.0)  # the frame cannot turn: the yaw rate is all error

    def _tilt_from_sticks(self, pitch_stick: int, roll_stick: int) -> tuple[float, float]:
        """The tilt the firmware makes of the sticks (its K_stick, `stick_scale`)."""
        roll, pitch = units.tilt_from_sticks(pitch_stick, roll_stick, self.config.axes)
        return roll * self.config.stick_scale, pitch * self.config.stick_scale

    def _serial_yaw_rate(self) -> float:
        """The yaw rate [rad/s, ENU] the firmware makes of the serial yaw stick."""
        rate = units.yaw_rate_from_stick(self.cmd.yaw, self.config.axes)
        rate = -rate if self.config.yaw_stick_reversed else rate
        return self.config.flipped(0.0, 0.0, rate)[2]

    def _held_accel(self, s: VehicleState) -> np.ndarray:
        """The low-passed specific force [m/s^2, FLU], turned with the frame the hands hold
        on the ground (the accelerometers tilt with it)."""
        if not (self.backend.vehicle.landed and any(self.hand)):
            return self._accel
        r, p, y = s.euler_enu
        world = rot_from_euler(r, p, y) @ self._accel
        held = np.add(s.euler_enu, self.hand)
        return np.asarray(rot_from_euler(*(float(a) for a in held)).T @ world)

    def _seen_attitude(self, s: VehicleState) -> tuple[float, float, float]:
        """The attitude as the firmware sees it: hands on the frame, the flipped axis."""
        held = np.add(s.euler_enu, self.hand) if self.backend.vehicle.landed else s.euler_enu
        return self.config.flipped(*(float(a) for a in held))
