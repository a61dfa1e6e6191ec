"""A sweep run kept as a flight log that `groundstation report` (and `identify`) opens: a
directory with the tlog of what the ground station would have received and sent in `fly`,
and the summary.json that places the mission's path in it (`groundstation.flight.flight_log`).

The tlog holds the vehicle's HEARTBEAT (mode and arming, at 1 Hz), LOCAL_POSITION_NED and
ATTITUDE at the run's samples, and the SET_POSITION_TARGET_LOCAL_NED the ground station
streams from the lead-in on, each stamped with its time since the boot, as `fly` logs them;
nothing else a flight's log has (no status, parameters, or the landing: a sweep flies none).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from common.frames import enu_to_ned_floats, euler_enu_to_ned
from common.mavlink.dialect import mavlink
from common.mavlink.px4 import Px4Mode
from common.mavlink.tlog import RECEIVED, SENT
from groundstation.flight.flight_log import FlightLog
from groundstation.flight.offboard import LEAD_IN
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.result import FlightResult, Outcome
from groundstation.flight.streamer import setpoint_message
from groundstation.sweep.flight import RunRecord
from groundstation.sweep.spec import Sweep
from groundstation.sweep.timeline import ARM_AT

__all__ = ["write_run_log"]

M = mavlink
VEHICLE, GCS = (1, 1), (255, 190)
"""The system and component ids the log gives the vehicle and the ground station."""


def _mode(t: float, record: RunRecord) -> tuple[Px4Mode, bool]:
    """The mode and arming the heartbeat at `t` says (the arm and the switch to OFFBOARD
    come after the vehicle's tick at their instant)."""
    if t <= ARM_AT:
        return Px4Mode.POSCTL, False
    if t > record.start:
        return Px4Mode.OFFBOARD, True
    return (Px4Mode.LOITER if t >= record.climbed else Px4Mode.TAKEOFF), True


Packets = list[tuple[float, bytes, int]]
"""(time since the boot [s], a packed message, its direction in the tlog)."""


def _heartbeats(record: RunRecord, vehicle: mavlink.MAVLink) -> Packets:
    out = []
    for second in range(math.ceil(record.t[-1])):
        mode, armed = _mode(float(second), record)
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED * armed)
        beat = M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, base, mode.custom_mode, 4, 3
        )
        out.append((float(second), beat.pack(vehicle), RECEIVED))
    return out


def _telemetry(record: RunRecord, vehicle: mavlink.MAVLink) -> Packets:
    out = []
    for t, pos, vel, euler, omega in zip(
        record.t, record.pos, record.vel, record.euler, record.omega, strict=True
    ):
        ms = round(t * 1000)
        p, v = enu_to_ned_floats(pos), enu_to_ned_floats(vel)
        local = M.MAVLink_local_position_ned_message(ms, *p, *v)
        roll, pitch, yaw = euler_enu_to_ned(*euler)
        w = (float(omega[0]), -float(omega[1]), -float(omega[2]))  # FLU -> FRD
        attitude = M.MAVLink_attitude_message(ms, roll, pitch, yaw, *w)
        out += [(t, local.pack(vehicle), RECEIVED), (t, attitude.pack(vehicle), RECEIVED)]
    return out


def _setpoints(sweep: Sweep, record: RunRecord, gcs: mavlink.MAVLink) -> Packets:
    """The stream from its first deadline after it began (the lead-in) to the end."""
    if not math.isfinite(record.start):
        return []
    player = TrajectoryPlayer(sweep.mission.path, record.home, record.start)
    period = 1.0 / sweep.mission.link.setpoint_rate
    began = round((record.start - LEAD_IN) * 1000)
    out = []
    for k in range(int(began / 1000 / period), int(record.t[-1] / period) + 1):
        deadline = k * period
        if round(deadline * 1000) > began:
            sp = setpoint_message(player.reference(deadline), round(deadline * 1000), VEHICLE)
            out.append((deadline, sp.pack(gcs), SENT))
    return out


def write_run_log(out: Path, sweep: Sweep, index: int, record: RunRecord) -> Path:
    """Run `index`'s flight as a log directory in `out`; returns the tlog's path."""
    run = sweep.runs[index]
    log = FlightLog(out, f"run-{index}")
    boot = time.time()  # the log's clock: its flight as if it began now
    vehicle = M.MAVLink(None, srcSystem=VEHICLE[0], srcComponent=VEHICLE[1])
    gcs = M.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    packets = _heartbeats(record, vehicle) + _telemetry(record, vehicle)
    for t, packet, direction in sorted(
        packets + _setpoints(sweep, record, gcs), key=lambda p: p[0]
    ):
        log.tlog.write(packet, direction, boot + t)
    log.update(
        mission=sweep.mission.name,
        mission_file=str(sweep.mission_file),
        mission_text=sweep.mission_text,
        vehicle=f"sweep {sweep.name}, run {index} (the batched simulator, no MAVLink)",
        speed=None,
        seed=run.seed,
        model=sweep.model,
        sweep=sweep.source,
        swept=run.values,
    )
    flown = math.isfinite(record.start)
    home = record.home
    result = FlightResult(
        outcome=Outcome.COMPLETED if flown else Outcome.FAILED,
        checks=record.checks,
        flight_time=float(record.t[-1]),
        path_start_unix=boot + record.start if flown else None,
        home_enu=(float(home[0]), float(home[1]), float(home[2])),
    )
    log.close_with(result)
    return log.tlog.path
