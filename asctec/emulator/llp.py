"""The emulated AscTec low-level processor: the simulated Hummingbird behind the stock LLP's
serial protocol.

`EmulatedLlp` takes parsed host commands (`asctec.protocol.Command`) and returns the
bytes the LLP answers; `advance(ms)` runs the vehicle at 1 kHz with the LLP's own loops (the
paper's attitude P and rate P on the full model): in acc mode the sticks of CTRL_INPUT are
tilt, yaw rate and collective thrust; position, speed and altitude are the host's job, as
on a stock vehicle. In GPS mode the sticks are speeds and climb rate, and the waypoint
commands fly (the LLP's own GPS navigation, here the model's position loops).

What the sources leave open is a choice made here, each a field of `LlpConfig`: the byte in
the `>a..a<` acknowledge, what happens when CTRL_INPUT stops (the axes go back to the R/C
after `command_timeout`, or never), the gesture's yaw sign, how long it must be held. The
simulated R/C pilot holds the vehicle whenever the serial interface is not in command
(switch off, ctrl bits clear, commands stopped), or leaves the throttle low; it can take off
by itself before the bridge commands. So that tests can catch what the bridge assumes of a
real vehicle, the emulator can also be a vehicle that differs from the model: a flipped axis,
a compass offset, more or less thrust per count, a height zeroed when the motors start.

Why one module of 400 lines: it is one emulated firmware, and its parts (the command
handling, the gesture, the stick-to-setpoint mapping, the packets it reports) share the
LLP's state; the codec it speaks is `asctec`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from asctec import units
from asctec.gesture import GESTURE_THRUST, GESTURE_YAW, GESTURES, Gesture, gesture_yaw
from asctec.packets import (
    ACK_DESCRIPTOR,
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
    GpsDataAdvanced,
    ImuCalcData,
    ImuRawData,
    LLStatus,
    Packet,
    RcData,
    Waypoint,
)
from asctec.protocol import Command, encode_ack, encode_packet
from autopilot.vehicle_backend import VehicleState
from common.frames import geodetic_to_local, local_to_geodetic
from sim.backend import SimBackend
from sim.rotation import quat_from_euler, wrap_pi
from sim.setpoint import attitude_setpoint, empty_setpoint, local_setpoint

__all__ = ["EmulatedLlp", "LlpConfig"]

GPS_JUMP = 15.0
"""Metres a jumping fix (`gps_fault="jump"`) is off."""
RC_LOW_THRUST = 0.05
"""The collective (fraction of the maximum) of a throttle stick left low: not enough to fly."""
ACC_FILTER_TAU = 0.02
"""Time constant [s] of the low pass on the accelerations IMU_CALCDATA reports (the LLP
filters at 1 kHz; a host polling at 40 Hz must not see single noisy samples)."""


@dataclass
class LlpConfig:
    """The emulated LLP's firmware and R/C settings."""

    axes: units.Axes = "ned"
    gesture: Gesture = "sdk"
    """Motor start/stop: "sdk" (full negative yaw starts, full positive stops; SDK 2/3),
    "toggle-negative" (CCNY: -2047 toggles), "toggle-positive" (ETH: +2047 toggles)."""
    gesture_hold: float = 0.3
    """Seconds the gesture must be held (the sources send it for 0.2-1.5 s)."""
    command_timeout: float | None = 0.5
    """Seconds without a CTRL_INPUT after which the R/C has the axes again (None: the last
    command is flown for ever)."""
    serial_switch: bool = True
    """The R/C's serial-interface switch (channel 5)."""
    rc_throttle: Literal["hover", "low"] = "hover"
    """The pilot's throttle when the R/C has the vehicle: "hover" (the pilot holds it where
    it is) or "low" (left at minimum: the thrust drops to the stick's)."""
    rc_takeoff: float = 0.0
    """The pilot takes off with the R/C to this height [m] when the LLP starts, and hovers
    there (0: the vehicle stays on the ground)."""
    flip: Literal["", "roll", "pitch", "yaw"] = ""
    """A firmware whose sign on one axis is the opposite of `axes`' (its angle, its rate and
    its stick): what the bench check must catch before a flight."""
    heading_offset_deg: float = 0.0
    """The compass's error: the reported heading is the true one plus this."""
    thrust_scale: float = 1.0
    """Collective thrust per thrust count against the model's (1.14: the vehicle hovers at
    12 % less thrust than the model says)."""
    rezero_height: bool = False
    """The reported height is zeroed when the motors start (as SDK 3's firmware does)."""
    baro_drift: float = 0.0
    """Metres the reported height reads above the truth from power-on (until a re-zero)."""
    status_lag: float = 0.0
    """Seconds LL_STATUS's motors_on and flying lag the motors (a slow firmware flag)."""
    rc_link: bool = True
    """The R/C receiver hears the transmitter (False: the LLP's emergency flag)."""
    gps_fault: Literal["", "lost", "jump"] = ""
    """The receiver loses its fix, or its fix jumps `GPS_JUMP` metres east."""
    flight_mode: Literal["acc", "gps"] = "acc"
    """The R/C's flight-mode switch: "acc" (attitude + thrust) or "gps" (GPS + height)."""
    ack_code: int = ACK_DESCRIPTOR

    def __post_init__(self) -> None:
        if self.axes not in units.AXES:
            raise ValueError(f"axes must be one of {', '.join(units.AXES)}, not {self.axes!r}")
        if self.gesture not in GESTURES:
            raise ValueError(f"gesture must be one of {', '.join(GESTURES)}, not {self.gesture!r}")
        if self.flight_mode not in ("acc", "gps"):
            raise ValueError(f"flight_mode must be acc or gps, not {self.flight_mode!r}")
        if not (self.gesture_hold >= 0 and (self.command_timeout or 1.0) > 0):
            raise ValueError("gesture_hold must be >= 0 and command_timeout > 0")
        if self.flip not in ("", "roll", "pitch", "yaw"):
            raise ValueError(f"flip must be roll, pitch or yaw, not {self.flip!r}")
        if not 0.5 <= self.thrust_scale <= 2.0:
            raise ValueError("thrust_scale must be within 0.5-2")
        if self.status_lag < 0:
            raise ValueError("status_lag must be >= 0")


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
        if self._was_active and not active and self._rc_hold is not None and not v.landed:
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
            if self.config.rc_throttle == "low":  # level, the thrust the stick says
                return attitude_setpoint(quat_from_euler(0.0, 0.0, yaw), RC_LOW_THRUST)
            if self._rc_hold is not None:
                return local_setpoint(pos=self._rc_hold, yaw=yaw)
            return local_setpoint(vel=(0.0, 0.0, 0.0))  # the R/C pilot holds
        c, axes = self.cmd, self.config.axes
        if c.ctrl & CTRL_YAW and abs(c.yaw) < GESTURE_YAW:
            rate = self._flipped(0.0, 0.0, units.yaw_rate_from_stick(c.yaw, axes))[2]
            self._yaw_target = wrap_pi(self._yaw_target + rate * dt)
        pitch_stick = c.pitch if c.ctrl & CTRL_PITCH else 0
        roll_stick = c.roll if c.ctrl & CTRL_ROLL else 0
        if self.config.flight_mode == "gps":
            forward = -pitch_stick / units.STICK_MAX * units.GPS_SPEED_FULL
            right = roll_stick / units.STICK_MAX * units.GPS_SPEED_FULL
            ve = forward * math.cos(yaw) + right * math.sin(yaw)
            vn = forward * math.sin(yaw) - right * math.cos(yaw)
            climb = units.climb_from_stick(c.thrust) if c.ctrl & CTRL_THRUST else 0.0
            return local_setpoint(vel=(ve, vn, climb), yaw=self._yaw_target)
        roll, pitch = self._flipped(*units.tilt_from_sticks(pitch_stick, roll_stick, axes), 0.0)[:2]
        thrust = c.thrust / units.THRUST_MAX if c.ctrl & CTRL_THRUST else 0.0
        thrust = min(1.0, thrust * self.config.thrust_scale)
        return attitude_setpoint(quat_from_euler(roll, pitch, self._yaw_target), thrust)

    def _flipped(self, roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
        """An ENU/FLU triple (angles or rates) with the `flip` axis negated."""
        flip = self.config.flip
        return (
            -roll if flip == "roll" else roll,
            -pitch if flip == "pitch" else pitch,
            -yaw if flip == "yaw" else yaw,
        )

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
        axes = self.config.axes
        if cls is LLStatus:
            v = self.backend.vehicle
            up = int(self.time - self._motors_since) if v.armed else 0
            motors = self._motors_reported()
            return LLStatus(
                battery_voltage_1=round(s.battery.voltage * 1000),
                cpu_load=1000,
                compass_enabled=1,
                flying=int(motors and not v.landed),
                motors_on=int(motors),
                flight_mode=self.flight_mode_bits(),
                up_time=min(up, 32767),
            )
        if cls is ImuCalcData:
            return self._imu_calc(s)
        if cls is ImuRawData:
            sens = self.backend.vehicle.sensors[0]
            gx, gy, gz = units.rates_to_llp(sens["gyro"], axes)
            ax, ay, az = units.specific_force_to_llp(sens["accel"], axes)
            return ImuRawData(
                pressure=round(s.baro_height * 1000),
                gyro_x=_i16(gy),
                gyro_y=_i16(gx),
                gyro_z=_i16(gz),
                acc_x=ax,
                acc_y=ay,
                acc_z=az,
            )
        if cls is RcData:
            switch = 4095 if self.config.serial_switch else 0
            mode = 0 if self.config.flight_mode == "acc" else 4095
            sticks = (2047, 2047, self._rc_throttle_counts(s), 2047, switch, mode, 0, 0)
            return RcData(*sticks, *sticks, 1)
        if cls is ControllerOutput:
            u = self._controller_u(s)
            return ControllerOutput(
                nick=round(100 + 100 * u[1]),
                roll=round(100 + 100 * u[0]),
                yaw=round(100 + 100 * u[2]),
                thrust=round(200 * min(1.0, s.thrust)),
            )
        if cls is CurrentWay:
            return self._current_way(s)
        gps = self._gps(s)
        if cls is GpsData:
            return gps
        lat, lon, _ = local_to_geodetic(s.pos_enu, self.home)
        return GpsDataAdvanced(
            **asdict(gps),
            latitude_best_estimate=round(lat * 1e7),
            longitude_best_estimate=round(lon * 1e7),
            speed_x_best_estimate=round(s.vel_enu[0] * 1000),
            speed_y_best_estimate=round(s.vel_enu[1] * 1000),
        )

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
        if self.serial_active:
            pitch_stick = c.pitch if c.ctrl & CTRL_PITCH else 0
            roll_stick = c.roll if c.ctrl & CTRL_ROLL else 0
            sp = units.tilt_from_sticks(pitch_stick, roll_stick, self.config.axes)
        want = self._flipped(sp[0], sp[1], 0.0)
        seen = self._seen_attitude(s)
        err = np.array([want[0] - seen[0], want[1] - seen[1], 0.0])
        return np.clip(self.backend.params.controller.att_p * err, -1.0, 1.0)

    def _seen_attitude(self, s: VehicleState) -> tuple[float, float, float]:
        """The attitude as the firmware sees it: hands on the frame, the flipped axis."""
        held = np.add(s.euler_enu, self.hand) if self.backend.vehicle.landed else s.euler_enu
        return self._flipped(*(float(a) for a in held))

    def _imu_calc(self, s: VehicleState) -> ImuCalcData:
        axes = self.config.axes
        r, p, y = self._seen_attitude(s)
        # a compass offset: the heading (clockwise) reads more, the ENU yaw less
        y -= math.radians(self.config.heading_offset_deg)
        nick, roll, yaw = units.attitude_to_llp(r, p, y, axes)
        wn, wr, wy = units.rates_to_llp(np.array(self._flipped(*s.omega_flu)), axes)
        accel = self._accel
        ax, ay, az = units.specific_force_to_llp(accel, axes)
        return ImuCalcData(
            angle_nick=nick,
            angle_roll=roll,
            angle_yaw=yaw,
            angvel_nick=wn,
            angvel_roll=wr,
            angvel_yaw=wy,
            acc_x_calib=ax,
            acc_y_calib=ay,
            acc_z_calib=az,
            acc_x=ax,
            acc_y=ay,
            acc_z=az,
            acc_absolute_value=round(np.linalg.norm(accel) * units.ACC),
            mag_heading=yaw,
            height=round((s.pos_enu[2] - self._height_zero) * 1000),
            dheight=round(s.vel_enu[2] * 1000),
            dheight_reference=round(s.vel_enu[2] * 1000),
            height_reference=round((s.baro_height - self._height_zero) * 1000),
        )

    def _gps(self, s: VehicleState) -> GpsData:
        g = s.gps
        lat, lon, alt = local_to_geodetic(g.pos_enu, self.home)
        # the receiver's course over ground: it changes with the fix only, as on a receiver
        course = math.atan2(g.vel_enu[1], g.vel_enu[0])
        heading = units.attitude_to_llp(0.0, 0.0, course, "ned")[2]
        fix = g.fix_type >= 3 and self.config.gps_fault != "lost"
        if self.config.gps_fault == "jump":
            lat, lon, alt = local_to_geodetic(g.pos_enu + np.array([GPS_JUMP, 0.0, 0.0]), self.home)
        return GpsData(
            latitude=round(lat * 1e7),
            longitude=round(lon * 1e7),
            height=round(alt * 1000),
            speed_x=round(g.vel_enu[0] * 1000),
            speed_y=round(g.vel_enu[1] * 1000),
            heading=heading,
            horizontal_accuracy=round(g.hdop * 1000),
            vertical_accuracy=3000,
            speed_accuracy=300,
            num_sv=g.satellites,
            status=0x03 if fix else 0,
        )

    def _current_way(self, s: VehicleState) -> CurrentWay:
        if self._goto is None:
            return CurrentWay()
        d = float(np.linalg.norm(self._goto - s.pos_enu))
        wp = self.waypoint
        reached = wp is not None and d * 1000 <= wp.pos_acc
        return CurrentWay(
            properties=wp.properties if wp else 0,
            nr_of_wp=1,
            navigation_status=(0x01 if reached else 0) | (0x04 if d < 20 else 0),
            distance_to_wp=min(65535, round(d * 10)),
        )


def _i16(v: int) -> int:
    return max(-32768, min(32767, v))
