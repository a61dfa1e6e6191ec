"""Writes tests/data/synthetic_flight.tlog: a flight as another ground station would log it
(pymavlink's own packing, plain tlog timestamps, no summary.json), with known answers.

- the reference (SET_POSITION_TARGET_LOCAL_NED from system 255): hold 5 s at (0, 0, 3),
  ramp along x at 0.5 m/s for 6 s, hold 6 s, step 1 m further east, hold 8 s;
- the response (LOCAL_POSITION_NED positions): the reference 0.5 s later, exactly;
- the speed (LOCAL_POSITION_NED velocities): pitch steps of +-0.1 rad (ATTITUDE) through
  STF = 12 / (1.5 s + 1) e^(-0.6 s) along x (Table II's structure), nose east.
Run it again only to change the file: `python tests/data/make_synthetic_tlog.py`.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

RATE = 10.0
DELAY = 0.5
STF = (12.0, 1.5, 0.6)
T0 = 1_700_000_000.0


def reference(t: float) -> tuple[float, float, float]:
    """World ENU reference position at t."""
    if t < 5:
        x = 0.0
    elif t < 11:
        x = 0.5 * (t - 5)
    elif t < 17:
        x = 3.0
    else:
        x = 4.0
    return x, 0.0, 3.0


def pitch(t: float) -> float:
    """The attitude input: steps of +-0.1 rad, 5 s each, from 2 s."""
    if t < 2:
        return 0.0
    return (0.1, 0.0, -0.1, 0.0)[int((t - 2) // 5) % 4]


def main() -> None:
    out = Path(__file__).with_name("synthetic_flight.tlog")
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    records = []
    k, tau, delay = STF
    speed = 0.0
    dt = 1.0 / RATE
    times = np.arange(0.0, 26.0, dt)
    late = [pitch(max(0.0, t - delay)) for t in times]
    for i, t in enumerate(times):
        ms = int(t * 1000)

        def put(packer: mavlink.MAVLink, msg: object, at: float = t) -> None:
            records.append(struct.pack(">Q", int((T0 + at) * 1e6)) + msg.pack(packer))

        if i % 10 == 0:
            hb = mavlink.MAVLink_heartbeat_message(2, 12, 1 | 128, (6 << 16), 4, 3)
            put(vehicle, hb)
            put(gcs, mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        rx, ry, rz = reference(t)
        sp = mavlink.MAVLink_set_position_target_local_ned_message(
            ms, 1, 1, 1, 0b110111111000, ry, rx, -rz, 0, 0, 0, 0, 0, 0, 0, 0
        )
        put(gcs, sp, t - 0.004)
        px, py, pz = reference(max(0.0, t - DELAY))
        put(vehicle, mavlink.MAVLink_local_position_ned_message(ms, py, px, -pz, 0.0, speed, 0.0))
        a = math.exp(-dt / tau)  # the exact zero-order-hold step of K / (tau s + 1)
        speed = a * speed + (1.0 - a) * k * late[i]
        # nose east: ENU yaw 0 is NED yaw pi/2; ENU/FLU pitch p is NED/FRD pitch -p
        put(vehicle, mavlink.MAVLink_attitude_message(ms, 0.0, -pitch(t), math.pi / 2, 0, 0, 0))
    out.write_bytes(b"".join(records))
    print(f"{out}: {len(records)} records, {out.stat().st_size} bytes")


if __name__ == "__main__":
    main()
