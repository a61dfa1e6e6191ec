"""A flight log read into arrays: what the vehicle reported and what the ground station asked.

`load_flight(path)` reads a tlog (this project's, MAVProxy's, QGroundControl's: the same
format) into `FlightData`, in the model's frames (world ENU, body FLU, SI), time in seconds
from the log's first record:
- the response: LOCAL_POSITION_NED (else GLOBAL_POSITION_INT, made local at the first fix),
  ATTITUDE (angles and body rates), HIGHRES_IMU's gyros where there are any;
- the reference: the SET_POSITION_TARGET_LOCAL_NED the ground station streamed (any system
  but the vehicle's), else the vehicle's own POSITION_TARGET_LOCAL_NED; ATTITUDE_TARGET's
  attitude and body rates where the vehicle sends them (the command of Fig. 9);
- the flight's course: HEARTBEAT modes and arming, STATUSTEXT, PARAM_VALUE;
- where the log has it, the simulator's true state (HIL_STATE_QUATERNION, the ground truth
  PX4 SITL streams too), its position put in the estimate's local frame: the offset that
  brings the vehicle's GLOBAL_POSITION_INT onto its LOCAL_POSITION_NED (the same estimate,
  geodetic and local) brings the true geodetic position there.
Times are the vehicle's own (`time_boot_ms`), shifted to the log's clock: a tlog written in
lockstep stamps what it sent at the moment of the grant, not when it is due, so the streamed
setpoints keep their own stamps where those are in the vehicle's time (this ground station's
in lockstep), and their record times otherwise. A log cut short (a killed writer) is read up
to where it ends (`truncated`, `end`); a log without the messages an analysis needs says
which (`require`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from common.frames import euler_ned_to_enu, geodetic_to_local, yaw_ned_to_enu
from common.mavlink.dialect import Message
from common.mavlink.px4 import Px4Mode
from common.mavlink.tlog import TlogReader
from groundstation.analysis.log_messages import log_messages

__all__ = ["FlightData", "LogError", "Series", "load_flight"]

POSITION_MASK_IGNORE = 0x0007
VELOCITY_MASK_IGNORE = 0x0038
ACCEL_MASK_IGNORE = 0x01C0
YAW_MASK_IGNORE = 0x0400


class LogError(ValueError):
    """A log that cannot be analysed: one line naming the file and why."""


@dataclass
class Series:
    """Samples of one quantity: times `t` [s] (increasing) and values (n, k)."""

    t: np.ndarray
    v: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def at(self, t: np.ndarray) -> np.ndarray:
        """Linear interpolation at times `t` (NaN outside the samples)."""
        t = np.asarray(t, float)
        out = np.full((len(t), self.v.shape[1]), np.nan)
        if len(self.t) < 2:
            return out
        for k in range(self.v.shape[1]):
            out[:, k] = np.interp(t, self.t, self.v[:, k], left=np.nan, right=np.nan)
        return out

    def held(self, t: np.ndarray) -> np.ndarray:
        """The last sample at or before each of times `t` (NaN before the first, or past
        the last by more than a second): a setpoint, which the vehicle holds until the next."""
        t = np.asarray(t, float)
        out = np.full((len(t), self.v.shape[1]), np.nan)
        if len(self.t) == 0:
            return out
        i = np.searchsorted(self.t, t, side="right") - 1
        ok = (i >= 0) & (t <= self.t[-1] + 1.0)
        out[ok] = self.v[i[ok]]
        return out

    def between(self, start: float, end: float) -> Series:
        """The samples with start <= t <= end."""
        keep = (self.t >= start) & (self.t <= end)
        return Series(self.t[keep], self.v[keep])


def _empty(width: int) -> Series:
    return Series(np.zeros(0), np.zeros((0, width)))


def _series(rows: Sequence[tuple[float, ...]], width: int, offset: float | None = None) -> Series:
    """Rows of (record time, vehicle time or NaN, values...) as a series on the log's clock:
    the vehicle time plus `offset` where there is one (None: the record times)."""
    if not rows:
        return Series(np.zeros(0), np.zeros((0, width)))
    a = np.array(rows, float)
    if offset is not None:
        stamped = np.isfinite(a[:, 1])
        a[stamped, 0] = a[stamped, 1] + offset
    a = np.delete(a, 1, axis=1)
    order = np.argsort(a[:, 0], kind="stable")
    a = a[order]
    keep = np.concatenate(([True], np.diff(a[:, 0]) > 0))  # one sample per instant
    return Series(a[keep, 0], a[keep, 1:])


@dataclass
class FlightData:
    """One flight's telemetry and reference (world ENU, body FLU, SI; t from the log start)."""

    path: Path
    start_unix: float
    end: float
    """Time of the last record [s]."""
    truncated: bool
    damaged: int
    """Bytes skipped and packets that did not decode."""
    vehicle: int
    """The vehicle's system id."""
    pos: Series  # (x, y, z) ENU [m]
    vel: Series  # ENU [m/s]
    att: Series  # roll, pitch, yaw ENU/FLU [rad]
    rates: Series  # body rates FLU [rad/s]
    ref_pos: Series  # the reference position, ENU (NaN where not set)
    ref_vel: Series
    ref_acc: Series  # the acceleration feed-forward, ENU [m/s^2] (NaN where not set)
    ref_yaw: Series  # the heading asked for, ENU [rad] (NaN where not set)
    rate_sp: Series  # body-rate setpoints FLU [rad/s] (ATTITUDE_TARGET), may be empty
    att_sp: Series  # attitude setpoints as `att` (ATTITUDE_TARGET's quaternion), may be empty
    true_pos: Series = field(default_factory=lambda: _empty(3))
    """The simulator's true position, ENU [m] as `pos` (HIL_STATE_QUATERNION), to 1e-7 degrees
    (about 1 cm) and 1 mm; empty in a log without it (a real vehicle's, an older one's)."""
    true_vel: Series = field(default_factory=lambda: _empty(3))
    """The true velocity, ENU [m/s] to 1 cm/s; empty likewise."""
    modes: list[tuple[float, Px4Mode | None, bool]] = field(default_factory=list)
    """(t, mode, armed) at each change seen in the HEARTBEAT."""
    texts: list[tuple[float, str]] = field(default_factory=list)
    params: dict[str, float] = field(default_factory=dict)
    reference_source: str = ""
    vehicle_type: int = 2
    """The vehicle's MAV_TYPE in its HEARTBEAT (2: a quadrotor)."""
    boot: float = math.nan
    """[s] The log's clock minus the vehicle's (its messages' time_boot_ms); NaN if none."""

    def require(self, *names: str) -> None:
        """Raise `LogError` naming the first of `names` (series) the log has no samples of."""
        words = {
            "pos": "position (LOCAL_POSITION_NED or GLOBAL_POSITION_INT)",
            "vel": "velocity (LOCAL_POSITION_NED or GLOBAL_POSITION_INT)",
            "att": "attitude (ATTITUDE)",
            "rates": "body rates (ATTITUDE or HIGHRES_IMU)",
            "ref_pos": "streamed reference (SET_POSITION_TARGET_LOCAL_NED)",
            "rate_sp": "rate setpoints (ATTITUDE_TARGET)",
            "att_sp": "attitude setpoints (ATTITUDE_TARGET)",
            "true_pos": "true position (HIL_STATE_QUATERNION, the simulator's ground truth)",
            "true_vel": "true velocity (HIL_STATE_QUATERNION, the simulator's ground truth)",
        }
        for name in names:
            if len(getattr(self, name)) < 2:
                raise LogError(f"{self.path}: no {words[name]} in the log")

    def offboard_spans(self) -> list[tuple[float, float]]:
        """(start, end) of each stretch flown in OFFBOARD, armed."""
        spans, start = [], None
        for t, mode, armed in self.modes:
            on = armed and mode == Px4Mode.OFFBOARD
            if on and start is None:
                start = t
            elif not on and start is not None:
                spans.append((start, t))
                start = None
        if start is not None:
            spans.append((start, self.end))
        return spans


def _ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    return y, x, -z


class _Collector:
    """Rows per quantity, filled record by record."""

    def __init__(self) -> None:
        self.vehicle: int | None = None
        self.vehicle_type = 2
        self.rows: dict[str, list[tuple[float, ...]]] = {
            k: []
            for k in (
                "pos",
                "vel",
                "att",
                "rates",
                "ref",
                "target",
                "rate_sp",
                "att_sp",
                "gyro",
                "truth",
            )
        }
        self.globals: list[tuple[float, ...]] = []
        self.modes: list[tuple[float, Px4Mode | None, bool]] = []
        self.texts: list[tuple[float, str]] = []
        self.params: dict[str, float] = {}

    def take(self, t: float, kind: str, src: int, m: Message) -> None:
        """One record's message `kind` from system `src` at record time `t`."""
        ms = getattr(m, "time_boot_ms", None)
        boot = ms * 1e-3 if ms is not None else math.nan
        if kind == "HEARTBEAT":
            self._heartbeat(t, src, m)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            if src != self.vehicle:  # the ground station's setpoints
                self._target("ref", t, boot, m)
        elif self.vehicle is None or src == self.vehicle:
            take = self._TAKERS.get(kind)
            if take is not None:
                take(self, t, boot, m)

    def _heartbeat(self, t: float, src: int, m: Message) -> None:
        if m.type == 6 or m.autopilot == 8:  # a ground station's, or no autopilot's
            return
        if self.vehicle is None:
            self.vehicle, self.vehicle_type = src, int(m.type)
        if src == self.vehicle:
            mode = Px4Mode.from_custom_mode(m.custom_mode)
            armed = bool(m.base_mode & 128)
            if not self.modes or self.modes[-1][1:] != (mode, armed):
                self.modes.append((t, mode, armed))

    def _local(self, t: float, boot: float, m: Message) -> None:
        self.rows["pos"].append((t, boot, *_ned(m.x, m.y, m.z)))
        self.rows["vel"].append((t, boot, *_ned(m.vx, m.vy, m.vz)))

    def _global(self, t: float, boot: float, g: Message) -> None:
        row = (g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3, g.vx * 1e-2, g.vy * 1e-2, g.vz * 1e-2)
        self.globals.append((t, boot, *row))

    def _attitude(self, t: float, boot: float, a: Message) -> None:
        self.rows["att"].append((t, boot, *euler_ned_to_enu(a.roll, a.pitch, a.yaw)))
        self.rows["rates"].append((t, boot, a.rollspeed, -a.pitchspeed, -a.yawspeed))

    def _imu(self, t: float, boot: float, m: Message) -> None:
        self.rows["gyro"].append((t, m.time_usec * 1e-6, m.xgyro, -m.ygyro, -m.zgyro))

    def _vehicle_target(self, t: float, boot: float, m: Message) -> None:
        self._target("target", t, boot, m)

    def _attitude_target(self, t: float, boot: float, r: Message) -> None:
        rates = (r.body_roll_rate, -r.body_pitch_rate, -r.body_yaw_rate)
        self.rows["rate_sp"].append((t, boot, *rates))
        w, x, y, z = r.q
        if w * w + x * x + y * y + z * z > 0.5:  # a quaternion set (all zero: none sent)
            roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
            pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            self.rows["att_sp"].append((t, boot, *euler_ned_to_enu(roll, pitch, yaw)))

    def _truth(self, t: float, boot: float, m: Message) -> None:
        # stamped with its own time [us since boot]; geodetic, NED [cm/s]
        row = (m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3, m.vx * 1e-2, m.vy * 1e-2, m.vz * 1e-2)
        self.rows["truth"].append((t, m.time_usec * 1e-6, *row))

    def _text(self, t: float, boot: float, m: Message) -> None:
        self.texts.append((t, str(m.text)))

    def _param(self, t: float, boot: float, m: Message) -> None:
        self.params[str(m.param_id)] = float(m.param_value)

    _TAKERS: ClassVar[dict[str, Callable[[_Collector, float, float, Message], None]]] = {
        "LOCAL_POSITION_NED": _local,
        "GLOBAL_POSITION_INT": _global,
        "ATTITUDE": _attitude,
        "HIGHRES_IMU": _imu,
        "POSITION_TARGET_LOCAL_NED": _vehicle_target,
        "ATTITUDE_TARGET": _attitude_target,
        "HIL_STATE_QUATERNION": _truth,
        "STATUSTEXT": _text,
        "PARAM_VALUE": _param,
    }
    """What each message the vehicle sends goes to."""

    def offset(self) -> float | None:
        """Log clock minus vehicle clock, from the vehicle's stamped messages (None: none)."""
        d = [r[0] - r[1] for r in self.rows["att"] + self.rows["pos"] if math.isfinite(r[1])]
        return float(np.median(d)) if d else None

    def reference(self, key: str, offset: float | None, width: int = 10) -> Series:
        """The setpoints (or the truth) on the log's clock: by their own stamps where those
        are the vehicle's time (within a second of their records), else by their records."""
        rows = self.rows[key]
        if offset is None or not rows:
            return _series(rows, width)
        lag = np.median([r[0] - (r[1] + offset) for r in rows])
        return _series(rows, width, offset if abs(lag) < 1.0 else None)

    def truth(self, pos: Series, offset: float | None) -> tuple[Series, Series]:
        """The true position and velocity (ENU) in the frame of `pos`, the estimate: placed
        by the offset between the vehicle's GLOBAL_POSITION_INT, made local, and `pos` at the
        same instants (the median over the flight: their rounding to 1e-7 degrees cancels).
        Empty without the truth, or without a GLOBAL_POSITION_INT to place it by."""
        raw = self.reference("truth", offset, 6)
        if len(raw) == 0 or not self.globals or len(pos) < 2:
            return _empty(3), _empty(3)
        origin = (self.globals[0][2], self.globals[0][3], self.globals[0][4])
        fixes = _series(
            [
                (t, boot, *geodetic_to_local(lat, lon, alt, origin))
                for t, boot, lat, lon, alt, *_ in self.globals
            ],
            3,
            offset,
        )
        est = pos.at(fixes.t)
        ok = np.isfinite(est).all(axis=1)
        if not ok.any():
            return _empty(3), _empty(3)
        shift = np.median(fixes.v[ok] - est[ok], axis=0)
        # geodetic_to_local is linear about its origin: its metres per degree, once
        east, north, _ = geodetic_to_local(origin[0] + 1.0, origin[1] + 1.0, origin[2], origin)
        lla = raw.v[:, :3] - np.array(origin)
        local = lla[:, [1, 0, 2]] * np.array([east, north, 1.0]) - shift
        vel = np.column_stack((raw.v[:, 4], raw.v[:, 3], -raw.v[:, 5]))  # NED -> ENU
        return Series(raw.t, local), Series(raw.t.copy(), vel)

    def _target(self, key: str, t: float, boot: float, m: Message) -> None:
        mask = m.type_mask
        if m.coordinate_frame != 1:  # MAV_FRAME_LOCAL_NED only
            return
        nan = math.nan
        pos = _ned(m.x, m.y, m.z) if not mask & POSITION_MASK_IGNORE else (nan, nan, nan)
        vel = _ned(m.vx, m.vy, m.vz) if not mask & VELOCITY_MASK_IGNORE else (nan, nan, nan)
        acc = _ned(m.afx, m.afy, m.afz) if not mask & ACCEL_MASK_IGNORE else (nan, nan, nan)
        yaw = yaw_ned_to_enu(m.yaw) if not mask & YAW_MASK_IGNORE else nan
        self.rows[key].append((t, boot, *pos, *vel, *acc, yaw))


def load_flight(path: str | Path) -> FlightData:
    """Read a tlog; `LogError` (one line) when it is not one, is empty, or holds no vehicle."""
    path = Path(path)
    try:
        reader = TlogReader(path)
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise LogError(f"{path}: is a directory, not a tlog") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    c = _Collector()
    t0: float | None = None
    last = 0.0
    n = 0
    for kind, frame, msg in log_messages(reader):
        if t0 is None:
            t0 = frame.time
        last = frame.time - t0
        n += 1
        if msg is not None:
            c.take(last, kind, frame.sysid, msg)
    if n == 0:
        what = "empty" if not reader.data else "not a tlog (no MAVLink record in it)"
        raise LogError(f"{path}: {what}")
    if c.vehicle is None:
        raise LogError(f"{path}: no vehicle's HEARTBEAT in the log")
    assert t0 is not None
    off = c.offset()
    pos, vel = _series(c.rows["pos"], 3, off), _series(c.rows["vel"], 3, off)
    if len(pos) == 0 and c.globals:
        pos, vel = _local_from_global(c.globals, off)
    ref = c.reference("ref", off)
    source = "streamed setpoints (SET_POSITION_TARGET_LOCAL_NED)"
    if len(ref) == 0:
        ref = c.reference("target", off)
        source = "the vehicle's target (POSITION_TARGET_LOCAL_NED)"
    gyro = _series(c.rows["gyro"], 3)  # HIGHRES_IMU's clock is its own: record times
    rates = gyro if len(gyro) > len(c.rows["rates"]) else _series(c.rows["rates"], 3, off)
    true_pos, true_vel = c.truth(pos, off)
    return FlightData(
        path=path,
        start_unix=t0,
        end=last,
        truncated=reader.truncated,
        damaged=reader.skipped_bytes + reader.bad_packets,
        vehicle=c.vehicle,
        pos=pos,
        vel=vel,
        att=_series(c.rows["att"], 3, off),
        rates=rates,
        ref_pos=Series(ref.t, ref.v[:, :3]),
        ref_vel=Series(ref.t, ref.v[:, 3:6]),
        ref_acc=Series(ref.t, ref.v[:, 6:9]),
        ref_yaw=Series(ref.t, ref.v[:, 9:]),
        rate_sp=_series(c.rows["rate_sp"], 3, off),
        att_sp=_series(c.rows["att_sp"], 3, off),
        true_pos=true_pos,
        true_vel=true_vel,
        modes=c.modes,
        texts=c.texts,
        params=c.params,
        reference_source=source if len(ref) else "",
        vehicle_type=c.vehicle_type,
        boot=math.nan if off is None else off,
    )


def _local_from_global(
    rows: list[tuple[float, ...]], offset: float | None
) -> tuple[Series, Series]:
    """GLOBAL_POSITION_INT made local (ENU) at its first fix."""
    origin = (rows[0][2], rows[0][3], rows[0][4])
    pos, vel = [], []
    for t, boot, lat, lon, alt, vn, ve, vd in rows:
        p = geodetic_to_local(lat, lon, alt, origin)
        pos.append((t, boot, *p))
        vel.append((t, boot, ve, vn, -vd))
    return _series(pos, 3, offset), _series(vel, 3, offset)
