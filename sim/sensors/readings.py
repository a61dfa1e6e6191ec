"""The sensors' record: their latest readings (all the estimator may see) and internal state.

One numpy record per vehicle (`SENSOR_DTYPE`), written by the sensor kernels at their own rates
and read by `sim.estimator`. A `*_seq` field counts the samples taken, so a reader can tell a
new sample from a held one. `hist` is the truth history the delayed sensors read from.
"""

from __future__ import annotations

import numpy as np

HIST_LEN = 2048
"""Truth history length in control steps: enough for 2 s of latency at 1 kHz."""

SENSOR_DTYPE = np.dtype(
    [
        ("gyro", "f8", (3,)),  # body rates measured [rad/s]
        ("accel", "f8", (3,)),  # specific force measured, body [m/s^2]
        ("gyro_bias", "f8", (3,)),
        ("accel_bias", "f8", (3,)),
        ("baro_height", "f8"),  # height above the take-off point [m]
        ("baro_drift", "f8"),
        ("baro_seq", "f8"),
        ("mag", "f8", (3,)),  # unit field vector, body
        ("mag_seq", "f8"),
        ("gps_pos", "f8", (3,)),  # world ENU [m]
        ("gps_vel", "f8", (3,)),  # world ENU [m/s]
        ("gps_drift", "f8", (2,)),
        ("gps_seq", "f8"),
        ("hist", "f8", (HIST_LEN, 6)),  # true pos_W, vel_W per step
        ("hist_idx", "i8"),
    ],
    align=True,
)
