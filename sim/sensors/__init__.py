"""The simulated sensors (IMU, barometer, magnetometer, GPS), the record of their readings,
and the latency line the delayed ones read from."""
