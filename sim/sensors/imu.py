"""IMU: three gyros and three accelerometers in the body frame, sampled every control step.

gyro = w_B + b_g + n_g; accel = R_WB^T (a_W + g e_z) + b_a + n_a (the specific force: +g along
body z when resting level). Biases are constant per flight, drawn from the IMU's own stream.
"""

from __future__ import annotations

import numpy as np

from sim.dynamics.rigid_body import ACC, OMEGA, QUAT
from sim.jit import Record, kernel
from sim.rotation import rot_rows


@kernel
def imu_sample(s: Record, x: np.ndarray, sp: Record, env: Record, noise: np.ndarray) -> None:
    """Write gyro and accelerometer readings; `noise` holds six standard normal draws."""
    R = rot_rows((x[QUAT], x[QUAT + 1], x[QUAT + 2], x[QUAT + 3]))  # no array made
    on = sp.imu_noise
    ax, ay, az = x[ACC], x[ACC + 1], x[ACC + 2] + env.gravity
    for i in range(3):
        s.gyro[i] = x[OMEGA + i] + on * (s.gyro_bias[i] + sp.gyro_noise_std * noise[i])
        f_i = R[0][i] * ax + R[1][i] * ay + R[2][i] * az
        s.accel[i] = f_i + on * (s.accel_bias[i] + sp.accel_noise_std * noise[3 + i])
