"""The PX4-compatible MAVLink side of a vehicle, for any backend: the endpoint and what it
routes to (commands, offboard setpoints, parameters, missions, lockstep), the commander
with its failsafe watchers and the navigator, the telemetry it streams, the seam to the
vehicle (`vehicle_backend`), and the host and server that run it (docs/px4-compat.md)."""
